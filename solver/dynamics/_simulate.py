"""Time stepping (thesis Ch. 3.3): Newmark in time, a GMSM solve of the links' equations of motion per step.

Data path: the dynamic spec -> its static twin (the same mechanism as a forward spec: the GCM tables,
the shooting layout and the stage nodes) -> the initial state (undeformed, or a static solve under the
preload) -> per time step the Newmark substitution at every mass node (:mod:`._newmark`), a damped Newton
solve of :class:`._problem.DynamicProblem` from the previous step, the nodes' new velocities and
accelerations, the energies -> frames (:mod:`._history`).
"""

from __future__ import annotations

import copy
import functools
import math
import time
from collections.abc import Iterator
from dataclasses import dataclass, field, replace
from typing import Any

import numpy as np

from .._model import Model, build_model
from .._shooting import Discretization, Problem, problem_for
from .._solve import solve_model
from .._spec import Spec, SpecError, load_spec, velocity_centre
from .._spec_dynamic import MAX_TIME_STEPS, TimeFunction
from .._threads import small_system_threads
from ._history import ENERGY_FIELDS, Frame, History
from ._kernel import energy_sums
from ._newmark import NewmarkStep, Scheme
from ._problem import NO_STAGES, NO_TRACK, UNDAMPED, DynamicProblem, JointMass

__all__ = ["simulate", "iter_simulation", "warm_up_dynamics", "DEFAULT_SEGMENTS", "DEFAULT_STEPS", "DEFAULT_INTEGRATOR"]

DEFAULT_SEGMENTS = 4     # shooting segments per link (solver.segments overrides)
DEFAULT_STEPS = 8        # Runge-Kutta steps per segment (solver.steps overrides)
DEFAULT_INTEGRATOR = "rk4"  # its stage nodes carry the motion (solver.integrator overrides)
RIGID_MIN_STEPS = 2      # integration steps of a rigid link at least (its mass at >= 3 nodes: Simpson's weights)
MAX_NEWTON = 25          # iterations per time step
CHORD_MAX = 12           # chord iterations (the last factorization) before Newton's own
CHORD_CONTRACTION = 0.5  # ... each of which must shrink the residual at least this much
CHORD_ALPHA = 1e-6       # ... kept for a step whose Newmark alpha = 1 / (a2 dt^2) is within this (relative):
                         # evened-out steps differ in their last digits
RESIDUAL_FACTOR = 1e-3   # a step converges at max|G| <= RESIDUAL_FACTOR * solver.tol (1 + max|state|) (scaled)
BACKTRACK = 0.5
MIN_DAMPING = 2.0**-10
_NO_S = np.zeros((0, 6, 6))  # (a residual without the Jacobian needs no sensitivities)
MIN_STEP_FRACTION = 1e-6  # an adaptive step below this fraction of dynamics.time.step fails the run
MAX_SPLITS = 4           # a step that does not converge is halved this often at most
PREDICTOR_ORDER = 3      # points of the extrapolation that starts every step (3: quadratic)
ROUNDING_FACTOR = 100.0  # a step whose residual cannot decrease within this factor of tol counts as converged
ROUNDING_STEP = 1e-12    # a Newton correction this small (relative to 1 + max|z|) is rounding: converged


@dataclass
class _Setup:
    """Everything a run needs, built once."""

    spec: Spec
    model: Model
    static: Problem
    dyn: DynamicProblem
    functions: dict[int, TimeFunction]  # slot -> its value in time (spec units; times the slot's scale)
    base: np.ndarray                    # (slots,) scaled load values of the run (constant ones)
    force_slots: list[tuple[int, int, int, int]]  # (slot, link, end, conjugate: 0 x, 1 y, 2 psi)
    prescribed_ends: list[tuple[int, int]]         # link ends at joints with a prescribed motion
    z0: np.ndarray
    mass_weight: np.ndarray              # (masses, 2) weight of the point masses (scaled)
    models: dict[str, str]
    chord: tuple[float, Any] | None = None  # (alpha, LU) of the last full Newton iteration
    stage_weights: np.ndarray = field(default_factory=lambda: NO_STAGES)  # dyn.stage_weights() (stiffness damping)
    kinetic_weights: tuple[np.ndarray, np.ndarray] = field(default_factory=lambda: (np.zeros((0, 0)),) * 2)
    followers: list[tuple[int, int, int, int, float]] = field(default_factory=list)
    """Follower forces: ``(fx column, fy column, link, end, phi0)``, the force ``R(psi - phi0) (fx, fy)`` at
    that link end (``psi`` its section angle; the columns the extras that hold the load's components)."""
    pressure_weights: np.ndarray | None = None  # dyn.pressure_weights() (follower pressures' work; None: none)


def _twin(spec: Spec) -> tuple[dict[str, Any], int, list[tuple[str, int]], frozenset[int]]:
    """The forward spec of the same mechanism: time functions at their ``t = 0`` values, a zero force load at
    every point mass (its inertia goes there), static solver options with the dynamics' discretization, and
    every rigid link as a beam of its section (:class:`DynamicProblem` makes its flow rigid; its section
    gives the mass and the self-weight). Returns it, the number of dynamic load entries, the point masses as
    ``(joint, load index)`` and the indices of the rigid links."""
    assert spec.dynamics is not None
    data = spec.model_dump(mode="json", exclude_none=True)
    data["analysis"] = "forward"
    data.pop("dynamics", None)
    rigid = frozenset(i for i, ln in enumerate(spec.links) if ln.rigid)
    for i in rigid:
        data["links"][i].pop("rigid", None)
    loads = [{k: v for k, v in ld.items() if k != "functions"} for ld in data.get("loads", [])]
    n_dyn = len(loads)
    masses: list[tuple[str, int]] = []
    for i, j in enumerate(spec.joints):
        data["joints"][i].pop("mass", None)
        if j.mass:
            if j.ground is not None or any(ld.joint == j.id and (ld.dx is not None or ld.dy is not None)
                                           for ld in spec.loads):
                raise SpecError([(f"joints[{i}].mass", "a point mass needs a joint that moves freely (not a ground "
                                  "nor a prescribed motion)")])
            masses.append((j.id, len(loads)))
            loads.append({"joint": j.id, "Fx": 0.0, "Fy": 0.0})
    data["loads"] = loads
    opts = data.setdefault("solver", {})
    given = spec.solver.model_fields_set
    opts["segments"] = spec.solver.segments or DEFAULT_SEGMENTS
    opts["steps"] = spec.solver.steps or DEFAULT_STEPS
    opts["integrator"] = spec.solver.integrator if "integrator" in given else DEFAULT_INTEGRATOR
    if spec.solver.model == "thesis-shear":
        raise SpecError([("solver.model", 'the dynamic link model is the Simo-Reissner beam: use "reissner" '
                          '(shear and axial strain), "extensible" or "elastica"')])
    # auto: the extensible beam (every link in motion has a section with its area, so EA is known)
    opts["model"] = "extensible" if spec.solver.model == "auto" else spec.solver.model
    opts["stability"] = False
    opts["stable_path"] = False
    opts["time_limit"] = spec.solver.time_limit
    return data, n_dyn, masses, rigid


def _setup(spec: Spec) -> _Setup:
    assert spec.dynamics is not None
    twin, n_dyn, mass_loads, rigid = _twin(spec)
    model = build_model(load_spec(twin))
    units, Lr, Fr = model.units, model.L_ref, model.F_ref
    from .._kernel import INTEGRATORS

    opts = model.spec.solver
    tab = INTEGRATORS[opts.integrator]
    if tab.series:
        raise SpecError([("solver.integrator", "a dynamic analysis needs a Runge-Kutta integrator (its stage "
                          "nodes carry the motion), e.g. rk4 or dopri5")])
    nl = len(model.links)
    segments, steps = int(opts.segments or DEFAULT_SEGMENTS), int(opts.steps or DEFAULT_STEPS)
    # a rigid link: one segment (its flow is exact), at least two steps (its mass at three nodes or more has
    # the rigid body's mass, centre and moment of inertia), no strain
    strain = tuple((0.0, 0.0) if ln.index in rigid else ln.strain for ln in model.links)
    disc = Discretization(tuple(1 if i in rigid else segments for i in range(nl)),
                          tuple(max(RIGID_MIN_STEPS, steps) if i in rigid else steps for i in range(nl)),
                          tuple(0.0 for _ in range(nl)), tab, strain if any(any(c) for c in strain) else ())
    static = problem_for(model, disc)
    K = len(static.seg_link)
    # masses per segment: mu = rho A L_ref^2 / F_ref, jr = rho I / F_ref (time in s)
    inert = np.zeros((K, 2))
    for k in range(K):
        ln = model.links[int(static.seg_link[k])]
        sec = ln.spec.section if ln.spec is not None else None
        assert sec is not None and sec.rho is not None and sec.area is not None
        inert[k, 0] = sec.rho * sec.area * units.length**2 * Lr**2 / Fr
        if spec.dynamics.rotary_inertia:
            inert[k, 1] = sec.rho * sec.second_moment * units.length**4 / Fr
    masses = []
    for jid, li in mass_loads:
        ji = model.spec.joint_index()[jid]
        attach = next((ln.index, 0) for ln in model.links if ln.start == ji) if any(
            ln.start == ji for ln in model.links) else next((ln.index, 1) for ln in model.links if ln.end == ji)
        mj = next(j for j in spec.joints if j.id == jid).mass or 0.0
        masses.append(JointMass(mj * Lr / Fr, model.slot_index(jid, "Fx", li), model.slot_index(jid, "Fy", li),
                                *attach))
    g = spec.gravity or (0.0, 0.0)
    mass_weight = np.array([[next(j for j in spec.joints if j.id == jid).mass * g[0] / Fr,  # type: ignore[operator]
                             next(j for j in spec.joints if j.id == jid).mass * g[1] / Fr]  # type: ignore[operator]
                            for jid, _ in mass_loads]).reshape(-1, 2)
    # dead load per length at the stages (self-weight), and the link masses at the step nodes
    nmax, ns = static.aux.shape[1], tab.stages
    p = np.zeros((K, nmax, ns, 2))
    for k in range(K):
        ln = model.links[int(static.seg_link[k])]
        n = int(static.nsteps[k])
        if ln.line is not None and ln.line.dead:
            u = static.seg_u0[k] + (np.arange(n)[:, None] + tab.c[None, :]) * (float(static.seg_du[k]) / n)
            dens = ln.line.density(u)
            p[k, :n, :, 0], p[k, :n, :, 1] = dens.real, dens.imag
    dyn = DynamicProblem(model, static, inert, masses, p, spec.dynamics.mass_lumping, rigid)
    # load values in time
    base = model.load_values.copy()
    functions: dict[int, TimeFunction] = {}
    force_slots, prescribed_joints = [], set()
    jidx = model.spec.joint_index()
    for k, slot in enumerate(model.slots):
        li = slot.load_index
        if li < 0:
            continue
        if li >= n_dyn:
            base[k] = 0.0  # (a point mass's slot: its inertia is added per step)
            continue
        ld = spec.loads[li]
        fns = ld.time_functions(spec.dynamics.time.end)
        if slot.field in fns:
            functions[k] = fns[slot.field]
        ji = jidx[slot.joint]
        if slot.field in ("Fx", "Fy") and ld.follower:
            continue  # (its work: st.followers, with the force turned)
        if slot.field in ("Fx", "Fy", "M"):
            end_at: tuple[int, int] | None = next(((ln.index, 0) for ln in model.links if ln.start == ji), next(
                ((ln.index, 1) for ln in model.links if ln.end == ji), None))
            if end_at is not None:
                force_slots.append((k, end_at[0], end_at[1], {"Fx": 0, "Fy": 1, "M": 2}[slot.field]))
        else:
            prescribed_joints.add(ji)
    prescribed_ends = [(ln.index, e) for ln in model.links for e, ji in ((0, ln.start), (1, ln.end))
                       if ji in prescribed_joints]
    z0 = _initial_unknowns(spec, twin, model, static, dyn, rigid)
    models = {ln.id: ("rigid body" if ln.index in rigid else model.links[ln.index].model if any(ln.strain)
                      else "elastica") + (", rotational inertia" if spec.dynamics.rotary_inertia else "")
              for ln in model.links}
    weights = dyn.stage_weights() if spec.dynamics is not None and spec.dynamics.damping.stiffness > 0 else NO_STAGES
    c = static.par[:, 0][:, None] * dyn.wnode  # L w: every node's share of the link
    kinetic = (np.ascontiguousarray(0.5 * dyn.inert[:, :1] * c), np.ascontiguousarray(0.5 * dyn.inert[:, 1:2] * c))
    if model.follower_terms:
        _hold_followers(model, z0, base, functions)
    nl6 = 6 * nl
    followers = sorted({(nl6 + fx, nl6 + fy, i, e, phi0) for _, _, _, fx, fy, i, e, phi0 in model.follower_terms})
    return _Setup(spec, model, static, dyn, functions, base, force_slots, prescribed_ends, z0, mass_weight, models,
                  stage_weights=weights, kinetic_weights=kinetic, followers=followers,
                  pressure_weights=dyn.pressure_weights())


def _hold_followers(model: Model, z0: np.ndarray, base: np.ndarray, functions: dict[int, TimeFunction]) -> None:
    """Set the follower forces' component extras in ``z0`` (n,) to their loads at ``t = 0`` (their rows
    ``x = c + B_L w``; the initial state's own solve held the preload's, or none)."""
    w0 = base.copy()
    for k, fn in functions.items():
        w0[k] = float(fn(0.0)) * model.slots[k].scale
    bx = model.BX.tocsc()
    nl6 = 6 * len(model.links)
    for i, e in enumerate(model.extras):
        if e.kind not in ("fx", "fy"):
            continue
        col = bx[:, i]
        r, coef = int(col.indices[0]), float(col.data[0])  # (one row holds it: the force rows turn it, nonlinearly)
        z0[nl6 + i] = (float(model.c[r]) + float((model.BL[r] @ w0)[0])) / coef


def _same_layout(a: Discretization, b: Discretization, rigid: frozenset[int]) -> bool:
    """Whether two discretizations lay out the compliant links' segments alike (a rigid link has one segment
    in both)."""
    flex = [i for i in range(len(a.segments)) if i not in rigid]
    strain_a = [a.strain[i] if a.strain else (0.0, 0.0) for i in flex]
    strain_b = [b.strain[i] if b.strain else (0.0, 0.0) for i in flex]
    return (a.tableau == b.tableau and [a.segments[i] for i in flex] == [b.segments[i] for i in flex]
            and [a.steps[i] for i in flex] == [b.steps[i] for i in flex] and strain_a == strain_b
            and [a.shear[i] for i in flex] == [b.shear[i] for i in flex])


def _initial_unknowns(spec: Spec, twin: dict[str, Any], model: Model, static: Problem, dyn: DynamicProblem,
                      rigid: frozenset[int] = frozenset()) -> np.ndarray:
    """The unknowns (n,) of the initial state: a static solve of the mechanism under the preload (its own
    model, with the rigid links rigid and the run's scales: a prescribed preload displacement is no constraint
    of the run), or the undeformed mechanism."""
    assert spec.dynamics is not None
    nl = len(model.links)
    if spec.dynamics.preload:
        links = [dict(ln, rigid=True) if i in rigid else ln for i, ln in enumerate(twin["links"])]
        pre_spec = {**twin, "links": links,
                    "loads": [ld.model_dump(mode="json", exclude_none=True) for ld in spec.dynamics.preload]}
        pre_model = build_model(load_spec(pre_spec), scales=(model.L_ref, model.EI_ref))
        res = solve_model(pre_model)
        if not res.converged or res._state is None:
            raise SpecError([("dynamics.preload", f"the static solve of the initial state failed: {res.message}")])
        if not _same_layout(res._state.disc, static.disc, rigid):
            raise SpecError([("dynamics.preload", "the static solve of the initial state chose another "
                              "discretization; give solver.segments and solver.steps")])
        zs, src = res._state.z, problem_for(pre_model, res._state.disc)
        extras = {e.label: zs[6 * nl + i] for i, e in enumerate(pre_model.extras)}
        lam_q = 1.0  # (the line loads, self-weight, act in the preloaded state)
    else:
        zs, src, extras, lam_q = static.initial_guess(), static, {}, 0.0
    z0 = np.zeros(dyn.n)
    for k in range(len(static.seg_link)):
        ln = model.links[int(static.seg_link[k])]
        c = dyn.seg_col[k]
        z0[c: c + 4] = zs[src.start_cols[k]]
        n0 = complex(zs[6 * ln.index + 4], zs[6 * ln.index + 5])
        if ln.line is not None and lam_q:
            n0 += lam_q * complex(ln.line.H(np.array([static.seg_u0[k]]))[0])
            if ln.line.pressure:  # (its force since the link's start: P (y - y0, -(x - x0)), solver._lineload)
                dx, dy = z0[c + 2] - zs[6 * ln.index + 2], z0[c + 3] - zs[6 * ln.index + 3]
                n0 += lam_q * ln.line.pressure * complex(dy, -dx)
        z0[c + 4], z0[c + 5] = n0.real, n0.imag
    for i, e in enumerate(model.extras):
        z0[6 * nl + i] = extras.get(e.label, 1.0 if e.kind == "q" else 0.0)
    return z0


class _LoadNotFinite(ValueError):
    """A load law gave no finite value at a time the run needed it (between the checked time steps)."""


def _loads_at(st: _Setup, t: float) -> np.ndarray:
    w = st.base.copy()
    for k, fn in st.functions.items():
        with np.errstate(all="ignore"):
            v = float(fn(t))
        if not math.isfinite(v):
            slot = st.model.slots[k]
            raise _LoadNotFinite(f"the load loads[{slot.load_index}].{slot.field} is not finite at t = {t:.6g} s")
        w[k] = v * st.model.slots[k].scale
    return w


def _newton(st: _Setup, z: np.ndarray, beta: np.ndarray, alpha: float, w: np.ndarray, mass_beta: np.ndarray,
            tol: float, kv: tuple[float, np.ndarray] = UNDAMPED) -> tuple[np.ndarray, bool, int, float, tuple | None]:
    """Newton on one time step from ``z``: ``(z, converged, iterations, residual, flow)`` with ``flow`` the
    recorded flow at the answer (``(y1, nodes, integrals)``, None unless converged).

    The Jacobian changes little from one step to the next: the factorization of the last full Newton
    iteration at the same ``alpha`` is tried first (chord iterations, each a flow and a back substitution),
    as long as every one shrinks the residual by :data:`CHORD_CONTRACTION`; then damped Newton takes over.
    A trial point is evaluated without sensitivities (and with the nodes recorded): when it converges, that
    is the answer.  ``kv`` are the step's Kelvin-Voigt terms (:meth:`DynamicProblem.flow`)."""
    dyn = st.dyn

    def residual(zz: np.ndarray) -> tuple[float, float, tuple | None, np.ndarray | None]:
        y1, _, nodes, integrals, ok = dyn.flow(zz, beta, alpha, sens=False, record=True, kv=kv)
        if not np.all(ok):
            return math.inf, 0.0, None, None  # (no tolerance: a flow that is not finite never converges)
        G, _ = dyn.residual_jacobian(zz, y1, _NO_S, w, alpha, mass_beta, st.mass_weight, jac=False)
        return float(np.max(np.abs(G))), tol * (1.0 + float(np.max(np.abs(y1)))), (y1, nodes, integrals), G

    its = 0
    cached = st.chord
    out = None
    if cached is not None and abs(cached[0] - alpha) <= CHORD_ALPHA * alpha:
        # (a dense factorization: the compiled loop, which evaluates the start itself)
        out = dyn.chord(z, cached[1], beta, alpha, w, mass_beta, st.mass_weight, tol, CHORD_MAX, CHORD_CONTRACTION,
                        kv)
    if out is not None:
        z, G, res, tol_z, y1c, nodes_c, int_c, its, done = out
        rec = (y1c, nodes_c, int_c) if G.size else None
        if done:
            return z, True, its, res, rec
        if not G.size:
            G = None  # (the start's flow was not finite)
        cached = None
    else:
        res, tol_z, rec, G = residual(z)
        if res <= tol_z:
            return z, True, 0, res, rec
    if cached is not None and abs(cached[0] - alpha) <= CHORD_ALPHA * alpha:
        for _ in range(CHORD_MAX):
            if G is None:
                break
            dz = dyn.solve_factored(cached[1], G)
            if dz is None:
                break
            trial = z - dz
            r_t, tol_t, rec_t, G_t = residual(trial)
            its += 1
            if r_t <= tol_t:
                return trial, True, its, r_t, rec_t
            if not r_t <= CHORD_CONTRACTION * res:
                break
            z, res, tol_z, rec, G = trial, r_t, tol_t, rec_t, G_t
    for it in range(its + 1, its + MAX_NEWTON + 1):
        y1, S, _, _, ok = dyn.flow(z, beta, alpha, sens=True, kv=kv)
        if not np.all(ok):
            return z, False, it, math.inf, None
        G, J = dyn.residual_jacobian(z, y1, S, w, alpha, mass_beta, st.mass_weight)
        lu = dyn.factor(J) if J is not None else None
        dz = dyn.solve_factored(lu, G) if lu is not None else None
        if dz is None:
            return z, False, it, res, None
        st.chord = (alpha, lu)
        if float(np.max(np.abs(dz))) <= ROUNDING_STEP * (1.0 + float(np.max(np.abs(z)))):
            # the correction is at rounding level: as converged as the data allow (where its flow was finite)
            return z, rec is not None, it, res, rec
        b = 1.0
        while b >= MIN_DAMPING:
            trial = z - b * dz
            r_t, tol_t, rec_t, _ = residual(trial)
            if math.isfinite(r_t) and (r_t < res or (b == 1.0 and r_t <= 10 * res and it == 1)):
                z, res, tol_z, rec = trial, r_t, tol_t, rec_t
                break
            b *= BACKTRACK
        else:
            # no decrease along the correction: at rounding level when already close to tol
            return z, res <= ROUNDING_FACTOR * tol_z and rec is not None, it, res, rec
        if res <= tol_z:
            return z, True, it, res, rec
    return z, False, its + MAX_NEWTON, res, None


def _node_state(nodes: np.ndarray) -> np.ndarray:
    """Positions ``(x, y, psi)`` (K, nmax + 1, 3) of the nodes."""
    return np.stack([nodes[..., 2], nodes[..., 3], nodes[..., 0]], axis=-1)


def _energies(st: _Setup, integrals: np.ndarray, vel: np.ndarray, mass_r: np.ndarray, mass_v: np.ndarray
              ) -> dict[str, float]:
    """Kinetic, strain and gravity energy (J) of a state (see :data:`ENERGY_FIELDS`)."""
    dyn = st.dyn
    scale = st.model.F_ref * st.model.L_ref
    kx, ky, kr, strain, potential = energy_sums(st.kinetic_weights[0], st.kinetic_weights[1], vel, integrals)
    return {
        "kinetic_x": kx * scale,
        "kinetic_y": ky * scale,
        "kinetic_rotation": kr * scale,
        "kinetic_masses": float(sum(0.5 * jm.mass * float(mass_v[k] @ mass_v[k])
                                    for k, jm in enumerate(dyn.masses))) * scale,
        "strain": strain * scale,
        "gravity": (potential - float(np.sum(st.mass_weight * mass_r))) * scale,
    }


def _end_values(dyn: DynamicProblem, z: np.ndarray, y1: np.ndarray, link: int, end: int) -> np.ndarray:
    """``(x, y, psi, Fx, Fy, M)`` at a link end, with the force and moment the joint exerts on the link."""
    if end == 0:
        s = z[6 * link: 6 * link + 6]
        return np.array([s[2], s[3], s[0], -s[4], -s[5], -s[1]])
    s = y1[dyn.last[link]]
    return np.array([s[2], s[3], s[0], s[4], s[5], s[1]])


def _frame(st: _Setup, t: float, z: np.ndarray, y1: np.ndarray, nodes_all: np.ndarray, energy: dict[str, float],
           its: int, res: float) -> Frame:
    model, dyn, static = st.model, st.dyn, st.static
    lu = model.units.length
    Lr, Fr, Mr = model.L_ref, model.F_ref, model.M_ref
    fu, mu_ = model.units.force, model.units.moment
    joints: dict[str, tuple[float, float]] = {}
    for ln in model.links:
        for e, ji in ((0, ln.start), (1, ln.end)):
            jid = model.spec.joints[ji].id
            if jid not in joints:
                ev = _end_values(dyn, z, y1, ln.index, e)
                joints[jid] = (float(ev[0]) * Lr / lu, float(ev[1]) * Lr / lu)
    links: dict[str, dict[str, Any]] = {}
    for ln in model.links:
        segs = range(int(dyn.first[ln.index]), int(dyn.last[ln.index]) + 1)
        nodes = np.concatenate([nodes_all[k, : int(static.nsteps[k])] for k in segs]
                               + [y1[dyn.last[ln.index]][None]])
        n0 = z[6 * ln.index + 4: 6 * ln.index + 6]
        n1 = y1[dyn.last[ln.index], 4:6]
        links[ln.id] = {"x": (nodes[:, 2] * Lr / lu).tolist(), "y": (nodes[:, 3] * Lr / lu).tolist(),
                        "psi": nodes[:, 0].tolist(), "M": (nodes[:, 1] * Mr / mu_).tolist(),
                        "n0": (n0 * Fr / fu).tolist(), "n1": (n1 * Fr / fu).tolist()}
    reactions: dict[str, tuple[float, float, float]] = {}
    for ji, joint in enumerate(model.spec.joints):
        if joint.ground is None:
            continue
        # what the support gives the link ends there (a load at a support goes into the support itself)
        r = sum((_end_values(dyn, z, y1, ln.index, e)[3:] for ln in model.links for e, j in
                 ((0, ln.start), (1, ln.end)) if j == ji), np.zeros(3))
        reactions[joint.id] = (float(r[0]) * Fr / fu, float(r[1]) * Fr / fu, float(r[2]) * Mr / mu_)
    return Frame(t, joints, links, dict(energy), its, res, reactions)


@dataclass
class _Motion:
    """The state of a run at time ``t``: unknowns, flow, the nodes' motion, the point masses', the work done."""

    t: float
    z: np.ndarray
    y1: np.ndarray
    nodes: np.ndarray
    q: np.ndarray          # (K, nmax + 1, 3) node positions x, y, psi
    vel: np.ndarray
    acc: np.ndarray
    mass_r: np.ndarray     # (masses, 2)
    mass_v: np.ndarray
    mass_a: np.ndarray
    w: np.ndarray          # load values (scaled) at t
    ends: dict[tuple[int, int], np.ndarray]
    energy: dict[str, float]
    work_loads: float = 0.0
    work_prescribed: float = 0.0
    dissipated: float = 0.0  # by Rayleigh damping (J)
    strain_el: np.ndarray | None = None    # (K, nmax, s, 3) elastic m, N, V at every stage (stiffness damping)
    strain_rate: np.ndarray | None = None  # their rates
    past: list[tuple[float, np.ndarray]] = field(default_factory=list)  # the last (t, z) before t, newest last
    body: _Bodies | None = None  # the rigid bodies' motion (None: no rigid links)
    track: np.ndarray | None = None  # (K, nmax, s, 4) centre line x, y, x', y' at every stage (follower pressure)


@dataclass
class _Bodies:
    """The rigid links' motion, per segment (K,; only the rigid segments' entries are used): the rotation
    ``theta`` from the undeformed shape and the reference point ``ref`` (K, 2) of
    :attr:`DynamicProblem.body`, with their velocities and accelerations."""

    theta: np.ndarray
    ref: np.ndarray
    omega: np.ndarray
    v_ref: np.ndarray
    alpha: np.ndarray
    a_ref: np.ndarray


def _body_position(dyn: DynamicProblem, z: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Rotation (K,) and reference point (K, 2) of the rigid segments' bodies at the unknowns ``z`` (zeros
    elsewhere)."""
    s0 = dyn.starts(z)
    flag = dyn.body[:, 0] != 0.0
    theta = np.where(flag, s0[:, 0] - dyn.body[:, 1], 0.0)
    c, s = np.cos(theta), np.sin(theta)
    ox, oy = dyn.body[:, 2], dyn.body[:, 3]
    ref = np.where(flag[:, None], np.stack([s0[:, 2] + c * ox - s * oy, s0[:, 3] + s * ox + c * oy], axis=-1), 0.0)
    return theta, ref


def _body_nodes(dyn: DynamicProblem, b: _Bodies, q: np.ndarray, vel: np.ndarray, acc: np.ndarray) -> None:
    """The rigid segments' node velocities and accelerations (in ``vel``, ``acc`` (K, nmax + 1, 3)) from their
    bodies' motion: ``v = v_ref + omega k x d``, ``a = a_ref + alpha k x d - omega^2 d``, ``d = r - r_ref``."""
    for k in np.flatnonzero(dyn.body[:, 0] != 0.0):
        n = int(dyn.nsteps[k]) + 1
        d = q[k, :n, :2] - b.ref[k]
        w, al = float(b.omega[k]), float(b.alpha[k])
        vel[k, :n, 0] = b.v_ref[k, 0] - w * d[:, 1]
        vel[k, :n, 1] = b.v_ref[k, 1] + w * d[:, 0]
        vel[k, :n, 2] = w
        acc[k, :n, 0] = b.a_ref[k, 0] - al * d[:, 1] - w * w * d[:, 0]
        acc[k, :n, 1] = b.a_ref[k, 1] + al * d[:, 0] - w * w * d[:, 1]
        acc[k, :n, 2] = al


def _moved_bodies(dyn: DynamicProblem, nm: NewmarkStep, b: _Bodies, z: np.ndarray) -> _Bodies:
    """The bodies ``b`` after the step ``nm`` to the unknowns ``z``: their positions there, and Newmark's
    velocities and accelerations."""
    theta, ref = _body_position(dyn, z)
    omega, alpha = nm.update(theta, b.theta, b.omega, b.alpha)
    v_ref, a_ref = nm.update(ref, b.ref, b.v_ref, b.a_ref)
    return _Bodies(theta, ref, omega, v_ref, alpha, a_ref)


def _history(nm: NewmarkStep, mo: _Motion) -> tuple[np.ndarray, np.ndarray]:
    """The step's Newmark data from ``mo``: the nodes' ``beta`` and positions (K, nmax + 1, 6) and the point
    masses' (masses, 4)."""
    return (np.concatenate([nm.beta(mo.vel, mo.acc), mo.q], axis=-1),
            np.concatenate([nm.beta(mo.mass_v, mo.mass_a), mo.mass_r], axis=-1))


def _set_body_step(dyn: DynamicProblem, b: _Bodies, nm: NewmarkStep) -> None:
    """The step's Newmark data of the rigid bodies into ``dyn.body`` (in place: the compiled chord keeps it):
    ``theta_k``, ``r_ref`` at ``k``, the ``beta`` of the rotation and of the reference point, and the angular
    velocity as ``omega_0 + omega_1 (theta - theta_k)`` (Newmark's velocity update)."""
    flag = dyn.body[:, 0] != 0.0
    w0, _ = nm.update(b.theta, b.theta, b.omega, b.alpha)  # (the velocity at theta = theta_k)
    data = np.column_stack([b.theta, b.ref, nm.beta(b.omega, b.alpha), nm.beta(b.v_ref, b.a_ref), w0,
                            np.full(dyn.K, nm.dt * nm.a1 * nm.c0)])
    dyn.body[flag, 4:] = data[flag]


_STORED = ("kinetic_x", "kinetic_y", "kinetic_rotation", "kinetic_masses", "strain", "gravity")


def _total(energy: dict[str, float]) -> float:
    return sum(energy[k] for k in _STORED)


def _initial_motion(st: _Setup) -> _Motion:
    """At rest in the initial state (its nodes from a flow without inertia; for an undeformed start without the
    dead load either, so that the nodes sit on the undeformed links)."""
    dyn = st.dyn
    z = st.z0
    pload, par = dyn.pload, dyn.par
    undeformed = st.spec.dynamics is not None and not st.spec.dynamics.preload
    if undeformed:
        dyn.pload = np.zeros_like(pload)
        if st.pressure_weights is not None:
            dyn.par = par.copy()
            dyn.par[:, 7] = 0.0
    stiff = st.spec.dynamics is not None and st.spec.dynamics.damping.stiffness > 0
    stages = np.zeros(dyn.stage_shape()) if stiff else NO_STAGES
    track = np.zeros(dyn.track_shape()) if st.pressure_weights is not None else NO_TRACK
    try:
        y1, _, nodes, integrals, _ = dyn.flow(z, dyn.zero_beta(), 0.0, sens=False, record=True, stages=stages,
                                              track=track)
    finally:
        dyn.pload, dyn.par = pload, par
    if undeformed and pload.any():
        # the dead load's potential in the undeformed state, on the stage quadrature of the steps: a flow under
        # the load without bending or strain keeps the undeformed shape
        par = dyn.par
        dyn.par = par.copy()
        dyn.par[:, [1, 5, 6]] = 0.0
        try:
            integrals[:, 1] = dyn.flow(z, dyn.zero_beta(), 0.0, sens=False)[3][:, 1]
        finally:
            dyn.par = par
    q = _node_state(nodes)
    mass_r = np.array([dyn.joint_position(z, y1, jm) for jm in dyn.masses]).reshape(-1, 2)
    keys = {(i, e) for _, i, e, _ in st.force_slots} | set(st.prescribed_ends) | {(i, e) for _, _, i, e, _ in
                                                                                 st.followers}
    vel, mass_v = _initial_velocities(st, q, mass_r)
    acc, mass_a = _initial_accelerations(st, q)
    assert st.spec.dynamics is not None
    sigma = st.spec.dynamics.damping.mass  # (Eq. 3.8's damping force acts from the start: a = F / m - sigma v)
    acc, mass_a = acc - sigma * vel, mass_a - sigma * mass_v
    # (the initial velocity field is a rigid-body motion: the strains start at rest)
    bodies = _initial_bodies(st, z, q, vel, acc) if dyn.rigid else None
    return _Motion(0.0, z, y1, nodes, q, vel, acc, mass_r, mass_v, mass_a, _loads_at(st, 0.0),
                   {key: _end_values(dyn, z, y1, *key) for key in keys},
                   _energies(st, integrals, vel, mass_r, mass_v),
                   strain_el=stages if stiff else None, strain_rate=np.zeros_like(stages) if stiff else None,
                   body=bodies, track=track if st.pressure_weights is not None else None)


def _initial_bodies(st: _Setup, z: np.ndarray, q: np.ndarray, vel: np.ndarray, acc: np.ndarray) -> _Bodies:
    """The rigid bodies at ``t = 0`` (their nodes' ``vel``, ``acc`` rewritten to match): the velocity of the
    spec's rigid-body field (or rest), and the acceleration of that field's steady rotation (none at rest),
    which :func:`_start_bodies` then replaces by what the loads give."""
    dyn = st.dyn
    theta, ref = _body_position(dyn, z)
    K = dyn.K
    omega, v_ref, a_ref = np.zeros(K), np.zeros((K, 2)), np.zeros((K, 2))
    spec = st.spec
    assert spec.dynamics is not None
    iv = spec.dynamics.initial_velocity
    if iv is not None:
        v, w, centre = _velocity_field(st)
        omega[:] = w
        v_ref = _field_at(v, w, centre, ref)
        a_ref = -w * w * (ref - centre)  # (the field's steady rotation)
    b = _Bodies(theta, ref, omega, v_ref, np.zeros(K), a_ref)
    _body_nodes(dyn, b, q, vel, acc)
    return b


def _start_bodies(st: _Setup, mo: _Motion, t1: float, sigma: float, tol: float) -> None:
    """The rigid bodies' accelerations at ``t = 0`` (in ``mo``, their nodes' too) from a first step to ``t1`` by
    Newmark's ``(a1, a2) = (1, 1)`` rule, whose end state does not depend on the start's accelerations: its
    acceleration ``a(t1) = a(0) + O(t1)`` is what the supports and the neighbours let a released load or the
    weight give a body (a pendulum released at an angle), which no rule at one joint gives.  Where that step
    does not converge, the start keeps the accelerations it has."""
    assert mo.body is not None
    dyn, b = st.dyn, mo.body
    nm = NewmarkStep(t1, 1.0, 1.0, sigma)
    _set_body_step(dyn, b, nm)
    beta, mass_beta = _history(nm, mo)
    try:
        z, conv, _, _, _ = _newton(st, mo.z, beta, nm.alpha, _loads_at(st, t1), mass_beta, tol,
                                   _kelvin_voigt(st, mo, t1))
    except _LoadNotFinite:
        return
    if not conv:
        return
    moved = _moved_bodies(dyn, nm, b, z)
    mo.body = replace(b, alpha=moved.alpha, a_ref=moved.a_ref)
    _body_nodes(dyn, mo.body, mo.q, mo.vel, mo.acc)


def _initial_velocities(st: _Setup, q: np.ndarray, mass_r: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """The nodes' (K, nmax + 1, 3) and the point masses' (masses, 2) velocities at ``t = 0`` (scaled lengths per
    second): zero, or the spec's rigid-body field ``v + omega k x (r - r_about)``."""
    spec = st.spec
    assert spec.dynamics is not None
    iv = spec.dynamics.initial_velocity
    vel = np.zeros_like(q)
    mass_v = np.zeros_like(mass_r)
    if iv is None:
        return vel, mass_v
    v, w, centre = _velocity_field(st)
    vel[..., :2] = _field_at(v, w, centre, q[..., :2])
    vel[..., 2] = w
    if mass_r.size:
        mass_v[:] = _field_at(v, w, centre, mass_r)
    return vel, mass_v


def _velocity_field(st: _Setup) -> tuple[np.ndarray, float, np.ndarray]:
    """The spec's initial rigid-body velocity field, scaled: ``v`` (2,) (lengths per second), ``omega`` (rad/s)
    and the point ``r_about`` (2,)."""
    spec = st.spec
    assert spec.dynamics is not None and spec.dynamics.initial_velocity is not None
    iv = spec.dynamics.initial_velocity
    scale = st.model.units.length / st.model.L_ref
    about = velocity_centre(spec, iv)
    assert about is not None  # (checked with the spec)
    return np.array([iv.vx, iv.vy]) * scale, float(iv.omega), np.array(about, dtype=float) * scale


def _field_at(v: np.ndarray, w: float, centre: np.ndarray, r: np.ndarray) -> np.ndarray:
    """``v + omega k x (r - centre)`` at points ``r`` (..., 2)."""
    d = r - centre
    return v + w * np.stack([-d[..., 1], d[..., 0]], axis=-1)


def _initial_accelerations(st: _Setup, q: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """The accelerations (nodes (K, nmax + 1, 3), point masses (masses, 2)) at ``t = 0``.

    The links' elastic forces follow from the initial positions, which balance the initial loads (the
    preload's, or none); a force load that differs at ``t = 0`` (a released preload, a step load) is
    unbalanced only at its joint, so it accelerates the masses there: the link end nodes and the point
    mass, together; released undeformed under gravity, every mass but at the grounds falls freely at first.
    (A moment that jumps is left out: its rotational acceleration would need the rotary
    inertia of the end nodes, and the average acceleration start of zero is only first-order wrong; so is a
    force that jumps at the end of a rigid link, which accelerates the whole body.)"""
    dyn, model, spec = st.dyn, st.model, st.spec
    assert spec.dynamics is not None
    acc = np.zeros_like(q)
    mass_a = np.zeros((len(dyn.masses), 2))
    if spec.gravity is not None and not spec.dynamics.preload:
        # undeformed and at rest, nothing holds the weight yet: every mass falls freely but at the grounds
        g = np.asarray(spec.gravity, dtype=float) / model.L_ref
        acc[..., :2] = g
        mass_a[:] = g
        for ln in model.links:
            if spec.joints[ln.start].ground is not None:
                acc[int(dyn.first[ln.index]), 0, :2] = 0.0
            if spec.joints[ln.end].ground is not None:
                k = int(dyn.last[ln.index])
                acc[k, int(dyn.nsteps[k]), :2] = 0.0
    if st.pressure_weights is not None and not spec.dynamics.preload:
        _pressure_start(st, q, acc, mass_a)
    Fr = model.F_ref
    fu = model.units.force / Fr
    for ji, joint in enumerate(spec.joints):
        if joint.ground is not None:
            continue
        d = np.zeros(2)
        for ld, sign in [(ld, 1.0) for ld in spec.loads] + [(ld, -1.0) for ld in spec.dynamics.preload]:
            if ld.joint != joint.id or ld.follower:
                continue
            fns = ld.time_functions(spec.dynamics.time.end) if sign > 0 else {}
            for c, f in enumerate(("Fx", "Fy")):
                v = float(fns[f](0.0)) if f in fns else getattr(ld, f)
                d[c] += sign * (v or 0.0) * fu
        ends, at, mass = _joint_masses(st, ji)
        if spec.dynamics.preload:  # a point mass's weight is a load of the run, not of the preloaded state
            for n in at:
                d += st.mass_weight[n]
        if not d.any() or _at_rigid_body(st, ji) or mass <= 0.0:
            continue  # (at a rigid body's end the released force moves the whole body: left out, as moments)
        for k, j in ends:
            acc[k, j, :2] += d / mass
        for n in at:
            mass_a[n] += d / mass
    return acc, mass_a


def _joint_masses(st: _Setup, ji: int) -> tuple[list[tuple[int, int]], list[int], float]:
    """The masses at joint ``ji`` that move together: the link end nodes there ``(segment, node)``, the point
    masses there (indices into ``dyn.masses``) and their total mass (scaled)."""
    dyn, model = st.dyn, st.model
    ends = [(int(dyn.first[ln.index]), 0) for ln in model.links if ln.start == ji] + [
        (int(dyn.last[ln.index]), int(dyn.nsteps[dyn.last[ln.index]])) for ln in model.links if ln.end == ji]
    at = [n for n, jm in enumerate(dyn.masses)
          if (model.links[jm.link].start if jm.end == 0 else model.links[jm.link].end) == ji]
    mass = sum(float(dyn.par[k, 0] * dyn.inert[k, 0] * dyn.wnode[k, j]) for k, j in ends) + sum(
        dyn.masses[n].mass for n in at)
    return ends, at, mass


def _at_rigid_body(st: _Setup, ji: int) -> bool:
    """Whether a rigid link ends at joint ``ji``."""
    return any(ln.index in st.dyn.rigid and ji in (ln.start, ln.end) for ln in st.model.links)


def _pressure_start(st: _Setup, q: np.ndarray, acc: np.ndarray, mass_a: np.ndarray) -> None:
    """Add to ``acc`` (K, nmax + 1, 3) and ``mass_a`` (masses, 2) what a follower pressure gives the undeformed
    mechanism at rest at ``t = 0`` (nothing holds it yet): ``P n / (rho A)`` at the nodes along a link (``n``
    its left normal), the joints' share of it over all the masses there, none at the grounds."""
    dyn, model, spec = st.dyn, st.model, st.spec
    press = dyn.par[:, 7]
    normal = np.stack([-np.sin(q[..., 2]), np.cos(q[..., 2])], axis=-1)  # (K, nmax + 1, 2)
    for seg in np.flatnonzero((press != 0.0) & (dyn.inert[:, 0] > 0.0)):
        n = int(dyn.nsteps[seg])
        acc[seg, :n + 1, :2] += press[seg] * normal[seg, :n + 1] / dyn.inert[seg, 0]
    for ji, joint in enumerate(spec.joints):
        ends, at, mass = _joint_masses(st, ji)
        if not any(press[k] for k, _ in ends):
            continue
        for k, j in ends:  # (undo the per-node share: the joint's masses move together)
            if press[k] and dyn.inert[k, 0] > 0.0:
                acc[k, j, :2] -= press[k] * normal[k, j] / dyn.inert[k, 0]
        held = any((ln.index, e) in st.prescribed_ends for ln in model.links for e, jj in ((0, ln.start), (1, ln.end))
                   if jj == ji)
        if joint.ground is not None or held or _at_rigid_body(st, ji) or mass <= 0.0:
            continue  # (held, or moved with a rigid body's whole mass: left out, as a released force there)
        force = sum((dyn.par[k, 0] * dyn.wnode[k, j] * press[k] * normal[k, j] for k, j in ends), np.zeros(2))
        for k, j in ends:
            acc[k, j, :2] += force / mass
        for n in at:
            mass_a[n] += force / mass


def _predicted(mo: _Motion, t_new: float) -> np.ndarray:
    """The start of a step's Newton iteration: the unknowns extrapolated to ``t_new`` through the last
    converged steps (Lagrange, up to :data:`PREDICTOR_ORDER`): a node that moves keeps moving (the last state
    itself would stand for a sudden stop, an acceleration of ``2 v / (a2 dt)``)."""
    pts = [*mo.past, (mo.t, mo.z)]
    out = np.zeros_like(mo.z)
    for i, (ti, zi) in enumerate(pts):
        c = 1.0
        for j, (tj, _) in enumerate(pts):
            if j != i:
                c *= (t_new - tj) / (ti - tj)
        out += c * zi
    return out


def _advance(st: _Setup, mo: _Motion, t_new: float, scheme: Scheme, sigma: float, tol: float,
             depth: int = 0) -> tuple[bool, int, float]:
    """One step of ``scheme`` of ``mo`` to ``t_new`` (in place): ``(converged, iterations, residual)``.

    Newton starts from the extrapolated state, then from the last one; where neither converges the step
    is split in two, up to :data:`MAX_SPLITS` times."""
    dyn = st.dyn
    nm = scheme.step(t_new - mo.t, sigma)
    beta, mass_beta = _history(nm, mo)
    w = _loads_at(st, t_new)
    kv = _kelvin_voigt(st, mo, nm.dt)
    if mo.body is not None:
        _set_body_step(dyn, mo.body, nm)
    z, conv, its, res, rec = _newton(st, _predicted(mo, t_new), beta, nm.alpha, w, mass_beta, tol, kv)
    if not conv and mo.past:
        z, conv, its2, res, rec = _newton(st, mo.z, beta, nm.alpha, w, mass_beta, tol, kv)
        its += its2
    if not conv:
        if depth >= MAX_SPLITS:
            return False, its, res
        t_mid = 0.5 * (mo.t + t_new)
        ok, its1, res = _advance(st, mo, t_mid, scheme, sigma, tol, depth + 1)
        if not ok:
            return False, its + its1, res
        ok, its2, res = _advance(st, mo, t_new, scheme, sigma, tol, depth + 1)
        return ok, its + its1 + its2, res
    assert rec is not None
    y1, nodes, integrals = rec
    q = _node_state(nodes)
    vel, acc = nm.update(q, mo.q, mo.vel, mo.acc)
    if mo.body is not None:
        mo.body = _moved_bodies(dyn, nm, mo.body, z)
        _body_nodes(dyn, mo.body, q, vel, acc)
    r = np.array([dyn.joint_position(z, y1, jm) for jm in dyn.masses]).reshape(-1, 2)
    mass_v, mass_a = nm.update(r, mo.mass_r, mo.mass_v, mo.mass_a)
    mo.dissipated += _mass_damping_work(st, sigma, mo, q, vel, r, mass_v)
    stiff = mo.strain_el is not None and mo.strain_rate is not None
    if stiff or mo.track is not None:
        # the stages at t_new (one more flow): the elastic moment and forces, the centre line
        stages = np.zeros(dyn.stage_shape()) if stiff else NO_STAGES
        track = np.zeros(dyn.track_shape()) if mo.track is not None else NO_TRACK
        dyn.flow(z, beta, nm.alpha, sens=False, record=False, kv=kv, stages=stages, track=track)
        if mo.track is not None:
            mo.work_loads += _pressure_work(st, mo.track, track)
            mo.track = track
    if mo.strain_el is not None and mo.strain_rate is not None:
        # their rates, and the damping's work
        g1 = 2.0 / nm.dt
        rate = g1 * (stages - mo.strain_el) - mo.strain_rate
        damping = 0.5 * st.spec.dynamics.damping.stiffness * (rate + mo.strain_rate)  # type: ignore[union-attr]
        mo.dissipated += float(np.sum(st.stage_weights * damping * (stages - mo.strain_el))) * st.model.F_ref \
            * st.model.L_ref
        mo.strain_el, mo.strain_rate = stages, rate
    mo.vel, mo.acc, mo.mass_v, mo.mass_a = vel, acc, mass_v, mass_a
    ends = {key: _end_values(dyn, z, y1, *key) for key in mo.ends}
    scale = st.model.F_ref * st.model.L_ref
    for k, i, e, c in st.force_slots:
        mo.work_loads += 0.5 * (mo.w[k] + w[k]) * (ends[(i, e)][c] - mo.ends[(i, e)][c]) * scale
    for key in st.prescribed_ends:
        a, b = mo.ends[key], ends[key]
        mo.work_prescribed += float(0.5 * (a[3:] + b[3:]) @ (b[:3] - a[:3])) * scale
    for fc, gc, i, e, phi0 in st.followers:  # (trapezoidal, with the force turned with the section at both ends)
        a, b = mo.ends[(i, e)], ends[(i, e)]
        f_a = _turned(mo.z[fc], mo.z[gc], float(a[2]) - phi0)
        f_b = _turned(z[fc], z[gc], float(b[2]) - phi0)
        mo.work_loads += float(0.5 * (f_a + f_b) @ (b[:2] - a[:2])) * scale
    mo.past = [*mo.past[-(PREDICTOR_ORDER - 1):], (mo.t, mo.z)] if PREDICTOR_ORDER > 1 else []
    mo.t, mo.z, mo.y1, mo.nodes, mo.q, mo.mass_r, mo.w, mo.ends = t_new, z, y1, nodes, q, r, w, ends
    mo.energy = _energies(st, integrals, mo.vel, r, mo.mass_v)
    return True, its, res


def _turned(fx: float, fy: float, angle: float) -> np.ndarray:
    """``R(angle) (fx, fy)``: a follower force's components in the global frame."""
    c, s = math.cos(angle), math.sin(angle)
    return np.array([c * fx - s * fy, s * fx + c * fy])


def _kelvin_voigt(st: _Setup, mo: _Motion, dt: float) -> tuple[float, np.ndarray]:
    """The Kelvin-Voigt terms ``(qf, damp)`` of a step ``dt`` from ``mo`` (:meth:`DynamicProblem.flow`).

    With the stiffness damping ``c`` (s), a stage's moment is ``m = m_el + c m_el_t`` (and its forces alike),
    and its elastic part's rate follows the trapezoidal rule ``m_el_t = g (m_el - m_el_k) - m_el_t_k``,
    ``g = 2 / dt``, so that ``m_el = qf m + qf c (g m_el_k + m_el_t_k)`` with ``qf = 1 / (1 + c g)``.  (The
    trapezoidal rule is Newmark's velocity update for ``a1 = a2``; it needs no strain acceleration, and the
    strains start at rest.)"""
    if mo.strain_el is None or mo.strain_rate is None:
        return UNDAMPED
    c = st.spec.dynamics.damping.stiffness  # type: ignore[union-attr]
    g = 2.0 / dt
    qf = 1.0 / (1.0 + c * g)
    return qf, np.ascontiguousarray(qf * c * (g * mo.strain_el + mo.strain_rate))


def _mass_damping_work(st: _Setup, sigma: float, mo: _Motion, q: np.ndarray, vel: np.ndarray, r: np.ndarray,
                       mass_v: np.ndarray) -> float:
    """The work (J) of Eq. 3.8's damping forces ``sigma m v`` over a step from ``mo`` to the nodes at ``q``
    with velocities ``vel`` (and the point masses at ``r``, ``mass_v``): trapezoidal in time."""
    if sigma <= 0.0:
        return 0.0
    dyn = st.dyn
    half_t, half_r = st.kinetic_weights  # (half the nodes' masses and rotary inertias)
    mid = vel + mo.vel  # (twice the mid-step velocity)
    dq = q - mo.q
    work = float(np.sum(half_t[..., None] * mid[..., :2] * dq[..., :2]) + np.sum(half_r * mid[..., 2] * dq[..., 2]))
    work += sum(jm.mass * float(0.5 * (mass_v[k] + mo.mass_v[k]) @ (r[k] - mo.mass_r[k]))
                for k, jm in enumerate(dyn.masses))
    return sigma * work * st.model.F_ref * st.model.L_ref


def _pressure_work(st: _Setup, was: np.ndarray, now: np.ndarray) -> float:
    """The follower pressures' work (J) over a step from the centre line at its stages before and after
    (``track`` (K, nmax, s, 4): ``x, y, x', y'``): ``int P (-y', x') . dr du``, trapezoidal in time, on the
    Runge-Kutta quadrature in ``u`` (:meth:`DynamicProblem.pressure_weights`)."""
    assert st.pressure_weights is not None
    dx, dy = now[..., 0] - was[..., 0], now[..., 1] - was[..., 1]
    xp, yp = now[..., 2] + was[..., 2], now[..., 3] + was[..., 3]
    return 0.5 * float(np.sum(st.pressure_weights * (xp * dy - yp * dx))) * st.model.F_ref * st.model.L_ref


GROWTH_HINT = 6.0  # segment growth exponent k du above which a failed step's message suggests more segments


def _hint(st: _Setup, dt: float, scheme: Scheme, sigma: float) -> str:
    """Why a step may fail: a time step so short that the shooting segments are too long for it."""
    growth = st.dyn.segment_growth(scheme.step(dt, sigma).alpha)
    if growth <= GROWTH_HINT:
        return ""
    need = int(math.ceil(growth / GROWTH_HINT * max(st.static.disc.segments)))
    return (f"; with steps this short the inertia makes each shooting segment's solutions grow like e^{growth:.0f}: "
            f"take solver.segments >= {need}, or a longer time step")


@functools.cache
def warm_up_dynamics() -> None:
    """Compile (or load from numba's cache) the dynamics kernel: :func:`iter_simulation` calls it before its
    clock starts, so that a time limit never counts compilation."""
    from .. import warm_up

    warm_up(load=False)
    spec = {"analysis": "dynamic",
            "joints": [{"id": "A", "x": 0, "y": 0, "ground": "fixed"}, {"id": "B", "x": 1, "y": 0}],
            "links": [{"id": "L", "start": "A", "end": "B", "section": {"E": 1e6, "b": 0.1, "h": 0.1, "rho": 1.0}}],
            "loads": [{"joint": "B", "Fy": "0.01*t"}], "dynamics": {"time": {"end": 0.02, "step": 0.01}},
            "solver": {"time_limit": None, "segments": 1, "steps": 2}}
    for _ in iter_simulation(spec, warm=False):
        pass


def iter_simulation(spec_in: Spec | dict | str, history: History | None = None, *, warm: bool = True
                    ) -> Iterator[Frame]:
    """Simulate a dynamic spec, yielding each output frame as it is computed.

    Parameters
    ----------
    spec_in : Spec, dict, JSON text or path
        ``"analysis": "dynamic"`` with ``dynamics.time``.
    history : History, optional
        Filled as the run goes (status, message, energies of every step); :func:`simulate` passes one.

    Yields
    ------
    Frame

    Raises
    ------
    SpecError
        Invalid spec (the field named).
    """
    if warm:
        warm_up_dynamics()
    t_wall = time.perf_counter()
    spec = load_spec(spec_in)
    if spec.analysis != "dynamic" or spec.dynamics is None:
        raise SpecError([("analysis", 'simulate() runs "analysis": "dynamic" with "dynamics": {"time": ...}; '
                          "use solve() for a static analysis")])
    st = _setup(spec)
    hist = history if history is not None else History("completed", "")
    dyn, tg = st.dyn, spec.dynamics.time
    nmk = spec.dynamics.newmark
    scheme = Scheme(*nmk.parameters, nmk.alpha_m)
    sigma = spec.dynamics.damping.mass
    hist.newmark, hist.alpha_m = (scheme.a1, scheme.a2), scheme.alpha_m
    hist.models, hist.steps, hist.unknowns = st.models, 0, dyn.n
    deadline = t_wall + spec.solver.time_limit if spec.solver.time_limit else math.inf
    tol = RESIDUAL_FACTOR * spec.solver.tol
    mo = _initial_motion(st)
    if mo.body is not None:
        with small_system_threads(dyn.n):
            _start_bodies(st, mo, tg.step if tg.tol is not None else tg.end / tg.steps, sigma, tol)
    energy = {**mo.energy, "work_loads": 0.0, "work_prescribed": 0.0, "dissipated": 0.0, "balance_error": 0.0}
    total0 = _total(mo.energy)
    n_steps = tg.steps
    times = [0.0]
    series: dict[str, list[float]] = {name: [energy[name]] for name in ENERGY_FIELDS}
    hist.frames.append(frame := _frame(st, 0.0, mo.z, mo.y1, mo.nodes, energy, 0, 0.0))
    yield frame
    # (the state starts without acceleration: exact for an unloaded start or a load that starts from zero; a
    # load released at once (a preload) makes the first step's energy err by O(dt), see History)
    conv, its, res = True, 0, 0.0
    dt, step, rejected, dts = tg.step, 0, 0, []
    adaptive = tg.tol is not None
    # (the leading error term of the displacement: Newmark's beta - 1/6, and with Bossak's alpha_m the
    # accelerations lag by alpha_m h, which adds alpha_m / 2)
    beta_n = 0.5 * scheme.a2 + 0.5 * scheme.alpha_m - 1.0 / 6.0
    while mo.t < tg.end * (1.0 - 1e-12):
        # (fixed steps are evened out to end at `end`: a sliver of a last step would need far more segments)
        t_new = min(mo.t + dt, tg.end) if adaptive else min((step + 1) * (tg.end / n_steps), tg.end)
        if time.perf_counter() > deadline:
            hist.status, hist.message = "failed", (
                f"time limit ({spec.solver.time_limit:g} s) reached at t = {mo.t:.6g} s after {step} steps; "
                "set solver.time_limit null for longer runs")
            break
        if adaptive and (step + rejected >= MAX_TIME_STEPS or dt < tg.step * MIN_STEP_FRACTION):
            hist.status, hist.message = "failed", (
                f"the adaptive time step fell to {dt:.3g} s at t = {mo.t:.6g} s after {step} steps ({rejected} "
                "rejected): loosen dynamics.time.tol, or look for a load that jumps")
            break
        before = copy.copy(mo)
        try:
            with small_system_threads(dyn.n):  # (not across a yield: the caller's own work keeps its BLAS)
                conv, its, res = _advance(st, mo, t_new, scheme, sigma, tol)
        except _LoadNotFinite as exc:
            hist.status, hist.message = "failed", f"{exc} (in the step to t = {t_new:.6g} s)"
            break
        if adaptive and tg.tol is not None:
            h = t_new - before.t
            est = abs(beta_n) * h * h * float(np.max(np.abs(mo.acc[..., :2] - before.acc[..., :2]), initial=0.0))
            eta = est / tg.tol
            if not conv or eta > 1.0:
                mo = before
                rejected += 1
                dt = h * (0.25 if not conv else max(0.2, 0.9 * eta ** (-1.0 / 3.0)))
                conv = True
                continue
            dts.append(h)
            dt = min(tg.step, h * min(2.0, 0.9 * max(eta, 1e-12) ** (-1.0 / 3.0)))
        if not conv:
            hist.status, hist.message = "failed", (f"the step to t = {t_new:.6g} s did not converge (residual "
                                                   f"{res:.2e} after {its} iterations)" + _hint(st, t_new - mo.t,
                                                                                               scheme, sigma))
            break
        step += 1
        energy = {**mo.energy, "work_loads": mo.work_loads, "work_prescribed": mo.work_prescribed,
                  "dissipated": mo.dissipated,
                  "balance_error": _total(mo.energy) - total0 - mo.work_loads - mo.work_prescribed + mo.dissipated}
        times.append(mo.t)
        for name in ENERGY_FIELDS:
            series[name].append(energy[name])
        hist.steps = step
        if step % tg.output_every == 0 or mo.t >= tg.end * (1.0 - 1e-12):
            hist.frames.append(frame := _frame(st, mo.t, mo.z, mo.y1, mo.nodes, energy, its, res))
            yield frame
    else:
        chosen = _chosen(spec)
        if adaptive:
            hist.message = (f"{step} adaptive time steps ({scheme.describe()}; {rejected} rejected, "
                            f"dt {min(dts, default=dt):.3g} to {max(dts, default=dt):.3g} s, local error below "
                            f"{tg.tol:g}) to t = {tg.end:g} s; {dyn.K} segments, {dyn.n} unknowns per step{chosen}")
        else:
            hist.message = (f"{n_steps} time steps of {tg.end / n_steps:.6g} s ({scheme.describe()}) "
                            f"to t = {tg.end:g} s; {dyn.K} segments, {dyn.n} unknowns per step{chosen}")
    hist.times = np.array(times)
    hist.energy = {k: np.array(v) for k, v in series.items()}
    hist.time = time.perf_counter() - t_wall


def _chosen(spec: Spec) -> str:
    """What a run modelled besides the links (for its message): the mass lumping and the damping."""
    dyn = spec.dynamics
    assert dyn is not None
    damp = dyn.damping
    parts = [f"link mass at the nodes with {'Gregory' if dyn.mass_lumping == 'gregory' else 'trapezoidal'} weights"]
    rigid = [ln.id for ln in spec.links if ln.rigid]
    if rigid:
        parts.append(f"{len(rigid)} rigid bod{'y' if len(rigid) == 1 else 'ies'} ({', '.join(rigid[:6])}"
                     f"{', ...' if len(rigid) > 6 else ''})")
    if damp.mass or damp.stiffness:
        parts.append(f"Rayleigh damping (mass {damp.mass:g} 1/s, stiffness {damp.stiffness:g} s)")
    return "; " + ", ".join(parts)


def simulate(spec: Spec | dict | str) -> History:
    """Simulate a dynamic spec (see :func:`iter_simulation`) and return its whole history.

    Returns
    -------
    History
        ``status`` ``"completed"`` or ``"failed"`` (a step that did not converge, or the time limit), with
        the frames computed until then.
    """
    hist = History("completed", "")
    frames = iter_simulation(spec, hist)
    next(frames, None)  # (the set-up and the first frame)
    with small_system_threads(hist.unknowns):  # (one BLAS limit for the run: nothing else runs between frames)
        for _ in frames:
            pass
    return hist
