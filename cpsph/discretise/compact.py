"""The compact Laplacian of the stabilising blend ``(1 - sigma) L_twopass + sigma L_compact``.

Why: the two-pass Laplacian is wide (two supports) and nearly blind to the checkerboard mode on a lattice
(the corrected gradient of a checkerboard vanishes in the interior), and near the faces it has eigenvalues
with positive real part (docs/method.md section 5). A compact operator over the nearest shell of neighbours
sees the checkerboard at full strength (on a lattice it is the 7-point Laplacian's worst mode) and
damps it; blending a few percent of it moves the spectrum into the left half-plane.

What, on any particle layout: for particle i take the neighbours within ``1.8 d0`` (on a lattice the 6 face
and 12 edge neighbours), base weights ``lambda_ij = W(r_ij, 0.6 d0) / r_ij^2 > 0`` (the quintic kernel of
:mod:`cpsph.discretise.kernels`, support ``1.8 d0``), and find the weights ``l_ij`` closest to them, in the metric
``sum_j l_ij^2 / lambda_ij``, that make ``sum_j l_ij (T_j - T_i)`` exact for every quadratic:

.. math::

    \\min \\sum_j \\frac{l_{ij}^2}{\\lambda_{ij}} \\quad \\text{s.t.} \\quad
    \\sum_j l_{ij} P(x_{ji}) = (0, 0, 0, 2, 2, 2, 0, 0, 0), \\qquad
    l_{ij} = \\lambda_{ij} P(x_{ji})^T (A \\Lambda A^T)^{-1} b,

P the nine monomials of degree 1 and 2 (in units of d0). This is the moment (Taylor) construction of
Liu & Liu (2003, section 6.3) and of the taylor2 operator (docs/method.md section 8), restricted to the nearest
shell and regularised towards positive weights: on a lattice interior it is a positive graph Laplacian
(an M-matrix row, Gershgorin puts its eigenvalues in the left half-plane), on the cylinder's rings it
corrects the anisotropy of the shell, and it is second-order consistent everywhere, so the blend keeps the
scheme's order. Zero-flux faces (flat): the neighbours are mirrored across the tangent plane of each Neumann
face the particle lies on (mirror ghosts, T_ghost = T_j; Randles & Libersky 1996), the conditions are
imposed on the augmented set and the ghosts' weights are folded back onto their originals. Where the
nine-moment system is singular (too few neighbours), the base weights scaled to reproduce ``Lap |x|^2 = 6``
are used. Dirichlet particles get no row (they are not evolved).
"""

from __future__ import annotations

import numpy as np
from numba import prange

from ..config import njit
from .kernels import quintic_w

REACH = 1.8  # compact radius in spacings (support of the quintic with h = 0.6 d0)
MAX_IMAGES = 8  # a box corner: three mirrors


@njit(parallel=True)
def _compact_weights(indptr, indices, x, d0, normals, n_normals, rows_active):
    """Per-row weights over the full CSR (0 outside the compact shell and on inactive rows)."""
    n = len(indptr) - 1
    out = np.zeros(len(indices))
    rc = REACH * d0 * (1 - 1e-9)
    for i in prange(n):
        if not rows_active[i]:
            continue
        start, stop = indptr[i], indptr[i + 1]
        m = stop - start
        pts = np.zeros((m * MAX_IMAGES, 3))
        owner = np.zeros(m * MAX_IMAGES, dtype=np.int64)
        lam = np.zeros(m * MAX_IMAGES)
        count = 0
        for p in range(start, stop):
            j = indices[p]
            dx, dy, dz = (x[j, 0] - x[i, 0]) / d0, (x[j, 1] - x[i, 1]) / d0, (x[j, 2] - x[i, 2]) / d0
            r = np.sqrt(dx * dx + dy * dy + dz * dz)
            if r * d0 >= rc:
                continue
            pts[count, 0], pts[count, 1], pts[count, 2] = dx, dy, dz
            owner[count] = p
            lam[count] = quintic_w(r, 0.6) / (r * r)
            count += 1
        # mirror ghosts across each zero-flux face through x_i (images of images give the corners)
        for f in range(n_normals[i]):
            nx, ny, nz = normals[i, f, 0], normals[i, f, 1], normals[i, f, 2]
            base = count
            for k in range(base):
                s = pts[k, 0] * nx + pts[k, 1] * ny + pts[k, 2] * nz
                if s < -1e-9:
                    pts[count, 0] = pts[k, 0] - 2 * s * nx
                    pts[count, 1] = pts[k, 1] - 2 * s * ny
                    pts[count, 2] = pts[k, 2] - 2 * s * nz
                    owner[count] = owner[k]
                    lam[count] = lam[k]
                    count += 1
        if count == 0:
            continue
        # M = A Lambda A^T over the nine monomials; solve M mu = b
        P = np.empty((count, 9))
        for k in range(count):
            a, b, c = pts[k, 0], pts[k, 1], pts[k, 2]
            P[k, 0], P[k, 1], P[k, 2] = a, b, c
            P[k, 3], P[k, 4], P[k, 5] = a * a, b * b, c * c
            P[k, 6], P[k, 7], P[k, 8] = a * b, a * c, b * c
        M = np.zeros((9, 9))
        for k in range(count):
            for u in range(9):
                for v in range(9):
                    M[u, v] += lam[k] * P[k, u] * P[k, v]
        rhs = np.zeros(9)
        rhs[3] = rhs[4] = rhs[5] = 2.0
        ok = True
        # condition check through the smallest pivot of a Cholesky factorisation (M is SPD when it is regular)
        L = np.zeros((9, 9))
        scale = 0.0
        for u in range(9):
            scale = max(scale, M[u, u])
        for u in range(9):
            s = M[u, u]
            for v in range(u):
                s -= L[u, v] * L[u, v]
            if s <= 1e-10 * scale:
                ok = False
                break
            L[u, u] = np.sqrt(s)
            for w in range(u + 1, 9):
                t = M[w, u]
                for v in range(u):
                    t -= L[w, v] * L[u, v]
                L[w, u] = t / L[u, u]
        if ok:
            y = np.zeros(9)
            for u in range(9):
                t = rhs[u]
                for v in range(u):
                    t -= L[u, v] * y[v]
                y[u] = t / L[u, u]
            mu = np.zeros(9)
            for u in range(8, -1, -1):
                t = y[u]
                for v in range(u + 1, 9):
                    t -= L[v, u] * mu[v]
                mu[u] = t / L[u, u]
            for k in range(count):
                weight = 0.0
                for u in range(9):
                    weight += P[k, u] * mu[u]
                out[owner[k]] += lam[k] * weight / (d0 * d0)
        else:
            total = 0.0
            for k in range(count):
                total += lam[k] * (pts[k, 0] ** 2 + pts[k, 1] ** 2 + pts[k, 2] ** 2)
            for k in range(count):
                out[owner[k]] += lam[k] * 6.0 / total / (d0 * d0)
    return out


def compact_csr(indptr, indices, weights):
    """Keep the nonzero weights: a compact CSR (indptr, indices, weights) over the same columns."""
    keep = weights != 0.0
    counts = np.add.reduceat(keep, indptr[:-1]) if len(indices) else np.zeros(len(indptr) - 1, dtype=np.int64)
    counts = np.where(np.diff(indptr) > 0, counts, 0)
    new_ptr = np.zeros(len(indptr), dtype=np.int64)
    np.cumsum(counts, out=new_ptr[1:])
    return new_ptr, indices[keep], weights[keep]


def compact_laplacian(indptr, indices, x, d0, normals, n_normals, rows_active):
    """The compact corrected Laplacian as CSR weights: ``(L T)_i = sum_j l_ij (T_j - T_i)``."""
    w = _compact_weights(indptr, indices, x, d0, normals, n_normals, rows_active)
    return compact_csr(indptr, indices, w)
