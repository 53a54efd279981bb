"""The plan (cpsph.runner.plan): path, integrator, memory and every particle-free refusal, decided once."""

import pytest

import cpsph
from cpsph.errors import CaseError
from cpsph.runner.plan import plan
from cpsph.solve.registry import NAMES, SOLVERS
from cpsph.system import memory_bytes


def test_plan_of_a_lattice_case():
    case = cpsph.load_case("dirichlet-constant", n=21)
    p = plan(case)
    assert p.path.path == "stencil" and p.solver.name == "pc" and not p.steady
    assert p.particles == 21**3
    assert (p.particles, p.bytes_here, p.path) == memory_bytes(case)


def test_mpi_takes_the_general_path_and_refuses_one_process_integrators():
    case = cpsph.load_case("dirichlet-constant", n=21)
    assert plan(case, ranks=2).path.path == "general"
    for name in NAMES:
        record = SOLVERS[name]
        c = cpsph.load_case("dirichlet-constant", n=21, integrator=name)
        if record.mpi:
            assert plan(c, ranks=3).solver is record
        else:
            with pytest.raises(CaseError) as info:
                plan(c, ranks=2)
            assert info.value.field == "run.integrator" and "one process" in info.value.reason


def test_a_steady_solve_under_mpi_is_refused_before_any_particle():
    case = cpsph.load_case("steady-block", n=9)
    assert plan(case).steady and plan(case).solver is SOLVERS["steady"]
    with pytest.raises(CaseError) as info:
        plan(case, ranks=2)
    assert info.value.field == "run.steady"


def test_case_validation_reads_the_integrator_registry():
    from cpsph.problem.case import INTEGRATORS

    assert INTEGRATORS == NAMES
    with pytest.raises(CaseError) as info:
        cpsph.load_case("dirichlet-constant", n=9, integrator="euler")
    assert info.value.field == "run.integrator"
