"""Test plumbing: the app on a real uvicorn server in a background thread, and a headless viser client."""

from __future__ import annotations

import socket
import threading
import time
from typing import Any

import msgspec
import uvicorn
import viser
import zstandard
from websockets.sync.client import ClientConnection, connect


class LiveServer:
    """``app`` served by uvicorn on an ephemeral port of 127.0.0.1 (lifespan on: the worker pool starts)."""

    def __init__(self, app: Any):
        self.app = app
        self.server = uvicorn.Server(uvicorn.Config(app, host="127.0.0.1", port=0, log_level="warning",
                                                    lifespan="on"))
        self.thread = threading.Thread(target=self.server.run, name="uvicorn-test", daemon=True)
        self.port = 0

    def __enter__(self) -> LiveServer:
        self.thread.start()
        deadline = time.monotonic() + 30
        while not self.server.started:
            if time.monotonic() > deadline or not self.thread.is_alive():
                raise RuntimeError("uvicorn did not start")
            time.sleep(0.01)
        self.port = self.server.servers[0].sockets[0].getsockname()[1]
        return self

    def __exit__(self, *exc: Any) -> None:
        self.server.should_exit = True
        self.thread.join(30)

    @property
    def url(self) -> str:
        return f"http://127.0.0.1:{self.port}"

    def wait_pool_ready(self, timeout: float = 60.0) -> Any:
        """The app's worker pool, once all its workers are ready."""
        deadline = time.monotonic() + timeout
        while True:
            pool = self.app.state.pool
            if pool is not None and len(pool.pids()) == pool.total and len(pool._idle) == pool.total:
                return pool
            if time.monotonic() > deadline:
                raise TimeoutError("the worker pool did not get ready")
            time.sleep(0.05)


def raw_post(port: int, path: str, body: bytes) -> socket.socket:
    """Send a POST over a plain socket (closing it later is a client that disconnects mid-request)."""
    sock = socket.create_connection(("127.0.0.1", port))
    head = (f"POST {path} HTTP/1.1\r\nHost: 127.0.0.1\r\nContent-Type: application/json\r\n"
            f"Content-Length: {len(body)}\r\n\r\n").encode()
    sock.sendall(head + body)
    return sock


def alive(pid: int) -> bool:
    """Whether process ``pid`` exists (a zombie counts: it has not been reaped)."""
    try:
        with open(f"/proc/{pid}/stat") as f:
            return f.read().split(")")[-1].split()[0] != "X"
    except (FileNotFoundError, ProcessLookupError):  # (gone; reading /proc while it is reaped gives ESRCH)
        return False


def wait_until(predicate: Any, timeout: float, step: float = 0.02) -> bool:
    deadline = time.monotonic() + timeout
    while time.monotonic() < deadline:
        if predicate():
            return True
        time.sleep(step)
    return bool(predicate())


_CAMERA = msgspec.msgpack.encode({
    "type": "ViewerCameraMessage", "wxyz": [1.0, 0.0, 0.0, 0.0], "position": [0.0, 0.0, 1.0], "fov": 1.0,
    "near": 0.01, "far": 100.0, "image_height": 100, "image_width": 100, "look_at": [0.0, 0.0, 0.0],
    "up_direction": [0.0, 1.0, 0.0]})


class ViserClient:
    """A headless viser client: connects to ``ws://.../<path>`` as the browser client would (viser counts a
    client as connected after its first camera message) and decodes what the server sends it."""

    def __init__(self, port: int, path: str = "/"):
        self.ws: ClientConnection = connect(f"ws://127.0.0.1:{port}{path}",
                                            subprotocols=[f"viser-v{viser.__version__}"])
        self.ws.send(_CAMERA)
        self.messages: list[dict[str, Any]] = []

    def read(self, quiet: float = 0.3) -> list[dict[str, Any]]:
        """Messages received until none arrives for ``quiet`` seconds (all of them so far are kept too)."""
        new: list[dict[str, Any]] = []
        while True:
            try:
                data = self.ws.recv(timeout=quiet)
            except TimeoutError:
                break
            assert isinstance(data, bytes)
            size, packed = int.from_bytes(data[:8], "little"), int.from_bytes(data[8:16], "little")
            inner = zstandard.ZstdDecompressor().decompress(data[16:16 + packed], max_output_size=size)
            new += msgspec.msgpack.decode(inner)["messages"]
        self.messages += new
        return new

    def names(self) -> set[str]:
        """Names of the scene nodes it was sent."""
        return {m["name"] for m in self.messages if isinstance(m.get("name"), str) and m["name"].startswith("/cmech")}

    def sliders(self) -> list[dict[str, Any]]:
        return [m for m in self.messages if m.get("type") == "GuiSliderMessage"]

    def close(self) -> None:
        self.ws.close()
