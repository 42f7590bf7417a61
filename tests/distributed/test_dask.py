"""Scale-out on Dask (solver.distributed): a batch's cases in chunks on a local cluster of two worker
processes, one of them killed mid-run (every case arrives exactly once, the columns those of one serial
solve_batch); many spec files with an invalid one among them; and the errors of bad arguments."""

from __future__ import annotations

import collections
import csv
import json
import os
import signal
import sys

import numpy as np
import pytest
from specs import EXAMPLES, cantilever

from solver import SpecError, solve
from solver.batch import solve_batch

distributed = pytest.importorskip("distributed")

from solver.distributed import SPEC_FIELDS, run_cases, run_specs  # noqa: E402

FY = np.linspace(0.1, 2, 400)


@pytest.fixture(scope="module")
def cluster():
    with distributed.LocalCluster(n_workers=2, threads_per_worker=1, processes=True, dashboard_address=":0",
                                  host="127.0.0.1") as cl, distributed.Client(cl, set_as_default=False) as client:
        yield cl, client


def _same_columns(got, want, skip=("iterations",)):
    assert got.names == want.names
    for k in want.names:
        a, b = got[k], want[k]
        if k in skip:
            continue
        if a.dtype.kind == "f":
            np.testing.assert_allclose(a, b, rtol=0, atol=1e-12, err_msg=k)
        else:
            assert np.array_equal(a, b), k


def test_cases_survive_a_killed_worker(cluster, tmp_path):
    cl, client = cluster
    spec = cantilever(P=1.0, tol=1e-8)
    cases = {"loads[0].Fy": FY}
    calls: list[tuple[int, int]] = []
    killed: dict = {}

    def progress(done, total):
        calls.append((done, total))
        if not killed:  # after the first chunk: SIGKILL a worker process that holds a task (its nanny restarts it)
            busy = [addr for addr, keys in client.processing().items() if keys]
            pids = client.run(os.getpid)
            victim = busy[0] if busy else next(iter(pids))
            killed.update(addr=victim, pid=pids[victim], busy=bool(busy))
            os.kill(pids[victim], signal.SIGKILL)

    out = tmp_path / "cases.parquet"
    before = len(cl.scheduler.transition_log)
    res = run_cases(spec, cases, scheduler=client, chunk=40, output=out, progress=progress)
    assert killed["busy"], "the killed worker held no task: the test did not exercise a lost task"
    runs = collections.Counter(e[0] for e in list(cl.scheduler.transition_log)[before:]
                               if str(e[0]).startswith("cmech-cases-") and e[2] == "processing")
    assert len(runs) == 10 and max(runs.values()) >= 2, runs  # (the killed worker's tasks ran again elsewhere)
    assert calls[-1] == (400, 400) and len(calls) == 10 and [d for d, _ in calls] == sorted(d for d, _ in calls)
    assert np.array_equal(res["case"], np.arange(400)) and np.all(res.converged)
    serial = solve_batch(spec, cases, workers=1)
    _same_columns(res, serial)
    assert res.messages == serial.messages
    assert "10 chunks of up to 40 cases" in res.notes[0]
    import pyarrow.parquet as pq

    table = pq.read_table(out).to_pydict()
    assert table["case"] == list(range(400)) and table["joint.J2.y"] == res["joint.J2.y"].tolist()
    client.wait_for_workers(2, timeout=30)  # the nanny brought the killed worker back
    assert killed["pid"] not in client.run(os.getpid).values()


def test_structural_cases_and_csv(cluster, tmp_path):
    _, client = cluster
    spec = cantilever(P=1.0, tol=1e-8)
    cases = {"links[L1].EI": np.linspace(0.8, 1.6, 30), "loads[0].Fy": 1.5}
    out = tmp_path / "ei.csv"
    res = run_cases(spec, cases, scheduler=client.scheduler.address, chunk=8, output=out)
    _same_columns(res, solve_batch(spec, cases, workers=1))
    with out.open() as fh:
        rows = list(csv.DictReader(fh))
    assert [int(r["case"]) for r in rows] == list(range(30))
    assert [float(r["joint.J2.y"]) for r in rows] == res["joint.J2.y"].tolist()


def test_specs_with_an_invalid_one(cluster, tmp_path):
    _, client = cluster
    bad = tmp_path / "bad.json"
    bad_data = cantilever()
    bad_data["links"][0]["EI"] = -1.0
    bad.write_text(json.dumps(bad_data))
    garbled = tmp_path / "garbled.json"
    garbled.write_text("{not json")
    paths = [EXAMPLES / "ch5_ex2_sixbar.json", EXAMPLES / "ch2_table2_3_cantilever.json", bad, garbled,
             tmp_path / "missing.json"]
    out = tmp_path / "specs.csv"
    rows = run_specs(paths, scheduler=client, output=out)
    assert [r["spec"] for r in rows] == [str(p) for p in paths]
    assert [r["status"] for r in rows] == ["converged", "converged", "error", "error", "error"]
    assert "links[0].EI" in rows[2]["message"] and "not valid JSON" in rows[3]["message"]
    assert "cannot read spec file" in rows[4]["message"]
    for r in rows:
        assert set(SPEC_FIELDS) <= set(r)
    one = solve(EXAMPLES / "ch5_ex2_sixbar.json")
    j2 = one.joint("J2")
    assert rows[0]["joint.J2.x"] == pytest.approx(j2.x, abs=1e-12) and rows[0]["joint.J2.dy"] == pytest.approx(
        j2.dy, abs=1e-12)
    assert rows[0]["stable"] is True and rows[0]["negative_modes"] == 0 and rows[0]["error_estimate"] < 1e-6
    assert rows[2]["residual"] is None and "joint.J2.x" not in rows[2]
    with out.open() as fh:
        table = list(csv.DictReader(fh))
    assert [t["status"] for t in table] == [r["status"] for r in rows]
    assert float(table[0]["joint.J2.x"]) == rows[0]["joint.J2.x"] and table[2]["joint.J2.x"] == ""


def test_specs_on_their_own_local_cluster(tmp_path):
    out = tmp_path / "specs.ndjson"
    seen: list[tuple[int, int]] = []
    rows = run_specs([EXAMPLES / "ch2_table2_3_cantilever.json"] * 3, workers=2, output=out,
                     progress=lambda d, n: seen.append((d, n)))
    assert [r["status"] for r in rows] == ["converged"] * 3 and seen[-1] == (3, 3)
    lines = [json.loads(line) for line in out.read_text().splitlines()]
    assert len(lines) == 3 and all(x["status"] == "converged" for x in lines)


def test_a_failing_task_is_retried_then_named(cluster):
    import operator

    from solver.distributed import DistributedError
    from solver.distributed._cluster import gather_chunks

    _, client = cluster
    got: list = []
    chunks = [("cmech-test-ok", (6, 3)), ("cmech-test-bad", (1, 0))]
    with pytest.raises(DistributedError, match=r"chunk 1 \(task cmech-test-bad\) failed after 1 retries: "
                                               "ZeroDivisionError"):
        gather_chunks(client, operator.truediv, chunks, retries=1, accept=lambda cid, r: got.append((cid, r)))
    assert got in ([], [(0, 2.0)])


def test_each_chunk_carries_the_reference_case():
    from solver.distributed._dask import _chunk_values, _global_message

    values = np.array([[-3.0], [1.0], [2.0], [3.0], [0.5]])
    mags = np.abs(values[:, 0])
    ref = 0  # (as solve_batch picks it: the first of the largest)
    v, own = _chunk_values(values, 0, 2, ref, mags)  # the chunk holds it: nothing added
    assert v.tolist() == [[-3.0], [1.0]] and own == (0, 2)
    v, own = _chunk_values(values, 1, 3, ref, mags)  # smaller loads: the reference case last
    assert v.tolist() == [[1.0], [2.0], [-3.0]] and own == (0, 2)
    v, own = _chunk_values(values, 3, 5, ref, mags)  # +3 ties with it: first, so that solve_batch takes it
    assert v.tolist() == [[-3.0], [3.0], [0.5]] and own == (1, 3)
    v, own = _chunk_values(values, 1, 3, None, None)  # structural cases: no reference
    assert v.tolist() == [[1.0], [2.0]] and own == (0, 2)
    # a structural case's message names its case in the whole batch
    assert _global_message("case 3: links[0].EI: must be > 0", 3, 40) == "case 43: links[0].EI: must be > 0"
    assert _global_message("failed", 3, 40) == "failed"


def test_bad_arguments_say_what_is_wrong(tmp_path, monkeypatch):
    spec = cantilever()
    cases = {"loads[0].Fy": [1.0, 2.0]}
    with pytest.raises(ValueError, match=r"output: cases\.txt has no known suffix.*\.csv or \.parquet"):
        run_cases(spec, cases, output=tmp_path / "cases.txt")
    with pytest.raises(ValueError, match=r"output: .*\.ndjson"):
        run_specs([EXAMPLES / "ch5_ex2_sixbar.json"], output=tmp_path / "rows.xlsx")
    with pytest.raises(ValueError, match="output: the folder"):
        run_cases(spec, cases, output=tmp_path / "nowhere" / "cases.csv")
    with pytest.raises(ValueError, match="scheduler: 'my laptop' is not a Dask scheduler address"):
        run_cases(spec, cases, scheduler="my laptop")
    with pytest.raises(ConnectionError, match=r"no Dask scheduler answered at tcp://127\.0\.0\.1:1 .*dask scheduler"):
        run_cases(spec, cases, scheduler="tcp://127.0.0.1:1", connect_timeout=0.5)
    with pytest.raises(ValueError, match="workers: 0"):
        run_cases(spec, cases, workers=0)
    with pytest.raises(ValueError, match="chunk: 0"):
        run_cases(spec, cases, chunk=0)
    with pytest.raises(ValueError, match="paths: no spec files"):
        run_specs([])
    # bad cases are named before any cluster is reached
    with pytest.raises(SpecError, match=r"cases\['loads\[0\]\.Fz'\]"):
        run_cases(spec, {"loads[0].Fz": [1.0]}, scheduler="tcp://127.0.0.1:1")
    with pytest.raises(SpecError, match="tol"):
        run_cases(spec, cases, tol=1.0, scheduler="tcp://127.0.0.1:1")
    monkeypatch.setitem(sys.modules, "distributed", None)  # (Dask not installed)
    with pytest.raises(ImportError, match=r"pip install 'cmech\[distributed\]'"):
        run_cases(spec, cases)
