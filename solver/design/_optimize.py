"""``optimize``: a design block through scipy's SLSQP (or trust-constr) with exact-Jacobian sensitivities.

Each optimizer evaluation is a design point (:meth:`DesignProblem.solve`, a full solve) with its
gradient (:meth:`DesignProblem.gradient`); points are cached by their values, so the objective,
the constraints and their gradients at one point cost one solve and one gradient.  The optimizer
works on ``x / scale`` (O(1) variables), the objective divided by its magnitude at the start and
each constraint by its bound's magnitude (tolerances then act relatively).

Non-convergence is a result: a solve that fails at a trial point, the time limit, or the
optimizer's own stop end the run with the best feasible point so far and say why.
"""

from __future__ import annotations

import math
import time
from collections.abc import Callable
from dataclasses import dataclass, field
from typing import Any

import numpy as np

from .._result import Result
from .._solve import warm_up
from .._spec import SpecError
from .._spec_design import Design
from ._sensitivity import DesignPoint, DesignProblem

__all__ = ["optimize", "DesignResult", "Iteration", "FEASIBILITY"]

FEASIBILITY = 1e-6  # a constraint counts as met within this (relative to its bound's magnitude, or absolute near 0)


class _Stop(Exception):
    """Ends the optimizer's run from inside an evaluation (the reason is the message)."""


@dataclass
class Iteration:
    """One optimizer iteration: the objective and the largest constraint violation at its point."""

    iteration: int
    objective: float
    violation: float
    x: list[float]
    solves: int
    time: float

    def to_dict(self) -> dict[str, Any]:
        return dict(self.__dict__)


@dataclass
class DesignResult:
    """The outcome of :func:`optimize`.

    Attributes
    ----------
    status : {"converged", "failed"}
        "converged": the optimizer met its tolerance at a feasible point.
    message : str
    variables : list of dict
        Per variable: ``path``, ``start``, ``value``, ``min``, ``max``, ``at_bound``.
    objective : dict
        ``quantity``, ``sense``, ``start``, ``value``.
    constraints : list of dict
        ``quantity``, ``min`` / ``max`` / ``equal``, ``start``, ``value``, ``satisfied``.
    history : list of Iteration
    spec : dict
        The spec with the optimum's values set.
    start, optimum : Result
        The solves at the start and at the optimum (their shapes overlay in the editor).
    """

    status: str
    message: str
    variables: list[dict[str, Any]]
    objective: dict[str, Any]
    constraints: list[dict[str, Any]]
    history: list[Iteration]
    iterations: int
    solves: int
    gradients: int
    time: float
    spec: dict
    start: Result | None = None
    optimum: Result | None = None
    starts: list[dict[str, Any]] = field(default_factory=list)

    @property
    def converged(self) -> bool:
        return self.status == "converged"

    def to_dict(self, results: bool = False) -> dict[str, Any]:
        out = {k: getattr(self, k) for k in ("status", "message", "variables", "objective", "constraints",
                                             "iterations", "solves", "gradients", "time", "starts", "spec")}
        out["history"] = [h.to_dict() for h in self.history]
        if results:
            out["start"] = self.start.model_dump(mode="json") if self.start is not None else None
            out["optimum"] = self.optimum.model_dump(mode="json") if self.optimum is not None else None
        return out

    def summary(self) -> str:
        obj = self.objective
        lines = [f"{self.status}: {self.message}",
                 f"  {obj['sense']} {obj['quantity']}: {obj['start']:.8g} -> {obj['value']:.8g} "
                 f"({self.iterations} iterations, {self.solves} solves, {self.gradients} gradients, {self.time:.2f} s)"]
        for v in self.variables:
            lines.append(f"  {v['path']}: {v['start']:.8g} -> {v['value']:.8g}" + ("  (at a bound)" if v["at_bound"]
                                                                                    else ""))
        for c in self.constraints:
            rng = (f"= {c['equal']:g}" if c["equal"] is not None else
                   " ".join(s for s in (f">= {c['min']:g}" if c["min"] is not None else "",
                                        f"<= {c['max']:g}" if c["max"] is not None else "") if s))
            lines.append(f"  {c['quantity']} {rng}: {c['value']:.8g} ({'met' if c['satisfied'] else 'VIOLATED'})")
        return "\n".join(lines)


class _Run:
    """One optimizer run's evaluations, cached per point, with the clock and the progress."""

    def __init__(self, dp: DesignProblem, deadline: float, progress: Callable[[Iteration], None] | None) -> None:
        self.dp, self.deadline, self.progress = dp, deadline, progress
        self.cache: dict[bytes, tuple[DesignPoint, dict[str, np.ndarray] | None]] = {}
        self.history: list[Iteration] = []
        self.best: DesignPoint | None = None
        self.t0 = time.perf_counter()
        self.f_scale = 1.0
        self.c_scale: list[float] = [max(abs(b), 1e-12) if b else 1.0 for b in (
            c.equal if c.equal is not None else (c.max if c.max is not None else c.min) for c in dp.design.constraints)]
        self.sign = -1.0 if dp.design.objective.sense == "max" else 1.0

    def point(self, y: np.ndarray, gradient: bool) -> tuple[DesignPoint, dict[str, np.ndarray] | None]:
        x = np.clip(y * self.dp.scale, self.dp.lower, self.dp.upper)
        key = x.tobytes()
        hit = self.cache.get(key)
        if hit is not None and (hit[1] is not None or not gradient):
            return hit
        if time.perf_counter() > self.deadline:
            raise _Stop("time limit reached")
        pt = hit[0] if hit is not None else self.dp.solve(x)
        if not pt.converged:
            raise _Stop(f"the solve failed at {self._where(x)}: {pt.result.message}")
        grads = None
        if gradient:
            try:
                grads = self.dp.gradient(pt)
            except np.linalg.LinAlgError as exc:
                raise _Stop(f"no sensitivity at {self._where(x)} ({exc}): the equilibrium is critical there") from None
        if len(self.cache) > 500:
            self.cache.clear()
        self.cache[key] = (pt, grads)
        if self.violation(pt) <= FEASIBILITY and (self.best is None or self.sign * pt.values[self.name] <
                                                  self.sign * self.best.values[self.name]):
            self.best = pt
        return pt, grads

    @property
    def name(self) -> str:
        return self.dp.design.objective.quantity

    def _where(self, x: np.ndarray) -> str:
        return ", ".join(f"{p.text} = {v:.8g}" for p, v in zip(self.dp.paths, x.tolist(), strict=True))

    def violation(self, pt: DesignPoint) -> float:
        worst = 0.0
        for c, s in zip(self.dp.design.constraints, self.c_scale, strict=True):
            v = pt.values[c.quantity]
            if c.equal is not None:
                worst = max(worst, abs(v - c.equal) / s)
            if c.min is not None:
                worst = max(worst, (c.min - v) / s)
            if c.max is not None:
                worst = max(worst, (v - c.max) / s)
        return worst

    # the optimizer's functions of y = x / scale
    def f(self, y: np.ndarray) -> tuple[float, np.ndarray]:
        pt, g = self.point(y, True)
        assert g is not None
        return (self.sign * pt.values[self.name] / self.f_scale,
                self.sign * g[self.name] * self.dp.scale / self.f_scale)

    def constraint_funs(self) -> list[dict[str, Any]]:
        """scipy constraint dicts (SLSQP form: ``fun >= 0`` for "ineq", ``== 0`` for "eq")."""
        out: list[dict[str, Any]] = []
        for c, s in zip(self.dp.design.constraints, self.c_scale, strict=True):
            for kind, bound, sgn in (("eq", c.equal, 1.0), ("ineq", c.min, 1.0), ("ineq", c.max, -1.0)):
                if bound is None:
                    continue
                q = c.quantity

                def fun(y: np.ndarray, q: str = q, bound: float = bound, sgn: float = sgn, s: float = s) -> float:
                    return sgn * (self.point(y, False)[0].values[q] - bound) / s

                def jac(y: np.ndarray, q: str = q, sgn: float = sgn, s: float = s) -> np.ndarray:
                    g = self.point(y, True)[1]
                    assert g is not None
                    return sgn * g[q] * self.dp.scale / s

                out.append({"type": kind, "fun": fun, "jac": jac})
        return out

    def callback(self, y: np.ndarray) -> None:
        pt, _ = self.point(y, False)
        it = Iteration(len(self.history) + 1, pt.values[self.name], self.violation(pt),
                       pt.x.tolist(), self.dp.solves, time.perf_counter() - self.t0)
        self.history.append(it)
        if self.progress is not None:
            self.progress(it)


def _minimize(run: _Run, y0: np.ndarray) -> tuple[bool, str, np.ndarray, int]:
    """One optimizer run from ``y0``; returns ``(success, message, y, iterations)``."""
    from scipy.optimize import Bounds, NonlinearConstraint, minimize

    dp = run.dp
    design = dp.design
    lb, ub = dp.lower / dp.scale, dp.upper / dp.scale
    cons = run.constraint_funs()
    try:
        if design.method == "SLSQP":
            res = minimize(run.f, y0, jac=True, method="SLSQP", bounds=Bounds(lb, ub), constraints=cons,
                           callback=run.callback, options={"maxiter": design.max_iterations, "ftol": design.tol})
        else:
            nl = [NonlinearConstraint(c["fun"], 0.0, 0.0 if c["type"] == "eq" else np.inf, jac=lambda y, c=c:
                                      np.atleast_2d(c["jac"](y))) for c in cons]

            def cb(intermediate_result: Any) -> None:
                run.callback(np.asarray(intermediate_result.x))

            res = minimize(run.f, y0, jac=True, method="trust-constr", bounds=Bounds(lb, ub), constraints=nl,
                           callback=cb, options={"maxiter": design.max_iterations, "gtol": design.tol,
                                                 "xtol": design.tol})
    except _Stop as exc:
        best = run.best
        y = best.x / dp.scale if best is not None else y0
        return False, str(exc), y, len(run.history)
    return bool(res.success), str(res.message), np.asarray(res.x, dtype=float), int(getattr(res, "nit", 0))


def optimize(spec: Any, *, design: Design | dict | None = None,
             progress: Callable[[Iteration], None] | None = None) -> DesignResult:
    """Optimize a mechanism's design block (thesis Section 5.6).

    Parameters
    ----------
    spec : Spec, dict, JSON text or path
        A static spec with a ``design`` block (see :class:`solver._spec_design.Design`).
    design : Design or dict, optional
        Overrides the spec's design block.
    progress : callable(Iteration), optional
        Called after every optimizer iteration.

    Returns
    -------
    DesignResult

    Raises
    ------
    SpecError
        A bad spec or design block (each problem named by its field), or a start that does not solve.
    """
    warm_up(load=False)
    t0 = time.perf_counter()
    dp = DesignProblem(spec, design)
    d = dp.design
    deadline = t0 + d.time_limit if d.time_limit else math.inf
    run = _Run(dp, deadline, progress)
    first = dp.solve(dp.x0)
    if not first.converged:
        raise SpecError([("design", f"the start does not solve ({first.result.message}): the optimization needs a "
                          "solvable start")])
    run.f_scale = max(abs(first.values[run.name]), 1e-300)
    starts = [dp.x0 / dp.scale]
    rng = np.random.default_rng(d.seed)
    for _ in range(d.multistart):
        starts.append(rng.uniform(dp.lower, dp.upper) / dp.scale)
    outcomes: list[tuple[bool, str, np.ndarray, int]] = []
    summary = []
    for k, y0 in enumerate(starts):
        out = _minimize(run, y0)
        outcomes.append(out)
        pt = run.cache.get(np.clip(out[2] * dp.scale, dp.lower, dp.upper).tobytes())
        summary.append({"start": (y0 * dp.scale).tolist(), "success": out[0], "message": out[1],
                        "value": pt[0].values.get(run.name) if pt is not None else None, "index": k})
    # the answer: the best feasible converged run, else the best feasible point seen, else the first run's end
    best_k = None
    for k, (ok, _, y, _) in enumerate(outcomes):
        pt = run.cache.get(np.clip(y * dp.scale, dp.lower, dp.upper).tobytes())
        if ok and pt is not None and run.violation(pt[0]) <= FEASIBILITY and (
                best_k is None or run.sign * pt[0].values[run.name] < run.sign * summary[best_k]["value"]):
            best_k = k
    if best_k is not None:
        ok, message, y, _ = outcomes[best_k]
        x = np.clip(y * dp.scale, dp.lower, dp.upper)
        status = "converged"
        message = f"optimizer: {message}" + (f" (best of {len(starts)} starts)" if len(starts) > 1 else "")
    else:
        ok, message, y, _ = outcomes[0]
        x = run.best.x if run.best is not None else np.clip(y * dp.scale, dp.lower, dp.upper)
        status = "failed"
        message = (f"{message}; " if message else "") + ("the best feasible point seen is reported" if run.best
                                                          is not None else "no feasible point was found")
    final = dp.solve(x)
    if not final.converged:  # pragma: no cover - the point solved before
        final = first
    return _result(dp, run, status, message, first, final, summary, time.perf_counter() - t0)


def _result(dp: DesignProblem, run: _Run, status: str, message: str, first: DesignPoint, final: DesignPoint,
            starts: list[dict[str, Any]], elapsed: float) -> DesignResult:
    d = dp.design
    variables = []
    for k, v in enumerate(d.variables):
        val = float(final.x[k])
        span = v.max - v.min
        variables.append({"path": v.path, "start": float(dp.x0[k]), "value": val, "min": v.min, "max": v.max,
                          "at_bound": bool(min(val - v.min, v.max - val) <= 1e-9 * span)})
    cons = []
    for c, s in zip(d.constraints, run.c_scale, strict=True):
        val = final.values[c.quantity]
        ok = True
        if c.equal is not None:
            ok = abs(val - c.equal) <= FEASIBILITY * s
        if c.min is not None:
            ok = ok and val >= c.min - FEASIBILITY * s
        if c.max is not None:
            ok = ok and val <= c.max + FEASIBILITY * s
        cons.append({"quantity": c.quantity, "min": c.min, "max": c.max, "equal": c.equal,
                     "start": first.values[c.quantity], "value": val, "satisfied": bool(ok)})
    if status == "converged" and not all(c["satisfied"] for c in cons):  # pragma: no cover - checked above
        status, message = "failed", message + "; a constraint is violated at the end"
    obj = {"quantity": d.objective.quantity, "sense": d.objective.sense, "start": first.values[run.name],
           "value": final.values[run.name]}
    return DesignResult(status, message, variables, obj, cons, run.history, len(run.history), dp.solves,
                        dp.gradients, elapsed, dp.spec_at(final.x), first.result, final.result, starts)
