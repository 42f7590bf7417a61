"""The solve driver: discretization choice, load continuation, model choice,
error estimation, and the result.

Flow of one :func:`solve`::

    spec -> cached model (tables; a dict spec seen before only has its loads validated)
         -> choose segments/steps (a priori, from loads and tol)
         -> continuation in the load factor lam (0 -> 1) with damped Newton
            (compiled, :mod:`solver._continuation`)
         -> model "auto": switch links to Simo-Reissner (axial strain, shear) where
            their estimated deflection exceeds tol, re-solve warm
         -> step doubling: one Newton step on twice the steps estimates the
            coarse solution's error; above tol, refine and repeat
         -> answer: the Richardson extrapolation of the coarse and the doubled
            solution (the estimate bounds its error)
         -> result (spec units; the fields along the links on first use)
"""

from __future__ import annotations

import json
import math
import pickle
import threading
import time
from collections import OrderedDict
from collections.abc import Callable
from dataclasses import dataclass, field

import numpy as np
from pydantic import TypeAdapter, ValidationError

from ._branch import follow_stable_path
from ._continuation import (
    DIRECT_RATE,
    DOUBLING_AHEAD,
    GAVE_UP,
    MAX_CONT_ATTEMPTS,
    REACHED,
    STALLED,
    angle_jump,
    gap,
    run_continuation,
)
from ._jit import compiled_marker
from ._kernel import INTEGRATORS
from ._methods import METHODS, MIN_DAMPING, IterationResult, Method, iterate, unbounded
from ._model import Model, build_model, check_load_values, reissner_name, reissner_strain
from ._newton import CORRECTIONS, MAX_ITER, SEARCHES, STATUS_MESSAGES, TIME_AHEAD, TIME_LIMIT
from ._output import build_result
from ._result import Result
from ._shooting import (
    DENSE_LIMIT,
    MAX_STEPS,
    Discretization,
    Problem,
    band_width,
    problem_for,
    solve_factored,
    step_doubling,
)
from ._spec import Load, Spec, SpecError, load_spec
from ._stability import StabilityInfo, assess_stability
from ._threads import small_system_threads

__all__ = ["solve", "solve_model", "SolveState", "warm_up", "kernels_compiled", "WARM_UP_STAGES"]

SEGMENT_RATE = 2.5        # largest growth exponent rho per shooting segment
MAX_SEGMENTS = 64
STEP_FACTOR = 0.16        # steps per segment ~ STEP_FACTOR * max(rho, 1) * tol^(-1/order)
CONTINUATION_TOL = 1e-6   # accuracy of intermediate load steps (only lam = 1 needs tol)
MODEL_CACHE = 32           # models kept for specs that differ only in load values
MIN_STEPS = 2
MAX_REFINEMENTS = 5
DENSE_METHOD_MAX = 500  # unknowns at most for the methods with dense corrections (gsm, bounded-gn)
WRAP_UP = 0.4  # s of a time limit kept for what follows the iterations (at most a tenth of it)
STAGE_AHEAD = 3.0  # evaluations' time a stage after the continuation (refinement, estimate, stability) needs
MAX_TOTAL_STEPS = 200_000  # RK steps of one flow evaluation over all links (segments x steps), at most (one
#                            evaluation then takes well under a second, so the time limit holds within ~1 s)
FILL_RATE = 1e9  # B/s: a first evaluation's Jacobian storage (fresh pages) is filled at least this fast
FLOP_RATE = 2e10  # flop/s: a first LU factorization runs at most this fast (2 cores; measured 3.4e10-7.3e10)
SHEAR_SWITCH = 0.5        # auto: axial strain / shear on where their estimated deflection > SHEAR_SWITCH * tol
MAX_VERIFIED_STEPS = MAX_STEPS // 2  # error-controlled grids stay below the cap so that step doubling doubles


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
    force: np.ndarray | float
    moment: np.ndarray | float
    if z is not None and prob is not None:
        # a posteriori: each link's own end force and largest segment start moment
        force = np.hypot(z[6 * st.index + 4], z[6 * st.index + 5])
        moments = np.abs(z[prob.start_cols[:, 1]])
        moment = np.array([moments[prob.first_seg[i]: prob.last_seg[i] + 1].max() for i in st.index])
    else:
        force, moment = float(w @ st.force_weight), float(w @ st.moment_weight)
    rho = np.zeros(len(model.links))
    rho[st.index] = np.sqrt(st.ell * st.k * force) + moment * st.k + st.curv
    return rho


@dataclass(frozen=True)
class _RateStatic:
    """Per-model data of :func:`load_rates`: link constants and how each load slot counts."""

    index: np.ndarray          # (le,) the compliant links
    ell: np.ndarray            # (le,) scaled length
    k: np.ndarray              # (le,) ell * max(I0/I) / EI (scaled)
    curv: np.ndarray           # (le,) max |eta'| (or |psi'| inverse)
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
        line_total = {ln.id: ln.line.total for ln in model.links if ln.line is not None}
        fw = np.array([1.0 if s.field in ("Fx", "Fy", "h", "v") else stiff if s.field in ("dx", "dy") else
                       line_total.get(s.joint, 0.0) if s.field == "line_load" else 0.0 for s in model.slots])
        mw = np.array([1.0 if s.field == "M" else rot if s.field == "rotation" else 0.0 for s in model.slots])
        idx = np.flatnonzero(el)
        st = model.static["rates"] = _RateStatic(idx, ell[idx], ell[idx] * irat[idx] / ei[idx], curv[idx], fw, mw)
    return st


def _steps_for(rho_segment: float, tol: float, order: int) -> int:
    if not math.isfinite(rho_segment):
        return MAX_VERIFIED_STEPS
    want = STEP_FACTOR * max(rho_segment, 1.0) * tol ** (-1.0 / order)
    return int(max(MIN_STEPS, min(MAX_VERIFIED_STEPS, math.ceil(want))))


def _total_steps(model: Model, disc: Discretization) -> int:
    """RK steps of one flow evaluation: the sum over compliant links of segments x steps."""
    return sum(disc.segments[ln.index] * disc.steps[ln.index] for ln in model.links if not ln.rigid)


def _within_total(model: Model, disc: Discretization) -> Discretization:
    """``disc`` with its steps scaled down so that one flow evaluation takes at most :data:`MAX_TOTAL_STEPS`
    (memory and time stay bounded: the known-function samples alone hold ~100 bytes per step)."""
    total = _total_steps(model, disc)
    if total <= MAX_TOTAL_STEPS:
        return disc
    f = MAX_TOTAL_STEPS / total
    return disc.with_steps(tuple(max(1, int(s * f)) for s in disc.steps))


def _capped(disc: Discretization) -> Discretization:
    """``disc`` with at most :data:`MAX_VERIFIED_STEPS` steps per segment (so that doubling is possible)."""
    return disc.with_steps(tuple(min(s, MAX_VERIFIED_STEPS) for s in disc.steps))


def initial_discretization(model: Model, method: Method, tol: float, rho: np.ndarray) -> Discretization:
    opts = model.spec.solver
    tab = INTEGRATORS[opts.integrator]
    segs, steps = [], []
    rates = rho.tolist()
    for ln in model.links:
        r = rates[ln.index]
        if ln.rigid:
            n_seg = 1
        elif opts.segments is not None:
            n_seg = opts.segments if method.multiple_shooting else 1
        elif method.multiple_shooting:
            n_seg = int(min(MAX_SEGMENTS, max(1, math.ceil(r / SEGMENT_RATE)))) if math.isfinite(r) else MAX_SEGMENTS
        else:
            n_seg = 1
        segs.append(n_seg)
        if opts.steps is not None:
            steps.append(opts.steps)
        else:
            steps.append(_steps_for(r / n_seg, tol, tab.order))
    shear = tuple(ln.shear for ln in model.links)
    strain = tuple(ln.strain for ln in model.links)
    disc = Discretization(tuple(segs), tuple(steps), shear, tab, strain if any(any(c) for c in strain) else ())
    total = _total_steps(model, disc)
    if total > MAX_TOTAL_STEPS and (opts.steps is not None or opts.segments is not None):
        field = "solver.steps" if opts.steps is not None else "solver.segments"
        raise SpecError([(field, f"{total} integration steps per evaluation (segments x steps over the links); at "
                          f"most {MAX_TOTAL_STEPS}: lower solver.segments / solver.steps, or leave them out (the "
                          "solver picks them from tol)")])
    return _within_total(model, disc)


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
        w = model.load_values if loads is None else loads
        self.load_unit = np.ascontiguousarray(model.BL @ w, dtype=float)  # B_L w, (nr,)
        self.iterations = 0
        self.load_steps = 0
        self.max_iter = model.spec.solver.max_iterations
        # s per evaluation with its Jacobian and per correction (factorization), the longest so far: the
        # compiled calls measure them under a time limit (solver._newton.run_iteration)
        self.clock = np.zeros(2)

    def seed_clock(self, prob: Problem) -> None:
        """Under a time limit, take an evaluation and a correction of ``prob`` to cost at least the time to fill
        its Jacobian's storage (:data:`FILL_RATE`), and a correction at least its LU factorization's flops at
        :data:`FLOP_RATE`: the compiled calls measure them only after the first one, and for a large band
        (25,850 unknowns, 2291 wide: 0.47 GB, 3e10 flops) the first evaluation takes 0.3-1.3 s and the first
        factorization 0.8-2.2 s."""
        if self.t_end < math.inf:
            n = prob.n
            width = band_width(prob.band) if prob.band[0] else n
            fill = 8.0 * n * width / FILL_RATE
            kl, ku = (int(prob.band[3]), int(prob.band[4])) if prob.band[0] else (n, n)
            flops = 2.0 * n * min(kl, n) * (min(kl + ku, n) + 1) if prob.band[0] else 2.0 * n**3 / 3.0
            self.clock[0] = max(self.clock[0], fill)
            self.clock[1] = max(self.clock[1], fill, flops / FLOP_RATE)

    def ahead(self, evaluations: float) -> bool:
        """Whether ``evaluations`` evaluations and a correction still fit before the time limit."""
        return time.perf_counter() + evaluations * self.clock[0] + self.clock[1] <= self.t_end

    def in_time(self, r: IterationResult, what: str, evaluations: float = STAGE_AHEAD) -> IterationResult:
        """``r``, or where a converged ``r``'s next stage (``what``, about ``evaluations`` evaluations and
        a correction, :attr:`clock`) does not fit before the time limit, a failed copy that says so."""
        if not r.converged or self.ahead(evaluations):
            return r
        return IterationResult(r.z, False, r.iterations, r.residual, f"time limit reached before {what} (the "
                               f"equations were met to residual {r.residual:.1e})", False, r.jac, r.ends)

    def _check_size(self, prob: Problem) -> None:
        """Least-squares and bounded corrections work on the dense Jacobian (O(n^3) per iteration): refuse
        systems larger than :data:`DENSE_METHOD_MAX` for them."""
        if self.method.correction != "newton" and prob.n > DENSE_METHOD_MAX:
            raise SpecError([("solver.method", f"method {self.method.name!r} solves a dense least-squares problem "
                              f"every iteration; this system has {prob.n} unknowns (at most {DENSE_METHOD_MAX}): "
                              "use \"gmsm\" (banded Newton), or fewer segments")])

    def newton(self, prob: Problem, z0: np.ndarray, lam: float, max_iter: int,
               bounds: tuple[np.ndarray, np.ndarray] | None = None, res_tol: float | None = None,
               min_damping: float = MIN_DAMPING) -> IterationResult:
        self._check_size(prob)
        if bounds is None and self.method.correction == "bounded":
            bounds = _bounds(prob, prob.initial_guess())
        self.seed_clock(prob)
        if not self.ahead(1.0):  # (not even an evaluation with its Jacobian and a correction fit: the residual only)
            G, _, _ = prob.residual_jacobian(z0, lam, self.loads, jacobian=False)
            res = float(np.max(np.abs(G), initial=0.0))
            return IterationResult(z0, False, 0, res if math.isfinite(res) else math.inf,
                                   STATUS_MESSAGES[TIME_LIMIT], False, None, None)
        r = iterate(self.method, prob.system(lam, base=self.load_unit), z0, res_tol or _residual_tol(self.tol),
                    max_iter, bounds, self.t_end, min_damping, self.clock)
        self.iterations += r.iterations
        if r.ends is not None:  # the branch checks look at these end states again
            prob.remember(z0, r.ends[0])
            prob.remember(r.z, r.ends[1])
        return r

    def _load_rhs(self, prob: Problem) -> np.ndarray:
        """``-dG/dlam = [B_L w; 0]``, shape (n,)."""
        rhs = np.zeros(prob.n)
        rhs[: self.load_unit.size] = self.load_unit
        return rhs

    def zero_state(self, prob: Problem) -> tuple[np.ndarray, np.ndarray | None]:
        """The zero-load state and its tangent ``dz/dlam`` (None when the Jacobian is singular): the
        undeformed state when it is the zero-load equilibrium (tangent from its cached factors),
        else a Newton solve at lam = 0 from the initial guess (a start that fails, e.g. a mechanism
        singular at zero load, returns the initial guess without a tangent)."""
        zero = prob.zero_load()
        rhs = self._load_rhs(prob)
        if zero is not None:
            try:
                return zero[0], solve_factored(zero[2], rhs)
            except np.linalg.LinAlgError:
                return zero[0], None
        start = self.newton(prob, prob.initial_guess(), 0.0, self.max_iter)
        if not start.converged or start.jac is None:
            return (start.z if start.converged else prob.initial_guess()), None
        if not self.ahead(TIME_AHEAD):  # (the tangent is another factorization; the continuation would stop anyway)
            return start.z, None
        started = time.perf_counter()
        try:
            return start.z, prob.solve_jacobian(start.jac, rhs)
        except np.linalg.LinAlgError:
            return start.z, None
        finally:
            if self.t_end < math.inf:
                self.clock[1] = max(self.clock[1], time.perf_counter() - started)

    def continuation(self, prob: Problem, rho_max: float, allow: bool, estimate: bool = False
                     ) -> tuple[IterationResult, _Doubling | None]:
        """Trace lam from 0 to 1 (compiled: :func:`solver._continuation.run_continuation`); with
        ``estimate``, the step-doubling check of the end state in the same call (None when it
        was not run or failed).

        The start is :meth:`zero_state`."""
        self._check_size(prob)
        self.seed_clock(prob)
        z, t = self.zero_state(prob)
        rhs = self._load_rhs(prob)
        y1 = prob.end_states(z)
        if self.method.correction == "bounded":
            lb, ub = _bounds(prob, prob.initial_guess())
        else:
            lb, ub = unbounded(prob.n)
        dlam = 1.0 if rho_max <= DIRECT_RATE else (DIRECT_RATE / rho_max) ** 2
        res_tol = _residual_tol(self.tol)
        fine = prob.doubled() if estimate else None
        (zr, y1r, J, outcome, status, its_max, lam, steps, iterations, last_its, res, full, dbl) = run_continuation(
            z, y1, z if t is None else t, t is not None, bool(allow), dlam, CORRECTIONS[self.method.correction],
            SEARCHES[self.method.line_search], prob.angle_mask, res_tol, int(self.max_iter), lb, ub, MIN_DAMPING,
            float(self.t_end), prob._flow_args, prob._asm_args, self.load_unit, rhs, prob.n > DENSE_LIMIT,
            fine is not None, (fine or prob)._flow_args, (fine or prob)._asm_args, self.clock)
        self.iterations += int(iterations)
        self.load_steps += int(steps)
        prob.remember(zr, y1r)
        message = STATUS_MESSAGES[status].format(max_iter=its_max)
        if outcome == GAVE_UP:
            message = f"continuation gave up after {MAX_CONT_ATTEMPTS} load steps at load factor {lam:.4g}"
        elif outcome == STALLED:
            message = f"continuation stalled at load factor {lam:.4g}: {message}"
        done = outcome == REACHED
        doubling = _Doubling.of(dbl, fine) if fine is not None and done else None
        return IterationResult(zr, done, int(last_its), float(res), "converged" if done else message,
                               bool(full) and status != MAX_ITER, J if J.size else None), doubling


def _on_stable_path(run: _Runner, prob: Problem) -> tuple[IterationResult | None, list[str]]:
    """The load re-traced on the stable path from the zero-load state (:func:`solver._branch.follow_stable_path`):
    the answer at lam = 1 (a Newton solve at the solve's tol from the path's end), or None where the path
    stopped, and the path's notes."""
    path = follow_stable_path(run, prob, run.zero_state(prob)[0])
    answer = run.newton(prob, path.result.z, 1.0, run.max_iter) if path.result.converged else None
    return answer, path.notes


DENSE_SVD_MAX = 1500   # unknowns at most for the dense SVD that names a singular Jacobian's null vector
SINGULAR_RATIO = 1e-10  # sigma_min / sigma_max of the Jacobian below this: singular


def _null_vector(model: Model, prob: Problem, J: np.ndarray) -> tuple[np.ndarray, np.ndarray] | None:
    """The singular values of ``J`` and ``|v|`` over the thesis-level unknowns of its smallest one's right
    singular vector (None for systems too large for a dense SVD, or when it fails)."""
    if J.shape[0] > DENSE_SVD_MAX:
        return None
    try:
        _, sv, vt = np.linalg.svd(prob.dense_jacobian(J))
    except np.linalg.LinAlgError:
        return None
    return sv, np.abs(vt[-1][: model.n_unknowns])


def _null_names(model: Model, v: np.ndarray) -> list[str]:
    """The (at most 3) unknowns that carry most of the null vector ``v``, each with its link or joint."""
    labels = model.unknown_labels()
    nl = len(model.links)
    top = [int(i) for i in np.argsort(v)[::-1][:3] if v[i] > 0.2 * v.max()]
    return [f"{labels[i]} ({model.links[i // 6].id if i < 6 * nl else model.extras[i - 6 * nl].joint})"
            for i in top]


def _free_motion(model: Model, prob: Problem, J: np.ndarray) -> str:
    """Name the unknowns of the Jacobian's (near) null vector: what can move freely ("" for systems too large
    for a dense SVD)."""
    null = _null_vector(model, prob, J)
    if null is None:
        return ""
    sv, v = null
    return f"; the free motion involves {', '.join(_null_names(model, v))} (smallest singular value {sv[-1]:.1e})"


def _singular_reason(model: Model, prob: Problem, J: np.ndarray) -> str:
    """Why a converged state's Jacobian is singular, when it is: forces the inextensible model cannot
    determine (statically indeterminate), or a free motion (a mechanism); "" when it is regular or too
    large to check densely."""
    null = _null_vector(model, prob, J)
    if null is None or not null[0][-1] <= SINGULAR_RATIO * max(float(null[0][0]), 1.0):
        return ""
    v = null[1]
    nl = len(model.links)
    force = np.zeros(model.n_unknowns, dtype=bool)
    force[[6 * i + k for i in range(nl) for k in (4, 5)]] = True
    force[6 * nl:] = True  # reactions and load factors
    share = float(np.sum(v[force] ** 2) / max(float(np.sum(v**2)), 1e-300))
    names = ", ".join(_null_names(model, v))
    if share > 0.9:
        return (f"statically indeterminate: the forces {names} are not determined by inextensible links "
                "(a straight link between two supports carries any axial force); give the links EA with "
                "solver.model \"extensible\", or release a support")
    return f"the mechanism can move freely: the free motion involves {names}; add a support or a clamp"


def corrector_gap(prob: Problem, z_prev: np.ndarray, z_pred: np.ndarray, z_new: np.ndarray) -> tuple[float, float]:
    """The branch guard of predictor-corrector steps (:func:`solver._continuation.gap`): ``(jump, limit)``;
    a corrector with ``jump > limit`` has likely reached another branch."""
    jump, limit = gap(prob.end_states(z_prev), prob.end_states(z_pred), prob.end_states(z_new), z_prev, z_pred,
                      z_new, prob.angle_mask)
    return float(jump), float(limit)


def _angle_jump(prob: Problem, za: np.ndarray, zb: np.ndarray, mask: np.ndarray) -> float:
    """Largest change of any angle unknown or link end angle between two states (rad)."""
    return float(angle_jump(prob.end_states(za), prob.end_states(zb), za, zb, mask))


def _richardson(prob: Problem, r: IterationResult, load_unit: np.ndarray) -> _Doubling | None:
    """Error estimate of the converged ``r`` by step doubling, at the cost of one Newton
    step on the problem with twice the steps (:func:`solver._shooting.step_doubling`);
    None when the step fails or the step cap stops the doubling."""
    fine = prob.doubled()
    if r.jac is None or fine is None:
        return None
    return _Doubling.of(step_doubling(r.z, prob.end_states(r.z), r.jac, load_unit, prob._flow_args, prob._asm_args,
                                      fine._flow_args, fine._asm_args), fine)


def _halving_estimate(model: Model, prob: Problem, r: IterationResult, load_unit: np.ndarray) -> float:
    """Where the step cap stops the doubling (prescribed steps near :data:`MAX_STEPS`): the step-doubling
    estimate of the grid with half the steps against this one, an upper bound of this grid's error (``inf``
    when even that cannot be formed)."""
    if r.jac is None or prob.doubled() is not None:
        return math.inf
    coarse = problem_for(model, prob.disc.with_steps(tuple(max(1, s // 2) for s in prob.disc.steps)))
    out = step_doubling(r.z, coarse.end_states(r.z), r.jac, load_unit, coarse._flow_args, coarse._asm_args,
                        prob._flow_args, prob._asm_args)
    return float(out[0])


@dataclass
class _Doubling:
    """A step-doubling check: the estimate of the coarse solution's error, the doubled problem and
    its solution ``z`` (one Newton step from the coarse one) with residual, the coarse solution
    ``z_coarse`` made fully accurate by one Newton step, and the link end quantities of both,
    ``E_coarse`` and ``E_fine`` (l, 10)."""

    estimate: float
    fine: Problem
    z: np.ndarray
    residual: float
    z_coarse: np.ndarray
    E_coarse: np.ndarray
    E_fine: np.ndarray

    @classmethod
    def of(cls, out: tuple, fine: Problem) -> _Doubling | None:
        """From :func:`solver._shooting.step_doubling`'s outputs (None when the check failed)."""
        est, zf, res_f, Ec, Ef, zc = out
        return cls(float(est), fine, zf, float(res_f), zc, Ec, Ef) if math.isfinite(est) else None


def richardson_extrapolation(z_coarse: np.ndarray, z_fine: np.ndarray, E_coarse: np.ndarray, E_fine: np.ndarray,
                             order: int) -> tuple[np.ndarray, np.ndarray]:
    """Richardson extrapolation of a solution on h and h/2 of a method of ``order`` p:
    ``x = x_fine + (x_fine - x_coarse) / (2^p - 1)`` for the unknowns and the link end quantities.

    It removes the leading ``h^p`` error term.  Where the convergence is slower (order q <= p + 1)
    the answer is still no worse than ``x_fine``; the coarse error estimate bounds both."""
    a = 1.0 / (2.0**order - 1.0)
    return z_fine + a * (z_fine - z_coarse), E_fine + a * (E_fine - E_coarse)


def _strain_estimates(model: Model, prob: Problem, z: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Estimated tip effect of axial strain and of shear per link from an elastica solution:
    ``L max|N| / EA`` and ``L max|V| / (kappa G A)`` (scaled; 0 without the data), shapes (l,)."""
    axial, shear = np.zeros(len(model.links)), np.zeros(len(model.links))
    samples = prob.samples(z)
    for ln in model.links:
        if ln.rigid or (ln.shear_available <= 0 and ln.axial_available <= 0):
            continue
        smp = samples.link(ln.index)
        h, v, th = smp["h"], smp["v"], smp["sigma"]
        if ln.shear_available > 0:
            shear[ln.index] = ln.ell * float(np.max(np.abs(v * np.cos(th) - h * np.sin(th)))) / ln.shear_available
        if ln.axial_available > 0:
            axial[ln.index] = ln.ell * float(np.max(np.abs(h * np.cos(th) + v * np.sin(th)))) / ln.axial_available
    return axial, shear


_WARM_UP_SPEC = {"joints": [{"id": "A", "x": 0, "y": 0, "ground": "fixed"}, {"id": "B", "x": 1, "y": 0}],
                 "links": [{"id": "L", "start": "A", "end": "B", "EI": 1}], "loads": [{"joint": "B", "Fy": 0.5}]}


WARM_UP_STAGES = ("the load continuation and its error estimate", "the link fields",
                  "the Newton iteration of warm starts", "the separate step-doubling check")
_warm_lock = threading.Lock()
_warm_done = False
_marker_seen = False  # (once seen, a process need not look again)


def kernels_compiled() -> bool:
    """Whether numba's on-disk cache holds every kernel of these sources (a solve then only loads them)."""
    global _marker_seen
    if _warm_done or _marker_seen:
        return True
    marker = compiled_marker()
    _marker_seen = marker is not None and marker.exists()
    return _marker_seen


def warm_up(progress: Callable[[int, int, str], None] | None = None, *, load: bool = True) -> None:
    """Compile the numba kernels now, or load them from numba's on-disk cache.

    Every solve calls this (with ``load=False``) before its clock starts, so that a
    ``time_limit`` never counts compilation; servers call it at start-up to have every
    kernel loaded before the first request.  It reaches every compiled function that
    Python calls: the continuation with its estimate, the link fields, a warm start's
    Newton iteration and a separate step-doubling check (``tests/test_solve.py`` checks
    that each has compiled).

    Parameters
    ----------
    progress : callable, optional
        Called as ``progress(done, total, what)`` before each of the :data:`WARM_UP_STAGES`
        and once at the end (``done == total``).
    load : bool, optional
        False: return at once when the cache already holds every kernel (a first call
        then loads each kernel it needs, at a few ms per kernel, inside its clock), so that a
        one-shot ``cmech solve`` loads only what it uses.
    """
    global _warm_done
    if _warm_done or (not load and kernels_compiled()):
        return
    with _warm_lock:
        if _warm_done:
            return
        total = len(WARM_UP_STAGES)

        def stage(k: int) -> None:
            if progress is not None:
                progress(k, total, WARM_UP_STAGES[k] if k < total else "done")

        stage(0)
        model = build_model(load_spec(_WARM_UP_SPEC))
        first = _solve_model(model)
        stage(1)
        first.compute_link_fields()
        stage(2)
        _solve_model(model, warm=first._state)  # the Newton iteration called from Python
        run = _Runner(model, METHODS["gmsm"](), 1e-8, math.inf, None)
        prob = problem_for(model, first._state.disc)
        r = run.newton(prob, first._state.z, 1.0, 5)
        stage(3)
        _richardson(prob, r, run.load_unit)  # the step-doubling check outside the continuation
        stage(total)
        _warm_done = True
        marker = compiled_marker()
        if marker is not None:
            try:
                marker.touch()
            except OSError:
                pass  # (a read-only cache: every process checks again, and loads everything)


def solve_model(model: Model, *, warm: SolveState | None = None, loads: np.ndarray | None = None,
                method_name: str | None = None, tol: float | None = None) -> Result:
    """Solve a built model (see :func:`solve`); ``loads`` overrides the load values (scaled)."""
    warm_up(load=False)
    with small_system_threads(model.n_unknowns):
        return _solve_model(model, warm=warm, loads=loads, method_name=method_name, tol=tol)


def _solve_model(model: Model, *, warm: SolveState | None = None, loads: np.ndarray | None = None,
                 method_name: str | None = None, tol: float | None = None, started: float | None = None) -> Result:
    t0 = time.perf_counter() if started is None else started  # (solve(): the clock includes building the model)
    opts = model.spec.solver
    tol = opts.tol if tol is None else tol
    check_stability = opts.stability and not model.inverse
    stab: StabilityInfo | None = None  # of the continuation's state, when it is the answer's branch
    notes: list[str] = []  # of stable path-following
    method = METHODS[method_name or opts.method]()
    limit = opts.time_limit
    # the iterations stop a little before the limit, leaving the wrap-up (result, fields) inside it
    run = _Runner(model, method, tol, t0 + limit - min(WRAP_UP, 0.1 * limit) if limit else math.inf, loads)
    reasons = [ln.reason for ln in model.links]
    cont_tol = tol
    first_check: _Doubling | None = None  # the continuation's own step-doubling check
    auto_shear = opts.model == "auto" and not model.inverse and any(
        not ln.rigid and (ln.shear_available > 0 or ln.axial_available > 0) for ln in model.links)
    if warm is not None:
        disc = warm.disc
        reasons = list(warm.reasons) or reasons
        prob = problem_for(model, disc)
        r = run.newton(prob, warm.z, 1.0, run.max_iter)
        run.load_steps = 1
        if not r.converged and opts.continuation:
            rho = load_rates(model, loads)
            r, _ = run.continuation(prob, max(rho.tolist(), default=0.0), True)
    else:
        rho = load_rates(model, loads)
        rho_max = max(rho.tolist(), default=0.0)
        # a continuation of several load steps runs at CONTINUATION_TOL, a single step directly at tol
        cont_tol = tol if rho_max <= DIRECT_RATE or not opts.continuation else max(tol, CONTINUATION_TOL)
        disc = initial_discretization(model, method, cont_tol, rho)
        prob = problem_for(model, disc)
        # the estimate runs in the same call unless a later step changes the discretization
        fused = opts.steps is None and tol >= cont_tol and not auto_shear
        r, first_check = run.continuation(prob, rho_max, opts.continuation, estimate=fused)
        if (not r.converged and "singular" in r.message and auto_shear and not disc.strain
                and any(not ln.rigid and ln.axial_available > 0 for ln in model.links)):
            # the inextensible elastica is singular here (a straight link between supports: its axial force
            # is undetermined): auto models the axial strain wherever EA is known, and says so
            stretch = tuple(reissner_strain(ln, True, False) if not ln.rigid else (0.0, 0.0) for ln in model.links)
            disc = disc.with_strain(stretch)
            prob = problem_for(model, disc)
            first_check = None
            retry, _ = run.continuation(prob, rho_max, opts.continuation)
            if retry.converged or "singular" not in retry.message:
                r = retry
                for ln in model.links:
                    if any(stretch[ln.index]):
                        reasons[ln.index] = ("auto: the inextensible elastica is singular here (an axial force "
                                             f"the links do not determine): {reissner_name(stretch[ln.index])}")
        if check_stability:
            r = run.in_time(r, "the stability check")
        if r.converged and check_stability:
            stab = assess_stability(model, prob, r.z)
            if stab is not None and stab.negative_modes > 0 and opts.stable_path:
                # the continuation landed on an unstable equilibrium: re-trace the load on the stable path
                run.load_steps = 0  # (the steps of the stable re-trace count)
                retraced, path_notes = _on_stable_path(run, prob)
                notes = [f"the load continuation reached an unstable equilibrium ({stab.negative_modes} negative "
                         f"mode{'s' if stab.negative_modes != 1 else ''}): the load was re-traced on the stable "
                         f"path ({run.load_steps} load steps)"] + path_notes
                if retraced is not None:
                    r, first_check, stab = retraced, None, None  # (both belonged to the unstable state)
                else:
                    notes = notes + [f"the load continuation's unstable equilibrium is reported ({stab.negative_modes} "
                                     f"negative mode{'s' if stab.negative_modes != 1 else ''})"]
    estimate: float | None = None
    verified = disc
    if r.converged and warm is None:
        if tol < cont_tol:
            # the continuation ran at CONTINUATION_TOL: a-posteriori steps for tol from the converged state
            rho_post = load_rates(model, loads, r.z, prob)
            tab = disc.tableau
            want = tuple(max(s, _steps_for(rho_post[i] / disc.segments[i], tol, tab.order)) if opts.steps is None
                         else s for i, s in enumerate(disc.steps))
            want = _within_total(model, disc.with_steps(want)).steps
            r = run.in_time(r, "the integration with the steps for tol") if want != disc.steps else r
            if want != disc.steps and r.converged:
                disc = disc.with_steps(want)
                prob = problem_for(model, disc)
                r = run.newton(prob, r.z, 1.0, run.max_iter)
        if r.converged and auto_shear and disc.tableau.series:
            for ln in model.links:
                if not ln.rigid and (ln.shear_available > 0 or ln.axial_available > 0):
                    reasons[ln.index] = f"auto: integrator {disc.tableau.name} (power series) is elastica only"
        elif r.converged and auto_shear:
            axial, shear_est = _strain_estimates(model, prob, r.z)
            strain = list(disc.strain or [(0.0, 0.0)] * len(model.links))
            for ln in model.links:
                if ln.rigid or (ln.shear_available <= 0 and ln.axial_available <= 0):
                    continue
                on_a, on_s = axial[ln.index] > SHEAR_SWITCH * tol, shear_est[ln.index] > SHEAR_SWITCH * tol
                strain[ln.index] = reissner_strain(ln, on_a, on_s)
                parts = [f"{what} {est:.2g} L_ref" for what, est, have in (
                    ("axial strain", axial[ln.index], ln.axial_available > 0),
                    ("shear", shear_est[ln.index], ln.shear_available > 0)) if have]
                reasons[ln.index] = (f"auto: estimated effect of {' and '.join(parts)} against tol {tol:.0e}: "
                                     f"{reissner_name(strain[ln.index])}")
            if any(any(c) for c in strain) and tuple(strain) != disc.strain:
                r = run.in_time(r, "the solve with axial strain / shear")
            if any(any(c) for c in strain) and tuple(strain) != disc.strain and r.converged:
                disc = disc.with_strain(tuple(strain))
                prob = problem_for(model, disc)
                r = run.newton(prob, r.z, 1.0, run.max_iter)
                stab = None  # (the elastica's test does not hold for the new model)
                if check_stability and opts.stable_path:
                    r = run.in_time(r, "the stability check")
                if r.converged and check_stability and opts.stable_path:
                    stab = assess_stability(model, prob, r.z)
                    if stab is not None and stab.negative_modes > 0:
                        # shear or axial strain lower the critical load (Haringx): the stable path again
                        retraced, path_notes = _on_stable_path(run, prob)
                        notes = notes + ["with axial strain / shear on, the equilibrium was unstable: the load "
                                         "was re-traced on the stable path"] + path_notes
                        if retraced is not None:
                            r, first_check, stab = retraced, None, None
    E_answer: np.ndarray | None = None  # with z_answer: the extrapolated answer
    z_answer = r.z
    if r.converged and opts.steps is None and warm is None:
        for attempt in range(MAX_REFINEMENTS + 1):
            if not (attempt == 0 and first_check is not None):
                r = run.in_time(r, "the error estimate", DOUBLING_AHEAD)
                if not r.converged:
                    estimate = None
                    break
            dbl = first_check if attempt == 0 and first_check is not None else _richardson(prob, r, run.load_unit)
            first_check = None
            if dbl is None:
                estimate = math.inf  # (build_result: no estimate, not converged)
                if r.jac is not None:
                    r.message = _singular_reason(model, prob, r.jac) or r.message
                break
            estimate = dbl.estimate
            verified = disc
            if estimate <= tol:
                # answer with the Richardson extrapolation of the coarse and the step-doubled solution
                # (one Newton step away, its residual checked); the estimate, the coarse solution's
                # error, bounds the error of both
                ok, z_fine, E_fine = True, dbl.z, dbl.E_fine
                if not dbl.residual <= _residual_tol(tol):
                    r_f = run.newton(dbl.fine, dbl.z, 1.0, run.max_iter)
                    ok, z_fine = r_f.converged, r_f.z
                    dbl.residual = r_f.residual
                    E_fine = dbl.fine.end_quantities(z_fine, dbl.fine.end_states(z_fine))
                if ok:
                    z_answer, E_answer = richardson_extrapolation(dbl.z_coarse, z_fine, dbl.E_coarse, E_fine,
                                                                  disc.tableau.order)
                    r = IterationResult(z_fine, True, r.iterations, dbl.residual, r.message, r.full_steps)
                    prob, disc = dbl.fine, dbl.fine.disc
                break
            finer = _within_total(model, _capped(disc.refined(1.2 * (estimate / tol) ** (1.0 / disc.tableau.order))))
            if attempt == MAX_REFINEMENTS or finer.steps == disc.steps:
                break  # out of refinements, or at the step cap: the result says that the estimate exceeds tol
            r = run.in_time(r, "the refined integration for tol")
            if not r.converged:
                estimate = None
                break
            disc = finer
            prob = problem_for(model, disc)
            r = run.newton(prob, dbl.z, 1.0, run.max_iter)
            if not r.converged:
                estimate = None  # the estimate belonged to the coarser grid's solution
                break
    elif r.converged and warm is None:
        r = run.in_time(r, "the error estimate", DOUBLING_AHEAD)
    if r.converged and warm is None and opts.steps is not None:
        # prescribed steps: no refinement, but the answer still carries its error estimate
        dbl = first_check if first_check is not None else _richardson(prob, r, run.load_unit)
        estimate = dbl.estimate if dbl is not None else _halving_estimate(model, prob, r, run.load_unit)
    if not r.converged and "singular" in r.message and r.jac is not None:
        r.message += _free_motion(model, prob, r.jac)
    if E_answer is None:
        z_answer = r.z
    if r.converged and check_stability and (stab is None or warm is not None):
        r = run.in_time(r, "the stability check")
    if r.converged and check_stability and (stab is None or warm is not None):
        stab = assess_stability(model, prob, z_answer)
    message = r.message
    if notes:
        message = f"{message}; {'; '.join(notes)}"
    if r.converged and check_stability and not model.conservative:
        message += ("; stability not assessed: follower loads are not conservative (no potential energy), and "
                    "their instability (divergence or flutter) needs a dynamic analysis (\"analysis\": \"dynamic\", "
                    "which runs follower forces and pressures)")
    if r.converged and stab is not None and not stab.stable:
        low = (f", lowest eigenvalue {stab.lowest * model.F_ref / model.units.force:.4g} {model.spec.units.force}"
               if math.isfinite(stab.lowest) else "")
        message += (f"; the equilibrium is {'critical (neutral)' if stab.critical else 'unstable'}: "
                    f"{stab.negative_modes} negative mode{'s' if stab.negative_modes != 1 else ''} of the reduced "
                    f"Hessian{low}")
    result = build_result(model, prob, z_answer, r.converged, message, r.residual, reasons,
                          time.perf_counter() - t0, method.name, tol, estimate, run.iterations, run.load_steps,
                          loads, E_answer, stab)
    # later warm starts (sweeps, live edits) use the coarser discretization that met tol
    result._state = SolveState(r.z, verified if estimate is not None and estimate <= tol else disc, reasons)
    return result


_MODELS: OrderedDict[str | bytes, Model] = OrderedDict()
_LOAD_FIELDS = ("Fx", "Fy", "M", "dx", "dy", "rotation")
_MODELS_LOCK = threading.Lock()
_LOADS = TypeAdapter(list[Load])


def cached_model(spec_in: Spec | dict | str) -> tuple[Model, np.ndarray]:
    """The GCM model of a spec, reusing the tables (and their shooting problems) of
    an earlier spec that differs only in load values; returns ``(model, loads)``
    with this spec's scaled load values.

    A dict spec is keyed by its own data with the load values left out (:func:`_raw_key`):
    the same data validated before, so only its loads are validated again.  Other inputs are
    validated first and keyed by the validated spec."""
    raw = _raw_key(spec_in) if isinstance(spec_in, dict) else None
    if raw is not None and isinstance(spec_in, dict):
        with _MODELS_LOCK:
            model = _MODELS.get(raw)
            if model is not None:
                _MODELS.move_to_end(raw)
        if model is not None:
            try:
                given = _LOADS.validate_python(spec_in.get("loads", []))
            except ValidationError:
                given = None  # let the full validation name the field
            if given is not None and any(ld.functions for ld in given):
                given = None  # (values in time: the spec's own checks say where they belong)
            if given is not None:
                return model, _load_values(model, given)
    spec = load_spec(spec_in)
    # the structure: everything but the load values (which fields carry a load, and unknown loads, count)
    loads = [(ld.joint, [f for f in _LOAD_FIELDS if getattr(ld, f) is not None], ld.unknown, ld.follower)
             for ld in spec.loads]
    key: str | bytes = raw or spec.model_dump_json(exclude={"loads"}) + json.dumps(loads)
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
    return model, _load_values(model, spec.loads)


def _raw_key(data: dict) -> bytes | None:
    """The pickle of a dict spec with each load value replaced by whether it is given (None when
    it does not pickle).  Equal bytes mean equal data, so equal validation; equal data may still
    pickle differently (a cache miss, never a wrong hit)."""
    loads = data.get("loads", [])
    if type(loads) is not list or not all(type(ld) is dict for ld in loads):
        return None
    shape = [{k: (v is not None) if k in _LOAD_FIELDS else v for k, v in ld.items()} for ld in loads]
    try:
        return pickle.dumps({**data, "loads": shape}, protocol=5)
    except Exception:  # noqa: BLE001 - anything that does not pickle is validated the long way
        return None


def _load_values(model: Model, loads: list[Load]) -> np.ndarray:
    """The scaled load values (slots of ``model``) of validated ``loads`` with the model's load structure."""
    values = model.load_values.copy()
    for k, slot in enumerate(model.slots):
        if slot.load_index >= 0:
            values[k] = getattr(loads[slot.load_index], slot.field) * slot.scale
    check_load_values(model.links, model.slots, values)
    return values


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
    warm_up(load=False)
    t0 = time.perf_counter()
    model, loads = cached_model(spec)
    if model.spec.analysis == "dynamic":
        raise SpecError([("analysis", '"analysis": "dynamic" runs in time: solver.dynamics.simulate(spec), or '
                          "cmech simulate spec.json")])
    with small_system_threads(model.n_unknowns):
        result = _solve_model(model, warm=warm, loads=loads, started=t0)
    result.time = time.perf_counter() - t0
    return result
