"""GET /api/materials: the material library as the editor reads it, ``{name: {E, nu, rho, yield_strength,
fatigue_strength, note}}`` in SI, built once and cacheable, documented in the OpenAPI document."""

import jsonschema_rs
import pytest
from fastapi.testclient import TestClient

from server import Limits, create_app
from server.routers import meta
from solver import MATERIAL_NOTE, MATERIALS

FIELDS = {"E", "nu", "rho", "yield_strength", "fatigue_strength", "note"}


@pytest.fixture(scope="module")
def client():
    with TestClient(create_app(limits=Limits(processes=0))) as c:
        yield c


def test_the_library_is_the_body_itself(client):
    r = client.get("/api/materials")
    assert r.status_code == 200 and r.headers["content-type"] == "application/json"
    data = r.json()
    assert list(data) == list(MATERIALS) and len(data) >= 10  # every name, in the library's order
    for name, values in data.items():
        assert set(values) == FIELDS, name
        assert values == MATERIALS[name]
        assert values["E"] > 1e8 and 0 <= values["nu"] < 0.5 and values["rho"] > 100  # SI: Pa, kg/m^3
    steel = data["stainless steel 17-7 PH (CH900)"]
    assert steel["E"] == pytest.approx(204e9) and steel["fatigue_strength"] is None


def test_the_note_is_in_a_header_and_in_the_docs(client):
    r = client.get("/api/materials")
    assert r.headers[meta.NOTE_HEADER] == " ".join(MATERIAL_NOTE.split())
    op = client.get("/openapi.json").json()["paths"]["/api/materials"]["get"]
    assert MATERIAL_NOTE in op["description"] and meta.NOTE_HEADER in op["description"]
    ok = op["responses"]["200"]
    assert meta.NOTE_HEADER in ok["headers"] and "304" in op["responses"]
    openapi = client.get("/openapi.json").json()
    schema = {**ok["content"]["application/json"]["schema"], "components": openapi["components"]}
    validator = jsonschema_rs.validator_for(schema)
    assert validator.is_valid(r.json())
    assert not validator.is_valid({"steel": {"E": 2e11}})  # (the schema states the fields)


def test_the_library_is_built_once_and_cacheable(client):
    first = client.get("/api/materials")
    assert meta.materials_body() is meta.materials_body()  # (serialized once per process)
    second = client.get("/api/materials")
    assert first.content == second.content and first.headers["etag"] == second.headers["etag"]
    assert "max-age=" in first.headers["cache-control"]
    r = client.get("/api/materials", headers={"If-None-Match": first.headers["etag"]})
    assert r.status_code == 304 and r.content == b""
    r = client.get("/api/materials", headers={"If-None-Match": '"something-else"'})
    assert r.status_code == 200 and r.json() == first.json()
