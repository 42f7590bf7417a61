"""Helpers of the browser tests (Playwright, sync API): the server, selectors and waits.

``conftest.py`` builds the fixtures from these; test modules import the helpers directly.
"""

from __future__ import annotations

import contextlib
import json
import re
import socket
import subprocess
import sys
import time
import urllib.error
import urllib.request
from pathlib import Path

import pytest

CHROMIUM = Path("/usr/bin/chromium")
CHROMIUM_ARGS = ["--no-sandbox", "--disable-background-networking", "--enable-unsafe-swiftshader"]
ROOT = Path(__file__).resolve().parents[2]
CMECH = Path(sys.executable).with_name("cmech")
TIMEOUT = 15_000  # ms, for one UI step


def free_port() -> int:
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return int(s.getsockname()[1])


def get(url: str) -> bytes:
    with urllib.request.urlopen(url, timeout=5) as resp:
        return bytes(resp.read())


def post_json(url: str, body: dict) -> tuple[int, dict]:
    req = urllib.request.Request(url, data=json.dumps(body).encode(), headers={"Content-Type": "application/json"})
    try:
        with urllib.request.urlopen(req, timeout=30) as resp:
            return resp.status, json.loads(resp.read())
    except urllib.error.HTTPError as exc:
        return exc.code, json.loads(exc.read())


@contextlib.contextmanager
def serve(*extra: str):
    """Run ``cmech serve`` on a free port until the block ends; yields its URL."""
    port = free_port()
    log = open(f"/tmp/cmech-web-test-server-{port}.log", "w")  # noqa: SIM115
    proc = subprocess.Popen(
        [str(CMECH), "serve", "--port", str(port), *extra], cwd=ROOT, stdout=log, stderr=subprocess.STDOUT
    )
    url = f"http://127.0.0.1:{port}"
    try:
        deadline = time.monotonic() + 60  # (a server with viser and its worker processes, on a busy machine)
        while True:
            if proc.poll() is not None:
                pytest.fail(f"cmech serve exited with {proc.returncode}; see {log.name}")
            try:
                get(f"{url}/api/examples")
                break
            except OSError:
                if time.monotonic() > deadline:
                    pytest.fail(f"cmech serve did not answer within 60 s; see {log.name}")
                time.sleep(0.2)
        yield url
    finally:
        proc.terminate()
        try:
            proc.wait(timeout=10)
        except subprocess.TimeoutExpired:
            proc.kill()
        log.close()


def tid(name: str) -> str:
    return f"[data-testid='{name}']"


def wait_current(pg) -> None:
    """Until the shown answer belongs to the current spec and nothing is in flight."""
    pg.wait_for_function("!window.cmech.busy() && window.cmech.resultIsCurrent()", timeout=TIMEOUT)


def open_spec_file(pg, path: Path, spec: dict) -> Path:
    """Write ``spec`` to ``path`` and open it with the editor's file input (as Open does)."""
    path.write_text(json.dumps(spec))
    wait_current(pg)
    pg.set_input_files(tid("file-input"), str(path))
    pg.wait_for_function(f"window.cmech.spec().name === {json.dumps(spec['name'])}", timeout=TIMEOUT)
    return path


def click_world(pg, x: float, y: float, modifiers: list[str] | None = None, **kw) -> None:
    cx, cy = pg.evaluate("([x, y]) => window.cmech.toClient(x, y)", [x, y])
    for key in modifiers or []:
        pg.keyboard.down(key)
    pg.mouse.click(cx, cy, **kw)
    for key in modifiers or []:
        pg.keyboard.up(key)


def number(text: str) -> float:
    return float(re.sub(r"[^0-9eE+\-.]", "", text.replace("−", "-")))


def spec_of(pg) -> dict:
    return pg.evaluate("window.cmech.spec()")
