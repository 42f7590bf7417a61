"""POST /api/solve and /api/tables."""

from __future__ import annotations

from typing import Any

from fastapi import APIRouter, Request
from fastapi.responses import JSONResponse, Response

from solver import Result, Spec, SpecError, build_model, format_table, table_dict

from .._common import check_spec, error_response, off_loop, result_response, solved

router = APIRouter(prefix="/api", tags=["solve"])

ERRORS: dict[int | str, dict[str, Any]] = {422: {"description": "invalid spec: [{field, message}]"}}


@router.post("/solve", response_model=Result, responses=ERRORS)
async def solve_spec(spec: Spec, request: Request) -> Response:
    """Solve a mechanism; a solve that does not converge is a 200 result with ``status: failed``."""
    try:
        checked = check_spec(spec, request.app.state.limits)
        result = await off_loop(request, solved, checked)
    except SpecError as exc:
        return error_response(exc)
    scene = request.app.state.scene
    if scene is not None:
        scene.show_soon(result, [ld.model_dump() for ld in checked.loads])  # (off the request path)
    return result_response(result)


@router.post("/tables", responses=ERRORS)
async def tables(spec: Spec, request: Request) -> Response:
    """The GCM constraint table: text in the thesis' notation plus the equations as data."""
    try:
        checked = check_spec(spec, request.app.state.limits)
        model = await off_loop(request, build_model, checked)
    except SpecError as exc:
        return error_response(exc)
    return JSONResponse({"text": format_table(model), **table_dict(model)})
