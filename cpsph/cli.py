"""The ``cpsph`` command: argument parsing and wiring only.

Exit codes: 0 ok, 2 bad input (one line on stderr, ``cpsph: error: <field>: <what is accepted>``),
3 unstable (the summary is still printed), 130 / 143 interrupted by SIGINT / SIGTERM (after a checkpoint,
with the command that resumes on stderr).
"""

from __future__ import annotations

import argparse
import json
import os
import sys

EXIT_OK, EXIT_BAD_INPUT, EXIT_UNSTABLE = 0, 2, 3


class BadInput(Exception):
    pass


class _Parser(argparse.ArgumentParser):
    def error(self, message):  # one line, never the usage block
        raise BadInput(message)


def _positive_int(text):
    try:
        return int(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"must be an integer, got {text!r}") from None


def _dt(text):
    if text == "auto":
        return text
    try:
        return float(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"must be a number > 0 or 'auto', got {text!r}") from None


def _number(text):
    try:
        return float(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"must be a number, got {text!r}") from None


def _times(text):
    try:
        return tuple(float(v) for v in text.split(",") if v.strip())
    except ValueError:
        raise argparse.ArgumentTypeError(f"must be comma-separated numbers, got {text!r}") from None


def parser() -> argparse.ArgumentParser:
    from .case import INTEGRATORS, METHODS, PATHS, UPWIND

    p = _Parser(prog="cpsph", description="3-D transient heat conduction by corrected parallel SPH (CPSPH-3D).")
    sub = p.add_subparsers(dest="command", required=True, parser_class=_Parser)
    r = sub.add_parser("run", help="run a case (a built-in name or a TOML file)")
    r.add_argument(
        "case",
        nargs="?",
        help="built-in case name (see `cpsph cases`) or path to a .toml file (optional with --restart)",
    )
    r.add_argument("--n", type=_positive_int, help="particles along the longest edge (cylinder: across the diameter)")
    r.add_argument("--spacing", type=_number, help="particle spacing d0 instead of --n")
    r.add_argument("--method", choices=METHODS, help="scheme (default: the case's, else cpsph)")
    r.add_argument("--upwind", choices=UPWIND, help="upwind variant for cpsph (default consistent)")
    r.add_argument("--dt", type=_dt, help="time step, or 'auto' (from the operator's spectral radius)")
    r.add_argument("--t-end", type=_number, help="final time")
    r.add_argument("--outputs", type=_times, help="comma-separated output times t1,t2,... (<= t_end)")
    r.add_argument("--sigma", type=_number, help="stabilising blend: fraction of the compact Laplacian (0 = none)")
    r.add_argument("--integrator", choices=INTEGRATORS, help="pc (the paper's, default), rkc, cn")
    r.add_argument("--out", metavar="DIR", help="write DIR/<case>.xdmf (+ .h5) and DIR/summary.json")
    r.add_argument("--path", choices=PATHS, help="operator storage: stencil (box lattices), general, auto (default)")
    r.add_argument("--json", action="store_true", help="print the summary as one JSON object (last line of stdout)")
    r.add_argument("--quiet", action="store_true", help="no progress lines or bar on stderr")
    r.add_argument("--progress", action="store_true", help="show the progress bar even when stderr is not a terminal")
    r.add_argument("--checkpoint-every", type=_positive_int, metavar="N", help="write DIR/checkpoint.npz every N steps")
    r.add_argument("--checkpoint-seconds", type=_number, metavar="S", help="write a checkpoint every S seconds")
    r.add_argument("--restart", metavar="DIR", help="continue the run checkpointed in DIR (its --out)")
    r.add_argument(
        "--force", action="store_true", help="restart from another case's checkpoint, or overwrite another case's --out"
    )
    r.epilog = "Under mpiexec (mpiexec -n N cpsph run ...) the particles are split among the ranks."
    sub.add_parser("cases", help="list the built-in cases")
    s = sub.add_parser("show", help="print a built-in case's TOML (a starting point for your own)")
    s.add_argument("case")
    b = sub.add_parser("bench", help="benchmark the step (a benchmark, not a test)")
    from . import bench

    bench.add_arguments(b)
    sp = sub.add_parser("spectrum", help="rightmost eigenvalues, spectral radius and the stable explicit step")
    from . import spectrum

    spectrum.add_arguments(sp)
    sc = sub.add_parser("scaling", help="set-up and s/step on 1..N MPI ranks beside the paper's Tables 2-3")
    from . import scaling

    scaling.add_arguments(sc)
    return p


def _metavar_error(message: str) -> str:
    """argparse says 'argument --n: ...'; name the field the way case errors do."""
    return message.replace("argument ", "", 1)


def main(argv=None) -> int:
    try:
        args = parser().parse_args(argv)
        return _dispatch(args)
    except BadInput as exc:
        print(f"cpsph: error: {_metavar_error(str(exc))}", file=sys.stderr)
        return EXIT_BAD_INPUT
    except KeyboardInterrupt:
        print("cpsph: interrupted", file=sys.stderr)
        return 130


def _dispatch(args) -> int:
    from .case import CaseError, builtin_names, load_case
    from .parallel import mpi_rank_from_environment

    rank = mpi_rank_from_environment()  # under mpiexec, only rank 0 speaks
    try:
        if args.command == "cases":
            for name in builtin_names():
                print(f"{name:20s} {load_case(name).description}")
            return EXIT_OK
        if args.command == "show":
            from importlib import resources

            if args.case not in builtin_names():
                raise CaseError(
                    "case", f"unknown built-in case {args.case!r}; built-in cases: {', '.join(builtin_names())}"
                )
            print(resources.files("cpsph").joinpath("cases", f"{args.case}.toml").read_text(), end="")
            return EXIT_OK
        if args.command == "bench":
            from . import bench

            return bench.run(args)
        if args.command == "spectrum":
            from . import spectrum

            return spectrum.run(args)
        if args.command == "scaling":
            from . import scaling

            return scaling.run(args)
        return _run(args, rank)
    except CaseError as exc:
        if rank == 0:
            print(f"cpsph: error: {exc}", file=sys.stderr)
        return EXIT_BAD_INPUT


OVERRIDES = ("n", "spacing", "method", "upwind", "dt", "t_end", "outputs", "path", "sigma", "integrator")


def _run(args, rank) -> int:
    from .case import CaseError, load_case

    if args.n is not None and args.spacing is not None:
        raise CaseError("--n", "give either --n or --spacing, not both")
    for flag, value in (
        ("--checkpoint-every", args.checkpoint_every),
        ("--checkpoint-seconds", args.checkpoint_seconds),
    ):
        if value is not None and not value > 0:
            raise CaseError(flag, f"must be > 0, got {value!r}")
    overrides = {name: getattr(args, name) for name in OVERRIDES}
    state, every, seconds, out = None, args.checkpoint_every, args.checkpoint_seconds, args.out
    if args.restart is not None:
        from pathlib import Path

        from . import checkpoint

        state = checkpoint.load(args.restart)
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
        raise CaseError(
            "--checkpoint-every" if every is not None else "--checkpoint-seconds",
            "needs --out DIR (the checkpoint directory)",
        )
    case = load_case(args.case, **overrides)
    from .parallel import mpi_size_from_environment

    comm = None
    size = mpi_size_from_environment()
    if state is not None:
        from . import checkpoint

        checkpoint.check_matches(state, case, force=args.force, directory=args.restart)
    if out is not None and state is None:
        from . import checkpoint

        # every rank reaches the same verdict (before any communication); only rank 0 writes
        checkpoint.guard_output_dir(out, case, force=args.force, write=rank == 0)
    if size > 1:  # under mpiexec: every rank runs its share
        from .parallel import world

        comm = world()
        rank = comm.rank
    from .checkpoint import Control
    from .solver import run

    progress = not args.quiet and (args.progress or sys.stderr.isatty() or os.environ.get("CPSPH_PROGRESS") == "1")
    run_args = {"case": args.case, "overrides": {k: v for k, v in overrides.items() if v is not None}}
    control = Control(
        out,
        every=every,
        seconds=seconds,
        resume=state,
        progress=progress,
        quiet=args.quiet,
        run_args=run_args,
        rank=rank,
        ranks=comm.size if comm is not None else 1,
    )
    try:
        result = run(case, quiet=args.quiet, comm=comm, control=control)
    finally:
        control.finish()
    code = EXIT_UNSTABLE if result.status == "unstable" else EXIT_OK
    if result.status == "interrupted":
        code = 128 + result.signal
        if rank == 0:
            name = {2: "SIGINT", 15: "SIGTERM"}.get(result.signal, f"signal {result.signal}")
            where = f"step {result.steps}"
            if out is not None:
                print(
                    f"cpsph: interrupted by {name} after {where}; checkpoint in {out}; resume with: {control.resume_command()}",
                    file=sys.stderr,
                    flush=True,
                )
            else:
                print(
                    f"cpsph: interrupted by {name} after {where}; no checkpoint (no --out DIR)",
                    file=sys.stderr,
                    flush=True,
                )
    if rank != 0:
        if comm is not None and result.status == "interrupted":
            comm.barrier()
        return code
    summary = result.summary()
    if out is not None:
        from .io import write_summary

        write_summary(result, out)
    if args.json:
        print(json.dumps(summary), flush=True)
    else:
        _print_table(summary)
    sys.stdout.flush()
    if comm is not None and result.status == "interrupted":
        comm.barrier()  # every rank exits together, after rank 0 has written and said everything
    return code


def _print_table(s: dict):
    print(
        f"{s['case']} ({s['method']}{', ' + s['upwind'] + ' upwind' if s['method'] == 'cpsph' else ''}): "
        f"{s['particles']} particles, spacing {s['spacing']:.4g}, dt {s['dt']:.4g}, {s['steps']} steps, "
        f"set-up {s['setup_s']:.2f} s, {s['wall_s']:.2f} s stepping, status {s['status']}"
        + (f" at t = {s['unstable_at']:.4g}" if s["unstable_at"] is not None else "")
    )
    print(f"{'t':>10} {'E2':>12} {'max |error|':>12} {'centre error':>12}")
    fmt = lambda v: f"{v:12.4e}" if v is not None else f"{'-':>12}"  # noqa: E731
    for o in s["outputs"]:
        print(f"{o['t']:10.4g} {fmt(o['e2'])} {fmt(o['max_abs_error'])} {fmt(o['centre_error'])}")


if __name__ == "__main__":
    sys.exit(main())
