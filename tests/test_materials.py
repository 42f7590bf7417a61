"""The material library (``solver/materials.json``), section strengths and the safety factor.

References: a cantilever under an end moment bends into a circle with ``h = v = 0``, so the fibre stress is
``M0 c / I`` all along the link (closed form); a library material in mm-N units is the same link as its
modulus given in N/mm^2 by hand.
"""

from __future__ import annotations

import json
import math

import pytest

from solver import MATERIALS, Result, SpecError, load_spec, solve, spec_json_schema

TI = "Ti-6Al-4V (grade 5, annealed)"
B, H, L = 5.0, 0.5, 40.0  # mm
I_RECT = B * H**3 / 12.0


def strip(section: dict, load: dict) -> dict:
    return {"units": {"length": "mm", "force": "N"},
            "joints": [{"id": "A", "x": 0, "y": 0, "ground": "fixed"}, {"id": "B", "x": L, "y": 0}],
            "links": [{"id": "L1", "start": "A", "end": "B", "section": section}],
            "loads": [{"joint": "B", **load}], "solver": {"tol": 1e-9}}


@pytest.mark.parametrize("name", list(MATERIALS))
def test_library_entries_are_physical(name):
    m = MATERIALS[name]
    assert 1e8 < m["E"] < 1e12 and 0.0 <= m["nu"] < 0.5 and 500 < m["rho"] < 20000
    for key in ("yield_strength", "fatigue_strength"):
        assert m[key] is None or 1e6 < m[key] < 0.05 * m["E"], key
    if m["yield_strength"] is not None and m["fatigue_strength"] is not None:
        assert m["fatigue_strength"] < m["yield_strength"]


def test_a_material_gives_its_modulus_in_the_spec_units():
    by_name = solve(strip({"material": TI, "b": B, "h": H}, {"Fy": -0.5}))
    by_hand = solve(strip({"E": MATERIALS[TI]["E"] / 1e6, "nu": MATERIALS[TI]["nu"], "b": B, "h": H},
                          {"Fy": -0.5}))
    assert by_name.status == by_hand.status == "converged"
    assert by_name.joints[1].dy == pytest.approx(by_hand.joints[1].dy, rel=1e-12)
    assert by_name.links[0].yield_strength == pytest.approx(880.0)  # N/mm^2 = MPa


def test_given_values_override_the_material():
    spec = load_spec(strip({"material": TI, "E": 100000.0, "yield_strength": 700.0, "b": B, "h": H}, {"Fy": -0.1}))
    sec = spec.links[0].section
    assert sec is not None and sec.E == 100000.0 and sec.yield_strength == 700.0
    assert sec.nu == pytest.approx(MATERIALS[TI]["nu"]) and sec.rho == MATERIALS[TI]["rho"]


def test_stress_and_safety_factor_under_an_end_moment():
    # circle under an end moment: N = V = 0, |M| = M0 everywhere, sigma = M0 (h/2) / I
    M0 = 2.0  # N mm
    res = solve(strip({"material": TI, "b": B, "h": H}, {"M": M0}))
    ln = res.links[0]
    sigma = M0 * (H / 2) / I_RECT
    assert res.status == "converged"
    assert ln.max_stress == pytest.approx(sigma, rel=1e-9)
    assert max(abs(s - sigma) for s in ln.samples.stress) < 1e-9 * sigma
    assert ln.safety_factor == pytest.approx(880.0 / sigma, rel=1e-9)
    assert ln.fatigue_safety_factor == pytest.approx(510.0 / sigma, rel=1e-9)
    assert "safety factor=" in res.summary()


def test_a_link_past_yield_says_so():
    # yield at M_y = sigma_y I / c = 880 * I / 0.25 ~ 183 N mm; twice that yields
    M0 = 2 * 880.0 * I_RECT / (H / 2)
    res = solve(strip({"material": TI, "b": B, "h": H}, {"M": M0}))
    assert res.links[0].safety_factor == pytest.approx(0.5, rel=1e-9)
    assert "YIELDS" in res.summary()


def test_no_strength_no_safety_factor():
    res = solve(strip({"E": 2e5, "b": B, "h": H}, {"Fy": -0.1}))
    assert res.links[0].max_stress is not None and res.links[0].safety_factor is None
    assert solve(strip({"E": 2e5, "I": I_RECT}, {"Fy": -0.1})).links[0].samples.stress is None  # no fibre distance


def test_result_with_safety_factors_round_trips():
    res = solve(strip({"material": TI, "b": B, "h": H}, {"Fy": -0.5}))
    data = json.loads(res.model_dump_json())
    assert math.isfinite(data["links"][0]["safety_factor"])
    again = Result.model_validate(data)
    assert again.links[0].safety_factor == res.links[0].safety_factor


@pytest.mark.parametrize("section, field", [
    ({"material": "unobtainium", "b": B, "h": H}, "links[0].section.material"),
    ({"b": B, "h": H}, "links[0].section"),
    ({"material": TI, "b": B, "h": H, "yield_strength": -1.0}, "links[0].section.yield_strength"),
])
def test_bad_sections_name_the_field(section, field):
    with pytest.raises(SpecError) as err:
        load_spec(strip(section, {"Fy": -0.1}))
    assert field in str(err.value)


def test_the_schema_lists_the_materials():
    text = json.dumps(spec_json_schema())
    assert all(json.dumps(name) in text for name in MATERIALS)
