"""Design points and their sensitivities from the converged Jacobian.

At an equilibrium ``G(z, p) = 0`` of the shooting system (scaled unknowns ``z`` on the solve's
grid, design values ``p``), the unknowns move with the design as

    J dz/dp_j = -dG/dp_j,        J = dG/dz at the converged state        (one linear solve per variable)

and a result quantity ``q(z, p)`` as ``dq/dp_j = dq/dz dz/dp_j + dq/dp_j``.  ``dG/dp_j`` (the
residual's explicit dependence: a shape coefficient in the link flows, a coordinate in the
constraint table, EI in the flows) is a central difference of the residual *at the fixed
converged state*, and the quantity's total derivative is a central difference along the
tangent,

    dq/dp_j = [q(z + h dz/dp_j, p + h e_j) - q(z - h dz/dp_j, p - h e_j)] / (2 h),

so neither needs a solve: a design point costs one solve, and its gradient one factorization and
two residual and result evaluations per variable.  The models at ``p +- h e_j`` share the base
model's scales, so the scaled state means the same there.
"""

from __future__ import annotations

import copy
from dataclasses import dataclass, field

import numpy as np

from .._model import Model, build_model
from .._output import build_result
from .._result import Result
from .._shooting import Problem, problem_for, solve_linear
from .._solve import _solve_model
from .._spec import SpecError, load_spec
from .._spec_design import Design
from .._stability import assess_stability
from ..batch import CasePath, resolve_path, spec_data
from ._quantities import check_quantity, needs_stability, quantity

__all__ = ["DesignProblem", "DesignPoint", "STEP"]

STEP = 1e-5  # relative central-difference step of the explicit dependences (h = STEP * max(|p|, 1e-3 range))


@dataclass
class DesignPoint:
    """A solved design: values ``x`` (nv,) in spec units, its model and result, and the quantities."""

    x: np.ndarray
    model: Model
    result: Result
    values: dict[str, float] = field(default_factory=dict)

    @property
    def converged(self) -> bool:
        return self.result.converged


class DesignProblem:
    """The design block of a spec, resolved against its mechanism.

    Parameters
    ----------
    spec : Spec, dict, JSON text or path
        A static spec with a ``design`` block (or ``design`` given separately).
    design : Design or dict, optional
        Overrides the spec's design block.

    Raises
    ------
    SpecError
        No design, a variable path that is not a number of the spec, a start outside its bounds,
        an unknown quantity (each named by its field).
    """

    def __init__(self, spec: object, design: Design | dict | None = None) -> None:
        data = spec_data(spec)  # type: ignore[arg-type]
        if design is not None:
            data["design"] = design.model_dump(mode="json") if isinstance(design, Design) else copy.deepcopy(design)
        parsed = load_spec(data)
        if parsed.design is None:
            raise SpecError([("design", 'no "design" block: give variables, an objective and constraints')])
        if parsed.analysis == "dynamic":
            raise SpecError([("design", "a design optimization runs on static analyses")])
        self.data = data
        self.design = parsed.design
        self.paths: list[CasePath] = []
        for k, v in enumerate(self.design.variables):
            where = f"design.variables[{k}].path"
            p = resolve_path(data, v.path, where)
            self.paths.append(p)
        self.lower = np.array([v.min for v in self.design.variables], dtype=float)
        self.upper = np.array([v.max for v in self.design.variables], dtype=float)
        self.x0 = np.array([float(p.get(data)) for p in self.paths], dtype=float)
        for k, v in enumerate(self.design.variables):
            if not v.min <= self.x0[k] <= v.max:
                raise SpecError([(f"design.variables[{k}]", f"the spec's value {self.x0[k]:.6g} at {v.path} is outside "
                                  f"[{v.min:g}, {v.max:g}]: the optimization starts there")])
        self.scale = np.array([v.scale or (v.max - v.min) for v in self.design.variables], dtype=float)
        self.base = build_model(parsed)
        self.scales = (self.base.L_ref, self.base.EI_ref)
        self.names = [self.design.objective.quantity] + [c.quantity for c in self.design.constraints]
        for name, where in zip(self.names, ["design.objective.quantity"] + [
                f"design.constraints[{k}].quantity" for k in range(len(self.design.constraints))], strict=True):
            check_quantity(self.base, name, where)
        self.stability = any(needs_stability(n) for n in self.names)
        self.solves = 0
        self.gradients = 0

    # ------------------------------------------------------------------ points
    def spec_at(self, x: np.ndarray) -> dict:
        """The spec data with the design values ``x`` (nv,) set."""
        data = copy.deepcopy(self.data)
        for p, v in zip(self.paths, x.tolist(), strict=True):
            p.set(data, float(v))
        return data

    def model_at(self, x: np.ndarray) -> Model:
        return build_model(self.spec_at(x), scales=self.scales)

    def solve(self, x: np.ndarray) -> DesignPoint:
        """Solve the design ``x`` (a full solve from zero load: the same loading path at every point)."""
        model = self.model_at(x)
        result = _solve_model(model)
        self.solves += 1
        point = DesignPoint(np.array(x, dtype=float), model, result)
        if result.converged:
            point.values = {n: quantity(model, result, n) for n in self.names}
        return point

    # ------------------------------------------------------------- gradients
    def _result_at(self, model: Model, prob: Problem, z: np.ndarray) -> Result:
        stab = assess_stability(model, prob, z) if self.stability else None
        return build_result(model, prob, z, True, "", 0.0, [ln.reason for ln in model.links], 0.0, "gmsm",
                            model.spec.solver.tol, None, 0, 0, model.load_values, None, stab)

    def gradient(self, point: DesignPoint) -> dict[str, np.ndarray]:
        """``d quantity / d x`` (nv,) of every objective and constraint quantity at a converged ``point``.

        Raises
        ------
        numpy.linalg.LinAlgError
            When the converged Jacobian is singular (a critical point: no sensitivity)."""
        state = point.result._state
        model = point.model
        prob = problem_for(model, state.disc)
        z = state.z
        G, J, ok = prob.residual_jacobian(z, 1.0, model.load_values)
        if J is None or not ok:
            raise np.linalg.LinAlgError("no Jacobian at the design point")
        nv = len(self.paths)
        grads = {n: np.zeros(nv) for n in self.names}
        for j in range(nv):
            h = STEP * max(abs(point.x[j]), 1e-3 * (self.upper[j] - self.lower[j]))
            ends: list[tuple[float, Model | None]] = []
            for sgn in (1.0, -1.0):
                xs = point.x.copy()
                xs[j] += sgn * h
                try:
                    ends.append((sgn, self.model_at(xs)))
                except SpecError:
                    ends.append((sgn, None))  # (beyond what the spec allows: one-sided)
            good = [(sgn, m) for sgn, m in ends if m is not None]
            if not good:
                raise SpecError([(f"design.variables[{j}]", f"the spec is invalid on both sides of "
                                  f"{self.paths[j].text} = {point.x[j]:.6g}: no sensitivity")])
            sides = {}
            for sgn, m in good:
                pm = problem_for(m, state.disc)
                sides[sgn] = (m, pm, pm.residual_jacobian(z, 1.0, m.load_values, jacobian=False)[0])
            if len(sides) == 2:
                dG = (sides[1.0][2] - sides[-1.0][2]) / (2 * h)
            else:
                sgn = next(iter(sides))
                dG = sgn * (sides[sgn][2] - G) / h
            dz = -solve_linear(J, dG)
            vals = {}
            for sgn, (m, pm, _) in sides.items():
                res = self._result_at(m, pm, z + sgn * h * dz)
                vals[sgn] = {n: quantity(m, res, n) for n in self.names}
            if len(vals) == 2:
                for n in self.names:
                    grads[n][j] = (vals[1.0][n] - vals[-1.0][n]) / (2 * h)
            else:
                sgn = next(iter(vals))
                here = self._result_at(model, prob, z)
                for n in self.names:
                    grads[n][j] = sgn * (vals[sgn][n] - quantity(model, here, n)) / h
        self.gradients += 1
        for n, g in grads.items():
            if not np.all(np.isfinite(g)):
                raise np.linalg.LinAlgError(f"the gradient of {n} is not finite")
        return grads

