"""Scale-out benchmark (issue 12, section 3): the speedup of ``solver.distributed.run_cases`` from one to two
Dask worker processes on batches big enough to matter, with the cluster's start timed apart from the run.

Scenes (the thesis six-bar of ``tests/specs.py``, ``sixbar()``, tol 1e-9):

- **loads**: ``loads[0].Fy`` over ``LOAD_CASES`` values in -3..3 N (one set of GCM tables, the compiled case
  loop; the batch's reference case is the largest load, and the +3 N case ties with it);
- **structural**: ``links[0].EI`` over ``STRUCTURAL_CASES`` values in 0.15..0.6 (a model per case).

For each number of workers in ``WORKERS`` a local cluster is started (``startup_s``: processes up and
registered), its workers load the compiled kernels (``warm_s``: ``solver.batch.warm_up_batch`` on every
worker), then each scene runs once (``first_s``: the workers build their models and caches) and
``repeats`` more times (at most ``MAX_REPEATS``; ``run_s`` their median).  The same batches run in this
process as one ``solve_batch`` on one thread and on as many threads as workers (``serial`` rows), and the
Dask answers are compared with the one-thread batch (``max_dev``: the largest difference over the answer
columns).

``run(repeats)`` is ``cmech bench distributed``; run it as ``python -m benchmarks.distributed`` (not as a
script: this file's name would shadow the ``distributed`` package).
"""

from __future__ import annotations

import math
import os
import platform
import statistics
import sys
import time
from collections.abc import Callable, Sequence
from pathlib import Path
from typing import Any

import numpy as np

ROOT = Path(__file__).resolve().parent.parent
sys.path.insert(0, str(ROOT / "tests"))

from specs import sixbar  # noqa: E402

from solver.batch import BatchResult, solve_batch, warm_up_batch  # noqa: E402
from solver.distributed import connect, run_cases  # noqa: E402
from solver.distributed._cluster import default_chunk  # noqa: E402

LOAD_CASES = 20_000
STRUCTURAL_CASES = 400
WORKERS = (1, 2)
MAX_REPEATS = 3
SKIP = ("case", "iterations", "residual", "error_estimate")   # (not answers: the iterations differ at chunk starts)


def scenes(load_cases: int = LOAD_CASES, structural_cases: int = STRUCTURAL_CASES) -> dict[str, tuple[dict, dict]]:
    """Scene name -> (spec, cases)."""
    return {"loads": (sixbar(), {"loads[0].Fy": np.linspace(-3.0, 3.0, load_cases)}),
            "structural": (sixbar(), {"links[0].EI": np.linspace(0.15, 0.6, structural_cases)})}


def max_deviation(got: BatchResult, want: BatchResult) -> float:
    """The largest difference between two batches' float answer columns (NaN where both are NaN counts 0;
    NaN on one side only counts inf)."""
    worst = 0.0
    for k in want.names:
        a, b = np.asarray(got[k]), np.asarray(want[k])
        if k in SKIP or a.dtype.kind != "f":
            continue
        both = np.isnan(a) & np.isnan(b)
        if np.any(np.isnan(a) != np.isnan(b)):
            return math.inf
        if np.any(~both):
            worst = max(worst, float(np.max(np.abs(a[~both] - b[~both]))))
    return worst


def _timed(fn: Callable[[], Any]) -> tuple[float, Any]:
    t0 = time.perf_counter()
    out = fn()
    return time.perf_counter() - t0, out


def run(repeats: int = MAX_REPEATS, *, load_cases: int = LOAD_CASES, structural_cases: int = STRUCTURAL_CASES,
        workers: Sequence[int] = WORKERS) -> list[dict]:
    """The benchmark.

    Parameters
    ----------
    repeats : int
        Timed runs of each scene after its first, at most ``MAX_REPEATS`` (0: the first run only).
    load_cases, structural_cases : int
        Batch sizes (the smoke test runs them tiny).
    workers : sequence of int
        Worker processes of the local clusters; speedups are against the first.

    Returns
    -------
    list of dict
        Rows by ``kind``: ``cluster`` (workers, startup_s, warm_s), ``serial`` (scene, threads, run_s),
        ``run`` (scene, cases, workers, chunks, first_s, run_s, run_min_s, reps, ms_per_case, speedup,
        vs_serial, max_dev, converged) and ``meta``.
    """
    t_start = time.perf_counter()
    reps = max(0, min(int(repeats), MAX_REPEATS))
    chosen = scenes(load_cases, structural_cases)
    warm_up_batch()
    rows: list[dict] = []
    serial: dict[str, BatchResult] = {}
    for name, (spec, cases) in chosen.items():
        solve_batch(spec, {k: v[:8] for k, v in cases.items()}, workers=1)  # (the model cache, out of the clock)
        for threads in sorted({1, *workers}):
            times = []
            for _ in range(max(1, reps)):
                t, res = _timed(lambda spec=spec, cases=cases, threads=threads: solve_batch(spec, cases,
                                                                                             workers=threads))
                times.append(t)
            if threads == 1:
                assert isinstance(res, BatchResult)
                serial[name] = res
            rows.append({"kind": "serial", "scene": name, "cases": len(next(iter(cases.values()))), "threads": threads,
                         "run_s": statistics.median(times)})
    for w in workers:
        t0 = time.perf_counter()
        with connect(None, w) as client:
            startup = time.perf_counter() - t0
            warm, _ = _timed(lambda client=client: client.run(warm_up_batch))
            rows.append({"kind": "cluster", "workers": w, "startup_s": startup, "warm_s": warm})
            for name, (spec, cases) in chosen.items():
                first, res = _timed(lambda spec=spec, cases=cases, client=client: run_cases(spec, cases,
                                                                                            scheduler=client))
                times = []
                for _ in range(reps):
                    t, res = _timed(lambda spec=spec, cases=cases, client=client: run_cases(spec, cases,
                                                                                            scheduler=client))
                    times.append(t)
                assert isinstance(res, BatchResult)
                n = len(res)
                run_s = statistics.median(times) if times else first
                rows.append({"kind": "run", "scene": name, "cases": n, "workers": w,
                             "chunks": math.ceil(n / default_chunk(n, w)),
                             "first_s": first, "run_s": run_s, "run_min_s": min(times) if times else first,
                             "reps": len(times), "ms_per_case": 1e3 * run_s / n,
                             "max_dev": max_deviation(res, serial[name]), "converged": int(np.sum(res.converged))})
    base = {r["scene"]: r["run_s"] for r in rows if r["kind"] == "run" and r["workers"] == workers[0]}
    one = {r["scene"]: r["run_s"] for r in rows if r["kind"] == "serial" and r["threads"] == 1}
    for r in rows:
        if r["kind"] == "run":
            r["speedup"] = base[r["scene"]] / r["run_s"]
            r["vs_serial"] = one[r["scene"]] / r["run_s"]
    import distributed

    rows.append({"kind": "meta", "repeats": reps, "cpus": os.cpu_count(), "dask": distributed.__version__,
                 "machine": f"{platform.processor() or platform.machine()}, python {platform.python_version()}",
                 "seconds": time.perf_counter() - t_start})
    return rows


def format_rows(rows: list[dict]) -> str:
    """The tables of a run as text (``cmech bench distributed`` prints it)."""
    meta = next((r for r in rows if r["kind"] == "meta"), {})
    out = [f"scale-out on Dask (local cluster, one thread per worker process; {meta.get('cpus', '?')} cores, dask "
           f"{meta.get('dask', '?')}): wall time of run_cases, the median of {meta.get('repeats', '?')} runs after "
           "the first", "", "| workers | cluster start s | kernel warm-up s |", "|---|---|---|"]
    out += [f"| {r['workers']} | {r['startup_s']:.2f} | {r['warm_s']:.2f} |" for r in rows if r["kind"] == "cluster"]
    out += ["", "| scene | cases | workers | chunks | first run s | run s | ms per case | speedup | vs one-thread "
            "solve_batch | max deviation | converged |", "|---|---|---|---|---|---|---|---|---|---|---|"]
    out += [f"| {r['scene']} | {r['cases']} | {r['workers']} | {r['chunks']} | {r['first_s']:.2f} | {r['run_s']:.2f} | "
            f"{r['ms_per_case']:.3f} | {r['speedup']:.2f}x | {r['vs_serial']:.2f}x | {r['max_dev']:.1e} | "
            f"{r['converged']}/{r['cases']} |" for r in rows if r["kind"] == "run"]
    out += ["", "in-process solve_batch (no Dask):", "| scene | cases | threads | run s |", "|---|---|---|---|"]
    out += [f"| {r['scene']} | {r['cases']} | {r['threads']} | {r['run_s']:.2f} |" for r in rows
            if r["kind"] == "serial"]
    if meta:
        out.append(f"\n{meta['seconds']:.0f} s ({meta['machine']})")
    return "\n".join(out)


if __name__ == "__main__":  # python -m benchmarks.distributed [repeats]
    print(format_rows(run(int(sys.argv[1]) if sys.argv[1:] else MAX_REPEATS)))
