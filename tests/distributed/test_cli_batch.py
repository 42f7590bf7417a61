"""``cmech batch`` and ``cmech solve --cases --scheduler local``: Dask runs from the command line."""

from __future__ import annotations

import csv
import json
from pathlib import Path

import pytest

pytest.importorskip("distributed")

from solver.cli import main  # noqa: E402

EXAMPLES = Path(__file__).resolve().parents[2] / "examples"


def test_cmech_batch_writes_a_row_per_spec(tmp_path: Path) -> None:
    bad = tmp_path / "bad.json"
    bad.write_text(json.dumps({"joints": []}))
    out = tmp_path / "rows.csv"
    code = main(["batch", str(EXAMPLES / "ch5_ex2_sixbar.json"), str(bad), "-o", str(out), "-q"])
    assert code == 2  # (an invalid spec among them)
    rows = list(csv.DictReader(out.open()))
    assert [r["status"] for r in rows] == ["converged", "error"] and "joints" in rows[1]["message"]


def test_cmech_solve_cases_on_a_local_cluster(tmp_path: Path) -> None:
    cases = tmp_path / "cases.csv"
    cases.write_text("loads[0].Fy\n" + "\n".join(str(0.1 * k) for k in range(-10, 11)) + "\n")
    local, dask = tmp_path / "local.csv", tmp_path / "dask.csv"
    spec = str(EXAMPLES / "ch5_ex2_sixbar.json")
    assert main(["solve", spec, "--cases", str(cases), "-o", str(local), "-q"]) == 0
    assert main(["solve", spec, "--cases", str(cases), "-o", str(dask), "--scheduler", "local", "--workers", "2",
                 "-q"]) == 0
    a, b = list(csv.DictReader(local.open())), list(csv.DictReader(dask.open()))
    assert [r["case"] for r in b] == [str(k) for k in range(21)]
    for ra, rb in zip(a, b, strict=True):
        assert abs(float(ra["joint.J4.dy"]) - float(rb["joint.J4.dy"])) < 1e-12
    assert main(["solve", spec, "--cases", str(cases), "--scheduler", "tcp://127.0.0.1:9", "-q"]) == 2
