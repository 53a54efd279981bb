"""taylor2 and taylor4: exactness for their polynomials, observed order, spectra, closures, accuracy."""

import functools

import numpy as np
import pytest

import cpsph
from cpsph.discretise import operators as op
from cpsph.discretise import taylor
from cpsph.discretise.kernels import SUPPORT
from cpsph.discretise.particles import make_particles
from cpsph.errors import CaseError
from cpsph.schemes import SCHEMES, scheme
from cpsph.tools.spectrum import analyse

MOMENT_METHODS = [name for name, s in SCHEMES.items() if s.weights == "moment"]

BOX_CASES = ["dirichlet-constant", "dirichlet-variable", "neumann-cube", "fgm"]


def _weights(case):
    p = make_particles(case)
    h = case.h_factor * p.d0
    nb = op.find_neighbours(p.x, SUPPORT * h)
    V = 1.0 / op.number_density(nb.indptr, nb.indices, p.x, h)
    w, used, cond = taylor.moment_weights(p.x, nb, V, h, *taylor.row_data(case, p, scheme(case.method).degree))
    row = np.repeat(np.arange(p.N), np.diff(nb.indptr))
    return p, nb, w, used, row


def _apply(w, nb, row, T):
    """(Lap T, grad T) per particle from the pair weights."""
    d = T[nb.indices] - T[row]
    lap = np.bincount(row, w[:, 0] * d, minlength=len(T))
    grad = np.column_stack([np.bincount(row, w[:, a] * d, minlength=len(T)) for a in (1, 2, 3)])
    return lap, grad


def _monomials(x, degree, centre):
    """Every monomial of degree <= ``degree`` in x - centre, with its Laplacian and gradient."""
    X = x - centre
    for e in taylor.exponents(degree):
        T = np.prod(X**e, axis=1)
        lap = np.zeros(len(x))
        grad = np.zeros((len(x), 3))
        for a in range(3):
            if e[a] >= 2:
                f = e.copy()
                f[a] -= 2
                lap += e[a] * (e[a] - 1) * np.prod(X**f, axis=1)
            if e[a] >= 1:
                f = e.copy()
                f[a] -= 1
                grad[:, a] = e[a] * np.prod(X**f, axis=1)
        yield e, T, lap, grad


@pytest.mark.parametrize(
    "name, overrides",
    [
        ("dirichlet-constant", dict(n=11)),
        ("dirichlet-constant", dict(n=11, jitter=0.2)),
        ("cylinder-mixed", dict(n=11, boundary_caps="dirichlet")),
    ],
)
def test_taylor2_is_exact_for_quadratics_at_every_row(name, overrides):
    """All faces Dirichlet (no mirrors, no constraints): every row, boundary rows included, is quadratic-exact."""
    caps = overrides.pop("boundary_caps", None)
    case = cpsph.load_case(name, method="taylor2", **overrides)
    if caps:  # the cylinder with Dirichlet caps: every boundary particle is Dirichlet, rows up to the wall
        case = case.replace(boundary={"default": case.boundary["side"]})
    p, nb, w, used, row = _weights(case)
    rows = used > 0
    assert rows.sum() > 0 and np.all(used[rows] == 2)
    centre = p.x.mean(axis=0) + 0.1
    for _, T, lap, grad in _monomials(p.x, 2, centre):
        L, G = _apply(w, nb, row, T)
        np.testing.assert_allclose(L[rows], lap[rows], atol=1e-9)
        np.testing.assert_allclose(G[rows], grad[rows], atol=1e-9)


def test_taylor4_is_exact_for_quartics_where_it_fits_quartics():
    case = cpsph.load_case("dirichlet-constant", n=15, method="taylor4", jitter=0.15)
    p, nb, w, used, row = _weights(case)
    quartic, quadratic = used == 4, used == 2
    assert quartic.sum() > 0 and quadratic.sum() > 0
    for e, T, lap, grad in _monomials(p.x, 4, np.array([0.4, 0.55, 0.5])):
        L, G = _apply(w, nb, row, T)
        np.testing.assert_allclose(L[quartic], lap[quartic], atol=1e-8)
        np.testing.assert_allclose(G[quartic], grad[quartic], atol=1e-8)
        if e.sum() <= 2:
            np.testing.assert_allclose(L[quadratic], lap[quadratic], atol=1e-8)


def test_taylor4_degree_follows_the_stated_rule():
    """Quadratic within QUADRATIC_LAYERS spacings of a Dirichlet face, quartic elsewhere, up to zero-flux faces.

    The condition rule alone sends only the first layer to the quadratic fit (its one-sided quartic fit is
    worse conditioned than COND_MAX); the second layer is quadratic by the layer rule (see cpsph.discretise.taylor)."""
    case = cpsph.load_case("fgm", n=15, method="taylor4")  # Dirichlet top (z = 1), five zero-flux faces
    p, nb, w, used, row = _weights(case)
    layer = np.rint((1.0 - p.x[:, 2]) / p.d0)
    assert np.all(used[layer == 0] == 0)
    assert np.all(used[(layer >= 1) & (layer < taylor.QUADRATIC_LAYERS)] == 2)
    assert np.all(used[layer >= taylor.QUADRATIC_LAYERS] == 4)
    # the condition rule alone gives the same degrees on the lattice
    rows = taylor.row_data(case, p, 4)
    rows[0][:] = np.where(rows[0] > 0, 4, 0)
    h = case.h_factor * p.d0
    V = 1.0 / op.number_density(nb.indptr, nb.indices, p.x, h)
    _, by_condition, _ = taylor.moment_weights(p.x, nb, V, h, *rows)
    assert np.all(by_condition[layer == 1] == 2)
    assert np.all(by_condition[layer >= 2] == 4)


def test_mirror_closure_is_exact_for_polynomials_that_satisfy_zero_flux():
    """On the Neumann cube's faces the even extension keeps quartic exactness for fields even about them."""
    case = cpsph.load_case("neumann-cube", n=13, method="taylor4")
    p, nb, w, used, row = _weights(case)
    assert np.all(used == 4)
    X = p.x
    # even in x, y and z: its even extension across the low faces x, y, z = 0 is the polynomial itself;
    # rows within one support of a low face only (across the high faces the extension is another field)
    low = np.all(X < np.pi / 2, axis=1)
    T = X[:, 0] ** 2 + 2 * X[:, 1] ** 2 + X[:, 2] ** 2 + X[:, 1] ** 2 * X[:, 2] ** 2 + X[:, 0] ** 4
    lap = 2 + 4 + 2 + 2 * X[:, 2] ** 2 + 2 * X[:, 1] ** 2 + 12 * X[:, 0] ** 2
    L, G = _apply(w, nb, row, T)
    np.testing.assert_allclose(L[low], lap[low], rtol=1e-9, atol=1e-9)


def _e2_interior(method, n, name="dirichlet-constant", t=0.1):
    """E2 over the particles off the boundary (the Dirichlet ones are exact), and the spacing."""
    case = cpsph.load_case(name, n=n, method=method, t_end=t, outputs=(t,), dt=5e-4)
    r = cpsph.run(case)
    err, ref = r.fields[-1] - r.exact[-1], r.exact[-1]
    particles = make_particles(case)
    inner = np.ones(particles.N, dtype=bool)
    for face in case.domain.faces:
        inner &= ~particles.faces[face]
    return np.linalg.norm(err[inner]) / np.linalg.norm(ref[inner]), particles.d0


# (sizes, the slope expected on them): the registry's order where the sizes show it, else the measured and
# explained value; checked from both sides, |slope - expected| <= 0.15
OBSERVED_ORDER = {
    "taylor2": ((11, 16, 21), scheme("taylor2").order),  # measured 1.94
    # measured 3.64, pre-asymptotic: the pairwise slopes rise towards 4, 3.10, 3.49, 3.67, 3.75 from n = 11 to 31
    # (3.76 on n = 21, 26, 31, still short of 3.85). On the neumann-cube, where every row has the quartic fit
    # (mirrors), the slope is the registry's 4.0 from n = 11 on (tests/test_schemes.py): the slow approach here
    # most likely comes from the QUADRATIC_LAYERS rows next to the Dirichlet faces, which keep the quadratic fit.
    "taylor4": ((16, 21, 26), 3.64),
}


@pytest.mark.parametrize("method", list(OBSERVED_ORDER))
def test_observed_order_dirichlet_constant(method):
    sizes, expected = OBSERVED_ORDER[method]
    e, d = zip(*(_e2_interior(method, n) for n in sizes))
    slope = np.polyfit(np.log(d), np.log(e), 1)[0]
    assert abs(slope - expected) <= 0.15, (method, e, slope)


@functools.cache
def spectrum_at(name, n, method):
    """The dense spectrum of a built-in case, computed once per module (two tests read the neumann cube's)."""
    return analyse(cpsph.load_case(name, n=n, method=method))


@pytest.mark.parametrize("method", MOMENT_METHODS)
@pytest.mark.parametrize("name", BOX_CASES + ["cylinder-mixed"])
def test_spectrum_non_positive_at_11(name, method):
    r = spectrum_at(name, 11, method)
    assert r["solver"] == "dense"
    # the Neumann cube has the constant mode (eigenvalue 0): round-off relative to the spectral radius
    assert r["max_real"] <= 1e-12 * r["spectral_radius"], r["rightmost"][:2]


@pytest.mark.slow  # 30-50 s each on a loaded 2-core machine: the refinement check of the n = 11 ones
@pytest.mark.parametrize("method", MOMENT_METHODS)
@pytest.mark.parametrize("name", ["dirichlet-constant"])
def test_spectrum_non_positive_at_15(name, method):
    r = analyse(cpsph.load_case(name, n=15, method=method))
    assert r["max_real"] <= 1e-12 * r["spectral_radius"], r["rightmost"][:2]


# neumann-cube at 15: a dense eigen-solve of 3375 free particles, 3.6x the cost of dirichlet-constant's 2197
# (270 s of the default run's 2700 s on a loaded 2-core machine); n = 11 checks it by default
@pytest.mark.slow
@pytest.mark.parametrize("method", MOMENT_METHODS)
@pytest.mark.parametrize("name", ["neumann-cube", "dirichlet-variable", "fgm", "cylinder-mixed"])
def test_spectrum_non_positive_at_15_slow(name, method):
    r = analyse(cpsph.load_case(name, n=15, method=method))
    assert r["max_real"] <= 1e-12 * r["spectral_radius"], r["rightmost"][:2]


def test_neumann_cube_first_mode_decay_rate():
    """The slowest non-constant mode of T_t = Lap T on [0, pi]^3 with zero flux decays at rate 1 (cos x)."""
    for method, tol in (("taylor2", 0.03), ("taylor4", 1e-3)):
        r = spectrum_at("neumann-cube", 11, method)
        assert abs(r["rightmost"][1][0] + 1.0) < tol, (method, r["rightmost"][1])


def test_taylor2_exact_in_space_on_the_quadratic_solution():
    """dirichlet-variable: T = x^2 + y^2 + z^2 + sin(10 t) is quadratic, so taylor2's error is the time error."""
    coarse = cpsph.run(cpsph.load_case("dirichlet-variable", n=9, method="taylor2", dt=2e-4, t_end=0.1, outputs=(0.1,)))
    fine = cpsph.run(cpsph.load_case("dirichlet-variable", n=9, method="taylor2", dt=1e-4, t_end=0.1, outputs=(0.1,)))
    e_coarse, e_fine = coarse.errors[-1]["e2"], fine.errors[-1]["e2"]
    assert e_fine < 1e-7
    assert 3.0 < e_coarse / e_fine < 5.0  # second order in time, nothing left of space


@pytest.mark.slow  # 80 s: fgm to t = 1 with both moment schemes (make test-all; the layers of taylor4's fits on fgm are checked above)
def test_fgm_central_moment_convection_is_stable_and_accurate():
    """The case where central convection fails for the two-pass scheme (fo-ssph): both fits stay accurate."""
    for method in MOMENT_METHODS:
        r = cpsph.run(cpsph.load_case("fgm", n=15, method=method, t_end=1.0, outputs=(1.0,)))
        assert r.status == "ok"
        assert r.errors[-1]["max_abs_error"] < 0.01, (method, r.errors[-1])


def test_taylor4_beats_taylor2_on_the_cylinder():
    errors = {}
    for method in MOMENT_METHODS:
        r = cpsph.run(cpsph.load_case("cylinder-mixed", n=15, method=method, t_end=0.05, outputs=(0.05,)))
        assert r.status == "ok"
        errors[method] = r.errors[-1]["e2"]
    assert errors["taylor4"] < errors["taylor2"] < 0.05


def test_blend_is_refused_for_taylor():
    with pytest.raises(CaseError, match="run.sigma"):
        cpsph.load_case("dirichlet-constant", n=11, method="taylor2", sigma=0.03)


def test_taylor4_falls_back_to_quadratics_where_the_quartic_fit_is_ill_conditioned():
    """h = 0.5 d0: 18 neighbours for 34 unknowns; every row keeps the quadratic fit, still exact for quadratics."""
    case = cpsph.load_case("neumann-cube", n=9, method="taylor4", h_factor=0.5)
    p, nb, w, used, row = _weights(case)
    assert np.all(used == 2)
    low = np.all(p.x < np.pi / 2, axis=1)
    T = p.x[:, 0] ** 2 + 3 * p.x[:, 1] ** 2 - p.x[:, 2] ** 2
    L, _ = _apply(w, nb, row, T)
    np.testing.assert_allclose(L[low], 6.0, rtol=1e-9)


def test_curved_zero_flux_face_by_constraint_rows():
    """A cylinder with every face zero-flux: the side is curved (constraint rows), the caps are mirrored.

    The constant mode is the only neutral one, and the slowest decaying mode is the axial cos(pi z / 2),
    eigenvalue -(k/c)(pi/2)^2 = -12.34."""
    case = cpsph.load_case("cylinder-mixed", n=11)
    case = case.replace(boundary={"default": case.boundary["top"]})
    for method in MOMENT_METHODS:
        r = analyse(case.replace(method=method))
        assert r["max_real"] <= 1e-12 * r["spectral_radius"]
        assert r["rightmost"][1][0] == pytest.approx(-5 * (np.pi / 2) ** 2, rel=0.03)
