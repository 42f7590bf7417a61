"""WS /api/live: drag-to-solve. A newer edit supersedes a pending one."""

from __future__ import annotations

import asyncio
import json
import math
from typing import Any

from fastapi import APIRouter, WebSocket, WebSocketDisconnect

from solver import SpecError

from .._common import solve_for, with_result
from .._pool import JobFailed

router = APIRouter(prefix="/api", tags=["live"])


def _error(mid: Any, problems: list[dict[str, str]]) -> str:
    return json.dumps({"id": mid, "error": problems})


async def _answer(ws: WebSocket, msg: Any) -> str:
    """The JSON text answering one message."""
    if not isinstance(msg, dict) or "spec" not in msg:
        return _error(None, [{"field": "", "message": 'send {"id": n, "spec": {...}}'}])
    mid = msg.get("id")
    if not isinstance(mid, int | str | None) and not (isinstance(mid, float) and math.isfinite(mid)):
        mid = None  # ids are echoed: strings and finite numbers (JSON has no NaN)
    try:
        text = await solve_for(ws, msg["spec"], urgent=True)
    except SpecError as exc:
        return _error(mid, exc.to_list())
    except JobFailed as exc:
        return _error(mid, [{"field": "", "message": exc.message}])
    return with_result({"id": mid}, text)


@router.websocket("/live")
async def live(ws: WebSocket) -> None:
    """Receive ``{"id", "spec"}`` messages; answer the newest with ``{"id", "result"}`` or ``{"id", "error"}``.

    Edits run in worker processes: a light one goes before other waiting work, to a worker kept for live edits
    where there is one (:mod:`server._pool`); a worker is stopped when its client disconnects (the receiving loop
    sees it and cancels the work)."""
    await ws.accept()
    limit = ws.app.state.limits.max_body_bytes
    latest: list[Any] = []
    wake = asyncio.Event()

    async def refuse(message: str) -> None:
        await ws.send_json({"id": None, "error": [{"field": "", "message": message}]})

    async def receive() -> None:
        while True:
            frame = await ws.receive()
            if frame["type"] == "websocket.disconnect":
                raise WebSocketDisconnect(frame.get("code", 1000))
            text = frame.get("text")
            if text is None:  # a binary frame: answered, and the connection kept
                await refuse('send text frames of JSON: {"id": n, "spec": {...}}')
                continue
            if len(text) > limit:
                await refuse(f"message over {limit} bytes")
                continue
            try:
                msg = json.loads(text)
            except (ValueError, RecursionError) as exc:  # invalid JSON, a 5000-digit number, deep nesting
                why = "nested too deeply" if isinstance(exc, RecursionError) else (
                    "not valid JSON" if isinstance(exc, json.JSONDecodeError) else f"not usable JSON: {exc}")
                await refuse(why)
                continue
            latest[:] = [msg]  # supersedes anything not yet started
            wake.set()

    async def work() -> None:
        while True:
            await wake.wait()
            wake.clear()
            if not latest:
                continue
            msg = latest.pop()
            await ws.send_text(await _answer(ws, msg))

    worker = asyncio.create_task(work())
    try:
        await receive()
    except WebSocketDisconnect:
        pass
    finally:
        worker.cancel()
        await asyncio.gather(worker, return_exceptions=True)
