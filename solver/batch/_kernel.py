"""The compiled case loop: many load cases of one model in one call, warm-started along the cases.

Per case ``c`` with load term ``b_c = B_L w_c`` (the same steps as a single solve's answer,
:func:`solver._solve._solve_model`, on a fixed discretization)::

    predict   z = z_prev + dz,  J_prev dz = [b_c - b_prev; 0]      (tangent of the previous case; optional)
    coarse    damped Newton on the coarse grid until max|G| <= res_tol   (run_iteration)
    doubling  one Newton step on the grid with twice the steps           (step_doubling: estimate, z_c, z_f)
    fine      when that step left max|G_f| > res_tol: Newton on the fine grid
    answer    Richardson: x = x_f + (x_f - x_c) / (2^p - 1) for z and the link end quantities E

A case whose Newton fails, whose check fails or whose estimate exceeds tol is marked
:data:`REDO`: the caller solves it the long way (continuation, refinement), as ``solve`` would.
"""

from __future__ import annotations

import numpy as np
from numba import njit

from .._newton import CONVERGED, MIN_DAMPING, ROUNDING, run_iteration
from .._shooting import _end_quantities, band_factor, solve_system, step_doubling

__all__ = ["DONE", "REDO", "solve_cases", "jacobian_sign"]

DONE, REDO = 0, 1


@njit(cache=True, nogil=True)
def jacobian_sign(J, band):  # pragma: no cover - compiled
    """Sign of ``det J`` of a shooting Jacobian (band storage or dense, as the Newton iteration returns it) up
    to the problem's fixed row and column orders: the sign changes exactly where ``J`` passes through a
    singular matrix, i.e. where an equilibrium's stability can change.  0: singular."""
    n = J.shape[0]
    if band[0] and n == band[1].shape[0]:
        perm, rows, kl, ku = band[1], band[2], band[3], band[4]
        if J.shape[1] != n:
            return band_factor(J.copy(), kl, ku)[1]
        A = np.zeros((n, 2 * kl + ku + 1))
        for i in range(n):
            pi = rows[i]
            for j in range(max(0, i - kl), min(n - 1, i + ku) + 1):
                A[i, j - i + kl] = J[pi, perm[j]]
        return band_factor(A, kl, ku)[1]
    sign, logdet = np.linalg.slogdet(J)
    if not np.isfinite(logdet):
        return 0
    return 1 if sign > 0 else -1


@njit(cache=True, nogil=True)
def solve_cases(z0, J0, b_prev0, loads, kind, search, angle_mask, res_tol, tol, max_iter, lb, ub, order, predict,
                flow, asm, flow_fine, asm_fine, no_dir, border):  # pragma: no cover - compiled
    """Solve the cases ``loads`` (nc, nr) from the converged state ``z0`` (n,) at load term ``b_prev0`` (nr,)
    with its Jacobian ``J0`` (band or dense storage of ``asm``; empty: no first prediction).

    Returns
    -------
    Z : ndarray, shape (nc, n)
        Answers (extrapolated).
    E : ndarray, shape (nc, l, 10)
        Link end quantities of the answers.
    status : ndarray of int, shape (nc,)
        :data:`DONE` or :data:`REDO`.
    iterations, residual, estimate : ndarray, shape (nc,)
        Newton iterations (coarse and fine), the answer's residual (fine grid) and error estimate.
    signs : ndarray of int, shape (nc,)
        :func:`jacobian_sign` of the converged coarse Jacobian (0: not converged, or singular).
    z_last, J_last, b_last
        The last converged coarse state, its Jacobian and load term (the next chunk's start).
    """
    nc, nr = loads.shape
    n = z0.shape[0]
    nl = asm[5].shape[0]
    Z = np.zeros((nc, n))
    E = np.zeros((nc, nl, 10))
    status = np.full(nc, REDO, dtype=np.int64)
    signs = np.zeros(nc, dtype=np.int64)
    iterations = np.zeros(nc, dtype=np.int64)
    residual = np.full(nc, np.inf)
    estimate = np.full(nc, np.inf)
    a = 1.0 / (2.0**order - 1.0)
    z = z0.copy()
    J = J0
    b_prev = b_prev0.copy()
    rhs = np.zeros(n)
    clock = np.zeros(2)  # (untimed: the batch has no time limit per case)
    for c in range(nc):
        b = loads[c]
        start = z
        if predict and J.size > 0:
            for i in range(nr):
                rhs[i] = b[i] - b_prev[i]
            try:
                dz = solve_system(J, rhs, asm[16])
                if np.all(np.isfinite(dz)):
                    start = z + dz
            except Exception:  # noqa: BLE001 - a singular previous Jacobian: start from the previous state
                start = z
        y, st, its, res, _, Jc, _, y1 = run_iteration(start, kind, search, angle_mask, res_tol, max_iter, lb, ub,
                                                      MIN_DAMPING, np.inf, flow, asm, b, no_dir, border, clock)
        iterations[c] = its
        if not (st == CONVERGED or st == ROUNDING) or Jc.size == 0:
            continue
        z, J = y, Jc
        b_prev[:] = b
        signs[c] = jacobian_sign(Jc, asm[16])
        est, zf, resf, Ec, Ef, zc = step_doubling(y, y1, Jc, b, flow, asm, flow_fine, asm_fine)
        estimate[c] = est
        if not est <= tol:
            continue
        if not resf <= res_tol:
            yf, stf, itf, resf2, _, _, _, y1f = run_iteration(zf, kind, search, angle_mask, res_tol, max_iter, lb, ub,
                                                              MIN_DAMPING, np.inf, flow_fine, asm_fine, b, no_dir,
                                                              border, clock)
            iterations[c] += itf
            if not (stf == CONVERGED or stf == ROUNDING):
                continue
            zf, resf = yf, resf2
            Ef = _end_quantities(yf, y1f, asm_fine)
        Z[c] = zf + a * (zf - zc)
        E[c] = Ef + a * (Ef - Ec)
        residual[c] = resf
        status[c] = DONE
    return Z, E, status, iterations, residual, estimate, signs, z, J, b_prev
