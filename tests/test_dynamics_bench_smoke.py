"""Smoke test of the dynamics benchmark (benchmarks/dynamics.py, ``cmech bench dynamics``): the quick mode gives
rows with every field, cmech's errors shrink as its time step and its mass nodes are refined, the peers' rows
are there when OpenSees is installed, and the doc and the chart are written when asked.  No wall-clock
assertions: only that the times are positive."""

from __future__ import annotations

import math

import pytest

from benchmarks import dynamics, peers
from benchmarks.dynamics import format_rows, run

RUN_FIELDS = ("peer", "ppp", "dt", "nodes", "knob", "wall_s", "wall_min_s", "reps", "status", "frames", "period_s",
              "period_error", "tip_error", "front_period_error", "front_tip_error")
CASE2_FIELDS = ("peer", "knob", "dt", "nodes", "wall_s", "status", "period_s", "vs_cmech")
CASE3_FIELDS = ("dt", "status", "steps", "wall_s", "work_J", "balance_error_J", "balance_relative")


@pytest.fixture(scope="module")
def quick(tmp_path_factory):
    out = tmp_path_factory.mktemp("dynamics")
    return run(repeats=1, out_dir=out), out


def test_rows_have_their_fields(quick):
    rows, _ = quick
    kinds = {r["kind"] for r in rows}
    assert {"case1_ref", "case1", "case1_equal", "case2", "case3", "meta"} <= kinds
    meta = next(r for r in rows if r["kind"] == "meta")
    assert meta["quick"] and meta["seconds"] > 0
    for r in (r for r in rows if r["kind"] == "case1"):
        for f in RUN_FIELDS:
            assert f in r, (f, r)
        assert r["status"] == "completed", r
        assert math.isfinite(r["wall_s"]) and r["wall_s"] > 0 and r["reps"] == 1
        assert math.isfinite(r["period_error"]) and 0 < r["tip_error"] < 0.1
    for r in (r for r in rows if r["kind"] == "case2"):
        for f in CASE2_FIELDS:
            assert f in r, (f, r)
        if r["scheme"] == "thesis":  # (the thesis' Newmark sigma 0.005 at the example's step: where it breaks)
            assert r["status"] == "failed" and "did not converge" in r["message"], r
            continue
        assert r["status"] == "completed" and 0.45 < r["period_s"] < 0.5
    for r in (r for r in rows if r["kind"] == "case3"):
        for f in CASE3_FIELDS:
            assert f in r, (f, r)
        assert r["status"] == "completed" and r["work_J"] > 100 and abs(r["balance_relative"]) < 0.02
    equal = [r for r in rows if r["kind"] == "case1_equal"]
    assert equal and all(set(dynamics.PEERS) <= set(r) for r in equal)


def test_cmech_errors_shrink_with_its_knobs(quick):
    rows, _ = quick
    cm = [r for r in rows if r["kind"] == "case1" and r["peer"] == "cmech"]
    nodes = sorted({r["nodes"] for r in cm})
    ppps = sorted({r["ppp"] for r in cm})
    assert len(nodes) >= 2 and len(ppps) >= 3
    at = {(r["nodes"], r["ppp"]): r for r in cm}
    for n in nodes:   # a shorter time step: both errors shrink
        for coarse, fine in zip(ppps, ppps[1:], strict=False):
            a, b = at[(n, coarse)], at[(n, fine)]
            assert abs(b["period_error"]) < abs(a["period_error"]), (a, b)
            assert b["tip_error"] < a["tip_error"], (a, b)
    # the mass at the nodes (Gregory's weights, O(N^-4)) leaves no visible spatial error: at every mesh the period
    # error is Newmark's elongation (omega dt)^2 / 12 (to 2 %, its next term and the fit), and so is the
    # reference's (its elongation is small: to 30 % of it, or the fit's ~2e-6)
    for r in cm:
        if r["ppp"] >= 50:
            elongation = (2 * math.pi * r["dt"] / dynamics.T1) ** 2 / 12
            assert abs(r["period_error"] / elongation - 1) < 0.02, (r, elongation)
    ref = next(r for r in rows if r["kind"] == "case1_ref" and r["what"] == "reference")
    predicted = (2 * math.pi * ref["dt"] / dynamics.T1) ** 2 / 12
    assert abs(ref["period_error"] - predicted) < 0.3 * predicted + 2e-6, (ref, predicted)


def test_peers_and_outputs(quick):
    rows, out = quick
    runs = [r for r in rows if r["kind"] == "case1"]
    if peers.opensees_available():
        assert {"OpenSees lumped", "OpenSees consistent"} <= {r["peer"] for r in runs}
        # an independent method agrees with cmech's reference as it is refined
        cons = sorted((r for r in runs if r["peer"] == "OpenSees consistent"), key=lambda r: (r["nodes"], r["ppp"]))
        assert cons[-1]["tip_error"] < cons[0]["tip_error"]
        assert all("vs_OpenSees" in r for r in rows if r["kind"] == "case2")
    assert all(r["peer"] != "PyElastica" for r in runs)   # (full run only)
    assert any(r["front_period_error"] for r in runs) and any(r["front_tip_error"] for r in runs)
    text = format_rows(rows)
    assert "case 1 runs" in text and "four-bar" in text and "targets:" in text
    doc = (out / "dynamics.md").read_text()
    assert "## Targets" in doc and "## Case 2" in doc
    try:
        import matplotlib  # noqa: F401
    except ImportError:
        return
    assert (out / "img" / "dynamics.png").stat().st_size > 0
    assert (out / "img" / "dynamics_large.png").stat().st_size > 0
    assert "img/dynamics.png" in doc
