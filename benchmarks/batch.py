"""Batch benchmark (issue 12, section 1): ``solve_batch`` per case against a loop of ``solve()`` and against
OpenSees at equal accuracy, measured in the same run on this machine.

Scenes (``tol = 1e-6``, cases on the path ``loads[0].Fy``, evenly spaced over ``[0.9, 1.1]``):

- **cantilever k = 1**: ``tests/specs.py`` ``cantilever(P=1.0, tol=1e-6)`` (unit length and EI, vertical tip
  force, so the tip load is the load index k = P L^2 / EI); reference: the Frisch-Fay closed form
  (``tests/reference/frisch_fay.py``) of every case; metric: tip position error / L.
- **six-bar**: ``sixbar(Fy=1.0, tol=1e-6)`` (thesis Ch. 5 Ex. 2); reference: cmech ``solve`` at tol 1e-12 of a
  few cases spread over the batch; metric: the largest joint position error (m), and |J4 dy error| (the
  study's metric, the one OpenSees is measured on).

Measured per scene:

1. ``solve_batch`` wall time per case with ``workers`` = 1 and = the machine's cores, stability tracking on
   (the default) and off; every configuration is called once on a few cases first (compilation, threads), then
   timed over the whole batch (median and min of the repeats).
2. A loop of full single ``solve()`` calls (validated specs, stability on as by default) over an evenly spread
   subsample of the cases, per case; the ratio loop / batch (target >= 5x).
3. OpenSees through the study's own measuring (``benchmarks.study``: ``_opensees``, ``_measure``,
   ``fastest_at`` with ``peers.opensees_solve``, everything from ``wipe`` to the answer), over the study's
   element counts per link until one reaches the study's equal-accuracy level 1e-6 on the scene's metric at
   k = 1 / Fy = 1 N (the error falls and the time rises with the elements, so the first is the fastest); the
   ratio OpenSees per solve / batch per case (target >= 30x), given only when the batch's own error is within
   1e-6 of the reference.
4. Equality: ``solve()`` of evenly spread cases against the batch's columns of every configuration timed, the
   largest difference of joint positions (target 1e-12).

Targets (issue 12, section 1) are judged on the default configuration (``solve_batch(spec, cases)``: workers =
cores, stability tracked): cantilever <= 0.03 ms per case, six-bar <= 0.15 ms per case, >= 30x OpenSees,
>= 5x the loop of ``solve()``, equality 1e-12.

``run(repeats)`` is ``cmech bench batch``; ``repeats < 10`` is the quick mode (fewer timed repeats).  Run it as
``python -m benchmarks.batch [--quick]``.
"""

from __future__ import annotations

import argparse
import copy
import math
import os
import platform
import statistics
import sys
import time
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

ROOT = Path(__file__).resolve().parent.parent
sys.path.insert(0, str(ROOT / "tests"))

from reference.frisch_fay import cantilever_tip  # noqa: E402

from benchmarks import peers, study  # noqa: E402
from solver import solve  # noqa: E402
from solver.batch import BatchResult, solve_batch  # noqa: E402

TOL = 1e-6                      # solver tol of the batch, the loop and the equality solves
LOW, HIGH = 0.9, 1.1            # the cases' Fy range (k = 1 +- 10 % for the cantilever, N for the six-bar)
CASES = 10_000                  # cases per batch
LOOP_CASES = 200                # cases of the loop of solve() (evenly spread over the batch)
EQUAL_CASES = 20                # cases of the equality check
SIXBAR_REF_CASES = (3, 10)      # six-bar cases solved at REF_TOL (quick, full)
REF_TOL = 1e-12
WARM_CASES = 64                 # cases of each configuration's warm-up call
PATH = "loads[0].Fy"
EQUAL_ACCURACY = study.EQUAL_FE  # 1e-6: the study's equal-accuracy level for OpenSees
TARGET_MS = {"cantilever": 0.03, "sixbar": 0.15}
TARGET_OS = 30.0
TARGET_LOOP = 5.0
TARGET_EQUAL = 1e-12


@dataclass
class BatchScene:
    """One benchmark scene: the study's scene (its spec builder, reference and OpenSees metric) and the joints
    whose positions are compared."""

    slug: str
    label: str
    scene: study.Scene
    joints: list[str]        # free joints: positions compared (equality, accuracy)
    metric: str              # what ``error`` means

    def spec(self, Fy: float | None = None, tol: float = TOL) -> dict:
        """The scene's spec at ``tol``, with ``loads[0].Fy`` set to ``Fy`` when given."""
        s = copy.deepcopy(self.scene.spec(tol=tol))
        if Fy is not None:
            s["loads"][0]["Fy"] = float(Fy)
        return s


def scenes() -> list[BatchScene]:
    """The cantilever k = 1 and the six-bar, built by ``benchmarks.study``."""
    return [BatchScene("cantilever", "cantilever k=1", study._cantilever_scene(1.0, math.pi / 2, "cantilever k=1"),
                       ["J2"], "tip position error / L (Frisch-Fay)"),
            BatchScene("sixbar", "six-bar Fy=1 N", study._sixbar_scene(), ["J2", "J3", "J4"],
                       "largest joint position error, m (cmech tol 1e-12)")]


def _log(msg: str) -> None:
    print(msg, file=sys.stderr, flush=True)


def _spread(n_cases: int, n: int) -> np.ndarray:
    """``n`` case indices evenly spread over ``0 .. n_cases - 1`` (distinct)."""
    return np.unique(np.linspace(0, n_cases - 1, max(1, min(n, n_cases))).round().astype(int))


def _positions(res: BatchResult, joints: list[str], idx: np.ndarray) -> np.ndarray:
    """Joint positions of the batch's cases ``idx``: shape (len(idx), 2 len(joints))."""
    return np.column_stack([res[f"joint.{j}.{c}"][idx] for j in joints for c in "xy"])


def _solve_positions(spec: dict, joints: list[str]) -> np.ndarray:
    r = solve(spec)
    if not r.converged:
        raise RuntimeError(f"solve() did not converge: {r.message}")
    return np.array([v for j in joints for v in (r.joint(j).x, r.joint(j).y)])


# --------------------------------------------------------------------------- measures
def time_batch(bs: BatchScene, F: np.ndarray, workers: int, stability: bool | None,
               repeats: int) -> tuple[dict, BatchResult]:
    """Wall time per case of ``solve_batch`` over the cases ``F`` (after a warm-up call on a few of them)."""
    spec = bs.spec()
    solve_batch(spec, {PATH: F[_spread(len(F), WARM_CASES)]}, workers=workers, stability=stability)
    times = []
    res: BatchResult | None = None
    for _ in range(repeats):
        t0 = time.perf_counter()
        res = solve_batch(spec, {PATH: F}, workers=workers, stability=stability)
        times.append(time.perf_counter() - t0)
    assert res is not None
    n = len(F)
    row = {"kind": "batch", "scene": bs.slug, "workers": workers, "stability": "track" if stability is None else "off",
           "cases": n, "ms_per_case": 1e3 * statistics.median(times) / n, "ms_per_case_min": 1e3 * min(times) / n,
           "repeats": repeats, "converged": int(np.sum(res.converged)),
           "single": int(np.sum(res["solved_by"] == "single")),
           "assessed_stable": int(np.sum(res["stable"] >= 0)), "notes": list(res.notes)}
    return row, res


def time_loop(bs: BatchScene, F: np.ndarray, n: int, repeats: int) -> dict:
    """Wall time per case of a loop of ``solve()`` over ``n`` cases evenly spread over ``F`` (specs built
    before the clock runs; one solve before as the warm-up)."""
    idx = _spread(len(F), n)
    specs = [bs.spec(F[i]) for i in idx]
    solve(specs[0])
    times, failed = [], 0
    for _ in range(repeats):
        t0 = time.perf_counter()
        failed = sum(not solve(s).converged for s in specs)
        times.append(time.perf_counter() - t0)
    n = len(idx)
    return {"kind": "loop", "scene": bs.slug, "cases": n, "ms_per_case": 1e3 * statistics.median(times) / n,
            "ms_per_case_min": 1e3 * min(times) / n, "repeats": repeats, "failed": failed}


def equality(bs: BatchScene, F: np.ndarray, results: dict[tuple[int, str], BatchResult], n: int) -> dict:
    """``solve()`` of ``n`` evenly spread cases against each timed configuration's batch columns."""
    idx = _spread(len(F), n)
    single = np.array([_solve_positions(bs.spec(F[i]), bs.joints) for i in idx])
    by_config = {f"workers={w}, stability {s}": float(np.max(np.abs(_positions(r, bs.joints, idx) - single)))
                 for (w, s), r in results.items()}
    return {"kind": "equality", "scene": bs.slug, "cases": len(idx), "max_diff": max(by_config.values()),
            "by_config": by_config}


def accuracy(bs: BatchScene, F: np.ndarray, res: BatchResult, quick: bool) -> dict:
    """The batch's error against the scene's reference: the Frisch-Fay closed form at every case (cantilever),
    cmech at tol 1e-12 at a few spread cases (six-bar)."""
    if bs.slug == "cantilever":
        idx = np.arange(len(F))
        ref = np.array([cantilever_tip(float(f), math.pi / 2)[:2] for f in F])   # unit L and EI: k = Fy
        err = np.hypot(res["joint.J2.x"] - ref[:, 0], res["joint.J2.y"] - ref[:, 1])
        e = e_joints = float(np.max(err))
        reference = "Frisch-Fay closed form, every case"
    else:
        idx = _spread(len(F), SIXBAR_REF_CASES[0 if quick else 1])
        ref = np.array([_solve_positions(bs.spec(F[i], tol=REF_TOL), bs.joints) for i in idx])
        got = _positions(res, bs.joints, idx)
        d = (got - ref).reshape(len(idx), -1, 2)
        e_joints = float(np.max(np.hypot(d[..., 0], d[..., 1])))
        j4 = 2 * bs.joints.index("J4") + 1
        e = float(np.max(np.abs(got[:, j4] - ref[:, j4])))   # |J4 dy error| (J4's undeformed y cancels)
        reference = f"cmech solve at tol {REF_TOL:g}, {len(idx)} cases"
    return {"kind": "accuracy", "scene": bs.slug, "reference": reference, "cases": len(idx), "error": e,
            "error_joints": e_joints, "metric": bs.metric}


def opensees_row(bs: BatchScene, repeats: int) -> dict:
    """OpenSees at the fewest of the study's element counts per link that reach 1e-6 on the scene's metric,
    measured as ``benchmarks.study`` measures it (the median of repeated solves after the first)."""
    row: dict[str, Any] = {"kind": "opensees", "scene": bs.slug, "level": EQUAL_ACCURACY}
    if not peers.opensees_available():
        return row | {"status": "OpenSees not installed", "elements": None, "error": math.nan, "ms": math.nan}
    pts = []
    for n in study.OS_ELEMENTS:
        fn, note = study._opensees(bs.scene, n)
        p = study._measure(bs.scene, study.OS_METHOD, "elements", n, fn, repeats, note)
        pts.append(p)
        if p.status == "ok" and p.error <= EQUAL_ACCURACY:
            break
    best = study.fastest_at(pts, study.OS_METHOD, EQUAL_ACCURACY)
    tried = "; ".join(f"{int(p.value)}: " + (f"{p.error:.1e}" if p.status == "ok" else "failed") for p in pts)
    if best is None:
        return row | {"status": f"OpenSees does not reach {EQUAL_ACCURACY:g}", "elements": None, "error": math.nan,
                      "ms": math.nan, "tried": tried}
    return row | {"status": "ok", "elements": int(best.value), "error": best.error, "ms": 1e3 * best.median_s,
                  "repeats": best.repeats, "note": best.note, "tried": tried}


# --------------------------------------------------------------------------- the run
def _configs() -> list[tuple[int, bool | None]]:
    cores = os.cpu_count() or 1
    return [(w, s) for w in sorted({1, cores}) for s in (None, False)]


def _target(name: str, scene: str, value: float | None, target: float, higher: bool, unit: str = "") -> dict:
    ok = value is not None and math.isfinite(value) and (value >= target if higher else value <= target)
    return {"kind": "target", "name": name, "scene": scene, "value": value, "target": target,
            "relation": ">=" if higher else "<=", "unit": unit, "met": bool(ok)}


def scene_rows(bs: BatchScene, repeats: int, quick: bool, n_cases: int, n_loop: int, n_equal: int) -> list[dict]:
    """Every measure of one scene, and its targets."""
    F = np.linspace(LOW, HIGH, n_cases)
    batch_reps = 3 if quick else min(repeats, 7)
    rows: list[dict] = []
    results: dict[tuple[int, str], BatchResult] = {}
    for workers, stab in _configs():
        _log(f"batch: {bs.label}, {n_cases} cases, workers {workers}, stability {'track' if stab is None else 'off'}")
        row, res = time_batch(bs, F, workers, stab, batch_reps)
        rows.append(row)
        results[(workers, row["stability"])] = res
    cores = max(w for w, _ in _configs())
    default = next(r for r in rows if r["workers"] == cores and r["stability"] == "track")
    serial = next(r for r in rows if r["workers"] == 1 and r["stability"] == "track")
    _log(f"batch: {bs.label}, loop of solve() over {min(n_loop, n_cases)} cases")
    loop = time_loop(bs, F, n_loop, 1 if quick else 3)
    _log(f"batch: {bs.label}, equality and accuracy")
    eq = equality(bs, F, results, n_equal)
    acc = accuracy(bs, F, results[(cores, "track")], quick)
    _log(f"batch: {bs.label}, OpenSees")
    os_row = opensees_row(bs, 3 if quick else min(repeats, 9))
    rows += [loop, eq, acc, os_row]
    accurate = acc["error_joints"] <= EQUAL_ACCURACY and acc["error"] <= EQUAL_ACCURACY
    summary = {"kind": "summary", "scene": bs.slug, "label": bs.label, "cases": n_cases, "cores": cores,
               "batch_ms": default["ms_per_case"], "batch_serial_ms": serial["ms_per_case"],
               "loop_ms": loop["ms_per_case"], "loop_ratio": loop["ms_per_case"] / default["ms_per_case"],
               "loop_ratio_serial": loop["ms_per_case"] / serial["ms_per_case"], "opensees_ms": os_row["ms"],
               "opensees_elements": os_row["elements"], "opensees_status": os_row["status"],
               "batch_error": acc["error"], "batch_error_joints": acc["error_joints"], "accurate": accurate,
               "equality": eq["max_diff"]}
    if os_row["status"] == "ok" and accurate:
        summary["opensees_ratio"] = os_row["ms"] / default["ms_per_case"]
        summary["opensees_ratio_serial"] = os_row["ms"] / serial["ms_per_case"]
    else:
        summary["opensees_ratio"] = summary["opensees_ratio_serial"] = None
    rows.append(summary)
    rows += [_target("ms per case", bs.slug, default["ms_per_case"], TARGET_MS[bs.slug], False, " ms"),
             _target("vs OpenSees at 1e-6", bs.slug, summary["opensees_ratio"], TARGET_OS, True, "x"),
             _target("vs loop of solve()", bs.slug, summary["loop_ratio"], TARGET_LOOP, True, "x"),
             _target("equality with solve()", bs.slug, eq["max_diff"], TARGET_EQUAL, False),
             _target("batch accuracy", bs.slug, acc["error_joints"], EQUAL_ACCURACY, False)]
    return rows


def _machine() -> str:
    load = os.getloadavg()[0] if hasattr(os, "getloadavg") else math.nan
    return (f"{platform.processor() or platform.machine()}, {os.cpu_count()} cores, python "
            f"{platform.python_version()}, load average {load:.1f} at the start")


def run(repeats: int = 30, *, cases: int = CASES, loop_cases: int = LOOP_CASES,
        equal_cases: int = EQUAL_CASES) -> list[dict]:
    """The benchmark (``cmech bench batch``); ``repeats < 10`` is the quick mode.

    Parameters
    ----------
    repeats : int
        Timed repeats at most (batches: 7 in the full run, 3 in the quick one; the loop of ``solve()``: 3 and 1;
        OpenSees: 9 and 3).
    cases : int
        Cases per batch.
    loop_cases, equal_cases : int
        Cases of the loop of ``solve()`` and of the equality check (evenly spread over the batch).

    Returns
    -------
    list of dict
        Rows by ``kind``: ``batch``, ``loop``, ``equality``, ``accuracy``, ``opensees``, ``summary`` (per scene),
        ``target``, ``meta`` (last).
    """
    quick = repeats < 10
    t0 = time.perf_counter()
    meta: dict[str, Any] = {"kind": "meta", "quick": quick, "repeats": repeats, "machine": _machine(),
                            "opensees": study._opensees_version(), "tol": TOL, "range": [LOW, HIGH]}
    rows: list[dict] = []
    for bs in scenes():
        rows += scene_rows(bs, repeats, quick, cases, loop_cases, equal_cases)
    meta["seconds"] = time.perf_counter() - t0
    rows.append(meta)
    return rows


# --------------------------------------------------------------------------- output
def _f(v: float | None, fmt: str = ".3g") -> str:
    if v is None or (isinstance(v, float) and not math.isfinite(v)):
        return "-"
    return format(v, fmt)


def _ratio(r: dict, key: str) -> str:
    v = r.get(key)
    if v is None:
        return "-"
    return f"{v:.1f}x"


def format_rows(rows: list[dict]) -> str:
    """The tables of a run as text (``cmech bench batch`` prints it)."""
    meta = next((r for r in rows if r["kind"] == "meta"), {})
    out = [f"batch benchmark{' (quick)' if meta.get('quick') else ''}: solve_batch per case, tol {TOL:g}, "
           f"{PATH} evenly spaced over [{LOW:g}, {HIGH:g}]", "",
           "| scene | workers | stability | cases | ms per case (median) | min | repeats | solved singly | converged |",
           "|---|---|---|---|---|---|---|---|---|"]
    for r in (r for r in rows if r["kind"] == "batch"):
        out.append(f"| {r['scene']} | {r['workers']} | {r['stability']} | {r['cases']} | {r['ms_per_case']:.4f} | "
                   f"{r['ms_per_case_min']:.4f} | {r['repeats']} | {r['single']} | {r['converged']} |")
    out += ["", "| scene | loop of solve(): cases | ms per case | batch vs loop (default / workers 1) | "
            "OpenSees at 1e-6: elements | ms per solve | batch vs OpenSees (default / workers 1) |",
            "|---|---|---|---|---|---|---|"]
    for s in (r for r in rows if r["kind"] == "summary"):
        loop = next(r for r in rows if r["kind"] == "loop" and r["scene"] == s["scene"])
        os_row = next(r for r in rows if r["kind"] == "opensees" and r["scene"] == s["scene"])
        els = os_row["elements"] if os_row["status"] == "ok" else os_row["status"]
        out.append(f"| {s['label']} | {loop['cases']} | {loop['ms_per_case']:.3f} | {_ratio(s, 'loop_ratio')} / "
                   f"{_ratio(s, 'loop_ratio_serial')} | {els} | {_f(os_row['ms'])} | {_ratio(s, 'opensees_ratio')} / "
                   f"{_ratio(s, 'opensees_ratio_serial')} |")
    out += ["", "| scene | reference | cases | batch error | largest joint error | OpenSees error | "
            "equality with solve() (cases) |", "|---|---|---|---|---|---|---|"]
    for a in (r for r in rows if r["kind"] == "accuracy"):
        eq = next(r for r in rows if r["kind"] == "equality" and r["scene"] == a["scene"])
        os_row = next(r for r in rows if r["kind"] == "opensees" and r["scene"] == a["scene"])
        out.append(f"| {a['scene']} | {a['reference']} | {a['cases']} | {a['error']:.1e} | {a['error_joints']:.1e} | "
                   f"{_f(os_row['error'], '.1e')} | {eq['max_diff']:.1e} ({eq['cases']}) |")
    for os_row in (r for r in rows if r["kind"] == "opensees" and r.get("tried")):
        out.append(f"OpenSees {os_row['scene']}, error by elements per link: {os_row['tried']}"
                   + (f" ({os_row['note']})" if os_row.get("note") else ""))
    out += ["", "targets (default configuration: workers = cores, stability tracked):"]
    for t in (r for r in rows if r["kind"] == "target"):
        v = t["value"]
        shown = "-" if v is None else (f"{v:.1f}" if t["unit"] == "x" else f"{v:.3g}")
        why = "" if v is not None else " (no ratio: OpenSees missing, not reaching 1e-6, or the batch not accurate)"
        out.append(f"- {t['scene']} {t['name']}: {shown}{t['unit']} (target {t['relation']} {t['target']:g}"
                   f"{t['unit']}): {'met' if t['met'] else 'NOT MET'}{why}")
    if meta:
        out.append(f"\n{meta['seconds']:.0f} s ({meta['machine']}; {meta['opensees']})")
    return "\n".join(out)


def main(argv: list[str] | None = None) -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--quick", action="store_true")
    a = ap.parse_args(argv)
    print(format_rows(run(repeats=1 if a.quick else 30)))


if __name__ == "__main__":
    main()
