import json
import subprocess
import sys
from pathlib import Path

from specs import cantilever

from solver.cli import main


def _write(tmp_path, name, spec):
    p = tmp_path / name
    p.write_text(json.dumps(spec))
    return str(p)


def test_solve_batch_writes_results_and_exit_codes(tmp_path, capsys):
    good = _write(tmp_path, "good.json", cantilever(P=1.0, tol=1e-8))
    checked = cantilever(P=1.0, tol=1e-8)
    checked["checks"] = {"J2.dy": {"max": 0.1}}
    bad_check = _write(tmp_path, "checked.json", checked)
    out = tmp_path / "out"
    assert main(["solve", good, "-q", "-o", str(tmp_path / "r.json")]) == 0
    data = json.loads((tmp_path / "r.json").read_text())
    assert data["status"] == "converged" and abs(data["joints"][1]["y"] - 0.30172) < 1e-4
    assert main(["solve", good, bad_check, "-q", "-o", str(out)]) == 1
    assert sorted(p.name for p in out.iterdir()) == ["checked.result.json", "good.result.json"]
    err = capsys.readouterr().err
    assert "checks violated: J2.dy" in err


def test_invalid_spec_exit_code_and_field(tmp_path, capsys):
    spec = cantilever()
    spec["links"][0]["EI"] = -1
    path = _write(tmp_path, "bad.json", spec)
    assert main(["solve", path]) == 2
    err = capsys.readouterr().err
    assert "links[0].EI" in err and "EI must be > 0" in err


def test_non_convergence_exit_code(tmp_path, capsys):
    path = _write(tmp_path, "hard.json", cantilever(P=50.0, max_iterations=1, continuation=False))
    assert main(["solve", path, "-q"]) == 1
    assert "FAILED" in capsys.readouterr().err


def test_sweep_csv_and_json(tmp_path):
    path = _write(tmp_path, "c.json", cantilever(P=0.0, tol=1e-8))
    out = tmp_path / "s.csv"
    assert main(["sweep", path, "--load", "0", "--field", "Fy", "--to", "1", "--steps", "5", "-q", "-o", str(out)]) == 0
    lines = out.read_text().splitlines()
    assert len(lines) == 6 and lines[0].startswith("step,J2.Fy,status")
    js = tmp_path / "s.json"
    assert main(["sweep", path, "--field", "Fy", "--to", "1", "--steps", "3", "-q", "-o", str(js)]) == 0
    assert json.loads(js.read_text())["values"] == [0.0, 0.5, 1.0]


def test_tables_and_schema(tmp_path, capsys):
    path = _write(tmp_path, "c.json", cantilever())
    assert main(["tables", path]) == 0
    text = capsys.readouterr().out
    assert "6 unknowns, 6 equations" in text and "psi1(0) = 0 [eta1(0)]" in text
    assert main(["tables", path, "--json"]) == 0
    assert json.loads(capsys.readouterr().out)["counts"] == {"unknowns": 6, "equations": 6}
    assert main(["schema"]) == 0
    schema = json.loads(capsys.readouterr().out)
    assert "joints" in schema["properties"] and "links" in schema["properties"]


def test_console_script_runs():
    proc = subprocess.run([sys.executable, "-m", "solver.cli", "schema"], capture_output=True, text=True, timeout=120)
    assert proc.returncode == 0 and '"title": "Spec"' in proc.stdout


def test_first_run_says_it_compiles_and_later_runs_only_load(tmp_path):
    # a cache without the compiled marker stands for a fresh install (holding the kernels already, so that the
    # test does not spend a minute compiling): the first run says what it does and leaves the marker, the next
    # run is silent
    import os
    import shutil

    import numba

    from solver._jit import compiled_marker

    cache = tmp_path / "numba"
    shutil.copytree(numba.config.CACHE_DIR, cache, ignore=shutil.ignore_patterns(".cmech-compiled-*"))
    env = {**os.environ, "NUMBA_CACHE_DIR": str(cache)}
    cmd = [sys.executable, "-m", "solver.cli", "solve", "examples/ch2_table2_3_cantilever.json"]
    first = subprocess.run(cmd, capture_output=True, text=True, timeout=600, env=env)
    assert first.returncode == 0, first.stderr
    assert "compiling the solver kernels" in first.stderr and "kernels compiled in" in first.stderr
    marker = compiled_marker()
    assert marker is not None and list(cache.glob(".cmech-compiled-*")) == [cache / marker.name]
    again = subprocess.run(cmd, capture_output=True, text=True, timeout=600, env=env)
    assert again.returncode == 0 and "compiling" not in again.stderr, again.stderr
    assert "converged" in first.stdout and "converged" in again.stdout


def _short_dynamic(tmp_path, **time):
    spec = json.loads((Path(__file__).parent.parent / "examples" / "ch4_ex4_slider_crank.json").read_text())
    spec["dynamics"]["time"].update(time)
    path = tmp_path / "dyn.json"
    path.write_text(json.dumps(spec))
    return path


def test_simulate_writes_csv_and_ndjson(tmp_path, capsys):
    path = _short_dynamic(tmp_path, end=0.05)
    out = tmp_path / "h.csv"
    assert main(["simulate", str(path), "-q", "-o", str(out)]) == 0
    rows = out.read_text().splitlines()
    assert rows[0].startswith("t,A.x,A.y") and "balance_error" in rows[0] and len(rows) == 12
    nd = tmp_path / "h.ndjson"
    assert main(["simulate", str(path), "-q", "-o", str(nd)]) == 0
    lines = [json.loads(x) for x in nd.read_text().splitlines()]
    assert lines[-1]["status"] == "completed" and len(lines) == 12 and "joints" in lines[0]


def test_simulate_exit_codes(tmp_path, capsys):
    assert main(["simulate", "examples/ch5_ex2_sixbar.json", "-q"]) == 2
    assert "cmech solve" in capsys.readouterr().err
    spec = json.loads(_short_dynamic(tmp_path, end=100.0).read_text())
    spec["solver"]["time_limit"] = 0.2
    path = tmp_path / "slow.json"
    path.write_text(json.dumps(spec))
    assert main(["simulate", str(path), "-q", "-o", str(tmp_path / "x.csv")]) == 1
    err = capsys.readouterr().err
    assert "FAILED" in err and "time limit" in err and "t = " in err
