"""POST /api/sweep: one NDJSON line per load step, streamed while the sweep runs."""

from __future__ import annotations

import json
import time
from collections.abc import AsyncIterator
from typing import Annotated, Any, Literal

from fastapi import APIRouter, Request
from fastapi.responses import Response, StreamingResponse
from pydantic import BaseModel, ConfigDict, Field

from solver import Result, Spec, SpecError, SweepResult, arclength_sweep, iter_sweep, plan_sweep, sweep_table

from .._common import check_spec, error_response, off_loop, with_result

router = APIRouter(prefix="/api", tags=["sweep"])


class SweepRequest(BaseModel):
    """A sweep of one load value of ``spec``."""

    model_config = ConfigDict(extra="forbid", allow_inf_nan=False)
    spec: Spec
    load: int | None = None
    joint: str | None = None
    field: Literal["Fx", "Fy", "M", "dx", "dy", "rotation"]
    start: float = 0.0
    stop: float
    steps: Annotated[int, Field(ge=2, le=5000)] = 50
    arclength: bool = False


def _line(obj: dict[str, Any]) -> bytes:
    return (json.dumps(obj, allow_nan=False) + "\n").encode()


def _frame_line(index: int, total: int, value: float, frame: Result) -> bytes:
    return (with_result({"type": "frame", "index": index, "total": total, "value": value}, frame) + "\n").encode()


def _done(joint: str, field: str, values: list[float], columns: list[str], table: Any, elapsed: float,
          **extra: Any) -> bytes:
    return _line({"type": "done", "joint": joint, "field": field, "values": values, "columns": columns,
                  "table": [[float(x) if x == x else None for x in row] for row in table], "elapsed": elapsed,
                  **extra})


def _with_fields(res: SweepResult) -> SweepResult:
    """The fields along the links of every frame computed (in the worker thread, not while streaming)."""
    for fr in res.frames:
        fr.compute_link_fields()
    return res


async def _replay(res: SweepResult) -> AsyncIterator[bytes]:
    for k, (value, fr) in enumerate(zip(res.values, res.frames, strict=True)):
        yield _frame_line(k, len(res.frames), float(value), fr)
    yield _done(res.joint, res.load_field, res.values.tolist(), res.columns, res.table, res.elapsed,
                turning_points=res.turning_points, message=res.message)


@router.post("/sweep", responses={200: {"content": {"application/x-ndjson": {}}}, 422: {"description": "invalid"}})
async def sweep_stream(body: SweepRequest, request: Request) -> Response:
    """Stream ``{"type": "frame", ...}`` lines, then ``{"type": "done", ...}``."""
    limits = request.app.state.limits
    try:
        if body.steps > limits.max_sweep_steps:
            raise SpecError([("steps", f"this server sweeps at most {limits.max_sweep_steps} steps")])
        spec = check_spec(body.spec, limits)
        if body.arclength:
            traced = await off_loop(request, lambda: _with_fields(arclength_sweep(
                spec, field=body.field, stop=body.stop, steps=body.steps, start=body.start, load=body.load,
                joint=body.joint, max_steps=limits.max_sweep_steps)))
            return StreamingResponse(_replay(traced), media_type="application/x-ndjson")
        plan = await off_loop(request, lambda: plan_sweep(spec, field=body.field, stop=body.stop, steps=body.steps,
                                                          start=body.start, load=body.load, joint=body.joint))
    except SpecError as exc:
        return error_response(exc)

    async def frames() -> AsyncIterator[bytes]:
        t0 = time.perf_counter()
        it = iter_sweep(plan)
        done: list[Result] = []
        for k, value in enumerate(plan.values):
            if await request.is_disconnected():
                return
            if time.perf_counter() - t0 > limits.sweep_seconds:
                yield _line({"type": "error", "detail": [{"field": "steps", "message":
                             f"sweep stopped after {limits.sweep_seconds:g} s at step {k}"}]})
                return
            fr = await off_loop(request, lambda: next(it).compute_link_fields())
            done.append(fr)
            yield _frame_line(k, len(plan.values), float(value), fr)
        columns, table = sweep_table(plan.spec, done)
        scene = request.app.state.scene
        if scene is not None:
            scene.show_frames(done)
        yield _done(plan.joint, plan.load_field, plan.values.tolist(), columns, table, time.perf_counter() - t0)

    return StreamingResponse(frames(), media_type="application/x-ndjson")
