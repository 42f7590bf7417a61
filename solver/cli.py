"""``cmech`` command line: solve (one spec, many specs, or a batch of cases), batch (specs on Dask), sweep,
simulate, optimize, tables, schema, bench, serve.

Exit codes: 0 success; 1 a solve failed to converge or a check was violated;
2 invalid input (the message names the field).
"""

from __future__ import annotations

import argparse
import json
import sys
import time
from pathlib import Path

from tqdm import tqdm

from ._arclength import arclength_sweep
from ._model import build_model
from ._solve import WARM_UP_STAGES, kernels_compiled, solve, warm_up
from ._spec import SpecError, load_spec, spec_json_schema
from ._sweep import SWEEP_FIELDS, sweep
from ._tables import format_table, table_dict

__all__ = ["main"]

EXIT_OK, EXIT_FAILED, EXIT_INVALID = 0, 1, 2


def _report_spec_error(path: str, exc: SpecError) -> None:
    print(f"{path}: invalid spec", file=sys.stderr)
    for field, msg in exc.problems:
        print(f"  {field or '(spec)'}: {msg}", file=sys.stderr)


def _cmd_solve_cases(args: argparse.Namespace) -> int:
    """One spec, many cases (``--cases``): the batch path, results as a table."""
    from .batch import batch_compiled, solve_batch, warm_up_batch

    if not batch_compiled():
        if not args.quiet:
            print("cmech: compiling the batch loop (first run of this version, about 15 s)", file=sys.stderr,
                  flush=True)
        warm_up_batch()
    if len(args.specs) != 1:
        print("cmech solve --cases takes one spec (the cases vary its values)", file=sys.stderr)
        return EXIT_INVALID
    path = args.specs[0]
    out = args.output or ""
    if out and Path(out).suffix.lower() not in (".csv", ".parquet"):
        print(f"{out}: results are written as .csv or .parquet", file=sys.stderr)
        return EXIT_INVALID
    bar = tqdm(total=None, disable=args.quiet, unit="case", file=sys.stderr)

    def progress(done: int, total: int) -> None:
        bar.total = total
        bar.update(done - bar.n)

    try:
        if args.scheduler:
            from .distributed import run_cases

            res = run_cases(path, args.cases, scheduler=None if args.scheduler == "local" else args.scheduler,
                            workers=args.workers or 2, output=out or None, progress=progress)
        else:
            res = solve_batch(path, args.cases, workers=args.workers, progress=progress)
    except SpecError as exc:
        bar.close()
        _report_spec_error(path, exc)
        return EXIT_INVALID
    except (ImportError, OSError, ValueError, RuntimeError) as exc:  # (Dask missing, no scheduler, a lost chunk)
        bar.close()
        print(f"{path}: {type(exc).__name__}: {exc}", file=sys.stderr)
        return EXIT_INVALID
    bar.close()
    if out and not args.scheduler:
        Path(out).parent.mkdir(parents=True, exist_ok=True)
        res.write(out)  # (run_cases wrote its file as the chunks finished)
    elif not out:
        import io

        buf = io.StringIO()
        res.to_csv(buf)
        sys.stdout.write(buf.getvalue())
    if not args.quiet:
        print(f"{path}: {res.summary()}", file=sys.stderr)
        for note in res.notes:
            print(f"  {note}", file=sys.stderr)
    failed = [int(i) for i in res["case"][~res["converged"]]]
    unstable = int((res["stable"] == 0).sum())
    if unstable:
        print(f"{unstable} cases are UNSTABLE equilibria (column 'stable')", file=sys.stderr)
    if failed:
        print(f"{len(failed)} cases failed, first case {failed[0]}: {res.messages[failed[0]]}", file=sys.stderr)
        return EXIT_FAILED
    return EXIT_OK


def _cmd_batch(args: argparse.Namespace) -> int:
    """Many spec files on Dask (a local cluster unless --scheduler): a row per spec, written as they finish."""
    from .distributed import run_specs

    out = args.output
    bar = tqdm(total=len(args.specs), disable=args.quiet, unit="spec", file=sys.stderr)

    def progress(done: int, total: int) -> None:
        bar.update(done - bar.n)

    try:
        rows = run_specs(args.specs, scheduler=args.scheduler, workers=args.workers, output=out, progress=progress)
    except (ImportError, OSError, ValueError, RuntimeError) as exc:
        bar.close()
        print(f"cmech batch: {type(exc).__name__}: {exc}", file=sys.stderr)
        return EXIT_INVALID
    bar.close()
    code = EXIT_OK
    for row in rows:
        status = row.get("status")
        if status == "error":
            print(f"{row['spec']}: invalid spec: {row.get('message')}", file=sys.stderr)
            code = max(code, EXIT_INVALID)
        elif status != "converged":
            print(f"{row['spec']}: FAILED: {row.get('message')}", file=sys.stderr)
            code = max(code, EXIT_FAILED)
    if not args.quiet:
        ok = sum(1 for r in rows if r.get("status") == "converged")
        print(f"{len(rows)} specs: {ok} converged" + (f"; results in {out}" if out else ""), file=sys.stderr)
    if not out:
        for row in rows:
            print(json.dumps({k: v for k, v in row.items() if not k.startswith("joint.")}))
    return code


def _cmd_solve(args: argparse.Namespace) -> int:
    if args.cases:
        return _cmd_solve_cases(args)
    code = EXIT_OK
    results = []
    many = len(args.specs) > 1
    bar = tqdm(args.specs, disable=not many or args.quiet, unit="spec", file=sys.stderr)
    for path in bar:
        try:
            res = solve(path)
        except SpecError as exc:
            _report_spec_error(path, exc)
            code = max(code, EXIT_INVALID)
            continue
        results.append((path, res))
        if not args.quiet:
            tqdm.write(res.summary())
        if not res.converged:
            tqdm.write(f"{path}: FAILED: {res.message} (residual {res.residual:.2e}, "
                       f"{res.iterations} iterations)", file=sys.stderr)
            code = max(code, EXIT_FAILED)
        elif res.stability is not None and not res.stability.stable:
            tqdm.write(f"{path}: UNSTABLE equilibrium: {res.stability.negative_modes} negative mode(s), lowest "
                       f"eigenvalue {res.stability.lowest_eigenvalue}", file=sys.stderr)
        if res.converged and not res.checks_ok:
            bad = [c.key for c in res.checks if not c.ok]
            tqdm.write(f"{path}: checks violated: {', '.join(bad)}", file=sys.stderr)
            code = max(code, EXIT_FAILED)
    if args.output:
        out = Path(args.output)
        if many:
            out.mkdir(parents=True, exist_ok=True)
            for path, res in results:
                (out / (Path(path).stem + ".result.json")).write_text(res.model_dump_json(indent=1))
        else:
            out.parent.mkdir(parents=True, exist_ok=True)
            for _, res in results:
                out.write_text(res.model_dump_json(indent=1))
    return code


def _cmd_simulate(args: argparse.Namespace) -> int:
    """A dynamic spec in time: frames to CSV (joint positions and energies), NDJSON or JSON."""
    import csv
    import io

    from .dynamics import History, iter_simulation

    hist = History("completed", "")
    try:
        spec = load_spec(args.spec)
        if spec.dynamics is None:
            raise SpecError([("analysis", '"cmech simulate" runs "analysis": "dynamic" specs; use "cmech solve"')])
        bar = tqdm(total=spec.dynamics.time.steps, disable=args.quiet, unit="step", file=sys.stderr)
        for _ in iter_simulation(spec, hist):
            bar.update(hist.steps - bar.n)
            bar.set_postfix_str(f"t = {hist.frames[-1].t:.4g} s", refresh=False)
        bar.close()
    except SpecError as exc:
        _report_spec_error(args.spec, exc)
        return EXIT_INVALID
    out = args.output or ""
    if out.endswith(".ndjson"):
        text = "\n".join(hist.ndjson()) + "\n"
    elif out.endswith(".json"):
        text = json.dumps(hist.to_dict())
    else:
        buf = io.StringIO()
        csv.writer(buf, lineterminator="\n").writerows(hist.csv_rows())
        text = buf.getvalue()
    if out:
        Path(out).write_text(text)
    else:
        sys.stdout.write(text)
    if not args.quiet:
        print(f"{args.spec}: {hist.status}: {hist.message} ({hist.time:.2f} s)", file=sys.stderr)
    if not hist.completed:
        print(f"{args.spec}: FAILED: {hist.message}", file=sys.stderr)
        return EXIT_FAILED
    return EXIT_OK


def _cmd_sweep(args: argparse.Namespace) -> int:
    try:
        bar = tqdm(total=args.steps, disable=args.quiet, unit="step", file=sys.stderr)

        def progress(done: int, total: int) -> None:
            bar.update(done - bar.n)

        if args.arclength:
            res = arclength_sweep(args.spec, field=args.field, start=args.start, stop=args.to, steps=args.steps,
                                  load=args.load, joint=args.joint)
            if res.turning_points:
                print(f"limit points just before frames {res.turning_points}; {res.message}", file=sys.stderr)
            for c in res.critical_points:
                print(f"{c.kind} point at {res.joint}.{res.load_field} = {c.value:.10g} (before frame "
                      f"{c.after_frame})", file=sys.stderr)
        else:
            res = sweep(args.spec, field=args.field, start=args.start, stop=args.to, steps=args.steps,
                        load=args.load, joint=args.joint, progress=progress)
        bar.close()
    except SpecError as exc:
        _report_spec_error(args.spec, exc)
        return EXIT_INVALID
    text = json.dumps(res.to_dict(), indent=1) if (args.output or "").endswith(".json") else res.to_csv()
    if args.output:
        Path(args.output).write_text(text)
    else:
        sys.stdout.write(text)
    unstable = [i for i, f in enumerate(res.frames) if f.stability is not None and not f.stability.stable]
    if unstable:
        print(f"{len(unstable)} of {len(res.frames)} frames are UNSTABLE equilibria (column 'stable'), first at "
              f"step {unstable[0]}", file=sys.stderr)
    if not res.converged:
        bad = [i for i, f in enumerate(res.frames) if not f.converged]
        print(f"{len(bad)} of {len(res.frames)} steps failed, first at step {bad[0]}: "
              f"{res.frames[bad[0]].message}", file=sys.stderr)
        return EXIT_FAILED
    return EXIT_OK


def _cmd_optimize(args: argparse.Namespace) -> int:
    """A spec's design block through the optimizer, a line per iteration; the report (and the optimized spec)
    to files."""
    from .design import Iteration, optimize

    def progress(it: Iteration) -> None:
        if not args.quiet:
            xs = ", ".join(f"{v:.6g}" for v in it.x)
            print(f"  iteration {it.iteration:3d}: objective {it.objective:.10g}, violation {it.violation:.1e}, "
                  f"x = [{xs}] ({it.solves} solves, {it.time:.2f} s)", file=sys.stderr, flush=True)

    try:
        res = optimize(args.spec, progress=progress)
    except SpecError as exc:
        _report_spec_error(args.spec, exc)
        return EXIT_INVALID
    print(res.summary())
    if args.output:
        Path(args.output).write_text(json.dumps(res.to_dict(results=args.results), indent=1))
    if args.write_spec:
        spec = dict(res.spec)
        Path(args.write_spec).write_text(json.dumps(spec, indent=1))
    return EXIT_OK if res.converged else EXIT_FAILED


def _cmd_tables(args: argparse.Namespace) -> int:
    try:
        model = build_model(args.spec)
    except SpecError as exc:
        _report_spec_error(args.spec, exc)
        return EXIT_INVALID
    print(json.dumps(table_dict(model), indent=1) if args.json else format_table(model))
    return EXIT_OK


def _cmd_schema(args: argparse.Namespace) -> int:
    print(json.dumps(spec_json_schema(), indent=1))
    return EXIT_OK


def _cmd_check(args: argparse.Namespace) -> int:
    code = EXIT_OK
    for path in args.specs:
        try:
            load_spec(path)
            build_model(path)
            print(f"{path}: ok")
        except SpecError as exc:
            _report_spec_error(path, exc)
            code = EXIT_INVALID
    return code


def _cmd_serve(args: argparse.Namespace) -> int:
    # the server is its own package (web dependencies stay out of the solver)
    import importlib

    try:
        serve = importlib.import_module("server.cli").serve
    except ImportError as exc:
        print(f"cmech serve needs the server package and its dependencies: {exc}", file=sys.stderr)
        return EXIT_INVALID
    return int(serve(args))


def _cmd_bench(args: argparse.Namespace) -> int:
    from ._bench import run_benchmarks

    return run_benchmarks(args.suite, repeats=args.repeats, output=args.output)


def _parser() -> argparse.ArgumentParser:
    p = argparse.ArgumentParser(prog="cmech", description="Planar compliant mechanism solver (GCM + GMSM)")
    sub = p.add_subparsers(dest="command", required=True)
    s = sub.add_parser("solve", help="solve one or more JSON specs")
    s.add_argument("specs", nargs="+")
    s.add_argument("-o", "--output", help="result JSON file (a directory when several specs are given); with "
                   "--cases a .csv or .parquet table (default: CSV on stdout)")
    s.add_argument("--cases", default=None, help="a .csv or .parquet table of cases: a column per spec path "
                   "(loads[0].Fy, links[L1].EI, joints[J2].x, links[0].shape.sine[1]), a row per case")
    s.add_argument("--workers", type=int, default=None, help="with --cases: threads (default: the cores), or Dask "
                   "workers of the local cluster with --scheduler local")
    s.add_argument("--scheduler", default=None, help="with --cases: run on Dask distributed: 'local' (a local "
                   "cluster) or a scheduler address tcp://HOST:8786")
    s.add_argument("-q", "--quiet", action="store_true")
    s.set_defaults(fn=_cmd_solve)
    bt = sub.add_parser("batch", help="solve many spec files on Dask distributed (a local cluster by default)")
    bt.add_argument("specs", nargs="+")
    bt.add_argument("-o", "--output", help="a row per spec: .csv, .parquet or .ndjson (default: JSON lines on "
                    "stdout)")
    bt.add_argument("--scheduler", default=None, help="a Dask scheduler address tcp://HOST:8786 (default: a local "
                    "cluster)")
    bt.add_argument("--workers", type=int, default=2, help="worker processes of the local cluster")
    bt.add_argument("-q", "--quiet", action="store_true")
    bt.set_defaults(fn=_cmd_batch)
    w = sub.add_parser("sweep", help="step one load and write a force-displacement table")
    w.add_argument("spec")
    w.add_argument("--load", type=int, default=None, help="index of the load in spec.loads (default: first)")
    w.add_argument("--joint", default=None, help="or: the joint whose load is swept")
    w.add_argument("--field", required=True, choices=SWEEP_FIELDS)
    w.add_argument("--from", dest="start", type=float, default=0.0)
    w.add_argument("--to", type=float, required=True)
    w.add_argument("--steps", type=int, default=50)
    w.add_argument("-o", "--output", help="CSV file, or JSON when the name ends in .json (default: CSV on stdout)")
    w.add_argument("--arclength", action="store_true",
                   help="pseudo-arc-length continuation: trace through limit points (snap-through)")
    w.add_argument("-q", "--quiet", action="store_true")
    w.set_defaults(fn=_cmd_sweep)
    d = sub.add_parser("simulate", help="run a dynamic spec in time (Newmark with GMSM on every step)")
    d.add_argument("spec")
    d.add_argument("-o", "--output", help="history: .csv (joints and energies per frame; default, on stdout), "
                   ".ndjson (a frame per line, then the status) or .json")
    d.add_argument("-q", "--quiet", action="store_true")
    d.set_defaults(fn=_cmd_simulate)
    o = sub.add_parser("optimize", help="optimize the spec's design block (variables, objective, constraints)")
    o.add_argument("spec")
    o.add_argument("-o", "--output", help="the report as JSON (variables, objective, constraints, iterations)")
    o.add_argument("--results", action="store_true", help="with -o: add the start's and the optimum's full results")
    o.add_argument("--write-spec", default=None, help="write the spec with the optimum's values here")
    o.add_argument("-q", "--quiet", action="store_true")
    o.set_defaults(fn=_cmd_optimize)
    t = sub.add_parser("tables", help="print the GCM constraint table")
    t.add_argument("spec")
    t.add_argument("--json", action="store_true")
    t.set_defaults(fn=_cmd_tables)
    c = sub.add_parser("check", help="validate specs without solving")
    c.add_argument("specs", nargs="+")
    c.set_defaults(fn=_cmd_check)
    sc = sub.add_parser("schema", help="print the spec's JSON Schema")
    sc.set_defaults(fn=_cmd_schema)
    sv = sub.add_parser("serve", help="start the editor, the REST/WebSocket API and the viser 3D view")
    sv.add_argument("--host", default="127.0.0.1")
    sv.add_argument("--port", type=int, default=8000)
    sv.add_argument("--viser-port", type=int, default=None, help="default: port + 1")
    sv.add_argument("--no-viser", action="store_true", help="no 3D view")
    sv.add_argument("--log-level", default="warning")
    sv.set_defaults(fn=_cmd_serve)
    b = sub.add_parser("bench", help="speed benchmarks against scipy's solve_bvp")
    b.add_argument("suite", nargs="?", default="core",
                   choices=["core", "server", "study", "scaling", "fuzz", "dynamics", "batch", "distributed"],
                   help="core: solver against solve_bvp; server: live drag round trip and page load; "
                        "study: speed-accuracy charts and stability map into docs/ (--repeats < 10: quick); "
                        "scaling: time against links, cmech and OpenSees at 1e-6, into docs/scaling.md "
                        "(--repeats < 10: quick, up to ~50 links, no docs); dynamics: period and tip error against "
                        "wall time, cmech against OpenSees transient, into docs/dynamics.md; batch: solve_batch per "
                        "case against a loop of solve() and OpenSees at 1e-6 (cantilever k = 1, six-bar); "
                        "distributed: Dask speedup from 1 to 2 workers")
    b.add_argument("--repeats", type=int, default=30)
    b.add_argument("-o", "--output", default=None, help="write the figures as JSON here")
    b.set_defaults(fn=_cmd_bench)
    return p


def main(argv: list[str] | None = None) -> int:
    args = _parser().parse_args(argv)
    if args.command == "sweep" and args.load is None and args.joint is None:
        args.load = 0
    try:
        if args.command in _SOLVING and not kernels_compiled():
            compile_kernels(quiet=getattr(args, "quiet", False))
        if args.command == "simulate":
            from .dynamics import warm_up_dynamics  # (loaded from numba's cache after the first run)

            warm_up_dynamics()
        return int(args.fn(args))
    except KeyboardInterrupt:
        return 130


_SOLVING = ("solve", "sweep", "simulate", "optimize", "batch")  # commands that run the compiled kernels


def compile_kernels(quiet: bool = False) -> None:
    """Compile the solver's kernels with a progress bar on stderr (the first run after an install or an update
    of the solver's sources; numba keeps them on disk, so later runs only load them)."""
    if not quiet:
        print("cmech: compiling the solver kernels (first run of this version: about a minute; later runs load "
              "them from numba's cache)", file=sys.stderr, flush=True)
    bar = tqdm(total=len(WARM_UP_STAGES), unit="stage", file=sys.stderr, disable=quiet, leave=False)
    t0 = time.perf_counter()

    def progress(done: int, total: int, what: str) -> None:
        bar.n = done
        bar.set_description_str(what)
        bar.refresh()

    warm_up(progress)
    bar.close()
    if not quiet:
        print(f"cmech: kernels compiled in {time.perf_counter() - t0:.0f} s", file=sys.stderr, flush=True)


if __name__ == "__main__":
    sys.exit(main())
