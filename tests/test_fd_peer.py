"""The finite-difference peer of the benchmarks (thesis Ch. 2.5.1, ``benchmarks.peers.fdm_cantilever``)
against the Frisch-Fay closed form and the exact circle: second-order convergence in the intervals N."""

import math

import pytest
from reference.frisch_fay import cantilever_tip

from benchmarks.peers import curved_cantilever_bvp, fdm_cantilever


def _error(k: float, alpha: float, n: int) -> float:
    x, y, _ = cantilever_tip(k, alpha)
    (xt, yt, _), info = fdm_cantilever(k * math.cos(alpha), k * math.sin(alpha), 0.0, n)
    assert info["success"], info
    return math.hypot(xt - x, yt - y)


@pytest.mark.parametrize("k, alpha", [(1.0, math.pi / 2), (10.0, math.pi / 2), (5.0, 3 * math.pi / 4)])
def test_second_order_against_frisch_fay(k, alpha):
    errors = [_error(k, alpha, n) for n in (50, 100, 200)]
    for coarse, fine in zip(errors, errors[1:], strict=False):
        assert 3.9 < coarse / fine < 4.1, errors
    assert _error(k, alpha, 2000) < 1e-6


def test_end_moment_circles():
    # full circle: psi = 2 pi u exactly at the nodes, and the trapezoidal rule is exact over a full period
    (x, y, psi), info = fdm_cantilever(0.0, 0.0, 2 * math.pi, 20)
    assert info["success"] and math.hypot(x, y) < 1e-12 and psi == pytest.approx(2 * math.pi, abs=1e-12)
    # a quarter circle (radius 2 / pi) converges at second order
    exact = (2 / math.pi, 2 / math.pi)
    errs = []
    for n in (20, 40):
        (x, y, _), _ = fdm_cantilever(0.0, 0.0, math.pi / 2, n)
        errs.append(math.hypot(x - exact[0], y - exact[1]))
    assert 3.9 < errs[0] / errs[1] < 4.1


def test_arc_against_solve_bvp():
    """Constant initial curvature (a quarter-circle arc) with a tip force, against the collocation peer."""
    (xr, yr, _), res = curved_cantilever_bvp(0.0, -3.0, 0.0, math.pi / 2, 1e-10)
    assert res.success
    errs = []
    for n in (100, 200):
        (x, y, _), info = fdm_cantilever(0.0, -3.0, 0.0, n, curvature=math.pi / 2)
        assert info["success"]
        errs.append(math.hypot(x - xr, y - yr))
    assert 3.9 < errs[0] / errs[1] < 4.1 and errs[1] < 1e-5


def test_load_steps():
    x, y, _ = cantilever_tip(10.0, math.pi / 2)
    (xc, _, _), cold = fdm_cantilever(0.0, 10.0, 0.0, 400, steps=1)
    if not cold["success"]:      # a failed Newton solve is reported, not returned as an answer
        assert math.isnan(xc) and cold["load_steps"] == 1
    (xs, ys, _), stepped = fdm_cantilever(0.0, 10.0, 0.0, 400, steps=10)
    assert stepped["success"] and stepped["load_steps"] == 10 and math.hypot(xs - x, ys - y) < 1e-4
