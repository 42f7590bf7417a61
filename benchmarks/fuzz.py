"""Seeded-mutation fuzzer of mechanism specs through ``solver.solve()`` (issue 10, section 1: the solver under
bad input).

Every case starts from a base spec (each JSON spec in ``examples/``, and generated chains of 20 to 100 links,
a portal frame and a ladder) and applies one to three mutations drawn by ``numpy.random.default_rng([seed,
index])``, so that case ``index`` of a seed is the same whatever else runs: numbers scaled or replaced (0,
negative, 1e300, 1e-300, 5e-324, 10**50, 10**400), list entries deleted or duplicated, loads split or doubled
at one joint (loads at a joint add up), joint types and grounds changed, link ends swapped, shapes, formulas,
tapers and lengths replaced, solver options set (segments up to 400, steps up to 4000, tol extremes, short
time limits), line loads, follower loads, self-weight, all loads scaled.

Each spec runs in a worker process (``WORKERS`` of them, spawned, the numba kernels warmed up before the first
spec) with a wall-clock ``TIMEOUT``; a worker that hangs is killed and replaced.  The outcome classes:

- ``spec_error``: ``solver.SpecError`` (a clean rejection);
- ``converged``, ``failed``: the result's status;
- ``crash``: any other exception (type, message, innermost traceback frame);
- ``hang``: no answer within ``TIMEOUT``;  ``segfault``: the worker died (signal: negative exit code);

and the defects a solved spec can show on top of its status:

- ``overrun``: a solve took longer than its time limit (``solver.time_limit``, or the solver's default)
  plus ``OVERRUN_SLACK`` (a hang too, when the limit is shorter than the timeout);
- ``bad_converged``: converged without an error estimate or with one above ``tol``, or with a NaN or
  infinity in the joints, link end forces, reactions or found loads;
- ``nan_failed``: failed with a NaN residual;
- ``equilibrium``: a converged forward result whose reactions, joint loads (follower loads turned by the
  joint's rotation), line loads, follower pressure and self-weight do not balance, forces and moments about
  the origin (:func:`balance`).

A spec that costs more than ``COST_GUARD`` integration steps (links x segments x steps, from the solver
options) and gives no time limit gets ``time_limit = GUARD_TIME_LIMIT`` (its mutation list says so): the
timeout then catches solves that ignore their limit, not large but legitimate work.

Reproduce a case with ``make_case(seed, index).spec`` and ``evaluate(spec)`` (in-process).

``run(repeats)`` (``cmech bench fuzz``) runs ``SPECS_PER_REPEAT * repeats`` cases of seed 0 within
``WALL_LIMIT`` seconds; ``python -m benchmarks.fuzz --specs N --seed S`` runs any number.
"""

from __future__ import annotations

import argparse
import copy
import json
import math
import multiprocessing as mp
import time
import traceback
from collections.abc import Callable, Iterator
from dataclasses import dataclass, field
from multiprocessing.connection import Connection, wait
from pathlib import Path
from typing import Any

import numpy as np

ROOT = Path(__file__).resolve().parent.parent
EXAMPLES = ROOT / "examples"

SPECS_PER_REPEAT = 200
WORKERS = 2
TIMEOUT = 20.0            # s per spec
WALL_LIMIT = 600.0        # s per run(): stop early with what it has
STARTUP_TIMEOUT = 300.0   # s for a worker to import the solver and compile (or load) its kernels
OVERRUN_SLACK = 0.5       # s over time_limit
EQ_REL = 1e-6             # equilibrium: relative to the sum of the magnitudes of the balanced terms
EQ_FLOOR = 1e-12          # ... and of the mechanism's own scales EI_ref / L_ref^2, EI_ref / L_ref (rounding)
COST_GUARD = 3e5          # integration steps above which a spec without a time limit gets one
GUARD_TIME_LIMIT = 5.0
EXAMPLES_PER_CLASS = 3
MAX_SPEC_CHARS = 2500     # format_rows prints the JSON of example specs up to this size

BASE_CLASSES = ("spec_error", "converged", "failed", "crash", "hang", "segfault")
DEFECTS = ("crash", "hang", "segfault", "overrun", "equilibrium", "bad_converged", "nan_failed")
CLASSES = BASE_CLASSES + DEFECTS[3:]

__all__ = ["Case", "make_case", "make_cases", "base_specs", "evaluate", "balance", "run_cases", "counts",
           "examples", "summarize", "run", "format_rows", "main", "DEFECTS", "CLASSES"]


# --------------------------------------------------------------------------------------------- base specs


def _chain(n: int, *, arcs: bool = False, load: float = 2.0) -> dict:
    """``n`` links in a line of total length 1 along +x, clamped at the origin, a tip force ``Fy = load``."""
    joints = [{"id": f"J{k}", "x": k / n, "y": 0.0, **({"ground": "fixed"} if k == 0 else {})} for k in range(n + 1)]
    links = [{"id": f"L{k}", "start": f"J{k - 1}", "end": f"J{k}", "EI": 1.0} for k in range(1, n + 1)]
    if arcs:
        for k, ln in enumerate(links):
            ln["shape"] = {"type": "arc", "sweep": 0.05 * (-1) ** k}
    return {"name": f"chain-{n}{'-arcs' if arcs else ''}", "joints": joints, "links": links,
            "loads": [{"joint": f"J{n}", "Fy": load}], "solver": {"tol": 1e-8}}


def _portal() -> dict:
    """Portal frame: two clamped columns and a beam, a lateral force and a moment at a top corner."""
    return {
        "name": "portal-frame",
        "joints": [{"id": "A", "x": 0.0, "y": 0.0, "ground": "fixed"}, {"id": "B", "x": 0.0, "y": 1.0},
                   {"id": "C", "x": 1.0, "y": 1.0}, {"id": "D", "x": 1.0, "y": 0.0, "ground": "fixed"}],
        "links": [{"id": "AB", "start": "A", "end": "B", "EI": 1.0}, {"id": "BC", "start": "B", "end": "C", "EI": 2.0},
                  {"id": "DC", "start": "D", "end": "C", "EI": 1.0}],
        "loads": [{"joint": "B", "Fx": 5.0, "M": 0.5}],
        "solver": {"tol": 1e-8},
    }


def _ladder(cells: int = 3) -> dict:
    """Ladder frame of square cells (rails along +x, rungs), clamped at the left, a force at the free corner."""
    s = 1.0 / cells
    joints = []
    for k in range(cells + 1):
        g = {"ground": "fixed"} if k == 0 else {}
        joints += [{"id": f"B{k}", "x": k * s, "y": 0.0, **g}, {"id": f"T{k}", "x": k * s, "y": s, **g}]
    links = [{"id": f"L{r}{k}", "start": f"{r}{k - 1}", "end": f"{r}{k}", "EI": 1.0}
             for r in "BT" for k in range(1, cells + 1)]
    links += [{"id": f"R{k}", "start": f"B{k}", "end": f"T{k}", "EI": 1.0} for k in range(1, cells + 1)]
    return {"name": f"ladder-{cells}", "joints": joints, "links": links,
            "loads": [{"joint": f"T{cells}", "Fy": -2.0}], "solver": {"tol": 1e-8}}


def base_specs() -> list[tuple[str, dict]]:
    """The specs that the mutations start from, as ``(name, spec)``.

    Returns
    -------
    list of (str, dict)
        Every static JSON spec in ``examples/`` (file name; ``description`` and ``reference`` dropped, they do
        not reach the solver; the dynamic ones have their own fuzz, ``tests/dynamics/test_fuzz_dynamics.py``)
        and the generated chains, frame and ladder.
    """
    bases = []
    for path in sorted(EXAMPLES.glob("*.json")):
        spec = json.loads(path.read_text())
        if spec.get("analysis") == "dynamic":
            continue
        spec.pop("description", None)
        spec.pop("reference", None)
        bases.append((path.name, spec))
    for gen in (_chain(20), _chain(50), _chain(100), _chain(30, arcs=True, load=-3.0), _portal(), _ladder(3)):
        bases.append((f"generated:{gen['name']}", gen))
    return bases


# ---------------------------------------------------------------------------------------------- mutations

Path_ = tuple[str | int, ...]
_SKIP_KEYS = {"description", "reference", "name"}

SPECIAL_NUMBERS: list[Any] = [0, 0.0, -1.0, 1.0, 1e300, -1e300, 1e-300, -1e-300, 5e-324, 10**50, -(10**50),
                              10**400, 1.7976931348623157e308, 1e-12, 1e12, 2**53 + 1]
SCALES = [-1.0, 0.5, 2.0, 10.0, 1e3, 1e6, 1e-3, 1e-6, 1.0 + 1e-12, 1e100, 1e-100]
LOAD_SCALES = [0.1, 3.0, 10.0, 30.0, 100.0, -1.0, -10.0, 1e-9, 1e6, 0.0]
WRONG_TYPES: list[Any] = [None, "1.0", [1.0], {}, True, "u", ""]

ETA_FORMULAS = [
    "u**1e308", "1e400*u", "sin(", "0.2*sin(2*pi*u)", "u/0", "1/u", "log(u)", "sqrt(u-2)", "exp(1000*u)",
    "1e300*exp(-u)", "0*u", "u", "-3*u**2", "cos(1e300*u)", "pi", "u**u", "(u-0.5)**-1", "tanh(1e3*(u-0.5))",
    "__import__('os')", "2**10000", "0.5*(1-u)^3", "1" + "0" * 309 + "*u", "(" * 60 + "u" + ")" * 60,
    "+".join(f"0.001*sin({k}*u)" for k in range(1, 24)), "+".join(f"0.001*sin({k}*u)" for k in range(1, 40)),
    "arcsin(2*u)", "1e-300*u", "5e-324", "-u+u", "sinh(800*u)", "1.6*cos(5*pi*u)", "3*pi*u",
]
LOAD_FORMULAS = ["1-u", "2*(1-u)", "sin(pi*u)", "-u**2", "1e300*u", "1/u", "exp(50*u)", "u/0", "0*u",
                 "1e6*(1-u)", "-0.5", "sin(", "cos(40*pi*u)", "5e-324*u"]
TAPERS: list[Any] = ["1+u", "0*u", "-1", "1e-300", "exp(-1000*u)", "(1-0.5*u)**3", 0.5, 2.0, 0.0, -1.0, 1e300,
                     "1/(u-0.5)", "1-u"]


@dataclass
class Case:
    """One fuzz case: a mutated spec and how it was made.

    Attributes
    ----------
    seed, index : int
        ``default_rng([seed, index])`` made it; :func:`make_case` makes it again.
    base : str
        The base spec (an example file name, or ``generated:<name>``).
    mutations : list of str
        What was changed, in order.
    spec : dict
        The spec given to ``solve()``.
    """

    seed: int
    index: int
    base: str
    mutations: list[str]
    spec: dict = field(repr=False)


def _paths(obj: Any, pick: Callable[[Any], bool], path: Path_ = ()) -> Iterator[Path_]:
    """Paths (depth first, skipping ``_SKIP_KEYS``) of the values in ``obj`` for which ``pick`` holds."""
    if pick(obj):
        yield path
    if isinstance(obj, dict):
        for k, v in obj.items():
            if k not in _SKIP_KEYS:
                yield from _paths(v, pick, (*path, k))
    elif isinstance(obj, list):
        for i, v in enumerate(obj):
            yield from _paths(v, pick, (*path, i))


def _numbers(obj: Any) -> Iterator[Path_]:
    """Paths of every number (not bool) in ``obj``."""
    return _paths(obj, lambda v: isinstance(v, int | float) and not isinstance(v, bool))


def _leaves(obj: Any) -> Iterator[Path_]:
    """Paths of every scalar (number, string, bool, None) in ``obj``."""
    return _paths(obj, lambda v: not isinstance(v, dict | list))


def _lists(obj: Any) -> Iterator[Path_]:
    """Paths of every non-empty list in ``obj``."""
    return _paths(obj, lambda v: isinstance(v, list) and bool(v))


def _get(obj: Any, path: Path_) -> Any:
    for p in path:
        obj = obj[p]
    return obj


def _set(obj: Any, path: Path_, value: Any) -> None:
    _get(obj, path[:-1])[path[-1]] = value


def _fmt_path(path: Path_) -> str:
    out = ""
    for p in path:
        out += f"[{p}]" if isinstance(p, int) else (f".{p}" if out else str(p))
    return out


def _short(v: Any) -> str:
    """A number's repr, huge integers as ``10**k``-ish."""
    if isinstance(v, int) and not isinstance(v, bool) and abs(v) > 10**17:
        return f"{'-' if v < 0 else ''}~10**{len(str(abs(v))) - 1}"
    text = repr(v)
    return text if len(text) <= 60 else text[:57] + "..."


def _pick(rng: np.random.Generator, seq: list[Any]) -> Any:
    return seq[int(rng.integers(len(seq)))]


def _dicts(spec: dict, key: str) -> list[dict]:
    items = spec.get(key)
    return [d for d in items if isinstance(d, dict)] if isinstance(items, list) else []


def _ids(spec: dict, key: str) -> list[str]:
    return [d["id"] for d in _dicts(spec, key) if isinstance(d.get("id"), str)]


def _as_float(v: Any, default: float = 1.0) -> float:
    try:
        f = float(v)
    except (TypeError, ValueError, OverflowError):
        return default
    return f if math.isfinite(f) else default


def _chord(spec: dict, link: dict) -> float:
    pos = {j.get("id"): (_as_float(j.get("x"), 0.0), _as_float(j.get("y"), 0.0)) for j in _dicts(spec, "joints")}
    a, b = pos.get(link.get("start")), pos.get(link.get("end"))
    return math.hypot(b[0] - a[0], b[1] - a[1]) if a and b else 1.0


def _load_scale(spec: dict) -> float:
    """A force of the size that bends the mechanism noticeably: EI / L^2 of a typical link."""
    links = _dicts(spec, "links")
    if not links:
        return 1.0
    link = links[0]
    ei = link.get("EI")
    if ei is None and isinstance(link.get("section"), dict):
        sec = link["section"]
        i2 = sec.get("I") or _as_float(sec.get("b"), 1.0) * _as_float(sec.get("h"), 1.0) ** 3 / 12.0
        ei = _as_float(sec.get("E"), 1.0) * _as_float(i2, 1.0)
    length = _as_float(link.get("length"), 0.0) or _chord(spec, link) or 1.0
    scale = abs(_as_float(ei, 1.0)) / length**2
    return scale if 1e-200 < scale < 1e200 else 1.0  # (mutated specs can hold anything)


def _m_number(spec: dict, rng: np.random.Generator) -> str | None:
    """A number anywhere in the spec scaled (x-1, x1e6, x1e100, ...) or replaced (0, 1e300, 5e-324, 10**400)."""
    paths = list(_numbers(spec))
    if not paths:
        return None
    path = _pick(rng, paths)
    old = _get(spec, path)
    if rng.random() < 0.5:
        factor = _pick(rng, SCALES)
        try:
            new = old * factor
        except OverflowError:  # a huge int times a float
            new = old * 10
        how = f"x{factor:g}"
    else:
        new, how = _pick(rng, SPECIAL_NUMBERS), "="
    _set(spec, path, new)
    return f"{_fmt_path(path)}: {_short(old)} {how} -> {_short(new)}"


def _m_wrong_type(spec: dict, rng: np.random.Generator) -> str | None:
    """A scalar replaced by a value of the wrong type (null, a string, a list, a dict, a bool)."""
    paths = list(_leaves(spec))
    if not paths:
        return None
    path = _pick(rng, paths)
    new = _pick(rng, WRONG_TYPES)
    _set(spec, path, new)
    return f"{_fmt_path(path)} -> {new!r}"


def _m_delete(spec: dict, rng: np.random.Generator) -> str | None:
    """An entry deleted from a list (mostly joints, links, loads; also coefficients, points, a slider)."""
    top = [p for p in _lists(spec) if p[0] in ("joints", "links", "loads") and len(p) == 1]
    paths = top * 3 + list(_lists(spec))
    if not paths:
        return None
    path = _pick(rng, paths)
    items = _get(spec, path)
    i = int(rng.integers(len(items)))
    gone = items.pop(i)
    what = gone.get("id", gone.get("joint")) if isinstance(gone, dict) else _short(gone)
    return f"delete {_fmt_path(path)}[{i}] ({what})"


def _m_duplicate(spec: dict, rng: np.random.Generator) -> str | None:
    """A joint, link or load given twice, or a link twinned in parallel under a new id."""
    key = _pick(rng, ["joints", "links", "loads"])
    items = spec.get(key)
    if not isinstance(items, list) or not items:
        return None
    i = int(rng.integers(len(items)))
    dup = copy.deepcopy(items[i])
    if key == "links" and isinstance(dup, dict) and rng.random() < 0.7:
        dup["id"] = f"{dup.get('id', 'L')}_twin"[:32]  # a second link in parallel, between the same joints
        items.append(dup)
        return f"parallel twin of links[{i}]"
    items.append(dup)
    return f"duplicate {key}[{i}] verbatim"


def _m_split_load(spec: dict, rng: np.random.Generator) -> str | None:
    """Split a joint load into two entries at the same joint with the same sum (or double it)."""
    loads = [ld for ld in _dicts(spec, "loads") if any(isinstance(ld.get(f), int | float) for f in ("Fx", "Fy", "M"))]
    if not loads:
        return None
    ld = _pick(rng, loads)
    comps = [f for f in ("Fx", "Fy", "M") if isinstance(ld.get(f), int | float) and not isinstance(ld.get(f), bool)]
    comp = _pick(rng, comps)
    v = float(ld[comp])
    if rng.random() < 0.3:  # the same entry twice: twice the load
        spec["loads"].append(copy.deepcopy(ld))
        return f"load at {ld.get('joint')} given twice (doubled)"
    t = float(_pick(rng, [0.5, -1.0, 2.0, 1e-9, float(rng.uniform(-1, 2))]))
    extra = {"joint": ld.get("joint"), comp: v - t * v}
    if ld.get("follower") and comp != "M":
        extra["follower"] = True
    ld[comp] = t * v
    spec["loads"].append(extra)
    return f"{comp} at {ld.get('joint')} split into {t * v:.6g} + {v - t * v:.6g}"


def _m_add_load(spec: dict, rng: np.random.Generator) -> str | None:
    """A load of random components (forces, moment, prescribed motions) at a random joint."""
    joints = _ids(spec, "joints")
    if not joints:
        return None
    jid = _pick(rng, joints)
    scale = _load_scale(spec)
    load: dict[str, Any] = {"joint": jid}
    for comp in rng.choice(["Fx", "Fy", "M", "dx", "dy", "rotation"], size=int(rng.integers(1, 3)), replace=False):
        if comp in ("dx", "dy"):
            load[str(comp)] = float(rng.normal(0.0, 0.1))
        elif comp == "rotation":
            load["rotation"] = float(rng.normal(0.0, 0.5))
        else:
            load[str(comp)] = float(rng.normal(0.0, 3.0 * scale))
    if "Fx" in load or "Fy" in load:
        load["follower"] = bool(rng.random() < 0.2)
    loads = spec.setdefault("loads", [])
    if not isinstance(loads, list):
        return None
    loads.append(load)
    return f"add load {load}"


def _m_scale_loads(spec: dict, rng: np.random.Generator) -> str | None:
    """Every load value scaled by one factor (0, -1, 1e-9 ... 1e6)."""
    factor = _pick(rng, LOAD_SCALES)
    n = 0
    for ld in _dicts(spec, "loads"):
        for f in ("Fx", "Fy", "M", "dx", "dy", "rotation"):
            if isinstance(ld.get(f), int | float) and not isinstance(ld.get(f), bool):
                try:
                    ld[f] = ld[f] * factor
                except OverflowError:
                    ld[f] = ld[f] * 10
                n += 1
    return f"every load value x{factor:g}" if n else None


def _m_joint(spec: dict, rng: np.random.Generator) -> str | None:
    """A joint's type flipped (clamped / revolute) or its ground changed (fixed, sliders, none, invalid)."""
    joints = _dicts(spec, "joints")
    if not joints:
        return None
    j = _pick(rng, joints)
    if rng.random() < 0.4:
        j["type"] = "revolute" if j.get("type", "clamped") == "clamped" else "clamped"
        return f"joint {j.get('id')} type -> {j['type']}"
    ground = _pick(rng, [None, "fixed", {"slider": [1.0, 0.0]}, {"slider": [0.0, 1.0]},
                         {"slider": [float(rng.normal()), float(rng.normal())]}, {"slider": [0.0, 0.0]},
                         {"slider": [1e-300, 0.0]}, "pinned"])
    if ground is None:
        j.pop("ground", None)
    else:
        j["ground"] = ground
    return f"joint {j.get('id')} ground -> {ground!r}"


def _m_move_joint(spec: dict, rng: np.random.Generator) -> str | None:
    """A joint moved a little (1e-9) to a lot (0.3): closed loops no longer close."""
    joints = _dicts(spec, "joints")
    if not joints:
        return None
    j = _pick(rng, joints)
    d = float(_pick(rng, [1e-9, 1e-4, 1e-2, 0.3])) * rng.normal(size=2)
    j["x"] = _as_float(j.get("x"), 0.0) + float(d[0])
    j["y"] = _as_float(j.get("y"), 0.0) + float(d[1])
    return f"joint {j.get('id')} moved by ({d[0]:.3g}, {d[1]:.3g})"


def _m_swap(spec: dict, rng: np.random.Generator) -> str | None:
    """A link's start and end joints swapped."""
    links = _dicts(spec, "links")
    if not links:
        return None
    ln = _pick(rng, links)
    ln["start"], ln["end"] = ln.get("end"), ln.get("start")
    return f"link {ln.get('id')} start/end swapped"


def _random_shape(rng: np.random.Generator) -> dict:
    kind = _pick(rng, ["straight", "arc", "fourier", "poly", "expr", "expr", "points"])
    if kind == "arc":
        sweep = _pick(rng, [0.0, 1e-12, 0.5, -1.0, 3.0, 6.28, 2 * math.pi - 1e-8, -6.0, 1e300,
                            float(rng.uniform(-3, 3))])
        return {"type": "arc", "sweep": sweep}
    if kind == "fourier":
        n = int(_pick(rng, [1, 2, 5, 50, 51]))
        return {"type": "fourier", "sine": [float(x) for x in rng.normal(0.0, _pick(rng, [0.05, 0.5, 5.0]), n)]}
    if kind == "poly":
        n = int(_pick(rng, [1, 3, 20, 21]))
        return {"type": "poly", "coeffs": [float(x) for x in rng.normal(0.0, _pick(rng, [0.05, 0.5, 5.0]), n)]}
    if kind == "expr":
        return {"type": "expr", "eta": _pick(rng, ETA_FORMULAS)}
    if kind == "points":
        n = int(_pick(rng, [1, 3, 10]))
        return {"type": "points", "xy": [[float(a), float(b)] for a, b in rng.uniform(-0.2, 1.2, (n, 2))]}
    return {"type": "straight"}


def _m_shape(spec: dict, rng: np.random.Generator) -> str | None:
    """A link's shape, eta frame, taper or length replaced (formulas from ``ETA_FORMULAS``, ``TAPERS``)."""
    links = _dicts(spec, "links")
    if not links:
        return None
    ln = _pick(rng, links)
    roll = rng.random()
    if roll < 0.6:
        ln["shape"] = _random_shape(rng)
        return f"link {ln.get('id')} shape -> {json.dumps(ln['shape'])[:120]}"
    if roll < 0.7:
        ln["eta_frame"] = "global" if ln.get("eta_frame", "chord") == "chord" else "chord"
        return f"link {ln.get('id')} eta_frame -> {ln['eta_frame']}"
    if roll < 0.85:
        ln["taper"] = _pick(rng, TAPERS)
        return f"link {ln.get('id')} taper -> {ln['taper']!r}"
    factor = float(_pick(rng, [0.5, 0.999999, 1.0, 1.0 + 1e-9, 1.01, 1.5, 2.0, 10.0, 1e-300]))
    ln["length"] = _chord(spec, ln) * factor
    return f"link {ln.get('id')} length -> chord x {factor:g}"


def _m_rigid(spec: dict, rng: np.random.Generator) -> str | None:
    """A link made rigid, or compliant (with EI = 1 when it had no stiffness)."""
    links = _dicts(spec, "links")
    if not links:
        return None
    ln = _pick(rng, links)
    ln["rigid"] = not ln.get("rigid", False)
    if not ln["rigid"] and ln.get("EI") is None and ln.get("section") is None:
        ln["EI"] = 1.0
    return f"link {ln.get('id')} rigid -> {ln['rigid']}"


def _section_for(ln: dict, spec: dict, rng: np.random.Generator, rho: float | None = None) -> dict:
    """A rectangle section with about the link's EI (and mass, when ``rho`` is given)."""
    length = _as_float(ln.get("length"), 0.0) or _chord(spec, ln) or 1.0
    ei = _as_float(ln.get("EI"), 1.0)
    if isinstance(ln.get("section"), dict):
        sec = dict(ln["section"])
    else:
        h = length * float(_pick(rng, [0.002, 0.01, 0.05, 0.25]))
        b = 5.0 * h
        sec = {"E": ei / (b * h**3 / 12.0), "b": b, "h": h}
    if rng.random() < 0.4:
        sec["nu"] = float(_pick(rng, [0.3, 0.0, 0.49, -0.99]))
    if rng.random() < 0.2:
        sec["kappa"] = float(_pick(rng, [5.0 / 6.0, 1.0, 1e-6]))
    if rho is not None:
        sec["rho"] = rho
    return sec


def _m_section(spec: dict, rng: np.random.Generator) -> str | None:
    """A link's EI replaced by a rectangle section of about the same EI (sometimes nu, kappa, EA)."""
    links = [ln for ln in _dicts(spec, "links") if not ln.get("rigid")]
    if not links:
        return None
    ln = _pick(rng, links)
    sec = _section_for(ln, spec, rng)
    ln.pop("EI", None)
    ln["section"] = sec
    if rng.random() < 0.3:
        ln["EA"] = float(_pick(rng, [1e3, 1.0, 1e12]))
    return f"link {ln.get('id')} section -> {json.dumps(ln['section'])[:120]}"


SOLVER_CHOICES: dict[str, list[Any]] = {
    "segments": [1, 2, 8, 50, 400, 401, 0],
    "steps": [1, 2, 10, 100, 1000, 4000, 4001],
    "tol": [1e-13, 1e-12, 1e-10, 1e-6, 1e-4, 1e-2, 1e-14, 0.1],
    "time_limit": [0.5, 0.5, 0.01, 1e-9, 2.0, 1e-300, 1e300, 0.0],
    "method": ["gmsm", "gsm", "bounded-gn", "newton"],
    "integrator": ["dop853", "dopri5", "rk4", "series2", "series5", "series7", "euler"],
    "model": ["auto", "elastica", "extensible", "reissner", "timoshenko", "thesis-shear"],
    "max_iterations": [1, 2, 5, 1000],
    "continuation": [False, True],
    "closure_tol": [1e-12, 1e-3, 0.05],
    "stability": [False, True],
    "stable_path": [False, True],
}


def _m_solver(spec: dict, rng: np.random.Generator) -> str | None:
    """One to three solver options set from ``SOLVER_CHOICES`` (valid and invalid values)."""
    opts = spec.get("solver")
    if not isinstance(opts, dict):
        opts = spec["solver"] = {}
    keys = rng.choice(sorted(SOLVER_CHOICES), size=int(rng.integers(1, 4)), replace=False)
    done = []
    for key in keys:
        opts[str(key)] = _pick(rng, SOLVER_CHOICES[str(key)])
        done.append(f"{key}={opts[str(key)]!r}")
    return "solver " + ", ".join(done)


def _m_line_load(spec: dict, rng: np.random.Generator) -> str | None:
    """A line load on a link: qx, qy (numbers or formulas) and a follower pressure."""
    links = _dicts(spec, "links")
    if not links:
        return None
    ln = _pick(rng, links)
    length = _as_float(ln.get("length"), 0.0) or _chord(spec, ln) or 1.0
    q = _load_scale(spec) / length * float(_pick(rng, [0.1, 1.0, 5.0, 30.0]))
    ll: dict[str, Any] = {}
    for comp in ("qx", "qy", "normal"):
        if rng.random() < 0.45:
            roll = rng.random()
            if comp != "normal" and roll < 0.3:
                ll[comp] = _pick(rng, LOAD_FORMULAS)
            elif roll < 0.9:
                ll[comp] = float(rng.normal(0.0, q))
            else:
                ll[comp] = _pick(rng, SPECIAL_NUMBERS)
    if not ll:
        ll["qy"] = -q
    ln["line_load"] = ll
    return f"link {ln.get('id')} line_load -> {_short(ll)}"


def _m_follower(spec: dict, rng: np.random.Generator) -> str | None:
    """A load made a follower load (an Fy added when it has no force, mostly)."""
    loads = _dicts(spec, "loads")
    if not loads:
        return None
    ld = _pick(rng, loads)
    ld["follower"] = True
    if ld.get("Fx") is None and ld.get("Fy") is None and rng.random() < 0.7:
        ld["Fy"] = _load_scale(spec)
        return f"load at {ld.get('joint')}: follower, Fy {ld['Fy']:.3g} added"
    return f"load at {ld.get('joint')}: follower"


def _m_gravity(spec: dict, rng: np.random.Generator) -> str | None:
    """Gravity, and a mass density on a random choice of links (sections made for compliant ones)."""
    links = _dicts(spec, "links")
    if not links:
        return None
    g = _pick(rng, [[0.0, -9.81], [9.81, 0.0], [0.0, -1e4], [0.0, 1e300], [0.0, 0.0], [3.0, -4.0]])
    spec["gravity"] = g
    chosen = [ln for ln in links if rng.random() < 0.6] or [links[0]]
    rho = float(_pick(rng, [7850.0, 1000.0, 1e6, 1e-300]))
    for ln in chosen:
        if ln.get("rigid") and rng.random() < 0.5:
            ln["section"] = {"E": 1.0, "I": 1.0, "b": 0.01, "h": 0.01, "rho": rho}
            continue
        if not ln.get("rigid"):
            ln["section"] = _section_for(ln, spec, rng, rho)
            ln.pop("EI", None)
    return f"gravity {g}, rho {rho:g} on links {[ln.get('id') for ln in chosen][:8]}"


def _m_units(spec: dict, rng: np.random.Generator) -> str | None:
    """Other units (and an invalid one now and then)."""
    spec["units"] = {"length": _pick(rng, ["m", "cm", "mm", "um", "in", "km"]),
                     "force": _pick(rng, ["N", "kN", "mN", "uN", "lbf"])}
    return f"units -> {spec['units']}"


def _m_analysis(spec: dict, rng: np.random.Generator) -> str | None:
    """Forward made inverse and back."""
    spec["analysis"] = "forward" if spec.get("analysis") == "inverse" else "inverse"
    return f"analysis -> {spec['analysis']}"


MUTATIONS: list[tuple[Callable[[dict, np.random.Generator], str | None], float]] = [
    (_m_number, 3.0), (_m_wrong_type, 0.4), (_m_delete, 1.0), (_m_duplicate, 1.0), (_m_split_load, 2.0),
    (_m_add_load, 1.5), (_m_scale_loads, 2.5), (_m_joint, 1.5), (_m_move_joint, 0.7), (_m_swap, 1.0),
    (_m_shape, 2.5), (_m_rigid, 0.7), (_m_section, 1.0), (_m_solver, 2.5), (_m_line_load, 2.5),
    (_m_follower, 1.5), (_m_gravity, 1.5), (_m_units, 0.4), (_m_analysis, 0.3),
]


def _cost(spec: dict) -> float:
    """Integration steps a solve with the spec's fixed ``segments`` / ``steps`` asks for (a rough count)."""
    opts = spec.get("solver") if isinstance(spec.get("solver"), dict) else {}
    seg, steps = opts.get("segments"), opts.get("steps")
    if not isinstance(seg, int | float) and not isinstance(steps, int | float):
        return 0.0
    n = len(_dicts(spec, "links"))
    return n * _as_float(seg if isinstance(seg, int | float) else 8, 8.0) * _as_float(
        steps if isinstance(steps, int | float) else 100, 100.0)


_BASES: list[tuple[str, dict]] | None = None


def make_case(seed: int, index: int) -> Case:
    """Case ``index`` of ``seed``: a base spec and one to three mutations from ``default_rng([seed, index])``.

    Parameters
    ----------
    seed, index : int

    Returns
    -------
    Case
    """
    global _BASES
    if _BASES is None:
        _BASES = base_specs()
    rng = np.random.default_rng([seed, index])
    name, base = _BASES[int(rng.integers(len(_BASES)))]
    spec = copy.deepcopy(base)
    done: list[str] = []
    weights = np.array([w for _, w in MUTATIONS])
    want = int(rng.integers(1, 4))
    for _ in range(8 * want):
        if len(done) == want:
            break
        fn = MUTATIONS[int(rng.choice(len(MUTATIONS), p=weights / weights.sum()))][0]
        before = copy.deepcopy(spec)
        try:
            what = fn(spec, rng)
        except Exception:  # noqa: BLE001 - a helper met what an earlier mutation made (a huge number, a dict id)
            spec, what = before, None
        if what is not None:
            done.append(what)
    opts = spec.get("solver")
    if _cost(spec) > COST_GUARD and isinstance(opts, dict) and opts.get("time_limit") is None:
        opts["time_limit"] = GUARD_TIME_LIMIT
        done.append(f"solver time_limit={GUARD_TIME_LIMIT:g} (cost guard)")
    return Case(seed, index, name, done, spec)


def make_cases(n: int, seed: int = 0) -> list[Case]:
    """Cases ``0 .. n-1`` of ``seed`` (see :func:`make_case`).

    Parameters
    ----------
    n : int
    seed : int, optional

    Returns
    -------
    list of Case
    """
    return [make_case(seed, i) for i in range(n)]


# ------------------------------------------------------------------------------------- checks of a result


def _float(v: Any) -> float:
    try:
        return float(v)
    except (TypeError, ValueError, OverflowError):
        return math.nan


def balance(spec: dict, res: Any) -> dict[str, float]:
    """Global equilibrium of a forward result: the sums that must vanish and what they may be off by.

    Forces and moments about the origin of the reactions, the joint loads (a follower force turned by the
    joint's ``rotation``), the dead line loads and self-weight (Simpson's rule on the link samples at the
    deformed positions, formulas by the spec's own parser) and the follower pressures (``P (-dy, dx)`` over
    the deformed link: exact from its end points).  The sums may be off by

    - ``EQ_REL`` times the sum of the magnitudes of their terms (rounding), and the result's own Newton
      residual (scaled: times ``F_ref`` and ``F_ref L_ref``) once per joint, whose rows the sums combine (the
      iteration stops at a residual that grows with tol: 1e-5 at tol 1e-2);
    - ``EQ_FLOOR`` times the solver's own scales ``F_ref = EI_ref / L_ref^2`` and ``F_ref`` times the size
      of the mechanism (rounding when the loads are zero or tiny);
    - the quadrature error of the check's own integrals (Simpson's rule on the samples against the
      trapezoidal rule and against Simpson on every other sample);
    - the accuracy the solve was asked for, where a term depends on the deformed state: ``tol`` times the
      follower forces and pressures (their direction or size moves with the angles and positions, whose
      error the ``error_estimate <= tol`` bounds, relative to ``L_ref``) and ``tol (size + L_ref)`` times
      the follower and distributed forces in the moment (their points of application move).

    A point load at a joint balances to rounding at any tol: the moment of a link's constant end forces
    is a linear invariant of its ODE, which Runge-Kutta schemes keep exactly.

    Parameters
    ----------
    spec : dict
        The spec as solved (valid: ``solve()`` accepted it).
    res : solver.Result
        Its converged forward result.

    Returns
    -------
    dict
        ``fx, fy, mz``: the sums; ``force_scale, moment_scale``: the sums of the magnitudes of their terms;
        ``allowed_f, allowed_m``: how far from zero they may be.
    """
    from scipy.integrate import simpson, trapezoid

    from solver._expr import parse_formula
    from solver._solve import cached_model
    from solver._units import FORCE_UNITS, LENGTH_UNITS

    units = spec.get("units") or {}
    lu = LENGTH_UNITS[units.get("length", "m")]
    per_si = FORCE_UNITS[units.get("force", "N")] / lu  # N/m per spec unit of a line load
    fx = fy = mz = 0.0
    fs = ms = quad_f = quad_m = 0.0
    turning = 0.0  # magnitudes of the forces whose direction follows the deformation
    moving = 0.0   # ... and of those whose point of application moves with it (distributed, follower)
    joints = {j.id: j for j in res.joints}
    for r in res.reactions:
        j = joints[r.joint]
        fx, fy = fx + r.Fx, fy + r.Fy
        mz += r.M + j.x * r.Fy - j.y * r.Fx
        fs += abs(r.Fx) + abs(r.Fy)
        ms += abs(r.M) + abs(j.x * r.Fy) + abs(j.y * r.Fx)
    for ld in spec.get("loads", []):
        j = joints[ld["joint"]]
        lx, ly = _float(ld.get("Fx") or 0.0), _float(ld.get("Fy") or 0.0)
        m = _float(ld.get("M") or 0.0)
        if ld.get("follower"):
            c, s = math.cos(j.rotation), math.sin(j.rotation)
            lx, ly = lx * c - ly * s, lx * s + ly * c
            turning += abs(lx) + abs(ly)
        fx, fy = fx + lx, fy + ly
        mz += m + j.x * ly - j.y * lx
        fs += abs(lx) + abs(ly)
        ms += abs(m) + abs(j.x * ly) + abs(j.y * lx)
    gravity = spec.get("gravity")
    for link, lr in zip(spec["links"], res.links, strict=True):
        ll = link.get("line_load") or {}
        sec = link.get("section") or {}
        weighs = bool(gravity) and sec.get("rho") is not None
        pressure = _float(ll.get("normal") or 0.0)
        if not (ll.get("qx") is not None or ll.get("qy") is not None or weighs or pressure):
            continue
        smp = lr.samples
        u, x, y = np.asarray(smp.u, float), np.asarray(smp.x, float), np.asarray(smp.y, float)

        def value(v: Any, u: np.ndarray = u) -> np.ndarray:
            return parse_formula(v)(u) if isinstance(v, str) else np.full_like(u, _float(v or 0.0))

        qx, qy = value(ll.get("qx")), value(ll.get("qy"))
        if weighs:
            area = sec.get("A")
            area = _float(area if area is not None else _float(sec.get("b", 0.0)) * _float(sec.get("h", 0.0)))
            area *= lu**2
            qx = qx + _float(sec["rho"]) * area * _float(gravity[0]) / per_si
            qy = qy + _float(sec["rho"]) * area * _float(gravity[1]) / per_si
        length = lr.length
        parts = (qx, qy, x * qy - y * qx)
        ix, iy, im = (length * float(simpson(f, x=u)) for f in parts)
        fx, fy, mz = fx + ix, fy + iy, mz + im
        dist = length * float(simpson(np.abs(qx) + np.abs(qy), x=u))
        fs += dist
        moving += dist
        ms += length * float(simpson(np.abs(x * qy) + np.abs(y * qx), x=u))
        # the quadrature error: Simpson against the trapezoidal rule and against Simpson on every other sample
        # (the samples need not be evenly spaced, where Simpson's rule loses order)
        tx, ty, tm = (length * float(trapezoid(f, x=u)) for f in parts)
        quad_f += abs(ix - tx) + abs(iy - ty)
        quad_m += abs(im - tm)
        if len(u) >= 5:
            hx, hy, hm = (length * float(simpson(f[::2], x=u[::2])) for f in parts)
            quad_f += abs(ix - hx) + abs(iy - hy)
            quad_m += abs(im - hm)
        if pressure:
            dxl, dyl = x[-1] - x[0], y[-1] - y[0]
            fx -= pressure * dyl
            fy += pressure * dxl
            mz += pressure * 0.5 * ((x[-1] ** 2 - x[0] ** 2) + (y[-1] ** 2 - y[0] ** 2))
            fs += abs(pressure) * (abs(dxl) + abs(dyl))
            ms += abs(pressure) * 0.5 * (x[-1] ** 2 + x[0] ** 2 + y[-1] ** 2 + y[0] ** 2)
            turning += abs(pressure) * length
    moving += turning
    model = cached_model(spec)[0]
    force_ref = model.F_ref / model.units.force
    l_ref = model.L_ref / model.units.length
    size = max([l_ref] + [max(abs(j.x), abs(j.y)) for j in res.joints])
    tol = res.tol
    resid = len(res.joints) * float(res.residual) if res.residual is not None and math.isfinite(res.residual) else 0.0
    allowed_f = EQ_REL * fs + EQ_FLOOR * force_ref + quad_f + tol * turning + resid * force_ref
    allowed_m = (EQ_REL * ms + EQ_FLOOR * force_ref * size + quad_m + tol * (size + l_ref) * moving
                 + resid * force_ref * l_ref)
    if model.spec.solver.integrator.startswith("series"):
        # the power series (App. D) takes m from the derivative of the truncated series of psi, and x, y from
        # its own series: the moment balance holds to the truncation error (within tol), not to rounding as
        # with a Runge-Kutta tableau, whose one quadrature gives m, x and y alike
        allowed_m += tol * ms
    return {"fx": fx, "fy": fy, "mz": mz, "force_scale": fs, "moment_scale": ms, "allowed_f": allowed_f,
            "allowed_m": allowed_m}


def _nonfinite(res: Any) -> list[str]:
    """Names of the non-finite joint, link end force, reaction and found-load values of a result."""
    bad = []
    for j in res.joints:
        for k in ("x", "y", "dx", "dy", "rotation"):
            if not math.isfinite(getattr(j, k)):
                bad.append(f"{j.id}.{k}")
        bad += [f"{j.id}.link_rotations[{k}]" for k, v in j.link_rotations.items() if not math.isfinite(v)]
    for ln in res.links:
        bad += [f"{ln.id}.{k}" for k in ("h", "v") if not math.isfinite(getattr(ln, k))]
    for r in res.reactions:
        bad += [f"reaction {r.joint}.{k}" for k in ("Fx", "Fy", "M") if not math.isfinite(getattr(r, k))]
    bad += [f"unknown {k}" for k, v in res.unknown_loads.items() if not math.isfinite(v)]
    return bad


def _frame(exc: BaseException) -> str:
    tb = traceback.extract_tb(exc.__traceback__)
    if not tb:
        return ""
    f = tb[-1]
    return f"{Path(f.filename).name}:{f.lineno} in {f.name}: {(f.line or '').strip()[:120]}"


def _crash(exc: BaseException, elapsed: float, where: str = "") -> dict:
    return {"outcome": "crash", "defects": ["crash"], "time": elapsed, "error": type(exc).__name__,
            "message": f"{where}{type(exc).__name__}: {str(exc)[:400]}", "frame": _frame(exc),
            "traceback": "".join(traceback.format_exception(exc))[-4000:]}


def _time_limit(spec: dict) -> float | None:
    """The time limit a solve of ``spec`` runs under: the validated spec's (the solver's default when the
    spec gives none), else the number given; None for none."""
    from solver import load_spec

    try:
        limit: Any = load_spec(copy.deepcopy(spec)).solver.time_limit
    except Exception:  # noqa: BLE001 - an invalid spec: the number it gives, if any
        opts = spec.get("solver")
        limit = opts.get("time_limit") if isinstance(opts, dict) else None
    if isinstance(limit, int | float) and not isinstance(limit, bool) and 0 < limit < math.inf:
        return float(limit)
    return None


def _overrun(spec: dict, out: dict) -> dict:
    """``out`` with the defect ``overrun`` added when the spec has a time limit and ``out["time"]`` exceeds it."""
    limit = _time_limit(spec)
    if limit is not None and out["time"] > limit + OVERRUN_SLACK:
        out["defects"].append("overrun")
        out["overrun"] = f"{out['time']:.2f} s with time_limit {limit:g} s"
    return out


def evaluate(spec: dict) -> dict:
    """Solve ``spec`` here and classify the outcome (a worker calls this; so can a debugger).

    Parameters
    ----------
    spec : dict

    Returns
    -------
    dict
        ``outcome`` (``spec_error``, ``converged``, ``failed`` or ``crash``), ``defects`` (a list of
        :data:`DEFECTS` names), ``message``, ``time`` (s), and per class the figures behind it.
    """
    import warnings

    from solver import SpecError, solve, warm_up

    warm_up()  # (compiling or loading the kernels is outside every time limit: solve() starts its clock after it)
    t0 = time.perf_counter()
    try:
        with warnings.catch_warnings():
            warnings.simplefilter("ignore")
            res = solve(copy.deepcopy(spec))
    except SpecError as exc:
        out = {"outcome": "spec_error", "defects": [], "time": time.perf_counter() - t0, "message": str(exc)[:300]}
        return _overrun(spec, out)
    except Exception as exc:  # noqa: BLE001 - any other exception is the finding
        return _overrun(spec, _crash(exc, time.perf_counter() - t0))
    elapsed = time.perf_counter() - t0
    out: dict[str, Any] = {"outcome": res.status, "defects": [], "time": elapsed, "message": res.message[:300],
                           "residual": res.residual, "error_estimate": res.error_estimate, "tol": res.tol}
    defects: list[str] = _overrun(spec, out)["defects"]
    try:
        with warnings.catch_warnings():
            warnings.simplefilter("ignore")
            res.compute_link_fields()
    except Exception as exc:  # noqa: BLE001 - the result's fields are the solver's too
        return {**out, **_crash(exc, elapsed, "computing the link fields: "), "defects": defects + ["crash"]}
    if res.status == "failed" and math.isnan(res.residual):
        defects.append("nan_failed")
    if res.status != "converged":
        return out
    bad = _nonfinite(res)
    est = res.error_estimate
    if bad:
        defects.append("bad_converged")
        out["bad_converged"] = f"non-finite values: {', '.join(bad[:6])}"
    elif est is None:
        defects.append("bad_converged")
        out["bad_converged"] = "converged without an error estimate"
    elif est is not None and not est <= res.tol:
        defects.append("bad_converged")
        out["bad_converged"] = f"error estimate {est:.3g} > tol {res.tol:g}"
    if bad or res.analysis != "forward":
        return out
    try:
        with warnings.catch_warnings(), np.errstate(all="ignore"):
            warnings.simplefilter("ignore")
            b = balance(spec, res)
    except Exception as exc:  # noqa: BLE001 - the check's own failure is reported as one
        return {**out, **_crash(exc, elapsed, "fuzz equilibrium check (not the solver): "),
                "defects": defects + ["crash"]}
    terms = [b[k] for k in b]
    if not all(math.isfinite(t) for t in terms):
        out["equilibrium_note"] = "inconclusive: a balanced term overflows"
        return out
    ratio = max(abs(b["fx"]) / b["allowed_f"], abs(b["fy"]) / b["allowed_f"], abs(b["mz"]) / b["allowed_m"])
    out["equilibrium_ratio"] = ratio
    if ratio > 1.0:
        defects.append("equilibrium")
        out["equilibrium"] = (f"sum Fx {b['fx']:.3g}, Fy {b['fy']:.3g} (allowed {b['allowed_f']:.2g}, force scale "
                              f"{b['force_scale']:.3g}), M {b['mz']:.3g} (allowed {b['allowed_m']:.2g}, moment "
                              f"scale {b['moment_scale']:.3g})")
    return out


# ------------------------------------------------------------------------------------------------ workers


def _worker(conn: Connection) -> None:
    """Worker process: warm up, then solve each ``(index, spec)`` received and send ``(index, outcome)``."""
    import warnings

    warnings.simplefilter("ignore")
    import solver

    solver.warm_up()
    conn.send(("ready", None))
    while True:
        msg = conn.recv()
        if msg is None:
            return
        index, spec = msg
        conn.send((index, evaluate(spec)))


@dataclass
class _Slot:
    proc: Any
    conn: Connection
    started: float
    ready: bool = False
    case: Case | None = None
    sent: float = 0.0


def _start(ctx: Any) -> _Slot:
    parent, child = ctx.Pipe()
    proc = ctx.Process(target=_worker, args=(child,), daemon=True)
    proc.start()
    child.close()
    return _Slot(proc, parent, time.monotonic())


def _stop(slot: _Slot) -> None:
    if slot.proc.is_alive():
        slot.proc.kill()
    slot.proc.join(5.0)
    slot.conn.close()


def _hang(case: Case, elapsed: float, timeout: float) -> dict:
    """The outcome of a spec without an answer within ``timeout``; with a shorter time limit, an overrun too."""
    out = {"outcome": "hang", "defects": ["hang"], "time": elapsed,
           "message": f"no answer within {timeout:g} s; worker killed"}
    return _overrun(case.spec, out)


def _row(case: Case, outcome: dict) -> dict:
    row = {"kind": "case", "seed": case.seed, "index": case.index, "base": case.base, "mutations": case.mutations,
           **outcome}
    if row["defects"]:
        row["spec"] = case.spec
    return row


def run_cases(cases: list[Case], *, workers: int = WORKERS, timeout: float = TIMEOUT,
              wall_limit: float = WALL_LIMIT, progress: Callable[[int, int], None] | None = None
              ) -> tuple[list[dict], bool]:
    """Run ``cases`` in ``workers`` spawned worker processes, each spec with a wall-clock ``timeout``.

    Parameters
    ----------
    cases : list of Case
    workers : int, optional
    timeout : float, optional
        Seconds a spec may take; a worker over it is killed (outcome ``hang``) and replaced.
    wall_limit : float, optional
        Seconds after which no new case starts and the cases still running are abandoned.
    progress : callable, optional
        Called as ``progress(done, total)`` after each case.

    Returns
    -------
    rows : list of dict
        One per case that ran, in case order (see :func:`evaluate`; with ``kind = "case"``, the case's
        ``seed``, ``index``, ``base``, ``mutations``, and its ``spec`` when it shows a defect).
    complete : bool
        Whether every case ran within ``wall_limit``.
    """
    if not cases:
        return [], True
    ctx = mp.get_context("spawn")
    t0 = time.monotonic()
    todo = list(reversed(cases))
    rows: dict[int, dict] = {}
    slots = [_start(ctx) for _ in range(max(1, min(workers, len(cases))))]

    def finish(slot: _Slot, outcome: dict) -> None:
        assert slot.case is not None
        rows[slot.case.index] = _row(slot.case, outcome)
        slot.case = None
        if progress is not None:
            progress(len(rows), len(cases))

    try:
        while True:
            now = time.monotonic()
            over = now - t0 > wall_limit
            for slot in slots:
                if slot.ready and slot.case is None and todo and not over:
                    slot.case = todo.pop()
                    slot.sent = time.monotonic()
                    try:
                        slot.conn.send((slot.case.index, slot.case.spec))
                    except (BrokenPipeError, OSError):
                        pass  # the worker died: its sentinel says so below
            busy = [s for s in slots if s.case is not None or not s.ready]
            if over or (not todo and all(s.case is None for s in slots)):
                break
            deadlines = [(s.sent + timeout) if s.ready else (s.started + STARTUP_TIMEOUT) for s in busy]
            wait_for = max(0.0, min(min(deadlines, default=now + 1.0), t0 + wall_limit) - time.monotonic())
            wait([s.conn for s in busy] + [s.proc.sentinel for s in busy], timeout=wait_for + 0.01)
            for k, slot in enumerate(slots):
                got = None
                try:
                    if slot.conn.poll():
                        got = slot.conn.recv()
                except (EOFError, OSError):
                    got = None
                if got is not None:
                    if got[0] == "ready":
                        slot.ready = True
                    elif slot.case is not None and got[0] == slot.case.index:
                        finish(slot, got[1])
                    continue
                now = time.monotonic()
                if not slot.proc.is_alive():
                    code = slot.proc.exitcode
                    if slot.case is not None:
                        kind = "segfault" if code is not None and code < 0 else "crash"
                        finish(slot, {"outcome": kind, "defects": [kind], "time": now - slot.sent,
                                      "message": f"worker died with exit code {code}"})
                    elif not slot.ready:
                        raise RuntimeError(f"a fuzz worker died while starting (exit code {code})")
                    _stop(slot)
                    slots[k] = _start(ctx)
                elif slot.case is not None and now - slot.sent > timeout:
                    finish(slot, _hang(slot.case, now - slot.sent, timeout))
                    _stop(slot)
                    slots[k] = _start(ctx)
                elif not slot.ready and now - slot.started > STARTUP_TIMEOUT:
                    raise RuntimeError(f"a fuzz worker did not start within {STARTUP_TIMEOUT:g} s")
    finally:
        for slot in slots:
            if slot.proc.is_alive() and slot.ready and slot.case is None:
                try:
                    slot.conn.send(None)
                except (BrokenPipeError, OSError):
                    pass
                slot.proc.join(2.0)
            _stop(slot)
    return [rows[c.index] for c in cases if c.index in rows], len(rows) == len(cases)


# ---------------------------------------------------------------------------------------------- reporting


def counts(rows: list[dict]) -> dict[str, int]:
    """Cases per class: each case in its outcome class and in each defect class it shows.

    Parameters
    ----------
    rows : list of dict
        Case rows of :func:`run_cases`.

    Returns
    -------
    dict
        ``{class: count}`` for every name in :data:`CLASSES`.
    """
    out = dict.fromkeys(CLASSES, 0)
    for r in rows:
        if r.get("kind") != "case":
            continue
        out[r["outcome"]] += 1
        for d in r["defects"]:
            if d not in BASE_CLASSES:
                out[d] += 1
    return out


def examples(rows: list[dict], defect: str, limit: int = EXAMPLES_PER_CLASS) -> list[dict]:
    """The first ``limit`` case rows showing ``defect``.

    Parameters
    ----------
    rows : list of dict
    defect : str
        One of :data:`DEFECTS`.
    limit : int, optional

    Returns
    -------
    list of dict
    """
    return [r for r in rows if r.get("kind") == "case" and defect in r["defects"]][:limit]


def summarize(rows: list[dict], *, planned: int, seconds: float, seed: int, complete: bool) -> list[dict]:
    """The rows of a run: a summary, the count of every class, and the first examples of every defect.

    Parameters
    ----------
    rows : list of dict
        Case rows of :func:`run_cases`.
    planned : int
        Cases asked for.
    seconds : float
        Wall time of the run.
    seed : int
    complete : bool
        Whether every planned case ran.

    Returns
    -------
    list of dict
        ``kind`` ``"summary"``, then ``"count"`` rows (``class``, ``count``), then ``"example"`` rows (the
        case rows of :func:`examples`, with ``class``).
    """
    out: list[dict] = [{"kind": "summary", "specs": len(rows), "planned": planned, "seed": seed,
                        "seconds": seconds, "complete": complete, "workers": WORKERS, "timeout": TIMEOUT}]
    out += [{"kind": "count", "class": c, "count": n} for c, n in counts(rows).items()]
    for d in DEFECTS:
        out += [{**r, "kind": "example", "class": d} for r in examples(rows, d)]
    return out


def run(repeats: int = 30, seed: int = 0) -> list[dict]:
    """``cmech bench fuzz``: ``SPECS_PER_REPEAT * repeats`` cases of ``seed`` within ``WALL_LIMIT`` seconds.

    Parameters
    ----------
    repeats : int, optional
        30 (the default) makes 6000 specs.
    seed : int, optional

    Returns
    -------
    list of dict
        See :func:`summarize`.
    """
    n = SPECS_PER_REPEAT * max(1, repeats)
    t0 = time.monotonic()
    rows, complete = run_cases(make_cases(n, seed))
    return summarize(rows, planned=n, seconds=time.monotonic() - t0, seed=seed, complete=complete)


def _describe(r: dict) -> list[str]:
    lines = [f"- case {r['index']} (seed {r['seed']}), base `{r['base']}`; mutations: "
             + ("; ".join(r["mutations"]) or "none"),
             f"  - {r['outcome']}: {r['message']}"]
    for key in ("overrun", "bad_converged", "equilibrium", "frame"):
        if r.get(key):
            lines.append(f"  - {key}: {r[key]}")
    spec = r.get("spec")
    if spec is not None:
        text = json.dumps(spec, separators=(",", ":"))
        lines.append(f"  - spec: `{text}`" if len(text) <= MAX_SPEC_CHARS else
                     f"  - spec: {len(text)} characters of JSON (cmech bench fuzz -o FILE keeps it)")
    return lines


def format_rows(rows: list[dict]) -> str:
    """The counts per class as a table, then the first examples of every defect class.

    Parameters
    ----------
    rows : list of dict
        Rows of :func:`run` / :func:`summarize`.

    Returns
    -------
    str
    """
    summary = next((r for r in rows if r.get("kind") == "summary"), None)
    out = []
    if summary:
        note = "" if summary["complete"] else f" (stopped at the {WALL_LIMIT:g} s wall limit)"
        out.append(f"fuzz: {summary['specs']} of {summary['planned']} specs, seed {summary['seed']}, "
                   f"{summary['seconds']:.0f} s{note}")
    total = sum(r["count"] for r in rows if r.get("kind") == "count" and r["class"] in BASE_CLASSES) or 1
    out += ["", "| class | specs | share | defect |", "|---|---|---|---|"]
    for r in rows:
        if r.get("kind") == "count":
            out.append(f"| {r['class']} | {r['count']} | {100.0 * r['count'] / total:.1f} % | "
                       f"{'yes' if r['class'] in DEFECTS else ''} |")
    for d in DEFECTS:
        ex = [r for r in rows if r.get("kind") == "example" and r["class"] == d]
        if ex:
            out += ["", f"### {d}: first {len(ex)}"]
            for r in ex:
                out += _describe(r)
    return "\n".join(out)


def main(argv: list[str] | None = None) -> int:
    """``python -m benchmarks.fuzz``: any number of cases, printed as by ``cmech bench fuzz``."""
    p = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    p.add_argument("--specs", type=int, default=1000)
    p.add_argument("--seed", type=int, default=0)
    p.add_argument("--workers", type=int, default=WORKERS)
    p.add_argument("--timeout", type=float, default=TIMEOUT)
    p.add_argument("--wall-limit", type=float, default=WALL_LIMIT)
    p.add_argument("-o", "--output", default=None, help="write every case row (JSON) here")
    args = p.parse_args(argv)
    t0 = time.monotonic()
    rows, complete = run_cases(make_cases(args.specs, args.seed), workers=args.workers, timeout=args.timeout,
                               wall_limit=args.wall_limit)
    out = summarize(rows, planned=args.specs, seconds=time.monotonic() - t0, seed=args.seed, complete=complete)
    print(format_rows(out))
    if args.output:
        Path(args.output).write_text(json.dumps(rows, indent=1, default=repr))
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
