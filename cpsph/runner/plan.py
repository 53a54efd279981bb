"""One plan before any work: what a run of a case on some ranks will be, decided before any particle exists.

:func:`plan` reads the case and the rank count only. It returns the storage path (and why), the time
solver's record (:mod:`cpsph.solve.registry`: a time integrator, or the steady solve), the particle count
and the memory estimate (:func:`cpsph.system.memory_bytes`), and it raises the first refusal as a
:class:`cpsph.errors.CaseError`: a path that cannot be honoured, a solver (an integrator, or the steady
solve) that runs in one process under MPI, in the words of its record. The set-up, the memory guard, ``cpsph bench`` and the CLI read the plan instead
of deciding these things themselves, so each refusal is written once.
"""

from __future__ import annotations

from dataclasses import dataclass

from ..errors import CaseError
from ..solve.registry import ON_RANKS, Solver, of_case
from ..system import Choice, memory_bytes


@dataclass(frozen=True)
class Plan:
    """What a run of a case on ``ranks`` ranks will be."""

    ranks: int
    path: Choice  # the storage path and the reason for it
    solver: Solver  # the time integrator, or the steady solve (which does not march)
    particles: float  # the particle count, from the layout's size alone
    bytes_here: float  # the memory estimate on this machine (all of its ranks)

    @property
    def steady(self) -> bool:
        return not self.solver.marches


def plan(case, ranks: int = 1, ranks_here: int | None = None) -> Plan:
    """The plan of ``case`` on ``ranks`` ranks (``ranks_here`` of them on this machine, default all); raises
    CaseError for the first thing that cannot be run so."""
    solver = of_case(case)
    if ranks > 1 and not solver.mpi:
        raise CaseError(solver.selected_by, solver.one_process.format(on_ranks=" or ".join(ON_RANKS)))
    N, need, choice = memory_bytes(case, ranks, ranks_here)  # choose_path refuses a path it cannot honour
    return Plan(ranks=ranks, path=choice, solver=solver, particles=N, bytes_here=need)
