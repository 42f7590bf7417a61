"""The Newmark family of the thesis' Eq. 3.11 as data, and its update of the nodes' motion.

With ``(a1, a2)`` (``gamma = a1``, ``beta = a2 / 2``), a step ``dt`` and mass-proportional damping
``sigma`` (Eq. 3.8), the acceleration and velocity at ``t + dt`` of a node at ``q`` are::

    a  = c0 (q - q_k) - c1 v_k - c2 a_k,      c0 = 2 / (a2 dt^2), c1 = 2 / (a2 dt), c2 = 1 / a2 - 1
    v  = v_k + dt ((1 - a1) a_k + a1 a)
    a + sigma v = alpha (q - q_k) + beta,     alpha = c0 (1 + sigma a1 dt)

``beta`` holds everything known from step ``k`` (:meth:`NewmarkStep.beta`); the increment ``q - q_k``
keeps a short step's digits.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

__all__ = ["NewmarkStep", "SCHEMES"]

SCHEMES: dict[str, tuple[float, float]] = {
    "average acceleration": (0.5, 0.5),  # trapezoidal: unconditionally stable, no numerical damping
    "linear acceleration": (0.5, 1.0 / 3.0),  # conditionally stable (shown for reference; the spec refuses it)
    "thesis (sigma 0.005)": (0.505, 0.5 * 1.005**2),
}
"""Named ``(a1, a2)`` pairs."""


@dataclass(frozen=True)
class NewmarkStep:
    """The coefficients of one time step.

    Parameters
    ----------
    dt : float
        Step (s).
    a1, a2 : float
        Newmark parameters.
    sigma : float
        Mass-proportional damping (1/s).
    """

    dt: float
    a1: float
    a2: float
    sigma: float = 0.0

    @property
    def c0(self) -> float:
        return 2.0 / (self.a2 * self.dt**2)

    @property
    def alpha(self) -> float:
        """Coefficient of the position in ``a + sigma v``."""
        return self.c0 * (1.0 + self.sigma * self.a1 * self.dt)

    def beta(self, v: np.ndarray, a: np.ndarray) -> np.ndarray:
        """The known part of ``a + sigma v`` at ``t + dt`` (besides ``alpha (q - q_k)``) from the velocity and
        acceleration at ``t``."""
        c1 = 2.0 / (self.a2 * self.dt)
        c2 = 1.0 / self.a2 - 1.0
        a_hist = -c1 * v - c2 * a
        v_hist = v + (1.0 - self.a1) * self.dt * a
        return (1.0 + self.sigma * self.a1 * self.dt) * a_hist + self.sigma * v_hist

    def update(self, q_new: np.ndarray, q: np.ndarray, v: np.ndarray, a: np.ndarray
               ) -> tuple[np.ndarray, np.ndarray]:
        """Velocity and acceleration at ``t + dt`` of nodes that moved from ``q`` to ``q_new``."""
        c1 = 2.0 / (self.a2 * self.dt)
        c2 = 1.0 / self.a2 - 1.0
        a_new = self.c0 * (q_new - q) - c1 * v - c2 * a
        v_new = v + self.dt * ((1.0 - self.a1) * a + self.a1 * a_new)
        return v_new, a_new
