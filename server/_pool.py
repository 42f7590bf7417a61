"""A pool of worker processes that run the solves, so no spec -- a big one least of all -- holds the event loop or
stalls the other clients (model building and much of a solve run in Python, under the GIL).

Each worker (:mod:`server._worker`) loads the compiled kernels once at start, then runs jobs one at a time over a
pipe. Heavy jobs take at most all workers but one, so light work never queues behind them. Urgent jobs (live edits:
a pointer waits for each) go before the other waiting jobs, to one of ``lanes`` extra workers that serve only them
(any idle worker after :data:`SPILL`), so that they rarely queue behind a solve or a sweep either. A job whose client
goes away, or that runs past its deadline, has its worker killed and replaced: the pool keeps its size and no
process is left behind (workers are reaped; a worker also exits when the server's end of its pipe closes). Model
caches live per worker; jobs with the same key (a session) prefer the worker that ran the last one.

Workers start by ``forkserver`` (or ``spawn``): as with any such pool, a script that creates the app must guard
its entry point with ``if __name__ == "__main__":`` (a worker imports the main module); one that does not gets
workers that fail to start, and the pool gives up after three, leaving the work to threads.
"""

from __future__ import annotations

import asyncio
import collections
import contextlib
import logging
import multiprocessing
import os
import threading
from collections.abc import AsyncGenerator, Awaitable, Callable
from dataclasses import dataclass, field
from multiprocessing.connection import Connection
from multiprocessing.context import BaseContext
from typing import Any

import anyio

from solver import SpecError

from ._worker import FINAL, main

__all__ = ["Abandoned", "Busy", "JobFailed", "WorkerPool", "default_size"]

log = logging.getLogger("cmech.pool")

Event = tuple[Any, ...]


def default_size() -> int:
    """One worker per CPU this process may use, at least one."""
    try:
        return max(1, len(os.sched_getaffinity(0)))
    except (AttributeError, OSError):  # (not on Linux)
        return max(1, os.cpu_count() or 1)


SPILL = 0.03
"""Seconds an urgent job (a live edit) waits for a lane before any idle worker may take it: under a flood of live
edits the other workers stay mostly with the other work, and no edit waits much longer than this for a worker."""


class JobFailed(Exception):
    """A job ended without its answer.

    Attributes
    ----------
    status : int
        The HTTP status that answers it.
    message : str
        What happened, for the client.
    """

    def __init__(self, status: int, message: str):
        super().__init__(message)
        self.status = status
        self.message = message


class Abandoned(JobFailed):
    """The client went away; its worker was stopped (nobody reads the answer)."""

    def __init__(self) -> None:
        super().__init__(499, "the client disconnected; its solve was stopped")


class Busy(Exception):
    """No worker will be free soon for light work (raised by :meth:`WorkerPool.run` before anything ran)."""


@dataclass(eq=False)
class _Waiter:
    """A job waiting for a worker."""

    fut: asyncio.Future[_Worker]
    key: Any
    heavy: bool
    urgent: bool = False
    spilled: bool = False  # an urgent job that has waited SPILL seconds: any idle worker may take it


@dataclass(eq=False)
class _Worker:
    proc: Any  # multiprocessing.Process (BaseProcess of the context)
    conn: Connection
    queue: asyncio.Queue[Event] = field(default_factory=asyncio.Queue)
    pid: int = 0
    key: Any = None  # what the last job was for (a job with the same key prefers this worker: its model cache)
    heavy: bool = False  # running (or last ran) heavy work
    lane: bool = False  # serves urgent jobs only
    reader: threading.Thread | None = None


def _read(conn: Connection, loop: asyncio.AbstractEventLoop, queue: asyncio.Queue[Event]) -> None:
    """Forward a worker's messages to its queue (a thread per worker); ``("gone", None)`` when its pipe ends."""
    while True:
        try:
            msg = conn.recv()
        except (EOFError, OSError):
            msg = ("gone", None)
        except Exception as exc:  # noqa: BLE001 - an unpicklable message: the worker is in a bad state
            msg = ("crash", f"unreadable answer from the worker: {exc}")
        try:
            loop.call_soon_threadsafe(queue.put_nowait, msg)
        except RuntimeError:  # (the loop has closed: the server is shutting down)
            return
        if msg[0] == "gone":
            return


def _stop(w: _Worker) -> None:
    """Kill a worker process, reap it and release its pipe and reader (blocking: run it in a thread)."""
    with contextlib.suppress(Exception):
        w.proc.kill()
    with contextlib.suppress(Exception):
        w.proc.join(10)
    if w.reader is not None:
        w.reader.join(10)
    with contextlib.suppress(Exception):
        w.conn.close()
    with contextlib.suppress(Exception):
        w.proc.close()


class WorkerPool:
    """Worker processes running :mod:`server._jobs` jobs for the event loop that started them.

    Parameters
    ----------
    size : int
        Number of worker processes (>= 1) for all work.
    lanes : int
        Further worker processes that serve urgent jobs only (live edits).
    method : str, optional
        The multiprocessing start method: ``"forkserver"`` where available (the server's own start-up state is
        not inherited; the fork server has imported the solver, so a replacement starts fast), else ``"spawn"``.
    poll : float
        Seconds between checks whether a job's client is still there.
    ready_timeout : float
        Longest start-up of a worker (loading the compiled kernels; compiling them on a fresh machine).
    """

    def __init__(self, size: int, *, lanes: int = 0, method: str | None = None, poll: float = 0.1,
                 ready_timeout: float = 600.0):
        if size < 1 or lanes < 0:
            raise ValueError("a worker pool needs at least one process (and no negative lanes)")
        self.size = size
        self.lanes = lanes
        self.poll = poll
        self.ready_timeout = ready_timeout
        if method is None:
            method = "forkserver" if "forkserver" in multiprocessing.get_all_start_methods() else "spawn"
        self._ctx: BaseContext = multiprocessing.get_context(method)
        if method == "forkserver":
            self._ctx.set_forkserver_preload(["server._worker"])  # type: ignore[attr-defined]
        self._workers: list[_Worker] = []  # live or starting
        self._idle: list[_Worker] = []
        self._waiters: collections.deque[_Waiter] = collections.deque()
        self._tasks: set[asyncio.Task[Any]] = set()  # workers being stopped
        self._starting: set[asyncio.Task[Any]] = set()  # workers being started
        self._retiring: set[_Worker] = set()
        self._loop: asyncio.AbstractEventLoop | None = None
        self._closing = False
        self._failures = 0  # workers in a row that did not start
        self._lanes_started = False
        self.replaced = 0
        """Workers stopped (a client went away, a deadline passed, a crash) and replaced."""
        self.jobs = 0
        """Jobs started."""

    # -- life cycle ------------------------------------------------------------------------------------------
    async def start(self) -> None:
        """Start the workers; returns at once (they become ready in the background)."""
        self._loop = asyncio.get_running_loop()
        for _ in range(self.size):
            self._spawn()  # (the lanes start once a first worker is ready: on a fresh install it has compiled
            # the kernels, which they then load from numba's cache instead of compiling them a third time)

    async def wait_ready(self, timeout: float | None = None) -> bool:
        """Until every worker is ready and idle (for tests and benchmarks); False after ``timeout`` seconds."""
        with contextlib.suppress(TimeoutError):
            async with asyncio.timeout(timeout):
                while len(self._idle) < self.total and self.available:
                    await asyncio.sleep(0.02)
                return self.available
        return False

    async def close(self) -> None:
        """Stop every worker (those still starting, and those being replaced, too)."""
        self._closing = True
        for task in list(self._starting):
            task.cancel()
        await asyncio.gather(*self._starting, *self._tasks, return_exceptions=True)
        workers, self._workers, self._idle = [*self._workers, *self._retiring], [], []

        def stop_all() -> None:
            for w in workers:
                _stop(w)

        await anyio.to_thread.run_sync(stop_all)

    @property
    def total(self) -> int:
        """All worker processes: ``size`` plus the ``lanes``."""
        return self.size + self.lanes

    @property
    def available(self) -> bool:
        """Whether the pool has a worker (or one starting): False once workers keep failing to start."""
        return not self._closing and bool(self._workers)

    def pids(self) -> list[int]:
        """Process ids of the ready workers."""
        return [w.pid for w in self._workers if w.pid]

    def _background(self, coro: Awaitable[Any], tasks: set[asyncio.Task[Any]] | None = None) -> None:
        tasks = self._tasks if tasks is None else tasks
        task = asyncio.ensure_future(coro)
        tasks.add(task)
        task.add_done_callback(tasks.discard)

    def _spawn(self, lane: bool = False) -> None:
        if self._closing:
            return
        parent, child = self._ctx.Pipe(duplex=True)
        proc = self._ctx.Process(target=main, args=(child,), daemon=True, name="cmech-worker")  # type: ignore[attr-defined]
        w = _Worker(proc, parent, lane=lane)
        self._workers.append(w)
        self._background(self._start(w, child), self._starting)

    async def _start(self, w: _Worker, child: Connection) -> None:
        assert self._loop is not None
        starting = asyncio.ensure_future(anyio.to_thread.run_sync(w.proc.start))
        try:
            await asyncio.shield(starting)
            child.close()
            w.reader = threading.Thread(target=_read, args=(w.conn, self._loop, w.queue), daemon=True,
                                        name="cmech-worker-reader")
            w.reader.start()
            async with asyncio.timeout(self.ready_timeout):
                msg = await w.queue.get()
            if msg[0] != "ready":
                raise RuntimeError(f"the worker said {msg[0]!r} instead of 'ready': {msg[1]}")
        except BaseException as exc:
            if isinstance(exc, asyncio.CancelledError):
                # never stop a process while Process.start() still runs in its thread (it would register the
                # closed process as a child again, which multiprocessing's exit handler then fails to join)
                with contextlib.suppress(BaseException):
                    await asyncio.shield(starting)
                await anyio.to_thread.run_sync(_stop, w)
                raise
            log.error("a solver worker process did not start: %s", exc)
            self._failures += 1
            await self._remove(w)
            if self._failures < 3:
                self._spawn(w.lane)
            else:
                log.error("solver worker processes keep failing to start; the work runs in threads")
            return
        self._failures = 0
        w.pid = int(msg[1])
        if not self._lanes_started:
            self._lanes_started = True
            for _ in range(self.lanes):
                self._spawn(lane=True)
        self._release(w)

    async def _remove(self, w: _Worker) -> None:
        """Forget a worker and stop its process."""
        self._forget(w)
        self._retiring.add(w)
        try:
            await anyio.to_thread.run_sync(_stop, w)
        finally:
            self._retiring.discard(w)

    def _forget(self, w: _Worker) -> None:
        if w in self._workers:
            self._workers.remove(w)
        if w in self._idle:
            self._idle.remove(w)

    def _replace(self, w: _Worker) -> None:
        """Stop a worker (in the background) and start another in its place at once."""
        self._forget(w)
        self.replaced += 1
        self._spawn(w.lane)
        self._background(self._remove(w))

    # -- jobs --------------------------------------------------------------------------------------------------
    def _pick(self, key: Any, heavy: bool, urgent: bool = False, spilled: bool = False) -> _Worker | None:
        """An idle worker for a job, or None: heavy jobs leave one worker to light ones (when there are two or
        more), so light work never queues behind heavy work; the lanes serve urgent jobs only, which wait for a
        ready lane, and take any idle worker once they have waited :data:`SPILL` seconds (``spilled``) or when
        no lane is ready (starting, or being replaced)."""
        for w in [w for w in self._idle if not w.queue.empty() or not w.proc.is_alive()]:
            self._replace(w)  # (died while idle)
        idle = [w for w in self._idle if urgent or not w.lane]
        if not idle:
            return None
        if heavy and self.size > 1 and sum(w.heavy for w in self._workers) >= self.size - 1:
            return None
        if urgent and not spilled and any(x.lane and x.pid for x in self._workers):
            idle = [w for w in idle if w.lane]
            if not idle:
                return None
        same = [w for w in idle if key is not None and w.key == key]
        w = same[-1] if same else idle[-1]  # (the most recently used: its caches are warm)
        self._idle.remove(w)
        w.heavy = heavy
        return w

    def _dispatch(self) -> None:
        """Hand idle workers to the waiting jobs: urgent ones first, then first come first served (a heavy job
        held back by the heavy share does not hold up the light jobs behind it)."""
        for entry in sorted(self._waiters, key=lambda e: not e.urgent):  # (stable: in order within each kind)
            if not self._idle:
                break
            if entry.fut.done():
                self._waiters.remove(entry)
                continue
            w = self._pick(entry.key, entry.heavy, entry.urgent, entry.spilled)
            if w is not None:
                self._waiters.remove(entry)
                entry.fut.set_result(w)

    def _release(self, w: _Worker) -> None:
        w.heavy = False
        if w in self._workers and w not in self._idle:
            self._idle.append(w)
        self._dispatch()

    def _spill(self, entry: _Waiter) -> None:
        """An urgent job has waited :data:`SPILL` seconds for a lane: any idle worker may take it now."""
        entry.spilled = True
        if not entry.fut.done():
            self._dispatch()

    async def _acquire(self, key: Any, disconnected: Callable[[], Awaitable[bool]] | None,
                       deadline: float | None, heavy: bool, urgent: bool = False) -> _Worker:
        assert self._loop is not None
        fut: asyncio.Future[_Worker] = self._loop.create_future()
        entry = _Waiter(fut, key, heavy, urgent)
        self._waiters.append(entry)
        self._dispatch()  # (an idle worker goes to the first waiting job it may serve: maybe this one)
        if urgent and self.lanes and not fut.done():
            self._loop.call_later(SPILL, self._spill, entry)
        if fut.done():
            return fut.result()
        if not self.available or (not heavy and not any(
                not x.heavy and (urgent or not x.lane) for x in self._workers if x.pid and x not in self._idle)):
            self._waiters.remove(entry)
            fut.cancel()
            if not self.available:
                raise JobFailed(503, "no solver worker process is running")
            raise Busy()  # (every worker is busy with heavy work, or starting: none frees up soon)
        try:
            while True:
                with contextlib.suppress(TimeoutError):
                    async with asyncio.timeout(self.poll):
                        return await asyncio.shield(fut)
                if disconnected is not None and await disconnected():
                    raise Abandoned()
                if deadline is not None and self._loop.time() > deadline:
                    raise JobFailed(503, "every solver process stayed busy; try again")
                if not self.available:
                    raise JobFailed(503, "no solver worker process is running")
        except BaseException:
            if entry in self._waiters:
                self._waiters.remove(entry)
            if fut.done() and not fut.cancelled():
                self._release(fut.result())  # (handed a worker, but leaving)
            else:
                fut.cancel()
            raise

    async def _next(self, w: _Worker, disconnected: Callable[[], Awaitable[bool]] | None,
                    deadline: float | None) -> Event:
        assert self._loop is not None
        if disconnected is None and deadline is None:
            return await w.queue.get()
        while True:
            wait = self.poll if disconnected is not None else max(0.0, deadline - self._loop.time())  # type: ignore[operator]
            if deadline is not None:
                wait = min(wait, max(0.0, deadline - self._loop.time()))
            with contextlib.suppress(TimeoutError):
                async with asyncio.timeout(wait):
                    return await w.queue.get()
            if deadline is not None and self._loop.time() >= deadline:
                raise JobFailed(503, "the work ran past the server's time limit and was stopped")
            if disconnected is not None and await disconnected():
                raise Abandoned()

    async def run(self, name: str, args: tuple[Any, ...], *, key: Any = None,
                  disconnected: Callable[[], Awaitable[bool]] | None = None,
                  seconds: float | None = None, heavy: bool = True, urgent: bool = False
                  ) -> AsyncGenerator[Event, None]:
        """Run job ``name`` (a generator of :mod:`server._jobs`) in a worker and yield its events.

        Parameters
        ----------
        name : str
        args : tuple
            The job's arguments (pickled to the worker).
        key : hashable, optional
            A worker that last ran a job with the same key is preferred (its model cache is warm).
        disconnected : async callable, optional
            Polled while waiting: once it returns True the worker is stopped and :class:`Abandoned` raised.
        seconds : float, optional
            Deadline from now (waiting for a free worker included): past it the worker is stopped and
            :class:`JobFailed` (503) raised.
        heavy : bool
            Heavy work waits for a worker, and runs on at most all workers but one (when there are two or
            more); light work waits only for a worker busy with light work (they free up in milliseconds), else
            :class:`Busy` is raised.
        urgent : bool
            Light work a client waits for at once (a live edit): it goes before the other waiting jobs, to a
            lane where there is one.

        Raises
        ------
        Busy
            Light work found every worker busy with heavy work (nothing ran).
        SpecError
            The job found its input invalid.
        JobFailed
            The job crashed (500), its worker died (500) or overran (503), no worker was free before the
            deadline (503), or the client went away (:class:`Abandoned`).

        Notes
        -----
        Close the iterator (``contextlib.aclosing``) when not reading it to the end: a job left unfinished has
        its worker stopped and replaced, also when the caller is cancelled.
        """
        assert self._loop is not None
        deadline = None if seconds is None else self._loop.time() + seconds
        w = await self._acquire(key, disconnected, deadline, heavy, urgent and not heavy)
        self.jobs += 1
        finished = False
        try:
            w.key = key
            w.conn.send((name, args))
            while True:
                msg = await self._next(w, disconnected, deadline)
                kind = msg[0]
                if kind == "gone":
                    code = w.proc.exitcode
                    raise JobFailed(500, "the solver process died" + (f" (exit code {code})" if code else ""))
                if kind in FINAL:
                    finished = True
                    if kind == "spec_error":
                        raise SpecError([tuple(p) for p in msg[1]])
                    if kind == "crash":
                        log.error("a job %s crashed in a worker process:\n%s", name, msg[1])
                        raise JobFailed(500, "the solver failed unexpectedly (the server's log has the details)")
                    return
                yield msg
        finally:
            if finished:
                self._release(w)
            else:  # abandoned, overran, died, or the caller was cancelled or stopped reading
                self._replace(w)
