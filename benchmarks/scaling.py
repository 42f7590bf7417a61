"""Scaling study (issue 9, sections 3-4): solve time against the number of links, cmech against OpenSees
at equal accuracy, measured in the same run.

Scenes, each a function of the number of links N (model size 1, EI = 1 on every link, all joints clamped):

- **chain**: N straight links in a line along +x of total length 1, the first joint fixed, a tip force
  Fy = ``CHAIN_K`` (k = P L^2 / EI = 2: a large deflection, the tip turns by about 0.9 rad).  Every N
  poses the same elastica, so the answer does not depend on N.
- **ladder**: the structure of ``ladder_spec`` in ``tests/specs.py`` (two rails, rungs, square cells, B0 and
  T0 clamped to ground, a force Fy at the free top corner), scaled to total length 1 (cells of side
  1 / cells), N = 3 cells links.  The force Fy = -``LADDER_LOAD`` * cells puts an axial load index
  N_rail l^2 / EI of about ``LADDER_LOAD`` on the rail links at the root (a Vierendeel frame with
  inextensible rails deflects only by the bending of its members, so its axial forces, not its
  deflection, carry the nonlinearity; the tip moves by 0.1 .. 0.003).

Accuracy-matched timing at ``TARGET`` = 1e-6: the reference of every scene and size is cmech at tol 1e-12
(its convergence and error estimate are reported; for the smallest sizes it is also checked against
OpenSees at the finest mesh afforded, raw and Richardson-extrapolated).  The error of a solve is the
largest distance of a joint from its reference position (relative to the model size 1).  cmech runs at
the loosest tol in ``TOLS`` whose error is <= ``TARGET``, OpenSees (``peers.opensees_solve``) at the
fewest elements per link (1, 2, 4, ...) that reach it, within ``OS_MAX_ELEMENTS`` elements in all.

Times are medians: cmech *warm* is ``solve(spec)`` repeated on the same spec after one warm-up call (the
model cache holds the GCM tables and shooting problems, as in an editor drag, a sweep or a batch of load
cases); cmech *cold* is the first solve of a spec whose ``name`` is new (the cache key holds the whole
spec but the load values, so each builds its tables, shooting problems and factors anew); both with the
stability test on (the default) and off (``"solver": {"stability": false}``).  OpenSees rebuilds its
model on every call (``wipe`` to ``analyze``), with the number of load steps found by its first call.
The exponent p of time ~ N^p is the least-squares slope in log-log over ``FIT_RANGE`` links.

BLAS threads: the cold solve of 40- and 66-link chains with the solver's one-thread limit for small systems
(``solver/_threads.py``) on and off (``SMALL_SYSTEM_UNKNOWNS = -1``), and, in the full run, the 200- and
400-link chains with the limit forced on (``SMALL_SYSTEM_UNKNOWNS`` huge) against the default.

``run(repeats)`` is ``cmech bench scaling``; ``repeats < 10`` is the quick mode (sizes up to ~50 links, no
docs).  The full run writes ``docs/scaling.md`` and ``docs/img/scaling.png``.
"""

from __future__ import annotations

import contextlib
import datetime
import functools
import itertools
import math
import platform
import statistics
import sys
import time
from collections.abc import Callable, Iterator
from dataclasses import dataclass
from pathlib import Path

import numpy as np

import solver._stability as _stability
import solver._threads as _threads
from benchmarks import peers
from solver import Result, solve
from solver._solve import cached_model

ROOT = Path(__file__).resolve().parent.parent

TARGET = 1e-6
REF_TOL = 1e-12
REF_TOLS = [REF_TOL, 1e-11, 1e-10]               # the reference's tol, looser when REF_TOL does not converge
TOLS = [1e-4, 1e-5, 1e-6, 1e-7, 1e-8, 1e-9, 1e-10]
CHAIN_K = 2.0
LADDER_LOAD = 3.0
CHAIN_SIZES = [1, 2, 5, 10, 20, 50, 100, 200, 400]
LADDER_CELLS = [3, 7, 17, 33, 67, 133]          # 9, 21, 51, 99, 201, 399 links
QUICK_MAX_LINKS = 51
FIT_RANGE = (20, 400)
TARGET_EXPONENT = 1.2                             # issue 9: cmech's cost grows no faster than N^1.2 ...
TARGET_RATIO_UP_TO = 400                          # ... and beats OpenSees at equal accuracy up to 400 links
OS_MAX_ELEMENTS = 8192                            # OpenSees elements in all (elements per link x links)
OS_MAX_PER_LINK = 1024
OS_SLOW = 20.0                                    # s: an OpenSees solve slower than this ends the search
OS_CHECK_MAX_LINKS = 9                            # reference check against OpenSees up to this many links
OS_CHECK_ELEMENTS = 4096                          # elements in all of the finest check mesh (quick: 512)
BLAS_CHAINS = [40, 66]
BLAS_BIG_CHAINS = [200, 400]
METRIC = "largest joint position error / model size"


# --------------------------------------------------------------------------- scenes
def chain_spec(n: int, *, k: float = CHAIN_K, tol: float = 1e-8, name: str | None = None, **solver) -> dict:
    """``n`` straight links J0-J1-...-Jn of EI = 1 along +x, total length 1, clamped joints, J0 fixed,
    a tip force Fy = k (k = P L^2 / EI of the whole chain)."""
    joints = [{"id": f"J{i}", "x": i / n, "y": 0.0, "type": "clamped", "ground": "fixed" if i == 0 else None}
              for i in range(n + 1)]
    links = [{"id": f"L{i + 1}", "start": f"J{i}", "end": f"J{i + 1}", "EI": 1.0, "shape": {"type": "straight"}}
             for i in range(n)]
    return {"name": name or f"chain-{n}", "units": {"length": "m", "force": "N"}, "joints": joints, "links": links,
            "loads": [{"joint": f"J{n}", "Fy": k}], "solver": {"tol": tol, **solver}}


def ladder_spec(cells: int, *, load: float = LADDER_LOAD, tol: float = 1e-8, name: str | None = None,
                **solver) -> dict:
    """The ladder of ``tests/specs.py`` ``ladder_spec`` (rails B0..Bn, T0..Tn, rungs Bk-Tk for k >= 1, B0 and
    T0 fixed, all clamped, links listed bottom rail, top rail, rungs) with square cells of side 1 / cells
    (total length 1), EI = 1, and Fy = -load * cells at the free top corner Tn."""
    size = 1.0 / cells
    joints = []
    for i in range(cells + 1):
        g = "fixed" if i == 0 else None
        joints.append({"id": f"B{i}", "x": i * size, "y": 0.0, "type": "clamped", "ground": g})
        joints.append({"id": f"T{i}", "x": i * size, "y": size, "type": "clamped", "ground": g})
    links = [{"id": f"L{rail}{i}", "start": f"{rail}{i - 1}", "end": f"{rail}{i}", "EI": 1.0,
              "shape": {"type": "straight"}} for rail in "BT" for i in range(1, cells + 1)]
    links += [{"id": f"R{i}", "start": f"B{i}", "end": f"T{i}", "EI": 1.0, "shape": {"type": "straight"}}
              for i in range(1, cells + 1)]
    return {"name": name or f"ladder-{cells}", "units": {"length": "m", "force": "N"}, "joints": joints,
            "links": links, "loads": [{"joint": f"T{cells}", "Fy": -load * cells}], "solver": {"tol": tol, **solver}}


@dataclass
class Scene:
    name: str
    spec: Callable[..., dict]       # (size parameter, **solver options) -> spec
    params: list[int]               # size parameters (chain: links; ladder: cells)
    links: Callable[[int], int]     # size parameter -> links
    ea_length: float | None         # OpenSees EA reference length (peers.opensees_solve)
    about: str
    same_tip: Callable[[], tuple[float, float]] | None = None   # the tip every size must reach, if known


@functools.cache
def _one_link_tip() -> tuple[float, float]:
    res = solve(chain_spec(1, tol=REF_TOL))
    return res.joints[-1].x, res.joints[-1].y


SCENES = [
    Scene("chain", chain_spec, CHAIN_SIZES, lambda n: n, 1.0,
          f"N straight links in a line, total length 1, EI = 1 each, clamped joints, first joint fixed, tip force "
          f"Fy = {CHAIN_K:g} (k = P L^2 / EI = {CHAIN_K:g}); OpenSees EA = 1e10 EI / (1 m)^2", _one_link_tip),
    Scene("ladder", ladder_spec, LADDER_CELLS, lambda c: 3 * c, None,
          f"`ladder_spec` structure (tests/specs.py) scaled to length 1: square cells of side 1/cells, EI = 1, "
          f"B0 and T0 fixed, all joints clamped, Fy = -{LADDER_LOAD:g} cells at the free top corner (rail axial load "
          f"index ~{LADDER_LOAD:g} at the root); N = 3 cells links; OpenSees EA = 1e10 EI / l_link^2"),
]


# --------------------------------------------------------------------------- measuring
def _log(msg: str) -> None:
    print(msg, file=sys.stderr, flush=True)


def _positions_cmech(res: Result) -> dict[str, tuple[float, float]]:
    return {j.id: (j.x, j.y) for j in res.joints}


def _positions_os(out: dict) -> dict[str, tuple[float, float]]:
    return {k: (v["x"], v["y"]) for k, v in out["joints"].items()}


def _error(pos: dict[str, tuple[float, float]], ref: dict[str, tuple[float, float]]) -> float:
    return max(math.hypot(pos[k][0] - x, pos[k][1] - y) for k, (x, y) in ref.items())


def _times(fn: Callable[[], object], n: int, warm_up: bool = True) -> list[float]:
    if warm_up:
        fn()
    out = []
    for _ in range(n):
        t0 = time.perf_counter()
        fn()
        out.append(time.perf_counter() - t0)
    return out


MIN_REPEATS = 5


def _reps(repeats: int, links: int) -> int:
    """``repeats`` up to 20 links, then fewer (about repeats * 20 / links, at least min(repeats, MIN_REPEATS))."""
    return max(min(repeats, MIN_REPEATS), min(repeats, int(repeats * 20 / max(links, 1))))


_COLD = itertools.count()


def _cold_solve(make: Callable[[str], dict]) -> float:
    """Time of the first solve of a spec with a name never seen (a model-cache miss: new tables)."""
    spec = make(f"cold-{next(_COLD)}-{time.perf_counter_ns()}")
    t0 = time.perf_counter()
    res = solve(spec)
    dt = time.perf_counter() - t0
    if not res.converged:
        raise RuntimeError(f"cold solve failed: {res.message}")
    return dt


def _stats(prefix: str, times: list[float]) -> dict:
    return {f"{prefix}_ms": statistics.median(times) * 1e3, f"{prefix}_min_ms": min(times) * 1e3,
            f"{prefix}_max_ms": max(times) * 1e3}


def _opensees_search(scene: Scene, param: int, ref: dict, repeats: int) -> dict:
    links = scene.links(param)
    spec = scene.spec(param)
    out: dict = {"os_elements": None, "os_error": math.nan, "os_ms": math.nan, "os_steps": None, "os_note": ""}
    if not peers.opensees_available():
        out["os_note"] = "OpenSees not installed"
        return out
    tried = []
    e = 1
    while e <= OS_MAX_PER_LINK and e * links <= OS_MAX_ELEMENTS:
        t0 = time.perf_counter()
        try:
            r = peers.opensees_solve(spec, e, ea_length=scene.ea_length)
        except peers.OpenSeesFailed as exc:
            tried.append(f"{e}/link: failed ({exc})")
            e *= 2
            continue
        first = time.perf_counter() - t0
        err = _error(_positions_os(r), ref)
        tried.append(f"{e}/link: {err:.1e}")
        if err <= TARGET:
            steps = r["steps"]
            ts = _times(lambda e=e, steps=steps: peers.opensees_solve(spec, e, steps=steps,
                                                                        ea_length=scene.ea_length), repeats)
            out.update({"os_elements": e, "os_error": err, "os_steps": steps, **_stats("os", ts)})
            break
        out["os_error"] = min(err, out["os_error"]) if math.isfinite(out["os_error"]) else err
        if first > OS_SLOW:
            break
        e *= 2
    if out["os_elements"] is None:
        out["os_note"] = (f"does not reach {TARGET:g} within {OS_MAX_ELEMENTS} elements ({'; '.join(tried)})")
    out["os_tried"] = "; ".join(tried)
    return out


def _opensees_check(scene: Scene, param: int, ref: dict, quick: bool) -> dict:
    """The reference against OpenSees at the finest mesh afforded and its Richardson extrapolation
    (OpenSees' corotational elastic beam converges as h^2: x_R = (4 x_2e - x_e) / 3)."""
    links = scene.links(param)
    if links > OS_CHECK_MAX_LINKS or not peers.opensees_available():
        return {}
    budget = 512 if quick else OS_CHECK_ELEMENTS
    fine = 2 ** int(math.log2(budget // links))
    spec = scene.spec(param)
    try:
        a = _positions_os(peers.opensees_solve(spec, fine // 2, ea_length=scene.ea_length))
        b = _positions_os(peers.opensees_solve(spec, fine, ea_length=scene.ea_length))
    except peers.OpenSeesFailed as exc:
        return {"check_note": f"OpenSees check failed: {exc}"}
    rich = {k: ((4 * b[k][0] - a[k][0]) / 3, (4 * b[k][1] - a[k][1]) / 3) for k in b}
    return {"check_elements": fine, "check_error": _error(b, ref), "check_richardson_error": _error(rich, ref)}


def measure_size(scene: Scene, param: int, repeats: int, quick: bool = False) -> dict:
    links = scene.links(param)
    reps = _reps(repeats, links)
    t0 = time.perf_counter()
    ref_notes = []
    for ref_tol in REF_TOLS:   # tol 1e-12 first; a tighter tol than the model's rounding allows can fail
        ref_res = solve(scene.spec(param, tol=ref_tol))
        if ref_res.converged:
            break
        ref_notes.append(f"tol {ref_tol:g} failed: {ref_res.message}")
    row: dict = {"kind": "size", "scene": scene.name, "links": links, "param": param,
                 "joints": len(ref_res.joints), "unknowns": cached_model(scene.spec(param, tol=ref_tol))[0].n_unknowns,
                 "repeats": reps, "ref_tol": ref_tol, "ref_status": ref_res.status,
                 "ref_estimate": ref_res.error_estimate, "ref_note": "; ".join(ref_notes),
                 "ref_stable": None if ref_res.stability is None else ref_res.stability.stable}
    if not ref_res.converged:
        row["note"] = f"reference failed: {ref_res.message}"
        return row
    ref = _positions_cmech(ref_res)
    tip = ref_res.joints[-1]
    row["tip_dx"], row["tip_dy"] = tip.dx, tip.dy
    if scene.same_tip is not None:   # every chain poses the same elastica: its tip is that of one link
        x, y = scene.same_tip()
        row["tip_vs_one_link"] = math.hypot(tip.x - x, tip.y - y)
    row.update(_opensees_check(scene, param, ref, quick))
    # cmech: the loosest tol that reaches TARGET
    errors = {}
    chosen = None
    for tol in TOLS:
        res = solve(scene.spec(param, tol=tol))
        errors[tol] = _error(_positions_cmech(res), ref) if res.converged else math.inf
        if errors[tol] <= TARGET:
            chosen = tol
            break
    row["cmech_errors"] = {f"{t:g}": e for t, e in errors.items()}
    row["cmech_tol"] = chosen
    if chosen is None:
        row["note"] = f"cmech does not reach {TARGET:g} at tol {TOLS[-1]:g}"
        chosen = TOLS[-1]
    row["cmech_error"] = errors[chosen]
    on, off = scene.spec(param, tol=chosen), scene.spec(param, tol=chosen, stability=False)
    res_off = solve(off)
    row["cmech_error_nostab"] = _error(_positions_cmech(res_off), ref) if res_off.converged else math.inf
    solve(on)   # warm-up (off was solved above)
    warm_on: list[float] = []
    warm_off: list[float] = []
    cold_on: list[float] = []
    cold_off: list[float] = []
    for i in range(reps):   # interleaved, so that drifting machine load hits both alike
        for spec, acc in ((on, warm_on), (off, warm_off))[:: 1 if i % 2 == 0 else -1]:
            acc += _times(lambda spec=spec: solve(spec), 1, warm_up=False)
    for i in range(reps):
        for stab, acc in ((True, cold_on), (False, cold_off))[:: 1 if i % 2 == 0 else -1]:
            opts = {} if stab else {"stability": False}
            acc.append(_cold_solve(lambda name, opts=opts: scene.spec(param, tol=chosen, name=name, **opts)))
    row.update(_stats("warm", warm_on))
    row.update(_stats("warm_nostab", warm_off))
    row.update(_stats("cold", cold_on))
    row.update(_stats("cold_nostab", cold_off))
    row.update(_opensees_search(scene, param, ref, max(reps, min(repeats, 10))))
    for k in ("warm", "cold"):
        row[f"ratio_{k}"] = row["os_ms"] / row[f"{k}_ms"] if row["os_elements"] else math.nan
    row["seconds"] = time.perf_counter() - t0
    return row


def fit_exponent(links: list[int], ms: list[float], lo: int = FIT_RANGE[0], hi: int = FIT_RANGE[1]) -> float | None:
    """Least-squares slope of log(time) against log(links) over lo <= links <= hi (None: < 2 points)."""
    pts = [(n, t) for n, t in zip(links, ms, strict=True) if lo <= n <= hi and t > 0 and math.isfinite(t)]
    if len(pts) < 2:
        return None
    x, y = np.log([p[0] for p in pts]), np.log([p[1] for p in pts])
    return float(np.polyfit(x, y, 1)[0])


SERIES = {"warm": "cmech warm", "warm_nostab": "cmech warm, stability off", "cold": "cmech cold",
          "cold_nostab": "cmech cold, stability off", "os": "OpenSees at 1e-6"}


def fits(rows: list[dict]) -> list[dict]:
    out = []
    for scene in dict.fromkeys(r["scene"] for r in rows if r["kind"] == "size"):
        rs = [r for r in rows if r["kind"] == "size" and r["scene"] == scene and "warm_ms" in r]
        links = [r["links"] for r in rs]
        row: dict = {"kind": "fit", "scene": scene, "range": f"{FIT_RANGE[0]}-{FIT_RANGE[1]}",
                     "points": sum(FIT_RANGE[0] <= n <= FIT_RANGE[1] for n in links)}
        for key in SERIES:
            row[key] = fit_exponent(links, [r[f"{key}_ms"] for r in rs])
            # local exponents between consecutive sizes
            row[f"{key}_local"] = [
                (a["links"], b["links"], math.log(b[f"{key}_ms"] / a[f"{key}_ms"]) / math.log(b["links"] / a["links"]))
                for a, b in itertools.pairwise(rs)
                if math.isfinite(a[f"{key}_ms"]) and math.isfinite(b[f"{key}_ms"])]
        out.append(row)
    return out


PROFILE_PARTS = {"run_continuation": "compiled continuation + estimate (dense LU of the shooting Jacobian)",
                 "assess_stability": "stability test", "build_model": "GCM tables (cold only)",
                 "problem_for": "shooting problems (cold: build; warm: cache lookup)",
                 "build_result": "result"}


def breakdown(scene: Scene, param: int, tol: float) -> list[dict]:
    """Where one warm and one cold solve of the scene at ``param`` go (cProfile cumulative times)."""
    import cProfile
    import pstats

    out = []
    spec = scene.spec(param, tol=tol)
    solve(spec)
    for label, sp in (("warm", spec), ("cold", scene.spec(param, tol=tol, name=f"profile-{time.perf_counter_ns()}"))):
        prof = cProfile.Profile()
        t0 = time.perf_counter()
        prof.runcall(solve, sp)
        total = time.perf_counter() - t0
        st = pstats.Stats(prof).stats  # type: ignore[attr-defined]
        parts = {name: sum(v[3] for k, v in st.items() if k[2] == name) for name in PROFILE_PARTS}
        out.append({"kind": "profile", "scene": scene.name, "links": scene.links(param), "tol": tol, "solve": label,
                    "total_ms": total * 1e3, **{f"{k}_ms": v * 1e3 for k, v in parts.items()}})
    return out


def profile_table(rows: list[dict]) -> list[str]:
    out = ["| scene | links | solve | total ms (profiled) | " + " | ".join(PROFILE_PARTS.values()) + " |",
           "|---|---|---|---|" + "---|" * len(PROFILE_PARTS)]
    for r in rows:
        if r["kind"] == "profile":
            out.append(f"| {r['scene']} | {r['links']} | {r['solve']} | {r['total_ms']:.0f} | "
                       + " | ".join(f"{r[f'{k}_ms']:.0f} ({100 * r[f'{k}_ms'] / r['total_ms']:.0f}%)"
                                    for k in PROFILE_PARTS) + " |")
    return out


@contextlib.contextmanager
def _unknowns_limit(value: int) -> Iterator[None]:
    old = _threads.SMALL_SYSTEM_UNKNOWNS
    _threads.SMALL_SYSTEM_UNKNOWNS = value
    try:
        yield
    finally:
        _threads.SMALL_SYSTEM_UNKNOWNS = old


def blas_threads(reps: int, chains: list[int], variant: str, tol: float = 1e-8) -> list[dict]:
    """Cold (and warm) solve times of chains with the solver's one-BLAS-thread limit and without.

    ``variant="small"``: the default (limit on below ``SMALL_SYSTEM_UNKNOWNS``) against the limit off
    (``SMALL_SYSTEM_UNKNOWNS = -1``); ``"big"``: the limit forced on (``SMALL_SYSTEM_UNKNOWNS = 10**9``)
    against the default (these chains are above the limit or at it)."""
    default = _threads.SMALL_SYSTEM_UNKNOWNS
    modes = ({"one thread (default)": default, "limit off": -1} if variant == "small"
             else {"one thread (forced)": 10**9, "default": default})
    rows = []
    for n in chains:
        cold: dict[str, list[float]] = {m: [] for m in modes}
        warm: dict[str, list[float]] = {m: [] for m in modes}
        spec = chain_spec(n, tol=tol, name=f"blas-warm-{n}")
        solve(spec)   # its model is cached: the timed solves of it are warm
        for i in range(reps):
            for m in list(modes)[:: 1 if i % 2 == 0 else -1]:
                with _unknowns_limit(modes[m]):
                    cold[m].append(_cold_solve(lambda name, n=n: chain_spec(n, tol=tol, name=name)))
                    warm[m] += _times(lambda spec=spec: solve(spec), 1, warm_up=False)
        unknowns = cached_model(chain_spec(n, tol=tol))[0].n_unknowns
        for m in modes:
            rows.append({"kind": "blas", "variant": variant, "links": n, "unknowns": unknowns, "mode": m,
                         "limit": modes[m], "tol": tol, "repeats": reps, **_stats("cold", cold[m]),
                         **_stats("warm", warm[m])})
    return rows


def run(repeats: int = 30, *, chains: list[int] | None = None, ladders: list[int] | None = None,
        out_dir: Path | None = None, blas: bool = True) -> list[dict]:
    """The study; ``repeats < 10`` is the quick mode (sizes up to ``QUICK_MAX_LINKS`` links).  ``chains``
    (links) and ``ladders`` (cells) override the sizes.  The docs (``docs/scaling.md``,
    ``docs/img/scaling.png``) are written by the full run, or into ``out_dir`` when given."""
    quick = repeats < 10
    t_start = time.perf_counter()
    source = _source()   # at the start: the code this process imported
    solve(chain_spec(2))   # compile / load the kernels before any clock runs
    peers.opensees_available()
    rows: list[dict] = []
    for scene in SCENES:
        params = {"chain": chains, "ladder": ladders}[scene.name]
        if params is None:
            params = [p for p in scene.params if not quick or scene.links(p) <= QUICK_MAX_LINKS]
        for p in params:
            _log(f"scaling: {scene.name} {scene.links(p)} links ...")
            row = measure_size(scene, p, repeats, quick)
            rows.append(row)
            if "warm_ms" in row:
                _log(f"  tol {row['cmech_tol']} err {row['cmech_error']:.1e} warm {row['warm_ms']:.2f} ms "
                     f"(no stab {row['warm_nostab_ms']:.2f}) cold {row['cold_ms']:.2f} ms; OpenSees "
                     f"{row['os_elements']}/link {row['os_ms']:.2f} ms; {row['seconds']:.0f} s")
    rows += fits(rows)
    if not quick:
        _log("scaling: profile of the largest sizes ...")
        for scene in SCENES:
            big = [r for r in rows if r["kind"] == "size" and r["scene"] == scene.name and "warm_ms" in r]
            if big:
                r = max(big, key=lambda r: r["links"])
                rows += breakdown(scene, r["param"], r["cmech_tol"])
    if blas:
        _log("scaling: BLAS threads ...")
        rows += blas_threads(2 if quick else 9, BLAS_CHAINS, "small")
        if not quick:
            rows += blas_threads(3, BLAS_BIG_CHAINS, "big")
    rows.append({"kind": "meta", "quick": quick, "repeats": repeats, "seconds": time.perf_counter() - t_start,
                 "date": datetime.date.today().isoformat(), "machine": _machine(), "opensees": _opensees_version(),
                 "source": source})
    if out_dir is not None or not quick:
        out = Path(out_dir) if out_dir is not None else ROOT / "docs"
        (out / "img").mkdir(parents=True, exist_ok=True)
        chart(rows, out / "img" / "scaling.png")
        (out / "scaling.md").write_text(write_doc(rows))
        _log(f"scaling: wrote {out / 'scaling.md'} and {out / 'img' / 'scaling.png'}")
    return rows


# --------------------------------------------------------------------------- output
def _machine() -> str:
    import os

    return f"{platform.processor() or platform.machine()}, {os.cpu_count()} cores, python {platform.python_version()}"


def _source() -> str:
    """The commit measured, and whether solver/ had uncommitted changes."""
    import subprocess

    try:
        head = subprocess.run(["git", "rev-parse", "--short", "HEAD"], cwd=ROOT, capture_output=True, text=True,
                              check=True).stdout.strip()
        dirty = subprocess.run(["git", "status", "--porcelain", "solver"], cwd=ROOT, capture_output=True, text=True,
                               check=True).stdout.strip()
    except (OSError, subprocess.CalledProcessError):
        return "unknown source"
    return f"commit {head}" + (" with uncommitted changes in solver/" if dirty else "")


def _opensees_version() -> str:
    try:
        from importlib.metadata import version

        peers.opensees()
        return f"openseespy {version('openseespy')}"
    except Exception:  # noqa: BLE001
        return "OpenSees not installed"


def _f(v: float | None, fmt: str = ".2f") -> str:
    return "-" if v is None or (isinstance(v, float) and not math.isfinite(v)) else format(v, fmt)


def _x(v: float | None) -> str:
    return "-" if v is None or not math.isfinite(v) else (f"{v:.2f}x" if v < 10 else f"{v:.1f}x")


def _mm(r: dict, key: str) -> str:
    """Median (min) of a timed series, ms."""
    med, low = r.get(f"{key}_ms"), r.get(f"{key}_min_ms")
    if med is None or not math.isfinite(med):
        return "-"
    digits = 2 if med < 100 else 0
    return f"{med:.{digits}f} ({low:.{digits}f})"


def size_table(rows: list[dict]) -> list[str]:
    """Times as median (min) ms."""
    out = ["| scene | links | GCM unknowns | cmech tol | cmech error | warm ms | warm, stab. off | cold ms | "
           "cold, stab. off | OpenSees el./link | OpenSees error | OpenSees ms | OpenSees / warm | OpenSees / cold |",
           "|---|---|---|---|---|---|---|---|---|---|---|---|---|---|"]
    for r in rows:
        if r["kind"] != "size":
            continue
        if "warm_ms" not in r:
            out.append(f"| {r['scene']} | {r['links']} | {r['unknowns']} | {r.get('note', '')} |" + " |" * 10)
            continue
        os_el = r["os_elements"] if r["os_elements"] else f"not reached (best {_f(r['os_error'], '.1e')})"
        out.append(
            f"| {r['scene']} | {r['links']} | {r['unknowns']} | {r['cmech_tol']:g} | {r['cmech_error']:.1e} | "
            f"{_mm(r, 'warm')} | {_mm(r, 'warm_nostab')} | {_mm(r, 'cold')} | {_mm(r, 'cold_nostab')} | "
            f"{os_el} | {_f(r['os_error'], '.1e')} | {_mm(r, 'os')} | {_x(r['ratio_warm'])} | "
            f"{_x(r['ratio_cold'])} |")
    return out


def fit_table(rows: list[dict]) -> list[str]:
    out = ["| scene | points in " + f"{FIT_RANGE[0]}-{FIT_RANGE[1]} links | " + " | ".join(SERIES.values()) + " |",
           "|---|---|" + "---|" * len(SERIES)]
    for r in rows:
        if r["kind"] == "fit":
            out.append(f"| {r['scene']} | {r['points']} | " + " | ".join(_f(r[k]) for k in SERIES) + " |")
    return out


def local_table(rows: list[dict]) -> list[str]:
    out = ["| scene | links | cmech warm | cmech warm, stab. off | cmech cold | OpenSees |",
           "|---|---|---|---|---|---|"]
    for r in rows:
        if r["kind"] != "fit":
            continue
        loc = {k: {(a, b): p for a, b, p in r[f"{k}_local"]} for k in ("warm", "warm_nostab", "cold", "os")}
        for a, b in loc["warm"]:
            out.append(f"| {r['scene']} | {a} -> {b} | " + " | ".join(_f(loc[k].get((a, b))) for k in loc) + " |")
    return out


def blas_table(rows: list[dict]) -> list[str]:
    out = ["| chain links | GCM unknowns | BLAS | cold ms (median, min-max) | warm ms (median, min-max) | repeats |",
           "|---|---|---|---|---|---|"]
    for r in rows:
        if r["kind"] == "blas":
            out.append(f"| {r['links']} | {r['unknowns']} | {r['mode']} | {r['cold_ms']:.1f} "
                       f"({r['cold_min_ms']:.1f}-{r['cold_max_ms']:.1f}) | {r['warm_ms']:.1f} "
                       f"({r['warm_min_ms']:.1f}-{r['warm_max_ms']:.1f}) | {r['repeats']} |")
    return out


def check_table(rows: list[dict]) -> list[str]:
    out = ["| scene | links | reference: cmech at tol | error estimate | stable | tip dx, dy | "
           "tip against the 1-link chain | OpenSees finest (el./link): error | its Richardson extrapolation: error |",
           "|---|---|---|---|---|---|---|---|---|"]
    for r in rows:
        if r["kind"] != "size":
            continue
        chk = (f"{r['check_elements']}: {r['check_error']:.1e}" if "check_elements" in r
               else r.get("check_note", "-"))
        rich = f"{r['check_richardson_error']:.1e}" if "check_elements" in r else "-"
        tip = f"{r['tip_dx']:.4f}, {r['tip_dy']:.4f}" if "tip_dx" in r else "-"
        ref = f"{r['ref_tol']:g}: {r['ref_status']}" + (f" ({r['ref_note']})" if r.get("ref_note") else "")
        same = _f(r.get("tip_vs_one_link"), ".1e")
        out.append(f"| {r['scene']} | {r['links']} | {ref} | {_f(r['ref_estimate'], '.1e')} | "
                   f"{r['ref_stable']} | {tip} | {same} | {chk} | {rich} |")
    return out


def targets(rows: list[dict]) -> list[str]:
    out = []
    for f in (r for r in rows if r["kind"] == "fit"):
        p = f["warm"]
        if p is None:
            out.append(f"- {f['scene']}: no exponent (fewer than 2 sizes in {f['range']} links)")
        else:
            out.append(f"- {f['scene']}: cmech warm grows as N^{p:.2f} from {f['range']} links (cold N^"
                       f"{_f(f['cold'])}, stability off N^{_f(f['warm_nostab'])}; OpenSees N^{_f(f['os'])}): "
                       f"**{'met' if p <= TARGET_EXPONENT else 'not met'}** (target <= N^{TARGET_EXPONENT:g})")
        sizes = [r for r in rows if r["kind"] == "size" and r["scene"] == f["scene"] and "warm_ms" in r
                 and r["links"] <= TARGET_RATIO_UP_TO]
        slower = [r for r in sizes if r["os_elements"] and not r["ratio_warm"] > 1]
        if not sizes:
            continue
        if not slower:
            out.append(f"- {f['scene']}: cmech (warm) faster than OpenSees at 1e-6 at every size: **met**")
        else:
            lost = ", ".join(f"{r['links']} ({_x(r['ratio_warm'])})" for r in slower)
            out.append(f"- {f['scene']}: cmech (warm) faster than OpenSees at 1e-6 at every size up to "
                       f"{TARGET_RATIO_UP_TO} links: **not met**; OpenSees / cmech below 1 at {lost} links")
        # like for like: OpenSees tests no stability; cmech with its stability test off
        off = [r for r in sizes if r["os_elements"] and r.get("warm_nostab_ms") and r.get("os_ms")]
        slower_off = [r for r in off if not r["os_ms"] > r["warm_nostab_ms"]]
        if off:
            verdict = "**met**" if not slower_off else "**not met** at " + ", ".join(
                f"{r['links']} ({_x(r['os_ms'] / r['warm_nostab_ms'])})" for r in slower_off) + " links"
            worst = min(off, key=lambda r: r["os_ms"] / r["warm_nostab_ms"])
            out.append(f"- {f['scene']}, like for like (cmech's stability test off, as OpenSees has none): faster "
                       f"than OpenSees at every size: {verdict} (smallest margin "
                       f"{_x(worst['os_ms'] / worst['warm_nostab_ms'])} at {worst['links']} links)")
    return out


def format_rows(rows: list[dict]) -> str:
    meta = next((r for r in rows if r["kind"] == "meta"), {})
    parts = [f"scaling study{' (quick)' if meta.get('quick') else ''}: equal accuracy {TARGET:g} "
             f"({METRIC}), times in ms (medians)", "", *size_table(rows), "",
             f"fitted exponent p of time ~ N^p ({FIT_RANGE[0]}-{FIT_RANGE[1]} links):", *fit_table(rows), "",
             "local exponents:", *local_table(rows), "", "references:", *check_table(rows)]
    if any(r["kind"] == "profile" for r in rows):
        parts += ["", "where the largest solves go:", *profile_table(rows)]
    if any(r["kind"] == "blas" for r in rows):
        parts += ["", "BLAS threads (cold = first solve of a new structure):", *blas_table(rows)]
    parts += ["", "targets:", *targets(rows)]
    if meta:
        parts.append(f"\n{meta['seconds']:.0f} s")
    return "\n".join(parts)


def chart(rows: list[dict], path: Path) -> None:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    scenes = list(dict.fromkeys(r["scene"] for r in rows if r["kind"] == "size"))
    fig, axes = plt.subplots(1, len(scenes), figsize=(6.4 * len(scenes), 5.0), squeeze=False)
    style = {"warm": ("o", "-", "C0"), "warm_nostab": ("s", "--", "C0"), "cold": ("^", "-", "C2"),
             "os": ("D", "-", "C3")}
    for ax, scene in zip(axes[0], scenes, strict=True):
        rs = [r for r in rows if r["kind"] == "size" and r["scene"] == scene and "warm_ms" in r]
        f = next(r for r in rows if r["kind"] == "fit" and r["scene"] == scene)
        for key, (marker, ls, colour) in style.items():
            pts = [(r["links"], r[f"{key}_ms"]) for r in rs if math.isfinite(r[f"{key}_ms"])]
            if not pts:
                continue
            p = f[key]
            label = SERIES[key] + (f" (N^{p:.2f}, {f['range']} links)" if p is not None else "")
            ax.loglog(*zip(*pts, strict=True), marker=marker, ls=ls, color=colour, ms=5, lw=1.3, label=label)
        base = next((r for r in rs if r["links"] >= FIT_RANGE[0]), rs[0] if rs else None)
        if base is not None:
            n = np.array([base["links"], max(r["links"] for r in rs)], dtype=float)
            for q, ls in ((1.0, ":"), (TARGET_EXPONENT, "-.")):
                ax.loglog(n, base["warm_ms"] * (n / n[0]) ** q, color="grey", ls=ls, lw=1,
                          label=f"N^{q:g} (from cmech warm at {base['links']})")
        ax.set_xlabel("links N")
        ax.set_ylabel("median wall time per solve (ms)")
        ax.set_title(f"{scene}: time at equal accuracy {TARGET:g}")
        ax.grid(True, which="both", alpha=0.3)
        ax.legend(fontsize=7, loc="upper left")
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)


def reading(rows: list[dict]) -> list[str]:
    """What the numbers of this run say, generated from them."""
    sizes = [r for r in rows if r["kind"] == "size" and "warm_ms" in r]
    if not sizes:
        return []
    out = []
    loosest = [r for r in sizes if r["cmech_tol"] == TOLS[0]]
    worst = max(r["cmech_error"] for r in sizes)
    out.append(f"- Accuracy: cmech meets {TARGET:g} at the loosest tol tried ({TOLS[0]:g}) in {len(loosest)} of "
               f"{len(sizes)} sizes, with errors of at most {worst:.1e} there (the step-doubling check and the "
               "Richardson extrapolation make a loose tol far more accurate than asked), so its time is that of "
               "tol 1e-4 throughout; OpenSees needs the elements per link listed (about the same number of "
               "elements in all for the chain, as the mesh of the one elastica).")
    for f in (r for r in rows if r["kind"] == "fit"):
        rs = [r for r in sizes if r["scene"] == f["scene"]]
        loc = [p for a, b, p in f["warm_local"] if a >= FIT_RANGE[0]]
        loc_off = [p for a, b, p in f["warm_nostab_local"] if a >= FIT_RANGE[0]]
        if not loc:
            continue
        top = max(rs, key=lambda r: r["links"])
        flat = loc[0] < loc_off[0] - 0.5 if loc_off else False
        els = [r["os_elements"] * r["links"] for r in rs if r["os_elements"] and r["links"] >= FIT_RANGE[0]]
        out.append(
            f"- {f['scene']}: from {FIT_RANGE[0]} links up, cmech's local exponent is {_f(min(loc))} .. {_f(max(loc))} "
            f"with the stability test and {_f(min(loc_off), '.2f')} .. {_f(max(loc_off), '.2f')} without it"
            + (f" (the fitted N^{_f(f['warm'])} is flattered by the stability test, whose dense form up to "
               f"{getattr(_stability, 'DENSE_STABILITY_VARIABLES', '?')} discretized variables costs more at the "
               "first size of the range than its condensed form at the next)" if flat else "")
            + f"; OpenSees' time grows as N^{_f(f['os'])}"
            + (f", its mesh staying at {min(els)} .. {max(els)} elements in all" if els else "")
            + f". At {top['links']} links cmech takes {top['warm_ms']:.0f} ms warm and {top['cold_ms']:.0f} ms cold "
            f"against OpenSees' {top['os_ms']:.0f} ms ({_x(top['ratio_warm'])}).")
    stab = [(r["scene"], r["links"], 1.0 - r["warm_nostab_ms"] / r["warm_ms"]) for r in sizes]
    out.append("- The stability test's share of a warm solve (1 - time off / time on): "
               + ", ".join(f"{s} {n}: {100 * v:.0f}%" for s, n, v in stab) + ".")
    won = [r for r in sizes if r["os_elements"] and r["ratio_warm"] > 1]
    if won:
        out.append("- cmech (warm) is faster than OpenSees only at " + ", ".join(
            f"{r['scene']} {r['links']} ({_x(r['ratio_warm'])})" for r in won) + " links.")
    prof = [r for r in rows if r["kind"] == "profile"]
    for r in prof:
        if r["solve"] == "warm":
            out.append(f"- Profile, {r['scene']} {r['links']} links warm ({r['total_ms']:.0f} ms): the compiled "
                       f"continuation {100 * r['run_continuation_ms'] / r['total_ms']:.0f}%, the stability test "
                       f"{100 * r['assess_stability_ms'] / r['total_ms']:.0f}%.")
    blas = {(r["variant"], r["links"], r["mode"]): r for r in rows if r["kind"] == "blas"}
    for (variant, n, mode), r in blas.items():
        if variant == "small" and mode == "limit off":
            on = blas[(variant, n, "one thread (default)")]
            out.append(f"- BLAS, {n}-link chain cold: {on['cold_ms']:.1f} ms with the one-thread limit, "
                       f"{r['cold_ms']:.1f} ms without (slowest {on['cold_max_ms']:.0f} against "
                       f"{r['cold_max_ms']:.0f} ms).")
        if variant == "big" and mode == "default":
            on = blas[(variant, n, "one thread (forced)")]
            threads = "one thread" if r["unknowns"] <= r["limit"] else "the pools' default threads"
            out.append(f"- BLAS, {n}-link chain ({r['unknowns']} unknowns, default {threads}): cold "
                       f"{r['cold_ms']:.0f} ms by default, {on['cold_ms']:.0f} ms with one thread forced (warm "
                       f"{r['warm_ms']:.0f} / {on['warm_ms']:.0f} ms).")
    return out


def write_doc(rows: list[dict]) -> str:
    meta = next(r for r in rows if r["kind"] == "meta")
    lines = [
        "# Scaling with the number of links (issue 9, sections 3-4)",
        "",
        f"Generated by `cmech bench scaling` (`benchmarks/scaling.py`, {meta['repeats']} repeats, "
        f"{meta['seconds'] / 60:.1f} min) on {meta['date']} ({meta['source']}): {meta['machine']}, "
        f"{meta['opensees']}. The times are medians of repeated calls; "
        "`cmech bench scaling -o rows.json` keeps every figure, with the min-max spread of the timed calls.",
        "",
        "![time against links, chains and ladders, cmech and OpenSees at equal accuracy](img/scaling.png)",
        "",
        "## Targets",
        "",
        *targets(rows),
        "",
        "## Reading",
        "",
        *reading(rows),
        "",
        "## Scenes and method",
        "",
        *[f"- **{s.name}**: {s.about}." for s in SCENES],
        f"- Reference of every scene and size: cmech at tol {REF_TOL:g} (at "
        f"{', '.join(f'{t:g}' for t in REF_TOLS[1:])} when that does not converge; status, error estimate and "
        "stability below), checked for the smallest sizes against OpenSees at the finest mesh afforded and "
        "against the Richardson extrapolation of OpenSees' h^2 convergence; every chain poses the same elastica, "
        "so its tip is also checked against the 1-link chain's.",
        f"- Error: {METRIC} (the largest distance of any joint from the reference).",
        f"- cmech: the loosest tol in {', '.join(f'{t:g}' for t in TOLS)} with error <= {TARGET:g}; OpenSees "
        f"(`peers.opensees_solve`, corotational `elasticBeamColumn`): the fewest elements per link in 1, 2, 4, ... "
        f"with error <= {TARGET:g} (at most {OS_MAX_ELEMENTS} elements in all).",
        "- *warm*: `solve(spec)` on the same spec after one warm-up call (the model cache holds the tables); *cold*: "
        "the first solve of a spec with a new `name` (the cache key is the whole spec but the load values, so the "
        "GCM tables, shooting problems and factors are built anew); both with the stability test on (default) and "
        "off (`\"solver\": {\"stability\": false}`). OpenSees builds its model on every call, with the number of "
        "load steps its first call needed.",
        f"- Repeats: {meta['repeats']} up to 20 links, about {meta['repeats']} x 20 / N above (at least "
        f"{MIN_REPEATS}); "
        "OpenSees at least 10.",
        "",
        "## Times at equal accuracy",
        "",
        "Median (min) ms per solve; the ratios are of the medians.",
        "",
        *size_table(rows),
        "",
        f"Fitted exponent p of time ~ N^p (least squares in log-log, {FIT_RANGE[0]}-{FIT_RANGE[1]} links):",
        "",
        *fit_table(rows),
        "",
        "Local exponents between consecutive sizes:",
        "",
        *local_table(rows),
        "",
        "## Where the time goes",
        "",
        "cProfile of one warm and one cold solve at the largest size of each scene (cumulative times, so the "
        "parts overlap where one calls another; the profiler adds a little):",
        "",
        *profile_table(rows),
        "",
        "## References",
        "",
        *check_table(rows),
        "",
        "## BLAS threads",
        "",
        "`solver/_threads.py` runs a solve on one BLAS thread when the model has at most "
        f"`SMALL_SYSTEM_UNKNOWNS` = {_threads.SMALL_SYSTEM_UNKNOWNS} GCM unknowns (6 per link). Solves of chains at "
        "tol 1e-8, the modes interleaved; cold is the first solve of a new structure, warm a repeated one; *limit "
        "off* is `SMALL_SYSTEM_UNKNOWNS = -1` (numpy's and scipy's OpenBLAS pools with their default threads); the "
        "200- and 400-link rows compare the default (200 links = 1200 unknowns: limited; 400 links: not) with the "
        "limit forced on.",
        "",
        *blas_table(rows),
        "",
    ]
    return "\n".join(lines) + "\n"


if __name__ == "__main__":
    reps = int(sys.argv[1]) if len(sys.argv) > 1 else 30
    print(format_rows(run(reps)))
