"""The ``cpsph`` command: a table of sub-commands, each with its arguments and its handler; parsing only.

Each record of :data:`COMMANDS` names a sub-command, adds its arguments to its sub-parser and holds the
handler that :func:`main` looks up by name; the work is below, in :mod:`cpsph.runner.command` (``run``,
``particles``) and in the tool modules (``verify``, ``bench``, ...), which the table imports when the
parser is built.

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
from collections.abc import Callable
from dataclasses import dataclass
from importlib import import_module

from ..errors import BadInput
from ..runner.command import EXIT_BAD_INPUT, EXIT_OK, OVERRIDES
from .args import Parser, metavar_error, number, positive_int, time_step, times

log = logging.getLogger("cpsph")


@dataclass(frozen=True)
class Command:
    """One sub-command: its name and help line, ``arguments(parser)`` that adds its arguments to its
    sub-parser, and ``handler(args, observers)`` that runs it and returns the exit code."""

    name: str
    help: str
    arguments: Callable[[argparse.ArgumentParser], None]
    handler: Callable[[argparse.Namespace, tuple], int]


def _tool(module: str, handler: str = "run") -> tuple:
    """The ``add_arguments`` and the handler (``run(args)``, or ``handler``) of the tool module ``module``,
    imported when called."""

    def arguments(parser):
        import_module(f"{__package__}.{module}").add_arguments(parser)

    def handle(args, observers):
        return getattr(import_module(f"{__package__}.{module}"), handler)(args)

    return arguments, handle


def _run_arguments(r):
    from ..problem.case import INTEGRATORS, PATHS, UPWIND, WEIGHTS
    from ..schemes import METHODS

    r.add_argument(
        "case",
        nargs="?",
        help="built-in case name (see `cpsph cases`) or path to a .toml file (optional with --restart)",
    )
    r.add_argument("--n", type=positive_int, help="particles along the longest edge (cylinder: across the diameter)")
    r.add_argument("--spacing", type=number, help="particle spacing d0 instead of --n")
    r.add_argument(
        "--method", choices=(*METHODS, "auto"), help="scheme (default: the case's, else cpsph); auto: the one measured best on such parts "
        "(docs/method.md), with --tol the cheapest that meets it"
    )
    r.add_argument("--upwind", choices=UPWIND, help="upwind variant for cpsph (default consistent)")
    r.add_argument("--dt", type=time_step, help="time step, or 'auto' (from the operator's spectral radius)")
    r.add_argument("--t-end", type=number, help="final time")
    r.add_argument("--outputs", type=times, help="comma-separated output times t1,t2,... (<= t_end)")
    r.add_argument("--sigma", type=number, help="stabilising blend: fraction of the compact Laplacian (0 = none)")
    r.add_argument("--integrator", choices=INTEGRATORS, help="pc (the paper's, default), rkc, cn, bdf2")
    r.add_argument("--time-tol", type=number, help="cn, bdf2 with dt auto: the step from this time error at t_end (K)")
    r.add_argument("--weights", choices=WEIGHTS, help="conservative's pair weights: cells (box lattices), least-norm, auto")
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


def _run(args, observers) -> int:
    """``cpsph run``: to a tolerance with ``--tol`` / ``--rtol``, else one run (:mod:`cpsph.runner.command`)."""
    from ..errors import CaseError
    from ..runner import command

    overrides = {name: getattr(args, name) for name in OVERRIDES}
    options = dict(out=args.out, restart=args.restart, every=args.checkpoint_every, seconds=args.checkpoint_seconds)
    if args.tol is not None or args.rtol is not None:
        from . import verify

        out = command.to_tolerance(
            args.case, overrides, tol=args.tol, rtol=args.rtol, quantity=args.quantity, n_start=args.n_start, **options
        )
        if args.json:
            print(json.dumps(verify._plain(out)), flush=True)
        else:
            verify.print_tolerance(out)
        return EXIT_OK if out["status"] == "met" else verify.EXIT_NOT_MET
    if args.quantity:
        raise CaseError("--quantity", "is taken with --tol or --rtol")
    return command.run_case(
        args.case, overrides, force=args.force, as_json=args.json, quiet=args.quiet, progress=args.progress,
        observers=observers, **options,
    )  # fmt: skip


def _cases_arguments(p):
    pass


def _cases(args, observers) -> int:
    from ..problem.case import builtin_names, load_case

    for name in builtin_names():
        print(f"{name:20s} {load_case(name).description}")
    return EXIT_OK


def _show_arguments(p):
    p.add_argument("case")


def _show(args, observers) -> int:
    from ..problem.case import builtin_text

    print(builtin_text(args.case), end="")
    return EXIT_OK


def _particles_arguments(p):
    p.add_argument("case", help="built-in case name or path to a .toml file")
    p.add_argument("--n", type=positive_int, help="particles along the longest edge (cylinder: across the diameter)")
    p.add_argument("--spacing", type=number, help="particle spacing d0 instead of --n")
    p.add_argument("--out", metavar="DIR", help="write DIR/<case>-particles.vtu, <case>-patches.vtu, particles.json")
    p.add_argument("--json", action="store_true", help="print the summary as one JSON object")
    p.add_argument("--force", action="store_true", help="write into another case's --out")


def _particles(args, observers) -> int:
    from ..runner.command import particles

    return particles(args.case, n=args.n, spacing=args.spacing, out=args.out, force=args.force, as_json=args.json)


COMMANDS = (
    Command("run", "run a case (a built-in name or a TOML file)", _run_arguments, _run),
    Command("cases", "list the built-in cases", _cases_arguments, _cases),
    Command("show", "print a built-in case's TOML (a starting point for your own)", _show_arguments, _show),
    Command("particles", "write a case's particle set for ParaView, before any run", _particles_arguments, _particles),
    Command("verify", "a refinement study: observed order, extrapolation and GCI per quantity", *_tool("verify")),
    Command("bench", "benchmark the step (a benchmark, not a test)", *_tool("bench")),
    Command("bench-steady", "the steady solve beside scikit-fem Q1 + AMG on the same nodes", *_tool("steady_bench")),
    Command("bench-fill", "particles for a sphere's surface: seconds per stage (a benchmark)", *_tool("fill_bench")),
    Command("spectrum", "rightmost eigenvalues, spectral radius and the stable explicit step", *_tool("spectrum")),
    Command("scaling", "set-up and s/step on 1..N MPI ranks beside the paper's Tables 2-3", *_tool("scaling")),
    Command(
        "explore", "the case explorer: choose, run, compare, in the browser (127.0.0.1)", *_tool("explore", "main")
    ),
)
BY_NAME = {c.name: c for c in COMMANDS}


def parser() -> argparse.ArgumentParser:
    p = Parser(prog="cpsph", description="3-D transient heat conduction by corrected parallel SPH (CPSPH-3D).")
    sub = p.add_subparsers(dest="command", required=True, parser_class=Parser)
    for c in COMMANDS:
        c.arguments(sub.add_parser(c.name, help=c.help))
    return p


def main(argv=None, *, observers=()) -> int:
    """The ``cpsph`` command; returns its exit code.

    ``observers`` (:class:`cpsph.runner.control.Observer`) are added to a run's own, first: for programs
    that drive the command, the tests' fault injection among them.
    """
    from ..runner.control import configure_logging
    from ..runner.parallel import mpi_rank_from_environment, mpi_size_from_environment

    rank, size = mpi_rank_from_environment(), mpi_size_from_environment()  # under mpiexec, rank 0 reports
    configure_logging(rank=rank, ranks=size)
    try:
        args = parser().parse_args(argv)
        configure_logging(quiet=getattr(args, "quiet", False), rank=rank, ranks=size)
        return _dispatch(args, rank, observers)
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


def _dispatch(args, rank, observers) -> int:
    from ..errors import CaseError

    try:
        return BY_NAME[args.command].handler(args, observers)
    except CaseError as exc:
        if rank == 0:
            log.error(f"error: {exc}")
        return EXIT_BAD_INPUT


if __name__ == "__main__":
    sys.exit(main())
