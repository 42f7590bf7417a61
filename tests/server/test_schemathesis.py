"""Property-based API tests against the OpenAPI schema: no 5xx, and the server agrees with its schema.

Every built-in check of schemathesis runs (status codes, content types, headers and bodies conform to the
schema, schema-invalid requests are rejected, undocumented methods answer 405 with an ``Allow`` header), in the
examples, coverage and fuzzing phases, over every operation. One allowance, stated here: a request that the
schema accepts may still be an invalid mechanism -- a link naming a joint that does not exist, an
under-constrained frame -- which JSON Schema cannot express; the server answers those 422 naming the field, so
422 is an accepted answer to schema-valid data (as is the documented 404 of an example name that is not one).
Rules JSON Schema can state are in the schema (a link gives ``EI`` or a ``section``, not both, or is rigid:
``test_api.py`` checks it).
"""

import schemathesis
from hypothesis import HealthCheck, settings
from schemathesis.config import SchemathesisConfig

from server import Limits, create_app

APP = create_app(limits=Limits(solve_seconds=0.5, sweep_seconds=1.0, max_sweep_steps=10, max_joints=12,
                               max_links=12, max_loads=12, max_simulate_steps=50, max_simulate_frames=20,
                               processes=0))
CONFIG = SchemathesisConfig.from_str("""
[checks.positive_data_acceptance]
expected-statuses = ["2XX", "404", "422"]
""")
schema = schemathesis.openapi.from_asgi("/openapi.json", APP, config=CONFIG)


@schema.parametrize()
@settings(max_examples=12, deadline=None, suppress_health_check=list(HealthCheck), derandomize=True)
def test_the_server_agrees_with_its_schema(case):
    case.call_and_validate()
