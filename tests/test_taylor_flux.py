"""taylor2/taylor4 with inhomogeneous Neumann data ``n . grad T = g``: the affine coefficients of
``moment_weights(..., affine=True)`` for mirror planes (images carry ``2 s g``) and for constraint rows."""

import numpy as np
import pytest

from cpsph.discretise import operators as op
from cpsph.discretise import taylor
from cpsph.discretise.kernels import SUPPORT

N = 9  # 9^3 lattice on [0, 1]^3
D0 = 1.0 / (N - 1)
H = 1.1 * D0
# mirror planes n . x = c (outward n): x = 0, y = 1, z = 0; they meet at the corner (0, 1, 0)
PLANE_N = np.array([[-1.0, 0.0, 0.0], [0.0, 1.0, 0.0], [0.0, 0.0, -1.0]])
PLANE_C = np.array([0.0, 1.0, 0.0])


def _lattice(jitter=0.0, seed=0):
    g = np.arange(N) * D0
    x = np.stack(np.meshgrid(g, g, g, indexing="ij"), axis=-1).reshape(-1, 3)
    if jitter:
        x = np.clip(x + jitter * D0 * np.random.default_rng(seed).uniform(-1, 1, x.shape), 0.0, 1.0)
    return x


def _weights(x, degree, planes=3, cons=None, affine=True):
    """Weights and affine coefficients with the first ``planes`` planes; ``cons``: (n_cons, cons_n) or None."""
    nb = op.find_neighbours(x, SUPPORT * H)
    V = np.full(len(x), D0**3)
    deg = np.full(len(x), degree, dtype=np.int64)
    n_cons, cons_n = cons if cons is not None else (np.zeros(len(x), dtype=np.int64), np.zeros((len(x), 3, 3)))
    out = taylor.moment_weights(x, nb, V, H, deg, PLANE_N[:planes], PLANE_C[:planes], cons_n, n_cons, affine=affine)
    row = np.repeat(np.arange(len(x)), np.diff(nb.indptr))
    return nb, row, out


def _apply(w, nb, row, T):
    d = T[nb.indices] - T[row]
    lap = np.bincount(row, w[:, 0] * d, minlength=len(T))
    grad = np.column_stack([np.bincount(row, w[:, a] * d, minlength=len(T)) for a in (1, 2, 3)])
    return np.column_stack([lap, grad])  # (N, 4): Laplacian, gradient


def _near(x, planes=3):
    """How many of the first ``planes`` planes are within the support of each point."""
    dist = PLANE_C[:planes] - x @ PLANE_N[:planes].T
    return np.sum(dist < SUPPORT * H, axis=1)


@pytest.mark.parametrize("jitter", [0.0, 0.15])
@pytest.mark.parametrize("degree", [2, 4])
def test_mirror_planes_exact_for_linear_fields_with_prescribed_normal_gradient(degree, jitter):
    x = _lattice(jitter)
    nb, row, (w, used, cond, A_plane, A_cons) = _weights(x, degree)
    assert A_plane.shape == (len(x), 3, 4) and A_cons.shape == (len(x), 3, 4)
    assert A_plane.dtype == np.float64 and np.all(A_cons == 0)
    assert np.all(used > 0)
    near = _near(x)
    for k in (1, 2, 3):  # rows by one plane, by an edge of two, by the corner of three
        assert np.any(near == k)
        if degree == 4:
            assert np.any((near == k) & (used == 4))  # the mirrors keep quartic rows up to the planes
    assert np.abs(A_plane[near == 0]).max() == 0.0
    assert np.abs(A_plane[near > 0, :, 0]).max() > 1.0 / H  # the coefficients matter
    rng = np.random.default_rng(1)
    for _ in range(3):
        a, b = rng.normal(), rng.normal(size=3)
        g = PLANE_N @ b  # n_f . grad T on each plane
        out = _apply(w, nb, row, a + x @ b) + np.einsum("ifc,f->ic", A_plane, g)
        scale = np.linalg.norm(b)
        np.testing.assert_allclose(out[:, 0], 0.0, atol=1e-10 * scale / H)
        np.testing.assert_allclose(out[:, 1:], np.broadcast_to(b, (len(x), 3)), atol=1e-10 * scale)
        # without the affine terms the mirrors impose zero flux: wrong by the flux near the planes
        assert np.abs(_apply(w, nb, row, a + x @ b)[near > 0, 0]).max() > 1e-3 * scale / H


@pytest.mark.parametrize("jitter", [0.0, 0.15])
def test_mirror_planes_taylor2_exact_for_quadratics_with_constant_normal_gradient(jitter):
    """T = x^2 + 3x + y^2 - y/2 + 2z^2 + z: n . grad T is -3 on x = 0, 3/2 on y = 1, -1 on z = 0."""
    x = _lattice(jitter)
    nb, row, (w, used, cond, A_plane, A_cons) = _weights(x, 2)
    X, Y, Z = x.T
    T = X**2 + 3 * X + Y**2 - 0.5 * Y + 2 * Z**2 + Z
    g = np.array([-3.0, 1.5, -1.0])
    exact = np.column_stack([np.full(len(x), 8.0), 2 * X + 3, 2 * Y - 0.5, 4 * Z + 1])
    out = _apply(w, nb, row, T) + np.einsum("ifc,f->ic", A_plane, g)
    np.testing.assert_allclose(out[:, 0], exact[:, 0], atol=1e-9)
    np.testing.assert_allclose(out[:, 1:], exact[:, 1:], atol=1e-10)


def test_mirror_planes_taylor4_exact_for_quartics_with_constant_normal_gradient():
    """Constant n . grad T and vanishing third normal derivative on each plane: quartic rows stay exact."""
    x = _lattice(0.1)
    nb, row, (w, used, cond, A_plane, A_cons) = _weights(x, 4)
    quartic = used == 4
    assert np.any(quartic & (_near(x) == 3))
    X, Y, Z = x.T
    T = X**4 + X**2 + 3 * X + (Y - 1) ** 4 + Y + Z**4 - 2 * Z**2 + 0.5 * Z + X**2 * Z**2
    g = np.array([-3.0, 1.0, -0.5])  # -dT/dx at x = 0, dT/dy at y = 1, -dT/dz at z = 0
    lap = 12 * X**2 + 2 + 12 * (Y - 1) ** 2 + 12 * Z**2 - 4 + 2 * Z**2 + 2 * X**2
    grad = np.column_stack(
        [4 * X**3 + 2 * X + 3 + 2 * X * Z**2, 4 * (Y - 1) ** 3 + 1, 4 * Z**3 - 4 * Z + 0.5 + 2 * X**2 * Z]
    )
    out = _apply(w, nb, row, T) + np.einsum("ifc,f->ic", A_plane, g)
    np.testing.assert_allclose(out[quartic, 0], lap[quartic], atol=1e-8)
    np.testing.assert_allclose(out[quartic, 1:], grad[quartic], atol=1e-9)


def _constraints(x):
    """Constraint rows on the faces x = 1 and y = 1 (no mirrors there): normal (1, 0, 0) and (0, 1, 0), and
    on their edge a third, tilted normal as well (three constraints, independent)."""
    n_cons = np.zeros(len(x), dtype=np.int64)
    cons_n = np.zeros((len(x), 3, 3))
    for axis in (0, 1):
        on = np.flatnonzero(x[:, axis] > 1 - 1e-9)
        cons_n[on, n_cons[on], axis] = 1.0
        n_cons[on] += 1
    edge = np.flatnonzero(n_cons == 2)
    cons_n[edge, 2] = np.array([1.0, 1.0, 0.3]) / np.linalg.norm([1.0, 1.0, 0.3])
    n_cons[edge] = 3
    return n_cons, cons_n


@pytest.mark.parametrize("planes", [0, 1])
@pytest.mark.parametrize("degree", [2, 4])
def test_constraint_rows_exact_for_linear_fields_with_prescribed_normal_gradient(degree, planes):
    """n . grad T = g at constraint rows (alone, and with the mirror plane x = 0 at the same rows)."""
    x = _lattice()
    n_cons, cons_n = _constraints(x)
    nb, row, (w, used, cond, A_plane, A_cons) = _weights(x, degree, planes=planes, cons=(n_cons, cons_n))
    assert A_plane.shape == (len(x), planes, 4)
    assert all(np.any(n_cons == k) for k in (1, 3))
    assert np.all(A_cons[n_cons == 0] == 0) and np.all(A_cons[n_cons == 1, 1:] == 0)
    rng = np.random.default_rng(2)
    for _ in range(3):
        a, b = rng.normal(), rng.normal(size=3)
        out = _apply(w, nb, row, a + x @ b)
        out += np.einsum("irc,ir->ic", A_cons, cons_n @ b)  # g_r = n_r . b (zero normals beyond n_cons)
        out += np.einsum("ifc,f->ic", A_plane, PLANE_N[:planes] @ b)
        scale = np.linalg.norm(b)
        np.testing.assert_allclose(out[:, 0], 0.0, atol=1e-10 * scale / H)
        np.testing.assert_allclose(out[:, 1:], np.broadcast_to(b, (len(x), 3)), atol=1e-10 * scale)


def test_constraint_rows_taylor2_exact_for_quadratics_given_their_normal_gradient():
    """The constraint holds at the particle only: any quadratic, with g = n . grad T(x_i), is reproduced."""
    x = _lattice(0.1)
    n_cons, cons_n = _constraints(x)
    nb, row, (w, used, cond, A_plane, A_cons) = _weights(x, 2, planes=0, cons=(n_cons, cons_n))
    X, Y, Z = (x - 0.3).T
    T = X**2 - 2 * X * Y + 0.5 * Y**2 + X * Z + 3 * Z**2 + X - Y
    grad = np.column_stack([2 * X - 2 * Y + Z + 1, -2 * X + Y - 1, X + 6 * Z])
    out = _apply(w, nb, row, T) + np.einsum("irc,ir->ic", A_cons, np.einsum("irk,ik->ir", cons_n, grad))
    np.testing.assert_allclose(out[:, 0], 2 + 1 + 6, atol=1e-9)
    np.testing.assert_allclose(out[:, 1:], grad, atol=1e-10)


@pytest.mark.parametrize("degree", [2, 4])
def test_affine_false_is_bit_identical(degree):
    x = _lattice(0.1)
    cons = _constraints(x)
    _, _, plain = _weights(x, degree, planes=2, cons=cons, affine=False)
    _, _, full = _weights(x, degree, planes=2, cons=cons, affine=True)
    assert len(plain) == 3 and len(full) == 5
    for a, b in zip(plain, full[:3]):
        assert a.dtype == b.dtype and np.array_equal(a, b)
