"""The solver under bad input (issue 10, section 1): a bounded run of the seeded-mutation fuzzer of
``benchmarks/fuzz.py`` (``cmech bench fuzz`` runs the long one).

``SPECS`` mutated specs of a fixed seed run in ``WORKERS`` worker processes, each with a ``TIMEOUT``; the run
stops after ``BUDGET`` seconds and the invariants are asserted for the specs that ran.  Every outcome is a
clean ``SpecError`` or a result: no other exception, hang or dead worker, no overrun of ``time_limit``, no
converged result without a valid error estimate or with non-finite values, no failed result with a NaN
residual, and every converged forward result in global equilibrium.  A failure lists the first cases with
their mutations, the message and the spec; ``benchmarks.fuzz.make_case(SEED, index)`` makes a case again and
``benchmarks.fuzz.evaluate(spec)`` runs it in this process.
"""

from __future__ import annotations

import copy
import json

import pytest

from benchmarks import fuzz

SEED = 1
SPECS = 240
WORKERS = 2
TIMEOUT = 20.0
BUDGET = 60.0


@pytest.fixture(scope="module")
def fuzz_run() -> tuple[list[dict], bool]:
    rows, complete = fuzz.run_cases(fuzz.make_cases(SPECS, SEED), workers=WORKERS, timeout=TIMEOUT,
                                    wall_limit=BUDGET)
    return rows, complete


def _report(rows: list[dict], defect: str) -> str:
    found = [r for r in rows if defect in r["defects"]]
    lines = [f"{len(found)} of {len(rows)} fuzzed specs (seed {SEED}) show {defect}:"]
    for r in found[:4]:
        lines += [f"case {r['index']} from {r['base']}, mutations: {'; '.join(r['mutations'])}",
                  f"  {r['outcome']}: {r['message']}"]
        for key in ("overrun", "bad_converged", "equilibrium", "frame"):
            if r.get(key):
                lines.append(f"  {key}: {r[key]}")
        text = json.dumps(r.get("spec"), separators=(",", ":"))
        lines.append(f"  spec: {text if len(text) <= 1500 else text[:1500] + ' ...'}")
    return "\n".join(lines)


def test_fuzz_ran_every_spec(fuzz_run):
    rows, complete = fuzz_run
    if not complete:
        pytest.skip(f"only {len(rows)} of {SPECS} fuzzed specs ran within the {BUDGET:g} s budget; the "
                    "invariants are checked on those")
    assert len(rows) == SPECS


def test_fuzz_reaches_the_solver(fuzz_run):
    # not a vacuous fuzzer: many mutated specs are valid and solve, some fail, some are rejected
    rows, _ = fuzz_run
    n = fuzz.counts(rows)
    assert n["converged"] >= 0.25 * len(rows), n
    assert n["failed"] >= 1 and n["spec_error"] >= 0.1 * len(rows), n


# Known solver defects that this seed's specs hit (the report of issue 10 has a minimal spec for each), as
# strict xfails: a fix turns the test into an unexpected pass, and then its entry goes.  None at present.
KNOWN: dict[str, str] = {}


@pytest.mark.parametrize("defect", [pytest.param(d, marks=pytest.mark.xfail(strict=True, reason=KNOWN[d]))
                                    if d in KNOWN else d for d in fuzz.DEFECTS])
def test_fuzz_invariant(fuzz_run, defect):
    rows, complete = fuzz_run
    found = [r for r in rows if defect in r["defects"]]
    if not found and not complete:
        pytest.skip(f"no {defect} in the {len(rows)} of {SPECS} specs that ran within the budget")
    assert not found, _report(rows, defect)


def test_cases_are_reproducible():
    a, b = fuzz.make_case(SEED, 17), fuzz.make_case(SEED, 17)
    assert (a.base, a.mutations) == (b.base, b.mutations)
    assert json.dumps(a.spec, sort_keys=True) == json.dumps(b.spec, sort_keys=True)
    assert fuzz.make_case(SEED, 18).mutations != a.mutations or fuzz.make_case(SEED, 18).base != a.base


def test_equilibrium_check_sees_a_missing_load():
    # the checker itself: an example balances, and the same result against a spec with one more load does not
    spec = json.loads((fuzz.EXAMPLES / "follower_loads.json").read_text())
    out = fuzz.evaluate(spec)
    assert out["outcome"] == "converged" and out["defects"] == [], out
    from solver import solve

    res = solve(copy.deepcopy(spec))
    b = fuzz.balance(spec, res)
    assert abs(b["fx"]) <= b["allowed_f"] and abs(b["fy"]) <= b["allowed_f"] and abs(b["mz"]) <= b["allowed_m"]
    more = copy.deepcopy(spec)
    more["loads"].append({"joint": "B", "Fy": 1e-4 * b["force_scale"]})
    b = fuzz.balance(more, res)
    assert abs(b["fy"]) > b["allowed_f"]


def test_equilibrium_check_allows_the_newton_residual_of_a_loose_tol():
    # seed 8, case 4970 (session 9): a cantilever at tol 1e-2 converges with residual 4.7e-6 (its target is
    # 1e-5); its moment balance is off by that residual times M_ref (4.3e-5 N m), which the check allowed
    # only at 1e-6 of the moment scale; at tol 1e-8 the same cantilever balances to 1.5e-11 N m
    spec = copy.deepcopy(fuzz.make_case(8, 4970).spec)
    out = fuzz.evaluate(spec)
    assert out["outcome"] == "converged" and out["defects"] == [], out
    from solver import solve

    spec["solver"]["tol"] = 1e-8
    b = fuzz.balance(spec, solve(copy.deepcopy(spec)))
    assert abs(b["mz"]) < 1e-3 * b["allowed_m"] or abs(b["mz"]) < 1e-10 * b["moment_scale"]


def test_the_stable_path_retrace_stops_within_its_time_limit():
    # seed 7, case 1966 (session 9): a heavy strip of a wild Fourier shape whose continuation lands on an
    # unstable equilibrium; its stable re-trace checked the clock only at its load steps' start, without
    # looking ahead, and located a critical point (~15 solves and stability tests, then the branch switch:
    # 2-3 s) unchecked: 6.65 s against time_limit 6 s
    spec = copy.deepcopy(fuzz.make_case(7, 1966).spec)
    spec["solver"] = {**spec.get("solver", {}), "time_limit": 6.0}
    out = fuzz.evaluate(spec)
    assert "overrun" not in out["defects"], out
    assert "time limit" in out["message"], out


@pytest.mark.parametrize("limit", [3.0])
def test_an_expensive_solve_stops_within_its_time_limit(limit):
    # seed 1, case 64 (CI, session 5): a 100-link chain with 64 segments per link (25,850 unknowns, band
    # 2291 wide) took 10.59 s against time_limit 10 s; the clock checks only looked at the time already
    # passed, and one iteration of this model takes about a second
    spec = copy.deepcopy(fuzz.make_case(1, 64).spec)
    spec["solver"] = {**spec.get("solver", {}), "time_limit": limit}
    out = fuzz.evaluate(spec)
    assert "overrun" not in out["defects"], out
    assert out["outcome"] == "failed" and "time limit" in out["message"], out
