"""Bossak's scheme (``dynamics.newmark.rho_inf``) against independent references.

References, independent of the code under test:
- modal superposition of the Euler-Bernoulli cantilever: a small tip preload's static deflection
  ``P x^2 (3L - x) / 6EI`` expanded in the closed-form clamped-free modes (20 of them, quadrature), each
  modal coordinate advanced by the textbook recurrence of Wood, Bossak and Zienkiewicz's alpha method for one
  undamped oscillator, written here in its usual (gamma, beta, alpha_B) form: the tip history a linear system
  must follow under that scheme, step for step, whatever its numerical damping and period error;
- a conservative system under a dissipative scheme: the energy never rises above its start.
"""

from __future__ import annotations

import json
import math

import numpy as np
import pytest
from scipy.integrate import quad
from scipy.optimize import brentq
from specs import EXAMPLES
from test_simulate import EI, RHO_A, T1, L, cantilever

from solver import SpecError, load_spec
from solver.dynamics import SCHEMES, simulate

P = 1e-3       # N: tip preload (tip at 1.25e-4 L: linear)
MODES = 20     # Euler-Bernoulli modes of the reference (8 leave 8e-5 of the static tip out; 20, 6e-7)


def _mode_roots(n: int) -> list[float]:
    """The first ``n`` roots of ``1 + cos b cosh b = 0``."""
    return [brentq(lambda b: 1 + math.cos(b) * math.cosh(b), (k + 0.5) * math.pi - 0.5, (k + 0.5) * math.pi + 0.5)
            for k in range(n)]


def _mode(b: float, x: np.ndarray | float) -> np.ndarray:
    """The clamped-free mode ``cosh kx - cos kx - s (sinh kx - sin kx)``, ``k = b / L``, written without the
    cancellation of ``cosh`` against ``sinh`` at large ``b``."""
    k = b * np.asarray(x, dtype=float) / L
    den = math.sinh(b) + math.sin(b)
    s = (math.cosh(b) + math.cos(b)) / den
    one_minus_s = (math.sin(b) - math.cos(b) - math.exp(-b)) / den
    return 0.5 * (one_minus_s * np.exp(k) + (1 + s) * np.exp(-k)) - np.cos(k) + s * np.sin(k)


def _static(x: float) -> float:
    return P * x**2 * (3 * L - x) / (6 * EI)


ROOTS = _mode_roots(MODES)


def modal_coordinates(shape) -> list[float]:
    """The coordinates of a deflection ``shape(x)`` along the Euler-Bernoulli modes (:data:`ROOTS`)."""
    return [quad(lambda x, b=b: shape(x) * float(_mode(b, x)), 0, L, limit=200)[0]
            / quad(lambda x, b=b: float(_mode(b, x)) ** 2, 0, L, limit=200)[0] for b in ROOTS]


def modal_tip(steps: int, dt: float, alpha_b: float, gamma: float, beta: float,
              start: list[float] | None = None) -> np.ndarray:
    """The tip's deflection (steps + 1,) under the alpha method, released at rest from the shape of modal
    coordinates ``start`` (default: the static shape under the tip preload): per mode ``(1 - alpha_b) a_{n+1}
    + alpha_b a_n + omega^2 u_{n+1} = 0`` with Newmark's ``u_{n+1} = u_n + dt v_n + dt^2 ((1/2 - beta) a_n +
    beta a_{n+1})``, ``v_{n+1} = v_n + dt ((1 - gamma) a_n + gamma a_{n+1})``."""
    tip = np.zeros(steps + 1)
    for b, q0 in zip(ROOTS, MODAL_START if start is None else start, strict=True):
        om2 = b**4 * EI / (RHO_A * L**4)
        u, v, a = q0, 0.0, -om2 * q0
        us = [u]
        for _ in range(steps):
            pred = u + dt * v + dt * dt * (0.5 - beta) * a
            a_new = -(alpha_b * a + om2 * pred) / (1 - alpha_b + om2 * dt * dt * beta)
            u = pred + dt * dt * beta * a_new
            v += dt * ((1 - gamma) * a + gamma * a_new)
            a = a_new
            us.append(u)
        tip += np.array(us) * float(_mode(b, L))
    return tip


MODAL_START = modal_coordinates(_static)


def _bossak(rho_inf: float) -> tuple[float, float, float]:
    """``(alpha_B, gamma, beta)`` of spectral radius ``rho_inf`` (Chung and Hulbert's WBZ member)."""
    ab = (rho_inf - 1) / (rho_inf + 1)
    return ab, 0.5 - ab, 0.25 * (1 - ab) ** 2


@pytest.mark.parametrize(("rho_inf", "per_period"), [(0.6, 10), (0.8, 20), (1.0, 10)])
def test_a_small_vibration_follows_the_modal_recurrence_step_for_step(rho_inf, per_period):
    dt = T1 / per_period
    steps = 3 * per_period
    spec = cantilever(steps * dt, dt, preload=[{"joint": "B", "Fy": P}])
    spec["dynamics"]["newmark"] = {"rho_inf": rho_inf}
    hist = simulate(spec)
    assert hist.completed, hist.message
    assert hist.alpha_m == pytest.approx(_bossak(rho_inf)[0], abs=1e-15)
    t, xy = hist.joint_track("B")
    assert len(t) == steps + 1
    ref = modal_tip(steps, dt, *_bossak(rho_inf))
    amp = float(np.max(np.abs(ref)))
    # measured 5e-6 (the 20 modes' truncation at the start, in the modes cmech and the reference resolve
    # differently, which the scheme then damps) and 1e-6 to 1.8e-6 after half a period
    assert float(np.max(np.abs(xy[:, 1] - ref))) < 2e-5 * amp
    late = t > T1 / 2
    assert float(np.max(np.abs(xy[late, 1] - ref[late]))) < 1e-5 * amp
    if rho_inf < 1:
        # the scheme is seen: the average acceleration rule's history is 7 % (rho_inf 0.8, T/20) to 37 %
        # (0.6, T/10) of the amplitude away
        newmark = modal_tip(steps, dt, 0.0, 0.5, 0.25)
        assert float(np.max(np.abs(newmark - ref))) > 0.05 * amp


def _example_for(end: float, newmark: dict | None = None) -> dict:
    spec = json.loads((EXAMPLES / "ch4_ex1_free_vibration.json").read_text())
    spec["dynamics"]["time"]["end"] = end
    if newmark is not None:
        spec["dynamics"]["newmark"] = newmark
    spec["solver"]["model"] = "elastica"  # (the auto model's stretch is 1e-6 here; the elastica is 4x faster)
    return spec


def test_ex_i1_at_the_thesis_step_runs_on_and_only_loses_energy():
    # the example (Bossak rho_inf 0.9, the thesis' dt 0.01 s) over 5 s (10 periods): completes, and the
    # energy never rises above its start (balance error <= 0; measured max 0, -2.5 % at 5 s)
    spec = _example_for(5.0)
    assert load_spec(spec).dynamics.newmark.rho_inf == 0.9  # type: ignore[union-attr]
    assert spec["dynamics"]["time"]["step"] == 0.01
    hist = simulate(spec)
    assert hist.completed, hist.message
    assert "Bossak" in hist.message
    e0 = float(hist.energy["strain"][0])
    balance = hist.energy["balance_error"]
    assert float(np.max(balance)) <= 1e-6 * e0
    assert -0.05 * e0 < float(balance[-1]) < 0.0
    # where Newmark's rule breaks: the thesis' sigma 0.005 at the same step puts energy in (15 % by 0.8 s),
    # then fails (at 0.98 s)
    newmark = simulate(_example_for(5.0, {"sigma": 0.005}))
    assert float(np.max(newmark.energy["balance_error"])) > 0.01 * e0


@pytest.mark.parametrize(("newmark", "field"), [
    ({"rho_inf": 1.2}, "dynamics.newmark.rho_inf"),
    ({"rho_inf": -0.1}, "dynamics.newmark.rho_inf"),
    ({"rho_inf": 0.9, "sigma": 0.01}, "dynamics.newmark"),
    ({"rho_inf": 0.9, "a1": 0.5, "a2": 0.5}, "dynamics.newmark"),
])
def test_bad_bossak_parameters_name_the_field(newmark, field):
    spec = cantilever(0.1, 0.01)
    spec["dynamics"]["newmark"] = newmark
    with pytest.raises(SpecError) as err:
        simulate(spec)
    assert field in str(err.value)


def test_the_named_bossak_scheme_is_the_spec_one():
    spec = cantilever(0.1, 0.01)
    spec["dynamics"]["newmark"] = {"rho_inf": 0.9}
    nm = load_spec(spec).dynamics.newmark  # type: ignore[union-attr]
    s = SCHEMES["Bossak (rho_inf 0.9)"]
    assert (s.a1, s.a2, s.alpha_m) == pytest.approx((*nm.parameters, nm.alpha_m), abs=1e-15)
    # unconditionally stable members of Newmark's family: a2 >= a1 >= 1/2
    assert s.a2 >= s.a1 >= 0.5
