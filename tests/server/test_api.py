"""REST and WebSocket API (TestClient, no network)."""

import json

import jsonschema_rs
import pytest
from fastapi.testclient import TestClient
from specs import EXAMPLES, cantilever, sixbar

from server import Limits, create_app
from solver import solve


@pytest.fixture(scope="module")
def client():
    with TestClient(create_app(limits=Limits(max_body_bytes=200_000, max_sweep_steps=200, processes=1))) as c:
        yield c


def test_solve_matches_python_api(client):
    r = client.post("/api/solve", json=sixbar(Fy=1.0))
    assert r.status_code == 200
    data = r.json()
    assert data["status"] == "converged"
    j4 = next(j for j in data["joints"] if j["id"] == "J4")
    assert j4["dy"] == pytest.approx(solve(sixbar(Fy=1.0)).joint("J4").dy, abs=1e-12)


def test_bad_spec_is_422_with_field(client):
    spec = cantilever()
    spec["links"][0]["EI"] = -1.0
    r = client.post("/api/solve", json=spec)
    assert r.status_code == 422
    assert r.json()["detail"][0]["field"] == "links[0].EI"
    spec = cantilever()
    spec["links"][0]["end"] = "JX"
    r = client.post("/api/solve", json=spec)
    assert r.status_code == 422 and r.json()["detail"][0]["field"] == "links[0].end"


def test_non_convergence_is_200_failed(client):
    r = client.post("/api/solve", json=cantilever(P=50.0, max_iterations=1, continuation=False))
    assert r.status_code == 200
    data = r.json()
    assert data["status"] == "failed" and data["message"] and data["residual"] > 0


def test_body_and_spec_limits(client):
    big = "x" * 300_000
    r = client.post("/api/solve", content=big, headers={"content-type": "application/json"})
    assert r.status_code == 413
    r = client.post("/api/sweep", json={"spec": cantilever(), "field": "Fy", "stop": 1, "steps": 500})
    assert r.status_code == 422 and r.json()["detail"][0]["field"] == "steps"


def test_chunked_body_over_the_limit_is_413(client):
    # a body without Content-Length (chunked transfer encoding) is counted as it arrives
    def chunks():
        for _ in range(40):
            yield b" " * 10_000
    r = client.post("/api/solve", content=chunks(), headers={"content-type": "application/json"})
    assert r.status_code == 413 and "over 200000 bytes" in r.json()["detail"][0]["message"]
    r = client.post("/api/solve", content=iter([json.dumps(cantilever()).encode()]),
                    headers={"content-type": "application/json"})  # a small chunked body still solves
    assert r.status_code == 200 and r.json()["status"] == "converged"


def _mutated(path: str, value) -> dict:  # noqa: ANN001
    spec = cantilever()
    target, *keys = path.split(".")
    obj = spec[target][0] if target in ("links", "joints", "loads") else spec
    if target == "joints":
        obj = spec["joints"][1]
    for k in keys[:-1]:
        obj = obj.setdefault(k, {})
    obj[keys[-1]] = value
    return spec


@pytest.mark.parametrize(("path", "value", "field"), [
    ("links.shape", {"type": "expr", "eta": "u**1e308"}, "links[0].shape.eta"),
    ("links.shape", {"type": "expr", "eta": "1" + "0" * 50 + "*u"}, "links[0].shape.eta"),
    ("links.taper", "exp(1000*u)", "links[0].taper"),
    ("links.EI", 5e-324, "links"),
    ("links.EI", 1e300, "links"),
    ("joints.x", 1e300, "joints"),
    ("joints.x", 1e-300, "joints"),
    ("links.line_load", {"qy": 1e300}, "links[0].line_load"),
    ("links.line_load", {"qy": "u**1e308"}, "links[0].line_load.qy"),
    ("loads.Fy", 1e200, "loads[0].Fy"),
])
def test_adversarial_values_are_422_naming_the_field(client, path, value, field):
    r = client.post("/api/solve", json=_mutated(path, value))
    assert r.status_code == 422, r.text
    assert r.json()["detail"][0]["field"] == field, r.json()


def test_tables(client):
    r = client.post("/api/tables", json=sixbar())
    assert r.status_code == 200
    data = r.json()
    assert data["counts"] == {"unknowns": 30, "equations": 30}
    assert "Force constraints" in data["text"]


def test_sweep_streams_frames(client):
    body = {"spec": sixbar(Fy=0.0), "field": "Fy", "start": 0.0, "stop": 1.0, "steps": 6}
    with client.stream("POST", "/api/sweep", json=body) as r:
        assert r.status_code == 200
        lines = [json.loads(x) for x in r.iter_lines() if x]
    frames = [x for x in lines if x["type"] == "frame"]
    assert len(frames) == 6 and lines[-1]["type"] == "done"
    assert frames[-1]["value"] == 1.0
    col = lines[-1]["columns"].index("J4.dy")
    assert lines[-1]["table"][-1][col] == pytest.approx(solve(sixbar(Fy=1.0)).joint("J4").dy, abs=1e-8)


def test_live_websocket_answers_newest(client):
    with client.websocket_connect("/api/live") as ws:
        ws.send_text(json.dumps({"id": 1, "spec": sixbar(Fy=0.5)}))
        first = json.loads(ws.receive_text())
        assert first["id"] == 1 and first["result"]["status"] == "converged"
        bad = cantilever()
        bad["links"][0]["EI"] = 0
        ws.send_text(json.dumps({"id": 2, "spec": bad}))
        err = json.loads(ws.receive_text())
        assert err["id"] == 2 and err["error"][0]["field"] == "links[0].EI"
        for k in range(3, 8):  # a burst of edits: the last one must be answered
            ws.send_text(json.dumps({"id": k, "spec": sixbar(Fy=0.1 * k)}))
        ids = []
        while 7 not in ids:
            ids.append(json.loads(ws.receive_text())["id"])
        assert ids[-1] == 7 and len(ids) <= 5
        ws.send_text("not json")
        assert "not valid JSON" in json.loads(ws.receive_text())["error"][0]["message"]


def test_live_answer_carries_the_whole_result(client):
    # the result's JSON is spliced into the answer: it must parse to what the Python API serializes
    with client.websocket_connect("/api/live") as ws:
        ws.send_text(json.dumps({"id": "drag-1", "spec": sixbar(Fy=0.7)}))
        answer = json.loads(ws.receive_text())
    assert set(answer) == {"id", "result"} and answer["id"] == "drag-1"
    expected = json.loads(solve(sixbar(Fy=0.7)).model_dump_json())
    answer["result"].pop("time")
    expected.pop("time")
    assert answer["result"] == expected


@pytest.mark.parametrize("mid", ["NaN", "Infinity", "[1, 2]"])
def test_live_ids_that_are_not_plain_json_come_back_null(client, mid):
    with client.websocket_connect("/api/live") as ws:
        ws.send_text(f'{{"id": {mid}, "spec": {json.dumps(cantilever())}}}')
        answer = json.loads(ws.receive_text())
    assert answer["id"] is None and answer["result"]["status"] == "converged"


def test_schema_examples_docs(client):
    assert "joints" in client.get("/api/schema").json()["properties"]
    names = [e["name"] for e in client.get("/api/examples").json()]
    assert sorted(names) == sorted(p.stem for p in EXAMPLES.glob("*.json"))
    if names:
        spec = client.get(f"/api/examples/{names[0]}").json()
        assert "joints" in spec
    assert client.get("/api/examples/nope").status_code == 404
    docs = client.get("/docs").text
    assert "/docs-assets/swagger-ui-bundle.js" in docs and "cdn" not in docs.lower()
    assert client.get("/docs-assets/swagger-ui-bundle.js").status_code == 200
    assert client.get("/openapi.json").json()["info"]["title"] == "cmech"


def test_nan_in_json_is_rejected(client):
    text = json.dumps(cantilever()).replace('"EI": 1.0', '"EI": NaN')
    r = client.post("/api/solve", content=text, headers={"content-type": "application/json"})
    assert r.status_code == 422


def test_arclength_sweep_stream(client):
    spec = json.loads((EXAMPLES / "bistable_arch.json").read_text())
    body = {"spec": spec, "field": "Fy", "start": 0.0, "stop": -400.0, "steps": 30, "arclength": True}
    with client.stream("POST", "/api/sweep", json=body) as r:
        assert r.status_code == 200
        lines = [json.loads(x) for x in r.iter_lines() if x]
    assert lines[-1]["type"] == "done" and lines[-1]["turning_points"]


def test_a_spec_at_the_documented_link_limit_is_solved():
    # a chain of exactly max_links links (and max_links + 1 joints) is within the server's limits
    limits = Limits()
    n = limits.max_links
    spec = {"joints": [{"id": f"J{i}", "x": i / n, "y": 0.0, **({"ground": "fixed"} if i == 0 else {})}
                       for i in range(n + 1)],
            "links": [{"id": f"L{i}", "start": f"J{i}", "end": f"J{i + 1}", "EI": 1.0} for i in range(n)],
            "loads": [{"joint": f"J{n}", "Fy": 1.0}], "solver": {"tol": 1e-6}}
    with TestClient(create_app(limits=limits)) as c:
        r = c.post("/api/solve", json=spec)
    assert r.status_code == 200 and r.json()["status"] == "converged", r.text[:300]


def test_live_websocket_survives_binary_deep_and_huge_number_frames(client):
    # each bad frame is answered with an error message, and the connection stays usable
    with client.websocket_connect("/api/live") as ws:
        ws.send_bytes(b"\x00\x01")
        assert "text frames" in ws.receive_json()["error"][0]["message"]
        ws.send_text("[" * 100_000 + "]" * 100_000)
        assert "nested too deeply" in ws.receive_json()["error"][0]["message"]
        ws.send_text('{"id": ' + "9" * 5000 + ', "spec": {}}')
        assert "not usable JSON" in ws.receive_json()["error"][0]["message"]
        ws.send_text(json.dumps({"id": 7, "spec": cantilever()}))
        answer = ws.receive_json()
        assert answer["id"] == 7 and answer["result"]["status"] == "converged"


NOT_JSON = [
    (b"not json", "not valid JSON"),
    (b'{"joints": [', "not valid JSON"),
    (b'{"name": "\xff"}', "not UTF-8"),
    (b"[" * 100_000 + b"]" * 100_000, "nested too deeply"),
    (b'{"joints": ' + b"9" * 5000 + b"}", "not usable JSON"),
    (b'{"name": "x", "reference": ' + b'{"a": ' * 3000 + b"1" + b"}" * 3000 + b"}", "nested too deeply"),
    (b"", "required"),
    (b"[]", "JSON object"),
    (b"null", "JSON object"),
]


@pytest.mark.parametrize("route", ["/api/solve", "/api/tables", "/api/sweep"])
@pytest.mark.parametrize(("body", "why"), NOT_JSON, ids=[f"body{k}" for k in range(len(NOT_JSON))])
def test_bodies_that_are_not_json_get_a_field_error(client, route, body, why):
    # never a 500 or a dropped connection: a 400 (unparsable) or 422 in the one error format, saying why
    r = client.post(route, content=body, headers={"content-type": "application/json"})
    assert r.status_code in (400, 422), r.text[:300]
    detail = r.json()["detail"]
    assert isinstance(detail, list) and set(detail[0]) == {"field", "message"}, detail
    assert why in detail[0]["message"], detail


def test_a_body_sent_as_another_content_type_is_a_clear_422(client):
    r = client.post("/api/solve", content=json.dumps(cantilever()), headers={"content-type": "text/plain"})
    assert r.status_code == 422 and "Content-Type: application/json" in r.json()["detail"][0]["message"]


def test_methods_and_paths_the_api_does_not_have(client):
    # the router answers for /api/...: 405 with the route's Allow header, 404 in the error format
    for method in ("OPTIONS", "GET", "PUT", "DELETE"):
        r = client.request(method, "/api/solve")
        assert r.status_code == 405 and r.headers["allow"] == "POST", (method, r.status_code, r.headers)
        assert r.json()["detail"][0]["message"] == "Method Not Allowed"
    r = client.request("POST", "/api/examples")
    assert r.status_code == 405 and "GET" in r.headers["allow"]
    r = client.get("/api/nope")
    assert r.status_code == 404 and r.json() == {"detail": [{"field": "", "message": "Not Found"}]}
    assert client.get("/").status_code == 200  # (the editor is still served)
    assert client.get("/no-such-file.js").status_code == 404


def test_the_schema_states_ei_or_section():
    openapi = create_app(limits=Limits(processes=0)).openapi()
    validator = jsonschema_rs.validator_for({"$ref": "#/components/schemas/Link",
                                             "components": openapi["components"]})
    base = {"id": "L1", "start": "J1", "end": "J2"}
    assert validator.is_valid({**base, "EI": 1.0})
    assert validator.is_valid({**base, "section": {"E": 2e11, "b": 0.01, "h": 0.001}})
    assert validator.is_valid({**base, "rigid": True})
    assert not validator.is_valid(base)
    assert not validator.is_valid({**base, "EI": None})
    assert not validator.is_valid({**base, "EI": 1.0, "section": {"E": 2e11, "b": 0.01, "h": 0.001}})
    for body in ({**base, "EI": 1.0}, base):  # the solver agrees
        spec = {**cantilever(), "links": [body]}
        with TestClient(create_app(limits=Limits(processes=0))) as c:
            assert c.post("/api/solve", json=spec).status_code == (200 if "EI" in body else 422)
    spec_schema = create_app(limits=Limits(processes=0)).openapi()  # (and /api/schema too)
    assert spec_schema["components"]["schemas"]["Link"]["anyOf"]
    with TestClient(create_app(limits=Limits(processes=0))) as c:
        assert c.get("/api/schema").json()["$defs"]["Link"]["anyOf"]


def test_every_404_is_documented(client):
    paths = client.get("/openapi.json").json()["paths"]
    assert "404" in paths["/api/examples/{name}"]["get"]["responses"]
