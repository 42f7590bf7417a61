"""Shear: the Simo-Reissner model ("timoshenko" = "reissner") and the thesis' Eq. 5.1d variant
("thesis-shear", Ch. 5 Example 1), and the automatic model choice."""

import math

import pytest
from specs import cantilever

from solver import solve


def _beam(P, h_over_L, E_over_G, tol=1e-10, model="timoshenko", L=1.0, b=0.05):
    h = h_over_L * L
    spec = cantilever(P=P, L=L, tol=tol, model=model)
    spec["links"][0].pop("EI")
    E = 1e3
    spec["links"][0]["section"] = {"E": E, "b": b, "h": h, "G": E / E_over_G, "kappa": 5 / 6}
    return spec, E * b * h**3 / 12, (5 / 6) * (E / E_over_G) * b * h


SHEAR_MODELS = [("timoshenko", "reissner"), ("thesis-shear", "thesis-shear")]


@pytest.mark.parametrize("model, name", SHEAR_MODELS)
@pytest.mark.parametrize("h_over_L", [1 / 10, 1 / 4])
def test_small_load_matches_linear_timoshenko(h_over_L, model, name):
    spec, EI, kGA = _beam(1.0, h_over_L, 3.0, model=model)
    P = 1e-6 * EI  # tiny load: linear theory holds to ~1e-12 relative
    spec["loads"][0]["Fy"] = P
    res = solve(spec)
    assert res.links[0].model == name
    expected = P / (3 * EI) + P / kGA
    assert res.joint("J2").dy == pytest.approx(expected, rel=1e-8)


def _shear_fraction(h_over_L, E_over_G, delta=0.2, model="timoshenko"):
    """delta_s / delta at a bending tip deflection of about delta (Fig. 5.4 set-up)."""
    spec, EI, _ = _beam(1.0, h_over_L, E_over_G, tol=1e-9, model=model)
    spec["loads"][0]["Fy"] = 3 * EI * delta  # linear estimate of the load for tip deflection delta
    with_shear = solve(spec).joint("J2").dy
    spec["solver"]["model"] = "elastica"
    without = solve(spec).joint("J2").dy
    return (with_shear - without) / without


@pytest.mark.parametrize("model", ["timoshenko", "thesis-shear"])
def test_shear_trends_of_figs_5_4_and_5_5(model):
    # grows with the aspect ratio h/L and with E/G (Fig. 5.4)
    by_h = [_shear_fraction(r, 3.0, model=model) for r in (0.1, 0.2, 0.3)]
    by_eg = [_shear_fraction(0.25, r, model=model) for r in (2.0, 3.0, 4.0)]
    assert by_h[0] < by_h[1] < by_h[2] and by_eg[0] < by_eg[1] < by_eg[2]
    # magnitude: near the linear ratio 3 EI / (kappa G A L^2) = (E/G)(h/L)^2 / (4 kappa)
    lin = 3.0 * 0.25**2 / (4 * 5 / 6)
    assert by_eg[1] == pytest.approx(lin, rel=0.15)
    # Fig. 5.5: delta_s grows with the deflection
    spec, EI, _ = _beam(1.0, 0.25, 3.0)
    ds = []
    for delta in (0.1, 0.3, 0.5):
        spec["loads"][0]["Fy"] = 3 * EI * delta
        spec["solver"]["model"] = model
        a = solve(spec).joint("J2").dy
        spec["solver"]["model"] = "elastica"
        ds.append(a - solve(spec).joint("J2").dy)
    assert ds[0] < ds[1] < ds[2]


def test_auto_uses_shear_only_where_it_matters():
    # slender link, loose tol: shear effect ~ (E/G)(h/L)^2/(4 kappa) * delta = 1e-6 << 1e-3
    spec, EI, _ = _beam(1.0, 1 / 500, 2.6, tol=1e-3, model="auto")
    spec["loads"][0]["Fy"] = 3 * EI * 0.1
    res = solve(spec)
    assert res.links[0].model == "elastica" and res.links[0].reason.endswith(": elastica")
    assert "shear" in res.links[0].reason and "axial strain" in res.links[0].reason
    # stubby link, tight tol: shear (and the axial strain) are needed
    spec, EI, _ = _beam(1.0, 1 / 4, 2.6, tol=1e-8, model="auto")
    spec["loads"][0]["Fy"] = 3 * EI * 0.1
    res = solve(spec)
    assert res.links[0].model == "reissner" and res.links[0].reason.endswith(": reissner")
    # and the auto answer equals the explicit Simo-Reissner one
    spec["solver"]["model"] = "timoshenko"
    assert solve(spec).joint("J2").dy == pytest.approx(res.joint("J2").dy, abs=1e-8)


def test_ei_only_link_reports_why_it_is_elastica():
    res = solve(cantilever())
    assert res.links[0].model == "elastica" and "no EA or GA" in res.links[0].reason


def test_stress_reported_with_section():
    spec, EI, _ = _beam(1.0, 0.05, 3.0, model="elastica", tol=1e-9)
    res = solve(spec)
    ln = res.links[0]
    h, b = 0.05, 0.05
    # root: M = P x_tip, sigma = M c / I + N / A
    expected = ln.max_abs_M * (h / 2) / (b * h**3 / 12)
    assert ln.max_stress == pytest.approx(expected, rel=1e-3)
    assert math.isfinite(ln.max_stress)
