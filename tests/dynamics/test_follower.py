"""Follower forces in motion: Beck's column, a cantilever under a tangential follower force at its tip.

Its straight equilibrium never buckles (no divergence), and the static solve cannot judge its stability (it
says so: a follower force has no potential). In motion, the first two bending frequencies approach each other
as the force grows and merge at Beck's load ``P_cr = 20.051 EI / L^2`` (Beck 1952; Bolotin 1963): below it the
column vibrates about the straight line, above it the vibration grows (flutter). The average acceleration rule
neither damps nor excites a linear system, so the run's threshold is that of the lumped column (32 mass
nodes): it lies between 0.995 and 1.005 times Beck's load; the test brackets it at 1 %.
"""

from __future__ import annotations

import math

import numpy as np
import pytest

from solver import solve
from solver.dynamics import simulate

L, B, H, E, RHO = 1.0, 0.02, 0.002, 2e11, 7850.0
EI = E * B * H**3 / 12
BECK = 20.051 * EI / L**2
OMEGA_FLUTTER = 11.0 * math.sqrt(EI / (RHO * B * H * L**4))  # (the merged frequency, about 11 sqrt(EI / rho A L^4))
PERIOD = 2 * math.pi / OMEGA_FLUTTER


def _column(ratio: float, periods: float = 16.0) -> dict:
    P = ratio * BECK
    follower = {"joint": "B", "Fx": -P, "follower": True}  # (along the tip's tangent, towards the clamp)
    return {"analysis": "dynamic",
            "joints": [{"id": "A", "x": 0.0, "y": 0.0, "ground": "fixed"}, {"id": "B", "x": L, "y": 0.0}],
            "links": [{"id": "L1", "start": "A", "end": "B", "section": {"E": E, "b": B, "h": H, "rho": RHO}}],
            "loads": [follower],
            "dynamics": {"time": {"end": periods * PERIOD, "step": PERIOD / 60}, "newmark": {"sigma": 0.0},
                         "rotary_inertia": False,
                         # released from the follower force and a small side push
                         "preload": [follower, {"joint": "B", "Fy": 1e-4 * BECK}]},
            "solver": {"time_limit": None, "segments": 4, "steps": 8}}


def _growth(hist) -> float:
    """The tip's largest side deflection over the last quarter of the run over that of the first quarter."""
    t, xy = hist.joint_track("B")
    q = len(t) // 4
    return float(np.max(np.abs(xy[-q:, 1])) / np.max(np.abs(xy[:q, 1])))


@pytest.mark.parametrize(("ratio", "flutters"), [(0.99, False), (1.01, True)])  # (measured: 0.995 no, 1.005 yes)
def test_becks_column_flutters_above_its_critical_load(ratio: float, flutters: bool) -> None:
    hist = simulate(_column(ratio))
    assert hist.completed, hist.message
    growth = _growth(hist)
    if flutters:
        assert growth > 5.0, growth
    else:
        assert growth < 1.5, growth
        # the follower force's work (trapezoidal, turned with the tip) balances the energy
        scale = max(hist.energy["strain"]) - min(hist.energy["strain"])
        assert np.max(np.abs(hist.energy["balance_error"])) < 1e-3 * scale


def test_the_static_solve_of_becks_column_leaves_its_stability_to_dynamics() -> None:
    spec = _column(1.1)
    static = {k: v for k, v in spec.items() if k not in ("analysis", "dynamics")}
    res = solve(static)
    assert res.converged, res.message
    assert "dynamic analysis" in res.message
