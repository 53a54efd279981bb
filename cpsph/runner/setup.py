"""The set-up of a run: from a case to the assembled system, the initial field and the time step.

:func:`prepare` refuses what cannot run (the plan's refusals and the memory guard, once, and bad data on the
particles) before any allocation or communication, then asks the parallel context for this process's share,
builds the system through the one dispatcher (:func:`cpsph.system.make_system`), sets the initial field,
estimates the spectral radius where the plan's solver needs it, picks ``dt`` and has the solver's record
(:mod:`cpsph.solve.registry`) build the closure the run calls.
"""

from __future__ import annotations

import logging
import time
from dataclasses import dataclass

import numba
import numpy as np

from ..discretise.interfaces import check_materials
from ..discretise.kernels import SUPPORT
from ..discretise.particles import Particles, make_particles
from ..errors import CaseError
from ..problem.case import Case
from ..problem.reference import reference_fn
from ..solve.registry import Solver
from ..solve.spectrum import choose_dt, spectral_radius
from ..system import make_system
from ..system.boundary import coefficient
from .guards import checked_plan, guard_steps
from .plan import Plan

log = logging.getLogger("cpsph")

BLOWUP_FACTOR = 10.0  # times the maximum-principle bound


@dataclass
class Setup:
    """What the loop needs: this process's share of the particles and the system on it."""

    particles: Particles
    system: object
    T: np.ndarray  # the field on the local points (owned rows first)
    dt: float
    rho: float | None  # the spectral radius, where estimated
    solver: Solver  # the plan's solver record: marches in time, or solves for the steady state once
    advance: object  # what its record built: advance(T, t, dt), or settle(T) -> info where it does not march
    bound: float  # |T| beyond this is a blow-up
    centre: int | None  # the local row of the particle nearest the domain's centre, if this process owns it
    ref_fn: object  # t -> the exact or reference field on the rows, or None
    reference_s: float  # building the reference (not counted as set-up)
    neighbours_mean: float
    about: np.ndarray | None = None  # the field on the flux patches' rows radiation is first linearised about


def validate(case: Case, particles: Particles):
    """Reject bad data on the particles (CaseError); returns the reference function (or None)."""
    x = particles.x
    if case.layered:
        check_materials(case, particles)
    for name in ("rho", "c", "k"):
        coefficient(case, name, x)
    if not np.all(np.isfinite(case.T0.fn(x[:, 0], x[:, 1], x[:, 2]))):
        raise CaseError("initial.T", "is not finite at every particle")
    return reference_fn(case, x)


def check_unique_steady(system, ctx):
    """Refuse (CaseError on ``run.steady``) a steady case whose operator is singular on these particles: no
    Dirichlet particle and no flux patch whose flux depends on T (h > 0 or emissivity > 0 somewhere), so the
    steady state is fixed only up to a constant, or does not exist. :func:`cpsph.problem.case.check_steady`
    refuses the cases whose coefficients say so as constants; this catches coefficients that vanish on the
    particles. Collective under MPI (every rank reaches the same verdict)."""
    fixes = any(len(idx) for idx, *_ in system.dirichlet)
    flux = system.flux
    if flux is not None and not fixes:
        for _, ev in flux.groups:
            for key in ("h", "emissivity"):
                if key in ev and np.any(np.asarray(ev[key](0.0)) > 0):
                    fixes = True
    if not ctx.max(1.0 if fixes else 0.0):
        raise CaseError(
            "run.steady",
            "no particle fixes the temperature (no dirichlet particle, h and emissivity zero on every flux patch): "
            "the steady state is not unique; add such a region or run the transient (run.steady = false)",
        )


def blowup_bound(case: Case, system, T0: np.ndarray) -> float:
    """Ten times the scale of the data over [0, t_end]: the largest of ``max|T0|``, ``max|T_D|`` and
    ``t_end max|f/(rho c)|`` (each a bound the maximum principle gives when the others vanish)."""
    scale = float(np.max(np.abs(T0))) if len(T0) else 0.0
    for tau in np.linspace(0.0, case.t_end, 21):
        for idx, values, value_at, _ in system.dirichlet:
            if len(idx):
                v = values if values is not None else value_at(tau)
                scale = max(scale, float(np.max(np.abs(v))))
        if system.source_fn is not None:
            scale = max(scale, case.t_end * float(np.max(np.abs(system.source_fn(tau)))))
        scale = max(scale, _flux_scale(system, tau, case.t_end))
    return BLOWUP_FACTOR * scale + 1e-12


def _flux_scale(system, t: float, t_end: float) -> float:
    """The flux faces' temperature scale: their T_inf and T_amb, and a prescribed flux q as the rise
    ``|q| (L / k + t_end A / (rho c V))`` it can drive (L the extent of the boundary, V its enclosure)."""
    flux = system.flux
    if flux is None or not len(flux.rows):
        return 0.0
    scale = 0.0
    extent = float(np.ptp(flux.x, axis=0).max()) if len(flux.x) > 1 else 1.0
    for members, ev in flux.groups:
        for key in ("T_inf", "T_amb"):
            if key in ev:
                scale = max(scale, float(np.max(np.abs(ev[key](t)))))
        if "q" in ev:
            q = float(np.max(np.abs(ev["q"](t))))
            k = float(np.min(flux.k[members]))
            rc = float(np.min(system.rho_c)) if system.rho_c is not None else 1.0
            scale = max(scale, q * (extent / k + t_end * float(flux.area.sum()) / (rc * max(extent, 1e-300) ** 3)))
    return scale


def prepare(case: Case, ctx, *, particles: Particles | None = None, resume=None, planned: Plan | None = None) -> Setup:
    """The set-up of ``case`` in the parallel context ``ctx`` (see the module).

    ``planned`` is the plan its caller made with :func:`cpsph.runner.guards.checked_plan` (on ``ctx.size``
    ranks): then it is not made again. Else it is made here, with the memory guard unless ``particles``
    are given (they exist already), so one run plans and guards its memory once.
    """
    if planned is None:  # every refusal that needs no particle: the path, the integrator, steady under MPI, memory
        planned = checked_plan(case, ctx.size, memory=particles is None)
    elif planned.ranks != ctx.size:
        raise ValueError(f"the plan is for {planned.ranks} ranks, the run has {ctx.size}")
    solver = planned.solver
    if solver.marches and case.dt != "auto":  # a fixed step: its count is known before any allocation
        guard_steps(case.t_end, case.dt)
    # every check that can reject the input runs on the whole particle set in every process, before any
    # communication; the ranks then agree on the verdict, so bad input ends all of them the same way
    failure = None
    try:
        particles = particles if particles is not None else make_particles(case)
        t_ref = time.perf_counter()
        ref_global = validate(case, particles)
        reference_s = time.perf_counter() - t_ref
    except CaseError as exc:
        failure = (exc.field, exc.reason)
    failure = ctx.agree(failure)
    if failure is not None:
        raise CaseError(*failure)
    layout = ctx.decompose(particles, SUPPORT * case.h_factor * particles.d0)
    numba.set_num_threads(ctx.threads())
    system = make_system(case, particles, layout, ctx.exchange)
    local, n = ctx.local, system.n_rows
    rows = local[:n]
    ref_fn = ref_global if layout is None or ref_global is None else (lambda t: ref_global(t)[rows])
    x = particles.x[local]
    T = case.T0.fn(x[:, 0], x[:, 1], x[:, 2])
    system.apply_dirichlet(T, 0.0)
    if resume is not None and len(resume["T"]) != particles.N:
        raise CaseError("--restart", f"the checkpoint holds {len(resume['T'])} particles, this case {particles.N}")
    about = None
    if system.flux is not None:  # radiation is linearised about the hotter of the start and the surroundings
        about = np.maximum(T[system.flux.rows], system.flux.ambient())
    resumed = resume is not None and solver.marches  # a run that does not march has no step to resume at
    rho = resume["rho"] if resumed else None  # as before the interruption, bit for bit
    if rho is None and solver.wants_radius(case.dt):
        rho = spectral_radius(system, ctx, particles.N, about=about)
    dt = resume["dt"] if resumed and case.dt == "auto" else choose_dt(case, rho)  # t_end where it does not march
    if case.time_tol is not None and not resumed:  # an implicit integrator's step from the accuracy asked for
        from ..solve.accuracy import accurate_dt

        def build(system):
            return solver.build(system, rho=rho, case=case, particles=particles, about=about)

        dt, trials = accurate_dt(build, system, T, case.time_tol, case.t_end, dt)
        log.info(
            f"dt = {dt:.4g} for a time error of {case.time_tol:g} at t_end (step doubling: "
            + ", ".join(f"{r * case.t_end:.3g} at dt {h:.3g}" for h, r in trials)
            + ")"
        )
    if solver.marches:
        guard_steps(case.t_end, dt, rho)
    else:
        check_unique_steady(system, ctx)
    centre_global = int(np.argmin(np.linalg.norm(particles.x - np.array(case.domain.centre_point), axis=1)))
    hits = np.flatnonzero(local[:n] == centre_global)
    return Setup(
        particles=particles,
        system=system,
        T=T,
        dt=dt,
        rho=rho,
        solver=solver,
        advance=solver.build(system, rho=rho, case=case, particles=particles, about=about),
        bound=ctx.max(blowup_bound(case, system, T[:n])),
        centre=int(hits[0]) if len(hits) else None,
        ref_fn=ref_fn,
        reference_s=reference_s,
        neighbours_mean=1.0 + ctx.sum(system.neighbours.nnz) / particles.N,
        about=about,
    )
