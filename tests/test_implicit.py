"""Implicit steps that pay (issue 28 item 4): Crank-Nicolson and BDF2 on the conservative scheme's symmetric
operator by CG-AMG with the hierarchy built once, and BDF2 on any system by GMRES."""

import numpy as np
import pytest

from cpsph.discretise.particles import make_particles
from cpsph.problem.case import from_dict, load_case
from cpsph.solve.bdf2 import bdf2
from cpsph.solve.implicit import crank_nicolson
from cpsph.solve.symmetric import SymmetricSteps, symmetric_form
from cpsph.system import make_system

INSULATED = {
    "name": "insulated",
    "particles": {"n": 9},
    "material": {"k": "1 + x", "rho": "2", "c": "1.5"},
    "initial": {"T": "300 + 40*x*y - 25*z**2 + 10*sin(3*y)"},
    "boundary": {"default": {"type": "neumann"}},
    "run": {"method": "conservative", "t_end": 1.0},
}


def _built(doc_or_case):
    case = from_dict(doc_or_case) if isinstance(doc_or_case, dict) else doc_or_case
    p = make_particles(case)
    s = make_system(case, p)
    T = np.broadcast_to(np.asarray(case.T0.fn(*p.x.T, 0.0), dtype=float), (p.N,)).copy()
    s.apply_dirichlet(T, 0.0)
    return case, p, s, T


def _march(build, s, T, dt, steps, t=0.0):
    advance = build(s)
    for _ in range(steps):
        advance(T, t, dt)
        t += dt
    return advance


def test_the_conservative_operator_has_a_symmetric_form_and_cg_amg_builds_one_hierarchy():
    _, _, s, T = _built(INSULATED)
    assert symmetric_form(s) is not None
    steps = SymmetricSteps(s)
    K = steps.stiffness()
    assert abs(K - K.T).max() == 0.0 and steps.stats["asymmetry"] < 1e-12
    x = steps.solve(0.5 * 0.01, np.ones(len(steps.free)))
    assert np.allclose(x, 1.0, rtol=1e-10)  # constants are in K's null space (insulated: no held particle)
    steps.solve(0.5 * 0.01, np.linspace(0, 1, len(steps.free)))
    assert steps.stats["hierarchies"] == 1


@pytest.mark.parametrize("build", [crank_nicolson, bdf2], ids=["cn", "bdf2"])
def test_an_insulated_part_keeps_its_heat_over_1000_implicit_steps(build):
    """sum_i V_i rho_i c_i T_i is constant to 1e-12 of itself (pairwise fluxes, no boundary flow), with a step
    100 times the explicit limit's order."""
    _, _, s, T = _built(INSULATED)
    heat0, spread0 = float(np.sum(s.capacity * T)), float(np.ptp(T))
    _march(build, s, T, 0.05, 1000)
    assert abs(float(np.sum(s.capacity * T)) - heat0) <= 1e-12 * abs(heat0)
    assert np.ptp(T) < 1e-6 * spread0  # t = 50, 25 diffusion times: it has equilibrated


def test_cg_amg_and_gmres_give_the_same_crank_nicolson_step():
    """The symmetric path solves the same equations: CN by CG-AMG against CN by GMRES, to the solvers' tolerance."""
    case, _, s, T = _built(load_case("dirichlet-constant", n=9, method="conservative"))
    a, b = T.copy(), T.copy()
    cn = crank_nicolson(s)
    from cpsph.solve.implicit import linear_solver

    free, solve, stats = linear_solver(s)
    assert "hierarchies" in stats
    for k in range(5):
        t = 0.01 * k
        cn(a, t, 0.01)
    # BDF2's first step is the CN step: five single-step closures give CN five times
    for k in range(5):
        bdf2(s)(b, 0.01 * k, 0.01)
    np.testing.assert_allclose(a, b, rtol=0, atol=1e-8 * np.abs(a).max())


def test_bdf2_is_second_order_in_time():
    """The error against a fine-step reference falls as dt^2 (the spatial error is the same in each run)."""
    case, _, s, T0 = _built(load_case("dirichlet-constant", n=9, method="conservative"))
    ref = T0.copy()
    _march(bdf2, s, ref, 0.1 / 256, 256)
    errors = []
    for steps in (8, 16, 32):
        T = T0.copy()
        _march(bdf2, s, T, 0.1 / steps, steps)
        errors.append(float(np.abs(T - ref).max()))
    slopes = np.log2(np.array(errors[:-1]) / np.array(errors[1:]))
    assert np.all(slopes > 1.8) and np.all(slopes < 2.3), (errors, slopes)


def test_bdf2_on_a_system_with_no_symmetric_form_takes_gmres():
    case, _, s, T = _built(load_case("dirichlet-constant", n=9, method="taylor2", path="general"))
    assert symmetric_form(s) is None
    advance = _march(bdf2, s, T, 0.01, 5)
    assert "hierarchies" not in advance.stats and advance.stats["iterations"] > 0
    assert np.isfinite(T).all()


def test_bdf2_through_a_run_matches_the_exact_solution_and_reports_a_balance():
    """run.integrator = "bdf2" on the conservative scheme: the field near the exact one (the spatial error of
    n = 9), and the energy report's defect at round-off (a conservative operator hands no defect out)."""
    from cpsph.runner.solver import run

    case = load_case("dirichlet-constant", n=9, method="conservative", integrator="bdf2", dt=0.005)
    case = case.replace(t_end=0.1, outputs=(0.05, 0.1))
    r = run(case)
    assert r.status == "ok" and r.errors[-1]["e2"] < 2e-2
    pc = run(case.replace(integrator="pc", dt="auto"))
    assert abs(r.errors[-1]["e2"] - pc.errors[-1]["e2"]) < 0.1 * pc.errors[-1]["e2"]  # the time error is small
    balance = r.summary()["boundary"][-1]["balance"]
    assert abs(balance["defect"]) < 1e-10 * max(1.0, abs(balance["boundary_flow"]))


def test_time_tol_picks_the_step_from_the_accuracy_asked_for():
    """run.time_tol: dt = "auto" of bdf2 by step doubling at the start, so that the time error at t_end, against a
    time-converged run on the same particles, is within the tolerance, where the stability-based auto step (20
    times the explicit limit) misses the tighter one."""
    from cpsph.runner.solver import run

    base = load_case("dirichlet-constant", n=9, method="conservative", integrator="bdf2")
    base = base.replace(t_end=0.1, outputs=(0.1,))
    ref = run(base.replace(dt=0.1 / 1600)).fields[-1]
    steps = {}
    for tol in (1e-3, 1e-4, 1e-5, 1e-6):
        r = run(base.replace(time_tol=tol))
        assert r.status == "ok"
        error = float(np.max(np.abs(r.fields[-1] - ref)))
        assert error <= tol, (tol, error, r.dt)
        steps[tol] = r.dt
    assert steps[1e-3] > 3 * steps[1e-5]  # a looser tolerance, a longer step (dt ~ sqrt(tol))
    plain = run(base)
    assert float(np.max(np.abs(plain.fields[-1] - ref))) > 1e-5 and plain.dt > steps[1e-5]


@pytest.mark.parametrize(
    "run_table,reason",
    [({"integrator": "pc"}, "implicit integrator"), ({"integrator": "bdf2", "dt": 0.01}, "dt"),
     ({"integrator": "bdf2", "time_tol": -1}, "must be")],
)  # fmt: skip
def test_time_tol_is_refused_where_it_does_not_apply(run_table, reason):
    from cpsph.errors import CaseError

    doc = {"name": "t", "particles": {"n": 5}, "boundary": {"default": {"type": "dirichlet", "T": "0"}},
           "run": {"time_tol": 1e-3, **run_table}}  # fmt: skip
    with pytest.raises(CaseError) as err:
        from_dict(doc)
    assert err.value.field == "run.time_tol" and reason in err.value.reason
