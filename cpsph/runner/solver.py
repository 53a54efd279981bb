"""``run(case) -> Result``: set up, march to the output times, compare with the exact or reference solution.

No plotting and no file formats here: outputs, checkpoints, progress and signals observe the loop
(:mod:`.control`), and one process is the null case of the parallel context (:mod:`.parallel`). A run
whose field becomes non-finite or exceeds a bound derived from its data (ten times its scale,
:func:`.setup.blowup_bound`) stops with status ``"unstable"`` and keeps the outputs it had reached.
"""

from __future__ import annotations

import logging
import math
import time

import numpy as np

from ..problem.case import Case
from ..solve.krylov import StepError
from ..solve.steady import SteadyError
from .control import LoopState, configure_logging
from .parallel import context
from .report import BoundaryReport, boundary_static
from .result import Result, error_norms
from .setup import prepare

CHECK_EVERY = 10  # steps between blow-up checks
log = logging.getLogger("cpsph")


def segments(outputs, dt):
    """Per output segment ``(start time, steps, step)``: steps of equal length that land on the output time."""
    out, t_seg = [], 0.0
    for t_out in outputs:
        m = max(1, math.ceil((t_out - t_seg) / dt - 1e-9))
        out.append((t_seg, m, (t_out - t_seg) / m))
        t_seg = t_out
    return out


def run(case: Case, *, quiet: bool = True, particles=None, comm=None, observers=(), resume=None,
        planned=None) -> Result:  # fmt: skip
    """Run ``case``; returns a :class:`Result` (status ``"unstable"`` instead of an exception on blow-up).

    With an MPI communicator of more than one rank, every rank runs its share; the result's errors are
    global on every rank, its fields are gathered on rank 0 (None elsewhere). ``observers``
    (:class:`cpsph.runner.control.Observer`) see every step and output; ``resume`` is a checkpoint
    (:func:`cpsph.runner.checkpoint.load`) to continue from; ``planned`` the plan a caller made and checked
    first (:func:`cpsph.runner.guards.checked_plan`; else the set-up makes it, and guards the memory, once).
    ``quiet=False`` logs progress lines to stderr when the caller has not configured the ``cpsph`` logger.
    """
    t_start = time.perf_counter()
    ctx = context(comm)
    if not quiet and not logging.getLogger("cpsph").handlers:
        configure_logging(rank=ctx.rank, ranks=ctx.size)
    s = prepare(case, ctx, particles=particles, resume=resume, planned=planned)
    T, N = s.T, s.particles.N
    result = Result(case, s.particles.x, s.particles.d0, s.particles.n, s.neighbours_mean, s.dt,
                    spectral_radius=s.rho, ranks=ctx.size, path=s.system.path)  # fmt: skip
    report = BoundaryReport(case, s.particles, s.system, ctx)
    result.boundary = boundary_static(case, s.particles) if ctx.rank == 0 else None
    s.report = report
    result.setup_s = ctx.max(time.perf_counter() - t_start - s.reference_s)
    ranks = f", {ctx.size} ranks" if ctx.size > 1 else ""
    log.info(f"{case.name}: {N} particles{ranks}, {result.path} path ({s.system.path_reason}), "
             f"{s.neighbours_mean:.1f} neighbours, dt = {s.dt:.4g}, set-up {result.setup_s:.2f} s")  # fmt: skip
    itf = getattr(s.system, "interfaces", None)
    unextended = int(ctx.sum(itf.unextended)) if itf is not None else 0  # a collective: on every rank
    if itf is not None and (itf.off_plane or unextended):
        log.warning(
            f"material interfaces: {itf.off_plane} lattice segments with a layer thinner than a segment inside "
            f"them (not resolved), {unextended} pairs across materials with no lattice path (corners, off-lattice "
            "particles): there the interface is not sharp (docs/materials.md)"
        )
    if itf is not None and itf.cuts:
        log.info(f"material interfaces: {itf.cuts} lattice segments cut between particles, each crossed with its "
                 "two pieces' k in series")  # fmt: skip
    plan = segments(case.outputs, s.dt)
    state = LoopState(result, sum(m for _, m, _ in plan), dt=s.dt, rho=s.rho, rank=ctx.rank, ranks=ctx.size)
    first_segment, first_k = 0, 0
    if resume is not None:  # every rank takes its rows (and its halo) from the full field
        T[:] = resume["T"][ctx.local]
        state.step, first_segment, first_k = resume["step"], resume["segment"], resume["k"]
        reached = resume["outputs"](case)
        result.times, result.errors = list(reached.times), list(reached.errors)
        result.fields = list(reached.fields) if ctx.rank == 0 else [None] * len(reached.times)
        result.exact = list(reached.exact) if ctx.rank == 0 else [None] * len(reached.times)
        result.reports = list(reached.reports)
        result.boundary_flux = list(reached.boundary_flux) if ctx.rank == 0 else [None] * len(reached.times)
        result.steps = state.step
        log.info(f"restart at step {state.step} (output segment {first_segment}, step {first_k} in it)")
    for o in observers:
        o.begin(state)

    t_loop = time.perf_counter()
    try:
        if s.solver.marches:
            loop_reference_s = march(case, s, ctx, observers, state, plan, (first_segment, first_k), t_loop)
        else:
            loop_reference_s = steady_state(case, s, ctx, state, observers)
    finally:
        for o in observers:
            o.finish(state)
    result.wall_s = ctx.max(time.perf_counter() - t_loop - loop_reference_s)
    result.first_step_s = ctx.max(result.first_step_s)
    later = state.step_seconds[1:]
    result.step_s = ctx.max(float(np.median(later)) if len(later) else 0.0) if s.solver.marches else None
    result.reference_s = s.reference_s + loop_reference_s
    return result


def march(case, s, ctx, observers, state, plan, start, t_loop) -> float:
    """The time loop: every output segment in equal steps, blow-up checks, outputs, the observers' requests.

    Returns the seconds spent evaluating the reference solution (not counted as stepping).
    """
    result, T, n, N = state.result, s.T, s.system.n_rows, s.particles.N
    first_segment, first_k = start
    loop_reference_s = 0.0
    seconds = state.step_seconds  # each step's advance alone (the step-time median of `cpsph scaling`)
    for i in range(first_segment, len(plan)):
        t_seg, m, h = plan[i]
        k0 = first_k if i == first_segment else 0
        state.t = t_seg + k0 * h if k0 > 0 else t_seg
        for k in range(k0 + 1, m + 1):
            t_step = time.perf_counter()
            try:
                s.advance(T, state.t, h)
                seconds.append(time.perf_counter() - t_step)
            except StepError as exc:  # an implicit step that did not solve: no field past the last output
                result.status = "unconverged"
                log.warning(f"step {state.step + 1} at t = {state.t:.6g}: {exc}")
                break
            state.t, state.step = t_seg + k * h, state.step + 1
            if state.step == 1:
                result.first_step_s = time.perf_counter() - t_loop
            if (k % CHECK_EVERY == 0 or k == m) and not bounded(T[:n], s.bound, state, ctx):
                break
            if observers and k < m and interrupted(state, observers, ctx, T, N, i, k):  # k == m: after the output
                break
        result.steps = state.step
        if result.status != "ok":
            break
        state.t = t_out = case.outputs[i]
        t_ref = time.perf_counter()
        T_ref = s.ref_fn(t_out) if s.ref_fn is not None else None
        loop_reference_s += time.perf_counter() - t_ref
        result.times.append(t_out)
        result.fields.append(ctx.gather_field(T, N))  # outputs only: the step loop never gathers
        result.exact.append(ctx.gather_field(T_ref, N) if T_ref is not None else None)
        result.errors.append(error_norms(t_out, T[:n], T_ref, s.centre, ctx))
        result.reports.append(s.report(T, t_out))
        result.boundary_flux.append(ctx.gather_field(s.report.particle_flux(), N))
        for o in observers:
            o.output(state, len(result.times) - 1)  # on disk before it is reported
        e = result.errors[-1]
        log.info(f"t = {t_out:.6g}: E2 = {e['e2']}, max error = {e['max_abs_error']}")
        if observers and i + 1 < len(plan) and interrupted(state, observers, ctx, T, N, i + 1, 0):
            break
    return loop_reference_s


def steady_state(case, s, ctx, state, observers) -> float:
    """Settle the field by the closure the steady record built (:func:`cpsph.solve.steady.settle`) and report
    it as the one output, at ``t_end``."""
    result, T, n, N = state.result, s.T, s.system.n_rows, s.particles.N
    try:
        result.steady = s.advance(T)
    except SteadyError as exc:
        result.status = "unconverged"
        result.steady = {**exc.info, "error": str(exc)}  # with the residual it ended at
        log.warning(f"steady solve: {exc}")
        return 0.0
    log.info(f"steady state: {result.steady['solver']}, {result.steady['newton_steps']} Newton step(s), "
             f"{result.steady['iterations']} Krylov iterations, residual {result.steady['residual']:.2g}")  # fmt: skip
    t_out = case.t_end
    t_ref = time.perf_counter()
    T_ref = s.ref_fn(t_out) if s.ref_fn is not None else None
    reference_s = time.perf_counter() - t_ref
    result.times.append(t_out)
    result.fields.append(ctx.gather_field(T, N))
    result.exact.append(ctx.gather_field(T_ref, N) if T_ref is not None else None)
    result.errors.append(error_norms(t_out, T[:n], T_ref, s.centre, ctx))
    result.reports.append(s.report(T, t_out))
    result.boundary_flux.append(ctx.gather_field(s.report.particle_flux(), N))
    for o in observers:
        o.output(state, 0)
    return reference_s


def bounded(T_rows, bound, state, ctx) -> bool:
    """Whether max |T| over every rank is finite and within ``bound``; else mark the run unstable."""
    peak = float(np.max(np.abs(T_rows))) if len(T_rows) else 0.0
    peak = ctx.max(peak if math.isfinite(peak) else math.inf)  # a NaN may not survive MPI's max
    if math.isfinite(peak) and peak <= bound:
        return True
    state.result.status, state.result.unstable_at = "unstable", state.t
    log.warning(f"unstable at t = {state.t:.6g} (max |T| = {peak:.3g}, bound {bound:.3g})")
    return False


def interrupted(state, observers, ctx, T, N, i, k) -> bool:
    """After a step: checkpoint and/or stop when any observer on any rank asks (all ranks agree)."""
    result = state.result
    state.segment, state.k, result.steps = i, k, state.step
    code = int(ctx.max(max(o.after_step(state) for o in observers)))
    if code:
        full = ctx.gather_field(T, N)
        for o in observers:
            o.checkpoint(state, full)
        if code >= 4:
            ctx.barrier()  # rank 0 has written the checkpoint before any rank stops
            result.status, result.signal = "interrupted", code // 4
    return code >= 4
