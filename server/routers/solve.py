"""POST /api/solve and /api/tables."""

from __future__ import annotations

from contextlib import aclosing
from typing import Any

from fastapi import APIRouter, Request
from fastapi.responses import JSONResponse, Response

from solver import Result, Spec, SpecError

from .._common import error_response, failure_response, run_job, session_of, solve_for
from .._limits import estimate_work
from .._models import error_responses
from .._pool import JobFailed

router = APIRouter(prefix="/api", tags=["solve"])

ERRORS = error_responses(400, 413, 422, 500, 503)


@router.post("/solve", response_model=Result, responses=ERRORS)
async def solve_spec(spec: Spec, request: Request) -> Response:
    """Solve a mechanism; a solve that does not converge is a 200 result with ``status: failed``."""
    try:
        text = await solve_for(request, spec)
    except SpecError as exc:
        return error_response(exc)
    except JobFailed as exc:
        return failure_response(exc)
    return Response(content=text, media_type="application/json")


@router.post("/tables", responses=ERRORS)
async def tables(spec: Spec, request: Request) -> Response:
    """The GCM constraint table: text in the thesis' notation plus the equations as data."""
    limits = request.app.state.limits
    data: dict[str, Any] = {}
    try:
        async with aclosing(run_job(request, "tables", spec, limits, heavy=estimate_work(spec) >= limits.heavy_work,
                                    seconds=limits.solve_seconds, key=session_of(request))) as events:
            async for event in events:
                data = event[1]
    except SpecError as exc:
        return error_response(exc)
    except JobFailed as exc:
        return failure_response(exc)
    return JSONResponse(data)
