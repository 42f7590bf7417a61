"""Study parts for issue 9: which equilibrium a method lands on past the Euler load, and the
Simo-Reissner link against Batista's table.

- Column map: a clamped-free column at P / P_cr = 0.5 .. 10 with a lateral imperfection of 1e-3 P.
  Reference: Frisch-Fay's elastica of the imperfect problem (tests/reference/frisch_fay.py, an
  independent closed form); "physical" means converged and the tip within the tolerance of it,
  "wrong branch" converged elsewhere (the nearly straight, unstable equilibrium), "failed" not
  converged.  Methods: cmech's default (stability test and stable path-following), cmech with
  ``stable_path: false`` (the load continuation alone, as before issue 9), OpenSees in 1 and 10
  load steps.
- Batista (2016): Reissner's finite-strain cantilever, L = 1, EI = 10, a dead tip load 10 along +y,
  axially rigid, GA = 500, 50, 10, 5 (printed to 9 digits).

Called by :mod:`benchmarks.study` (``cmech bench study``), which draws and writes them.
"""

from __future__ import annotations

import math
import sys
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parent.parent
sys.path.insert(0, str(ROOT / "tests"))  # the independent references live beside the tests

from reference.frisch_fay import cantilever_tip  # noqa: E402

from benchmarks import peers  # noqa: E402
from solver import solve  # noqa: E402

__all__ = ["column_map", "batista_rows", "doc_lines", "FACTORS", "BATISTA"]

FACTORS = [0.5, 0.9, 1.2, 1.5, 2.0, 3.0, 5.0, 10.0]
QUICK_FACTORS = [0.5, 1.5, 10.0]
IMPERFECTION = 1e-3
BRANCH_TOL = 1e-6          # cmech: tip within this of the closed form (L = 1)
PEER_BRANCH_TOL = 1e-3     # OpenSees at 128 elements (its mesh error is < 1e-4 here)
ELEMENTS = 128
BATISTA = [(500.0, -0.061315658, 0.317813874), (50.0, -0.103284917, 0.465413303),
           (10.0, -0.252136606, 1.167095878), (5.0, -0.376121399, 2.104087473)]
P_CR = math.pi**2 / 4


def _column(f: float, **solver) -> dict:
    P = f * P_CR
    return {"name": f"column {f:g} P_cr",
            "joints": [{"id": "J1", "x": 0.0, "y": 0.0, "ground": "fixed"}, {"id": "J2", "x": 1.0, "y": 0.0}],
            "links": [{"id": "L1", "start": "J1", "end": "J2", "EI": 1.0}],
            "loads": [{"joint": "J2", "Fx": -P, "Fy": IMPERFECTION * P}],
            "solver": {"tol": 1e-8, "time_limit": 20.0, **solver}}


def _classify(ok: bool, tip: tuple[float, float] | None, ref: tuple[float, float], tol: float) -> tuple[str, float]:
    if not ok or tip is None:
        return "failed", math.nan
    err = math.dist(tip, ref)
    return ("physical" if err <= tol else "wrong branch"), err


def column_map(quick: bool) -> tuple[list[float], list[dict]]:
    """Rows ``{"P/Pcr", method, class, iterations, tip_error, time_s, message, stable}``."""
    factors = QUICK_FACTORS if quick else FACTORS
    solve(_column(0.5))  # compile and warm the caches outside the timings
    rows = []
    for f in factors:
        P = f * P_CR
        x, y, _ = cantilever_tip(math.hypot(P, IMPERFECTION * P), math.atan2(IMPERFECTION * P, -P))
        for label, opts in (("cmech (stable path)", {}), ("cmech, stable_path off", {"stable_path": False})):
            t0 = time.perf_counter()
            res = solve(_column(f, **opts))
            dt = time.perf_counter() - t0
            tip = (res.joint("J2").x, res.joint("J2").y) if res.converged else None
            cls, err = _classify(res.converged, tip, (x, y), BRANCH_TOL)
            rows.append({"P/Pcr": f, "method": label, "class": cls, "iterations": res.iterations, "tip_error": err,
                         "time_s": dt, "message": res.message[:120],
                         "stable": None if res.stability is None else res.stability.stable})
        for steps in (1, 10):
            t0 = time.perf_counter()
            try:
                r = peers.opensees_solve(_column(f), ELEMENTS, steps=steps)
                ok, it, msg = True, r["iterations"], "converged"
                tip = (r["joints"]["J2"]["x"], r["joints"]["J2"]["y"])
            except Exception as exc:  # noqa: BLE001 - a failure is a data point
                ok, it, msg, tip = False, 0, str(exc), None
            cls, err = _classify(ok, tip, (x, y), PEER_BRANCH_TOL)
            rows.append({"P/Pcr": f, "method": f"OpenSees {steps} load step{'s' if steps > 1 else ''}",
                         "class": cls, "iterations": it, "tip_error": err, "time_s": time.perf_counter() - t0,
                         "message": msg[:120], "stable": None})
    return factors, rows


def batista_rows() -> list[dict]:
    """cmech's Simo-Reissner cantilever (tol 1e-10) against Batista's printed tip displacements."""
    rows = []
    for GA, dx, dy in BATISTA:
        spec = {"joints": [{"id": "A", "x": 0.0, "y": 0.0, "ground": "fixed"}, {"id": "B", "x": 1.0, "y": 0.0}],
                "links": [{"id": "L", "start": "A", "end": "B", "EI": 10.0, "GA": GA}],
                "loads": [{"joint": "B", "Fy": 10.0}], "solver": {"tol": 1e-10, "model": "reissner"}}
        solve(spec)
        t0 = time.perf_counter()
        res = solve(spec)
        dt = time.perf_counter() - t0
        shear = solve({**spec, "solver": {"tol": 1e-10, "model": "thesis-shear"}})
        b = res.joint("B")
        rows.append({"GA": GA, "dx_ref": dx, "dy_ref": dy, "dx": b.dx, "dy": b.dy,
                     "error": max(abs(b.dx - dx), abs(b.dy - dy)), "time_ms": dt * 1e3,
                     "thesis_shear_dy": shear.joint("B").dy if shear.converged else math.nan})
    return rows


def doc_lines(factors: list[float], rows: list[dict], batista: list[dict]) -> list[str]:
    """The two sections of ``docs/benchmarks.md``."""
    methods = list(dict.fromkeys(r["method"] for r in rows))
    L = ["## Stability map (column past the Euler load)", "",
         f"A clamped-free column (EI = 1, L = 1) at P / P_cr = {', '.join(f'{f:g}' for f in factors)}, with a",
         f"lateral load of {IMPERFECTION:g} P. Reference: Frisch-Fay's elastica of this imperfect problem (the",
         f"buckled, stable branch). Physical: tip within {BRANCH_TOL:g} L ({PEER_BRANCH_TOL:g} L for OpenSees",
         f"with {ELEMENTS} elements); wrong branch: converged on the nearly straight, unstable equilibrium",
         "(or elsewhere).", "",
         "![column stability map](img/stability_column.svg)", "",
         "| method | " + " | ".join(f"{f:g}" for f in factors) + " |", "|---|" + "---|" * len(factors)]
    for m in methods:
        cells = []
        for f in factors:
            r = next(r for r in rows if r["method"] == m and r["P/Pcr"] == f)
            mark = "" if r["stable"] is None else (" (stable)" if r["stable"] else " (UNSTABLE)")
            cells.append(f"{r['class']}{mark}, {r['time_s'] * 1e3:.1f} ms")
        L.append(f"| {m} | " + " | ".join(cells) + " |")
    L += ["", "## Simo-Reissner cantilever against Batista (2016)", "",
          "L = 1, EI = 10, dead tip load 10 along +y, axially rigid; cmech `model: \"reissner\"` at tol 1e-10.",
          "The thesis' shear model (Eq. 5.1d, an inextensible centre line) for comparison.", "",
          "| GA | x_L - L (Batista) | y_L (Batista) | cmech error | time | y_L, thesis-shear |",
          "|---|---|---|---|---|---|"]
    for r in batista:
        L.append(f"| {r['GA']:g} | {r['dx_ref']:.9f} | {r['dy_ref']:.9f} | {r['error']:.1e} | "
                 f"{r['time_ms']:.2f} ms | {r['thesis_shear_dy']:.6f} |")
    return L + [""]
