"""Dynamics (thesis Ch. 3-4) against independent references.

References, all independent of the code under test:
- the Euler-Bernoulli cantilever's frequencies ``beta_n^2 sqrt(EI / (rho A L^4))``, ``beta_1 = 1.875104``,
  ``beta_2 = 4.694091``, and the average acceleration rule's known period elongation ``(omega dt)^2 / 12``;
- Rayleigh's quotient with the closed-form first mode shape for the rotational inertia's correction;
- the frequency equation of a cantilever with a tip mass,
  ``1 + cos b cosh b + (m0 / (rho A L)) b (cos b sinh b - sin b cosh b) = 0``;
- the spinning rod's steady extension (thesis Eq. 4.2), ``L (tan(aL) / (aL) - 1)``, ``a = omega sqrt(rho / E)``;
- energy: with ``a1 = a2 = 1/2`` the energy of a load that starts from zero equals its work;
- a load applied slowly (with damping) ends at the static solve of the same mechanism.
Frequencies come from a least-squares fit of cosines and sines to the tip's history (scipy), not from the
solver.
"""

from __future__ import annotations

import json
import math

import numpy as np
import pytest
from scipy.optimize import brentq

from benchmarks.dynamics import fitted_frequencies  # (a least-squares fit of the history: no solver)
from solver import SpecError, load_spec, solve
from solver.dynamics import ENERGY_FIELDS, iter_simulation, simulate

BETA1, BETA2 = 1.875104, 4.694091
L, B, H, E, RHO = 1.0, 0.02, 0.002, 2e11, 7850.0
EI, RHO_A = E * B * H**3 / 12, RHO * B * H
OMEGA1 = BETA1**2 * math.sqrt(EI / (RHO_A * L**4))
T1 = 2 * math.pi / OMEGA1


def cantilever(end: float, step: float, *, preload: list | None = None, loads: list | None = None,
               sigma: float = 0.0, rotary: bool = False, section: dict | None = None, mass: float | None = None,
               gravity: list | None = None, segments: int = 4, steps: int = 8, damping: float = 0.0) -> dict:
    tip: dict = {"id": "B", "x": L, "y": 0.0}
    if mass is not None:
        tip["mass"] = mass
    spec = {"analysis": "dynamic",
            "joints": [{"id": "A", "x": 0.0, "y": 0.0, "ground": "fixed"}, tip],
            "links": [{"id": "L1", "start": "A", "end": "B",
                       "section": section or {"E": E, "b": B, "h": H, "rho": RHO}}],
            "loads": loads or [],
            "dynamics": {"time": {"end": end, "step": step}, "newmark": {"sigma": sigma},
                         "damping": {"mass": damping}, "preload": preload or [], "rotary_inertia": rotary},
            "solver": {"time_limit": None, "segments": segments, "steps": steps}}
    if gravity is not None:
        spec["gravity"] = gravity
    return spec


@pytest.mark.parametrize("lumping", ["gregory", "trapezoidal"])
def test_first_period_is_the_euler_bernoulli_one(lumping):
    # released from a small tip load: mostly the first mode, some of the second
    spec = cantilever(4 * T1, T1 / 100, preload=[{"joint": "B", "Fy": 1e-3}])
    spec["dynamics"]["mass_lumping"] = lumping
    hist = simulate(spec)
    assert hist.completed, hist.message
    t, xy = hist.joint_track("B")
    w1 = fitted_frequencies(t, xy[:, 1], [OMEGA1, OMEGA1 * (BETA2 / BETA1) ** 2])[0]
    assert abs(w1 / OMEGA1 - 1) < 1e-3  # the 0.1 %
    # and the error is what the rule and the lumped mass explain: Newmark's elongation (omega dt)^2 / 12 plus,
    # for the trapezoidal lumping, its 0.5 / N^2 (32 nodes); Gregory's weights leave O(N^-4) (the test's 2 %
    # of the elongation is 3 / N^2)
    elongation = (OMEGA1 * T1 / 100) ** 2 / 12
    if lumping == "trapezoidal":
        predicted = elongation + 0.5 / 32**2
        assert abs((1 - w1 / OMEGA1) - predicted) < 0.35 * predicted
    else:
        assert abs((1 - w1 / OMEGA1) - elongation) < 0.02 * elongation


def test_gregory_lumping_converges_with_the_fourth_power_of_the_node_spacing():
    # the first cantilever frequency at a short time step (elongation 2e-5, subtracted): the trapezoidal error
    # falls by 4 from 8 to 16 nodes, Gregory's by 16 or more, and is far smaller
    errors = {}
    dt = T1 / 400
    for lumping in ("trapezoidal", "gregory"):
        for segments in (2, 4):
            spec = cantilever(3 * T1, dt, preload=[{"joint": "B", "Fy": 1e-3}], segments=segments, steps=4)
            spec["dynamics"].update(newmark={"a1": 0.5, "a2": 0.5}, mass_lumping=lumping)
            hist = simulate(spec)
            assert hist.completed, hist.message
            t, xy = hist.joint_track("B")
            w1 = fitted_frequencies(t, xy[:, 1], [OMEGA1, OMEGA1 * (BETA2 / BETA1) ** 2])[0]
            errors[lumping, segments] = abs(1 - w1 / OMEGA1 - (OMEGA1 * dt) ** 2 / 12)
    assert 3.5 < errors["trapezoidal", 2] / errors["trapezoidal", 4] < 4.5
    assert abs(errors["trapezoidal", 2] * 8**2 - 0.45) < 0.02  # (the 0.45 / N^2 of the docs)
    assert errors["gregory", 2] / errors["gregory", 4] > 12
    assert errors["gregory", 2] < 0.01 * errors["trapezoidal", 2]


def test_second_mode_when_excited():
    # a tip moment against a tip force that cancels most of the first mode's share; 128 mass nodes
    T2 = T1 * (BETA1 / BETA2) ** 2
    hist = simulate(cantilever(3 * T1, T2 / 60, preload=[{"joint": "B", "Fy": 1e-3, "M": -0.55e-3}], segments=8,
                               steps=16))
    assert hist.completed, hist.message
    t, xy = hist.joint_track("B")
    w = fitted_frequencies(t, xy[:, 1], [OMEGA1, OMEGA1 * (BETA2 / BETA1) ** 2])
    w2_ref = BETA2**2 * math.sqrt(EI / (RHO_A * L**4))
    elongation = (w2_ref * T2 / 60) ** 2 / 12
    assert abs(w[1] / w2_ref - 1 + elongation) < 5e-4


def test_energy_is_the_work_of_a_load_that_starts_from_zero():
    # a1 = a2 = 1/2 without damping: T + U - W stays at its start to 1e-6 of the energy over 10 periods
    ramp = "1e-3*0.5*(1 - cos(pi*min(t, 0.2)/0.2))"
    hist = simulate(cantilever(10 * T1, T1 / 100, loads=[{"joint": "B", "Fy": ramp}]))
    assert hist.completed, hist.message
    scale = float(np.max(hist.energy["strain"]))
    assert scale > 0 and np.max(np.abs(hist.energy["work_loads"])) > 0.5 * scale
    assert float(np.max(np.abs(hist.energy["balance_error"]))) < 1e-6 * scale
    assert set(hist.energy) == set(ENERGY_FIELDS)


def test_rotational_inertia_lowers_the_frequency_by_rayleighs_correction():
    # a deep section: r^2 = I / A = h^2 / 12; Rayleigh with the EB mode: w^2 = w_EB^2 / (1 + r^2 J),
    # J = int phi'^2 / int phi^2 of the closed-form first mode
    h = 0.08
    sec = {"E": E, "b": B, "h": h, "rho": RHO}
    ei, ra = E * B * h**3 / 12, RHO * B * h
    w_eb = BETA1**2 * math.sqrt(ei / (ra * L**4))
    T = 2 * math.pi / w_eb
    s = (math.cosh(BETA1) + math.cos(BETA1)) / (math.sinh(BETA1) + math.sin(BETA1))
    x = np.linspace(0, L, 20001)
    k = BETA1 / L
    phi = np.cosh(k * x) - np.cos(k * x) - s * (np.sinh(k * x) - np.sin(k * x))
    dphi = k * (np.sinh(k * x) + np.sin(k * x) - s * (np.cosh(k * x) - np.cos(k * x)))
    J = np.trapezoid(dphi**2, x) / np.trapezoid(phi**2, x)
    ratio_ref = 1 / math.sqrt(1 + h**2 / 12 * J)
    w = {}
    for rotary in (False, True):
        hist = simulate(cantilever(3 * T, T / 200, preload=[{"joint": "B", "Fy": 1.0}], rotary=rotary, section=sec,
                                   segments=4, steps=16))
        assert hist.completed, hist.message
        t, xy = hist.joint_track("B")
        w[rotary] = fitted_frequencies(t, xy[:, 1], [w_eb, w_eb * 6.2])[0]
    assert 1 - ratio_ref > 5e-4  # (a correction the test can see)
    assert abs((1 - w[True] / w[False]) / (1 - ratio_ref) - 1) < 0.05


def test_tip_mass_frequency_equation():
    # thesis Ex. I.2's kind of experiment (a mass at the tip), small amplitude, against the exact frequency
    m0 = 0.5 * RHO_A * L

    def f(b: float) -> float:
        return 1 + math.cos(b) * math.cosh(b) + m0 / (RHO_A * L) * b * (math.cos(b) * math.sinh(b)
                                                                       - math.sin(b) * math.cosh(b))
    beta = brentq(f, 0.5, BETA1)
    w_ref = beta**2 * math.sqrt(EI / (RHO_A * L**4))
    T = 2 * math.pi / w_ref
    hist = simulate(cantilever(4 * T, T / 100, preload=[{"joint": "B", "Fy": 1e-3}], mass=m0, steps=16))
    assert hist.completed, hist.message
    t, xy = hist.joint_track("B")
    w = fitted_frequencies(t, xy[:, 1], [w_ref, 6 * w_ref])[0]
    elongation = (w_ref * T / 100) ** 2 / 12
    assert abs(w / w_ref - 1 + elongation) < 5e-4
    assert np.max(hist.energy["kinetic_masses"]) > 0.5 * np.max(hist.energy["kinetic_y"])


def spinning_rod(case: int, dt: float) -> tuple[dict, float, float]:
    """Thesis Table 4.3 (case 1, 2): the spec, the rod length and the steady extension of Eq. 4.2."""
    Lr, rho, I, A, Er, Ts, ws = [(8, 2767.77, 8.214e-9, 7.299e-5, 6.895e10, 15, 2),
                                 (10, 3000, 1.997e-7, 4e-4, 7e10, 15, 6)][case - 1]
    tau = f"min(t, {Ts})"  # Eq. 4.1 with min(): the spin-up, then a constant rate
    psi = f"({ws}/{Ts})*({tau}**2/2 + ({Ts}/(2*pi))**2*(cos(2*pi*{tau}/{Ts}) - 1)) + {ws}*(t - {tau})"
    spec = {"analysis": "dynamic",
            "joints": [{"id": "O", "x": 0, "y": 0, "ground": "fixed"}, {"id": "T", "x": Lr, "y": 0}],
            "links": [{"id": "rod", "start": "O", "end": "T", "section": {"E": Er, "I": I, "A": A, "rho": rho}}],
            "loads": [{"joint": "O", "rotation": psi}],
            "dynamics": {"time": {"end": 19.0, "step": dt, "output_every": 5}},
            "solver": {"time_limit": None, "segments": 4, "steps": 16}}
    a = ws * math.sqrt(rho / Er)
    return spec, Lr, Lr * (math.tan(a * Lr) / (a * Lr) - 1)


@pytest.mark.parametrize("case", [1, 2])
def test_spinning_rod_steady_extension(case):
    # the rod's stretch (arc length of the deformed centre line from the frames' samples) after the spin-up,
    # averaged over the last 3 s, against Eq. 4.2 (thesis Table 4.4: 2.7385e-5 m and 5.144e-4 m); the chord's
    # projection on the hub direction is shortened by the bending vibration the spin-up leaves
    spec, Lr, ref = spinning_rod(case, 0.005)
    hist = simulate(spec)
    assert hist.completed, hist.message
    late = [f for f in hist.frames if f.t >= 16.0]
    stretch = [float(np.sum(np.hypot(np.diff(f.links["rod"]["x"]), np.diff(f.links["rod"]["y"])))) - Lr for f in late]
    assert abs(np.mean(stretch) / ref - 1) < 1e-3
    # the hub does the work: kinetic + strain energy = work of the prescribed rotation, less what the
    # thesis' sigma = 0.005 dissipates (a little, never a gain)
    en = hist.energy
    total = en["kinetic_x"][-1] + en["kinetic_y"][-1] + en["kinetic_rotation"][-1] + en["strain"][-1]
    assert 0.98 * en["work_prescribed"][-1] < total <= en["work_prescribed"][-1] * (1 + 1e-9)


def test_a_slow_load_ends_at_the_static_solution():
    # Fy grows over 20 first periods, then holds; mass damping settles the rest
    F = 0.05
    ramp = f"{F}*0.5*(1 - cos(pi*min(t, {20 * T1})/{20 * T1}))"
    hist = simulate(cantilever(30 * T1, T1 / 40, loads=[{"joint": "B", "Fy": ramp}], damping=2.0))
    assert hist.completed, hist.message
    static = solve({"joints": [{"id": "A", "x": 0, "y": 0, "ground": "fixed"}, {"id": "B", "x": L, "y": 0}],
                    "links": [{"id": "L1", "start": "A", "end": "B", "section": {"E": E, "b": B, "h": H}}],
                    "loads": [{"joint": "B", "Fy": F}], "solver": {"model": "extensible"}})
    x, y = hist.frames[-1].joints["B"]
    assert static.converged
    assert abs(y - static.joints[1].y) < 2e-3 * abs(static.joints[1].y)
    assert abs(x - static.joints[1].x) < 2e-3 * abs(static.joints[1].y)


def test_frames_stream_as_they_are_computed():
    spec = cantilever(10 * T1 / 100, T1 / 100, loads=[{"joint": "B", "Fy": {"t": [0, 0.05], "value": [0, 1e-3]}}])
    spec["dynamics"]["time"]["output_every"] = 2
    frames = iter_simulation(spec)
    first = next(frames)
    assert first.t == 0.0 and first.joints["B"] == pytest.approx((L, 0.0))
    rest = list(frames)
    assert [round(f.t / (T1 / 100)) for f in rest] == [2, 4, 6, 8, 10]
    assert all(set(f.links["L1"]) >= {"x", "y", "psi", "M", "n0", "n1"} for f in rest)


def test_time_limit_and_failure_are_results():
    spec = cantilever(100 * T1, T1 / 100, preload=[{"joint": "B", "Fy": 1e-3}])
    spec["solver"]["time_limit"] = 0.3
    hist = simulate(spec)
    assert hist.status == "failed" and "time limit" in hist.message and " t = " in hist.message
    assert 0 < len(hist.frames) < 10001


@pytest.mark.parametrize("change, field", [
    ({"analysis": "forward"}, "dynamics"),
    ({"dynamics": None}, "dynamics"),
    ({"links": [{"id": "L1", "start": "A", "end": "B", "EI": 1.0}]}, "links[0].section"),
    ({"loads": [{"joint": "B", "Fy": "2*q"}]}, "loads[0]"),
    ({"loads": [{"joint": "B", "Fy": {"t": [0, 0], "value": [1, 2]}}]}, "loads[0]"),
    ({"dynamics": {"time": {"end": 1e6, "step": 1e-3}}}, "dynamics.time"),
    ({"dynamics": {"time": {"end": 1, "step": 1e-2}, "newmark": {"a1": 0.4, "a2": 0.4}}}, "dynamics.newmark"),
])
def test_bad_dynamic_specs_name_the_field(change, field):
    spec = {**cantilever(0.1, 0.01), **change}
    if spec.get("dynamics") is None:
        spec.pop("dynamics")
    with pytest.raises(SpecError) as err:
        load_spec(spec)
    assert field in str(err.value)


def test_static_specs_reject_time_and_mass():
    static = {"joints": [{"id": "A", "x": 0, "y": 0, "ground": "fixed"}, {"id": "B", "x": 1, "y": 0, "mass": 1.0}],
              "links": [{"id": "L1", "start": "A", "end": "B", "EI": 1.0}], "loads": [{"joint": "B", "Fy": "t"}]}
    with pytest.raises(SpecError) as err:
        solve(static)
    assert "joints[1].mass" in str(err.value) and "loads[0].Fy" in str(err.value)
    with pytest.raises(SpecError, match="analysis"):
        simulate({**static, "joints": [{"id": "A", "x": 0, "y": 0, "ground": "fixed"}, {"id": "B", "x": 1, "y": 0}],
                  "loads": []})


def test_thesis_example_i1_period():
    # Ex. I.1 at the thesis' amplitude (tip y 0.4061 m, 37 % of L): the thesis computes 0.49 s and measures
    # 0.485 s; the linear Euler-Bernoulli period of this rod is 0.4716 s, and the large amplitude lengthens
    # it only a little (the tip also shortens towards the clamp)
    from specs import EXAMPLES

    hist = simulate(EXAMPLES / "ch4_ex1_free_vibration.json")
    assert hist.completed, hist.message
    t, xy = hist.joint_track("B")
    ei, ra, length = 2e11 * 0.0127 * 0.0032**3 / 12, 7850 * 0.0127 * 0.0032, 1.11
    w_lin = BETA1**2 * math.sqrt(ei / (ra * length**4))
    w = fitted_frequencies(t, xy[:, 1], [w_lin, 6.27 * w_lin])[0]
    period = 2 * math.pi / w
    assert abs(period / (2 * math.pi / w_lin) - 1) < 0.02
    assert abs(period / 0.49 - 1) < 0.05 and abs(period / 0.485 - 1) < 0.04
    assert abs(hist.energy["balance_error"][-1]) < 0.02 * hist.energy["strain"][0]


def test_reactions_balance_the_motion_of_a_rigidly_hanging_weight():
    # a tip mass on a clamped rod under gravity, released from its static sag under the same weight: at rest
    # it stays (the preload is its weight), and the support holds weight of rod and mass
    m0 = 0.01
    g = [0.0, -9.81]
    hist = simulate(cantilever(0.05, 0.005, preload=[{"joint": "B", "Fy": -m0 * 9.81}], mass=m0, gravity=g,
                               steps=16))
    assert hist.completed, hist.message
    first, last = hist.frames[0], hist.frames[-1]
    assert last.joints["B"] == pytest.approx(first.joints["B"], abs=1e-9)
    Fx, Fy, M = last.reactions["A"]
    weight = (m0 + RHO_A * L) * 9.81
    assert Fy == pytest.approx(weight, rel=1e-6) and abs(Fx) < 1e-9 * weight
    assert max(hist.energy["kinetic_y"]) < 1e-12 * hist.energy["strain"][0]


def test_a_rod_released_undeformed_under_gravity_starts_with_its_weights_potential():
    # a cantilever raised 1 m and released straight under its weight: the first frame's gravity energy is
    # rho A L g y (the weight at its height; it was 0, leaving the balance off by it), and the energy then
    # equals it plus the strain and kinetic energy the fall gives
    y0, g = 1.0, 9.81
    spec = cantilever(0.3 * T1, T1 / 200, gravity=[0.0, -g])
    for j in spec["joints"]:
        j["y"] = y0
    hist = simulate(spec)
    assert hist.completed, hist.message
    weight_energy = RHO_A * L * g * y0
    assert hist.energy["gravity"][0] == pytest.approx(weight_energy, rel=1e-12)
    drop = weight_energy - min(hist.energy["gravity"])
    assert drop > 0.0
    assert np.max(np.abs(hist.energy["balance_error"])) < 1e-3 * drop


def test_adaptive_steps_meet_their_tolerance():
    # the local error estimate drives the steps: a tighter tol takes more steps and leaves only the mass
    # lumping's error (the trapezoidal one's 0.45 / N^2, N = 32 nodes) in the first frequency
    out = {}
    for tol in (1e-6, 1e-8):
        spec = cantilever(4 * T1, T1 / 10, preload=[{"joint": "B", "Fy": 1e-3}])
        spec["dynamics"]["time"]["tol"] = tol
        spec["dynamics"]["mass_lumping"] = "trapezoidal"
        hist = simulate(spec)
        assert hist.completed and "adaptive" in hist.message, hist.message
        t, xy = hist.joint_track("B")
        out[tol] = (hist.steps, fitted_frequencies(t, xy[:, 1], [OMEGA1, 6.27 * OMEGA1])[0] / OMEGA1 - 1)
        assert np.all(np.diff(hist.times) > 0) and hist.times[-1] == pytest.approx(4 * T1)
    assert out[1e-8][0] > 3 * out[1e-6][0]
    lumping = 0.45 / 32**2
    assert abs(out[1e-8][1] + lumping) < 0.3 * lumping < abs(out[1e-6][1] + lumping)


def test_fixed_steps_are_evened_out_to_the_end():
    # 1 s at T/400 leaves a sliver of a last step, which the shooting could not take (bench, session 6)
    hist = simulate(cantilever(1.0, T1 / 400, preload=[{"joint": "B", "Fy": 1e-3}]))
    assert hist.completed, hist.message
    steps = np.diff(hist.times)
    assert hist.times[-1] == pytest.approx(1.0) and np.ptp(steps) < 1e-12 and steps[0] <= T1 / 400


def test_fourbar_energy_equals_the_applied_work():
    # issue 11 (thesis Fig. 4.18): the four-bar driven by the crank moment M(t) of Eq. 4.5, a1 = a2 = 1/2, no
    # damping: its kinetic and strain energy equal the work of M(t) within 0.5 % over the whole run at dt 0.5 ms
    # (at the example's own 1 ms the rule's error on the large rotations is 0.8 % at the end, 1 % at most)
    from specs import EXAMPLES

    spec = json.loads((EXAMPLES / "ch4_ex5_fourbar.json").read_text())
    spec["dynamics"]["time"]["step"] = 0.0005
    hist = simulate(spec)
    assert hist.completed, hist.message
    en = hist.energy
    work = en["work_loads"] + en["work_prescribed"]
    assert work[-1] > 100.0  # J: the moment does work
    assert float(np.max(np.abs(en["balance_error"]))) < 0.005 * work[-1]
