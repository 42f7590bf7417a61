"""``run_specs``: many spec files, each a full single solve (``solver.solve``), as tasks on a Dask cluster.

The files are read here and sent to the workers as text (a worker on another machine need not see them);
a task solves a few of them and returns one row each.  A spec that does not read, parse or validate is a
row with status ``"error"`` and the SpecError's message: the run goes on.
"""

from __future__ import annotations

import json
import math
import time
from collections.abc import Callable, Iterable
from pathlib import Path
from typing import Any

from .._spec import SpecError
from ._cluster import check_count, connect, default_chunk, gather_chunks, new_run_id, worker_threads
from ._sink import Sink, output_path, write_table

__all__ = ["run_specs", "solve_specs", "SPEC_FIELDS", "JOINT_FIELDS"]

Progress = Callable[[int, int], None]
SPEC_OUTPUTS = (".csv", ".parquet", ".ndjson")
SPEC_FIELDS = ("spec", "status", "residual", "iterations", "error_estimate", "stable", "negative_modes", "time",
               "message")
JOINT_FIELDS = ("x", "y", "dx", "dy", "rotation")
MAX_SPECS_PER_TASK = 16   # a full solve is milliseconds to seconds: a few per task, many tasks


def _error_row(spec: str, message: str) -> dict[str, Any]:
    return {"spec": spec, "status": "error", "residual": None, "iterations": None, "error_estimate": None,
            "stable": None, "negative_modes": None, "time": None, "message": message}


def solve_specs(items: list[tuple[int, str, str]]) -> list[tuple[int, dict[str, Any]]]:
    """One task: ``solver.solve`` of each ``(index, path, JSON text)``; returns ``(index, row)`` pairs.

    A failed solve's joint values are NaN (as in a batch: its last iterate is no answer)."""
    from .. import solve

    out: list[tuple[int, dict[str, Any]]] = []
    for index, path, text in items:
        t0 = time.perf_counter()
        try:
            try:
                data = json.loads(text)
            except json.JSONDecodeError as exc:
                raise SpecError([("", f"not valid JSON: {exc.msg} at line {exc.lineno} column {exc.colno}")]) from None
            if not isinstance(data, dict):
                raise SpecError([("", "a spec must be a JSON object with joints, links and loads")])
            res = solve(data)
        except SpecError as exc:
            out.append((index, _error_row(path, str(exc))))
            continue
        except Exception as exc:  # (a solver fault on one spec is that spec's row, not the run's end)
            failed = _error_row(path, f"{type(exc).__name__}: {exc}")
            failed["time"] = time.perf_counter() - t0
            out.append((index, failed))
            continue
        ok = res.status == "converged"
        row: dict[str, Any] = {
            "spec": path, "status": res.status, "residual": float(res.residual), "iterations": int(res.iterations),
            "error_estimate": None if res.error_estimate is None else float(res.error_estimate),
            "stable": None if res.stability is None else bool(res.stability.stable and not res.stability.critical),
            "negative_modes": None if res.stability is None else int(res.stability.negative_modes),
            "time": float(res.time), "message": res.message}
        for j in res.joints:
            for f in JOINT_FIELDS:
                row[f"joint.{j.id}.{f}"] = float(getattr(j, f)) if ok else math.nan
        out.append((index, row))
    return out


def _joint_names(text: str) -> list[str]:
    """The joint columns a spec's rows will have, from its JSON (none when it does not parse)."""
    try:
        data = json.loads(text)
    except json.JSONDecodeError:
        return []
    joints = data.get("joints") if isinstance(data, dict) else None
    if not isinstance(joints, list):
        return []
    return [f"joint.{j['id']}.{f}" for j in joints if isinstance(j, dict) and isinstance(j.get("id"), str)
            for f in JOINT_FIELDS]


def _schema(names: list[str]) -> Any:
    import pyarrow as pa

    types = {"spec": pa.string(), "status": pa.string(), "iterations": pa.int64(), "stable": pa.bool_(),
             "negative_modes": pa.int64(), "message": pa.string()}
    return pa.schema([(k, types.get(k, pa.float64())) for k in names])


def run_specs(paths: Iterable[str | Path], *, scheduler: Any = None, workers: int = 2,
              output: str | Path | None = None, progress: Progress | None = None, chunk: int | None = None,
              retries: int = 3, connect_timeout: float = 10.0) -> list[dict[str, Any]]:
    """Solve many spec files on a Dask cluster, each by ``solver.solve`` (a full single solve).

    Parameters
    ----------
    paths : iterable of str or Path
        Spec files (JSON), read here.
    scheduler : None, str or distributed.Client, optional
        As for :func:`run_cases`: None starts a local cluster of ``workers`` processes.
    workers : int
        Worker processes of the local cluster.
    output : str or Path, optional
        ``.csv``, ``.parquet`` or ``.ndjson``: rows appended as the tasks finish, and in the order of
        ``paths`` when all are in.
    progress : callable(done_specs, total_specs), optional
        Called on this thread as each task comes in.
    chunk : int, optional
        Specs per task (default: about 8 tasks per worker thread, at most 16 specs each).
    retries : int
        Retries of a task that raised (a lost worker's task is re-run by the scheduler).
    connect_timeout : float
        Seconds to wait for a scheduler at an address.

    Returns
    -------
    list of dict
        One row per path, in the order given: ``spec`` (the path), ``status`` ("converged", "failed" or
        "error"), ``residual``, ``iterations``, ``error_estimate``, ``stable`` (True / False, None when not
        assessed), ``negative_modes``, ``time`` (s), ``message`` (the SpecError's for "error"), and
        ``joint.<id>.x``, ``.y``, ``.dx``, ``.dy``, ``.rotation`` (NaN for a failed solve; absent for an
        error).

    Raises
    ------
    ValueError
        No paths, or a bad ``output``, ``scheduler``, ``workers``, ``chunk`` or ``retries``.
    ImportError
        Dask is not installed (``pip install 'cmech[distributed]'``).
    ConnectionError, TimeoutError
        No scheduler at the address, or no worker joins it.
    DistributedError
        A task failed after its retries, or the rows did not hold every spec exactly once.
    """
    from ._cluster import DistributedError

    out_path = output_path(output, SPEC_OUTPUTS)
    workers = check_count("workers", workers, 1)
    retries = check_count("retries", retries, 0)
    if chunk is not None:
        chunk = check_count("chunk", chunk, 1)
    if isinstance(paths, str | Path):
        paths = [paths]
    names = [str(p) for p in paths]
    if not names:
        raise ValueError("paths: no spec files given")
    rows: list[dict[str, Any] | None] = [None] * len(names)
    todo: list[tuple[int, str, str]] = []
    joints: dict[str, None] = {}
    for i, name in enumerate(names):
        try:
            text = Path(name).read_text()
        except OSError as exc:
            rows[i] = _error_row(name, str(SpecError([("", f"cannot read spec file {name}: {exc.strerror}")])))
            continue
        todo.append((i, name, text))
        joints.update(dict.fromkeys(_joint_names(text)))
    header = list(SPEC_FIELDS) + list(joints)
    sink = Sink(out_path, header, _schema(header) if out_path is not None and out_path.suffix.lower() == ".parquet"
                else None) if out_path is not None else None
    done = 0
    total = len(names)
    arrived: list[int] = []
    try:
        early = [r for r in rows if r is not None]
        if sink is not None and early:
            sink.write_rows(early)
            arrived.extend(i for i, r in enumerate(rows) if r is not None)
        done = len(early)
        if progress is not None and done:
            progress(done, total)
        if todo:
            with connect(scheduler, workers, timeout=connect_timeout) as client:
                size = chunk or default_chunk(len(todo), worker_threads(client), 1, MAX_SPECS_PER_TASK)
                parts = [todo[k:k + size] for k in range(0, len(todo), size)]
                run_id = new_run_id()
                tasks = [(f"cmech-specs-{run_id}-chunk{cid}-{part[0][0]}", (part,)) for cid, part in enumerate(parts)]

                def accept(cid: int, got: list[tuple[int, dict[str, Any]]]) -> None:
                    nonlocal done
                    fresh = []
                    for i, row in got:
                        if rows[i] is None:
                            rows[i] = row
                            fresh.append(row)
                            arrived.append(i)
                    if sink is not None:
                        sink.write_rows(fresh)
                    done += len(fresh)
                    if progress is not None:
                        progress(done, total)

                gather_chunks(client, solve_specs, tasks, retries=retries, accept=accept)
    finally:
        if sink is not None:
            sink.close()
    missing = [names[i] for i, r in enumerate(rows) if r is None]
    if missing:
        raise DistributedError(f"no row came back for {len(missing)} spec files (first {missing[:3]})")
    final = [r for r in rows if r is not None]
    extra = list(dict.fromkeys(k for r in final for k in r if k not in header))
    if out_path is not None and (arrived != sorted(arrived) or extra):
        names_out = header + extra
        write_table(out_path, final, names_out,
                    _schema(names_out) if out_path.suffix.lower() == ".parquet" else None)
    return final
