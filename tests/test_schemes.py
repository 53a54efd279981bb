"""The scheme registry (cpsph.schemes) against what the schemes do: every entry is tested by its name alone.

Parametrised over ``SCHEMES``, so that a new entry is checked as soon as it is registered: its explicit-step
constant is measured, the case loader accepts its name, both storage paths build it and agree, and the
blend is offered exactly where the registry says.
"""

import numpy as np
import pytest

import cpsph
from cpsph import CaseError
from cpsph.discretise.particles import make_particles
from cpsph.schemes import DEFAULT, METHODS, ONE_PASS, SCHEMES, scheme
from cpsph.system import choose_path, make_system
from cpsph.system.general import build_system
from cpsph.system.stencil import build_stencil_system
from cpsph.tools.spectrum import operator

NAMES = list(SCHEMES)
# the conservative scheme's set-up (a sparse least-norm solve over the pairs) takes 30 s at n = 13 and minutes
# at n = 15-21 on a loaded 2-core machine: its runs at those sizes are under `slow` (make test-all); its own
# tests (tests/test_conservative.py) check it at n <= 13 by default
HEAVY = {name for name, s in SCHEMES.items() if s.weights == "conservative"}
NAMES_AT_SIZE = [pytest.param(name, marks=pytest.mark.slow) if name in HEAVY else name for name in NAMES]


def power_radius(system, iterations=60, seed=0):
    """max |lambda| of the operator on the free particles by power iteration (a lower bound).

    On dirichlet-constant 40 iterations come within 2.6% of the dense eigen-solve for every scheme (n = 15 and
    21), 200 converge; ARPACK (which="LM") took minutes there: the largest eigenvalue is triple (the cube's
    symmetry)."""
    free, matvec = operator(system)
    v = np.random.default_rng(seed).standard_normal(len(free))
    estimates = []
    for _ in range(iterations):
        v /= np.linalg.norm(v)
        v = matvec(v)
        estimates.append(np.linalg.norm(v))
    return max(estimates[-10:])


def test_registry_is_consistent():
    assert METHODS == tuple(SCHEMES) and DEFAULT in SCHEMES
    assert ONE_PASS == tuple(name for name in SCHEMES if scheme(name).passes == 1)
    for name, s in SCHEMES.items():
        assert s.name == name and s.passes in (1, 2) and s.explicit_constant > 0
        assert s.weights in ("kernel", "corrected", "moment", "conservative")
        assert (s.degree > 0) == (s.weights == "moment")
    with pytest.raises(KeyError):
        scheme("no-such-scheme")


@pytest.mark.parametrize("n", [15, 21])
@pytest.mark.parametrize("name", NAMES_AT_SIZE)
def test_explicit_constant_is_the_measured_spectral_radius(name, n):
    """rho(M) d0^2 / kappa on dirichlet-constant (kappa = k / (rho c) = 0.1) within 15% of ``explicit_constant``."""
    case = cpsph.load_case("dirichlet-constant", n=n, method=name)
    particles = make_particles(case)
    system = make_system(case, particles)
    kappa = 0.1
    assert np.allclose(system.kc, kappa)
    C = power_radius(system) * particles.d0**2 / kappa
    expected = scheme(name).explicit_constant
    assert abs(C - expected) <= 0.15 * expected, (name, n, C, expected)


@pytest.mark.parametrize("name", NAMES_AT_SIZE)
def test_order_on_the_neumann_cube(name):
    """The registry's order from both sides on neumann-cube (zero flux: mirrors, every scheme's full closure) at
    n = 11, 16, 21 (measured: cpsph and fo-ssph 1.98, sph 0.88, taylor2 2.04, taylor4 3.96)."""
    d0, e2 = [], []
    for n in (11, 16, 21):
        r = cpsph.run(cpsph.load_case("neumann-cube", n=n, method=name, t_end=0.1, outputs=(0.1,)))
        assert r.status == "ok"
        d0.append(r.d0)
        e2.append(r.errors[-1]["e2"])
    slope = np.polyfit(np.log(d0), np.log(e2), 1)[0]
    assert abs(slope - scheme(name).order) <= 0.15, (name, slope, e2)


@pytest.mark.parametrize("name", NAMES)
def test_every_name_is_accepted_by_the_case_loader(name):
    case = cpsph.load_case("dirichlet-constant", n=9, method=name)
    assert case.method == name


def test_an_unknown_name_is_refused_naming_run_method():
    with pytest.raises(CaseError) as err:
        cpsph.load_case("dirichlet-constant", n=9, method="no-such-scheme")
    assert err.value.field == "run.method" and "run.method" in str(err.value)


def _rel(a, b):
    return np.max(np.abs(a - b)) / np.max(np.abs(a))


@pytest.mark.parametrize("name", NAMES)
@pytest.mark.parametrize("case_name", ["dirichlet-variable", "neumann-cube"])
def test_both_storage_paths_build_and_agree(name, case_name):
    """13^3 (the smallest lattice with every stencil class): variable k with Dirichlet faces (convection) and
    zero-flux faces (mirrors); the rhs, and the homogeneous operator, agree to round-off."""
    case = cpsph.load_case(case_name, n=13, method=name)
    particles = make_particles(case)
    assert particles.lattice_shape == (13, 13, 13)
    if scheme(name).weights == "conservative":  # the general path only: the stencil path is refused in one line
        with pytest.raises(CaseError) as err:
            make_system(case.replace(path="stencil"), particles)
        assert err.value.field == "run.path"
        assert choose_path(case, particles.lattice_shape).path == "general"  # built in tests/test_conservative.py
        return
    general, stencil = build_system(case, particles), build_stencil_system(case, particles)
    assert make_system(case.replace(path="stencil"), particles).method == name
    x = particles.x
    rng = np.random.default_rng(2)
    np.testing.assert_array_equal(general.free, stencil.free)
    for T in (case.T0.fn(x[:, 0], x[:, 1], x[:, 2]), rng.standard_normal(len(x))):
        for t in (0.0, 0.37):
            a, b = general.rhs(T, t, np.empty(len(x))), stencil.rhs(T, t, np.empty(len(x)))
            assert np.max(np.abs(a)) > 0 and _rel(a, b) < 1e-12, (name, t, _rel(a, b))
    v = rng.standard_normal(len(x))
    a, b = general.homogeneous(v, np.empty(len(x))), stencil.homogeneous(v, np.empty(len(x)))
    assert _rel(a, b) < 1e-12


@pytest.mark.parametrize("name", NAMES)
def test_blend_is_accepted_exactly_where_the_registry_says(name):
    if scheme(name).blend:
        case = cpsph.load_case("dirichlet-constant", n=9, method=name, sigma=0.03)
        assert case.sigma == 0.03
        system = make_system(case, make_particles(case))
        assert system.sigma == 0.03 and system.compact is not None
    else:
        with pytest.raises(CaseError) as err:
            cpsph.load_case("dirichlet-constant", n=9, method=name, sigma=0.03)
        assert err.value.field == "run.sigma"
    assert cpsph.load_case("dirichlet-constant", n=9, method=name, sigma=0.0).sigma == 0.0
