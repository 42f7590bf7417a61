"""Shared pieces of the routers: spec checks, error responses, running solves off the loop."""

from __future__ import annotations

import json
from collections.abc import Callable
from typing import Any, TypeVar

import anyio
from fastapi import HTTPException, Request
from fastapi.responses import JSONResponse, Response

from solver import Result, Spec, SpecError, load_spec, solve

from ._limits import Limits

T = TypeVar("T")


def error_response(exc: SpecError, status: int = 422) -> JSONResponse:
    return JSONResponse(status_code=status, content={"detail": exc.to_list()})


def check_spec(spec: Spec | dict[str, Any], limits: Limits) -> Spec:
    """Validate a spec (cross references included) and apply the server's size and time limits.

    Raises
    ------
    SpecError
    """
    spec = load_spec(spec)
    problems = []
    for name, count, most in (("joints", len(spec.joints), limits.max_joints),
                              ("links", len(spec.links), limits.max_links),
                              ("loads", len(spec.loads), limits.max_loads)):
        if count > most:
            problems.append((name, f"this server solves at most {most} {name}; the spec has {count}"))
    if problems:
        raise SpecError(problems)
    budget = limits.solve_seconds
    if spec.solver.time_limit is None or spec.solver.time_limit > budget:
        spec = spec.model_copy(update={"solver": spec.solver.model_copy(update={"time_limit": budget})})
    return spec


def solved(spec: Spec) -> Result:
    """``solve(spec)`` with the fields along the links computed too (call it in a worker thread: they are
    otherwise computed on first use, which would be while serializing, on the event loop)."""
    return solve(spec).compute_link_fields()


def with_result(head: dict[str, Any], result: Result) -> str:
    """JSON text of ``head`` (a non-empty dict) with ``"result"`` added: the result's own JSON spliced
    in, not parsed and dumped again (that round trip costs more than the solve for a drag)."""
    text = json.dumps(head, allow_nan=False)
    return f'{text[:-1]}, "result": {result.model_dump_json()}}}'


def result_response(result: Result) -> Response:
    """JSON of a result (non-finite floats become null)."""
    return Response(content=result.model_dump_json(), media_type="application/json")


async def off_loop(request: Request, fn: Callable[..., T], *args: Any) -> T:
    """Run ``fn(*args)`` in a worker thread, limited to ``limits.workers`` at once."""
    limiter: anyio.CapacityLimiter = request.app.state.limiter
    return await anyio.to_thread.run_sync(fn, *args, limiter=limiter)


def not_found(what: str) -> HTTPException:
    return HTTPException(status_code=404, detail=[{"field": "", "message": what}])
