"""Kernel moments on a lattice (PySPH base/tests/test_kernel.py): zeroth moment 1, gradient moment -1."""

import numpy as np
import pytest

from cpsph.discretise.kernels import quintic_dwdr, quintic_w


def lattice_offsets(d0, reach=4):
    g = np.arange(-reach, reach + 1) * d0
    return np.stack(np.meshgrid(g, g, g, indexing="ij"), axis=-1).reshape(-1, 3)


@pytest.mark.parametrize("h_factor", [1.0, 1.1, 1.3])
def test_zeroth_moment_is_one(h_factor):
    d0 = 0.1
    h = h_factor * d0
    r = np.linalg.norm(lattice_offsets(d0), axis=1)
    total = sum(quintic_w(ri, h) for ri in r) * d0**3
    assert total == pytest.approx(1.0, abs=2e-3)  # a lattice sum, not the integral: 2e-4 measured at h = d0


@pytest.mark.parametrize("h_factor", [1.0, 1.1, 1.3])
def test_gradient_moment_is_minus_identity(h_factor):
    # sum_j V_j x_ij (x) grad_i W_ij = -I, with x_ij = x_i - x_j and grad_i W_ij = W'(r) x_ij / r
    d0 = 0.1
    h = h_factor * d0
    x_ij = -lattice_offsets(d0)
    r = np.linalg.norm(x_ij, axis=1)
    m = np.zeros((3, 3))
    for xi, ri in zip(x_ij, r):
        if ri > 0:
            m += np.outer(xi, quintic_dwdr(ri, h) * xi / ri) * d0**3
    np.testing.assert_allclose(m, -np.eye(3), atol=2e-3)  # 1e-3 measured at h = d0


def test_support_and_derivative():
    h = 0.7
    assert quintic_w(3 * h, h) < 1e-60 and quintic_w(3.001 * h, h) == 0.0 and quintic_w(5 * h, h) == 0.0
    assert quintic_dwdr(0.0, h) == pytest.approx(0.0, abs=1e-12)
    for r in (0.3, 0.9, 1.6, 2.2, 2.9):
        eps = 1e-6
        fd = (quintic_w(r * h + eps, h) - quintic_w(r * h - eps, h)) / (2 * eps)
        assert quintic_dwdr(r * h, h) == pytest.approx(fd, rel=1e-6)


def test_normalised_exactly():
    from scipy.integrate import quad

    h = 0.37
    total = sum(quad(lambda r: 4 * np.pi * r * r * quintic_w(r, h), a * h, (a + 1) * h)[0] for a in range(3))
    assert total == pytest.approx(1.0, abs=1e-12)


def test_normalisation_constant_is_the_documented_one():
    import cpsph.discretise.kernels as kernels

    h = 0.37
    assert quintic_w(0.0, h) == pytest.approx((3**5 - 6 * 2**5 + 15) / (120 * np.pi * h**3), rel=1e-14)
    assert "\\frac{1}{120 \\pi h^3}" in kernels.__doc__
