"""Smoke test of the scaling study (benchmarks/scaling.py, ``cmech bench scaling``): the quick mode on two
tiny sizes gives rows with every field, cmech at or below 1e-6 where it reports a point, fits, the BLAS-thread
rows, and writes the doc and the chart when asked."""

import math

from benchmarks import peers
from benchmarks.scaling import TARGET, format_rows, run

SIZE_FIELDS = ("scene", "links", "joints", "unknowns", "repeats", "ref_status", "ref_estimate", "cmech_tol",
               "cmech_error", "cmech_error_nostab", "warm_ms", "warm_nostab_ms", "cold_ms", "cold_nostab_ms",
               "os_elements", "os_error", "os_ms", "ratio_warm", "ratio_cold")


def test_scaling_quick(tmp_path):
    rows = run(repeats=2, chains=[2], ladders=[1], out_dir=tmp_path)
    sizes = [r for r in rows if r["kind"] == "size"]
    assert [(r["scene"], r["links"]) for r in sizes] == [("chain", 2), ("ladder", 3)]
    for r in sizes:
        for f in SIZE_FIELDS:
            assert f in r, (f, r)
        assert r["ref_status"] == "converged" and r["ref_estimate"] < 1e-10
        assert r["cmech_tol"] is not None and r["cmech_error"] <= TARGET and r["cmech_error_nostab"] <= TARGET
        for k in ("warm_ms", "warm_nostab_ms", "cold_ms", "cold_nostab_ms"):
            assert math.isfinite(r[k]) and r[k] > 0, (k, r)
        if peers.opensees_available():
            assert r["os_elements"] and r["os_error"] <= TARGET and r["ratio_warm"] > 0, r
            assert r["check_richardson_error"] < 1e-6, r   # the reference against OpenSees
        else:
            assert r["os_elements"] is None and "not installed" in r["os_note"]
    assert {r["scene"] for r in rows if r["kind"] == "fit"} == {"chain", "ladder"}
    blas = [r for r in rows if r["kind"] == "blas"]
    assert {(r["links"], r["mode"]) for r in blas} == {(n, m) for n in (40, 66)
                                                       for m in ("one thread (default)", "limit off")}
    assert all(r["cold_ms"] > 0 for r in blas)
    text = format_rows(rows)
    assert "| chain | 2 |" in text and "BLAS threads" in text
    assert (tmp_path / "img" / "scaling.png").stat().st_size > 0
    doc = (tmp_path / "scaling.md").read_text()
    assert "img/scaling.png" in doc and "## Targets" in doc
