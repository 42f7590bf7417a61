"""Request bodies of the API besides the spec itself."""

from __future__ import annotations

from typing import Annotated, Any, Literal

from pydantic import BaseModel, ConfigDict, Field

from solver import Spec

__all__ = ["ErrorList", "ExampleItem", "FieldError", "Material", "SweepRequest", "error_responses"]


class SweepRequest(BaseModel):
    """A sweep of one load value of ``spec``."""

    model_config = ConfigDict(extra="forbid", allow_inf_nan=False)
    spec: Spec
    load: int | None = None
    joint: str | None = None
    field: Literal["Fx", "Fy", "M", "dx", "dy", "rotation"]
    start: float = 0.0
    stop: float
    steps: Annotated[int, Field(ge=2, le=5000)] = 50
    arclength: bool = False


class Material(BaseModel):
    """A library material, in SI: Young's modulus ``E`` (Pa), Poisson's ratio ``nu``, density ``rho`` (kg/m^3),
    ``yield_strength`` and ``fatigue_strength`` (Pa; null where no representative value exists) and a note (the
    fatigue data's cycle count, caveats)."""

    E: float
    nu: float
    rho: float
    yield_strength: float | None
    fatigue_strength: float | None
    note: str


class ExampleItem(BaseModel):
    """One example spec in the list: its file name (``GET /api/examples/{name}``), title, the first line of its
    description, and its analysis (``"forward"``, ``"inverse"`` or ``"dynamic"``: a dynamic one is run with
    ``POST /api/simulate``)."""

    name: str
    title: str
    description: str
    analysis: str


class FieldError(BaseModel):
    """One problem: the field it is about (``links[2].EI``; empty for the request as a whole) and what is wrong."""

    field: str
    message: str


class ErrorList(BaseModel):
    """The body of every error answer."""

    detail: list[FieldError]


_WHY = {
    400: "the body is not JSON (or not UTF-8, or nested too deeply)",
    404: "no such resource",
    413: "the body is over the server's size limit",
    422: "invalid input (or beyond the server's limits), naming the field",
    500: "the solver failed unexpectedly (its process died or it raised)",
    503: "the work ran past the server's time limit, or every solver process stayed busy",
}


def error_responses(*codes: int) -> dict[int | str, dict[str, Any]]:
    """OpenAPI ``responses`` for these error statuses, each with an :class:`ErrorList` body."""
    return {code: {"model": ErrorList, "description": _WHY[code]} for code in codes}
