"""Two-point fluxes between the dual cells of a box lattice: the conservative scheme's pair weights where
the particles are a whole rectilinear lattice (arrays in, arrays out; docs/method.md, section 8c).

On a box lattice every particle is a node of the planes ``x_i, y_j, z_l``, and its dual cell is the box
of its trapezoidal widths ``w_x w_y w_z`` (its quadrature volume ``V``; half a spacing at a face). Two
nodes adjacent along axis ``a`` share one face of their cells, of area ``A_ij = prod_{b != a} w_b``, and
the pair weight is that face's conductance,

.. math::

    a_{ij} = \\frac{k_a A_{ij}}{|x_j - x_i|}, \\qquad a_{ij} = 0 \\text{ for every other pair}

(``k_a`` the conductivity along the axis: k, or ``K_aa`` of a diagonal tensor). These weights meet the
conditions that :mod:`cpsph.discretise.conservative` imposes by least norm, exactly and without a solve:

.. math::

    \\sum_j a_{ij} x_{ji} = k (A_+ - A_-) e_a = -k S_i, \\qquad
    \\sum_j a_{ij} \\frac{x_{ji} x_{ji}^T}{2} = \\mathrm{diag}(k_a w_a \\prod_{b \\ne a} w_b) = V_i K,

because a dual cell's faces are its patches where it meets the box's faces (``S_i`` their area vector)
and each pair lies along an axis. So the operator is conservative, symmetric in the ``V rho c`` inner
product, exact for linear fields, second order, and an M-matrix: every coupling is positive, so the
steady field obeys the discrete maximum principle. It is the 7-point finite-volume Laplacian (Q1 with
lumped mass on the lattice): the one stencil per lattice class that the least-norm weights reach only
through a global solve.
"""

from __future__ import annotations

import numpy as np
from numba import prange

from ..config import njit

LATTICE_TOLERANCE = 1e-9  # of d0: an offset component below this is zero (a pair along an axis)


def lattice_pairs(shape: tuple) -> tuple[np.ndarray, np.ndarray]:
    """(indptr, indices): the CSR lists of each node's neighbours along the axes (at most 6, sorted) on a
    lattice of ``shape = (nx, ny, nz)`` numbered x fastest (:class:`cpsph.discretise.particles.Particles`)."""
    nx, ny, nz = shape
    N = nx * ny * nz
    idx = np.arange(N, dtype=np.int64)
    i, j, l = idx % nx, (idx // nx) % ny, idx // (nx * ny)
    cols = []
    for step, on in ((-nx * ny, l > 0), (-nx, j > 0), (-1, i > 0), (1, i < nx - 1), (nx, j < ny - 1),
                     (nx * ny, l < nz - 1)):  # fmt: skip
        cols.append(np.where(on, idx + step, -1))
    C = np.column_stack(cols)  # ascending offsets: each row's columns sorted
    keep = C >= 0
    indptr = np.concatenate([[0], np.cumsum(keep.sum(axis=1))]).astype(np.int64)
    return indptr, C[keep]


@njit(parallel=True)
def cell_couplings(indptr, indices, x, widths, k_axes, d0):
    """a per CSR entry: ``k_a A_ij / |x_ji|`` for the pairs along axis a, 0 for the others.

    ``widths`` (N, 3) each node's trapezoidal widths (its dual cell), ``k_axes`` (N, 3) its conductivity along
    each axis; the face's conductivity is the harmonic mean of the two ends' (equal for a constant k)."""
    out = np.zeros(len(indices))
    tol = LATTICE_TOLERANCE * d0
    for i in prange(len(indptr) - 1):
        for e in range(indptr[i], indptr[i + 1]):
            j = indices[e]
            axis, count, gap = 0, 0, 0.0
            for q in range(3):
                dq = abs(x[j, q] - x[i, q])
                if dq > tol:
                    axis, count, gap = q, count + 1, dq
            if count == 1:
                area = 1.0
                for q in range(3):
                    if q != axis:
                        area *= widths[i, q]
                ki, kj = k_axes[i, axis], k_axes[j, axis]
                out[e] = 2.0 * ki * kj / (ki + kj) * area / gap
    return out


@njit(parallel=True)
def _moments(indptr, indices, x, a, d0):
    """Per row: ``sum_j a_ij x_ji / d0`` (3) and ``sum_j a_ij x_ji x_ji^T / (2 d0^2)`` (xx, yy, zz, xy, xz, yz)."""
    n = len(indptr) - 1
    out = np.zeros((n, 9))
    for i in prange(n):
        for e in range(indptr[i], indptr[i + 1]):
            j = indices[e]
            d = (x[j] - x[i]) / d0
            w = a[e]
            out[i, 0] += w * d[0]
            out[i, 1] += w * d[1]
            out[i, 2] += w * d[2]
            out[i, 3] += 0.5 * w * d[0] * d[0]
            out[i, 4] += 0.5 * w * d[1] * d[1]
            out[i, 5] += 0.5 * w * d[2] * d[2]
            out[i, 6] += 0.5 * w * d[0] * d[1]
            out[i, 7] += 0.5 * w * d[0] * d[2]
            out[i, 8] += 0.5 * w * d[1] * d[2]
    return out


def moment_residual(indptr, indices, x, a, free, target, second, d0) -> float:
    """max over the free rows of ``|B a - r|`` relative to max ``|r|`` (the measure of
    :func:`cpsph.discretise.conservative.correct`): the first moments ``sum_j a_ij x_ji = target`` ((N, 3))
    and the second ``sum_j a_ij x_ji x_ji^T / 2 = second`` ((N, 6): xx, yy, zz, xy, xz, yz), in the
    conditions' scaling (x / d0)."""
    mom = _moments(indptr, np.asarray(indices, dtype=np.int64), np.ascontiguousarray(x, dtype=float), a, d0)
    r = np.concatenate([target / d0, second / d0**2], axis=1)[free]
    scale = max(float(np.abs(r).max(initial=0.0)), 1e-300)
    return float(np.abs(mom[free] - r).max(initial=0.0)) / scale


def quadrant_couplings(indptr, indices, x, planes, k_at, d0) -> np.ndarray:
    """a per CSR entry where k differs from cell to cell of the lattice or varies: the face between two axis
    neighbours is four quadrants (fewer at the box's faces), each the end of one lattice cell, and

    .. math:: a_{ij} = \\sum_q \\frac{k_q A_q}{|x_j - x_i|}, \\qquad A_q = \\frac{g_b}{2} \\frac{g_c}{2},

    with ``g_b, g_c`` the gaps to the next planes on the quadrant's sides and ``k_q`` the conductivity
    (``k_at``: points (m, 3) -> (m,)) at the quadrant's centre, inside its cell. Where every interface lies on
    the lattice's planes (material boxes: :func:`cpsph.discretise.particles.box_axes` puts their faces on
    them) each cell is one material, and the two-point fluxes are exact for the field that is linear in
    each material with the normal flux continuous across the plane: across it, ``k_A g_A = k_B g_B``
    balances; along it, the quadrants of both sides conduct in parallel. A k that varies is taken at the
    quadrants' centres (a 2 x 2 rule on the face: exact for a linear k), so the first moments' ``V grad k``
    holds to O(d0^2). ``planes``: the lattice's coordinates per axis. One constant k:
    :func:`cell_couplings` (the same weights, faster)."""
    n = len(indptr) - 1
    rows = np.repeat(np.arange(n, dtype=np.int64), np.diff(indptr))
    cols = np.asarray(indices, dtype=np.int64)
    d = x[cols] - x[rows]
    along = np.abs(d) > LATTICE_TOLERANCE * d0
    axis = np.argmax(along, axis=1)
    single = along.sum(axis=1) == 1
    below, above = np.zeros((n, 3)), np.zeros((n, 3))  # each node's gaps to the planes below and above
    for b in range(3):
        c = np.asarray(planes[b], dtype=float)
        idx = np.clip(np.searchsorted(0.5 * (c[:-1] + c[1:]), x[:, b]), 0, len(c) - 1)
        below[:, b] = np.where(idx > 0, c[idx] - c[np.maximum(idx - 1, 0)], 0.0)
        above[:, b] = np.where(idx < len(c) - 1, c[np.minimum(idx + 1, len(c) - 1)] - c[idx], 0.0)
    out = np.zeros(len(rows))
    mid = 0.5 * (x[rows] + x[cols])
    gap = np.abs(d[np.arange(len(rows)), axis])
    for a in range(3):
        on = np.flatnonzero(single & (axis == a))
        if not len(on):
            continue
        b, c = [q for q in range(3) if q != a]
        for sb in (-1.0, 1.0):
            for sc in (-1.0, 1.0):
                gb = (below if sb < 0 else above)[rows[on], b]
                gc = (below if sc < 0 else above)[rows[on], c]
                area = 0.25 * gb * gc
                has = area > 0
                centre = mid[on[has]].copy()
                centre[:, b] += sb * 0.25 * gb[has]
                centre[:, c] += sc * 0.25 * gc[has]
                out[on[has]] += k_at(centre) * area[has] / gap[on[has]]
    return out
