"""Smoke test of the batch benchmark (benchmarks/batch.py, ``cmech bench batch``): the quick mode on a few cases
gives rows with every field and finite numbers, the batch agrees with single ``solve()`` calls of the same cases
(a real comparison: a perturbed column is caught) and with the references, and OpenSees is measured when it is
installed.  No wall-clock assertions: only that the times are positive."""

from __future__ import annotations

import math

import numpy as np
import pytest

from benchmarks import batch, peers

CASES, LOOP, EQUAL = 120, 6, 6
BATCH_FIELDS = ("scene", "workers", "stability", "cases", "ms_per_case", "ms_per_case_min", "repeats", "converged",
                "single")
SUMMARY_FIELDS = ("batch_ms", "batch_serial_ms", "loop_ms", "loop_ratio", "loop_ratio_serial", "opensees_ms",
                  "opensees_ratio", "batch_error", "batch_error_joints", "equality")


def _positive(v: float) -> bool:
    return isinstance(v, float | int) and math.isfinite(v) and v > 0


@pytest.fixture(scope="module")
def rows():
    return batch.run(repeats=1, cases=CASES, loop_cases=LOOP, equal_cases=EQUAL)


def test_rows_have_their_fields(rows):
    kinds = {r["kind"] for r in rows}
    assert {"batch", "loop", "equality", "accuracy", "opensees", "summary", "target", "meta"} <= kinds
    assert rows[-1]["kind"] == "meta" and rows[-1]["quick"] and rows[-1]["seconds"] > 0
    scenes = {"cantilever", "sixbar"}
    runs = [r for r in rows if r["kind"] == "batch"]
    assert {r["scene"] for r in runs} == scenes
    assert {(r["workers"], r["stability"]) for r in runs if r["scene"] == "sixbar"} >= {(1, "track"), (1, "off")}
    for r in runs:
        for f in BATCH_FIELDS:
            assert f in r, (f, r)
        assert r["cases"] == CASES and r["converged"] == CASES, r
        assert _positive(r["ms_per_case"]) and _positive(r["ms_per_case_min"]), r
    for r in (r for r in rows if r["kind"] == "loop"):
        assert r["cases"] == LOOP and r["failed"] == 0 and _positive(r["ms_per_case"]), r
    for s in (r for r in rows if r["kind"] == "summary"):
        for f in SUMMARY_FIELDS:
            assert f in s, (f, s)
        for f in ("batch_ms", "batch_serial_ms", "loop_ms", "loop_ratio", "loop_ratio_serial"):
            assert _positive(s[f]), (f, s)
    targets = [r for r in rows if r["kind"] == "target"]
    assert len(targets) == 10 and all(isinstance(t["met"], bool) for t in targets)
    text = batch.format_rows(rows)
    assert "targets" in text and "cantilever" in text and "sixbar" in text


def test_batch_equals_single_solves_and_references(rows):
    for eq in (r for r in rows if r["kind"] == "equality"):
        assert eq["cases"] == EQUAL
        assert eq["by_config"] and all(math.isfinite(v) for v in eq["by_config"].values()), eq
        assert eq["max_diff"] < 1e-9, eq
    for acc in (r for r in rows if r["kind"] == "accuracy"):
        assert math.isfinite(acc["error"]) and acc["error"] < 1e-6, acc
        assert math.isfinite(acc["error_joints"]) and acc["error_joints"] < 1e-6, acc
    assert next(r for r in rows if r["kind"] == "accuracy" and r["scene"] == "cantilever")["cases"] == CASES


def test_equality_check_is_not_vacuous():
    """The check solves the cases singly: a batch column moved by 1e-7 shows as a 1e-7 difference."""
    bs = next(s for s in batch.scenes() if s.slug == "cantilever")
    F = np.linspace(batch.LOW, batch.HIGH, 40)
    _, res = batch.time_batch(bs, F, 1, False, 1)
    assert batch.equality(bs, F, {(1, "off"): res}, 4)["max_diff"] < 1e-9
    res.columns["joint.J2.y"] = res.columns["joint.J2.y"] + 1e-7
    assert batch.equality(bs, F, {(1, "off"): res}, 4)["max_diff"] == pytest.approx(1e-7, rel=1e-3)


def test_opensees_rows(rows):
    for r in (r for r in rows if r["kind"] == "opensees"):
        s = next(x for x in rows if x["kind"] == "summary" and x["scene"] == r["scene"])
        if peers.opensees_available():
            assert r["status"] == "ok", r
            assert isinstance(r["elements"], int) and r["error"] <= batch.EQUAL_ACCURACY and _positive(r["ms"]), r
            assert _positive(s["opensees_ratio"]) and _positive(s["opensees_ratio_serial"]), s
        else:
            assert r["status"] == "OpenSees not installed" and s["opensees_ratio"] is None
