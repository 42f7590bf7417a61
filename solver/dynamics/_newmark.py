"""The Newmark family of the thesis' Eq. 3.11 as data, with Bossak's alpha, and its update of the nodes' motion.

With ``(a1, a2)`` (``gamma = a1``, ``beta = a2 / 2``), a step ``dt`` and mass-proportional damping
``sigma`` (Eq. 3.8), the acceleration and velocity at ``t + dt`` of a node at ``q`` are::

    a  = c0 (q - q_k) - c1 v_k - c2 a_k,      c0 = 2 / (a2 dt^2), c1 = 2 / (a2 dt), c2 = 1 / a2 - 1
    v  = v_k + dt ((1 - a1) a_k + a1 a)

and the inertia of the equations of motion at ``t + dt`` is taken at Bossak's weighted acceleration
(Wood, Bossak and Zienkiewicz 1980; ``alpha_m = 0`` is Newmark's rule)::

    (1 - alpha_m) a + alpha_m a_k + sigma v = alpha (q - q_k) + beta,   alpha = c0 (1 - alpha_m + sigma a1 dt)

``beta`` holds everything known from step ``k`` (:meth:`NewmarkStep.beta`); the increment ``q - q_k``
keeps a short step's digits.  Bossak's scheme from the spectral radius ``rho_inf`` at infinite frequency
(:meth:`Scheme.bossak`) is second-order accurate and unconditionally stable (on a linear system), and damps
the frequencies the step does not resolve, down to ``rho_inf`` per step, with little damping of those it
resolves: what a large-amplitude motion with a long step needs, where the average acceleration rule
(``rho_inf = 1``) lets energy flow into the unresolved modes and diverges.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

__all__ = ["NewmarkStep", "Scheme", "SCHEMES"]


@dataclass(frozen=True)
class Scheme:
    """A member of the family: Newmark's ``(a1, a2)`` and Bossak's ``alpha_m`` (0 for Newmark's rule)."""

    a1: float
    a2: float
    alpha_m: float = 0.0

    @classmethod
    def bossak(cls, rho_inf: float) -> Scheme:
        """Bossak's scheme of spectral radius ``rho_inf`` (0 to 1) at infinite frequency:
        ``alpha_m = (rho_inf - 1) / (rho_inf + 1)``, ``a1 = 1/2 - alpha_m``, ``a2 = (1 - alpha_m)^2 / 2``."""
        am = (rho_inf - 1.0) / (rho_inf + 1.0)
        return cls(0.5 - am, 0.5 * (1.0 - am) ** 2, am)

    def step(self, dt: float, sigma: float = 0.0) -> NewmarkStep:
        """The coefficients of a step ``dt`` with mass damping ``sigma``."""
        return NewmarkStep(dt, self.a1, self.a2, sigma, self.alpha_m)

    def describe(self) -> str:
        """For messages: ``Newmark, a1 = ..., a2 = ...`` or ``Bossak, alpha_m = ..., a1 = ..., a2 = ...``."""
        pair = f"a1 = {self.a1:.4g}, a2 = {self.a2:.4g}"
        return f"Bossak, alpha_m = {self.alpha_m:.4g}, {pair}" if self.alpha_m else f"Newmark, {pair}"


SCHEMES: dict[str, Scheme] = {
    "average acceleration": Scheme(0.5, 0.5),  # trapezoidal: unconditionally stable, no numerical damping
    "linear acceleration": Scheme(0.5, 1.0 / 3.0),  # conditionally stable (for reference; the spec refuses it)
    "thesis (sigma 0.005)": Scheme(0.505, 0.5 * 1.005**2),
    "Bossak (rho_inf 0.9)": Scheme.bossak(0.9),  # damps what the step does not resolve (rho_inf 0.9 per step)
}
"""Named schemes."""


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
    alpha_m : float
        Bossak's weight of the step's start acceleration in the inertia (0: Newmark).
    """

    dt: float
    a1: float
    a2: float
    sigma: float = 0.0
    alpha_m: float = 0.0

    @property
    def c0(self) -> float:
        return 2.0 / (self.a2 * self.dt**2)

    @property
    def alpha(self) -> float:
        """Coefficient of the position in the inertia ``(1 - alpha_m) a + alpha_m a_k + sigma v``."""
        return self.c0 * (1.0 - self.alpha_m + self.sigma * self.a1 * self.dt)

    def beta(self, v: np.ndarray, a: np.ndarray) -> np.ndarray:
        """The known part of the inertia at ``t + dt`` (besides ``alpha (q - q_k)``) from the velocity and
        acceleration at ``t``."""
        c1 = 2.0 / (self.a2 * self.dt)
        c2 = 1.0 / self.a2 - 1.0
        a_hist = -c1 * v - c2 * a
        v_hist = v + (1.0 - self.a1) * self.dt * a
        return ((1.0 - self.alpha_m + self.sigma * self.a1 * self.dt) * a_hist + self.alpha_m * a
                + self.sigma * v_hist)

    def update(self, q_new: np.ndarray, q: np.ndarray, v: np.ndarray, a: np.ndarray
               ) -> tuple[np.ndarray, np.ndarray]:
        """Velocity and acceleration at ``t + dt`` of nodes that moved from ``q`` to ``q_new``."""
        c1 = 2.0 / (self.a2 * self.dt)
        c2 = 1.0 / self.a2 - 1.0
        a_new = self.c0 * (q_new - q) - c1 * v - c2 * a
        v_new = v + self.dt * ((1.0 - self.a1) * a + self.a1 * a_new)
        return v_new, a_new
