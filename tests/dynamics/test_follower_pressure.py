"""A follower pressure in motion (``line_load.normal`` in a dynamic analysis).

References, independent of the code under test:
- small amplitude: a pressure applied at once to a cantilever at rest is, per Euler-Bernoulli mode, a constant
  force on an oscillator; under the average acceleration rule its tip follows the static deflection
  ``P x^2 (6 L^2 - 4 L x + x^2) / 24 EI`` minus the modal recurrence of that deflection (the closed-form modes
  of ``test_bossak``), step for step;
- large deflection: with strong mass damping the motion settles where the static solver puts the mechanism
  under the same pressure (a separate code: its closed-form force ``n(u) = n(0) + P (y - y0, -(x - x0))``),
  which is far from where the same load held in a fixed direction puts it;
- energy: without damping, kinetic plus strain energy equals the pressure's work (trapezoidal in time, on
  the stage quadrature in space).
"""

from __future__ import annotations

import math

import numpy as np
import pytest
from test_bossak import modal_coordinates, modal_tip
from test_simulate import EI, T1, L, cantilever

from solver import solve
from solver.dynamics import simulate

OMEGA1 = 2 * math.pi / T1


def _pressed(pressure: float, end: float, step: float, **kw) -> dict:
    spec = cantilever(end, step, **kw)
    spec["links"][0]["line_load"] = {"normal": pressure}
    return spec


def test_a_small_pressure_applied_at_once_follows_the_modal_recurrence():
    P = 1e-4  # N/m: tip at 1.5e-5 L
    dt = T1 / 50
    steps = 100
    hist = simulate(_pressed(P, steps * dt, dt))
    assert hist.completed, hist.message
    t, xy = hist.joint_track("B")
    static = lambda x: P * x**2 * (6 * L**2 - 4 * L * x + x**2) / (24 * EI)  # noqa: E731
    ref = static(L) - modal_tip(steps, dt, 0.0, 0.5, 0.25, modal_coordinates(static))
    amp = float(np.max(np.abs(ref)))
    assert amp == pytest.approx(2 * static(L), rel=0.05)  # (a sudden load: twice the static deflection)
    # measured 5.5e-6 of the amplitude (the follower's turn, 1e-5 here, and the modes' truncation)
    assert float(np.max(np.abs(xy[:, 1] - ref))) < 5e-5 * amp
    # the pressure pushes along the link's left normal: +y for a link drawn along +x
    assert float(np.mean(xy[:, 1])) > 0


def _static_tip(spec: dict) -> np.ndarray:
    res = solve(spec)
    assert res.converged, res.message
    return np.array([res.joint("B").x, res.joint("B").y])


def test_under_damping_a_large_pressure_settles_at_the_static_follower_solve():
    P = 16.0  # N/m: P L^3 / EI = 6, the tip turns by 56 degrees (by 45 under the same load held vertical)
    sigma = 2 * OMEGA1  # (mass damping: every mode decays as exp(-sigma t / 2) ...)
    gaps = []
    for steps in (8, 16):
        spec = _pressed(P, 4 * T1, T1 / 100, damping=sigma, steps=steps)
        # (... that the step resolves: the stretch modes the sudden load strikes are far above 1 / dt, where
        # the average acceleration rule keeps them (1e-6 m of them after 12 periods); Bossak's damps them)
        spec["dynamics"]["newmark"] = {"rho_inf": 0.8}
        hist = simulate(spec)
        assert hist.completed, hist.message
        static = _pressed(P, 1.0, 1.0)
        static.pop("dynamics")
        static["analysis"] = "forward"
        static["solver"] = {"model": "extensible", "segments": 4, "steps": steps}  # (the dynamics' link model)
        gaps.append(float(np.linalg.norm(np.array(hist.frames[-1].joints["B"]) - _static_tip(static))))
        # the damping took the energy the pressure's work put in, and the balance says so
        e = hist.energy
        assert e["work_loads"][-1] > 0 and e["dissipated"][-1] > 0
        # (measured 8.7e-5 of the work: the trapezoidal work's error, and what Bossak's scheme took out)
        assert abs(float(e["balance_error"][-1])) < 5e-4 * float(e["work_loads"][-1])
    # the two differ by their discretizations only (the static closed form of the pressure's force against the
    # Runge-Kutta steps of n' = P (y', -x')), of the fourth order: measured 7.6e-8 and 4.8e-9 m
    assert gaps[0] < 5e-7 * L and gaps[0] / gaps[1] > 8
    # the same load held in a fixed direction puts the tip 0.12 m away
    dead = {**static, "links": [{**static["links"][0], "line_load": {"qy": P}}]}
    assert float(np.linalg.norm(_static_tip(dead) - _static_tip(static))) > 0.05 * L


def test_without_damping_the_energy_is_the_pressures_work():
    P = 3.0  # N/m: a large oscillation (the tip turns up to 22 degrees) about the pressed shape
    errors = []
    for per_period in (100, 200):
        hist = simulate(_pressed(P, 2 * T1, T1 / per_period))
        assert hist.completed, hist.message
        e = hist.energy
        work = float(np.max(e["work_loads"]))
        assert work > 0.05 * P * L * L  # (the pressure's work: P L times the tip's travel, roughly)
        errors.append(float(np.max(np.abs(e["balance_error"]))) / work)
    # measured 2.1e-5 and 4.7e-6: the trapezoidal work's error, second order in the step
    assert errors[1] < 5e-5 and errors[0] / errors[1] > 3


def test_a_pressure_with_a_preload_starts_in_equilibrium():
    # the static initial state holds the pressure (a permanent load, like a dead line load): nothing moves
    # until the preload is released; without one the mechanism starts undeformed and the pressure acts at once
    P = 1.0
    held = simulate(_pressed(P, 0.05, 0.005, preload=[{"joint": "B", "Fy": 0.0}]))
    assert held.completed, held.message
    first, last = held.frames[0], held.frames[-1]
    assert np.allclose(first.joints["B"], last.joints["B"], atol=1e-9 * L)
    assert first.joints["B"][1] > 0.01 * L  # (the pressed shape)
    moved = simulate(_pressed(P, 0.05, 0.005))
    assert moved.frames[0].joints["B"] == pytest.approx((L, 0.0), abs=1e-12)
    assert moved.frames[-1].joints["B"][1] > 1e-4 * L
