"""Distributed and follower loads (solver._lineload) against closed forms and independent solvers.

References, none from cmech:
- a cantilever under a small uniform load: Euler-Bernoulli tip deflection q L^4 / (8 EI);
- large dead loads (uniform, varying), a follower tip force and a follower pressure on a cantilever:
  scipy's ``solve_bvp`` on the elastica written here with the load in its own form (the internal force as
  two more states, or the tip angle as a parameter), continued in the load;
- Greenhill's heavy column: a clamped-free column buckles under its own weight at
  q L^3 / EI = (9/4) j^2, j the first zero of the Bessel function J_{-1/3};
- a column carrying a heavy rigid bar: tan(kL) k e = 1 (e the height of the bar's centroid above the tip),
  W = EI k^2;
- the load's resultant equals the reactions (global equilibrium), and self-weight from rho A g equals the
  same dead line load given directly.
"""

from __future__ import annotations

import math

import numpy as np
import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st
from scipy.integrate import simpson, solve_bvp
from scipy.optimize import brentq
from scipy.special import jv

from solver import SpecError, build_model, solve

# --------------------------------------------------------------------------- reference problems
GREENHILL = 2.25 * brentq(lambda x: jv(-1.0 / 3.0, x), 1.0, 2.5) ** 2  # q L^3 / EI = 7.837347...


def _heavy_bar_critical(e: float) -> float:
    """Critical weight (EI = L = 1) of a column with a rigid bar whose centroid is ``e`` above its tip."""
    k = brentq(lambda k: math.tan(k) * k * e - 1.0, 1e-6, math.pi / 2 - 1e-12)
    return k * k


def cantilever(line_load: dict | None = None, loads: list | None = None, EI: float = 1.0, **solver) -> dict:
    """Straight cantilever of unit length along +x, clamped at A."""
    link = {"id": "L1", "start": "A", "end": "B", "EI": EI}
    if line_load:
        link["line_load"] = line_load
    return {"joints": [{"id": "A", "x": 0.0, "y": 0.0, "ground": "fixed"}, {"id": "B", "x": 1.0, "y": 0.0}],
            "links": [link], "loads": loads or [], "solver": {"tol": 1e-10, **solver}}


def _bvp_reference(load: float, rhs, bc, n_states: int, params: list[float] | None = None) -> np.ndarray:
    """Tip ``(x, y)`` of a unit cantilever (EI = 1) from solve_bvp, continued in the load in 10 steps;
    ``rhs(s, Y, p, load)`` and ``bc(a, b, p)`` in the caller's own formulation."""
    s = np.linspace(0.0, 1.0, 400)
    Y = np.zeros((n_states, s.size))
    Y[2] = s
    p = params
    for f in np.linspace(load / 10, load, 10):
        if p is None:
            sol = solve_bvp(lambda s_, Y_, f=f: rhs(s_, Y_, None, f), lambda a, b: bc(a, b, None), s, Y,
                            tol=1e-11, max_nodes=200000)
        else:
            sol = solve_bvp(lambda s_, Y_, p_, f=f: rhs(s_, Y_, p_, f), bc, s, Y, p=p, tol=1e-11, max_nodes=200000)
            p = list(sol.p)
        assert sol.success, sol.message
        s, Y = sol.x, sol.y
    return Y[2:4, -1]


def _dead_rhs(density):
    """theta, M, x, y, h, v with n' = -p(s): the internal force integrated as two states."""
    def rhs(s, Y, p, f):
        th, M, x, y, h, v = Y
        px, py = density(s)
        return np.vstack([M, h * np.sin(th) - v * np.cos(th), np.cos(th), np.sin(th), -f * px, -f * py])
    return rhs


def _free_end_bc(a, b, p):
    return np.array([a[0], a[2], a[3], b[1], b[4], b[5]])


def _tip(result, joint: str = "B") -> np.ndarray:
    j = next(j for j in result.joints if j.id == joint)
    return np.array([j.x, j.y])


# --------------------------------------------------------------------------- dead loads
def test_small_uniform_load_gives_the_beam_theory_deflection():
    q = -1e-4
    r = solve(cantilever({"qy": q}))
    assert r.converged
    assert _tip(r)[1] == pytest.approx(q / 8.0, rel=1e-6)
    rx = r.reactions[0]
    assert (rx.Fx, rx.Fy) == pytest.approx((0.0, -q), abs=1e-15)
    assert rx.M == pytest.approx(-q / 2.0, rel=1e-6)


@pytest.mark.parametrize(("qy", "density"), [
    (-5.0, lambda s: (0.0 * s, -5.0 + 0.0 * s)),
    ("-6*(1-u)", lambda s: (0.0 * s, -6.0 * (1.0 - s))),
    ("3*sin(pi*u)", lambda s: (0.0 * s, 3.0 * np.sin(np.pi * s))),
])
def test_large_dead_load_against_solve_bvp(qy, density):
    r = solve(cantilever({"qy": qy}))
    assert r.converged and r.stability is not None and r.stability.stable
    ref = _bvp_reference(1.0, _dead_rhs(density), _free_end_bc, 6)
    np.testing.assert_allclose(_tip(r), ref, atol=1e-8)


def test_axial_and_transverse_dead_load_against_solve_bvp():
    r = solve(cantilever({"qx": "2*u", "qy": -3.0}))
    ref = _bvp_reference(1.0, _dead_rhs(lambda s: (2.0 * s, -3.0 + 0.0 * s)), _free_end_bc, 6)
    assert r.converged
    np.testing.assert_allclose(_tip(r), ref, atol=1e-8)


def test_self_weight_equals_the_same_line_load():
    """rho A g of a section (SI: kg/m^3, m/s^2), in a spec in mm and N."""
    sec = {"E": 2000.0, "b": 2.0, "h": 1.0, "rho": 7800.0}
    weight = 7800.0 * (2.0e-6) * 9.81 / 1000.0  # N/mm
    base = {"units": {"length": "mm", "force": "N"},
            "joints": [{"id": "A", "x": 0.0, "y": 0.0, "ground": "fixed"}, {"id": "B", "x": 40.0, "y": 0.0}],
            "links": [{"id": "L1", "start": "A", "end": "B", "section": sec}], "solver": {"tol": 1e-10}}
    r1 = solve({**base, "gravity": [0.0, -9.81]})
    r2 = solve({**base, "links": [{**base["links"][0], "line_load": {"qy": -weight}}]})
    assert r1.converged and r2.converged
    np.testing.assert_allclose(_tip(r1), _tip(r2), rtol=0, atol=1e-10)
    assert r1.reactions[0].Fy == pytest.approx(weight * 40.0, rel=1e-12)


def test_hanging_bar_stretches_under_its_weight():
    """An extensible bar hanging from a clamp: its tip drops by w L^2 / (2 EA), and the axial force is w (L - s)."""
    w, EA = 3.0, 200.0
    spec = {"joints": [{"id": "A", "x": 0.0, "y": 0.0, "ground": "fixed"}, {"id": "B", "x": 0.0, "y": -1.0}],
            "links": [{"id": "L1", "start": "A", "end": "B", "EI": 1.0, "EA": EA, "line_load": {"qy": -w}}],
            "solver": {"tol": 1e-11, "model": "extensible"}}
    r = solve(spec)
    assert r.converged and r.links[0].model == "extensible"
    assert _tip(r)[1] == pytest.approx(-1.0 - w / (2 * EA), rel=1e-10)
    smp = r.links[0].samples
    np.testing.assert_allclose(smp.N, w * (1.0 - np.asarray(smp.u)), atol=1e-10)


def test_gravity_without_any_mass_is_an_error():
    spec = cantilever()
    spec["gravity"] = [0.0, -9.81]
    with pytest.raises(SpecError, match="gravity"):
        build_model(spec)


def test_greenhill_heavy_column_buckles_at_7_837():
    def column(w: float) -> dict:
        return {"joints": [{"id": "A", "x": 0.0, "y": 0.0, "ground": "fixed"}, {"id": "B", "x": 0.0, "y": 1.0}],
                "links": [{"id": "L1", "start": "A", "end": "B", "EI": 1.0, "line_load": {"qy": -w}}],
                "solver": {"tol": 1e-10, "stable_path": False}}
    below, above = solve(column(0.998 * GREENHILL)), solve(column(1.002 * GREENHILL))
    assert below.stability.stable and below.stability.lowest_eigenvalue > 0
    assert not above.stability.stable and above.stability.negative_modes == 1
    # the stable path buckles it (a symmetric choice) onto a branch with the tip well off the axis
    r = solve({**column(1.5 * GREENHILL), "solver": {"tol": 1e-10}})
    assert r.converged and r.stability.stable and abs(_tip(r)[0]) > 0.3
    assert "bifurcation" in r.message and "moves" in r.message


def test_heavy_rigid_bar_on_a_column_buckles_at_the_closed_form():
    wc = _heavy_bar_critical(0.5)

    def spec(w: float) -> dict:
        return {"joints": [{"id": "A", "x": 0.0, "y": 0.0, "ground": "fixed"}, {"id": "B", "x": 0.0, "y": 1.0},
                           {"id": "C", "x": 0.0, "y": 2.0}],
                "links": [{"id": "L1", "start": "A", "end": "B", "EI": 1.0},
                          {"id": "R", "start": "B", "end": "C", "rigid": True, "line_load": {"qy": -w}}],
                "solver": {"tol": 1e-10, "stable_path": False}}
    assert solve(spec(0.999 * wc)).stability.stable
    assert solve(spec(1.001 * wc)).stability.negative_modes == 1


def test_rigid_link_line_load_equals_its_resultant_at_the_centroid():
    """A uniformly loaded rigid bar against the same bar in two rigid halves with the resultant at the middle."""
    w = 0.8
    one = {"joints": [{"id": "A", "x": 0.0, "y": 0.0, "ground": "fixed"}, {"id": "B", "x": 1.0, "y": 0.0},
                      {"id": "C", "x": 1.6, "y": 0.3}],
           "links": [{"id": "L1", "start": "A", "end": "B", "EI": 1.0},
                     {"id": "R", "start": "B", "end": "C", "rigid": True, "line_load": {"qy": -w}}],
           "solver": {"tol": 1e-11}}
    two = {"joints": [*one["joints"][:2], {"id": "M", "x": 1.3, "y": 0.15}, one["joints"][2]],
           "links": [one["links"][0], {"id": "R1", "start": "B", "end": "M", "rigid": True},
                     {"id": "R2", "start": "M", "end": "C", "rigid": True}],
           "loads": [{"joint": "M", "Fy": -w * math.hypot(0.6, 0.3)}], "solver": {"tol": 1e-11}}
    r1, r2 = solve(one), solve(two)
    assert r1.converged and r2.converged
    np.testing.assert_allclose(_tip(r1, "C"), _tip(r2, "C"), atol=1e-10)
    assert r1.reactions[0].M == pytest.approx(r2.reactions[0].M, abs=1e-10)


# --------------------------------------------------------------------------- follower loads
def _follower_tip_rhs(s, Y, p, f):
    """Tip force f perpendicular to the tip section: n = f (-sin th_L, cos th_L), th_L = p[0]."""
    th, M, x, y = Y
    h, v = -f * math.sin(p[0]), f * math.cos(p[0])
    return np.vstack([M, h * np.sin(th) - v * np.cos(th), np.cos(th), np.sin(th)])


@pytest.mark.parametrize("force", [0.5, 2.0, 5.0])
def test_follower_tip_force_against_solve_bvp(force):
    r = solve(cantilever(loads=[{"joint": "B", "Fy": force, "follower": True}]))
    assert r.converged
    ref = _bvp_reference(force, _follower_tip_rhs, lambda a, b, p: np.array([a[0], a[2], a[3], b[1], b[0] - p[0]]),
                         4, params=[0.0])
    np.testing.assert_allclose(_tip(r), ref, atol=1e-8)
    # no potential energy: stability is not claimed either way
    assert r.stability is None and "not conservative" in r.message


def test_beck_column_stays_straight_and_is_not_called_stable():
    """Beck's column: a tangential compressive follower force has no static (divergence) buckling."""
    spec = cantilever(loads=[{"joint": "B", "Fx": -30.0, "follower": True}])
    r = solve(spec)
    assert r.converged and r.stability is None
    assert _tip(r) == pytest.approx((1.0, 0.0), abs=1e-9)


def _pressure_rhs(s, Y, p, f):
    th, M, x, y, h, v = Y
    return np.vstack([M, h * np.sin(th) - v * np.cos(th), np.cos(th), np.sin(th), f * np.sin(th), -f * np.cos(th)])


@pytest.mark.parametrize("pressure", [-0.5, 2.0, 6.0])
def test_follower_pressure_against_solve_bvp(pressure):
    r = solve(cantilever({"normal": pressure}))
    assert r.converged
    ref = _bvp_reference(pressure, _pressure_rhs, _free_end_bc, 6)
    np.testing.assert_allclose(_tip(r), ref, atol=1e-8)
    # the pressure's resultant P (-dy, dx) over the chord of the deformed link balances the support
    x, y = _tip(r)
    assert (r.reactions[0].Fx, r.reactions[0].Fy) == pytest.approx((pressure * y, -pressure * x), abs=1e-9)


@pytest.mark.parametrize("pressure", [0.7, -0.7])
def test_pressure_on_a_pinned_circular_arch_is_moment_free(pressure):
    """The funicular of a uniform normal pressure is a circle: a pinned circular arch carries it by the
    hoop force N = -P R alone (here the arch bulges below its chord, so its left normal points inward)."""
    sweep = 1.2
    radius = 0.5 / math.sin(sweep / 2)
    spec = {"joints": [{"id": "A", "x": 0.0, "y": 0.0, "ground": "fixed", "type": "revolute"},
                       {"id": "B", "x": 1.0, "y": 0.0, "ground": "fixed", "type": "revolute"}],
            "links": [{"id": "L1", "start": "A", "end": "B", "EI": 1.0, "shape": {"type": "arc", "sweep": sweep},
                       "line_load": {"normal": pressure}}], "solver": {"tol": 1e-11}}
    r = solve(spec)
    smp = r.links[0].samples
    assert r.converged and max(smp.y) <= 1e-12  # (below the chord)
    assert max(abs(m) for m in smp.M) < 1e-12 and max(abs(v) for v in smp.V) < 1e-12
    np.testing.assert_allclose(smp.N, -pressure * radius, rtol=1e-12)


def test_follower_spec_errors():
    with pytest.raises(SpecError, match="follower"):
        solve({**cantilever(), "loads": [{"joint": "A", "Fy": 1.0, "follower": True}]})
    with pytest.raises(SpecError, match="follower"):
        solve({**cantilever(), "loads": [{"joint": "B", "M": 1.0, "follower": True}]})
    rigid = cantilever()
    rigid["links"][0] = {"id": "L1", "start": "A", "end": "B", "rigid": True, "line_load": {"normal": 1.0}}
    with pytest.raises(SpecError, match="pressure"):
        build_model(rigid)
    with pytest.raises(SpecError, match="line_load"):
        build_model(cantilever({"qy": "u**"}))
    empty = cantilever()
    empty["links"][0]["line_load"] = {}
    with pytest.raises(SpecError, match="line load needs"):
        build_model(empty)


# --------------------------------------------------------------------------- fuzz: global equilibrium
@settings(max_examples=25, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(qx=st.floats(-2, 2), qy=st.floats(-2, 2), slope=st.floats(-2, 2), normal=st.floats(-2, 2),
       fx=st.floats(-1, 1), fy=st.floats(-1, 1), follower=st.booleans(), angle=st.floats(-1.0, 1.0))
def test_reactions_balance_every_applied_load(qx, qy, slope, normal, fx, fy, follower, angle):
    """Sum of forces and of moments about the support vanishes for any mix of loads on a bent frame."""
    c, s = math.cos(angle), math.sin(angle)
    spec = {"joints": [{"id": "A", "x": 0.0, "y": 0.0, "ground": "fixed"}, {"id": "B", "x": c, "y": s},
                       {"id": "C", "x": c + 0.5, "y": s + 0.4}],
            "links": [{"id": "L1", "start": "A", "end": "B", "EI": 1.0,
                       "line_load": {"qx": qx, "qy": f"{qy} + {slope}*u"}},
                      {"id": "L2", "start": "B", "end": "C", "EI": 0.7, "line_load": {"normal": normal}}],
            "loads": [{"joint": "C", "Fx": fx, "Fy": fy, "follower": follower}], "solver": {"tol": 1e-10}}
    r = solve(spec)
    if not r.converged:
        assert r.status != "converged" and math.isfinite(r.residual)
        return
    # resultants from the result's own sampled shape (Simpson's rule on the samples) and the tip's rotation
    l1, l2 = r.links[0].samples, r.links[1].samples
    u = np.asarray(l1.u)
    x1, y1 = np.asarray(l1.x), np.asarray(l1.y)
    py = qy + slope * u  # (link length 1: ds = du)
    Fx, Fy = qx, qy + slope / 2.0
    Mz = float(simpson(x1 * py - y1 * qx, x=u))
    x2, y2 = np.asarray(l2.x), np.asarray(l2.y)
    Fx += -normal * (y2[-1] - y2[0])
    Fy += normal * (x2[-1] - x2[0])
    # moment of the pressure about the origin: int r x P(-dy, dx) = P int (x dx + y dy)
    Mz += normal * 0.5 * ((x2[-1] ** 2 - x2[0] ** 2) + (y2[-1] ** 2 - y2[0] ** 2))
    tip = next(j for j in r.joints if j.id == "C")
    rot = tip.rotation if follower else 0.0
    f = complex(fx, fy) * complex(math.cos(rot), math.sin(rot))
    Fx, Fy = Fx + f.real, Fy + f.imag
    Mz += tip.x * f.imag - tip.y * f.real
    R = r.reactions[0]
    scale = 1.0 + abs(qx) + abs(qy) + abs(slope) + abs(normal) + abs(fx) + abs(fy)
    assert R.Fx + Fx == pytest.approx(0.0, abs=1e-9 * scale)
    assert R.Fy + Fy == pytest.approx(0.0, abs=1e-9 * scale)
    assert R.M + Mz == pytest.approx(0.0, abs=1e-6 * scale)  # (Simpson's rule on the samples)
