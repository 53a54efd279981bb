"""The solvers, as one registry of small records: what the layers above ask of one by name.

Four march in time (``pc``, ``rkc``, ``cn``, ``bdf2``, chosen by ``run.integrator``); ``steady`` (``run.steady``)
replaces the march by one solve of ``F(T) = 0``. Each :class:`Solver` says whether it marches, its order in
dt, whether it is explicit, the real stability interval of an explicit polynomial (``|dt lambda| <= radius``
on the negative real axis), how many explicit steps ``dt = "auto"`` takes per step (``auto_factor``),
whether it needs the spectral radius to choose its stages, whether it runs on several MPI ranks (and what
the plan says where it does not), and its builder. Case validation, the plan, the set-up, the solver loop,
the time-step study and the CLI read these records.

Pure data: the builder is named (``"module:function"`` under :mod:`cpsph.solve`) and imported only when a
run builds it, so this module imports nothing of the package and every layer may read it (case
validation sits below the solvers).
"""

from __future__ import annotations

from dataclasses import dataclass
from importlib import import_module

RADIUS_MARGIN = 1.05  # rkc's stages from 1.05 rho: power iteration approaches rho from below


@dataclass(frozen=True)
class Solver:
    name: str
    marches: bool  # advances in time steps; False: one solve of F(T) = 0 replaces the march
    explicit: bool
    order: float | None  # in dt: the time-step study's formal order (None: no time steps)
    auto_factor: float | None  # dt = "auto": this many times the explicit limit 2 / rho (times run.safety)
    builder: str  # "module:function" in cpsph.solve: the closure a run calls (see :meth:`build`)
    stability_radius: float | None = None  # a fixed amplification polynomial's real stability interval
    needs_radius: bool = False  # its stage count comes from the spectral radius
    mpi: bool = True  # runs on several ranks
    selected_by: str = "run.integrator"  # the case key that chooses it
    one_process: str = ""  # the plan's refusal under MPI ({on_ranks}: the solvers that do run there)
    summary: str = ""

    def wants_radius(self, dt) -> bool:
        """Whether the set-up estimates the spectral radius: for ``dt = "auto"`` or the stage count."""
        return self.marches and (dt == "auto" or self.needs_radius)

    def build(self, system, *, rho: float | None = None, case=None, particles=None, about=None):
        """The closure of this solver on ``system``: ``advance(T, t, dt)`` (updates ``T`` in place) for one that
        marches, ``settle(T) -> info`` (:func:`cpsph.solve.steady.settle`) for the steady solve. ``rho`` is the
        spectral radius (taken ``RADIUS_MARGIN`` larger where the stages depend on it); ``case``,
        ``particles`` and ``about`` (the field radiation is first linearised about) are what the steady
        solve's preconditioner is built from."""
        module, name = self.builder.split(":")
        make = getattr(import_module(f".{module}", __package__), name)
        if not self.marches:
            return make(case, system, particles, about=about)
        if self.needs_radius:
            return make(system, rho * RADIUS_MARGIN)
        return make(system)


SOLVERS = {
    s.name: s
    for s in (
        Solver("pc", True, True, 2.0, 1.0, "explicit:predictor_corrector", stability_radius=2.0,
               summary="the paper's predictor-corrector (explicit midpoint rule)"),
        Solver("rkc", True, True, 2.0, 20.0, "explicit:rkc", needs_radius=True,
               summary="Runge-Kutta-Chebyshev, second order, stages from the spectral radius"),
        Solver("cn", True, False, 2.0, 20.0, "implicit:crank_nicolson", mpi=False,
               one_process="cn runs in one process; under MPI use {on_ranks}",
               summary="Crank-Nicolson, linearly implicit: CG-AMG on a symmetric operator, else matrix-free GMRES"),
        Solver("bdf2", True, False, 2.0, 20.0, "bdf2:bdf2", mpi=False,
               one_process="bdf2 runs in one process; under MPI use {on_ranks}",
               summary="BDF2, L-stable, linearly implicit (first step Crank-Nicolson); CG-AMG on a symmetric operator"),
        Solver("steady", False, False, None, None, "steady:settle", mpi=False, selected_by="run.steady",
               one_process="the steady solve runs in one process; run it without mpiexec",
               summary="the steady state F(T) = 0: Newton, sparse LU or preconditioned GMRES (one process)"),
    )
}  # fmt: skip
NAMES = tuple(name for name, s in SOLVERS.items() if s.marches)  # the values of run.integrator
ON_RANKS = tuple(name for name in NAMES if SOLVERS[name].mpi)


def solver(name: str) -> Solver:
    """The registry entry of ``name`` (KeyError for an unknown name: case validation refuses it first)."""
    return SOLVERS[name]


def of_case(case) -> Solver:
    """The solver a case runs: ``steady`` where ``run.steady`` is set, else its ``run.integrator``."""
    return SOLVERS["steady" if case.steady else case.integrator]
