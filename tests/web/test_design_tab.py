"""The editor's Design tab (a design optimization by POST /api/optimize), driven in Chromium as a user would: the
thesis' 2-term grasper link opened from a file, the variables, objective and constraint chosen in the form, the run
streamed (the objective plotted by iteration), the result table and the overlay of the start's and the optimum's
shapes, Apply; the design block kept in the spec (and a spec with one fills the form); a bad constraint's error
next to it. Shares the session's server and browser."""

from __future__ import annotations

import json
from pathlib import Path

import pytest
from test_designer import UNLABELED
from webtools import open_spec_file, spec_of, tid, wait_current

RUN_TIMEOUT = 25_000  # ms: the optimization itself takes about 0.2 s (the server's first call imports scipy)


def grasper(sine: tuple[float, float] = (1.1, 0.7)) -> dict:
    """The grasper link of thesis Section 5.6 (Table 5.7) with a 2-term Fourier shape and no length of its own:
    from (1.1, 0.7) the design of Table 5.8 (min tip Fy, length <= 85 mm) ends at (1.1419, 0.7806)."""
    return {
        "name": "grasper link 2-term",
        "units": {"length": "m", "force": "N"},
        "joints": [{"id": "B", "x": 0.0, "y": 0.0, "type": "clamped", "ground": "fixed"},
                   {"id": "T", "x": 0.0508, "y": 0.0, "type": "clamped"}],
        "links": [{"id": "L1", "start": "B", "end": "T", "shape": {"type": "fourier", "sine": list(sine)},
                   "section": {"E": 2.62e9, "b": 0.04572, "h": 0.001016}}],
        "loads": [{"joint": "T", "dx": 0.0, "dy": 0.0127, "rotation": 0.0}],
        "solver": {"method": "gmsm", "tol": 1e-8, "model": "elastica"},
    }


DESIGN = {"variables": [{"path": "links[0].shape.sine[0]", "min": 0.2, "max": 2.0},
                        {"path": "links[0].shape.sine[1]", "min": -0.5, "max": 2.0}],
          "objective": {"quantity": "reaction.T.Fy", "sense": "min"},
          "constraints": [{"quantity": "link.L1.length", "max": 0.085}]}


def design(pg) -> dict:
    return pg.evaluate("window.cmech.design()")


def fill(pg, testid: str, value: str) -> None:
    pg.fill(tid(testid), value)
    pg.press(tid(testid), "Enter")


def run(pg) -> dict:
    pg.click(tid("design-run"))
    pg.wait_for_function("(() => { const d = window.cmech.design(); return !d.running && (d.status !== null "
                         "|| d.errors.length > 0); })()", timeout=RUN_TIMEOUT)
    return design(pg)


def test_design_tab_optimizes_the_grasper_and_applies_it(page, tmp_path: Path):
    open_spec_file(page, tmp_path / "grasper.json", grasper())
    wait_current(page)
    page.click(tid("tab-design"))
    assert page.is_visible(tid("design")) and not page.is_visible(tid("canvas"))
    assert page.is_visible(tid("design-no-variables"))
    # the variables: both sine coefficients, bounds pre-filled (±50 %) and then set
    page.click(tid("design-add-variable"))
    options = page.eval_on_selector(tid("design-var-0-path"), "s => [...s.options].map(o => o.value)")
    assert {"links[0].shape.sine[0]", "links[0].shape.sine[1]", "links[0].section.h", "joints[1].x",
            "loads[0].dy"} <= set(options)
    page.select_option(tid("design-var-0-path"), "links[0].shape.sine[0]")
    assert spec_of(page)["design"]["variables"] == [{"path": "links[0].shape.sine[0]", "min": 0.55, "max": 1.65}]
    fill(page, "design-var-0-min", "0.2")
    fill(page, "design-var-0-max", "2")
    page.click(tid("design-add-variable"))
    page.select_option(tid("design-var-1-path"), "links[0].shape.sine[1]")
    fill(page, "design-var-1-min", "-0.5")
    fill(page, "design-var-1-max", "2")
    # the objective and the constraint
    objectives = page.eval_on_selector(tid("design-objective"), "s => [...s.options].map(o => o.value)")
    assert "reaction.T.Fy" in objectives and "reaction.B.M" in objectives and "link.L1.max_stress" in objectives
    assert "reaction.T.Fy" == page.eval_on_selector(tid("design-objective"), "s => s.value")  # (the default)
    page.select_option(tid("design-objective"), "reaction.T.Fy")
    page.select_option(tid("design-sense"), "min")
    page.click(tid("design-add-constraint"))
    page.select_option(tid("design-con-0-quantity"), "link.L1.length")
    fill(page, "design-con-0-max", "0.085")
    assert spec_of(page)["design"] == DESIGN  # (the design block is in the spec: saved and shared with it)
    assert page.evaluate(UNLABELED) == []
    # run it: the objective is plotted by iteration, the result tabled, the shapes overlaid
    state = run(page)
    assert state["status"] == "converged", state
    assert state["iterations"] >= 2 and state["points"] >= 3  # (the start, and each iteration)
    assert page.locator(f"{tid('design-plot')} circle").count() == state["points"]
    assert int(page.get_attribute(tid("design-plot-line"), "data-points")) >= 2
    assert page.locator(tid("design-log-line")).count() == state["iterations"]
    assert page.text_content(tid("design-progress")).endswith("time limit 120 s")
    values = [v["value"] for v in state["variables"]]
    assert values == pytest.approx([1.1419, 0.7806], abs=5e-4)
    shown = [float(page.text_content(tid(f"design-result-var-{k}-value"))) for k in range(2)]
    assert [round(x, 2) for x in shown] == [1.14, 0.78]
    assert float(page.text_content(tid("design-result-var-0-start"))) == 1.1
    assert float(page.text_content(tid("design-result-objective-value"))) == pytest.approx(6.2993, abs=1e-3)
    assert float(page.text_content(tid("design-result-objective-start"))) == pytest.approx(7.1199, abs=1e-3)
    assert page.text_content(tid("design-result-con-0-met")) == "met"
    assert state["overlay"] and page.is_visible(tid("design-overlay"))
    for run_name in ("start", "optimum"):
        for which in ("undeformed", "deformed"):
            line = tid(f"design-overlay-{run_name}-{which}-L1")
            assert int(page.get_attribute(line, "data-samples")) > 10, line
    assert page.get_attribute(tid("design-overlay-start-deformed-L1"), "stroke-dasharray")  # dashed start
    assert not page.get_attribute(tid("design-overlay-optimum-deformed-L1"), "stroke-dasharray")  # solid optimum
    start_pts = page.get_attribute(tid("design-overlay-start-undeformed-L1"), "points")
    assert start_pts != page.get_attribute(tid("design-overlay-optimum-undeformed-L1"), "points")
    # Apply: the optimized coefficients are the spec's (one undoable edit), solved again
    undo = page.evaluate("window.cmech.history().undo")
    page.click(tid("design-apply"))
    sine = spec_of(page)["links"][0]["shape"]["sine"]
    assert sine == pytest.approx(values, rel=1e-12) and [round(x, 3) for x in sine] == [1.142, 0.781]
    assert spec_of(page)["design"] == DESIGN and page.is_visible(tid("design-applied"))
    assert page.evaluate("window.cmech.history().undo") == undo + 1
    wait_current(page)
    fy = page.evaluate("window.cmech.result().reactions.find(r => r.joint === 'T').Fy")
    assert fy == pytest.approx(state["objective"]["value"], rel=1e-6)
    # a shared link keeps the design block
    page.click(tid("share"))
    page.wait_for_function("location.hash.startsWith('#spec=')")
    shared = page.evaluate("async () => (await import('/share.js')).specFromHash(location.hash)")
    assert shared["design"] == DESIGN and shared["links"][0]["shape"]["sine"] == sine


def test_a_spec_with_a_design_fills_the_form_and_a_bad_constraint_is_shown(page, tmp_path: Path):
    spec = grasper() | {"design": json.loads(json.dumps(DESIGN)) | {"method": "trust-constr", "multistart": 2}}
    spec["design"]["variables"][1]["path"] = "links[L1].shape.sine[1]"  # (a path may name the link by its id)
    open_spec_file(page, tmp_path / "designed.json", spec)
    page.click(tid("tab-design"))
    assert page.eval_on_selector(tid("design-var-1-path"), "s => s.value") == "links[0].shape.sine[1]"
    assert page.get_attribute(tid("design-var-1-path"), "class") is None  # (known: not marked)
    assert page.text_content(tid("design-var-1-value")) == "0.7"
    assert page.input_value(tid("design-var-1-min")) == "-0.5" and page.input_value(tid("design-var-0-max")) == "2"
    assert page.eval_on_selector(tid("design-objective"), "s => s.value") == "reaction.T.Fy"
    assert page.eval_on_selector(tid("design-con-0-quantity"), "s => s.value") == "link.L1.length"
    assert page.input_value(tid("design-con-0-max")) == "0.085"
    assert page.eval_on_selector(tid("design-method"), "s => s.value") == "trust-constr"
    assert page.input_value(tid("design-multistart")) == "2"
    # a second constraint whose bounds exclude each other: the server's 422 is shown next to it
    page.click(tid("design-add-constraint"))
    page.select_option(tid("design-con-1-quantity"), "joint.T.rotation")
    fill(page, "design-con-1-min", "1")
    fill(page, "design-con-1-max", "0")
    state = run(page)
    assert state["status"] is None and state["errors"], state
    (error,) = state["errors"]
    assert error["field"] == "design.constraints[1]" and "above max" in error["message"], error
    shown = page.locator(tid("design-error-constraints[1]"))
    assert shown.count() == 1 and "design.constraints[1]" in shown.text_content()
    row = page.locator(tid("design-con-1"))
    assert shown.bounding_box()["y"] > row.bounding_box()["y"]  # (just under its row)
    # fixed: the error goes; removing the variables removes the design block (the form keeps the rest)
    page.click(tid("design-con-1-delete"))
    assert page.locator(tid("design-error-constraints[1]")).count() == 0
    page.click(tid("design-var-1-delete"))
    page.click(tid("design-var-0-delete"))
    assert "design" not in spec_of(page)
    assert page.eval_on_selector(tid("design-objective"), "s => s.value") == "reaction.T.Fy"
    page.click(tid("design-add-variable"))
    kept = spec_of(page)["design"]
    assert kept["constraints"] == DESIGN["constraints"] and kept["method"] == "trust-constr"
    assert page.evaluate(UNLABELED) == []
    page.click(tid("undo"))  # (the design block was one edit)
    assert "design" not in spec_of(page)


def test_stop_aborts_a_long_run(page, tmp_path: Path):
    failed: list[str] = []
    page.on("requestfailed", lambda r: failed.append(r.url) if r.url.endswith("/api/optimize") else None)
    spec = grasper() | {"design": json.loads(json.dumps(DESIGN)) | {"multistart": 100}}  # (101 runs: tens of s)
    open_spec_file(page, tmp_path / "long.json", spec)
    page.click(tid("tab-design"))
    page.click(tid("design-run"))
    page.wait_for_function("window.cmech.design().iterations >= 3", timeout=RUN_TIMEOUT)
    assert design(page)["running"] and page.is_enabled(tid("design-stop")) and not page.is_enabled(tid("design-run"))
    page.click(tid("design-stop"))
    page.wait_for_function("!window.cmech.design().running", timeout=RUN_TIMEOUT)
    state = design(page)
    assert state["status"] == "stopped" and state["iterations"] >= 3 and state["variables"] is None, state
    assert not page.is_enabled(tid("design-apply"))  # (no result to apply)
    assert page.locator(tid("design-plot-point")).count() == state["iterations"]
    page.wait_for_timeout(50)
    assert failed, "the request was not aborted"
