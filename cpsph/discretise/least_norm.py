"""The least-norm solve of the conservative weights' conditions: ``(B D B^T) y = r`` by conjugate gradients
through the pairs (arrays in, arrays out; :mod:`cpsph.discretise.conservative` builds B and r).

``B D B^T`` (:class:`cpsph.discretise.conservative.Conditions`, never stored) is symmetric positive
semidefinite; its null space (the motions of :func:`cpsph.discretise.conservative._null_space`, columns
``Y``) is made nonsingular by adding ``alpha Y Y^T``, which changes nothing for ``r`` orthogonal to Y. The
preconditioner is block Jacobi, ``P B^-1 P`` with P the projection off Y (symmetric, as CG needs), the
blocks' eigenvalues floored (:data:`BLOCK_FLOOR`). Dot products are numba loops, not BLAS (threaded BLAS
spins on a shared machine). Measurements: docs/method.md 8a.
"""

from __future__ import annotations

import numpy as np
from numba import prange

from ..config import njit

ITERATIONS = [0]
MAXITER = 1500  # CG iterations per refinement; the second moments beside flux faces can need far more (then: "first")
REFINED = 1e-12  # no refinement once max |M y - r| is below this times max |r| (one CG to 1e-13 gets ~5e-14)


@njit
def _inner(u, v):
    """u . v (a loop, not BLAS: threaded BLAS dot products spin on a shared machine)."""
    s = 0.0
    for q in range(len(u)):
        s += u[q] * v[q]
    return s


@njit(parallel=True)
def _block_solve(inv, v, m):
    """The block-Jacobi step: per free particle, its m x m inverse diagonal block times its part of v."""
    out = np.empty(len(v))
    for f in prange(len(inv)):
        for a in range(m):
            s = 0.0
            for b in range(m):
                s += inv[f, a, b] * v[m * f + b]
            out[m * f + a] = s
    return out


BLOCK_FLOOR = 1e-10  # a diagonal block's eigenvalues below this of its largest are raised to it


def _spd_inverse(blocks):
    """The inverses of the symmetric positive semidefinite blocks (n, m, m), their eigenvalues floored at
    :data:`BLOCK_FLOOR` of each block's largest: a block whose rows its pairs barely span (a particle with
    few neighbours in some direction) would otherwise make the preconditioner indefinite in round-off,
    and CG diverge."""
    lam, vec = np.linalg.eigh(blocks)
    lam = np.maximum(lam, BLOCK_FLOOR * lam[:, -1:])
    return np.einsum("nij,nj,nkj->nik", vec, 1.0 / lam, vec)


def _project(Y, v):
    """v less its part in the (orthonormal) columns of Y."""
    if not Y.shape[1]:
        return v
    return v - Y @ np.array([_inner(Y[:, q], v) for q in range(Y.shape[1])])


def _cg(product, precondition, b, rtol, maxiter):
    """Preconditioned conjugate gradients from 0 until ``||r|| <= rtol ||b||`` (2-norms) or ``maxiter``."""
    y = np.zeros(len(b))
    r = b.copy()
    z = precondition(r)
    p = z.copy()
    rz = _inner(r, z)
    stop = rtol * np.sqrt(_inner(b, b))
    for _ in range(maxiter):
        if np.sqrt(_inner(r, r)) <= stop:
            break
        q = product(p)
        alpha = rz / _inner(p, q)
        y += alpha * p
        r -= alpha * q
        z = precondition(r)
        rz, previous = _inner(r, z), rz
        p = z + (rz / previous) * p
        ITERATIONS[0] += 1
    return y


def solve(B, D, r, Y):
    """y with (B D B^T) y = r, y orthogonal to the columns of Y (the null space; r is orthogonal to them): CG
    on the product through the pairs (``B``: :class:`Conditions`, never the stored matrix), preconditioned by
    its m x m diagonal blocks (one per free particle), then refinement while the true residual is above
    ``REFINED`` of r (each refinement a CG on the residual)."""
    m = B.m
    blocks = B.blocks(D)
    inv = _spd_inverse(blocks)
    alpha = float(np.abs(blocks).max())

    def precondition(v):
        return _project(Y, _block_solve(inv, _project(Y, v), m))  # P B^-1 P: symmetric, as CG needs

    normal = B.normal(D)

    def product(v):  # M + alpha Y Y^T with a null space: nonsingular, the same solution for r orthogonal to Y
        out = normal(v)
        return out + alpha * (v - _project(Y, v)) if Y.shape[1] else out

    y = np.zeros(len(r))
    scale = max(float(np.abs(r).max()), 1e-300)
    for _ in range(4):  # CG, then refinement: the attainable accuracy of one run is about eps cond(M)
        res = _project(Y, r - product(y))
        if np.abs(res).max() <= REFINED * scale:
            break
        y += _cg(product, precondition, res, 1e-13, MAXITER)
    return _project(Y, y)
