"""Stable path-following: load steps checked by the stability test, critical points
located, branches switched.

The compiled continuation (:mod:`solver._continuation`) is fast but knows no
stability: from a large step it may land on an unstable equilibrium (the straight
column above the Euler load).  When the driver finds the answer unstable, it
re-traces the load path here, in Python, from the stable unloaded state::

    step      predictor z + dlam t, corrector at lam + dlam (the branch guard as in the compiled loop)
    check     negative modes of the reduced Hessian (:func:`solver._stability.assess_stability`)
    size      dlam |t|_inf <= STEP_DZ (no unknown predicted to change by more; scale-free in lam)
    more      -> halve dlam while dlam |t|_inf > LOCATE_DZ  (an imperfect problem's sharp knee is followed)
              -> else a critical point in (lam, lam + dlam]: locate it on the test function
                 tau = sign(det J) sigma_min(J) (regula falsi, J the exact shooting Jacobian),
                 classify it by the load's part along the left null vector, and switch:
                 bordered Newton from z_c + ds phi (phi the null vector, the border orthogonal
                 to the old branch's tangent) for ds = +-SWITCH_TURN; take a stable branch;
                 two stable mirror branches are a symmetric choice, said in the note
    stall     (a limit point: no equilibrium nearby at a larger load) -> reported, not followed

Returns the end state at ``lam = 1`` on the stable path (or where it stopped) and
notes for the result's message.
"""

from __future__ import annotations

import math
import time
from dataclasses import dataclass, field

import numpy as np
import scipy.linalg

from ._continuation import CONT_MAX_ITER, CONT_MIN_DAMPING, INTERMEDIATE_RESIDUAL, angle_jump, gap
from ._methods import IterationResult, iterate
from ._shooting import Problem
from ._stability import StabilityInfo, assess_stability

__all__ = ["follow_stable_path", "critical_test", "null_vectors", "illinois_root", "PathReport", "CriticalPoint",
           "LOCATE_DZ", "MAX_STABLE_STEPS"]

STABLE_DLAM0 = 0.05     # first load step of the stable re-trace (at most)
STABLE_DLAM_MAX = 0.125
STEP_DZ = 0.1           # largest predicted change of any unknown per load step (scaled units: rad, L_ref, F_ref)
LOCATE_DZ = 1e-4        # a stability loss that persists at a step of this predicted change is a critical point
MIN_STEP_DZ = 1e-11     # a step below this predicted change that still fails: no equilibrium ahead
MAX_STABLE_STEPS = 600  # load steps (accepted or not) of the re-trace
CRITICAL_AHEAD = 20     # load steps' time a first critical point's location and branch switch is taken to need
LOCATE_ITERS = 60
BACKTRACK_STEPS = 12    # doublings of the step back along the branch to bracket the critical point
LOCATE_LAM_TOL = 1e-13
SWITCH_TURN = 0.02      # rad: largest angle change of the branch-switching step
LIMIT_LOAD_SHARE = 1e-3  # |psi . dG/dlam| / |dG/dlam| above this: a limit point, not a bifurcation
SYMMETRIC_RTOL = 1e-6   # two switched branches with load factors this close are mirror images


@dataclass
class CriticalPoint:
    """A critical point met on the load path (scaled state)."""

    lam: float
    kind: str  # "bifurcation" or "limit"
    z: np.ndarray
    mode: np.ndarray  # null vector of the shooting Jacobian, (n,)


@dataclass
class PathReport:
    """Outcome of :func:`follow_stable_path`."""

    result: IterationResult
    lam: float
    stability: StabilityInfo | None
    critical: list[CriticalPoint] = field(default_factory=list)
    notes: list[str] = field(default_factory=list)


def critical_test(J: np.ndarray) -> float:
    """The test function ``tau = sign(det J) sigma_min(J)`` of a square ``J`` (n, n): continuous, zero at
    limit and bifurcation points, and of opposite signs on the two sides of a simple one."""
    s = scipy.linalg.svd(J, compute_uv=False, check_finite=False)
    sign = float(np.sign(np.linalg.slogdet(J)[0])) or 1.0
    return sign * float(s[-1])


def illinois_root(f, a: float, fa: tuple, b: float, fb: tuple, xtol: float, iters: int  # noqa: ANN001
                  ) -> tuple[float, np.ndarray]:
    """A root of a test function by regula falsi with the Illinois modification.

    ``f(x)`` returns ``(state, tau)`` or None (a point that failed); ``fa``, ``fb`` are those of the bracket
    ``a < b``, with taus of opposite signs.  Stops at a failed point, a bracket below ``xtol``, an exact zero
    or ``iters`` points; returns ``(x, state)`` of the smallest ``|tau|`` evaluated."""
    best = (a, fa) if abs(fa[1]) <= abs(fb[1]) else (b, fb)
    wa, wb = fa[1], fb[1]  # the secant's weights (halved on the side that stays, Illinois)
    side = 0
    for _ in range(iters):
        x = (a * wb - b * wa) / (wb - wa)
        if not a < x < b:
            x = 0.5 * (a + b)
        m = f(x)
        if m is None:
            break
        if abs(m[1]) < abs(best[1][1]):
            best = (x, m)
        if m[1] * wa > 0.0:
            a, wa = x, m[1]
            if side == -1:
                wb *= 0.5
            side = -1
        else:
            b, wb = x, m[1]
            if side == 1:
                wa *= 0.5
            side = 1
        if b - a <= xtol or m[1] == 0.0:
            break
    return best[0], best[1][0]


def null_vectors(J: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """The right and left singular vectors of ``J``'s smallest singular value (unit, (n,) each)."""
    U, _, Vt = scipy.linalg.svd(J, check_finite=False)
    return Vt[-1].copy(), U[:, -1].copy()


def _oriented(phi: np.ndarray, mask: np.ndarray) -> np.ndarray:
    """``phi`` with the sign that makes its largest angle component positive."""
    a = phi[mask] if mask.any() else phi
    k = int(np.argmax(np.abs(a)))
    return phi if a[k] >= 0 else -phi


def follow_stable_path(run, prob: Problem, z0: np.ndarray, lam_end: float = 1.0) -> PathReport:  # noqa: ANN001
    """Trace the load factor from 0 to ``lam_end`` on the stable path from the zero-load state ``z0`` (n,).

    ``run`` is the driver's runner (:class:`solver._solve._Runner`: ``newton``, ``method``,
    ``load_unit``, ``tol``).  See the module docstring."""
    model = prob.model
    rhs = np.zeros(prob.n)
    rhs[: run.load_unit.size] = run.load_unit
    mid_tol = max(INTERMEDIATE_RESIDUAL, 1e-3 * run.tol)
    lam, z = 0.0, z0.copy()
    st = assess_stability(model, prob, z)
    report = PathReport(IterationResult(z, False, 0, math.inf, "", False), 0.0, st)
    neg = st.negative_modes if st is not None else 0
    G, J, ok = prob.residual_jacobian(z, 0.0, run.loads)
    if not ok or J is None:
        report.result.message = "no finite Jacobian at zero load"
        return report
    try:
        t = prob.solve_jacobian(J, rhs)
    except np.linalg.LinAlgError:
        report.result.message = "singular Jacobian at zero load"
        return report
    inv_scale = _inverse_scales(prob, rhs)
    tmax = _rate(t, inv_scale)
    dlam = min(STABLE_DLAM0, STEP_DZ / tmax)
    attempts = 0
    last: IterationResult | None = None
    # under a time limit, a load step starts only if the longest so far still fits, and a critical point is
    # located (a bisection of ~15 solves and stability tests, then the branch switch) only if the longest
    # location so far (or CRITICAL_AHEAD load steps) fits
    longest = critical = 0.0
    started = time.perf_counter()
    while lam < lam_end:
        attempts += 1
        now = time.perf_counter()
        if attempts > 1:
            longest = max(longest, now - started)
        started = now
        if now + longest > run.t_end:
            report.notes.append(f"stable path-following reached the time limit at load factor {lam:.6g}")
            break
        if attempts > MAX_STABLE_STEPS:
            report.notes.append(f"stable path-following gave up after {MAX_STABLE_STEPS} load steps at load "
                                f"factor {lam:.6g}")
            break
        target = min(lam_end, lam + dlam)
        zp = z + (target - lam) * t
        r = run.newton(prob, zp, target, CONT_MAX_ITER, res_tol=mid_tol, min_damping=CONT_MIN_DAMPING)
        jumped = False
        if r.converged:
            jump, limit = gap(prob.end_states(z), prob.end_states(zp), prob.end_states(r.z), z, zp, r.z,
                              prob.angle_mask)
            jumped = jump > limit and dlam * tmax > LOCATE_DZ
        if not r.converged or jumped:
            dlam *= 0.5
            if dlam * tmax < MIN_STEP_DZ or lam + dlam == lam:
                report.notes.append(
                    f"no equilibrium beyond load factor {lam:.8g} on the stable path: a limit point (the "
                    f"structure snaps through under this load; an arc-length sweep follows the path)")
                report.critical.append(CriticalPoint(lam, "limit", z.copy(), np.zeros(0)))
                break
            continue
        st_new = assess_stability(model, prob, r.z)
        neg_new = st_new.negative_modes if st_new is not None else neg
        if neg_new > neg:
            if dlam * tmax > LOCATE_DZ:
                dlam *= 0.5
                continue
            t_crit = time.perf_counter()
            if t_crit + max(critical, CRITICAL_AHEAD * longest) > run.t_end:
                report.notes.append(f"stable path-following reached the time limit at load factor {lam:.6g}, "
                                    "before locating the critical point ahead")
                break
            cp = _locate(run, prob, z, lam, t, r.z, target, mid_tol)
            report.critical.append(cp)
            switched = _switch(run, prob, cp, z, t, lam, mid_tol)
            critical = max(critical, time.perf_counter() - t_crit)
            started = time.perf_counter()  # (the location is not a load step)
            if switched is None:
                report.notes.append(f"{cp.kind} point at load factor {cp.lam:.10g}: no stable branch found next "
                                    f"to it; the equilibrium reported is unstable")
                lam, z, st, last = target, r.z, st_new, r
                neg = neg_new
                t = _tangent(prob, r, rhs, t)
                tmax = _rate(t, inv_scale)
                dlam = min(STABLE_DLAM_MAX, 2 * dlam, STEP_DZ / tmax)
                continue
            r_s, lam_s, st_s, note = switched
            report.notes.append(note)
            lam, z, st, last = lam_s, r_s.z, st_s, r_s
            neg = st_s.negative_modes if st_s is not None else neg
            t = _tangent(prob, r_s, rhs, t, lam_s, run.loads)
            tmax = _rate(t, inv_scale)
            dlam = min(STABLE_DLAM0, STEP_DZ / tmax)
            continue
        lam, z, st, last = target, r.z, st_new, r
        neg = neg_new
        run.load_steps += 1
        t = _tangent(prob, r, rhs, t)
        tmax = _rate(t, inv_scale)
        if r.iterations <= 4:
            dlam = 2 * dlam
        dlam = min(STABLE_DLAM_MAX, dlam, STEP_DZ / tmax)
    if last is not None and lam >= lam_end:
        report.result = last
    elif last is not None:
        report.result = IterationResult(last.z, False, last.iterations, last.residual,
                                        report.notes[-1] if report.notes else "stable path-following stopped",
                                        last.full_steps, last.jac)
    report.lam, report.stability = lam, st
    return report


def _inverse_scales(prob: Problem, rhs: np.ndarray) -> np.ndarray:
    """Per unknown, 1 / its scale for step sizes: angles and positions 1 (rad, L_ref); moments,
    end forces and reactions ``1 + max |B_L w|`` (the load's own size, scaled), shape (n,)."""
    inv = np.ones(prob.n)
    force = np.zeros(prob.n, dtype=bool)
    force[prob.start_cols[:, 1]] = True
    force[prob.link_hv.ravel()] = True
    force[6 * prob.nl: prob.nu] = True
    inv[force] = 1.0 / (1.0 + float(np.max(np.abs(rhs), initial=0.0)))
    return inv


def _rate(t: np.ndarray, inv_scale: np.ndarray) -> float:
    """``max |t_i| / scale_i``: the predicted change per unit load factor (> 0)."""
    return max(float(np.max(np.abs(t) * inv_scale, initial=0.0)), 1e-300)


def _tangent(prob: Problem, r: IterationResult, rhs: np.ndarray, old: np.ndarray, lam: float | None = None,
             loads: np.ndarray | None = None) -> np.ndarray:
    """``dz/dlam = J^-1 [B_L w; 0]`` at ``r.z`` (the old tangent where ``J`` is singular)."""
    J = r.jac
    if lam is not None or J is None or J.shape[0] != prob.n:
        _, J, _ = prob.residual_jacobian(r.z, 1.0 if lam is None else lam, loads)
    try:
        return prob.solve_jacobian(J, rhs)  # type: ignore[arg-type]
    except np.linalg.LinAlgError:
        return old


def _locate(run, prob: Problem, za: np.ndarray, lam_a: float, ta: np.ndarray, zb: np.ndarray, lam_b: float,  # noqa: ANN001
            res_tol: float) -> CriticalPoint:
    """The critical point between a stable ``(za, lam_a)`` and an unstable ``(zb, lam_b)`` on one branch:
    regula falsi (Illinois) on ``tau(lam)``, each point a Newton solve from the tangent predictor."""
    w = run.loads

    def point(lam: float, guess: np.ndarray) -> tuple[np.ndarray, float] | None:
        r = run.newton(prob, guess, lam, CONT_MAX_ITER, res_tol=res_tol)
        if not r.converged:
            return None
        _, J, _ = prob.residual_jacobian(r.z, lam, w)
        return r.z, critical_test(J)  # type: ignore[arg-type]

    pa = point(lam_a, za)
    pb = point(lam_b, zb)
    ahead = lam_b - lam_a
    for _ in range(BACKTRACK_STEPS):
        # the discretized stability test resolves eigenvalues to ~1e-5 relative: it may see a crossing
        # a little early (then tau changes sign just ahead) ...
        if pa is None or pb is None or pa[1] * pb[1] <= 0.0:
            break
        ahead *= 2.0
        pn = point(lam_b + ahead, pb[0] + ahead * ta)
        if pn is None:
            break
        if pn[1] * pb[1] <= 0.0:
            lam_a, pa, za = lam_b, pb, pb[0]
            lam_b, pb = lam_b + ahead, pn
            break
        if abs(pn[1]) > abs(pb[1]):
            break  # tau grows ahead: the crossing is behind
    back = lam_b - lam_a
    for _ in range(BACKTRACK_STEPS):
        # ... or late: step back along the branch until tau changes sign
        if pa is None or pb is None or pa[1] * pb[1] <= 0.0 or lam_a <= 0.0:
            break
        back *= 2.0
        lam_prev, lam_a = lam_a, max(0.0, lam_a - back)
        za = za + (lam_a - lam_prev) * ta  # the tangent predictor from the last corrected point
        pa = point(lam_a, za)
        if pa is not None:
            za = pa[0]
    if pa is None or pb is None or pa[1] * pb[1] > 0.0:
        zc, lc = (zb, lam_b) if pb is not None or pa is None else (za, lam_a)
    else:
        z_left, lam_left = za, lam_a
        lc, zc = illinois_root(lambda lam: point(lam, z_left + (lam - lam_left) * ta), lam_a, pa, lam_b, pb,
                               LOCATE_LAM_TOL * (1.0 + abs(lam_b)), LOCATE_ITERS)
    _, Jc, _ = prob.residual_jacobian(zc, lc, w)
    phi, psi = null_vectors(Jc)  # type: ignore[arg-type]
    g_lam = np.zeros(prob.n)
    g_lam[: run.load_unit.size] = run.load_unit
    share = abs(float(psi @ g_lam)) / max(float(np.linalg.norm(g_lam)), 1e-300)
    kind = "limit" if share > LIMIT_LOAD_SHARE else "bifurcation"
    return CriticalPoint(float(lc), kind, zc, _oriented(phi, prob.angle_mask))


def _switch(run, prob: Problem, cp: CriticalPoint, za: np.ndarray, ta: np.ndarray, lam_a: float,  # noqa: ANN001
            res_tol: float) -> tuple[IterationResult, float, StabilityInfo | None, str] | None:
    """Branch switching at ``cp``: bordered Newton from ``z_c +- ds phi``; the stable branch (or None)."""
    n = prob.n
    phi = cp.mode
    if phi.size != n or not np.any(phi):
        return None
    t_old = np.concatenate([ta, [1.0]])
    t_old /= np.linalg.norm(t_old)
    aug = np.concatenate([phi, [0.0]])
    border = aug - float(aug @ t_old) * t_old
    border /= np.linalg.norm(border)
    eps = 1e-7
    ze = cp.z + eps * phi
    amp = float(angle_jump(prob.end_states(cp.z), prob.end_states(ze), cp.z, ze, prob.angle_mask)) / eps
    ds = SWITCH_TURN / max(amp, 1e-3)  # (the angles the mode turns per unit step, end angles included)
    w = run.model.load_values if run.loads is None else run.loads
    yc = np.concatenate([cp.z, [0.0]])
    found = []
    for sign in (1.0, -1.0):
        system = prob.system(1.0, cp.lam * w, direction=w, border=(border, yc, sign * ds))
        r = iterate(run.method, system, yc + sign * ds * aug, res_tol, CONT_MAX_ITER)
        if not r.converged:
            continue
        zs, lam_s = r.z[:-1].copy(), cp.lam + float(r.z[-1])
        rs = run.newton(prob, zs, lam_s, CONT_MAX_ITER, res_tol=res_tol)
        if not rs.converged:
            continue
        st = assess_stability(run.model, prob, rs.z)
        found.append((sign, rs, lam_s, st))
    stable = [f for f in found if f[3] is None or f[3].negative_modes == 0]
    if not stable:
        return None
    at = f"{cp.kind} point at load factor {cp.lam:.10g}"
    if len(stable) == 2 and abs(stable[0][2] - stable[1][2]) <= SYMMETRIC_RTOL * (1.0 + abs(cp.lam)):
        # mirror images: take the one in which the joint that moves most moves towards + of its axis
        moves = [_largest_move(prob, cp.z, f[1].z) for f in stable]
        pick = 0 if moves[0][2] > 0 else 1
        sign, rs, lam_s, st = stable[pick]
        note = (f"buckled at the {at}: the two branches are mirror images (a symmetric structure); took the "
                f"one in which {_move_text(moves[pick])}")
    else:
        sign, rs, lam_s, st = max(stable, key=lambda f: f[2])  # the branch that carries more load
        move = _largest_move(prob, cp.z, rs.z)
        note = f"buckled at the {at}: switched to the stable branch in which {_move_text(move)}"
    return rs, lam_s, st, note


def _largest_move(prob: Problem, za: np.ndarray, zb: np.ndarray) -> tuple[str, str, float]:
    """The joint that moves most from ``za`` to ``zb`` (n,): ``(joint id, axis, signed change)`` (scaled)."""
    Ea = prob.end_quantities(za, prob.end_states(za))
    Eb = prob.end_quantities(zb, prob.end_states(zb))
    joints = prob.model.spec.joints
    best = ("", "x", 0.0)
    for ln in prob.model.links:
        for ji, cols in ((ln.start, (2, 3)), (ln.end, (6, 7))):
            for axis, c in zip("xy", cols, strict=True):
                d = float(Eb[ln.index, c] - Ea[ln.index, c])
                if abs(d) > abs(best[2]):
                    best = (joints[ji].id, axis, d)
    return best


def _move_text(move: tuple[str, str, float]) -> str:
    jid, axis, d = move
    return f"joint {jid} moves {'+' if d > 0 else '-'}{axis}"
