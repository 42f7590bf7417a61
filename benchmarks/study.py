"""Speed against accuracy, stability maps and model choice (issue 4, sections 1, 2 and 4).

``run(quick=False, out_dir=ROOT / "docs")`` measures every method over its own accuracy knob on
each scene, writes per-scene log-log charts (error against median wall time, PNG and SVG) and
CSVs to ``out_dir/img/``, a headline chart, stability maps across the cantilever load index
k = P L^2 / EI and across the six-bar load Fy, the elastica-against-Timoshenko error and the
``model: "auto"`` choice, and ``out_dir/benchmarks.md`` with the charts, tables and a reading
generated from the numbers of the same run.

Scenes and references: the cantilever (k = 1, 10, 100 and an inclined load; Frisch-Fay closed form,
``tests/reference/frisch_fay.py``), the end moment of a full circle (exact), an initially curved
quarter-circle cantilever, the planar spring of Ch. 2 Ex. 4 and the six-bar of Ch. 5 Ex. 2 (cmech at
tol 1e-12, checked in the same run against the independent FE and OpenSees answers), and a Timoshenko
cantilever with h/L = 1/4 (cmech at tol 1e-12, checked against the linear Timoshenko closed form at a
small load and against OpenSees).  Peers: ``scipy.integrate.solve_bvp``, the finite-difference scheme of
Ch. 2.5.1 and OpenSees (``benchmarks/peers.py``), the pseudo-rigid-body model, and the corotational FE of
``tests/reference/corotational_fe.py`` over elements per link.

Pseudo-rigid-body model (Howell): a rigid link of length gamma L hinged at the characteristic
pivot (1 - gamma) L from the clamp, with a torsional spring K = gamma K_Theta EI / L.  A tip force
P in direction (cos alpha, sin alpha) has moment gamma L P sin(alpha - Theta) about the pivot, so
equilibrium K Theta = gamma L P sin(alpha - Theta) gives, with k = P L^2 / EI,

    K_Theta Theta = k sin(alpha - Theta)      (gamma cancels; one root in 0 < Theta < alpha)
    x_tip = L (1 - gamma + gamma cos Theta),  y_tip = gamma L sin Theta.

Run it as ``python -m benchmarks.study [--quick] [--out DIR]``.
"""

from __future__ import annotations

import argparse
import csv
import functools
import json
import math
import statistics
import sys
import time
from collections.abc import Callable
from dataclasses import asdict, dataclass, field
from pathlib import Path

import numpy as np
from scipy.integrate import solve_bvp
from scipy.optimize import brentq

ROOT = Path(__file__).resolve().parent.parent
sys.path.insert(0, str(ROOT / "tests"))

from reference import corotational_fe as fe  # noqa: E402
from reference.frisch_fay import cantilever_tip  # noqa: E402
from specs import EXAMPLES, cantilever, sixbar  # noqa: E402

from benchmarks import branches, peers  # noqa: E402
from benchmarks.peers import cantilever_bvp, sixbar_bvp  # noqa: E402
from solver import Result, solve, sweep  # noqa: E402

GAMMA, K_THETA = 0.85, 2.65
TOLS = [1e-3, 1e-4, 1e-5, 1e-6, 1e-7, 1e-8, 1e-9, 1e-10, 1e-11]
STEPS = [2, 4, 8, 16, 32, 64]
INTEGRATORS = ["rk4", "dopri5", "dop853"]
SEGMENTS = [1, 2, 4, 8, 16]           # shooting segments per link (GMSM's own knob), at SEGMENT_STEPS steps each
SEGMENT_STEPS = 4
SERIES = [2, 3, 4, 5, 6, 7]             # power series degrees of App. D (integrators series2 .. series7)
SERIES_STEPS = [1, 2, 4, 8, 16, 32, 64]  # steps per segment; 1 step per link is the thesis' algebraic method
ELEMENTS = [8, 16, 32, 64, 128]
OS_ELEMENTS = [8, 16, 32, 64, 128, 256, 512, 1024]
FDM_INTERVALS = [10, 20, 50, 100, 200, 500, 1000, 2000, 5000, 10000]
BRANCH_TOL = 1e-6
PEER_BRANCH_TOL = 1e-3  # discretized peers in the stability maps (their mesh error there is < 1e-4)
MAP_ELEMENTS = 128      # OpenSees elements per link in the stability maps
MAP_INTERVALS = 400     # FDM intervals in the stability map
MAP_STATE_BUDGET = 80000  # solve_bvp in the stability maps: at most this many nodes x states (20000 nodes for the
                          # 4-state cantilever, 4000 for the 20-state six-bar) so that failures fail fast
SHEAR_SWITCH = 0.5     # solver/_solve.py: auto runs Timoshenko when the shear estimate exceeds 0.5 tol
EQUAL = 1e-8          # equal-accuracy level for the solve_bvp ratio
EQUAL_FE = 1e-6       # and for the OpenSees, FE and FDM ratios
TARGET_OS = 30.0      # issue 4 target: >= 30x faster than OpenSees at 1e-6 (cantilever, six-bar)
SLOW = 0.3            # s: calls slower than this get fewer repeats (3)
VERY_SLOW = 3.0       # s: and slower than this, one
COLOURS = {"physical": "#2e8b57", "wrong branch": "#e69f00", "failed": "#c0392b"}
OS_METHOD = "OpenSees (elements/link)"
FDM_METHOD = "FDM (intervals)"
TIMO = {"hL": 0.25, "EG": 2.6, "k": 3.0}   # Timoshenko scene: square section, E/G, load index
ARC = {"sweep": math.pi / 2, "k": 3.0}     # arc scene: unit quarter circle, tip force k downwards


class Failed(RuntimeError):
    """A method that did not return an answer at this knob value."""


@dataclass
class Point:
    scene: str
    method: str
    knob: str
    value: float
    error: float          # NaN when status == "failed"
    median_s: float       # NaN when status == "failed"
    repeats: int
    status: str           # "ok" or "failed"
    note: str = ""


@dataclass
class Scene:
    name: str
    slug: str
    spec: Callable[..., dict]                      # solver options -> spec
    error: Callable[[Result], float]               # cmech Result -> error
    bvp: Callable[[float], float] | None           # tol -> error (raises Failed)
    fe_error: Callable[[dict], float]              # FE / OpenSees joints {id: {x, y, dx, dy, ...}} -> error
    prbm: Callable[[], float] | None = None        # -> error
    fdm: Callable[[int], float] | None = None      # intervals -> error (raises Failed)
    metric: str = "tip position error / L"
    fe: bool = True                                # the in-repo (Euler-Bernoulli) FE applies
    curved: bool = False                           # mesh links as polylines (peers.polyline_spec)
    timoshenko: bool = False                       # OpenSees with a shear-flexible section
    reference: str = ""                            # what the reference is, for the doc
    about: str = ""                                # what the scene is, for the doc
    checks: list[str] = field(default_factory=list)  # independent checks of the reference, for the doc


# --------------------------------------------------------------------------- peers and references
def prbm_tip(k: float, alpha: float, L: float = 1.0) -> tuple[float, float]:
    """Pseudo-rigid-body tip position (gamma = 0.85, K_Theta = 2.65) for load index k at angle alpha."""
    if k == 0:
        return L, 0.0
    th = brentq(lambda t: K_THETA * t - k * math.sin(alpha - t), 0.0, alpha, xtol=1e-15)
    return L * (1 - GAMMA + GAMMA * math.cos(th)), GAMMA * L * math.sin(th)


def moment_bvp(M: float, tol: float, nodes: int = 11):
    """End moment M on the unit cantilever, posed to solve_bvp like ``peers.cantilever_bvp``
    (state ``psi, m, x, y``; ``m(1) = M``; no force, so ``m' = 0``)."""

    def f(u, y):
        return np.vstack([y[1], np.zeros_like(y[0]), np.cos(y[0]), np.sin(y[0])])

    def jac(u, y):
        J = np.zeros((4, 4, y.shape[1]))
        J[0, 1] = 1.0
        J[2, 0] = -np.sin(y[0])
        J[3, 0] = np.cos(y[0])
        return J

    u = np.linspace(0.0, 1.0, nodes)
    y0 = np.zeros((4, nodes))
    y0[2] = u
    res = solve_bvp(f, lambda ya, yb: np.array([ya[0], ya[2], ya[3], yb[1] - M]), u, y0, fun_jac=jac,
                    tol=tol, max_nodes=200000)
    return (res.y[2, -1], res.y[3, -1]), res


def _fdm_error(fx: float, fy: float, M: float, tip: tuple[float, float], curvature: float = 0.0):
    def fn(n: int) -> float:
        (xt, yt, _), info = peers.fdm_cantilever(fx, fy, M, n, curvature=curvature)
        if not info["success"]:
            raise Failed(info["message"])
        return math.hypot(xt - tip[0], yt - tip[1])
    return fn


def _cantilever_scene(k: float, alpha: float, label: str) -> Scene:
    x, y, _ = cantilever_tip(k, alpha)

    def err(res) -> float:
        tip = res.joint("J2")
        return math.hypot(tip.x - x, tip.y - y)

    def bvp(tol: float) -> float:
        (xt, yt, _), res = cantilever_bvp(k, alpha, tol)
        if not res.success:
            raise Failed(res.message)
        return math.hypot(xt - x, yt - y)

    def prbm() -> float:
        xp, yp = prbm_tip(k, alpha)
        return math.hypot(xp - x, yp - y)

    return Scene(label, label.replace(" ", "_").replace("=", "").replace("/", "_").replace(",", ""),
                 lambda **o: cantilever(P=k, alpha=alpha, **o), err, bvp,
                 lambda j: math.hypot(j["J2"]["x"] - x, j["J2"]["y"] - y), prbm,
                 _fdm_error(k * math.cos(alpha), k * math.sin(alpha), 0.0, (x, y)),
                 reference="Frisch-Fay closed form",
                 about=f"straight unit cantilever (L = EI = 1), tip force k = {k:g} at {alpha / math.pi:.3g} pi")


def _moment_scene() -> Scene:
    M = 2 * math.pi     # full circle: the tip returns to the clamp, (0, 0)

    def bvp(tol: float) -> float:
        (xt, yt), res = moment_bvp(M, tol)
        if not res.success:
            raise Failed(res.message)
        return math.hypot(xt, yt)

    return Scene("end moment, full circle", "moment_circle", lambda **o: cantilever(P=0.0, M=M, **o),
                 lambda r: math.hypot(r.joint("J2").x, r.joint("J2").y), bvp,
                 lambda j: math.hypot(j["J2"]["x"], j["J2"]["y"]), fdm=_fdm_error(0.0, 0.0, M, (0.0, 0.0)),
                 reference="exact circle (tip back at the clamp)",
                 about="straight unit cantilever, end moment M = 2 pi EI / L (the beam closes into a full circle)")


def _sixbar_scene() -> Scene:
    ref_res = solve(sixbar(Fy=1.0, tol=1e-12))
    ref, ref_y = ref_res.joint("J4").dy, ref_res.joint("J4").y

    def bvp(tol: float) -> float:
        dy, res = sixbar_bvp(1.0, tol)
        if not res.success:
            raise Failed(res.message)
        return abs(dy - ref)

    return Scene("six-bar Fy=1 N", "sixbar", lambda **o: sixbar(Fy=1.0, **o), lambda r: abs(r.joint("J4").dy - ref),
                 bvp, lambda j: abs(j["J4"]["y"] - ref_y), metric="|J4 dy error| (m)",
                 reference="cmech at tol 1e-12 (J4 dy); `tests/test_fe_crosscheck.py` checks it against the "
                           "converged, Richardson-extrapolated in-repo FE to 5e-7 m",
                 about="thesis Ch. 5 Ex. 2 (`tests/specs.py` `sixbar`): five clamped links, EI = 0.3 N m^2, "
                       "Fy = 1 N at J2, output J4 dy")


def arc_spec(k: float = ARC["k"], sweep_: float = ARC["sweep"], **solver) -> dict:
    """Unit cantilever (L = EI = 1) bent initially into a circular arc of ``sweep_`` (quarter circle: radius
    2 / pi), clamped at the origin tangent to +x, turning counter-clockwise; tip force k along -y."""
    R = 1.0 / sweep_
    return {"name": "arc cantilever",
            "joints": [{"id": "J1", "x": 0.0, "y": 0.0, "ground": "fixed"},
                       {"id": "J2", "x": R * math.sin(sweep_), "y": R * (1.0 - math.cos(sweep_))}],
            "links": [{"id": "L1", "start": "J1", "end": "J2", "EI": 1.0, "shape": {"type": "arc", "sweep": sweep_}}],
            "loads": [{"joint": "J2", "Fy": -k}],
            "solver": {"tol": 1e-10, **solver}}


def _arc_scene() -> Scene:
    k, sw = ARC["k"], ARC["sweep"]
    ref = solve(arc_spec(tol=1e-12)).joint("J2")
    x, y = ref.x, ref.y

    def bvp(tol: float) -> float:
        (xt, yt, _), res = peers.curved_cantilever_bvp(0.0, -k, 0.0, sw, tol)
        if not res.success:
            raise Failed(res.message)
        return math.hypot(xt - x, yt - y)

    return Scene(f"arc (quarter circle) k={k:g}", "arc", lambda **o: arc_spec(**o),
                 lambda r: math.hypot(r.joint("J2").x - x, r.joint("J2").y - y), bvp,
                 lambda j: math.hypot(j["J2"]["x"] - x, j["J2"]["y"] - y),
                 fdm=_fdm_error(0.0, -k, 0.0, (x, y), curvature=sw), curved=True,
                 reference="cmech at tol 1e-12 (tip position)",
                 about=f"initially curved link: unit circular arc of sweep {sw:.4g} rad (L = EI = 1), clamped at the "
                       f"origin tangent to +x, turning counter-clockwise; tip force k = {k:g} along -y")


def spring_spec(**solver) -> dict:
    spec = json.loads((EXAMPLES / "ch2_ex4_planar_spring.json").read_text())
    spec["solver"] = {"tol": 1e-9, **solver}
    return spec


def _spring_scene() -> Scene:
    spec0 = spring_spec()
    ref = solve(spring_spec(tol=1e-12)).joint("A").dx
    xa = next(j["x"] for j in spec0["joints"] if j["id"] == "A")

    def bvp(tol: float) -> float:
        dx, res = peers.planar_spring_bvp(spec0, tol)
        if not res.success:
            raise Failed(res.message)
        return abs(dx - ref)

    return Scene("planar spring (Ch. 2 Ex. 4)", "planar_spring", lambda **o: spring_spec(**o),
                 lambda r: abs(r.joint("A").dx - ref), bvp, lambda j: abs(j["A"]["x"] - xa - ref),
                 metric="|A dx error| (um)", curved=True, reference="cmech at tol 1e-12 (A dx)",
                 about="`examples/ch2_ex4_planar_spring.json`: eta = 1.6 cos(5 pi u), L = 50 um, EI = 10.4 N um^2, "
                       "A a clamped slider along x, Fx = 0.05 N")


def timoshenko_spec(k: float = TIMO["k"], **solver) -> dict:
    # the axis as stiff as the OpenSees peer's (peers.OPENSEES_EA EI / L^2): shear alone is compared
    spec = _section_spec(TIMO["hL"], TIMO["EG"], k, **{"model": "timoshenko", **solver})
    sec = spec["links"][0]["section"]
    spec["links"][0]["EA"] = peers.OPENSEES_EA * sec["E"] * sec["b"] * sec["h"] ** 3 / 12.0
    return spec


def _timoshenko_scene() -> Scene:
    ref = solve(timoshenko_spec(tol=1e-12)).joint("J2")
    x, y = ref.x, ref.y
    checks = []
    # independent check 1: the linear Timoshenko closed form at a small load
    small = 1e-4
    lin_spec = timoshenko_spec(k=small, tol=1e-12)
    sec = lin_spec["links"][0]["section"]
    EI = sec["E"] * sec["h"] ** 4 / 12.0
    P = lin_spec["loads"][0]["Fy"]
    closed = P / (3.0 * EI) + P / (5.0 / 6.0 * sec["G"] * sec["b"] * sec["h"])
    got = solve(lin_spec).joint("J2").dy
    checks.append(f"at k = {small:g} cmech's tip deflection is {got / closed - 1:+.1e} (relative) from the linear "
                  f"Timoshenko closed form P L^3 / (3 EI) + P L / (kappa G A) (the nonlinear part is O(k^2))")
    return Scene(f"Timoshenko h/L=1/4 k={TIMO['k']:g}", "timoshenko", lambda **o: timoshenko_spec(**o),
                 lambda r: math.hypot(r.joint("J2").x - x, r.joint("J2").y - y), None,
                 lambda j: math.hypot(j["J2"]["x"] - x, j["J2"]["y"] - y), fe=False, timoshenko=True,
                 reference=f"cmech (model timoshenko) at tol 1e-12; square section h/L = {TIMO['hL']:g}, "
                           f"E/G = {TIMO['EG']:g}, kappa = 5/6, vertical tip force", checks=checks,
                 about=f"straight cantilever, `model: \"timoshenko\"`, square section h/L = {TIMO['hL']:g}, E = 1e9, "
                       f"E/G = {TIMO['EG']:g}, vertical tip force k = P L^2 / EI = {TIMO['k']:g}")


# --------------------------------------------------------------------------- measuring
def _measure(scene: Scene, method: str, knob: str, value: float, fn: Callable[[], float], repeats: int,
             note: Callable[[], str] | None = None) -> Point:
    """The first call gives the error and is the warm-up; then ``repeats`` timed calls (fewer when slow)."""
    try:
        t0 = time.perf_counter()
        e = fn()
        first = time.perf_counter() - t0
        if not math.isfinite(e):
            raise Failed(f"non-finite error {e}")
    except Exception as exc:  # noqa: BLE001 - any failure of a method is a data point
        return Point(scene.name, method, knob, value, math.nan, math.nan, 0, "failed", str(exc)[:160])
    n = repeats if first < SLOW else max(1, min(3 if first < VERY_SLOW else 1, repeats))
    times = []
    for _ in range(n):
        t0 = time.perf_counter()
        fn()
        times.append(time.perf_counter() - t0)
    return Point(scene.name, method, knob, value, e, statistics.median(times), n, "ok", note() if note else "")


def _cmech(scene: Scene, **opts) -> Callable[[], float]:
    def fn() -> float:
        res = solve(scene.spec(**opts))
        if not res.converged:
            raise Failed(res.message)
        return scene.error(res)
    return fn


def _fe_model(scene: Scene, n: int):
    if scene.curved:   # one straight element per polyline link, EA = 1e5 EI / L_link^2 as for straight links
        return fe.from_spec(peers.polyline_spec(scene.spec(), n), 1, ea_factor=1e5 / n**2)
    return fe.from_spec(scene.spec(), n)


def _joints_of(scene: Scene, res: dict) -> dict:
    ids = [j["id"] for j in scene.spec()["joints"]]
    return {"joints": {j: res["joints"][j] for j in ids}}


def _fe(scene: Scene, n: int) -> Callable[[], float]:
    model = _fe_model(scene, n)
    return lambda: scene.fe_error(fe.solve(model)["joints"])


def _fe_richardson(scene: Scene, n: int) -> Callable[[], float]:
    """FE on n and 2n elements per link, Richardson-extrapolated (O(h^2)); the time is both solves."""
    coarse, fine = _fe_model(scene, n), _fe_model(scene, 2 * n)
    return lambda: scene.fe_error(fe.richardson(_joints_of(scene, fe.solve(coarse)),
                                                _joints_of(scene, fe.solve(fine))))


def _opensees(scene: Scene, n: int) -> tuple[Callable[[], float], Callable[[], str]]:
    """OpenSees from ``wipe`` to ``analyze`` and the answer; the first call finds the number of load steps
    (1, doubled on failure), the timed repeats use that number, as a user who knows it would."""
    used: dict = {}

    def fn() -> float:
        r = peers.opensees_solve(scene.spec(), n, steps=used.get("steps"), timoshenko=scene.timoshenko)
        used["steps"] = r["steps"]
        return scene.fe_error(r["joints"])

    return fn, lambda: f"{used.get('steps')} load step(s)"


def _fdm(scene: Scene, n: int) -> Callable[[], float]:
    assert scene.fdm is not None
    return functools.partial(scene.fdm, n)


def measure_scene(scene: Scene, quick: bool) -> list[Point]:
    tols = [1e-3, 1e-6, 1e-9] if quick else TOLS
    bvp_tols = [1e-3, 1e-6] if quick else TOLS
    steps = [4, 16] if quick else STEPS
    elements = [8, 16] if quick else ELEMENTS
    os_elements = [16, 64] if quick else OS_ELEMENTS
    intervals = [10, 100, 1000] if quick else FDM_INTERVALS
    reps = 2 if quick else 7
    slow_reps = 1 if quick else 3
    pts: list[Point] = []
    for m in ("gmsm", "gsm", "bounded-gn"):
        pts += [_measure(scene, f"cmech {m} (tol)", "tol", t, _cmech(scene, tol=t, method=m), reps) for t in tols]
    for integ in INTEGRATORS:
        pts += [_measure(scene, f"cmech gmsm {integ} (steps)", "steps", s,
                         _cmech(scene, tol=1e-12, steps=s, integrator=integ), reps) for s in steps]
    pts += [_measure(scene, f"cmech gmsm dop853 (segments, {SEGMENT_STEPS} steps each)", "segments", g,
                     _cmech(scene, tol=1e-12, steps=SEGMENT_STEPS, segments=g, integrator="dop853"), reps)
            for g in ([1, 4] if quick else SEGMENTS)]
    for deg in ([5] if quick else SERIES):
        # the power series of App. D: one segment per link, its own steps (the method refuses shear and
        # non-constant curvature: those scenes record it as failed with the reason)
        pts += [_measure(scene, f"cmech power series {deg} (steps)", "steps", s,
                         _cmech(scene, tol=1e-12, steps=s, segments=1, integrator=f"series{deg}"), reps)
                for s in ([1, 8] if quick else SERIES_STEPS)]
    if scene.bvp is not None:
        pts += [_measure(scene, "solve_bvp (tol)", "tol", t, functools.partial(scene.bvp, t), reps) for t in bvp_tols]
    if scene.prbm is not None:
        pts.append(_measure(scene, "PRBM", "-", math.nan, scene.prbm, reps))
    if scene.fdm is not None:
        pts += [_measure(scene, FDM_METHOD, "intervals", n, _fdm(scene, n), reps) for n in intervals]
    for n in os_elements:
        fn, note = _opensees(scene, n)
        pts.append(_measure(scene, OS_METHOD, "elements", n, fn, reps, note))
    if scene.fe:
        pts += [_measure(scene, "corotational FE (elements/link)", "elements", n, _fe(scene, n), slow_reps)
                for n in elements]
        pts += [_measure(scene, "corotational FE + Richardson (n, 2n)", "elements", n, _fe_richardson(scene, n),
                         slow_reps) for n in elements[:-1]]
    return pts


def reference_check(scene: Scene, pts: list[Point]) -> str:
    """How close the independent methods of this run come to the scene's reference (the smallest error of
    solve_bvp, OpenSees, FE, FDM points), plus the scene's own checks."""
    if "closed form" in scene.reference or "exact" in scene.reference:
        return ""
    indep = [p for p in pts if p.status == "ok" and not p.method.startswith("cmech") and p.method != "PRBM"]
    out = []
    for prefix in ("solve_bvp", "OpenSees", "corotational FE + Richardson", "corotational FE (", "FDM"):
        ps = [p for p in indep if p.method.startswith(prefix)]
        if ps:
            best = min(ps, key=lambda p: p.error)
            out.append(f"{best.method} at {best.knob} {best.value:g}: {best.error:.1e}")
    txt = ("closest independent answers of this run: " + "; ".join(out)) if out else "no independent answer converged"
    return "; ".join([txt] + scene.checks)


# --------------------------------------------------------------------------- analysis
def pareto(pts: list[Point]) -> list[Point]:
    ok = sorted((p for p in pts if p.status == "ok"), key=lambda p: (p.median_s, p.error))
    front, best = [], math.inf
    for p in ok:
        if p.error < best:
            front.append(p)
            best = p.error
    return front


def fastest_at(pts: list[Point], method_prefix: str, level: float) -> Point | None:
    ok = [p for p in pts if p.status == "ok" and p.method.startswith(method_prefix) and p.error <= level]
    return min(ok, key=lambda p: p.median_s) if ok else None


def ratio(pts: list[Point], peer: str, level: float, ours: str = "cmech gmsm (tol)") -> str:
    a, b = fastest_at(pts, ours, level), fastest_at(pts, peer, level)
    if a is None:
        return f"cmech does not reach {level:g}"
    if b is None and not any(p.status == "ok" and p.method.startswith(peer) for p in pts):
        return f"{peer} fails at every knob value"
    if b is None:
        best = min((p.error for p in pts if p.status == "ok" and p.method.startswith(peer)), default=math.nan)
        return f"{peer} does not reach {level:g} (best {best:.1e})"
    return f"{b.median_s / a.median_s:.1f}x ({b.median_s * 1e3:.2f} ms / {a.median_s * 1e3:.2f} ms)"


# --------------------------------------------------------------------------- charts
def _plt():
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    return plt


FLOOR = 1e-16   # errors of exactly 0 are drawn here


def _style(methods: list[str]) -> dict[str, dict]:
    plt = _plt()
    markers = "osD^v<>phX*P"
    colours = [plt.get_cmap("tab10")(i) for i in range(10)] + [plt.get_cmap("tab20")(i) for i in (1, 3, 5, 7)]
    return {m: {"marker": markers[i % len(markers)], "color": colours[i % len(colours)]}
            for i, m in enumerate(methods)}


def _draw(ax, pts: list[Point], methods: list[str], style: dict[str, dict], labels: dict[str, str] | None = None):
    for m in methods:
        ok = [p for p in pts if p.method == m and p.status == "ok"]
        if not ok:
            continue
        ok.sort(key=lambda p: p.value if not math.isnan(p.value) else 0)
        ax.loglog([p.median_s * 1e3 for p in ok], [max(p.error, FLOOR) for p in ok], ms=5, lw=1.2,
                  ls="-" if len(ok) > 1 else "none", label=(labels or {}).get(m, m), **style[m])


def chart_scene(scene: Scene, pts: list[Point], img: Path) -> list[Path]:
    plt = _plt()
    fig, ax = plt.subplots(figsize=(8.5, 6))
    methods = list(dict.fromkeys(p.method for p in pts))
    _draw(ax, pts, methods, _style(methods))
    front = pareto(pts)
    ax.loglog([p.median_s * 1e3 for p in front], [max(p.error, FLOOR) for p in front], color="k", lw=3, alpha=0.15,
              label="Pareto front")
    ax.axhline(EQUAL, color="grey", ls=":", lw=1)
    ax.axhline(EQUAL_FE, color="grey", ls="--", lw=0.8)
    ax.set_xlabel("median wall time per solve (ms)")
    ax.set_ylabel(scene.metric)
    ax.set_title(scene.name)
    ax.grid(True, which="both", alpha=0.3)
    ax.legend(fontsize=7, loc="best")
    fig.tight_layout()
    return _save(fig, img, f"study_{scene.slug}")


HEADLINE = {"cmech gmsm (tol)": "cmech (default: gmsm, tol knob)", "solve_bvp (tol)": "scipy solve_bvp (tol)",
            OS_METHOD: "OpenSees corotational (elements/link)",
            "corotational FE (elements/link)": "in-repo corotational FE (elements/link)"}


def chart_headline(scenes: list[Scene], points: dict[str, list[Point]], img: Path) -> list[Path]:
    """Cantilever k = 10 and six-bar side by side: cmech default against solve_bvp, OpenSees and the FE."""
    plt = _plt()
    picked = [s for s in scenes if s.slug in ("cantilever_k10", "sixbar")]
    fig, axes = plt.subplots(1, len(picked), figsize=(6.2 * len(picked), 4.8), squeeze=False)
    methods = list(HEADLINE)
    style = _style(methods)
    for ax, s in zip(axes[0], picked, strict=True):
        _draw(ax, points[s.name], methods, style, HEADLINE)
        ax.axhline(EQUAL_FE, color="grey", ls="--", lw=0.8)
        ax.set_xlabel("median wall time per solve (ms)")
        ax.set_ylabel(s.metric)
        ax.set_title(s.name)
        ax.grid(True, which="both", alpha=0.3)
    axes[0][0].legend(fontsize=8, loc="best")
    fig.suptitle("Error against wall time (lower left is better); dashed: 1e-6", fontsize=10)
    fig.tight_layout()
    return _save(fig, img, "headline")


def _save(fig, img: Path, stem: str) -> list[Path]:
    """Write a chart as PNG and SVG and close it."""
    out = [img / f"{stem}.{ext}" for ext in ("png", "svg")]
    for p in out:
        fig.savefig(p, dpi=110)
    _plt().close(fig)
    return out


# --------------------------------------------------------------------------- stability maps
CMECH_VARIANTS = [("gmsm + continuation", "gmsm", True), ("gmsm cold", "gmsm", False),
                  ("gsm + continuation", "gsm", True), ("gsm cold", "gsm", False),
                  ("bounded-gn + continuation", "bounded-gn", True), ("bounded-gn cold", "bounded-gn", False)]


def _attempt(fn: Callable[[], tuple[bool, int, str, dict | None]]) -> tuple[bool, int, str, dict | None, float]:
    t0 = time.perf_counter()
    try:
        ok, it, msg, pos = fn()
    except Exception as exc:  # noqa: BLE001 - a failure is a data point
        ok, it, msg, pos = False, int(getattr(exc, "iterations", 0)), str(exc), None
    return ok, it, msg, pos, time.perf_counter() - t0


def _cmech_run(spec: dict, ids: list[str]) -> Callable[[], tuple[bool, int, str, dict | None]]:
    def fn():
        res = solve(spec)
        pos = {j: (res.joint(j).x, res.joint(j).y) for j in ids} if res.converged else None
        return res.converged, res.iterations, res.message, pos
    return fn


def _opensees_run(spec: dict, ids: list[str], steps: int) -> Callable[[], tuple[bool, int, str, dict | None]]:
    def fn():
        r = peers.opensees_solve(spec, MAP_ELEMENTS, steps=steps)
        return True, r["iterations"], "converged", {j: (r["joints"][j]["x"], r["joints"][j]["y"]) for j in ids}
    return fn


def _row(key: str, load: float, label: str, run: tuple, ref: dict, tol: float) -> dict:
    ok, it, msg, pos, dt = run
    err = max(math.hypot(pos[j][0] - ref[j][0], pos[j][1] - ref[j][1]) for j in ref) if ok and pos else math.nan
    cls = "failed" if not ok else ("physical" if err <= tol else "wrong branch")
    return {key: load, "method": label, "class": cls, "iterations": it, "tip_error": err, "time_s": dt,
            "branch_tol": tol, "message": str(msg)[:120]}


def stability(quick: bool) -> tuple[list[float], list[dict]]:
    """Cantilever, vertical tip force, k from 0.1 to 1000: cmech methods cold and with continuation, and the
    peers cold (one load step) and with load steps, classified against Frisch-Fay."""
    ks = [0.1, 10.0, 100.0] if quick else [float(k) for k in np.geomspace(0.1, 1000.0, 15)]
    rows = []
    for k in ks:
        x, y, _ = cantilever_tip(k, math.pi / 2)
        ref = {"J2": (x, y)}
        for label, m, cont in CMECH_VARIANTS:
            spec = cantilever(P=k, tol=1e-8, method=m, continuation=cont, time_limit=20.0)
            rows.append(_row("k", k, label, _attempt(_cmech_run(spec, ["J2"])), ref, BRANCH_TOL))

        def bvp(k=k):
            (xt, yt, _), r = cantilever_bvp(k, math.pi / 2, 1e-8, max_nodes=MAP_STATE_BUDGET // 4)
            return bool(r.success), int(r.niter), r.message, {"J2": (xt, yt)}

        rows.append(_row("k", k, "solve_bvp cold", _attempt(bvp), ref, BRANCH_TOL))
        for label, steps in ((f"FDM cold (N={MAP_INTERVALS})", 1), (f"FDM 10 load steps (N={MAP_INTERVALS})", 10)):
            def fdm(k=k, steps=steps):
                (xt, yt, _), info = peers.fdm_cantilever(0.0, k, 0.0, MAP_INTERVALS, steps=steps)
                return info["success"], info["iterations"], info["message"], {"J2": (xt, yt)}

            rows.append(_row("k", k, label, _attempt(fdm), ref, PEER_BRANCH_TOL))
        for steps in (1, 10):
            label = f"OpenSees {steps} load step{'s' if steps > 1 else ''}{' (cold)' if steps == 1 else ''}"
            run = _attempt(_opensees_run(cantilever(P=k), ["J2"], steps))
            rows.append(_row("k", k, label, run, ref, PEER_BRANCH_TOL))
    return ks, rows


def sixbar_reference_branch(Fys: list[float], step: float) -> dict[float, dict]:
    """The physical branch of the six-bar at each Fy: cmech ``sweep`` from 0 in load steps <= ``step`` N with
    warm starts (tol 1e-10); J2, J3 and J4 positions."""
    out = {}
    for F in Fys:
        sw = sweep(sixbar(Fy=0.0, tol=1e-10), field="Fy", start=0.0, stop=F, steps=max(3, math.ceil(F / step) + 1))
        last = sw.frames[-1]
        if not sw.converged:
            raise RuntimeError(f"six-bar reference sweep to Fy = {F:g} did not converge: {last.message}")
        out[F] = {j: (last.joint(j).x, last.joint(j).y) for j in ("J2", "J3", "J4")}
    return out


def stability_sixbar(quick: bool) -> tuple[list[float], list[dict], dict]:
    """Six-bar, Fy at J2 from small to large deflection, classified against the reference branch (J2, J3, J4)."""
    Fys = [1.0, 10.0, 30.0] if quick else [float(f) for f in np.geomspace(0.1, 50.0, 13)]
    t0 = time.perf_counter()
    branch = sixbar_reference_branch(Fys, 0.5 if quick else 0.1)
    info: dict[str, float | str] = {"reference_s": time.perf_counter() - t0, "step": 0.5 if quick else 0.1}
    ids = ["J2", "J3", "J4"]
    try:   # the reference branch at the largest load against OpenSees on a fine mesh
        n = 64 if quick else 256
        r = peers.opensees_solve(sixbar(Fy=Fys[-1]), n)
        gap = max(math.dist((r["joints"][j]["x"], r["joints"][j]["y"]), branch[Fys[-1]][j]) for j in ids)
        info["check"] = (f"at Fy = {Fys[-1]:g} N, OpenSees with {n} elements per link ({r['steps']} load step(s)) is "
                         f"{gap:.1e} m from the reference branch (J2, J3, J4)")
    except Exception as exc:  # noqa: BLE001
        info["check"] = f"OpenSees check at Fy = {Fys[-1]:g} N not available: {exc}"
    rows = []
    for F in Fys:
        ref = branch[F]
        for label, m, cont in CMECH_VARIANTS:
            spec = sixbar(Fy=F, tol=1e-8, method=m, continuation=cont, time_limit=20.0)
            rows.append(_row("Fy", F, label, _attempt(_cmech_run(spec, ids)), ref, BRANCH_TOL))

        def bvp(F=F):
            _, r = sixbar_bvp(F, 1e-8, max_nodes=MAP_STATE_BUDGET // 20)
            pos = {"J2": (r.y[2, -1], r.y[3, -1]), "J3": (r.y[6, -1], r.y[7, -1]), "J4": (r.y[18, -1], r.y[19, -1])}
            return bool(r.success), int(r.niter), r.message, pos

        rows.append(_row("Fy", F, "solve_bvp cold", _attempt(bvp), ref, BRANCH_TOL))
        for steps in (1, 10):
            label = f"OpenSees {steps} load step{'s' if steps > 1 else ''}{' (cold)' if steps == 1 else ''}"
            rows.append(_row("Fy", F, label, _attempt(_opensees_run(sixbar(Fy=F), ids, steps)), ref, PEER_BRANCH_TOL))
    return Fys, rows, info


def chart_stability(xs: list[float], rows: list[dict], img: Path, key: str = "k", stem: str = "stability_map",
                    xlabel: str = "k = P L^2 / EI (vertical tip force)") -> list[Path]:
    plt = _plt()
    from matplotlib.patches import Patch

    methods = list(dict.fromkeys(r["method"] for r in rows))
    fig, ax = plt.subplots(figsize=(max(6, 0.65 * len(xs) + 3.5), 0.5 * len(methods) + 1.8))
    for r in rows:
        i, j = xs.index(r[key]), methods.index(r["method"])
        ax.add_patch(plt.Rectangle((i, j), 1, 1, color=COLOURS[r["class"]], ec="white"))
        ax.text(i + 0.5, j + 0.5, str(r["iterations"]), ha="center", va="center", fontsize=7, color="white")
    ax.set_xlim(0, len(xs))
    ax.set_ylim(0, len(methods))
    ax.set_xticks([i + 0.5 for i in range(len(xs))], [f"{x:.3g}" for x in xs], rotation=60, fontsize=7)
    ax.set_yticks([j + 0.5 for j in range(len(methods))], methods, fontsize=8)
    ax.set_xlabel(f"{xlabel}   -   numbers: iterations")
    ax.legend(handles=[Patch(color=c, label=n) for n, c in COLOURS.items()], fontsize=7, ncol=3,
              loc="upper center", bbox_to_anchor=(0.5, 1.12))
    fig.tight_layout()
    return _save(fig, img, stem)


# --------------------------------------------------------------------------- model choice
def _section_spec(hL: float, EG: float, k: float, **solver) -> dict:
    E, L = 1.0e9, 1.0
    h = hL * L
    I = h**4 / 12.0  # noqa: E741 - square b = h
    spec = cantilever(P=k * E * I / L**2, **solver)
    spec["links"][0].pop("EI")
    spec["links"][0]["section"] = {"E": E, "b": h, "h": h, "G": E / EG}
    return spec


def model_choice(quick: bool) -> tuple[list[dict], list[dict]]:
    hls = [0.02, 0.25] if quick else [0.005, 0.01, 0.02, 0.05, 0.1, 0.15, 0.2, 0.25, 0.3]
    egs = [2.6] if quick else [2.6, 10.0, 100.0]
    k = 1.0
    curves = []
    for EG in egs:
        for hL in hls:
            t = solve(_section_spec(hL, EG, k, tol=1e-11, model="timoshenko")).joint("J2")
            e = solve(_section_spec(hL, EG, k, tol=1e-11, model="elastica")).joint("J2")
            curves.append({"E/G": EG, "h/L": hL, "elastica_error": math.hypot(e.x - t.x, e.y - t.y)})
    picks = []
    for tol in ([1e-4] if quick else [1e-3, 1e-5, 1e-7, 1e-9]):
        for hL in hls:
            ref = solve(_section_spec(hL, 2.6, k, tol=1e-11, model="timoshenko")).joint("J2")
            r = solve(_section_spec(hL, 2.6, k, tol=tol, model="auto"))
            el = next(c for c in curves if c["E/G"] == 2.6 and c["h/L"] == hL)["elastica_error"]
            picks.append({"tol": tol, "h/L": hL, "picked": r.link("L1").model,
                          "error_vs_timoshenko": math.hypot(r.joint("J2").x - ref.x, r.joint("J2").y - ref.y),
                          "elastica_error": el, "elastica_meets_tol": el <= SHEAR_SWITCH * tol,
                          "time_ms": r.time * 1e3})
    return curves, picks


def chart_model(curves: list[dict], img: Path) -> list[Path]:
    plt = _plt()
    fig, ax = plt.subplots(figsize=(6.5, 4.5))
    for EG in dict.fromkeys(c["E/G"] for c in curves):
        cs = [c for c in curves if c["E/G"] == EG]
        ax.loglog([c["h/L"] for c in cs], [max(c["elastica_error"], FLOOR) for c in cs], "o-", label=f"E/G = {EG:g}")
    ax.set_xlabel("h / L (square section)")
    ax.set_ylabel("|tip(elastica) - tip(Timoshenko)| / L")
    ax.set_title("Elastica against Timoshenko, cantilever k = 1")
    ax.grid(True, which="both", alpha=0.3)
    ax.legend(fontsize=8)
    fig.tight_layout()
    return _save(fig, img, "model_choice")


# --------------------------------------------------------------------------- output
def _csv(path: Path, rows: list[dict]) -> None:
    with path.open("w", newline="") as fh:
        w = csv.DictWriter(fh, fieldnames=list(rows[0]))
        w.writeheader()
        w.writerows(rows)


def _front_summary(pts: list[Point]) -> str:
    front = pareto(pts)
    spans: dict[str, list[float]] = {}
    for p in front:
        spans.setdefault(p.method, []).append(p.error)
    return "; ".join(f"{m} ({max(e):.0e} .. {min(e):.0e})" if len(e) > 1 else f"{m} ({e[0]:.0e})"
                     for m, e in spans.items())


def ratio_value(pts: list[Point], peer: str, level: float, ours: str = "cmech gmsm (tol)") -> float | None:
    a, b = fastest_at(pts, ours, level), fastest_at(pts, peer, level)
    return b.median_s / a.median_s if a is not None and b is not None else None


def _opensees_version() -> str:
    try:
        from importlib.metadata import version

        peers.opensees()
        return f"openseespy {version('openseespy')}"
    except Exception as exc:  # noqa: BLE001
        return f"not available ({str(exc)[:80]})"


def _map_table(rows: list[dict], key: str) -> list[str]:
    out = ["| method | physical | wrong branch | failed | first load not physical | iterations (min .. max) |",
           "|---|---|---|---|---|---|"]
    for m in dict.fromkeys(r["method"] for r in rows):
        rs = [r for r in rows if r["method"] == m]
        bad = [r[key] for r in rs if r["class"] != "physical"]
        its = [r["iterations"] for r in rs]
        out.append(f"| {m} | {sum(r['class'] == 'physical' for r in rs)} | "
                   f"{sum(r['class'] == 'wrong branch' for r in rs)} | {sum(r['class'] == 'failed' for r in rs)} | "
                   f"{f'{min(bad):.3g}' if bad else '-'} | {min(its)} .. {max(its)} |")
    return out


def write_doc(out_dir: Path, scenes: list[Scene], points: dict[str, list[Point]], ks: list[float],
              stab: list[dict], curves: list[dict], picks: list[dict], meta: dict) -> Path:
    fys, stab6, info6 = meta["sixbar_map"]
    L = ["# Benchmarks: speed against accuracy, stability, model choice", "",
         f"Generated by `python -m benchmarks.study{' --quick' if meta['quick'] else ''}` on {meta['date']} "
         f"({meta['runtime']:.0f} s, this 2-core machine, one run; all numbers below come from that run).",
         "Data: `docs/img/study_points.csv`, `docs/img/stability.csv`, `docs/img/stability_sixbar.csv`, "
         "`docs/img/model_choice.csv`, `docs/img/model_auto.csv`.", "",
         "![headline: error against time, cantilever k = 10 and six-bar](img/headline.svg)", "",
         "## Method", "",
         "Every point is one method at one value of its accuracy knob: the error against the reference and the",
         "median wall time (`time.perf_counter`) of repeated identical calls (7 repeats, 3 for calls slower than",
         f"{SLOW} s and for the in-repo FE, 1 for calls slower than {VERY_SLOW:g} s, after one warm-up call that also",
         "gives the error; the quick run uses 2, and 1 for the FE). The time is the whole call: for cmech",
         "`solve(spec)` from a new dict each call (continuation, the error check, the result). The warm-up call",
         "builds and caches the model; the timed calls find it by the dict's data, as any spec differing from an",
         "earlier one in its load values at most does, and validate only the loads again. The fields along the",
         "links (`samples`, `max_abs_M`) are not computed: they are computed on first use, and the error reads",
         "joints only. For solve_bvp and the FDM the peer function of",
         "`benchmarks/peers.py`; for OpenSees everything from `wipe` to `analyze` and reading the nodes (model",
         "building included: that is what a user pays); for the in-repo FE mesh building is excluded.",
         "Timings of the same point differ by up to ~2x between runs on this shared 2-core machine (ratios",
         "near 1 are ties); errors are reproducible.", "",
         "- **cmech gmsm / gsm / bounded-gn (tol)**: `solver.tol` from 1e-3 to 1e-11 (automatic steps).",
         "- **cmech gmsm <integrator> (steps)**: fixed `solver.steps` 2..64 per segment (tol 1e-12 for Newton,",
         "  no Richardson check), integrators rk4, dopri5, dop853.",
         f"- **cmech gmsm dop853 (segments, {SEGMENT_STEPS} steps each)**: `solver.segments` "
         f"{SEGMENTS[0]}..{SEGMENTS[-1]} shooting segments per link (GMSM's own knob; tol 1e-12 for Newton).",
         f"- **cmech power series <degree> (steps)**: integrator `series<degree>` (App. D, degrees {SERIES[0]}.."
         f"{SERIES[-1]}), one segment per link, `steps` {SERIES_STEPS[0]}..{SERIES_STEPS[-1]} (1 = the thesis' "
         "algebraic method).",
         "- **solve_bvp (tol)**: `scipy.integrate.solve_bvp`, `tol` 1e-3..1e-11 (quick: 1e-3, 1e-6), formulations",
         "  in `benchmarks/peers.py` (cantilever, six-bar as one 20-state BVP with 10 parameters, arc with",
         "  `psi' = eta' + m`, planar spring with the slider reaction as a parameter) and `moment_bvp` in",
         "  `study.py`. No formulation is written for the Timoshenko scene.",
         f"- **{FDM_METHOD}**: the finite-difference scheme of thesis Ch. 2.5.1 (`peers.fdm_cantilever`): N equal",
         "  intervals, nodal angles, central differences for `psi'' = h sin psi - v cos psi`, clamp `psi_0`, free",
         "  end `psi'(1) = eta' + M` by a ghost node, Newton with a tridiagonal solve (`solve_banded`) from the",
         "  undeformed shape (retried with 2..64 load steps if Newton fails; a Newton solve that converges on",
         "  another branch is not detected and shows as a large error), tip by the trapezoidal rule; N 10..10000.",
         "  Single straight or arc links only (cantilever, inclined load, end moment, arc).",
         f"- **{OS_METHOD}**: OpenSees ({meta['opensees']}) through `peers.opensees_solve`, the cmech spec",
         "  posed as a 2-D model (`-ndm 2 -ndf 3`): `elasticBeamColumn` elements with a `Corotational`",
         f"  geomTransf, EA = {peers.OPENSEES_EA:.0e} EI / L_link^2 (inextensible elastica: axial strain",
         f"  k * {1 / peers.OPENSEES_EA:.0e}), curved links as polylines, clamped joints as shared nodes, pins as",
         "  `equalDOF` on x, y; `LoadControl` (the first call finds the number of load steps: 1, doubled on",
         "  failure; the timed calls use it), `Newton`, `NormDispIncr` 1e-12 (50 iterations), `BandGeneral` with",
         "  RCM numbering; 8..1024 elements per link (quick: 16, 64). Timoshenko scene: `forceBeamColumn`",
         "  (2 Legendre points) with an `Elastic` section carrying the shear stiffness kappa G A, Corotational, and",
         "  the same large EA. " + meta["timoshenko_probe"],
         "- **corotational FE (elements/link)**: `tests/reference/corotational_fe.py` (Crisfield corotational",
         "  Euler-Bernoulli, augmented-Lagrangian inextensibility, 10 load steps), 8..128 elements per link, raw",
         "  (not extrapolated); curved links as polylines of straight elements (`peers.polyline_spec`). The same",
         "  element family as the OpenSees peer, written in numpy/scipy. Not applicable to the Timoshenko scene.",
         "- **corotational FE + Richardson (n, 2n)**: the same FE on n and 2n elements, extrapolated",
         "  `X_2n + (X_2n - X_n) / 3` (`corotational_fe.richardson`); its time is both solves.",
         "- **PRBM** (straight cantilever force scenes only): Howell's pseudo-rigid-body model, gamma = 0.85,",
         "  K_Theta = 2.65. Pivot at (1 - gamma) L, rigid link gamma L, spring K = gamma K_Theta EI / L;",
         "  moment balance K Theta = gamma L P sin(alpha - Theta) gives (gamma cancels)",
         "  `K_Theta Theta = k sin(alpha - Theta)`, one scalar root (brentq), then",
         "  `x = L (1 - gamma + gamma cos Theta)`, `y = gamma L sin Theta`. It has no accuracy knob: one point.", "",
         "## Scenes and references", "",
         "| scene | what | reference | independent check of the reference (this run) |", "|---|---|---|---|"]
    for s in scenes:
        L.append(f"| {s.name} | {s.about} | {s.reference} | {reference_check(s, points[s.name]) or '(exact)'} |")
    L += ["", "Where the reference is cmech at tol 1e-12 the cmech curves are measured against cmech itself: their",
          "errors there show self-consistency, not accuracy, below the agreement with the independent answers.", "",
          "## Headline: ratios at equal accuracy", "",
          "Fastest point of each method with error <= the level; ratio = peer time / cmech gmsm (tol) time.", "",
          f"| scene | solve_bvp / cmech at {EQUAL:g} | OpenSees / cmech at {EQUAL_FE:g} | in-repo FE / cmech at "
          f"{EQUAL_FE:g} | FDM / cmech at {EQUAL_FE:g} | PRBM error | Pareto front |",
          "|---|---|---|---|---|---|---|"]
    for s in scenes:
        pts = points[s.name]
        pr = next((p for p in pts if p.method == "PRBM"), None)
        prs = f"{pr.error:.1e}" if pr is not None and pr.status == "ok" else "-"
        fdm = ratio(pts, "FDM", EQUAL_FE) if s.fdm is not None else "-"
        fe_r = ratio(pts, "corotational FE", EQUAL_FE) if s.fe else "-"
        bvp = ratio(pts, "solve_bvp", EQUAL) if s.bvp is not None else "-"
        L.append(f"| {s.name} | {bvp} | {ratio(pts, 'OpenSees', EQUAL_FE)} | {fe_r} | {fdm} | {prs} | "
                 f"{_front_summary(pts)} |")
    L += ["", _target_line(scenes, points), "", "## Charts", ""]
    for s in scenes:
        pts = points[s.name]
        fails = [p for p in pts if p.status == "failed"]
        L += [f"### {s.name}", "", f"![{s.name}](img/study_{s.slug}.svg)", ""]
        if fails:
            L.append("Failed points: " + "; ".join(f"{p.method} {p.knob}={p.value:g} ({p.note})" for p in fails))
            L.append("")
    L += ["## Stability map (cantilever, vertical tip force)", "",
          "Each method solves the cantilever at load index k from a cold state (`continuation: false`: Newton",
          "from the straight beam at full load) or with cmech's load continuation (default), tol 1e-8. The peers:",
          f"solve_bvp from the straight 11-node guess (tol 1e-8, at most {MAP_STATE_BUDGET // 4} nodes), the FDM with",
          f"N = {MAP_INTERVALS} cold (one Newton solve at full load from the straight beam) and in 10 equal load",
          f"steps, OpenSees with {MAP_ELEMENTS} elements in 1 load step (cold) and in 10 load steps.",
          f"Physical branch: converged and the tip within {BRANCH_TOL:g} L of Frisch-Fay ({PEER_BRANCH_TOL:g} L for",
          f"the discretized FDM and OpenSees{_peer_errors(stab)}); wrong branch: converged",
          "elsewhere (the residual has several roots above k ~ 10); failed: not converged. Numbers are iterations",
          "(Newton iterations summed over load steps for cmech, the FDM and OpenSees, `niter` for solve_bvp).", "",
          "![stability map](img/stability_map.svg)", ""]
    L += _map_table(stab, "k")
    L += ["", "## Stability map (six-bar, Fy at J2)", "",
          f"The six-bar of Ch. 5 Ex. 2 at Fy = {fys[0]:g} .. {fys[-1]:g} N, the same variants (tol 1e-8; solve_bvp",
          f"cold from the undeformed links, at most {MAP_STATE_BUDGET // 20} nodes; OpenSees in 1 and in 10 load",
          "steps). Reference branch: cmech `sweep`",
          f"from 0 N in load steps of at most {info6['step']:g} N with warm starts (tol 1e-10), {info6['check']}.",
          f"Physical: J2, J3 and J4 all within {BRANCH_TOL:g} m of the branch ({PEER_BRANCH_TOL:g} m for",
          f"OpenSees{_peer_errors(stab6)}); wrong branch: converged elsewhere; failed: not converged.", "",
          "![six-bar stability map](img/stability_sixbar.svg)", ""]
    L += _map_table(stab6, "Fy")
    L += [""] + branches.doc_lines(*meta["branches"])
    L += ["", "## Model choice: elastica against Timoshenko", "",
          "Cantilever, square section b = h, E = 1e9, G = E / (E/G), kappa = 5/6, vertical tip force at k = 1;",
          "error = |tip(elastica) - tip(Timoshenko)| / L, both at tol 1e-11.", "",
          "![model choice](img/model_choice.svg)", "",
          "What `model: \"auto\"` picks (E/G = 2.6), error against the Timoshenko solution at tol 1e-11:", "",
          "| tol | h/L | auto picks | error vs Timoshenko | elastica error | elastica error <= 0.5 tol |",
          "|---|---|---|---|---|---|"]
    for p in picks:
        L.append(f"| {p['tol']:g} | {p['h/L']:g} | {p['picked']} | {p['error_vs_timoshenko']:.1e} | "
                 f"{p['elastica_error']:.1e} | {'yes' if p['elastica_meets_tol'] else 'no'} |")
    wrong = [p for p in picks if (p["picked"] == "elastica") != p["elastica_meets_tol"]]
    mism = ", ".join(f"tol {p['tol']:g} h/L {p['h/L']:g} ({p['picked']})" for p in wrong)
    L += ["", "`auto` uses the elastica when the estimated shear deflection is below 0.5 tol (a factor-2 margin,"
          " `SHEAR_SWITCH` in `solver/_solve.py`), so the check is against 0.5 tol. It picks the elastica exactly"
          " where the measured elastica error is below 0.5 tol in "
          f"{len(picks) - len(wrong)} of {len(picks)} cases" + (f": mismatches at {mism}." if wrong else "."), ""]
    L += ["## Reading", ""] + meta.get("reading", []) + [""]
    L += ["## Not covered", "",
          f"- Segment flows measured: the Runge-Kutta integrators {', '.join(INTEGRATORS)} and the power series",
          f"  of App. D (degrees {SERIES[0]}..{SERIES[-1]}, steps per link {SERIES_STEPS[0]}..{SERIES_STEPS[-1]};"
          " it refuses shear and non-constant curvature, so it is marked failed on those scenes).",
          "- No solve_bvp formulation and no FDM for the Timoshenko scene; the FDM only for single links with",
          "  constant initial curvature (not the planar spring or the six-bar); the in-repo FE is Euler-Bernoulli",
          "  only (no Timoshenko scene); OpenSees is not posed prescribed displacements or oblique sliders.",
          "- Issue section 3 (arc-length) is covered by `sweep --arclength` and its tests, not by this study.", ""]
    path = out_dir / "benchmarks.md"
    path.write_text("\n".join(L))
    return path


def _peer_errors(rows: list[dict]) -> str:
    peer = [r for r in rows if r["branch_tol"] > BRANCH_TOL]
    ok = [r["tip_error"] for r in peer if r["class"] == "physical"]
    wrong = [r["tip_error"] for r in peer if r["class"] == "wrong branch"]
    return ((f"; their largest distance from the reference on the physical cells of this map: {max(ok):.1e}"
             if ok else "") + (f", their smallest on a wrong branch: {min(wrong):.1e}" if wrong else ""))


def _timoshenko_probe() -> str:
    try:
        p = peers.opensees_timoshenko_element_probe()
    except Exception as exc:  # noqa: BLE001
        return f"(`ElasticTimoshenkoBeam` with Corotational not probed: {str(exc)[:80]})"
    return ("(`ElasticTimoshenkoBeam` is not used: probed in this run with a Corotational geomTransf on the unit "
            f"cantilever at k = 10 it gives the tip dy = {p['dy']:.4g}, where the linear small-deflection answer is "
            f"k / 3 = {p['linear']:.4g} and the elastica {cantilever_tip(10.0, math.pi / 2)[1]:.4g}.)")


def _target_line(scenes: list[Scene], points: dict[str, list[Point]]) -> str:
    parts = []
    for s in scenes:
        if not (s.slug.startswith("cantilever") or s.slug == "sixbar"):
            continue
        r = ratio_value(points[s.name], "OpenSees", EQUAL_FE)
        parts.append(f"{s.name}: " + (f"{r:.1f}x ({'met' if r >= TARGET_OS else 'not met'})" if r is not None
                                      else ratio(points[s.name], "OpenSees", EQUAL_FE)))
    return (f"Issue 4 target, >= {TARGET_OS:g}x faster than OpenSees at {EQUAL_FE:g} on the cantilever and the "
            "six-bar: " + "; ".join(parts) + ".")


def _map_reading(rows: list[dict], key: str, name: str, unit: str) -> list[str]:
    out = []
    bad = sorted({r[key] for r in rows if r["method"] == "gmsm + continuation" and r["class"] != "physical"})
    ok_any = sorted({r[key] for r in rows if r["class"] == "physical"})
    miss = [x for x in bad if x in ok_any]
    out.append(f"- **Stability, {name}**: the default (gmsm + continuation) " +
               (f"is on the physical branch at every {key} of the grid." if not bad else
                f"is not on the physical branch at {key} = {', '.join(f'{x:.3g}' for x in bad)} {unit}"
                + (f" (where some other method is: {', '.join(f'{x:.3g}' for x in miss)})." if miss else ".")))
    for m in dict.fromkeys(r["method"] for r in rows):
        rs = [r for r in rows if r["method"] == m and r["class"] != "physical"]
        if rs:
            out.append(f"  - {m}: " + ", ".join(f"{key}={r[key]:.3g} {r['class']}" for r in rs) + ".")
    return out


def _reading(scenes: list[Scene], points: dict[str, list[Point]], stab: list[dict],
             stab6: list[dict] | None = None) -> list[str]:
    out = []
    for s in scenes:
        pts = points[s.name]
        front = pareto(pts)
        default = [p for p in front if p.method == "cmech gmsm (tol)"]
        out.append(f"- **{s.name}**: Pareto front: {_front_summary(pts)}. The default method (gmsm, tol knob) is "
                   + (f"on the front at {len(default)} point(s)." if default else "not on the front.")
                   + (f" solve_bvp/cmech at {EQUAL:g}: {ratio(pts, 'solve_bvp', EQUAL)}." if s.bvp else "")
                   + f" OpenSees/cmech at {EQUAL_FE:g}: {ratio(pts, 'OpenSees', EQUAL_FE)}."
                   + (f" FDM/cmech at {EQUAL_FE:g}: {ratio(pts, 'FDM', EQUAL_FE)}." if s.fdm else ""))
        errs = [p for p in pts if p.method == "cmech gmsm (tol)" and p.status == "ok"]
        over = [p for p in errs if p.error > p.value]
        if errs:
            out.append(f"  - gmsm (tol): error / tol from {min(p.error / p.value for p in errs):.1e} to "
                       f"{max(p.error / p.value for p in errs):.1e}; median time "
                       f"{min(p.median_s for p in errs) * 1e3:.2f} .. {max(p.median_s for p in errs) * 1e3:.2f} ms "
                       f"over tol {max(p.value for p in errs):g} .. {min(p.value for p in errs):g}.")
        if over:
            out.append(f"  - gmsm error above its tol at tol {', '.join(f'{p.value:g}' for p in over)}.")
        for prefix, knob in (("OpenSees", "elements"), ("FDM", "intervals")):
            ok = sorted((p for p in pts if p.method.startswith(prefix) and p.status == "ok"), key=lambda p: p.value)
            if len(ok) >= 2 and ok[-1].error > 1e-12 and ok[-2].error > 1e-12:
                order = math.log(ok[-2].error / ok[-1].error) / math.log(ok[-1].value / ok[-2].value)
                out.append(f"  - {prefix}: error {ok[0].error:.1e} at {ok[0].value:g} {knob} .. {ok[-1].error:.1e} at "
                           f"{ok[-1].value:g} (observed order {order:.2f} over the last doubling-or-more), time "
                           f"{ok[0].median_s * 1e3:.2f} .. {ok[-1].median_s * 1e3:.2f} ms.")
            if prefix == "FDM" and s.slug == "moment_circle" and ok and max(p.error for p in ok) < 1e-12:
                out.append("  - FDM at round-off at every N: here psi = M u is linear, so the nodal angles are exact "
                           "and the trapezoidal rule integrates a full period of cos and sin exactly (a degenerate "
                           "case of the scheme, not its accuracy).")
            failed = [p for p in pts if p.method.startswith(prefix) and p.status == "failed"]
            if failed:
                out.append(f"  - {prefix} failed at {knob} {', '.join(f'{p.value:g}' for p in failed)}: "
                           f"{failed[0].note}.")
    out += _map_reading(stab, "k", "cantilever", "")
    if stab6:
        out += _map_reading(stab6, "Fy", "six-bar", "N")
    return out


def run(quick: bool = False, out_dir: Path = ROOT / "docs") -> dict:
    """Run the study; write charts and CSVs to ``out_dir/img`` and ``out_dir/benchmarks.md``."""
    t_start = time.perf_counter()
    out_dir = Path(out_dir)
    img = out_dir / "img"
    img.mkdir(parents=True, exist_ok=True)
    solve(cantilever(P=1.0))  # JIT warm-up outside every measurement
    solve(timoshenko_spec(tol=1e-6))
    extra = [_arc_scene(), _spring_scene(), _timoshenko_scene()]
    scenes = [_cantilever_scene(10.0, math.pi / 2, "cantilever k=10"), _moment_scene(), _sixbar_scene()] if quick else [
        _cantilever_scene(1.0, math.pi / 2, "cantilever k=1"), _cantilever_scene(10.0, math.pi / 2, "cantilever k=10"),
        _cantilever_scene(100.0, math.pi / 2, "cantilever k=100"),
        _cantilever_scene(5.0, 3 * math.pi / 4, "cantilever k=5 alpha=3pi_4"), _moment_scene(), _sixbar_scene()]
    scenes += extra
    points: dict[str, list[Point]] = {}
    files: list[Path] = []
    for s in scenes:
        points[s.name] = measure_scene(s, quick)
        files += chart_scene(s, points[s.name], img)
    files += chart_headline(scenes, points, img)
    all_pts = [asdict(p) for s in scenes for p in points[s.name]]
    _csv(img / "study_points.csv", all_pts)
    ks, stab = stability(quick)
    _csv(img / "stability.csv", stab)
    files += chart_stability(ks, stab, img)
    fys, stab6, info6 = stability_sixbar(quick)
    _csv(img / "stability_sixbar.csv", stab6)
    files += chart_stability(fys, stab6, img, key="Fy", stem="stability_sixbar", xlabel="Fy at J2 (N)")
    factors, col = branches.column_map(quick)
    _csv(img / "stability_column.csv", col)
    files += chart_stability(factors, col, img, key="P/Pcr", stem="stability_column",
                             xlabel="P / P_cr (clamped-free column, lateral load 1e-3 P)")
    batista = branches.batista_rows()
    curves, picks = model_choice(quick)
    _csv(img / "model_choice.csv", curves)
    _csv(img / "model_auto.csv", picks)
    files += chart_model(curves, img)
    files += [img / n for n in ("study_points.csv", "stability.csv", "stability_sixbar.csv", "stability_column.csv",
                                "model_choice.csv", "model_auto.csv")]
    runtime = time.perf_counter() - t_start
    meta = {"quick": quick, "date": time.strftime("%Y-%m-%d %H:%M UTC", time.gmtime()), "runtime": runtime,
            "reading": _reading(scenes, points, stab, stab6), "sixbar_map": (fys, stab6, info6),
            "opensees": _opensees_version(), "timoshenko_probe": _timoshenko_probe(),
            "branches": (factors, col, batista)}
    files.append(write_doc(out_dir, scenes, points, ks, stab, curves, picks, meta))
    return {"points": all_pts, "stability": stab, "stability_sixbar": stab6, "model_curves": curves,
            "model_picks": picks, "files": files, "runtime_s": runtime, "scenes": [s.name for s in scenes]}


def main(argv: list[str] | None = None) -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--quick", action="store_true")
    ap.add_argument("--out", type=Path, default=ROOT / "docs")
    a = ap.parse_args(argv)
    r = run(a.quick, a.out)
    print(f"{len(r['points'])} points, {r['runtime_s']:.1f} s; wrote {len(r['files'])} files under {a.out}", flush=True)


if __name__ == "__main__":
    main()
