"""Smoke test of the speed/accuracy study (benchmarks/study.py): the quick run writes its charts,
CSVs and doc, every scene and method is there, and every error is finite or the point is marked failed."""

import csv
import math

from benchmarks import peers
from benchmarks.study import FDM_METHOD, OS_METHOD, run


def test_study_quick(tmp_path):
    out = run(quick=True, out_dir=tmp_path)
    img = tmp_path / "img"
    for name in ("study_points.csv", "stability.csv", "stability_sixbar.csv", "model_choice.csv", "model_auto.csv",
                 "study_cantilever_k10.png", "study_sixbar.png", "study_moment_circle.png", "study_arc.png",
                 "study_planar_spring.png", "study_timoshenko.png", "stability_map.png", "stability_sixbar.png",
                 "model_choice.png", "study_sixbar.svg", "stability_map.svg", "stability_sixbar.svg",
                 "headline.png", "headline.svg"):
        assert (img / name).stat().st_size > 0, name
    doc = (tmp_path / "benchmarks.md").read_text()
    assert (img / "stability_column.svg").stat().st_size > 0 and (img / "stability_column.csv").stat().st_size > 0
    assert "img/stability_column.svg" in doc and "Batista (2016)" in doc
    with (img / "stability_column.csv").open() as fh:
        column = list(csv.DictReader(fh))
    # the default lands on the buckled, stable branch past the Euler load (the imperfect elastica)
    assert all(r["class"] == "physical" for r in column if r["method"] == "cmech (stable path)")
    for ref in ("img/study_sixbar.svg", "img/stability_map.svg", "img/stability_sixbar.svg", "img/headline.svg",
                "img/study_arc.svg", "img/study_planar_spring.svg", "img/study_timoshenko.svg"):
        assert ref in doc, ref
    assert "OpenSees / cmech at 1e-06" in doc and "solve_bvp / cmech at 1e-08" in doc
    with (img / "study_points.csv").open() as fh:
        rows = list(csv.DictReader(fh))
    assert len(rows) == len(out["points"]) > 0
    assert {r["scene"] for r in rows} >= {"cantilever k=10", "end moment, full circle", "six-bar Fy=1 N",
                                          "arc (quarter circle) k=3", "planar spring (Ch. 2 Ex. 4)",
                                          "Timoshenko h/L=1/4 k=3"}
    assert {r["method"] for r in rows} >= {"cmech gmsm (tol)", "solve_bvp (tol)", "PRBM", FDM_METHOD, OS_METHOD,
                                           "corotational FE (elements/link)"}
    for r in rows:
        assert r["status"] in ("ok", "failed"), r
        if r["status"] == "ok":
            assert math.isfinite(float(r["error"])) and float(r["median_s"]) > 0, r
    # the default method solves every quick scene, and on the physical branch in both stability maps
    assert all(r["status"] == "ok" for r in rows if r["method"] == "cmech gmsm (tol)")
    assert all(r["class"] == "physical" for r in out["stability"] if r["method"] == "gmsm + continuation")
    assert all(r["class"] == "physical" for r in out["stability_sixbar"] if r["method"] == "gmsm + continuation")
    assert all(r["status"] == "ok" for r in rows if r["method"] == FDM_METHOD and r["scene"] == "cantilever k=10")
    opensees = [r for r in rows if r["method"] == OS_METHOD]
    if peers.opensees_available():
        assert all(r["status"] == "ok" for r in opensees if r["scene"] in ("cantilever k=10", "six-bar Fy=1 N"))
    else:   # without the optional extra the study still runs, OpenSees marked failed
        assert all(r["status"] == "failed" and "not installed" in r["note"] for r in opensees)
