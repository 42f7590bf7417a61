"""The mechanism spec: pydantic v2 models, loading, and cross-reference checks.

A spec is plain JSON written by people and by other tools.  Core names
(``joints``, ``links``, ``loads``, ``solver``) are fixed; unknown keys are
rejected so that typos surface as errors instead of being ignored.
Every problem is reported as ``(field path, message)`` where the path reads
like ``links[2].shape.sine`` and the message says how to fix it.
"""

from __future__ import annotations

import json
import math
import re
from pathlib import Path
from typing import Annotated, Any, Literal

import numpy as np
from pydantic import ConfigDict, Field, ValidationError, field_validator, model_validator

from ._base import SpecModel
from ._expr import ExprError, parse_formula
from ._materials import MATERIALS, material_values
from ._spec_design import Design
from ._spec_dynamic import (
    TIME_FIELDS,
    Damping,
    InitialVelocity,
    Newmark,
    TimeFunction,
    TimeGrid,
    TimeTable,
    time_function,
)
from ._units import FORCE_UNITS, LENGTH_UNITS

__all__ = [
    "SpecError",
    "Spec",
    "Joint",
    "Link",
    "Load",
    "LineLoad",
    "Section",
    "SolverOptions",
    "load_spec",
    "spec_json_schema",
    "CHECK_QUANTITIES",
]

MAX_JOINTS = 2000
MAX_LINKS = 2000
MAX_LOADS = 2000
MAX_TIME_VALUE = 1e12  # a load value in time at most (like a formula's value in u)
DEFAULT_TIME_LIMIT = 10.0  # s: a solve never runs unbounded unless asked to (solver.time_limit null)
_ID_PATTERN = r"^[A-Za-z_][A-Za-z0-9_\-]{0,31}$"

JOINT_CHECKS = ("x", "y", "dx", "dy", "rotation", "Rx", "Ry", "M")
LINK_CHECKS = ("h", "v", "max_M", "max_stress")
CHECK_QUANTITIES = {"joint": JOINT_CHECKS, "link": LINK_CHECKS}


class SpecError(ValueError):
    """A spec is invalid.

    Attributes
    ----------
    problems : list of (str, str)
        ``(field path, message)`` pairs, e.g. ``("links[2].EI", "must be > 0 ...")``.
    """

    def __init__(self, problems: list[tuple[str, str]]):
        self.problems = problems
        super().__init__("; ".join(f"{path}: {msg}" if path else msg for path, msg in problems))

    def __reduce__(self) -> tuple:
        return (SpecError, (self.problems,))  # (pickles with its problems: it crosses process boundaries)

    def to_list(self) -> list[dict[str, str]]:
        """Problems as ``[{"field": ..., "message": ...}]`` for JSON APIs."""
        return [{"field": p, "message": m} for p, m in self.problems]


_Base = SpecModel


class Units(_Base):
    """Units of every number in the spec. Moments are force*length, EI force*length^2,
    E and G force/length^2."""

    length: Literal["m", "cm", "mm", "um", "in"] = "m"
    force: Literal["N", "kN", "mN", "uN", "lbf"] = "N"


class Slider(_Base):
    """Ground joint free to move along direction ``slider = [dx, dy]``."""

    slider: tuple[float, float]

    @field_validator("slider")
    @classmethod
    def _nonzero(cls, v: tuple[float, float]) -> tuple[float, float]:
        if math.hypot(*v) == 0.0:
            raise ValueError("slider direction [dx, dy] must not be zero, e.g. [1, 0] for a horizontal guide")
        return v


class Joint(_Base):
    """A point where link ends meet.

    ``type`` says how the links meet here: ``clamped`` (rigid connection, common
    rotation) or ``revolute`` (pin: every link end rotates freely, no moment).
    ``ground`` fixes the joint: ``"fixed"``, or ``{"slider": [dx, dy]}``.
    """

    id: Annotated[str, Field(pattern=_ID_PATTERN)]
    x: float
    y: float
    type: Literal["clamped", "revolute"] = "clamped"
    ground: Literal["fixed"] | Slider | None = None
    mass: Annotated[float, Field(ge=0, le=1e9)] | None = None  # kg (SI whatever the units): a point mass (dynamics)

    @field_validator("ground", mode="before")
    @classmethod
    def _ground(cls, v: Any) -> Any:
        if v is None or v == "fixed" or isinstance(v, Slider):
            return v
        if isinstance(v, dict) and set(v) == {"slider"}:
            return v
        raise ValueError('ground must be null, "fixed" or {"slider": [dx, dy]}')


class Straight(_Base):
    type: Literal["straight"]


class Arc(_Base):
    """Circular arc; ``sweep`` is the total change of tangent angle (rad, + = counter-clockwise)."""

    type: Literal["arc"]
    sweep: float

    @field_validator("sweep")
    @classmethod
    def _sweep(cls, v: float) -> float:
        if not abs(v) < 2 * math.pi - 1e-9:
            raise ValueError("arc sweep must satisfy |sweep| < 2*pi (a full circle has no chord)")
        return v


class Fourier(_Base):
    """``eta(u) = sum_i sine[i-1] * sin(2 i pi u)`` (thesis Eq. 5.7)."""

    type: Literal["fourier"]
    sine: Annotated[list[float], Field(min_length=1, max_length=50)]


class Poly(_Base):
    """``eta(u) = coeffs[0] + coeffs[1] u + coeffs[2] u^2 + ...`` (radians)."""

    type: Literal["poly"]
    coeffs: Annotated[list[float], Field(min_length=1, max_length=20)]


class Expr(_Base):
    """``eta(u)`` as a whitelisted formula, e.g. ``"1.6*cos(5*pi*u)"``."""

    type: Literal["expr"]
    eta: Annotated[str, Field(max_length=400)]

    @field_validator("eta")
    @classmethod
    def _parse(cls, v: str) -> str:
        try:
            parse_formula(v)
        except ExprError as exc:
            raise ValueError(str(exc)) from None
        return v


class Points(_Base):
    """Smooth spline from the start joint through ``xy`` (global coordinates) to the end joint."""

    type: Literal["points"]
    xy: Annotated[list[tuple[float, float]], Field(min_length=1, max_length=200)]


Shape = Annotated[Straight | Arc | Fourier | Poly | Expr | Points, Field(discriminator="type")]


class Section(_Base):
    """Cross-section and material.  Give ``I`` or a rectangle ``b`` x ``h``; ``A`` and
    ``G`` (or ``nu``) enable the shear (Timoshenko) model; ``kappa`` defaults to
    Kaneko's ``(5 + 5 nu) / (6 + 5 nu)`` when ``nu`` is known, else 5/6."""

    E: Annotated[float, Field(gt=0)] | None = None  # required unless a material gives it
    I: Annotated[float, Field(gt=0)] | None = None  # noqa: E741
    b: Annotated[float, Field(gt=0)] | None = None
    h: Annotated[float, Field(gt=0)] | None = None
    A: Annotated[float, Field(gt=0)] | None = None
    G: Annotated[float, Field(gt=0)] | None = None
    nu: Annotated[float, Field(gt=-1.0, lt=0.5)] | None = None
    kappa: Annotated[float, Field(gt=0, le=1.0)] | None = None
    c: Annotated[float, Field(gt=0)] | None = None
    rho: Annotated[float, Field(gt=0)] | None = None  # density in kg/m^3 (SI whatever the spec's units)
    # a library material (solver/materials.json) supplies E, nu, rho and the strengths not given here
    material: Annotated[str, Field(json_schema_extra={"enum": list(MATERIALS)})] | None = None
    yield_strength: Annotated[float, Field(gt=0)] | None = None  # stress units: the safety factor's reference
    fatigue_strength: Annotated[float, Field(gt=0)] | None = None  # stress units: fully reversed endurance

    @field_validator("material")
    @classmethod
    def _known_material(cls, v: str | None) -> str | None:
        if v is not None and v not in MATERIALS:
            raise ValueError(f"unknown material {v!r}: use one of {', '.join(map(repr, MATERIALS))}, or give E "
                             "(and yield_strength) yourself")
        return v

    @model_validator(mode="after")
    def _complete(self) -> Section:
        if self.E is None:
            raise ValueError("give the modulus E, or a material from the library (GET /api/materials, "
                             "solver.MATERIALS) that supplies it")
        if self.I is None and (self.b is None or self.h is None):
            raise ValueError("give the second moment of area I, or a rectangle b and h")
        try:
            values = [self.modulus * self.second_moment, self.area or 1.0, self.modulus * (self.area or 1.0)]
        except OverflowError:
            values = [math.inf]
        if not all(math.isfinite(v) and v > 0 for v in values):
            raise ValueError("the section's rigidities (E I, E A) are not finite positive numbers: check E, I, "
                             "b, h and A")
        return self

    @property
    def modulus(self) -> float:
        """Young's modulus ``E`` (given, or from the material)."""
        if self.E is None:
            raise ValueError("the section has no modulus E")
        return self.E

    @property
    def second_moment(self) -> float:
        if self.I is not None:
            return self.I
        assert self.b is not None and self.h is not None
        return self.b * self.h**3 / 12.0

    @property
    def area(self) -> float | None:
        if self.A is not None:
            return self.A
        if self.b is not None and self.h is not None:
            return self.b * self.h
        return None

    @property
    def shear_modulus(self) -> float | None:
        if self.G is not None:
            return self.G
        if self.nu is not None:
            return self.modulus / (2.0 * (1.0 + self.nu))
        return None

    @property
    def shear_factor(self) -> float:
        if self.kappa is not None:
            return self.kappa
        if self.nu is not None:
            return (5.0 + 5.0 * self.nu) / (6.0 + 5.0 * self.nu)
        return 5.0 / 6.0

    @property
    def fibre(self) -> float | None:
        """Distance from the neutral axis to the outer fibre (for bending stress)."""
        if self.c is not None:
            return self.c
        return self.h / 2.0 if self.h is not None else None


class DeformedPoly(_Base):
    """Inverse problems: deformed angle ``psi(u) = sum coeffs[k] u^k`` (absolute, rad)."""

    type: Literal["poly"]
    coeffs: Annotated[list[float], Field(min_length=1, max_length=20)]


class DeformedConstant(_Base):
    """Inverse problems: a link that stays straight at absolute angle ``psi`` (rad)."""

    type: Literal["constant"]
    psi: float


Deformed = Annotated[DeformedPoly | DeformedConstant, Field(discriminator="type")]


class LinkForces(_Base):
    """Inverse problems: known internal force components of a link (global x = h, y = v)."""

    h: float | None = None
    v: float | None = None


class LineLoad(_Base):
    """A distributed load along a link, in force per length of the undeformed link.

    ``qx``, ``qy``: a dead load of fixed (global) direction, each a number or a whitelisted formula
    in ``u`` (``"2*(1-u)"``).  ``normal``: a uniform follower pressure, along the left normal of the
    deformed link (left of the direction from ``start`` to ``end``; negative: to the right)."""

    qx: float | str | None = None
    qy: float | str | None = None
    normal: float | None = None

    @field_validator("qx", "qy")
    @classmethod
    def _formula(cls, v: float | str | None) -> float | str | None:
        if isinstance(v, str):
            try:
                parse_formula(v)
            except ExprError as exc:
                raise ValueError(str(exc)) from None
        return v

    @model_validator(mode="after")
    def _given(self) -> LineLoad:
        if self.qx is None and self.qy is None and self.normal is None:
            raise ValueError('a line load needs "qx", "qy" (dead, global) or "normal" (follower pressure)')
        return self


_LINK_RULE: dict[str, Any] = {  # what _stiffness checks, stated in the JSON Schema too
    "anyOf": [{"required": ["EI"], "properties": {"EI": {"type": "number"}}},
              {"required": ["section"], "properties": {"section": {"type": "object"}}},
              {"required": ["rigid"], "properties": {"rigid": {"const": True}}}],
    "not": {"required": ["EI", "section"], "properties": {"EI": {"type": "number"}, "section": {"type": "object"}}},
}


class Link(_Base):
    """A slender link from joint ``start`` (u = 0) to joint ``end`` (u = 1): ``EI`` or a ``section`` (not
    both), or ``rigid``."""

    model_config = ConfigDict(json_schema_extra=_LINK_RULE)

    id: Annotated[str, Field(pattern=_ID_PATTERN)]
    start: str
    end: str
    EI: float | None = None
    EA: float | None = None  # axial rigidity (force); else E A of the section, if it has an area
    GA: float | None = None  # shear rigidity kappa G A (force); else that of the section
    section: Section | None = None
    length: float | None = None
    shape: Shape = Field(default_factory=lambda: Straight(type="straight"))
    eta_frame: Literal["chord", "global"] = "chord"
    taper: str | float | None = None
    rigid: bool = False
    deformed: Deformed | None = None
    forces: LinkForces | None = None
    line_load: LineLoad | None = None

    @field_validator("EI")
    @classmethod
    def _ei(cls, v: float | None) -> float | None:
        if v is not None and not v > 0:
            raise ValueError(f"EI must be > 0 (flexural rigidity in force*length^2), got {v}")
        return v

    @field_validator("EA", "GA")
    @classmethod
    def _rigidity(cls, v: float | None, info: Any) -> float | None:
        if v is not None and not (v > 0 and math.isfinite(v)):
            raise ValueError(f"{info.field_name} must be a finite number > 0 (a rigidity in force units), got {v}; "
                             "omit it for an inextensible (EA) or shear-rigid (GA) link")
        return v

    @field_validator("length")
    @classmethod
    def _length(cls, v: float | None) -> float | None:
        if v is not None and not v > 0:
            raise ValueError(f"length must be > 0, got {v}; omit it to use the chord")
        return v

    @field_validator("taper")
    @classmethod
    def _taper(cls, v: str | float | None) -> str | float | None:
        if isinstance(v, str):
            try:
                parse_formula(v)
            except ExprError as exc:
                raise ValueError(str(exc)) from None
        elif v is not None and not v > 0:
            raise ValueError("taper as a number is I(1)/I(0) of a linear law and must be > 0")
        return v

    @model_validator(mode="after")
    def _stiffness(self) -> Link:
        if not self.rigid and self.EI is None and self.section is None:
            raise ValueError('give "EI" or a "section", or mark the link "rigid": true')
        if self.EI is not None and self.section is not None:
            raise ValueError('give either "EI" or "section", not both')
        return self

    def flexural_rigidity(self) -> float | None:
        """EI at u = 0 in spec units (None for rigid links without data)."""
        if self.EI is not None:
            return self.EI
        if self.section is not None:
            return self.section.modulus * self.section.second_moment
        return None


class Load(_Base):
    """Loads at one joint: forces/moment, prescribed displacement components, a
    prescribed rotation, or (inverse problems) unknown external forces."""

    joint: str
    Fx: float | None = None
    Fy: float | None = None
    M: float | None = None
    dx: float | None = None
    dy: float | None = None
    rotation: float | None = None
    unknown: list[Literal["Fx", "Fy", "M"]] | None = None
    follower: bool = False  # Fx, Fy (given in the undeformed state) turn with the joint's section
    # dynamic analysis: values that vary in time, a formula in t or a table {"t": [...], "value": [...]}; give
    # them as the field's value ("M": "0.02*t"): the field then holds the value at t = 0
    functions: dict[Literal["Fx", "Fy", "M", "dx", "dy", "rotation"], str | TimeTable] | None = None

    @model_validator(mode="before")
    @classmethod
    def _time_values(cls, data: Any) -> Any:
        """Move load values given as functions of time into ``functions`` (the field keeps the value at 0)."""
        if not isinstance(data, dict):
            return data
        funcs = dict(data.get("functions") or {}) if isinstance(data.get("functions") or {}, dict) else None
        if funcs is None:
            return data
        out = dict(data)
        for f in TIME_FIELDS:
            v = out.get(f)
            if isinstance(v, str | dict | TimeTable):
                funcs[f] = v
        for f, v in funcs.items():
            if f in TIME_FIELDS:
                try:
                    out[f] = float(time_function(v, f)(0.0))
                except ValueError:
                    out[f] = 0.0  # (the spec's check names the field and says what is wrong)
        if funcs:
            out["functions"] = funcs
        return out

    @field_validator("functions", mode="before")
    @classmethod
    def _tables(cls, v: Any) -> Any:
        """A table is validated here, so that a bad one gets one message (not one per branch of the union)."""
        if not isinstance(v, dict):
            return v
        out = {}
        for f, val in v.items():
            if isinstance(val, dict):
                try:
                    val = TimeTable.model_validate(val)
                except ValidationError as exc:
                    err = exc.errors()[0]
                    where = ".".join(str(p) for p in err["loc"])
                    msg = str(err["msg"]).removeprefix("Value error, ")
                    raise ValueError(f"{f}: {where + ': ' if where else ''}{msg}; a table is "
                                     '{"t": [times, s], "value": [values]}') from None
            out[f] = val
        return out

    def time_functions(self, end: float = 1.0) -> dict[str, TimeFunction]:
        """The fields that vary in time, parsed (a formula checked on ``0 <= t <= end``)."""
        return {f: time_function(v, f, end) for f, v in (self.functions or {}).items()}

    @model_validator(mode="after")
    def _consistent(self) -> Load:
        given = [f for f in ("Fx", "Fy", "M", "dx", "dy", "rotation") if getattr(self, f) is not None]
        if not given and not self.unknown:
            raise ValueError("a load needs at least one of Fx, Fy, M, dx, dy, rotation")
        if self.follower and (self.Fx is None and self.Fy is None or self.unknown):
            raise ValueError('"follower": true turns the force Fx, Fy with the joint: give Fx and/or Fy '
                             "(and no unknown loads)")
        for force, disp in (("Fx", "dx"), ("Fy", "dy"), ("M", "rotation")):
            if getattr(self, force) is not None and getattr(self, disp) is not None:
                raise ValueError(
                    f"{force} and {disp} cannot both be given at one joint: a prescribed "
                    f"{disp} makes {force} a reaction; keep one of them"
                )
        return self


class SolverOptions(_Base):
    """Solver choice and accuracy."""

    method: str = "gmsm"
    tol: Annotated[float, Field(ge=1e-13, le=1e-2)] = 1e-8
    # auto: the elastica, with axial strain and shear (Simo-Reissner) on the links where their estimated
    # effect exceeds tol; timoshenko = reissner (shear and, where EA is known, axial strain); extensible:
    # axial strain only; thesis-shear: the thesis' Eq. 5.1d (shear on an inextensible centre line)
    model: Literal["auto", "elastica", "extensible", "reissner", "timoshenko", "thesis-shear"] = "auto"
    segments: Annotated[int, Field(ge=1, le=400)] | None = None
    steps: Annotated[int, Field(ge=1, le=4000)] | None = None
    integrator: str = "dop853"
    max_iterations: Annotated[int, Field(ge=1, le=1000)] = 60
    continuation: bool = True
    closure_tol: Annotated[float, Field(gt=0, le=0.05)] = 1e-3
    # seconds for the whole solve (model building included); a solve that runs out answers "failed" with its
    # state; null: no limit (very large models, batch jobs that may wait)
    time_limit: Annotated[float, Field(gt=0)] | None = DEFAULT_TIME_LIMIT
    # test the stability of a static equilibrium (the reduced Hessian) ...
    stability: bool = True
    # ... and, when the answer is unstable, re-trace the load on the stable path (branch switching)
    stable_path: bool = True

    @field_validator("tol", mode="before")
    @classmethod
    def _tol(cls, v: Any) -> Any:
        if isinstance(v, int | float) and not 1e-13 <= v <= 1e-2:
            raise ValueError(f"tol must be between 1e-13 and 1e-2, got {v}")
        return v


class Dynamics(_Base):
    """A dynamic analysis (``"analysis": "dynamic"``, thesis Ch. 3-4): Newmark time stepping with a GMSM
    solve of the links' equations of motion on every step.

    ``preload``: loads of a static solve that gives the initial state, released at ``t = 0`` (the thesis'
    Ex. I.1); without it the mechanism starts undeformed.  It starts at rest, or with ``initial_velocity``
    (a rigid-body velocity field)."""

    time: TimeGrid
    newmark: Newmark = Field(default_factory=Newmark)
    damping: Damping = Field(default_factory=Damping)
    preload: Annotated[list[Load], Field(max_length=MAX_LOADS)] = Field(default_factory=list)
    rotary_inertia: bool = True  # the rotational inertia rho I of the links' sections (Eq. 3.9a)
    initial_velocity: InitialVelocity | None = None
    # the links' mass at the integration nodes: "gregory" (Gregory's quadrature weights, exact for cubics:
    # frequencies converge with the fourth power of the node spacing) or "trapezoidal" (second order)
    mass_lumping: Literal["gregory", "trapezoidal"] = "gregory"


class Bound(_Base):
    min: float | None = None
    max: float | None = None


class Spec(_Base):
    """A planar compliant mechanism with its loads and solver options."""

    name: Annotated[str, Field(max_length=200)] = "unnamed"
    description: Annotated[str, Field(max_length=20000)] | None = None
    units: Units = Field(default_factory=Units)
    analysis: Literal["forward", "inverse", "dynamic"] = "forward"
    joints: Annotated[list[Joint], Field(min_length=1, max_length=MAX_JOINTS)]
    links: Annotated[list[Link], Field(min_length=1, max_length=MAX_LINKS)]
    loads: Annotated[list[Load], Field(max_length=MAX_LOADS)] = Field(default_factory=list)
    gravity: tuple[float, float] | None = None  # m/s^2 (SI whatever the spec's units): self-weight of links with rho
    solver: SolverOptions = Field(default_factory=SolverOptions)
    dynamics: Dynamics | None = None  # time stepping of "analysis": "dynamic"
    design: Design | None = None      # a design optimization (cmech optimize): variables, objective, constraints
    checks: dict[str, Bound] = Field(default_factory=dict)
    reference: dict[str, Any] | None = None

    def joint_index(self) -> dict[str, int]:
        return {j.id: i for i, j in enumerate(self.joints)}

    @model_validator(mode="before")
    @classmethod
    def _materials(cls, data: Any) -> Any:
        """Sections naming a library material take its E, nu, rho and strengths where they give none (E and
        the strengths converted to the spec's stress unit)."""
        if not isinstance(data, dict) or not isinstance(data.get("links"), list):
            return data
        raw = data.get("units")
        units: dict[str, Any] = raw if isinstance(raw, dict) else {}
        lu, fu = units.get("length", "m"), units.get("force", "N")
        length = LENGTH_UNITS.get(lu, 1.0) if isinstance(lu, str) else 1.0  # (a bad unit: its own error follows)
        force = FORCE_UNITS.get(fu, 1.0) if isinstance(fu, str) else 1.0
        links = list(data["links"])
        for i, ln in enumerate(links):
            sec = ln.get("section") if isinstance(ln, dict) else None
            name = sec.get("material") if isinstance(sec, dict) else None
            if isinstance(sec, dict) and isinstance(name, str) and name in MATERIALS:
                given = {k: v for k, v in sec.items() if v is not None}
                links[i] = {**ln, "section": {**material_values(name, force / length**2), **given}}
        return {**data, "links": links}


_TAGS = {"straight", "arc", "fourier", "poly", "expr", "points", "constant"}


def _format_loc(loc: tuple[Any, ...]) -> str:
    out = ""
    prev: Any = None
    for part in loc:
        if isinstance(part, int):
            out += f"[{part}]"
        elif prev in ("shape", "deformed") and part in _TAGS:
            pass
        elif isinstance(part, str) and (part.startswith(("literal[", "function-")) or part in {"Slider"}):
            pass
        else:
            out += f".{part}" if out else str(part)
        prev = part
    return out


def _from_validation_error(exc: ValidationError) -> SpecError:
    problems = []
    for err in exc.errors():
        msg = err["msg"].removeprefix("Value error, ")
        if err["type"] == "extra_forbidden":
            msg = "unknown field; check its spelling against `cmech schema`"
        elif err["type"] == "missing":
            msg = "required field is missing"
        elif err["type"] in ("finite_number",):
            msg = "must be a finite number (NaN and infinity are not allowed)"
        problems.append((_format_loc(tuple(err["loc"])), msg))
    return SpecError(problems)


def velocity_centre(spec: Spec, iv: InitialVelocity) -> tuple[float, float] | None:
    """The centre ``about`` of an initial velocity field in spec units (None: an unknown joint id)."""
    if isinstance(iv.about, str):
        jt = next((j for j in spec.joints if j.id == iv.about), None)
        return None if jt is None else (jt.x, jt.y)
    return float(iv.about[0]), float(iv.about[1])


def _check_initial_velocity(spec: Spec, iv: InitialVelocity) -> list[tuple[str, str]]:
    """Grounds must not move in the initial velocity field (a clamped one must not turn either, unless a
    prescribed rotation drives it)."""
    where = "dynamics.initial_velocity"
    centre = velocity_centre(spec, iv)
    if centre is None:
        return [(f"{where}.about", f"no joint {iv.about!r}: give a joint id or a point [x, y]")]
    xs = [j.x for j in spec.joints] + [centre[0]]
    ys = [j.y for j in spec.joints] + [centre[1]]
    size = max(max(xs) - min(xs), max(ys) - min(ys), 1e-300)
    eps = 1e-9 * (abs(iv.vx) + abs(iv.vy) + abs(iv.omega) * size) + 1e-300
    problems: list[tuple[str, str]] = []
    driven = {ld.joint for ld in spec.loads if ld.rotation is not None}
    for j in spec.joints:
        if j.ground is None:
            continue
        vx = iv.vx - iv.omega * (j.y - centre[1])
        vy = iv.vy + iv.omega * (j.x - centre[0])
        if isinstance(j.ground, Slider):
            dx, dy = j.ground.slider
            norm = math.hypot(dx, dy)
            moving = abs(-vx * dy + vy * dx) / norm > eps
        else:
            moving = math.hypot(vx, vy) > eps
        if moving:
            problems.append((where, f"the field moves the ground {j.id} at ({vx:.4g}, {vy:.4g}) per second: a ground "
                             "cannot move (centre a rotation on a pinned ground with \"about\", or give no velocity)"))
        elif j.type == "clamped" and iv.omega != 0.0 and j.id not in driven:
            problems.append((where, f"the field turns the clamped ground {j.id} at {iv.omega:g} rad/s: a clamp "
                             "cannot turn (make it a pin, \"type\": \"revolute\", or drive it with a rotation)"))
    return problems


def _check_dynamics(spec: Spec) -> list[tuple[str, str]]:
    """The dynamic parts of a spec: only a dynamic analysis has time functions, masses and time stepping."""
    problems: list[tuple[str, str]] = []
    dynamic = spec.analysis == "dynamic"
    if dynamic and spec.dynamics is None:
        problems.append(("dynamics", 'a dynamic analysis needs "dynamics": {"time": {"end": ..., "step": ...}} '
                         "(seconds)"))
    if dynamic and spec.design is not None:
        problems.append(("design", "a design optimization runs on static analyses; delete \"design\" or the dynamics"))
    if not dynamic and spec.dynamics is not None:
        problems.append(("dynamics", 'time stepping is for "analysis": "dynamic"; set it, or delete "dynamics"'))
    if spec.dynamics is not None and spec.dynamics.initial_velocity is not None:
        problems += _check_initial_velocity(spec, spec.dynamics.initial_velocity)
    end = spec.dynamics.time.end if spec.dynamics is not None else 1.0
    for i, ld in enumerate(spec.loads):
        for f, v in (ld.functions or {}).items():
            if not dynamic:
                problems.append((f"loads[{i}].{f}", f"give a number (got {str(v)[:40]!r}); a load that varies in "
                                 'time (a formula in t or a table) needs "analysis": "dynamic"'))
            else:
                try:
                    fn = time_function(v, f, end)
                except ValueError as exc:
                    problems.append((f"loads[{i}].{f}", str(exc).removeprefix(f"{f}: ")))
                    continue
                if spec.dynamics is None:
                    continue  # (the missing time grid is reported above)
                # (where the run evaluates it: every time step)
                grid = np.arange(spec.dynamics.time.steps + 1) * spec.dynamics.time.step
                with np.errstate(all="ignore"):
                    vals = fn(np.minimum(grid, end))
                bad = ~np.isfinite(vals) | (np.abs(vals) > MAX_TIME_VALUE)
                if bad.any():
                    problems.append((f"loads[{i}].{f}", f"the value is not finite (or beyond +-{MAX_TIME_VALUE:g}) "
                                     f"at t = {grid[int(np.argmax(bad))]:.6g} s; write a law that stays finite "
                                     "over the run"))
    if not dynamic:
        for i, j in enumerate(spec.joints):
            if j.mass:
                problems.append((f"joints[{i}].mass", 'a point mass acts in a dynamic analysis only; set '
                                 '"analysis": "dynamic", or delete it'))
    else:
        for i, ln in enumerate(spec.links):
            if ln.section is None or ln.section.rho is None or ln.section.area is None:
                what = "a rigid link in motion (a rigid body) needs its mass" if ln.rigid else \
                    "a link in motion needs its mass"
                problems.append((f"links[{i}].section", f"{what}: a section with rho (kg/m^3) and the area (A, or b "
                                 "and h)" + ("; a rigid link does not use its E" if ln.rigid else "")))
    return problems


def _check_references(spec: Spec) -> list[tuple[str, str]]:
    """Cross-field checks pydantic cannot do field by field."""
    problems: list[tuple[str, str]] = []
    jidx: dict[str, int] = {}
    for i, j in enumerate(spec.joints):
        if j.id in jidx:
            problems.append((f"joints[{i}].id", f"duplicate joint id {j.id!r}; ids must be unique"))
        jidx.setdefault(j.id, i)
    lidx: dict[str, int] = {}
    for i, link in enumerate(spec.links):
        if link.id in lidx:
            problems.append((f"links[{i}].id", f"duplicate link id {link.id!r}; ids must be unique"))
        if link.id in jidx:
            problems.append((f"links[{i}].id", f"id {link.id!r} is also a joint id; use distinct ids"))
        lidx.setdefault(link.id, i)
    known = ", ".join(sorted(jidx)[:12])
    used: set[str] = set()
    for i, link in enumerate(spec.links):
        for end in ("start", "end"):
            jid = getattr(link, end)
            if jid not in jidx:
                problems.append((f"links[{i}].{end}", f"unknown joint {jid!r}; known joints: {known}"))
            used.add(jid)
        if link.start == link.end:
            problems.append((f"links[{i}].end", "a link must connect two different joints"))
        elif link.start in jidx and link.end in jidx:
            a, b = spec.joints[jidx[link.start]], spec.joints[jidx[link.end]]
            if math.hypot(b.x - a.x, b.y - a.y) == 0.0:
                problems.append(
                    (f"links[{i}]", f"joints {a.id} and {b.id} are at the same point: the link has zero length")
                )
        if spec.analysis == "inverse":
            if link.rigid:
                problems.append((f"links[{i}].rigid", "inverse analysis supports compliant links only"))
            if link.deformed is None:
                problems.append(
                    (
                        f"links[{i}].deformed",
                        "inverse analysis needs the deformed angle psi(u) of every link, "
                        'e.g. {"type": "constant", "psi": 0.0}',
                    )
                )
        else:
            if link.deformed is not None or link.forces is not None:
                problems.append((f"links[{i}]", '"deformed" and "forces" are inputs of "analysis": "inverse" only'))
        if link.line_load is not None and link.line_load.normal is not None and link.rigid:
            problems.append((f"links[{i}].line_load.normal", "a follower pressure needs a compliant link (a rigid "
                             "link carries dead line loads qx, qy only)"))
        if spec.analysis == "inverse" and (link.line_load is not None or spec.gravity is not None):
            problems.append((f"links[{i}].line_load" if link.line_load is not None else "gravity",
                             "inverse analyses take joint loads only; remove line loads and gravity"))
        model = spec.solver.model
        if model in ("timoshenko", "reissner", "thesis-shear", "extensible") and not link.rigid:
            sec = link.section
            area = sec is not None and sec.area is not None
            has_ga = link.GA is not None or (area and sec is not None and sec.shear_modulus is not None)
            has_ea = link.EA is not None or area
            if model == "extensible" and not has_ea:
                problems.append((f"links[{i}]", 'model "extensible" needs the axial rigidity: "EA", or a section '
                                 "with A (or b, h)"))
            elif model != "extensible" and not has_ga:
                problems.append((f"links[{i}]", f'model "{model}" needs the shear rigidity: "GA", or a section with '
                                 "A (or b, h) and G (or nu)"))
    for i, j in enumerate(spec.joints):
        if j.id not in used:
            problems.append((f"joints[{i}]", f"joint {j.id} is not connected to any link; connect it or delete it"))
    link_count = {jid: 0 for jid in jidx}
    for link in spec.links:
        for jid in (link.start, link.end):
            if jid in link_count:
                link_count[jid] += 1
    prescribed: dict[tuple[str, str], int] = {}
    for i, load in enumerate(spec.loads):
        if load.joint not in jidx:
            problems.append((f"loads[{i}].joint", f"unknown joint {load.joint!r}; known joints: {known}"))
            continue
        joint = spec.joints[jidx[load.joint]]
        ends_at = sum((ln.start == joint.id) + (ln.end == joint.id) for ln in spec.links)
        pin_moment = (load.M is not None and ends_at != 1) or (load.unknown and "M" in load.unknown)
        if joint.type == "revolute" and pin_moment:
            problems.append(
                (
                    f"loads[{i}].M",
                    f"joint {joint.id} is a pin between {ends_at} link ends, so a moment there has no link to act "
                    "on; make it clamped, or put the moment where one link ends at a pin",
                )
            )
        if load.rotation is not None and joint.type == "revolute" and link_count[joint.id] > 1:
            problems.append(
                (
                    f"loads[{i}].rotation",
                    f"joint {joint.id} is a pin between links: its rotation is not defined; make it clamped",
                )
            )
        if load.follower and (joint.ground is not None or spec.analysis == "inverse"):
            problems.append((f"loads[{i}].follower", f"a follower force needs a free joint of a forward analysis; "
                             f"joint {joint.id} is grounded" if joint.ground is not None else
                             "follower forces are for forward analyses"))
        elif load.follower and any(ld.joint == load.joint and any(getattr(ld, f) is not None
                                                                  for f in ("dx", "dy", "rotation"))
                                   for ld in spec.loads):
            problems.append((f"loads[{i}].follower", f"joint {joint.id} has a prescribed motion: its force is a "
                             "reaction there, and a follower force on it is not defined; load another joint"))
        elif load.follower and joint.type == "revolute" and link_count[joint.id] > 1:
            problems.append((f"loads[{i}].follower", f"joint {joint.id} is a pin between links: the direction a "
                             "follower force turns with is not defined; make the joint clamped"))
        if load.unknown and spec.analysis != "inverse":
            problems.append((f"loads[{i}].unknown", 'unknown loads are for "analysis": "inverse" only'))
        for f in ("dx", "dy", "rotation"):
            if getattr(load, f) is not None:
                first = prescribed.setdefault((load.joint, f), i)
                if first != i:
                    problems.append((f"loads[{i}].{f}", f"joint {joint.id} already has a prescribed {f} in "
                                     f"loads[{first}]; give one value (forces and moments at a joint add up, "
                                     "prescribed motions do not)"))
        if joint.ground == "fixed" and any(getattr(load, f) is not None for f in ("Fx", "Fy")):
            problems.append(
                (
                    f"loads[{i}]",
                    f"joint {joint.id} is fixed to ground: a force there only goes into the reaction; "
                    "load a free joint or use dx/dy to move the support",
                )
            )
    for key in spec.checks:
        m = re.fullmatch(r"([A-Za-z_][A-Za-z0-9_\-]*)\.([A-Za-z_]+)", key)
        if not m:
            problems.append((f"checks.{key}", 'check keys look like "J4.dy" or "L1.max_stress"'))
            continue
        ident, qty = m.groups()
        kind = "joint" if ident in jidx else "link" if ident in lidx else None
        if kind is None:
            problems.append((f"checks.{key}", f"{ident!r} is neither a joint nor a link id"))
        elif qty not in CHECK_QUANTITIES[kind]:
            problems.append((f"checks.{key}", f"{kind} checks are {', '.join(CHECK_QUANTITIES[kind])}"))
        elif qty == "max_stress" and spec.links[lidx[ident]].section is None:
            problems.append((f"checks.{key}", f"link {ident} has no section, so it has no stress; add a section"))
    return problems


def load_spec(data: Spec | dict[str, Any] | str | Path) -> Spec:
    """Validate a spec given as a model, a dict, a JSON string or a file path.

    Raises
    ------
    SpecError
        Listing every problem with its field path and a hint.
    """
    if isinstance(data, Spec):
        spec = data
    else:
        if isinstance(data, Path) or (isinstance(data, str) and not data.lstrip().startswith("{")):
            path = Path(data)
            try:
                text = path.read_text()
            except OSError as exc:
                raise SpecError([("", f"cannot read spec file {path}: {exc.strerror}")]) from None
            data = text
        if isinstance(data, str):
            try:
                data = json.loads(data)
            except json.JSONDecodeError as exc:
                raise SpecError([("", f"not valid JSON: {exc.msg} at line {exc.lineno} column {exc.colno}")]) from None
        if not isinstance(data, dict):
            raise SpecError([("", "a spec must be a JSON object with joints, links and loads")])
        try:
            spec = Spec.model_validate(data)
        except ValidationError as exc:
            raise _from_validation_error(exc) from None
    from ._methods import INTEGRATORS, METHODS  # local import: registry lives with the solver

    problems = _check_references(spec) + _check_dynamics(spec)
    if spec.solver.method not in METHODS:
        problems.append(("solver.method", f"unknown method {spec.solver.method!r}; choose one of {sorted(METHODS)}"))
    if spec.solver.integrator not in INTEGRATORS:
        problems.append(
            ("solver.integrator", f"unknown integrator {spec.solver.integrator!r}; choose one of {sorted(INTEGRATORS)}")
        )
    if problems:
        raise SpecError(problems)
    return spec


def spec_json_schema() -> dict[str, Any]:
    """The JSON Schema of a spec (what ``cmech schema`` prints)."""
    return Spec.model_json_schema()
