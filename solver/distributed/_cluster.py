"""The Dask side: importing ``distributed`` lazily, connecting to a scheduler or starting a local cluster,
chunk sizes, task keys and gathering the chunks as they finish, each exactly once.

Nothing here imports Dask at module level: ``solver.distributed`` imports without the extra, and every
function that needs Dask says which extra to install (``pip install 'cmech[distributed]'``).
"""

from __future__ import annotations

import math
import re
import uuid
from collections.abc import Callable, Iterator, Sequence
from contextlib import contextmanager
from dataclasses import dataclass
from typing import Any

__all__ = ["connect", "require_distributed", "default_chunk", "gather_chunks", "DistributedError", "EXTRA_HINT",
           "CONNECT_TIMEOUT", "WORKER_WAIT", "MIN_CHUNK", "MAX_CHUNK", "TASKS_PER_WORKER"]

EXTRA_HINT = "pip install 'cmech[distributed]'"
CONNECT_TIMEOUT = 10.0   # s: a scheduler that does not answer within this is an error
WORKER_WAIT = 60.0       # s: a scheduler without workers is waited on this long for a first one
MIN_CHUNK = 64           # cases in one task at least (one task is a meaningful amount of work) ...
MAX_CHUNK = 100_000      # ... and at most (results stream back, and a lost task costs little)
TASKS_PER_WORKER = 8     # the default chunk gives about this many tasks per worker thread (balance, streaming)
_ADDRESS = re.compile(r"(?:(?:tcp|tls|ws|wss|ucx)://)?(?:\[[0-9A-Fa-f:.]+\]|[A-Za-z0-9_.\-]+):\d{1,5}")


class DistributedError(RuntimeError):
    """A distributed run could not finish: a task failed after its retries, or the results did not
    account for every item exactly once."""


def require_distributed() -> Any:
    """The ``distributed`` module, imported now.

    Raises
    ------
    ImportError
        Dask is not installed, with the extra to install.
    """
    try:
        import distributed
    except ImportError:
        raise ImportError(f"solver.distributed runs on Dask, which is not installed: {EXTRA_HINT}") from None
    return distributed


def check_address(address: str) -> str:
    """A scheduler address as given (``tcp://HOST:8786``, ``tls://...``, or ``HOST:PORT``).

    Raises
    ------
    ValueError
        Naming ``scheduler`` and the form expected.
    """
    text = address.strip()
    if not _ADDRESS.fullmatch(text):
        raise ValueError(f"scheduler: {address!r} is not a Dask scheduler address: give it as 'tcp://HOST:8786' (start "
                         "one with `dask scheduler`), or leave it out for a local cluster")
    return text


def check_count(name: str, value: Any, lowest: int) -> int:
    """``value`` as an int of at least ``lowest``; ValueError naming ``name`` otherwise."""
    if isinstance(value, bool) or not isinstance(value, int | float) or value != int(value) or int(value) < lowest:
        raise ValueError(f"{name}: {value!r} is not a whole number of at least {lowest}")
    return int(value)


@contextmanager
def connect(scheduler: Any = None, workers: int = 2, *, timeout: float = CONNECT_TIMEOUT) -> Iterator[Any]:
    """A Dask ``Client`` for the run, closed again at the end (unless it was given).

    Parameters
    ----------
    scheduler : None, str or distributed.Client
        None starts a ``LocalCluster`` of ``workers`` worker processes with one thread each (its
        HTTP server on a free port), closed on exit; a string (``"tcp://HOST:8786"``) connects to that scheduler; a
        ``Client`` is used as it is and left open.
    workers : int
        Worker processes of the local cluster (ignored with a scheduler: it has its own workers).
    timeout : float
        Seconds to wait for the scheduler to answer.

    Yields
    ------
    distributed.Client

    Raises
    ------
    ImportError
        Dask is not installed.
    ValueError
        A bad ``scheduler`` or ``workers``.
    ConnectionError
        No scheduler answers at the address.
    """
    workers = check_count("workers", workers, 1)
    if isinstance(scheduler, str):
        address = check_address(scheduler)
    elif scheduler is not None and not hasattr(scheduler, "submit"):
        raise ValueError(f"scheduler: {type(scheduler).__name__} is not a scheduler address (tcp://HOST:8786) or a "
                         "distributed.Client")
    distributed = require_distributed()
    if scheduler is None:
        with distributed.LocalCluster(n_workers=workers, threads_per_worker=1, processes=True, dashboard_address=":0",
                                      host="127.0.0.1") as cluster, \
                distributed.Client(cluster, set_as_default=False) as client:
            yield client
    elif isinstance(scheduler, str):
        try:
            client = distributed.Client(address, timeout=timeout, set_as_default=False)
        except (OSError, TimeoutError) as exc:
            raise ConnectionError(f"scheduler: no Dask scheduler answered at {address} within {timeout:g} s ({exc}): "
                                  "start one with `dask scheduler` and workers with `dask worker "
                                  f"{address}`") from None
        with client:
            yield client
    else:
        yield scheduler


def worker_threads(client: Any, wait: float = WORKER_WAIT) -> int:
    """Worker threads of the cluster, waiting up to ``wait`` s for a first worker.

    Raises
    ------
    TimeoutError
        No worker joined the scheduler in that time.
    """
    threads = sum(client.nthreads().values())
    if threads:
        return int(threads)
    try:
        client.wait_for_workers(1, timeout=wait)
    except TimeoutError:
        raise TimeoutError(f"no Dask worker joined the scheduler at {client.scheduler.address} within {wait:g} s: "
                           f"start workers with `dask worker {client.scheduler.address}`") from None
    return max(1, int(sum(client.nthreads().values())))


def default_chunk(n: int, threads: int, lowest: int = MIN_CHUNK, highest: int = MAX_CHUNK) -> int:
    """Items per task: about ``TASKS_PER_WORKER`` tasks per worker thread, within ``lowest..highest``."""
    return int(min(highest, max(lowest, math.ceil(n / (TASKS_PER_WORKER * max(1, threads))))))


def new_run_id() -> str:
    """A prefix that makes the keys of one run unique on a shared scheduler."""
    return uuid.uuid4().hex[:12]


@dataclass
class Gathered:
    """What :func:`gather_chunks` saw: duplicate arrivals ignored, and the order the chunks finished in."""

    duplicates: int
    order: list[int]


def gather_chunks(client: Any, func: Callable[..., Any], chunks: Sequence[tuple[str, tuple]], *, retries: int,
                  accept: Callable[[int, Any], None]) -> Gathered:
    """Submit one task per chunk and hand each result to ``accept(chunk_id, result)`` as it finishes.

    Parameters
    ----------
    client : distributed.Client
    func : callable
        Run on a worker as ``func(*args)``; importable there (a module-level function of cmech).
    chunks : sequence of (key, args)
        One task each; ``key`` names the chunk on the scheduler (unique within the run), the chunk id is
        its position.
    retries : int
        Retries of a task that raised; a task whose worker died is re-run by the scheduler (up to
        ``distributed.scheduler.allowed-failures`` times).
    accept : callable(chunk_id, result)
        Called once per chunk, on this thread, in the order the chunks finish.

    Returns
    -------
    Gathered

    Raises
    ------
    DistributedError
        A chunk failed (after its retries, or its task killed its workers too often); the other tasks
        are cancelled.
    """
    distributed = require_distributed()
    futures = {}
    ids = {}
    for cid, (key, args) in enumerate(chunks):
        fut = client.submit(func, *args, key=key, pure=False, retries=retries)
        futures[cid] = fut
        ids[fut.key] = cid
    finished: set[int] = set()
    order: list[int] = []
    duplicates = 0
    try:
        for fut in distributed.as_completed(list(futures.values()), loop=client.loop):
            cid = ids[fut.key]
            if cid in finished:
                duplicates += 1  # (a future reported twice, e.g. recomputed after its worker was lost)
                continue
            try:
                # (a result whose worker died after the future finished is recomputed: result() waits for it)
                result = fut.result()
            except Exception as exc:
                raise DistributedError(f"chunk {cid} (task {fut.key}) failed after {retries} retries: "
                                       f"{type(exc).__name__}: {exc}") from exc
            finished.add(cid)
            order.append(cid)
            accept(cid, result)
            futures.pop(cid, None)  # (drop the reference: the worker may free the result)
            fut.release()
    finally:
        if futures:
            client.cancel(list(futures.values()))
    return Gathered(duplicates, order)
