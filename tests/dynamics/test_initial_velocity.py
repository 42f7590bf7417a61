"""Given initial velocities (a rigid-body field): a pinned rod spun up at t = 0 keeps turning, with the lumped
mass's kinetic energy and the energy conserved; grounds that would move are refused."""

from __future__ import annotations

import math

import numpy as np
import pytest

from solver import SpecError, load_spec
from solver.dynamics import simulate

L, E, B, H, RHO = 1.0, 2e11, 0.01, 0.01, 7850.0
OMEGA = 2.0
NODES = 32  # intervals of the lumped mass: 4 segments x 8 steps (the dynamics defaults)


def _rod(lumping: str = "gregory", **velocity: object) -> dict:
    return {"analysis": "dynamic",
            "joints": [{"id": "A", "x": 0, "y": 0, "ground": "fixed", "type": "revolute"}, {"id": "B", "x": L, "y": 0}],
            "links": [{"id": "L1", "start": "A", "end": "B", "section": {"E": E, "b": B, "h": H, "rho": RHO}}],
            "dynamics": {"time": {"end": 1.0, "step": 0.002, "output_every": 50}, "newmark": {"sigma": 0.0},
                         "initial_velocity": velocity, "rotary_inertia": False, "mass_lumping": lumping},
            "solver": {"time_limit": None, "segments": 4, "steps": 8}}


@pytest.mark.parametrize("lumping", ["gregory", "trapezoidal"])
def test_a_spun_pinned_rod_keeps_turning(lumping: str) -> None:
    hist = simulate(_rod(lumping, omega=OMEGA, about="A"))
    assert hist.completed, hist.message
    # sum m_i r_i^2 of rho A lumped over N intervals: the trapezoidal rule's rho A L^3 (1/3 + 1/(6 N^2)); Gregory's
    # weights are exact for r^2, rho A L^3 / 3
    ke0 = 0.5 * RHO * B * H * L**3 * OMEGA**2 * (1 / 3 + (1 / (6 * NODES**2) if lumping == "trapezoidal" else 0.0))
    e0 = {k: v[0] for k, v in hist.energy.items()}
    assert abs(e0["kinetic_x"] + e0["kinetic_y"] - ke0) < 1e-12 * ke0
    total = hist.energy["kinetic_x"] + hist.energy["kinetic_y"] + hist.energy["strain"]
    # a1 = a2 = 1/2 on a rotation (nonlinear in x, y): the energy oscillates by O((omega dt)^2), without drift
    dev = np.abs(total - ke0)
    assert np.max(dev) < 2 * (OMEGA * 0.002) ** 2 * ke0
    assert np.max(dev[250:]) < 1.5 * np.max(dev[:250])
    t, xy = hist.joint_track("B")
    angle = np.unwrap(np.arctan2(xy[:, 1], xy[:, 0]))
    assert abs(angle[-1] - OMEGA * t[-1]) < 1e-4 * OMEGA * t[-1]
    assert np.max(np.abs(np.hypot(xy[:, 0], xy[:, 1]) - L)) < 1e-6 * L  # (stiff in EA: the centrifugal stretch)


def test_mass_damping_slows_the_spin_from_the_start() -> None:
    """Eq. 3.8's damping force -sigma rho A v acts from t = 0 (the initial acceleration has -sigma v): with no
    rotary inertia its torque is -sigma I omega, so omega = omega0 exp(-sigma t), the angle
    omega0 (1 - exp(-sigma t)) / sigma."""
    sigma = 0.8
    spec = _rod(omega=OMEGA, about="A")
    spec["dynamics"]["damping"] = {"mass": sigma}
    hist = simulate(spec)
    assert hist.completed, hist.message
    t, xy = hist.joint_track("B")
    angle = np.unwrap(np.arctan2(xy[:, 1], xy[:, 0]))
    expect = OMEGA * (1 - np.exp(-sigma * t)) / sigma
    assert np.max(np.abs(angle - expect)) < 1e-4 * expect[-1]


@pytest.mark.parametrize(("velocity", "ground", "words"), [
    ({"vx": 1.0}, "fixed", "moves the ground A"),
    ({"omega": 1.0, "about": [0.5, 0.0]}, "fixed", "moves the ground A"),
    ({"omega": 1.0, "about": "Q"}, "fixed", "no joint 'Q'"),
    ({"vy": 1.0}, {"slider": [1, 0]}, "moves the ground A"),
])
def test_grounds_that_would_move_are_refused(velocity: dict, ground: object, words: str) -> None:
    spec = _rod(**velocity)
    spec["joints"][0]["ground"] = ground
    with pytest.raises(SpecError) as exc:
        load_spec(spec)
    assert any(f.startswith("dynamics.initial_velocity") and words in m for f, m in exc.value.problems)


def test_a_clamp_cannot_turn() -> None:
    spec = _rod(omega=1.0, about="A")
    spec["joints"][0]["type"] = "clamped"
    with pytest.raises(SpecError, match="clamped ground A"):
        load_spec(spec)
    assert math.isfinite(OMEGA)
