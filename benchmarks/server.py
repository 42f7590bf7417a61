"""Server benchmark (issue 3, section 5): live-drag round trip and first page load.

Live drag: a WebSocket client sends the six-bar with J2 moved a little each time
(a new geometry per message, as when dragging a joint: the GCM tables and shooting
problems are rebuilt) or with a new force at J2 (the cached model is reused), and
waits for the result frame.
Page load: headless Chromium (Debian's) loads the editor until its first solve is drawn.
"""

from __future__ import annotations

import json
import statistics
import sys
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parent.parent
sys.path.insert(0, str(ROOT / "tests"))

from fastapi.testclient import TestClient  # noqa: E402
from specs import sixbar  # noqa: E402

from server import create_app  # noqa: E402

CHROMIUM = Path("/usr/bin/chromium")


def live_drag(repeats: int = 60, what: str = "joint") -> dict:
    """Round trips of edits: ``what = "joint"`` moves J2 to a new place every message (a new geometry:
    the tables are rebuilt), ``"force"`` changes the load at J2 (the cached model is reused)."""
    spec = sixbar(Fy=1.0, tol=1e-8)
    times = []
    with TestClient(create_app()) as client, client.websocket_connect("/api/live") as ws:
        for k in range(repeats + 5):
            if what == "joint":
                spec["joints"][1]["x"] = -0.5889 + 1e-4 * k  # never the same place twice
            else:
                spec["loads"][0]["Fy"] = 1.0 + 0.01 * k
            spec["links"][0].pop("length", None)
            t0 = time.perf_counter()
            ws.send_text(json.dumps({"id": k, "spec": spec}))
            msg = json.loads(ws.receive_text())
            if k >= 5:  # the first few warm the kernel and the caches
                times.append(time.perf_counter() - t0)
            assert msg["id"] == k and msg["result"]["status"] == "converged"
    label = "a joint (new geometry each time)" if what == "joint" else "a force (same geometry)"
    return {"scene": f"live drag round trip, six-bar, dragging {label}",
            "median_ms": statistics.median(times) * 1e3, "p90_ms": sorted(times)[int(0.9 * len(times))] * 1e3}


def page_load() -> dict | None:
    if not CHROMIUM.exists():
        return None
    import socket
    import subprocess

    from playwright.sync_api import sync_playwright

    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        port = s.getsockname()[1]
    proc = subprocess.Popen([str(Path(sys.executable).with_name("cmech")), "serve", "--port", str(port), "--no-viser"],
                            stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
    try:
        with sync_playwright() as p:
            browser = p.chromium.launch(executable_path=str(CHROMIUM), args=[
                "--no-sandbox", "--disable-background-networking", "--enable-unsafe-swiftshader"])
            page = browser.new_page()
            for _ in range(100):
                try:
                    page.goto(f"http://127.0.0.1:{port}/", timeout=2000)
                    break
                except Exception:
                    time.sleep(0.1)
            loads = []
            for _ in range(5):
                t0 = time.perf_counter()
                page.goto(f"http://127.0.0.1:{port}/")
                page.wait_for_function("window.cmech && window.cmech.result && window.cmech.result()", timeout=10000)
                loads.append(time.perf_counter() - t0)
            browser.close()
    finally:
        proc.terminate()
        proc.wait(timeout=10)
    return {"scene": "page load to first drawn solve (headless chromium)", "median_ms": statistics.median(loads) * 1e3}


def run(repeats: int = 60) -> list[dict]:
    rows = [live_drag(repeats, "joint"), live_drag(repeats, "force")]
    pl = page_load()
    if pl:
        rows.append(pl)
    return rows


def format_rows(rows: list[dict]) -> str:
    out = ["| scene | median ms | p90 ms |", "|---|---|---|"]
    for r in rows:
        out.append(f"| {r['scene']} | {r['median_ms']:.1f} | {r.get('p90_ms', float('nan')):.1f} |")
    return "\n".join(out)
