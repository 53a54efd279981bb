"""One plan before any work: what a run of a case on some ranks will be, decided before any particle exists.

:func:`plan` reads the case and the rank count only. It returns the storage path (and why), the time
integrator's record (:mod:`cpsph.timesteppers`; none for a steady solve), the particle count and the
memory estimate (:func:`cpsph.system.memory_bytes`), and it raises the first refusal as a
:class:`cpsph.errors.CaseError`: a path that cannot be honoured, an integrator or a steady solve that runs
in one process under MPI. The set-up, the memory guard, ``cpsph bench`` and the CLI read the plan instead
of deciding these things themselves, so each refusal is written once.
"""

from __future__ import annotations

from dataclasses import dataclass

from ..errors import CaseError
from ..system import Choice, memory_bytes
from ..solve.registry import ON_RANKS, Stepper, stepper


@dataclass(frozen=True)
class Plan:
    """What a run of a case on ``ranks`` ranks will be."""

    ranks: int
    path: Choice  # the storage path and the reason for it
    stepper: Stepper | None  # the time integrator; None: the steady solve replaces the march
    particles: float  # the particle count, from the layout's size alone
    bytes_here: float  # the memory estimate on this machine (all of its ranks)

    @property
    def steady(self) -> bool:
        return self.stepper is None


def plan(case, ranks: int = 1, ranks_here: int | None = None) -> Plan:
    """The plan of ``case`` on ``ranks`` ranks (``ranks_here`` of them on this machine, default all); raises
    CaseError for the first thing that cannot be run so."""
    if ranks > 1 and case.steady:
        raise CaseError("run.steady", "the steady solve runs in one process; run it without mpiexec")
    step = None if case.steady else stepper(case.integrator)
    if step is not None and ranks > 1 and not step.mpi:
        raise CaseError("run.integrator", f"{step.name} runs in one process; under MPI use {' or '.join(ON_RANKS)}")
    N, need, choice = memory_bytes(case, ranks, ranks_here)  # choose_path refuses a path it cannot honour
    return Plan(ranks=ranks, path=choice, stepper=step, particles=N, bytes_here=need)
