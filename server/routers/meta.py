"""GET /api/schema, /api/viser, /api/health."""

from __future__ import annotations

from typing import Any

from fastapi import APIRouter, Request

from solver import METHODS, spec_json_schema

from .._common import session_of
from .._openapi import with_link_rule

router = APIRouter(prefix="/api", tags=["meta"])


@router.get("/schema")
async def schema() -> dict[str, Any]:
    """JSON Schema of the mechanism spec."""
    schema = spec_json_schema()
    defs = schema.get("$defs", {})
    if "Link" in defs:
        defs["Link"] = with_link_rule(defs["Link"])
    return schema


@router.get("/viser")
async def viser_url(request: Request) -> dict[str, Any]:
    """URL of the viser 3D view of this client's session (its own scene and sweep slider), or null when the
    view is off. The session is the ``session`` query parameter, the ``X-Cmech-Session`` header or the
    ``cmech_session`` cookie (set by the server on the first API answer)."""
    scene = request.app.state.scene
    return {"url": scene.url_for(session_of(request), host=request.url.hostname) if scene is not None else None}


@router.get("/health")
async def health(request: Request) -> dict[str, Any]:
    """Whether the server is up, its solver methods and its worker processes (ready / of)."""
    pool = request.app.state.pool
    return {"ok": True, "methods": sorted(METHODS),
            "processes": {"ready": len(pool.pids()) if pool is not None else 0,
                          "size": pool.size if pool is not None else 0,
                          "jobs": pool.jobs if pool is not None else 0,
                          "replaced": pool.replaced if pool is not None else 0}}
