"""The step's shooting system: its exact Jacobian against central differences, on mechanisms with pins, a
slider, extras and a point mass (thesis Ch. 4 examples)."""

from __future__ import annotations

import json

import numpy as np
import pytest
from specs import EXAMPLES

from solver import load_spec
from solver.dynamics import _simulate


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
    y1, S, _, _, ok = dyn.flow(z, beta, alpha, kv=kv)
    assert np.all(ok)
    G, J = dyn.residual_jacobian(z, y1, S, w, alpha, mass_beta, st.mass_weight)
    J = J if isinstance(J, np.ndarray) else J.toarray()
    assert G.shape == (dyn.n,) and J.shape == (dyn.n, dyn.n)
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
