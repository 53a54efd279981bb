"""Runs against exact and reference solutions: exactness, convergence, stability, the result object."""

import tomllib

import numpy as np
import pytest

import cpsph
from cpsph.problem.case import from_dict
from cpsph.schemes import scheme

WINDOW = 0.15  # every observed order is checked from both sides: |slope - expected| <= WINDOW


def order(results):
    h = [r.d0 for r in results]
    e = [r.errors[-1]["e2"] for r in results]
    return np.polyfit(np.log(h), np.log(e), 1)[0]


def run(name, n, **kw):
    return cpsph.run(cpsph.load_case(name, n=n, **kw))


LINEAR = """
name = "linear-in-space"
[domain]
shape = "box"
lower = [0.0, 0.0, 0.0]
upper = [1.0, 0.5, 0.75]
[particles]
n = 9
[material]
rho = "1.5"
c = "2 + sin(z)"
k = "1 + x + 0.5*y*z"
[source]
f = "1.5*(2 + sin(z))*3 - 0.5*z*2 + 0.5*y"
[initial]
T = "1 + 2*y - z"
[boundary.default]
type = "dirichlet"
T = "1 + 2*y - z + 3*t"
[boundary.xmin]
type = "neumann"
[boundary.xmax]
type = "neumann"
[exact]
T = "1 + 2*y - z + 3*t"
[run]
dt = "auto"
t_end = 0.05
"""


@pytest.mark.parametrize("method", ["fo-ssph", "cpsph"])
def test_linear_solution_is_reproduced_to_round_off(method):
    # div(k grad T) = k_y*2 - k_z = 0.5 z * 2 - 0.5 y; rho c T_t = 1.5 (2 + sin z) 3: f makes T exact.
    case = from_dict(tomllib.loads(LINEAR)).replace(method=method)
    result = cpsph.run(case)
    assert result.status == "ok"
    assert result.errors[-1]["max_abs_error"] < 1e-11


def test_dirichlet_constant_second_order():
    results = [
        run("dirichlet-constant", n, t_end=0.1, outputs=(0.1,), dt=0.25 * (1 / (n - 1)) ** 2 / 0.1)
        for n in (21, 26, 31)
    ]
    slope = order(results)
    assert abs(slope - scheme("cpsph").order) <= WINDOW, slope  # measured 1.93 (pairwise 1.90, 1.96)
    assert results[0].errors[-1]["e2"] < 3e-3  # measured 2.55e-3 at n = 21


def test_neumann_cube_second_order():
    results = [run("neumann-cube", n, t_end=0.1, outputs=(0.1,)) for n in (16, 21, 26)]
    slope = order(results)
    assert abs(slope - scheme("cpsph").order) <= WINDOW, slope  # measured 2.00 (pairwise 2.02, 1.97)


def test_variable_coefficients_mixed_faces_second_order():
    # the README's schema example with a manufactured solution: variable c and k, two zero-flux faces
    import sympy as sp

    x, y, z, t = sp.symbols("x y z t", real=True)
    c, k = 2 + sp.sin(z), 1 + x / 2 + y * z / 4
    T = sp.exp(-t) * (1 + sp.cos(sp.pi * x) * (y**2 + z))
    f = c * sp.diff(T, t) - sum(sp.diff(k * sp.diff(T, v), v) for v in (x, y, z))
    doc = tomllib.loads(LINEAR.replace("linear-in-space", "mms"))
    doc["material"] = {"rho": "1", "c": str(c), "k": str(k)}
    doc["source"] = {"f": str(f)}
    doc["initial"] = {"T": str(T.subs(t, 0))}
    doc["boundary"]["default"]["T"] = doc["exact"]["T"] = str(T)
    doc["run"]["t_end"] = 0.1
    base = from_dict(doc)
    results = [cpsph.run(base.replace(n=n)) for n in (17, 25, 33)]
    assert all(r.status == "ok" for r in results)
    # measured 1.86 (pairwise 1.83, 1.91, rising; 1.41, 1.68 from n = 9, 13, 17: the coarse grids are pre-asymptotic)
    slope = order(results)
    assert abs(slope - scheme("cpsph").order) <= WINDOW, slope


@pytest.mark.slow  # n = 31 on the rings, 40 s on a loaded 2-core machine (notebook 04 checks their order by default)
def test_cylinder_rings_converge():
    results = [run("cylinder-mixed", n) for n in (11, 21, 31)]
    slope = order(results)  # the registry's order (of the box cases) holds on the rings too
    assert abs(slope - scheme("cpsph").order) <= WINDOW, slope  # measured 1.99 (pairwise 2.02, 1.91)
    assert results[-1].errors[-1]["e2"] < 2.5e-3


def test_fgm_upwind_stable_central_unstable():
    # paper section 5 and docs/method.md section 5: k/c = 5, a_z = 15
    central = run("fgm", 15, method="fo-ssph")
    assert central.status == "unstable" and central.unstable_at < 1.0
    upwind = run("fgm", 15, method="cpsph")
    assert upwind.status == "ok" and upwind.times[-1] == 1.0
    line = (np.abs(upwind.x[:, 0] - 0.5) < 1e-9) & (np.abs(upwind.x[:, 1] - 0.5) < 1e-9)
    assert line.sum() == 15
    err = np.abs(upwind.fields[-1] - upwind.exact[-1])[line].max()
    assert err < 0.03  # measured 0.0196 at n = 15 (0.014 at n = 21); the reference is 10 at z = 1


def test_literal_upwind_is_less_accurate_on_fgm():
    consistent = run("fgm", 11, t_end=0.5)
    literal = run("fgm", 11, t_end=0.5, upwind="literal")
    assert literal.errors[-1]["max_abs_error"] > 3 * consistent.errors[-1]["max_abs_error"]


def test_sph_is_less_accurate_and_converges_slowly():
    # traditional SPH's kernel is truncated at the faces: its Laplacian is inconsistent there
    sph = [run("dirichlet-constant", n, t_end=0.1, method="sph", dt="auto") for n in (21, 31)]
    corrected = run("dirichlet-constant", 21, t_end=0.1, dt="auto")
    assert all(r.status == "ok" for r in sph)
    assert sph[0].errors[-1]["e2"] > 2.5 * corrected.errors[-1]["e2"]  # measured 7.7e-3 against 2.5e-3
    # below first order, and checked from both sides: measured 0.82 (the corrected schemes: 1.9-2.0)
    slope = order(sph)
    assert abs(slope - scheme("sph").order) <= WINDOW, slope


def test_result_holds_fields_at_the_outputs():
    r = run("neumann-cube", 9, outputs=(0.05, 0.1), t_end=0.1)
    assert r.times == [0.05, 0.1] and len(r.fields) == 2 and r.fields[0].shape == (729,)
    np.testing.assert_allclose(r.exact[1], 1 + 2 * np.exp(-0.3) * np.prod(np.cos(r.x), axis=1))
    s = r.summary()
    assert s["particles"] == 729 and s["steps"] == r.steps and s["outputs"] == r.errors


@pytest.mark.slow
def test_paper_table1_centre_error_n41():
    r = run("dirichlet-constant", 41, t_end=0.1, dt=6.25e-4)
    assert r.errors[-1]["centre_error"] <= 0.00105  # the paper's Table 1; measured 0.000876


@pytest.mark.parametrize("name", ["dirichlet-constant", "dirichlet-variable", "fgm", "cylinder-mixed"])
def test_dirichlet_values_separated_in_time_equal_the_expression(name):
    """Boundary values of the form sum_m s_m(x) tau_m(t) are evaluated from fields computed once; they
    must equal the whole expression at every time (cpsph.system.general._boundary_values)."""
    from cpsph.discretise.particles import make_particles
    from cpsph.system import make_system

    case = cpsph.load_case(name, n=9)
    particles = make_particles(case)
    system = make_system(case, particles)
    x = particles.x
    # faces that share one expression (boundary.default) form one group
    assert len(system.dirichlet) == len({b.T.sym for b in case.boundary.values() if b.type == "dirichlet"})
    for t in (0.0, 0.137, 2.5):
        T = system.apply_dirichlet(np.full(system.N, np.nan), t)
        expected = np.full(system.N, np.nan)
        for face in case.domain.faces:  # a particle on two Dirichlet faces takes the first face's value
            bc = case.face_condition(face)
            if bc.type == "dirichlet":
                on = particles.faces[face] & np.isnan(expected)
                expected[on] = bc.T.fn(x[on, 0], x[on, 1], x[on, 2], t)
        assert np.array_equal(np.isnan(T), np.isnan(expected)) and not np.isnan(T).all()
        np.testing.assert_allclose(T[~np.isnan(T)], expected[~np.isnan(T)], rtol=1e-13, atol=1e-13)


@pytest.mark.parametrize("c", ["1", "2 + sin(z)"])
def test_separable_source_equals_the_expression(c):
    """The source f / (rho c) as fields computed once, the uniform ones (``10 cos(10 t)`` with rho c = 1)
    kept as numbers: equal to the whole expression at every time, alone and added in a sweep."""
    from cpsph.discretise.particles import make_particles
    from cpsph.problem.expr import parse
    from cpsph.system import make_system
    from cpsph.system.boundary import SeparableSource, add_source

    case = cpsph.load_case("dirichlet-variable", n=9).replace(c=parse(c))
    x = make_particles(case).x
    system = make_system(case, make_particles(case))
    src = system.source_fn
    assert isinstance(src, SeparableSource)
    assert (len(src.S), len(src.uniform)) == ((1, 1) if c == "1" else (2, 0))
    rho_c = case.c.fn(x[:, 0], x[:, 1], x[:, 2]) * case.rho.fn(x[:, 0], x[:, 1], x[:, 2])
    for t in (0.0, 0.137, 2.5):
        expected = case.f.fn(x[:, 0], x[:, 1], x[:, 2], t) / rho_c
        np.testing.assert_allclose(src(t), expected, rtol=1e-13, atol=1e-13)
        out = np.ones(len(x))
        add_source(src, out, t)
        np.testing.assert_allclose(out, 1.0 + expected, rtol=1e-13, atol=1e-13)


@pytest.mark.parametrize("text", ["exp(-0.1*pi**2*t)", "sin(10*t) + t**2", "log(t)", "exp(1000*t)", "1/t", "3"])
def test_time_factors_through_math_equal_numpy(text):
    """The time factors of separable data are evaluated through the math module, and through numpy where
    math refuses (log(0), overflow, 1/0): the same values as the expression, inf included."""
    from cpsph.problem.expr import parse
    from cpsph.system.boundary import _scalar_in_t

    expr = parse(text)
    value = _scalar_in_t(expr)
    for t in (0.0, 0.3, 2.0):
        np.testing.assert_allclose(value(t), float(expr.fn(0.0, 0.0, 0.0, t)), rtol=1e-15)
