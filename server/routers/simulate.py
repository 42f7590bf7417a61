"""POST /api/simulate: a dynamic analysis streamed as NDJSON, one line per frame as it is computed."""

from __future__ import annotations

import json
import time
from collections.abc import AsyncGenerator, AsyncIterator
from contextlib import aclosing
from typing import Any

from fastapi import APIRouter, Query, Request
from fastapi.responses import Response, StreamingResponse

from solver import Spec, SpecError

from .._common import first_event, run_job, session_of
from .._jobs import Event
from .._limits import estimate_work
from .._models import error_responses
from .._pool import Abandoned, JobFailed

router = APIRouter(prefix="/api", tags=["simulate"])

STREAM = ('NDJSON, one line per output frame as it is computed: `{"t", "joints": {id: [x, y]}, "links": {id: '
          '{"x", "y", "psi", "M", "n0", "n1"}}, "reactions": {id: [Fx, Fy, M]}, "energy": {...}, "iterations", '
          '"residual"}` (spec units, time in s, energies in J); then one last line `{"status", "message", "time", '
          '"steps"}`: `status` "completed", or "failed" with the time and the reason in `message` (a step that did '
          "not converge, the time limit, a solver process that failed). Only the last line has `status`.")


def _summary(status: str, message: str, elapsed: float, steps: int) -> bytes:
    return (json.dumps({"status": status, "message": message, "time": elapsed, "steps": steps}) + "\n").encode()


def _steps(spec: Spec) -> int:
    return spec.dynamics.time.steps if spec.dynamics is not None else 1


@router.post("/simulate", responses={200: {"content": {"application/x-ndjson": {}}, "description": STREAM},
                                     **error_responses(400, 413, 422, 500, 503)})
async def simulate_stream(spec: Spec, request: Request,
                          timing: bool = Query(False, description="each frame line also carries `computed_at`, "
                                               "the server's clock (Unix time, s) when the frame was computed: "
                                               "for measuring how soon frames arrive")) -> Response:
    """Simulate a dynamic spec (`"analysis": "dynamic"`), streaming each frame as it is computed.

    The spec is checked before anything is sent: an invalid one (a static spec too, naming `analysis`), or one
    beyond the server's limits (time steps, frames, points along the links: naming `dynamics.time.step` or
    `dynamics.time.output_every`), is a 422. Its `solver.time_limit` is bounded by the server's solve time
    limit (null gets that limit). The simulation runs in a worker process, stopped when the client disconnects.
    The session's 3D view animates the frames as they arrive, with a time slider.
    """
    limits = request.app.state.limits
    session = session_of(request)
    scene = request.app.state.scene
    heavy = estimate_work(spec, frames=_steps(spec)) >= limits.heavy_work
    t0 = time.perf_counter()
    events = run_job(request, "simulate", spec, limits, timing, scene is not None, heavy=heavy, key=session,
                     seconds=2 * limits.solve_seconds)
    first = await first_event(events, "simulation")  # ("start", info): the first frame is computed
    if isinstance(first, Response):
        return first
    started = first[0] == "start"
    anim = scene.start_animation(session, **first[1]) if scene is not None and started else None

    async def all_events() -> AsyncGenerator[Event, None]:
        if not started:  # (a job that ended without a frame: its summary)
            yield first
        async for event in events:
            yield event

    async def lines() -> AsyncIterator[bytes]:
        steps = 0
        ended = False
        event: Any
        try:
            async with aclosing(all_events()) as stream:
                async for event in stream:
                    kind = event[0]
                    if kind == "frame":
                        steps = int(event[3])
                        yield event[1]
                        if anim is not None and event[4] is not None:
                            scene.add_pose(session, anim, event[4])
                    elif kind == "summary":
                        ended = True
                        data = event[1]
                        yield _summary(data["status"], data["message"], float(data["time"]), int(data["steps"]))
                        if anim is not None:
                            scene.end_animation(session, anim, data["status"], data["message"])
                    if await request.is_disconnected():
                        return
        except Abandoned:
            return
        except (SpecError, JobFailed) as exc:
            ended = True
            message = exc.message if isinstance(exc, JobFailed) else str(exc)
            yield _summary("failed", message, time.perf_counter() - t0, steps)
            if anim is not None:
                scene.end_animation(session, anim, "failed", message)
        finally:
            await events.aclose()
            if anim is not None and not ended:
                scene.end_animation(session, anim, "stopped", "the client went away")

    # (no caching, and no buffering by a proxy in front: each frame goes out as it comes)
    return StreamingResponse(lines(), media_type="application/x-ndjson",
                             headers={"Cache-Control": "no-store", "X-Accel-Buffering": "no"})
