"""The loop of one worker process of :class:`server._pool.WorkerPool`.

A worker loads the compiled kernels once (:func:`solver.warm_up`), says ``("ready", pid)`` and then runs jobs
sent by the server one after another: a job is ``(name, args)`` naming a generator of :mod:`server._jobs`; every
event it yields is sent back, and the job ends with one final message (:data:`FINAL`): ``("end", None)``, or
``("spec_error", problems)`` when the spec is invalid, or ``("crash", traceback)`` for anything else. The server's
limits travel with each job and are applied here (time limits, sizes): a worker never runs a job unbounded.

The worker exits when its pipe closes (the server stopped or died), so no worker outlives the server.
"""

from __future__ import annotations

import os
import signal
import traceback
from multiprocessing.connection import Connection
from typing import Any

from solver import SpecError, warm_up
from solver.dynamics import warm_up_dynamics

from . import _jobs

__all__ = ["FINAL", "main"]

FINAL = frozenset({"end", "spec_error", "crash"})
"""Kinds of the message that ends a job."""


def _run(conn: Connection, name: str, args: tuple[Any, ...]) -> None:
    try:
        for event in getattr(_jobs, name)(*args):
            conn.send(event)
    except SpecError as exc:
        conn.send(("spec_error", exc.problems))
        return
    except Exception:  # noqa: BLE001 - reported to the server, which answers with an error; the worker stays
        conn.send(("crash", traceback.format_exc(limit=20)))
        return
    conn.send(("end", None))


def main(conn: Connection) -> None:
    """Serve jobs from ``conn`` until it closes.

    Parameters
    ----------
    conn : multiprocessing.connection.Connection
        This worker's end of the pipe to the server.
    """
    signal.signal(signal.SIGINT, signal.SIG_IGN)  # Ctrl+C is the server's to handle (it stops the workers)
    warm_up()
    warm_up_dynamics()  # (a simulation's first request must not compile inside the server's deadline)
    try:
        conn.send(("ready", os.getpid()))
        while True:
            try:
                job = conn.recv()
            except EOFError:
                return
            if job is None:
                return
            name, args = job
            if name not in _jobs.JOBS:
                conn.send(("crash", f"unknown job {name!r}"))
                continue
            _run(conn, name, args)
    except (BrokenPipeError, ConnectionResetError, EOFError):
        return  # the server went away mid-answer
