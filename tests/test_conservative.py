"""The conservative scheme (cpsph.discretise.conservative, cpsph.system.conservative): symmetric pair fluxes
corrected to be exact for linear fields. Conservation, the patch test, symmetry, the order and the energy
balance; the numbers measured are in docs/method.md ("The conservative scheme")."""

import numpy as np
import pytest
from scipy import linalg
from test_geometry import SPHERE, load, shape_surface, surface_case

import cpsph
from cpsph import CaseError
from cpsph.discretise.particles import make_particles
from cpsph.discretise.patches import quadrature_volumes
from cpsph.problem.case import from_dict
from cpsph.system import make_system
from cpsph.system.general import operator_matrix

LINEAR = "1 + 2*x - y + 3*z"
GRAD = np.array([2.0, -1.0, 3.0])
BOX = {"shape": "box", "lower": [0, 0, 0], "upper": [1, 1, 1]}
CYLINDER = {"shape": "cylinder", "centre": [0, 0], "radius": 1.0, "z": [0, 2], "layout": "rings"}


@pytest.fixture(scope="module")
def sphere():
    return shape_surface(SPHERE)


def build(doc, tmp_path=None):
    case = load(tmp_path, doc) if tmp_path is not None else from_dict(doc)
    particles = make_particles(case)
    return case, particles, make_system(case, particles)


def heat(case, particles, system, T):
    return float(np.dot(quadrature_volumes(case, particles) * system.rho_c, T))


def march(system, T, steps, dt):
    """Forward Euler: the semi-discrete balance holds step by step (sum_i w_i F_i is the boundary flow)."""
    out = np.zeros(system.N)
    for m in range(steps):
        system.rhs(T, m * dt, out)
        T = T + dt * out
        system.apply_dirichlet(T, (m + 1) * dt)
    return T


# ------------------------------------------------------------------------------------------ conservation


@pytest.mark.parametrize("n", [9, 13])
def test_an_insulated_box_keeps_its_heat(n):
    """neumann-cube (zero flux everywhere, no source): 1,000 steps, the heat constant to 1e-12 of itself
    (measured 2e-15 at n = 9 and 13)."""
    case = cpsph.load_case("neumann-cube", n=n, method="conservative")
    p = make_particles(case)
    s = make_system(case, p)
    T0 = case.T0.fn(p.x[:, 0], p.x[:, 1], p.x[:, 2])
    dt = 0.5 * p.d0**2 / 3.0  # under the explicit limit (C about 3)
    T = march(s, T0.copy(), 1000, dt)
    assert np.abs(T - T0).max() > 0.1  # it did change
    E0, E = heat(case, p, s, T0), heat(case, p, s, T)
    assert abs(E - E0) <= 1e-12 * abs(E0), (E0, E)


def test_an_insulated_sphere_from_a_file_keeps_its_heat(tmp_path, sphere):
    """A sphere read from an STL, zero flux, no source: 1,000 steps, to 1e-12 (measured 1e-15)."""
    doc = surface_case(tmp_path, sphere, {"particles": {"n": 9}, "initial": {"T": "x + y*z + 1"},
                                          "boundary": {"default": {"type": "neumann"}}, "run": {"method": "conservative"}})  # fmt: skip
    case, p, s = build(doc, tmp_path)
    T0 = case.T0.fn(p.x[:, 0], p.x[:, 1], p.x[:, 2]) + np.zeros(p.N)
    T = march(s, T0.copy(), 1000, 0.2 * p.d0**2 / 3.0)
    E0, E = heat(case, p, s, T0), heat(case, p, s, T)
    assert np.abs(T - T0).max() > 0.01
    assert abs(E - E0) <= 1e-12 * abs(E0), (E0, E)


# ------------------------------------------------------------------------------------------ patch tests


def patch_residual(case, p, s):
    """max |F| of the linear field over max |T| / d0^2, the flux patches given the exact q_in / k = b . n."""
    T = 1.0 + p.x @ GRAD
    if s.flux is not None:
        g = s.flux.normal @ GRAD  # k = 1
        s.flux.gradient = lambda T, t: g
    out = np.zeros(s.N)
    s.rhs(T, 0.0, out)
    assert s.conservative.residual < 1e-10  # CG with refinement (measured up to 2.6e-12)
    return np.abs(out).max() * p.d0**2 / np.abs(T).max()


def held_or_flux(bc, held_face):
    if bc == "dirichlet":
        return {"default": {"type": "dirichlet", "T": LINEAR}}
    return {"held": {**held_face, "type": "dirichlet", "T": LINEAR}, "default": {"type": "flux", "q": "0"}}


@pytest.mark.parametrize("bc", ["dirichlet", "flux"])
@pytest.mark.parametrize("n", [9])
def test_patch_test_on_the_box(n, bc):
    case, p, s = build({"domain": BOX, "particles": {"n": n}, "run": {"method": "conservative"},
                        "boundary": held_or_flux(bc, {"faces": ["xmin"]})})  # fmt: skip
    assert patch_residual(case, p, s) < 1e-11


@pytest.mark.parametrize("layout", ["rings", "lattice"])
@pytest.mark.parametrize("bc", ["dirichlet", "flux"])
def test_patch_test_on_the_cylinder(layout, bc):
    boundary = (
        {"side": {"type": "dirichlet", "T": LINEAR}, "default": {"type": "flux", "q": "0"}}
        if bc == "dirichlet"
        else held_or_flux(bc, {"faces": ["bottom"]})
    )
    case, p, s = build({"domain": {**CYLINDER, "layout": layout}, "particles": {"n": 9}, "boundary": boundary,
                        "run": {"method": "conservative"}})  # fmt: skip
    assert patch_residual(case, p, s) < 1e-11


@pytest.mark.parametrize("bc", ["dirichlet", "flux"])
def test_patch_test_on_a_sphere_file(tmp_path, sphere, bc):
    doc = surface_case(tmp_path, sphere, {"particles": {"n": 9}, "run": {"method": "conservative"},
                                          "boundary": held_or_flux(bc, {"where": "z < -0.5"})})  # fmt: skip
    assert patch_residual(*build(doc, tmp_path)) < 1e-11


def test_patch_test_through_the_case_file_with_flux_and_convection():
    """The flux faces as a case states them: q = k grad T . n on xmax, convection towards T + q/h on ymax."""
    boundary = {
        "xmin": {"faces": ["xmin"], "type": "dirichlet", "T": LINEAR},
        "xmax": {"faces": ["xmax"], "type": "flux", "q": "2"},
        "ymax": {"faces": ["ymax"], "type": "convection", "h": "4", "T_inf": f"{LINEAR} - 1/4"},
        "zmin": {"faces": ["zmin"], "type": "flux", "q": "-3"},
        "default": {"type": "dirichlet", "T": LINEAR},
    }
    case, p, s = build({"domain": BOX, "particles": {"n": 9}, "boundary": boundary, "run": {"method": "conservative"}})
    T = case.boundary["xmin"].T.fn(p.x[:, 0], p.x[:, 1], p.x[:, 2], 0.0)
    out = np.zeros(s.N)
    s.rhs(T, 0.0, out)
    assert np.abs(out).max() * p.d0**2 / np.abs(T).max() < 1e-12


def test_an_insulated_sphere_is_exact_up_to_its_patches_divergence_theorem(tmp_path, sphere):
    """With no held particle the linear field's flux through the patches must sum as the divergence theorem
    says (sum_i S_i = 0, sum_i x_i S_i^T = V I); the sphere's patches miss that by the inconsistency the
    weights report (1.3e-4 at n = 9, measured), which is then the patch test's residual: a property of the
    patches, not of the pairs, which a conservative scheme cannot hide."""
    doc = surface_case(tmp_path, sphere, {"particles": {"n": 9}, "run": {"method": "conservative"},
                                          "boundary": {"default": {"type": "flux", "q": "0"}}})  # fmt: skip
    case, p, s = build(doc, tmp_path)
    w = s.conservative
    assert 0 < w.inconsistency < 1e-3
    assert patch_residual(case, p, s) < 10 * w.inconsistency


# ------------------------------------------------------------------------------------------ symmetry


def test_the_matrix_is_symmetric_negative_semidefinite():
    """V rho c L on the free particles is symmetric to round-off and its largest eigenvalue <= 0 (a held
    face, flux and convective faces; n = 7)."""
    boundary = {
        "xmin": {"faces": ["xmin"], "type": "dirichlet", "T": "1"},
        "xmax": {"faces": ["xmax"], "type": "convection", "h": "3", "T_inf": "0"},
        "default": {"type": "flux", "q": "0.5"},
    }
    case, p, s = build({"domain": BOX, "particles": {"n": 7}, "boundary": boundary,
                        "material": {"rho": "2", "c": "1.5", "k": "1 + x*y"}, "run": {"method": "conservative"}})  # fmt: skip
    M = operator_matrix(s).toarray()
    free = s.free
    w = quadrature_volumes(case, p) * s.rho_c
    A = (w[:, None] * M)[np.ix_(free, free)]
    assert np.abs(A - A.T).max() <= 1e-13 * np.abs(A).max()
    lam = linalg.eigh(0.5 * (A + A.T), np.diag(w[free]), eigvals_only=True)
    assert lam.max() <= 1e-12 * np.abs(lam).max(), lam.max()


# ------------------------------------------------------------------------------------------ order


def e2_slope(name, ns, **kw):
    """The E2 slope at t = 0.1 over ``ns`` (the orders below ask the least-norm weights, which these boxes'
    default, the cells, replaces: their orders are in tests/test_cell_fluxes.py)."""
    d0, e2 = [], []
    for n in ns:
        r = cpsph.run(cpsph.load_case(name, n=n, method="conservative", t_end=0.1, outputs=(0.1,), **kw))
        assert r.status == "ok"
        d0.append(r.d0)
        e2.append(r.errors[-1]["e2"])
    return float(np.polyfit(np.log(d0), np.log(e2), 1)[0]), e2


def test_order_on_dirichlet_constant():
    """The slope of log E2 at t = 0.1 over n = 9, 11, 13, with the second moments (held faces): measured
    1.78 (E2 1.04e-3, 7.12e-4, 5.08e-4), below 1.8 on these coarse levels (n = 11, 16 gave 1.92), so 1.7 is
    asserted."""
    slope, e2 = e2_slope("dirichlet-constant", (9, 11, 13), dt=5e-4, weights="least-norm")
    assert slope > 1.7, (slope, e2)


def test_order_with_no_held_face_on_neumann_cube():
    """No held particle (insulated): the second moments on the rows without flux patches, the first on
    those (cpsph.system.conservative.UNHELD_ORDER), E2 at t = 0.1 measured 1.05e-2, 4.56e-3, 2.52e-3 at
    n = 9, 13, 17 (slope 2.05); with the first moments everywhere it was 1.48e-2, 8.04e-3, 5.33e-3 (1.47)."""
    slope, e2 = e2_slope("neumann-cube", (9, 13, 17), dt=5e-4, weights="least-norm")
    assert slope > 1.9, (slope, e2)


@pytest.mark.slow
def test_order_on_dirichlet_constant_finer():
    """n = 11, 16, 21 measured 1.93 (E2 7.12e-4, 3.29e-4, 1.86e-4; about 10 s with the set-up's matrix-free
    CG, under slow for the n = 21 set-up)."""
    slope, e2 = e2_slope("dirichlet-constant", (11, 16, 21), dt=5e-4, weights="least-norm")
    assert slope > 1.8, (slope, e2)


# ------------------------------------------------------------------------------------------ energy balance


def test_the_energy_balance_has_no_defect_on_a_steady_held_case():
    """Steady, a held face, a convective face and a source: the held face's flow is the reaction of the
    equations, and the run's defect is round-off relative to the inflow."""
    boundary = {
        "xmin": {"faces": ["xmin"], "type": "dirichlet", "T": "1 + y*z"},
        "xmax": {"faces": ["xmax"], "type": "convection", "h": "2", "T_inf": "0"},
        "default": {"type": "neumann"},
    }
    case = from_dict({"domain": BOX, "particles": {"n": 9}, "boundary": boundary, "source": {"f": "3*x"},
                      "run": {"method": "conservative", "steady": True}})  # fmt: skip
    r = cpsph.run(case)
    balance = r.reports[-1]["balance"]
    flows = {reg["region"]: reg["flow"] for reg in r.reports[-1]["regions"]}
    assert abs(flows["xmax"]) > 0.1
    assert abs(balance["defect"]) < 1e-10, balance
    assert abs(balance["imbalance"]) < 1e-10, balance


# ------------------------------------------------------------------------------------------ refusals


@pytest.mark.parametrize(
    "change,field",
    [(dict(path="stencil"), "run.path")],
)
def test_what_it_does_not_take_is_refused_naming_the_field(change, field):
    case = cpsph.load_case("dirichlet-constant", n=9, method="conservative").replace(**change)
    with pytest.raises(CaseError) as err:
        make_system(case, make_particles(case))
    assert err.value.field == field


def test_auto_takes_the_general_path_on_a_box_lattice():
    case = cpsph.load_case("dirichlet-constant", n=13, method="conservative")
    s = make_system(case, make_particles(case))
    assert s.path == "general" and s.e is not None


@pytest.fixture
def least_norm_on_boxes(monkeypatch):
    """The least-norm weights on a box lattice too, where the scheme takes the dual cells' two-point fluxes
    (cpsph.system.conservative.on_cells): the tests of the least-norm machinery run on boxes."""
    from cpsph.system import conservative as module

    monkeypatch.setattr(module, "CELLS", False)


def test_weights_that_miss_the_moment_conditions_are_refused(monkeypatch, least_norm_on_boxes):
    """A correction solve that did not meet the first moments (forced here) refuses the case in one line,
    naming run.method: a run on such weights would not be exact for linear fields."""
    import dataclasses

    from cpsph.system import conservative as module

    real = module.conservative_weights
    monkeypatch.setattr(
        module, "conservative_weights", lambda *a, **k: dataclasses.replace(real(*a, **k), residual=0.5)
    )
    case = from_dict({"domain": BOX, "particles": {"n": 7}, "run": {"method": "conservative"},
                      "boundary": {"default": {"type": "dirichlet", "T": "x"}}})  # fmt: skip
    with pytest.raises(CaseError) as info:
        make_system(case, make_particles(case))
    assert info.value.field == "run.method" and "moment conditions" in info.value.reason


# ------------------------------------------------------------------------------------------ the solve


@pytest.mark.parametrize("order", ["first", "trace", "second"])
def test_the_pair_operators_are_the_stored_condition_matrix(order):
    """Conditions (B g, B^T y, B D B^T y and its diagonal blocks through the pairs, never stored) against
    the stored CSR B of conditions(), on a box with a held face (n = 7, random g, y, D): to round-off."""
    from cpsph.discretise import conservative as C

    boundary = {"xmin": {"faces": ["xmin"], "type": "dirichlet", "T": "0"}, "default": {"type": "neumann"}}
    case, p, s = build({"domain": BOX, "particles": {"n": 7}, "boundary": boundary, "run": {"method": "conservative"}})
    I, J, pair = C.pairs_of(s.indptr, s.indices)
    free = s.free
    stored, _ = C.conditions(I, J, p.x, free, p.d0, order)
    op = C.Conditions(s.indptr, s.indices, pair, I, J, p.x, free, p.d0, order)
    rng = np.random.default_rng(1)
    g, y, D = rng.standard_normal(len(I)), rng.standard_normal(stored.shape[0]), rng.random(len(I))
    assert op.shape == stored.shape
    assert np.abs(op.times(g) - stored @ g).max() <= 1e-13 * np.abs(stored @ g).max()
    assert np.abs(op.transpose_times(y) - stored.T @ y).max() <= 1e-13 * np.abs(stored.T @ y).max()
    M = stored @ (D[:, None] * stored.T.toarray())
    assert np.abs(op.normal(D)(y) - M @ y).max() <= 1e-13 * np.abs(M @ y).max()
    m = C.ROWS[order]
    blocks = np.array([M[m * f : m * f + m, m * f : m * f + m] for f in range(int(free.sum()))])
    assert np.abs(op.blocks(D) - blocks).max() <= 1e-13 * np.abs(blocks).max()
    assert op.column_norm() == pytest.approx(abs(stored).sum(axis=0).max(), rel=1e-14)


def test_the_weights_are_the_least_norm_solution(least_norm_on_boxes):
    """The weights meet the conditions (B a = r to 1e-12 of r) and the correction a - a0 lies in the range of
    D B^T (the least-norm solution: unique), checked against a dense least-squares solve for y on n = 7."""
    from cpsph.discretise import conservative as C

    case, p, s = build({"domain": BOX, "particles": {"n": 7}, "run": {"method": "conservative"},
                        "boundary": {"default": {"type": "dirichlet", "T": "0"}}})  # fmt: skip
    w = s.conservative
    I, J, pair = C.pairs_of(s.indptr, s.indices)
    a = np.zeros(len(I))
    a[pair] = w.a
    free = s.free
    V = quadrature_volumes(case, p)
    a0 = np.where(free[I] | free[J], C.kernel_couplings(I, J, p.x, V, np.ones(p.N), s.h), 0.0)
    B, _ = C.conditions(I, J, p.x, free, p.d0, w.order)
    B = B.toarray()
    r = np.zeros((int(free.sum()), 9))
    r[:, 3:6] = V[free, None] / p.d0**2
    r = r.ravel()
    assert np.abs(B @ a - r).max() <= 1e-12 * np.abs(r).max()
    y = np.linalg.lstsq((B * a0) @ B.T, r - B @ a0, rcond=None)[0]
    exact = a0 + a0 * (B.T @ y)
    assert np.abs(a - exact).max() <= 1e-11 * np.abs(exact).max()


# ------------------------------------------------------------------------------------------ monotonicity


def test_the_negative_couplings_are_counted_and_reported(least_norm_on_boxes):
    """system.monotonicity against the assembled operator (the free rows' off-diagonal entries of V rho c L
    and their diagonal, held faces only so the diagonal is the pairs' alone), and the run's summary carries
    it in every output's report (dirichlet-constant n = 9: 236 of 343 free rows have a negative coupling,
    measured)."""
    case = cpsph.load_case("dirichlet-constant", n=9, method="conservative")
    p = make_particles(case)
    s = make_system(case, p)
    mono = s.monotonicity
    A = (quadrature_volumes(case, p) * s.rho_c)[:, None] * operator_matrix(s).toarray()
    free = s.free
    A = A[free]
    diag = -A[np.arange(len(A)), np.flatnonzero(free)]
    A[np.arange(len(A)), np.flatnonzero(free)] = 0.0
    assert mono["rows"] == free.sum() == 343
    assert mono["negative_rows"] == int((A < 0).any(axis=1).sum()) == 236
    assert mono["negative_couplings"] == int((A < 0).sum())
    assert mono["couplings"] == int((A != 0).sum())
    assert mono["most_negative"] == pytest.approx((A / diag[:, None]).min(), rel=1e-12)
    assert -1 < mono["most_negative"] < 0 and mono["no_diagonal"] == 0
    r = cpsph.run(case.replace(t_end=0.01, outputs=(0.005, 0.01)))
    assert [b["monotonicity"] for b in r.summary()["boundary"]] == [mono, mono]


def test_the_least_norm_weighted_by_a0_squared_makes_fewer_couplings_negative(monkeypatch):
    """POWER = 2 (the correction's norm weighted by a0^2: the kernel's tail nearly kept): on the box
    (dirichlet-constant n = 9) no negative coupling (236 of 343 rows with POWER = 1), on cylinder-mixed
    n = 9 far fewer (measured 0.5% of the free rows' couplings against 10.9%), and still exact for linear
    fields (the patch test on the box with a held face and flux faces)."""
    from cpsph.system import conservative as module

    monkeypatch.setattr(module, "POWER", 2.0)
    case = cpsph.load_case("dirichlet-constant", n=9, method="conservative")
    s = make_system(case, make_particles(case))
    assert s.monotonicity["negative_rows"] == 0 and s.monotonicity["most_negative"] == 0.0
    case = cpsph.load_case("cylinder-mixed", n=9, method="conservative")
    mono = make_system(case, make_particles(case)).monotonicity
    assert mono["negative_couplings"] < 0.01 * mono["couplings"]
    case, p, s = build({"domain": BOX, "particles": {"n": 9}, "run": {"method": "conservative"},
                        "boundary": held_or_flux("flux", {"faces": ["xmin"]})})  # fmt: skip
    assert s.conservative.order == "second"
    assert patch_residual(case, p, s) < 1e-11


# ------------------------------------------------------------------------------------------ the bracket


def bracket(boundary, n=11, **run):
    from test_geometry import BRACKET

    return from_dict({"name": "bracket", "domain": BRACKET, "particles": {"n": n}, "initial": {"T": "20 + 30*x*z"},
                      "boundary": boundary, "run": {"method": "conservative", **run}})  # fmt: skip


@pytest.mark.parametrize("integrator", ["pc", "bdf2"])
def test_an_insulated_bracket_keeps_its_heat_explicit_and_implicit(integrator):
    """The README's bracket (a union with a hole), zero flux, no source: 1,000 steps, explicit (under its
    limit) or bdf2 (CG-AMG, a step 100 times that), the heat constant to 1e-12 of itself."""
    from cpsph.solve.bdf2 import bdf2

    case = bracket({"default": {"type": "neumann"}})
    p = make_particles(case)
    s = make_system(case, p)
    T0 = case.T0.fn(p.x[:, 0], p.x[:, 1], p.x[:, 2]) + np.zeros(p.N)
    dt = 0.2 * p.d0**2 / 3.0
    if integrator == "pc":
        T = march(s, T0.copy(), 1000, dt)
    else:
        T, advance = T0.copy(), bdf2(s)
        for m in range(1000):
            advance(T, m * 100 * dt, 100 * dt)
        assert "hierarchies" in advance.stats
    E0, E = heat(case, p, s, T0), heat(case, p, s, T)
    assert np.abs(T - T0).max() > 1.0
    assert abs(E - E0) <= 1e-12 * abs(E0), (E0, E)


def test_the_held_and_cooled_bracket_stays_within_its_data():
    """Steady, the bolt hole held at 80 C, the air at 20 C: no particle outside [20, 80] (a discrete maximum
    principle this operator does not guarantee: its negative couplings are counted in the summary), and the
    flows balance with no defect."""
    case = bracket(
        {"bolt": {"faces": ["hole"], "type": "dirichlet", "T": "80"},
         "air": {"faces": ["foot", "web"], "where": "nz > -0.9", "type": "convection", "h": "10", "T_inf": "20"},
         "default": {"type": "neumann"}},
        n=15, steady=True,
    )  # fmt: skip
    r = cpsph.run(case)
    T = r.fields[-1]
    assert r.status == "ok" and T.min() >= 20.0 and T.max() <= 80.0 + 1e-9, (T.min(), T.max())
    report = r.reports[-1]
    assert report["monotonicity"]["negative_couplings"] > 0  # so the bound above is measured, not guaranteed
    flows = {g["region"]: g["flow"] for g in report["regions"]}
    assert abs(report["balance"]["defect"]) < 1e-10 * abs(flows["bolt"])
    assert flows["bolt"] == pytest.approx(-flows["air"], rel=1e-10)
