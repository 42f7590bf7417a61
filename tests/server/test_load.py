"""A bounded load test: concurrent clients solving, sweeping and dragging live against a real uvicorn server (its
worker processes included) for a few seconds: no errors, every answer valid. The latencies are printed, not
asserted (``cmech bench server`` measures them)."""

import json
import statistics
import threading
import time

import httpx
import pytest
from serving import LiveServer
from specs import EXAMPLES, cantilever, ladder_spec, sixbar
from websockets.sync.client import connect

from server import Limits, create_app
from solver import Result

SECONDS = 8.0
EXAMPLE_NAMES = ["ch5_ex2_sixbar", "ch5_gripper", "ch5_crimper", "bistable_arch", "ch2_ex2_parallel",
                 "follower_loads", "ch5_grasper_link_2term"]


@pytest.fixture(scope="module")
def live():
    with LiveServer(create_app(limits=Limits(processes=2))) as srv:
        srv.wait_pool_ready()
        yield srv


def test_concurrent_clients_get_valid_answers(live):
    examples = [json.loads((EXAMPLES / f"{name}.json").read_text()) for name in EXAMPLE_NAMES]
    stop = time.monotonic() + SECONDS
    times: dict[str, list[float]] = {"live": [], "solve": [], "sweep": [], "heavy": []}
    errors: list[str] = []
    lock = threading.Lock()

    def record(kind: str, took: float, problem: str | None) -> None:
        with lock:
            if problem:
                errors.append(f"{kind}: {problem}")
            else:
                times[kind].append(took)

    def dragger(k: int) -> None:
        spec = sixbar(Fy=1.0, tol=1e-8)
        with connect(f"ws://127.0.0.1:{live.port}/api/live", max_size=None) as ws:
            n = 0
            while time.monotonic() < stop:
                if k % 2:
                    spec["joints"][1]["x"] = -0.5889 + 1e-4 * n
                else:
                    spec["loads"][0]["Fy"] = 1.0 + 0.01 * n
                t0 = time.perf_counter()
                ws.send(json.dumps({"id": n, "spec": spec}))
                msg = json.loads(ws.recv(timeout=60))
                took = time.perf_counter() - t0
                ok = msg.get("id") == n and "result" in msg and msg["result"]["status"] == "converged"
                if ok:
                    Result.model_validate(msg["result"])
                record("live", took, None if ok else str(msg)[:200])
                n += 1

    def poster(kind: str) -> None:
        k = 0
        with httpx.Client(base_url=live.url, timeout=60) as c:
            while time.monotonic() < stop:
                t0 = time.perf_counter()
                if kind == "sweep":
                    body = {"spec": sixbar(Fy=0.0, tol=1e-8), "field": "Fy", "stop": 0.5 + 0.1 * (k % 5), "steps": 12}
                    with c.stream("POST", "/api/sweep", json=body) as r:
                        lines = [json.loads(x) for x in r.iter_lines() if x]
                    problem = None if (r.status_code == 200 and len(lines) == 13 and lines[-1]["type"] == "done"
                                       and all(x["result"]["status"] == "converged" for x in lines[:-1])) \
                        else f"{r.status_code} {str(lines[-1:])[:200]}"
                else:
                    spec = ladder_spec(14) if kind == "heavy" else (examples + [cantilever()])[k % (len(examples) + 1)]
                    r = c.post("/api/solve", json=spec)
                    problem = None
                    if r.status_code != 200:
                        problem = f"{r.status_code} {r.text[:200]}"
                    elif Result.model_validate_json(r.content).status not in ("converged", "failed"):
                        problem = "no status"
                record(kind, time.perf_counter() - t0, problem)
                k += 1

    threads = [threading.Thread(target=dragger, args=(k,)) for k in range(4)]
    threads += [threading.Thread(target=poster, args=(kind,)) for kind in ("solve", "solve", "sweep", "heavy")]
    t0 = time.monotonic()
    for t in threads:
        t.start()
    for t in threads:
        t.join(SECONDS + 60)
    assert not any(t.is_alive() for t in threads), "a client hung"
    assert not errors, errors[:5]
    assert all(times[k] for k in times), {k: len(v) for k, v in times.items()}
    pool = live.app.state.pool
    assert pool.replaced == 0 and len(pool.pids()) == pool.total
    summary = {k: (len(v), round(statistics.median(v) * 1e3, 1), round(sorted(v)[int(0.99 * (len(v) - 1))] * 1e3, 1))
               for k, v in times.items()}
    print(f"\n{time.monotonic() - t0:.1f} s, 8 clients; (count, p50 ms, p99 ms) per kind: {summary}")
