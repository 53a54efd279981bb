"""The solve layer (cpsph.solve): one registry of solver records, and the Krylov operator the implicit step
and the steady solve share, checked against the assembled matrix."""

import numpy as np
import pytest

import cpsph
from cpsph.discretise.particles import make_particles
from cpsph.solve.implicit import crank_nicolson
from cpsph.solve.krylov import FreeOperator, gmres, preconditioner
from cpsph.solve.registry import NAMES, ON_RANKS, SOLVERS, of_case
from cpsph.solve.spectrum import choose_dt
from cpsph.system import make_system
from cpsph.system.general import operator_matrix


@pytest.fixture(scope="module")
def block():
    """steady-block at n = 7 on the general path: Dirichlet, convection (a flux face) and zero-flux faces."""
    case = cpsph.load_case("steady-block", n=7, path="general")
    particles = make_particles(case)
    system = make_system(case, particles)
    free = np.flatnonzero(system.free[: system.n_rows])
    about = system.flux.ambient()
    M = operator_matrix(system, about).tocsr()[free][:, free].toarray()
    return case, particles, system, free, about, M


def test_every_record_says_what_it_is_and_builds():
    assert NAMES == ("pc", "rkc", "cn", "bdf2") and ON_RANKS == ("pc", "rkc")
    assert set(SOLVERS) == {*NAMES, "steady"}
    for record in SOLVERS.values():
        module, name = record.builder.split(":")
        assert callable(getattr(__import__(f"cpsph.solve.{module}", fromlist=[name]), name))
        assert (record.order is not None) == record.marches == (record.auto_factor is not None)
        assert record.mpi == (record.one_process == "")
    steady = SOLVERS["steady"]
    assert not steady.marches and steady.selected_by == "run.steady" and not steady.wants_radius("auto")
    assert (
        SOLVERS["rkc"].wants_radius(0.1) and not SOLVERS["pc"].wants_radius(0.1) and SOLVERS["pc"].wants_radius("auto")
    )
    assert of_case(cpsph.load_case("steady-block", n=5)) is steady
    assert of_case(cpsph.load_case("dirichlet-constant", n=5, integrator="cn")) is SOLVERS["cn"]


def test_choose_dt_reads_the_record():
    """dt = "auto" is safety * auto_factor * 2 / rho; a solve that does not march takes t_end."""
    case = cpsph.load_case("dirichlet-constant", n=5, dt="auto", t_end=10.0)
    for name in NAMES:
        c = case.replace(integrator=name)
        assert choose_dt(c, 8.0) == c.safety * SOLVERS[name].auto_factor * 2.0 / 8.0
    steady = cpsph.load_case("steady-block", n=5)
    assert choose_dt(steady, None) == steady.t_end


def test_the_free_operator_is_the_matrix_on_the_free_rows(block):
    _, _, system, free, about, M = block
    v = np.random.default_rng(1).standard_normal(len(free))
    op = FreeOperator(system, free)
    Mv = M @ v
    np.testing.assert_allclose(op.linear(about=about) @ v, Mv, rtol=0, atol=1e-12 * np.abs(Mv).max())
    shifted = op.linear(about=about, a=0.25) @ v
    np.testing.assert_allclose(shifted, v - 0.25 * Mv, rtol=0, atol=1e-12 * np.abs(Mv).max())


def test_gmres_with_the_shared_preconditioner_solves_the_steady_system(block):
    """The Newton (here linear) system M_ff x = b to rtol, fewer iterations with the preconditioner; the
    count and the status are GMRES's."""
    case, particles, system, free, about, M = block
    b = np.ones(len(free))
    A = FreeOperator(system, free).linear(about=about)
    apply, name = preconditioner(case, system, particles, free, about)
    assert name == "gmres+separable"  # a box lattice, every face wholly Dirichlet or not
    x, status, its = gmres(A, b, rtol=1e-10, restart=60, maxiter=40, precondition=apply)
    assert status == 0 and np.linalg.norm(M @ x - b) <= 1e-9 * np.linalg.norm(b)
    np.testing.assert_allclose(x, np.linalg.solve(M, b), rtol=1e-8)
    _, plain_status, plain_its = gmres(A, b, rtol=1e-10, restart=60, maxiter=40)
    assert 0 < its < plain_its or plain_status != 0
    _, short, _ = gmres(A, b, rtol=1e-10, restart=2, maxiter=1)
    assert short != 0


def test_a_crank_nicolson_step_is_the_trapezoidal_rule(block):
    """F affine (no radiation): T^{n+1}_f = (I - dt/2 M)^{-1} [(I + dt/2 M) T^n_f + dt (F(T^n) - M T^n)_f],
    by a dense solve, to GMRES's tolerance."""
    _, _, system, free, _, M = block
    T = np.zeros(system.N)
    system.apply_dirichlet(T, 0.0)
    T[free] = np.linspace(0.0, 1.0, len(free))
    F = np.zeros(system.N)
    system.rhs(T, 0.0, F)
    dt = 0.05
    I = np.eye(len(free))
    b = F[free] - M @ T[free]  # the affine part on the free rows (Dirichlet values constant in time)
    expected = np.linalg.solve(I - 0.5 * dt * M, (I + 0.5 * dt * M) @ T[free] + dt * b)
    step = crank_nicolson(system)
    step(T, 0.0, dt)
    np.testing.assert_allclose(T[free], expected, rtol=0, atol=1e-8 * np.abs(expected).max())
    assert step.stats["iterations"] > 0
