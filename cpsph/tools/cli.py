"""The ``cpsph`` command: argument parsing and wiring only.

Exit codes: 0 ok, 2 bad input (one line on stderr, ``cpsph: error: <field>: <what is accepted>``),
3 unstable (the summary is still printed), 4 a tolerance (``run --tol``) refused or a refinement study
(``verify``) failed, with its reason, 5 unconverged (a steady or Newton solve that did not reach its
tolerance: the summary is still printed, with its residual), 130 / 143 interrupted by SIGINT / SIGTERM
(after a checkpoint, with the command that resumes on stderr).
"""

from __future__ import annotations

import argparse
import json
import logging
import sys

from ..config import env
from ..errors import BadInput
from .args import Parser, metavar_error, number, positive_int, time_step, times

EXIT_OK, EXIT_BAD_INPUT, EXIT_UNSTABLE, EXIT_UNCONVERGED = 0, 2, 3, 5
STATUS_CODES = {"ok": EXIT_OK, "unstable": EXIT_UNSTABLE, "unconverged": EXIT_UNCONVERGED}
log = logging.getLogger("cpsph")


def parser() -> argparse.ArgumentParser:
    from ..problem.case import INTEGRATORS, PATHS, UPWIND
    from ..schemes import METHODS

    p = Parser(prog="cpsph", description="3-D transient heat conduction by corrected parallel SPH (CPSPH-3D).")
    sub = p.add_subparsers(dest="command", required=True, parser_class=Parser)
    r = sub.add_parser("run", help="run a case (a built-in name or a TOML file)")
    r.add_argument(
        "case",
        nargs="?",
        help="built-in case name (see `cpsph cases`) or path to a .toml file (optional with --restart)",
    )
    r.add_argument("--n", type=positive_int, help="particles along the longest edge (cylinder: across the diameter)")
    r.add_argument("--spacing", type=number, help="particle spacing d0 instead of --n")
    r.add_argument(
        "--method", choices=(*METHODS, "auto"), help="scheme (default: the case's, else cpsph); auto: with --tol only"
    )
    r.add_argument("--upwind", choices=UPWIND, help="upwind variant for cpsph (default consistent)")
    r.add_argument("--dt", type=time_step, help="time step, or 'auto' (from the operator's spectral radius)")
    r.add_argument("--t-end", type=number, help="final time")
    r.add_argument("--outputs", type=times, help="comma-separated output times t1,t2,... (<= t_end)")
    r.add_argument("--sigma", type=number, help="stabilising blend: fraction of the compact Laplacian (0 = none)")
    r.add_argument("--integrator", choices=INTEGRATORS, help="pc (the paper's, default), rkc, cn")
    r.add_argument(
        "--steady", action="store_const", const=True, default=None, help="solve for the steady state ([run] steady)"
    )
    r.add_argument("--out", metavar="DIR", help="write DIR/<case>.xdmf (+ .h5) and DIR/summary.json")
    r.add_argument("--path", choices=PATHS, help="operator storage: stencil (box lattices), general, auto (default)")
    r.add_argument("--json", action="store_true", help="print the summary as one JSON object (last line of stdout)")
    r.add_argument("--quiet", action="store_true", help="no progress lines or bar on stderr")
    r.add_argument("--progress", action="store_true", help="show the progress bar even when stderr is not a terminal")
    r.add_argument("--checkpoint-every", type=positive_int, metavar="N", help="write DIR/checkpoint.npz every N steps")
    r.add_argument("--checkpoint-seconds", type=number, metavar="S", help="write a checkpoint every S seconds")
    r.add_argument("--restart", metavar="DIR", help="continue the run checkpointed in DIR (its --out)")
    r.add_argument(
        "--force", action="store_true", help="restart from another case's checkpoint, or overwrite another case's --out"
    )
    r.add_argument("--tol", type=number, help="refine until the estimated error (docs/verification.md) is below TOL")
    r.add_argument("--rtol", type=number, help="with or instead of --tol: a tolerance relative to the value")
    r.add_argument("--quantity", action="append", metavar="NAME", help="the quantity --tol applies to (default: all)")
    r.add_argument("--n-start", type=positive_int, default=15, help="--tol: the finest of the three start levels")
    r.epilog = "Under mpiexec (mpiexec -n N cpsph run ...) the particles are split among the ranks."
    sub.add_parser("cases", help="list the built-in cases")
    s = sub.add_parser("show", help="print a built-in case's TOML (a starting point for your own)")
    s.add_argument("case")
    pa = sub.add_parser("particles", help="write a case's particle set for ParaView, before any run")
    pa.add_argument("case", help="built-in case name or path to a .toml file")
    pa.add_argument("--n", type=positive_int, help="particles along the longest edge (cylinder: across the diameter)")
    pa.add_argument("--spacing", type=number, help="particle spacing d0 instead of --n")
    pa.add_argument("--out", metavar="DIR", help="write DIR/<case>-particles.vtu, <case>-patches.vtu, particles.json")
    pa.add_argument("--json", action="store_true", help="print the summary as one JSON object")
    pa.add_argument("--force", action="store_true", help="write into another case's --out")
    v = sub.add_parser("verify", help="a refinement study: observed order, extrapolation and GCI per quantity")
    from . import verify

    verify.add_arguments(v)
    b = sub.add_parser("bench", help="benchmark the step (a benchmark, not a test)")
    from . import bench

    bench.add_arguments(b)
    bs = sub.add_parser("bench-steady", help="the steady solve beside scikit-fem Q1 + AMG on the same nodes")
    from . import steady_bench

    steady_bench.add_arguments(bs)
    bf = sub.add_parser("bench-fill", help="particles for a sphere's surface: seconds per stage (a benchmark)")
    from . import fill_bench

    fill_bench.add_arguments(bf)
    sp = sub.add_parser("spectrum", help="rightmost eigenvalues, spectral radius and the stable explicit step")
    from . import spectrum

    spectrum.add_arguments(sp)
    sc = sub.add_parser("scaling", help="set-up and s/step on 1..N MPI ranks beside the paper's Tables 2-3")
    from . import scaling

    scaling.add_arguments(sc)
    ex = sub.add_parser("explore", help="the case explorer: choose, run, compare, in the browser (127.0.0.1)")
    from . import explore

    explore.add_arguments(ex)
    return p


def main(argv=None, *, observers=(), memory_available=None) -> int:
    """The ``cpsph`` command; returns its exit code.

    ``observers`` (:class:`cpsph.runner.control.Observer`) are added to a run's own, first; ``memory_available``
    (bytes) replaces this machine's reading in the memory guard. Both are for programs that drive the
    command, the tests' fault injection among them.
    """
    from ..runner.control import configure_logging
    from ..runner.parallel import mpi_rank_from_environment, mpi_size_from_environment

    rank, size = mpi_rank_from_environment(), mpi_size_from_environment()  # under mpiexec, rank 0 reports
    configure_logging(rank=rank, ranks=size)
    try:
        args = parser().parse_args(argv)
        configure_logging(quiet=getattr(args, "quiet", False), rank=rank, ranks=size)
        return _dispatch(args, rank, observers, memory_available)
    except BadInput as exc:
        log.error(f"error: {metavar_error(str(exc))}")
        return EXIT_BAD_INPUT
    except KeyboardInterrupt:
        log.error("interrupted")
        return 130
    except BrokenPipeError:  # the reader went away (`cpsph cases | head -1`): stop quietly
        import os

        os.dup2(os.open(os.devnull, os.O_WRONLY), sys.stdout.fileno())
        return EXIT_OK


def _dispatch(args, rank, observers, memory_available) -> int:
    from ..errors import CaseError
    from ..problem.case import builtin_names, builtin_text, load_case

    try:
        if args.command == "cases":
            for name in builtin_names():
                print(f"{name:20s} {load_case(name).description}")
            return EXIT_OK
        if args.command == "show":
            print(builtin_text(args.case), end="")
            return EXIT_OK
        if args.command in ("bench", "spectrum", "scaling", "bench-steady", "bench-fill", "verify"):
            from importlib import import_module

            module = {"bench-steady": "steady_bench", "bench-fill": "fill_bench"}.get(args.command, args.command)
            return import_module(f"{__package__}.{module}").run(args)
        if args.command == "particles":
            return _particles(args, memory_available)
        if args.command == "explore":
            from . import explore

            return explore.main(args)
        return _run(args, rank, observers, memory_available)
    except CaseError as exc:
        if rank == 0:
            log.error(f"error: {exc}")
        return EXIT_BAD_INPUT


OVERRIDES = ("n", "spacing", "method", "upwind", "dt", "t_end", "outputs", "path", "sigma", "integrator", "steady")


def _run(args, rank, extra_observers, memory_available) -> int:
    from ..errors import CaseError
    from ..problem.case import load_case
    from ..runner import checkpoint, control, guards
    from ..runner.parallel import mpi_size_from_environment, world
    from ..runner.solver import run

    if args.n is not None and args.spacing is not None:
        raise CaseError("--n", "give either --n or --spacing, not both")
    for flag, value in (
        ("--checkpoint-every", args.checkpoint_every),
        ("--checkpoint-seconds", args.checkpoint_seconds),
    ):
        if value is not None and not value > 0:
            raise CaseError(flag, f"must be > 0, got {value!r}")
    if args.tol is not None or args.rtol is not None:
        return _run_to_tolerance(args, memory_available)
    for flag in ("quantity",):
        if getattr(args, flag):
            raise CaseError(f"--{flag}", "is taken with --tol or --rtol")
    if args.method == "auto":
        raise CaseError("--method", "auto (the scheme chosen for the cost) is taken with --tol or --rtol")
    overrides = {name: getattr(args, name) for name in OVERRIDES}
    state, every, seconds, out = None, args.checkpoint_every, args.checkpoint_seconds, args.out
    if args.restart is not None:
        from pathlib import Path

        if not str(args.restart).strip():
            raise CaseError("--restart", "is empty; give the directory of the checkpointed run (its --out)")
        if args.case is None:  # the checkpoint says the case and options; any given here would be dropped
            given = [name for name in OVERRIDES if overrides[name] is not None]
            if given:
                flag = "--" + given[0].replace("_", "-")
                raise CaseError(
                    flag,
                    "a restart continues the checkpointed run as it was; leave it out (or give the case and the "
                    "same options, which the checkpoint is checked against)",
                )
        try:
            state = checkpoint.load(args.restart)
        except OSError as exc:  # a directory that cannot be read
            why = exc.strerror or type(exc).__name__
            raise CaseError("--restart", f"cannot read the checkpoint in {args.restart!r}: {why}") from None
        if out is not None and Path(out).resolve() != Path(args.restart).resolve():
            raise CaseError(
                "--out", f"a restart writes into its checkpoint directory {args.restart!r}; leave --out out"
            )
        out = args.restart
        stored = state.get("run_args", {})
        if args.case is None:  # the case and options the checkpointed run was started with
            args.case = stored.get("case")
            for name in OVERRIDES:
                value = stored.get("overrides", {}).get(name)
                overrides[name] = tuple(value) if isinstance(value, list) else value
        every = every if every is not None else state.get("every")
        seconds = seconds if seconds is not None else state.get("seconds")
    if args.case is None:
        raise CaseError("case", "give a built-in case name or a .toml file (or --restart DIR)")
    if (every is not None or seconds is not None) and out is None:
        flag = "--checkpoint-every" if every is not None else "--checkpoint-seconds"
        raise CaseError(flag, "needs --out DIR (the checkpoint directory)")
    case = load_case(args.case, **overrides)
    if state is not None:
        checkpoint.check_matches(state, case, force=args.force, directory=args.restart)
    size = mpi_size_from_environment()
    # every rank reaches the same verdicts before any communication; only rank 0 writes
    guards.guard_memory(case, ranks=size, available=memory_available)
    if out is not None and state is None:
        guards.guard_output_dir(out, case, force=args.force, write=rank == 0)
    comm = world() if size > 1 else None  # under mpiexec: every rank runs its share
    rank = comm.rank if comm is not None else rank
    observers = [*extra_observers]
    show_bar = args.progress or sys.stderr.isatty() or env("CPSPH_PROGRESS") == "1"
    if not args.quiet and show_bar:
        observers.append(control.Progress())
    if out is not None:
        run_args = {"case": args.case, "overrides": {k: v for k, v in overrides.items() if v is not None}}
        observers += [
            control.SeriesOutput(out),
            control.Checkpoints(out, every=every, seconds=seconds, run_args=run_args),
        ]
    observers.append(control.Signals())  # last: it reads the flag that a signal set during the others
    result = run(case, comm=comm, observers=observers, resume=state, memory_available=memory_available)
    code = STATUS_CODES.get(result.status, EXIT_OK)
    if result.status == "interrupted":
        code = 128 + result.signal
        if rank == 0:
            name = {2: "SIGINT", 15: "SIGTERM"}.get(result.signal, f"signal {result.signal}")
            if out is not None:
                prefix = f"mpiexec -n {size} " if size > 1 else ""
                resume = f"checkpoint in {out}; resume with: {prefix}cpsph run --restart {out}"
            else:
                resume = "no checkpoint (no --out DIR)"
            log.warning(f"interrupted by {name} after step {result.steps}; {resume}")
    if rank == 0:
        from ..runner.quantities import evaluate

        summary, refused = result.summary(), None
        try:  # the quantities of interest ([report], else the default set), from the fields just computed
            summary["quantities"] = evaluate(result)
        except CaseError as exc:  # a point outside the part; a report.time an interrupted run did not reach
            summary["quantities"], refused = None, exc
        if out is not None:
            from ..runner.io import write_summary

            write_summary(result, out, quantities=summary["quantities"])
        if args.json:
            print(json.dumps(summary), flush=True)
        else:
            _print_table(summary)
        sys.stdout.flush()
        if refused is not None and result.status == "ok":
            log.error(f"error: {refused}")
            code = EXIT_BAD_INPUT
    if comm is not None and result.status == "interrupted":
        comm.barrier()  # every rank exits together, after rank 0 has written and said everything
    return code


def _run_to_tolerance(args, memory_available) -> int:
    """``cpsph run CASE --tol``: refine until the estimate meets the tolerance (cpsph.runner.tolerance)."""
    from ..errors import CaseError
    from ..problem.case import load_case
    from ..runner.tolerance import run_to_tolerance
    from . import verify

    for flag in ("restart", "out", "checkpoint_every", "checkpoint_seconds", "n", "spacing"):
        if getattr(args, flag) is not None:
            name = "--" + flag.replace("_", "-")
            raise CaseError(name, "is not taken with --tol (the levels are chosen; --n-start sets the first)")
    if args.case is None:
        raise CaseError("case", "give a built-in case name or a .toml file")
    overrides = {k: getattr(args, k) for k in OVERRIDES if k not in ("n", "spacing", "method")}
    case = load_case(args.case, **overrides)
    out = run_to_tolerance(
        case, tol=args.tol, rtol=args.rtol, quantity=args.quantity, method=args.method, n_start=args.n_start,
        memory_available=memory_available,
    )  # fmt: skip
    if args.json:
        print(json.dumps(verify._plain(out)), flush=True)
    else:
        verify.print_tolerance(out)
    return EXIT_OK if out["status"] == "met" else verify.EXIT_NOT_MET


def _particles(args, memory_available) -> int:
    from ..errors import CaseError
    from ..problem.case import load_case
    from ..runner import guards
    from ..runner.preview import preview

    if args.n is not None and args.spacing is not None:
        raise CaseError("--n", "give either --n or --spacing, not both")
    case = load_case(args.case, n=args.n, spacing=args.spacing)
    guards.guard_memory(case, available=memory_available)
    if args.out is not None:
        guards.guard_output_dir(args.out, case, force=args.force)
    found = preview(case)
    summary = found.summary()
    if args.out is not None:
        from ..runner.io import write_particles

        try:
            written = write_particles(found, args.out)
        except OSError as exc:  # a read-only directory, a full disk
            why = exc.strerror or type(exc).__name__
            raise CaseError("--out", f"cannot write the particle files into {args.out!r}: {why}") from None
        summary["files"] = {k: str(v) for k, v in written.items()}
    if args.json:
        print(json.dumps(summary), flush=True)
        return EXIT_OK
    print(
        f"{summary['case']} ({summary['shape']}): {summary['particles']} particles ({summary['interior']} inside, "
        f"{summary['boundary']} on the boundary, {summary['patches']} patches), spacing {summary['spacing']:.4g}, "
        f"made in {summary['seconds']:.2f} s"
    )
    exact = f" (surface: {summary['surface_volume']:.6g})" if "surface_volume" in summary else ""
    print(f"volume {summary['volume']:.6g}{exact}, area {summary['area']:.6g}", end="")
    print(f" (surface: {summary['surface_area']:.6g})" if "surface_area" in summary else "")
    print(f"nearest neighbour: min {summary['nearest_min']:.3f} d0, median {summary['nearest_median']:.3f} d0")
    print(f"{'region':>16} {'area':>12}")
    for name, a in summary["regions"].items():
        print(f"{name:>16} {a:12.5g}")
    if "files" in summary:
        print("wrote " + ", ".join(summary["files"].values()))
    return EXIT_OK


def _print_table(s: dict):
    print(
        f"{s['case']} ({s['method']}{', ' + s['upwind'] + ' upwind' if s['method'] == 'cpsph' else ''}): "
        f"{s['particles']} particles, spacing {s['spacing']:.4g}, dt {s['dt']:.4g}, {s['steps']} steps, "
        f"set-up {s['setup_s']:.2f} s, {s['wall_s']:.2f} s stepping, status {s['status']}"
        + (f" at t = {s['unstable_at']:.4g}" if s["unstable_at"] is not None else "")
    )
    steady = s.get("steady") or {}
    if "error" in steady:  # unconverged: no field; how far the solve got
        print(f"steady solve: {steady['error']}")
    print(f"{'t':>10} {'E2':>12} {'max |error|':>12} {'centre error':>12}")
    fmt = lambda v: f"{v:12.4e}" if v is not None else f"{'-':>12}"  # noqa: E731
    for o in s["outputs"]:
        print(f"{o['t']:10.4g} {fmt(o['e2'])} {fmt(o['max_abs_error'])} {fmt(o['centre_error'])}")
    last = s["boundary"][-1] if s.get("boundary") else None
    if last is not None:  # the last output's heat flows and stored heat
        print(
            f"at t = {last['t']:.4g}: {'region':>16} {'type':>10} {'area':>10} {'flow in':>12} {'T min':>10} {'T max':>10}"
        )
        for r in last["regions"]:
            print(
                f"{'':>13}  {r['region']:>16} {r['type']:>10} {r['area']:10.4g} {r['flow']:12.5g} "
                f"{r['T_min']:10.5g} {r['T_max']:10.5g}"
            )
        print(f"{'':>15}{'material':>16} {'volume':>10} {'stored':>12} {'T mean':>10}")
        for m in last.get("materials", []):
            mean = f"{m['T_mean']:10.5g}" if m["T_mean"] is not None else f"{'-':>10}"
            print(f"{'':>15}{m['material']:>16} {m['volume']:10.4g} {m['stored']:12.5g} {mean}")
    quantities = s.get("quantities")
    if quantities:  # value, exact and error of each quantity of interest (a profile: its largest error)
        g = lambda v: f"{v:14.7g}" if v is not None else f"{'-':>14}"  # noqa: E731
        print(f"quantities at t = {quantities[0]['t']:.4g}: {'name':>24} {'value':>14} {'exact':>14} {'error':>11}")
        for q in quantities:
            value, exact = q["value"], q["exact"]
            if q["kind"] == "line":
                error = max((abs(a - b) for a, b in zip(value, exact)), default=None) if exact is not None else None
                shown = f"{len(value)} points, max |error|"
                print(f"{'':>18} {q['name']:>24} {shown:>29} {fmt(error)[1:]}")
                continue
            error = value - exact if value is not None and exact is not None else None
            unit = q["unit"]
            print(f"{'':>18} {q['name']:>24} {g(value)} {g(exact)} {fmt(error)[1:]} {unit}")


if __name__ == "__main__":
    sys.exit(main())
