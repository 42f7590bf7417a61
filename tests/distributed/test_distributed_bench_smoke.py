"""Smoke test of the scale-out benchmark (benchmarks/distributed.py, ``cmech bench distributed``): tiny batches
on clusters of one and two workers give rows with every field and answers equal to the in-process batch.
No wall-clock assertions: only that the times are positive."""

from __future__ import annotations

import math

import pytest

pytest.importorskip("distributed")

from benchmarks.distributed import format_rows, run  # noqa: E402

RUN_FIELDS = ("scene", "cases", "workers", "chunks", "first_s", "run_s", "run_min_s", "reps", "ms_per_case", "speedup",
              "vs_serial", "max_dev", "converged")


def test_distributed_bench_tiny():
    rows = run(repeats=1, load_cases=200, structural_cases=12)
    kinds = [r["kind"] for r in rows]
    assert kinds.count("cluster") == 2 and kinds.count("run") == 4 and kinds[-1] == "meta"
    for r in (r for r in rows if r["kind"] == "cluster"):
        assert r["startup_s"] > 0 and r["warm_s"] > 0
    for r in (r for r in rows if r["kind"] == "run"):
        for f in RUN_FIELDS:
            assert f in r, (f, r)
        assert r["converged"] == r["cases"] and r["max_dev"] < 1e-10, r
        assert r["run_s"] > 0 and math.isfinite(r["speedup"]) and r["reps"] == 1
    assert {(r["scene"], r["workers"]) for r in rows if r["kind"] == "run"} == {
        (s, w) for s in ("loads", "structural") for w in (1, 2)}
    text = format_rows(rows)
    assert "| loads | 200 | 2 |" in text and "cluster start s" in text and "in-process solve_batch" in text
