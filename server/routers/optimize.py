"""POST /api/optimize: a design optimization streamed as NDJSON, one line per optimizer iteration as it is made,
then the result."""

from __future__ import annotations

import json
from collections.abc import AsyncIterator
from typing import Any

from fastapi import APIRouter, Request
from fastapi.responses import Response, StreamingResponse

from solver import Spec, SpecError

from .._common import first_event, run_job, session_of
from .._models import error_responses
from .._pool import Abandoned, JobFailed

router = APIRouter(prefix="/api", tags=["optimize"])

STREAM = ('NDJSON: one line per optimizer iteration as it is made, `{"type": "iteration", "iteration", "objective", '
          '"violation", "x", "solves", "time"}` (`objective` the quantity in spec units, `violation` the largest '
          "constraint violation relative to its bound, `x` the variables' values, `time` s since the start); then one "
          'last line `{"type": "result", "status", "message", "variables", "objective", "constraints", "iterations", '
          '"solves", "gradients", "time", "starts", "spec", "history", "start", "optimum"}` (`spec` the request\'s '
          "spec with the optimum's values, `start` and `optimum` the two solves' results as `POST /api/solve` "
          'answers them), or `{"type": "error", "detail": [{"field", "message"}]}` when the run ends without a '
          "result (a solver process that failed, the server's time limit).")

TIME_LIMIT_HEADER = "X-Cmech-Time-Limit"


def _error_line(message: str) -> bytes:
    return (json.dumps({"type": "error", "detail": [{"field": "", "message": message}]}) + "\n").encode()


@router.post("/optimize", responses={
    200: {"content": {"application/x-ndjson": {}}, "description": STREAM,
          "headers": {TIME_LIMIT_HEADER: {"description": "the run's time limit (s): the design's `time_limit`, at "
                                          "most the server's", "schema": {"type": "string"}}}},
    **error_responses(400, 413, 422, 500, 503)})
async def optimize_stream(spec: Spec, request: Request) -> Response:
    """Optimize a static spec's `design` block (variables by spec path with bounds, an objective and constraints
    on result quantities), streaming each optimizer iteration as it is made, then the result.

    The spec is checked before anything is sent: no `design` block (naming `design`), an unknown quantity
    (naming `design.objective.quantity` or `design.constraints[k].quantity`), a variable path that is not a
    number of the spec or whose value is outside its bounds (`design.variables[k]`), a start that does not
    solve, or a spec beyond the server's limits, is a 422. The design's `time_limit` is bounded by the server's
    sweep time limit (null gets that limit; the `X-Cmech-Time-Limit` header says the one in force, and a run
    stopped by it says so in its message). The run takes a worker process, stopped when the client disconnects.
    The session's 3D view shows the optimum.
    """
    limits = request.app.state.limits
    session = session_of(request)
    scene = request.app.state.scene
    events = run_job(request, "optimize", spec, limits, scene is not None, heavy=True, key=session,
                     seconds=limits.sweep_seconds + 2 * limits.solve_seconds)
    first = await first_event(events, "optimization")  # ("start", info): the first iteration is done
    if isinstance(first, Response):
        return first
    info: dict[str, Any] = first[1]

    async def lines() -> AsyncIterator[bytes]:
        event: Any
        ended = False
        try:
            async for event in events:
                kind = event[0]
                if kind in ("iteration", "result"):
                    yield event[1]
                if kind == "result":
                    ended = True
                    if scene is not None and event[2] is not None:
                        scene.show_soon(event[2], event[3], session)
                if await request.is_disconnected():
                    return
            if not ended:  # (a job ends with its result: not reached)
                yield _error_line("the optimization ended without a result")
        except Abandoned:
            return
        except SpecError as exc:
            yield (json.dumps({"type": "error", "detail": exc.to_list()}) + "\n").encode()
        except JobFailed as exc:
            yield _error_line(exc.message)
        finally:
            await events.aclose()

    # (no caching, and no buffering by a proxy in front: each iteration goes out as it comes)
    return StreamingResponse(lines(), media_type="application/x-ndjson",
                             headers={"Cache-Control": "no-store", "X-Accel-Buffering": "no",
                                      TIME_LIMIT_HEADER: f"{float(info['time_limit']):g}"})
