"""Spec part of a design optimization (thesis Section 5.6): variables by spec path with bounds, an
objective and constraints on result quantities, and the optimizer's settings.

A leaf module below :mod:`solver._spec`.  Quantity names are the batch's column names
(``joint.T.dy``, ``reaction.T.Fy``, ``link.L1.h``) and a few that need the link fields or the
geometry (``link.L1.length``, ``link.L1.max_stress``, ``link.L1.max_abs_M``,
``link.L1.bending_energy``, ``strain_energy``, ``stability.lowest``); they are checked against
the mechanism when the optimization starts (:mod:`solver.design`).
"""

from __future__ import annotations

import math
import re
from typing import Annotated, Literal

from pydantic import Field, field_validator, model_validator

from ._base import SpecModel

__all__ = ["Design", "DesignVariable", "DesignObjective", "DesignConstraint", "QUANTITY_PATTERN", "OPTIMIZERS",
           "MAX_VARIABLES"]

MAX_VARIABLES = 50
OPTIMIZERS = ("SLSQP", "trust-constr")
QUANTITY_PATTERN = re.compile(
    r"(joint\.[^.\s]+\.(x|y|dx|dy|rotation)|reaction\.[^.\s]+\.(Fx|Fy|M)|unknown\.[^\s]+|"
    r"link\.[^.\s]+\.(h|v|M0|M1|length|max_stress|max_abs_M|bending_energy)|strain_energy|stability\.lowest)")


def _quantity(v: str) -> str:
    if not QUANTITY_PATTERN.fullmatch(v):
        raise ValueError(f"unknown quantity {v!r}: use joint.<id>.x|y|dx|dy|rotation, reaction.<id>.Fx|Fy|M, "
                         "unknown.<label>, link.<id>.h|v|M0|M1|length|max_stress|max_abs_M|bending_energy, "
                         "strain_energy or stability.lowest")
    return v


class DesignVariable(SpecModel):
    """A number of the spec (a path as in batches: ``links[0].shape.sine[1]``, ``links[L1].EI``,
    ``joints[J2].x``) varied between ``min`` and ``max``; it starts at the spec's value."""

    path: Annotated[str, Field(min_length=1, max_length=200)]
    min: float
    max: float
    scale: Annotated[float, Field(gt=0)] | None = None  # the optimizer works on value / scale (default: max - min)

    @model_validator(mode="after")
    def _range(self) -> DesignVariable:
        if not self.min < self.max:
            raise ValueError(f"min {self.min} must be below max {self.max}")
        if not (math.isfinite(self.max - self.min) and self.max - self.min > 0):
            raise ValueError("the range max - min must be a finite positive number")
        return self


class DesignObjective(SpecModel):
    """The quantity to minimize (``sense: "min"``) or maximize."""

    quantity: Annotated[str, Field(max_length=200)]
    sense: Literal["min", "max"] = "min"

    @field_validator("quantity")
    @classmethod
    def _known(cls, v: str) -> str:
        return _quantity(v)


class DesignConstraint(SpecModel):
    """``min <= quantity <= max``, or ``quantity == equal`` (e.g. the thesis' "dx unchanged" and
    ``L <= L_max`` of Eq. 5.8)."""

    quantity: Annotated[str, Field(max_length=200)]
    min: float | None = None
    max: float | None = None
    equal: float | None = None

    @field_validator("quantity")
    @classmethod
    def _known(cls, v: str) -> str:
        return _quantity(v)

    @model_validator(mode="after")
    def _kind(self) -> DesignConstraint:
        if self.equal is not None and (self.min is not None or self.max is not None):
            raise ValueError("give either equal, or min and/or max")
        if self.equal is None and self.min is None and self.max is None:
            raise ValueError("a constraint needs min, max or equal")
        if self.min is not None and self.max is not None and not self.min <= self.max:
            raise ValueError(f"min {self.min} is above max {self.max}")
        return self


class Design(SpecModel):
    """A design optimization of the mechanism (``cmech optimize``, ``solver.design.optimize``)."""

    variables: Annotated[list[DesignVariable], Field(min_length=1, max_length=MAX_VARIABLES)]
    objective: DesignObjective
    constraints: Annotated[list[DesignConstraint], Field(max_length=100)] = Field(default_factory=list)
    method: Literal["SLSQP", "trust-constr"] = "SLSQP"
    max_iterations: Annotated[int, Field(ge=1, le=1000)] = 100
    tol: Annotated[float, Field(ge=1e-12, le=1e-2)] = 1e-8  # the optimizer's tolerance (relative objective change)
    multistart: Annotated[int, Field(ge=0, le=100)] = 0     # further starts drawn uniformly within the bounds
    seed: int = 0                                           # ... from this seed
    time_limit: Annotated[float, Field(gt=0)] | None = 600.0  # s for the whole optimization (null: none)

    @model_validator(mode="after")
    def _distinct(self) -> Design:
        paths = [v.path for v in self.variables]
        if len(set(paths)) != len(paths):
            raise ValueError("each variable's path once")
        return self
