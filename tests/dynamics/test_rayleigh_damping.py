"""Rayleigh damping ``C = mass M + stiffness K`` (``dynamics.damping``): the stiffness part is Kelvin-Voigt
damping of the links' strains.

References, independent of the code: a linear structure with Rayleigh damping has modal damping ratios
``zeta_n = mass / (2 omega_n) + stiffness omega_n / 2`` at its undamped frequencies ``omega_n``, here the
Euler-Bernoulli cantilever's ``beta_n^2 sqrt(EI / (rho A L^4))`` in bending and the clamped-free bar's
``(2n - 1) pi / (2 L) sqrt(E / rho)`` in extension.  The ratios are fitted (damped sinusoids, least squares)
to small-amplitude free vibrations released from a preload (force releases: consistent initial
accelerations), and the energy balance counts what damping dissipates.
"""

from __future__ import annotations

import math

import numpy as np
import pytest
from scipy.optimize import least_squares

from solver import SpecError, load_spec
from solver.dynamics import simulate

L, B, H, E, RHO = 1.0, 0.02, 0.002, 2e11, 7850.0
EI, RHO_A = E * B * H**3 / 12, RHO * B * H
BETAS = (1.875104, 4.694091, 7.854757)  # the clamped-free beam's roots of 1 + cos b cosh b = 0
OMEGAS = tuple(b**2 * math.sqrt(EI / (RHO_A * L**4)) for b in BETAS)
SECTION = {"E": E, "b": B, "h": H, "rho": RHO}


def fitted_modes(t: np.ndarray, y: np.ndarray, omegas: list[float], zetas: list[float]) -> np.ndarray:
    """Least-squares fit of ``c + sum_n exp(-z_n w_n t) (a_n cos(w_dn t) + b_n sin(w_dn t))``, started at the
    given ``omegas`` and ``zetas``: rows ``(zeta_n, omega_n, amplitude_n)``."""

    def model(p: np.ndarray) -> np.ndarray:
        out = np.full_like(t, p[0])
        for n in range(len(omegas)):
            z, w, a, b = p[1 + 4 * n: 5 + 4 * n]
            wd = w * math.sqrt(1.0 - z * z)
            out += np.exp(-z * w * t) * (a * np.cos(wd * t) + b * np.sin(wd * t))
        return out

    p0, lb, ub = [0.0], [-np.inf], [np.inf]
    for w, z in zip(omegas, zetas, strict=True):
        p0 += [z, w, 0.0, 0.0]
        lb += [0.0, 0.8 * w, -np.inf, -np.inf]
        ub += [0.9, 1.2 * w, np.inf, np.inf]
    p0[3] = float(y[0] - y[-1])
    fit = least_squares(lambda p: model(p) - y, p0, bounds=(lb, ub), x_scale="jac")
    assert fit.success and np.sqrt(np.mean(fit.fun**2)) < 1e-3 * np.max(np.abs(y - y.mean())), fit.message
    return np.array([[fit.x[1 + 4 * n], fit.x[2 + 4 * n], math.hypot(fit.x[3 + 4 * n], fit.x[4 + 4 * n])]
                     for n in range(len(omegas))])


def two_link_cantilever(mass: float, stiffness: float, end: float, step: float) -> dict:
    # forces at the tip and at midspan, opposed: the released shape holds the first three modes
    return {"analysis": "dynamic",
            "joints": [{"id": "A", "x": 0.0, "y": 0.0, "ground": "fixed"}, {"id": "C", "x": 0.5 * L, "y": 0.0},
                       {"id": "B", "x": L, "y": 0.0}],
            "links": [{"id": "L1", "start": "A", "end": "C", "section": SECTION},
                      {"id": "L2", "start": "C", "end": "B", "section": SECTION}],
            "dynamics": {"time": {"end": end, "step": step}, "newmark": {"a1": 0.5, "a2": 0.5},
                         "damping": {"mass": mass, "stiffness": stiffness}, "rotary_inertia": False,
                         "preload": [{"joint": "B", "Fy": 1e-3}, {"joint": "C", "Fy": -2.5e-3}]},
            "solver": {"time_limit": None, "segments": 4, "steps": 16}}


ZETA1 = 0.002  # of each part, at the first mode


@pytest.mark.parametrize("parts", ["stiffness", "mass and stiffness"])
def test_bending_modes_get_the_rayleigh_damping_ratios(parts: str) -> None:
    w1, w2, w3 = OMEGAS
    stiffness = 2 * ZETA1 / w1
    mass = 2 * ZETA1 * w1 if parts != "stiffness" else 0.0
    hist = simulate(two_link_cantilever(mass, stiffness, 3 * 2 * math.pi / w1, 2 * math.pi / w2 / 60))
    assert hist.completed, hist.message
    t, xy = hist.joint_track("B")
    expected = [mass / (2 * w) + stiffness * w / 2 for w in OMEGAS]
    modes = fitted_modes(t, xy[:, 1], list(OMEGAS), expected)
    assert modes[1, 2] > 0.3 * modes[0, 2]  # (the second mode is well excited)
    for n in range(2):
        assert abs(modes[n, 1] / OMEGAS[n] - 1) < 2e-3  # (the lumped mass's frequencies)
        assert abs(modes[n, 0] / expected[n] - 1) < 5e-3, (n, modes[n, 0], expected[n])
    if parts == "stiffness":  # (it grows with the frequency: the second mode is damped w2 / w1 times more)
        assert abs(modes[1, 0] / modes[0, 0] / (w2 / w1) - 1) < 5e-3
    assert abs(modes[2, 0] / expected[2] - 1) < 0.03  # (a weak third mode, fitted less well)
    # energy: what the mechanical energy loses is the damping's work, to 1e-6 of the initial energy
    en = hist.energy
    u0 = en["strain"][0]
    assert en["dissipated"][-1] > 0.5 * u0 and np.all(np.diff(en["dissipated"]) >= -1e-15 * u0)
    assert np.max(np.abs(en["balance_error"])) < 1e-6 * u0


def test_axial_modes_of_an_extensible_bar_are_damped_too() -> None:
    # a stout bar (its bending needs few segments at the short steps of the axial period), stretched and
    # released: the tip's history after three periods holds the first two axial modes
    section = {"E": E, "b": 0.1, "h": 0.1, "rho": RHO}
    wa = math.pi / (2 * L) * math.sqrt(E / RHO)
    ta = 2 * math.pi / wa
    zeta = 0.02
    stiffness = 2 * zeta / wa
    spec = {"analysis": "dynamic",
            "joints": [{"id": "A", "x": 0.0, "y": 0.0, "ground": "fixed"}, {"id": "B", "x": L, "y": 0.0}],
            "links": [{"id": "L1", "start": "A", "end": "B", "section": section}],
            "dynamics": {"time": {"end": 8 * ta, "step": ta / 50}, "newmark": {"a1": 0.5, "a2": 0.5},
                         "damping": {"stiffness": stiffness}, "preload": [{"joint": "B", "Fx": 1e5}],
                         "rotary_inertia": False},
            "solver": {"time_limit": None, "segments": 32, "steps": 4, "model": "extensible"}}
    hist = simulate(spec)
    assert hist.completed, hist.message
    t, xy = hist.joint_track("B")
    stretch = xy[:, 0] - L
    assert abs(stretch[0] / (1e5 * L / (E * 0.01)) - 1) < 1e-6  # (the preload's static stretch)
    late = t > 3 * ta
    modes = fitted_modes(t[late] - t[late][0], stretch[late], [wa, 3 * wa], [zeta, 3 * zeta])
    assert abs(modes[0, 1] / wa - 1) < 2e-3
    assert abs(modes[0, 0] / zeta - 1) < 5e-3, modes
    assert abs(modes[1, 0] / (3 * zeta) - 1) < 0.03, modes
    en = hist.energy
    assert np.max(np.abs(en["balance_error"])) < 1e-6 * en["strain"][0]


def test_no_damping_dissipates_nothing() -> None:
    hist = simulate(two_link_cantilever(0.0, 0.0, 0.2, 0.01))
    assert hist.completed, hist.message
    assert np.all(hist.energy["dissipated"] == 0.0)


@pytest.mark.parametrize("value", [-1e-3, 1e4, "fast"])
def test_a_bad_stiffness_damping_names_its_field(value: object) -> None:
    spec = two_link_cantilever(0.0, 0.0, 0.2, 0.01)
    spec["dynamics"]["damping"]["stiffness"] = value
    with pytest.raises(SpecError) as err:
        load_spec(spec)
    assert any(f == "dynamics.damping.stiffness" for f, _ in err.value.problems), err.value.problems
