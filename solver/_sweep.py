"""Load sweeps: one load value stepped through a range with warm starts."""

from __future__ import annotations

import time
from collections.abc import Callable, Iterator
from dataclasses import dataclass, field

import numpy as np

from ._methods import METHODS
from ._model import Model, build_model
from ._result import Result
from ._solve import (
    SolveState,
    corrector_gap,
    initial_discretization,
    load_rates,
    problem_for,
    solve_model,
)
from ._spec import Load, Spec, SpecError, load_spec
from ._threads import small_system_threads

__all__ = ["sweep", "plan_sweep", "iter_sweep", "sweep_table", "SweepPlan", "SweepResult", "CriticalFrame",
           "SWEEP_FIELDS"]

SWEEP_FIELDS = ("Fx", "Fy", "M", "dx", "dy", "rotation")
MAX_SWEEP_STEPS = 5000


@dataclass
class CriticalFrame:
    """A critical point located on an arc-length path: a limit point (the load turns) or a
    bifurcation (a stability change without a turn), between frames ``after_frame - 1`` and
    ``after_frame``, with its swept load ``value`` (spec units) and the equilibrium there."""

    kind: str
    value: float
    after_frame: int
    result: Result

    def to_dict(self) -> dict:
        return {"kind": self.kind, "value": self.value, "after_frame": self.after_frame,
                "joints": {j.id: {"x": j.x, "y": j.y, "dx": j.dx, "dy": j.dy, "rotation": j.rotation}
                           for j in self.result.joints},
                "stability": None if self.result.stability is None else self.result.stability.model_dump()}


@dataclass
class SweepResult:
    """Frames of a sweep and a table of joint displacements and reactions per step.

    Attributes
    ----------
    values : ndarray, shape (steps,)
        The swept load value of every frame (spec units).
    frames : list of Result
    turning_points : list of int
        Arc-length sweeps: frames just past a limit point (the load value turns back there).
    critical_points : list of CriticalFrame
        Arc-length sweeps: the limit and bifurcation points located on the path.
    """

    joint: str
    load_field: str
    values: np.ndarray
    frames: list[Result]
    elapsed: float
    columns: list[str] = field(default_factory=list)
    table: np.ndarray = field(default_factory=lambda: np.zeros((0, 0)))
    turning_points: list[int] = field(default_factory=list)
    message: str = ""
    critical_points: list[CriticalFrame] = field(default_factory=list)

    @property
    def converged(self) -> bool:
        return all(f.converged for f in self.frames)

    def column(self, name: str) -> np.ndarray:
        return self.table[:, self.columns.index(name)]

    def stiffness(self, column: str) -> np.ndarray:
        """``d(value) / d(column)`` along the sweep (e.g. N/m for a force against ``J4.dy``)."""
        return np.gradient(self.values, self.column(column))

    def to_csv(self) -> str:
        head = ",".join(["step", f"{self.joint}.{self.load_field}", "status", "stable", *self.columns])
        lines = [head]
        for k, (val, fr) in enumerate(zip(self.values, self.frames, strict=True)):
            stable = "" if fr.stability is None else str(fr.stability.stable).lower()
            cells = [str(k), f"{val:.12g}", fr.status, stable] + [f"{x:.12g}" for x in self.table[k]]
            lines.append(",".join(cells))
        return "\n".join(lines) + "\n"

    def to_dict(self) -> dict:
        return {
            "joint": self.joint, "field": self.load_field, "values": self.values.tolist(), "time": self.elapsed,
            "columns": self.columns, "table": self.table.tolist(),
            "status": [f.status for f in self.frames], "messages": [f.message for f in self.frames],
            "stable": [None if f.stability is None else f.stability.stable for f in self.frames],
            "negative_modes": [None if f.stability is None else f.stability.negative_modes for f in self.frames],
            "turning_points": self.turning_points, "message": self.message,
            "critical_points": [c.to_dict() for c in self.critical_points],
        }


def _with_load(spec: Spec, load: int | None, joint: str | None, fieldname: str, value: float
               ) -> tuple[Spec, str, int]:
    """The spec with the swept value set; the joint and the index of the swept load entry."""
    loads = [ld.model_copy() for ld in spec.loads]
    if load is not None:
        if not 0 <= load < len(loads):
            raise SpecError([("load", f"load index {load} is out of range: the spec has {len(loads)} loads")])
        joint = loads[load].joint
        loads[load] = loads[load].model_copy(update={fieldname: value})
    else:
        if joint is None:
            raise SpecError([("joint", "give the load index or the joint whose load is swept")])
        at = [k for k, ld in enumerate(loads) if ld.joint == joint]
        have = [k for k in at if getattr(loads[k], fieldname) is not None]  # the entry that gives the field
        if have or at:
            load = (have or at)[0]
            loads[load] = loads[load].model_copy(update={fieldname: value})
        else:
            loads.append(Load.model_validate({"joint": joint, fieldname: value}))
            load = len(loads) - 1
    data = spec.model_dump()
    data["loads"] = [ld.model_dump(exclude_none=True) for ld in loads]
    return load_spec(data), joint, load


def _row(fr: Result, columns: list[str]) -> list[float]:
    out = []
    reactions = {r.joint: r for r in fr.reactions}
    for col in columns:
        ident, qty = col.split(".")
        if qty in ("Rx", "Ry", "RM"):
            r = reactions[ident]
            out.append({"Rx": r.Fx, "Ry": r.Fy, "RM": r.M}[qty])
        else:
            out.append(getattr(fr.joint(ident), qty))
    return out


@dataclass
class SweepPlan:
    """A prepared sweep: the model fitted to the largest load and the values to visit."""

    spec: Spec
    joint: str
    load_field: str
    values: np.ndarray
    model: Model
    slot: int
    state: SolveState


def plan_sweep(spec_in: Spec | dict | str, *, field: str, stop: float, steps: int, start: float = 0.0,
               load: int | None = None, joint: str | None = None) -> SweepPlan:
    """Validate a sweep and fit its discretization to the largest load (one cold solve)."""
    if field not in SWEEP_FIELDS:
        raise SpecError([("field", f"sweep field must be one of {', '.join(SWEEP_FIELDS)}")])
    if not 2 <= steps <= MAX_SWEEP_STEPS:
        raise SpecError([("steps", f"steps must be between 2 and {MAX_SWEEP_STEPS}")])
    if not (np.isfinite(start) and np.isfinite(stop)):
        raise SpecError([("stop", "sweep range must be finite numbers")])
    spec = load_spec(spec_in)
    if load is None and joint is None:
        load = 0
    values = np.linspace(start, stop, steps)
    big = float(values[np.argmax(np.abs(values))])
    spec_big, jid, index = _with_load(spec, load, joint, field, big)
    model = build_model(spec_big)
    k = model.slot_index(jid, field, index)
    ref = solve_model(model)
    state: SolveState = ref._state
    if not ref.converged:
        # no equilibrium at the largest load on this branch (e.g. past a limit point):
        # size the discretization a priori for the spec's tol instead
        method = METHODS[model.spec.solver.method]()
        disc = initial_discretization(model, method, model.spec.solver.tol, load_rates(model, None))
        state = SolveState(problem_for(model, disc).initial_guess(), disc, state.reasons)
    return SweepPlan(spec, jid, field, values, model, k, state)


def iter_sweep(plan: SweepPlan) -> Iterator[Result]:
    """Solve the frames of a planned sweep one by one, each warm-started from the
    last converged frame; a frame that turns unstable after stable ones is solved
    again cold, which follows the stable path (branch switching at bifurcations)."""
    z_prev = problem_for(plan.model, plan.state.disc).initial_guess()
    disc_prev = plan.state.disc  # of z_prev (a cold re-solve may pick another discretization)
    history: list[tuple[float, np.ndarray]] = []  # the last two converged frames: secant predictor
    stable_before = True
    for val in plan.values:
        loads = plan.model.load_values.copy()
        loads[plan.slot] = val * plan.model.slots[plan.slot].scale
        fr = None
        if len(history) == 2 and history[1][0] != history[0][0]:
            (v0, z0), (v1, z1) = history
            z_pred = z1 + (z1 - z0) * ((val - v1) / (v1 - v0))
            fr = solve_model(plan.model, warm=SolveState(z_pred, disc_prev, plan.state.reasons), loads=loads)
            if fr.converged:
                # the continuation's branch guard: the corrector must not travel further than the predictor
                jump, limit = corrector_gap(problem_for(plan.model, disc_prev), z1, z_pred, fr._state.z)
                if jump > limit:
                    fr = None
        if fr is None or not fr.converged:  # no predictor yet, or it overshot: from the last frame
            fr = solve_model(plan.model, warm=SolveState(z_prev, disc_prev, plan.state.reasons), loads=loads)
        if fr.converged and fr.stability is not None and not fr.stability.stable and stable_before:
            # the warm start followed a branch that lost stability (past a bifurcation): a cold solve
            # traces this load on the stable path from the unloaded state and switches branches
            cold = solve_model(plan.model, loads=loads)
            if cold.converged and cold.stability is not None and cold.stability.stable:
                fr = cold
                history = []  # the predictor's secant belonged to the old branch
        if fr.converged and fr.stability is not None:
            stable_before = fr.stability.stable
        if fr.converged:
            if fr._state.disc != disc_prev:
                history = []  # (a secant across two discretizations mixes unknown layouts)
            z_prev, disc_prev = fr._state.z, fr._state.disc
            history = (history + [(float(val), z_prev)])[-2:]
        yield fr


def sweep_table(spec: Spec, frames: list[Result]) -> tuple[list[str], np.ndarray]:
    """Columns (joint dx, dy, rotation; reactions) and their values per frame."""
    columns = []
    for j in spec.joints:
        columns += [f"{j.id}.dx", f"{j.id}.dy", f"{j.id}.rotation"]
    for rj in [r.joint for r in frames[0].reactions]:
        columns += [f"{rj}.Rx", f"{rj}.Ry", f"{rj}.RM"]
    return columns, np.array([_row(fr, columns) for fr in frames])


def sweep(spec_in: Spec | dict | str, *, field: str, stop: float, steps: int, start: float = 0.0,
          load: int | None = None, joint: str | None = None,
          progress: Callable[[int, int], None] | None = None) -> SweepResult:
    """Step one load value from ``start`` to ``stop`` in ``steps`` frames.

    Parameters
    ----------
    spec_in : spec
    field : {"Fx", "Fy", "M", "dx", "dy", "rotation"}
    stop, start : float
        Range of the value (spec units).
    steps : int
        Number of frames (>= 2).
    load : int, optional
        Index into ``spec.loads`` of the load to change (default: the first), or
    joint : str, optional
        The joint whose load is swept (a new load is added if it has none).
    progress : callable, optional
        Called as ``progress(done, total)``.

    Returns
    -------
    SweepResult
        Frames are results; a frame that fails is kept with its status and the
        sweep goes on from the last converged frame.
    """
    t0 = time.perf_counter()
    plan = plan_sweep(spec_in, field=field, stop=stop, steps=steps, start=start, load=load, joint=joint)
    frames: list[Result] = []
    with small_system_threads(plan.model.n_unknowns):
        for i, fr in enumerate(iter_sweep(plan)):
            frames.append(fr)
            if progress is not None:
                progress(i + 1, steps)
    columns, table = sweep_table(plan.spec, frames)
    return SweepResult(plan.joint, field, plan.values, frames, time.perf_counter() - t0, columns, table)
