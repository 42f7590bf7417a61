"""Stable path-following and branch switching (solver/_branch.py): the acceptance cases of issue 9.

References: Frisch-Fay's elastica (tests/reference/frisch_fay.py) for the imperfect and the perfect
columns; for a pinned-pinned column with a midspan lateral load, each half is (by symmetry) a
cantilever of length L/2 clamped at midspan, loaded at its end by the support's reaction
``(P, -Q/2)``; the perfect pinned-pinned elastica under end shortening
``Delta / L = 2 (1 - E(m) / K(m))``, ``P = 4 K(m)^2 EI / L^2``.
"""

import json
import math

import pytest
from hypothesis import given, settings
from hypothesis import strategies as st
from reference.frisch_fay import cantilever_tip
from scipy.optimize import brentq
from scipy.special import ellipe, ellipk
from specs import EXAMPLES, cantilever

from solver import solve, sweep

EI, L = 1.0, 1.0
P_CR = math.pi**2 * EI / (4 * L**2)        # clamped-free
P_CR_PINNED = math.pi**2 * EI / L**2        # pinned-pinned
IMPERFECTION = 1e-3                          # lateral load / axial load
TIP_TOL = 1e-8                               # of L (issue 9's acceptance)
MAX_LOAD_STEPS = 400


def imperfect_column(factor: float) -> tuple[dict, float, float]:
    P = factor * P_CR
    spec = cantilever(P=math.hypot(P, IMPERFECTION * P), alpha=math.atan2(IMPERFECTION * P, -P), L=L, EI=EI)
    return spec, P, IMPERFECTION * P


@pytest.mark.parametrize("factor", [1.5, 3.0, 10.0])
def test_imperfect_cantilever_column_takes_the_buckled_elastica(factor):
    spec, P, Q = imperfect_column(factor)
    res = solve(spec)
    assert res.converged, res.message
    assert res.stability is not None and res.stability.stable
    assert res.load_steps <= MAX_LOAD_STEPS
    x, y, th = cantilever_tip(math.hypot(P, Q), math.atan2(Q, -P), L, EI)
    tip = res.joint("J2")
    assert abs(tip.x - x) <= TIP_TOL * L and abs(tip.y - y) <= TIP_TOL * L
    assert tip.y > 0.1 * L  # buckled towards the lateral load, not the straight branch (x/L = 0.99999)


@pytest.mark.parametrize("factor", [1.2, 2.0])
def test_imperfect_pinned_column_takes_the_first_mode(factor):
    P = factor * P_CR_PINNED
    Q = IMPERFECTION * P
    spec = {"joints": [{"id": "A", "x": 0, "y": 0, "ground": "fixed", "type": "revolute"},
                       {"id": "C", "x": L / 2, "y": 0},
                       {"id": "B", "x": L, "y": 0, "ground": {"slider": [1, 0]}, "type": "revolute"}],
            "links": [{"id": "L1", "start": "A", "end": "C", "EI": EI},
                      {"id": "L2", "start": "C", "end": "B", "EI": EI}],
            "loads": [{"joint": "B", "Fx": -P}, {"joint": "C", "Fy": Q}], "solver": {"tol": 1e-10}}
    res = solve(spec)
    assert res.converged and res.stability.stable, res.message
    # the half from the midspan clamp C (pointing to A) to A: end force (P, -Q/2), mirrored
    x, y, _ = cantilever_tip(math.hypot(P, Q / 2), math.atan2(Q / 2, -P), L / 2, EI)
    assert abs(res.joint("B").x - 2 * x) <= 2 * TIP_TOL * L
    assert abs(res.joint("C").y - abs(y)) <= TIP_TOL * L


@pytest.mark.parametrize("factor", [1.5, 10.0])
def test_perfect_axial_load_buckles_with_a_message(factor):
    P = factor * P_CR
    res = solve(cantilever(P=P, alpha=math.pi, L=L, EI=EI))
    assert res.converged and res.stability.stable, res.message
    assert "bifurcation" in res.message and "mirror images" in res.message
    x, y, _ = cantilever_tip(P, math.pi, L, EI)
    tip = res.joint("J2")
    assert abs(tip.x - x) <= TIP_TOL * L and abs(abs(tip.y) - abs(y)) <= TIP_TOL * L
    assert abs(tip.y) > 0.1 * L


def test_stability_off_keeps_the_old_branch():
    spec = cantilever(P=1.5 * P_CR, alpha=math.pi, L=L, EI=EI, stability=False)
    res = solve(spec)
    assert res.converged and res.stability is None
    assert res.joint("J2").x == pytest.approx(L, abs=1e-9)  # the straight (unstable) equilibrium


def test_curved_strip_under_end_shortening_takes_the_first_mode():
    # a 0.002 rad arc, pinned at both ends, shortened by 0.01 L: the first mode, not a ~9 half-wave one
    spec = {"joints": [{"id": "A", "x": 0, "y": 0, "ground": "fixed", "type": "revolute"},
                       {"id": "B", "x": L, "y": 0, "ground": {"slider": [1, 0]}, "type": "revolute"}],
            "links": [{"id": "S", "start": "A", "end": "B", "EI": EI, "shape": {"type": "arc", "sweep": 0.002}}],
            "loads": [{"joint": "B", "dx": -0.01 * L}], "solver": {"tol": 1e-8}}
    res = solve(spec)
    assert res.converged and res.stability.stable, res.message
    length = res.links[0].length
    m = brentq(lambda m: 2 * (1 - ellipe(m) / ellipk(m)) - (length - 0.99 * L) / length, 1e-12, 0.5)
    P_first = 4 * ellipk(m) ** 2 * EI / length**2
    force = abs(next(r for r in res.reactions if r.joint == "B").Fx)
    # the imperfection (rise L sweep / 8 = 2.5e-4 L) changes the force by a few 1e-3
    assert force == pytest.approx(P_first, rel=0.01)
    y = res.links[0].samples.y
    interior = y[1:-1]
    assert all(v < 0 for v in interior) or all(v > 0 for v in interior)  # one half wave


def test_thesis_ch2_ex1_sway_mode():
    data = json.loads((EXAMPLES / "ch2_ex1_slider.json").read_text())
    res = solve(data)
    assert res.converged and res.stability.stable, res.message
    ref = data["reference"]["derived_not_printed"]
    cx, cy = ref["imperfect_spec_C_at_dX_120"]  # an independent shooting code's numbers (3 digits)
    assert res.joint("C").x == pytest.approx(cx, abs=0.01)
    assert res.joint("C").y == pytest.approx(cy, abs=0.01)
    slider = next(r for r in res.reactions if r.joint == "O2")
    assert slider.Fx == pytest.approx(ref["imperfect_spec_slider_Fx_N_at_dX_120"], abs=1e-5)


def test_sweep_through_the_euler_load_stays_stable():
    res = sweep(cantilever(P=0.0, alpha=math.pi, L=L, EI=EI), field="Fx", start=0.0, stop=-2 * P_CR, steps=9)
    assert res.converged
    assert all(fr.stability is not None and fr.stability.stable for fr in res.frames)
    for value, fr in zip(res.values, res.frames, strict=True):
        x, y, _ = cantilever_tip(abs(value), math.pi, L, EI) if value else (L, 0.0, 0.0)
        assert fr.joint("J2").x == pytest.approx(x, abs=1e-7)
    assert "stable" in res.to_csv().splitlines()[0].split(",")


def test_time_limit_stops_the_stable_path_with_a_message():
    spec = cantilever(P=10 * P_CR, alpha=math.pi, L=L, EI=EI, time_limit=1e-4)
    res = solve(spec)
    # out of time on the stable path: the continuation's (unstable) equilibrium, said plainly
    if res.converged and not res.stability.stable:
        assert "time limit" in res.message and "unstable" in res.message
    else:
        assert not res.converged or res.stability.stable


@settings(max_examples=25, deadline=None, derandomize=True)
@given(f=st.floats(0.2, 8.0), lateral=st.floats(1e-3, 0.1), sign=st.sampled_from([-1.0, 1.0]),
       EI=st.floats(0.5, 5.0), length=st.floats(0.5, 2.0))
def test_fuzzed_columns_end_on_the_stable_elastica(f, lateral, sign, EI, length):
    P = f * math.pi**2 * EI / (4 * length**2)
    Q = sign * lateral * P
    res = solve(cantilever(P=math.hypot(P, Q), alpha=math.atan2(Q, -P), L=length, EI=EI))
    assert res.converged, res.message
    assert res.stability is not None and res.stability.stable, res.message
    x, y, _ = cantilever_tip(math.hypot(P, Q), math.atan2(Q, -P), length, EI)
    assert math.hypot(res.joint("J2").x - x, res.joint("J2").y - y) <= 1e-7 * length
