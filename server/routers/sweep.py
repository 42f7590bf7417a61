"""POST /api/sweep: one NDJSON line per load step, streamed while the sweep runs."""

from __future__ import annotations

import json
from collections.abc import AsyncIterator
from typing import Any

from fastapi import APIRouter, Request
from fastapi.responses import Response, StreamingResponse

from solver import SpecError

from .._common import first_event, run_job, session_of
from .._jobs import Event, frame_line
from .._limits import estimate_work
from .._models import SweepRequest, error_responses
from .._pool import Abandoned, JobFailed

router = APIRouter(prefix="/api", tags=["sweep"])


def _line(obj: dict[str, Any]) -> bytes:
    return (json.dumps(obj, allow_nan=False) + "\n").encode()


def _error_line(message: str) -> bytes:
    return _line({"type": "error", "detail": [{"field": "", "message": message}]})


@router.post("/sweep", responses={200: {"content": {"application/x-ndjson": {}},
                                        "description": 'NDJSON: {"type": "frame", ...} lines, then one '
                                                       '{"type": "done", ...} (or {"type": "error", ...})'},
                                  **error_responses(400, 413, 422, 500, 503)})
async def sweep_stream(body: SweepRequest, request: Request) -> Response:
    """Stream ``{"type": "frame", ...}`` lines, then ``{"type": "done", ...}``.

    Arc-length sweeps, and sweeps whose frames add up to heavy work, run in a worker process (stopped when the
    client goes away or the sweep overruns ``sweep_seconds``); others run frame by frame in threads, checking
    between frames whether the client is still there.
    """
    limits = request.app.state.limits
    session = session_of(request)
    heavy = body.arclength or estimate_work(body.spec, frames=body.steps) >= limits.heavy_work
    events = run_job(request, "sweep", body, limits, heavy=heavy, key=session,
                     seconds=limits.sweep_seconds + 2 * limits.solve_seconds)
    started = await first_event(events, "sweep")  # ("start", None): planned (invalid input has raised)
    if isinstance(started, Response):
        return started
    scene = request.app.state.scene

    async def lines() -> AsyncIterator[bytes]:
        shown: list[Any] = []
        event: Event
        try:
            async for event in events:
                kind = event[0]
                if kind == "frame":
                    yield frame_line(event[1], event[2])
                    if scene is not None:
                        shown.append(event[3] if event[3] is not None else event[2])
                else:
                    yield _line(event[1])
                    if kind == "done" and scene is not None:
                        scene.show_frames(shown, session)
                if await request.is_disconnected():
                    return
        except Abandoned:
            return
        except (SpecError, JobFailed) as exc:
            yield _error_line(str(exc))
        finally:
            await events.aclose()

    return StreamingResponse(lines(), media_type="application/x-ndjson")
