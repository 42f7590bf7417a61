"""The OpenAPI document: the spec's rules that its pydantic models check in code, written into the schema too."""

from __future__ import annotations

import copy
from typing import Any

from fastapi import FastAPI

__all__ = ["LINK_STIFFNESS", "install", "with_link_rule"]

_NUMBER = {"type": "number"}
_OBJECT = {"type": "object"}
LINK_STIFFNESS: dict[str, Any] = {
    "anyOf": [
        {"required": ["EI"], "properties": {"EI": _NUMBER}},
        {"required": ["section"], "properties": {"section": _OBJECT}},
        {"required": ["rigid"], "properties": {"rigid": {"const": True}}},
    ],
    "not": {"required": ["EI", "section"], "properties": {"EI": _NUMBER, "section": _OBJECT}},
}
"""A link gives ``EI`` or a ``section`` (not both), or is ``rigid`` (what ``solver._spec.Link`` checks)."""


def with_link_rule(link: dict[str, Any]) -> dict[str, Any]:
    """The JSON Schema of a link with :data:`LINK_STIFFNESS` added (unchanged when it states a rule already)."""
    if "anyOf" in link or "oneOf" in link or "not" in link:
        return link
    return {**link, **copy.deepcopy(LINK_STIFFNESS)}


def install(app: FastAPI) -> None:
    """Make ``app.openapi()`` state the link rule in its ``Link`` schema (generated once, then cached)."""
    generate = app.openapi

    def openapi() -> dict[str, Any]:
        if app.openapi_schema is None:
            schema = generate()
            schemas = schema.get("components", {}).get("schemas", {})
            for name in [n for n in schemas if n == "Link" or n.startswith("Link-")]:
                if "properties" in schemas[name] and "EI" in schemas[name]["properties"]:
                    schemas[name] = with_link_rule(schemas[name])
            app.openapi_schema = schema
        return app.openapi_schema

    app.openapi = openapi  # type: ignore[method-assign]
