"""Result quantities by name (the objective and constraints of a design), read from a
:class:`~solver._result.Result` in spec units.

Names: ``joint.<id>.{x,y,dx,dy,rotation}``, ``reaction.<id>.{Fx,Fy,M}``, ``unknown.<label>``,
``link.<id>.{h,v,M0,M1,length,max_stress,max_abs_M,bending_energy}``, ``strain_energy`` (the
bending energy of all links) and ``stability.lowest`` (the reduced Hessian's lowest eigenvalue:
the stability margin, force units).
"""

from __future__ import annotations

import math

import numpy as np

from .._model import Model
from .._result import Result
from .._spec import SpecError

__all__ = ["check_quantity", "quantity", "bending_energy", "needs_stability"]


def needs_stability(name: str) -> bool:
    return name == "stability.lowest"


def check_quantity(model: Model, name: str, where: str) -> None:
    """Raise a :class:`SpecError` at ``where`` when ``name`` does not name a quantity of this mechanism."""
    kind, _, rest = name.partition(".")
    ident, _, qty = rest.rpartition(".")
    joints = {j.id: j for j in model.spec.joints}
    links = {ln.id: ln for ln in model.links}
    if kind in ("joint", "reaction") and ident not in joints:
        raise SpecError([(where, f"{name}: no joint {ident!r} (joints: {', '.join(joints)})")])
    if kind == "reaction":
        jt = joints[ident]
        fields = {sl.field for sl in model.slots if sl.joint == ident}
        if jt.ground is None and not fields & {"dx", "dy", "rotation"}:
            raise SpecError([(where, f"{name}: joint {ident} has no support or prescribed motion, so no reaction "
                              "(the force that holds a prescribed displacement is the reaction of that joint)")])
    if kind == "link":
        if ident not in links:
            raise SpecError([(where, f"{name}: no link {ident!r} (links: {', '.join(links)})")])
        ln = links[ident]
        sec = ln.spec.section if ln.spec is not None else None
        if qty == "max_stress" and (sec is None or sec.fibre is None):
            raise SpecError([(where, f"{name}: link {ident} has no section with a fibre distance (h or c), so no "
                              "stress")])
        if qty == "bending_energy" and ln.rigid:
            raise SpecError([(where, f"{name}: link {ident} is rigid (no strain energy)")])
    if kind == "unknown":
        labels = {ex.label for ex in model.extras if ex.kind in ("Fx", "Fy", "M")}
        if rest not in labels:
            raise SpecError([(where, f"{name}: no unknown load {rest!r} (unknown loads: "
                              f"{', '.join(sorted(labels)) or 'none'})")])
    if kind == "stability" and (model.inverse or not model.spec.solver.stability):
        raise SpecError([(where, f"{name}: the stability margin needs a forward analysis with solver.stability on")])


def bending_energy(model: Model, result: Result, ident: str) -> float:
    """``int M^2 / (2 EI(s)) ds`` of link ``ident`` (spec units: force * length), Simpson's rule on the link
    fields' samples."""
    from scipy.integrate import simpson

    ln = next(x for x in model.links if x.id == ident)
    smp = result.link(ident).samples
    u = np.asarray(smp.u, dtype=float)
    M = np.asarray(smp.M, dtype=float) * model.units.moment               # N m
    EI = ln.ei * model.EI_ref / ln.irat(u)                                 # N m^2 along the link
    energy = float(simpson(M**2 / (2.0 * EI), x=u)) * ln.geom.length      # J
    return energy / (model.units.force * model.units.length)


def quantity(model: Model, result: Result, name: str) -> float:
    """The value of ``name`` (checked by :func:`check_quantity`) in ``result``."""
    if name == "strain_energy":
        return sum(bending_energy(model, result, ln.id) for ln in model.links if not ln.rigid)
    if name == "stability.lowest":
        st = result.stability
        return math.nan if st is None or st.lowest_eigenvalue is None else float(st.lowest_eigenvalue)
    kind, _, rest = name.partition(".")
    if kind == "unknown":
        return float(result.unknown_loads[rest])
    ident, _, qty = rest.rpartition(".")
    if kind == "joint":
        return float(getattr(result.joint(ident), qty))
    if kind == "reaction":
        rc = next((r for r in result.reactions if r.joint == ident), None)
        return 0.0 if rc is None else float(getattr(rc, qty))
    lk = result.link(ident)
    if qty in ("h", "v", "length"):
        return float(getattr(lk, qty))
    if qty in ("M0", "M1"):
        M = lk.samples.M
        return float(M[0] if qty == "M0" else M[-1])
    if qty == "max_abs_M":
        return float(lk.max_abs_M)
    if qty == "max_stress":
        return math.nan if lk.max_stress is None else float(lk.max_stress)
    return bending_energy(model, result, ident)
