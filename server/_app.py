"""The FastAPI application: routers, limits, error format, offline docs, the web editor."""

from __future__ import annotations

import importlib.util
import json
import logging
from collections.abc import AsyncIterator
from contextlib import asynccontextmanager
from pathlib import Path
from typing import Any

import anyio
import fastapi_offline
from fastapi import FastAPI, Request
from fastapi.exceptions import RequestValidationError
from fastapi.openapi.docs import get_swagger_ui_html
from fastapi.responses import HTMLResponse, JSONResponse
from fastapi.staticfiles import StaticFiles
from starlette.exceptions import HTTPException as StarletteHTTPException
from starlette.routing import Match, Mount
from starlette.types import Scope

from solver._spec import _format_loc

from ._common import SessionMiddleware
from ._limits import LIVE_LANES, Limits
from ._pool import WorkerPool, default_size
from ._viser import SceneView
from .routers import examples, live, meta, optimize, simulate, solve, sweep

log = logging.getLogger("cmech.server")

ROOT = Path(__file__).resolve().parent.parent


def _folder(name: str) -> Path:
    """The source tree's folder; else the installed data package's (``cmech_web``, ``cmech_examples``: the
    wheel ships them); else the working directory's."""
    beside = ROOT / name
    if beside.is_dir():
        return beside
    spec = importlib.util.find_spec(f"cmech_{name}")
    if spec is not None and spec.submodule_search_locations:
        return Path(next(iter(spec.submodule_search_locations)))
    return Path.cwd() / name


class _BodyLimit:
    """Reject request bodies over ``limit`` bytes with 413: by ``Content-Length`` before reading, and, for
    bodies without one (chunked transfer encoding), by reading them here up to the limit before the app sees
    them (then replayed to it)."""

    def __init__(self, app: Any, limit: int):
        self.app = app
        self.limit = limit

    async def _reject(self, send: Any) -> None:
        body = json.dumps({"detail": [{"field": "", "message": f"request body over {self.limit} bytes"}]}).encode()
        await send({"type": "http.response.start", "status": 413,
                    "headers": [(b"content-type", b"application/json"), (b"content-length", str(len(body)).encode())]})
        await send({"type": "http.response.body", "body": body})

    async def __call__(self, scope: dict, receive: Any, send: Any) -> None:
        if scope["type"] != "http":
            await self.app(scope, receive, send)
            return
        size = dict(scope.get("headers", [])).get(b"content-length")
        if size is not None:
            if not size.isdigit() or int(size) > self.limit:
                await self._reject(send)
                return
            await self.app(scope, receive, send)
            return
        chunks: list[bytes] = []
        seen = 0
        while True:
            message = await receive()
            if message["type"] != "http.request":
                return  # (the client went away)
            chunk = message.get("body", b"")
            seen += len(chunk)
            if seen > self.limit:
                await self._reject(send)
                return
            chunks.append(chunk)
            if not message.get("more_body", False):
                break
        replayed = False

        async def replay() -> dict:
            nonlocal replayed
            if not replayed:
                replayed = True
                return {"type": "http.request", "body": b"".join(chunks), "more_body": False}
            return await receive()

        await self.app(scope, replay, send)


class _WebMount(Mount):
    """The editor's static files at ``/``, which never answer for ``/api/...``: there the router's own 404 and
    405 (with the ``Allow`` header of the route) answer, not the static files' (a GET on a POST route is a 405
    naming POST, not a 404 of a missing file)."""

    def matches(self, scope: Scope) -> tuple[Match, Scope]:
        path = scope.get("path", "")
        if path == "/api" or path.startswith("/api/"):
            return Match.NONE, {}
        return super().matches(scope)


def _body_error(body: bytes) -> str:
    """Why a request body is not usable JSON."""
    try:
        text = body.decode("utf-8")
    except UnicodeDecodeError as exc:
        return f"the request body is not UTF-8 text (byte {exc.start}); send the spec as JSON"
    try:
        json.loads(text)
    except RecursionError:
        return "the request body is JSON nested too deeply"
    except json.JSONDecodeError as exc:
        return f"the request body is not valid JSON: {exc.msg} at line {exc.lineno} column {exc.colno}"
    except ValueError as exc:  # e.g. an integer of thousands of digits
        return f"the request body is not usable JSON: {exc}"
    return "the request body could not be parsed; send the spec as JSON"


def _validation_detail(exc: RequestValidationError) -> list[dict[str, str]]:
    out = []
    for err in exc.errors():
        loc = tuple(err.get("loc", ()))
        if loc and loc[0] == "body":
            loc = loc[1:]
        msg = str(err.get("msg", "invalid")).removeprefix("Value error, ")
        if err.get("type") == "json_invalid":
            ctx = err.get("ctx") or {}
            out.append({"field": "", "message": f"the request body is not valid JSON: {ctx.get('error', msg)} "
                                                f"(at character {loc[0] if loc else 0})"})
            continue
        if err.get("type") == "model_attributes_type" and not loc:
            msg = "the request body must be a JSON object (sent with Content-Type: application/json)"
        elif err.get("type") == "extra_forbidden":
            msg = "unknown field; check its spelling against GET /api/schema"
        elif err.get("type") == "missing":
            msg = "required field is missing"
        elif err.get("type") == "finite_number":
            msg = "must be a finite number (NaN and infinity are not allowed)"
        out.append({"field": _format_loc(loc), "message": msg})
    return out


def create_app(*, limits: Limits | None = None, scene: SceneView | None = None,
               examples_dir: Path | None = None, web_dir: Path | None = None) -> FastAPI:
    """Build the app.

    Parameters
    ----------
    limits : Limits, optional
    scene : SceneView, optional
        The viser view that every solve updates (None: no 3D view).
    examples_dir, web_dir : Path, optional
        Defaults: the source tree's ``examples/`` and ``web/``.
    """
    limits = limits or Limits()

    @asynccontextmanager
    async def lifespan(app: FastAPI) -> AsyncIterator[None]:
        size = default_size() if limits.processes is None else limits.processes
        lanes = (LIVE_LANES if size >= 2 else 0) if limits.live_processes is None else limits.live_processes
        pool = WorkerPool(size, lanes=lanes) if size > 0 else None
        if pool is not None:
            await pool.start()
        app.state.pool = pool
        try:
            yield
        finally:
            app.state.pool = None
            if pool is not None:
                await pool.close()

    app = FastAPI(title="cmech", version="0.1.0", docs_url=None, redoc_url=None, lifespan=lifespan,
                  description="Planar compliant mechanisms: GCM constraint tables solved by generalized multiple "
                              "shooting. Bad specs get 422 with [{field, message}]; a solve that does not converge "
                              "is a 200 result with status 'failed'. Sweeps (POST /api/sweep) and dynamic "
                              "simulations (POST /api/simulate) stream NDJSON, a line per frame as it is computed. "
                              'Every error answer is {"detail": [{"field", "message"}]}.')
    app.state.limits = limits
    app.state.scene = scene
    app.state.pool = None  # (set by the lifespan: without it, as under a bare ASGI call, all work runs in threads)
    app.state.examples_dir = examples_dir or _folder("examples")
    app.state.limiter = anyio.CapacityLimiter(limits.workers)
    app.add_middleware(SessionMiddleware)
    app.add_middleware(_BodyLimit, limit=limits.max_body_bytes)

    @app.exception_handler(RequestValidationError)
    async def _invalid(request: Request, exc: RequestValidationError) -> JSONResponse:
        return JSONResponse(status_code=422, content={"detail": _validation_detail(exc)})

    @app.exception_handler(StarletteHTTPException)
    async def _http_error(request: Request, exc: StarletteHTTPException) -> JSONResponse:
        """Every error in the one format, ``{"detail": [{"field", "message"}]}`` (a body that is not JSON too:
        a 400 saying why)."""
        detail: Any = exc.detail
        if exc.status_code == 400 and detail == "There was an error parsing the body":
            detail = [{"field": "", "message": _body_error(await request.body())}]
        elif not isinstance(detail, list):
            detail = [{"field": "", "message": str(detail)}]
        return JSONResponse(status_code=exc.status_code, content={"detail": detail}, headers=exc.headers)

    for r in (solve.router, sweep.router, simulate.router, optimize.router, live.router, examples.router,
              meta.router):
        app.include_router(r)

    assets = Path(fastapi_offline.__file__).parent / "static"  # Swagger UI 5: renders OpenAPI 3.1 (4.x did not)
    app.mount("/docs-assets", StaticFiles(directory=assets), name="docs-assets")

    @app.get("/docs", include_in_schema=False)
    async def docs() -> HTMLResponse:
        return get_swagger_ui_html(openapi_url="/openapi.json", title="cmech API",
                                   swagger_js_url="/docs-assets/swagger-ui-bundle.js",
                                   swagger_css_url="/docs-assets/swagger-ui.css",
                                   swagger_favicon_url="/docs-assets/favicon.png")

    folder = web_dir or _folder("web")
    if folder.is_dir():
        app.router.routes.append(_WebMount("/", app=StaticFiles(directory=folder, html=True), name="web"))
    return app
