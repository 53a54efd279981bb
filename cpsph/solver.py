"""``run(case) -> Result``: set up, march to the output times, compare with the exact or reference solution.

No plotting and no file formats here. A run whose field becomes non-finite or exceeds a bound derived
from its data (ten times the maximum-principle bound ``max|T0| + max|T_D| + t_end max|f/(rho c)|``)
stops with status ``"unstable"`` and keeps the outputs it had reached.
"""

from __future__ import annotations

import math
import sys
import time
from dataclasses import dataclass, field

import numba
import numpy as np

from . import reference as _reference
from .case import Case, CaseError
from .config import threads_for
from .integrate import AUTO_FACTOR, INTEGRATORS, STABILITY_RADIUS
from .particles import Particles, make_particles
from .schemes import System, make_system

BLOWUP_FACTOR = 10.0  # times the maximum-principle bound
CHECK_EVERY = 10  # steps between blow-up checks


@dataclass
class Result:
    """What a run produced: positions, the fields at the output times, their errors and the timings."""

    case: Case
    x: np.ndarray
    d0: float
    n: int
    neighbours_mean: float
    dt: float
    times: list = field(default_factory=list)
    fields: list = field(default_factory=list)
    exact: list = field(default_factory=list)  # arrays, or None where no exact/reference solution exists
    errors: list = field(default_factory=list)  # dicts t, e2, max_abs_error, centre_error
    steps: int = 0
    setup_s: float = 0.0
    wall_s: float = 0.0
    status: str = "ok"
    unstable_at: float | None = None
    spectral_radius: float | None = None  # of the semi-discrete operator, where estimated (dt = "auto")
    first_step_s: float = 0.0  # the first step alone: it includes loading or compiling the numba kernels
    ranks: int = 1
    reference_s: float = 0.0  # building and evaluating the exact or reference solution (not in setup_s, wall_s)
    signal: int = 0  # the signal (SIGINT 2, SIGTERM 15) that interrupted the run (status "interrupted")

    def field_at(self, t: float) -> np.ndarray:
        return self.fields[int(np.argmin(np.abs(np.array(self.times) - t)))]

    def summary(self) -> dict:
        """The ``--json`` summary."""
        c = self.case
        return {
            "case": c.name,
            "method": c.method,
            "upwind": c.upwind,
            "n": self.n,
            "particles": len(self.x),
            "spacing": self.d0,
            "neighbours_mean": round(self.neighbours_mean, 3),
            "dt": self.dt,
            "steps": self.steps,
            "setup_s": round(self.setup_s, 4),
            "wall_s": round(self.wall_s, 4),
            "status": self.status,
            "unstable_at": self.unstable_at,
            "spectral_radius": self.spectral_radius,
            "first_step_s": round(self.first_step_s, 4),
            "reference_s": round(self.reference_s, 4),
            "ranks": self.ranks,
            "outputs": self.errors,
        }


def spectral_radius(system: System, iterations: int = 40, seed: int = 0, ctx=None, local=None) -> float:
    """Estimate max |lambda| of the homogeneous operator by power iteration (a lower bound, close after ~30).

    Under MPI (``ctx``) the start vector is the serial one restricted to the ``local`` points, and the norms
    are reductions over the owned rows.
    """
    rng = np.random.default_rng(seed)
    start = rng.standard_normal(system.N if ctx is None else len(ctx.layout.part))
    v = np.where(system.free, start if ctx is None else start[local], 0.0)
    out = np.zeros(system.N)
    n = system.n_rows

    def norm_of(a):
        sq = float(np.dot(a[:n], a[:n]))
        return math.sqrt(ctx.sum(sq) if ctx is not None else sq)

    estimates = []
    for _ in range(iterations):
        norm = norm_of(v)
        if norm == 0.0 or not np.isfinite(norm):
            break
        v /= norm
        system.homogeneous(v, out)
        estimates.append(norm_of(out))
        v, out = out, v
    return max(estimates[-10:]) if estimates else 0.0


def reference_fn(case: Case, x: np.ndarray):
    """A function ``t -> T_exact`` on the particles, or None when the case has no exact or reference solution."""
    if case.exact is None:
        return None
    cols = (x[:, 0], x[:, 1], x[:, 2])
    if case.exact == "cylinder-series":
        return _cylinder_reference(case, x)
    if case.exact == "fgm-1d":
        return _heat_1d_reference(case, x)
    return lambda t: case.exact.fn(*cols, t)


def _constant(expr, where, what):
    if not expr.is_constant:
        raise CaseError(where, f"the reference {what} needs a constant here, got {expr}")
    return float(expr.sym)


def _cylinder_reference(case: Case, x):
    """The infinite-cylinder series: constant k/(rho c), constant wall value and initial value, insulated caps."""
    d = case.domain
    kappa = _constant(case.k, "material.k", "cylinder-series") / (
        _constant(case.rho, "material.rho", "cylinder-series") * _constant(case.c, "material.c", "cylinder-series")
    )
    side = case.boundary["side"]
    if side.type != "dirichlet":
        raise CaseError("boundary.side", "the reference cylinder-series needs a dirichlet side")
    T_wall = _constant(side.T, "boundary.side.T", "cylinder-series")
    T0 = _constant(case.T0, "initial.T", "cylinder-series")
    for cap in ("bottom", "top"):
        if case.boundary[cap].type != "neumann":
            raise CaseError(
                f"boundary.{cap}", "the reference cylinder-series needs zero-flux caps (an infinite cylinder)"
            )
    if not _constant(case.f, "source.f", "cylinder-series") == 0.0:
        raise CaseError("source.f", "the reference cylinder-series needs f = 0")
    r = np.hypot(x[:, 0] - d.centre[0], x[:, 1] - d.centre[1])
    return lambda t: _reference.cylinder_series(r, t, radius=d.radius, kappa=kappa, T_wall=T_wall, T0=T0)


def _heat_1d_reference(case: Case, x):
    """The 1-D method-of-lines reference along z, for a case that is 1-D in truth (the paper's fgm)."""
    lower, upper = case.domain.lower, case.domain.upper
    for name in ("rho", "c", "k", "T0", "f"):
        expr = getattr(case, name)
        if expr.variables & {"x", "y"}:
            raise CaseError(
                f"{'initial.T' if name == 'T0' else 'source.f' if name == 'f' else 'material.' + name}",
                "the reference fgm-1d needs a function of z (and t) only",
            )
    for face in ("xmin", "xmax", "ymin", "ymax"):
        if case.boundary[face].type != "neumann":
            raise CaseError(f"boundary.{face}", "the reference fgm-1d needs zero-flux x and y faces")

    def end(face):
        bc = case.boundary[face]
        if bc.type == "neumann":
            return ("neumann", None)
        if bc.T.variables - {"t"}:
            raise CaseError(f"boundary.{face}.T", "the reference fgm-1d needs a value depending on t only")
        return ("dirichlet", lambda t: float(bc.T.fn(0.0, 0.0, 0.0, t)))

    ref = _reference.heat_1d(
        lower[2],
        upper[2],
        rho_c_fn=lambda z: case.rho.fn(0.0, 0.0, z) * case.c.fn(0.0, 0.0, z),
        k_fn=lambda z: case.k.fn(0.0, 0.0, z),
        f_fn=lambda z, t: case.f.fn(0.0, 0.0, z, t),
        T0_fn=lambda z: case.T0.fn(0.0, 0.0, z),
        lower=end("zmin"),
        upper=end("zmax"),
        times=list(case.outputs),
    )
    z = x[:, 2]
    return lambda t: ref(z, t)


def _validate(case: Case, particles: Particles):
    """Reject bad data on the particles (CaseError); returns the reference function (or None)."""
    from .schemes import coefficient

    x = particles.x
    for name in ("rho", "c", "k"):
        coefficient(case, name, x)
    if not np.all(np.isfinite(case.T0.fn(x[:, 0], x[:, 1], x[:, 2]))):
        raise CaseError("initial.T", "is not finite at every particle")
    return reference_fn(case, x)


def _errors(t, T, T_ref, centre, ctx=None):
    """E2 (METHOD.md section 6), the maximum and the centre error; reductions over the ranks under MPI."""
    if T_ref is None:
        return {"t": t, "e2": None, "max_abs_error": None, "centre_error": None}
    diff = T - T_ref
    sums = [float(np.dot(diff, diff)), float(np.dot(T_ref, T_ref))]
    peak = float(np.max(np.abs(diff))) if len(diff) else 0.0
    at_centre = float(abs(diff[centre])) if centre is not None else 0.0
    if ctx is not None:
        sums = [ctx.sum(v) for v in sums]
        peak, at_centre = ctx.max(peak), ctx.sum(at_centre)
    diff_norm, ref_norm = math.sqrt(sums[0]), math.sqrt(sums[1])
    return {
        "t": t,
        "e2": diff_norm / ref_norm if ref_norm > 0 else diff_norm,
        "max_abs_error": peak,
        "centre_error": at_centre,
    }


def _blowup_bound(case: Case, system: System, T0: np.ndarray) -> float:
    """Ten times the maximum-principle bound of the data over [0, t_end]."""
    scale = float(np.max(np.abs(T0)))
    for tau in np.linspace(0.0, case.t_end, 21):
        for idx, values, value_at, _ in system.dirichlet:
            if len(idx):
                v = values if values is not None else value_at(tau)
                scale = max(scale, float(np.max(np.abs(v))))
        if system.source_fn is not None:
            scale = max(scale, case.t_end * float(np.max(np.abs(system.source_fn(tau)))))
    return BLOWUP_FACTOR * scale + 1e-12


def _log(quiet, message):
    if not quiet:
        print(f"cpsph: {message}", file=sys.stderr, flush=True)


def run(case: Case, *, quiet: bool = True, particles: Particles | None = None, comm=None, control=None) -> Result:
    """Run ``case``; returns a :class:`Result` (status ``"unstable"`` instead of an exception on blow-up).

    With an MPI communicator of more than one rank, every rank runs its share (see :mod:`cpsph.parallel`);
    the result's errors are global on every rank, its fields are gathered on rank 0 (None elsewhere).
    ``control`` (a :class:`cpsph.checkpoint.Control`) adds checkpoints, restart, clean interruption
    (status ``"interrupted"``), outputs written as they are reached and a progress bar.
    """
    t_start = time.perf_counter()
    if particles is None:  # refuse before allocating what the machine does not have
        from .checkpoint import guard_memory

        guard_memory(case, ranks=comm.size if comm is not None else 1)
    resume = control.resume if control is not None else None
    if comm is not None and comm.size > 1:
        from . import parallel
        from .kernels import SUPPORT
        from .schemes import build_system

        # every check that can reject the input runs on the whole particle set on every rank, before any
        # communication; the ranks then agree on the verdict, so bad input ends all of them the same way
        try:
            particles = particles if particles is not None else make_particles(case)
            t_ref = time.perf_counter()
            ref_global = _validate(case, particles)
            reference_s = time.perf_counter() - t_ref
            failure = None
        except CaseError as exc:
            failure = (exc.field, str(exc).split(": ", 1)[1])
        failures = [f for f in comm.allgather(failure) if f is not None]
        if failures:
            raise CaseError(*failures[0])
        part = parallel.rcb(particles.x, comm.size)
        layout = parallel.local_layout(particles.x, part, comm.rank, SUPPORT * case.h_factor * particles.d0)
        parallel.injected_failure(comm.rank)
        ctx = parallel.Context(comm, layout)
        local = layout.local
        numba.set_num_threads(min(parallel.threads_per_rank(comm.size), threads_for(len(local))))
        system = build_system(case, particles, layout, ctx.exchange)
        rows = local[: layout.n_rows]
        ref_fn = (lambda t: ref_global(t)[rows]) if ref_global is not None else None
    else:
        ctx = None
        particles = particles if particles is not None else make_particles(case)
        local = np.arange(particles.N)
        numba.set_num_threads(threads_for(particles.N))
        t_ref = time.perf_counter()
        ref_fn = _validate(case, particles)
        reference_s = time.perf_counter() - t_ref
        system = make_system(case, particles)
    n = system.n_rows
    x = particles.x[local]
    T = case.T0.fn(x[:, 0], x[:, 1], x[:, 2])
    system.apply_dirichlet(T, 0.0)
    rho = None
    if resume is not None:
        if len(resume["T"]) != particles.N:
            raise CaseError("--restart", f"the checkpoint holds {len(resume['T'])} particles, this case {particles.N}")
        rho = resume["rho"]  # as before the interruption, bit for bit (whatever the number of ranks)
    if rho is None and (case.dt == "auto" or case.integrator == "rkc"):
        rho = spectral_radius(system, ctx=ctx, local=local)
    if case.dt == "auto":
        explicit = STABILITY_RADIUS["pc"] / rho if rho > 0 else case.t_end
        dt = min(case.t_end, case.safety * explicit * AUTO_FACTOR[case.integrator])
        if resume is not None:
            dt = resume["dt"]
    else:
        dt = float(case.dt)
    bound = _blowup_bound(case, system, T[:n])
    if ctx is not None:
        bound = ctx.max(bound)
    centre_global = int(np.argmin(np.linalg.norm(particles.x - np.array(case.domain.centre_point), axis=1)))
    hits = np.flatnonzero(local[:n] == centre_global)
    centre = int(hits[0]) if len(hits) else None
    if case.integrator == "rkc":
        advance = INTEGRATORS["rkc"](system, rho * 1.05)  # power iteration approaches rho from below
    elif case.integrator == "cn":
        if ctx is not None:
            raise CaseError("run.integrator", "cn (GMRES) runs in one process; use pc or rkc under MPI")
        advance = INTEGRATORS["cn"](system)
    else:
        advance = INTEGRATORS["pc"](system)
    neighbours = system.neighbours.nnz
    mean = 1.0 + (ctx.sum(neighbours) / particles.N if ctx is not None else neighbours / particles.N)
    result = Result(case, particles.x, particles.d0, particles.n, mean, dt, spectral_radius=rho)
    result.setup_s = time.perf_counter() - t_start - reference_s
    if ctx is not None:
        result.setup_s = ctx.max(result.setup_s)
    quiet = quiet or (ctx is not None and ctx.rank != 0)
    ranks = f", {ctx.size} ranks" if ctx is not None else ""
    _log(
        quiet,
        f"{case.name}: {particles.N} particles{ranks}, {mean:.1f} neighbours, dt = {dt:.4g}, "
        f"set-up {result.setup_s:.2f} s",
    )

    t_loop = time.perf_counter()
    loop_reference_s = 0.0
    t, step = 0.0, 0
    first_segment, first_k = 0, 0
    if resume is not None:
        # every rank takes its rows (and its halo) from the full field
        T[:] = resume["T"][local]
        step, first_segment, first_k = resume["step"], resume["segment"], resume["k"]
        result.times = list(resume["times"])
        result.errors = list(resume["errors"])
        on_root = ctx is None or ctx.rank == 0
        result.fields = list(resume["fields"]) if on_root else [None] * len(result.times)
        result.exact = list(resume["exact"]) if on_root else [None] * len(result.times)
        result.steps = step
        _log(quiet, f"restart at step {step} (output segment {first_segment}, step {first_k} in it)")
    outputs = list(case.outputs)

    def segment(i):
        """Start time, step count and step of output segment ``i`` (the same on a restart)."""
        t_seg = outputs[i - 1] if i > 0 else 0.0
        m = max(1, math.ceil((outputs[i] - t_seg) / dt - 1e-9))
        return t_seg, m, (outputs[i] - t_seg) / m

    if control is not None:
        total = sum(segment(i)[1] for i in range(len(outputs)))
        control.begin(result, total_steps=total, step=step, t_end=case.t_end)
    log = (lambda message: control.log(message)) if control is not None else (lambda message: _log(quiet, message))

    def poll(i, k):
        """After a step: checkpoint and/or stop when any rank asks (all ranks agree); the signal or 0."""
        code = control.poll(step, t)
        if ctx is not None:
            code = int(ctx.max(code))
        if code == 0:
            return 0
        full = T.copy() if ctx is None else ctx.gather_field(T, particles.N)
        control.checkpoint(full, t=t, step=step, segment=i, k=k, dt=dt, rho=rho, result=result)
        if ctx is not None and code >= 4:
            ctx.max(0.0)  # a barrier: rank 0 has written the checkpoint before any rank stops
        return code // 4

    for i in range(first_segment, len(outputs)):
        t_out = outputs[i]
        # steps of equal length that land exactly on the output time
        t_seg, m, h = segment(i)
        k_start = first_k + 1 if i == first_segment else 1
        if i == first_segment and first_k > 0:
            t = t_seg + first_k * h
        else:
            t = t_seg
        for k in range(k_start, m + 1):
            advance(T, t, h)
            t = t_seg + k * h
            step += 1
            if step == 1:
                result.first_step_s = time.perf_counter() - t_loop
            if k % CHECK_EVERY == 0 or k == m:
                peak = float(np.max(np.abs(T[:n]))) if n else 0.0
                if ctx is not None:
                    peak = ctx.max(peak if math.isfinite(peak) else math.inf)
                if not (math.isfinite(peak) and peak <= bound):
                    result.status, result.unstable_at = "unstable", t
                    log(f"unstable at t = {t:.6g} (max |T| = {peak:.3g}, bound {bound:.3g})")
                    break
            if control is not None and k < m:  # at k == m, after the output
                result.steps = step
                sig = poll(i, k)
                if sig:
                    result.status, result.signal = "interrupted", sig
                    break
        result.steps = step
        if result.status != "ok":
            break
        t = t_out
        t_ref = time.perf_counter()
        T_ref = ref_fn(t) if ref_fn is not None else None
        loop_reference_s += time.perf_counter() - t_ref
        result.times.append(t)
        if ctx is None:
            result.fields.append(T.copy())
            result.exact.append(T_ref)
        else:  # outputs only: the step loop never gathers
            result.fields.append(ctx.gather_field(T, particles.N))
            result.exact.append(ctx.gather_field(T_ref, particles.N) if T_ref is not None else None)
        result.errors.append(_errors(t, T[:n], T_ref, centre, ctx))
        if control is not None:
            control.output(result, len(result.times) - 1)  # on disk before it is reported
        e = result.errors[-1]
        log(f"t = {t:.6g}: E2 = {e['e2']}, max error = {e['max_abs_error']}")
        if control is not None and i + 1 < len(outputs):
            sig = poll(i + 1, 0)
            if sig:
                result.status, result.signal = "interrupted", sig
                break
    if control is not None:
        control.finish()
    result.wall_s = time.perf_counter() - t_loop - loop_reference_s
    result.reference_s = reference_s + loop_reference_s
    if ctx is not None:
        result.wall_s = ctx.max(result.wall_s)
        result.first_step_s = ctx.max(result.first_step_s)
        result.ranks = ctx.size
    return result
