"""Server benchmark (issue 3, section 5; issue 10, section 2): live-drag round trip, the server under load, and
first page load.

Live drag: a WebSocket client sends the six-bar with J2 moved a little each time
(a new geometry per message, as when dragging a joint: the GCM tables and shooting
problems are rebuilt) or with a new force at J2 (the cached model is reused), and
waits for the result frame.
Under load: ``cmech serve`` (without viser) in its own process, and 20 clients in this one for 10 s: 12 drag the
six-bar live (one edit in flight each, at most 30 edits/s, as the editor's LiveClient at a pointer's pace; half
move a joint, half a force), 4 post solves of ten examples, 2 stream 20-step sweeps of the six-bar and 2 post a
78-link ladder (heavy work). Reported: the live edits' round trip (median, p90, p99), the other requests' counts,
and any error (every answer is checked).
Page load: headless Chromium (Debian's) loads the editor until its first solve is drawn.
Simulation stream: ``POST /api/simulate?timing=true`` of the thesis' slider-crank (Ex. II.1, 301 frames) against
``cmech serve`` in its own process: each frame's latency from being computed in the worker process (its
``computed_at`` stamp) to being read by this client (the issue's target: 50 ms), and the frames a second.
Alone: ``python -m benchmarks.server simulate``, or ``python -m benchmarks.server load 60`` (the issue's 60 s
under load), from the source tree.
"""

from __future__ import annotations

import asyncio
import json
import os
import random
import socket
import statistics
import subprocess
import sys
import time
from pathlib import Path
from typing import Any

ROOT = Path(__file__).resolve().parent.parent
sys.path.insert(0, str(ROOT / "tests"))

from fastapi.testclient import TestClient  # noqa: E402
from specs import ladder_spec, sixbar  # noqa: E402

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


_SERVE = """
import sys
import uvicorn
from solver import warm_up
from server import create_app
try:
    from server.cli import UVICORN
except ImportError:
    UVICORN = {}
warm_up()
uvicorn.run(create_app(), host="127.0.0.1", port=int(sys.argv[1]), log_level="warning", **UVICORN)
"""


def _free_port() -> int:
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return int(s.getsockname()[1])


def start_server(env: dict[str, str] | None = None, cwd: Path = ROOT,
                 timeout: float = 120.0) -> tuple[subprocess.Popen, str]:
    """The API (no viser) in a process of its own (``server`` imported from ``cwd``), once it answers and its
    worker processes are ready."""
    import httpx

    port = _free_port()
    proc = subprocess.Popen([sys.executable, "-c", _SERVE, str(port)], cwd=cwd, env={**os.environ, **(env or {})})
    url = f"http://127.0.0.1:{port}"
    deadline = time.monotonic() + timeout
    while True:
        try:
            health = httpx.get(f"{url}/api/health", timeout=2).json()
            workers = health.get("processes", {"ready": 0, "size": 0})
            if workers["ready"] >= workers["size"] + workers.get("lanes", 0):
                return proc, url
        except httpx.HTTPError:
            pass
        if proc.poll() is not None or time.monotonic() > deadline:
            proc.kill()
            raise RuntimeError("the server did not start")
        time.sleep(0.1)


LOAD_EXAMPLES = ["ch5_ex2_sixbar", "ch5_gripper", "ch5_crimper", "bistable_arch", "ch2_ex2_parallel", "follower_loads",
                 "ch5_grasper_link_2term", "heavy_column_greenhill", "ch2_ex1_slider", "ch2_table2_3_cantilever"]
"""The examples the solving clients post (the thesis' mechanisms; a fixed list, so the load does not change when
examples are added)."""


def _pct(values: list[float], q: float) -> float:
    return sorted(values)[min(len(values) - 1, int(q * len(values)))] if values else float("nan")


async def _load(url: str, seconds: float, live: int, solvers: int, sweepers: int, heavy: int) -> dict[str, Any]:
    import httpx
    import websockets

    examples = [json.loads((ROOT / "examples" / f"{name}.json").read_text()) for name in LOAD_EXAMPLES]
    big = ladder_spec(26)
    stats: dict[str, Any] = {"live": [], "solve": [], "sweep": [], "heavy": [], "errors": []}
    stop = time.perf_counter() + seconds

    async def dragger(k: int) -> None:
        spec = sixbar(Fy=1.0, tol=1e-8)
        spec["links"][0].pop("length", None)
        async with websockets.connect(url.replace("http", "ws") + "/api/live", max_size=None) as ws:
            n = 0
            while time.perf_counter() < stop:
                if k % 2:
                    spec["joints"][1]["x"] = -0.5889 + 1e-4 * (n % 200)
                else:
                    spec["loads"][0]["Fy"] = 1.0 + 0.01 * (n % 100)
                t0 = time.perf_counter()
                await ws.send(json.dumps({"id": n, "spec": spec}))
                msg = json.loads(await ws.recv())
                took = time.perf_counter() - t0
                if msg.get("id") != n or msg.get("result", {}).get("status") != "converged":
                    stats["errors"].append(f"live: {str(msg)[:200]}")
                elif n >= 3:  # (the first edits warm this connection's caches)
                    stats["live"].append(took)
                n += 1
                await asyncio.sleep(max(0.0, 1 / 30 - took))

    async def poster(kind: str, pause: float) -> None:
        rng = random.Random(kind)
        async with httpx.AsyncClient(base_url=url, timeout=60) as c:
            while time.perf_counter() < stop:
                t0 = time.perf_counter()
                if kind == "sweep":
                    body = {"spec": sixbar(Fy=0.0, tol=1e-8), "field": "Fy", "stop": rng.uniform(0.5, 1.5), "steps": 20}
                    async with c.stream("POST", "/api/sweep", json=body) as r:
                        lines = [json.loads(x) async for x in r.aiter_lines() if x]
                    ok = r.status_code == 200 and len(lines) == 21 and lines[-1]["type"] == "done"
                else:
                    spec = big if kind == "heavy" else rng.choice(examples)
                    r = await c.post("/api/solve", json=spec)
                    ok = r.status_code == 200 and r.json()["status"] in ("converged", "failed")
                if ok:
                    stats[kind].append(time.perf_counter() - t0)
                else:
                    stats["errors"].append(f"{kind}: {r.status_code}")
                await asyncio.sleep(pause)

    tasks = [dragger(k) for k in range(live)]
    tasks += [poster("solve", 0.2) for _ in range(solvers)] + [poster("sweep", 0.5) for _ in range(sweepers)]
    tasks += [poster("heavy", 0.5) for _ in range(heavy)]
    results = await asyncio.gather(*tasks, return_exceptions=True)
    stats["errors"] += [f"client: {r!r}" for r in results if isinstance(r, BaseException)]
    return stats


def under_load(seconds: float = 10.0, live: int = 12, solvers: int = 4, sweepers: int = 2, heavy: int = 2,
               url: str | None = None) -> dict[str, Any]:
    """The live edits' round trip under ``live + solvers + sweepers + heavy`` clients for ``seconds`` (a server
    of this tree started for it unless ``url`` is given)."""
    proc = None
    if url is None:
        proc, url = start_server()
    try:
        stats = asyncio.run(_load(url, seconds, live, solvers, sweepers, heavy))
    finally:
        if proc is not None:
            proc.terminate()
            proc.wait(30)
    times = stats["live"]
    clients = live + solvers + sweepers + heavy
    return {"scene": f"live edit round trip, six-bar, under {clients} clients ({live} live at <= 30/s, {solvers} "
                     f"solve, {sweepers} sweep, {heavy} heavy 78-link) for {seconds:g} s",
            "median_ms": statistics.median(times) * 1e3 if times else float("nan"),
            "p90_ms": _pct(times, 0.9) * 1e3, "p99_ms": _pct(times, 0.99) * 1e3, "live_edits": len(times),
            "requests": {k: len(stats[k]) for k in ("solve", "sweep", "heavy")},
            "p99_ms_by_kind": {k: _pct(stats[k], 0.99) * 1e3 for k in ("solve", "sweep", "heavy")},
            "errors": len(stats["errors"]), "error_samples": stats["errors"][:5]}


SIMULATE_EXAMPLE = "ch4_ex4_slider_crank"


def simulate_stream(runs: int = 5, url: str | None = None) -> dict[str, Any]:
    """Frame latency (computed in the worker -> read here) and frames per second of ``POST /api/simulate`` for
    the slider-crank, over ``runs`` runs after one that warms up (a server of this tree started for it unless
    ``url`` is given)."""
    import httpx

    spec = json.loads((ROOT / "examples" / f"{SIMULATE_EXAMPLE}.json").read_text())
    proc = None
    if url is None:
        proc, url = start_server()
    latency: list[float] = []
    rates: list[float] = []
    firsts: list[float] = []
    frames = 0
    try:
        with httpx.Client(base_url=url, timeout=120) as c:
            for k in range(runs + 1):
                lat: list[float] = []
                t0 = time.perf_counter()
                first = last = 0.0
                with c.stream("POST", "/api/simulate", params={"timing": "true"}, json=spec) as r:
                    if r.status_code != 200:
                        raise RuntimeError(f"POST /api/simulate: {r.status_code} {r.read()[:300]!r}")
                    for line in r.iter_lines():
                        received = time.time()
                        data = json.loads(line)
                        if "status" in data:
                            if data["status"] != "completed":
                                raise RuntimeError(f"the simulation failed: {data['message']}")
                            continue
                        lat.append(received - data["computed_at"])
                        last = time.perf_counter() - t0
                        first = first or last
                if k:  # (the first run warms the worker)
                    latency += lat
                    rates.append((len(lat) - 1) / max(last - first, 1e-9))
                    firsts.append(first)
                    frames = len(lat)
    finally:
        if proc is not None:
            proc.terminate()
            proc.wait(30)
    ms = [x * 1e3 for x in latency]
    return {"scene": f"simulate stream, {SIMULATE_EXAMPLE} ({frames} frames, {runs} runs): frame computed in the "
                     "worker -> read by the client",
            "median_ms": statistics.median(ms), "p90_ms": _pct(ms, 0.9), "p99_ms": _pct(ms, 0.99), "max_ms": max(ms),
            "frames_per_s": statistics.median(rates), "first_frame_ms": statistics.median(firsts) * 1e3}


def run(repeats: int = 60) -> list[dict]:
    rows = [live_drag(repeats, "joint"), live_drag(repeats, "force"), under_load(), simulate_stream()]
    pl = page_load()
    if pl:
        rows.append(pl)
    return rows


def format_rows(rows: list[dict]) -> str:
    out = ["| scene | median ms | p90 ms | p99 ms |", "|---|---|---|---|"]
    for r in rows:
        out.append(f"| {r['scene']} | {r['median_ms']:.1f} | {r.get('p90_ms', float('nan')):.1f} | "
                   f"{r.get('p99_ms', float('nan')):.1f} |")
    for r in rows:
        if "frames_per_s" in r:
            out.append(f"\nsimulate stream: {r['frames_per_s']:.0f} frames/s, first frame after "
                       f"{r['first_frame_ms']:.0f} ms, latency max {r['max_ms']:.1f} ms (target 50 ms)")
        if "requests" in r:
            out.append(f"\nunder load: {r['live_edits']} live edits, requests {r['requests']}, p99 ms "
                       f"{ {k: round(v) for k, v in r['p99_ms_by_kind'].items()} }, errors {r['errors']} "
                       f"{r['error_samples'] or ''}")
    return "\n".join(out)


if __name__ == "__main__":  # python -m benchmarks.server [simulate | load [seconds]]
    args = sys.argv[1:]
    if args[:1] == ["simulate"]:
        chosen = [simulate_stream()]
    elif args[:1] == ["load"]:
        chosen = [under_load(float(args[1]) if len(args) > 1 else 60.0)]
    else:
        chosen = run()
    print(format_rows(chosen))
