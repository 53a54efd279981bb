"""Where the methods fail, and the stabilising blend (docs/method.md section 5; issue 6)."""

import numpy as np
import pytest

import cpsph
from cpsph.tools import spectrum

SIGMA = 0.03  # the recommended blend (README)
CASES = ["dirichlet-constant", "dirichlet-variable", "neumann-cube", "cylinder-mixed", "fgm"]


def analyse(name, n, **kw):
    return spectrum.analyse(cpsph.load_case(name, n=n, path="general", **kw))


# fo-ssph is cpsph without upwinding: on a constant k (no convection term) the two operators are the same, so
# by default fo-ssph is checked where k varies; the neumann cube's 1331 free particles make its dense solve
# the costliest (40 s each on a loaded 2-core machine): its blend is checked by the long run below
N11_SLOW = {("neumann-cube", "cpsph"), ("neumann-cube", "fo-ssph"), ("dirichlet-constant", "fo-ssph"),
            ("cylinder-mixed", "fo-ssph"), ("fgm", "fo-ssph")}  # fmt: skip


@pytest.mark.parametrize(
    "name, method",
    [
        pytest.param(c, m, marks=pytest.mark.slow) if (c, m) in N11_SLOW else (c, m)
        for c in CASES
        for m in ("fo-ssph", "cpsph")
    ],
)
def test_blend_leaves_no_growing_mode_n11(name, method):
    s = analyse(name, 11, method=method, sigma=SIGMA)
    # with zero-flux faces only, the constant is an eigenvector at 0
    assert s["max_real"] <= 1e-8 * s["spectral_radius"], s["rightmost"][:3]


# n = 15: dense eigen-solves of 2197 to 3375 free particles, 40-90 s each on a loaded 2-core machine: the
# refinement check of the n = 11 ones, under `slow` (make test-all)
@pytest.mark.slow
@pytest.mark.parametrize(
    "name, method", [(c, "cpsph") for c in CASES] + [("dirichlet-variable", "fo-ssph"), ("fgm", "fo-ssph")]
)
def test_blend_leaves_no_growing_mode_n15(name, method):
    s = analyse(name, 15, method=method, sigma=SIGMA)
    assert s["max_real"] <= 1e-8 * s["spectral_radius"], s["rightmost"][:3]


@pytest.mark.parametrize("name", ["dirichlet-constant", "neumann-cube", "cylinder-mixed"])
def test_two_pass_alone_has_a_growing_mode(name):
    # the finding: +0.0078 (Dirichlet), +0.0107 (Neumann), +0.0097 (rings) in units of (k/c)/d0^2 at n = 11
    s = analyse(name, 11, method="fo-ssph")
    assert 0.005 < s["scaled_max_real"] < 0.02
    assert 0.6 < s["scaled_spectral_radius"] < 0.9  # explicit limit about 2.5-2.9 d0^2/(k/c), 25x the paper's rule


def test_central_convection_grows_upwind_does_not():
    central, upwind = analyse("fgm", 11, method="fo-ssph"), analyse("fgm", 11, method="cpsph")
    assert central["max_real"] > 0.02 * central["scale"]
    assert upwind["max_real"] < 0


def test_arpack_agrees_with_dense(monkeypatch):
    case = cpsph.load_case("dirichlet-constant", n=7, method="fo-ssph", path="general")
    dense = spectrum.analyse(case, k=4)
    monkeypatch.setattr(spectrum, "DENSE_MAX", 0)
    sparse = spectrum.analyse(case, k=4)
    assert sparse["solver"] == "arpack" and dense["solver"] == "dense"
    np.testing.assert_allclose(sparse["max_real"], dense["max_real"], rtol=1e-6)
    np.testing.assert_allclose(sparse["spectral_radius"], dense["spectral_radius"], rtol=1e-4)


def test_dense_matrix_is_the_operator():
    case = cpsph.load_case("fgm", n=7, path="general")
    from cpsph.discretise.particles import make_particles
    from cpsph.system import make_system

    system = make_system(case, make_particles(case))
    A = spectrum.dense_matrix(system)
    free, matvec = spectrum.operator(system)
    v = np.random.default_rng(0).standard_normal(len(free))
    np.testing.assert_allclose(A @ v, matvec(v), rtol=1e-12, atol=1e-9)


def test_long_run_grows_without_blend_and_is_bounded_with_it():
    kw = dict(n=11, dt="auto", t_end=10.0, outputs=(5.0, 10.0))
    plain = cpsph.run(cpsph.load_case("dirichlet-constant", **kw))
    blended = cpsph.run(cpsph.load_case("dirichlet-constant", sigma=SIGMA, **kw))
    e_plain = [e["e2"] for e in plain.errors]
    e_blend = [e["e2"] for e in blended.errors]
    assert e_plain[1] > 10 * e_plain[0] and e_plain[1] > 1.0  # measured 0.34 -> 24: the growing mode
    assert e_blend[1] < 0.06 and e_blend[1] < 1.1 * e_blend[0]  # measured 0.042 and 0.042


def test_neumann_long_run_with_blend_settles_on_the_mean():
    r = cpsph.run(cpsph.load_case("neumann-cube", n=11, dt="auto", t_end=20.0, outputs=(20.0,), sigma=SIGMA))
    assert r.errors[-1]["e2"] < 1e-8  # the exact solution tends to T = 1; measured 2e-16


def test_blend_makes_central_convection_stable_and_accurate_on_fgm():
    central = cpsph.run(cpsph.load_case("fgm", n=15, method="fo-ssph", sigma=SIGMA))
    upwind = cpsph.run(cpsph.load_case("fgm", n=15, method="cpsph"))
    assert central.status == "ok"
    assert central.errors[-1]["e2"] < upwind.errors[-1]["e2"] / 5  # second order beats first-order upwinding


# the steps the time order is fitted on, and what it measured there (the stated order is 2; checked from both
# sides, |slope - 2| <= 0.15). Crank-Nicolson is in its asymptotic range past the explicit limit already. RKC is
# not: at dt = 1 and 0.5 the slowest mode (decay rate 3) has |lambda dt| = 3 and 1.5, far from where its damped
# stability polynomial is e^z to second order, and its stage count follows dt (5, 4, 4, 3 stages at dt = 1, 0.5,
# 0.25, 0.125; cpsph.solve.explicit.rkc_stages): the slope over dt = 1, 0.5, 0.25 is 3.6 (pairwise 3.84, 3.37, then
# 2.11). With 3 stages from dt = 0.125 down the pairwise slopes fall towards 2 (2.18, 2.09, 2.07 down to
# dt = 1/64): fitted there.
ORDER_STEPS = {
    "cn": (1.0, 0.5, 0.25),  # measured 1.92
    "rkc": (0.0625, 0.03125, 0.015625),  # measured 2.08 (32 + 64 + 128 steps of 1331 particles)
}


@pytest.mark.parametrize("integrator", ["rkc", "cn"])
def test_integrators_past_the_explicit_limit_reach_the_pc_answer(integrator):
    # their stated time error is second order: against a time-exact pc run, halving dt quarters it
    base = cpsph.load_case("neumann-cube", n=11, t_end=2.0, outputs=(2.0,))
    s = spectrum.analyse(base.replace(path="general"))
    reference = cpsph.run(base.replace(dt=0.002)).fields[-1]  # pc, time error about 1e-7 (against dt = 0.001)
    steps = [1.0, 0.5, 0.25]
    assert steps[0] > 3 * s["dt_stable"]  # past the explicit limit (0.25)
    errors = {}
    for dt in sorted({*steps, *ORDER_STEPS[integrator]}, reverse=True):
        other = cpsph.run(base.replace(dt=dt, integrator=integrator))
        assert other.status == "ok" and other.steps == round(2.0 / dt)
        errors[dt] = np.linalg.norm(other.fields[-1] - reference) / np.linalg.norm(reference)
    fit = ORDER_STEPS[integrator]
    order = np.polyfit(np.log(fit), np.log([errors[dt] for dt in fit]), 1)[0]
    assert abs(order - 2.0) <= 0.15, (order, errors)
    assert errors[0.25] < 3e-3  # measured at dt = 0.25: rkc 1.3e-3, cn 7.8e-4


def test_pc_beyond_its_limit_blows_up():
    base = cpsph.load_case("dirichlet-constant", n=11, t_end=20.0, outputs=(20.0,))
    s = spectrum.analyse(base.replace(path="general"))
    assert cpsph.run(base.replace(dt=0.97 * s["dt_stable"], sigma=0.0)).status == "ok"
    assert cpsph.run(base.replace(dt=1.1 * s["dt_stable"])).status == "unstable"


def test_stable_dt_of_pc_on_the_real_axis():
    assert spectrum.stable_dt(np.array([-1.0, -4.0])) == pytest.approx(0.5, rel=1e-9)
