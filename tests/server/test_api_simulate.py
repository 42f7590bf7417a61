"""POST /api/simulate: frames streamed as NDJSON as they are computed, then a summary line; 422s before anything
streams; the server's limits; a client that disconnects has its worker stopped; the session's viser view
animates the frames (and no other session's)."""

import json
import os
import signal
import statistics
import time

import httpx
import pytest
from fastapi.testclient import TestClient
from serving import LiveServer, ViserClient, alive, raw_post, wait_until
from specs import EXAMPLES, sixbar

from server import Limits, SceneView, create_app
from server._jobs import check_simulation, simulation_frames
from solver import SpecError
from solver.dynamics import simulate

SUMMARY = {"status", "message", "time", "steps"}
FRAME = {"t", "joints", "links", "reactions", "energy", "iterations", "residual"}


def slider_crank(end: float = 0.1, **time_grid) -> dict:
    """The thesis' slider-crank (Ex. II.1), run for ``end`` seconds (0.1 s: 20 steps, about 40 ms)."""
    spec = json.loads((EXAMPLES / "ch4_ex4_slider_crank.json").read_text())
    spec["dynamics"]["time"].update(end=end, **time_grid)
    return spec


def lines_of(response: httpx.Response) -> list[dict]:
    return [json.loads(x) for x in response.iter_lines() if x]


@pytest.fixture(scope="module")
def client():
    with TestClient(create_app(limits=Limits(processes=1))) as c:
        yield c


def test_frames_stream_in_order_then_the_summary(client):
    spec = slider_crank(0.1, output_every=2)
    with client.stream("POST", "/api/simulate", json=spec) as r:
        assert r.status_code == 200 and r.headers["content-type"] == "application/x-ndjson"
        lines = lines_of(r)
    *frames, summary = lines
    assert set(summary) == SUMMARY and summary["status"] == "completed" and summary["steps"] == 20
    assert all(set(f) == FRAME for f in frames) and len(frames) == simulation_frames(20, 2) == 11
    times = [f["t"] for f in frames]
    assert times == sorted(times) and times[0] == 0.0 and times[-1] == pytest.approx(0.1)
    expected = simulate(spec)  # the Python API's history, frame for frame
    *want, last = [json.loads(x) for x in expected.ndjson()]
    assert len(want) == len(frames) and last["steps"] == summary["steps"] and last["status"] == summary["status"]
    for got, ref in zip(frames, want, strict=True):
        assert got["t"] == ref["t"] and set(got["links"]) == {"crank", "rod"}
        for j, xy in ref["joints"].items():
            assert got["joints"][j] == pytest.approx(xy, abs=1e-9)
        assert got["links"]["rod"]["M"] == pytest.approx(ref["links"]["rod"]["M"], rel=1e-6, abs=1e-9)


def test_rigid_bodies_stream_like_any_mechanism(client):
    spec = json.loads((EXAMPLES / "ch4_ex5_fourbar_rigid.json").read_text())
    spec["dynamics"]["time"].update(end=0.05, output_every=10)
    with client.stream("POST", "/api/simulate", json=spec) as r:
        assert r.status_code == 200
        *frames, summary = lines_of(r)
    assert summary["status"] == "completed", summary
    assert "2 rigid bodies (crank, follower)" in summary["message"]
    assert len(frames) == 6 and all(set(f) == FRAME for f in frames)
    ref = simulate(spec).frames[-1]
    assert frames[-1]["joints"]["C"] == pytest.approx(ref.joints["C"], abs=1e-9)


def test_a_static_spec_is_422_naming_analysis(client):
    r = client.post("/api/simulate", json=sixbar())
    assert r.status_code == 422 and r.headers["content-type"] == "application/json"
    assert r.json()["detail"][0]["field"] == "analysis" and "/api/solve" in r.json()["detail"][0]["message"]


@pytest.mark.parametrize(("change", "field"), [
    (lambda s: s["dynamics"]["time"].update(step=-1.0), "dynamics.time.step"),
    (lambda s: s["dynamics"].pop("time"), "dynamics.time"),
    (lambda s: s.pop("dynamics"), "dynamics"),
    (lambda s: s["links"][1].update(end="nowhere"), "links[1].end"),
    (lambda s: s["joints"][0].update(mass=0.1), "joints[0].mass"),  # (found while setting up: still a 422)
    (lambda s: s["loads"][0].update(M="1/(t-0.05)"), "loads[0].M"),
])
def test_invalid_dynamic_specs_are_422_before_anything_streams(client, change, field):
    spec = slider_crank()
    change(spec)
    r = client.post("/api/simulate", json=spec)
    assert r.status_code == 422, r.text[:300]
    detail = r.json()["detail"]
    assert set(detail[0]) == {"field", "message"} and detail[0]["field"] == field, detail


def test_the_server_limits_steps_frames_and_points():
    limits = Limits(processes=0, max_simulate_steps=100, max_simulate_frames=30, max_simulate_samples=1000)
    with TestClient(create_app(limits=limits)) as c:
        r = c.post("/api/simulate", json=slider_crank(1.0))  # 200 steps
        assert r.status_code == 422 and r.json()["detail"][0]["field"] == "dynamics.time.step", r.text
        r = c.post("/api/simulate", json=slider_crank(0.25))  # 50 steps, 51 frames
        (problem,) = r.json()["detail"]
        assert r.status_code == 422 and problem["field"] == "dynamics.time.output_every", r.text
        every = int(problem["message"].rsplit(">= ", 1)[1])
        with pytest.raises(SpecError) as info:  # the advice is enough for the frames, not for the points
            check_simulation(slider_crank(0.25, output_every=every), limits)
        assert "points along the links" in str(info.value)
    checked, capped = check_simulation(slider_crank(0.25, output_every=every), Limits(max_simulate_frames=30))
    assert simulation_frames(50, every) <= 30 and capped


def test_the_time_limit_is_the_servers_at_most():
    spec = slider_crank(1.0)
    assert spec["solver"]["time_limit"] is None
    checked, capped = check_simulation(spec, Limits(solve_seconds=3.0))
    assert checked.solver.time_limit == 3.0 and capped
    spec["solver"]["time_limit"] = 1.5
    checked, capped = check_simulation(spec, Limits(solve_seconds=3.0))
    assert checked.solver.time_limit == 1.5 and not capped
    spec["solver"]["time_limit"] = 30.0
    assert check_simulation(spec, Limits(solve_seconds=3.0))[0].solver.time_limit == 3.0
    with TestClient(create_app(limits=Limits(processes=0, solve_seconds=0.3))) as c:
        t0 = time.perf_counter()
        with c.stream("POST", "/api/simulate", json=slider_crank(30.0, output_every=20)) as r:  # 6000 steps, ~10 s
            lines = lines_of(r)
        took = time.perf_counter() - t0
    summary = lines[-1]
    assert set(summary) == SUMMARY and summary["status"] == "failed", summary
    assert "time limit" in summary["message"] and "at most 0.3 s" in summary["message"], summary
    assert 0 < summary["steps"] < 6000 and len(lines) >= 2 and took < 0.3 + 2.0


@pytest.fixture(scope="module")
def live():
    with LiveServer(create_app(limits=Limits(processes=1))) as srv:
        srv.wait_pool_ready()
        yield srv


def test_frames_reach_the_client_as_computed(live):
    # the frames of the thesis' slider-crank, each stamped in the worker when computed (?timing=true), and the
    # time each reaches this client: printed, not asserted (the target is 50 ms)
    spec = json.loads((EXAMPLES / "ch4_ex4_slider_crank.json").read_text())
    pool = live.wait_pool_ready()
    jobs = pool.jobs
    latency, t0 = [], time.perf_counter()
    first = None
    with httpx.Client(base_url=live.url, timeout=60) as c, \
            c.stream("POST", "/api/simulate", params={"timing": "true"}, json=spec) as r:
        assert r.status_code == 200
        for line in r.iter_lines():
            received = time.time()
            data = json.loads(line)
            if "status" in data:
                summary = data
                continue
            first = first or time.perf_counter() - t0
            latency.append(received - data["computed_at"])
    took = time.perf_counter() - t0
    assert pool.jobs == jobs + 1  # (in the worker process)
    assert summary["status"] == "completed" and len(latency) == 301
    ms = sorted(x * 1e3 for x in latency)
    print(f"\nslider-crank, {len(ms)} frames in {took:.2f} s ({len(ms) / took:.0f} frames/s, first after "
          f"{first * 1e3:.0f} ms): computed-to-received latency median {statistics.median(ms):.2f} ms, "
          f"p95 {ms[int(0.95 * (len(ms) - 1))]:.2f} ms, max {ms[-1]:.2f} ms")


def test_a_client_that_disconnects_has_its_simulation_stopped(live):
    pool = live.wait_pool_ready()
    (old,) = pool.pids()
    replaced = pool.replaced
    body = json.dumps(slider_crank(30.0, output_every=2)).encode()  # ~10 s of work
    sock = raw_post(live.port, "/api/simulate", body)
    assert b"200 OK" in sock.recv(4096)  # (streaming)
    assert wait_until(lambda: not pool._idle, 10.0)
    time.sleep(0.3)
    sock.close()
    t0 = time.perf_counter()
    assert wait_until(lambda: not alive(old), 5.0), "the abandoned simulation still runs"
    print(f"worker stopped {(time.perf_counter() - t0) * 1e3:.0f} ms after the disconnect")
    assert pool.replaced == replaced + 1
    assert live.wait_pool_ready(30).pids() != [old]


def test_a_worker_that_dies_mid_stream_ends_it_with_a_failed_summary(live):
    pool = live.wait_pool_ready()
    (pid,) = pool.pids()
    with httpx.Client(base_url=live.url, timeout=60) as c, \
            c.stream("POST", "/api/simulate", json=slider_crank(30.0, output_every=2)) as r:
        lines = []
        for line in r.iter_lines():
            lines.append(json.loads(line))
            if len(lines) == 5:
                os.kill(pid, signal.SIGKILL)
    *frames, summary = lines
    assert len(frames) >= 5 and all("status" not in f for f in frames)
    assert set(summary) == SUMMARY and summary["status"] == "failed" and "died" in summary["message"], summary
    assert summary["steps"] >= 8
    live.wait_pool_ready(30)


# -- the viser view ----------------------------------------------------------------------------------------------
@pytest.fixture(scope="module")
def view():
    v = SceneView(port=0)
    yield v
    v.stop()


def _viewer(view: SceneView, session: str) -> ViserClient:
    c = ViserClient(view.port, f"/cmech/{session}")
    assert wait_until(lambda: bool(view.clients(session)), 5.0)
    c.read()
    return c


def _simulate_in(app_client: TestClient, session: str, spec: dict) -> list[dict]:
    with app_client.stream("POST", "/api/simulate", json=spec, headers={"X-Cmech-Session": session}) as r:
        assert r.status_code == 200
        return lines_of(r)


def test_the_view_animates_a_simulation_in_its_own_session_only(view):
    a, b = _viewer(view, "anim-a"), _viewer(view, "anim-b")
    with TestClient(create_app(scene=view, limits=Limits(processes=0))) as c:
        lines = _simulate_in(c, "anim-a", slider_crank(0.1))
        assert lines[-1]["status"] == "completed"
        assert wait_until(lambda: view.wait_drawn(view.drawn, 0.1) and "/cmech/deformed/rod" in (
            a.read(0.1) and a.names()), 5.0)
        a.read()
        b.read()
        assert not b.names() and not b.sliders(), "a session sees another session's animation"
        (slider,) = a.sliders()
        assert slider["props"]["label"] == "time (s)" and slider["props"]["max"] == pytest.approx(0.1)
        assert {"/cmech/joints/A", "/cmech/joints/C", "/cmech/deformed/crank", "/cmech/undeformed/rod"} <= a.names()
        status = [m["updates"]["_markdown"] for m in a.messages
                  if m["type"] == "GuiUpdateMessage" and "_markdown" in m["updates"]]
        assert status and status[-1].startswith("t = 0.1 s of 0.1 s, frame 21 of 21; completed"), status[-3:]
        view.select_time("anim-a", 0.05)  # what moving A's time slider does
        moved = a.read()
        assert any(m["type"] == "LineSegmentsMessage" and m["name"] == "/cmech/deformed/rod" for m in moved)
        assert any("frame 11 of 21" in str(m.get("updates", "")) for m in moved)
        assert not b.read(0.1)
        assert c.post("/api/solve", json=sixbar(), headers={"X-Cmech-Session": "anim-a"}).status_code == 200
        assert wait_until(lambda: any(m["type"] == "GuiRemoveMessage" for m in a.read(0.1)), 5.0)  # slider gone
    a.close()
    b.close()


def test_a_viewer_that_connects_later_sees_the_animation(view):
    with TestClient(create_app(scene=view, limits=Limits(processes=0))) as c:
        _simulate_in(c, "anim-later", slider_crank(0.05))
    before = view.drawn
    time.sleep(0.1)
    assert view.drawn == before  # (nothing drawn for a session nobody watches)
    late = ViserClient(view.port, "/cmech/anim-later")
    assert wait_until(lambda: bool(late.read(0.1) or True) and "/cmech/deformed/rod" in late.names(), 5.0)
    assert [s["props"]["label"] for s in late.sliders()] == ["time (s)"]
    late.close()


def test_examples_say_which_are_dynamic(client):
    listed = {e["name"]: e for e in client.get("/api/examples").json()}
    for path in EXAMPLES.glob("*.json"):
        analysis = json.loads(path.read_text()).get("analysis", "forward")
        assert listed[path.stem]["analysis"] == analysis
    dynamic = sorted(n for n, e in listed.items() if e["analysis"] == "dynamic")
    assert "ch4_ex4_slider_crank" in dynamic and "follower_pressure_motion" in dynamic
    assert all(n.startswith("ch4_") for n in dynamic if n != "follower_pressure_motion")  # (the thesis' Ch. 4)
    assert listed["ch5_ex2_sixbar"]["analysis"] == "forward"
    assert listed["ch5_ex3_inverse_fourbar"]["analysis"] == "inverse"
    item = client.get("/openapi.json").json()["components"]["schemas"]["ExampleItem"]
    assert "analysis" in item["required"]


def test_solve_and_sweep_point_a_dynamic_spec_to_simulate(client):
    r = client.post("/api/solve", json=slider_crank())
    assert r.status_code == 422 and r.json()["detail"][0]["field"] == "analysis"
    assert "POST /api/simulate" in r.json()["detail"][0]["message"]
    r = client.post("/api/sweep", json={"spec": slider_crank(), "field": "Fx", "joint": "B", "stop": 1.0, "steps": 3})
    assert r.status_code == 422 and "POST /api/simulate" in r.json()["detail"][0]["message"], r.text


def test_a_dynamic_spec_without_its_time_grid_is_a_422_on_every_route(client):
    # (its loads vary in time: the spec's own check assumes the grid; the server says what is missing)
    spec = slider_crank()
    spec.pop("dynamics")
    for route in ("/api/simulate", "/api/solve", "/api/tables"):
        r = client.post(route, json=spec)
        assert r.status_code == 422 and r.json()["detail"][0]["field"] == "dynamics", (route, r.text[:300])
    with client.websocket_connect("/api/live") as ws:
        ws.send_text(json.dumps({"id": 1, "spec": spec}))
        assert ws.receive_json()["error"][0]["field"] == "dynamics"


def test_a_job_that_crashes_in_a_thread_is_a_500_in_the_error_format(monkeypatch):
    import server._jobs

    def broken(spec):  # noqa: ANN001, ANN202
        raise RuntimeError("boom")

    monkeypatch.setattr(server._jobs, "solved", broken)
    with TestClient(create_app(limits=Limits(processes=0))) as c:
        r = c.post("/api/solve", json=sixbar())
        assert r.status_code == 500 and r.json()["detail"][0]["message"].startswith("the solver failed unexpectedly")
        with c.websocket_connect("/api/live") as ws:  # answered, and the connection kept
            ws.send_text(json.dumps({"id": 1, "spec": sixbar()}))
            assert "unexpectedly" in ws.receive_json()["error"][0]["message"]
            monkeypatch.undo()
            ws.send_text(json.dumps({"id": 2, "spec": sixbar()}))
            assert ws.receive_json()["result"]["status"] == "converged"
