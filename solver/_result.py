"""Result of a solve: JSON-ready pydantic models (all values in the spec's units)."""

from __future__ import annotations

from typing import Any, Literal

from pydantic import (
    BaseModel,
    ConfigDict,
    Field,
    InstanceOf,
    PrivateAttr,
    SerializationInfo,
    SerializerFunctionWrapHandler,
    computed_field,
    model_serializer,
    model_validator,
)
from pydantic.json_schema import SkipJsonSchema

__all__ = ["Result", "JointResult", "LinkResult", "LinkSamples", "Reaction", "CheckResult", "Stability"]


class _Out(BaseModel):
    model_config = ConfigDict(extra="forbid")


class LinkSamples(_Out):
    """Values along the link at increasing ``u`` (all lists of equal length).

    ``psi`` is the section rotation and ``theta = psi + gamma`` the tangent angle
    (equal without shear); ``M`` the bending moment ``EI/L (psi' - eta')``,
    ``N`` the axial force (tension > 0) and ``V`` the shear force.
    Inverse analyses add ``eta`` (the initial angle found) and ``x0``/``y0``
    (the initial shape)."""

    u: list[float]
    x: list[float]
    y: list[float]
    psi: list[float]
    theta: list[float]
    M: list[float]
    N: list[float]
    V: list[float]
    eta: list[float] | None = None
    x0: list[float] | None = None
    y0: list[float] | None = None
    stress: list[float] | None = None  # |M| c / I + |N| / A (links whose section gives the fibre distance c or h)


class FieldSource:
    """What computes the fields along the links of a solver-made result (``solver._output.LinkFields``)."""

    def get(self, i: int) -> tuple[LinkSamples, float, float | None]:
        """``(samples, max_abs_M, max_stress)`` of link ``i``."""
        raise NotImplementedError

    def __deepcopy__(self, memo: dict[int, Any]) -> FieldSource:
        return self  # computes each value once and never changes it: copies may share it


def _ratio(strength: float | None, stress: float | None) -> float | None:
    return strength / stress if strength is not None and stress is not None and stress > 0 else None


class LinkResult(_Out):
    """One link of a result: its model, end forces ``h, v`` and the fields along it.

    ``samples``, ``max_abs_M`` and ``max_stress`` come from an integration at
    33 or more points per link, done on first access (for all links of the
    result at once) or when the result is serialized; a result read back from
    JSON carries them as given."""

    id: str
    model: Literal["elastica", "extensible", "reissner", "thesis-shear", "rigid"]
    reason: str
    h: float
    v: float
    length: float
    segments: int
    steps: int
    undeformed: dict[str, list[float]]
    yield_strength: float | None = None    # the section's (given or from its material), stress units
    fatigue_strength: float | None = None  # the section's fully reversed endurance strength, stress units
    # the link fields: given (a result read back from JSON: inputs named samples, max_abs_M, max_stress),
    # or computed on first use from ``source`` = (a FieldSource, link index), which only the solver can
    # give (JSON cannot make the instance); plain excluded fields rather than private attributes, which
    # cost a Python call per instance
    samples_given: LinkSamples | None = Field(default=None, alias="samples", exclude=True, repr=False,
                                              description="required, unless the solver made the result")
    max_abs_M_given: float | None = Field(default=None, alias="max_abs_M", exclude=True, repr=False,
                                          description="required, unless the solver made the result")
    max_stress_given: float | None = Field(default=None, alias="max_stress", exclude=True, repr=False)
    source: SkipJsonSchema[tuple[InstanceOf[FieldSource], int] | None] = Field(default=None, exclude=True,
                                                                                 repr=False)

    @model_validator(mode="before")
    @classmethod
    def _derived(cls, data: Any) -> Any:
        """The safety factors of a dump are derived from its strengths and ``max_stress``: not inputs."""
        if isinstance(data, dict) and ("safety_factor" in data or "fatigue_safety_factor" in data):
            data = {k: v for k, v in data.items() if k not in ("safety_factor", "fatigue_safety_factor")}
        return data

    @model_validator(mode="after")
    def _fields_known(self) -> LinkResult:
        if self.source is None and (self.samples_given is None or self.max_abs_M_given is None):
            raise ValueError("a link result needs samples and max_abs_M")
        return self

    @model_serializer(mode="wrap")
    def _round_trip(self, handler: SerializerFunctionWrapHandler, info: SerializationInfo):  # type: ignore[no-untyped-def]
        """Round-trip dumps leave computed fields out; these are inputs too, so they stay in.

        (No return annotation: pydantic would take it for the serialized schema.)"""
        data = handler(self)
        if info.round_trip:
            samples, max_m, stress = self._link_fields()
            data["samples"] = samples.model_dump(mode="json" if info.mode_is_json() else "python", round_trip=True)
            data["max_abs_M"], data["max_stress"] = max_m, stress
        return data

    def _link_fields(self) -> tuple[LinkSamples, float, float | None]:
        if self.source is not None:
            fields, i = self.source
            d = self.__dict__
            d["samples_given"], d["max_abs_M_given"], d["max_stress_given"] = fields.get(i)
            d["source"] = None
        return self.samples_given, self.max_abs_M_given, self.max_stress_given  # type: ignore[return-value]

    @computed_field  # type: ignore[prop-decorator]
    @property
    def max_abs_M(self) -> float:
        """Largest bending moment magnitude over the samples."""
        return self._link_fields()[1]

    @computed_field  # type: ignore[prop-decorator]
    @property
    def max_stress(self) -> float | None:
        """Largest ``|M| c / I + |N| / A`` over the samples (links with a section giving the fibre distance)."""
        return self._link_fields()[2]

    @computed_field  # type: ignore[prop-decorator]
    @property
    def safety_factor(self) -> float | None:
        """``yield_strength / max_stress`` (None without a strength or a stress, or at zero stress)."""
        return _ratio(self.yield_strength, self.max_stress)

    @computed_field  # type: ignore[prop-decorator]
    @property
    def fatigue_safety_factor(self) -> float | None:
        """``fatigue_strength / max_stress``: against fully reversed cycling between this state and its mirror
        image (a conservative reading for a flexure cycled from the unloaded state)."""
        return _ratio(self.fatigue_strength, self.max_stress)

    @computed_field  # type: ignore[prop-decorator]
    @property
    def samples(self) -> LinkSamples:
        return self._link_fields()[0]

    def __eq__(self, other: object) -> bool:
        if not isinstance(other, LinkResult):
            return NotImplemented
        self._link_fields()
        other._link_fields()
        return self.__dict__ == other.__dict__

    __hash__ = None  # type: ignore[assignment]

    def __getstate__(self) -> dict[Any, Any]:
        self._link_fields()  # pickles carry the values, not the solver state behind them
        return super().__getstate__()


class JointResult(_Out):
    id: str
    x: float
    y: float
    dx: float
    dy: float
    rotation: float
    link_rotations: dict[str, float] = Field(default_factory=dict)


class Reaction(_Out):
    """Force and moment the support (ground, slider or actuator) applies to the joint."""

    joint: str
    Fx: float
    Fy: float
    M: float


class Stability(_Out):
    """Whether a static equilibrium is stable: the reduced Hessian of the potential energy
    (the second variation on the constraint manifold, prescribed motions held; see
    :mod:`solver._stability`).

    ``negative_modes`` counts its negative eigenvalues (0: stable); ``lowest_eigenvalue``
    is its lowest eigenvalue per unit ``int dpsi^2 ds`` (force units: a straight cantilever
    column under an axial load P has ``pi^2 EI / (4 L^2) - P``); ``critical`` marks a
    neutral equilibrium (lowest eigenvalue zero to the test's resolution)."""

    stable: bool
    negative_modes: int
    lowest_eigenvalue: float | None
    critical: bool = False


class CheckResult(_Out):
    key: str
    value: float
    min: float | None
    max: float | None
    ok: bool


class Result(_Out):
    """Outcome of :func:`solver.solve`.

    A solve that does not converge is a result with ``status = "failed"``,
    its ``message``, ``residual`` and ``iterations``; it is never an exception.
    With an error estimate, ``residual`` is that of the step-doubled grid's
    solution, and the reported values are the Richardson extrapolation of it
    and the verified grid's solution; ``error_estimate`` bounds their error.
    """

    name: str
    status: Literal["converged", "failed"]
    message: str
    residual: float
    iterations: int
    time: float
    method: str
    analysis: Literal["forward", "inverse"]
    tol: float
    error_estimate: float | None
    load_steps: int
    stability: Stability | None = Field(
        default=None, description="static forward results with solver.stability on: whether the equilibrium is "
        "stable; None for inverse analyses, failed solves, or models too large for the dense test")
    units: dict[str, str]
    joints: list[JointResult]
    links: list[LinkResult]
    reactions: list[Reaction]
    unknown_loads: dict[str, float] = Field(default_factory=dict)
    checks: list[CheckResult] = Field(default_factory=list)
    warnings: list[str] = Field(default_factory=list)
    _state: Any = PrivateAttr(default=None)
    _answer: Any = PrivateAttr(default=None)  # (z (n,), E (l, 10)) scaled, of the reported answer

    def __eq__(self, other: object) -> bool:
        """Equal values (the private solver state for warm starts does not count)."""
        if not isinstance(other, Result):
            return NotImplemented
        return type(self) is type(other) and self.__dict__ == other.__dict__

    __hash__ = None  # type: ignore[assignment]

    def compute_link_fields(self) -> Result:
        """Compute the fields along the links now (they are computed on first use otherwise), e.g. in a
        worker thread before the result is serialized elsewhere; returns the result."""
        for ln in self.links:
            ln._link_fields()
        return self

    @property
    def converged(self) -> bool:
        return self.status == "converged"

    @property
    def checks_ok(self) -> bool:
        return all(c.ok for c in self.checks)

    def joint(self, jid: str) -> JointResult:
        for j in self.joints:
            if j.id == jid:
                return j
        raise KeyError(jid)

    def link(self, lid: str) -> LinkResult:
        for ln in self.links:
            if ln.id == lid:
                return ln
        raise KeyError(lid)

    def summary(self) -> str:
        """A few human-readable lines."""
        lines = [
            f"{self.name}: {self.status} ({self.message}) in {self.iterations} iterations, "
            f"{self.load_steps} load steps, {self.time * 1e3:.2f} ms; residual {self.residual:.2e}, "
            f"error estimate {self.error_estimate if self.error_estimate is None else f'{self.error_estimate:.1e}'} "
            f"(tol {self.tol:.0e}), method {self.method}"
        ]
        lu, fu = self.units["length"], self.units["force"]
        if self.stability is not None:
            stb = self.stability
            low = "" if stb.lowest_eigenvalue is None else f", lowest eigenvalue {stb.lowest_eigenvalue:.6g} {fu}"
            word = ("stable" if stb.stable else "CRITICAL (neutral)" if stb.critical else
                    f"UNSTABLE ({stb.negative_modes} negative mode{'s' if stb.negative_modes != 1 else ''})")
            lines.append(f"  stability: {word}{low}")
        for j in self.joints:
            lines.append(f"  joint {j.id:>6}: x={j.x:.6g} y={j.y:.6g} {lu}  dx={j.dx:.6g} dy={j.dy:.6g} {lu}  "
                         f"rot={j.rotation:.6g} rad")
        for ln in self.links:
            extra = f" max stress={ln.max_stress:.4g} {fu}/{lu}^2" if ln.max_stress is not None else ""
            if ln.safety_factor is not None:
                extra += f" safety factor={ln.safety_factor:.3g}" + (" (YIELDS)" if ln.safety_factor < 1 else "")
            lines.append(f"  link  {ln.id:>6}: {ln.model:<10} h={ln.h:.6g} v={ln.v:.6g} {fu}  "
                         f"max|M|={ln.max_abs_M:.4g} {fu}*{lu}{extra}")
        for r in self.reactions:
            lines.append(f"  reaction {r.joint:>4}: Fx={r.Fx:.6g} Fy={r.Fy:.6g} {fu}  M={r.M:.6g} {fu}*{lu}")
        for k, v in self.unknown_loads.items():
            lines.append(f"  found load {k} = {v:.6g}")
        for c in self.checks:
            lines.append(f"  check {c.key}: {c.value:.6g} in [{c.min}, {c.max}] -> {'ok' if c.ok else 'VIOLATED'}")
        for w in self.warnings:
            lines.append(f"  warning: {w}")
        return "\n".join(lines)
