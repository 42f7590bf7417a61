"""Damped (Gauss-)Newton iteration, compiled: one implementation for every method.

A method (see :mod:`solver._methods`) is data here: a correction kind and a
line-search kind.  The iteration evaluates the multiple-shooting system of a
:class:`~solver._shooting.Problem` (its compiled flows and assembly) without
returning to Python, so a solve costs its integrations and LU factorizations
rather than interpreter overhead.

One iteration at ``y`` with residual ``G`` and Jacobian ``J``::

    correction   newton:        J dy = -G                       (LU; singular -> stop)
                 gauss-newton:  min |J dy + G|                  (least squares)
                 bounded:       min |J y' - (J y - G)|, lb <= y' <= ub,  dy = y' - y   (BVLS)
    angle cap    |dy| on angle unknowns <= MAX_ANGLE_STEP (scaled down, not clipped)
    line search  armijo:    beta = 1, 1/2, ... until 0.5|G|^2 decreases by ARMIJO beta slope
                 quadratic: parabola through beta = 1/4, 1/2, 1 (thesis 2.2.1), its minimum
    stop         max|G| <= tol, or the step is at rounding level (STAGNATION)

Bordered systems (pseudo-arc-length continuation) append the load parameter
``mu`` to the unknowns and the row ``t . (y - y_k) - ds`` to the residual.
"""

from __future__ import annotations

import time

import numpy as np
from numba import njit, objmode

from ._shooting import (
    JAC_BAND,
    JAC_DENSE,
    JAC_NONE,
    _all_flows,
    _assemble,
    grown_ok,
    jacobian_times,
    maxabs,
    maxabs_masked,
    solve_system,
)

__all__ = ["CORRECTIONS", "SEARCHES", "STATUS_MESSAGES", "run_iteration", "bvls", "evaluate"]

ARMIJO = 1e-4            # sufficient decrease of 0.5*|G|^2 along the step
BACKTRACK = 0.5          # step shrink factor on rejection
MIN_DAMPING = 2.0**-14   # give up on the line search below this step fraction
MAX_ANGLE_STEP = 1.0     # rad; larger angle corrections are scaled down
QUAD_BETAS = (0.25, 0.5, 1.0)  # GSM's three trial steps (thesis 2.2.1)
STAGNATION = 1e-14       # relative step size treated as converged at rounding
ROUNDING_FACTOR = 1e3    # a stagnated iterate within this factor of tol counts as converged
BVLS_MAX_ITER = 200      # active-set changes allowed in one bounded least-squares solve
# evaluations' time (of the first one with its Jacobian) that must fit before the time limit for another
# iteration: a correction and the full step (Armijo), or a correction, four trial steps and the chosen one,
# each with half an evaluation to spare (a large model's evaluations vary: a 25,850-unknown chain's band
# storage is 1.4 GB, and its page faults made one iteration a third slower than the first in a CI run)
TIME_AHEAD = 2.5
TIME_AHEAD_QUAD = 6.5

CORRECTIONS = {"newton": 0, "gauss-newton": 1, "bounded": 2}
SEARCHES = {"armijo": 0, "quadratic": 1}

CONVERGED, ROUNDING, STAGNATED, MAX_ITER, SINGULAR, LINE_SEARCH, TIME_LIMIT, OVERFLOW = range(8)
STATUS_MESSAGES = {
    CONVERGED: "converged",
    ROUNDING: "converged (step at rounding level)",
    STAGNATED: "stagnated",
    MAX_ITER: "no convergence in {max_iter} iterations",
    SINGULAR: "singular Jacobian: the mechanism has a zero-stiffness mode here (check grounds and pins)",
    LINE_SEARCH: "line search failed: no decrease of the residual along the correction",
    TIME_LIMIT: "time limit reached",
    OVERFLOW: "integration overflowed at the starting point",
}


@njit(cache=True)  # (object mode inside: it takes the GIL for the clock read)
def _now() -> float:  # pragma: no cover - compiled
    with objmode(t="float64"):
        t = time.perf_counter()
    return t


@njit(cache=True, nogil=True)
def evaluate(y, jac, flow, asm, load_base, load_dir, border):  # pragma: no cover - compiled
    """Residual (m,), Jacobian (empty for ``jac`` :data:`~solver._shooting.JAC_NONE`; dense (m, m), or band
    storage for :data:`~solver._shooting.JAC_BAND` on a large unbordered problem), finiteness, and the
    segment end states (K, 4) at ``y``.

    ``flow`` and ``asm`` are a problem's compiled-argument tuples, ``load_base``
    and ``load_dir`` (nr,) the load term ``B_L w`` and its direction, and
    ``border = (active, t, y_k, ds)`` the arc-length row (``active`` False: none)."""
    active, tk, yk, ds = border
    n = y.shape[0] - 1 if active else y.shape[0]
    z = y[:n]
    load = load_base.copy()
    if active:
        load += y[n] * load_dir
    y1, S, _, ok = _all_flows(z, jac != JAC_NONE, False, *flow)
    G, J = _assemble(z, y1, S, load, JAC_DENSE if active and jac != JAC_NONE else jac, *asm)
    if active:
        Ga = np.empty(n + 1)
        Ga[:n] = G
        acc = -ds
        for i in range(n + 1):
            acc += tk[i] * (y[i] - yk[i])
        Ga[n] = acc
        G = Ga
        if jac:
            Ja = np.zeros((n + 1, n + 1))
            Ja[:n, :n] = J
            nr = load_dir.shape[0]
            Ja[:nr, n] = -load_dir
            Ja[n, :] = tk
            J = Ja
    return G, J, ok and maxabs(G) < np.inf, y1


@njit(cache=True, nogil=True)
def bvls(A, b, lb, ub, t_end=np.inf):  # pragma: no cover - compiled
    """Bounded-variable least squares ``min |A x - b|, lb <= x <= ub`` (active set, Stark-Parker style).

    Parameters
    ----------
    A : ndarray, shape (m, n)
    b : ndarray, shape (m,)
    lb, ub : ndarray, shape (n,)
        Bounds (``-inf``/``inf`` allowed; ``lb <= ub``).
    t_end : float, optional
        ``time.perf_counter()`` value after which the active-set iterations stop with the feasible point
        reached (each one is a dense least-squares solve: on hundreds of unknowns, many take seconds).

    Returns
    -------
    x : ndarray, shape (n,)
    """
    n = A.shape[1]
    x = np.linalg.lstsq(A, b)[0]
    inside = True
    for i in range(n):
        if x[i] < lb[i] or x[i] > ub[i]:
            inside = False
    if inside:
        return x
    # start from the bound-clipped point; variables at a bound are fixed until their gradient says release
    bound = np.zeros(n, dtype=np.bool_)
    for i in range(n):
        if x[i] <= lb[i]:
            x[i] = lb[i]
            bound[i] = True
        elif x[i] >= ub[i]:
            x[i] = ub[i]
            bound[i] = True
    blocked = np.zeros(n, dtype=np.bool_)  # released, then hit again without progress: keep bound this round
    released = -1
    for _ in range(BVLS_MAX_ITER):
        if t_end < np.inf and _now() > t_end:
            return x
        # solve for the free variables with the bound ones fixed
        free = np.flatnonzero(~bound)
        if free.shape[0] > 0:
            r = b - A @ x
            for j in free:
                r += A[:, j] * x[j]
            Af = np.ascontiguousarray(A[:, free])
            xf = np.linalg.lstsq(Af, r)[0]
            # move toward xf as far as the bounds allow
            alpha = 1.0
            hit = -1
            hit_value = 0.0
            for q in range(free.shape[0]):
                j = free[q]
                d = xf[q] - x[j]
                if d < 0 and xf[q] < lb[j]:
                    a = (lb[j] - x[j]) / d
                    if a < alpha:
                        alpha, hit, hit_value = a, j, lb[j]
                elif d > 0 and xf[q] > ub[j]:
                    a = (ub[j] - x[j]) / d
                    if a < alpha:
                        alpha, hit, hit_value = a, j, ub[j]
            for q in range(free.shape[0]):
                j = free[q]
                x[j] += alpha * (xf[q] - x[j])
            if hit >= 0:
                x[hit] = hit_value
                bound[hit] = True
                if alpha > 0.0:
                    blocked[:] = False
                elif hit == released:
                    blocked[hit] = True
                continue
        # optimal for the current set: release the bound variable whose gradient points inside most
        w = A.T @ (b - A @ x)
        best, release = 0.0, -1
        for j in range(n):
            if bound[j] and not blocked[j] and lb[j] < ub[j]:
                if x[j] <= lb[j] and w[j] > best:
                    best, release = w[j], j
                elif x[j] >= ub[j] and -w[j] > best:
                    best, release = -w[j], j
        if release < 0 or best <= 1e-14 * (1.0 + maxabs(w)):
            return x
        bound[release] = False
        released = release
    return x


@njit(cache=True, nogil=True)
def _correction(kind, J, G, y, lb, ub, band, t_end=np.inf):  # pragma: no cover - compiled
    """Correction ``dy`` and whether it is usable (False: singular ``J``); ``band`` the problem's band
    layout (:func:`solver._shooting.solve_system`)."""
    n = y.shape[0]
    dy = np.zeros(n)
    if kind == 0:
        try:
            dy = solve_system(J, -G, band)
        except Exception:  # noqa: BLE001 - numba raises a generic error for singular matrices
            return dy, False
        return dy, grown_ok(dy, G)
    if kind == 1:
        dy = np.linalg.lstsq(J, -G)[0]
        return dy, maxabs(dy) < np.inf
    target = J @ y - G
    xb = bvls(J, target, lb, ub, t_end)
    for i in range(n):
        xb[i] = min(max(xb[i], lb[i]), ub[i])
    return xb - y, maxabs(xb) < np.inf


@njit(cache=True, nogil=True)
def _merit(G) -> float:  # pragma: no cover - compiled
    return 0.5 * float(G @ G)


@njit(cache=True, nogil=True)
def run_iteration(y0, kind, search, angle_mask, tol, max_iter, lb, ub, min_damping, t_end, flow, asm,
                  load_base, load_dir, border, clock):  # pragma: no cover - compiled
    """Damped iteration from ``y0`` until ``max|G| <= tol`` (see the module docstring).

    Parameters
    ----------
    clock : ndarray, shape (2,)
        Under a time limit (``t_end`` finite), the longest evaluation with its Jacobian and the longest
        correction seen so far (s), updated in place: the calls of one solve share it, so a call's first
        clock check already knows what a correction costs (a large band's LU takes several evaluations).

    Returns
    -------
    y : ndarray, shape (m,)
    status : int
        One of the codes of :data:`STATUS_MESSAGES`.
    iterations : int
    residual : float
    full_steps : bool
        Whether every step was taken undamped.
    J : ndarray, shape (m, m)
        Jacobian at ``y`` (empty if never evaluated there).
    y1_start, y1 : ndarray, shape (K, 4)
        Segment end states at ``y0`` and at ``y``.
    """
    y = y0.copy()
    full = True
    jm = JAC_BAND if kind == 0 else JAC_DENSE  # (least squares and BVLS work on the dense J)
    timed = t_end < np.inf
    t_start = _now() if timed else 0.0
    G, J, ok, y1 = evaluate(y, jm, flow, asm, load_base, load_dir, border)
    y1_start = y1
    if not ok:
        return y, OVERFLOW, 0, np.inf, False, J, y1_start, y1
    # the clock checks look ahead by clock[0] (s per evaluation with its Jacobian) and clock[1] (s per
    # correction), the longest seen in this call or an earlier one of the same solve
    t_corr = 0.0
    if timed:
        clock[0] = max(clock[0], _now() - t_start)
    for it in range(1, max_iter + 1):
        res = maxabs(G)
        if res <= tol:
            return y, CONVERGED, it - 1, res, full, J, y1_start, y1
        if timed:
            now = _now()
            # a correction (at first taken as an evaluation's cost, in TIME_AHEAD) and the evaluations that
            # follow it
            if now + (TIME_AHEAD_QUAD if search == 1 else TIME_AHEAD) * clock[0] + clock[1] > t_end:
                return y, TIME_LIMIT, it - 1, res, False, J, y1_start, y1
            t_corr = now
        dy, usable = _correction(kind, J, G, y, lb, ub, asm[16], t_end)
        if timed:
            clock[1] = max(clock[1], _now() - t_corr)
        if not usable:
            return y, SINGULAR, it - 1, res, False, J, y1_start, y1
        big = maxabs_masked(dy, angle_mask)
        if big > MAX_ANGLE_STEP:
            dy *= MAX_ANGLE_STEP / big
            full = False
        f0 = _merit(G)
        slope = min(float(G @ jacobian_times(J, dy, asm[16])), -1e-300)
        beta = 0.0
        Gn, Jn, y1n = G, J, y1
        if search == 1:
            # thesis 2.2.1: three trial steps, the parabola's minimum in [b1, b3], else the best trial
            b1, b2, b3 = QUAD_BETAS
            f1 = _merit(evaluate(y + b1 * dy, JAC_NONE, flow, asm, load_base, load_dir, border)[0])
            f2 = _merit(evaluate(y + b2 * dy, JAC_NONE, flow, asm, load_base, load_dir, border)[0])
            f3 = _merit(evaluate(y + b3 * dy, JAC_NONE, flow, asm, load_base, load_dir, border)[0])
            if np.isfinite(f1) and np.isfinite(f2) and np.isfinite(f3):
                best, bestf = 0.0, f0
                if f1 < bestf:
                    best, bestf = b1, f1
                if f2 < bestf:
                    best, bestf = b2, f2
                if f3 < bestf:
                    best, bestf = b3, f3
                # Lagrange parabola through the three points: curvature and vertex
                d12 = (f2 - f1) / (b2 - b1)
                d23 = (f3 - f2) / (b3 - b2)
                curv = (d23 - d12) / (b3 - b1)
                if curv > 0:
                    vert = 0.5 * (b1 + b2) - d12 / (2.0 * curv)
                    vert = min(max(vert, b1), b3)
                    fv = _merit(evaluate(y + vert * dy, JAC_NONE, flow, asm, load_base, load_dir, border)[0])
                    if fv < bestf:
                        best, bestf = vert, fv
                if best > 0.0:
                    Gn, Jn, okn, y1n = evaluate(y + best * dy, jm, flow, asm, load_base, load_dir, border)
                    if okn:
                        beta = best
        if beta == 0.0:
            b = 1.0
            while b >= min_damping:
                if b < 1.0 and timed and _now() + clock[0] > t_end:  # (an evaluation of a large model takes long)
                    return y, TIME_LIMIT, it, res, False, J, y1_start, y1
                Gn, Jn, okn, y1n = evaluate(y + b * dy, jm, flow, asm, load_base, load_dir, border)
                if okn and _merit(Gn) <= f0 + ARMIJO * b * slope:
                    beta = b
                    break
                b *= BACKTRACK
        if beta == 0.0:
            # no decrease along the correction: at rounding level where the residual is already within
            # ROUNDING_FACTOR of tol (a long chain's residual cannot fall below n eps; the error estimate judges)
            return y, (ROUNDING if res <= ROUNDING_FACTOR * tol else LINE_SEARCH), it, res, False, J, y1_start, y1
        if beta < 1.0:
            full = False
        step = beta * dy
        y = y + step
        G, J, y1 = Gn, Jn, y1n
        if maxabs(step) <= STAGNATION * (1.0 + maxabs(y)):
            res = maxabs(G)
            return y, (ROUNDING if res <= ROUNDING_FACTOR * tol else STAGNATED), it, res, full, J, y1_start, y1
    res = maxabs(G)
    return y, (CONVERGED if res <= tol else MAX_ITER), max_iter, res, full, J, y1_start, y1
