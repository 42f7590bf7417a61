"""Dynamics benchmark (issue 11, "Benchmark"): accuracy against wall time of cmech's Newmark-GMSM time
stepping and of its peers, measured in the same run on this machine.

Cases:

1. **Small amplitude**: the steel rod of thesis Ex. I.1 (``examples/ch4_ex1_free_vibration.json``:
   L = 1.11 m, 12.7 x 3.2 mm, E = 200 GPa, G = 80 GPa, rho = 7850 kg/m^3), clamped, released from rest
   under a small tip preload ``Fy = 3 EI (SMALL_TIP L) / L^3`` (tip at ``SMALL_TIP`` = 1 % of L: linear
   to ~2e-6 in the period), no damping, average acceleration (``sigma = 0``), 1 s of motion (2.1 periods).
   Errors: the first period (a least-squares fit of two cosine/sine pairs to the tip's y history, as in
   ``tests/dynamics/test_simulate.py``) against the Euler-Bernoulli closed form
   ``T1 = 2 pi / (1.875104^2 sqrt(EI / (rho A L^4)))``, and the tip history (largest distance of the tip
   from the reference's over the output frames, / L) against a converged reference: cmech at
   ``REF_PPP`` steps per period and ``REF_NODES`` mass nodes, itself checked against a coarser cmech run
   and against OpenSees' finest run.  Knobs: cmech the time step (``PPP`` steps per period) and the mass
   nodes per link (segments x steps, ``NODES``); OpenSees (``elasticBeamColumn``, ``Corotational``,
   ``Newmark`` 1/2 1/4, the preload applied statically then removed, with the consistent initial
   acceleration set by ``setNodeAccel``) its element count and time step, lumped and consistent mass;
   PyElastica (Cosserat rod, ``OneEndFixedBC``, ``PositionVerlet``, no damping, started from cmech's
   preloaded shape) its element count at the largest stable time step.
2. **Large amplitude**: Ex. I.1 as it is (tip at (1.016, 0.406) m, Bossak rho_inf 0.9, dt 0.01 s): the
   tip history against cmech's own finest run and against OpenSees' finest run (independent methods; OpenSees
   with the average acceleration rule, as its ``GeneralizedAlpha`` is not Bossak's scheme, see
   :func:`opensees_release`), the periods each gives, and the thesis' Newmark sigma 0.005 at the same step,
   which this motion drives unstable.
3. **Four-bar** (``examples/ch4_ex5_fourbar.json``): wall time to simulate its 1.2 s and the energy
   balance error at the end, dt 0.001 and 0.0005 s.

Wall time is that of the whole call that simulates 1 s (cmech ``simulate(spec)``: set-up, the static
preload solve and the time loop; OpenSees: the model, the static preload, the transient; PyElastica: the
rod, ``finalize`` and the steps), after a warm-up of each, as the median (and min) of repeated calls.

``run(repeats)`` is ``cmech bench dynamics``; ``repeats < 10`` is the quick mode (a small grid, no
PyElastica, no docs).  The full run writes ``docs/dynamics.md`` and ``docs/img/dynamics*.png``.
"""

from __future__ import annotations

import copy
import cProfile
import datetime
import functools
import io
import itertools
import json
import math
import os
import platform
import pstats
import statistics
import sys
import time
from collections.abc import Callable
from pathlib import Path
from typing import Any

import numpy as np
from scipy.interpolate import CubicSpline
from scipy.optimize import curve_fit

from benchmarks import peers
from solver.dynamics import History, simulate

ROOT = Path(__file__).resolve().parent.parent
EXAMPLES = ROOT / "examples"

# --------------------------------------------------------------------------- the rod of Ex. I.1
L, B, H, E, G, RHO = 1.11, 0.0127, 0.0032, 2e11, 8e10, 7850.0
AREA, INERTIA = B * H, B * H**3 / 12
EI, RHO_A = E * INERTIA, RHO * AREA
BETA1, BETA2, BETA3 = 1.875104, 4.694091, 7.854757   # clamped-free: beta_n L
OMEGA1 = BETA1**2 * math.sqrt(EI / (RHO_A * L**4))
T1 = 2 * math.pi / OMEGA1
SMALL_TIP = 0.01                                 # tip deflection of the small-amplitude preload / L
SMALL_F = 3 * EI * SMALL_TIP * L / L**3           # its tip force (linear beam theory)
END = 1.0                                         # s simulated in case 1

# --------------------------------------------------------------------------- knobs
PPP = [25, 50, 100, 200, 400]                     # time steps per period T1 (dt = 1 / round(PPP / T1))
NODES = [(2, 4), (2, 8), (4, 8), (4, 16), (8, 16)]  # (segments, steps): 8, 16, 32, 64, 128 mass nodes
QUICK_PPP = [25, 50, 100]
QUICK_NODES = [(2, 8), (4, 8)]
OS_LUMPED = [4, 8, 16, 32, 64]                    # OpenSees elements, lumped mass
OS_CONSISTENT = [4, 8, 16, 32]                    # consistent mass
QUICK_OS = [4, 16]
PE_ELEMENTS = [8, 16, 32]                         # PyElastica elements (full run only)
PE_DT = 4e-7                                      # s: its stable step (the shear-rotation mode of a thin rod)
PE_OUTPUT = 1e-3                                  # s between its recorded tip positions
REF_PPP, REF_NODES = 3200, (16, 16)               # the converged reference of case 1 (256 mass nodes)
CHECK_PPP, CHECK_NODES = 1600, (16, 16)           # its check (coarser in time)
OS_CHECK = (32, 3200)                             # OpenSees consistent mass: elements, steps per period
QUICK_REF_PPP, QUICK_REF_NODES = 400, (4, 16)
OUTPUT_PER_PERIOD = 100                           # frames per period at most (every step up to PPP 100)
PERIOD_TARGETS = [1e-2, 1e-3, 1e-4]               # |period error| thresholds of the equal-accuracy table
TIP_TARGETS = [1e-3, 1e-4]                        # tip history error / L thresholds
BOTH_TARGET = (1e-3, 1e-3)                        # period 0.1 % and tip 1e-3 L together
TARGET_RATIO = 10.0                               # issue 11: >= 10x faster than the best peer
TIME_PER_CONFIG = 2.0                             # s of timed repeats per configuration (full run), ...
MIN_REPS = 5                                      # ... at least this many

# case 2 (the example as it is): (dt, (segments, steps)); the last is the finest
LARGE_CMECH = [(0.01, (4, 8)), (0.005, (4, 8)), (0.0025, (4, 8)), (0.00125, (8, 8)), (0.000625, (8, 16))]
LARGE_OS = [("lumped", 32, 0.01), ("lumped", 32, 0.005), ("lumped", 64, 0.00125), ("consistent", 16, 0.005),
            ("consistent", 32, 0.00125), ("consistent", 64, 0.000625)]  # (at 0.01 s the average acceleration
# rule breaks in OpenSees too: the row shows it)
QUICK_LARGE_CMECH = [(0.01, (4, 8)), (0.005, (4, 8))]
QUICK_LARGE_OS = [("lumped", 32, 0.005), ("consistent", 16, 0.0025)]
THESIS_NEWMARK = {"sigma": 0.005}                 # the thesis' rule, run beside the example's at its step
LARGE_PRE_STEPS = 10                              # OpenSees load steps of the large static preload
# case 3
FOURBAR_DT = [0.001, 0.0005]
FOURBAR_TARGET_S = 1.0                            # issue 11: the four-bar's 1.2 s in under 1 s

PEERS = ("cmech", "OpenSees lumped", "OpenSees consistent", "PyElastica")


def _log(msg: str) -> None:
    print(msg, file=sys.stderr, flush=True)


# --------------------------------------------------------------------------- measures
def fitted_frequencies(t: np.ndarray, y: np.ndarray, guesses: list[float]) -> np.ndarray:
    """Frequencies of ``y(t) = sum a_i cos(w_i t) + b_i sin(w_i t) + c`` fitted by least squares.

    Parameters
    ----------
    t, y : ndarray
        Samples.
    guesses : list of float
        Starting angular frequencies (rad/s).

    Returns
    -------
    ndarray
        The fitted angular frequencies, in the order of ``guesses``.
    """
    def model(tt: np.ndarray, *p: float) -> np.ndarray:
        out = np.full_like(tt, p[-1])
        for i in range(len(guesses)):
            a, b, w = p[3 * i: 3 * i + 3]
            out += a * np.cos(w * tt) + b * np.sin(w * tt)
        return out

    p0: list[float] = []
    for w in guesses:
        p0 += [float(np.ptp(y)) / 2, 0.0, w]
    p, _ = curve_fit(model, t, y, p0=p0 + [float(np.mean(y))], maxfev=50000)
    return np.array([p[3 * i + 2] for i in range(len(guesses))])


def first_period(t: np.ndarray, y: np.ndarray, omega_guess: float = OMEGA1) -> float:
    """The first period (s) of a cantilever tip's history: a fit of the first three modes (with two, the third
    mode's share biases the first frequency by ~1e-5 over 2 periods)."""
    w = fitted_frequencies(t, y, [omega_guess * (b / BETA1) ** 2 for b in (BETA1, BETA2, BETA3)])[0]
    return 2 * math.pi / abs(w)


def reference_track(t: np.ndarray, xy: np.ndarray) -> CubicSpline:
    """A cubic spline through a reference tip history (t (n,), xy (n, 2))."""
    return CubicSpline(t, xy, axis=0)


def track_error(t: np.ndarray, xy: np.ndarray, ref: CubicSpline, length: float = L) -> float:
    """Largest distance of a tip history from the reference's over its own frames, / ``length``."""
    keep = (t >= ref.x[0] - 1e-12) & (t <= ref.x[-1] + 1e-12)
    return float(np.max(np.hypot(*(xy[keep] - ref(t[keep])).T))) / length


def pareto(points: list[tuple[float, float]]) -> list[bool]:
    """Which (time, error) points no other point beats in both (ties kept)."""
    out = []
    for i, (ti, ei) in enumerate(points):
        beaten = any((tj <= ti and ej <= ei) and (tj < ti or ej < ei) for j, (tj, ej) in enumerate(points) if j != i)
        out.append(math.isfinite(ti) and math.isfinite(ei) and not beaten)
    return out


def _timed(fn: Callable[[], Any], repeats: int, quick: bool) -> tuple[Any, list[float]]:
    """``fn()``'s first result and the wall times of its calls: the first call, then more until
    ``TIME_PER_CONFIG`` s (at least ``MIN_REPS``, at most ``repeats`` calls in all); one call in the quick mode
    or with ``repeats`` 1."""
    t0 = time.perf_counter()
    out = fn()
    times = [time.perf_counter() - t0]
    if not quick and repeats > 1:
        n = max(MIN_REPS, min(repeats, int(math.ceil(TIME_PER_CONFIG / max(times[0], 1e-6)))))
        for _ in range(n - 1):
            t0 = time.perf_counter()
            fn()
            times.append(time.perf_counter() - t0)
    return out, times


def _time_stats(times: list[float]) -> dict:
    return {"wall_s": statistics.median(times), "wall_min_s": min(times), "reps": len(times)}


# --------------------------------------------------------------------------- cmech
def steps_per_second(ppp: float) -> int:
    """Time steps in 1 s for ``ppp`` steps per period T1 (a whole number: every step has the same dt)."""
    return max(1, round(ppp / T1))


def cantilever_spec(dt: float, nodes: tuple[int, int], *, end: float = END, tip_force: float = SMALL_F,
                    sigma: float = 0.0, output_every: int = 1) -> dict:
    """The rod of Ex. I.1 released from a static tip preload ``Fy = tip_force``.

    Parameters
    ----------
    dt : float
        Time step (s).
    nodes : (int, int)
        ``solver.segments`` and ``solver.steps`` (mass nodes per link = their product).
    end : float
        Simulated time (s).
    tip_force : float
        Preload (N).
    sigma : float
        Newmark decay factor (0: average acceleration).
    output_every : int
        Steps between output frames.

    Returns
    -------
    dict
        A dynamic spec.
    """
    return {"name": "dynamics bench: Ex. I.1 rod", "analysis": "dynamic",
            "joints": [{"id": "A", "x": 0.0, "y": 0.0, "ground": "fixed"}, {"id": "B", "x": L, "y": 0.0}],
            "links": [{"id": "rod", "start": "A", "end": "B",
                       "section": {"E": E, "G": G, "b": B, "h": H, "rho": RHO}}],
            "loads": [],
            "dynamics": {"time": {"end": end, "step": dt, "output_every": output_every},
                         "newmark": {"sigma": sigma}, "preload": [{"joint": "B", "Fy": tip_force}]},
            "solver": {"time_limit": None, "segments": nodes[0], "steps": nodes[1]}}


def _every(ppp: float) -> int:
    return max(1, int(round(ppp / OUTPUT_PER_PERIOD)))


def cmech_track(spec: dict, joint: str = "B") -> dict:
    """Simulate ``spec``: status, message, the joint's track and the history."""
    hist = simulate(spec)
    t, xy = hist.joint_track(joint)
    its = [f.iterations for f in hist.frames[1:]]
    return {"status": hist.status, "message": hist.message, "t": t, "xy": xy, "history": hist, "steps": hist.steps,
            "iterations": float(np.mean(its)) if its else math.nan}


# --------------------------------------------------------------------------- OpenSees
def _opensees_mass_matrix(ops: Any, nodes: list[int]) -> tuple[np.ndarray, dict[int, list[int]]]:
    """The assembled mass matrix of the current OpenSees domain (free dofs, ``numberer Plain``) and the
    equation numbers of ``nodes``' dofs (-1: fixed), by the ``GimmeMCK`` integrator (one zero step; the
    domain must be in equilibrium, so nothing moves)."""
    ops.wipeAnalysis()
    ops.constraints("Plain")
    ops.numberer("Plain")
    ops.system("FullGeneral")
    ops.test("NormDispIncr", 1e-12, 5, 0)
    ops.algorithm("Linear")
    ops.integrator("GimmeMCK", 1.0, 0.0, 0.0)
    ops.analysis("Transient")
    ops.analyze(1, 0.0)
    m = np.array(ops.printA("-ret"), dtype=float)
    n = int(round(math.sqrt(m.size)))
    eqs = {nd: [int(e) for e in ops.nodeDOFs(nd)] for nd in nodes}
    ops.wipeAnalysis()
    return m.reshape(n, n), eqs


def opensees_release(elements: int, dt: float, end: float, *, mass: str = "lumped", tip_force: float = SMALL_F,
                     gamma: float = 0.5, beta: float = 0.25, pre_steps: int = 1, every: int = 1) -> dict:
    """The rod of Ex. I.1 in OpenSees: ``elements`` corotational ``elasticBeamColumn`` elements (E, A, Iz of
    the section, ``-mass rho A``, ``-cMass`` for ``mass="consistent"``), clamped at node 1; a static tip load
    ``Fy = tip_force`` in ``pre_steps`` load steps (Newton), ``loadConst`` and the pattern removed; the
    consistent initial acceleration (the released force over the tip's lumped mass, or ``M^-1 f`` with the
    consistent mass matrix of the deformed rod) set by ``setNodeAccel``; then ``Newmark gamma beta`` in steps
    of ``dt`` to ``end`` (Newton, ``NormDispIncr`` 1e-12 m), the tip recorded every ``every`` steps.

    Not Bossak's scheme: OpenSees' ``GeneralizedAlpha alphaM 1`` (alphaM = 1 - alpha_m) would be it, but its
    ``update`` hands the elements the acceleration at ``n + 1``, not at ``n + alphaM``, so that only its
    tangent carries ``alphaM`` and it converges to ``Newmark gamma beta`` of the same gamma and beta: released
    from a small tip load at T1 / 10 with rho_inf 0.6 it follows that Newmark rule's modal recurrence to 1e-4
    of the amplitude and the alpha method's to 0.54 (cmech the alpha method's to 1.4e-4; openseespy 3.7.1.2).

    Returns
    -------
    dict
        ``t`` (frames,), ``xy`` (frames, 2) of the tip, ``status``.

    Raises
    ------
    peers.OpenSeesFailed
        A step that does not converge.
    """
    ops = peers.opensees()
    ops.wipe()
    ops.model("basic", "-ndm", 2, "-ndf", 3)
    for i in range(elements + 1):
        ops.node(i + 1, L * i / elements, 0.0)
    ops.fix(1, 1, 1, 1)
    ops.geomTransf("Corotational", 1)
    for i in range(elements):
        args: list = ["elasticBeamColumn", i + 1, i + 1, i + 2, AREA, E, INERTIA, 1, "-mass", RHO_A]
        if mass == "consistent":
            args.append("-cMass")
        ops.element(*args)
    tip = elements + 1
    ops.timeSeries("Linear", 1)
    ops.pattern("Plain", 1, 1)
    ops.load(tip, 0.0, tip_force, 0.0)
    ops.constraints("Plain")
    ops.numberer("RCM")
    ops.system("BandGeneral")
    ops.test("NormDispIncr", 1e-12, 50, 0)
    ops.algorithm("Newton")
    ops.integrator("LoadControl", 1.0 / pre_steps)
    ops.analysis("Static")
    if ops.analyze(pre_steps) != 0:
        ops.wipe()
        raise peers.OpenSeesFailed("static preload did not converge")
    if mass == "consistent":
        M, eqs = _opensees_mass_matrix(ops, list(range(2, elements + 2)))
        f = np.zeros(len(M))
        f[eqs[tip][1]] = -tip_force
        a0 = np.linalg.solve(M, f)
        accel = {(nd, d): float(a0[eq]) for nd, dofs in eqs.items() for d, eq in enumerate(dofs) if eq >= 0}
    else:
        accel = {(tip, 1): -tip_force / (RHO_A * L / elements / 2)}
    ops.loadConst("-time", 0.0)
    ops.remove("loadPattern", 1)
    ops.wipeAnalysis()
    for (nd, d), a in accel.items():
        ops.setNodeAccel(nd, d + 1, a, "-commit")
    ops.constraints("Plain")
    ops.numberer("RCM")
    ops.system("BandGeneral")
    ops.test("NormDispIncr", 1e-12, 50, 0)
    ops.algorithm("Newton")
    ops.integrator("Newmark", gamma, beta)
    ops.analysis("Transient")
    n_steps = int(round(end / dt))
    ts, xy = [0.0], [(L + ops.nodeDisp(tip, 1), ops.nodeDisp(tip, 2))]
    iterations = 0
    for k in range(n_steps):
        if ops.analyze(1, dt) != 0:
            ops.wipe()
            raise peers.OpenSeesFailed(f"transient step to t = {(k + 1) * dt:.6g} s did not converge")
        iterations += ops.testIter()
        if (k + 1) % every == 0 or k + 1 == n_steps:
            ts.append((k + 1) * dt)
            xy.append((L + ops.nodeDisp(tip, 1), ops.nodeDisp(tip, 2)))
    ops.wipe()
    return {"status": "completed", "t": np.array(ts), "xy": np.array(xy), "steps": n_steps,
            "iterations": iterations / max(n_steps, 1)}


# --------------------------------------------------------------------------- PyElastica
def pyelastica_available() -> bool:
    try:
        import elastica  # noqa: F401
    except Exception:  # noqa: BLE001 - ImportError, or a numba failure
        return False
    return True


def _pyelastica_version() -> str:
    try:
        from importlib.metadata import version

        return f"pyelastica {version('pyelastica')}"
    except Exception:  # noqa: BLE001
        return "PyElastica not installed"


def pyelastica_release(elements: int, dt: float, end: float, shape: tuple[np.ndarray, np.ndarray, np.ndarray],
                       output: float = PE_OUTPUT) -> dict:
    """The rod of Ex. I.1 as a PyElastica Cosserat rod: ``elements`` elements, clamped at s = 0
    (``OneEndFixedBC``), no damping, ``PositionVerlet`` with step ``dt``, started at rest from ``shape``
    (arc length u in [0, 1], x, y of the preloaded centre line; the directors along the chords, the rest
    state straight).

    The circular section of ``CosseratRod.straight_rod`` gets the radius with ``r^2 / 4 = I / A`` of the
    rectangle, and E, rho and G scaled so that EI, EA, rho A, rho I and the shear stiffness (5/6) G A
    equal the rectangle's (the rod's bending is isotropic, so the motion stays in its plane).

    Returns
    -------
    dict
        ``t`` (frames,), ``xy`` (frames, 2) of the tip, ``status``.
    """
    import elastica as ea

    class _Sim(ea.BaseSystemCollection, ea.Constraints):  # type: ignore[misc, name-defined]
        pass

    r = math.sqrt(4 * INERTIA / AREA)
    a_c = math.pi * r * r
    sim = _Sim()
    rod = ea.CosseratRod.straight_rod(elements, np.zeros(3), np.array([1.0, 0.0, 0.0]), np.array([0.0, 0.0, 1.0]),
                                      L, r, RHO_A / a_c, youngs_modulus=E * AREA / a_c,
                                      shear_modulus=(5 / 6) * G * AREA / ((27 / 28) * a_c))
    sim.append(rod)
    sim.constrain(rod).using(ea.OneEndFixedBC, constrained_position_idx=(0,), constrained_director_idx=(0,))
    u, x, y = shape
    s = np.linspace(0.0, 1.0, elements + 1)
    rod.position_collection[0, :] = np.interp(s, u, x) if len(u) < 4 else CubicSpline(u, x)(s)
    rod.position_collection[1, :] = np.interp(s, u, y) if len(u) < 4 else CubicSpline(u, y)(s)
    chord = np.diff(rod.position_collection, axis=1)
    tangent = chord / np.linalg.norm(chord, axis=0)
    normal = np.array([0.0, 0.0, 1.0])
    rod.director_collection[0] = normal[:, None]
    rod.director_collection[1] = np.cross(tangent.T, normal).T
    rod.director_collection[2] = tangent
    sim.finalize()
    stepper = ea.PositionVerlet()
    n_steps = int(round(end / dt))
    every = max(1, int(round(output / dt)))
    ts, xy = [0.0], [rod.position_collection[:2, -1].copy()]
    t = np.float64(0.0)
    dt64 = np.float64(dt)
    for k in range(n_steps):
        t = stepper.step(sim, t, dt64)
        if (k + 1) % every == 0 or k + 1 == n_steps:
            ts.append(float(t))
            xy.append(rod.position_collection[:2, -1].copy())
    arr = np.array(xy)
    status = "completed" if np.all(np.isfinite(arr)) and np.max(np.abs(arr)) < 10 * L else "failed (unstable)"
    return {"status": status, "t": np.array(ts), "xy": arr, "steps": n_steps}


# --------------------------------------------------------------------------- case 1
def _row(case: str, peer: str, knobs: dict, times: list[float], out: dict) -> dict:
    row = {"kind": case, "peer": peer, **knobs, **_time_stats(times), "status": out["status"],
           "frames": len(out["t"]), "steps": out.get("steps"), "iterations": out.get("iterations")}
    row["ms_per_step"] = 1e3 * row["wall_min_s"] / row["steps"] if row["steps"] else math.nan
    return row


def _errors(row: dict, out: dict, ref: CubicSpline) -> None:
    if not out["status"].startswith("completed") or len(out["t"]) < 8:
        row.update({"period_s": math.nan, "period_error": math.inf, "tip_error": math.inf})
        return
    period = first_period(out["t"], out["xy"][:, 1])
    row.update({"period_s": period, "period_error": period / T1 - 1,
                "tip_error": track_error(out["t"], out["xy"], ref)})


def case1_reference(quick: bool) -> tuple[CubicSpline, dict, list[dict]]:
    """The converged cmech reference of case 1, its check rows and the preloaded shape."""
    ppp, nodes = (QUICK_REF_PPP, QUICK_REF_NODES) if quick else (REF_PPP, REF_NODES)
    n = steps_per_second(ppp)
    _log(f"dynamics: case 1 reference, cmech dt 1/{n} s, {nodes[0] * nodes[1]} nodes ...")
    t0 = time.perf_counter()
    out = cmech_track(cantilever_spec(1.0 / n, nodes, output_every=max(1, ppp // 400)))
    wall = time.perf_counter() - t0
    if not out["status"] == "completed":
        raise RuntimeError(f"the case 1 reference failed: {out['message']}")
    ref = reference_track(out["t"], out["xy"])
    period = first_period(out["t"], out["xy"][:, 1])
    f0 = out["history"].frames[0].links["rod"]
    xs, ys = np.asarray(f0["x"], float), np.asarray(f0["y"], float)
    shape = (np.linspace(0.0, 1.0, len(xs)), xs, ys)
    rows = [{"kind": "case1_ref", "what": "reference", "peer": "cmech", "ppp": ppp, "dt": 1.0 / n,
             "nodes": nodes[0] * nodes[1], "wall_s": wall, "period_s": period, "period_error": period / T1 - 1,
             "tip0": [float(v) for v in out["xy"][0]], "vs_ref": 0.0}]
    if not quick:
        checks: list[tuple[str, Callable[[], dict], dict]] = [
            ("check", lambda: cmech_track(cantilever_spec(1.0 / steps_per_second(CHECK_PPP), CHECK_NODES,
                                                          output_every=max(1, CHECK_PPP // 400))),
             {"peer": "cmech", "ppp": CHECK_PPP, "nodes": CHECK_NODES[0] * CHECK_NODES[1]}),
            ("check", lambda: opensees_release(OS_CHECK[0], 1.0 / steps_per_second(OS_CHECK[1]), END,
                                               mass="consistent", every=max(1, OS_CHECK[1] // 400)),
             {"peer": "OpenSees consistent", "ppp": OS_CHECK[1], "nodes": OS_CHECK[0]}),
        ]
        for what, fn, knobs in checks:
            if knobs["peer"].startswith("OpenSees") and not peers.opensees_available():
                continue
            _log(f"dynamics: case 1 reference check, {knobs['peer']} {knobs['ppp']} steps/period, {knobs['nodes']} ...")
            t0 = time.perf_counter()
            c = fn()
            wall = time.perf_counter() - t0
            p = first_period(c["t"], c["xy"][:, 1])
            rows.append({"kind": "case1_ref", "what": what, **knobs, "dt": 1.0 / steps_per_second(knobs["ppp"]),
                         "wall_s": wall, "period_s": p, "period_error": p / T1 - 1,
                         "tip0": [float(v) for v in c["xy"][0]], "vs_ref": track_error(c["t"], c["xy"], ref)})
    return ref, {"shape": shape}, rows


def case1(repeats: int, quick: bool) -> list[dict]:
    """Case 1 over every peer's knobs (see the module docstring)."""
    ref, extra, rows = case1_reference(quick)
    ppps = QUICK_PPP if quick else PPP
    for nodes in (QUICK_NODES if quick else NODES):
        for ppp in ppps:
            n = steps_per_second(ppp)
            spec = cantilever_spec(1.0 / n, nodes, output_every=_every(ppp))
            out, times = _timed(functools.partial(cmech_track, spec), repeats, quick)
            row = _row("case1", "cmech", {"ppp": ppp, "dt": 1.0 / n, "nodes": nodes[0] * nodes[1],
                                          "knob": f"{nodes[0]}x{nodes[1]} nodes, T/{ppp}"}, times, out)
            row["message"] = out["message"] if out["status"] != "completed" else ""
            _errors(row, out, ref)
            rows.append(row)
            _log(f"  cmech {row['knob']}: {row['wall_s']:.3f} s, period {row['period_error']:+.2e}, "
                 f"tip {row['tip_error']:.2e} L")
    if peers.opensees_available():
        for mass, els in (("lumped", QUICK_OS if quick else OS_LUMPED), ("consistent", QUICK_OS if quick else
                                                                         OS_CONSISTENT)):
            for el in els:
                for ppp in ppps:
                    n = steps_per_second(ppp)
                    fn = functools.partial(opensees_release, el, 1.0 / n, END, mass=mass, every=_every(ppp))
                    try:
                        out, times = _timed(fn, repeats, quick)
                    except peers.OpenSeesFailed as exc:
                        out, times = {"status": f"failed: {exc}", "t": np.zeros(0), "xy": np.zeros((0, 2))}, [math.inf]
                    row = _row("case1", f"OpenSees {mass}", {"ppp": ppp, "dt": 1.0 / n, "nodes": el,
                                                             "knob": f"{el} el., T/{ppp}"}, times, out)
                    _errors(row, out, ref)
                    rows.append(row)
                    _log(f"  OpenSees {mass} {row['knob']}: {row['wall_s']:.3f} s, period "
                         f"{row['period_error']:+.2e}, tip {row['tip_error']:.2e} L")
    if not quick and pyelastica_available():
        pyelastica_release(4, PE_DT, 1e-3, extra["shape"])  # numba compiles its kernels
        for el in PE_ELEMENTS:
            t0 = time.perf_counter()
            out = pyelastica_release(el, PE_DT, END, extra["shape"])
            times = [time.perf_counter() - t0]
            row = _row("case1", "PyElastica", {"ppp": T1 / PE_DT, "dt": PE_DT, "nodes": el,
                                               "knob": f"{el} el., dt {PE_DT:g} s"}, times, out)
            _errors(row, out, ref)
            rows.append(row)
            _log(f"  PyElastica {row['knob']}: {row['wall_s']:.1f} s, period {row['period_error']:+.2e}, "
                 f"tip {row['tip_error']:.2e} L")
    runs = [r for r in rows if r["kind"] == "case1"]
    for metric in ("period_error", "tip_error"):
        front = pareto([(r["wall_min_s"], abs(r[metric])) for r in runs])
        for r, f in zip(runs, front, strict=True):
            r[f"front_{metric}"] = f
    rows += equal_accuracy(runs)
    return rows


def _best(runs: list[dict], peer: str, ok: Callable[[dict], bool]) -> dict | None:
    cands = [r for r in runs if r["peer"] == peer and ok(r) and math.isfinite(r["wall_min_s"])]
    return min(cands, key=lambda r: r["wall_min_s"]) if cands else None


def _period_within(r: dict, limit: float) -> bool:
    return bool(abs(r["period_error"]) <= limit)


def _tip_within(r: dict, limit: float) -> bool:
    return bool(r["tip_error"] <= limit)


def equal_accuracy(runs: list[dict]) -> list[dict]:
    """Per accuracy target: each peer's fastest run that meets it, and the best peer's time over cmech's."""
    targets: list[tuple[str, Callable[[dict], bool]]] = []
    for p in PERIOD_TARGETS:
        targets.append((f"period <= {p:g}", functools.partial(_period_within, limit=p)))
    for e in TIP_TARGETS:
        targets.append((f"tip <= {e:g} L", functools.partial(_tip_within, limit=e)))
    pb, eb = BOTH_TARGET
    targets.append((f"period <= {pb:g} and tip <= {eb:g} L",
                    lambda r: abs(r["period_error"]) <= pb and r["tip_error"] <= eb))
    out = []
    for name, ok in targets:
        row: dict = {"kind": "case1_equal", "target": name}
        for peer in PEERS:
            b = _best(runs, peer, ok)
            row[peer] = None if b is None else {"wall_s": b["wall_min_s"], "median_s": b["wall_s"], "knob": b["knob"]}
        others = [row[p] for p in PEERS[1:] if row[p] is not None]
        best = min(others, key=lambda v: v["wall_s"]) if others else None
        row["best_peer"] = next((p for p in PEERS[1:] if row[p] is not None and row[p] is best), None)
        row["ratio"] = best["wall_s"] / row["cmech"]["wall_s"] if best and row["cmech"] else math.nan
        out.append(row)
    return out


# --------------------------------------------------------------------------- case 2
def case2(repeats: int, quick: bool) -> list[dict]:
    """Case 2: Ex. I.1 as it is, cmech and OpenSees against both finest runs; and the thesis' Newmark rule at
    the example's step."""
    ex = json.loads((EXAMPLES / "ch4_ex1_free_vibration.json").read_text())
    force = ex["dynamics"]["preload"][0]["Fy"]
    end = ex["dynamics"]["time"]["end"]
    step = ex["dynamics"]["time"]["step"]
    w_lin = OMEGA1
    runs: list[dict] = []
    outs: list[dict] = []
    grid = QUICK_LARGE_CMECH if quick else LARGE_CMECH
    thesis = (step, (4, 8), THESIS_NEWMARK)
    for dt, nodes, newmark in [*[(d, n, None) for d, n in grid], thesis]:
        spec = copy.deepcopy(ex)
        spec["dynamics"]["time"]["step"] = dt
        if newmark is not None:
            spec["dynamics"]["newmark"] = newmark
        spec["solver"].update({"segments": nodes[0], "steps": nodes[1]})
        out, times = _timed(functools.partial(cmech_track, spec), 1 if (dt, nodes) == grid[-1] else repeats,
                            quick)
        hist: History = out["history"]
        knob = f"{nodes[0]}x{nodes[1]} nodes, dt {dt:g}"
        if newmark is not None:
            knob += ", the thesis' Newmark sigma 0.005"
        elif dt == step and nodes == (4, 8):
            knob += " (the example)"
        row = _row("case2", "cmech", {"dt": dt, "nodes": nodes[0] * nodes[1], "knob": knob,
                                      "scheme": "thesis" if newmark is not None else "example"}, times, out)
        row["balance_error"] = float(hist.energy["balance_error"][-1]) if len(hist.energy) else math.nan
        row["strain0"] = float(hist.energy["strain"][0]) if len(hist.energy) else math.nan
        row["message"] = out["message"]
        runs.append(row)
        outs.append(out)
    if peers.opensees_available():
        os_grid = QUICK_LARGE_OS if quick else LARGE_OS
        for mass, el, dt in os_grid:
            fn = functools.partial(opensees_release, el, dt, end, mass=mass, tip_force=force,  # (1/2, 1/4)
                                   pre_steps=LARGE_PRE_STEPS)
            try:
                out, times = _timed(fn, 1 if (mass, el, dt) == os_grid[-1] else repeats, quick)
            except peers.OpenSeesFailed as exc:
                out, times = {"status": f"failed: {exc}", "t": np.zeros(0), "xy": np.zeros((0, 2))}, [math.inf]
            runs.append(_row("case2", f"OpenSees {mass}", {"dt": dt, "nodes": el, "knob": f"{el} el., dt {dt:g}",
                                                           "scheme": "example"}, times, out))
            outs.append(out)
    # the finest of each method: cmech's last, OpenSees' last (consistent mass, finest mesh and step)
    refs = {}
    for label, peer in (("cmech", "cmech"), ("OpenSees", "OpenSees")):
        idx = [i for i, r in enumerate(runs) if r["peer"].startswith(peer) and r["status"] == "completed"
               and r["scheme"] == "example"]
        if idx:
            i = idx[-1]
            refs[label] = (i, reference_track(outs[i]["t"], outs[i]["xy"]))
    for r, out in zip(runs, outs, strict=True):
        ok = r["status"] == "completed"
        r["period_s"] = (2 * math.pi / abs(fitted_frequencies(out["t"], out["xy"][:, 1],
                                                              [w_lin, 6.27 * w_lin])[0]) if ok else math.nan)
        r["tip0"] = [float(v) for v in out["xy"][0]] if len(out["xy"]) else None
        for label, (i, spl) in refs.items():
            r[f"vs_{label}"] = track_error(out["t"], out["xy"], spl) if ok else math.inf
            r[f"is_{label}_ref"] = runs[i] is r
        like_example = r["peer"] == "OpenSees lumped" and (r["nodes"], r["dt"]) == (32, ex["dynamics"]["time"]["step"])
        if ok and (r.get("is_cmech_ref") or r.get("is_OpenSees_ref") or "(the example)" in r["knob"] or like_example):
            r["track"] = {"t": out["t"].tolist(), "xy": out["xy"].tolist()}
        _log(f"  case 2 {r['peer']} {r['knob']}: {r['wall_s']:.3f} s, period {r['period_s']:.4f} s, "
             + ", ".join(f"vs {k} {r.get(f'vs_{k}', math.nan):.1e} L" for k in refs))
    return runs


# --------------------------------------------------------------------------- case 3
FOURBAR_MODELS = (("compliant", "ch4_ex5_fourbar"), ("rigid", "ch4_ex5_fourbar_rigid"))
"""Case 3's mechanisms: the example as the thesis gives it, and with its steel crank and follower rigid bodies."""


def case3(repeats: int, quick: bool) -> list[dict]:
    """Case 3: the four-bar's 1.2 s at the ``FOURBAR_DT`` steps, with compliant and with rigid crank and follower."""
    rows = []
    for (model, name), dt in itertools.product(FOURBAR_MODELS, FOURBAR_DT[:1] if quick else FOURBAR_DT):
        fb = json.loads((EXAMPLES / f"{name}.json").read_text())
        spec = copy.deepcopy(fb)
        spec["dynamics"]["time"]["step"] = dt
        spec["dynamics"]["time"]["output_every"] = max(1, int(round(0.01 / dt)))
        hist, times = _timed(functools.partial(simulate, spec), min(repeats, 5), quick)
        en = hist.energy
        work = float(en["work_loads"][-1] + en["work_prescribed"][-1]) if len(en) else math.nan
        bal = float(en["balance_error"][-1]) if len(en) else math.nan
        rows.append({"kind": "case3", "model": model, "dt": dt, "end": spec["dynamics"]["time"]["end"],
                     "status": hist.status,
                     "steps": hist.steps, **_time_stats(times), "work_J": work, "balance_error_J": bal,
                     "balance_relative": bal / work if work else math.nan,
                     "unknowns": hist.unknowns, "message": hist.message})
        _log(f"  four-bar ({model}) dt {dt:g}: {rows[-1]['wall_s']:.2f} s, balance {bal:.3g} J of {work:.4g} J")
    return rows


# --------------------------------------------------------------------------- profile
PROFILE_TOP = 15


def profile_rows(label: str, spec: dict) -> list[dict]:
    """cProfile of one ``simulate(spec)``: the top ``PROFILE_TOP`` functions by own time."""
    prof = cProfile.Profile()
    t0 = time.perf_counter()
    prof.runcall(simulate, spec)
    total = time.perf_counter() - t0
    stats = pstats.Stats(prof, stream=io.StringIO())
    entries = []
    for (file, line, fn), (_, nc, tt, ct, _) in stats.stats.items():  # type: ignore[attr-defined]
        rel = file.replace(str(ROOT) + os.sep, "")
        if "site-packages" in rel:
            rel = rel.split("site-packages" + os.sep, 1)[1]
        entries.append({"function": f"{rel}:{line}({fn})", "calls": nc, "tottime_s": tt, "cumtime_s": ct})
    entries.sort(key=lambda e: -e["tottime_s"])
    by_cum = sorted((e for e in entries if "solver" in e["function"]), key=lambda e: -e["cumtime_s"])[:8]
    return [{"kind": "profile", "run": label, "total_s": total, "top": entries[:PROFILE_TOP], "cumulative": by_cum}]


# --------------------------------------------------------------------------- the run
def _machine() -> str:
    load = os.getloadavg()[0] if hasattr(os, "getloadavg") else math.nan
    return (f"{platform.processor() or platform.machine()}, {os.cpu_count()} cores, python "
            f"{platform.python_version()}, load average {load:.1f} at the start")


def _source() -> str:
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


def run(repeats: int = 30, *, out_dir: Path | None = None) -> list[dict]:
    """The benchmark; ``repeats < 10`` is the quick mode.

    Parameters
    ----------
    repeats : int
        Timed calls per configuration at most (the full run times each for about ``TIME_PER_CONFIG`` s,
        at least ``MIN_REPS`` calls).
    out_dir : Path, optional
        Where to write ``dynamics.md`` and ``img/dynamics*.png`` (default: ``docs/`` for the full run, nothing
        for the quick one).

    Returns
    -------
    list of dict
        Rows by ``kind``: ``case1_ref``, ``case1``, ``case1_equal``, ``case2``, ``case3``, ``profile``, ``meta``.
    """
    quick = repeats < 10
    t_start = time.perf_counter()
    meta: dict = {"kind": "meta", "quick": quick, "repeats": repeats, "date": datetime.date.today().isoformat(),
                  "machine": _machine(), "source": _source(), "opensees": _opensees_version(),
                  "pyelastica": _pyelastica_version() if pyelastica_available() else "PyElastica not installed"}
    simulate(cantilever_spec(0.01, (2, 8), end=0.03))   # compile / load the kernels before any clock runs
    if peers.opensees_available():
        opensees_release(4, 0.01, 0.03, mass="consistent")
    rows: list[dict] = []
    _log("dynamics: case 1 (small amplitude) ...")
    rows += case1(repeats, quick)
    _log("dynamics: case 2 (Ex. I.1 as it is) ...")
    rows += case2(repeats, quick)
    _log("dynamics: case 3 (four-bar) ...")
    rows += case3(repeats, quick)
    if not quick:
        _log("dynamics: profiles ...")
        rows += profile_rows("case 1, 4x8 nodes, T/100", cantilever_spec(1.0 / steps_per_second(100), (4, 8)))
        fb = json.loads((EXAMPLES / "ch4_ex5_fourbar.json").read_text())
        rows += profile_rows("four-bar, dt 0.001", fb)
    meta["seconds"] = time.perf_counter() - t_start
    meta["load_end"] = os.getloadavg()[0] if hasattr(os, "getloadavg") else math.nan
    rows.append(meta)
    if out_dir is not None or not quick:
        out = Path(out_dir) if out_dir is not None else ROOT / "docs"
        (out / "img").mkdir(parents=True, exist_ok=True)
        charts = write_charts(rows, out / "img")
        (out / "dynamics.md").write_text(write_doc(rows, charts))
        _log(f"dynamics: wrote {out / 'dynamics.md'}")
    return rows


# --------------------------------------------------------------------------- output
def _f(v: float | None, fmt: str = ".2e") -> str:
    if v is None or (isinstance(v, float) and not math.isfinite(v)):
        return "-"
    return format(v, fmt)


def _s(r: dict) -> str:
    """Median (min) wall time, s."""
    if not math.isfinite(r["wall_s"]):
        return "-"
    digits = 3 if r["wall_s"] < 10 else 1
    return f"{r['wall_s']:.{digits}f} ({r['wall_min_s']:.{digits}f})"


def _x(v: float | None) -> str:
    return "-" if v is None or not math.isfinite(v) else (f"{v:.2f}x" if v < 10 else f"{v:.1f}x")


def reference_table(rows: list[dict]) -> list[str]:
    """Markdown rows of the case 1 reference and its checks."""
    out = ["| run | peer | steps per period | dt (s) | mass nodes / elements | wall s | period (s) | period / T1 - 1 | "
           "initial tip (m) | tip history vs reference / L |", "|---|---|---|---|---|---|---|---|---|---|"]
    for r in rows:
        if r["kind"] == "case1_ref":
            out.append(f"| {r['what']} | {r['peer']} | {r['ppp']:g} | {r['dt']:.3g} | {r['nodes']} | "
                       f"{r['wall_s']:.1f} | "
                       f"{r['period_s']:.6f} | {r['period_error']:+.2e} | ({r['tip0'][0]:.6f}, {r['tip0'][1]:.6f}) | "
                       f"{_f(r['vs_ref'])} |")
    return out


def case1_table(rows: list[dict]) -> list[str]:
    """Markdown rows of every case 1 run."""
    out = ["| peer | knob | dt (s) | wall s, median (min) | calls | ms per step | Newton its per step | "
           "period / T1 - 1 | tip error / L | front: period | front: tip | status |",
           "|---|---|---|---|---|---|---|---|---|---|---|---|"]
    for r in rows:
        if r["kind"] == "case1":
            status = r["status"] if r["status"] == "completed" else f"{r['status']} {r.get('message', '')}"
            its = r.get("iterations")
            out.append(f"| {r['peer']} | {r['knob']} | {r['dt']:.3g} | {_s(r)} | {r['reps']} | "
                       f"{_f(r.get('ms_per_step', math.nan), '.3f')} | {_f(its, '.2f') if its is not None else '-'} | "
                       f"{_f(r['period_error'], '+.2e')} | {_f(r['tip_error'])} | "
                       f"{'yes' if r['front_period_error'] else ''} | {'yes' if r['front_tip_error'] else ''} | "
                       f"{status} |")
    return out


def front_lines(rows: list[dict]) -> list[str]:
    """The Pareto fronts of case 1 (all peers together), one line per error."""
    runs = [r for r in rows if r["kind"] == "case1"]
    out = []
    for metric, label in (("period_error", "|period error|"), ("tip_error", "tip error / L")):
        front = sorted((r for r in runs if r[f"front_{metric}"]), key=lambda r: r["wall_min_s"])
        pts = "; ".join(f"{r['peer']} {r['knob']} ({r['wall_min_s']:.3f} s, {abs(r[metric]):.1e})" for r in front)
        n_cm = sum(r["peer"] == "cmech" for r in front)
        out.append(f"- {label}: {len(front)} points, {n_cm} of them cmech's: {pts}")
    return out


def equal_table(rows: list[dict]) -> list[str]:
    """Markdown rows of the equal-accuracy comparison."""
    out = ["| target | " + " | ".join(f"{p}: fastest (s)" for p in PEERS) + " | best peer / cmech |",
           "|---|" + "---|" * (len(PEERS) + 1)]
    for r in rows:
        if r["kind"] == "case1_equal":
            cells = [("not reached" if r[p] is None else f"{r[p]['wall_s']:.3f} ({r[p]['knob']})") for p in PEERS]
            out.append(f"| {r['target']} | " + " | ".join(cells) + f" | {_x(r['ratio'])} |")
    return out


def case2_table(rows: list[dict]) -> list[str]:
    """Markdown rows of case 2."""
    out = ["| peer | knob | wall s, median (min) | calls | period (s) | tip vs cmech finest / L | "
           "tip vs OpenSees finest / L | energy balance error / initial strain energy | status |",
           "|---|---|---|---|---|---|---|---|---|"]
    for r in rows:
        if r["kind"] == "case2":
            knob = r["knob"] + (" **(cmech finest)**" if r.get("is_cmech_ref") else "") + (
                " **(OpenSees finest)**" if r.get("is_OpenSees_ref") else "")
            bal = (f"{r['balance_error'] / r['strain0']:+.2e}" if r["peer"] == "cmech"
                   and math.isfinite(r.get("balance_error", math.nan)) else "-")
            out.append(f"| {r['peer']} | {knob} | {_s(r)} | {r['reps']} | {_f(r['period_s'], '.4f')} | "
                       f"{_f(r.get('vs_cmech'))} | {_f(r.get('vs_OpenSees'))} | {bal} | {r['status']} |")
    return out


def case3_table(rows: list[dict]) -> list[str]:
    """Markdown rows of case 3."""
    out = ["| crank and follower | dt (s) | steps | unknowns per step | wall s, median (min) | calls | "
           "applied work (J) | energy balance error (J) | relative to the work | status |",
           "|---|---|---|---|---|---|---|---|---|---|"]
    for r in rows:
        if r["kind"] == "case3":
            out.append(f"| {r.get('model', 'compliant')} | {r['dt']:g} | {r['steps']} | {r['unknowns']} | {_s(r)} | "
                       f"{r['reps']} | {r['work_J']:.2f} | {r['balance_error_J']:+.3f} | {r['balance_relative']:+.2%} "
                       f"| {r['status']} |")
    return out


def profile_tables(rows: list[dict]) -> list[str]:
    """Markdown tables of the profiles."""
    out: list[str] = []
    for r in rows:
        if r["kind"] != "profile":
            continue
        out += [f"**{r['run']}** ({r['total_s']:.2f} s under cProfile), top {PROFILE_TOP} by own time:", "",
                "| function | calls | own s | cumulative s |", "|---|---|---|---|"]
        out += [f"| `{e['function']}` | {e['calls']} | {e['tottime_s']:.3f} | {e['cumtime_s']:.3f} |" for e in r["top"]]
        out += ["", "cmech's own functions by cumulative time:", "", "| function | calls | cumulative s | share |",
                "|---|---|---|---|"]
        out += [f"| `{e['function']}` | {e['calls']} | {e['cumtime_s']:.3f} | {e['cumtime_s'] / r['total_s']:.0%} |"
                for e in r["cumulative"]]
        out.append("")
    return out


def targets(rows: list[dict]) -> list[str]:
    """The issue's targets, met or not, from the rows."""
    out = []
    runs = [r for r in rows if r["kind"] == "case1"]
    for metric, label in (("period_error", "period error"), ("tip_error", "tip error")):
        front = [r for r in runs if r[f"front_{metric}"]]
        n_cm = sum(r["peer"] == "cmech" for r in front)
        verdict = "**met**" if n_cm else "**not met**"
        out.append(f"- cmech on the Pareto front of {label} against wall time (case 1): {verdict} ({n_cm} of the "
                   f"{len(front)} front points are cmech's)")
    for r in rows:
        if r["kind"] != "case1_equal":
            continue
        if r["cmech"] is None:
            out.append(f"- >= {TARGET_RATIO:g}x faster than the best peer at {r['target']}: **not met** (cmech "
                       "does not reach it on its grid)")
        elif r["best_peer"] is None:
            out.append(f"- >= {TARGET_RATIO:g}x faster than the best peer at {r['target']}: no peer reaches it "
                       f"(cmech does, in {r['cmech']['wall_s']:.3f} s)")
        else:
            ok = r["ratio"] >= TARGET_RATIO
            out.append(f"- >= {TARGET_RATIO:g}x faster than the best peer at {r['target']}: "
                       f"**{'met' if ok else 'not met'}** ({r['best_peer']} {r[r['best_peer']]['wall_s']:.3f} s "
                       f"against cmech {r['cmech']['wall_s']:.3f} s: {_x(r['ratio'])})")
    for r in rows:
        if r["kind"] == "case3" and r["dt"] == FOURBAR_DT[0] and r.get("model", "compliant") == "compliant":
            ok = r["status"] == "completed" and r["wall_min_s"] < FOURBAR_TARGET_S
            out.append(f"- four-bar 1.2 s in under {FOURBAR_TARGET_S:g} s of wall time (the example's dt "
                       f"{r['dt']:g} s): **{'met' if ok else 'not met'}** ({r['wall_min_s']:.2f} s min, "
                       f"{r['wall_s']:.2f} s median)")
    return out


def format_rows(rows: list[dict]) -> str:
    """The tables of a run as text (``cmech bench dynamics`` prints it)."""
    meta = next((r for r in rows if r["kind"] == "meta"), {})
    parts = [f"dynamics benchmark{' (quick)' if meta.get('quick') else ''}: wall time to simulate, median (min) s",
             "", f"case 1 (small amplitude, T1 = {T1:.6f} s): reference and checks", *reference_table(rows), "",
             "case 1 runs", *case1_table(rows), "", "Pareto fronts:", *front_lines(rows), "",
             "equal accuracy:", *equal_table(rows), "", "case 2 (Ex. I.1 as it is)", *case2_table(rows), "",
             "case 3 (four-bar)", *case3_table(rows)]
    if any(r["kind"] == "profile" for r in rows):
        parts += ["", "profiles:", *profile_tables(rows)]
    parts += ["", "targets:", *targets(rows)]
    if meta:
        parts.append(f"\n{meta['seconds']:.0f} s ({meta['machine']}; {meta['source']})")
    return "\n".join(parts)


STYLE = {"cmech": ("o", "C0"), "OpenSees lumped": ("s", "C3"), "OpenSees consistent": ("D", "C1"),
         "PyElastica": ("^", "C2")}


def write_charts(rows: list[dict], img: Path) -> list[str]:
    """``dynamics.png`` (case 1: both errors against wall time) and ``dynamics_large.png`` (case 2's tip
    histories); returns the file names written (none without matplotlib)."""
    try:
        import matplotlib

        matplotlib.use("Agg")
        import matplotlib.pyplot as plt
    except ImportError:
        return []
    runs = [r for r in rows if r["kind"] == "case1" and math.isfinite(r["wall_min_s"])]
    fig, axes = plt.subplots(1, 2, figsize=(13, 6.2))
    for ax, metric, label in ((axes[0], "period_error", "|first period / Euler-Bernoulli - 1|"),
                              (axes[1], "tip_error", "largest tip distance from the reference / L")):
        for peer in PEERS:
            rs = [r for r in runs if r["peer"] == peer and math.isfinite(r[metric])]
            marker, colour = STYLE[peer]
            if peer == "PyElastica":
                if rs:
                    pts = sorted((r["wall_min_s"], max(abs(r[metric]), 1e-9)) for r in rs)
                    ax.loglog(*zip(*pts, strict=True), marker=marker, color=colour, ms=6, lw=0.9,
                              label="PyElastica, " + ", ".join(str(n) for n in sorted(r["nodes"] for r in rs))
                              + f" el. (dt {PE_DT:g} s)")
                continue
            groups = sorted({r["nodes"] for r in rs})
            for gi, g in enumerate(groups):
                pts = sorted((r["wall_min_s"], max(abs(r[metric]), 1e-9)) for r in rs if r["nodes"] == g)
                unit = "mass nodes" if peer == "cmech" else "el."
                ax.loglog(*zip(*pts, strict=True), marker=marker, color=colour, ms=3.5 + 1.2 * gi, lw=0.9,
                          alpha=0.45 + 0.55 * (gi + 1) / len(groups), label=f"{peer}, {g} {unit}")
        front = sorted((r["wall_min_s"], abs(r[metric])) for r in runs if r[f"front_{metric}"])
        if front:
            ax.step(*zip(*front, strict=True), where="post", color="k", lw=0.8, ls=":", label="Pareto front")
        for tgt in (PERIOD_TARGETS if metric == "period_error" else TIP_TARGETS):
            ax.axhline(tgt, color="grey", lw=0.6, ls="--")
        ax.set_xlabel("wall time to simulate 1 s (s, least of the timed calls)")
        ax.set_ylabel(label)
        ax.set_title("case 1: " + ("first period" if metric == "period_error" else "tip history over 1 s"))
        ax.grid(True, which="both", alpha=0.3)
    handles, labels = axes[0].get_legend_handles_labels()
    fig.legend(handles, labels, fontsize=7, ncol=5, loc="lower center", frameon=False,
               title="each line: one mesh over the time steps T/25 .. T/400 (PyElastica: over its element count)",
               title_fontsize=7.5)
    fig.tight_layout(rect=(0, 0.14, 1, 1))
    fig.savefig(img / "dynamics.png", dpi=110)
    plt.close(fig)
    names = ["dynamics.png"]
    large = [r for r in rows if r["kind"] == "case2" and r.get("track")]
    if large:
        fig, axes = plt.subplots(2, 1, figsize=(10, 6.5), sharex=True)
        ref = next((r for r in large if r.get("is_cmech_ref")), None)
        spl = reference_track(np.array(ref["track"]["t"]), np.array(ref["track"]["xy"])) if ref else None
        for i, r in enumerate(large):
            t, xy = np.array(r["track"]["t"]), np.array(r["track"]["xy"])
            colour = f"C{i}"
            ls = "-" if r["peer"] == "cmech" else "--"
            axes[0].plot(t, xy[:, 1], lw=1, ls=ls, color=colour, label=f"{r['peer']}, {r['knob']}")
            if spl is not None and r is not ref:
                axes[1].semilogy(t, np.maximum(np.hypot(*(xy - spl(t)).T) / L, 1e-9), lw=0.8, ls=ls, color=colour,
                                 label=f"{r['peer']}, {r['knob']}")
        axes[0].set_ylabel("tip y (m)")
        axes[0].set_title("case 2: Ex. I.1 as it is (tip released from (1.016, 0.406) m)")
        axes[0].legend(fontsize=7)
        axes[1].set_ylabel("tip distance from cmech's finest / L")
        axes[1].set_xlabel("t (s)")
        axes[1].legend(fontsize=7)
        for ax in axes:
            ax.grid(True, alpha=0.3)
        fig.tight_layout()
        fig.savefig(img / "dynamics_large.png", dpi=110)
        plt.close(fig)
        names.append("dynamics_large.png")
    return names


def write_doc(rows: list[dict], charts: list[str]) -> str:
    """``docs/dynamics.md`` from the rows of a run."""
    meta = next(r for r in rows if r["kind"] == "meta")
    pe = "" if "not installed" in meta["pyelastica"] else f", {meta['pyelastica']}"
    lines = [
        "# Dynamics: accuracy against wall time (issue 11, Benchmark)", "",
        f"Generated by `cmech bench dynamics` (`benchmarks/dynamics.py`, up to {meta['repeats']} timed calls per "
        f"configuration, {meta['seconds'] / 60:.1f} min) on {meta['date']} ({meta['source']}): {meta['machine']}, "
        f"{meta['opensees']}{pe}; load average {meta.get('load_end', math.nan):.1f} at the end (the machine is "
        "shared). Every figure comes from this one run; `cmech bench dynamics -o rows.json` keeps them all.", ""]
    if "dynamics.png" in charts:
        lines += ["![case 1: period and tip errors against wall time, every peer over its knobs](img/dynamics.png)", ""]
    lines += ["## Targets", "", *targets(rows), "", "## Reading", "", *reading(rows), "",
              "## Method", "", *method_lines(), "",
              "## Case 1: small amplitude", "",
              f"T1 (Euler-Bernoulli) = {T1:.6f} s; preload Fy = {SMALL_F:.4f} N (tip at {SMALL_TIP:g} L); 1 s = "
              f"{END / T1:.2f} periods.", "", "Reference and its checks:", "", *reference_table(rows), "",
              "Every run (wall time to simulate 1 s; ms per step from the least time; *front*: on the Pareto front "
              "of that error against the least wall time, all peers together):", "", *case1_table(rows), "",
              "Pareto fronts:", "", *front_lines(rows), "",
              "Equal accuracy: each peer's fastest run on its grid that meets the target (the least of its timed "
              "calls, s), and the best peer's time over cmech's (above 1: cmech is faster):", "",
              *equal_table(rows), "",
              "## Case 2: Ex. I.1 as it is", ""]
    if "dynamics_large.png" in charts:
        lines += ["![case 2: tip histories and their distance from cmech's finest run](img/dynamics_large.png)", ""]
    lines += [*case2_table(rows), "", "## Case 3: the four-bar (Ex. II.2)", "", *case3_table(rows), ""]
    if any(r["kind"] == "profile" for r in rows):
        lines += ["## Where cmech's time goes", "", "cProfile of one run each (the profiler's overhead inflates "
                  "the many small calls):", "", *profile_tables(rows)]
    return "\n".join(lines).rstrip() + "\n"


def method_lines() -> list[str]:
    """How the benchmark measures (the doc's Method section)."""
    return [
        f"- Rod: Ex. I.1's steel rod, L = {L} m, {B * 1e3:g} x {H * 1e3:g} mm, E = {E:g} Pa, G = {G:g} Pa, "
        f"rho = {RHO:g} kg/m^3, clamped at x = 0; cmech's link model is the extensible elastica (EA = E b h), "
        "without rotary inertia; OpenSees the same EA and EI; PyElastica a Cosserat rod (shear and rotary inertia "
        "included, both ~1e-6 of the period here).",
        "- Case 1 start: a static solve under the tip preload, then released at t = 0 (cmech `dynamics.preload`; "
        "OpenSees static `LoadControl`, `loadConst`, pattern removed, and the consistent initial acceleration set "
        "with `setNodeAccel` (lumped: the released force over the tip node's mass; consistent: M^-1 f with the "
        "mass matrix of the deformed rod from `GimmeMCK`); PyElastica starts at rest from cmech's preloaded "
        "centre line, its directors along the chords). No damping; average acceleration (Newmark 1/2, 1/4; cmech "
        "`sigma: 0`).",
        "- Period: a least-squares fit of three cosine/sine pairs (the first three modes, started at the "
        "Euler-Bernoulli frequencies) and a constant to the tip's y history over the 1 s (scipy `curve_fit`), "
        "against T1 (with two pairs, as in `tests/dynamics`, the third mode's share biases the first frequency by "
        "~1e-5 over 2 periods). Tip error: the largest distance of the tip from the reference's (a cubic spline "
        "through its frames) over the run's own frames, / L. Newton iterations per step: cmech's at its output "
        "frames, OpenSees' `testIter` of every step.",
        f"- Knobs: cmech dt = T1 / {{{', '.join(map(str, PPP))}}} (rounded to a whole number of steps in 1 s) and "
        f"{', '.join(f'{a}x{b}' for a, b in NODES)} (segments x RK4 steps: {', '.join(str(a * b) for a, b in NODES)} "
        f"mass nodes); OpenSees the same steps and {', '.join(map(str, OS_LUMPED))} elements (lumped mass), "
        f"{', '.join(map(str, OS_CONSISTENT))} (consistent mass); PyElastica {', '.join(map(str, PE_ELEMENTS))} "
        f"elements at dt = {PE_DT:g} s (`PositionVerlet` is explicit: the shear-rotation mode of the 3.2 mm thick "
        "rod, sqrt(G A / rho I), limits the step to about 5.7e-7 s whatever the element count, so only the "
        "element count is a knob; 1e-6 s diverges). Frames: every step up to T/100, every PPP/100-th step above "
        f"(the same for OpenSees); PyElastica every {PE_OUTPUT:g} s.",
        f"- Wall time: of the whole call that simulates 1 s, after a warm-up of each code, over repeated calls (the "
        f"first, then more until {TIME_PER_CONFIG:g} s, at least {MIN_REPS}; the finest runs of case 2 and "
        "PyElastica's ~50 s runs once). The machine is shared with other jobs (load averages above), which "
        "inflate single calls at random, so the comparisons (fronts, equal accuracy, ratios, targets, the chart) "
        "use the least time of each configuration, its least disturbed call; the tables also give the median.",
        "- Case 2: the example's spec (preload Fy = 7.187 N, Bossak rho_inf 0.9 i.e. alpha_m = -0.0526, a1 = 0.5526, "
        "a2 = 0.5540; OpenSees `Newmark` 1/2 1/4, the average acceleration rule, as its `GeneralizedAlpha` is not "
        "Bossak's scheme (see `opensees_release`), the preload in 10 load steps), tip histories over its 1 s "
        "against each method's finest run; periods from the two-mode fit of `tests/dynamics` (the first mode and "
        "6.27 times it). Beside it, cmech with the thesis' Newmark sigma 0.005 at the example's step.",
        "- Case 3: `examples/ch4_ex5_fourbar.json` as it is (8x8 nodes per link, sigma 0), dt 0.001 and 0.0005 s, "
        "the energy balance error (T + U - T0 - U0 - work) at 1.2 s; and `examples/ch4_ex5_fourbar_rigid.json`, "
        "the same with the steel crank and follower rigid bodies (one segment each, the coupler as before).",
    ]


def _pairs(runs: list[dict]) -> list[tuple[dict, dict]]:
    """cmech runs and the OpenSees lumped-mass runs with as many elements as cmech has mass nodes, same step."""
    os_at = {(r["nodes"], r["ppp"]): r for r in runs if r["peer"] == "OpenSees lumped"}
    return [(r, os_at[(r["nodes"], r["ppp"])]) for r in runs
            if r["peer"] == "cmech" and (r["nodes"], r["ppp"]) in os_at]


def _elongation(dt: float) -> float:
    """Newmark's (average acceleration) relative period elongation ``(omega_1 dt)^2 / 12`` at the step ``dt``."""
    return (OMEGA1 * dt) ** 2 / 12


def reading(rows: list[dict]) -> list[str]:
    """What the numbers of this run say, generated from them."""
    out: list[str] = []
    runs = [r for r in rows if r["kind"] == "case1" and r["status"] == "completed"]
    cm = [r for r in runs if r["peer"] == "cmech"]
    refs = [r for r in rows if r["kind"] == "case1_ref"]
    if refs:
        ref = refs[0]
        checks = "; ".join(f"{r['peer']} at T/{r['ppp']:g} with {r['nodes']} "
                           f"{'nodes' if r['peer'] == 'cmech' else 'el.'}"
                           f" is {r['vs_ref']:.1e} L from it (period {r['period_error']:+.1e})" for r in refs[1:])
        out.append(f"- Reference (cmech at T/{ref['ppp']:g}, {ref['nodes']} mass nodes, {ref['wall_s']:.0f} s): its "
                   f"period is {ref['period_error']:+.1e} from Euler-Bernoulli (the fit, the 1 % amplitude and the "
                   "mass lumping together)" + (f"; {checks}" if checks else "") + ". Tip errors below ~1e-5 L are "
                   "within its own uncertainty.")
    pairs = _pairs(runs)
    if pairs:
        ratio = [c["wall_min_s"] / o["wall_min_s"] for c, o in pairs]
        pr = [abs(c["period_error"]) / abs(o["period_error"]) for c, o in pairs]
        elong = [abs(r["period_error"] / _elongation(r["dt"]) - 1) for r in cm]
        out.append(f"- Accuracy per mass node: at every step and mesh of the grid where both ran ({len(pairs)} pairs: "
                   f"{', '.join(str(n) for n in sorted({c['nodes'] for c, _ in pairs}))} nodes), cmech's period error "
                   f"is {min(pr):.2g} to {max(pr):.2g} of OpenSees' lumped-mass one with as many elements. cmech's "
                   "mass at the nodes has Gregory's weights (`dynamics.mass_lumping`), exact for cubics, so its "
                   "spatial error falls with N^-4 (the trapezoidal lumping's, like OpenSees' lumped mass, is about "
                   "0.5 / N^2): its period errors are Newmark's elongation (omega dt)^2 / 12 within "
                   f"{min(elong):.1%} to {max(elong):.1%} over the grid. On the same discretization cmech takes "
                   f"{min(ratio):.1f} to {max(ratio):.1f}x OpenSees' time.")
    fin = max(PPP if not any(r["ppp"] == 400 for r in cm) else [400])
    at_fin = sorted((r for r in cm if r["ppp"] == fin), key=lambda r: r["nodes"])
    if len(at_fin) >= 2:
        a, b = at_fin[0], at_fin[-1]
        growth = b["wall_min_s"] / a["wall_min_s"]
        its = statistics.mean(r["iterations"] for r in cm if r["iterations"])
        out.append(f"- cmech's cost against its mass nodes: at T/{fin}, {b['nodes'] / a['nodes']:g}x the nodes "
                   f"({a['nodes']} to {b['nodes']}) take {growth:.1f}x the time ({a['wall_min_s']:.2f} to "
                   f"{b['wall_min_s']:.2f} s, {a['ms_per_step']:.2f} to {b['ms_per_step']:.2f} ms per step, about "
                   f"{its:.1f} Newton iterations per step)"
                   + (": a fixed cost per Newton iteration dominates, not the links' flow" if growth < 3 else "")
                   + ". OpenSees' time grows with its elements; with consistent mass 4 elements already reach the "
                   "spatial limit, so its fastest runs are 4-element ones.")
    eq = [r for r in rows if r["kind"] == "case1_equal" and r["cmech"] is not None and math.isfinite(r["ratio"])]
    if eq:
        lo, hi = min(eq, key=lambda r: r["ratio"]), max(eq, key=lambda r: r["ratio"])
        out.append(f"- Equal accuracy: the best peer (OpenSees) over cmech ranges from {_x(lo['ratio'])} "
                   f"({lo['target']}) to {_x(hi['ratio'])} ({hi['target']}); above 1 would mean cmech is faster. "
                   + ("cmech is slower than OpenSees at every accuracy of this grid." if hi["ratio"] < 1 else
                      "cmech is faster at " + ", ".join(r["target"] for r in eq if r["ratio"] >= 1) + "."))
    pe = sorted((r for r in runs if r["peer"] == "PyElastica"), key=lambda r: r["nodes"])
    if pe:
        pred = ", ".join(f"{((1 - 1 / (2 * r['nodes'])) ** 2 - 1):+.1%}" for r in pe)
        got = ", ".join(f"{r['period_error']:+.1%}" for r in pe)
        out.append(f"- PyElastica: the period errors {got} at {', '.join(str(r['nodes']) for r in pe)} elements halve "
                   f"with each doubling (first order): `OneEndFixedBC` holds the first element's director, so the rod "
                   f"is clamped about half an element out, and (1 - 1 / 2n)^2 - 1 predicts {pred}. Each run takes "
                   f"{min(r['wall_s'] for r in pe):.0f}-{max(r['wall_s'] for r in pe):.0f} s: {pe[0]['steps']} "
                   "explicit "
                   "steps, whatever the elements. It reaches none of the targets on this grid.")
    else:
        out.append("- PyElastica: not in this run (quick mode, or not installed).")
    large = [r for r in rows if r["kind"] == "case2" and r["status"] == "completed"]
    ex = next((r for r in large if "(the example)" in r["knob"]), None)
    cref = next((r for r in large if r.get("is_cmech_ref")), None)
    oref = next((r for r in large if r.get("is_OpenSees_ref")), None)
    step = ex["dt"] if ex else math.nan
    like = next((r for r in rows if r["kind"] == "case2" and r["peer"] == "OpenSees lumped" and r["dt"] == step
                 and r["nodes"] == 32), None)
    steps = [r for r in large if r["peer"] == "cmech" and not r.get("is_cmech_ref") and r["scheme"] == "example"]
    if ex and cref and oref:
        shrink = ", ".join(f"{a['vs_cmech'] / b['vs_cmech']:.1f}x" for a, b in itertools.pairwise(steps))
        out.append(f"- Case 2: the example as it is (dt {step:g} s, Bossak rho_inf 0.9) is {ex['vs_cmech']:.1e} L "
                   f"from cmech's finest run and {ex['vs_OpenSees']:.1e} L from OpenSees' finest; the two finest runs "
                   f"(independent methods) are {cref['vs_OpenSees']:.1e} L apart. Periods: cmech finest "
                   f"{cref['period_s']:.4f} s, OpenSees finest {oref['period_s']:.4f} s, the example "
                   f"{ex['period_s']:.4f} s (thesis 0.49 s, measured 0.485 s; linear {T1:.4f} s). The example's "
                   "error is its time step's" + (f": cmech's error shrinks by {shrink} as dt halves"
                                                 if len(steps) > 2 else "")
                   + f"; the example takes {ex['wall_min_s']:.2f} s.")
    thesis = next((r for r in rows if r["kind"] == "case2" and r.get("scheme") == "thesis"), None)
    if thesis:
        told = (f"completes the 1 s, its energy balance {thesis['balance_error'] / thesis['strain0']:+.2%} of the "
                "initial strain energy" if thesis["status"] == "completed" else f"fails: {thesis['message']}")
        os_told = ""
        if like:
            os_told = (" OpenSees' average acceleration rule at that step (32 lumped elements) "
                       + ("completes" if like["status"] == "completed" else f"{like['status']}") + ".")
        out.append(f"- Case 2 with the thesis' Newmark sigma 0.005 at dt {thesis['dt']:g} s (cmech, 4x8 nodes): it "
                   f"{told}.{os_told} The release strikes every mode, and in this large motion Newmark's rule lets "
                   "energy flow into those the step does not resolve; Bossak's damps them (its balance error above "
                   "is energy taken out, never put in).")
    fb = [r for r in rows if r["kind"] == "case3"]
    if fb:
        out.append("- Case 3: the four-bar's 1.2 s take " + ", ".join(
            f"{r['wall_min_s']:.2f} s at dt {r['dt']:g} s with {r.get('model', 'compliant')} crank and follower "
            f"(energy balance {r['balance_relative']:+.2%} of the work)" for r in fb)
            + f"; the target is under {FOURBAR_TARGET_S:g} s (the compliant example's).")
    for p in (r for r in rows if r["kind"] == "profile"):
        top = {e["function"].split("(")[-1].rstrip(")"): e for e in p["top"]}
        parts = [f"{name} {top[name]['tottime_s'] / p['total_s']:.0%}" for name in
                 ("flow_dynamic", "residual_jacobian", "lu_factor", "end_quantities") if name in top]
        out.append(f"- Profile, {p['run']} ({p['total_s']:.2f} s profiled): own time " + ", ".join(parts)
                   + "; the rest is spread over small numpy/scipy calls per Newton iteration.")
    return out
