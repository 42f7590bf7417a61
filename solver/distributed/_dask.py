"""``run_cases``: one mechanism, many cases, in chunks on the workers of a Dask cluster.

Data path::

    spec + cases ──> checked here (the checks of solve_batch), Cases (paths, values)
                       │ load cases: the batch's reference case (the largest load), found as solve_batch finds it
                       ▼
    chunks of cases (+ the reference case) ──> one task each: solve_batch(spec, chunk, workers=1) on a worker
                       │                       (retried when it raises; re-run when its worker is lost)
                       ▼  as they finish (as_completed)
    chunk columns, case offset by the chunk start ──> output file (appended) and progress(done, total)
                       ▼
    every case exactly once? ──> one BatchResult in case order (the file rewritten in case order)

A load batch solves every case on the discretization of its reference case, the case with the largest
load, and ``solve_batch`` finds that case within the cases it is given.  Each chunk therefore carries the
whole batch's reference case as one more case (last, or first where a case of the chunk has as large a
load: ``solve_batch`` takes the first of equals) and drops its row: every chunk solves on the grid that one
``solve_batch`` of all the cases would use, and the answers agree with it to the Newton iterations' rounding
(each chunk warm-starts from the reference state, as each thread of ``solve_batch`` does; the
``iterations`` of a chunk's first cases differ).  Structural cases (rigidity, geometry, shape) are solved
on the base spec's discretization in any chunk.
"""

from __future__ import annotations

import math
import os
import socket
import time
from collections.abc import Callable
from pathlib import Path
from typing import Any

import numpy as np

from .._model import build_model
from .._spec import Spec, SpecError, load_spec
from ..batch import BatchResult, load_matrix, read_cases, reference_case, spec_data
from ._cluster import (
    DistributedError,
    check_count,
    connect,
    default_chunk,
    gather_chunks,
    new_run_id,
    worker_threads,
)
from ._sink import Sink, output_path, write_table

__all__ = ["run_cases", "solve_chunk"]

Progress = Callable[[int, int], None]
CASE_OUTPUTS = (".csv", ".parquet")


def solve_chunk(data: dict, paths: list[str], values: np.ndarray, own: tuple[int, int], tol: float | None,
                stability: bool | str | None, predict: bool) -> dict[str, Any]:
    """One task: ``solve_batch`` of the cases ``values`` (m, p) on this worker, one thread; the rows
    ``own[0]:own[1]`` are the chunk's (the others carry the batch's reference case).

    Returns
    -------
    dict
        ``columns`` and ``messages`` of the chunk's own rows, ``notes``, ``time`` and ``worker``
        (host:pid); or ``problems`` (a SpecError's, which does not pickle) when the chunk raised one.
    """
    from ..batch import solve_batch

    try:
        res = solve_batch(data, {p: values[:, k] for k, p in enumerate(paths)}, workers=1, predict=predict,
                          stability=stability, tol=tol)
    except SpecError as exc:
        return {"problems": list(exc.problems)}
    a, b = own
    return {"columns": {k: v[a:b] for k, v in res.columns.items()}, "messages": res.messages[a:b],
            "notes": res.notes, "time": res.time, "worker": f"{socket.gethostname()}:{os.getpid()}"}


def _check_options(parsed: Spec, tol: float | None, stability: bool | str | None) -> None:
    """The option checks of ``solve_batch``, before any task runs."""
    if parsed.analysis == "dynamic":
        raise SpecError([("analysis", "run_cases solves statics; a dynamic spec runs with simulate()")])
    t = parsed.solver.tol if tol is None else tol
    if not isinstance(t, int | float) or not (math.isfinite(t) and 1e-14 <= t <= 1e-1):
        raise SpecError([("tol", f"tol {t} is outside 1e-14..1e-1")])
    if stability not in (None, True, False, "track", "full"):
        raise SpecError([("stability", f"stability is 'track', 'full' or False, not {stability!r}")])


def _chunk_values(values: np.ndarray, lo: int, hi: int, ref: int | None,
                  mags: np.ndarray | None) -> tuple[np.ndarray, tuple[int, int]]:
    """The values of chunk ``lo:hi`` with the reference case added where the chunk lacks it, and the rows
    that are the chunk's own."""
    own = values[lo:hi]
    if ref is None or lo <= ref < hi:
        return own.copy(), (0, hi - lo)
    assert mags is not None
    if np.any(mags[lo:hi] >= mags[ref]):  # a case as large as the reference: the reference goes first
        return np.vstack([values[ref:ref + 1], own]), (1, hi - lo + 1)
    return np.vstack([own, values[ref:ref + 1]]), (0, hi - lo)


def run_cases(spec: Spec | dict | str | Path, cases: Any, *, scheduler: Any = None, workers: int = 2,
              chunk: int | None = None, output: str | Path | None = None, progress: Progress | None = None,
              retries: int = 3, tol: float | None = None, stability: bool | str | None = None, predict: bool = True,
              connect_timeout: float = 10.0) -> BatchResult:
    """Solve one mechanism for many cases on a Dask cluster, in chunks.

    Parameters
    ----------
    spec : Spec, dict, JSON text or path
        A static spec (forward or inverse); read here and sent to the workers as data.
    cases : mapping of path to array-like, DataFrame, or a .csv / .parquet path
        As for :func:`solver.batch.solve_batch`.
    scheduler : None, str or distributed.Client, optional
        None: a local cluster of ``workers`` processes (one thread each), closed at the end; a scheduler
        address such as ``"tcp://HOST:8786"``; or a ``Client`` (left open).
    workers : int
        Worker processes of the local cluster.
    chunk : int, optional
        Cases per task (default: about 8 tasks per worker thread, at least 64 and at most 100,000 cases).
    output : str or Path, optional
        ``.csv`` or ``.parquet`` file: the chunks are appended as they finish (so a run that stops keeps
        what finished; the ``case`` column numbers the rows), and when every case is in, the file holds them
        in case order.
    progress : callable(done_cases, total_cases), optional
        Called on this thread as each chunk comes in.
    retries : int
        Retries of a task that raised.  A task whose worker is lost is re-run by the scheduler (on another
        worker, or the one its nanny restarts) up to ``distributed.scheduler.allowed-failures`` times.
    tol, stability, predict
        As for :func:`solver.batch.solve_batch`.
    connect_timeout : float
        Seconds to wait for a scheduler at an address.

    Returns
    -------
    BatchResult
        One row per case in case order, ``case`` = 0..n-1; ``time`` is the wall time of the whole run
        (the cluster's start included); ``notes`` say how it was split.

    Raises
    ------
    SpecError
        A bad spec or cases (the field named), before any task runs.
    ValueError
        A bad ``output``, ``scheduler``, ``workers``, ``chunk`` or ``retries``.
    ImportError
        Dask is not installed (``pip install 'cmech[distributed]'``).
    ConnectionError, TimeoutError
        No scheduler at the address, or no worker joins it.
    DistributedError
        A chunk failed after its retries, or the results did not hold every case exactly once.
    """
    t0 = time.perf_counter()
    path = output_path(output, CASE_OUTPUTS)
    workers = check_count("workers", workers, 1)
    retries = check_count("retries", retries, 0)
    if chunk is not None:
        chunk = check_count("chunk", chunk, 1)
    data = spec_data(spec)
    parsed = load_spec(data)
    _check_options(parsed, tol, stability)
    cs = read_cases(data, cases)
    n = len(cs)
    ref: int | None = None
    mags: np.ndarray | None = None
    if cs.loads_only:  # (the reference case as solve_batch picks it: the largest scaled load)
        W = load_matrix(build_model(parsed), cs)
        mags = np.max(np.abs(W), axis=1)
        ref = reference_case(W)
    texts = [p.text for p in cs.paths]
    columns: dict[int, dict[str, np.ndarray]] = {}
    messages: dict[int, list[str]] = {}
    first_notes: list[str] = []
    hosts: set[str] = set()
    done = 0
    with connect(scheduler, workers, timeout=connect_timeout) as client:
        threads = worker_threads(client)
        size = chunk or default_chunk(n, threads)
        bounds = list(range(0, n, size)) + [n]
        spans = list(zip(bounds[:-1], bounds[1:], strict=True))
        run_id = new_run_id()
        tasks = []
        for cid, (lo, hi) in enumerate(spans):
            vals, own = _chunk_values(cs.values, lo, hi, ref, mags)
            tasks.append((f"cmech-cases-{run_id}-chunk{cid}-{lo}-{hi}", (data, texts, vals, own, tol, stability,
                                                                          predict)))
        sink = Sink(path) if path is not None else None

        def accept(cid: int, res: dict[str, Any]) -> None:
            nonlocal done
            if "problems" in res:
                raise SpecError([tuple(p) for p in res["problems"]])
            lo, hi = spans[cid]
            cols = res["columns"]
            local = np.asarray(cols["case"])
            shift = lo - (int(local[0]) if local.size else 0)
            cols["case"] = local + shift
            msgs = [_global_message(m, int(c), shift) for m, c in zip(res["messages"], local, strict=True)]
            columns[cid], messages[cid] = cols, msgs
            if not first_notes and cid == 0:
                first_notes.extend(res["notes"])
            hosts.add(res["worker"])
            if sink is not None:
                sink.write({**cols, "message": msgs})
            done += hi - lo
            if progress is not None:
                progress(done, n)

        try:
            gathered = gather_chunks(client, solve_chunk, tasks, retries=retries, accept=accept)
        finally:
            if sink is not None:
                sink.close()
    result = _assemble(columns, messages, spans, n)
    result.time = time.perf_counter() - t0
    result.notes = [f"{n} cases in {len(spans)} chunks of up to {size} cases on {threads} Dask worker thread"
                    f"{'s' if threads != 1 else ''} ({len(hosts)} worker processes answered"
                    + (f"; {gathered.duplicates} duplicate results ignored" if gathered.duplicates else "") + ")"
                    + ("; every chunk carries the batch's reference case (the largest load): one discretization"
                       if ref is not None else "")] + [f"chunk 0: {note}" for note in first_notes]
    if path is not None and gathered.order != sorted(gathered.order):
        write_table(path, {**result.columns, "message": result.messages})
    return result


def _global_message(message: str, local: int, shift: int) -> str:
    """A chunk's message with its ``case <i>:`` prefix (structural cases) numbered in the whole batch."""
    prefix = f"case {local}: "
    return f"case {local + shift}: {message[len(prefix):]}" if message.startswith(prefix) else message


def _assemble(columns: dict[int, dict[str, np.ndarray]], messages: dict[int, list[str]],
              spans: list[tuple[int, int]], n: int) -> BatchResult:
    """The chunks in case order, after checking that every case arrived exactly once."""
    count = np.zeros(n, dtype=np.int64)
    for cols in columns.values():
        np.add.at(count, np.asarray(cols["case"], dtype=np.int64), 1)
    missing, twice = np.flatnonzero(count == 0), np.flatnonzero(count > 1)
    if missing.size or twice.size:
        lost = [cid for cid in range(len(spans)) if cid not in columns]
        raise DistributedError(f"the results do not hold every case exactly once: {missing.size} missing "
                               f"(first {missing[:5].tolist()}; chunks {lost[:5]}), {twice.size} more than once "
                               f"(first {twice[:5].tolist()})")
    order = sorted(columns)
    names = list(columns[order[0]])
    cols = {k: np.concatenate([columns[c][k] for c in order]) for k in names}
    if not np.array_equal(cols["case"], np.arange(n)):  # pragma: no cover - the count above covers it
        raise DistributedError("the chunks' case numbers are out of order")
    return BatchResult(cols, [m for c in order for m in messages[c]], 0.0, [])
