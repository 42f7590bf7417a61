"""Spec parts of a dynamic analysis (thesis Ch. 3-4): the time grid, the Newmark parameters, damping,
and load values that vary in time.

A leaf module below :mod:`solver._spec`: time is in seconds whatever the spec's units (like ``rho``
and ``gravity``).
"""

from __future__ import annotations

import math
from typing import Annotated, Any

import numpy as np
from pydantic import Field, model_validator

from ._base import SpecModel
from ._expr import ExprError, Formula, parse_formula

__all__ = ["TimeTable", "TimeGrid", "Newmark", "Damping", "InitialVelocity", "TimeFunction", "time_function",
           "MAX_TIME_STEPS", "DEFAULT_SIGMA", "TIME_FIELDS"]

MAX_TIME_STEPS = 200_000  # time steps of one simulation, at most
MAX_TABLE_POINTS = 10_000
DEFAULT_SIGMA = 0.005     # the thesis' amplitude decay factor (Ch. 4): a1 = a2 = 0.505
TIME_FIELDS = ("Fx", "Fy", "M", "dx", "dy", "rotation")  # load fields that may vary in time


class TimeTable(SpecModel):
    """A value that varies piecewise linearly in time: ``value[k]`` at ``t[k]`` (s, increasing), constant
    before the first and after the last point (the thesis' Eqs. 4.4 and 4.5 are such tables)."""

    t: Annotated[list[float], Field(min_length=1, max_length=MAX_TABLE_POINTS)]
    value: Annotated[list[float], Field(min_length=1, max_length=MAX_TABLE_POINTS)]

    @model_validator(mode="after")
    def _shape(self) -> TimeTable:
        if len(self.t) != len(self.value):
            raise ValueError(f"t has {len(self.t)} points and value {len(self.value)}: give one value per time")
        if any(b <= a for a, b in zip(self.t, self.t[1:], strict=False)):
            raise ValueError("the times t must increase strictly, e.g. [0, 0.5, 0.7, 1.2]")
        return self


class TimeFunction:
    """A load value as a function of time: a table or a whitelisted formula in ``t``.

    Parameters
    ----------
    source : TimeTable or Formula
    """

    def __init__(self, source: TimeTable | Formula):
        self.source = source

    def __call__(self, t: float | np.ndarray) -> np.ndarray:
        """The value at ``t`` (s), same shape as ``t``."""
        tt = np.asarray(t, dtype=float)
        if isinstance(self.source, TimeTable):
            return np.interp(tt, self.source.t, self.source.value)
        return self.source(tt)


def time_function(value: Any, where: str, end: float = 1.0) -> TimeFunction:
    """Parse a load value given as a formula in ``t`` or a table ``{"t": [...], "value": [...]}``.

    Parameters
    ----------
    value : str or dict or TimeTable
    where : str
        The field, for the error message.
    end : float, optional
        The formula must be finite on ``0 <= t <= end``.

    Raises
    ------
    ValueError
        Naming ``where`` and saying what is wrong.
    """
    if isinstance(value, TimeTable):
        return TimeFunction(value)
    if isinstance(value, dict):
        return TimeFunction(TimeTable.model_validate(value))
    if isinstance(value, str):
        try:
            return TimeFunction(parse_formula(value, "t", (0.0, max(end, 1e-12))))
        except ExprError as exc:
            raise ValueError(f"{where}: {exc}") from None
    raise ValueError(f"{where}: give a number, a formula in t such as \"0.02*t\", or a table "
                     '{"t": [0, 0.5], "value": [0, 0.01]}')


class TimeGrid(SpecModel):
    """Time stepping: ``end`` and ``step`` in s (fixed steps are evened out to ``end / ceil(end / step)``, so that
    the last one is not a sliver); every ``output_every``-th step is an output frame.

    ``tol`` (optional) makes the steps adaptive: each step's local error estimate (Zienkiewicz and Xie's
    ``(beta - 1/6) dt^2 |a_k+1 - a_k|`` over the mass nodes, relative to the model's reference length)
    stays below it; ``step`` is then the first and the largest step."""

    end: Annotated[float, Field(gt=0)]
    step: Annotated[float, Field(gt=0)]
    output_every: Annotated[int, Field(ge=1, le=100_000)] = 1
    tol: Annotated[float, Field(gt=0, le=0.1)] | None = None

    @model_validator(mode="after")
    def _count(self) -> TimeGrid:
        n = self.end / self.step
        if not math.isfinite(n) or n > MAX_TIME_STEPS:
            raise ValueError(f"end / step = {n:.3g} time steps; at most {MAX_TIME_STEPS}: take a larger step or "
                             "a shorter end")
        return self

    @property
    def steps(self) -> int:
        """Number of time steps (the last one may end exactly at ``end``)."""
        return max(1, int(math.ceil(self.end / self.step - 1e-9)))


class Newmark(SpecModel):
    """The time integrator: Newmark parameters of the thesis' Eq. 3.11, ``(a1, a2)`` (``gamma = a1``,
    ``beta = a2 / 2`` in the usual notation), or the amplitude decay factor ``sigma`` with ``a1 = 1/2 + sigma``,
    ``a2 = (1 + sigma)^2 / 2`` (Zienkiewicz; default 0.005 as in Ch. 4), or Bossak's scheme (Wood, Bossak and
    Zienkiewicz's alpha method) by its spectral radius ``rho_inf`` at infinite frequency (0 to 1):
    ``alpha_m = (rho_inf - 1) / (rho_inf + 1)``, ``a1 = 1/2 - alpha_m``, ``a2 = (1 - alpha_m)^2 / 2``.
    ``sigma = 0`` (or ``rho_inf = 1``) is the average acceleration (trapezoidal) rule, which conserves the
    energy of a linear system.  A ``sigma`` damps every frequency and makes the rule first-order accurate;
    Bossak's stays second-order and damps the frequencies a step does not resolve: take ``rho_inf`` 0.8-0.9
    for a large-amplitude motion at a long step (Ex. I.1 at the thesis' 0.01 s)."""

    a1: float | None = None
    a2: float | None = None
    sigma: Annotated[float, Field(ge=0, le=0.5)] | None = None
    rho_inf: Annotated[float, Field(ge=0, le=1)] | None = None

    @model_validator(mode="after")
    def _choice(self) -> Newmark:
        pair = (self.a1 is not None, self.a2 is not None)
        if pair[0] != pair[1]:
            raise ValueError("give both a1 and a2, or sigma, or rho_inf")
        if sum((pair[0], self.sigma is not None, self.rho_inf is not None)) > 1:
            raise ValueError("give one of (a1, a2), sigma or rho_inf")
        a1, a2 = self.parameters
        if not (a1 >= 0.5 and a2 >= a1):
            raise ValueError(f"(a1, a2) = ({a1:g}, {a2:g}) is not unconditionally stable: take a1 >= 0.5 and "
                             "a2 >= a1, e.g. sigma 0.005 (a1 = a2 = 0.505)")
        return self

    @property
    def alpha_m(self) -> float:
        """Bossak's weight of the step's start acceleration (0 unless ``rho_inf`` is given)."""
        return 0.0 if self.rho_inf is None else (self.rho_inf - 1.0) / (self.rho_inf + 1.0)

    @property
    def parameters(self) -> tuple[float, float]:
        """``(a1, a2)``."""
        if self.a1 is not None and self.a2 is not None:
            return self.a1, self.a2
        if self.rho_inf is not None:
            am = self.alpha_m
            return 0.5 - am, 0.5 * (1.0 - am) ** 2
        s = DEFAULT_SIGMA if self.sigma is None else self.sigma
        return 0.5 + s, 0.5 * (1.0 + s) ** 2


class InitialVelocity(SpecModel):
    """A rigid-body velocity field at ``t = 0``: every mass point at ``r`` moves with
    ``(vx, vy) + omega k x (r - r_about)`` and turns at ``omega``.  ``vx, vy`` in the spec's length unit per
    second, ``omega`` in rad/s, ``about`` a joint id or a point ``[x, y]`` (default: the origin).  Grounds must
    not move in it (a pinned ground may be the centre of a rotation; a slider may slide along its axis)."""

    vx: Annotated[float, Field(ge=-1e9, le=1e9)] = 0.0
    vy: Annotated[float, Field(ge=-1e9, le=1e9)] = 0.0
    omega: Annotated[float, Field(ge=-1e6, le=1e6)] = 0.0
    about: str | tuple[float, float] = (0.0, 0.0)


class Damping(SpecModel):
    """Rayleigh damping ``C = mass M + stiffness K``.

    ``mass`` (1/s) is the thesis' Eq. 3.8: a force ``-sigma rho A v`` per length (and moment
    ``-sigma rho I omega``).  ``stiffness`` (s) is Kelvin-Voigt damping of the links' strains: the bending
    moment is ``EI (kappa + stiffness kappa_t)`` (and the axial and shear forces of extensible and Reissner
    links alike), so that a mode of angular frequency ``omega`` has the damping ratio
    ``mass / (2 omega) + stiffness omega / 2``."""

    mass: Annotated[float, Field(ge=0, le=1e6)] = 0.0
    stiffness: Annotated[float, Field(ge=0, le=1e3)] = 0.0
