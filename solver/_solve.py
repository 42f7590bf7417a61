"""The solve driver: discretization choice, load continuation, model choice,
error estimation, and the result.

Flow of one :func:`solve`::

    spec -> build_model -> choose segments/steps (a priori, from loads and tol)
         -> continuation in the load factor lam (0 -> 1) with damped Newton
         -> model "auto": switch links to Timoshenko where the estimated shear
            deflection exceeds tol, re-solve warm
         -> Richardson check: re-solve with twice the steps; if the change
            exceeds tol, refine and repeat
         -> result (spec units)
"""

from __future__ import annotations

import functools
import json
import math
import threading
import time
from collections import OrderedDict
from dataclasses import dataclass, field
from typing import Literal

import numpy as np

from ._kernel import INTEGRATORS
from ._methods import METHODS, MIN_DAMPING, IterationResult, Method, iterate
from ._model import Model, build_model
from ._post import FIELDS, sample_fields
from ._result import CheckResult, JointResult, LinkResult, LinkSamples, Reaction, Result, trusted
from ._shooting import (
    MAX_STEPS,
    Discretization,
    Problem,
    maxabs,
    maxabs_masked,
    solve_factored,
    solve_linear,
    step_doubling,
)
from ._spec import Spec, load_spec

__all__ = ["solve", "solve_model", "SolveState", "warm_up"]

SEGMENT_RATE = 2.5        # largest growth exponent rho per shooting segment
MAX_SEGMENTS = 64
STEP_FACTOR = 0.16        # steps per segment ~ STEP_FACTOR * max(rho, 1) * tol^(-1/order)
CONTINUATION_TOL = 1e-6   # accuracy of intermediate load steps (only lam = 1 needs tol)
INTERMEDIATE_RESIDUAL = 1e-8
PROBLEM_CACHE = 16
MODEL_CACHE = 32           # models kept for specs that differ only in load values
MIN_STEPS = 2
DIRECT_RATE = 3.0         # first continuation step keeps rho below this
MIN_DLAM = 1e-5
MAX_CONT_ATTEMPTS = 200   # load steps (accepted or not) before continuation gives up
CONT_MAX_ITER = 12        # Newton iterations allowed per continuation step
CONT_MIN_DAMPING = 2.0**-5  # a continuation step needing more damping is halved instead
CORRECTOR_MAX = 0.25      # rad; predictor-corrector angle gap always accepted
CORRECTOR_RATIO = 0.9     # ... and accepted up to this fraction of the predictor's own step
PRED_TURN_MAX = 1.0       # rad; largest turning of any link angle the tangent predictor may take in one step
FAST_STEP_ITERS = 5       # grow the continuation step after steps this quick
MAX_REFINEMENTS = 5
SHEAR_SWITCH = 0.5        # switch to Timoshenko when estimated shear deflection > SHEAR_SWITCH * tol
MIN_SAMPLES = 33
MAX_VERIFIED_STEPS = MAX_STEPS // 2  # error-controlled grids stay below the cap so that step doubling doubles
_PROBLEMS_LOCK = threading.Lock()


@dataclass
class SolveState:
    """What a later solve needs to warm-start: unknowns and discretization."""

    z: np.ndarray
    disc: Discretization
    reasons: list[str] = field(default_factory=list)


def _residual_tol(tol: float) -> float:
    return max(5e-15, 1e-3 * tol)


def load_rates(model: Model, loads: np.ndarray | None, z: np.ndarray | None = None,
           prob: Problem | None = None) -> np.ndarray:
    """Growth exponent ``rho_i`` per link: how fast solutions of the link ODE vary.

    A priori from the load values, or a posteriori from a solution ``z``."""
    w = np.abs(model.load_values if loads is None else loads)
    st = _rate_static(model)
    force = float(w @ st.force_weight)
    moment = float(w @ st.moment_weight)
    rho = np.zeros(len(model.links))
    for i in np.flatnonzero(st.elastic):
        f, mom = force, moment
        if z is not None and prob is not None:
            f = math.hypot(z[6 * i + 4], z[6 * i + 5])
            mom = maxabs(z[prob.start_cols[prob.first_seg[i]: prob.last_seg[i] + 1, 1]])
        k = st.ell[i] * st.irat[i] / st.ei[i]
        rho[i] = math.sqrt(st.ell[i] * f * k) + mom * k + st.curv[i]
    return rho


@dataclass(frozen=True)
class _RateStatic:
    """Per-model data of :func:`load_rates`: link constants and how each load slot counts."""

    elastic: np.ndarray        # (l,) bool
    ell: np.ndarray            # (l,) scaled length
    ei: np.ndarray             # (l,) scaled EI
    curv: np.ndarray           # (l,) max |eta'| (or |psi'| inverse)
    irat: np.ndarray           # (l,) max I0/I
    force_weight: np.ndarray   # (nslot,) force per unit slot value (displacements via 3 EI/L^3)
    moment_weight: np.ndarray  # (nslot,) moment per unit slot value (rotations via EI/L)


def _rate_static(model: Model) -> _RateStatic:
    st = model.static.get("rates")
    if st is None:
        u = np.linspace(0.0, 1.0, 33)
        curv = np.zeros(len(model.links))
        irat = np.ones(len(model.links))
        for ln in model.links:
            if not ln.rigid:
                curv[ln.index] = float(np.max(np.abs(ln.geom.deta(u) if not model.inverse else
                                                     ln.dpsi_known(u))))  # type: ignore[misc]
                irat[ln.index] = float(np.max(ln.irat(u)))
        el = np.array([not ln.rigid for ln in model.links], dtype=bool)
        ell = np.array([ln.ell for ln in model.links])
        ei = np.array([ln.ei if not ln.rigid else 1.0 for ln in model.links])
        stiff = float(np.max(3.0 * ei[el] / ell[el] ** 3)) if el.any() else 0.0
        rot = float(np.max(ei[el] / ell[el])) if el.any() else 0.0
        fw = np.array([1.0 if s.field in ("Fx", "Fy", "h", "v") else stiff if s.field in ("dx", "dy") else 0.0
                       for s in model.slots])
        mw = np.array([1.0 if s.field == "M" else rot if s.field == "rotation" else 0.0 for s in model.slots])
        st = model.static["rates"] = _RateStatic(el, ell, ei, curv, irat, fw, mw)
    return st


def _steps_for(rho_segment: float, tol: float, order: int) -> int:
    want = STEP_FACTOR * max(rho_segment, 1.0) * tol ** (-1.0 / order)
    return int(max(MIN_STEPS, min(MAX_VERIFIED_STEPS, math.ceil(want))))


def _capped(disc: Discretization) -> Discretization:
    """``disc`` with at most :data:`MAX_VERIFIED_STEPS` steps per segment (so that doubling is possible)."""
    return disc.with_steps(tuple(min(s, MAX_VERIFIED_STEPS) for s in disc.steps))


def problem_for(model: Model, disc: Discretization) -> Problem:
    """The (cached) shooting problem of a model at a discretization."""
    key = (disc.segments, disc.steps, disc.shear, disc.tableau.name)
    cache = model.problems
    prob = cache.get(key)
    if prob is None:
        prob = Problem(model, disc)
        with _PROBLEMS_LOCK:  # server threads may solve the same model at once
            if len(cache) >= PROBLEM_CACHE:
                cache.pop(next(iter(cache)), None)
            prob = cache.setdefault(key, prob)
    return prob


def initial_discretization(model: Model, method: Method, tol: float, rho: np.ndarray) -> Discretization:
    opts = model.spec.solver
    tab = INTEGRATORS[opts.integrator]
    segs, steps = [], []
    for ln in model.links:
        r = rho[ln.index]
        if ln.rigid:
            n_seg = 1
        elif opts.segments is not None:
            n_seg = opts.segments if method.multiple_shooting else 1
        elif method.multiple_shooting:
            n_seg = int(min(MAX_SEGMENTS, max(1, math.ceil(r / SEGMENT_RATE))))
        else:
            n_seg = 1
        segs.append(n_seg)
        if opts.steps is not None:
            steps.append(opts.steps)
        else:
            steps.append(_steps_for(r / n_seg, tol, tab.order))
    shear = tuple(ln.shear for ln in model.links)
    return Discretization(tuple(segs), tuple(steps), shear, tab)


def _bounds(prob: Problem, z0: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    span = np.full(prob.n, np.inf)
    span[prob.start_cols[:, 0]] = 2.0 * np.pi
    size = 1.0 + float(np.max(np.abs(prob.model.joint_pos)))
    span[prob.start_cols[:, 2]] = 4.0 * size
    span[prob.start_cols[:, 3]] = 4.0 * size
    return z0 - span, z0 + span


class _Runner:
    """Continuation and Newton for one model, counting work."""

    def __init__(self, model: Model, method: Method, tol: float, t_end: float, loads: np.ndarray | None):
        self.model = model
        self.method = method
        self.tol = tol
        self.t_end = t_end
        self.loads = loads
        self.iterations = 0
        self.load_steps = 0
        self.max_iter = model.spec.solver.max_iterations

    def newton(self, prob: Problem, z0: np.ndarray, lam: float, max_iter: int,
               bounds: tuple[np.ndarray, np.ndarray] | None = None, res_tol: float | None = None,
               min_damping: float = MIN_DAMPING) -> IterationResult:
        if bounds is None and self.method.correction == "bounded":
            bounds = _bounds(prob, prob.initial_guess())
        r = iterate(self.method, prob.system(lam, self.loads), z0, res_tol or _residual_tol(self.tol), max_iter,
                    bounds, self.t_end, min_damping)
        self.iterations += r.iterations
        if r.ends is not None:  # the branch checks look at these end states again
            prob.remember(z0, r.ends[0])
            prob.remember(r.z, r.ends[1])
        return r

    def tangent(self, prob: Problem, r: IterationResult) -> np.ndarray | None:
        """``dz/dlam`` at a converged point: ``J dz/dlam = -dG/dlam = [B_L w; 0]``."""
        if r.jac is None:
            return None
        try:
            return solve_linear(r.jac, self._load_rhs(prob))
        except np.linalg.LinAlgError:
            return None

    def _load_rhs(self, prob: Problem) -> np.ndarray:
        """``-dG/dlam = [B_L w; 0]``, shape (n,)."""
        m = self.model
        rhs = np.zeros(prob.n)
        rhs[: len(m.rows)] = m.BL @ (m.load_values if self.loads is None else self.loads)
        return rhs

    def continuation(self, prob: Problem, z_start: np.ndarray | None, rho_max: float, allow: bool
                     ) -> IterationResult:
        """Trace lam from 0 to 1: tangent predictor, Newton corrector, adaptive steps.

        A step is rejected (and halved) when Newton fails or when the corrector
        moves an angle further from the predictor than ``max(CORRECTOR_MAX,
        CORRECTOR_RATIO * predictor step)``: a corrector that travels further
        than the predictor did has likely jumped onto another solution branch."""
        dlam = 1.0 if rho_max <= DIRECT_RATE else (DIRECT_RATE / rho_max) ** 2
        if not allow:
            dlam = 1.0
        mask = prob.angle_mask
        zero = prob.zero_load() if z_start is None else None
        t: np.ndarray | None
        if zero is not None:
            # the undeformed state is the zero-load equilibrium: tangent from the cached factors
            z = zero[0]
            start = IterationResult(z, True, 0, 0.0, "converged", True, zero[1])
            try:
                t = solve_factored(zero[2], self._load_rhs(prob))
            except np.linalg.LinAlgError:
                t = None
        else:
            z = prob.initial_guess() if z_start is None else z_start
            start = self.newton(prob, z, 0.0, self.max_iter)
            if start.converged:
                z = start.z
            t = self.tangent(prob, start) if start.converged else None
        lam = 0.0
        last = IterationResult(z, False, 0, np.inf, "not started", False)
        attempts = 0
        while lam < 1.0:
            attempts += 1
            if attempts > MAX_CONT_ATTEMPTS:
                last.message = f"continuation gave up after {MAX_CONT_ATTEMPTS} load steps at load factor {lam:.4g}"
                break
            if t is not None and allow:
                # cap the step so the tangent predicts at most PRED_TURN_MAX rad of turning
                eps = 1e-6 / (1.0 + maxabs(t))
                rate = _angle_jump(prob, z, z + eps * t, mask) / eps
                if rate * dlam > PRED_TURN_MAX:
                    dlam = max(MIN_DLAM, PRED_TURN_MAX / rate)
            target = min(1.0, lam + dlam)
            zp = z if t is None else z + (target - lam) * t
            r = self.newton(prob, zp, target, min(CONT_MAX_ITER, self.max_iter) if allow else self.max_iter,
                            res_tol=None if target >= 1.0 else max(INTERMEDIATE_RESIDUAL, _residual_tol(self.tol)),
                            min_damping=CONT_MIN_DAMPING if allow else MIN_DAMPING)
            jump = limit = 0.0
            if r.converged:
                jump, limit = corrector_gap(prob, z, zp, r.z)
            if r.converged and (not allow or jump <= limit or dlam <= MIN_DLAM):
                lam, z = target, r.z
                self.load_steps += 1
                last = r
                if lam < 1.0:
                    t = self.tangent(prob, r)
                if r.iterations <= FAST_STEP_ITERS and jump <= 0.5 * limit:
                    dlam = min(1.0, dlam * 2.0)
                continue
            last = r
            if not allow or r.message == "time limit reached":
                break
            dlam *= 0.5
            if dlam < MIN_DLAM:
                r.message = f"continuation stalled at load factor {lam:.4g}: {r.message}"
                break
        return IterationResult(z if lam >= 1.0 else last.z, lam >= 1.0, last.iterations, last.residual,
                               last.message if lam < 1.0 else "converged", last.full_steps, last.jac)


def _free_motion(model: Model, prob: Problem, J: np.ndarray) -> str:
    """Name the unknowns of the Jacobian's (near) null vector: what can move freely."""
    try:
        _, s, vt = np.linalg.svd(J)
    except np.linalg.LinAlgError:
        return ""
    v = np.abs(vt[-1][: model.n_unknowns])
    labels = model.unknown_labels()
    top = [int(i) for i in np.argsort(v)[::-1][:3] if v[i] > 0.2 * v.max()]
    names = []
    for i in top:
        owner = model.links[i // 6].id if i < 6 * len(model.links) else model.extras[i - 6 * len(model.links)].joint
        names.append(f"{labels[i]} ({owner})")
    return f"; the free motion involves {', '.join(names)} (smallest singular value {s[-1]:.1e})"


def corrector_gap(prob: Problem, z_prev: np.ndarray, z_pred: np.ndarray, z_new: np.ndarray) -> tuple[float, float]:
    """The branch guard of predictor-corrector steps: ``(jump, limit)`` with ``jump`` the largest angle
    change from the prediction to the corrected state and ``limit = max(CORRECTOR_MAX, CORRECTOR_RATIO *
    predictor step)``; a corrector with ``jump > limit`` has likely reached another branch."""
    mask = prob.angle_mask
    return _angle_jump(prob, z_pred, z_new, mask), max(CORRECTOR_MAX,
                                                       CORRECTOR_RATIO * _angle_jump(prob, z_prev, z_pred, mask))


def _angle_jump(prob: Problem, za: np.ndarray, zb: np.ndarray, mask: np.ndarray) -> float:
    """Largest change of any angle unknown or link end angle between two states (rad)."""
    ya = prob.end_states(za)
    yb = prob.end_states(zb)
    return max(maxabs(ya[:, 0] - yb[:, 0]), maxabs_masked(za - zb, mask))


def _richardson(model: Model, prob: Problem, r: IterationResult, loads: np.ndarray | None
                ) -> tuple[float, np.ndarray, float]:
    """Error estimate of the converged ``r`` by step doubling, at the cost of one Newton
    step on the problem with twice the steps (:func:`solver._shooting.step_doubling`).

    Returns ``(estimate, z_fine, residual of z_fine on the doubled grid)``; ``estimate`` is
    ``inf`` when the step fails."""
    if r.jac is None:
        return math.inf, r.z, math.inf
    fine = problem_for(model, prob.disc.refined(2.0))
    if any(f < 2 * c for f, c, ln in zip(fine.disc.steps, prob.disc.steps, model.links, strict=True) if not ln.rigid):
        return math.inf, r.z, math.inf  # the cap stopped the doubling: no valid estimate
    w = model.load_values if loads is None else loads
    est, zf, res_f = step_doubling(r.z, r.jac, np.ascontiguousarray(model.BL @ w, dtype=float), prob._flow_args,
                                   prob._asm_args, fine._flow_args, fine._asm_args)
    return float(est), zf, float(res_f)


def _shear_estimates(model: Model, prob: Problem, z: np.ndarray) -> np.ndarray:
    """Estimated tip effect of shear per link: ``L * max|gamma|`` (scaled)."""
    est = np.zeros(len(model.links))
    samples = prob.samples(z)
    for ln in model.links:
        if ln.rigid or ln.shear_available <= 0:
            continue
        h, v = z[6 * ln.index + 4: 6 * ln.index + 6]
        th = samples.link(ln.index)["sigma"]
        q = v * np.cos(th) - h * np.sin(th)
        est[ln.index] = ln.ell * float(np.max(np.abs(q))) / ln.shear_available
    return est


_WARM_UP_SPEC = {"joints": [{"id": "A", "x": 0, "y": 0, "ground": "fixed"}, {"id": "B", "x": 1, "y": 0}],
                 "links": [{"id": "L", "start": "A", "end": "B", "EI": 1}], "loads": [{"joint": "B", "Fy": 0.5}]}


@functools.cache
def warm_up() -> None:
    """Compile the numba kernels now (from numba's on-disk cache after the first run).

    Every solve calls this before its clock starts, so that a ``time_limit``
    never counts compilation; servers call it at start-up."""
    _solve_model(build_model(load_spec(_WARM_UP_SPEC)))


def solve_model(model: Model, *, warm: SolveState | None = None, loads: np.ndarray | None = None,
                method_name: str | None = None, tol: float | None = None) -> Result:
    """Solve a built model (see :func:`solve`); ``loads`` overrides the load values (scaled)."""
    warm_up()
    return _solve_model(model, warm=warm, loads=loads, method_name=method_name, tol=tol)


def _solve_model(model: Model, *, warm: SolveState | None = None, loads: np.ndarray | None = None,
                 method_name: str | None = None, tol: float | None = None) -> Result:
    t0 = time.perf_counter()
    opts = model.spec.solver
    tol = opts.tol if tol is None else tol
    method = METHODS[method_name or opts.method]()
    limit = opts.time_limit
    run = _Runner(model, method, tol, t0 + limit if limit else math.inf, loads)
    reasons = [ln.reason for ln in model.links]
    cont_tol = tol
    if warm is not None:
        disc = warm.disc
        reasons = list(warm.reasons) or reasons
        prob = problem_for(model, disc)
        r = run.newton(prob, warm.z, 1.0, run.max_iter)
        run.load_steps = 1
        if not r.converged and opts.continuation:
            rho = load_rates(model, loads)
            r = run.continuation(prob, None, float(np.max(rho, initial=0.0)), True)
    else:
        rho = load_rates(model, loads)
        rho_max = float(np.max(rho, initial=0.0))
        # a continuation of several load steps runs at CONTINUATION_TOL, a single step directly at tol
        cont_tol = tol if rho_max <= DIRECT_RATE or not opts.continuation else max(tol, CONTINUATION_TOL)
        disc = initial_discretization(model, method, cont_tol, rho)
        prob = problem_for(model, disc)
        r = run.continuation(prob, None, rho_max, opts.continuation)
    estimate: float | None = None
    verified = disc
    if r.converged and warm is None:
        if tol < cont_tol:
            # the continuation ran at CONTINUATION_TOL: a-posteriori steps for tol from the converged state
            rho_post = load_rates(model, loads, r.z, prob)
            tab = disc.tableau
            want = tuple(max(s, _steps_for(rho_post[i] / disc.segments[i], tol, tab.order)) if opts.steps is None
                         else s for i, s in enumerate(disc.steps))
            if want != disc.steps:
                disc = disc.with_steps(want)
                prob = problem_for(model, disc)
                r = run.newton(prob, r.z, 1.0, run.max_iter)
        if r.converged and opts.model == "auto" and disc.tableau.series and any(
                ln.shear_available > 0 for ln in model.links):
            for ln in model.links:
                if not ln.rigid and ln.shear_available > 0:
                    reasons[ln.index] = f"auto: integrator {disc.tableau.name} (power series) is elastica only"
        elif r.converged and opts.model == "auto" and any(ln.shear_available > 0 for ln in model.links):
            est = _shear_estimates(model, prob, r.z)
            shear = list(disc.shear)
            for ln in model.links:
                if ln.rigid or ln.shear_available <= 0:
                    continue
                if est[ln.index] > SHEAR_SWITCH * tol:
                    shear[ln.index] = ln.shear_available
                    reasons[ln.index] = (f"auto: estimated shear deflection {est[ln.index]:.2g} L_ref exceeds "
                                         f"tol {tol:.0e}: Timoshenko")
                else:
                    reasons[ln.index] = (f"auto: estimated shear deflection {est[ln.index]:.2g} L_ref is below "
                                         f"tol {tol:.0e}: elastica")
            if tuple(shear) != disc.shear:
                disc = disc.with_shear(tuple(shear))
                prob = problem_for(model, disc)
                r = run.newton(prob, r.z, 1.0, run.max_iter)
    if r.converged and opts.steps is None and warm is None:
        for attempt in range(MAX_REFINEMENTS + 1):
            step_est, z_fine, res_f = _richardson(model, prob, r, loads)
            if not math.isfinite(step_est):
                estimate = None
                r.message = ("converged; no error estimate: the step-doubling check failed (singular Jacobian "
                             "or a non-finite flow on the finer grid)")
                break
            estimate = step_est
            verified = disc
            if estimate <= tol:
                # local extrapolation: answer with the step-doubled solution (one Newton step away, its
                # residual checked); the estimate, the coarse solution's error, bounds its error
                fine = problem_for(model, disc.refined(2.0))
                ok = True
                if not res_f <= _residual_tol(tol):
                    r_f = run.newton(fine, z_fine, 1.0, run.max_iter)
                    ok, z_fine, res_f = r_f.converged, r_f.z, r_f.residual
                if ok:
                    r = IterationResult(z_fine, True, r.iterations, res_f, r.message, r.full_steps)
                    prob, disc = fine, fine.disc
                break
            finer = _capped(disc.refined(1.2 * (estimate / tol) ** (1.0 / disc.tableau.order)))
            if attempt == MAX_REFINEMENTS or finer.steps == disc.steps:
                break  # out of refinements, or at the step cap: the result says that the estimate exceeds tol
            disc = finer
            prob = problem_for(model, disc)
            r = run.newton(prob, z_fine, 1.0, run.max_iter)
            if not r.converged:
                estimate = None  # the estimate belonged to the coarser grid's solution
                break
    if not r.converged and "singular" in r.message and r.jac is not None:
        r.message += _free_motion(model, prob, r.jac)
    result = _build_result(model, prob, r, reasons, time.perf_counter() - t0, method.name, tol, estimate,
                           run, loads)
    # later warm starts (sweeps, live edits) use the coarser discretization that met tol
    result._state = SolveState(r.z, verified if estimate is not None and estimate <= tol else disc, reasons)
    return result


_MODELS: OrderedDict[str, Model] = OrderedDict()
_LOAD_FIELDS = ("Fx", "Fy", "M", "dx", "dy", "rotation")
_MODELS_LOCK = threading.Lock()


def cached_model(spec_in: Spec | dict | str) -> tuple[Model, np.ndarray]:
    """The GCM model of a spec, reusing the tables (and their shooting problems) of
    an earlier spec that differs only in load values; returns ``(model, loads)``
    with this spec's scaled load values."""
    spec = load_spec(spec_in)
    # the structure: everything but the load values (which fields carry a load, and unknown loads, count)
    loads = [(ld.joint, [f for f in _LOAD_FIELDS if getattr(ld, f) is not None], ld.unknown) for ld in spec.loads]
    key = spec.model_dump_json(exclude={"loads"}) + json.dumps(loads)
    with _MODELS_LOCK:
        model = _MODELS.get(key)
        if model is not None:
            _MODELS.move_to_end(key)
    if model is None:
        model = build_model(spec)
        with _MODELS_LOCK:
            _MODELS[key] = model
            while len(_MODELS) > MODEL_CACHE:
                _MODELS.popitem(last=False)
        return model, model.load_values
    values = model.load_values.copy()
    for k, slot in enumerate(model.slots):
        if slot.load_index >= 0:
            values[k] = getattr(spec.loads[slot.load_index], slot.field) * slot.scale
    return model, values


def solve(spec: Spec | dict | str, *, warm: SolveState | None = None) -> Result:
    """Solve a mechanism spec.

    Parameters
    ----------
    spec : Spec, dict, JSON text or path
    warm : SolveState, optional
        A previous result's ``_state`` of the *same* mechanism, to start from.

    Returns
    -------
    Result
        ``status`` tells whether it converged; bad input raises instead.

    Raises
    ------
    SpecError
        Invalid spec, or an under-/over-constrained mechanism.
    """
    warm_up()
    t0 = time.perf_counter()
    model, loads = cached_model(spec)
    result = _solve_model(model, warm=warm, loads=loads)
    result.time = time.perf_counter() - t0
    return result


# ---------------------------------------------------------------- results

@dataclass
class _ResultStatic:
    """Per-model parts of a result that do not depend on the solution (computed once).

    ``E`` below is the flat link end quantities ``E.ravel()`` (l * 10,)."""

    kappa: np.ndarray                          # (l, 2) undeformed end angles kappa(0), kappa(1)
    undeformed: list[dict[str, list[float]]]   # per link, spec units
    attached: list[list[tuple[int, int]]]      # per joint: (link, end) pairs
    joint_xy: np.ndarray                       # (nj, 2) indices into E of each joint's position
    joint_angle: np.ndarray                    # (nj,) index into the (l, 2) end rotations of the joint's first end
    react_joints: list[int]                    # joints with a support or prescribed motion
    react_matrix: np.ndarray                   # (3 nr, l * 10): sum of attached end forces / moments, signed
    react_slots: np.ndarray                    # (3 nr,) load slot subtracted (Fx, Fy, M), -1 for none
    start_xy: np.ndarray                       # (l, 2) scaled start joint of every link
    ell: np.ndarray                            # (l,) scaled link lengths


def _result_static(model: Model) -> _ResultStatic:
    st = model.static.get("result")
    if st is None:
        lu = model.units.length
        joints = model.spec.joints
        kappa = np.array([ln.kappa_angle(np.array([0.0, 1.0])) for ln in model.links]).reshape(-1, 2)
        und = []
        for ln in model.links:
            xy = ln.undeformed(MIN_SAMPLES) / lu
            und.append({"x": xy.real.tolist(), "y": xy.imag.tolist()})
        attached: list[list[tuple[int, int]]] = [[] for _ in joints]
        for ln in model.links:
            attached[ln.start].append((ln.index, 0))
            attached[ln.end].append((ln.index, 1))
        joint_xy = np.array([[10 * ends[0][0] + 2 + 4 * ends[0][1], 10 * ends[0][0] + 3 + 4 * ends[0][1]]
                             for ends in attached], dtype=int).reshape(-1, 2)
        joint_angle = np.array([2 * ends[0][0] + ends[0][1] for ends in attached], dtype=int)
        slot_of = {(sl.joint, sl.field): k for k, sl in enumerate(model.slots)}
        react = [ji for ji, jt in enumerate(joints) if jt.ground is not None or any(
            (jt.id, f) in slot_of for f in ("dx", "dy", "rotation"))]
        R = np.zeros((3 * len(react), 10 * len(model.links)))
        rs = np.full(3 * len(react), -1, dtype=int)
        for r, ji in enumerate(react):
            jt = joints[ji]
            for k, e in attached[ji]:
                sign = 1.0 if e == 1 else -1.0
                R[3 * r, 10 * k + 8] += sign
                R[3 * r + 1, 10 * k + 9] += sign
                if jt.type == "clamped":
                    R[3 * r + 2, 10 * k + 1 + 4 * e] += sign
            for q, f in enumerate(("Fx", "Fy", "M")):
                if f != "M" or jt.type == "clamped":
                    rs[3 * r + q] = slot_of.get((jt.id, f), -1)
        start_xy = np.array([model.joint_pos[ln.start] for ln in model.links], dtype=float).reshape(-1, 2)
        ell = np.array([ln.ell for ln in model.links], dtype=float)
        st = model.static["result"] = _ResultStatic(kappa, und, attached, joint_xy, joint_angle, react, R, rs,
                                                    start_xy, ell)
    return st


def _build_result(model: Model, prob: Problem, r: IterationResult, reasons: list[str], elapsed: float,
                  method: str, tol: float, estimate: float | None, run: _Runner, loads: np.ndarray | None
                  ) -> Result:
    spec, units = model.spec, model.units
    Lr, Fr, Mr = model.L_ref, model.F_ref, model.M_ref
    lu, fu, mu = units.length, units.force, units.moment
    st = _result_static(model)
    z = r.z
    disc = prob.disc
    need = [max(disc.steps[i], math.ceil(MIN_SAMPLES / disc.segments[i])) for i in range(len(model.links))]
    sprob = prob if tuple(need) == disc.steps else problem_for(model, disc.with_steps(tuple(need)))
    smp = sprob.samples(z)
    E = prob.end_quantities(z, prob.end_states(z))
    w = model.load_values if loads is None else loads
    off = smp.offsets
    sls = [slice(int(off[i]), int(off[i + 1])) for i in range(len(model.links))]
    psi_known = np.concatenate([ln.psi_known(smp.u[sls[ln.index]]) for ln in model.links]) if (  # type: ignore[misc]
        model.inverse) else smp.sigma
    arr, max_m = sample_fields(smp.u, smp.sigma, smp.m, smp.x, smp.y, smp.link_of, off, E,
                               np.asarray(disc.shear, dtype=float), psi_known, model.inverse, st.start_xy, st.ell,
                               Lr / lu, Fr / fu, Mr / mu)
    cols = dict(zip(FIELDS, arr.tolist(), strict=True))
    if model.inverse:
        cols |= {"eta": smp.sigma.tolist(), "x0": (smp.x * (Lr / lu)).tolist(),
                 "y0": (smp.y * (Lr / lu)).tolist()}
    M, N = arr[5], arr[6]
    links_out = []
    for ln in model.links:
        sl = sls[ln.index]
        shear = disc.shear[ln.index]
        stress = None
        sec = ln.spec.section if ln.spec is not None else None
        if sec is not None and sec.fibre is not None:
            i_u = sec.second_moment / ln.irat(smp.u[sl])
            sig = np.abs(M[sl]) * sec.fibre / i_u
            if sec.area is not None:
                sig = sig + np.abs(N[sl]) / sec.area
            stress = float(np.max(sig))
        samp = trusted(LinkSamples, **({"eta": None, "x0": None, "y0": None} | {k: col[sl] for k, col in cols.items()}))
        links_out.append(trusted(
            LinkResult, id=ln.id, model="rigid" if ln.rigid else ("timoshenko" if shear > 0 else "elastica"),
            reason=reasons[ln.index], h=float(E[ln.index, 8] * Fr / fu), v=float(E[ln.index, 9] * Fr / fu),
            length=ln.geom.length / lu, segments=disc.segments[ln.index], steps=disc.steps[ln.index],
            max_abs_M=float(max_m[ln.index]), max_stress=stress, samples=samp,
            undeformed={k: list(v) for k, v in st.undeformed[ln.index].items()},  # own copy per result
        ))
    Ef = E.ravel()
    rot = (np.column_stack([E[:, 0], E[:, 4]]) - st.kappa).ravel()  # (2 l,) rotation of every link end
    if model.inverse:
        # joints of an inverse problem are drawn at their deformed (given) positions
        jx, jy = model.joint_pos[:, 0] * (Lr / lu), model.joint_pos[:, 1] * (Lr / lu)
        jrot = np.zeros(len(spec.joints))
    else:
        jx, jy = Ef[st.joint_xy[:, 0]] * (Lr / lu), Ef[st.joint_xy[:, 1]] * (Lr / lu)
        jrot = rot[st.joint_angle]
    rl, jxl, jyl, jrl = rot.tolist(), jx.tolist(), jy.tolist(), jrot.tolist()
    ids = [ln.id for ln in model.links]
    joints_out = [trusted(JointResult, id=jt.id, x=jxl[ji], y=jyl[ji], dx=jxl[ji] - jt.x, dy=jyl[ji] - jt.y,
                              rotation=jrl[ji],
                              link_rotations={} if model.inverse else {ids[k]: rl[2 * k + e] for k, e in
                                                                        st.attached[ji]})
                  for ji, jt in enumerate(spec.joints)]
    reactions = []
    if st.react_joints:
        R = (st.react_matrix @ Ef).tolist()
        wl = w.tolist()
        for q, k in enumerate(st.react_slots.tolist()):
            if k >= 0:
                R[q] -= wl[k]
        ff, mf = Fr / fu, Mr / units.moment
        reactions = [trusted(Reaction, joint=spec.joints[ji].id, Fx=R[3 * r] * ff, Fy=R[3 * r + 1] * ff,
                             M=R[3 * r + 2] * mf) for r, ji in enumerate(st.react_joints)]
    unknown = {}
    nl = len(model.links)
    for k, ex in enumerate(model.extras):
        if ex.kind in ("Fx", "Fy"):
            unknown[ex.label] = float(z[6 * nl + k]) * Fr / fu
        elif ex.kind == "M":
            unknown[ex.label] = float(z[6 * nl + k]) * Mr / units.moment
    status: Literal["converged", "failed"] = "converged" if r.converged else "failed"
    message = r.message
    if r.converged and estimate is not None and estimate > tol:
        message = f"converged, but the error estimate {estimate:.2g} exceeds tol {tol:.0e}"
    result = trusted(
        Result, name=spec.name, status=status, message=message, residual=r.residual, iterations=run.iterations,
        time=elapsed, method=method, analysis=spec.analysis, tol=tol, error_estimate=estimate,
        load_steps=run.load_steps, units={"length": spec.units.length, "force": spec.units.force},
        joints=joints_out, links=links_out, reactions=reactions, unknown_loads=unknown,
        warnings=list(model.warnings), checks=[],
    )
    if spec.checks:
        result.checks = _evaluate_checks(spec, result)
    return result


def _evaluate_checks(spec: Spec, result: Result) -> list[CheckResult]:
    out = []
    reactions = {r.joint: r for r in result.reactions}
    for key, bound in spec.checks.items():
        ident, qty = key.split(".", 1)
        value = math.nan
        try:
            j = result.joint(ident)
            if qty in ("Rx", "Ry", "M"):
                rr = reactions.get(ident)
                value = 0.0 if rr is None else {"Rx": rr.Fx, "Ry": rr.Fy, "M": rr.M}[qty]
            else:
                value = getattr(j, qty)
        except KeyError:
            ln = result.link(ident)
            value = {"h": ln.h, "v": ln.v, "max_M": ln.max_abs_M,
                     "max_stress": ln.max_stress if ln.max_stress is not None else math.nan}[qty]
        ok = result.converged and math.isfinite(value) and (bound.min is None or value >= bound.min) and (
            bound.max is None or value <= bound.max)
        out.append(CheckResult.model_construct(key=key, value=value, min=bound.min, max=bound.max, ok=ok))
    return out
