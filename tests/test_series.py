"""Power series segment flow (thesis App. D): closed-form references first, then the exact
sensitivities of the algebraic map against finite differences, then consistency with the RK kernel.

Reference values come from closed forms only (constant-curvature circles and the Frisch-Fay
elastica, ``tests/reference/frisch_fay.py``), never from the code under test.
"""

from __future__ import annotations

import math

import numpy as np
import pytest
from reference.frisch_fay import cantilever_tip, circle_under_end_moment, solve_cantilever

from solver._kernel import INTEGRATORS, MODE_FORWARD, MODE_INVERSE, flow_segments
from solver._series import DEFAULT_GAUSS_POINTS, SERIES_ORDERS, flow_segments_series, gauss_rule, series_flow

ORDERS = list(SERIES_ORDERS)


def _unit_par(K: int = 1, du: float = 1.0) -> np.ndarray:
    """Unit link (L = EI = 1) segments: ``(L, L/EI, no shear, forward, du)``."""
    return np.tile(np.array([1.0, 1.0, 0.0, MODE_FORWARD, du]), (K, 1))


def _tip_problem(P: float, alpha: float) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Exact start state, force and end state of the unit cantilever with a tip force.

    The root moment follows from ``m' = L (h sin psi - v cos psi)`` integrated over the link,
    ``m(1) - m(0) = h y_tip - v x_tip``, with ``m(1) = 0`` at the free end.
    """
    x, y, th = cantilever_tip(P, alpha)
    h, v = P * math.cos(alpha), P * math.sin(alpha)
    m0 = v * x - h * y
    return np.array([[0.0, m0, 0.0, 0.0]]), np.array([[h, v]]), np.array([th, 0.0, x, y])


def _tip_error(P: float, alpha: float, order: int, n: int) -> float:
    y0, hv, exact = _tip_problem(P, alpha)
    y1, _, _, ok = series_flow(_unit_par(), y0, hv, np.zeros(1), np.array([n]), order)
    assert ok.all()
    return float(np.max(np.abs(y1[0] - exact)))


# --------------------------------------------------------------------------- API
def test_valid_orders_and_validation():
    assert list(SERIES_ORDERS) == [2, 3, 4, 5, 6, 7]
    args = (_unit_par(), np.zeros((1, 4)), np.zeros((1, 2)), np.zeros(1), np.array([1]))
    for bad in (0, 1, 8, 2.5, True):
        with pytest.raises(ValueError, match="series order"):
            series_flow(*args, bad)
    with pytest.raises(ValueError, match="step"):
        series_flow(args[0], args[1], args[2], args[3], np.array([0]), 3)
    with pytest.raises(ValueError, match="shear"):
        series_flow(np.array([[1.0, 1.0, 50.0, MODE_FORWARD, 1.0]]), *args[1:], 3)
    with pytest.raises(ValueError, match="forward"):
        series_flow(np.array([[1.0, 1.0, 0.0, MODE_INVERSE, 1.0]]), *args[1:], 3)
    with pytest.raises(ValueError, match="shapes"):
        series_flow(args[0], np.zeros((2, 4)), *args[2:], 3)
    with pytest.raises(ValueError, match="Gauss"):
        series_flow(*args, 3, gauss_points=0)


def test_output_shapes_and_ok_flag():
    K = 3
    steps = np.array([2, 5, 1])
    y0 = np.zeros((K, 4))
    hv = np.array([[0.0, 1.0], [np.nan, 1.0], [0.5, 0.0]])
    y1, S, path, ok = series_flow(_unit_par(K), y0, hv, np.zeros(K), steps, 4, record=True)
    assert y1.shape == (K, 4) and S.shape == (K, 4, 6) and path.shape == (K, 6, 4)
    assert ok.tolist() == [True, False, True]
    assert np.all(path[0, 3:] == 0.0) and np.all(path[2, 2:] == 0.0)
    *_, path_off, _ = series_flow(_unit_par(K), y0, hv, np.zeros(K), steps, 4)
    assert path_off.shape == (K, 1, 4) and np.all(path_off == 0.0)


# --------------------------------------------------------------------------- closed forms
@pytest.mark.parametrize("lam", [0.1, 0.25, 0.5, 1.5, 2.0])
@pytest.mark.parametrize("order", ORDERS)
def test_full_circle_bending_is_exact(lam, order):
    """App. D Ex. 1 (Table D.1 data): end moment lam*pi*EI/L; psi linear, so the series is exact
    from order 2 on with one step, and the default quadrature integrates the circle to rounding."""
    L, EI = 0.1016, 0.08
    M = lam * math.pi * EI / L
    par = np.array([[L, L / EI, 0.0, MODE_FORWARD, 1.0]])
    y1, S, _, ok = series_flow(par, np.array([[0.0, M, 0.0, 0.0]]), np.zeros((1, 2)), np.zeros(1),
                               np.array([1]), order)
    x, y, psi = circle_under_end_moment(M, L, EI, L)
    assert ok.all()
    assert psi[0] == pytest.approx(lam * math.pi, rel=1e-15)
    np.testing.assert_allclose(y1[0, :2], [psi[0], M], rtol=1e-14, atol=0.0)
    np.testing.assert_allclose(y1[0, 2:], [x[0], y[0]], rtol=0.0, atol=2e-15 * L)
    kappa = M / EI  # on the circle of radius EI/M about (0, EI/M)
    assert math.hypot(y1[0, 2], y1[0, 3] - 1.0 / kappa) == pytest.approx(1.0 / kappa, rel=1e-14)


@pytest.mark.parametrize("n", [1, 4])
def test_full_circle_path_nodes_on_the_circle(n):
    M = 2.0 * math.pi
    _, _, path, _ = series_flow(_unit_par(), np.array([[0.0, M, 0.0, 0.0]]), np.zeros((1, 2)), np.zeros(1),
                                np.array([n]), 2, record=True)
    x, y, psi = circle_under_end_moment(M, 1.0, 1.0, np.linspace(0.0, 1.0, n + 1))
    np.testing.assert_allclose(path[0, :, 0], psi, rtol=1e-14, atol=1e-15)
    np.testing.assert_allclose(path[0, :, 1], M, rtol=1e-15)
    np.testing.assert_allclose(path[0, :, 2], x, atol=2e-15)
    np.testing.assert_allclose(path[0, :, 3], y, atol=2e-15)


@pytest.mark.parametrize("order", [2, 5, 7])
@pytest.mark.parametrize("kappa0, m0", [(1.7, 0.0), (-2.4, 0.0), (0.9, 0.6)])
def test_arc_constant_curvature_is_exact(order, kappa0, m0):
    """Constant eta' (circular arc) with h = v = 0: the arc of curvature eta' + (L/EI) m0 is reproduced
    exactly; with m0 = 0 this is the undeformed arc itself, and the moment stays m0."""
    L, EI, du = 1.4, 0.7, 0.6
    psi0, x0, y0 = 0.3, -0.2, 0.5
    par = np.array([[L, L / EI, 0.0, MODE_FORWARD, du]])
    for n in (1, 3):
        y1, _, _, ok = series_flow(par, np.array([[psi0, m0, x0, y0]]), np.zeros((1, 2)),
                                   np.array([kappa0]), np.array([n]), order)
        k = kappa0 + L / EI * m0  # d psi / d u
        psi1 = psi0 + k * du
        exact = [psi1, m0, x0 + L * (math.sin(psi1) - math.sin(psi0)) / k,
                 y0 - L * (math.cos(psi1) - math.cos(psi0)) / k]
        assert ok.all()
        np.testing.assert_allclose(y1[0], exact, rtol=0.0, atol=1e-15 * 4)


@pytest.mark.parametrize("P, alpha", [(5.0, math.pi / 2), (5.0, 2 * math.pi / 3)])
@pytest.mark.parametrize("order", ORDERS)
def test_cantilever_convergence_in_steps(P, alpha, order):
    """Taylor-series integrator against Frisch-Fay.  Measured global order is ``order - 1``, not
    ``order``: the moment comes from the derivative of the degree-``order`` psi series, which is a
    degree ``order - 1`` polynomial (order 2 is Euler for m)."""
    e64 = _tip_error(P, alpha, order, 64)
    e128 = _tip_error(P, alpha, order, 128)
    rate = math.log2(e64 / e128)
    assert abs(rate - (order - 1)) < 0.35, (e64, e128, rate)


def test_cantilever_many_steps_matches_closed_form():
    for P, alpha in [(1.0, math.pi / 2), (5.0, math.pi / 2), (10.0, 2 * math.pi / 3), (2.0, -math.pi / 3)]:
        assert _tip_error(P, alpha, 7, 128) < 1e-10


def test_cantilever_root_moment_sign_convention():
    """m(0) = v x_tip - h y_tip (from m' = L (h sin psi - v cos psi)) is the clamp moment EI theta'(0)."""
    for P, alpha in [(1.0, math.pi / 2), (5.0, 2 * math.pi / 3), (2.0, -math.pi / 3)]:
        y0, _, _ = _tip_problem(P, alpha)
        assert y0[0, 1] == pytest.approx(solve_cantilever(P, alpha).root_moment, rel=1e-12)


@pytest.mark.parametrize("P", [1.0, 5.0, 10.0])
def test_cantilever_error_decreases_with_order_at_fixed_steps(P):
    errs = [_tip_error(P, math.pi / 2, order, 8) for order in ORDERS]
    assert all(b < a for a, b in zip(errs, errs[1:], strict=False)), errs


def test_cantilever_one_step_thesis_method():
    """One step per link (App. D) from the exact root state.  Measured, not the thesis' claim:
    at k = PL^2/EI = 1 (tip deflection 0.30 L) orders >= 5 put the tip within 1e-3 L, at k = 5
    (0.71 L) no order 2..7 gets within 5 % of L (the Maclaurin series about the clamp is evaluated
    near or beyond its radius of convergence, which shrinks like 1/sqrt(k)); Fig. D.2's
    'order 5 good up to dy = 0.8 L' is not reproduced for a tip-loaded cantilever."""

    def pos_err(P: float, order: int) -> float:
        y0, hv, exact = _tip_problem(P, math.pi / 2)
        y1, *_ = series_flow(_unit_par(), y0, hv, np.zeros(1), np.array([1]), order)
        return math.hypot(*(y1[0, 2:] - exact[2:]))

    small = [pos_err(1.0, order) for order in ORDERS]
    assert max(small[3:]) < 1e-3
    assert small[-1] < small[0] / 10
    assert min(pos_err(5.0, order) for order in ORDERS) > 0.05


def test_quadrature_is_not_the_bottleneck():
    """With the default rule, more Gauss points change a one-step result far less than its error."""
    y0, hv, exact = _tip_problem(1.0, math.pi / 2)
    for order in ORDERS:
        a, *_ = series_flow(_unit_par(), y0, hv, np.zeros(1), np.array([1]), order)
        b, *_ = series_flow(_unit_par(), y0, hv, np.zeros(1), np.array([1]), order, gauss_points=40)
        assert np.max(np.abs(a - b)) < 1e-14
        assert np.max(np.abs(a[0] - exact)) > 1e-6
    assert DEFAULT_GAUSS_POINTS >= 12


# --------------------------------------------------------------------------- sensitivities
@pytest.mark.parametrize("order", [2, 3, 5, 7])
@pytest.mark.parametrize("n", [1, 3])
def test_sensitivities_match_finite_differences(order, n):
    rng = np.random.default_rng(10 * order + n)
    par = np.array([[1.3, 1.3 / 0.8, 0.0, MODE_FORWARD, 0.5],
                    [0.7, 0.7 / 1.5, 0.0, MODE_FORWARD, 1.0],
                    [1.0, 2.0, 0.0, MODE_FORWARD, 0.25]])
    curv = np.array([0.0, 0.9, -1.3])
    y0 = rng.uniform(-1.0, 1.0, (3, 4))
    hv = rng.uniform(-2.0, 2.0, (3, 2))
    steps = np.array([n, n + 1, n])
    _, S, _, ok = series_flow(par, y0, hv, curv, steps, order)
    assert ok.all()
    eps = 1e-6
    fd = np.zeros((3, 4, 6))
    for c in range(6):
        for sgn in (1.0, -1.0):
            y, p = y0.copy(), hv.copy()
            if c < 4:
                y[:, c] += sgn * eps
            else:
                p[:, c - 4] += sgn * eps
            y1, *_ = series_flow(par, y, p, curv, steps, order)
            fd[:, :, c] += sgn * y1 / (2 * eps)
    np.testing.assert_allclose(S, fd, rtol=1e-6, atol=1e-8)


def test_record_matches_shorter_segments():
    """The state recorded after j of n equal steps is the flow over j steps of the same length."""
    par = _unit_par(1, du=0.8)
    y0 = np.array([[0.2, 1.1, 0.1, -0.3]])
    hv = np.array([[1.5, -2.5]])
    n = 5
    _, _, path, _ = series_flow(par, y0, hv, np.array([0.4]), np.array([n]), 5, record=True)
    for j in range(1, n + 1):
        yj, *_ = series_flow(_unit_par(1, du=0.8 * j / n), y0, hv, np.array([0.4]), np.array([j]), 5)
        np.testing.assert_allclose(path[0, j], yj[0], rtol=1e-14, atol=1e-14)


# --------------------------------------------------------------------------- vs the RK kernel
def test_agrees_with_rk_kernel_on_straight_and_arc_links():
    """Consistency of two of our methods (the closed-form tests above are the primary references)."""
    tab = INTEGRATORS["dop853"]
    n = 200
    par = np.array([[1.3, 1.3 / 0.8, 0.0, MODE_FORWARD, 1.0], [0.7, 0.7 / 1.5, 0.0, MODE_FORWARD, 0.5]])
    curv = np.array([0.0, 0.9])
    aux = np.zeros((2, n, tab.stages, 3))
    aux[:, :, :, 1] = 1.0
    aux[1, :, :, 0] = curv[1]
    y0 = np.array([[0.2, 1.1, 0.1, -0.3], [-0.4, 0.5, 0.0, 0.0]])
    hv = np.array([[1.5, -2.5], [-1.0, 3.0]])
    steps = np.full(2, n)
    yr, Sr, pr, okr = flow_segments(par, y0, hv, aux, steps, tab.A, tab.b, True)
    ys, Ss, ps, oks = series_flow(par, y0, hv, curv, steps, 7, record=True)
    assert okr.all() and oks.all()
    np.testing.assert_allclose(ys, yr, rtol=0.0, atol=1e-10)
    np.testing.assert_allclose(Ss, Sr, rtol=0.0, atol=1e-10)
    np.testing.assert_allclose(ps, pr, rtol=0.0, atol=1e-10)


def test_kernel_entry_point_takes_explicit_rule():
    nodes, weights = gauss_rule(5)
    assert weights.sum() == pytest.approx(2.0, rel=1e-15)
    y0, hv, _ = _tip_problem(1.0, math.pi / 2)
    a = flow_segments_series(_unit_par(), y0, hv, np.zeros(1), np.array([4], dtype=np.int64), 5,
                             nodes, weights, False)
    b = series_flow(_unit_par(), y0, hv, np.zeros(1), np.array([4]), 5, gauss_points=5)
    for u, w in zip(a, b, strict=True):
        np.testing.assert_array_equal(u, w)


# --------------------------------------------------------------------------- through solve()
# The power series as a solver integrator ("series2".."series7"), against closed forms.
import copy  # noqa: E402

from specs import cantilever  # noqa: E402

from solver import SpecError, solve  # noqa: E402


@pytest.mark.parametrize("lam", [0.5, 1.5, 2.0])
def test_solve_end_moment_series2_is_exact(lam):
    """App. D Ex. 1: under an end moment lam pi EI/L the 2nd-order series is exact (circle)."""
    M = lam * math.pi
    r = solve(cantilever(P=0.0, M=M, tol=1e-10, integrator="series2"))
    assert r.converged, r.message
    x, y, _ = (float(np.asarray(a).ravel()[0]) for a in circle_under_end_moment(M, 1.0, 1.0, np.array([1.0])))
    tip = r.joint("J2")
    assert math.hypot(tip.x - x, tip.y - y) < 1e-9


@pytest.mark.parametrize("integrator", ["series5", "series7"])
@pytest.mark.parametrize("tol", [1e-4, 1e-7])
def test_solve_cantilever_series_meets_tol(integrator, tol):
    x, y, _ = cantilever_tip(3.0, math.pi / 2)
    r = solve(cantilever(P=3.0, tol=tol, integrator=integrator))
    assert r.converged, r.message
    tip = r.joint("J2")
    assert math.hypot(tip.x - x, tip.y - y) <= tol
    assert r.error_estimate is not None and r.error_estimate <= tol


def test_solve_series_rejects_tapered_link():
    spec = cantilever(P=1.0, tol=1e-6, integrator="series5")
    spec = copy.deepcopy(spec)
    spec["links"][0]["taper"] = 0.5
    with pytest.raises(SpecError) as exc:
        solve(spec)
    assert "links[0]" in str(exc.value) and "dop853" in str(exc.value)
