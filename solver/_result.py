"""Result of a solve: JSON-ready pydantic models (all values in the spec's units)."""

from __future__ import annotations

from typing import Any, Literal, TypeVar

from pydantic import BaseModel, ConfigDict, Field, PrivateAttr

__all__ = ["Result", "JointResult", "LinkResult", "LinkSamples", "Reaction", "CheckResult", "trusted"]

_M = TypeVar("_M", bound=BaseModel)


def trusted(cls: type[_M], **values: Any) -> _M:
    """An instance of ``cls`` from values the solver computed itself: no validation.

    What :meth:`BaseModel.model_construct` does, without its per-field
    bookkeeping (a result has dozens of these objects; this is ~3x cheaper).
    Every field must be given; ``tests/test_result.py`` checks that the
    instances equal validated ones and serialize the same."""
    layout = _LAYOUTS.get(cls)
    if layout is None:
        private = cls.__private_attributes__
        layout = _LAYOUTS[cls] = (tuple(cls.__pydantic_fields__), {k: a.get_default() for k, a in private.items()}
                                  if private else None)
    names, private_defaults = layout
    obj = cls.__new__(cls)
    _set(obj, "__dict__", {k: values[k] for k in names})  # field order: what serialization and repr follow
    _set(obj, "__pydantic_fields_set__", set(names))
    _set(obj, "__pydantic_extra__", None)
    _set(obj, "__pydantic_private__", dict(private_defaults) if private_defaults is not None else None)
    return obj


_LAYOUTS: dict[type, tuple[tuple[str, ...], dict[str, Any] | None]] = {}
_set = object.__setattr__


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


class LinkResult(_Out):
    id: str
    model: Literal["elastica", "timoshenko", "rigid"]
    reason: str
    h: float
    v: float
    length: float
    segments: int
    steps: int
    max_abs_M: float
    max_stress: float | None = None
    samples: LinkSamples
    undeformed: dict[str, list[float]]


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
    units: dict[str, str]
    joints: list[JointResult]
    links: list[LinkResult]
    reactions: list[Reaction]
    unknown_loads: dict[str, float] = Field(default_factory=dict)
    checks: list[CheckResult] = Field(default_factory=list)
    warnings: list[str] = Field(default_factory=list)
    _state: Any = PrivateAttr(default=None)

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
        for j in self.joints:
            lines.append(f"  joint {j.id:>6}: x={j.x:.6g} y={j.y:.6g} {lu}  dx={j.dx:.6g} dy={j.dy:.6g} {lu}  "
                         f"rot={j.rotation:.6g} rad")
        for ln in self.links:
            extra = f" max stress={ln.max_stress:.4g} {fu}/{lu}^2" if ln.max_stress is not None else ""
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
