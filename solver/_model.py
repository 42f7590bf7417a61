"""From spec to the global coordinate model (GCM): link data and constraint tables.

Unknowns (thesis Table 5.2), per link ``i``::

    sigma_i(0), m_i(0), x_i(0), y_i(0), h_i, v_i

where ``sigma`` is the state angle (``psi`` forward, ``eta`` inverse) and
``m = EI/L (psi' - eta')`` is the bending moment, an affine stand-in for the
thesis' ``psi'(0)``.  Extra unknowns are the reactions of prescribed
displacements and rotations, and (inverse) the unknown external loads.

Equations (thesis Eqs. 5.2-5.3, Table 5.1): per floating joint of ``w`` links
``2w`` force/displacement rows and ``w`` moment/angle rows; per grounded
joint ``3w``.  Every row is *linear* in the link end quantities

    E_i = (sigma_i(0), m_i(0), x_i(0), y_i(0), sigma_i(1), m_i(1), x_i(1), y_i(1), h_i, v_i)

and in the extras, so the whole table is stored as matrices::

    B_E @ E + B_X @ X - c - lam * B_L @ w = 0

with ``w`` the load values (scaled) and ``lam`` the load factor.
All numbers inside the model are scaled: lengths by ``L_ref``, forces by
``F_ref = EI_ref / L_ref^2`` and moments by ``EI_ref / L_ref``.
"""

from __future__ import annotations

import math
from collections.abc import Callable
from dataclasses import dataclass, field

import numpy as np
from numpy.polynomial import polynomial as P
from scipy.sparse import csr_matrix

from ._lineload import LineLoadData, line_load_data
from ._matching import maximum_bipartite_matching
from ._shapes import LinkGeometry, build_geometry, taper_law
from ._spec import Link, Poly, Spec, SpecError, load_spec
from ._units import FORCE_UNITS, LENGTH_UNITS, UnitSystem

__all__ = ["Model", "LinkData", "Row", "build_model", "E_NAMES"]

E_NAMES = ("sigma0", "m0", "x0", "y0", "sigma1", "m1", "x1", "y1", "h", "v")
N_E = len(E_NAMES)
UNKNOWN_NAMES = ("sigma0", "m0", "x0", "y0", "h", "v")

ArrayFn = Callable[[np.ndarray], np.ndarray]


@dataclass
class LinkData:
    """One link of the model (scaled units unless noted).

    Attributes
    ----------
    ell : float
        Length / L_ref.
    ei : float
        EI(0) / EI_ref (``inf`` for rigid links).
    shear : float
        kappa G A / F_ref when the thesis' shear model (Eq. 5.1d) runs, else 0.
    axial_available : float
        EA / F_ref (0: not known).
    strain : (float, float)
        Compliances ``(1/EA, 1/(kappa G A))`` (scaled) of the Simo-Reissner model when it runs, else zeros.
    model, reason : str
        Which link model runs and why.
    """

    index: int
    id: str
    start: int
    end: int
    rigid: bool
    geom: LinkGeometry
    taper: ArrayFn | None
    ell: float
    ei: float
    shear_available: float
    shear: float = 0.0
    axial_available: float = 0.0
    strain: tuple[float, float] = (0.0, 0.0)
    model: str = "elastica"
    reason: str = ""
    psi_known: ArrayFn | None = None
    dpsi_known: ArrayFn | None = None
    chord: complex = 0j
    spec: Link | None = None
    line: LineLoadData | None = None  # distributed load (dead, self-weight, follower pressure)
    q_extra: int = -1                 # its load factor q among the extras (-1: none)
    _undeformed: dict[int, np.ndarray] = field(default_factory=dict, repr=False)

    def kappa_angle(self, u: np.ndarray) -> np.ndarray:
        """Known angle at ``u``: ``eta`` forward, ``psi`` inverse (radians)."""
        if self.psi_known is not None:
            return self.psi_known(np.asarray(u, dtype=float))
        return self.geom.eta(u)

    def undeformed(self, points: int) -> np.ndarray:
        """Undeformed centre line ``x + i y`` (SI) at ``points`` equally spaced u, cached."""
        cached = self._undeformed.get(points)
        if cached is None:
            cached = self.geom.positions(np.linspace(0.0, 1.0, points))
            cached[0] = self.geom.start
            self._undeformed[points] = cached
        return cached

    def irat(self, u: np.ndarray) -> np.ndarray:
        """``I(0) / I(u)``."""
        if self.taper is None:
            return np.ones_like(np.asarray(u, dtype=float))
        return 1.0 / self.taper(np.asarray(u, dtype=float))


@dataclass
class Row:
    """One constraint equation, in the thesis' notation."""

    label: str
    joint: str
    kind: str
    terms: list[tuple[float, int]]
    xterms: list[tuple[float, int]] = field(default_factory=list)
    const: float = 0.0
    lterms: list[tuple[float, int]] = field(default_factory=list)


@dataclass
class Extra:
    """An extra unknown: a reaction of a prescribed motion or an unknown load."""

    label: str
    joint: str
    kind: str  # "Rx", "Ry", "Rt", "Mr", "Fx", "Fy", "M"; "q" (line load factor), "fx", "fy" (follower force)


@dataclass
class LoadSlot:
    """One scalar load value (scaled) that a sweep can change."""

    joint: str
    field: str
    load_index: int
    scale: float  # scaled value = spec value * scale


@dataclass
class Model:
    """The GCM of a spec: link data, unknowns and constraint matrices."""

    spec: Spec
    units: UnitSystem
    L_ref: float
    EI_ref: float
    links: list[LinkData]
    joint_pos: np.ndarray  # (nj, 2) scaled
    rows: list[Row]
    extras: list[Extra]
    slots: list[LoadSlot]
    load_values: np.ndarray  # (nslot,) scaled
    BE: csr_matrix  # (nr, 10 l): the link end quantities' coefficients (sparse: a few per row)
    BX: csr_matrix  # (nr, extras)
    c: np.ndarray
    BL: csr_matrix  # (nr, slots)
    inverse: bool
    warnings: list[str]
    end_force_terms: list[tuple[int, int, float, float]] = field(default_factory=list)
    """``(row, link, cx, cy)``: force rows that hold a link's end-1 force ``n(1)``; the tables have ``(h, v) =
    n(0)`` there, and line loads add ``cx dh + cy dv`` with ``(dh, dv) = n(1) - n(0)`` (see :mod:`solver._lineload`)."""
    follower_terms: list[tuple[int, float, float, int, int, int, int, float]] = field(default_factory=list)
    """``(row, cx, cy, fx, fy, link, end, phi0)``: force rows of a follower force (extras ``fx, fy`` held at the
    load by their rows) turned by the section angle of ``link`` at ``end`` less ``phi0``:
    ``- (cx, cy) . R(phi) (fx, fy)`` joins the row."""
    problems: dict = field(default_factory=dict)  # shooting problems by discretization (cache)
    static: dict = field(default_factory=dict)    # per-model derived data computed once (cache)

    @property
    def conservative(self) -> bool:
        """False when a load turns with the structure (follower forces or pressure): no potential energy."""
        return not self.follower_terms and not any(ln.line is not None and ln.line.pressure for ln in self.links)

    @property
    def F_ref(self) -> float:
        return self.EI_ref / self.L_ref**2

    @property
    def M_ref(self) -> float:
        return self.EI_ref / self.L_ref

    @property
    def n_unknowns(self) -> int:
        return 6 * len(self.links) + len(self.extras)

    def unknown_labels(self) -> list[str]:
        out = []
        for ln in self.links:
            n = ln.index + 1
            ang = "eta" if self.inverse else "psi"
            mom = f"M{n}(0)" if ln.rigid else f"{ang}'{n}(0)"
            out += [f"{ang}{n}(0)", mom, f"x{n}(0)", f"y{n}(0)", f"h{n}", f"v{n}"]
        return out + [e.label for e in self.extras]

    def slot_index(self, joint: str, fieldname: str, load_index: int | None = None) -> int:
        """The load slot of ``fieldname`` at ``joint`` (of load entry ``load_index`` when given; else the first)."""
        for k, s in enumerate(self.slots):
            if s.joint == joint and s.field == fieldname and load_index in (None, s.load_index):
                return k
        raise KeyError(f"no load {fieldname} at joint {joint}")

    def structural_dependencies(self) -> list[list[int]]:
        """For every E quantity of every link, the thesis-level unknowns it depends on."""
        deps: list[list[int]] = []
        for ln in self.links:
            b = 6 * ln.index
            s0, m0, x0, y0, h, v = (b + k for k in range(6))
            if ln.rigid:
                ends = [[s0], [m0, s0, h, v], [x0, s0], [y0, s0]]
            elif self.inverse:
                ends = [[s0, m0, h, v], [m0, h, v], [x0, s0, m0, h, v], [y0, s0, m0, h, v]]
            else:
                ends = [[s0, m0, h, v], [s0, m0, h, v], [x0, s0, m0, h, v], [y0, s0, m0, h, v]]
            deps += [[s0], [m0], [x0], [y0], *ends, [h], [v]]
        return deps


def _scales(spec: Spec, units: UnitSystem) -> tuple[float, float]:
    lengths = []
    eis = []
    pos = {j.id: complex(j.x, j.y) * units.length for j in spec.joints}
    for link in spec.links:
        lengths.append(link.length * units.length if link.length else abs(pos[link.end] - pos[link.start]))
        ei = link.flexural_rigidity()
        if ei is not None and not link.rigid:
            eis.append(ei * (units.rigidity if link.EI is not None else units.stress * units.length**4))
    L_ref = float(np.median(lengths))
    EI_ref = float(np.exp(np.mean(np.log(eis)))) if eis else 1.0
    return L_ref, EI_ref


SCALE_RANGE = (1e-100, 1e100)  # the reference length (m), rigidity (N m^2) and force (N) of a mechanism
RELATIVE_RANGE = 1e8           # a link's length and EI within this factor of the mechanism's reference values
LOAD_RANGE = 1e6               # |load| / (EI/L^2, EI/L, L) at most (a load index P L^2 / EI of 1e6 wraps a link)


def _check_reference_scales(spec: Spec, units: UnitSystem, L_ref: float, EI_ref: float) -> None:
    """Reject a mechanism whose reference length or rigidity (or force EI / L^2) is outside :data:`SCALE_RANGE`,
    before anything overflows."""
    lo, hi = SCALE_RANGE
    if not lo <= L_ref <= hi:
        raise SpecError([("joints", f"the links' median length is {L_ref:.3g} m, outside {lo:g}..{hi:g} m: check the "
                          "joint coordinates and the length unit")])
    if not lo <= EI_ref <= hi:
        raise SpecError([("links", f"the links' typical EI is {EI_ref:.3g} N m^2, outside {lo:g}..{hi:g}: check EI, "
                          "the section and the units")])
    force = EI_ref / L_ref**2
    if not lo <= force <= hi:
        raise SpecError([("links", f"the bending force scale EI / L^2 = {force:.3g} N is outside {lo:g}..{hi:g}: "
                          "check EI, the lengths and the units")])


def _check_link_ranges(spec: Spec, links: list[LinkData], units: UnitSystem, L_ref: float) -> None:
    """Links far shorter or longer, or far stiffer or softer, than the mechanism's reference cannot be resolved
    in double precision: name them (a far stiffer link can be ``rigid``)."""
    problems = []
    for ln in links:
        if not (1 / RELATIVE_RANGE <= ln.ell <= RELATIVE_RANGE):
            problems.append((f"links[{ln.index}]", f"link {ln.id} is {ln.ell * L_ref / units.length:.3g} "
                             f"{spec.units.length} long, {ln.ell:.3g} times the links' median length (at most "
                             f"{RELATIVE_RANGE:g} apart): move its joints, or merge it with a neighbour"))
        elif not ln.rigid and not (1 / RELATIVE_RANGE <= ln.ei <= RELATIVE_RANGE):
            problems.append((f"links[{ln.index}].EI", f"link {ln.id}'s EI is {ln.ei:.3g} times the links' typical "
                             f"EI (at most {RELATIVE_RANGE:g} apart): check it, or mark a far stiffer link "
                             "\"rigid\": true"))
    extent = max(float(np.max(np.abs([[j.x, j.y] for j in spec.joints]))) * units.length / L_ref, 0.0)
    if extent > RELATIVE_RANGE:
        problems.append(("joints", f"the joints reach {extent:.3g} times the links' median length from the origin: "
                         "move the mechanism near the origin"))
    if problems:
        raise SpecError(problems)


def check_load_values(links: list[LinkData], slots: list[LoadSlot], values: np.ndarray | list[float]) -> None:
    """Loads beyond :data:`LOAD_RANGE` times the bending scales (a load index P L^2 / EI of 1e12) are named
    (``values`` scaled, one per slot: a new model's, or new load values on a cached one)."""
    problems = []
    for ln in links:
        if ln.line is not None and not (math.isfinite(ln.line.total) and ln.line.total <= LOAD_RANGE):
            problems.append((f"links[{ln.index}].line_load", f"the line load of link {ln.id} ({ln.line.what}) adds "
                             f"up to {ln.line.total:.3g} times the bending force scale EI/L^2 (at most "
                             f"{LOAD_RANGE:g}): check the values, rho, gravity and the units"))
    for sl, value in zip(slots, values, strict=True):
        if not (math.isfinite(value) and abs(value) <= LOAD_RANGE):
            where = f"loads[{sl.load_index}].{sl.field}" if sl.load_index >= 0 else f"links ({sl.joint}).line_load"
            problems.append((where, f"{sl.field} is {abs(value):.3g} times the mechanism's bending scale (EI/L^2 for "
                             f"forces, EI/L for moments, L for motions; at most {LOAD_RANGE:g}): check the value and "
                             "the units"))
    if problems:
        raise SpecError(problems)


def _link_data(spec: Spec, k: int, link: Link, units: UnitSystem, L_ref: float, EI_ref: float,
               jidx: dict[str, int]) -> LinkData:
    path = f"links[{k}]"
    a, b = spec.joints[jidx[link.start]], spec.joints[jidx[link.end]]
    start = complex(a.x, a.y) * units.length
    end = complex(b.x, b.y) * units.length
    lk = link.model_copy(update={"length": link.length * units.length}) if link.length else link
    if link.deformed is not None:
        # inverse: the given (deformed) shape must close; the initial shape is the unknown
        coeffs = [link.deformed.psi] if link.deformed.type == "constant" else link.deformed.coeffs
        lk = lk.model_copy(update={"shape": Poly(type="poly", coeffs=coeffs), "eta_frame": "global"})
    geom = build_geometry(lk, start, end, spec.solver.closure_tol, path, adjust=link.deformed is None)
    taper = taper_law(link, path)
    ei_si = None
    shear_si = axial_si = 0.0
    if link.EI is not None:
        ei_si = link.EI * units.rigidity
    elif link.section is not None:
        sec = link.section
        ei_si = sec.modulus * units.stress * sec.second_moment * units.length**4
    if link.section is not None:
        sec = link.section
        area, g = sec.area, sec.shear_modulus
        if area is not None and g is not None:
            shear_si = sec.shear_factor * g * units.stress * area * units.length**2
        if area is not None:
            axial_si = sec.modulus * units.stress * area * units.length**2
    if link.EA is not None:
        axial_si = link.EA * units.force
    if link.GA is not None:
        shear_si = link.GA * units.force
    F_ref = EI_ref / L_ref**2
    data = LinkData(
        index=k, id=link.id, start=jidx[link.start], end=jidx[link.end], rigid=link.rigid, geom=geom,
        taper=taper, ell=geom.length / L_ref, ei=(ei_si / EI_ref) if ei_si else np.inf,
        shear_available=shear_si / F_ref, axial_available=axial_si / F_ref, spec=link,
    )
    data.chord = (end - start) / L_ref
    if link.deformed is not None:
        d = link.deformed
        if d.type == "constant":
            psi = float(d.psi)
            data.psi_known = lambda u: np.full_like(np.asarray(u, dtype=float), psi)
            data.dpsi_known = lambda u: np.zeros_like(np.asarray(u, dtype=float))
        else:
            c = np.asarray(d.coeffs, dtype=float)
            dc = P.polyder(c) if len(c) > 1 else np.zeros(1)
            data.psi_known = lambda u: P.polyval(np.asarray(u, dtype=float), c)
            data.dpsi_known = lambda u: P.polyval(np.asarray(u, dtype=float), dc)
    return data


class _TableBuilder:
    """Collects rows and extras joint by joint (thesis Eqs. 5.2-5.3)."""

    def __init__(self, model_links: list[LinkData], inverse: bool, lnum: Callable[[int], str]):
        self.links = model_links
        self.inverse = inverse
        self.rows: list[Row] = []
        self.extras: list[Extra] = []
        self.slots: list[LoadSlot] = []
        self.values: list[float] = []
        self.end_force: list[tuple[int, int, float, float]] = []
        self.follower: list[tuple[int, float, float, int, int, int, int, float]] = []
        self.lnum = lnum

    def slot(self, joint: str, fieldname: str, load_index: int, value: float, scale: float) -> int:
        self.slots.append(LoadSlot(joint, fieldname, load_index, scale))
        self.values.append(value * scale)
        return len(self.slots) - 1

    def extra(self, label: str, joint: str, kind: str) -> int:
        self.extras.append(Extra(label, joint, kind))
        return len(self.extras) - 1

    @staticmethod
    def q(link: int, end: int, name: str) -> int:
        base = {"sigma": 0, "m": 1, "x": 2, "y": 3}
        if name in ("h", "v"):
            return N_E * link + (8 if name == "h" else 9)
        return N_E * link + 4 * end + base[name]

    def name(self, link: int, end: int, qty: str) -> str:
        n = self.lnum(link)
        if qty in ("h", "v"):
            return f"{qty}{n}"
        if qty == "sigma":
            return f"{'eta' if self.inverse else 'psi'}{n}({end})"
        if qty == "m":
            return f"M{n}({end})"
        return f"{qty}{n}({end})"

    def add(self, joint: str, kind: str, terms: list[tuple[float, int, str]], rhs: str = "0",
            xterms: tuple[tuple[float, int], ...] | list[tuple[float, int]] = (), const: float = 0.0,
            lterms: tuple[tuple[float, int], ...] | list[tuple[float, int]] = ()) -> None:
        text = ""
        for coef, _, nm in terms:
            sign = "-" if coef < 0 else "+"
            mag = abs(coef)
            piece = nm if abs(mag - 1.0) < 1e-15 else f"{mag:.6g}*{nm}"
            text += (f" {sign} " if text else ("-" if sign == "-" else "")) + piece
        self.rows.append(
            Row(f"{text} = {rhs}", joint, kind, [(c, i) for c, i, _ in terms], list(xterms), const, list(lterms))
        )


def _joint_rows(tb: _TableBuilder, spec: Spec, ji: int, ends: list[tuple[int, int]], pos: np.ndarray,
                units: UnitSystem, F_ref: float, M_ref: float, L_ref: float) -> None:
    """Append the 3w rows of joint ``ji`` whose link ends are ``ends = [(link, 0|1), ...]``."""
    joint = spec.joints[ji]
    jid = joint.id
    q, nm = tb.q, tb.name
    force_scale = units.force / F_ref
    moment_scale = units.moment / M_ref
    length_scale = units.length / L_ref
    loads = [(k, ld) for k, ld in enumerate(spec.loads) if ld.joint == jid]

    def load_field(fieldname: str) -> tuple[int, float] | None:
        """The (only) load entry prescribing a motion ``fieldname`` (the spec rejects two)."""
        found = load_fields(fieldname)
        return found[0] if found else None

    def load_fields(fieldname: str, dead: bool = False) -> list[tuple[int, float]]:
        """Every load entry giving ``fieldname`` at this joint (``dead``: not a follower force): forces and
        moments add up."""
        return [(k, getattr(ld, fieldname)) for k, ld in loads
                if getattr(ld, fieldname) is not None and not (dead and ld.follower)]

    def unknown_field(fieldname: str) -> bool:
        return any(ld.unknown and fieldname in ld.unknown for _, ld in loads)

    delta = [(li, e, 1.0 if e == 1 else -1.0) for li, e in ends]
    first_l, first_e = ends[0]
    ground = joint.ground
    w = len(ends)
    # --- force / displacement (2w rows) ---
    compat = []
    for (la, ea), (lb, eb) in zip(ends[:-1], ends[1:], strict=True):
        for comp in ("x", "y"):
            compat.append([(1.0, q(la, ea, comp), nm(la, ea, comp)), (-1.0, q(lb, eb, comp), nm(lb, eb, comp))])
    if ground == "fixed":
        for li, e in ends:
            for comp, p0 in (("x", pos[ji, 0]), ("y", pos[ji, 1])):
                d = load_field("d" + comp)
                lterms: list[tuple[float, int]] = []
                if d is not None:
                    lterms = [(1.0, tb.slot(jid, "d" + comp, d[0], d[1], length_scale))]
                rhs = f"{p0 * L_ref / units.length:.6g}" + (f" + d{comp}({jid})" if d else "")
                tb.add(jid, "position", [(1.0, q(li, e, comp), nm(li, e, comp))], rhs, const=p0, lterms=lterms)
    else:
        if ground is None:
            directions = [("x", np.array([1.0, 0.0])), ("y", np.array([0.0, 1.0]))]
            held = []
        else:
            dvec = np.asarray(ground.slider, dtype=float)
            dvec = dvec / np.linalg.norm(dvec)
            nvec = np.array([-dvec[1], dvec[0]])
            directions = [("t", dvec)]
            held = [nvec]
        for nvec in held:
            terms = [(nvec[0], q(first_l, first_e, "x"), nm(first_l, first_e, "x")),
                     (nvec[1], q(first_l, first_e, "y"), nm(first_l, first_e, "y"))]
            terms = [t for t in terms if t[0] != 0.0]
            tb.add(jid, "position", terms, f"{float(nvec @ pos[ji]) * L_ref / units.length:.6g} (slider)",
                   const=float(nvec @ pos[ji]))
        followers = [(k, ld) for k, ld in loads if ld.follower]
        fl_extras = []
        for k, ld in followers:
            pair = []
            for cc in ("x", "y"):
                ex = tb.extra(f"F{cc}f({jid})", jid, "f" + cc)
                val = getattr(ld, "F" + cc)
                lt = [(1.0, tb.slot(jid, "F" + cc, k, val, force_scale))] if val is not None else []
                tb.add(jid, "follower", [], f"F{cc}({jid}) (follower, undeformed direction)",
                       xterms=[(1.0, ex)], lterms=lt)
                pair.append(ex)
            fl_extras.append(pair)
        angle0 = float(tb.links[first_l].kappa_angle(np.array([float(first_e)]))[0])
        for comp, dvec in directions:
            terms = []
            for li, _, dl in delta:
                for cc, qty in ((dvec[0], "h"), (dvec[1], "v")):
                    if cc != 0.0:
                        terms.append((dl * cc, q(li, 0, qty), nm(li, 0, qty)))
            xterms: list[tuple[float, int]] = []
            lterms = []
            rhs_parts = []
            comps = ("x", "y") if comp == "t" else (comp,)
            disp: list[tuple[str, tuple[int, float]]] = []
            for cc in comps:
                found = load_field("d" + cc)
                if found is not None:
                    disp.append((cc, found))
            if disp:
                rk = "R" + comp
                ex = tb.extra(f"{rk}({jid})", jid, rk)
                xterms.append((-1.0, ex))
                rhs_parts.append(f"{rk}({jid})")
                pterms: list[tuple[float, int, str]] = []
                plterms: list[tuple[float, int]] = []
                for cc in ("x", "y"):
                    coef = dvec[0] if cc == "x" else dvec[1]
                    if coef != 0.0:
                        pterms.append((coef, q(first_l, first_e, cc), nm(first_l, first_e, cc)))
                for cc, d in disp:
                    coef = dvec[0] if cc == "x" else dvec[1]
                    plterms.append((coef, tb.slot(jid, "d" + cc, d[0], d[1], length_scale)))
                tb.add(jid, "displacement", pterms,
                       f"{float(dvec @ pos[ji]) * L_ref / units.length:.6g} + d{comp}({jid})",
                       const=float(dvec @ pos[ji]), lterms=plterms)
            if fl_extras:
                rhs_parts.append(f"R F({jid}) (follower)")
            for cc in comps:
                coef = dvec[0] if cc == "x" else dvec[1]
                for fl in load_fields("F" + cc, dead=True):
                    slot = tb.slot(jid, "F" + cc, fl[0], fl[1], force_scale)
                    if coef != 0.0:
                        lterms.append((coef, slot))
                        rhs_parts.append(f"F{cc}({jid})")
                    # (across a slider the force goes straight into its reaction: a slot, in no row)
                if tb.inverse and unknown_field("F" + cc) and coef != 0.0:
                    ex = tb.extra(f"F{cc}({jid})", jid, "F" + cc)
                    xterms.append((-coef, ex))
                    rhs_parts.append(f"F{cc}({jid})")
            tb.add(jid, "force", terms, " + ".join(rhs_parts) or "0", xterms=xterms, lterms=lterms)
            row_index = len(tb.rows) - 1
            for li, e, dl in delta:
                if e == 1:
                    tb.end_force.append((row_index, li, dl * float(dvec[0]), dl * float(dvec[1])))
            for fx, fy in fl_extras:
                tb.follower.append((row_index, float(dvec[0]), float(dvec[1]), fx, fy, first_l, first_e, angle0))
        for terms in compat:
            tb.add(jid, "compatibility", terms)
    # --- moment / angle (w rows) ---
    rot = load_field("rotation")
    clamped = joint.type == "clamped" or (rot is not None and w == 1)
    if not clamped:
        moments = load_fields("M")
        if moments and w == 1:
            # a pin with one link end (a crank on its bearing): the moment acts on that end
            (li, e, dl), = delta
            tb.add(jid, "moment", [(dl, q(li, e, "m"), nm(li, e, "m"))], " + ".join(f"M({jid})" for _ in moments),
                   lterms=[(1.0, tb.slot(jid, "M", ml[0], ml[1], moment_scale)) for ml in moments])
            return
        for li, e in ends:
            tb.add(jid, "moment", [(1.0, q(li, e, "m"), nm(li, e, "m"))])
        return
    known = tb.links[first_l].kappa_angle(np.array([float(first_e)]))[0]
    kap = "psi" if tb.inverse else "eta"
    if ground is not None:
        for li, e in ends:
            k0 = tb.links[li].kappa_angle(np.array([float(e)]))[0]
            lterms = [(1.0, tb.slot(jid, "rotation", rot[0], rot[1], 1.0))] if rot else []
            tb.add(jid, "angle", [(1.0, q(li, e, "sigma"), nm(li, e, "sigma"))],
                   f"{k0:.6g} [{kap}{tb.lnum(li)}({e})]" + (f" + rotation({jid})" if rot else ""), const=float(k0),
                   lterms=lterms)
        for mload in load_fields("M"):  # a moment on a clamped support goes into its reaction: a slot, in no row
            tb.slot(jid, "M", mload[0], mload[1], moment_scale)
        return
    for (la, ea), (lb, eb) in zip(ends[:-1], ends[1:], strict=True):
        ka = tb.links[la].kappa_angle(np.array([float(ea)]))[0]
        kb = tb.links[lb].kappa_angle(np.array([float(eb)]))[0]
        tb.add(jid, "angle", [(1.0, q(la, ea, "sigma"), nm(la, ea, "sigma")),
                              (-1.0, q(lb, eb, "sigma"), nm(lb, eb, "sigma"))],
               f"{ka - kb:.6g} [{kap}{tb.lnum(la)}({ea}) - {kap}{tb.lnum(lb)}({eb})]", const=float(ka - kb))
    terms = [(dl, q(li, e, "m"), nm(li, e, "m")) for li, e, dl in delta]
    xterms = []
    mterms: list[tuple[float, int]] = []
    rhs_parts = []
    for mload in load_fields("M"):
        mterms.append((1.0, tb.slot(jid, "M", mload[0], mload[1], moment_scale)))
        rhs_parts.append(f"M({jid})")
    if tb.inverse and unknown_field("M"):
        xterms.append((-1.0, tb.extra(f"M({jid})", jid, "M")))
        rhs_parts.append(f"M({jid})")
    if rot is not None:
        ex = tb.extra(f"Mr({jid})", jid, "Mr")
        xterms.append((-1.0, ex))
        rhs_parts.append(f"Mr({jid})")
        tb.add(jid, "rotation", [(1.0, q(first_l, first_e, "sigma"), nm(first_l, first_e, "sigma"))],
               f"{known:.6g} [{kap}{tb.lnum(first_l)}({first_e})] + rotation({jid})", const=float(known),
               lterms=[(1.0, tb.slot(jid, "rotation", rot[0], rot[1], 1.0))])
    tb.add(jid, "moment", terms, " + ".join(rhs_parts) or "0", xterms=xterms, lterms=mterms)


def _line_load_rows(tb: _TableBuilder, spec: Spec, links: list[LinkData], units: UnitSystem, L_ref: float,
                    F_ref: float, warnings: list[str]) -> None:
    """Each link with a distributed load gets its load factor ``q`` as an extra unknown, held at ``q = lam``
    by its own row (slot ``line_load`` of value 1 at the link), see :mod:`solver._lineload`."""
    for ln in links:
        assert ln.spec is not None
        ln.line = line_load_data(spec, ln.spec, units, ln.ell, L_ref, F_ref)
        if ln.line is None:
            if spec.gravity is not None and any(spec.gravity):
                warnings.append(f"link {ln.id} has no mass (section.rho and an area): gravity does not load it")
            continue
        ln.reason += f"; carries a {ln.line.what}"
        ln.q_extra = tb.extra(f"q{tb.lnum(ln.index)}", ln.id, "q")
        tb.add(ln.id, "line_load", [], f"lam [line load of {ln.id}: {ln.line.what}]",
               xterms=[(1.0, ln.q_extra)], lterms=[(1.0, tb.slot(ln.id, "line_load", -1, 1.0, 1.0))])
    if spec.gravity is not None and any(spec.gravity) and all(ln.line is None for ln in links):
        raise SpecError([("gravity", "no link has a mass: give section.rho (kg/m^3) and an area (A, or b and h) "
                          "to the links gravity should load, or remove gravity")])


def _structural_check(model: Model) -> None:
    """Raise SpecError if the constraint Jacobian is structurally singular."""
    n = model.n_unknowns
    nl = len(model.links)
    if len(model.rows) != n:
        raise SpecError(
            [("loads" if model.inverse else "",
              f"{len(model.rows)} equations for {n} unknowns: "
              + ("in an inverse problem give as many known internal forces as unknown loads"
                 if model.inverse else "the mechanism is not well posed"))]
        )
    deps = model.structural_dependencies()
    ri, ci = [], []
    for r, row in enumerate(model.rows):
        cols = set()
        for coef, qi in row.terms:
            if coef != 0.0:
                cols.update(deps[qi])
        for coef, xi in row.xterms:
            if coef != 0.0:
                cols.add(6 * nl + xi)
        ri += [r] * len(cols)
        ci += sorted(cols)
    graph = csr_matrix((np.ones(len(ri)), (ri, ci)), shape=(len(model.rows), n))
    # Hopcroft-Karp of our own: scipy's takes exponential time on ladder-like tables (scipy issue 26147)
    match = maximum_bipartite_matching(graph.indptr, graph.indices, graph.shape)
    unmatched_rows = np.flatnonzero(match < 0)
    if unmatched_rows.size == 0:
        return
    matched_cols = set(match[match >= 0].tolist())
    labels = model.unknown_labels()
    problems = []
    free_cols = [c for c in range(n) if c not in matched_cols]
    # a square table loses as many rows as columns: where a position or an angle is free (the mechanism can
    # move), the rows left without a partner are its consequence, not redundant constraints, and go unsaid
    moves = any(c < 6 * nl and UNKNOWN_NAMES[c % 6] in ("x0", "y0", "sigma0") for c in free_cols)
    for c in free_cols[:3]:
        if c < 6 * nl:
            ln = model.links[c // 6]
            what = UNKNOWN_NAMES[c % 6]
            joints = f"{model.spec.joints[ln.start].id}, {model.spec.joints[ln.end].id}"
            hint = {
                "x0": "nothing holds it in x: add a fixed joint or a slider",
                "y0": "nothing holds it in y: add a fixed joint or a slider",
                "sigma0": "it can rotate freely: clamp a joint or add a ground",
            }.get(what, "add a ground or a clamped connection")
            problems.append(
                (f"links[{ln.index}]",
                 f"under-constrained: {labels[c]} of link {ln.id} (joints {joints}) is not determined; {hint}")
            )
        else:
            ex = model.extras[c - 6 * nl]
            problems.append(("loads", f"under-constrained: {ex.label} at joint {ex.joint} is not determined"))
    for r in [] if moves else unmatched_rows[:3]:
        row = model.rows[r]
        jidx = model.spec.joint_index()
        # known-force rows of inverse problems belong to a link, the others to a joint
        where = f"joints[{jidx[row.joint]}]" if row.joint in jidx else next(
            f"links[{ln.index}]" for ln in model.links if ln.id == row.joint)
        problems.append((where, f"over-constrained at {row.joint}: '{row.label}' is redundant"))
    raise SpecError(problems)


def reissner_strain(ln: LinkData, axial: bool, shear: bool) -> tuple[float, float]:
    """The Simo-Reissner compliances ``(1/EA, 1/(kappa G A))`` of a link (scaled) with axial strain
    and/or shear on where its data has them."""
    return (1.0 / ln.axial_available if axial and ln.axial_available > 0 else 0.0,
            1.0 / ln.shear_available if shear and ln.shear_available > 0 else 0.0)


def reissner_name(strain: tuple[float, float]) -> str:
    """The link model name of Simo-Reissner compliances: "reissner" with shear, "extensible" with axial
    strain only, "elastica" with neither."""
    return "reissner" if strain[1] > 0 else "extensible" if strain[0] > 0 else "elastica"


def _choose_link_model(ln: LinkData, choice: str, inverse: bool) -> None:
    """Set a link's model (and why) from ``solver.model``; "auto" is decided after the elastica solve."""
    data = ("EA" if ln.axial_available > 0 else "") + (" and GA" if ln.shear_available > 0 else "")
    if ln.rigid:
        ln.model, ln.reason = "rigid", "marked rigid: solved as a rigid body"
    elif choice == "elastica":
        ln.reason = "Euler elastica requested"
    elif inverse and choice != "thesis-shear":
        ln.reason = "inverse analyses run the elastica (or the thesis' shear model)"
    elif choice == "thesis-shear":
        ln.model, ln.shear = ("thesis-shear", ln.shear_available) if ln.shear_available > 0 else ("elastica", 0.0)
        ln.reason = ("thesis' shear model (Eq. 5.1d) requested" if ln.shear_available > 0 else
                     "thesis' shear model requested, but the link has no GA (section A and G or nu, or GA)")
    elif choice in ("timoshenko", "reissner", "extensible"):
        ln.strain = reissner_strain(ln, True, choice != "extensible")
        ln.model = reissner_name(ln.strain)
        ln.reason = (f"{choice} requested" if ln.model != "elastica" else
                     f"{choice} requested, but the link has no {'EA' if choice == 'extensible' else 'EA or GA'}: "
                     "elastica")
    elif data:
        ln.reason = f"auto: axial strain / shear ({data.strip(' and')}) estimated after the elastica solve"
    else:
        ln.reason = "auto: no EA or GA (EI only, or a section without an area): inextensible elastica"


def build_model(spec_in: Spec | dict | str, *, model_choice: str | None = None,
                scales: tuple[float, float] | None = None) -> Model:
    """Build the GCM constraint tables of a spec.

    Parameters
    ----------
    spec_in : Spec, dict, JSON text or path
    model_choice : str, optional
        Override of ``spec.solver.model``.
    scales : (L_ref, EI_ref), optional
        The reference length (m) and rigidity (N m^2) of the scaled unknowns, instead of the spec's own
        (a family of specs with varied values then shares one scaled state: batches and sensitivities).

    Returns
    -------
    Model

    Raises
    ------
    SpecError
        For invalid specs and under- or over-constrained mechanisms.
    """
    spec = load_spec(spec_in)
    units = UnitSystem(LENGTH_UNITS[spec.units.length], FORCE_UNITS[spec.units.force])
    L_ref, EI_ref = _scales(spec, units) if scales is None else scales
    _check_reference_scales(spec, units, L_ref, EI_ref)
    F_ref, M_ref = EI_ref / L_ref**2, EI_ref / L_ref
    jidx = spec.joint_index()
    links = [_link_data(spec, k, ln, units, L_ref, EI_ref, jidx) for k, ln in enumerate(spec.links)]
    _check_link_ranges(spec, links, units, L_ref)
    warnings = [w for ln in links for w in ln.geom.warnings]
    choice = model_choice or spec.solver.model
    inverse = spec.analysis == "inverse"
    for ln in links:
        _choose_link_model(ln, choice, inverse)
    pos = np.array([[j.x, j.y] for j in spec.joints]) * units.length / L_ref
    numbers = {ln.id: str(ln.index + 1) for ln in links}
    tb = _TableBuilder(links, inverse, lambda i: numbers[links[i].id])
    ends: dict[int, list[tuple[int, int]]] = {i: [] for i in range(len(spec.joints))}
    for ln in links:
        ends[ln.start].append((ln.index, 0))
        ends[ln.end].append((ln.index, 1))
    for ji in range(len(spec.joints)):
        _joint_rows(tb, spec, ji, ends[ji], pos, units, F_ref, M_ref, L_ref)
    if inverse:
        for ln in links:
            if ln.spec is not None and ln.spec.forces is not None:
                for comp in ("h", "v"):
                    val = getattr(ln.spec.forces, comp)
                    if val is not None:
                        k = tb.slot(ln.id, comp, -1, val, units.force / F_ref)
                        tb.add(ln.id, "known", [(1.0, tb.q(ln.index, 0, comp), tb.name(ln.index, 0, comp))],
                               f"{val:.6g} (given)", lterms=[(1.0, k)])
    _line_load_rows(tb, spec, links, units, L_ref, F_ref, warnings)
    check_load_values(links, tb.slots, tb.values)
    nr = len(tb.rows)
    c = np.array([row.const for row in tb.rows], dtype=float)

    def table(attr: str, width: int) -> csr_matrix:
        """The rows' terms of one kind as a sparse (nr, width) matrix (repeated entries add up)."""
        ri = [r for r, row in enumerate(tb.rows) for _ in getattr(row, attr)]
        ci = [i for row in tb.rows for _, i in getattr(row, attr)]
        val = [coef for row in tb.rows for coef, _ in getattr(row, attr)]
        out = csr_matrix((np.asarray(val, dtype=float), (np.asarray(ri, dtype=int), np.asarray(ci, dtype=int))),
                         shape=(nr, width))
        out.sum_duplicates()
        return out

    BE = table("terms", N_E * len(links))
    BX = table("xterms", len(tb.extras))
    BL = table("lterms", len(tb.slots))
    model = Model(
        spec=spec, units=units, L_ref=L_ref, EI_ref=EI_ref, links=links, joint_pos=pos, rows=tb.rows,
        extras=tb.extras, slots=tb.slots, load_values=np.array(tb.values, dtype=float), BE=BE, BX=BX, c=c,
        BL=BL, inverse=inverse, warnings=warnings, end_force_terms=tb.end_force, follower_terms=tb.follower,
    )
    _structural_check(model)
    return model
