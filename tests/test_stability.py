"""The stability test of static equilibria (solver/_stability.py) against closed forms.

For a straight column the reduced Hessian's lowest eigenvalue per unit ``int dpsi^2 ds`` is the
Sturm-Liouville eigenvalue of ``-EI dpsi'' = mu dpsi`` shifted by the axial force:

- clamped-free, tip force ``-P`` along the axis: ``mu_k = EI ((2k - 1) pi / 2L)^2 - P``;
- pinned-pinned (end on an axial slider): ``mu_k = EI (k pi / L)^2 - P``.
"""

import math

import pytest
from specs import EXAMPLES, cantilever

from solver import assess_stability, solve
from solver._shooting import problem_for
from solver._solve import cached_model

EI, L = 1.0, 1.0
P_CANTILEVER = math.pi**2 * EI / (4 * L**2)
P_PINNED = math.pi**2 * EI / L**2
EIGENVALUE_RTOL = 1e-4  # quadratic elements, >= 8 per link: (pi / 8)^4 / 720 ~ 3e-5 of the mode's stiffness


def column(P: float, ends: str = "clamped-free", **solver) -> dict:
    if ends == "clamped-free":
        return cantilever(P=P, alpha=math.pi, L=L, EI=EI, **solver)
    return {"name": "pinned column",
            "joints": [{"id": "J1", "x": 0.0, "y": 0.0, "ground": "fixed", "type": "revolute"},
                       {"id": "J2", "x": L, "y": 0.0, "ground": {"slider": [1, 0]}, "type": "revolute"}],
            "links": [{"id": "L1", "start": "J1", "end": "J2", "EI": EI}],
            "loads": [{"joint": "J2", "Fx": -P}], "solver": {"tol": 1e-10, **solver}}


def closed_form(P: float, ends: str) -> tuple[float, int]:
    """Lowest eigenvalue and number of negative ones of the straight column."""
    if ends == "clamped-free":
        mus = [EI * ((2 * k - 1) * math.pi / (2 * L)) ** 2 - P for k in range(1, 20)]
    else:
        mus = [EI * (k * math.pi / L) ** 2 - P for k in range(1, 20)]
    return mus[0], sum(1 for m in mus if m < 0)


@pytest.mark.parametrize("ends, factor", [("clamped-free", 0.5), ("clamped-free", 1.5), ("clamped-free", 3.0),
                                          ("clamped-free", 10.0), ("pinned-pinned", 0.5), ("pinned-pinned", 1.2),
                                          ("pinned-pinned", 4.5)])
def test_straight_column_against_closed_form(ends, factor):
    P = factor * (P_CANTILEVER if ends == "clamped-free" else P_PINNED)
    # stability off: the solver keeps the straight equilibrium (unstable above the Euler load)
    spec = column(P, ends, stability=False)
    res = solve(spec)
    assert res.converged and res.stability is None
    model, _ = cached_model(spec)
    info = assess_stability(model, problem_for(model, res._state.disc), res._state.z)
    mu, neg = closed_form(P, ends)
    assert info.negative_modes == neg
    scale = EI / L**2 * (math.pi**2 if ends == "pinned-pinned" else math.pi**2 / 4)
    assert info.lowest * model.F_ref == pytest.approx(mu, abs=EIGENVALUE_RTOL * scale * max(1.0, factor))
    assert info.stable == (neg == 0)


def test_result_reports_stability_in_spec_units():
    # mm and N: EI = 1e6 N mm^2, L = 100 mm, so P_cr = pi^2 EI / (4 L^2) = 246.74 N
    spec = cantilever(P=100.0, alpha=math.pi, L=100.0, EI=1e6)
    spec["units"] = {"length": "mm", "force": "N"}
    res = solve(spec)
    assert res.stability is not None and res.stability.stable and res.stability.negative_modes == 0
    P_cr = math.pi**2 * 1e6 / (4 * 100.0**2)
    assert res.stability.lowest_eigenvalue == pytest.approx(P_cr - 100.0, rel=EIGENVALUE_RTOL)
    assert "stability: stable" in res.summary()


def test_inverse_and_disabled_have_no_stability():
    assert solve(EXAMPLES / "ch5_ex3_inverse_fourbar.json").stability is None
    assert solve(cantilever(P=1.0, stability=False)).stability is None


def test_examples_at_rest_are_stable():
    for name in ("ch5_ex2_sixbar.json", "ch2_ex4_planar_spring.json", "ch5_gripper.json"):
        res = solve(EXAMPLES / name)
        assert res.converged, (name, res.message)
        assert res.stability is not None and res.stability.stable, (name, res.stability)


def _pendulum_critical_load(ell: float, a: float) -> float:
    """Euler load of a clamped flexure of length ``ell`` carrying a rigid link of length ``a`` on top, axially
    loaded at the top: ``w = d (1 - cos ks)`` on the flexure, ``d = w(ell) + a w'(ell)``, so
    ``k a tan(k ell) = 1`` with ``P = EI k^2``."""
    from scipy.optimize import brentq

    k = brentq(lambda k: k * a * math.tan(k * ell) - 1.0, 1e-9, (math.pi / 2 - 1e-12) / ell)
    return EI * k * k


@pytest.mark.parametrize("factor, negative", [(0.97, 0), (1.03, 1)])
def test_inverted_pendulum_flexure(factor, negative):
    # a rigid link standing on a vertical clamped flexure, pressed down at its top: an inverted
    # pendulum whose spring is the flexure; the rigid body's term (h c_x + v c_y) dphi^2 decides
    ell, a = 1.0, 1.0
    P = factor * _pendulum_critical_load(ell, a)
    spec = {"joints": [{"id": "B", "x": 0.0, "y": 0.0, "ground": "fixed"},
                       {"id": "M", "x": 0.0, "y": ell},
                       {"id": "T", "x": 0.0, "y": ell + a}],
            "links": [{"id": "F", "start": "B", "end": "M", "EI": EI},
                      {"id": "R", "start": "M", "end": "T", "EI": 1.0, "rigid": True}],
            "loads": [{"joint": "T", "Fy": -P}], "solver": {"tol": 1e-10, "stability": False}}
    res = solve(spec)
    model, _ = cached_model(spec)
    info = assess_stability(model, problem_for(model, res._state.disc), res._state.z)
    assert info.negative_modes == negative
    assert res.joint("T").x == pytest.approx(0.0, abs=1e-12)  # the straight (upright) equilibrium


@pytest.mark.parametrize("ends, factor", [("clamped-free", 0.5), ("clamped-free", 3.0), ("clamped-free", 10.0),
                                          ("pinned-pinned", 1.2), ("pinned-pinned", 4.5)])
def test_condensed_count_matches_the_closed_form(monkeypatch, ends, factor):
    # large models count negative modes by condensation (Haynsworth + Gould); force it on small ones
    import solver._stability as stability

    monkeypatch.setattr(stability, "DENSE_STABILITY_VARIABLES", 0)
    P = factor * (P_CANTILEVER if ends == "clamped-free" else P_PINNED)
    spec = column(P, ends, stability=False)
    res = solve(spec)
    model, _ = cached_model(spec)
    info = assess_stability(model, problem_for(model, res._state.disc), res._state.z)
    assert info.negative_modes == closed_form(P, ends)[1]
    assert math.isnan(info.lowest)


def test_condensed_and_dense_agree_on_a_chain_and_a_ladder(monkeypatch):
    from specs import ladder_spec

    import solver._stability as stability

    chain_n = 12
    chain = {"joints": [{"id": "J0", "x": 0.0, "y": 0.0, "ground": "fixed"}]
             + [{"id": f"J{i}", "x": i / chain_n, "y": 0.0} for i in range(1, chain_n + 1)],
             "links": [{"id": f"L{i}", "start": f"J{i}", "end": f"J{i + 1}", "EI": 1.0} for i in range(chain_n)],
             "loads": [], "solver": {"stability": False}}
    for f in (0.5, 1.5, 12.0):
        for spec in (chain | {"loads": [{"joint": f"J{chain_n}", "Fx": -P_CANTILEVER * f}]},
                     ladder_spec(4, Fy=-0.01 * f, stability=False)):
            res = solve(spec)
            model, _ = cached_model(spec)
            prob = problem_for(model, res._state.disc)
            dense = assess_stability(model, prob, res._state.z)
            monkeypatch.setattr(stability, "DENSE_STABILITY_VARIABLES", 0)
            condensed = assess_stability(model, prob, res._state.z)
            monkeypatch.setattr(stability, "DENSE_STABILITY_VARIABLES", 10**9)
            assert condensed.negative_modes == dense.negative_modes, (f, spec["links"][0]["id"])
            assert f < 1 or spec["links"][0]["id"] != "L0" or dense.negative_modes > 0  # (indefinite G too)


def test_tension_shortcut_agrees_with_the_full_test(monkeypatch):
    # above TENSION_SHORTCUT_LINKS links a mechanism without compression is stable at once; the full
    # (condensed) count must agree on such a chain, and a compressed chain must not take the shortcut
    import solver._stability as stability

    n = 16
    def chain(Fx: float, Fy: float) -> dict:
        return {"joints": [{"id": "J0", "x": 0.0, "y": 0.0, "ground": "fixed"}]
                + [{"id": f"J{i}", "x": i / n, "y": 0.0} for i in range(1, n + 1)],
                "links": [{"id": f"L{i}", "start": f"J{i}", "end": f"J{i + 1}", "EI": 1.0} for i in range(n)],
                "loads": [{"joint": f"J{n}", "Fx": Fx, "Fy": Fy}], "solver": {"stable_path": False}}
    for Fx, Fy, want in ((1.0, 0.5, 0), (-3.0 * P_CANTILEVER, 0.0, 1)):
        spec = chain(Fx, Fy)
        res = solve(spec)
        model, _ = cached_model(spec)
        prob = problem_for(model, res._state.disc)
        quick = assess_stability(model, prob, res._state.z)
        monkeypatch.setattr(stability, "TENSION_SHORTCUT_LINKS", 10**9)
        full = assess_stability(model, prob, res._state.z)
        monkeypatch.setattr(stability, "TENSION_SHORTCUT_LINKS", 6)
        assert quick.negative_modes == full.negative_modes == want
