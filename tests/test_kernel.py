"""The compiled segment flow: sensitivities from the variational equations
against central finite differences (FD is the cross-check only)."""

import numpy as np
import pytest

from solver._kernel import INTEGRATORS, MODE_FORWARD, MODE_INVERSE, flow_segments

TAB = INTEGRATORS["dop853"]
N = 12


def _aux(mode):
    u = (np.arange(N)[:, None] + TAB.c[None, :]) / N
    aux = np.zeros((1, N, TAB.stages, 3))
    aux[0, :, :, 0] = 0.7 * np.cos(3 * u)  # eta' (forward) or psi' (inverse)
    aux[0, :, :, 1] = 1.0 / (1.0 - 0.4 * u)  # I(0)/I(u)
    aux[0, :, :, 2] = 0.3 + 0.5 * np.sin(2 * u)  # psi (inverse)
    return aux


@pytest.mark.parametrize("mode", [MODE_FORWARD, MODE_INVERSE])
@pytest.mark.parametrize("shear", [0.0, 40.0])
def test_sensitivities_match_finite_differences(mode, shear):
    par = np.array([[1.3, 1.3 / 0.8, shear, mode, 1.0]])
    aux = _aux(mode)
    y0 = np.array([[0.4, -0.3, 0.1, 0.2]])
    hv = np.array([[1.7, -2.2]])
    steps = np.array([N])
    _, S, _, ok = flow_segments(par, y0, hv, aux, steps, TAB.A, TAB.b, False)
    assert ok.all()
    eps = 1e-6
    fd = np.zeros((4, 6))
    for c in range(6):
        for sgn in (1, -1):
            y, p = y0.copy(), hv.copy()
            if c < 4:
                y[0, c] += sgn * eps
            else:
                p[0, c - 4] += sgn * eps
            y1, *_ = flow_segments(par, y, p, aux, steps, TAB.A, TAB.b, False)
            fd[:, c] += sgn * y1[0] / (2 * eps)
    np.testing.assert_allclose(S[0], fd, rtol=1e-7, atol=1e-8)


@pytest.mark.parametrize("name, expected_order", [("rk4", 4), ("dopri5", 5), ("dop853", 8)])
def test_integrators_reach_their_order(name, expected_order):
    """Pure bending of a straight link: psi' = m L/EI constant, exact circle."""
    tab = INTEGRATORS[name]
    errs = []
    for n in (4, 8):
        par = np.array([[1.0, 1.0, 0.0, MODE_FORWARD, 1.0]])
        aux = np.zeros((1, n, tab.stages, 3))
        aux[0, :, :, 1] = 1.0
        y1, *_ = flow_segments(par, np.array([[0.0, 6.0, 0.0, 0.0]]), np.zeros((1, 2)), aux,
                               np.array([n]), tab.A, tab.b, False)
        exact = np.array([6.0, 6.0, np.sin(6.0) / 6.0, (1 - np.cos(6.0)) / 6.0])
        errs.append(np.max(np.abs(y1[0] - exact)))
    observed = np.log2(errs[0] / errs[1])
    assert observed > expected_order - 0.6


def test_tableaux_data_are_scipys():
    # the Dormand-Prince tableaux are data (solver/tableaux.json); every coefficient is scipy's
    from scipy.integrate import DOP853, RK45

    for name, ref, stages in (("dopri5", RK45, RK45.n_stages), ("dop853", DOP853, DOP853.n_stages)):
        tab = INTEGRATORS[name]
        A = np.zeros((stages, stages))
        A[: np.asarray(ref.A).shape[0], : np.asarray(ref.A).shape[1]] = ref.A
        np.testing.assert_array_equal(tab.A, A)
        np.testing.assert_array_equal(tab.b, np.asarray(ref.B, float))
        np.testing.assert_array_equal(tab.c, np.asarray(ref.C[:stages], float))
        assert tab.order == ref.order
