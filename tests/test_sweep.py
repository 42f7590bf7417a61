import numpy as np
import pytest
from specs import cantilever, sixbar

from solver import SpecError, solve, sweep


def test_small_load_stiffness_is_linear_theory():
    EI, L = 2.0, 0.5
    res = sweep(cantilever(P=0.0, L=L, EI=EI, tol=1e-10), field="Fy", start=0.0, stop=1e-4, steps=5)
    assert res.converged
    k = res.stiffness("J2.dy")
    np.testing.assert_allclose(k, 3 * EI / L**3, rtol=1e-6)


def test_sixbar_sweep_matches_independent_solves():
    res = sweep(sixbar(Fy=0.0), field="Fy", start=0.0, stop=2.0, steps=11)
    assert res.converged and len(res.frames) == 11
    dy = res.column("J4.dy")
    assert np.all(np.diff(dy) < 0)  # J4 moves down monotonically as J2 is pushed up
    for i in (3, 10):
        single = solve(sixbar(Fy=float(res.values[i])))
        assert dy[i] == pytest.approx(single.joint("J4").dy, abs=1e-8)
    csv = res.to_csv()
    assert csv.splitlines()[0].startswith("step,J2.Fy,status,stable,J1.dx")
    assert len(csv.splitlines()) == 12


def test_displacement_controlled_sweep_adds_load():
    res = sweep(sixbar(Fy=0.0), joint="J4", field="dy", start=0.0, stop=-0.05, steps=6)
    assert res.converged
    assert res.column("J4.dy")[-1] == pytest.approx(-0.05, abs=1e-12)
    assert "J4.Ry" in res.columns


def test_bad_sweep_arguments():
    with pytest.raises(SpecError, match="steps"):
        sweep(cantilever(), field="Fy", stop=1.0, steps=1)
    with pytest.raises(SpecError, match="field"):
        sweep(cantilever(), field="Fz", stop=1.0, steps=5)
    with pytest.raises(SpecError, match="out of range"):
        sweep(cantilever(), field="Fy", stop=1.0, steps=5, load=3)


def test_sweep_through_buckling_changes_discretization_safely():
    # frames past the Euler load are solved again cold (the stable path), on a discretization of their
    # own; the next frames warm-start from those states (issue 9 review: a wrong-sized warm start)
    import math

    from specs import cantilever

    P_E = math.pi**2 / 4
    res = sweep(cantilever(P=0.0, alpha=math.pi), field="Fx", start=0.0, stop=-20 * P_E, steps=6)
    assert res.converged and all(fr.stability.stable for fr in res.frames)


def test_sweep_by_joint_changes_the_entry_with_the_field():
    from specs import cantilever

    spec = cantilever(P=0.0)
    spec["loads"] = [{"joint": "J2", "Fx": -0.1}, {"joint": "J2", "Fy": 0.5}]
    res = sweep(spec, joint="J2", field="Fy", start=0.0, stop=1.0, steps=3)
    # the swept value replaces the Fy entry (0.5), it is not added to it
    single = solve({**spec, "loads": [{"joint": "J2", "Fx": -0.1, "Fy": 1.0}]})
    assert res.frames[-1].joint("J2").dy == pytest.approx(single.joint("J2").dy, abs=1e-10)
    # a prescribed motion in the second entry: swept there (a new value in the first would be a second dy)
    spec["loads"] = [{"joint": "J2", "Fx": -0.1}, {"joint": "J2", "dy": 0.05}]
    res = sweep(spec, joint="J2", field="dy", start=0.0, stop=0.2, steps=3)
    assert res.converged and res.frames[-1].joint("J2").dy == pytest.approx(0.2, abs=1e-12)
