"""Patch tests of the operators on every layout (boundary particles included) and a plain O(N^2) comparison."""

import naive
import numpy as np
import pytest

import cpsph
from cpsph.discretise import operators as op

G = np.array([0.7, -1.3, 2.1])


def linear(x):
    return 0.4 + x @ G


def test_corrected_gradient_is_exact_for_linear_fields(layout):
    q = layout.gradient(linear(layout.x))
    np.testing.assert_allclose(q, np.broadcast_to(G, q.shape), rtol=0, atol=1e-10 * np.abs(G).max())


@pytest.mark.parametrize("mode", [op.CENTRAL, op.CONSISTENT])
def test_convection_is_exact_for_linear_fields(layout, mode):
    rng = np.random.default_rng(1)
    a = rng.uniform(-2, 2, (len(layout.x), 3))  # both signs of every component
    a[rng.random(a.shape) < 0.2] = 0.0
    c = op.convection_weights(layout.x, layout.nb, layout.V, layout.h, layout.w, a, mode)
    np.testing.assert_allclose(layout.apply(c, linear(layout.x)), a @ G, atol=1e-9)


@pytest.mark.parametrize("mode", [op.CENTRAL, op.CONSISTENT, op.LITERAL])
def test_convection_weights_equal_the_per_axis_construction(layout, mode):
    """The one-pass kernel against the construction it replaced: per axis, the one-sided corrected weights
    of :func:`cpsph.discretise.operators._corrected_weights` (central where the one-sided A is singular)."""
    x, nb = layout.x, layout.nb
    rng = np.random.default_rng(2)
    a = rng.uniform(-2, 2, (len(x), 3))
    a[rng.random(a.shape) < 0.2] = 0.0
    row = np.repeat(np.arange(len(x)), np.diff(nb.indptr))
    up = x[nb.indices] - x[row]
    expected = np.zeros(nb.nnz)
    for axis in range(3):
        sign = np.sign(a[:, axis])
        upwind = sign[row] * up[:, axis] > 1e-9 * layout.h
        if mode == op.CENTRAL:
            expected += a[row, axis] * layout.w[:, axis]
        elif mode == op.LITERAL:
            expected += np.where(upwind, a[row, axis] * layout.w[:, axis], 0.0)
        else:
            w_side, ok = op._corrected_weights(nb.indptr, nb.indices, x, layout.V, layout.h, axis, sign)
            expected += a[row, axis] * np.where(ok[row], w_side[:, axis], layout.w[:, axis])
    c = op.convection_weights(x, nb, layout.V, layout.h, layout.w, a, mode)
    np.testing.assert_allclose(c, expected, rtol=1e-13, atol=1e-13 * np.abs(expected).max())


def test_consistent_upwind_uses_only_the_upwind_side(layout):
    x, nb = layout.x, layout.nb
    a = np.zeros((len(x), 3))
    a[:, 2] = 1.0
    c = op.convection_weights(x, nb, layout.V, layout.h, layout.w, a, op.CONSISTENT)
    row = np.repeat(np.arange(len(x)), np.diff(nb.indptr))
    dz = x[nb.indices, 2] - x[row, 2]
    top = layout.p.faces.get("zmax", layout.p.faces.get("top"))
    interior_rows = ~top[row]  # on the top face there is nothing above: the central weight is used
    assert np.all(c[interior_rows & (dz <= 0)] == 0.0)
    assert np.any(c[interior_rows & (dz > 0)] != 0.0)


def test_literal_upwind_returns_about_half_the_derivative(layout_factory):
    lay = layout_factory(cpsph.load_case("dirichlet-constant", n=15))
    a = np.zeros((len(lay.x), 3))
    a[:, 0] = 1.0
    c = op.convection_weights(lay.x, lay.nb, lay.V, lay.h, lay.w, a, op.LITERAL)
    d = lay.apply(c, lay.x[:, 0])
    interior = np.all((lay.x > 0.3) & (lay.x < 0.7), axis=1)
    np.testing.assert_allclose(d[interior], 0.5, atol=1e-10)  # the paper's text: A from all, sum over half


def test_two_pass_laplacian_exact_for_quadratic_in_the_interior(layout_factory):
    lay = layout_factory(cpsph.load_case("dirichlet-constant", n=19))
    x = lay.x
    T = 1 + x[:, 0] ** 2 - 2 * x[:, 1] ** 2 + 3 * x[:, 2] ** 2 + x[:, 0] * x[:, 1] - 0.5 * x[:, 1] * x[:, 2]
    exact = 2 - 4 + 6
    d0 = lay.p.d0
    # exact where both passes see a symmetric neighbourhood: two supports (2 x 3.3 d0) from every face
    far = np.all((x > 7 * d0 - 1e-9) & (x < 1 - 7 * d0 + 1e-9), axis=1)
    assert far.sum() > 0
    np.testing.assert_allclose(lay.laplacian(T)[far], exact, atol=1e-9)


def test_sph_laplacian_of_quadratic_in_the_interior(layout_factory):
    lay = layout_factory(cpsph.load_case("dirichlet-constant", n=19))
    x = lay.x
    e = op.sph_weights(x, lay.nb, lay.V, lay.h, np.ones(len(x)), np.zeros((len(x), 3)))
    L = lay.apply(e, (x**2).sum(axis=1))
    far = np.all((x > 0.35) & (x < 0.65), axis=1)
    # Brookshaw's form is consistent on a uniform lattice only up to its eta^2 regularisation and lattice sums
    np.testing.assert_allclose(L[far], 6.0, rtol=0.03)


@pytest.fixture(scope="module")
def small():
    case = cpsph.load_case("dirichlet-constant", n=8, jitter=0.2, seed=5)
    from conftest import Layout

    lay = Layout(case)
    lay.nbrs = naive.neighbour_lists(lay.x, lay.h)
    return lay


def test_fast_neighbours_and_volumes_match_naive(small):
    for i, js in enumerate(small.nbrs):
        np.testing.assert_array_equal(small.nb.indices[small.nb.indptr[i] : small.nb.indptr[i + 1]], js)
    np.testing.assert_allclose(small.V, naive.volumes(small.x, small.h, small.nbrs), rtol=1e-13)


def test_fast_operators_match_naive(small):
    x, h, nbrs, V = small.x, small.h, small.nbrs, small.V
    T = np.sin(3 * x[:, 0]) * np.exp(x[:, 1]) + x[:, 2] ** 3
    np.testing.assert_allclose(small.gradient(T), naive.corrected_gradient(x, h, nbrs, V, T), rtol=1e-11, atol=1e-11)
    np.testing.assert_allclose(small.laplacian(T), naive.two_pass_laplacian(x, h, nbrs, V, T), rtol=1e-10, atol=1e-9)
    e = op.sph_weights(x, small.nb, V, h, np.ones(len(x)), np.zeros((len(x), 3)))
    np.testing.assert_allclose(small.apply(e, T), naive.sph_laplacian(x, h, nbrs, V, T), rtol=1e-11, atol=1e-9)
    # consistent upwind: for a_z > 0 the z-derivative from the one-sided set above each particle
    a = np.zeros((len(x), 3))
    a[:, 2] = 1.0
    c = op.convection_weights(x, small.nb, V, h, small.w, a, op.CONSISTENT)
    below_top = x[:, 2] < x[:, 2].max() - 1e-9
    ref = naive.corrected_gradient(x, h, nbrs, V, T, side=(2, np.ones(len(x))), rows=np.flatnonzero(below_top))[:, 2]
    np.testing.assert_allclose(small.apply(c, T)[below_top], ref, rtol=1e-10, atol=1e-9)
