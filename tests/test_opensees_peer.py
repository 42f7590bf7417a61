"""The OpenSees peer of the benchmarks (``benchmarks.peers.opensees_solve``: elasticBeamColumn elements with
a Corotational geomTransf, very large EA) checked on its own against the Frisch-Fay closed form, the exact
circle, the linear Timoshenko closed form and the in-repo corotational FE, so the study's OpenSees ratios
compare like with like.  Skipped without the optional extra (``pip install '.[peers]'``)."""

import math

import pytest
from reference import corotational_fe as fe
from reference.frisch_fay import cantilever_tip
from specs import sixbar

from benchmarks import peers

pytestmark = pytest.mark.skipif(not peers.opensees_available(), reason="openseespy not installed ('.[peers]')")


@pytest.mark.parametrize("k, n", [(1.0, 128), (10.0, 256)])
def test_cantilever_against_frisch_fay(k, n):
    x, y, _ = cantilever_tip(k, math.pi / 2)
    xt, yt = peers.opensees_cantilever(k, math.pi / 2, n)
    assert math.hypot(xt - x, yt - y) < 1e-5
    # O(h^2): halving the elements quadruples the error
    xc, yc = peers.opensees_cantilever(k, math.pi / 2, n // 2)
    assert 3.8 < math.hypot(xc - x, yc - y) / math.hypot(xt - x, yt - y) < 4.2


def test_inclined_load_against_frisch_fay():
    x, y, _ = cantilever_tip(5.0, 3 * math.pi / 4)
    xt, yt = peers.opensees_cantilever(5.0, 3 * math.pi / 4, 256)
    assert math.hypot(xt - x, yt - y) < 1e-5


def test_end_moment_half_circle_and_the_full_circle_limit():
    # M = pi EI / L bends the beam into a half circle of radius 1 / pi: tip at (0, 2 / pi)
    xt, yt = peers.opensees_cantilever(0.0, 0.0, 256, M=math.pi)
    assert math.hypot(xt, yt - 2 / math.pi) < 1e-5
    # past a tip rotation of pi the 2-D Corotational transformation stops converging (openseespy 3.7.1.2):
    # the peer reports it instead of returning a wrong answer
    with pytest.raises(peers.OpenSeesFailed, match="load factor 0.5"):
        peers.opensees_cantilever(0.0, 0.0, 32, M=2 * math.pi, max_steps=64)


def test_sixbar_same_mechanism_as_the_in_repo_fe():
    """Built from the cmech spec dict: on the same mesh it matches the independent in-repo corotational FE
    (same element family) to round-off level, so both pose the same mechanism."""
    spec = sixbar(Fy=1.0)
    ours = peers.opensees_solve(spec, 16)["joints"]
    ref = fe.solve(fe.from_spec(spec, 16))["joints"]
    for j in ("J2", "J3", "J4"):
        assert math.hypot(ours[j]["x"] - ref[j]["x"], ours[j]["y"] - ref[j]["y"]) < 1e-8, j


def test_pinned_joint_is_equaldof():
    spec = sixbar(Fy=1.0)
    spec["joints"][2]["type"] = "revolute"     # J3 pinned: three links hinge there
    ours = peers.opensees_solve(spec, 16)["joints"]
    ref = fe.solve(fe.from_spec(spec, 16))["joints"]
    for j in ("J2", "J3", "J4"):
        assert math.hypot(ours[j]["x"] - ref[j]["x"], ours[j]["y"] - ref[j]["y"]) < 1e-8, j
    assert ours["J3"]["rotation"] is None


def test_curved_link_against_solve_bvp():
    R = 2 / math.pi
    spec = {"joints": [{"id": "J1", "x": 0.0, "y": 0.0, "ground": "fixed"}, {"id": "J2", "x": R, "y": R}],
            "links": [{"id": "L1", "start": "J1", "end": "J2", "EI": 1.0,
                       "shape": {"type": "arc", "sweep": math.pi / 2}}],
            "loads": [{"joint": "J2", "Fy": -3.0}]}
    (xr, yr, _), res = peers.curved_cantilever_bvp(0.0, -3.0, 0.0, math.pi / 2, 1e-10)
    assert res.success
    tip = peers.opensees_solve(spec, 256)["joints"]["J2"]
    assert math.hypot(tip["x"] - xr, tip["y"] - yr) < 1e-5


def _timoshenko_spec(P: float, G: float) -> dict:
    E, h = 1.0e9, 0.25
    return {"joints": [{"id": "J1", "x": 0.0, "y": 0.0, "ground": "fixed"}, {"id": "J2", "x": 1.0, "y": 0.0}],
            "links": [{"id": "L1", "start": "J1", "end": "J2", "section": {"E": E, "b": h, "h": h, "G": G}}],
            "loads": [{"joint": "J2", "Fy": P}]}


def test_timoshenko_against_linear_closed_form():
    E, h = 1.0e9, 0.25
    EI, G = E * h**4 / 12.0, E / 2.6
    P = 1e-4 * EI                       # small load: the nonlinear part is O(k^2)
    closed = P / (3 * EI) + P / (5 / 6 * G * h * h)
    tip = peers.opensees_solve(_timoshenko_spec(P, G), 16, timoshenko=True)["joints"]["J2"]
    assert tip["dy"] == pytest.approx(closed, rel=1e-6)


def test_timoshenko_element_is_large_deflection():
    """Shear made negligible, the forceBeamColumn + Corotational path reproduces the elastica."""
    E, h = 1.0e9, 0.25
    EI = E * h**4 / 12.0
    x, y, _ = cantilever_tip(10.0, math.pi / 2)
    tip = peers.opensees_solve(_timoshenko_spec(10.0 * EI, 1e12 * E), 256, timoshenko=True)["joints"]["J2"]
    assert math.hypot(tip["x"] - x, tip["y"] - y) < 1e-5
