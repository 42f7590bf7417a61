"""Seeded mutation of the dynamic examples through ``simulate()``, bounded in time.

Every outcome is a clean ``SpecError`` or a ``History`` (completed, or failed with a message that says
when and why); no other exception, no non-finite number in a frame or an energy of a completed run, no
frame after the run's end, and the time limit holds.
"""

from __future__ import annotations

import copy
import json
import math
import time
from typing import Any

import numpy as np
import pytest
from specs import EXAMPLES

from solver import SpecError
from solver.dynamics import simulate, warm_up_dynamics

SEED = 11
CASES = 200
BUDGET = 40.0      # s for the whole run
TIME_LIMIT = 2.0   # s per simulation
SLACK = 1.0        # s over the limit that still counts as within it (model building, the last step)

BASES = [json.loads(p.read_text()) for p in sorted(EXAMPLES.glob("ch4_*.json"))]


def _numbers(obj: Any, path: tuple = ()) -> list[tuple]:
    out: list[tuple] = []
    if isinstance(obj, dict):
        for k, v in obj.items():
            out += _numbers(v, path + (k,))
    elif isinstance(obj, list):
        for i, v in enumerate(obj):
            out += _numbers(v, path + (i,))
    elif isinstance(obj, int | float) and not isinstance(obj, bool):
        out.append(path)
    return out


def _set(obj: Any, path: tuple, value: Any) -> None:
    for p in path[:-1]:
        obj = obj[p]
    obj[path[-1]] = value


def mutate(rng: np.random.Generator, base: dict) -> tuple[dict, list[str]]:
    spec = copy.deepcopy(base)
    done = []
    for _ in range(int(rng.integers(1, 4))):
        kind = rng.choice(["number", "load", "mass", "time", "newmark", "model", "velocity", "damping", "rigid",
                           "pressure"])
        if kind == "number":
            paths = [p for p in _numbers(spec) if "time" not in p]
            path = paths[int(rng.integers(len(paths)))]
            value = float(rng.choice([0.0, -1.0, 1e-9, 1e9, 0.5, 2.0, 10.0]))
            old = spec
            for p in path[:-1]:
                old = old[p]
            new = value if value in (0.0, -1.0, 1e-9, 1e9) else old[path[-1]] * value
            _set(spec, path, new)
            done.append(f"{path} = {new}")
        elif kind == "load":
            joint = spec["joints"][int(rng.integers(len(spec["joints"])))]["id"]
            field = str(rng.choice(["Fx", "Fy", "M"]))
            value: Any = rng.choice([f"{rng.normal():.3g}*sin({rng.uniform(1, 50):.3g}*t)", "min(t, 0.01)*1e3",
                                     {"t": [0, 0.01, 0.02], "value": [0, float(rng.normal()), 0]}, "log(t - 1)",
                                     "exp(1e3*t)", float(rng.normal())])
            load = {"joint": joint, field: value}
            if field != "M" and rng.random() < 0.3:
                load["follower"] = True  # (turns with the joint's section; refused at a ground)
            spec.setdefault("loads", []).append(load)
            done.append(f"load {load}")
        elif kind == "mass":
            j = spec["joints"][int(rng.integers(len(spec["joints"])))]
            j["mass"] = float(rng.choice([0.0, 1e-6, 0.01, 1.0, 1e3]))
            done.append(f"mass {j['id']} = {j['mass']}")
        elif kind == "time":
            spec["dynamics"]["time"]["step"] = float(rng.choice([1e-5, 1e-4, 1e-3, 0.05, 0.3]))
            done.append(f"step {spec['dynamics']['time']['step']}")
        elif kind == "newmark":
            spec["dynamics"]["newmark"] = rng.choice([{"sigma": 0.0}, {"sigma": 0.3}, {"a1": 0.5, "a2": 0.4},
                                                      {"a1": 0.6, "a2": 0.7}, {"sigma": -1}, {"rho_inf": 0.0},
                                                      {"rho_inf": 0.8}, {"rho_inf": 1.2},
                                                      {"rho_inf": 0.9, "sigma": 0.01}])
            done.append(f"newmark {spec['dynamics']['newmark']}")
        elif kind == "damping":
            spec["dynamics"]["damping"] = {"mass": float(rng.choice([0.0, 0.5, 50.0])),
                                           "stiffness": float(rng.choice([0.0, 1e-5, 1e-3, 0.1, 10.0, -1.0, 1e4]))}
            done.append(f"damping {spec['dynamics']['damping']}")
        elif kind == "rigid":
            link = spec["links"][int(rng.integers(len(spec["links"])))]
            link["rigid"] = True
            if rng.random() < 0.2:
                link.pop("section", None)  # (a rigid body without its mass: refused)
            done.append(f"rigid {link['id']}")
        elif kind == "pressure":
            link = spec["links"][int(rng.integers(len(spec["links"])))]
            link["line_load"] = {"normal": float(rng.choice([0.5, -20.0, 1e6, 1e-9]))}  # (on a rigid one: refused)
            done.append(f"pressure on {link['id']}: {link['line_load']}")
        elif kind == "velocity":
            joints = [j["id"] for j in spec["joints"]]
            iv = {"vx": float(rng.choice([0.0, 0.1, -3.0, 1e8])), "vy": float(rng.choice([0.0, 0.2, 1e-12])),
                  "omega": float(rng.choice([0.0, 1.0, -50.0, 1e5])),
                  "about": [joints[int(rng.integers(len(joints)))], "nowhere", [0.0, 0.0]][int(rng.integers(3))]}
            spec["dynamics"]["initial_velocity"] = iv
            done.append(f"initial velocity {iv}")
        else:
            spec.setdefault("solver", {})["model"] = str(rng.choice(["elastica", "reissner", "thesis-shear"]))
            done.append(f"model {spec['solver']['model']}")
    tg = spec["dynamics"]["time"]
    step = tg.get("step", 0.01)
    if isinstance(step, int | float) and step > 0:
        tg["end"] = 15 * step  # (a short run: the mutations, not the motion, are under test)
    spec.setdefault("solver", {})["time_limit"] = TIME_LIMIT
    return spec, done


def _finite(hist: Any) -> bool:
    vals = [v for e in hist.energy.values() for v in np.asarray(e).ravel()]
    for f in hist.frames:
        vals += [f.t, *[c for xy in f.joints.values() for c in xy], *f.energy.values()]
        for ln in f.links.values():
            vals += [*ln["x"], *ln["y"], *ln["M"], *ln["n0"], *ln["n1"]]
    return all(math.isfinite(v) for v in vals)


def test_mutated_dynamic_specs_fail_cleanly():
    warm_up_dynamics()  # (compiling, on a fresh checkout, is outside both the budget and every time limit)
    rng = np.random.default_rng(SEED)
    start = time.perf_counter()
    outcomes = {"spec_error": 0, "completed": 0, "failed": 0}
    ran = 0
    for _ in range(CASES):
        if time.perf_counter() - start > BUDGET:
            break
        spec, done = mutate(rng, BASES[int(rng.integers(len(BASES)))])
        t0 = time.perf_counter()
        try:
            hist = simulate(spec)
        except SpecError as exc:
            assert exc.problems and all(isinstance(f, str) and m for f, m in exc.problems), done
            outcomes["spec_error"] += 1
            continue
        finally:
            ran += 1
        elapsed = time.perf_counter() - t0
        assert elapsed <= TIME_LIMIT + SLACK, (done, elapsed)
        assert hist.status in ("completed", "failed") and hist.message, done
        if hist.status == "failed":
            assert " t = " in hist.message, (done, hist.message)
        else:
            assert _finite(hist), done
        end = spec["dynamics"]["time"]["end"]
        assert all(f.t <= end * (1 + 1e-12) for f in hist.frames), done
        outcomes[hist.status] += 1
    assert ran >= 20, outcomes
    # not a vacuous fuzzer: some mutations are rejected, some run through
    assert outcomes["spec_error"] >= 3 and outcomes["completed"] >= 3, outcomes


@pytest.mark.parametrize("value", ["log(t - 1)", "1/(t - 0.01)"])  # (0.01: a step of BASES[0])
def test_a_load_that_is_not_finite_in_time_is_rejected(value):
    spec = copy.deepcopy(BASES[0])
    spec["loads"] = [{"joint": "B", "Fy": value}]
    with pytest.raises(SpecError, match=r"loads\[0\]\.Fy"):
        simulate(spec)
