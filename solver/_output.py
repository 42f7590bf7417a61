"""From a converged (or failed) state to a :class:`~solver._result.Result`, in spec units.

The joints, link end forces and reactions come from the segment end states of
the solve.  The fields along the links (``samples``, ``max_abs_M``,
``max_stress``) need an integration at :data:`MIN_SAMPLES` points per link; they
are computed on first use, for all links of the result at once
(:class:`LinkFields`), so a caller that reads joints and reactions only does not
pay for them.  Serializing a result reads them.
"""

from __future__ import annotations

import math
import threading
from dataclasses import dataclass
from typing import Literal

import numpy as np

from ._lineload import end_force_change
from ._model import LinkData, Model, reissner_name
from ._post import FIELDS, sample_fields
from ._result import CheckResult, FieldSource, LinkSamples, Result
from ._shooting import FIELD_SAMPLES, Problem, sampling_problem
from ._spec import Spec
from ._stability import StabilityInfo

__all__ = ["MIN_SAMPLES", "LinkFields", "build_result"]

MIN_SAMPLES = FIELD_SAMPLES  # samples along every compliant link (at least; more when the solve used more steps)
MAX_SAMPLES = 513  # ... and at most (a grid of many segments and steps is thinned: bounded answers)


@dataclass
class _ResultStatic:
    """Per-model parts of a result that do not depend on the solution (computed once).

    ``E`` below is the flat link end quantities ``E.ravel()`` (l * 10,)."""

    kappa: np.ndarray                          # (2 l,) undeformed end angles kappa(0), kappa(1) of every link
    end_angles: np.ndarray                     # (2 l,) indices into E of the end angles
    undeformed: list[dict[str, list[float]]]   # per link, spec units
    attached: list[list[tuple[int, int]]]      # per joint: (link, end) pairs
    joint_xy: np.ndarray                       # (nj, 2) indices into E of each joint's position
    joint_angle: np.ndarray                    # (nj,) index into the (l, 2) end rotations of the joint's first end
    react_joints: list[int]                    # joints with a support or prescribed motion
    react_matrix: np.ndarray                   # (3 nr, l * 10): sum of attached end forces / moments, signed
    react_slots: np.ndarray                    # (3 nr, nslot): the load slots subtracted (Fx, Fy, M)
    start_xy: np.ndarray                       # (l, 2) scaled start joint of every link
    ell: np.ndarray                            # (l,) scaled link lengths
    link_models: list[str]                     # "rigid", else "elastica" (a Timoshenko link says so per result)
    react_end1: np.ndarray                     # (3 nr, 2 l): end-1 attachments (a line load's n(1) - n(0) joins)


def _result_static(model: Model) -> _ResultStatic:
    st = model.static.get("result")
    if st is None:
        lu = model.units.length
        joints = model.spec.joints
        kappa = np.array([ln.kappa_angle(np.array([0.0, 1.0])) for ln in model.links], dtype=float).ravel()
        end_angles = np.array([[10 * i, 10 * i + 4] for i in range(len(model.links))], dtype=int).ravel()
        und = []
        for ln in model.links:
            xy = ln.undeformed(MIN_SAMPLES) / lu
            und.append({"x": xy.real.tolist(), "y": xy.imag.tolist()})
        attached: list[list[tuple[int, int]]] = [[] for _ in joints]
        for ln in model.links:
            attached[ln.start].append((ln.index, 0))
            attached[ln.end].append((ln.index, 1))
        joint_xy = np.array([[10 * ends[0][0] + 2 + 4 * ends[0][1], 10 * ends[0][0] + 3 + 4 * ends[0][1]]
                             for ends in attached], dtype=int).reshape(-1, 2)
        joint_angle = np.array([2 * ends[0][0] + ends[0][1] for ends in attached], dtype=int)
        slot_of: dict[tuple[str, str], list[int]] = {}
        for k, sl in enumerate(model.slots):
            slot_of.setdefault((sl.joint, sl.field), []).append(k)
        react = [ji for ji, jt in enumerate(joints) if jt.ground is not None or any(
            (jt.id, f) in slot_of for f in ("dx", "dy", "rotation"))]
        R = np.zeros((3 * len(react), 10 * len(model.links)))
        R1 = np.zeros((3 * len(react), 2 * len(model.links)))
        rs = np.zeros((3 * len(react), len(model.slots)))  # the joint's own loads (they add up)
        for r, ji in enumerate(react):
            jt = joints[ji]
            # a joint carries a moment reaction when clamped, or a pin whose one link has a prescribed rotation
            clamped = jt.type == "clamped" or ((jt.id, "rotation") in slot_of and len(attached[ji]) == 1)
            for k, e in attached[ji]:
                sign = 1.0 if e == 1 else -1.0
                R[3 * r, 10 * k + 8] += sign
                R[3 * r + 1, 10 * k + 9] += sign
                if e == 1:
                    R1[3 * r, 2 * k] += 1.0
                    R1[3 * r + 1, 2 * k + 1] += 1.0
                if clamped:
                    R[3 * r + 2, 10 * k + 1 + 4 * e] += sign
            for q, f in enumerate(("Fx", "Fy", "M")):
                if f != "M" or clamped:
                    for k in slot_of.get((jt.id, f), []):
                        rs[3 * r + q, k] = 1.0
        start_xy = np.array([model.joint_pos[ln.start] for ln in model.links], dtype=float).reshape(-1, 2)
        ell = np.array([ln.ell for ln in model.links], dtype=float)
        kinds = ["rigid" if ln.rigid else "elastica" for ln in model.links]
        st = model.static["result"] = _ResultStatic(kappa, end_angles, und, attached, joint_xy, joint_angle, react,
                                                    R, rs, start_xy, ell, kinds, R1)
    return st


class LinkFields(FieldSource):
    """The fields along every link of one solution, computed on first use (all links at once).

    Holds the solution ``z`` (n,) and its end quantities ``E`` (l, 10); a result's
    :class:`~solver._result.LinkResult` objects read ``samples``, ``max_abs_M`` and
    ``max_stress`` from here."""

    def __init__(self, model: Model, prob: Problem, z: np.ndarray, E: np.ndarray) -> None:
        self._model, self._prob, self._z, self._E = model, prob, z, E
        self._values: tuple[list[LinkSamples], list[float], list[float | None]] | None = None
        self._lock = threading.Lock()

    def get(self, i: int) -> tuple[LinkSamples, float, float | None]:
        """``(samples, max_abs_M, max_stress)`` of link ``i``."""
        with self._lock:  # server threads may serialize one result at once
            if self._values is None:
                self._values = self._compute()
        s, m, st = self._values
        return s[i], m[i], st[i]

    def _compute(self) -> tuple[list[LinkSamples], list[float], list[float | None]]:
        model, prob, z, E = self._model, self._prob, self._z, self._E
        units, st = model.units, _result_static(model)
        lu = units.length
        Lr = model.L_ref
        disc = prob.disc
        smp = sampling_problem(prob, MIN_SAMPLES).samples(z).thinned(MAX_SAMPLES)
        off = smp.offsets.tolist()
        sls = [slice(off[i], off[i + 1]) for i in range(len(model.links))]
        psi_known = np.concatenate([ln.psi_known(smp.u[sls[ln.index]]) for ln in model.links]) if (  # type: ignore[misc]
            model.inverse) else smp.sigma
        strain = np.array([disc.compliance(i) for i in range(len(model.links))], dtype=float).reshape(-1, 2)
        hs, vs = smp.h, smp.v
        if E is not None and not any(ln.line is not None for ln in model.links):
            hs, vs = np.repeat(E[:, 8], np.diff(smp.offsets)), np.repeat(E[:, 9], np.diff(smp.offsets))
        arr, max_m = sample_fields(smp.u, smp.sigma, smp.m, smp.x, smp.y, smp.link_of, smp.offsets, hs, vs,
                                   np.asarray(disc.shear, dtype=float), strain, psi_known, model.inverse, st.start_xy,
                                   st.ell, Lr / lu, model.F_ref / units.force, model.M_ref / units.moment)
        cols = dict(zip(FIELDS, arr.tolist(), strict=True))
        extra = {"eta": None, "x0": None, "y0": None}
        if model.inverse:
            cols |= {"eta": smp.sigma.tolist(), "x0": (smp.x * (Lr / lu)).tolist(),
                     "y0": (smp.y * (Lr / lu)).tolist()}
            extra = {}
        M, N = arr[5], arr[6]
        samples, stresses = [], []
        for ln in model.links:
            sl = sls[ln.index]
            stress = None
            sec = ln.spec.section if ln.spec is not None else None
            if sec is not None and sec.fibre is not None:
                i_u = sec.second_moment / ln.irat(smp.u[sl])
                sig = np.abs(M[sl]) * sec.fibre / i_u
                if sec.area is not None:
                    sig = sig + np.abs(N[sl]) / sec.area
                stress = float(np.max(sig))
            given = extra | {k: col[sl] for k, col in cols.items()}
            if stress is not None:
                given["stress"] = sig.tolist()
            samples.append(LinkSamples.model_validate(given))
            stresses.append(stress)
        return samples, max_m.tolist(), stresses


def _strengths(ln: LinkData) -> dict[str, float]:
    """The section's yield and fatigue strengths of a model link (given ones only)."""
    sec = ln.spec.section if ln.spec is not None else None
    if sec is None:
        return {}
    return {k: v for k in ("yield_strength", "fatigue_strength") if (v := getattr(sec, k)) is not None}


def build_result(model: Model, prob: Problem, z: np.ndarray, converged: bool, message: str, residual: float,
                 reasons: list[str], elapsed: float, method: str, tol: float, estimate: float | None,
                 iterations: int, load_steps: int, loads: np.ndarray | None, E: np.ndarray | None = None,
                 stability: StabilityInfo | None = None) -> Result:
    """The result of the state ``z`` (n,) of ``prob`` (spec units; link fields on first use).

    ``E`` (l, 10): link end quantities to report (an extrapolated answer's), instead of the flow
    of ``z`` on ``prob``'s grid; ``stability``: the equilibrium's stability test (scaled)."""
    spec, units = model.spec, model.units
    Lr, Fr, Mr = model.L_ref, model.F_ref, model.M_ref
    lu, fu = units.length, units.force
    st = _result_static(model)
    disc = prob.disc
    if E is None:
        E = prob.end_quantities(z, prob.end_states(z))
    w = model.load_values if loads is None else loads
    hv = (E[:, 8:10] * (Fr / fu)).tolist()
    fields = LinkFields(model, prob, z, E)
    links_out = [
        {"id": ln.id, "model": "thesis-shear" if disc.shear[ln.index] > 0 else (
            reissner_name(disc.compliance(ln.index)) if any(disc.compliance(ln.index)) else st.link_models[ln.index]),
         "reason": reasons[ln.index], "h": hv[ln.index][0], "v": hv[ln.index][1], "length": ln.geom.length / lu,
         "segments": disc.segments[ln.index], "steps": disc.steps[ln.index],
         "undeformed": st.undeformed[ln.index], "source": (fields, ln.index), **_strengths(ln)}
        for ln in model.links]
    Ef = E.ravel()
    rot = Ef[st.end_angles] - st.kappa  # (2 l,) rotation of every link end
    if model.inverse:
        # joints of an inverse problem are drawn at their deformed (given) positions
        jx, jy = model.joint_pos[:, 0] * (Lr / lu), model.joint_pos[:, 1] * (Lr / lu)
        jrot = np.zeros(len(spec.joints))
    else:
        jx, jy = Ef[st.joint_xy[:, 0]] * (Lr / lu), Ef[st.joint_xy[:, 1]] * (Lr / lu)
        jrot = rot[st.joint_angle]
    rl, jxl, jyl, jrl = rot.tolist(), jx.tolist(), jy.tolist(), jrot.tolist()
    ids = [ln.id for ln in model.links]
    joints_out = [{"id": jt.id, "x": jxl[ji], "y": jyl[ji], "dx": jxl[ji] - jt.x, "dy": jyl[ji] - jt.y,
                   "rotation": jrl[ji],
                   "link_rotations": {} if model.inverse else {ids[k]: rl[2 * k + e] for k, e in st.attached[ji]}}
                  for ji, jt in enumerate(spec.joints)]
    reactions = []
    if st.react_joints:
        Rv = st.react_matrix @ Ef - st.react_slots @ w
        if any(ln.line is not None for ln in model.links):
            Rv = Rv + st.react_end1 @ end_force_change(model, z, E).ravel()
        R = Rv.tolist()
        ff, mf = Fr / fu, Mr / units.moment
        reactions = [{"joint": spec.joints[ji].id, "Fx": R[3 * r] * ff, "Fy": R[3 * r + 1] * ff,
                      "M": R[3 * r + 2] * mf} for r, ji in enumerate(st.react_joints)]
    unknown = {}
    nl = len(model.links)
    for k, ex in enumerate(model.extras):
        if ex.kind in ("Fx", "Fy"):
            unknown[ex.label] = float(z[6 * nl + k]) * Fr / fu
        elif ex.kind == "M":
            unknown[ex.label] = float(z[6 * nl + k]) * Mr / units.moment
    status: Literal["converged", "failed"] = "converged" if converged else "failed"
    if converged and estimate is not None and math.isinf(estimate):
        status, estimate = "failed", None  # (the solver's marker of a step-doubling check that failed)
        message = ("no error estimate: the step-doubling check failed (a singular Jacobian or a non-finite flow "
                   "on the finer grid), so the answer's accuracy is unknown. " + message.removeprefix("converged")
                   .lstrip("; "))
    elif converged and estimate is not None and estimate > tol:
        # "converged" means within tol: the equilibrium equations are met, but not to the accuracy asked
        status = "failed"
        message = (f"the error estimate {estimate:.2g} exceeds tol {tol:.0e}: the equations were solved on a grid "
                   "too coarse for tol (the steps reached their cap; leave solver.steps out, or loosen tol). "
                   + message.removeprefix("converged").lstrip("; "))
    stab = None
    if stability is not None and converged:
        # (9 digits: the discretized test resolves ~1e-5 relative, and BLAS kernels differ in the last
        # bits between threads with differently aligned arrays)
        low = float(f"{stability.lowest * Fr / fu:.9g}") if math.isfinite(stability.lowest) else None
        stab = {"stable": stability.stable, "negative_modes": stability.negative_modes, "lowest_eigenvalue": low,
                "critical": stability.critical}
    result = Result.model_validate(
        {"name": spec.name, "status": status, "message": message, "residual": residual, "iterations": iterations,
         "time": elapsed, "method": method, "analysis": spec.analysis, "tol": tol, "error_estimate": estimate,
         "load_steps": load_steps, "stability": stab, "units": {"length": spec.units.length, "force": spec.units.force},
         "joints": joints_out, "links": links_out, "reactions": reactions, "unknown_loads": unknown,
         "warnings": list(model.warnings), "checks": []})
    if spec.checks:
        result.checks = _evaluate_checks(spec, result)
    result._answer = (z, E)  # (the scaled state behind the numbers: batches read their columns from it)
    return result


def _evaluate_checks(spec: Spec, result: Result) -> list[CheckResult]:
    out = []
    reactions = {r.joint: r for r in result.reactions}
    for key, bound in spec.checks.items():
        ident, qty = key.split(".", 1)
        value = math.nan
        try:
            j = result.joint(ident)
            if qty in ("Rx", "Ry", "M"):
                rr = reactions.get(ident)
                value = 0.0 if rr is None else {"Rx": rr.Fx, "Ry": rr.Fy, "M": rr.M}[qty]
            else:
                value = getattr(j, qty)
        except KeyError:
            ln = result.link(ident)
            value = {"h": ln.h, "v": ln.v, "max_M": ln.max_abs_M,
                     "max_stress": ln.max_stress if ln.max_stress is not None else math.nan}[qty]
        ok = result.converged and math.isfinite(value) and (bound.min is None or value >= bound.min) and (
            bound.max is None or value <= bound.max)
        out.append(CheckResult.model_construct(key=key, value=value, min=bound.min, max=bound.max, ok=ok))
    return out
