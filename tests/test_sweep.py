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
