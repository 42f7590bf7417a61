"""Shared pieces of the routers: error responses, sessions, running work off the event loop.

Where work runs
---------------
All solves run in the worker processes of :class:`~server._pool.WorkerPool` when the app's lifespan started one:
a process hop costs the server about 0.2 ms, far less than a solve's own Python work (3-6 ms for a six-bar),
which would otherwise hold the event loop's GIL; so the loop stays free and every core is used. Heavy requests
(by :func:`~server._limits.estimate_work`, from ``Limits.heavy_work``), and arc-length sweeps, wait for a
worker and take at most all workers but one, which stays for light requests: light work never queues behind
heavy work; live edits go before the other waiting work, to a worker kept for them (``Limits.live_processes``).
A worker is stopped and replaced when its client disconnects or its work overruns its limit.
Without a pool (``Limits(processes=0)``, or an ASGI host that runs no lifespan), or when every worker is busy
with heavy work (a pool of one), work runs in a thread of the server (at most ``Limits.workers`` at once). A
thread cannot be stopped, so a solve in a thread whose client disconnects runs to its end; that is short for
light work, as it is bounded by the spec's ``solver.time_limit`` (at most ``Limits.solve_seconds``).
"""

from __future__ import annotations

import json
import logging
import secrets
from collections.abc import AsyncGenerator, AsyncIterator, Awaitable, Callable, Iterator
from contextlib import aclosing
from typing import Any, TypeVar

import anyio
from fastapi import HTTPException, Request
from fastapi.responses import JSONResponse
from starlette.requests import HTTPConnection

from solver import SpecError, kernels_compiled

from . import _jobs
from ._jobs import check_spec, solved
from ._limits import estimate_work
from ._pool import Busy, JobFailed
from ._viser import SESSION_PATTERN

__all__ = ["SESSION_COOKIE", "SessionMiddleware", "check_spec", "error_response", "failure_response", "not_found",
           "off_loop", "run_job", "first_event", "session_of", "solve_for", "solved", "with_result"]

T = TypeVar("T")
SESSION_COOKIE = "cmech_session"
log = logging.getLogger("cmech.server")


def error_response(exc: SpecError, status: int = 422) -> JSONResponse:
    return JSONResponse(status_code=status, content={"detail": exc.to_list()})


def failure_response(exc: JobFailed) -> JSONResponse:
    """The answer to work that ended without its result (a crash, an overrun, no free worker)."""
    return JSONResponse(status_code=exc.status, content={"detail": [{"field": "", "message": exc.message}]})


async def first_event(events: AsyncGenerator[_jobs.Event, None], what: str) -> _jobs.Event | JSONResponse:
    """The first event of a streamed job (its "start": invalid input has raised by then), or the error
    response to send instead (the job closed): a 422 naming the field, the job's failure, or a job that
    ended without one (``what`` names it in the message)."""
    try:
        return await anext(events)
    except SpecError as exc:
        await events.aclose()
        return error_response(exc)
    except JobFailed as exc:
        await events.aclose()
        return failure_response(exc)
    except StopAsyncIteration:  # (a job ends with its result: not reached)
        return failure_response(JobFailed(500, f"the {what} ended without an answer"))


def with_result(head: dict[str, Any], result_json: str) -> str:
    """JSON text of ``head`` (a non-empty dict) with ``"result"`` added: the result's own JSON text spliced in,
    not parsed and dumped again (that round trip costs more than the solve for a drag)."""
    text = json.dumps(head, allow_nan=False)
    return f'{text[:-1]}, "result": {result_json}}}'


async def off_loop(request: HTTPConnection, fn: Callable[..., T], *args: Any) -> T:
    """Run ``fn(*args)`` in a worker thread, limited to ``limits.workers`` at once (not cancelled when the
    client goes away: light work only, see the module's notes)."""
    limiter: anyio.CapacityLimiter = request.app.state.limiter
    return await anyio.to_thread.run_sync(fn, *args, limiter=limiter)


_END = object()


async def _in_threads(conn: HTTPConnection, events: Iterator[_jobs.Event]) -> AsyncIterator[_jobs.Event]:
    while True:
        event = await off_loop(conn, next, events, _END)
        if event is _END:
            return
        yield event


def _disconnected(conn: HTTPConnection) -> Callable[[], Awaitable[bool]] | None:
    if isinstance(conn, Request):
        return conn.is_disconnected
    return None  # (a websocket: its receive loop sees the disconnect and cancels the work)


async def run_job(conn: HTTPConnection, name: str, *args: Any, heavy: bool, seconds: float,
                  key: Any = None, urgent: bool = False) -> AsyncGenerator[_jobs.Event, None]:
    """The events of job ``name`` of :mod:`server._jobs`: in a worker process when ``heavy`` (waiting for one)
    or when one is idle, else in threads (see the module's notes).

    Parameters
    ----------
    conn : Request or WebSocket
    name : str
    *args
        The job's arguments (without ``keep``: a thread keeps the result objects, a process sends text).
    heavy : bool
    seconds : float
        The work's time limit; a worker process running past it (plus ``Limits.grace_seconds``) is stopped.
    key : hashable, optional
        Work for the same key prefers the worker process that did the last (its model cache).
    urgent : bool
        Light work a client waits for at once (a live edit): it goes first, to a live worker where there is one.

    Raises
    ------
    SpecError, JobFailed
        (In a thread too, any other exception of the job is a :class:`JobFailed` 500, as in a process.)
    """
    pool = conn.app.state.pool
    if pool is not None and pool.available:
        limits = conn.app.state.limits
        try:
            async with aclosing(pool.run(name, (*args, False), key=key, disconnected=_disconnected(conn),
                                         seconds=seconds + limits.grace_seconds, heavy=heavy,
                                         urgent=urgent)) as events:
                async for event in events:
                    yield event
            return
        except Busy:  # (raised before the job started: light work runs here instead)
            if not kernels_compiled():
                # the workers are compiling the kernels (a fresh install): this process has none either, and
                # compiling them here would stall every client for a minute
                raise JobFailed(503, "the solver is compiling its kernels (the first run of this version takes "
                                "about a minute); the editor works meanwhile: try again shortly") from None
    try:
        async for event in _in_threads(conn, getattr(_jobs, name)(*args, True)):
            yield event
    except (SpecError, JobFailed):
        raise
    except Exception as exc:  # as in a worker process: a 500 in the error format, the details in the log
        log.error("a job %s crashed in a thread", name, exc_info=exc)
        raise JobFailed(500, "the solver failed unexpectedly (the server's log has the details)") from exc


def session_of(conn: HTTPConnection) -> str:
    """The session a request belongs to (which 3D scene shows its results): set by :class:`SessionMiddleware`."""
    return str(conn.scope.get("cmech.session", ""))


class SessionMiddleware:
    """Give every API request a session key, in ``scope["cmech.session"]``: the ``session`` query parameter, else
    the ``X-Cmech-Session`` header, else the ``cmech_session`` cookie, else a new key, set as that cookie on the
    response (so one browser keeps one session; a tab that sends its own key, e.g. from ``sessionStorage``,
    gets its own scene). Keys that do not look like one (``[A-Za-z0-9_-]{1,64}``) are ignored."""

    def __init__(self, app: Any):
        self.app = app

    @staticmethod
    def _given(scope: dict[str, Any]) -> str:
        """The key the request names, or ``""``."""
        from urllib.parse import parse_qs

        query = parse_qs(scope.get("query_string", b"").decode("latin-1")).get("session", [])
        headers = dict(scope.get("headers", []))
        cookies: dict[str, str] = {}
        for part in headers.get(b"cookie", b"").decode("latin-1").split(";"):
            name, _, value = part.strip().partition("=")
            cookies.setdefault(name, value)
        for key in (query[0] if query else "", headers.get(b"x-cmech-session", b"").decode("latin-1"),
                    cookies.get(SESSION_COOKIE, "")):
            if SESSION_PATTERN.fullmatch(key):
                return key
        return ""

    async def __call__(self, scope: dict[str, Any], receive: Any, send: Any) -> None:
        if scope["type"] not in ("http", "websocket") or not scope.get("path", "").startswith("/api/"):
            await self.app(scope, receive, send)
            return
        key = self._given(scope)
        if key or scope["type"] != "http":
            scope["cmech.session"] = key or secrets.token_urlsafe(12)
            await self.app(scope, receive, send)
            return
        key = scope["cmech.session"] = secrets.token_urlsafe(12)
        cookie = f"{SESSION_COOKIE}={key}; Path=/; SameSite=Lax; HttpOnly".encode()

        async def send_with_cookie(message: dict[str, Any]) -> None:
            if message["type"] == "http.response.start":
                message = {**message, "headers": [*message.get("headers", []), (b"set-cookie", cookie)]}
            await send(message)

        await self.app(scope, receive, send_with_cookie)


def not_found(what: str) -> HTTPException:
    return HTTPException(status_code=404, detail=[{"field": "", "message": what}])


async def solve_for(conn: HTTPConnection, spec: Any, *, urgent: bool = False) -> str:
    """Solve ``spec`` (a :class:`~solver.Spec` or its raw JSON data) for the client of ``conn``, where its size
    says (see the module's notes; ``urgent``: a live edit, see :func:`run_job`); returns the result's JSON text,
    and shows the result in the session's 3D scene (drawn off the request path).

    Raises
    ------
    SpecError
        The spec is invalid (or beyond the server's limits).
    JobFailed
        The solve ended without a result (a crash, an overrun, no free worker, the client went away).
    """
    limits = conn.app.state.limits
    session = session_of(conn)
    heavy = estimate_work(spec) >= limits.heavy_work
    answer: tuple[Any, ...] = ()
    async with aclosing(run_job(conn, "solve", spec, limits, heavy=heavy, seconds=limits.solve_seconds,
                                key=session, urgent=urgent)) as events:
        async for event in events:
            answer = event
    _, text, loads, result = answer
    scene = conn.app.state.scene
    if scene is not None:
        scene.show_soon(result if result is not None else text, loads, session)
    return str(text)
