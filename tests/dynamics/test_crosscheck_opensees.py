"""Issue 11: a multi-link motion cross-checked against an independent dynamic code, OpenSees (corotational
beams, consistent mass, Newmark).

The case: the compliant four-bar of ``examples/ch4_ex5_fourbar.json`` (pins at A and D, pinned joints B and
C, the moment table M(t) at A driving the crank, average acceleration, dt 0.001 s), simulated by cmech and
by the OpenSees model of ``opensees_fourbar.py`` (16 elements per link, the same dt and Newmark rule; see
there how it is posed and why it is the planar model in a 3-D domain). cmech runs with
``dynamics.rotary_inertia`` off: OpenSees' consistent mass is translational only (no rho I), so both
carry the same physics (with it on, cmech moves 2e-3 m away from the extrapolated OpenSees tracks by
0.85 s, far more than its own convergence allows: the checks below see a difference that small).

Compared: the tracks of joints B and C (the largest distance over the window, m) and the work of M(t)
on the crank. The tolerance comes from the codes' own convergence, each run at two resolutions here:
cmech at 8x8 and 16x8 mass nodes per link and at dt and dt/2, OpenSees at 8 and 16 elements per link.
The two codes differ by less than 3x the largest of these self-differences plus 1e-4 m (the floor), and
OpenSees converges to cmech at its own O(h^2) rate: its difference from cmech falls 4x from 8 to 16
elements (asserted: below 0.35x), and its Richardson extrapolation ``x16 + (x16 - x8) / 3`` lies 0.023x
its 8/16 self-difference from cmech (asserted: below 0.1x; with rotary inertia on, cmech is 0.17x
away). At equal dt the two codes share the Newmark error, so the comparison sees the spatial
discretizations; cmech's dt-halving measures the shared part (OpenSees' dt-halving gives the same,
1.1e-4 against 1.2e-4 m).

The window, t <= 0.85 s: the drive (0-0.6 s), the coupler's first buckle (its chord down to 0.50 m at
0.7 s) and its stretch straight again (1.007 m at 0.85 s). Then it snaps into a second, deeper buckle
(0.44 m at 1.0 s), where differences of any origin grow ~3.5x per 0.05 s: cmech's dt-halving difference
goes 1.2e-4 (0.85 s), 4.1e-4 (0.9 s), 1.5e-3 (0.95 s), 2.3e-2 m (1.2 s), OpenSees' 16 vs 32 elements
3.2e-3, 7.1e-3, 1.0e-2, 0.37 m, and the 8-16 extrapolation leaves its asymptotic range (at 0.9 s it is
0.16x the self-difference from cmech, not 0.023x). Within the window cmech's dt-halving changes the tracks
by 1.2e-4 m, 300x less than the asserted tolerance (3.8e-2 m).

Measured (this machine, openseespy 3.7.1.2), window 0.85 s:
cmech 8x8 vs OpenSees 16 el. 4.2e-3 m, vs 8 el. 1.7e-2 m, vs the 8/16 extrapolation 2.9e-4 m (vs the
16/32 one, 1.8e-4 m); self-differences cmech dt/2 1.2e-4 m, 16x8 nodes 1.3e-4 m, OpenSees 8/16 el.
1.3e-2 m (16/32 el. 3.2e-3 m, dt/2 1.1e-4 m); work of M: cmech 232.96 J, OpenSees 233.07 J (16 el.),
233.37 J (8 el.), 232.99 J (32 el.). About 14 s: OpenSees' 3-D corotational elements take 5.4 s for
16 elements per link.
"""

from __future__ import annotations

import json
import time
from pathlib import Path

import numpy as np
import pytest
from opensees_fourbar import simulate_opensees

from benchmarks.dynamics import reference_track, track_error
from solver.dynamics import simulate

pytest.importorskip("openseespy.opensees", reason="openseespy not installed ('.[peers]')", exc_type=ImportError)

EXAMPLE = Path(__file__).resolve().parents[2] / "examples" / "ch4_ex5_fourbar.json"
JOINTS = ("B", "C")
DT = 0.001
WINDOW = 0.85            # s (see the module docstring)
NODES = ((8, 8), (16, 8))  # cmech (segments, steps) per link: the example's, and twice the mass nodes
ELEMENTS = (8, 16)       # OpenSees elements per link
FACTOR = 3.0             # the codes' difference below FACTOR x their largest self-difference ...
FLOOR = 1e-4             # ... plus this (m; 1e-4 of the coupler's length)
FAR_LESS = 0.05          # cmech's dt-halving below this fraction of that tolerance
PLANAR_CHECK = 0.5       # s: the 3-D planar OpenSees model against the 2-D one (the 2-D one fails at 0.56 s)


def cmech_spec(dt: float, nodes: tuple[int, int]) -> dict:
    spec = json.loads(EXAMPLE.read_text())
    spec["dynamics"]["time"].update({"end": WINDOW, "step": dt, "output_every": max(1, round(DT / dt))})
    spec["dynamics"]["rotary_inertia"] = False
    spec["solver"].update({"segments": nodes[0], "steps": nodes[1], "time_limit": None})
    return spec


def run_cmech(dt: float, nodes: tuple[int, int]) -> dict:
    t0 = time.perf_counter()
    hist = simulate(cmech_spec(dt, nodes))
    assert hist.completed, hist.message
    tracks = {j: hist.joint_track(j)[1] for j in JOINTS}
    return {"t": hist.joint_track("B")[0], "tracks": tracks, "work": float(hist.energy["work_loads"][-1]),
            "wall": time.perf_counter() - t0}


def run_opensees(elements: int, end: float = WINDOW, planar_3d: bool = True) -> dict:
    t0 = time.perf_counter()
    out = simulate_opensees(json.loads(EXAMPLE.read_text()), elements, DT, end, planar_3d=planar_3d, joints=JOINTS)
    out["work"] = float(out["work"][-1])
    out["wall"] = time.perf_counter() - t0
    return out


def distance(a: dict, b: dict, until: float = WINDOW) -> float:
    """Largest distance (m) of joints B and C of ``a`` from ``b``'s (a cubic spline through its frames) over
    ``a``'s frames up to ``until``."""
    out = 0.0
    for j in JOINTS:
        keep = a["t"] <= until + 1e-9
        ref = reference_track(b["t"], b["tracks"][j])
        out = max(out, track_error(a["t"][keep], a["tracks"][j][keep], ref, length=1.0))
    return out


@pytest.fixture(scope="module")
def runs() -> dict:
    out = {"cmech": run_cmech(DT, NODES[0]), "cmech_nodes": run_cmech(DT, NODES[1]),
           "cmech_dt": run_cmech(DT / 2, NODES[0])}
    for n in ELEMENTS:
        out[f"opensees_{n}"] = run_opensees(n)
    coarse, fine = out[f"opensees_{ELEMENTS[0]}"], out[f"opensees_{ELEMENTS[1]}"]
    assert np.array_equal(coarse["t"], fine["t"])
    out["richardson"] = {"t": fine["t"], "tracks": {j: fine["tracks"][j] + (fine["tracks"][j] - coarse["tracks"][j])
                                                    / 3.0 for j in JOINTS}}
    return out


def test_the_planar_3d_opensees_model_is_the_2d_one(runs):
    flat = run_opensees(ELEMENTS[0], end=PLANAR_CHECK, planar_3d=False)
    assert distance(flat, runs[f"opensees_{ELEMENTS[0]}"], until=PLANAR_CHECK) < 1e-7


def test_joint_tracks_agree_within_the_two_codes_convergence(runs):
    cm = runs["cmech"]
    self_dt = distance(cm, runs["cmech_dt"])
    self_nodes = distance(cm, runs["cmech_nodes"])
    self_os = distance(runs[f"opensees_{ELEMENTS[0]}"], runs[f"opensees_{ELEMENTS[1]}"])
    tol = FACTOR * max(self_dt, self_nodes, self_os) + FLOOR
    diff = distance(cm, runs[f"opensees_{ELEMENTS[1]}"])
    assert diff < tol, (diff, tol, self_dt, self_nodes, self_os)
    # the window is one where the motion is not sensitive: halving cmech's dt changes it far less than tol
    assert self_dt < FAR_LESS * tol, (self_dt, tol)


def test_opensees_converges_to_cmech_at_its_own_rate(runs):
    cm = runs["cmech"]
    d_coarse = distance(cm, runs[f"opensees_{ELEMENTS[0]}"])
    d_fine = distance(cm, runs[f"opensees_{ELEMENTS[1]}"])
    # O(h^2) towards cmech: twice the elements, a quarter of the difference (0.25 measured)
    assert d_fine < 0.35 * d_coarse, (d_fine, d_coarse)
    # OpenSees' mesh error extrapolated away, cmech is a small part of that error (0.023 measured)
    self_os = distance(runs[f"opensees_{ELEMENTS[0]}"], runs[f"opensees_{ELEMENTS[1]}"])
    d_extrapolated = distance(cm, runs["richardson"])
    assert d_extrapolated < 0.1 * self_os, (d_extrapolated, self_os)


def test_crank_work_of_the_moment(runs):
    # M(t) is zero after 0.6 s: the work at the window's end is all of it (the example says 233 J)
    w_cm = runs["cmech"]["work"]
    w_coarse, w_fine = (runs[f"opensees_{n}"]["work"] for n in ELEMENTS)
    assert abs(w_cm - w_fine) < 0.01 * abs(w_fine)
    # and within OpenSees' own convergence
    assert abs(w_cm - w_fine) < FACTOR * abs(w_coarse - w_fine) + 0.01, (w_cm, w_fine, w_coarse)
