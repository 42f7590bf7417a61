"""POST /api/optimize: a design optimization streamed as NDJSON, a line per optimizer iteration as it is made, then
the result (the same as :func:`solver.design.optimize` gives); 422s naming the field before anything streams; the
server's time limit; a client that disconnects has its worker stopped (and, run in a thread, its optimizer)."""

import copy
import json
import threading
import time

import httpx
import pytest
from fastapi.testclient import TestClient
from serving import LiveServer, alive, raw_post, wait_until

from server import Limits, create_app
from server._jobs import check_design
from server._jobs import optimize as optimize_job
from solver import SpecError
from solver.design import optimize

ITERATION = {"type", "iteration", "objective", "violation", "x", "solves", "time"}
RESULT = {"type", "status", "message", "variables", "objective", "constraints", "iterations", "solves", "gradients",
          "time", "starts", "spec", "history", "start", "optimum"}


def grasper(sine: tuple[float, float] = (1.1, 0.7), **design) -> dict:
    """The thesis' grasper link (Section 5.6, Table 5.7) with a 2-term Fourier shape and no length of its own (the
    shape and the chord give it), and the design of Table 5.8: minimize the tip's vertical reaction over the two
    sine coefficients with the length at most 85 mm. From (1.1, 0.7) (feasible, Fy 7.12 N) the optimum is
    (1.1419, 0.7806), Fy 6.2993 N, in 6 iterations (about 0.15 s)."""
    return {
        "name": "grasper link, 2-term design",
        "units": {"length": "m", "force": "N"},
        "joints": [{"id": "B", "x": 0.0, "y": 0.0, "type": "clamped", "ground": "fixed"},
                   {"id": "T", "x": 0.0508, "y": 0.0, "type": "clamped"}],
        "links": [{"id": "L1", "start": "B", "end": "T", "shape": {"type": "fourier", "sine": list(sine)},
                   "section": {"E": 2.62e9, "b": 0.04572, "h": 0.001016}}],
        "loads": [{"joint": "T", "dx": 0.0, "dy": 0.0127, "rotation": 0.0}],
        "solver": {"method": "gmsm", "tol": 1e-8, "model": "elastica"},
        "design": {"variables": [{"path": "links[0].shape.sine[0]", "min": 0.2, "max": 2.0},
                                 {"path": "links[0].shape.sine[1]", "min": -0.5, "max": 2.0}],
                   "objective": {"quantity": "reaction.T.Fy", "sense": "min"},
                   "constraints": [{"quantity": "link.L1.length", "max": 0.085}], **design},
    }


def lines_of(response: httpx.Response) -> list[dict]:
    return [json.loads(x) for x in response.iter_lines() if x]


@pytest.fixture(scope="module")
def client():
    with TestClient(create_app(limits=Limits(processes=1))) as c:
        yield c


def test_iterations_stream_then_the_result_of_the_python_api(client):
    spec = grasper()
    with client.stream("POST", "/api/optimize", json=spec) as r:
        assert r.status_code == 200 and r.headers["content-type"] == "application/x-ndjson"
        assert r.headers["x-cmech-time-limit"] == "120"  # (the design's 600 s, capped at the server's sweep time)
        lines = lines_of(r)
    *iterations, result = lines
    assert len(iterations) >= 2 and all(set(it) == ITERATION and it["type"] == "iteration" for it in iterations)
    assert [it["iteration"] for it in iterations] == list(range(1, len(iterations) + 1))
    assert set(result) == RESULT and result["type"] == "result" and result["status"] == "converged", result["message"]
    # decreasing-ish: from a feasible start, never above the start, ending feasible at the optimum
    start = result["objective"]["start"]
    assert all(it["objective"] < start for it in iterations)
    assert iterations[-1]["objective"] == pytest.approx(result["objective"]["value"], rel=1e-12)
    assert iterations[-1]["violation"] <= 1e-6 and iterations[0]["objective"] > iterations[-1]["objective"] - 1.0
    # the Python API's answer
    direct = optimize(copy.deepcopy(spec))
    assert result["objective"]["value"] == pytest.approx(direct.objective["value"], rel=1e-6)
    assert result["iterations"] == direct.iterations == len(iterations)
    for got, want in zip(result["variables"], direct.variables, strict=True):
        assert got["path"] == want["path"] and got["value"] == pytest.approx(want["value"], rel=1e-6)
    assert [v["value"] for v in result["variables"]] == pytest.approx([1.1419, 0.7806], abs=2e-4)
    assert result["objective"]["value"] == pytest.approx(6.2993, abs=1e-3)
    (length,) = result["constraints"]
    assert length["satisfied"] and length["value"] <= 0.085 * (1 + 1e-6) and length["start"] < 0.085
    # the optimized spec is the request's own with the optimum's values: not the server's time limits
    want_spec = copy.deepcopy(spec)
    want_spec["links"][0]["shape"]["sine"] = [v["value"] for v in result["variables"]]
    assert result["spec"] == want_spec
    # the two solves, as POST /api/solve answers them (for the overlay of the shapes)
    for key in ("start", "optimum"):
        link = result[key]["links"][0]
        assert result[key]["status"] == "converged" and len(link["samples"]["x"]) > 10
        assert len(link["undeformed"]["x"]) > 10
    assert result["optimum"]["links"][0]["length"] == pytest.approx(length["value"], rel=1e-9)
    solved = client.post("/api/solve", json={k: v for k, v in result["spec"].items() if k != "design"}).json()
    fy = next(rc["Fy"] for rc in solved["reactions"] if rc["joint"] == "T")
    assert fy == pytest.approx(result["objective"]["value"], rel=1e-6)


@pytest.mark.parametrize(("change", "field"), [
    (lambda d: d["objective"].update(quantity="reaction.T.Fz"), "design.objective.quantity"),  # (not a quantity)
    (lambda d: d["objective"].update(quantity="reaction.X.Fy"), "design.objective.quantity"),  # (no such joint)
    (lambda d: d["objective"].update(quantity="link.L1.max_stress") or d["constraints"][0].update(
        quantity="link.L9.length"), "design.constraints[0].quantity"),
    (lambda d: d["constraints"][0].pop("max"), "design.constraints[0]"),  # (no bound)
    (lambda d: d["variables"][0].update(path="links[0].shape.cosine[0]"), "design.variables[0].path"),
    (lambda d: d["variables"][1].update(min=1.0), "design.variables[1]"),  # (the start, 0.7, is outside)
    (lambda d: d["variables"][0].update(max=0.1), "design.variables[0]"),  # (min above max)
    (lambda d: d.update(method="nelder-mead"), "design.method"),
])
def test_bad_design_input_is_a_422_naming_the_field(client, change, field):
    spec = grasper()
    change(spec["design"])
    r = client.post("/api/optimize", json=spec)
    assert r.status_code == 422 and r.headers["content-type"] == "application/json", r.text[:300]
    detail = r.json()["detail"]
    assert set(detail[0]) == {"field", "message"} and detail[0]["field"] == field, detail


def test_a_spec_without_a_design_is_a_422_naming_design(client):
    spec = grasper()
    del spec["design"]
    r = client.post("/api/optimize", json=spec)
    assert r.status_code == 422
    (problem,) = r.json()["detail"]
    assert problem["field"] == "design" and '"design"' in problem["message"]


def test_other_bad_specs_are_422s_as_solve_gives_them(client):
    spec = grasper()
    spec["links"][0]["end"] = "nowhere"
    r = client.post("/api/optimize", json=spec)
    assert r.status_code == 422 and r.json()["detail"][0]["field"] == "links[0].end"
    assert client.post("/api/solve", json=spec).json()["detail"][0]["field"] == "links[0].end"
    r = client.post("/api/optimize", content=b"{not json", headers={"Content-Type": "application/json"})
    assert r.status_code == 422 and r.json()["detail"][0]["message"].startswith("the request body is not valid JSON")


def test_the_request_size_limit_holds():
    spec = grasper()
    spec["description"] = "x" * 3000
    with TestClient(create_app(limits=Limits(processes=0, max_body_bytes=2000))) as c:
        r = c.post("/api/optimize", json=spec)
    assert r.status_code == 413 and "over 2000 bytes" in r.json()["detail"][0]["message"]


class _Scene:
    """A stand-in for the viser view: what the route shows."""

    def __init__(self) -> None:
        self.shown: list[tuple[object, object, str]] = []

    def show_soon(self, result: object, loads: object = None, session: str = "") -> None:
        self.shown.append((result, loads, session))


def test_the_sessions_3d_view_shows_the_optimum():
    scene = _Scene()
    with TestClient(create_app(limits=Limits(processes=0), scene=scene)) as c:
        with c.stream("POST", "/api/optimize", json=grasper(), headers={"X-Cmech-Session": "design-a"}) as r:
            result = lines_of(r)[-1]
    ((text, loads, session),) = scene.shown
    assert session == "design-a" and [(ld["joint"], ld["dy"]) for ld in loads] == [("T", 0.0127)]  # (the arrows)
    optimum = json.loads(str(text))
    assert optimum["links"][0]["length"] == pytest.approx(result["optimum"]["links"][0]["length"], rel=1e-12)


def test_the_time_limit_is_the_servers_at_most():
    spec = grasper()
    checked, seconds, capped = check_design(spec, Limits(sweep_seconds=30.0))
    assert checked.design is not None and checked.design.time_limit == 30.0 and seconds == 30.0 and capped
    spec["design"]["time_limit"] = 5.0
    checked, seconds, capped = check_design(spec, Limits(sweep_seconds=30.0))
    assert checked.design is not None and checked.design.time_limit == 5.0 and seconds == 5.0 and not capped
    spec["design"]["time_limit"] = None
    assert check_design(spec, Limits(sweep_seconds=30.0))[1:] == (30.0, True)
    with pytest.raises(SpecError) as info:
        check_design({k: v for k, v in spec.items() if k != "design"}, Limits())
    assert info.value.problems[0][0] == "design"
    # a run of many starts stopped by the server's limit: it says so (the header too)
    long_run = grasper(multistart=100)
    with TestClient(create_app(limits=Limits(processes=0, sweep_seconds=0.5))) as c:
        t0 = time.perf_counter()
        with c.stream("POST", "/api/optimize", json=long_run) as r:
            assert r.status_code == 200 and r.headers["x-cmech-time-limit"] == "0.5"
            lines = lines_of(r)
        took = time.perf_counter() - t0
    result = lines[-1]
    assert result["type"] == "result" and "at most 0.5 s" in result["message"], result["message"]
    assert any("time limit" in s["message"] for s in result["starts"]) and len(result["starts"]) == 101
    assert took < 0.5 + 5.0
    # the optimized spec keeps the request's own time limit
    assert result["spec"]["design"] == long_run["design"]


def test_a_client_that_disconnects_has_its_optimization_stopped():
    with LiveServer(create_app(limits=Limits(processes=1))) as live:
        pool = live.wait_pool_ready()
        (old,) = pool.pids()
        replaced = pool.replaced
        body = json.dumps(grasper(multistart=100)).encode()  # (101 runs: tens of seconds)
        sock = raw_post(live.port, "/api/optimize", body)
        assert b"200 OK" in sock.recv(4096)  # (streaming: the first iteration is done)
        assert wait_until(lambda: not pool._idle, 10.0)
        time.sleep(0.3)
        sock.close()
        t0 = time.perf_counter()
        assert wait_until(lambda: not alive(old), 5.0), "the abandoned optimization still runs"
        print(f"worker stopped {(time.perf_counter() - t0) * 1e3:.0f} ms after the disconnect")
        assert pool.replaced == replaced + 1
        assert live.wait_pool_ready(30).pids() != [old]
        # and the replacement serves the next run
        with httpx.Client(base_url=live.url, timeout=60) as c, c.stream("POST", "/api/optimize", json=grasper()) as r:
            assert lines_of(r)[-1]["status"] == "converged"


def _optimizers() -> list[threading.Thread]:
    return [t for t in threading.enumerate() if t.name == "cmech-optimize"]


def test_a_run_in_a_thread_stops_when_nobody_reads_it():
    # (without worker processes the job runs in the server's threads, which cannot be killed: the optimizer
    # stops at its next iteration once the job is closed)
    assert not _optimizers()
    events = optimize_job(grasper(multistart=100), Limits(), False, True)
    kind, info = next(events)
    assert kind == "start" and info == {"time_limit": 120.0, "capped": True}
    assert next(events)[0] == "iteration"
    assert _optimizers()
    events.close()
    assert wait_until(lambda: not _optimizers(), 5.0), "the optimizer thread still runs"


def test_the_route_is_in_the_schema(client):
    op = client.get("/openapi.json").json()["paths"]["/api/optimize"]["post"]
    assert "application/x-ndjson" in op["responses"]["200"]["content"]
    assert {"422", "413", "503"} <= set(op["responses"])
    body = op["requestBody"]["content"]["application/json"]["schema"]
    assert body["$ref"].endswith("/Spec")
