"""Heavy work in worker processes: other clients are not stalled, a client that goes away has its worker stopped
and replaced, and the server's limits hold in the worker (a real uvicorn server on an ephemeral port)."""

import asyncio
import json
import os
import signal
import time

import httpx
import pytest
from serving import LiveServer, alive, raw_post, wait_until
from specs import ladder_spec, sixbar
from websockets.sync.client import connect

from server import Limits, create_app
from server._limits import estimate_work
from server._pool import Abandoned, JobFailed, WorkerPool
from solver import solve


def slow_chain(time_limit: float = 8.0, n: int = 50) -> dict:
    """A chain whose prescribed fine discretization takes seconds per solve (stopped by its time limit)."""
    return {"joints": [{"id": f"J{i}", "x": i / n, "y": 0.0, **({"ground": "fixed"} if i == 0 else {})}
                       for i in range(n + 1)],
            "links": [{"id": f"L{i}", "start": f"J{i}", "end": f"J{i + 1}", "EI": 1.0} for i in range(n)],
            "loads": [{"joint": f"J{n}", "Fy": 20.0}],
            "solver": {"tol": 1e-10, "segments": 4, "steps": 1000, "time_limit": time_limit}}


@pytest.fixture(scope="module")
def live():
    app = create_app(limits=Limits(processes=1, max_body_bytes=500_000))
    with LiveServer(app) as srv:
        srv.wait_pool_ready()
        yield srv


def test_the_size_estimate_sends_big_specs_to_processes():
    limits = Limits()
    assert estimate_work(sixbar()) < limits.heavy_work
    assert estimate_work(ladder_spec(26)) >= limits.heavy_work  # 78 links
    assert estimate_work(slow_chain()) >= limits.heavy_work
    assert estimate_work({"links": "nonsense"}) == 0.0  # (malformed: light; its validation names the field)
    assert estimate_work(sixbar(), frames=50) >= limits.heavy_work  # a 50-frame sweep


def test_solves_run_in_the_worker_process(live):
    pool = live.wait_pool_ready()
    before = pool.jobs
    with httpx.Client(base_url=live.url, timeout=60) as c:
        r = c.post("/api/solve", json=sixbar(Fy=1.0))
        assert r.status_code == 200 and pool.jobs == before + 1  # light, and the worker is idle: there
        r = c.post("/api/solve", json=ladder_spec(26))
        assert r.status_code == 200 and pool.jobs == before + 2  # heavy: always there
    data = r.json()
    expected = solve(ladder_spec(26))
    assert data["status"] == expected.status == "converged"
    tip = next(j for j in data["joints"] if j["id"] == "T26")
    assert tip["dy"] == pytest.approx(expected.joint("T26").dy, abs=1e-10)


def test_heavy_work_leaves_a_worker_to_light_work():
    # in a pool of two, a second heavy job waits while the first runs; a light one is served by the other worker
    async def scenario() -> None:
        pool = WorkerPool(2)
        await pool.start()
        assert await pool.wait_ready(60)
        limits = Limits()

        async def drain(events):  # noqa: ANN001, ANN202
            return [e async for e in events]

        first = asyncio.create_task(drain(pool.run("solve", (slow_chain(3.0), limits, False), heavy=True)))
        await asyncio.sleep(0.3)
        second = asyncio.create_task(drain(pool.run("solve", (slow_chain(3.0), limits, False), heavy=True)))
        await asyncio.sleep(0.3)
        assert len(pool._waiters) == 1 and len(pool._idle) == 1  # the second heavy job waits
        light = await drain(pool.run("solve", (sixbar(), limits, False), heavy=False))
        assert light[0][0] == "solved" and not first.done()
        first.cancel()
        second.cancel()
        await asyncio.gather(first, second, return_exceptions=True)
        pids = pool.pids()
        await pool.close()
        assert not any(alive(p) for p in pids)

    asyncio.run(scenario())


def test_live_edits_go_first_and_have_their_own_worker():
    # a pool of one worker and one lane: while light work keeps the worker, a live (urgent) edit runs on the lane
    # at once, and light work never takes the lane; without the lane an urgent job goes before waiting ones
    async def scenario() -> None:
        limits = Limits()

        async def drain(events):  # noqa: ANN001, ANN202
            return [e async for e in events]

        slow = slow_chain(2.0, n=30)  # (seconds, by its time limit: run as light work here)
        pool = WorkerPool(1, lanes=1)
        await pool.start()
        assert await pool.wait_ready(60) and pool.total == 2
        busy = asyncio.create_task(drain(pool.run("solve", (slow, limits, False), heavy=False)))
        await asyncio.sleep(0.3)
        waiting = asyncio.create_task(drain(pool.run("solve", (sixbar(), limits, False), heavy=False)))
        await asyncio.sleep(0.2)
        assert not waiting.done() and len(pool._idle) == 1  # the lane stays free for urgent work
        urgent = await drain(pool.run("solve", (sixbar(Fy=1.0), limits, False), heavy=False, urgent=True))
        assert urgent[0][0] == "solved" and not busy.done() and not waiting.done()  # (it did not wait for them)
        await asyncio.gather(busy, waiting)
        pids = pool.pids()
        await pool.close()
        assert not any(alive(p) for p in pids)

        pool = WorkerPool(1)
        await pool.start()
        assert await pool.wait_ready(60)
        order: list[str] = []

        async def tagged(name: str, urgent: bool) -> None:
            await drain(pool.run("solve", (sixbar(), limits, False), heavy=False, urgent=urgent))
            order.append(name)

        busy = asyncio.create_task(drain(pool.run("solve", (slow, limits, False), heavy=False)))
        await asyncio.sleep(0.3)
        first = asyncio.create_task(tagged("light", False))
        await asyncio.sleep(0.1)
        second = asyncio.create_task(tagged("urgent", True))
        await asyncio.gather(busy, first, second)
        assert order == ["urgent", "light"]
        await pool.close()

        # no lane ready (it died, and its replacement is starting): an urgent job takes an idle worker at once
        # instead of being refused as busy (which would run it in a thread of the server)
        pool = WorkerPool(1, lanes=1)
        await pool.start()
        assert await pool.wait_ready(60)
        (lane,) = [w for w in pool._workers if w.lane]
        os.kill(lane.pid, signal.SIGKILL)
        assert wait_until(lambda: not alive(lane.pid), 10.0)
        urgent = await drain(pool.run("solve", (sixbar(), limits, False), heavy=False, urgent=True))
        assert urgent[0][0] == "solved" and pool.replaced == 1
        assert await pool.wait_ready(60) and any(w.lane and w.pid for w in pool._workers)  # (a lane again)
        await pool.close()

    asyncio.run(scenario())


def test_limits_hold_in_the_worker(live):
    pool = live.wait_pool_ready()
    with httpx.Client(base_url=live.url, timeout=60) as c:
        jobs = pool.jobs
        r = c.post("/api/solve", json=ladder_spec(26, ground=False, rungs=False))  # two floating rails
        assert pool.jobs == jobs + 1  # (the structural check runs in the worker)
        assert r.status_code == 422 and "constrained" in r.text, r.text
        big = slow_chain(n=60)
        big["solver"] = {"tol": 1e-8}
        with TestLimits(live.app, Limits(processes=1, max_links=50)):
            r = c.post("/api/solve", json=big)
        assert r.status_code == 422 and r.json()["detail"][0]["field"] == "links", r.text
        with TestLimits(live.app, Limits(processes=1, solve_seconds=1.0)):
            t0 = time.perf_counter()
            r = c.post("/api/solve", json=slow_chain(time_limit=30.0))  # the server's 1 s wins
            took = time.perf_counter() - t0
        assert r.status_code == 200 and r.json()["status"] == "failed" and "time limit" in r.json()["message"]
        assert took < 1.0 + 2.0


class TestLimits:
    """Swap the app's limits for a block (the worker receives them with each job)."""

    __test__ = False

    def __init__(self, app, limits):  # noqa: ANN001
        self.app, self.limits = app, limits

    def __enter__(self):
        self.old, self.app.state.limits = self.app.state.limits, self.limits

    def __exit__(self, *exc):  # noqa: ANN002
        self.app.state.limits = self.old


def test_a_heavy_solve_does_not_stall_light_clients(live):
    # with the only worker busy on a solve of seconds, light solves are answered meanwhile (in threads)
    pool = live.wait_pool_ready()
    sock = raw_post(live.port, "/api/solve", json.dumps(slow_chain(time_limit=15.0)).encode())
    assert wait_until(lambda: not pool._idle, 10.0)  # the worker took it
    jobs = pool.jobs
    with httpx.Client(base_url=live.url, timeout=60) as c:
        for k in range(5):
            t0 = time.perf_counter()
            r = c.post("/api/solve", json=sixbar(Fy=0.1 * (k + 1)))
            assert r.status_code == 200 and r.json()["status"] == "converged"
            print(f"light solve {k} answered in {(time.perf_counter() - t0) * 1e3:.0f} ms")
    assert not pool._idle and pool.jobs == jobs, "light solves waited for the heavy one"
    sock.close()  # (the heavy one is abandoned: its worker replaced)
    live.wait_pool_ready(30)


def test_a_client_that_disconnects_has_its_worker_stopped_and_replaced(live):
    pool = live.wait_pool_ready()
    (old,) = pool.pids()
    replaced = pool.replaced
    sock = raw_post(live.port, "/api/solve", json.dumps(slow_chain(time_limit=15.0)).encode())
    assert wait_until(lambda: not pool._idle, 10.0)  # solving
    time.sleep(0.3)
    sock.close()
    t0 = time.perf_counter()
    assert wait_until(lambda: not alive(old), 5.0), "the abandoned worker still runs"
    stopped = time.perf_counter() - t0
    assert pool.replaced == replaced + 1
    pool = live.wait_pool_ready(30)
    (new,) = pool.pids()
    assert new != old and alive(new)
    print(f"worker stopped {stopped * 1e3:.0f} ms after the disconnect")
    with httpx.Client(base_url=live.url, timeout=60) as c:  # the pool is usable: a heavy request is answered
        r = c.post("/api/solve", json=ladder_spec(26))
    assert r.status_code == 200 and r.json()["status"] == "converged"


def test_a_live_client_that_disconnects_has_its_heavy_solve_stopped(live):
    pool = live.wait_pool_ready()
    (old,) = pool.pids()
    with connect(f"ws://127.0.0.1:{live.port}/api/live", max_size=None) as ws:
        ws.send(json.dumps({"id": 1, "spec": ladder_spec(26)}))
        answer = json.loads(ws.recv(timeout=60))
        assert answer["id"] == 1 and answer["result"]["status"] == "converged"
        ws.send(json.dumps({"id": 2, "spec": slow_chain(time_limit=15.0)}))
        assert wait_until(lambda: not pool._idle, 10.0)
    assert wait_until(lambda: not alive(old), 5.0), "the abandoned worker still runs"
    assert live.wait_pool_ready(30).pids() != [old]


def test_a_streaming_sweep_whose_client_leaves_stops_its_worker(live):
    pool = live.wait_pool_ready()
    (old,) = pool.pids()
    body = {"spec": slow_chain(time_limit=15.0), "field": "Fy", "stop": 20.0, "steps": 5}
    sock = raw_post(live.port, "/api/sweep", json.dumps(body).encode())
    assert wait_until(lambda: not pool._idle, 10.0)
    time.sleep(0.3)
    sock.close()
    assert wait_until(lambda: not alive(old), 5.0), "the abandoned worker still runs"
    live.wait_pool_ready(30)


def test_pool_deadline_crash_and_close():
    # the pool on its own: an overrun is stopped (503), a worker killed under a job is a 500, the pool recovers
    # each time, and closing it leaves no process behind
    async def scenario() -> None:
        pool = WorkerPool(1)
        await pool.start()
        assert await pool.wait_ready(60)
        limits = Limits()
        (first,) = pool.pids()
        with pytest.raises(JobFailed) as info:
            async for _ in pool.run("solve", (slow_chain(time_limit=10.0), limits, False), seconds=0.5):
                pass
        assert info.value.status == 503 and pool.replaced == 1
        assert await pool.wait_ready(60)
        (second,) = pool.pids()
        assert second != first and not alive(first)

        async def kill_soon() -> None:
            await asyncio.sleep(0.5)
            os.kill(second, signal.SIGKILL)

        killer = asyncio.create_task(kill_soon())
        with pytest.raises(JobFailed) as info:
            async for _ in pool.run("solve", (slow_chain(time_limit=10.0), limits, False)):
                pass
        await killer
        assert info.value.status == 500 and "died" in info.value.message
        assert await pool.wait_ready(60)
        events = [e async for e in pool.run("solve", (sixbar(), limits, False))]
        assert events[0][0] == "solved" and json.loads(events[0][1])["status"] == "converged"

        async def never() -> bool:
            return True

        with pytest.raises(Abandoned):
            async for _ in pool.run("solve", (slow_chain(), limits, False), disconnected=never):
                pass
        assert await pool.wait_ready(60)
        pids = pool.pids()
        await pool.close()
        assert not any(alive(p) for p in pids)

    asyncio.run(scenario())


def test_while_the_workers_compile_a_solve_gets_a_503_that_says_so(monkeypatch):
    # a fresh install: the workers are still compiling the kernels, and this process has none either; a solve
    # must not compile them here (a minute of stalled event loop) but say what is happening
    from fastapi.testclient import TestClient

    import server._common as common
    from server._pool import Busy

    class Starting:
        available = True

        async def run(self, *args, **kwargs):  # noqa: ANN002, ANN003 - the pool's signature
            raise Busy()
            yield  # (an async generator, as the pool's)

    app = create_app(limits=Limits(processes=0))
    monkeypatch.setattr(common, "kernels_compiled", lambda: False)
    with TestClient(app) as client:
        app.state.pool = Starting()
        r = client.post("/api/solve", json=sixbar())
    assert r.status_code == 503
    assert "compiling" in r.json()["detail"][0]["message"]
