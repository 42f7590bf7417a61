"""Every example spec and script is smoke-run; references where the thesis prints numbers."""

import json
import math
import re
import runpy
import sys

import numpy as np
import pytest
from reference.frisch_fay import cantilever_tip
from specs import EXAMPLES

from solver import build_model, solve
from solver._units import FORCE_UNITS, LENGTH_UNITS

SPECS = sorted(EXAMPLES.glob("*.json"))
SCRIPTS = sorted(EXAMPLES.glob("*.py"))


STATIC_SPECS = [p for p in SPECS if json.loads(p.read_text()).get("analysis") != "dynamic"]
DYNAMIC_SPECS = [p for p in SPECS if p not in STATIC_SPECS]


@pytest.mark.parametrize("path", DYNAMIC_SPECS, ids=[p.stem for p in DYNAMIC_SPECS])
def test_dynamic_example_runs_its_first_steps(path):
    # a smoke run of the first 20 steps (tests/dynamics checks the motions against references)
    from solver.dynamics import simulate

    spec = json.loads(path.read_text())
    tg = spec["dynamics"]["time"]
    tg["end"] = 20 * tg["step"]
    hist = simulate(spec)
    assert hist.completed, hist.message
    assert hist.steps == 20 and len(hist.frames) >= 2
    scale = max(float(np.max(np.abs(hist.energy[k]))) for k in ("strain", "work_loads", "work_prescribed",
                                                                 "kinetic_y", "kinetic_masses"))
    assert abs(hist.energy["balance_error"][-1]) <= 0.02 * scale


@pytest.mark.parametrize("path", STATIC_SPECS, ids=[p.stem for p in STATIC_SPECS])
def test_example_solves_and_balances(path):
    spec = json.loads(path.read_text())
    model = build_model(spec)
    assert model.n_unknowns == len(model.rows)
    ref = spec.get("reference") or {}
    if "equations" in ref:
        assert len(model.rows) == ref["equations"] and model.n_unknowns == ref["unknowns"]
    res = solve(spec)
    assert res.converged, res.message
    assert res.error_estimate is None or res.error_estimate <= res.tol
    if spec.get("analysis", "forward") == "forward":
        # global equilibrium: support reactions balance the applied loads (forces and moments about O)
        fx = sum(r.Fx for r in res.reactions)
        fy = sum(r.Fy for r in res.reactions)
        mz = sum(r.M + res.joint(r.joint).x * r.Fy - res.joint(r.joint).y * r.Fx for r in res.reactions)
        for ld in spec["loads"]:
            j = res.joint(ld["joint"])
            lx, ly = ld.get("Fx") or 0.0, ld.get("Fy") or 0.0
            if ld.get("follower"):  # turned with the joint
                c, s = math.cos(j.rotation), math.sin(j.rotation)
                lx, ly = lx * c - ly * s, lx * s + ly * c
            fx, fy = fx + lx, fy + ly
            mz += (ld.get("M") or 0.0) + j.x * ly - j.y * lx
        dfx, dfy, dmz = _distributed_resultant(spec, res)
        fx, fy, mz = fx + dfx, fy + dfy, mz + dmz
        scale = 1.0 + max(abs(r.Fx) + abs(r.Fy) for r in res.reactions)
        size = max(max(abs(j.x), abs(j.y)) for j in res.joints)
        assert abs(fx) <= 1e-8 * scale and abs(fy) <= 1e-8 * scale
        assert abs(mz) <= 1e-8 * scale * size


def _distributed_resultant(spec: dict, res) -> tuple[float, float, float]:
    """Force and moment about O of every line load and self-weight, on the result's deformed samples
    (Simpson's rule; formulas evaluated by the spec's own whitelisted parser)."""
    from scipy.integrate import simpson

    from solver._expr import parse_formula

    units = spec.get("units", {})
    per_si = FORCE_UNITS[units.get("force", "N")] / LENGTH_UNITS[units.get("length", "m")]  # N/m per spec unit
    fx = fy = mz = 0.0
    for link, lr in zip(spec["links"], res.links, strict=True):
        ll = link.get("line_load") or {}
        sec = link.get("section") or {}
        smp = lr.samples
        u, x, y = np.asarray(smp.u), np.asarray(smp.x), np.asarray(smp.y)

        def value(v, u=u):  # noqa: ANN001, ANN202
            return parse_formula(v)(u) if isinstance(v, str) else np.full_like(u, v or 0.0)
        qx, qy = value(ll.get("qx")), value(ll.get("qy"))
        if spec.get("gravity") and "rho" in sec:
            area = sec.get("A", sec.get("b", 0.0) * sec.get("h", 0.0)) * LENGTH_UNITS[units.get("length", "m")] ** 2
            qx = qx + sec["rho"] * area * spec["gravity"][0] / per_si
            qy = qy + sec["rho"] * area * spec["gravity"][1] / per_si
        length = lr.length
        fx += length * float(simpson(qx, x=u))
        fy += length * float(simpson(qy, x=u))
        mz += length * float(simpson(x * qy - y * qx, x=u))
        p = ll.get("normal") or 0.0
        if p:  # P (-dy, dx) per deformed length: exact from the end points
            fx -= p * (y[-1] - y[0])
            fy += p * (x[-1] - x[0])
            mz += p * 0.5 * ((x[-1] ** 2 - x[0] ** 2) + (y[-1] ** 2 - y[0] ** 2))
    return fx, fy, mz


@pytest.mark.parametrize("path", SCRIPTS, ids=[p.stem for p in SCRIPTS])
def test_example_script_runs(path, monkeypatch, capsys):
    monkeypatch.setattr(sys, "argv", [str(path)])
    runpy.run_path(str(path), run_name="__main__")
    assert capsys.readouterr().out.strip()


def test_table_2_3_cantilever_against_frisch_fay():
    res = solve(EXAMPLES / "ch2_table2_3_cantilever.json")
    x, y, th = cantilever_tip(15.0, math.pi / 2, 0.1016, 0.08)
    tip = res.joint("C")
    assert math.hypot(tip.x - 1e3 * x, tip.y - 1e3 * y) <= 1e-9 * 101.6
    assert tip.rotation == pytest.approx(th, abs=1e-9)


def test_planar_spring_stiffness_matches_thesis():
    mod = runpy.run_path(str(EXAMPLES / "planar_spring_stiffness.py"))
    # thesis Fig. 2.10: "approximate the spring constant to be 3.2667e4 N/m" (a linear fit of a
    # slightly stiffening curve); the tangent stiffness at zero load agrees to 0.3 %
    assert mod["stiffness"]() == pytest.approx(3.2667e4, rel=5e-3)


def test_parallel_mechanism_linear_limit_and_tilt():
    spec = json.loads((EXAMPLES / "ch2_ex2_parallel.json").read_text())
    spec["checks"] = {}
    spec["loads"] = [{"joint": "A", "dx": 1e-4}]
    small = solve(spec)
    EI, L = 300000.0, 25.4
    reaction = next(r for r in small.reactions if r.joint == "A")
    # two fixed-guided beams: P = 2 * 12 EI / L^3 * dX in the small-deflection limit
    assert reaction.Fx == pytest.approx(24 * EI / L**3 * 1e-4, rel=1e-5)
    spec["loads"] = [{"joint": "A", "dx": 15.0}]
    big = solve(spec)
    # the thesis: "as dX increases, the rigid link would tilt (A is higher than B)"
    assert big.joint("A").dy > big.joint("B").dy
    assert np.isfinite(big.joint("B").rotation)


def test_heavy_column_buckles_at_greenhills_load():
    spec = json.loads((EXAMPLES / "heavy_column_greenhill.json").read_text())
    res = solve(spec)
    found = re.search(r"bifurcation point at load factor ([0-9.]+)", res.message)
    assert found and res.stability.stable
    assert float(found.group(1)) == pytest.approx(spec["reference"]["critical_load_factor"], rel=1e-6)
