"""The work behind the routes, as generators of events, run in a worker thread or a worker process alike.

Each job validates its input against the server's :class:`~server._limits.Limits` (sizes, time limits) where it
runs, so the limits hold in a worker process as in a thread; invalid input raises
:class:`~solver.SpecError`. Events are tuples whose first item names them:

``("solved", result_json, loads, result)``
    :func:`solve`: the result's JSON text, the checked spec's loads (for the 3D view's arrows) and the
    :class:`~solver.Result` itself when ``keep`` (in a thread; a process sends only the text).
``("tables", data)``
    :func:`tables`: the GCM table as JSON-ready data.
``("start", None)``, then ``("frame", head_json, result_json, result)`` per step, then ``("done", data)`` or
``("error", data)``
    :func:`sweep`: ``start`` once the sweep is planned (invalid input has raised before it), ``head_json`` the
    frame's line without its result (see :func:`frame_line`).
``("start", info)``, then ``("frame", line, t, steps, pose)`` per output frame, then ``("summary", data)``
    :func:`simulate`: ``start`` once the first frame is computed (an invalid spec has raised before it; ``info``
    is what the 3D view needs to set up its time slider, see :func:`simulation_info`), ``line`` the frame's
    NDJSON line (bytes, ``Frame.to_dict()``), ``t`` its time, ``steps`` the time steps done, ``pose`` what the
    3D view draws (see :func:`pose`; None unless asked for), ``data`` the last line's object.
``("start", info)``, then ``("iteration", line, n)`` per optimizer iteration, then ``("result", line, optimum,
loads)``
    :func:`optimize`: ``start`` once the first iteration is done (or the run ended without one; invalid input,
    a start that does not solve, has raised before it; ``info`` is ``{"time_limit", "capped"}``), ``line`` the
    NDJSON line (bytes), ``optimum`` the optimum's :class:`~solver.Result` JSON text for the 3D view (None
    unless asked for) and ``loads`` its loads.
"""

from __future__ import annotations

import json
import math
import queue
import threading
import time
from collections.abc import Iterator
from typing import Any

import numpy as np

from solver import (
    Result,
    Spec,
    SpecError,
    arclength_sweep,
    build_model,
    format_table,
    iter_sweep,
    load_spec,
    plan_sweep,
    sweep_table,
    table_dict,
)
from solver import solve as solve_spec
from solver._units import LENGTH_UNITS
from solver.batch import resolve_path, spec_data
from solver.design import DesignResult, Iteration
from solver.design import optimize as optimize_design
from solver.dynamics import Frame, History, iter_simulation

from ._limits import Limits
from ._models import SweepRequest

__all__ = ["JOBS", "Event", "check_design", "check_simulation", "check_spec", "frame_line", "optimize", "pose",
           "simulate", "simulation_info", "solve", "solved", "sweep", "tables"]

Event = tuple[Any, ...]
JOBS = frozenset({"solve", "tables", "sweep", "simulate", "optimize"})
"""Names of the job generators a worker process may run."""


def _loaded(spec: Spec | dict[str, Any]) -> Spec:
    """``load_spec(spec)``, saying first when a dynamic analysis has no time grid (the spec's own check of its
    time-varying loads assumes one).

    Raises
    ------
    SpecError
    """
    get = spec.get if isinstance(spec, dict) else lambda name: getattr(spec, name, None)
    if get("analysis") == "dynamic" and get("dynamics") is None:
        raise SpecError([("dynamics", 'a dynamic analysis needs "dynamics": {"time": {"end": ..., "step": ...}}')])
    return load_spec(spec)


def check_spec(spec: Spec | dict[str, Any], limits: Limits) -> Spec:
    """Validate a spec (cross references included) and apply the server's size and time limits.

    Raises
    ------
    SpecError
    """
    spec = _loaded(spec)
    problems = []
    for name, count, most in (("joints", len(spec.joints), limits.max_joints),
                              ("links", len(spec.links), limits.max_links),
                              ("loads", len(spec.loads), limits.max_loads)):
        if count > most:
            problems.append((name, f"this server solves at most {most} {name}; the spec has {count}"))
    if problems:
        raise SpecError(problems)
    budget = limits.solve_seconds
    if spec.solver.time_limit is None or spec.solver.time_limit > budget:
        spec = spec.model_copy(update={"solver": spec.solver.model_copy(update={"time_limit": budget})})
    return spec


def _static(spec: Spec) -> Spec:
    """``spec``, unless it is a dynamic analysis (which the server runs with ``POST /api/simulate``).

    Raises
    ------
    SpecError
    """
    if spec.analysis == "dynamic":
        raise SpecError([("analysis", '"analysis": "dynamic" runs in time: POST /api/simulate streams its frames '
                          "(solve and sweep are for static analyses)")])
    return spec


def solved(spec: Spec) -> Result:
    """``solve(spec)`` with the fields along the links computed too (off the event loop: they are otherwise
    computed on first use, which would be while serializing)."""
    return solve_spec(spec).compute_link_fields()


def solve(spec: Spec | dict[str, Any], limits: Limits, keep: bool = False) -> Iterator[Event]:
    """Check and solve ``spec``; one ``solved`` event (the fields along the links computed and serialized here,
    off the event loop)."""
    checked = _static(check_spec(spec, limits))
    result = solved(checked)
    yield ("solved", result.model_dump_json(), [ld.model_dump() for ld in checked.loads], result if keep else None)


def tables(spec: Spec | dict[str, Any], limits: Limits, keep: bool = False) -> Iterator[Event]:
    """The GCM constraint table of ``spec``: its text in the thesis' notation and the equations as data."""
    model = build_model(check_spec(spec, limits))
    yield ("tables", {"text": format_table(model), **table_dict(model)})


def frame_line(head_json: str, result_json: str) -> bytes:
    """One NDJSON line of a sweep frame: ``head_json`` (a JSON object) with ``"result"`` spliced in."""
    return f'{head_json[:-1]}, "result": {result_json}}}\n'.encode()


def _head(index: int, total: int, value: float) -> str:
    return json.dumps({"type": "frame", "index": index, "total": total, "value": value}, allow_nan=False)


def _done(joint: str, field: str, values: list[float], columns: list[str], table: Any, elapsed: float,
          **extra: Any) -> dict[str, Any]:
    return {"type": "done", "joint": joint, "field": field, "values": values, "columns": columns,
            "table": [[float(x) if x == x else None for x in row] for row in table], "elapsed": elapsed, **extra}


def _frame(index: int, total: int, value: float, frame: Result, keep: bool) -> Event:
    frame.compute_link_fields()
    return ("frame", _head(index, total, value), frame.model_dump_json(), frame if keep else None)


def sweep(body: SweepRequest, limits: Limits, keep: bool = False) -> Iterator[Event]:
    """A load sweep, frame by frame, within ``limits.sweep_seconds`` (checked before each frame; each frame's
    solve has the solve time limit). An arc-length sweep traces its whole path first, then yields its frames."""
    if body.steps > limits.max_sweep_steps:
        raise SpecError([("steps", f"this server sweeps at most {limits.max_sweep_steps} steps")])
    spec = _static(check_spec(body.spec, limits))
    if body.arclength:
        res = arclength_sweep(spec, field=body.field, stop=body.stop, steps=body.steps, start=body.start,
                              load=body.load, joint=body.joint, max_steps=limits.max_sweep_steps)
        yield ("start", None)
        for k, (value, fr) in enumerate(zip(res.values, res.frames, strict=True)):
            yield _frame(k, len(res.frames), float(value), fr, keep)
        yield ("done", _done(res.joint, res.load_field, res.values.tolist(), res.columns, res.table, res.elapsed,
                             turning_points=res.turning_points, message=res.message,
                             critical_points=[c.to_dict() for c in res.critical_points]))
        return
    plan = plan_sweep(spec, field=body.field, stop=body.stop, steps=body.steps, start=body.start, load=body.load,
                      joint=body.joint)
    yield ("start", None)
    t0 = time.perf_counter()
    frames = iter_sweep(plan)
    done: list[Result] = []
    for k, value in enumerate(plan.values):
        if time.perf_counter() - t0 > limits.sweep_seconds:
            yield ("error", {"type": "error", "detail": [
                {"field": "steps", "message": f"sweep stopped after {limits.sweep_seconds:g} s at step {k}"}]})
            return
        fr = next(frames)
        done.append(fr)
        yield _frame(k, len(plan.values), float(value), fr, keep)
    columns, table = sweep_table(plan.spec, done)
    yield ("done", _done(plan.joint, plan.load_field, plan.values.tolist(), columns, table, time.perf_counter() - t0))


# -- simulations -------------------------------------------------------------------------------------------------
_DEFAULT_SEGMENTS, _DEFAULT_STEPS = 4, 8  # (solver.dynamics' defaults: the sample points per link)


def simulation_frames(steps: int, every: int) -> int:
    """Frames of a simulation of ``steps`` time steps with output every ``every``-th: the start, every
    ``every``-th step, and the last step."""
    return 1 + steps // every + (1 if steps % every else 0)


def check_simulation(spec: Spec | dict[str, Any], limits: Limits) -> tuple[Spec, bool]:
    """Validate a dynamic spec and apply the server's limits (sizes, time steps, frames, sample points, and the
    time limit: ``solver.time_limit`` at most ``limits.solve_seconds``, which ``null`` gets).

    Returns
    -------
    spec : Spec
        The checked spec, with the server's time limit.
    capped : bool
        Whether the server's time limit replaced the spec's own (null or longer).

    Raises
    ------
    SpecError
    """
    loaded = _loaded(spec)
    if loaded.analysis != "dynamic":
        raise SpecError([("analysis", 'POST /api/simulate runs a dynamic analysis: set "analysis": "dynamic" with '
                          '"dynamics": {"time": {"end": ..., "step": ...}} (solve a static spec with '
                          "POST /api/solve)")])
    wanted = loaded.solver.time_limit
    checked = check_spec(loaded, limits)
    if checked.dynamics is None:  # (the spec's own check requires it; kept for the type checker)
        raise SpecError([("dynamics", 'a dynamic analysis needs "dynamics": {"time": {"end": ..., "step": ...}}')])
    grid = checked.dynamics.time
    problems = []
    if grid.steps > limits.max_simulate_steps:
        problems.append(("dynamics.time.step", f"this server runs at most {limits.max_simulate_steps} time steps; "
                         f"end / step is {grid.steps}: take a longer step or a shorter end"))
    frames = simulation_frames(grid.steps, grid.output_every)
    if frames > limits.max_simulate_frames:
        every = math.ceil(grid.steps / max(limits.max_simulate_frames - 2, 1))
        problems.append(("dynamics.time.output_every", f"this server streams at most {limits.max_simulate_frames} "
                         f"frames; the spec asks for {frames}: take output_every >= {every}"))
    nodes = (checked.solver.segments or _DEFAULT_SEGMENTS) * (checked.solver.steps or _DEFAULT_STEPS) + 1
    samples = frames * nodes * len(checked.links)
    if not problems and samples > limits.max_simulate_samples:
        problems.append(("dynamics.time.output_every", f"this server streams at most {limits.max_simulate_samples} "
                         f"points along the links in all; the spec asks for {samples} ({frames} frames of "
                         f"{len(checked.links)} links with {nodes} points each): take a larger output_every, "
                         "or fewer solver.segments or solver.steps"))
    if problems:
        raise SpecError(problems)
    return checked, wanted is None or wanted > limits.solve_seconds


def simulation_info(spec: Spec) -> dict[str, Any]:
    """What the 3D view needs to animate a simulation: the time span, the time between frames (s) and the
    ground joints."""
    assert spec.dynamics is not None
    grid = spec.dynamics.time
    return {"end": float(grid.end), "every": float(grid.step * grid.output_every),
            "grounds": [j.id for j in spec.joints if j.ground is not None]}


def pose(frame: Frame, scale: float = 1.0) -> dict[str, Any]:
    """What the 3D view draws of a frame, in metres (``scale``: metres per spec length unit): ``t``, the joints'
    positions ``{id: (x, y)}`` and per link its points ``(n, 2)`` and bending moments ``(n,)`` (float32)."""
    links = {}
    for lid, ln in frame.links.items():
        xy = np.column_stack([np.asarray(ln["x"], dtype=np.float64), np.asarray(ln["y"], dtype=np.float64)]) * scale
        links[lid] = (xy.astype(np.float32), np.asarray(ln["M"], dtype=np.float32))
    return {"t": float(frame.t), "links": links,
            "joints": {jid: (float(xy[0]) * scale, float(xy[1]) * scale) for jid, xy in frame.joints.items()}}


def _finite(obj: Any) -> Any:
    """``obj`` with NaN and infinities as None (JSON has neither)."""
    if isinstance(obj, float):
        return obj if math.isfinite(obj) else None
    if isinstance(obj, dict):
        return {k: _finite(v) for k, v in obj.items()}
    if isinstance(obj, list | tuple):
        return [_finite(v) for v in obj]
    return obj


def _json_line(data: dict[str, Any]) -> bytes:
    try:
        text = json.dumps(data, allow_nan=False)
    except ValueError:  # (a non-finite value: null in its place)
        text = json.dumps(_finite(data), allow_nan=False)
    return (text + "\n").encode()


def simulate(spec: Spec | dict[str, Any], limits: Limits, timing: bool = False, draw: bool = False,
             keep: bool = False) -> Iterator[Event]:
    """A dynamic simulation, frame by frame as computed, then its summary (see the module's notes).

    Parameters
    ----------
    spec : Spec or dict
    limits : Limits
    timing : bool
        Each frame line also carries ``"computed_at"``: this process' clock (Unix time, s) when the frame was
        computed (for measuring how long a frame takes to reach the client).
    draw : bool
        Send each frame's :func:`pose` too (for the 3D view).
    keep : bool
        (Unused: what a process sends is what a thread keeps.)
    """
    checked, capped = check_simulation(spec, limits)
    history = History("completed", "")
    frames = iter_simulation(checked, history)
    scale = LENGTH_UNITS.get(checked.units.length, 1.0) if draw else 1.0
    started = time.perf_counter()
    first = next(frames, None)  # (the setup: an invalid spec raises here, before anything is sent)
    if first is not None:
        yield ("start", simulation_info(checked))
    frame = first
    while frame is not None:
        computed = time.time()
        data = frame.to_dict()
        if timing:
            data["computed_at"] = computed
        yield ("frame", _json_line(data), float(frame.t), history.steps, pose(frame, scale) if draw else None)
        history.frames.clear()  # (streamed: not kept)
        frame = next(frames, None)
    message = history.message
    if capped and history.status == "failed" and "time limit" in message:
        message = message.replace("set solver.time_limit null for longer runs",
                                  f"this server runs a simulation for at most {limits.solve_seconds:g} s "
                                  "(run longer ones with cmech simulate)")
    yield ("summary", {"status": history.status, "message": message,
                       "time": history.time or time.perf_counter() - started, "steps": history.steps})


# -- design optimizations ----------------------------------------------------------------------------------------
class _Cancelled(Exception):
    """Raised in the optimizer's progress callback once nobody reads the run any more (ends it)."""


def check_design(spec: Spec | dict[str, Any], limits: Limits) -> tuple[Spec, float, bool]:
    """Validate a spec with a design block and apply the server's limits (sizes, each solve's time limit, and
    the whole run's: ``design.time_limit`` at most ``limits.sweep_seconds``, which ``null`` gets).

    Returns
    -------
    spec : Spec
        The checked spec, with the server's time limits.
    seconds : float
        The run's time limit (s).
    capped : bool
        Whether the server's time limit replaced the design's own (null or longer).

    Raises
    ------
    SpecError
    """
    checked = _static(check_spec(spec, limits))
    if checked.design is None:
        raise SpecError([("design", 'POST /api/optimize needs a "design" block: {"variables": [{"path", "min", '
                          '"max"}], "objective": {"quantity", "sense"}, "constraints": [...]}')])
    wanted = checked.design.time_limit
    budget = limits.sweep_seconds
    capped = wanted is None or wanted > budget
    if capped:
        design = checked.design.model_copy(update={"time_limit": budget})
        checked = checked.model_copy(update={"design": design})
    return checked, budget if capped else float(wanted or budget), capped


def _optimized_spec(spec: Spec | dict[str, Any], result: DesignResult) -> dict[str, Any]:
    """The client's own spec with the optimum's values set (not the checked copy, which carries the server's
    time limits)."""
    data = spec_data(spec)
    for k, var in enumerate(result.variables):
        resolve_path(data, var["path"], f"design.variables[{k}].path").set(data, float(var["value"]))
    return data


def _result_line(spec: Spec | dict[str, Any], result: DesignResult, seconds: float, capped: bool) -> bytes:
    data = result.to_dict(results=True)
    data["spec"] = _optimized_spec(spec, result)
    timed_out = "time limit" in result.message or any("time limit" in str(s.get("message", "")) for s in result.starts)
    if capped and timed_out:
        data["message"] = (f"{result.message} (this server runs an optimization for at most {seconds:g} s; run "
                           "longer ones with cmech optimize)")
    return _json_line({"type": "result", **data})


def optimize(spec: Spec | dict[str, Any], limits: Limits, draw: bool = False, keep: bool = False) -> Iterator[Event]:
    """A design optimization (:func:`solver.design.optimize`), iteration by iteration as the optimizer makes
    them, then its result (see the module's notes).

    The optimizer runs in a thread of this process and hands each iteration over a queue; when the generator is
    closed (nobody reads it), the run stops at its next iteration. Bad input, and a start that does not solve,
    raise :class:`~solver.SpecError` before the ``start`` event.

    Parameters
    ----------
    spec : Spec or dict
        A static spec with a ``design`` block.
    limits : Limits
    draw : bool
        Send the optimum's result JSON text too (for the 3D view).
    keep : bool
        (Unused: what a process sends is what a thread keeps.)
    """
    checked, seconds, capped = check_design(spec, limits)
    handover: queue.Queue[tuple[str, Any]] = queue.Queue()
    stop = threading.Event()

    def progress(it: Iteration) -> None:
        if stop.is_set():
            raise _Cancelled()
        handover.put(("iteration", it))

    def run() -> None:
        try:
            handover.put(("done", optimize_design(checked, progress=progress)))
        except BaseException as exc:  # noqa: BLE001 - handed to the generator, which raises it where it runs
            handover.put(("raised", exc))

    worker = threading.Thread(target=run, name="cmech-optimize", daemon=True)
    worker.start()
    started = False
    try:
        while True:
            kind, item = handover.get()
            if kind == "raised":
                if isinstance(item, _Cancelled):  # (not reached: the generator stops reading first)
                    return
                raise item
            if not started:
                started = True
                yield ("start", {"time_limit": seconds, "capped": capped})
            if kind == "iteration":
                yield ("iteration", _json_line({"type": "iteration", **item.to_dict()}), int(item.iteration))
                continue
            result: DesignResult = item
            optimum = result.optimum.model_dump_json() if draw and result.optimum is not None else None
            loads = [ld.model_dump() for ld in load_spec(result.spec).loads] if draw else []
            yield ("result", _result_line(spec, result, seconds, capped), optimum, loads)
            return
    finally:
        stop.set()
