"""The Simo-Reissner link models ("extensible", "reissner" = "timoshenko") against published and
closed-form references, and an independent integration.

- Batista (2016), Reissner's finite-strain cantilever: L = 1, EI = 10, a dead tip load P = 10
  along +y, axially rigid, GA = 500, 50, 10, 5 (the issue's table, 9 digits).
- An axially loaded bar: ``x_tip = L (1 + P / EA)`` exactly.
- Haringx's buckling load of a shear-flexible, axially rigid cantilever column:
  ``P + P^2 / GA = pi^2 EI / (4 L^2)`` (the second variation with the shear minimized pointwise).
- An inclined tip load with both EA and GA: scipy's ``solve_bvp`` on the same equations.
"""

import math

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st
from scipy.integrate import solve_bvp

from solver import assess_stability, solve
from solver._shooting import problem_for
from solver._solve import cached_model

BATISTA = [  # GA, x_L - L, y_L
    (500.0, -0.061315658, 0.317813874),
    (50.0, -0.103284917, 0.465413303),
    (10.0, -0.252136606, 1.167095878),
    (5.0, -0.376121399, 2.104087473),
]
PRINTED = 1e-9  # the table's last digit


def cantilever(EI=1.0, L=1.0, Fx=0.0, Fy=0.0, model="reissner", tol=1e-10, **link) -> dict:
    return {"joints": [{"id": "A", "x": 0.0, "y": 0.0, "ground": "fixed"}, {"id": "B", "x": L, "y": 0.0}],
            "links": [{"id": "L", "start": "A", "end": "B", "EI": EI, **link}],
            "loads": [{"joint": "B", "Fx": Fx, "Fy": Fy}], "solver": {"tol": tol, "model": model}}


@pytest.mark.parametrize("GA, dx, dy", BATISTA)
@pytest.mark.parametrize("model", ["reissner", "timoshenko", "auto"])
def test_batista_finite_strain_cantilever(GA, dx, dy, model):
    res = solve(cantilever(EI=10.0, Fy=10.0, GA=GA, model=model))
    assert res.converged and res.links[0].model == "reissner", (res.message, res.links[0].reason)
    tip = res.joint("B")
    assert tip.dx == pytest.approx(dx, abs=PRINTED)
    assert tip.dy == pytest.approx(dy, abs=PRINTED)
    # Reissner's centre line stretches: it reaches far beyond the inextensible shear model's tip
    if GA == 5.0:
        assert tip.dy > 2.0


def test_thesis_shear_model_is_kept_separately():
    # the thesis' Eq. 5.1d keeps the centre line inextensible: at GA = 5 it cannot reach Reissner's 2.10 L
    res = solve(cantilever(EI=10.0, Fy=10.0, GA=5.0, model="thesis-shear"))
    assert res.links[0].model == "thesis-shear"
    assert res.joint("B").dy < 1.0


@pytest.mark.parametrize("P", [-0.2, 0.5, 3.0])
def test_axial_bar_stretches_by_P_over_EA(P):
    EA = 40.0
    for model in ("extensible", "auto"):
        res = solve(cantilever(Fx=P, EA=EA, model=model, tol=1e-12))
        assert res.links[0].model == "extensible"  # no GA: axial strain only
        assert res.joint("B").dx == pytest.approx(P / EA, abs=1e-12)
        assert res.links[0].samples.N[0] == pytest.approx(P, rel=1e-12)


def test_auto_keeps_the_inextensible_model_where_strain_is_below_tol():
    stiff = solve(cantilever(Fy=0.5, EA=1e12, model="auto", tol=1e-8))
    assert stiff.links[0].model == "elastica" and "axial strain" in stiff.links[0].reason
    soft = solve(cantilever(Fy=0.5, Fx=2.0, EA=50.0, model="auto", tol=1e-8))
    assert soft.links[0].model == "extensible"


def _bvp_tip(EI, EA, GA, Fx, Fy, L=1.0):
    ca, cg = 1.0 / EA, 1.0 / GA

    def f(s, Y):
        psi, M = Y[0], Y[1]
        c, sn = np.cos(psi), np.sin(psi)
        N, V = Fx * c + Fy * sn, Fy * c - Fx * sn
        xp = (1 + ca * N) * c - cg * V * sn
        yp = (1 + ca * N) * sn + cg * V * c
        return np.vstack([M / EI, Fx * yp - Fy * xp, xp, yp])

    s = np.linspace(0, L, 101)
    Y = np.zeros((4, s.size))
    Y[2] = s
    sol = solve_bvp(f, lambda a, b: np.array([a[0], b[1], a[2], a[3]]), s, Y, tol=1e-11, max_nodes=100000)
    assert sol.status == 0
    return sol.y[2, -1], sol.y[3, -1]


@pytest.mark.parametrize("Fx, Fy", [(1.5, 2.0), (-0.8, 3.0), (2.0, -4.0)])
def test_inclined_load_with_axial_and_shear_strain_matches_solve_bvp(Fx, Fy):
    EI, EA, GA = 1.0, 8.0, 5.0
    res = solve(cantilever(EI=EI, EA=EA, GA=GA, Fx=Fx, Fy=Fy, tol=1e-11))
    assert res.converged and res.links[0].model == "reissner"
    x, y = _bvp_tip(EI, EA, GA, Fx, Fy)
    assert res.joint("B").x == pytest.approx(x, abs=1e-8)
    assert res.joint("B").y == pytest.approx(y, abs=1e-8)
    assert res.stability.stable


def _haringx(EI, GA, L=1.0):
    P_E = math.pi**2 * EI / (4 * L**2)
    return GA * (math.sqrt(1 + 4 * P_E / GA) - 1) / 2


@pytest.mark.parametrize("factor, negative", [(0.97, 0), (1.03, 1)])
def test_haringx_buckling_of_a_shear_flexible_column(factor, negative):
    EI, GA = 1.0, 3.0
    P = factor * _haringx(EI, GA)
    spec = cantilever(EI=EI, GA=GA, Fx=-P, tol=1e-10)
    spec["solver"]["stable_path"] = False
    res = solve(spec)
    assert res.joint("B").dy == pytest.approx(0.0, abs=1e-12)  # the straight equilibrium
    model, _ = cached_model(spec)
    info = assess_stability(model, problem_for(model, res._state.disc), res._state.z)
    assert info.negative_modes == negative
    # (the Euler load of the same column without shear is well above: shear lowers it)
    assert _haringx(EI, GA) < math.pi**2 * EI / 4


def _half_beam_bvp(EI, EA, L, F):
    """The half of a clamped-clamped beam under a central force ``F`` (down): clamped at s = 0, at midspan
    zero slope and no horizontal motion (symmetry), end force ``(h, -F/2)`` with ``h`` unknown."""
    ca, v = 1.0 / EA, -F / 2

    def f(s, Y, p):
        h = p[0]
        c, sn = np.cos(Y[0]), np.sin(Y[0])
        N = h * c + v * sn
        xp, yp = (1 + ca * N) * c, (1 + ca * N) * sn
        return np.vstack([Y[1] / EI, h * yp - v * xp, xp, yp])

    def bc(a, b, p):
        return np.array([a[0], a[2], a[3], b[0], b[2] - L / 2])

    s = np.linspace(0, L / 2, 101)
    Y = np.zeros((4, s.size))
    Y[2] = s
    sol = solve_bvp(f, bc, s, Y, p=[1.0], tol=1e-11, max_nodes=100000)
    assert sol.status == 0
    return sol.y[3, -1], sol.p[0]


@pytest.mark.parametrize("F", [1e-4, 20.0, 100.0])
def test_clamped_clamped_beam_stretches(F):
    # a straight beam between two fixed clamps with a central force: inextensible, it cannot deflect at all;
    # with EA it bends and stretches (a membrane at large deflection)
    EI, EA, L = 1.0, 200.0, 1.0
    spec = {"joints": [{"id": "A", "x": 0.0, "y": 0.0, "ground": "fixed"}, {"id": "C", "x": L / 2, "y": 0.0},
                       {"id": "B", "x": L, "y": 0.0, "ground": "fixed"}],
            "links": [{"id": "L1", "start": "A", "end": "C", "EI": EI, "EA": EA},
                      {"id": "L2", "start": "C", "end": "B", "EI": EI, "EA": EA}],
            "loads": [{"joint": "C", "Fy": -F}], "solver": {"tol": 1e-10, "model": "extensible"}}
    res = solve(spec)
    assert res.converged and res.stability.stable, res.message
    y, h = _half_beam_bvp(EI, EA, L, F)
    assert res.joint("C").dy == pytest.approx(y, abs=1e-8 * L)
    assert res.links[0].h == pytest.approx(h, rel=1e-7, abs=1e-9)
    if F < 1e-3:
        assert res.joint("C").dy == pytest.approx(-F * L**3 / (192 * EI), rel=1e-4)  # linear bending
    else:
        assert abs(res.joint("C").dy) < F * L**3 / (192 * EI) and h > 0  # stiffer than bending alone, in tension


@settings(max_examples=12, deadline=None, derandomize=True)
@given(EA=st.floats(3.0, 1e3), GA=st.floats(3.0, 1e3), Fx=st.floats(-1.0, 3.0), Fy=st.floats(-3.0, 3.0))
def test_fuzzed_reissner_cantilevers_match_solve_bvp(EA, GA, Fx, Fy):
    res = solve(cantilever(EI=1.0, EA=EA, GA=GA, Fx=Fx, Fy=Fy, tol=1e-10))
    assert res.converged, res.message
    x, y = _bvp_tip(1.0, EA, GA, Fx, Fy)
    assert math.hypot(res.joint("B").x - x, res.joint("B").y - y) <= 1e-7


def test_auto_reissner_between_haringx_and_euler_is_stable():
    # EI = 1, GA = 3: Haringx's load 1.61 < P = 2 < Euler's 2.47. The elastica is stable there, the
    # Reissner column is not: auto must test (and follow the stable path of) the model it answers with
    spec = cantilever(EI=1.0, GA=3.0, Fx=-2.0, Fy=2e-3, model="auto", tol=1e-9)
    res = solve(spec)
    assert res.converged and res.links[0].model == "reissner", res.message
    assert res.stability.stable, res.message
    assert res.joint("B").dy > 0.5  # buckled towards the lateral load
    explicit = solve({**spec, "solver": {"tol": 1e-9, "model": "reissner"}})
    assert res.joint("B").dy == pytest.approx(explicit.joint("B").dy, abs=1e-7)


def test_rigid_links_keep_their_name_beside_reissner_links():
    spec = {"joints": [{"id": "A", "x": 0.0, "y": 0.0, "ground": "fixed"}, {"id": "M", "x": 1.0, "y": 0.0},
                       {"id": "T", "x": 2.0, "y": 0.0}],
            "links": [{"id": "F", "start": "A", "end": "M", "EI": 1.0, "EA": 50.0},
                      {"id": "R", "start": "M", "end": "T", "EI": 1.0, "rigid": True}],
            "loads": [{"joint": "T", "Fx": 1.0, "Fy": 0.1}], "solver": {"model": "extensible"}}
    res = solve(spec)
    assert [ln.model for ln in res.links] == ["extensible", "rigid"]
