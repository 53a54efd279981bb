"""The commands' work below the command line: a run with its restart, observers, summary and exit code; a run
to a tolerance; a case's particles.

The command line (:mod:`cpsph.tools.cli`) parses and calls these with plain values (a case's name or path,
the Case fields it overrides, the options); nothing here reads argv. Each returns the command's exit code
(:func:`run_case`, :func:`particles`) or its result (:func:`to_tolerance`) and raises
:class:`cpsph.errors.CaseError` on bad input (one line, exit code 2). Messages name the options as the user
gave them (``--out``, ``--restart``), since the command line is where they come from.

Exit codes: 0 ok, 2 bad input, 3 unstable (the summary is still printed), 5 unconverged (a steady or Newton
solve that did not reach its tolerance), 128 + the signal when interrupted (130 SIGINT, 143 SIGTERM) after a
checkpoint, with the command that resumes on stderr.
"""

from __future__ import annotations

import json
import logging
import sys
from pathlib import Path

from ..config import env
from ..errors import CaseError

EXIT_OK, EXIT_BAD_INPUT, EXIT_UNSTABLE, EXIT_UNCONVERGED = 0, 2, 3, 5
STATUS_CODES = {"ok": EXIT_OK, "unstable": EXIT_UNSTABLE, "unconverged": EXIT_UNCONVERGED}
# the Case fields a command may override (None: the case's own value); a checkpoint stores those given
OVERRIDES = (
    "n", "spacing", "method", "upwind", "dt", "t_end", "outputs", "path", "sigma", "integrator", "steady", "time_tol",
    "weights",
)  # fmt: skip
log = logging.getLogger("cpsph")


def _flag(name: str) -> str:
    return "--" + name.replace("_", "-")


def run_case(case: str | None, overrides: dict, *, out=None, every: int | None = None, seconds: float | None = None,
             restart=None, force: bool = False, as_json: bool = False, quiet: bool = False, progress: bool = False,
             observers=()) -> int:  # fmt: skip
    """``cpsph run``: run ``case`` (a built-in name or a .toml path; None with ``restart``) with ``overrides``
    (Case fields of :data:`OVERRIDES`, None = the case's); returns the exit code.

    ``out`` is the output directory (series, summary, checkpoints every ``every`` steps or ``seconds``
    seconds); ``restart`` the directory of a checkpointed run to continue, whose case and options it takes
    when ``case`` is None (else they are checked against it; ``force`` lets another case's checkpoint or
    output directory be used). ``observers`` come first, before the command's own (progress, outputs,
    checkpoints, signals). Every verdict that needs no particle (the plan's refusals, the memory guard, the
    output directory) is reached on every rank before any communication; only rank 0 writes and prints.
    """
    from ..problem.case import load_case
    from . import checkpoint, control, guards
    from .parallel import mpi_rank_from_environment, mpi_size_from_environment, world
    from .solver import run

    for flag, value in (("--checkpoint-every", every), ("--checkpoint-seconds", seconds)):
        if value is not None and not value > 0:
            raise CaseError(flag, f"must be > 0, got {value!r}")
    overrides = {name: overrides.get(name) for name in OVERRIDES}
    state = None
    if restart is not None:
        state, case, overrides, out, every, seconds = _restart(restart, case, overrides, out, every, seconds)
    if case is None:
        raise CaseError("case", "give a built-in case name or a .toml file (or --restart DIR)")
    if (every is not None or seconds is not None) and out is None:
        flag = "--checkpoint-every" if every is not None else "--checkpoint-seconds"
        raise CaseError(flag, "needs --out DIR (the checkpoint directory)")
    loaded = load_case(case, **overrides)
    if state is not None:
        checkpoint.check_matches(state, loaded, force=force, directory=restart)
    rank, size = mpi_rank_from_environment(), mpi_size_from_environment()
    planned = guards.checked_plan(loaded, size)  # the memory guard, once: before the directory is made
    if out is not None and state is None:
        guards.guard_output_dir(out, loaded, force=force, write=rank == 0)
    comm = world() if size > 1 else None  # under mpiexec: every rank runs its share
    rank = comm.rank if comm is not None else rank
    chain = [*observers]
    if not quiet and (progress or sys.stderr.isatty() or env("CPSPH_PROGRESS") == "1"):
        chain.append(control.Progress())
    if out is not None:
        run_args = {"case": case, "overrides": {k: v for k, v in overrides.items() if v is not None}}
        chain += [control.SeriesOutput(out), control.Checkpoints(out, every=every, seconds=seconds, run_args=run_args)]
    chain.append(control.Signals())  # last: it reads the flag that a signal set during the others
    result = run(loaded, comm=comm, observers=chain, resume=state, planned=planned)
    code = STATUS_CODES.get(result.status, EXIT_OK)
    if result.status == "interrupted":
        code = 128 + result.signal
        if rank == 0:
            _say_interrupted(result, out, size)
    if rank == 0:
        code = _summarise(result, out, as_json, code)
    if comm is not None and result.status == "interrupted":
        comm.barrier()  # every rank exits together, after rank 0 has written and said everything
    return code


def _restart(directory, case, overrides, out, every, seconds):
    """The checkpoint in ``directory`` and what the run continues with: (state, case, overrides, out,
    every, seconds). Without ``case``, the case and options are the checkpointed run's (none may be given
    here, where they would be dropped); the run writes into ``directory``."""
    from . import checkpoint

    if not str(directory).strip():
        raise CaseError("--restart", "is empty; give the directory of the checkpointed run (its --out)")
    if case is None:
        given = [name for name in OVERRIDES if overrides[name] is not None]
        if given:
            raise CaseError(
                _flag(given[0]),
                "a restart continues the checkpointed run as it was; leave it out (or give the case and the "
                "same options, which the checkpoint is checked against)",
            )
    try:
        state = checkpoint.load(directory)
    except OSError as exc:  # a directory that cannot be read
        why = exc.strerror or type(exc).__name__
        raise CaseError("--restart", f"cannot read the checkpoint in {directory!r}: {why}") from None
    if out is not None and Path(out).resolve() != Path(directory).resolve():
        raise CaseError("--out", f"a restart writes into its checkpoint directory {directory!r}; leave --out out")
    stored = state.get("run_args", {})
    if case is None:  # the case and options the checkpointed run was started with
        case = stored.get("case")
        for name in OVERRIDES:
            value = stored.get("overrides", {}).get(name)
            overrides[name] = tuple(value) if isinstance(value, list) else value
    every = every if every is not None else state.get("every")
    seconds = seconds if seconds is not None else state.get("seconds")
    return state, case, overrides, directory, every, seconds


def _say_interrupted(result, out, size: int):
    name = {2: "SIGINT", 15: "SIGTERM"}.get(result.signal, f"signal {result.signal}")
    if out is not None:
        prefix = f"mpiexec -n {size} " if size > 1 else ""
        resume = f"checkpoint in {out}; resume with: {prefix}cpsph run --restart {out}"
    else:
        resume = "no checkpoint (no --out DIR)"
    log.warning(f"interrupted by {name} after step {result.steps}; {resume}")


def _summarise(result, out, as_json: bool, code: int) -> int:
    """Rank 0: the summary with the quantities of interest, written to ``out`` and printed (one JSON line
    with ``as_json``, else the table); the exit code, 2 when a quantity was refused on a finished run."""
    from .quantities import evaluate

    summary, refused = result.summary(), None
    try:  # the quantities of interest ([report], else the default set), from the fields just computed
        summary["quantities"] = evaluate(result)
    except CaseError as exc:  # a point outside the part; a report.time an interrupted run did not reach
        summary["quantities"], refused = None, exc
    if out is not None:
        from .io import write_summary

        write_summary(result, out, quantities=summary["quantities"])
    if as_json:
        print(json.dumps(summary), flush=True)
    else:
        print_summary(summary)
    sys.stdout.flush()
    if refused is not None and result.status == "ok":
        log.error(f"error: {refused}")
        return EXIT_BAD_INPUT
    return code


def to_tolerance(case: str | None, overrides: dict, *, tol=None, rtol=None, quantity=None, n_start: int = 15,
                 out=None, restart=None, every=None, seconds=None) -> dict:  # fmt: skip
    """``cpsph run CASE --tol``: refine until the estimate meets the tolerance
    (:func:`cpsph.runner.tolerance.run_to_tolerance`, ``overrides["method"]`` its method, ``"auto"``
    among them); returns its result. The levels are chosen, so a count, a spacing, an output directory,
    checkpoints and a restart are refused."""
    from ..problem.case import load_case
    from .tolerance import run_to_tolerance

    for name, value in (("restart", restart), ("out", out), ("checkpoint_every", every),
                        ("checkpoint_seconds", seconds), ("n", overrides.get("n")),
                        ("spacing", overrides.get("spacing"))):  # fmt: skip
        if value is not None:
            raise CaseError(_flag(name), "is not taken with --tol (the levels are chosen; --n-start sets the first)")
    if case is None:
        raise CaseError("case", "give a built-in case name or a .toml file")
    kept = {k: overrides.get(k) for k in OVERRIDES if k not in ("n", "spacing", "method")}
    return run_to_tolerance(
        load_case(case, **kept), tol=tol, rtol=rtol, quantity=quantity, method=overrides.get("method"),
        n_start=n_start,
    )  # fmt: skip


def particles(case: str, *, n=None, spacing=None, out=None, force: bool = False, as_json: bool = False) -> int:
    """``cpsph particles``: a case's particle set (:func:`cpsph.runner.preview.preview`) after the memory
    guard (once), written to ``out`` for ParaView and summarised (one JSON line with ``as_json``)."""
    from ..problem.case import load_case
    from . import guards
    from .preview import preview

    loaded = load_case(case, n=n, spacing=spacing)
    guards.guard_memory(loaded)
    if out is not None:
        guards.guard_output_dir(out, loaded, force=force)
    found = preview(loaded)
    summary = found.summary()
    if out is not None:
        from .io import write_particles

        try:
            written = write_particles(found, out)
        except OSError as exc:  # a read-only directory, a full disk
            why = exc.strerror or type(exc).__name__
            raise CaseError("--out", f"cannot write the particle files into {out!r}: {why}") from None
        summary["files"] = {k: str(v) for k, v in written.items()}
    if as_json:
        print(json.dumps(summary), flush=True)
    else:
        print_particles(summary)
    return EXIT_OK


def print_particles(summary: dict):
    s = summary
    print(
        f"{s['case']} ({s['shape']}): {s['particles']} particles ({s['interior']} inside, "
        f"{s['boundary']} on the boundary, {s['patches']} patches), spacing {s['spacing']:.4g}, "
        f"made in {s['seconds']:.2f} s"
    )
    exact = f" (surface: {s['surface_volume']:.6g})" if "surface_volume" in s else ""
    print(f"volume {s['volume']:.6g}{exact}, area {s['area']:.6g}", end="")
    print(f" (surface: {s['surface_area']:.6g})" if "surface_area" in s else "")
    print(f"nearest neighbour: min {s['nearest_min']:.3f} d0, median {s['nearest_median']:.3f} d0")
    print(f"{'region':>16} {'area':>12}")
    for name, a in s["regions"].items():
        print(f"{name:>16} {a:12.5g}")
    if "files" in s:
        print("wrote " + ", ".join(s["files"].values()))


def print_summary(s: dict):
    """A run's summary as the table ``cpsph run`` prints: the run, the errors per output, the last output's
    heat flows and stored heat, and the quantities of interest."""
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
