"""``solve_batch``: one structure, many cases, arrays in and arrays out.

Data path::

    spec + cases ──> Cases (paths, values)             _cases
                       │ load paths only               │ other paths (EI, geometry, shape)
                       ▼                               ▼
            one Model, load values W (nc, nslot)    one Model per case (shared scales)
                       │                               │
    reference solve (the largest load, full solve) ──> discretization, warm state
                       ▼                               ▼
            solve_cases: compiled loop per chunk    solve_cases on one case each
                       │   (threads over cores)        │
                       └──> cases marked REDO: the full single solve (continuation, refinement)
                                    ▼
               stability per case, columns (answer_columns) ──> BatchResult

A case solved in the loop goes through the steps of a single solve's answer on the
reference discretization (Newton, step doubling, Richardson), so where the single solve
of that case lands on the same grid the answers agree to rounding; a case whose error
estimate exceeds tol on that grid is solved singly.  Warm starts follow the cases in
their order (like a sweep): a multistable structure follows the branch from case to case,
where single solves each trace the load from zero; the stability columns say which.
"""

from __future__ import annotations

import math
import os
import threading
import time
from collections.abc import Callable
from pathlib import Path
from typing import Any

import numpy as np

from .._jit import compiled_marker
from .._methods import METHODS
from .._model import LOAD_RANGE, Model, build_model
from .._newton import CORRECTIONS, SEARCHES
from .._shooting import Problem, problem_for
from .._solve import _residual_tol, _solve_model, warm_up
from .._spec import Spec, SpecError, load_spec
from .._stability import assess_stability
from .._threads import small_system_threads
from ._cases import Cases, read_cases, spec_data
from ._kernel import DONE, solve_cases
from ._result import BatchResult, answer_columns

__all__ = ["solve_batch", "CHUNK_SECONDS", "warm_up_batch", "batch_compiled", "load_matrix", "reference_case"]

CHUNK_SECONDS = 0.05   # a compiled call covers about this much work (progress and threads between calls)
MIN_CHUNK, MAX_CHUNK = 8, 4096
Progress = Callable[[int, int], None]


class _Solved:
    """Per-case outputs being filled in: answers, status and stability.  ``Z`` keeps the unknowns that do not
    depend on the discretization (the links' start unknowns and the extras: ``6 l + extras``)."""

    def __init__(self, nc: int, n: int, nl: int, nslot: int) -> None:
        self.head = n
        self.Z = np.full((nc, n), np.nan)
        self.E = np.full((nc, nl, 10), np.nan)
        self.W = np.zeros((nc, nslot))
        self.converged = np.zeros(nc, dtype=bool)
        self.residual = np.full(nc, np.inf)
        self.iterations = np.zeros(nc, dtype=np.int64)
        self.estimate = np.full(nc, np.nan)
        self.stable = np.full(nc, -1, dtype=np.int8)
        self.modes = np.full(nc, -1, dtype=np.int64)
        self.single = np.zeros(nc, dtype=bool)
        self.messages = [""] * nc
        self.lock = threading.Lock()
        self.done = 0
        self.assessed = 0  # stability assessments made (the others carried along an unchanged Jacobian sign)


def reference_case(W: np.ndarray) -> int:
    """The case whose grid serves a load batch: the first of the largest scaled loads of ``W`` (nc, nslot)."""
    return int(np.argmax(np.max(np.abs(W), axis=1))) if W.shape[1] else 0


def _head(model: Model) -> int:
    return 6 * len(model.links) + len(model.extras)


def _with_segments(model: Model, segments: int) -> Model:
    """The model with ``solver.segments`` set (the same tables: only the discretization choice differs)."""
    spec = model.spec
    return build_model(spec.model_copy(update={"solver": spec.solver.model_copy(update={"segments": segments})}),
                       scales=(model.L_ref, model.EI_ref))


def load_matrix(model: Model, cases: Cases) -> np.ndarray:
    """Scaled load values (nc, nslot): the model's, with the cases' load paths set."""
    W = np.tile(model.load_values, (len(cases), 1))
    for k, p in enumerate(cases.paths):
        assert p.load is not None
        li, fld = p.load
        slot = next((s for s, sl in enumerate(model.slots) if sl.load_index == li and sl.field == fld), None)
        if slot is None:  # (a value the loads entry gives but the model does not carry as a load)
            raise SpecError([(f"cases[{p.text!r}]", f"loads[{li}].{fld} is not a load of this mechanism")])
        W[:, slot] = cases.values[:, k] * model.slots[slot].scale
        bad = np.flatnonzero(~(np.abs(W[:, slot]) <= LOAD_RANGE))
        if bad.size:
            raise SpecError([(f"cases[{p.text!r}]", f"case {int(bad[0])}: {cases.values[bad[0], k]:.3g} is more than "
                              f"{LOAD_RANGE:g} times the mechanism's bending scale: check the value and the units")])
    return W


class _Loop:
    """The compiled loop's fixed arguments for one model at one discretization."""

    def __init__(self, model: Model, prob: Problem, fine: Problem, tol: float, predict: bool) -> None:
        opts = model.spec.solver
        method = METHODS[opts.method]()
        self.model, self.prob, self.fine = model, prob, fine
        self.args = (CORRECTIONS[method.correction], SEARCHES[method.line_search], prob.angle_mask,
                     _residual_tol(tol), tol, opts.max_iterations, np.full(prob.n, -np.inf), np.full(prob.n, np.inf),
                     prob.disc.tableau.order, predict, prob._flow_args, prob._asm_args, fine._flow_args,
                     fine._asm_args, np.zeros(len(model.rows)), (False, np.zeros(1), np.zeros(1), 0.0))

    def run(self, z0: np.ndarray, J0: np.ndarray, b0: np.ndarray, B: np.ndarray) -> tuple:
        return solve_cases(z0, J0, b0, np.ascontiguousarray(B), *self.args)


def _stability(model: Model, prob: Problem, z: np.ndarray) -> tuple[int, int]:
    info = assess_stability(model, prob, z)
    if info is None:
        return -1, -1
    return int(info.stable and not info.critical), int(info.negative_modes)


def _single(model: Model, w: np.ndarray, out: _Solved, c: int) -> np.ndarray | None:
    """Case ``c`` by the full single solve; returns its warm state (coarse z) when converged."""
    res = _solve_model(model, loads=w)
    z, E = res._answer
    with out.lock:
        out.Z[c], out.E[c], out.W[c] = z[: out.head], E, w
        out.converged[c] = res.status == "converged"
        out.residual[c] = res.residual
        out.iterations[c] = res.iterations
        out.estimate[c] = np.nan if res.error_estimate is None else res.error_estimate
        out.single[c] = True
        out.messages[c] = res.message
        if res.stability is not None:
            out.stable[c] = int(res.stability.stable and not res.stability.critical)
            out.modes[c] = res.stability.negative_modes
    return res._state.z if out.converged[c] else None


def _loads_batch(model: Model, cases: Cases, tol: float, workers: int, predict: bool, stability: str,
                 progress: Progress | None, notes: list[str]) -> tuple[_Solved, Model]:
    W = load_matrix(model, cases)
    nc = len(cases)
    ref = reference_case(W)
    first = _solve_model(model, loads=W[ref])
    if first._state is not None and model.spec.solver.segments is None and max(first._state.disc.segments) > 1:
        # every solve of the batch (the loop, each thread's first case, the single solves) on one layout of
        # segments, the one the largest load needs: their states then seed one another
        model = _with_segments(model, max(first._state.disc.segments))
        first = _solve_model(model, loads=W[ref])
        notes.append(f"solver.segments = {model.spec.solver.segments} for every solve of the batch (the largest "
                     "load's segments)")
    out = _Solved(nc, _head(model), len(model.links), W.shape[1])
    if first.status != "converged" or first._state is None:
        notes.append(f"the reference case {ref} (the largest load) did not converge ({first.message}): every case is "
                     "solved singly")
        return _each_single(model, W, out, progress), model
    disc = first._state.disc
    prob = problem_for(model, disc)
    fine = prob.doubled()
    if fine is None:
        notes.append("the reference grid is at the step cap (no step doubling): every case is solved singly")
        return _each_single(model, W, out, progress), model
    notes.append(f"discretization of the reference case {ref} (the largest load): segments {list(disc.segments)}, "
                 f"steps {list(disc.steps)}, integrator {disc.tableau.name}; each thread's first case by a single "
                 "solve, then warm starts along the cases" + (" with the tangent predictor" if predict else ""))
    loop = _Loop(model, prob, fine, tol, predict)
    B = np.ascontiguousarray(W @ model.BL.T.toarray())  # (nc, nr) load terms B_L w
    z_ref = first._state.z
    bounds = np.linspace(0, nc, min(workers, nc) + 1).astype(int)
    started = time.perf_counter()

    def work(lo: int, hi: int) -> None:
        # the part starts where a single solve of its first case lands (the load traced from zero on the stable
        # path), then follows its cases; the loop solves that case again on the batch's grid
        z, J, b = z_ref, np.zeros((0, 0)), B[ref]
        zs = z_ref if lo == ref else _single(model, W[lo], out, lo)
        if zs is not None and zs.shape == z_ref.shape:
            z, b = zs, B[lo]
        last: tuple[int, int, int] | None = None  # (Jacobian sign, stable, negative modes) of the last assessed case
        size = MIN_CHUNK
        c = lo
        while c < hi:
            t = time.perf_counter()
            top = min(hi, c + size)
            Z, E, status, its, res, est, signs, z, J, b = loop.run(z, J, b, B[c:top])
            ok = status == DONE
            with out.lock:
                out.Z[c:top], out.E[c:top], out.W[c:top] = Z[:, : out.head], E, W[c:top]
                out.converged[c:top] = ok
                out.residual[c:top], out.iterations[c:top], out.estimate[c:top] = res, its, est
                out.single[c:top] = False
                for kk in np.flatnonzero(ok).tolist():
                    out.messages[c + kk] = ""
                out.done += top - c
            for k in range(top - c):
                if not ok[k]:
                    zs = _single(model, W[c + k], out, c + k)
                    last = None
                    if k == top - c - 1 and zs is not None and zs.shape == z.shape:
                        z, J, b = zs, np.zeros((0, 0)), B[c + k]  # (the next chunk warm-starts from here)
                elif stability:
                    if stability == "full" or last is None or signs[k] == 0 or signs[k] != last[0]:
                        last = (int(signs[k]), *_stability(model, fine, Z[k]))
                        out.assessed += 1
                    out.stable[c + k], out.modes[c + k] = last[1], last[2]
            if progress is not None and threading.current_thread() is threading.main_thread():
                progress(out.done, nc)
            spent = time.perf_counter() - t
            size = int(min(MAX_CHUNK, max(MIN_CHUNK, size * min(4.0, CHUNK_SECONDS / max(spent, 1e-6)))))
            c = top

    _run_parts(work, bounds)
    if progress is not None:
        progress(nc, nc)
    n_loop = int(np.sum(~out.single))
    if n_loop:
        notes.append(f"{n_loop} cases in the compiled loop ({1e3 * (time.perf_counter() - started) / nc:.3g} ms per "
                     "case with the single solves)")
    if stability == "track" and n_loop:
        notes.append(f"stability assessed at {out.assessed} of {n_loop} loop cases: at the start of each thread's "
                     "cases, after a single solve and wherever the sign of the Jacobian's determinant changed (where "
                     "an eigenvalue of the reduced Hessian crosses zero); the other cases carry the count of the "
                     "case before (stability=\"full\" assesses every case)")
    return out, model


def _run_parts(work: Callable[[int, int], None], bounds: np.ndarray) -> None:
    """``work(lo, hi)`` on each part, the first on this thread and the rest on threads (the loop releases the
    GIL); an exception in any part is raised here."""
    errors: list[BaseException] = []

    def guarded(lo: int, hi: int) -> None:
        try:
            work(lo, hi)
        except BaseException as exc:  # noqa: BLE001 - re-raised on the caller's thread
            errors.append(exc)

    threads = [threading.Thread(target=guarded, args=(int(bounds[i]), int(bounds[i + 1])), daemon=True)
               for i in range(1, len(bounds) - 1)]
    for t in threads:
        t.start()
    guarded(int(bounds[0]), int(bounds[1]))
    for t in threads:
        t.join()
    if errors:
        raise errors[0]


def _each_single(model: Model, W: np.ndarray, out: _Solved, progress: Progress | None) -> _Solved:
    for c in range(W.shape[0]):
        _single(model, W[c], out, c)
        if progress is not None:
            progress(c + 1, W.shape[0])
    return out


def _structural_batch(data: dict, base: Model, cases: Cases, tol: float, stability: str,
                      progress: Progress | None, notes: list[str]) -> tuple[_Solved, list[Model | None]]:
    """Cases that change the structure's numbers: a model per case (the base model's scales), the loop on
    one case each from the previous case's state."""
    nc = len(cases)
    scales = (base.L_ref, base.EI_ref)
    first = _solve_model(base)
    z_prev = first._state.z if first.status == "converged" and first._state is not None else None
    disc = first._state.disc if first._state is not None else None
    out = _Solved(nc, _head(base), len(base.links), len(base.slots))
    models: list[Model | None] = [None] * nc
    notes.append("the cases change the structure: a model per case, warm-started along the cases on the base "
                 "spec's discretization" + (f" (segments {list(disc.segments)}, steps {list(disc.steps)})"
                                            if disc is not None else ""))
    for c in range(nc):
        try:
            model = build_model(cases.case_data(data, c), scales=scales)
        except SpecError as exc:
            out.messages[c] = f"case {c}: {exc}"
            continue
        models[c] = model
        w = model.load_values
        same = (z_prev is not None and disc is not None and model.n_unknowns == base.n_unknowns
                and len(model.slots) == len(base.slots))
        done = False
        if same:
            assert z_prev is not None and disc is not None
            prob = problem_for(model, disc)
            fine = prob.doubled()
            if fine is not None:
                loop = _Loop(model, prob, fine, tol, False)
                b = np.ascontiguousarray(model.BL @ w)
                Z, E, status, its, res, est, _, z_last, _, _ = loop.run(z_prev, np.zeros((0, 0)), b, b[None, :])
                if status[0] == DONE:
                    out.Z[c], out.E[c], out.W[c] = Z[0, : out.head], E[0], w
                    out.converged[c], out.residual[c], out.iterations[c], out.estimate[c] = True, res[0], its[0], est[0]
                    if stability:
                        out.stable[c], out.modes[c] = _stability(model, fine, Z[0])
                    z_prev, done = z_last, True
        if not done:
            zs = _single(model, w, out, c)
            if zs is not None and z_prev is not None and zs.shape == z_prev.shape:
                z_prev = zs
        if progress is not None:
            progress(c + 1, nc)
    return out, models


def solve_batch(spec: Spec | dict | str, cases: Any, *, workers: int | None = None, predict: bool = True,
                stability: bool | str | None = None, tol: float | None = None,
                progress: Progress | None = None) -> BatchResult:
    """Solve one mechanism for many cases.

    Parameters
    ----------
    spec : Spec, dict, JSON text or path
        A static spec (forward or inverse).
    cases : mapping of path to array-like, DataFrame, or a .csv / .parquet path
        Values by spec path (``loads[0].Fy``, ``links[L1].EI``, ``joints[J2].x``,
        ``links[0].shape.sine[1]``), each one value or one per case.
    workers : int, optional
        Threads over the cases (load cases only; default: the machine's cores).
    predict : bool
        Start each load case from the previous case's tangent (one linear solve) rather than its state
        (cases that change the structure start from the previous state).
    stability : {"track", "full", False}, optional
        Whether the equilibria's stability is reported (default: "track" when the spec's
        ``solver.stability`` is on).  "full" assesses every case (the reduced Hessian: about a
        millisecond each); "track" assesses where the sign of the shooting Jacobian's determinant
        changes along the cases (it changes exactly where an eigenvalue of the reduced Hessian
        crosses zero) and carries the count between.
    tol : float, optional
        Overrides ``solver.tol``.
    progress : callable(done, total), optional

    Returns
    -------
    BatchResult
        Columns of shape (n_cases,); see :class:`BatchResult`.

    Raises
    ------
    SpecError
        A bad spec, a path that does not name a number of the spec, or bad values (named).
    """
    t0 = time.perf_counter()
    warm_up(load=False)
    data = spec_data(spec)
    parsed = load_spec(data)
    if parsed.analysis == "dynamic":
        raise SpecError([("analysis", "solve_batch solves statics; a dynamic spec runs with simulate()")])
    cs = read_cases(data, cases)
    tol = parsed.solver.tol if tol is None else float(tol)
    if not (math.isfinite(tol) and 1e-14 <= tol <= 1e-1):
        raise SpecError([("tol", f"tol {tol} is outside 1e-14..1e-1")])
    if stability not in (None, True, False, "track", "full"):
        raise SpecError([("stability", f"stability is 'track', 'full' or False, not {stability!r}")])
    on = parsed.solver.stability and parsed.analysis != "inverse"
    stab = ("track" if on else "") if stability is None or stability is True else (stability or "")
    if parsed.analysis == "inverse":
        stab = ""
    workers = max(1, int(workers if workers is not None else (os.cpu_count() or 1)))
    notes: list[str] = []
    base = build_model(parsed)
    if tol != base.spec.solver.tol:
        base = build_model(parsed.model_copy(update={"solver": parsed.solver.model_copy(update={"tol": tol})}))
    models: list[Model | None]
    with small_system_threads(base.n_unknowns):
        if cs.loads_only:
            out, used = _loads_batch(base, cs, tol, workers, predict, stab, progress, notes)
            models = [used] * len(cs)
            base = used
        else:
            out, models = _structural_batch(data, base, cs, tol, stab, progress, notes)
    return _assemble(base, models, cs, out, time.perf_counter() - t0, notes)


def _assemble(base: Model, models: list[Model | None], cs: Cases, out: _Solved, elapsed: float,
              notes: list[str]) -> BatchResult:
    nc = len(cs)
    cols: dict[str, np.ndarray] = {
        "case": np.arange(nc), "status": np.where(out.converged, "converged", "failed"),
        "converged": out.converged.copy(), "residual": out.residual, "iterations": out.iterations,
        "error_estimate": out.estimate, "stable": out.stable, "negative_modes": out.modes,
        "solved_by": np.where(out.single, "single", "batch")}
    for k, p in enumerate(cs.paths):
        cols[p.text] = cs.values[:, k].copy()
    if all(m is base for m in models):
        answers = answer_columns(base, out.Z, out.E, out.W)
    else:
        answers = {k: np.full(nc, np.nan) for k in answer_columns(base, out.Z[:1], out.E[:1], out.W[:1])}
        for c, m in enumerate(models):
            if m is None:
                continue
            try:
                row = answer_columns(m, out.Z[c:c + 1], out.E[c:c + 1], out.W[c:c + 1])
            except ValueError:  # (a case whose model has another structure than the base)
                continue
            for name, v in row.items():
                if name in answers:
                    answers[name][c] = v[0]
    failed = ~out.converged
    for name, v in answers.items():
        v = np.asarray(v, dtype=float)
        v[failed] = np.nan  # (a failed case's last iterate is no answer)
        cols[name] = v
    for i in np.flatnonzero(failed).tolist():
        if not out.messages[i]:
            out.messages[i] = "failed"
    return BatchResult(cols, out.messages, elapsed, notes)


_WARM_SPEC = {"joints": [{"id": "A", "x": 0.0, "y": 0.0, "ground": "fixed"}, {"id": "B", "x": 1.0, "y": 0.0}],
              "links": [{"id": "L", "start": "A", "end": "B", "EI": 1.0}], "loads": [{"joint": "B", "Fy": 1.0}]}


def _batch_marker() -> Path | None:
    marker = compiled_marker()
    return None if marker is None else marker.with_name(marker.name + "-batch")


def batch_compiled() -> bool:
    """Whether numba's cache holds the batch loop (written by :func:`warm_up_batch`)."""
    marker = _batch_marker()
    return marker is not None and marker.exists()


def warm_up_batch() -> None:
    """Compile (or load) the batch loop and the Jacobian sign: a batch of two cases."""
    warm_up()
    solve_batch(_WARM_SPEC, {"loads[0].Fy": [0.5, 1.0]}, workers=1)
    marker = _batch_marker()
    if marker is not None:
        try:
            marker.touch()
        except OSError:
            pass  # (a read-only cache: the first batch of each process loads the kernel)
