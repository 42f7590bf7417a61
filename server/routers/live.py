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
        app.state.scene.show(result, [ld.model_dump() for ld in spec.loads])
    return with_result({"id": mid}, result)


@router.websocket("/live")
async def live(ws: WebSocket) -> None:
    """Receive ``{"id", "spec"}`` messages; answer the newest with ``{"id", "result"}`` or ``{"id", "error"}``."""
    await ws.accept()
    limit = ws.app.state.limits.max_body_bytes
    latest: list[Any] = []
    wake = asyncio.Event()

    async def receive() -> None:
        while True:
            text = await ws.receive_text()
            if len(text) > limit:
                await ws.send_json({"id": None, "error": [{"field": "", "message": f"message over {limit} bytes"}]})
                continue
            try:
                msg = json.loads(text)
            except json.JSONDecodeError:
                await ws.send_json({"id": None, "error": [{"field": "", "message": "not valid JSON"}]})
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
