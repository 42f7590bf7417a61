"""Distributed loads along links: dead line loads, self-weight and follower pressure.

A link's internal force ``n(u) = (h(u), v(u))`` (the force the part beyond ``u``
exerts on the part before it) is no longer constant under a load ``p`` per
length: ``n' = -L p``.  With ``q`` the link's load factor (an extra unknown
of the GCM held at ``q = lam`` by its own row, so that load steps, tangents
and sweeps treat it like any joint load) and ``(h, v) = n(0)``::

    n(u) = (h, v) + q H(u) + q P (y(u) - y(0), -(x(u) - x(0)))
    H(u) = -L int_0^u p_dead(u') du'                 (dead: fixed direction, given or rho A g)
    P    = follower pressure along the left normal (-sin th, cos th) of the deformed centre line

(the pressure term integrates ``P (-dy, dx)`` exactly, also when the centre line
stretches: the pressure acts per deformed length).  All values are scaled
(forces by ``F_ref``, lengths by ``L_ref``).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from ._expr import parse_formula
from ._shapes import gauss_legendre_panels
from ._spec import Link, Spec
from ._units import UnitSystem

__all__ = ["LineLoadData", "line_load_data", "rigid_load_moment", "end_force_change"]

_PROFILE_PANELS = 64  # Gauss panels of the cumulative integral H(u) (12 points each)


@dataclass(frozen=True)
class LineLoadData:
    """The distributed load of one link (scaled units).

    Attributes
    ----------
    ell : float
        Scaled link length.
    pressure : float
        Follower pressure ``P`` (force per length along the left normal; 0: none).
    dead : bool
        Whether a dead part ``H`` is present.
    total : float
        ``L int |p| du`` plus ``L |P|``: the load's magnitude (for step-size estimates).
    what : str
        What the load is made of, for messages (``"self-weight 0.1 N/m, line load"``).
    """

    ell: float
    pressure: float
    dead: bool
    total: float
    what: str
    _edges: np.ndarray
    _cum: np.ndarray       # (panels + 1,) complex: H at the panel edges
    _px: object
    _py: object

    def density(self, u: np.ndarray) -> np.ndarray:
        """Dead load per length ``p(u)`` (complex ``px + i py``, scaled), shape of ``u``."""
        u = np.asarray(u, dtype=float)
        return self._px(u) + 1j * self._py(u)  # type: ignore[operator]

    def H(self, u: np.ndarray) -> np.ndarray:
        """``H(u) = -L int_0^u p du'`` (complex, scaled force), shape of ``u``."""
        u = np.clip(np.asarray(u, dtype=float), 0.0, 1.0)
        if not self.dead:
            return np.zeros(u.shape, dtype=complex)
        flat = u.ravel()
        k = np.clip(np.searchsorted(self._edges, flat, side="right") - 1, 0, self._edges.size - 2)
        nodes, weights = gauss_legendre_panels(self._edges[k], flat)
        part = -self.ell * np.sum(weights * self.density(nodes), axis=1)
        return (self._cum[k] + part).reshape(u.shape)


def _component(value: float | str | None, factor: float):  # noqa: ANN202 - returns a vectorized function
    if value is None:
        return lambda u: np.zeros_like(u, dtype=float)
    if isinstance(value, str):
        f = parse_formula(value)
        return lambda u: factor * f(u)
    v = float(value) * factor
    return lambda u: np.full_like(u, v, dtype=float)


def line_load_data(spec: Spec, link: Link, units: UnitSystem, ell: float, L_ref: float, F_ref: float
                   ) -> LineLoadData | None:
    """The distributed load of ``link`` from its ``line_load`` and ``section.rho`` with ``spec.gravity``
    (None when it has neither).  ``ell`` is its scaled length; ``L_ref`` (m) and ``F_ref`` (N) the scales."""
    ll = link.line_load
    sec = link.section
    weight = None
    if spec.gravity is not None and sec is not None and sec.rho is not None and sec.area is not None:
        area = sec.area * units.length**2  # m^2
        weight = (sec.rho * area * spec.gravity[0], sec.rho * area * spec.gravity[1])  # N/m
    if ll is None and weight is None:
        return None
    per_length = units.force / units.length * L_ref / F_ref  # spec force/length -> scaled
    si_per_length = L_ref / F_ref                            # N/m -> scaled
    fx = _component(ll.qx if ll else None, per_length)
    fy = _component(ll.qy if ll else None, per_length)
    wx, wy = (weight[0] * si_per_length, weight[1] * si_per_length) if weight else (0.0, 0.0)

    def px(u: np.ndarray) -> np.ndarray:
        return fx(u) + wx

    def py(u: np.ndarray) -> np.ndarray:
        return fy(u) + wy

    dead = (ll is not None and (ll.qx is not None or ll.qy is not None)) or (weight is not None and any(weight))
    pressure = float(ll.normal) * per_length if ll is not None and ll.normal is not None else 0.0
    edges = np.linspace(0.0, 1.0, _PROFILE_PANELS + 1)
    nodes, weights = gauss_legendre_panels(edges[:-1], edges[1:])
    p = px(nodes) + 1j * py(nodes)
    cum = np.concatenate([[0.0], np.cumsum(-ell * np.sum(weights * p, axis=1))])
    total = float(ell * np.sum(weights * np.abs(p))) + ell * abs(pressure)
    parts = []
    if weight is not None:
        parts.append(f"self-weight {np.hypot(*weight) * units.length / units.force:.6g} "
                     f"{spec.units.force}/{spec.units.length}")
    if ll is not None and (ll.qx is not None or ll.qy is not None):
        parts.append("dead line load")
    if pressure:
        parts.append("follower pressure")
    return LineLoadData(ell, pressure, bool(dead), total, ", ".join(parts), edges, cum, px, py)


def rigid_load_moment(ln, u: np.ndarray) -> np.ndarray:  # noqa: ANN001 - a solver._model.LinkData
    """``C(u) = int_0^u conj(H) r0' du'`` (complex, shape of ``u`` increasing) of a rigid link with a line load,
    ``r0' = L exp(i eta)`` its undeformed tangent: turned by ``rot``, the load adds ``q Im(exp(i rot) C(u))``
    to the moment ``m(u) - m(0)`` and ``q Re(exp(i rot) C(1))`` to its rotational stiffness.  Zeros without
    a load."""
    u = np.asarray(u, dtype=float)
    if ln.line is None or not ln.line.dead:
        return np.zeros(u.shape, dtype=complex)
    edges = np.concatenate([[0.0], u.ravel()])
    nodes, weights = gauss_legendre_panels(edges[:-1], edges[1:])
    vals = np.conj(ln.line.H(nodes)) * ln.ell * np.exp(1j * ln.geom.eta(nodes))
    return np.cumsum(np.sum(weights * vals, axis=1)).reshape(u.shape)


def end_force_change(model, z: np.ndarray, E: np.ndarray) -> np.ndarray:  # noqa: ANN001 - a solver._model.Model
    """``n(1) - n(0)`` (l, 2) of every link (zero without a line load) at the unknowns ``z`` with link end
    quantities ``E`` (l, 10): ``q H(1) + q P (y1 - y0, -(x1 - x0))``."""
    out = np.zeros((len(model.links), 2))
    nl = len(model.links)
    for ln in model.links:
        if ln.line is None:
            continue
        i = ln.index
        q = float(z[6 * nl + ln.q_extra])
        d = q * complex(ln.line.H(np.array([1.0]))[0])
        if ln.line.pressure:
            d += q * ln.line.pressure * ((E[i, 7] - E[i, 3]) - 1j * (E[i, 6] - E[i, 2]))
        out[i] = (d.real, d.imag)
    return out
