"""Design optimization: the thesis' Table 5.8, a Bessel closed form, closed-form optima of a cantilever,
sensitivities against finite differences of full solves, bad design blocks, and a bounded fuzz."""

from __future__ import annotations

import copy
import json
import math
import time
from pathlib import Path

import numpy as np
import pytest
from reference.frisch_fay import cantilever_tip
from scipy.optimize import brentq
from scipy.special import j0
from specs import cantilever, sixbar

from solver import SpecError, solve
from solver.cli import main
from solver.design import DesignProblem, optimize

EXAMPLES = Path(__file__).resolve().parents[2] / "examples"
H_FACTOR = (1.016 / 1.000) ** 3  # the printed H against the H = 1 mm that reproduces the thesis' forces
X_TIP, L_MAX = 0.0508, 0.085      # Table 5.7: the tip's x and the length bound of Eq. 5.8


def _example(n: int) -> dict:
    return json.loads((EXAMPLES / f"ch5_grasper_design_{n}term.json").read_text())


def _tip_force(spec: dict, sine: list[float]) -> float:
    s = copy.deepcopy(spec)
    s["links"][0]["shape"]["sine"] = list(sine)
    s.pop("design", None)
    res = solve(s)
    assert res.converged
    return next(r.Fy for r in res.reactions if r.joint == "T")


@pytest.mark.parametrize("n", [1, 2, 3])
def test_table_5_8_grasper_optima(n: int) -> None:
    spec = _example(n)
    ref = spec["reference"]
    res = optimize(spec)
    assert res.converged, res.message
    sine = [v["value"] for v in res.variables]
    # the thesis' coefficients (fmincon's), to the few digits its flat optimum determines
    assert np.max(np.abs(np.array(sine) - ref["sine"])) < 6e-3
    F = res.objective["value"]
    assert abs(F / H_FACTOR - ref["F_N"]) < 3e-3 * ref["F_N"]
    # Eq. 5.8's bound is active, and the optimum is no worse than the thesis' shape (where that shape is feasible)
    assert abs(res.constraints[0]["value"] - L_MAX) < 1e-6 * L_MAX and res.constraints[0]["satisfied"]
    thesis_len = X_TIP / _chord_factor(ref["sine"])
    if thesis_len <= L_MAX:
        assert F <= _tip_force(spec, ref["sine"]) * (1 + 1e-6)
    assert len(res.history) == res.iterations >= 2
    assert res.history[-1].objective == pytest.approx(F, rel=1e-8)


@pytest.mark.parametrize(("sine", "thesis_F"), [([1.3, 0.385], 6.4999), ([1.1, 0.845], 6.0236),
                                               ([0.9, 1.057], 6.4017)])
def test_fig_5_15_shapes(sine: list[float], thesis_F: float) -> None:
    """The three two-term shapes of Fig. 5.15 (L = 3.34 in): their forces for dy = 0.5 in with dx unchanged."""
    spec = _example(2)
    assert abs(X_TIP / _chord_factor(sine) - L_MAX) < 1e-3 * L_MAX  # (the figure's L, from the shape alone)
    assert abs(_tip_force(spec, sine) / H_FACTOR - thesis_F) < 3e-3 * thesis_F


def _chord_factor(sine: list[float]) -> float:
    """``int_0^1 cos(eta(u)) du`` of a sine series (the chord per unit length; 2000-panel Simpson)."""
    u = np.linspace(0.0, 1.0, 2001)
    eta = sum(c * np.sin(2 * (k + 1) * math.pi * u) for k, c in enumerate(sine))
    f = np.cos(eta)
    return float((f[0] + f[-1] + 4 * f[1:-1:2].sum() + 2 * f[2:-1:2].sum()) / (3 * 2000))


def test_one_term_optimum_is_the_bessel_root() -> None:
    """With one term the bound L <= L_max decides: L J0(c1) = x_tip, since int_0^1 cos(c sin 2 pi u) du = J0(c)."""
    res = optimize(_example(1))
    c1 = brentq(lambda c: j0(c) - X_TIP / L_MAX, 0.5, 2.0, xtol=1e-14)
    assert abs(res.variables[0]["value"] - c1) < 1e-6
    assert abs(c1 - 1.3426) < 1e-4  # (Table 5.8's printed coefficient)


def test_equality_constraint_finds_the_load_for_a_deflection() -> None:
    """One variable (the tip load) and dy = -0.3 L: the feasible set is one point, Frisch-Fay's."""
    spec = cantilever(P=1.0, alpha=-math.pi / 2, tol=1e-10)
    spec["design"] = {"variables": [{"path": "loads[0].Fy", "min": -3.0, "max": -0.1}],
                      "objective": {"quantity": "strain_energy"},
                      "constraints": [{"quantity": "joint.J2.dy", "equal": -0.3}]}
    res = optimize(spec)
    assert res.converged, res.message
    P = brentq(lambda p: cantilever_tip(p, -math.pi / 2)[1] + 0.3, 0.1, 3.0, xtol=1e-14)
    assert abs(-res.variables[0]["value"] - P) < 1e-7
    assert abs(res.constraints[0]["value"] + 0.3) < 1e-7


def test_maximize_ends_at_a_bound() -> None:
    spec = cantilever(P=1.0, tol=1e-10)
    spec["design"] = {"variables": [{"path": "loads[0].Fy", "min": -1.0, "max": 2.0}],
                      "objective": {"quantity": "joint.J2.dy", "sense": "max"}}
    res = optimize(spec)
    assert res.converged and res.variables[0]["at_bound"] and res.variables[0]["value"] == 2.0
    assert abs(res.objective["value"] - cantilever_tip(2.0, math.pi / 2)[1]) < 1e-8


def _fd(dp: DesignProblem, x: np.ndarray, j: int, h: float) -> dict[str, float]:
    xp, xm = x.copy(), x.copy()
    xp[j] += h
    xm[j] -= h
    a, b = dp.solve(xp).values, dp.solve(xm).values
    return {k: (a[k] - b[k]) / (2 * h) for k in a}


SENSITIVITY_CASES = [
    ("grasper", ["links[0].shape.sine[0]", "links[0].shape.sine[1]", "links[0].section.h"],
     ["reaction.T.Fy", "reaction.T.Fx", "reaction.B.M", "link.L1.length", "strain_energy", "link.L1.max_stress",
      "link.L1.M0"]),
    ("sixbar", ["joints[J3].y", "links[L2].EI", "loads[0].Fy"],
     ["joint.J4.dy", "joint.J2.rotation", "reaction.J1.M", "link.L3.h", "link.L2.v", "stability.lowest",
      "link.L5.bending_energy"]),
]


@pytest.mark.parametrize(("scene", "paths", "names"), SENSITIVITY_CASES)
def test_sensitivities_equal_finite_differences_of_solves(scene: str, paths: list[str], names: list[str]) -> None:
    if scene == "grasper":
        spec = _example(2)
    else:
        spec = sixbar(Fy=2.0, tol=1e-11)
    spec["solver"] = {**spec.get("solver", {}), "tol": 1e-11}
    spec["design"] = {"variables": [{"path": p, "min": -10.0, "max": 10.0} for p in paths],
                      "objective": {"quantity": names[0]},
                      "constraints": [{"quantity": n, "min": -1e30} for n in names[1:]]}
    dp = DesignProblem(spec)
    pt = dp.solve(dp.x0)
    grads = dp.gradient(pt)
    for j in range(len(paths)):
        fd = _fd(dp, dp.x0, j, 1e-5 * max(abs(dp.x0[j]), 1e-3))
        for n in names:
            scale = max(abs(fd[n]), 1e-6 * (abs(pt.values[n]) + 1e-12) / max(abs(dp.x0[j]), 1e-3))
            assert abs(grads[n][j] - fd[n]) <= 1e-5 * scale, (paths[j], n, grads[n][j], fd[n])


def test_multistart_reaches_the_same_optimum() -> None:
    spec = _example(2)
    spec["design"]["multistart"] = 2
    spec["design"]["seed"] = 3
    res = optimize(spec)
    assert res.converged and len(res.starts) == 3
    single = optimize(_example(2))
    assert abs(res.objective["value"] - single.objective["value"]) < 1e-6 * single.objective["value"]


def test_time_limit_is_a_result() -> None:
    spec = _example(3)
    spec["design"]["time_limit"] = 1e-3
    res = optimize(spec)
    assert res.status == "failed" and "time limit" in res.message


BAD_DESIGNS = [
    ({"objective": {"quantity": "joint.T.speed"}}, "design.objective.quantity", "unknown quantity"),
    ({"objective": {"quantity": "joint.Q.dx"}}, "design.objective.quantity", "no joint 'Q'"),
    ({"objective": {"quantity": "link.L9.h"}}, "design.objective.quantity", "no link 'L9'"),
    ({"constraints": [{"quantity": "link.L1.length"}]}, "design.constraints[0]", "min, max or equal"),
    ({"constraints": [{"quantity": "reaction.X.Fy", "max": 1}]}, "design.constraints[0].quantity", "no joint"),
    ({"variables": [{"path": "links[0].shape.cosine[0]", "min": 0, "max": 1}]}, "design.variables[0].path",
     "no 'cosine'"),
    ({"variables": [{"path": "links[0].shape.sine[0]", "min": 2, "max": 1}]}, "design.variables[0]", "below max"),
    ({"variables": [{"path": "links[0].shape.sine[0]", "min": 1.5, "max": 2}]}, "design.variables[0]",
     "outside"),
    ({"variables": [{"path": "solver.tol", "min": 0, "max": 1}]}, "design.variables[0].path", "not a case value"),
    ({"variables": []}, "design.variables", ""),
]


@pytest.mark.parametrize(("patch", "field", "words"), BAD_DESIGNS)
def test_bad_design_blocks_name_the_field(patch: dict, field: str, words: str) -> None:
    spec = _example(1)
    spec["design"].update(patch)
    with pytest.raises(SpecError) as exc:
        optimize(spec)
    assert any(f == field and words in m for f, m in exc.value.problems), exc.value.problems


def test_no_design_block_and_quantities_the_mechanism_lacks() -> None:
    spec = _example(1)
    del spec["design"]
    with pytest.raises(SpecError) as exc:
        optimize(spec)
    assert exc.value.problems[0][0] == "design"
    spec = cantilever()
    spec["design"] = {"variables": [{"path": "loads[0].Fy", "min": 0, "max": 2}],
                      "objective": {"quantity": "reaction.J2.Fy"}}
    with pytest.raises(SpecError, match="no support or prescribed motion"):
        optimize(spec)
    spec["design"]["objective"] = {"quantity": "link.L1.max_stress"}
    with pytest.raises(SpecError, match="fibre distance"):
        optimize(spec)


def test_cli_optimize_writes_the_report_and_the_optimum_spec(tmp_path: Path, capsys: pytest.CaptureFixture) -> None:
    out, best = tmp_path / "report.json", tmp_path / "best.json"
    code = main(["optimize", str(EXAMPLES / "ch5_grasper_design_1term.json"), "-o", str(out), "--write-spec",
                 str(best), "--results"])
    assert code == 0
    report = json.loads(out.read_text())
    assert report["status"] == "converged" and report["optimum"]["status"] == "converged"
    assert "iteration" in capsys.readouterr().err
    again = solve(best)
    tip = next(r.Fy for r in again.reactions if r.joint == "T")
    assert abs(tip - report["objective"]["value"]) < 1e-9 * tip
    bad = tmp_path / "bad.json"
    spec = _example(1)
    spec["design"]["objective"]["quantity"] = "nothing"
    bad.write_text(json.dumps(spec))
    assert main(["optimize", str(bad), "-q"]) == 2


FUZZ_SECONDS = 30.0


def test_fuzzed_design_blocks_give_results_or_say_why() -> None:
    """Seeded random design blocks on the six-bar and the grasper: variables among its numbers with random
    bounds around them, random quantities and constraint bounds.  Every call returns a DesignResult
    (converged or failed, with its message and finite values) or raises SpecError, within its time limit."""
    rng = np.random.default_rng(7)
    quantities = {"sixbar": ["joint.J4.dy", "joint.J2.dx", "reaction.J1.Fx", "link.L2.h", "strain_energy",
                             "joint.J3.rotation", "stability.lowest"],
                  "grasper": ["reaction.T.Fy", "reaction.B.M", "link.L1.length", "strain_energy",
                              "link.L1.max_stress"]}
    paths = {"sixbar": ["loads[0].Fy", "links[L1].EI", "joints[J3].y", "joints[J2].x", "links[3].EI"],
             "grasper": ["links[0].shape.sine[0]", "links[0].shape.sine[1]", "links[0].section.h",
                         "loads[0].dy"]}
    t_end = time.perf_counter() + FUZZ_SECONDS
    runs = 0
    while time.perf_counter() < t_end and runs < 25:
        scene = ["sixbar", "grasper"][runs % 2]
        spec = sixbar(Fy=1.0) if scene == "sixbar" else _example(2)
        chosen = list(rng.choice(paths[scene], size=int(rng.integers(1, 3)), replace=False))
        dp_data = spec
        variables = []
        for p in chosen:
            v = _value(dp_data, p)
            span = abs(v) * float(rng.uniform(0.05, 0.8)) + 1e-3
            variables.append({"path": p, "min": v - span * float(rng.uniform(0, 1.2)),
                              "max": v + span * float(rng.uniform(0, 1.2))})
        qs = list(rng.choice(quantities[scene], size=int(rng.integers(1, 4)), replace=False))
        cons = [{"quantity": q, rng.choice(["min", "max"]): float(rng.normal())} for q in qs[1:]]
        spec["design"] = {"variables": variables, "objective": {"quantity": qs[0], "sense": str(rng.choice(
            ["min", "max"]))}, "constraints": cons, "max_iterations": 15, "time_limit": 5.0}
        runs += 1
        started = time.perf_counter()
        try:
            res = optimize(spec)
        except SpecError as exc:
            assert exc.problems
            continue
        assert time.perf_counter() - started < 5.0 + 3.0  # (the limit, and the final solve and report)
        assert res.status in ("converged", "failed") and res.message
        assert math.isfinite(res.objective["value"]) or qs[0] == "stability.lowest"
        for v in res.variables:
            assert v["min"] <= v["value"] <= v["max"]
        if res.converged:
            assert all(c["satisfied"] for c in res.constraints)
    assert runs >= 8


def _value(spec: dict, path: str) -> float:
    from solver.batch import resolve_path, spec_data

    data = spec_data(spec)
    return float(resolve_path(data, path).get(data))
