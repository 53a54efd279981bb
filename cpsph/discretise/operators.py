"""Neighbour lists, per-pair weights and the particle operators (numba; arrays in, arrays out).

Notation (paper section 3.1): ``x_ji = x_j - x_i``, ``W_ij = W(|x_ij|, h)``, ``V_j = 1/pd_j`` with
``pd_j = sum_k W_jk`` (self included) the number density, or ``V_j = d0^3``.

Corrected first-order gradient (FO-SSPH; paper eq. 5), exact for linear fields at every particle:

.. math::

    (\\nabla T)_i = A_i^{-1} \\sum_j (T_j - T_i) V_j W_{ij} x_{ji}, \\qquad
    A_i = \\sum_j V_j W_{ij} x_{ji} x_{ji}^T,

so the weights ``w_ij = A_i^{-1} V_j W_ij x_ji`` depend on positions only and are computed once.
Two-pass Laplacian (paper eq. 6, second term): ``q = grad T``, then ``Lap T_i = sum_j (q_j - q_i) . w_ij``.

Convection ``a . grad T`` with ``a = grad k / (rho c)`` fixed in time, folded into one scalar per pair
``c_ij`` so that ``(a . grad T)_i = sum_j (T_j - T_i) c_ij``:

- central: ``c_ij = a_i . w_ij``;
- consistent upwind (cpsph's default, our reading of eq. 6): for each axis alpha with ``a_i^alpha != 0`` the
  derivative uses only the neighbours on the upwind side ``sign(a_i^alpha) x_ji^alpha > 0``, with the
  correction matrix built from that same one-sided set, so the one-sided gradient is still exact for
  linear fields. Where the one-sided set is degenerate (a particle on a face with nothing beyond it),
  the central weight is used for that axis;
- literal upwind (the paper's text): ``A_i`` from all neighbours, the sum over the one-sided ones only.
  It returns about half the derivative (docs/method.md section 2); kept for comparison.

Traditional SPH (Brookshaw 1985; Cleary & Monaghan 1999, eq. 9 with constant k):

.. math::

    (\\nabla^2 T)_i = 2 \\sum_j V_j (T_i - T_j) \\frac{x_{ij} \\cdot \\nabla_i W_{ij}}{r_{ij}^2 + \\eta^2},
    \\qquad \\eta = 0.1 h,

and the uncorrected kernel gradient ``(grad T)_i = sum_j V_j (T_j - T_i) grad_i W_ij`` for convection.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from numba import prange
from scipy.spatial import cKDTree

from ..config import njit
from .kernels import quintic_dwdr, quintic_w

CENTRAL, CONSISTENT, LITERAL = 0, 1, 2
UPWIND_MODES = {"central": CENTRAL, "consistent": CONSISTENT, "literal": LITERAL}


@dataclass(frozen=True)
class Neighbours:
    """CSR neighbour lists without self: the neighbours of i are ``indices[indptr[i]:indptr[i+1]]``, sorted."""

    indptr: np.ndarray  # (N+1,) int64
    indices: np.ndarray  # (nnz,) int64

    @property
    def nnz(self) -> int:
        return len(self.indices)

    @property
    def mean(self) -> float:
        """Mean number of neighbours per particle, self included (the paper's count)."""
        return 1.0 + self.nnz / (len(self.indptr) - 1)


def find_neighbours(x: np.ndarray, radius: float) -> Neighbours:
    """All pairs closer than ``radius`` (scipy's KD-tree, once), as sorted CSR lists."""
    pairs = cKDTree(x).query_pairs(radius * (1 - 1e-12), output_type="ndarray")
    indptr = np.zeros(len(x) + 1, dtype=np.int64)
    np.cumsum(np.bincount(pairs.ravel(), minlength=len(x)), out=indptr[1:])
    return Neighbours(indptr, _csr_from_pairs(pairs[:, 0].copy(), pairs[:, 1].copy(), indptr))


@njit(parallel=True)
def _csr_from_pairs(a, b, indptr):
    """Both directions of the pairs (a, b) scattered into rows (a counting sort), each row then sorted."""
    n = len(indptr) - 1
    fill = indptr[:-1].copy()
    indices = np.empty(indptr[-1], dtype=np.int64)
    for p in range(len(a)):
        i, j = a[p], b[p]
        indices[fill[i]] = j
        fill[i] += 1
        indices[fill[j]] = i
        fill[j] += 1
    for i in prange(n):
        indices[indptr[i] : indptr[i + 1]].sort()
    return indices


def csr_from_rows(i: np.ndarray, j: np.ndarray, n_rows: int) -> Neighbours:
    """CSR lists from (row, column) pairs given once each, columns ascending within a row."""
    indptr = np.zeros(n_rows + 1, dtype=np.int64)
    np.cumsum(np.bincount(i, minlength=n_rows), out=indptr[1:])
    return Neighbours(indptr, _scatter_rows(i.astype(np.int64), j.astype(np.int64), indptr))


@njit(parallel=True)
def _scatter_rows(i, j, indptr):
    fill = indptr[:-1].copy()
    indices = np.empty(indptr[-1], dtype=np.int64)
    for p in range(len(i)):
        indices[fill[i[p]]] = j[p]
        fill[i[p]] += 1
    for r in prange(len(indptr) - 1):
        indices[indptr[r] : indptr[r + 1]].sort()
    return indices


@njit(parallel=True)
def number_density(indptr, indices, x, h):
    """pd_i = sum_j W_ij, self included."""
    n = len(indptr) - 1
    pd = np.empty(n)
    w0 = quintic_w(0.0, h)
    for i in prange(n):
        s = w0
        for p in range(indptr[i], indptr[i + 1]):
            j = indices[p]
            r = np.sqrt((x[j, 0] - x[i, 0]) ** 2 + (x[j, 1] - x[i, 1]) ** 2 + (x[j, 2] - x[i, 2]) ** 2)
            s += quintic_w(r, h)
        pd[i] = s
    return pd


@njit(inline="always")
def _inverse3(a00, a01, a02, a11, a12, a22):
    """Inverse of a symmetric 3x3 matrix and a relative-determinant flag (False when near singular)."""
    c00 = a11 * a22 - a12 * a12
    c01 = a02 * a12 - a01 * a22
    c02 = a01 * a12 - a02 * a11
    c11 = a00 * a22 - a02 * a02
    c12 = a01 * a02 - a00 * a12
    c22 = a00 * a11 - a01 * a01
    det = a00 * c00 + a01 * c01 + a02 * c02
    scale = ((a00 + a11 + a22) / 3.0) ** 3
    ok = scale > 0.0 and det > 1e-10 * scale
    inv = 1.0 / det if ok else 0.0
    return c00 * inv, c01 * inv, c02 * inv, c11 * inv, c12 * inv, c22 * inv, ok


@njit(inline="always")
def _moment_inverse(lo, hi, indices, x, V, h, i, side_axis, s, eps):
    """A_i^-1 (6 entries) and its flag, A_i = sum_j V_j W_ij x_ji x_ji^T over the neighbours lo..hi, or over
    the one-sided set ``s * x_ji[side_axis] > eps`` when ``side_axis >= 0``."""
    a00 = a01 = a02 = a11 = a12 = a22 = 0.0
    for p in range(lo, hi):
        j = indices[p]
        if side_axis >= 0 and s * (x[j, side_axis] - x[i, side_axis]) <= eps:
            continue
        dx, dy, dz = x[j, 0] - x[i, 0], x[j, 1] - x[i, 1], x[j, 2] - x[i, 2]
        vw = V[j] * quintic_w(np.sqrt(dx * dx + dy * dy + dz * dz), h)
        a00 += vw * dx * dx
        a01 += vw * dx * dy
        a02 += vw * dx * dz
        a11 += vw * dy * dy
        a12 += vw * dy * dz
        a22 += vw * dz * dz
    return _inverse3(a00, a01, a02, a11, a12, a22)


@njit(parallel=True)
def _corrected_weights(indptr, indices, x, V, h, side_axis, side_sign):
    """w_ij = A_i^-1 V_j W_ij x_ji over all neighbours, or over the one-sided set side_sign * x_ji[side_axis] > 0.

    side_axis < 0 selects all neighbours; side_sign is per particle (0 there means: skip, weights 0).
    Returns (w, ok): ok[i] is False where A_i is singular (then w is 0 for particle i). ``w`` is stored
    component by component (Fortran order): (x, y, z) interleaved per pair makes LLVM turn the passes' loads
    into gathers (docs/performance.md, the kernels' shapes).
    """
    n = len(indptr) - 1
    w = np.zeros((3, len(indices))).T  # (nnz, 3), each component contiguous: the passes load w[p, a] as vectors
    ok = np.ones(n, dtype=np.bool_)
    eps = 1e-9 * h
    for i in prange(n):
        s = side_sign[i] if side_axis >= 0 else 1.0
        if s == 0.0:
            continue
        b00, b01, b02, b11, b12, b22, good = _moment_inverse(
            indptr[i], indptr[i + 1], indices, x, V, h, i, side_axis, s, eps
        )
        ok[i] = good
        if not good:
            continue
        for p in range(indptr[i], indptr[i + 1]):
            j = indices[p]
            dx, dy, dz = x[j, 0] - x[i, 0], x[j, 1] - x[i, 1], x[j, 2] - x[i, 2]
            if side_axis >= 0 and s * (x[j, side_axis] - x[i, side_axis]) <= eps:
                continue
            vw = V[j] * quintic_w(np.sqrt(dx * dx + dy * dy + dz * dz), h)
            w[p, 0] = vw * (b00 * dx + b01 * dy + b02 * dz)
            w[p, 1] = vw * (b01 * dx + b11 * dy + b12 * dz)
            w[p, 2] = vw * (b02 * dx + b12 * dy + b22 * dz)
    return w, ok


def corrected_gradient_weights(x, nb: Neighbours, V, h):
    """The FO-SSPH weights w_ij (nnz, 3); raises ValueError if some particle has a singular A_i."""
    w, ok = _corrected_weights(nb.indptr, nb.indices, x, V, h, -1, np.ones(len(x)))
    if not ok.all():
        raise ValueError(f"{np.count_nonzero(~ok)} particles have too few neighbours for the corrected gradient")
    return w


def convection_weights(x, nb: Neighbours, V, h, w, a, mode: int):
    """c_ij with (a . grad T)_i = sum_j (T_j - T_i) c_ij; ``mode`` is CENTRAL, CONSISTENT or LITERAL.

    ``x`` holds every point the rows may see (rows first); ``a`` has one row per row of ``nb``. One pass
    over the pairs that builds each row's one-sided A itself and writes only c, not three one-sided (nnz, 3)
    weight arrays and their temporaries (docs/performance.md, the kernels' shapes).
    """
    c = np.zeros(nb.nnz)
    a = np.ascontiguousarray(a, dtype=float)
    _convection_weights(nb.indptr, nb.indices, x, V, h, w, a, mode, c)
    return c


@njit(parallel=True)
def _convection_weights(indptr, indices, x, V, h, w, a, mode, c):
    """c_ij += a_i^alpha w^alpha_ij per axis alpha, w^alpha central (CENTRAL), central on the upwind
    neighbours only (LITERAL), or the one-sided corrected weight (CONSISTENT: A_i from the neighbours with
    sign(a_i^alpha) x_ji^alpha > 0, as :func:`_corrected_weights`; the central weight where that A_i is singular)."""
    eps = 1e-9 * h
    for i in prange(len(indptr) - 1):
        lo, hi = indptr[i], indptr[i + 1]
        for axis in range(3):
            ai = a[i, axis]
            if ai == 0.0:
                continue
            if mode == CENTRAL:
                for p in range(lo, hi):
                    c[p] += ai * w[p, axis]
                continue
            s = 1.0 if ai > 0.0 else -1.0
            if mode == LITERAL:
                for p in range(lo, hi):
                    if s * (x[indices[p], axis] - x[i, axis]) > eps:
                        c[p] += ai * w[p, axis]
                continue
            b00, b01, b02, b11, b12, b22, good = _moment_inverse(lo, hi, indices, x, V, h, i, axis, s, eps)
            if not good:  # degenerate one-sided set: the central weight for this axis
                for p in range(lo, hi):
                    c[p] += ai * w[p, axis]
                continue
            if axis == 0:
                r0, r1, r2 = b00, b01, b02
            elif axis == 1:
                r0, r1, r2 = b01, b11, b12
            else:
                r0, r1, r2 = b02, b12, b22
            for p in range(lo, hi):
                j = indices[p]
                if s * (x[j, axis] - x[i, axis]) <= eps:
                    continue
                dx, dy, dz = x[j, 0] - x[i, 0], x[j, 1] - x[i, 1], x[j, 2] - x[i, 2]
                vw = V[j] * quintic_w(np.sqrt(dx * dx + dy * dy + dz * dz), h)
                c[p] += ai * (vw * (r0 * dx + r1 * dy + r2 * dz))


def sph_weights(x, nb: Neighbours, V, h, kc, a):
    """e_ij with kc_i (Lap T)_i + (a . grad T)_i = sum_j (T_j - T_i) e_ij, traditional SPH (Brookshaw form)."""
    return _sph_weights(nb.indptr, nb.indices, x, V, h, kc, a, (0.1 * h) ** 2)


@njit(parallel=True)
def _sph_weights(indptr, indices, x, V, h, kc, a, eta2):
    n = len(indptr) - 1
    e = np.zeros(len(indices))
    for i in prange(n):
        for p in range(indptr[i], indptr[i + 1]):
            j = indices[p]
            dx, dy, dz = x[i, 0] - x[j, 0], x[i, 1] - x[j, 1], x[i, 2] - x[j, 2]  # x_ij
            r = np.sqrt(dx * dx + dy * dy + dz * dz)
            dw = quintic_dwdr(r, h)
            # Laplacian: 2 V_j (T_i - T_j) r W'(r) / (r^2 + eta^2) = (T_j - T_i) * (-2 V_j r W' / (r^2 + eta^2))
            lap = -2.0 * V[j] * r * dw / (r * r + eta2)
            # gradient: V_j (T_j - T_i) W'(r) x_ij / r
            conv = V[j] * dw / r * (a[i, 0] * dx + a[i, 1] * dy + a[i, 2] * dz)
            e[p] = kc[i] * lap + conv
    return e


# ---- the passes applied every stage -------------------------------------------------------------------


@njit(parallel=True)
def gradient(indptr, indices, w, T, q):
    """q_i = sum_j (T_j - T_i) w_ij."""
    for i in prange(len(indptr) - 1):
        t_i = T[i]
        gx = gy = gz = 0.0
        for p in range(indptr[i], indptr[i + 1]):
            d = T[indices[p]] - t_i
            gx += d * w[p, 0]
            gy += d * w[p, 1]
            gz += d * w[p, 2]
        q[i, 0], q[i, 1], q[i, 2] = gx, gy, gz


@njit(parallel=True)
def gradient_and_scalar(indptr, indices, w, c, T, q, s):
    """q_i = sum_j (T_j - T_i) w_ij and s_i = sum_j (T_j - T_i) c_ij in one pass over the pairs."""
    for i in prange(len(indptr) - 1):
        t_i = T[i]
        gx = gy = gz = acc = 0.0
        for p in range(indptr[i], indptr[i + 1]):
            d = T[indices[p]] - t_i
            gx += d * w[p, 0]
            gy += d * w[p, 1]
            gz += d * w[p, 2]
            acc += d * c[p]
        q[i, 0], q[i, 1], q[i, 2] = gx, gy, gz
        s[i] = acc


@njit(parallel=True)
def scalar(indptr, indices, e, T, out):
    """out_i = sum_j (T_j - T_i) e_ij."""
    for i in prange(len(indptr) - 1):
        t_i = T[i]
        acc = 0.0
        for p in range(indptr[i], indptr[i + 1]):
            acc += (T[indices[p]] - t_i) * e[p]
        out[i] = acc


@njit(parallel=True)
def divergence(indptr, indices, w, q, out):
    """out_i = sum_j (q_j - q_i) . w_ij (the second pass of the two-pass Laplacian)."""
    for i in prange(len(indptr) - 1):
        qx, qy, qz = q[i, 0], q[i, 1], q[i, 2]
        acc = 0.0
        for p in range(indptr[i], indptr[i + 1]):
            j = indices[p]
            acc += (q[j, 0] - qx) * w[p, 0] + (q[j, 1] - qy) * w[p, 1] + (q[j, 2] - qz) * w[p, 2]
        out[i] = acc


@njit
def project(idx, P, q):
    """q_i <- P_i q_i on the Neumann particles (P_i removes the normal components)."""
    for m in range(len(idx)):
        i = idx[m]
        qx, qy, qz = q[i, 0], q[i, 1], q[i, 2]
        for a in range(3):
            q[i, a] = P[m, a, 0] * qx + P[m, a, 1] * qy + P[m, a, 2] * qz
