"""Pseudo-arc-length continuation: load sweeps through limit points.

A force-controlled sweep stops at a limit point (snap-through, bistable
links), where ``dG/dz`` is singular.  Here the load factor ``lam`` becomes an
unknown and each step adds one equation, the arc-length condition along the
previous unit tangent ``t = (t_z, t_lam)``::

    [ J      G_lam ] [dz  ]     [ G                              ]
    [ t_z^T  t_lam ] [dlam] = - [ t . ((z, lam) - (z_k, lam_k)) - ds ]

with ``G_lam = -[B_L dw; 0]`` (the swept load varies as ``w0 + lam dw``).
The bordered matrix stays regular at limit points.  A turning point is where
``t_lam`` changes sign.  Every frame carries the stability of its equilibrium; where
the load turns or the number of negative modes changes between two frames, the
critical point inside that step is located on the test function
``tau = sign(det dG/dz) sigma_min(dG/dz)`` (zero at limit and bifurcation points) and
reported with its load and equilibrium (``critical_points``).
"""

from __future__ import annotations

import time

import numpy as np

from ._branch import LOCATE_ITERS, critical_test, illinois_root
from ._continuation import CONT_MAX_ITER
from ._methods import METHODS, Method, iterate
from ._model import Model
from ._result import Result
from ._shooting import Problem, solve_linear
from ._solve import SolveState, _angle_jump, problem_for, solve_model
from ._spec import Spec
from ._sweep import CriticalFrame, SweepPlan, SweepResult, plan_sweep, sweep_table
from ._threads import small_system_threads

__all__ = ["arclength_sweep"]

TARGET_ITERS = 4          # grow ds when a step converges in fewer Newton iterations
GROW, SHRINK = 1.5, 0.5
MIN_DS_FRACTION = 1e-6    # of the first step
MAX_DS_FACTOR = 8.0       # ds never exceeds this many first steps
RESIDUAL_TOL = 1e-11
CORRECTOR_FRACTION = 0.5  # a corrector travelling further than this many ds has left the path
MAX_TURN = 0.15           # rad: largest change of any link angle per step
LOCATE_S_TOL = 1e-12      # critical points: step-length bracket, relative to the step


def _tangent(J: np.ndarray, g_lam: np.ndarray, prev: np.ndarray | None) -> np.ndarray:
    """Unit tangent of ``G(z, lam) = 0``, oriented along ``prev`` (or increasing lam)."""
    n = J.shape[0]
    if prev is None:
        tz = solve_linear(J, -g_lam)
        t = np.concatenate([tz, [1.0]])
    else:
        A = np.zeros((n + 1, n + 1))
        A[:n, :n] = J
        A[:n, n] = g_lam
        A[n] = prev
        rhs = np.zeros(n + 1)
        rhs[n] = 1.0
        t = solve_linear(A, rhs)
    return t / np.linalg.norm(t)


def _frame(model: Model, prob: Problem, z: np.ndarray, loads: np.ndarray, state: SolveState) -> Result:
    return solve_model(model, warm=SolveState(z, prob.disc, state.reasons), loads=loads)


def arclength_sweep(spec_in: Spec | dict | str, *, field: str, stop: float, steps: int, start: float = 0.0,
                    load: int | None = None, joint: str | None = None, max_steps: int | None = None) -> SweepResult:
    """Trace the equilibrium path of a load from ``start`` towards ``stop`` by arc length.

    Parameters
    ----------
    spec_in, field, stop, start, load, joint
        As for :func:`solver.sweep`.
    steps : int
        Sets the first step (about ``(stop - start) / steps`` in load); the step
        then adapts to the Newton iteration count.
    max_steps : int, optional
        Most frames to compute (default ``20 * steps``).

    Returns
    -------
    SweepResult
        Frames along the path (the load may decrease between limit points),
        ``turning_points`` marking the limit points, ``message`` saying how the
        trace ended.
    """
    t0 = time.perf_counter()
    plan = plan_sweep(spec_in, field=field, stop=stop, steps=max(steps, 2), start=start, load=load, joint=joint)
    with small_system_threads(plan.model.n_unknowns):
        return _trace(plan, t0, field=field, stop=stop, steps=steps, start=start, max_steps=max_steps)


def _trace(plan: SweepPlan, t0: float, *, field: str, stop: float, steps: int, start: float,
           max_steps: int | None) -> SweepResult:
    model, k = plan.model, plan.slot
    scale = model.slots[k].scale
    w0 = model.load_values.copy()
    w0[k] = start * scale
    dw = np.zeros_like(w0)
    dw[k] = (stop - start) * scale
    prob = problem_for(model, plan.state.disc)
    method = METHODS["gmsm"]()
    nr = len(model.rows)
    g_lam = np.zeros(prob.n)
    g_lam[:nr] = -(model.BL @ dw)
    mask = np.zeros(prob.n + 1, dtype=bool)
    mask[prob.start_cols[:, 0]] = True

    # every frame runs on the discretization fitted to the largest load of the sweep
    first = solve_model(model, warm=SolveState(prob.initial_guess(), prob.disc, plan.state.reasons), loads=w0.copy())
    frames: list[Result] = [first]
    lams = [0.0]
    if not first.converged:
        return SweepResult(plan.joint, field, np.array([start]), frames, time.perf_counter() - t0,
                           message=f"no equilibrium at the start value: {first.message}")
    z = first._state.z
    G, J, _ = prob.residual_jacobian(z, 1.0, w0)
    assert J is not None
    t = _tangent(J, g_lam, None)
    y = np.concatenate([z, [0.0]])
    ds0 = abs(1.0 / steps) / max(abs(t[-1]), 1e-12)
    ds = ds0
    turning: list[int] = []
    critical: list[CriticalFrame] = []
    message = "reached the stop value"
    limit = max_steps or 20 * steps
    while len(frames) < limit:
        yk, tk = y.copy(), t.copy()

        yp = yk + ds * tk
        system = prob.system(1.0, w0, direction=dw, border=(tk, yk, ds))
        r = iterate(method, system, yp, RESIDUAL_TOL, CONT_MAX_ITER)
        jumped = r.converged and (
            float(np.linalg.norm(r.z - yp)) > CORRECTOR_FRACTION * ds
            or _angle_jump(prob, yk[:-1], r.z[:-1], mask[:-1]) > MAX_TURN)
        if not r.converged or r.jac is None or (jumped and ds > MIN_DS_FRACTION * ds0):
            ds *= SHRINK
            if ds < MIN_DS_FRACTION * ds0:
                message = f"arc-length step collapsed at load factor {yk[-1]:.4g}: {r.message}"
                break
            continue
        y = r.z
        try:
            t = _tangent(r.jac[:-1, :-1], g_lam, tk)
        except np.linalg.LinAlgError:
            message = f"singular bordered system at load factor {y[-1]:.4g} (a bifurcation point?)"
            break
        turned = bool(np.sign(t[-1]) != np.sign(tk[-1]) and tk[-1] != 0.0)
        if turned:
            turning.append(len(frames))
        lam = float(y[-1])
        if lam >= 1.0:
            # land exactly on the stop value
            frame = solve_model(model, warm=SolveState(y[:-1], prob.disc, plan.state.reasons), loads=w0 + dw)
            lam = 1.0
        else:
            frame = _frame(model, prob, y[:-1], w0 + lam * dw, plan.state)
        before, now = frames[-1].stability, frame.stability
        if turned or (before is not None and now is not None and before.negative_modes != now.negative_modes):
            found = _locate_on_arc(prob, method, w0, dw, yk, tk, ds)
            if found is not None and float(found[-1]) <= 1.0:  # (the landing step may pass the stop value)
                lam_c = float(found[-1])
                res_c = _frame(model, prob, found[:-1], w0 + lam_c * dw, plan.state)
                critical.append(CriticalFrame("limit" if turned else "bifurcation",
                                              float(start + lam_c * (stop - start)), len(frames), res_c))
        frames.append(frame)
        lams.append(lam)
        if lam >= 1.0:
            break
        if r.iterations < TARGET_ITERS:
            ds = min(ds * GROW, MAX_DS_FACTOR * ds0)
        elif r.iterations > TARGET_ITERS + 2:
            ds *= SHRINK
    else:
        message = f"stopped after {limit} steps at load factor {lams[-1]:.4g}"
    values = start + np.array(lams) * (stop - start)
    columns, table = sweep_table(plan.spec, frames)
    return SweepResult(plan.joint, field, values, frames, time.perf_counter() - t0, columns, table, turning, message,
                       critical)


def _locate_on_arc(prob: Problem, method: Method, w0: np.ndarray, dw: np.ndarray, yk: np.ndarray, tk: np.ndarray,
                   ds: float) -> np.ndarray | None:
    """The critical point inside the arc-length step ``yk -> yk + ds tk`` (shapes (n + 1,)): the root of
    ``tau = sign(det J) sigma_min(J)`` (``J = dG/dz``, singular at limit and bifurcation points) over the
    step length ``s`` in ``(0, ds]``, by regula falsi (Illinois); None when ``tau`` keeps its sign
    (an even number of crossings) or a point fails."""

    def at(s: float) -> tuple[np.ndarray, float] | None:
        system = prob.system(1.0, w0, direction=dw, border=(tk, yk, s))
        r = iterate(method, system, yk + s * tk, RESIDUAL_TOL, CONT_MAX_ITER)
        if not r.converged or r.jac is None:
            return None
        return r.z, critical_test(r.jac[:-1, :-1])

    a, b = at(0.0), at(ds)
    if a is None or b is None or a[1] * b[1] > 0.0:
        return None
    return illinois_root(at, 0.0, a, ds, b, LOCATE_S_TOL * ds, LOCATE_ITERS)[1]
