"""A small library of flexure materials (``solver/materials.json``): the values a section can take by name.

A leaf module: the spec imports the names, the server lists the library (``GET /api/materials``)."""

from __future__ import annotations

import json
from pathlib import Path
from typing import Any

__all__ = ["MATERIALS", "MATERIAL_FIELDS", "MATERIAL_NOTE", "material_values"]

_DATA: dict[str, Any] = json.loads(Path(__file__).with_name("materials.json").read_text())
MATERIAL_NOTE: str = _DATA.pop("_about")
MATERIALS: dict[str, dict[str, Any]] = _DATA
"""Material name -> ``{E, nu, rho, yield_strength, fatigue_strength, note}`` in SI (Pa, kg/m^3)."""

# section fields a material supplies, and whether each is a stress (converted to the spec's units)
MATERIAL_FIELDS: dict[str, bool] = {"E": True, "nu": False, "rho": False, "yield_strength": True,
                                    "fatigue_strength": True}


def material_values(name: str, pa_per_unit: float) -> dict[str, float]:
    """The section values of material ``name`` in a spec whose stress unit is ``pa_per_unit`` Pa (``rho`` stays SI,
    as every spec gives it); fields the library leaves null are left out.

    Parameters
    ----------
    name : str
        A key of :data:`MATERIALS`.
    pa_per_unit : float
        Pascal per the spec's force / length^2.
    """
    entry = MATERIALS[name]
    return {k: (entry[k] / pa_per_unit if stress else entry[k]) for k, stress in MATERIAL_FIELDS.items()
            if entry.get(k) is not None}
