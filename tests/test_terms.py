"""The operator as a sum of terms (cpsph.system.terms): the right-hand side, the homogeneous operator, Newton's
Jacobian and the assembled matrix are sums over one immutable tuple of terms, on both storage paths."""

import dataclasses

import numpy as np
import pytest

from cpsph.discretise.particles import make_particles
from cpsph.problem.case import from_dict
from cpsph.system import make_system
from cpsph.system.general import operator_matrix
from cpsph.system.stencil.system import StencilPasses
from cpsph.system.terms import FluxMap, LinearNormalGradient, PairSum, Source, TwoPass

FACES = {
    "xmin": {"type": "dirichlet", "T": "300 + y"},
    "xmax": {"type": "radiation", "emissivity": "0.8", "T_amb": "400"},
    "ymin": {"type": "convection", "h": "5 + z", "T_inf": "350"},
    "ymax": {"type": "flux", "q": "20*x"},
}


def _system(method="cpsph", path="general", k="1 + 0.5*x", sigma=0.0, source="10*x*y", faces=FACES, n=9):
    doc = {
        "name": "terms",
        "particles": {"n": n},
        "material": {"k": k, "rho": "2", "c": "1.5"},
        "initial": {"T": "320 + 10*x*z"},
        "boundary": {**faces, "default": {"type": "neumann"}},
        "source": {"f": source},
        "run": {"method": method, "path": path, "sigma": sigma, "t_end": 0.01},
    }
    case = from_dict(doc)
    p = make_particles(case)
    return case, p, make_system(case, p)


def _field(p):
    x, y, z = p.x.T
    return 320.0 + 30 * x * y - 12 * z**2 + 5 * np.sin(3 * x)


KINDS = [
    ("cpsph", "general", 0.0, [TwoPass, Source]),
    ("cpsph", "general", 0.2, [TwoPass, Source]),  # the blend's PairSum and FluxMap inside TwoPass
    ("taylor2", "general", 0.0, [PairSum, FluxMap, Source]),
    ("sph", "general", 0.0, [PairSum, FluxMap, Source]),
    ("fo-ssph", "general", 0.0, [TwoPass, Source]),
]


@pytest.mark.parametrize("method,path,sigma,kinds", KINDS, ids=[f"{m}-{s}" for m, _, s, _ in KINDS])
def test_the_system_is_a_tuple_of_terms_and_rhs_is_their_sum(method, path, sigma, kinds):
    """The terms are those the scheme has, frozen; rhs is their sum term by term (each applied on its own)."""
    _, p, system = _system(method, path, sigma=sigma)
    assert isinstance(system.terms, tuple) and [type(t) for t in system.terms] == kinds
    if sigma:  # the blend's compact Laplacian and its flux map, weighed inside the two-pass term's kc
        assert [type(t) for t in system.terms[0].blend_terms] == [PairSum, FluxMap]
    with pytest.raises(dataclasses.FrozenInstanceError):
        system.terms[0].n = 3
    T = _field(p)
    out = system.rhs(T, 0.3, np.zeros(system.N))
    total = np.zeros(system.N)
    for term in system.terms:
        term.apply(T, 0.3, total)
    total[~system.free] = 0.0
    np.testing.assert_allclose(out, total, rtol=1e-12, atol=1e-12 * np.abs(out).max())


@pytest.mark.parametrize("method,sigma", [("cpsph", 0.0), ("cpsph", 0.2), ("taylor2", 0.0), ("fo-ssph", 0.0)])
def test_the_matrix_is_the_sum_of_the_terms_matrices_and_equals_the_homogeneous_operator(method, sigma):
    """operator_matrix (the sum of the terms' matrices) applied to v equals homogeneous(v), linearised about a
    field of the caller's, on the free rows."""
    _, p, system = _system(method, sigma=sigma)
    about = _field(p)[system.flux.rows]
    M = operator_matrix(system, about)
    v = np.random.default_rng(2).standard_normal(system.N)
    v[~system.free] = 0.0
    out = system.homogeneous(v, np.zeros(system.N), about=about)
    Mv = M @ v
    Mv[~system.free] = 0.0
    np.testing.assert_allclose(Mv, out, rtol=1e-10, atol=1e-10 * np.abs(out).max())


@pytest.mark.parametrize("method", ["cpsph", "taylor2"])
def test_the_linearised_terms_are_the_jacobian_of_rhs(method):
    """(F(T + e v) - F(T - e v)) / 2e = J(T) v to the central difference's e^2, with radiation (T^4) on a face:
    the linear terms about T are Newton's Jacobian. The source drops out; the closure becomes the linear one."""
    _, p, system = _system(method)
    T = _field(p)
    about = T[system.flux.rows]
    lin = system.linear_terms(about)
    assert not any(isinstance(t, Source) for t in lin)
    closures = [t.closure for t in lin if getattr(t, "closure", None) is not None]
    assert closures and all(isinstance(c, LinearNormalGradient) for c in closures)
    v = np.random.default_rng(3).standard_normal(system.N)
    v[~system.free] = 0.0
    eps = 1e-3
    hi = system.rhs(T + eps * v, 0.0, np.zeros(system.N))
    lo = system.rhs(T - eps * v, 0.0, np.zeros(system.N))
    Jv = system.homogeneous(v, np.zeros(system.N), about=about)
    np.testing.assert_allclose((hi - lo) / (2 * eps), Jv, rtol=1e-6, atol=1e-7 * np.abs(Jv).max())


def test_rhs_is_affine_in_T_without_radiation_and_its_slope_is_the_homogeneous_operator():
    """With no radiating face F(T) - F(0) = M T exactly (to round-off) for the full-field closures."""
    faces = {k: v for k, v in FACES.items() if v["type"] != "radiation"}
    _, p, system = _system("cpsph", faces=faces)
    T = _field(p)
    T[~system.free] = 0.0  # the Dirichlet rows are data: hold them at zero in both
    F = system.rhs(T, 0.0, np.zeros(system.N))
    F0 = system.rhs(np.zeros(system.N), 0.0, np.zeros(system.N))
    MT = system.homogeneous(T, np.zeros(system.N))
    np.testing.assert_allclose(F - F0, MT, rtol=1e-10, atol=1e-10 * np.abs(MT).max())


@pytest.mark.parametrize("method", ["cpsph", "taylor2"])
def test_both_paths_give_the_same_terms_and_the_same_sum(method):
    """On an unperturbed box lattice the class-stencil path's terms (its passes, the one-pass flux map, the
    source) sum to the general path's operator, and their linearisations too."""
    faces = {k: v for k, v in FACES.items() if k != "xmin"}  # whole faces only (a split Dirichlet face is general)
    faces["xmin"] = {"type": "dirichlet", "T": "300"}
    _, p, general = _system(method, "general", k="2", source="10*x", faces=faces, n=13)
    _, _, stencil = _system(method, "stencil", k="2", source="10*x", faces=faces, n=13)
    assert stencil.path == "stencil" and isinstance(stencil.terms[0], StencilPasses)
    roles = {TwoPass: "interior", PairSum: "interior", StencilPasses: "interior", FluxMap: "flux", Source: "source"}
    assert [roles[type(t)] for t in general.terms] == [roles[type(t)] for t in stencil.terms]
    T = _field(p)
    a, b = general.rhs(T, 0.0, np.zeros(p.N)), stencil.rhs(T, 0.0, np.zeros(p.N))
    np.testing.assert_allclose(a, b, rtol=1e-9, atol=1e-9 * np.abs(a).max())
    v = np.random.default_rng(4).standard_normal(p.N)
    about = T[general.flux.rows]
    a = general.homogeneous(v, np.zeros(p.N), about=about)
    b = stencil.homogeneous(v, np.zeros(p.N), about=about)
    np.testing.assert_allclose(a, b, rtol=1e-9, atol=1e-9 * np.abs(a).max())
