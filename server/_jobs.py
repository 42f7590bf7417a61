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
"""

from __future__ import annotations

import json
import time
from collections.abc import Iterator
from typing import Any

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

from ._limits import Limits
from ._models import SweepRequest

__all__ = ["JOBS", "Event", "check_spec", "frame_line", "solve", "solved", "sweep", "tables"]

Event = tuple[Any, ...]
JOBS = frozenset({"solve", "tables", "sweep"})
"""Names of the job generators a worker process may run."""


def check_spec(spec: Spec | dict[str, Any], limits: Limits) -> Spec:
    """Validate a spec (cross references included) and apply the server's size and time limits.

    Raises
    ------
    SpecError
    """
    spec = load_spec(spec)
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


def solved(spec: Spec) -> Result:
    """``solve(spec)`` with the fields along the links computed too (off the event loop: they are otherwise
    computed on first use, which would be while serializing)."""
    return solve_spec(spec).compute_link_fields()


def solve(spec: Spec | dict[str, Any], limits: Limits, keep: bool = False) -> Iterator[Event]:
    """Check and solve ``spec``; one ``solved`` event (the fields along the links computed and serialized here,
    off the event loop)."""
    checked = check_spec(spec, limits)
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
    spec = check_spec(body.spec, limits)
    if body.arclength:
        res = arclength_sweep(spec, field=body.field, stop=body.stop, steps=body.steps, start=body.start,
                              load=body.load, joint=body.joint, max_steps=limits.max_sweep_steps)
        yield ("start", None)
        for k, (value, fr) in enumerate(zip(res.values, res.frames, strict=True)):
            yield _frame(k, len(res.frames), float(value), fr, keep)
        yield ("done", _done(res.joint, res.load_field, res.values.tolist(), res.columns, res.table, res.elapsed,
                             turning_points=res.turning_points, message=res.message))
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
