"""Load continuation in the load factor ``lam`` from 0 to 1, compiled.

One call traces the whole path without returning to Python: tangent predictor,
the damped iteration of :func:`solver._newton.run_iteration` as corrector,
step control, and the branch guard.  Per load step::

    rate     = d(max angle)/d(lam) along the tangent t  (one flow at z + eps t; the secant of
               the last two steps instead, above DENSE_LIMIT unknowns)
    dlam     = min(dlam, PRED_TURN_MAX / rate)          (the predictor turns no angle by more)
    z_pred   = z + dlam t
    z_new    = corrector(z_pred) at lam + dlam          (residual INTERMEDIATE before lam = 1)
    accept   if converged and gap(z_pred, z_new) <= limit (see :func:`gap`)
             -> t = J^-1 [B_L w; 0] at z_new; dlam doubles after a quick, close step
    reject   -> dlam halves (stall below MIN_DLAM)

The start is a converged state at ``lam = 0`` and its tangent (the driver
provides them: the undeformed state with cached factors, or a Newton solve).
At ``lam = 1`` the same call can run the step-doubling error estimate.

Under a time limit each stage starts only if it fits: a load step needs ``TIME_AHEAD``
evaluations' time and a correction's (the longest of each seen so far in the solve, ``clock``),
a tangent a correction and the next step, the step-doubling check ``DOUBLING_AHEAD``
evaluations and a correction; otherwise the call returns with ``TIME_LIMIT`` (or, at
``lam = 1``, without the estimate).
"""

from __future__ import annotations

import numpy as np
from numba import njit

from ._newton import CONVERGED, ROUNDING, TIME_AHEAD, TIME_LIMIT, _now, run_iteration
from ._shooting import _all_flows, grown_ok, maxabs, maxabs_masked, solve_system, step_doubling

__all__ = ["run_continuation", "gap", "angle_jump", "DIRECT_RATE", "CONT_MAX_ITER", "CONT_MIN_DAMPING",
           "CORRECTOR_MAX", "CORRECTOR_RATIO", "PRED_TURN_MAX", "MIN_DLAM", "MAX_CONT_ATTEMPTS", "FAST_STEP_ITERS",
           "INTERMEDIATE_RESIDUAL", "GAVE_UP", "STALLED", "REACHED"]

DIRECT_RATE = 3.0         # the first load step keeps the growth exponent rho below this
MIN_DLAM = 1e-5
MAX_CONT_ATTEMPTS = 200   # load steps (accepted or not) before continuation gives up
CONT_MAX_ITER = 12        # iterations allowed per load step
CONT_MIN_DAMPING = 2.0**-5  # a load step needing more damping is halved instead
CORRECTOR_MAX = 0.25      # rad; predictor-corrector angle gap always accepted
CORRECTOR_RATIO = 0.9     # ... and accepted up to this fraction of the predictor's own step
PRED_TURN_MAX = 1.0       # rad; largest turning of any angle the tangent predictor may take in one step
FAST_STEP_ITERS = 5       # grow the step after load steps this quick
INTERMEDIATE_RESIDUAL = 1e-8  # residual of load steps before lam = 1 (at most; tol's if smaller)
TANGENT_EPS = 1e-6        # finite-difference step along the tangent (relative to 1 + max|t|)
DOUBLING_AHEAD = 4.0      # evaluations' time the step-doubling check needs (the doubled flows, a Newton step)

REACHED, GAVE_UP, STALLED = 0, 1, 2  # outcome codes of run_continuation (besides the corrector's status)


@njit(cache=True, nogil=True)
def angle_jump(y1a, y1b, za, zb, mask):  # pragma: no cover - compiled
    """Largest change of any link end angle (end states ``y1`` (K, 4)) or angle unknown (``mask``)."""
    big = maxabs_masked(za - zb, mask)
    for k in range(y1a.shape[0]):
        d = abs(y1a[k, 0] - y1b[k, 0])
        if d > big or d != d:
            big = d
    return big


@njit(cache=True, nogil=True)
def gap(y1_prev, y1_pred, y1_new, z_prev, z_pred, z_new, mask):  # pragma: no cover - compiled
    """The branch guard of a predictor-corrector step: ``(jump, limit)``.

    ``jump`` is the largest angle change from the prediction to the corrected
    state, ``limit = max(CORRECTOR_MAX, CORRECTOR_RATIO * predictor step)``; a
    corrector with ``jump > limit`` has likely reached another branch."""
    jump = angle_jump(y1_pred, y1_new, z_pred, z_new, mask)
    return jump, max(CORRECTOR_MAX, CORRECTOR_RATIO * angle_jump(y1_prev, y1_pred, z_prev, z_pred, mask))


@njit(cache=True, nogil=True)
def _tangent(J, rhs, band):  # pragma: no cover - compiled
    """``J^-1 rhs`` and whether it exists (False: singular or grown beyond the growth check)."""
    if J.shape[0] == 0:
        return rhs, False
    try:
        t = solve_system(J, rhs, band)
    except Exception:  # noqa: BLE001 - numba raises a generic error for singular matrices
        return rhs, False
    return t, grown_ok(t, rhs)


@njit(cache=True, nogil=True)
def run_continuation(z0, y1_0, t0, have_t, allow, dlam0, kind, search, mask, res_tol, max_iter, lb, ub, min_damping,
                     t_end, flow, asm, load_unit, rhs_unit, secant, double, flow_fine, asm_fine, clock
                     ):  # pragma: no cover - compiled
    """Trace ``lam`` from 0 to 1 from the zero-load state ``z0`` (see the module docstring).

    Parameters
    ----------
    z0 : ndarray, shape (n,)
        State at ``lam = 0`` (converged; or the initial guess, without a tangent, when no
        converged start exists); ``y1_0`` (K, 4) its segment end states.
    t0 : ndarray, shape (n,)
        Tangent ``dz/dlam`` at ``z0`` (used when ``have_t``).
    allow : bool
        False: one step straight to ``lam = 1`` (no predictor, no guard).
    dlam0 : float
        First step.
    kind, search, mask, lb, ub, t_end, flow, asm, clock :
        As for :func:`solver._newton.run_iteration`.
    res_tol : float
        Residual tolerance at ``lam = 1``.
    max_iter : int
        Iterations allowed for a direct solve (``allow`` False).
    min_damping : float
        Smallest line-search step of a direct solve.
    load_unit : ndarray, shape (nr,)
        ``B_L w``: the load term at ``lam = 1``; ``rhs_unit`` (n,) is ``[B_L w; 0]``.
    secant : bool
        Predict with the secant of the last two load steps instead of a new tangent (large systems,
        where the tangent would cost one more dense factorization per step; the first tangent is
        given).
    double : bool
        Whether to run :func:`solver._shooting.step_doubling` at ``lam = 1`` with the doubled
        problem's ``flow_fine, asm_fine`` (the error estimate, in the same call).

    Returns
    -------
    z, y1, J : the last accepted state (or the last corrector's, on failure), its end states, its Jacobian
    outcome : int
        ``REACHED``, ``GAVE_UP`` (MAX_CONT_ATTEMPTS), ``STALLED`` (step below MIN_DLAM) or, when the
        corrector stopped the run (``allow`` False or time limit), ``-1``.
    status : int
        The last corrector's status (:data:`solver._newton.STATUS_MESSAGES`), ``its_max`` the
        iterations it was allowed.
    lam, load_steps, iterations, last_iterations, residual, full : float, int, int, int, float, bool
    doubling : tuple
        :func:`solver._shooting.step_doubling`'s outputs at the end state (estimate ``inf`` when not
        run or failed).
    """
    z = z0.copy()
    y1 = y1_0
    t = t0.copy()
    J = np.empty((0, 0))
    dlam = dlam0 if allow else 1.0
    lam = 0.0
    load_steps = 0
    iterations = 0
    attempts = 0
    last_z, last_y1, last_J = z, y1, J
    last_status, last_its, last_res, last_full = CONVERGED, 0, np.inf, False
    its_max = min(CONT_MAX_ITER, max_iter) if allow else max_iter
    outcome = -1
    mid_tol = max(INTERMEDIATE_RESIDUAL, res_tol)
    timed = t_end < np.inf
    while lam < 1.0:
        attempts += 1
        if attempts > MAX_CONT_ATTEMPTS:
            outcome = GAVE_UP
            break
        if have_t and allow:
            eps = TANGENT_EPS / (1.0 + maxabs(t))
            ze = z + eps * t
            y1e = _all_flows(ze, False, False, *flow)[0]
            rate = angle_jump(y1, y1e, z, ze, mask) / eps
            if rate * dlam > PRED_TURN_MAX:
                dlam = max(MIN_DLAM, PRED_TURN_MAX / rate)
        target = min(1.0, lam + dlam)
        zp = z + (target - lam) * t if have_t else z.copy()
        if timed:
            t_call = _now()
            if t_call + TIME_AHEAD * clock[0] + clock[1] > t_end:
                last_status = TIME_LIMIT
                break
        yn, status, its, res, full, Jn, y1p, y1n = run_iteration(
            zp, kind, search, mask, res_tol if target >= 1.0 else mid_tol, its_max, lb, ub,
            CONT_MIN_DAMPING if allow else min_damping, t_end, flow, asm, target * load_unit, load_unit[:0],
            (False, z[:0], z[:0], 0.0), clock)
        iterations += its
        ok = status == CONVERGED or status == ROUNDING
        jump = limit = 0.0
        if ok:
            jump, limit = gap(y1, y1p, y1n, z, zp, yn, mask)
        last_status, last_its, last_res, last_full = status, its, res, full
        last_z, last_y1, last_J = yn, y1n, Jn
        if ok and (not allow or jump <= limit or dlam <= MIN_DLAM):
            out_of_time = False
            if lam < target < 1.0 and secant:
                t = (yn - z) / (target - lam)  # large systems: the secant, not another dense factorization
                have_t = True
            elif target < 1.0:
                t_fac = _now()
                out_of_time = timed and t_fac + clock[1] + TIME_AHEAD * clock[0] > t_end
                if not out_of_time:
                    t, have_t = _tangent(Jn, rhs_unit, asm[16])
                    if timed:
                        clock[1] = max(clock[1], _now() - t_fac)
            lam, z, y1, J = target, yn, y1n, Jn
            load_steps += 1
            if out_of_time:  # (the tangent and the next step do not fit: the step taken is the last)
                last_status = TIME_LIMIT
                break
            if its <= FAST_STEP_ITERS and jump <= 0.5 * limit:
                dlam = min(1.0, dlam * 2.0)
            continue
        if not allow or status == TIME_LIMIT:
            break
        dlam *= 0.5
        if dlam < MIN_DLAM:
            outcome = STALLED
            break
    nl = asm[5].shape[0]
    doubling = (np.inf, z.copy(), np.inf, np.zeros((nl, 10)), np.zeros((nl, 10)), z.copy())
    if lam >= 1.0:
        if double and J.shape[0] > 0 and not (timed and _now() + DOUBLING_AHEAD * clock[0] + clock[1] > t_end):
            doubling = step_doubling(z, y1, J, load_unit, flow, asm, flow_fine, asm_fine)
        return (z, y1, J, REACHED, last_status, its_max, lam, load_steps, iterations, last_its, last_res,
                last_full, doubling)
    return (last_z, last_y1, last_J, outcome, last_status, its_max, lam, load_steps, iterations, last_its,
            last_res, last_full, doubling)
