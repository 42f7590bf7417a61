"""WS /api/live: drag-to-solve. A newer edit supersedes a pending one."""

from __future__ import annotations

import asyncio
import json
import math
from typing import Any

import anyio
from fastapi import APIRouter, WebSocket, WebSocketDisconnect

from solver import SpecError

from .._common import check_spec, solved, with_result

router = APIRouter(prefix="/api", tags=["live"])


async def _answer(ws: WebSocket, msg: Any) -> str:
    """The JSON text answering one message."""
    app = ws.app
    if not isinstance(msg, dict) or "spec" not in msg:
        return json.dumps({"id": None, "error": [{"field": "", "message": 'send {"id": n, "spec": {...}}'}]})
    mid = msg.get("id")
    if not isinstance(mid, int | str | None) and not (isinstance(mid, float) and math.isfinite(mid)):
        mid = None  # ids are echoed: strings and finite numbers (JSON has no NaN)
    try:
        spec = check_spec(msg["spec"], app.state.limits)
        result = await anyio.to_thread.run_sync(solved, spec, limiter=app.state.limiter)
    except SpecError as exc:
        return json.dumps({"id": mid, "error": exc.to_list()})
    if app.state.scene is not None:
        app.state.scene.show_soon(result, [ld.model_dump() for ld in spec.loads])  # (off the request path)
    return with_result({"id": mid}, result)


@router.websocket("/live")
async def live(ws: WebSocket) -> None:
    """Receive ``{"id", "spec"}`` messages; answer the newest with ``{"id", "result"}`` or ``{"id", "error"}``."""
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
