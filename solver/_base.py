"""The base class of every spec model (a leaf module: the spec families import it)."""

from __future__ import annotations

from pydantic import BaseModel, ConfigDict

__all__ = ["SpecModel"]


class SpecModel(BaseModel):
    # revalidate_instances: a spec never keeps (and later sees changes to) a model instance its caller owns
    model_config = ConfigDict(extra="forbid", allow_inf_nan=False, revalidate_instances="always")
