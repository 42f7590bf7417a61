"""The step's shooting system: its exact Jacobian against central differences, on mechanisms with pins, a
slider, extras and a point mass (thesis Ch. 4 examples)."""

from __future__ import annotations

import json

import numpy as np
import pytest
from specs import EXAMPLES

from solver import load_spec
from solver.dynamics import _simulate


def _assert_jacobian_matches(st, z, beta, alpha, w, mass_beta, kv=_simulate.UNDAMPED, seed=0) -> None:
    """The step's exact Jacobian at ``z`` against central differences of its residual along random directions."""
    dyn = st.dyn
    y1, S, _, _, ok = dyn.flow(z, beta, alpha, kv=kv)
    assert np.all(ok)
    G, J = dyn.residual_jacobian(z, y1, S, w, alpha, mass_beta, st.mass_weight)
    J = J if isinstance(J, np.ndarray) else J.toarray()
    assert G.shape == (dyn.n,) and J.shape == (dyn.n, dyn.n)
    rng = np.random.default_rng(seed)
    for _ in range(3):
        d = rng.normal(size=dyn.n)
        eps = 1e-6
        g = []
        for sgn in (1.0, -1.0):
            zz = z + sgn * eps * d
            y1s, _, _, _, _ = dyn.flow(zz, beta, alpha, sens=False, kv=kv)
            g.append(dyn.residual_jacobian(zz, y1s, S, w, alpha, mass_beta, st.mass_weight, jac=False)[0])
        fd = (g[0] - g[1]) / (2 * eps)
        assert np.max(np.abs(fd - J @ d)) <= 1e-6 * (1.0 + np.max(np.abs(J @ d)))


@pytest.mark.parametrize("name", ["ch4_ex5_fourbar", "ch4_ex4_slider_crank", "ch4_ex2_tip_mass_20g",
                                  "ch4_ex3_spinning_rod_case1"])
@pytest.mark.parametrize("stiffness", [0.0, 1e-3])
def test_jacobian_matches_central_differences(name, stiffness):
    # with stiffness damping, the Kelvin-Voigt terms (qf < 1, random stage offsets) are in the Jacobian too
    spec = json.loads((EXAMPLES / f"{name}.json").read_text())
    spec["dynamics"]["damping"] = {"stiffness": stiffness}
    st = _simulate._setup(load_spec(spec))
    dyn = st.dyn
    rng = np.random.default_rng(3)
    z = st.z0 + 1e-3 * rng.normal(size=dyn.n)
    nodes = dyn.aux.shape[1] + 1
    beta = np.concatenate([rng.normal(size=(dyn.K, nodes, 3)), rng.normal(size=(dyn.K, nodes, 3))], axis=-1)
    alpha = 50.0
    kv = (0.7, 1e-3 * rng.normal(size=dyn.stage_shape())) if stiffness else _simulate.UNDAMPED
    w = rng.normal(size=st.base.size)
    mass_beta = rng.normal(size=(len(dyn.masses), 4))
    _assert_jacobian_matches(st, z, beta, alpha, w, mass_beta, kv)


@pytest.mark.parametrize(("name", "rigid"), [("ch4_ex5_fourbar", (0, 2)), ("ch4_ex4_slider_crank", (0,)),
                                             ("ch4_ex1_free_vibration", (0,))])
def test_jacobian_of_rigid_bodies_matches_central_differences(name, rigid):
    """Rigid links: their nodes move with the body (rotation, reference point, Newmark's angular velocity), at
    random Newmark data of the bodies; a free vibration's link rigid at a clamp is a body that cannot move."""
    spec = json.loads((EXAMPLES / f"{name}.json").read_text())
    for i in rigid:
        spec["links"][i]["rigid"] = True
    st = _simulate._setup(load_spec(spec))
    dyn = st.dyn
    flag = dyn.body[:, 0] != 0.0
    assert flag.sum() == len(rigid)
    rng = np.random.default_rng(5)
    dyn.body[flag, 4:] = rng.normal(size=(int(flag.sum()), dyn.body.shape[1] - 4))
    z = st.z0 + 1e-3 * rng.normal(size=dyn.n)
    nodes = dyn.aux.shape[1] + 1
    beta = rng.normal(size=(dyn.K, nodes, 6))
    alpha = 50.0
    w = rng.normal(size=st.base.size)
    mass_beta = rng.normal(size=(len(dyn.masses), 4))
    _assert_jacobian_matches(st, z, beta, alpha, w, mass_beta, seed=5)


@pytest.mark.parametrize(("name", "link", "pressure", "stiffness"), [("ch4_ex5_fourbar", 1, 30.0, 0.0),
                                                                    ("ch4_ex1_free_vibration", 0, 0.1, 0.0),
                                                                    ("ch4_ex1_free_vibration", 0, 0.1, 1e-3)])
def test_jacobian_with_a_follower_pressure_matches_central_differences(name, link, pressure, stiffness):
    """A follower pressure turns and stretches with the centre line: its force rows follow ``x', y'``."""
    spec = json.loads((EXAMPLES / f"{name}.json").read_text())
    spec["links"][link]["line_load"] = {"normal": pressure}
    spec["dynamics"]["damping"] = {"stiffness": stiffness}
    spec["solver"]["model"] = "extensible"
    st = _simulate._setup(load_spec(spec))
    dyn = st.dyn
    assert st.pressure_weights is not None and np.count_nonzero(dyn.par[:, 7]) > 0
    rng = np.random.default_rng(7)
    z = st.z0 + 1e-3 * rng.normal(size=dyn.n)
    beta = rng.normal(size=(dyn.K, dyn.aux.shape[1] + 1, 6))
    kv = (0.7, 1e-3 * rng.normal(size=dyn.stage_shape())) if stiffness else _simulate.UNDAMPED
    w = rng.normal(size=st.base.size)
    mass_beta = rng.normal(size=(len(dyn.masses), 4))
    _assert_jacobian_matches(st, z, beta, 50.0, w, mass_beta, kv, seed=7)


@pytest.mark.parametrize("reverse", [False, True])  # (the force turned with a link's start, or its end)
def test_jacobian_with_follower_forces_matches_central_differences(reverse):
    sec = {"E": 2e11, "b": 0.02, "h": 0.002, "rho": 7850.0}
    links = [{"id": "L1", "start": "A", "end": "B", "section": sec},
             {"id": "L2", "start": "B", "end": "C", "section": sec}]
    if reverse:
        links[1]["start"], links[1]["end"] = "C", "B"
    spec = {"analysis": "dynamic",
            "joints": [{"id": "A", "x": 0, "y": 0, "ground": "fixed"}, {"id": "B", "x": 0.5, "y": 0.1},
                       {"id": "C", "x": 1.0, "y": 0.0}],
            "links": links,
            "loads": [{"joint": "C", "Fx": -30.0, "Fy": 4.0, "follower": True},
                      {"joint": "B", "Fy": "2*sin(9*t)", "follower": True}],
            "dynamics": {"time": {"end": 0.1, "step": 0.01}}, "solver": {"segments": 2, "steps": 4}}
    st = _simulate._setup(load_spec(spec))
    dyn = st.dyn
    assert len(dyn.fol) == 4  # (two forces, each in the x and y force rows of its joint)
    assert set(dyn.fol[:, 4].tolist()) == ({0, 1} if reverse else {1})
    rng = np.random.default_rng(6)
    z = st.z0 + 1e-2 * rng.normal(size=dyn.n)
    nodes = dyn.aux.shape[1] + 1
    beta = rng.normal(size=(dyn.K, nodes, 6))
    alpha = 50.0
    w = rng.normal(size=st.base.size)
    _assert_jacobian_matches(st, z, beta, alpha, w, np.zeros((0, 4)), seed=6)


def test_compiled_lu_solve_equals_lapack() -> None:
    """The chord loop's triangular solves on LAPACK getrf's factors (pivoted rows) equal numpy's solve."""
    from solver.dynamics._problem import _GETRF, _lu_solve

    rng = np.random.default_rng(4)
    for n in (1, 5, 144):
        A = rng.normal(size=(n, n)) + (0.5 * n if n > 1 else 1.0) * np.eye(n)[rng.permutation(n)]
        b = rng.normal(size=n)
        lu, piv, info = _GETRF(A)
        assert info == 0
        x = _lu_solve(lu, piv, b)
        assert np.max(np.abs(x - np.linalg.solve(A, b))) < 1e-10 * (1 + np.max(np.abs(x)))


def test_warm_up_compiles_the_chord_loop() -> None:
    """The compiled chord iterations are reached by the warm-up (no compilation inside a simulation's clock)."""
    from solver.dynamics import warm_up_dynamics
    from solver.dynamics._problem import chord_iterations

    warm_up_dynamics()
    assert chord_iterations.signatures
