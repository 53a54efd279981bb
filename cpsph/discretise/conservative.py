"""Conservative pair weights: symmetric couplings corrected to be exact for linear fields (arrays in, arrays out).

The scheme ``conservative`` (docs/method.md) writes the heat balance of particle i as a sum of pairwise
fluxes,

.. math::

    V_i \\rho_i c_i \\frac{dT_i}{dt} = \\sum_j a_{ij} (T_j - T_i) + \\sum_{p \\in i} A_p q_{in,p} + V_i f_i,
    \\qquad a_{ij} = a_{ji},

so ``F_ij = a_ij (T_j - T_i) = -F_ji`` and the total heat ``sum_i V_i rho_i c_i T_i`` changes by the boundary
flows and the sources only, to round-off, on any particle set (Chiu, Wang, Hu & Jameson, "A conservative
mesh-free scheme and generalized framework for conservation laws", SIAM J. Sci. Comput. 34 (2012) A2896).

The weights start from a symmetric kernel coupling (Brookshaw's Laplacian, with the harmonic mean of k),

.. math:: a^0_{ij} = k_{ij} V_i V_j \\frac{2 |W'(r_{ij})|}{r_{ij}}, \\qquad k_{ij} = \\frac{2 k_i k_j}{k_i + k_j},

and add the least-norm symmetric correction ``delta`` (one unknown per unordered pair, weighted by ``a0``)
that makes each free particle's first moments

.. math:: \\sum_j a_{ij} (x_j - x_i) = -k_i S_i + V_i \\nabla k_i,

with ``S_i = sum_p A_p n_p`` over the particle's patches on non-Dirichlet faces (0 inside). A linear field
``T = c + b . x`` then has ``sum_j a_ij (T_j - T_i) + k_i b . S_i = V_i grad k_i . b``: with constant k the
flux patches' exact ``q_in = k b . n`` balance the pairs, the patch test. Optionally (``trace``) the second
moment ``sum_j a_ij |x_ji|^2 / 2 = 3 k_i V_i`` (``Lap |x - x_i|^2 / 2 = 3``) too. One sparse problem:

.. math:: B \\delta = r - B a^0, \\qquad \\delta = D B^T (B D B^T)^{-1} (r - B a^0), \\quad D = \\mathrm{diag}(a^0),

with B the (3 or 4 per free particle) x (pairs) matrix of the conditions. Dirichlet particles hold their
values; their pairs with free particles carry the flux into the held region, and the region's flow is the
sum of those pair fluxes (the reaction). Pairs of two Dirichlet particles carry nothing.

With no Dirichlet particle, ``B^T`` has a null space: the rigid translations and rotations of the moment
rows (and the dilation with the trace rows), so the data must satisfy the discrete divergence theorem
``sum_i k_i S_i = sum_i V_i grad k_i``, ``sum_i x_i x k_i S_i = ...``; what the patches miss of it is
removed from ``r`` (least squares) and reported as ``inconsistency``.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from numba import prange

from ..config import njit
from .kernels import quintic_dwdr


@dataclass
class Weights:
    """The conservative pair weights of a particle set and what the correction measured."""

    a: np.ndarray  # (nnz,) a_ij on the CSR entries (symmetric: a[(i, j)] == a[(j, i)]); 0 between held particles
    pair: np.ndarray  # (nnz,) the unordered pair of each CSR entry
    residual: float  # max |B a - r| over the conditions, relative to max |r| (round-off: the fit held)
    inconsistency: float  # the part of r outside B's range (no Dirichlet particle), relative to max |r|
    negative: int  # couplings a_ij < 0 among the pairs with a free particle (the M-matrix property fails there)
    pairs: int  # the pairs with a free particle
    negative_rows: int  # free particles with at least one negative coupling
    order: str = "second"  # the moments imposed: "second" (first and second), "trace" or "first"


@njit(parallel=True)
def kernel_couplings(I, J, x, V, k, h):
    """a0 per pair (I, J): the harmonic mean of k times V_i V_j 2 |W'(r)| / r (Brookshaw, symmetric)."""
    out = np.empty(len(I))
    for p in prange(len(I)):
        i, j = I[p], J[p]
        r = np.sqrt((x[j, 0] - x[i, 0]) ** 2 + (x[j, 1] - x[i, 1]) ** 2 + (x[j, 2] - x[i, 2]) ** 2)
        kij = 2.0 * k[i] * k[j] / (k[i] + k[j])
        out[p] = kij * V[i] * V[j] * 2.0 * abs(quintic_dwdr(r, h)) / r
    return out


def pairs_of(indptr, indices):
    """(I, J, pair): the unordered pairs I < J of symmetric CSR lists, and each entry's pair index."""
    n = len(indptr) - 1
    rows = np.repeat(np.arange(n, dtype=np.int64), np.diff(indptr))
    cols = np.asarray(indices, dtype=np.int64)
    lo, hi = np.minimum(rows, cols), np.maximum(rows, cols)
    key = lo * n + hi
    uniq, pair = np.unique(key, return_inverse=True)
    return uniq // n, uniq % n, pair.astype(np.int64)


SECOND = ((0, 0), (1, 1), (2, 2), (0, 1), (0, 2), (1, 2))  # the second-moment rows' components
ROWS = {"first": 3, "trace": 4, "second": 9}  # conditions per free particle of each order


def conditions(I, J, x, free, d0, order: str):
    """The condition matrix B (scaled by d0: rows x_ji / d0; trace row |x_ji|^2 / (2 d0^2); second-moment
    rows x_ji,a x_ji,b / (2 d0^2)) over the pairs (I, J), ``ROWS[order]`` rows per free particle, and the
    row block of each particle (-1: held)."""
    from scipy import sparse

    m = ROWS[order]
    row_of = np.full(len(free), -1, dtype=np.int64)
    row_of[free] = np.arange(int(free.sum()))
    dx = (x[J] - x[I]) / d0  # x_ji for the pair (i, j), i = I
    rows, cols, vals = [], [], []
    p = np.arange(len(I))
    for end, sign in ((I, 1.0), (J, -1.0)):
        f = row_of[end]
        on = f >= 0
        for a in range(3):
            rows.append(m * f[on] + a)
            cols.append(p[on])
            vals.append(sign * dx[on, a])
        if order == "trace":
            rows.append(m * f[on] + 3)
            cols.append(p[on])
            vals.append(0.5 * np.einsum("ij,ij->i", dx[on], dx[on]))
        elif order == "second":
            for q, (a, b) in enumerate(SECOND):
                rows.append(m * f[on] + 3 + q)
                cols.append(p[on])
                vals.append(0.5 * dx[on, a] * dx[on, b])
    B = sparse.csr_matrix(
        (np.concatenate(vals), (np.concatenate(rows), np.concatenate(cols))), shape=(m * int(free.sum()), len(I))
    )
    return B, row_of


def _null_space(B, x_free, d0, order):
    """The motions that B^T maps to 0 on this particle set, orthonormal (columns); empty where none is (a held
    particle breaks them all). With no held particle: the translations and rotations of the moment rows;
    with the trace row also the dilation; with the second-moment rows every ``y_i = G x_i`` (sym(G) on the
    second-moment rows)."""
    nf = len(x_free)
    m = ROWS[order]
    c = (x_free - x_free.mean(axis=0)) / d0
    cands = []
    for a in range(3):
        y = np.zeros((nf, m))
        y[:, a] = 1.0
        cands.append(y)
    if order == "second":
        for a in range(3):
            for b in range(3):
                G = np.zeros((3, 3))
                G[a, b] = 1.0
                Z = 0.5 * (G + G.T)
                y = np.zeros((nf, m))
                y[:, :3] = c @ G.T
                for q, (u, v) in enumerate(SECOND):
                    y[:, 3 + q] = Z[u, v] * (1.0 if u == v else 2.0)
                cands.append(y)
    else:
        for a in range(3):
            y = np.zeros((nf, m))
            y[:, :3] = np.cross(np.eye(3)[a], c)
            cands.append(y)
        if order == "trace":
            y = np.zeros((nf, m))
            y[:, :3] = c
            y[:, 3] = 1.0
            cands.append(y)
    Y = np.column_stack([y.ravel() for y in cands])
    norm_bt = abs(B).sum(axis=0).max()
    keep = [q for q in range(Y.shape[1]) if np.abs(B.T @ Y[:, q]).max() <= 1e-9 * norm_bt * np.abs(Y[:, q]).max()]
    if not keep:
        return np.zeros((B.shape[0], 0))
    Q, _ = np.linalg.qr(Y[:, keep])
    return Q


ITERATIONS = [0]
MAXITER = 1500  # CG iterations per refinement; the second moments beside flux faces can need far more (then: "first")
FALLBACK = 1e-10  # a fit whose residual stays above this falls back to the first moments (Weights.order says)


def _count(_):
    ITERATIONS[0] += 1


def _solve(M, r, Y, m):
    """y with M y = r, y orthogonal to the columns of Y (the null space of M; r is orthogonal to them): CG
    preconditioned by M's m x m diagonal blocks (one per free particle; 43 iterations to 1e-13 at 21^3),
    then refinement to round-off."""
    from scipy.sparse.linalg import LinearOperator, cg

    n = M.shape[0]
    M = M.tocsr()
    blocks = np.zeros((n // m, m, m))
    coo = M.tocoo()
    on = coo.row // m == coo.col // m
    blocks[coo.row[on] // m, coo.row[on] % m, coo.col[on] % m] = coo.data[on]
    inv = np.linalg.inv(blocks)

    def precondition(v):
        out = np.einsum("iab,ib->ia", inv, v.reshape(-1, m)).ravel()
        return out - Y @ (Y.T @ out) if Y.shape[1] else out

    P = LinearOperator(M.shape, precondition)
    if Y.shape[1]:  # M + alpha Y Y^T: nonsingular, the same solution for r orthogonal to Y
        alpha = float(np.abs(blocks).max())
        A = M
        M = LinearOperator(A.shape, lambda v: A @ v + alpha * (Y @ (Y.T @ v)))
    y = np.zeros(n)
    scale = max(float(np.abs(r).max()), 1e-300)
    for _ in range(4):  # CG, then refinement: the attainable accuracy of one run is about eps cond(M)
        res = r - M @ y
        if Y.shape[1]:
            res -= Y @ (Y.T @ res)
        if np.abs(res).max() <= 1e-15 * scale:
            break
        dy, _ = cg(M, res, rtol=1e-13, atol=0.0, maxiter=MAXITER, M=P, callback=_count)
        y += dy
    if Y.shape[1]:
        y -= Y @ (Y.T @ y)
    return y


def correct(I, J, a0, x, free, target, d0, second=None, order="first", weighted=True):
    """a = a0 + delta on the pairs (I, J): the least-norm (weighted by a0 where ``weighted``) symmetric
    correction meeting ``target`` ((n_free, 3): the first moments) and, for ``order`` "trace" or "second",
    the second moments ``sum_j a_ij x_ji x_ji^T / 2 = second_i I`` ((n_free,); "trace": their trace only).
    Returns (a, residual, inconsistency) (relative to max |r|)."""
    from scipy import sparse

    m = ROWS[order]
    active = free[I] | free[J]  # pairs between two held particles carry nothing
    a0 = np.where(active, a0, 0.0)
    B, _ = conditions(I, J, x, free, d0, order)
    r = np.zeros((int(free.sum()), m))
    r[:, :3] = target / d0
    if order == "trace":
        r[:, 3] = 3.0 * second / d0**2
    elif order == "second":
        r[:, 3:6] = second[:, None] / d0**2
    r = r.ravel()
    scale = max(float(np.abs(r).max()), float(np.abs(B @ a0).max()), 1e-300)
    Y = _null_space(B, x[free], d0, order)
    inconsistency = 0.0
    if Y.shape[1]:
        removed = Y @ (Y.T @ r)
        inconsistency = float(np.abs(removed).max()) / scale
        r = r - removed
    rhs = r - B @ a0
    D = a0 if weighted else active.astype(float)
    M = (B @ sparse.diags(D) @ B.T).tocsr()
    y = _solve(M, rhs, Y, m)
    a = a0 + D * (B.T @ y)
    residual = float(np.abs(B @ a - r).max()) / scale
    return a, residual, inconsistency


def conservative_weights(indptr, indices, x, V, k, h, d0, free, S, grad_k=None, order="second", weighted=True):
    """The conservative weights on symmetric CSR lists (one process): :class:`Weights`.

    ``V`` the particles' volumes (the quadrature of the heat), ``k`` their conductivity, ``free`` (N,) not
    Dirichlet, ``S`` (N, 3) their patches' area vectors on non-Dirichlet faces, ``grad_k`` (N, 3) or None
    (constant k), ``order``: the moments imposed ("first", "trace" or "second")."""
    I, J, pair = pairs_of(indptr, indices)
    a0 = kernel_couplings(I, J, x, V, k, h)
    target = -k[free, None] * S[free]
    if grad_k is not None:
        target = target + V[free, None] * grad_k[free]
    a, residual, inconsistency = correct(I, J, a0, x, free, target, d0, k[free] * V[free], order, weighted)
    if residual > FALLBACK and order != "first":  # the CG did not converge in MAXITER: first moments only
        order = "first"
        a, residual, inconsistency = correct(I, J, a0, x, free, target, d0, None, order, weighted)
    active = free[I] | free[J]
    neg = active & (a < 0)
    bad_rows = np.zeros(len(free), dtype=bool)
    bad_rows[I[neg]] = True
    bad_rows[J[neg]] = True
    return Weights(
        a=a[pair],
        pair=pair,
        residual=residual,
        inconsistency=inconsistency,
        negative=int(neg.sum()),
        pairs=int(active.sum()),
        negative_rows=int((bad_rows & free).sum()),
        order=order,
    )
