"""Rigid links in motion (rigid bodies): references independent of the code.

- A compound pendulum released at 60 degrees: its period is the complete elliptic integral's
  ``T = 4 sqrt(J_O / (m g d)) K(sin^2(theta_0 / 2))`` with ``J_O = rho A L^3 / 3 + rho I L`` and ``d = L / 2``.
- A rod spun about its pin without gravity turns at constant speed: its angle is ``omega t``, its kinetic energy
  ``J_O omega^2 / 2`` and the pin pulls with the centripetal force ``m omega^2 L / 2``, all exactly (a rigid body
  under the average acceleration rule has no rotational error at constant speed).
- The four-bar of Ex. II.2 with its steel crank and follower rigid follows the four-bar with them compliant
  (E = 210 GPa, 1000x the coupler's) and keeps its energy equal to the work of the crank moment.
"""

from __future__ import annotations

import copy
import json
import math

import numpy as np
import pytest
from scipy.special import ellipk
from specs import EXAMPLES

from solver import SpecError, load_spec
from solver.dynamics import simulate

L, B, H, RHO, G = 1.0, 0.02, 0.01, 7800.0, 9.81
THETA0 = math.radians(60.0)
MASS = RHO * B * H * L
J_PIN = RHO * B * H * L**3 / 3.0 + RHO * (B * H**3 / 12.0) * L  # (with the section's rotary inertia)
PERIOD = 4.0 * math.sqrt(J_PIN / (MASS * G * L / 2.0)) * ellipk(math.sin(THETA0 / 2.0) ** 2)


def _pendulum(dt: float, end: float, *, reversed_link: bool = False, gravity: bool = True,
              **dynamics: object) -> dict:
    link = {"id": "rod", "start": "O", "end": "P", "rigid": True,
            "section": {"E": 2e11, "b": B, "h": H, "rho": RHO}}  # (a rigid body does not use E)
    if reversed_link:
        link["start"], link["end"] = "P", "O"
    spec = {"analysis": "dynamic",
            "joints": [{"id": "O", "x": 0, "y": 0, "ground": "fixed", "type": "revolute"},
                       {"id": "P", "x": L * math.sin(THETA0), "y": -L * math.cos(THETA0)}],
            "links": [link], "loads": [],
            "dynamics": {"time": {"end": end, "step": dt, "output_every": 1}, "newmark": {"sigma": 0.0},
                         **dynamics}}
    if gravity:
        spec["gravity"] = [0.0, -G]
    return spec


def _periods(hist) -> np.ndarray:
    """Times between the tip's downward crossings of x = 0 (linear interpolation between frames)."""
    t = np.array([f.t for f in hist.frames])
    x = np.array([f.joints["P"][0] for f in hist.frames])
    i = np.flatnonzero((x[:-1] > 0) & (x[1:] <= 0))
    return np.diff(t[i] - x[i] * (t[i + 1] - t[i]) / (x[i + 1] - x[i]))


@pytest.mark.parametrize("reversed_link", [False, True])  # the body's reference point: its start, or its end
def test_compound_pendulum_period_equals_the_elliptic_integral(reversed_link: bool) -> None:
    hist = simulate(_pendulum(PERIOD / 400, 2.2 * PERIOD, reversed_link=reversed_link))
    assert hist.completed, hist.message
    assert "rigid body" in hist.models["rod"]
    periods = _periods(hist)
    assert periods.size == 1
    # average acceleration's elongation (omega dt)^2 / 12 is 2e-5 at T/400 (measured 2.0e-5)
    assert abs(periods[0] / PERIOD - 1.0) < 1e-4
    # the energy (kinetic + gravity, from the undeformed start's own potential) is kept within O(dt^2): the
    # body starts with the acceleration a first (1, 1) step gives it (measured 5.9e-6; 3.3e-5 starting at 0)
    assert np.max(np.abs(hist.energy["balance_error"])) < 2e-5 * MASS * G * L / 2


def test_pendulum_energy_error_falls_with_the_square_of_the_step() -> None:
    errors = []
    for div in (200, 400):
        hist = simulate(_pendulum(PERIOD / div, 1.1 * PERIOD))
        assert hist.completed, hist.message
        errors.append(float(np.max(np.abs(hist.energy["balance_error"]))))
    assert errors[1] < errors[0] / 3.0  # (measured 4.0)


def test_a_spun_rigid_rod_turns_at_constant_speed_and_its_pin_pulls_centripetally() -> None:
    omega, dt = 3.0, 0.01
    spec = _pendulum(dt, 2.0, gravity=False, initial_velocity={"omega": omega, "about": "O"})
    hist = simulate(spec)
    assert hist.completed, hist.message
    t, xy = hist.joint_track("P")
    angle = np.unwrap(np.arctan2(xy[:, 1], xy[:, 0]))
    assert np.max(np.abs(angle - (angle[0] + omega * t))) < 1e-9
    kinetic = hist.energy["kinetic_x"] + hist.energy["kinetic_y"] + hist.energy["kinetic_rotation"]
    assert np.max(np.abs(kinetic - 0.5 * J_PIN * omega**2)) < 1e-9 * J_PIN * omega**2
    pull = MASS * omega**2 * L / 2
    for frame in hist.frames[1:]:
        fx, fy, m = frame.reactions["O"]
        # the pin's force on the rod points from the tip to the pin
        tip = np.array(frame.joints["P"]) / L
        assert abs(math.hypot(fx, fy) - pull) < 1e-8 * pull
        assert abs(fx * tip[1] - fy * tip[0]) < 1e-8 * pull and fx * tip[0] + fy * tip[1] < 0
        assert abs(m) < 1e-8 * pull * L


def test_fourbar_with_rigid_crank_and_follower_follows_the_stiff_compliant_one() -> None:
    spec = json.loads((EXAMPLES / "ch4_ex5_fourbar.json").read_text())
    spec["dynamics"]["time"]["end"] = 0.72
    rigid = copy.deepcopy(spec)
    rigid["links"][0]["rigid"] = rigid["links"][2]["rigid"] = True
    h_flex, h_rigid = simulate(spec), simulate(rigid)
    assert h_flex.completed and h_rigid.completed, (h_flex.message, h_rigid.message)
    assert h_rigid.models["crank"].startswith("rigid body") and h_rigid.models["follower"].startswith("rigid body")
    for joint in ("B", "C"):
        _, a = h_flex.joint_track(joint)
        _, b = h_rigid.joint_track(joint)
        # the crank turns by ~4 rad; the compliant steel links stretch and bend by ~1e-5 m
        assert np.max(np.hypot(*(a - b).T)) < 1e-3
    work = h_rigid.energy["work_loads"][-1]
    assert work > 100.0  # (the moment of Eq. 4.5 has done most of its 233 J)
    assert np.max(np.abs(h_rigid.energy["balance_error"])) < 0.01 * work


def test_a_rigid_link_in_motion_needs_its_mass() -> None:
    spec = _pendulum(0.01, 0.1)
    del spec["links"][0]["section"]
    with pytest.raises(SpecError) as err:
        load_spec(spec)
    assert err.value.problems[0][0] == "links[0].section"
    assert "rigid" in err.value.problems[0][1]


def test_bossaks_scheme_moves_a_rigid_body_to_second_order() -> None:
    # the bodies take the scheme's weighted inertia too: at rho_inf 0.6 the pendulum's period error against the
    # elliptic integral falls 4x per halving of the step (measured 5.9e-4, 1.5e-4 at T/100, T/200; 3.99x)
    errors = []
    for div in (100, 200):
        spec = _pendulum(PERIOD / div, 2.2 * PERIOD)
        spec["dynamics"]["newmark"] = {"rho_inf": 0.6}
        hist = simulate(spec)
        assert hist.completed, hist.message
        (period,) = _periods(hist)
        errors.append(abs(period / PERIOD - 1.0))
    assert errors[1] < 2e-4 and 3.5 < errors[0] / errors[1] < 4.5
