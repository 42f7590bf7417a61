"""Pseudo-arc-length continuation through limit points (bistable arch)."""

import json

import numpy as np
import pytest
from specs import EXAMPLES

from solver import arclength_sweep, solve, sweep

ARCH = json.loads((EXAMPLES / "bistable_arch.json").read_text())


@pytest.fixture(scope="module")
def traced():
    return arclength_sweep(ARCH, field="Fy", start=0.0, stop=-1000.0, steps=60, max_steps=60)


def test_traces_through_both_limit_points(traced):
    assert traced.converged
    assert len(traced.turning_points) >= 2, traced.message
    F = traced.values
    first = traced.turning_points[0]
    # the load grows in magnitude to the first limit point, then falls back through zero ...
    assert np.all(np.diff(F[:first]) < 0) and F[first + 1] > F[first]
    assert F.max() > 0 > F[first - 1]
    # ... and the apex keeps moving down past the unstable zero-load state
    dy = traced.column("Jm.dy")
    zero = np.flatnonzero(np.diff(np.sign(F[first:])))[0] + first
    assert dy[zero] < dy[first] < 0


def test_agrees_with_displacement_control(traced):
    dy = traced.column("Jm.dy")
    # where the force-controlled path is stable, a displacement-controlled solve at the same dy (a
    # constrained, so also stable, equilibrium) needs the same force
    stable = [i for i, fr in enumerate(traced.frames) if fr.stability.stable]
    assert stable == list(range(len(stable))) and len(stable) >= 4
    spec = dict(ARCH)
    for i in stable[1:]:
        spec["loads"] = [{"joint": "Jm", "dy": float(dy[i])}]
        res = solve(spec)
        assert res.converged and res.stability.stable, res.message
        reaction = next(r for r in res.reactions if r.joint == "Jm")
        assert reaction.Fy == pytest.approx(traced.values[i], rel=1e-6, abs=1e-6)


def test_marks_the_unstable_path_and_locates_its_critical_points(traced):
    # the symmetric path loses stability at an asymmetric bifurcation before the limit point (a deep,
    # inextensible arch); the middle branch between the limit points is unstable
    modes = [fr.stability.negative_modes for fr in traced.frames]
    first, second = traced.turning_points[:2]
    assert modes[0] == 0 and all(m > 0 for m in modes[first:second + 1])
    kinds = [c.kind for c in traced.critical_points]
    assert kinds[0] == "bifurcation" and kinds.count("limit") >= 2
    bif = traced.critical_points[0]
    # located inside the step where the stability changed, with a zero lowest eigenvalue there
    k = bif.after_frame
    assert traced.frames[k - 1].stability.stable and not traced.frames[k].stability.stable
    assert min(traced.values[k - 1], traced.values[k]) < bif.value < max(traced.values[k - 1], traced.values[k])
    scale = max(abs(fr.stability.lowest_eigenvalue) for fr in traced.frames)
    assert abs(bif.result.stability.lowest_eigenvalue) <= 1e-5 * scale
    limit = next(c for c in traced.critical_points if c.kind == "limit")
    # the limit load is the extremum of the load along the path
    first_branch = traced.values[: traced.turning_points[0] + 1]
    assert abs(limit.value) >= np.max(np.abs(first_branch)) - 1e-9
    assert abs(limit.value) <= 1.01 * np.max(np.abs(first_branch))
    assert limit.after_frame == traced.turning_points[0]
    d = traced.to_dict()
    assert d["critical_points"][0]["kind"] == "bifurcation" and "Jm" in d["critical_points"][0]["joints"]
    assert d["stable"][0] is True and d["stable"][first] is False


def test_displacement_control_past_the_bifurcation_is_asymmetric(traced):
    # past the bifurcation the symmetric displacement-controlled state is unstable: the solver answers
    # with the stable asymmetric one (the apex moves sideways) at a lower force
    k = traced.critical_points[0].after_frame
    dy = float(traced.column("Jm.dy")[k])
    spec = dict(ARCH)
    spec["loads"] = [{"joint": "Jm", "dy": dy}]
    res = solve(spec)
    assert res.converged and res.stability.stable, res.message
    assert abs(res.joint("Jm").dx) > 1e-4
    reaction = next(r for r in res.reactions if r.joint == "Jm")
    assert abs(reaction.Fy) < abs(traced.values[k])
    symmetric = solve({**spec, "solver": {**spec.get("solver", {}), "stability": False}})
    assert abs(symmetric.joint("Jm").dx) < 1e-9


def test_force_control_alone_stops_at_the_limit_point():
    res = sweep(ARCH, joint="Jm", field="Fy", start=0.0, stop=-500.0, steps=11)
    assert not res.converged  # no equilibrium on this branch beyond the limit load (~ -342 N)
