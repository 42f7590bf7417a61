"""Initial link geometry: the intrinsic angle ``eta(u)``, its derivative, and closure.

Every shape gives a relative angle ``eta_rel(u)``; the absolute initial angle is
``eta(u) = phi0 + eta_rel(u)`` and the undeformed centre line is
``z(u) = z_start + L * int_0^u exp(i eta) du`` (complex notation).  A link
closes when ``z(1)`` is its end joint.  In the ``"chord"`` frame ``phi0`` is
chosen so the end direction is right and only the length must match; in the
``"global"`` frame ``eta`` is absolute and both components must match.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass, field

import numpy as np
from numpy.polynomial import polynomial as P

from ._expr import parse_formula
from ._spec import Link, SpecError

__all__ = ["LinkGeometry", "build_geometry", "gauss_legendre_panels", "taper_law"]

ArrayFn = Callable[[np.ndarray], np.ndarray]

_GL_NODES, _GL_WEIGHTS = np.polynomial.legendre.leggauss(12)
CLOSURE_PANELS = 48


def gauss_legendre_panels(a: np.ndarray, b: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Gauss-Legendre nodes and weights on each interval ``[a_k, b_k]``.

    Returns
    -------
    nodes, weights : ndarray, shape (K, 12)
    """
    a = np.asarray(a, dtype=float)[:, None]
    b = np.asarray(b, dtype=float)[:, None]
    half = 0.5 * (b - a)
    return a + half * (_GL_NODES[None, :] + 1.0), half * _GL_WEIGHTS[None, :]


def _direction_integral(eta: ArrayFn, u_edges: np.ndarray) -> np.ndarray:
    """``int_{u_k}^{u_{k+1}} exp(i eta(u)) du`` for consecutive edges, shape (K-1,)."""
    nodes, weights = gauss_legendre_panels(u_edges[:-1], u_edges[1:])
    return np.sum(weights * np.exp(1j * eta(nodes)), axis=1)


@dataclass
class LinkGeometry:
    """Undeformed geometry of one link (SI units).

    Attributes
    ----------
    length : float
        Arc length L.
    phi0 : float
        Offset so that ``eta(u) = phi0 + eta_rel(u)``.
    start : complex
        Start joint position.
    warnings : list of str
        Adjustments made to close the shape.
    """

    length: float
    phi0: float
    eta_rel: ArrayFn
    deta: ArrayFn
    start: complex
    kind: str
    warnings: list[str] = field(default_factory=list)

    def eta(self, u: np.ndarray) -> np.ndarray:
        """Absolute initial angle, same shape as ``u``."""
        return self.phi0 + self.eta_rel(np.asarray(u, dtype=float))

    def positions(self, u: np.ndarray) -> np.ndarray:
        """Undeformed centre line ``x + i y`` at increasing ``u`` (complex, same shape)."""
        u = np.asarray(u, dtype=float)
        edges = np.concatenate([[0.0], u])
        seg = _direction_integral(self.eta, edges)
        return self.start + self.length * np.cumsum(seg)


def _relative_shape(link: Link, path: str) -> tuple[ArrayFn, ArrayFn, str]:
    shape = link.shape
    if shape.type == "straight":
        return (lambda u: np.zeros_like(u)), (lambda u: np.zeros_like(u)), "straight"
    if shape.type == "arc":
        rho = shape.sweep
        return (lambda u: rho * (u - 0.5)), (lambda u: np.full_like(u, rho)), "arc"
    if shape.type == "fourier":
        c = np.asarray(shape.sine, dtype=float)
        k = 2.0 * np.pi * np.arange(1, len(c) + 1)

        def eta_f(u: np.ndarray) -> np.ndarray:
            return np.sin(np.multiply.outer(u, k)) @ c

        def deta_f(u: np.ndarray) -> np.ndarray:
            return np.cos(np.multiply.outer(u, k)) @ (c * k)

        return eta_f, deta_f, "fourier"
    if shape.type == "poly":
        a = np.asarray(shape.coeffs, dtype=float)
        da = P.polyder(a) if len(a) > 1 else np.zeros(1)
        return (lambda u: P.polyval(u, a)), (lambda u: P.polyval(u, da)), "poly"
    if shape.type == "expr":
        f = parse_formula(shape.eta)
        return f, f.derivative, "expr"
    raise SpecError([(f"{path}.shape", f"unsupported shape {shape.type!r}")])  # pragma: no cover


def _points_shape(link: Link, start: complex, end: complex) -> tuple[ArrayFn, ArrayFn, float]:
    xy = link.shape.xy  # type: ignore[union-attr]
    pts: np.ndarray = np.array([start, *(complex(x, y) for x, y in xy), end], dtype=complex)
    steps = np.abs(np.diff(pts))
    if np.any(steps == 0.0):
        raise ValueError("consecutive points coincide; remove duplicates (the joints are the first and last points)")
    t = np.concatenate([[0.0], np.cumsum(steps)])
    from scipy.interpolate import CubicSpline  # (imported here: only spline shapes need it, and it is slow)

    spline = CubicSpline(t, np.column_stack([pts.real, pts.imag]), bc_type="not-a-knot")
    tt = np.linspace(0.0, t[-1], 4001)
    d = spline(tt, 1)
    speed = np.hypot(d[:, 0], d[:, 1])
    s = np.concatenate([[0.0], np.cumsum(0.5 * (speed[1:] + speed[:-1]) * np.diff(tt))])
    theta = np.unwrap(np.arctan2(d[:, 1], d[:, 0]))
    total = float(s[-1])
    pick = slice(None, None, 20)
    angle = CubicSpline(s[pick] / total, theta[pick])
    deriv = angle.derivative()
    return (lambda u: angle(u)), (lambda u: deriv(u)), total


def build_geometry(link: Link, start: complex, end: complex, closure_tol: float, path: str,
                   adjust: bool = True) -> LinkGeometry:
    """Resolve a link's undeformed geometry and check that it closes.

    Parameters
    ----------
    link : Link
    start, end : complex
        Joint positions in SI units.
    closure_tol : float
        Largest relative mismatch ``|z(1) - end| / chord`` that is silently
        repaired (length scaled, angle offset); larger ones are errors.
    path : str
        Field path of the link, for messages (``links[3]``).
    adjust : bool
        Repair small mismatches (forward); inverse problems keep the given length.

    Raises
    ------
    SpecError
        When the shape does not close onto the end joint: the message says
        where its end lands and how to fix it.
    """
    chord = end - start
    warnings: list[str] = []
    given_len: float | None
    if link.shape.type == "points":
        try:
            eta_rel, deta, given_len = _points_shape(link, start, end)
        except ValueError as exc:
            raise SpecError([(f"{path}.shape.xy", str(exc))]) from None
        kind, frame = "points", "global"
        if link.length is not None:
            given_len = link.length
    else:
        eta_rel, deta, kind = _relative_shape(link, path)
        frame = link.eta_frame
        given_len = link.length
    integral = complex(np.sum(_direction_integral(eta_rel, np.linspace(0.0, 1.0, CLOSURE_PANELS + 1))))
    if abs(integral) < 1e-9:
        raise SpecError([(f"{path}.shape", "this shape ends where it starts (zero chord); it cannot join two joints")])
    closing_len = abs(chord) / abs(integral)
    if frame == "chord":
        phi0 = float(np.angle(chord) - np.angle(integral))
    else:
        phi0 = 0.0
    length = closing_len if given_len is None else given_len
    landed = start + length * integral * np.exp(1j * phi0)
    miss = abs(landed - end)
    if miss > closure_tol * abs(chord):
        hint = (
            f"omit 'length' to have it computed ({closing_len:.6g})"
            if frame == "chord"
            else "change the shape or the joint positions, or use \"eta_frame\": \"chord\""
        )
        raise SpecError(
            [
                (
                    f"{path}.shape" if given_len is None or frame == "global" else f"{path}.length",
                    f"the shape does not close onto its end joint {link.end}: with length {length:.6g} its end "
                    f"lands at ({landed.real:.6g}, {landed.imag:.6g}), {miss:.3g} from the joint at "
                    f"({end.real:.6g}, {end.imag:.6g}); {hint}",
                )
            ]
        )
    if adjust and miss > 1e-12 * abs(chord):
        new_phi0 = float(np.angle(chord) - np.angle(integral))
        if given_len is not None and abs(closing_len - given_len) > 1e-6 * given_len:
            warnings.append(
                f"link {link.id}: length {given_len:.8g} adjusted to {closing_len:.8g} so the shape closes "
                f"onto {link.end}"
            )
        if abs(new_phi0 - phi0) > 1e-6:
            warnings.append(f"link {link.id}: shape rotated by {new_phi0 - phi0:.3g} rad so it closes onto {link.end}")
        phi0, length = new_phi0, closing_len
    return LinkGeometry(length=length, phi0=phi0, eta_rel=eta_rel, deta=deta, start=start, kind=kind, warnings=warnings)


def taper_law(link: Link, path: str) -> ArrayFn | None:
    """``I(u) / I(0)`` of a link, or None when uniform.

    Raises
    ------
    SpecError
        When the law is not positive on ``0 <= u <= 1`` or not 1 at ``u = 0``.
    """
    if link.taper is None:
        return None
    if isinstance(link.taper, str):
        formula = parse_formula(link.taper)
        law: ArrayFn = formula
    else:
        end_ratio = float(link.taper)

        def law(u: np.ndarray) -> np.ndarray:
            return 1.0 + (end_ratio - 1.0) * np.asarray(u, dtype=float)

    probe = law(np.linspace(0.0, 1.0, 401))
    if not np.all(probe > 0):
        raise SpecError([(f"{path}.taper", "I(u)/I(0) must stay > 0 for 0 <= u <= 1")])
    if abs(probe[0] - 1.0) > 1e-9:
        raise SpecError(
            [(f"{path}.taper", f"I(u)/I(0) must equal 1 at u = 0 (it is {probe[0]:.6g}); EI is the value at u = 0")]
        )
    return law
