"""The stability test of static results (``Result.stability``, :mod:`solver._stability`) against an
independent method: the negative eigenvalues of the reduced tangent stiffness of the corotational
beam FE of tests/reference/corotational_fe.py, started from cmech's own equilibrium so that it
stays on the same (possibly unstable) branch (tests/reference/fe_stability.py).

Besides the counts, the FE's lowest eigenvalue of the inextensible problem condensed onto the
nodal rotations in the ``int dtheta^2 ds`` metric is cmech's ``lowest_eigenvalue`` (force units) up
to the FE's O(h^2) mesh error; it is compared after a Richardson extrapolation of two meshes.
"""

from __future__ import annotations

import copy
import json
import math

import numpy as np
import pytest
from reference.fe_stability import fe_model, fe_negative_modes, fe_stability
from specs import EXAMPLES

from solver import arclength_sweep, assess_stability, solve
from solver._shooting import problem_for
from solver._solve import cached_model

P_CR = math.pi**2 / 4  # cantilever column, EI = L = 1
P_E = math.pi**2       # pinned-pinned column
ARCH = json.loads((EXAMPLES / "bistable_arch.json").read_text())
SIXBAR = json.loads((EXAMPLES / "ch5_ex2_sixbar.json").read_text())
MU_RTOL = 1e-3   # extrapolated FE lowest eigenvalue vs cmech's, relative to max(|mu|, EI / L^2)
SEPARATION = 0.02  # compare a count only where no FE eigenvalue is within this share of |mu_1| of zero


def column(P: float, *, Fy: float = 0.0, stability: bool = True) -> dict:
    """Straight cantilever column: EI = 1, L = 1, clamped at x = 0 along +x, tip force (-P, Fy)."""
    return {
        "name": "column",
        "joints": [{"id": "J1", "x": 0.0, "y": 0.0, "ground": "fixed"}, {"id": "J2", "x": 1.0, "y": 0.0}],
        "links": [{"id": "L1", "start": "J1", "end": "J2", "EI": 1.0}],
        "loads": [{"joint": "J2", "Fx": -P, "Fy": Fy}],
        "solver": {"tol": 1e-10, "stability": stability},
    }


def pinned_column(P: float, *, stability: bool = False) -> dict:
    """Pinned-pinned column: revolute A fixed at 0, revolute B on a slider along x at x = 1, Fx = -P at B."""
    return {
        "name": "pinned column",
        "joints": [{"id": "A", "x": 0.0, "y": 0.0, "type": "revolute", "ground": "fixed"},
                   {"id": "B", "x": 1.0, "y": 0.0, "type": "revolute", "ground": {"slider": [1.0, 0.0]}}],
        "links": [{"id": "L1", "start": "A", "end": "B", "EI": 1.0}],
        "loads": [{"joint": "B", "Fx": -P}],
        "solver": {"tol": 1e-10, "stability": stability},
    }


def cmech_stability(spec: dict, result) -> tuple[int, float]:
    """cmech's negative-mode count and lowest eigenvalue (spec force units); computed from the
    result's state when the solve ran with ``"stability": false``."""
    if result.stability is not None:
        return result.stability.negative_modes, result.stability.lowest_eigenvalue
    model, _ = cached_model(spec)
    info = assess_stability(model, problem_for(model, result._state.disc), result._state.z)
    assert info is not None
    return info.negative_modes, info.lowest * model.F_ref / model.units.force


def fe_lowest(spec: dict, result, n: int) -> float:
    """The FE's lowest eigenvalue in cmech's metric, Richardson-extrapolated from n and 2 n elements per link."""
    coarse = fe_stability(spec, result, n).lowest_rotation_metric
    fine = fe_stability(spec, result, 2 * n).lowest_rotation_metric
    return fine + (fine - coarse) / 3.0


def _solved(spec: dict):
    res = solve(spec)
    assert res.converged, res.message
    return res


# --------------------------------------------------------------------------- columns
@pytest.mark.parametrize(("factor", "stability", "expected"), [
    (0.5, True, 0), (2.0, False, 1), (3.0, False, 1), (10.0, False, 2)])
def test_straight_cantilever_column(factor, stability, expected):
    P = factor * P_CR
    spec = column(P, stability=stability)
    res = _solved(spec)
    assert res.joint("J2").dy == pytest.approx(0.0, abs=1e-12)  # the straight equilibrium
    assert res.joint("J2").rotation == pytest.approx(0.0, abs=1e-12)
    assert (res.stability is None) == (not stability)
    neg, lowest = cmech_stability(spec, res)
    assert neg == expected
    assert lowest == pytest.approx(P_CR - P, rel=1e-4)
    fe_neg, fe_low = fe_negative_modes(spec, res)
    assert fe_neg == expected
    assert math.copysign(1.0, fe_low) == math.copysign(1.0, lowest)
    assert fe_lowest(spec, res, 32) == pytest.approx(P_CR - P, abs=MU_RTOL * max(abs(P_CR - P), 1.0))


def test_buckled_cantilever_column_is_stable():
    """3 P_cr with a lateral imperfection: the default solver answers on the stable, buckled branch."""
    P = 3.0 * P_CR
    spec = column(P, Fy=1e-3 * P)
    res = _solved(spec)
    assert res.joint("J2").dy > 0.5  # buckled (a tip deflection of about 0.7 L)
    assert res.stability is not None and res.stability.stable
    assert res.stability.negative_modes == 0
    fe_neg, fe_low = fe_negative_modes(spec, res)
    assert fe_neg == 0 and fe_low > 0.0
    mu = res.stability.lowest_eigenvalue
    assert fe_lowest(spec, res, 32) == pytest.approx(mu, abs=MU_RTOL * max(abs(mu), 1.0))


@pytest.mark.parametrize(("factor", "expected"), [(0.5, 0), (2.0, 1), (5.0, 2)])
def test_pinned_pinned_column(factor, expected):
    P = factor * P_E
    spec = pinned_column(P)
    res = _solved(spec)
    assert res.joint("B").dy == pytest.approx(0.0, abs=1e-14)
    neg, lowest = cmech_stability(spec, res)
    assert neg == expected
    assert lowest == pytest.approx(P_E - P, rel=1e-4)
    fe_neg, fe_low = fe_negative_modes(spec, res)
    assert fe_neg == expected
    assert math.copysign(1.0, fe_low) == math.copysign(1.0, lowest)


# --------------------------------------------------------------------------- six-bar
def test_sixbar_is_stable():
    res = _solved(SIXBAR)
    assert res.stability is not None and res.stability.stable
    fe_neg, fe_low = fe_negative_modes(SIXBAR, res)
    assert fe_neg == 0 and fe_low > 0.0
    mu = res.stability.lowest_eigenvalue
    scale = 0.3 / 0.68**2
    assert fe_lowest(SIXBAR, res, 16) == pytest.approx(mu, abs=MU_RTOL * max(abs(mu), scale))


# --------------------------------------------------------------------------- bistable arch
@pytest.fixture(scope="module")
def arch_sweep():
    sw = arclength_sweep(ARCH, field="Fy", start=0.0, stop=-1000.0, steps=60, max_steps=60)
    assert sw.converged, sw.message
    assert all(f.stability is not None for f in sw.frames)
    return sw


def _arch_spec(value: float) -> dict:
    spec = copy.deepcopy(ARCH)
    spec["loads"][0]["Fy"] = float(value)
    return spec


def test_arch_geometry_is_cmechs(arch_sweep):
    """The FE's inscribed polygon (computed from the spec) lies on cmech's centre line at zero load."""
    model, links = fe_model(ARCH, 32)
    frame = arch_sweep.frames[0]
    assert arch_sweep.values[0] == 0.0
    for i, ln in enumerate(links):
        s = frame.links[i].samples
        on = np.isin(ln.u, s.u)  # the nodes at sample points: an exact comparison
        at = np.searchsorted(s.u, ln.u[on])
        assert on.sum() >= 5
        assert np.abs(model.X[ln.nodes[on], 0] - np.asarray(s.x)[at]).max() < 1e-9
        assert np.abs(model.X[ln.nodes[on], 1] - np.asarray(s.y)[at]).max() < 1e-9
        assert np.abs(ln.eta0[on] - np.asarray(s.theta)[at]).max() < 1e-9


def _arch_picks(sw) -> dict[str, int]:
    """Frames spread along the path: the unloaded one, a stable one, the first one clearly past the loss
    of stability, and some deep on the unstable part; none next to a limit point (where the FE's
    equilibrium at the same load moves by its O(h^2) mesh error times a diverging dz/dF)."""
    n = len(sw.frames)
    counts = [f.stability.negative_modes for f in sw.frames]
    lows = np.array([f.stability.lowest_eigenvalue for f in sw.frames])
    tiny = 1e-3 * float(np.abs(lows).max())
    near_limit = {k + d for k in sw.turning_points for d in (-2, -1, 0, 1)}
    lost = next(k for k, c in enumerate(counts) if c > 0)
    picks = {"unloaded": 0, "stable": lost // 2}
    picks["just unstable"] = next(k for k in range(lost, n) if abs(lows[k]) > tiny and k not in near_limit)
    for share in (0.4, 0.6, 0.8, 1.0):
        k = round(share * (n - 1))
        while k in near_limit or abs(lows[k]) <= tiny:
            k -= 1
        picks[f"deep {share:.0%}"] = k
    return picks


def test_arch_negative_modes_along_the_path(arch_sweep):
    sw = arch_sweep
    picks = _arch_picks(sw)
    assert sw.frames[picks["stable"]].stability.stable
    compared = []
    for name, k in picks.items():
        frame, spec = sw.frames[k], _arch_spec(sw.values[k])
        cm = frame.stability
        coarse, fine = fe_stability(spec, frame, 64), fe_stability(spec, frame, 128)
        where = (f"{name} (frame {k}, Fy = {sw.values[k]:.4g}): cmech {cm}, FE {fine.negative_modes} "
                 f"(condensed {fine.condensed_negative_modes}), spectrum {np.round(fine.spectrum[:10], 3)}")
        assert fine.converged and fine.max_distance < 1e-3 * fine.size, where
        mu = fine.spectrum
        if np.abs(mu).min() < SEPARATION * abs(mu[0]):  # an eigenvalue crosses zero near this frame
            continue
        assert fine.negative_modes == cm.negative_modes, where
        assert fine.condensed_negative_modes == fine.penalty_condensed_negative_modes == fine.negative_modes, where
        assert math.copysign(1.0, fine.lowest) == math.copysign(1.0, cm.lowest_eigenvalue), where
        ext = fine.lowest_rotation_metric + (fine.lowest_rotation_metric - coarse.lowest_rotation_metric) / 3.0
        assert ext == pytest.approx(cm.lowest_eigenvalue, abs=MU_RTOL * max(abs(cm.lowest_eigenvalue), 4.0)), where
        compared.append((k, cm.negative_modes))
    assert len(compared) >= 5, compared
    assert compared[0][1] == 0 and max(c for _, c in compared) >= 4, compared
