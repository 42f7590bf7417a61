"""solve_batch: references independent of the code (Frisch-Fay, Euler's column, equilibrium), single solves
of the same cases, bad input, files, and a bounded seeded fuzz."""

from __future__ import annotations

import copy
import json
import math
import time
from pathlib import Path

import numpy as np
import pytest
from reference.frisch_fay import cantilever_tip
from specs import cantilever, sixbar

from solver import SpecError, solve
from solver.batch import STATUS_COLUMNS, solve_batch

EXAMPLES = Path(__file__).resolve().parents[2] / "examples"

# Euler's critical load of a clamped-free column, P_cr = pi^2 EI / (4 L^2) (L = EI = 1)
P_CR = math.pi**2 / 4


def _case_spec(spec: dict, **loads: float) -> dict:
    out = copy.deepcopy(spec)
    out["loads"][0].update(loads)
    return out


@pytest.mark.parametrize("workers", [1, 2])
def test_cantilever_cases_meet_the_closed_form(workers: int) -> None:
    Fy = np.linspace(0.2, 3.0, 57)
    r = solve_batch(cantilever(P=1.0, tol=1e-8), {"loads[0].Fy": Fy}, workers=workers)
    assert r["converged"].all()
    assert (r["solved_by"] == "batch").sum() >= 50  # (the compiled loop, not single solves)
    for i in range(0, Fy.size, 7):
        x, y, th = cantilever_tip(float(Fy[i]), math.pi / 2)
        assert abs(r["joint.J2.x"][i] - x) < 1e-8 and abs(r["joint.J2.y"][i] - y) < 1e-8
        assert abs(r["joint.J2.rotation"][i] - th) < 1e-8
        assert r["error_estimate"][i] <= 1e-8
        # the clamp holds the tip load and its moment about the root
        assert abs(r["reaction.J1.Fy"][i] + Fy[i]) < 1e-10
        assert abs(r["reaction.J1.M"][i] + Fy[i] * x) < 1e-8
    assert (r["stable"] == 1).all()


def test_sixbar_batch_equals_single_solves() -> None:
    """Where the single solve lands on the batch's grid (the reference case's: here the largest loads), the
    answers agree to rounding; elsewhere both are within their error estimates of the exact answer."""
    spec = sixbar(Fy=1.0, tol=1e-8)
    Fy = np.linspace(-2.0, 2.0, 41)
    r = solve_batch(spec, {"loads[0].Fy": Fy})
    assert r["converged"].all()
    same_grid = 0
    for i in range(0, Fy.size, 4):
        one = solve(_case_spec(spec, Fy=float(Fy[i])))
        assert one.converged
        diff = 0.0
        for j in one.joints:
            for q in ("x", "y", "rotation"):
                diff = max(diff, abs(getattr(j, q) - r[f"joint.{j.id}.{q}"][i]))
        for rc in one.reactions:
            for q in ("Fx", "Fy", "M"):
                diff = max(diff, abs(getattr(rc, q) - r[f"reaction.{rc.joint}.{q}"][i]))
        for ln in one.links:
            diff = max(diff, abs(ln.h - r[f"link.{ln.id}.h"][i]), abs(ln.v - r[f"link.{ln.id}.v"][i]))
            # the end moments are the moment field's ends
            assert abs(ln.samples.M[0] - r[f"link.{ln.id}.M0"][i]) < 1e-9
            assert abs(ln.samples.M[-1] - r[f"link.{ln.id}.M1"][i]) < 1e-9
        if i in (0, Fy.size - 1):  # (the reference case and its mirror: the batch's grid)
            same_grid += 1
            assert diff < 1e-12
        else:
            assert diff < 10 * (one.error_estimate + r["error_estimate"][i]) + 1e-12
    assert same_grid == 2


def test_sixbar_reactions_balance_the_load() -> None:
    Fy = np.linspace(-3.0, 3.0, 25)
    r = solve_batch(sixbar(Fy=1.0), {"loads[0].Fy": Fy})
    grounds = ("J1", "J5", "J6")
    sx = sum(r[f"reaction.{g}.Fx"] for g in grounds)
    sy = sum(r[f"reaction.{g}.Fy"] for g in grounds)
    assert np.max(np.abs(sx)) < 1e-9 and np.max(np.abs(sy + Fy)) < 1e-9


@pytest.mark.parametrize("workers", [1, 2])
def test_stability_tracks_euler_buckling_along_the_cases(workers: int) -> None:
    """A straight column under growing axial compression.  One thread follows the straight branch from the
    first case (warm starts): stable below Euler's load, one negative mode above it (up to 9 P_cr, the
    second mode).  A second thread starts from the single solve of its first case, above P_cr: the
    buckled branch, stable.  Tracking the Jacobian's sign gives the counts of assessing every case."""
    P = np.linspace(0.2, 3.0, 29) * P_CR
    spec = cantilever(P=1.0, alpha=math.pi, tol=1e-8)
    track = solve_batch(spec, {"loads[0].Fx": -P}, stability="track", workers=workers)
    full = solve_batch(spec, {"loads[0].Fx": -P}, stability="full", workers=workers)
    assert track["converged"].all()
    straight = np.abs(track["joint.J2.y"]) < 1e-9
    expect = np.where(straight & (P > P_CR), 1, 0)
    away = np.abs(P / P_CR - 1.0) > 1e-3
    np.testing.assert_array_equal(full["negative_modes"][away], expect[away])
    np.testing.assert_array_equal(track["negative_modes"], full["negative_modes"])
    np.testing.assert_array_equal(track["stable"][away], 1 - expect[away])
    if workers == 1:
        assert straight[away].all()  # (the first case is below P_cr: the batch stays on the straight branch)
    else:
        assert not straight[P > 1.01 * P_CR].all()  # (the second thread's single solve buckled)
    assert any("stability assessed at" in n for n in track.notes)


def test_rigidity_cases_scale_the_load_index() -> None:
    """links[0].EI varies k = P L^2 / EI: each case is a new structure."""
    EI = np.array([0.5, 0.8, 1.0, 2.0, 4.0])
    r = solve_batch(cantilever(P=1.0, tol=1e-8), {"links[0].EI": EI})
    assert r["converged"].all()
    for i, ei in enumerate(EI):
        x, y, _ = cantilever_tip(1.0, math.pi / 2, EI=float(ei))
        assert abs(r["joint.J2.x"][i] - x) < 1e-8 and abs(r["joint.J2.y"][i] - y) < 1e-8
    assert any("a model per case" in n for n in r.notes)


def test_geometry_and_load_paths_together() -> None:
    """joints[J2].x sets the length; the load varies with it."""
    L = np.array([0.8, 1.0, 1.25])
    F = np.array([1.0, 0.5, 2.0])
    r = solve_batch(cantilever(P=1.0, tol=1e-8), {"joints[J2].x": L, "loads[0].Fy": F})
    for i in range(L.size):
        x, y, _ = cantilever_tip(float(F[i]), math.pi / 2, L=float(L[i]))
        assert abs(r["joint.J2.x"][i] - x) < 1e-8 and abs(r["joint.J2.y"][i] - y) < 1e-8
        assert abs(r["joint.J2.dx"][i] - (x - L[i])) < 1e-8


def test_shape_coefficient_cases_equal_single_solves() -> None:
    spec = json.loads((EXAMPLES / "ch5_grasper_link_2term.json").read_text())
    del spec["links"][0]["length"]  # (the closing length follows the shape)
    c2 = [0.70, 0.78, 0.85]
    r = solve_batch(spec, {"links[0].shape.sine[1]": c2})
    assert r["converged"].all()
    for i, v in enumerate(c2):
        s = copy.deepcopy(spec)
        s["links"][0]["shape"]["sine"][1] = v
        one = solve(s)
        tip = next(rc for rc in one.reactions if rc.joint == "T")
        assert abs(tip.Fy - r["reaction.T.Fy"][i]) < 1e-8 * abs(tip.Fy)


def test_a_case_that_fails_says_so_without_an_answer() -> None:
    spec = cantilever(P=1.0, tol=1e-8, max_iterations=3, continuation=False)
    r = solve_batch(spec, {"loads[0].Fy": [1.0, 2e3, 1.1]})
    assert r["converged"][0] and r["converged"][2]
    assert not r["converged"][1] and r["status"][1] == "failed"
    assert math.isnan(r["joint.J2.y"][1]) and r.messages[1]
    assert r["solved_by"][1] == "single"


def test_columns_and_row() -> None:
    r = solve_batch(cantilever(), {"loads[0].Fy": [0.5, 1.0]})
    assert r.names[: len(STATUS_COLUMNS)] == list(STATUS_COLUMNS)
    assert "loads[0].Fy" in r.names and len(r) == 2
    row = r.row(1)
    assert row["loads[0].Fy"] == 1.0 and row["status"] == "converged" and row["message"] == ""
    assert "2 cases: 2 converged" in r.summary()


def test_cases_from_csv_and_results_to_parquet_and_csv(tmp_path: Path) -> None:
    pq = pytest.importorskip("pyarrow.parquet")
    cases = tmp_path / "cases.csv"
    cases.write_text("loads[0].Fy,links[L1].EI\n0.5,1.0\n1.0,2.0\n\n1.5,1.0\n")
    r = solve_batch(cantilever(tol=1e-8), cases)
    assert len(r) == 3 and r["converged"].all()
    r.write(tmp_path / "out.parquet")
    back = pq.read_table(tmp_path / "out.parquet").to_pydict()
    assert back["joint.J2.y"] == r["joint.J2.y"].tolist()
    r.write(tmp_path / "out.csv")
    head, *rows = (tmp_path / "out.csv").read_text().splitlines()
    assert head.split(",")[0] == "case" and len(rows) == 3
    col = head.split(",").index("joint.J2.y")
    assert float(rows[1].split(",")[col]) == r["joint.J2.y"][1]  # (written to round-trip exactly)
    # a results table read back as cases: its case values are the inputs again ("case" is skipped)
    pa = pytest.importorskip("pyarrow")
    pq.write_table(pa.table({"case": [0, 1], "loads[0].Fy": [0.5, 1.5]}), tmp_path / "cases.parquet")
    r2 = solve_batch(cantilever(tol=1e-8), tmp_path / "cases.parquet")
    assert r2["loads[0].Fy"].tolist() == [0.5, 1.5] and r2["converged"].all()
    assert abs(r2["joint.J2.y"][0] - r["joint.J2.y"][0]) < 1e-12  # (another path: one model, not one per case)
    with pytest.raises(ValueError, match="csv or .parquet"):
        r.write(tmp_path / "out.txt")


BAD_CASES = [
    ({"loads[0].Fz": [1.0]}, "cases['loads[0].Fz']", "no 'Fz'"),
    ({"links[L9].EI": [1.0]}, "cases['links[L9].EI']", "no item with id"),
    ({"links[0].start": [1.0]}, "cases['links[0].start']", "not a number"),
    ({"solver.tol": [1e-6]}, "cases['solver.tol']", "not a case value"),
    ({"loads[0].Fy": [1.0, math.nan]}, "cases['loads[0].Fy']", "finite"),
    ({"loads[0].Fy": [1.0, 2.0], "links[0].EI": [1.0, 2.0, 3.0]}, "cases['loads[0].Fy']", "one per case"),
    ({"loads[0].Fy": [1e30]}, "cases['loads[0].Fy']", "bending scale"),
    ({"loads[0].Fy": ["a"]}, "cases['loads[0].Fy']", "numbers"),
    ({"joints[3].x": [1.0]}, "cases['joints[3].x']", "beyond"),
    ({}, "cases", "no case columns"),
    ({"loads[0].Fy": []}, "cases", "no cases"),
    (42, "cases", "mapping"),
]


@pytest.mark.parametrize(("cases", "field", "words"), BAD_CASES)
def test_bad_cases_name_the_field(cases: object, field: str, words: str) -> None:
    with pytest.raises(SpecError) as exc:
        solve_batch(cantilever(), cases)
    assert any(f == field and words in m for f, m in exc.value.problems), exc.value.problems


def test_bad_files_and_specs(tmp_path: Path) -> None:
    (tmp_path / "c.txt").write_text("x")
    with pytest.raises(SpecError, match="csv or .parquet"):
        solve_batch(cantilever(), tmp_path / "c.txt")
    (tmp_path / "ragged.csv").write_text("loads[0].Fy\n1\n1,2\n")
    with pytest.raises(SpecError, match="line 3"):
        solve_batch(cantilever(), tmp_path / "ragged.csv")
    with pytest.raises(SpecError, match="cannot read"):
        solve_batch(cantilever(), tmp_path / "missing.csv")
    dyn = json.loads((EXAMPLES / "ch4_ex1_free_vibration.json").read_text())
    with pytest.raises(SpecError, match="simulate"):
        solve_batch(dyn, {"joints[0].x": [0.0]})
    with pytest.raises(SpecError, match="stability"):
        solve_batch(cantilever(), {"loads[0].Fy": [1.0]}, stability="some")


FUZZ_SECONDS = 25.0


def test_fuzzed_cases_give_answers_or_say_why() -> None:
    """Seeded random cases over the examples' numbers (loads, rigidities, coordinates), values spread over
    decades and signs: every call returns (or raises SpecError), every converged row is finite and
    every failed one has no numbers and a message."""
    rng = np.random.default_rng(12)
    bases = [sixbar(Fy=1.0), cantilever(P=1.0),
             json.loads((EXAMPLES / "ch2_ex4_planar_spring.json").read_text())]
    t_end = time.perf_counter() + FUZZ_SECONDS
    calls = 0
    while time.perf_counter() < t_end and calls < 40:
        spec = copy.deepcopy(bases[calls % len(bases)])
        spec["solver"] = {**spec.get("solver", {}), "time_limit": 5.0}
        paths = []
        for k, ld in enumerate(spec["loads"]):
            paths += [f"loads[{k}].{f}" for f in ("Fx", "Fy", "M", "dx", "dy") if isinstance(ld.get(f), int | float)]
        paths += [f"links[{k}].EI" for k, ln in enumerate(spec["links"]) if "EI" in ln]
        paths += [f"joints[{k}].x" for k in range(len(spec["joints"]))]
        pick = list(rng.choice(paths, size=min(len(paths), int(rng.integers(1, 3))), replace=False))
        n = int(rng.integers(1, 12))
        cases = {}
        for p in pick:
            base = abs(float(eval_path(spec, p))) or 1.0
            cases[p] = base * rng.choice([-1.0, 1.0], n) * 10.0 ** rng.uniform(-2, 2, n)
        calls += 1
        try:
            r = solve_batch(spec, cases)
        except SpecError as exc:
            assert exc.problems
            continue
        ok = r["converged"]
        answer = [k for k in r.names if k.startswith(("joint.", "reaction.", "link."))]
        for k in answer:
            assert np.isfinite(r[k][ok]).all(), (pick, k)
            assert np.isnan(r[k][~ok]).all(), (pick, k)
        assert all(r.messages[i] for i in np.flatnonzero(~ok))
        assert (r["error_estimate"][ok] <= spec["solver"].get("tol", 1e-8) * (1 + 1e-12)).all()
    assert calls >= 10


def eval_path(spec: dict, path: str) -> float:
    """The spec's value at a fuzz path (test helper: indices only)."""
    node: object = spec
    for part in path.replace("]", "").split("."):
        name, *idx = part.split("[")
        node = node[name]  # type: ignore[index]
        for i in idx:
            node = node[int(i)]  # type: ignore[index]
    return float(node)  # type: ignore[arg-type]


class _Frame:
    """A stand-in for a pandas DataFrame (pandas is not a dependency): columns and to_dict("list")."""

    def __init__(self, data: dict[str, list[float]]) -> None:
        self._data = data
        self.columns = list(data)

    def to_dict(self, orient: str) -> dict[str, list[float]]:
        assert orient == "list"
        return self._data


def test_cases_from_a_dataframe() -> None:
    r = solve_batch(cantilever(tol=1e-8), _Frame({"loads[0].Fy": [0.5, 1.0], "links[0].EI": [1.0, 2.0]}))
    assert r["converged"].all() and r["links[0].EI"].tolist() == [1.0, 2.0]
    x, y, _ = cantilever_tip(1.0, math.pi / 2, EI=2.0)
    assert abs(r["joint.J2.y"][1] - y) < 1e-8


def test_cli_solve_with_cases(tmp_path: Path, capsys: pytest.CaptureFixture) -> None:
    from solver.cli import main

    cases = tmp_path / "cases.csv"
    cases.write_text("loads[0].Fy\n-1\n0\n1\n")
    out = tmp_path / "out.csv"
    assert main(["solve", str(EXAMPLES / "ch5_ex2_sixbar.json"), "--cases", str(cases), "-o", str(out)]) == 0
    rows = out.read_text().splitlines()
    assert len(rows) == 4 and rows[0].startswith("case,status")
    assert "3 cases: 3 converged" in capsys.readouterr().err
    assert main(["solve", str(EXAMPLES / "ch5_ex2_sixbar.json"), "--cases", str(cases), "-o",
                 str(tmp_path / "out.txt")]) == 2
    (tmp_path / "bad.csv").write_text("loads[0].Fq\n1\n")
    assert main(["solve", str(EXAMPLES / "ch5_ex2_sixbar.json"), "--cases", str(tmp_path / "bad.csv"), "-q"]) == 2
    assert "cases['loads[0].Fq']" in capsys.readouterr().err
    (tmp_path / "far.csv").write_text("loads[0].Fy\n1\n2e3\n")
    stiff = tmp_path / "stiff.json"
    stiff.write_text(json.dumps(cantilever(tol=1e-8, max_iterations=3, continuation=False)))
    assert main(["solve", str(stiff), "--cases", str(tmp_path / "far.csv"), "-q", "-o",
                 str(tmp_path / "far.parquet")]) == 1
    assert "1 cases failed, first case 1" in capsys.readouterr().err
