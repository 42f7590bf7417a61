"""The compiled damped (Gauss-)Newton iteration (solver/_newton.py) and its driver ``iterate``.

References are independent of the code under test: ``scipy.optimize.lsq_linear`` for the bounded
least squares, the Frisch-Fay closed form for the converged cantilever, central finite differences
for the bordered Jacobian, and the merit ``0.5 |G|^2`` recomputed at every iterate."""

import math

import numpy as np
import pytest
from reference.frisch_fay import cantilever_tip
from scipy.optimize import lsq_linear
from specs import cantilever, sixbar

from solver import solve
from solver._methods import METHODS, iterate
from solver._newton import CORRECTIONS, SEARCHES, bvls, evaluate, run_iteration
from solver._solve import _bounds, cached_model, initial_discretization, load_rates, problem_for

INF = math.inf

# --------------------------------------------------------------------------- 1. bvls vs scipy
# Reference problems: (id, rows m, columns n, seed, bound kind of every column).  Bounds are placed
# relative to the unconstrained least-squares solution x_u so that activity is by design:
#   f  free                       l  lower bound only, above x_u (active)    L  lower only, below x_u (inactive)
#   u  upper bound only, below x_u (active)                                  b  tight box not containing x_u
#   w  wide box around x_u (inactive)                                        e  lb == ub (fixed variable)
BVLS_PROBLEMS = [
    (1, 6, 6, 11, "flubwL"),        # square, one of every kind but e
    (2, 12, 5, 12, "bbbbb"),        # tall, every column boxed away from x_u: many active
    (3, 9, 4, 13, "wwLf"),          # tall, unconstrained solution already feasible
    (4, 8, 8, 14, "lluubbff"),      # square, half-infinite and tight bounds mixed
    (5, 20, 10, 15, "fLlubwbuLf"),  # tall, mixed
    (6, 7, 3, 16, "lub"),           # tall, every bound active
    (7, 5, 5, 17, "wwwww"),         # square, inside a finite box
]
# fixed variables (lb == ub); scipy rejects them, so the reference eliminates them first
BVLS_FIXED_PROBLEMS = [
    (8, 6, 3, 0, "ebL"),
    (9, 10, 6, 8, "lebuef"),
]


def _bvls_problem(m: int, n: int, seed: int, kinds: str):
    rng = np.random.default_rng(seed)
    A = rng.standard_normal((m, n))
    b = 3.0 * rng.standard_normal(m)
    xu = np.linalg.lstsq(A, b, rcond=None)[0]
    lb, ub = np.full(n, -INF), np.full(n, INF)
    for j, k in enumerate(kinds):
        gap = rng.uniform(0.2, 1.0)
        if k == "l":
            lb[j] = xu[j] + gap
        elif k == "L":
            lb[j] = xu[j] - gap
        elif k == "u":
            ub[j] = xu[j] - gap
        elif k == "b":
            side = 1.0 if rng.random() < 0.5 else -1.0
            lo, hi = sorted((xu[j] + side * gap, xu[j] + side * (gap + 0.3)))
            lb[j], ub[j] = lo, hi
        elif k == "w":
            lb[j], ub[j] = xu[j] - 1.0 - gap, xu[j] + 1.0 + gap
        elif k == "e":
            lb[j] = ub[j] = xu[j] + gap
    return A, b, lb, ub, xu


def _reference_bvls(A, b, lb, ub):
    """scipy's BVLS, with fixed (lb == ub) columns moved to the right-hand side."""
    fixed = lb == ub
    x = np.where(fixed, lb, 0.0)
    r = b - A[:, fixed] @ lb[fixed]
    free = ~fixed
    sol = lsq_linear(A[:, free], r, bounds=(lb[free], ub[free]), method="bvls", tol=1e-15)
    assert sol.success
    x[free] = sol.x
    return x


def _check_bvls(m, n, seed, kinds):
    A, b, lb, ub, xu = _bvls_problem(m, n, seed, kinds)
    assert np.linalg.matrix_rank(A) == n  # full column rank: the minimizer is unique
    x = bvls(A, b, lb, ub)
    ref = _reference_bvls(A, b, lb, ub)
    assert np.all(lb <= x) and np.all(x <= ub)  # feasible exactly, no tolerance
    f, fref = np.linalg.norm(A @ x - b), np.linalg.norm(A @ ref - b)
    assert abs(f - fref) <= 1e-10 * fref
    np.testing.assert_allclose(x, ref, rtol=1e-8, atol=1e-9)
    return x, ref, xu, lb, ub


@pytest.mark.parametrize("pid, m, n, seed, kinds", BVLS_PROBLEMS, ids=[f"P{p[0]}" for p in BVLS_PROBLEMS])
def test_bvls_matches_scipy(pid, m, n, seed, kinds):
    x, ref, xu, lb, ub = _check_bvls(m, n, seed, kinds)
    active = int(np.sum((ref == lb) | (ref == ub)))
    must = sum(k in "lub" for k in kinds)
    if must >= 2:  # the problem is built so that several bounds bind: check that it does
        assert int(np.sum((x == lb) | (x == ub))) >= 2 and active >= 2
    if set(kinds) <= set("fwL"):  # unconstrained solution feasible: bvls is plain least squares
        np.testing.assert_allclose(x, xu, rtol=1e-12, atol=1e-12)
        assert active == 0


@pytest.mark.parametrize("pid, m, n, seed, kinds", BVLS_FIXED_PROBLEMS,
                         ids=[f"P{p[0]}" for p in BVLS_FIXED_PROBLEMS])
def test_bvls_fixed_variables(pid, m, n, seed, kinds):
    _check_bvls(m, n, seed, kinds)


def test_bvls_fixed_variable_minimal():
    # 3 x 2, x0 fixed at 0, x1 >= -1; unconstrained x_u = (5, -2) clips x1 to -1, but with x0 = 0 the
    # optimum is x1 = 0.5 (interior): minimize (x1 - 3)^2 + (x1 + 2)^2 + 25
    A = np.array([[1.0, 1.0], [0.0, 1.0], [1.0, 0.0]])
    b = A @ np.array([5.0, -2.0])
    x = bvls(A, b, np.array([0.0, -1.0]), np.array([0.0, INF]))
    np.testing.assert_allclose(x, [0.0, 0.5], atol=1e-12)


# --------------------------------------------------------------------------- shooting problems
def _problem(spec: dict, method: str):
    model, loads = cached_model(spec)
    meth = METHODS[method]()
    disc = initial_discretization(model, meth, spec["solver"]["tol"], load_rates(model, loads))
    return problem_for(model, disc), model, loads, meth


def _linear_predictor(prob, model, loads):
    """Undeformed state plus the zero-load tangent: J0 dz = [B_L w; 0]."""
    z0 = prob.initial_guess()
    _, J0, ok = prob.residual_jacobian(z0, 0.0)
    assert ok
    rhs = np.zeros(prob.n)
    rhs[: len(model.rows)] = model.BL @ loads
    return z0 + np.linalg.solve(J0, rhs)


# --------------------------------------------------------------------------- 2. iterate: every method
# (id, k = P L^2 / EI); force along +y.  Fixed discretization (2 segments for gmsm, 12 dop853 steps per
# segment): its truncation error is far below the 1e-11 accuracy asked from the tip.
ITERATE_PROBLEMS = [(1, 1.0), (2, 3.0)]
ITERATE_STEPS = 12
ITERATE_TOL = 1e-12
TIP_ACCURACY = 1e-11
MAX_ITERS = {"gmsm": 15, "gsm": 40, "bounded-gn": 40}  # gmsm from the linear predictor, others from straight


@pytest.mark.parametrize("method", sorted(METHODS))
@pytest.mark.parametrize("pid, k", ITERATE_PROBLEMS, ids=[f"P{p[0]}" for p in ITERATE_PROBLEMS])
def test_iterate_converges_to_frisch_fay(pid, k, method):
    spec = cantilever(P=k, tol=1e-10, method=method, segments=2, steps=ITERATE_STEPS)
    prob, model, loads, meth = _problem(spec, method)
    assert prob.disc.segments == ((2,) if meth.multiple_shooting else (1,))
    z0 = _linear_predictor(prob, model, loads) if method == "gmsm" else prob.initial_guess()
    bounds = _bounds(prob, prob.initial_guess()) if meth.correction == "bounded" else None
    r = iterate(meth, prob.system(1.0, loads), z0, ITERATE_TOL, 60, bounds)
    assert r.converged, r.message
    assert r.residual <= ITERATE_TOL and r.iterations <= MAX_ITERS[method]
    G, _, ok = prob.residual_jacobian(r.z, 1.0, loads, jacobian=False)
    assert ok and np.max(np.abs(G)) <= ITERATE_TOL
    assert r.jac is not None and r.jac.shape == (prob.n, prob.n)
    th, _, x, y = prob.end_states(r.z)[-1]
    xr, yr, thr = cantilever_tip(k, math.pi / 2)
    assert abs(x - xr) <= TIP_ACCURACY and abs(y - yr) <= TIP_ACCURACY and abs(th - thr) <= TIP_ACCURACY


# --------------------------------------------------------------------------- 3. status codes
FOUR_BAR = {  # three pinned links on two ground pins: a one-degree-of-freedom mechanism
    "joints": [{"id": "A", "x": 0, "y": 0, "type": "revolute", "ground": "fixed"},
               {"id": "B", "x": 0, "y": 1, "type": "revolute"}, {"id": "C", "x": 1, "y": 1, "type": "revolute"},
               {"id": "D", "x": 1, "y": 0, "type": "revolute", "ground": "fixed"}],
    "links": [{"id": "L1", "start": "A", "end": "B", "EI": 1}, {"id": "L2", "start": "B", "end": "C", "EI": 1},
              {"id": "L3", "start": "C", "end": "D", "EI": 1}],
    "loads": [{"joint": "B", "Fx": 1.0}],
}


@pytest.mark.filterwarnings("ignore::scipy.linalg.LinAlgWarning")  # the zero-load LU is singular too
def test_free_rigid_body_motion_is_a_singular_jacobian():
    res = solve(FOUR_BAR)
    assert res.status == "failed"
    assert "singular" in res.message.lower()


@pytest.mark.parametrize("n_iter", [1, 3])
def test_max_iterations_message(n_iter):
    res = solve(cantilever(P=5.0, tol=1e-10, max_iterations=n_iter, continuation=False))
    assert res.status == "failed"
    assert f"no convergence in {n_iter} iterations" in res.message
    assert res.iterations == n_iter and res.residual > 1e-13


@pytest.mark.parametrize("method", sorted(METHODS))
def test_time_limit_in_the_past(method):
    prob, model, loads, meth = _problem(cantilever(P=3.0, method=method), method)
    z0 = prob.initial_guess()
    r = iterate(meth, prob.system(1.0, loads), z0, 1e-12, 50, t_end=0.0)
    assert not r.converged and r.message == "time limit reached"
    assert r.iterations == 0 and not r.full_steps
    np.testing.assert_array_equal(r.z, z0)


def test_non_finite_start_is_an_overflow():
    prob, model, loads, meth = _problem(cantilever(P=3.0), "gmsm")
    z0 = prob.initial_guess()
    z0[0] = np.nan
    r = iterate(meth, prob.system(1.0, loads), z0, 1e-12, 50)
    assert not r.converged and r.message == "integration overflowed at the starting point"


# --------------------------------------------------------------------------- 4. bordered evaluate
# sixbar with two shooting segments per link, load factor 0.7, the Fy(J2) slot swept; random border row
BORDER_LAMBDA = 0.7


def test_bordered_jacobian_against_finite_differences():
    spec = sixbar(Fy=1.0, segments=2, steps=10)
    model, w0 = cached_model(spec)
    meth = METHODS["gmsm"]()
    disc = initial_discretization(model, meth, 1e-9, load_rates(model, w0))
    prob = problem_for(model, disc)
    n = prob.n
    rng = np.random.default_rng(7)
    dw = np.zeros_like(w0)
    dw[0] = 2.0
    t = rng.standard_normal(n + 1)
    yk = np.concatenate([prob.initial_guess(), [0.1]])
    ds = 0.05
    s = prob.system(BORDER_LAMBDA, w0, direction=dw, border=(t, yk, ds))
    y = yk + 0.05 * rng.standard_normal(n + 1)
    G, J, ok, _ = evaluate(y, True, s.flow, s.asm, s.load_base, s.load_dir, s.border)
    assert ok and G.shape == (n + 1,) and J.shape == (n + 1, n + 1)
    # residual: the plain system at loads w0 + mu dw, then the arc-length row
    Gz = prob.residual_jacobian(y[:n], BORDER_LAMBDA, w0 + y[n] * dw, jacobian=False)[0]
    np.testing.assert_allclose(G[:n], Gz, rtol=1e-13, atol=1e-13)
    assert G[n] == pytest.approx(float(t @ (y - yk)) - ds, abs=1e-14)
    eps = 1e-6
    fd = np.empty_like(J)
    for c in range(n + 1):
        e = np.zeros(n + 1)
        e[c] = eps
        fd[:, c] = (evaluate(y + e, False, s.flow, s.asm, s.load_base, s.load_dir, s.border)[0]
                    - evaluate(y - e, False, s.flow, s.asm, s.load_base, s.load_dir, s.border)[0]) / (2 * eps)
    np.testing.assert_allclose(J, fd, rtol=1e-6, atol=1e-7)
    assert np.any(J[:, n] != 0.0)  # the load column is exercised, not trivially zero
    np.testing.assert_array_equal(J[n], t)


# --------------------------------------------------------------------------- 5. quadratic line search
# (id, k): moderately hard cantilever from the straight guess (angle cap and damping both engage)
LINE_SEARCH_PROBLEMS = [(1, 8.0)]


@pytest.mark.parametrize("pid, k", LINE_SEARCH_PROBLEMS, ids=[f"P{p[0]}" for p in LINE_SEARCH_PROBLEMS])
def test_quadratic_line_search_never_increases_merit(pid, k):
    prob, model, loads, meth = _problem(cantilever(P=k, method="gsm", steps=8), "gsm")
    assert meth.line_search == "quadratic"
    s = prob.system(1.0, loads)
    z0 = prob.initial_guess()
    n = prob.n
    tol = 1e-12

    def merit(z):
        G, _, ok = prob.residual_jacobian(z, 1.0, loads, jacobian=False)
        assert ok
        return 0.5 * float(G @ G)

    merits = [merit(z0)]
    status = -1
    for max_iter in range(1, 41):
        y, status, its, res, full, J, _, _ = run_iteration(
            z0, CORRECTIONS[meth.correction], SEARCHES[meth.line_search], s.angle_mask, tol, max_iter,
            np.full(n, -INF), np.full(n, INF), 2.0**-14, INF, s.flow, s.asm, s.load_base, s.load_dir, s.border,
            np.zeros(2))
        merits.append(merit(y))
        if res <= tol:
            break
        assert its == max_iter
    assert res <= tol and len(merits) >= 4  # it converges, and needed several damped steps
    assert np.all(np.diff(merits) <= 0.0), merits
