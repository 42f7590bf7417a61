"""Multiple shooting system: the assembled Jacobian (variational equations) against
finite differences of the residual, with several segments, shear, rigid links and extras."""

import numpy as np
import pytest
from specs import cantilever, sixbar

from solver import build_model
from solver._kernel import INTEGRATORS
from solver._shooting import Discretization, Problem


def _fd_check(model, segments, shear=None):
    nl = len(model.links)
    shear = shear or tuple(0.0 for _ in range(nl))
    disc = Discretization(tuple(segments), tuple(10 for _ in range(nl)), tuple(shear), INTEGRATORS["dop853"])
    prob = Problem(model, disc)
    rng = np.random.default_rng(3)
    z = prob.initial_guess() + 0.05 * rng.standard_normal(prob.n)
    G, J, ok = prob.residual_jacobian(z, 0.7)
    assert ok and G.shape == (prob.n,) and J.shape == (prob.n, prob.n)
    eps = 1e-6
    fd = np.empty_like(J)
    for c in range(prob.n):
        dz = np.zeros(prob.n)
        dz[c] = eps
        fd[:, c] = (prob.residual_jacobian(z + dz, 0.7, jacobian=False)[0]
                    - prob.residual_jacobian(z - dz, 0.7, jacobian=False)[0]) / (2 * eps)
    np.testing.assert_allclose(J, fd, rtol=1e-6, atol=1e-7)
    return prob


@pytest.mark.parametrize("segments", [(1, 1, 1, 1, 1), (3, 1, 2, 4, 1)])
def test_sixbar_jacobian(segments):
    prob = _fd_check(build_model(sixbar(Fy=1.5)), segments)
    assert prob.n == 30 + 4 * sum(s - 1 for s in segments)


def test_rigid_link_and_prescribed_displacement_jacobian():
    spec = sixbar()
    spec["links"][2]["rigid"] = True
    spec["links"][2].pop("EI")
    spec["loads"] = [{"joint": "J4", "dy": -0.02}, {"joint": "J2", "Fx": 0.3}]
    _fd_check(build_model(spec), (2, 1, 1, 3, 1))


def test_shear_jacobian():
    spec = cantilever(P=3.0)
    spec["links"][0].pop("EI")
    spec["links"][0]["section"] = {"E": 12.0, "b": 1.0, "h": 1.0, "G": 4.0}
    _fd_check(build_model(spec), (3,), shear=(20.0,))


def test_initial_guess_is_exact_at_zero_load():
    model = build_model(sixbar())
    disc = Discretization((2, 2, 2, 2, 2), (12,) * 5, (0.0,) * 5, INTEGRATORS["dop853"])
    prob = Problem(model, disc)
    G, _, ok = prob.residual_jacobian(prob.initial_guess(), 0.0)
    assert ok and np.max(np.abs(G)) < 1e-13


def test_banded_factorization_matches_dense_lu():
    # the compiled banded LU (reverse Cuthill-McKee order, partial pivoting) against LAPACK on the shooting
    # Jacobian of a long chain, and on random banded matrices that need pivoting
    from solver import solve
    from solver._shooting import _banded_solve, problem_for, solve_system
    from solver._solve import cached_model

    n_links = 40
    spec = {"joints": [{"id": "J0", "x": 0.0, "y": 0.0, "ground": "fixed"}]
            + [{"id": f"J{i}", "x": i / n_links, "y": 0.0} for i in range(1, n_links + 1)],
            "links": [{"id": f"L{i}", "start": f"J{i}", "end": f"J{i + 1}", "EI": 1.0} for i in range(n_links)],
            "loads": [{"joint": f"J{n_links}", "Fy": 1.0}]}
    res = solve(spec)
    model, _ = cached_model(spec)
    prob = problem_for(model, res._state.disc)
    assert prob.band[0], prob.band[3:]  # large and narrow: banded
    _, J, _ = prob.residual_jacobian(res._state.z, 1.0)
    rhs = np.random.default_rng(1).standard_normal(prob.n)
    np.testing.assert_allclose(solve_system(J, rhs, prob.band), np.linalg.solve(J, rhs), rtol=1e-9, atol=1e-11)
    rng = np.random.default_rng(2)
    for n, kl, ku in ((30, 2, 3), (60, 5, 1), (45, 0, 4)):
        A = np.zeros((n, n))
        for i in range(n):
            for j in range(max(0, i - kl), min(n, i + ku + 1)):
                A[i, j] = rng.standard_normal()
        if kl:
            A[np.arange(n), np.arange(n)] *= 1e-3  # small diagonal: the pivots come from below
        else:
            A[np.arange(n), np.arange(n)] += 3.0  # (no rows below to pivot from: keep it well conditioned)
        perm = rng.permutation(n)
        Ap = A[np.argsort(perm)][:, np.argsort(perm)]  # scrambled so that perm restores the band
        R = rng.standard_normal((n, 2))
        X = _banded_solve(Ap, R, perm.astype(np.int64), perm.astype(np.int64), np.int64(kl), np.int64(ku))
        # backward stable like LAPACK's dense LU: a residual of the same order
        dense = np.linalg.solve(Ap, R)
        assert np.abs(Ap @ X - R).max() <= 100 * np.abs(Ap @ dense - R).max() + 1e-13


def _loaded_sixbar(rigid: bool = False) -> dict:
    """The six-bar with every kind of distributed and follower load: a varying dead load, a follower pressure
    (on a link with a dead load as well), self-weight, and a follower force at a free joint."""
    spec = sixbar(Fy=0.8)
    spec["gravity"] = [0.0, -9.81]
    spec["links"][0]["line_load"] = {"qx": "0.4*(1-u)", "qy": "-0.3*sin(pi*u)"}
    spec["links"][1]["line_load"] = {"normal": 0.9, "qy": 0.2}
    spec["links"][3]["line_load"] = {"normal": -0.6}
    spec["links"][4].pop("EI")
    spec["links"][4]["section"] = {"E": 30.0, "b": 0.1, "h": 0.1, "rho": 5.0}
    spec["loads"].append({"joint": "J3", "Fx": 0.3, "Fy": -0.5, "follower": True})
    if rigid:
        spec["links"][2] = {"id": "L3", "start": "J5", "end": "J3", "rigid": True, "line_load": {"qx": -0.7}}
    return spec


@pytest.mark.parametrize("rigid", [False, True])
def test_line_and_follower_load_jacobian(rigid):
    _fd_check(build_model(_loaded_sixbar(rigid)), (2, 3, 1, 2, 1))


def test_line_load_jacobian_under_simo_reissner():
    spec = _loaded_sixbar()
    for ln in spec["links"]:
        ln["EA"], ln["GA"] = 40.0, 25.0
    model = build_model(spec)
    nl = len(model.links)
    disc = Discretization((2, 2, 1, 2, 1), (10,) * nl, (0.0,) * nl, INTEGRATORS["dop853"],
                          tuple((1.0 / 40.0 * model.F_ref, 1.0 / 25.0 * model.F_ref) for _ in range(nl)))
    prob = Problem(model, disc)
    z = prob.initial_guess() + 0.05 * np.random.default_rng(5).standard_normal(prob.n)
    G, J, ok = prob.residual_jacobian(z, 0.7)
    eps = 1e-6
    fd = np.column_stack([(prob.residual_jacobian(z + eps * e, 0.7, jacobian=False)[0]
                           - prob.residual_jacobian(z - eps * e, 0.7, jacobian=False)[0]) / (2 * eps)
                          for e in np.eye(prob.n)])
    assert ok
    np.testing.assert_allclose(J, fd, rtol=1e-6, atol=1e-7)


def test_band_storage_assembly_equals_the_dense_jacobian():
    """A large ladder with line and follower loads: the compiled iterations' band storage holds exactly the
    dense Jacobian's entries, and its banded LU solves like LAPACK's dense one."""
    from specs import ladder_spec

    from solver._shooting import JAC_BAND, _all_flows, _assemble, dense_from_band, solve_system

    spec = ladder_spec(40)
    spec["links"][3]["line_load"] = {"qy": "-0.5*u", "normal": 0.2}
    spec["loads"].append({"joint": "T10", "Fx": 0.01, "follower": True})
    model = build_model(spec)
    nl = len(model.links)
    prob = Problem(model, Discretization((2,) * nl, (4,) * nl, (0.0,) * nl, INTEGRATORS["dop853"]))
    assert prob.band[0], "the ladder's layout should use the band"
    z = prob.initial_guess() + 0.01 * np.random.default_rng(7).standard_normal(prob.n)
    G, J, ok = prob.residual_jacobian(z, 0.6)
    y1, S, _, _ = _all_flows(z, True, False, *prob._flow_args)
    Gb, JB = _assemble(z, y1, S, 0.6 * (model.BL @ model.load_values), JAC_BAND, *prob._asm_args)
    assert JB.shape[1] < prob.n // 2
    np.testing.assert_array_equal(Gb, G)
    np.testing.assert_allclose(dense_from_band(JB, prob.band), J, rtol=0, atol=1e-15)
    rhs = np.random.default_rng(8).standard_normal(prob.n)
    np.testing.assert_allclose(solve_system(JB, rhs, prob.band), np.linalg.solve(J, rhs), rtol=1e-9, atol=1e-9)
