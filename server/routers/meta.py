"""GET /api/schema, /api/materials, /api/viser, /api/health."""

from __future__ import annotations

import functools
import hashlib
import json
from typing import Any

from fastapi import APIRouter, Request
from fastapi.responses import Response

from solver import MATERIAL_NOTE, MATERIALS, METHODS, spec_json_schema

from .._common import session_of
from .._models import Material

router = APIRouter(prefix="/api", tags=["meta"])


@router.get("/schema")
async def schema() -> dict[str, Any]:
    """JSON Schema of the mechanism spec (the spec's own rules included, such as a link's EI or section)."""
    return spec_json_schema()


NOTE_HEADER = "X-Cmech-Material-Note"
MATERIALS_MAX_AGE = 3600


@functools.cache
def materials_body() -> tuple[bytes, str]:
    """The material library's JSON text and its ETag (built once: the library does not change while serving)."""
    body = json.dumps(MATERIALS, allow_nan=False, separators=(",", ":")).encode()
    return body, f'"{hashlib.sha256(body).hexdigest()[:32]}"'


def _header_text(text: str) -> str:
    """``text`` as a header value (one line of ASCII)."""
    return " ".join(text.split()).encode("ascii", "replace").decode("ascii")


_HEADERS = {NOTE_HEADER: {"description": "where the values come from and how far to trust them (the library's "
                                         "note, quoted in the operation's description)", "schema": {"type": "string"}},
            "ETag": {"description": "the library's version (send it as If-None-Match for a 304)",
                     "schema": {"type": "string"}},
            "Cache-Control": {"description": f"public, max-age={MATERIALS_MAX_AGE}", "schema": {"type": "string"}}}


@router.get("/materials", response_model=dict[str, Material],
            responses={200: {"headers": _HEADERS, "description": "material name -> its values, in SI"},
                       304: {"description": "not modified: the ETag sent in If-None-Match is the library's"}},
            description="The material library a section can name (`section.material`), "
                        "`{name: {E, nu, rho, yield_strength, fatigue_strength, note}}` in SI (Pa, kg/m^3; "
                        "null where no representative value exists). The library's note is in the "
                        f"`{NOTE_HEADER}` header; it reads: {MATERIAL_NOTE}")
async def materials(request: Request) -> Response:
    """The material library (built once, served with an ETag and a cache lifetime)."""
    body, etag = materials_body()
    headers = {"ETag": etag, "Cache-Control": f"public, max-age={MATERIALS_MAX_AGE}",
               NOTE_HEADER: _header_text(MATERIAL_NOTE)}
    if etag in [t.strip() for t in request.headers.get("if-none-match", "").split(",")]:
        return Response(status_code=304, headers=headers)
    return Response(content=body, media_type="application/json", headers=headers)


@router.get("/viser")
async def viser_url(request: Request) -> dict[str, Any]:
    """URL of the viser 3D view of this client's session (its own scene and sweep slider), or null when the
    view is off. The session is the ``session`` query parameter, the ``X-Cmech-Session`` header or the
    ``cmech_session`` cookie (set by the server on the first API answer)."""
    scene = request.app.state.scene
    return {"url": scene.url_for(session_of(request), host=request.url.hostname) if scene is not None else None}


@router.get("/health")
async def health(request: Request) -> dict[str, Any]:
    """Whether the server is up, its solver methods and its worker processes (ready, of ``size`` for all work
    and ``lanes`` for live edits)."""
    pool = request.app.state.pool
    return {"ok": True, "methods": sorted(METHODS),
            "processes": {"ready": len(pool.pids()) if pool is not None else 0,
                          "size": pool.size if pool is not None else 0,
                          "lanes": pool.lanes if pool is not None else 0,
                          "jobs": pool.jobs if pool is not None else 0,
                          "replaced": pool.replaced if pool is not None else 0}}
