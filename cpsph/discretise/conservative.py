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

with B the (3, 4 or 9 per free particle) x (pairs) matrix of the conditions, solved by CG on ``B D B^T``
(:mod:`cpsph.discretise.least_norm`) applied through the pairs (:class:`Conditions`: ``B D B^T`` is never formed; each of its off-diagonal
blocks is the rank-one ``D_ij c(x_ji) c(x_ij)^T``, so the stored matrix is about nine times the work of
the two passes), preconditioned by its per-particle diagonal blocks. Dirichlet particles hold their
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
from .least_norm import solve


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
    first_rows: int = 0  # free rows that impose the first moments only under that order (flux rows, interface rows)
    crossings: int = 0  # segments' crossings of material interfaces (cpsph.discretise.crossings)
    unresolved: int = 0  # of them, those whose interface normal could not be fitted
    exact: bool = True  # the conditions met to round-off (False: the cells with a k that varies, to O(d0^2))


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


def conditions(I, J, x, free, d0, order: str, cross=None, shifts=None):
    """The condition matrix B (scaled by d0: rows x_ji / d0; trace row |x_ji|^2 / (2 d0^2); second-moment
    rows x_ji,a x_ji,b / (2 d0^2)) over the pairs (I, J), ``ROWS[order]`` rows per free particle, and the
    row block of each particle (-1: held); across an interface (``cross``, ``shifts``: :func:`_seen`) each
    end's displacement as it sees it. Stored (scipy CSR): the reference that :class:`Conditions`, which
    the solve uses, is tested against."""
    from scipy import sparse

    m = ROWS[order]
    row_of = np.full(len(free), -1, dtype=np.int64)
    row_of[free] = np.arange(int(free.sum()))
    rows, cols, vals = [], [], []
    p = np.arange(len(I))
    for end, (a_end, b_end) in enumerate(((I, J), (J, I))):
        dx = x[b_end] - x[a_end]
        if cross is not None and len(cross):
            on_c = cross >= 0
            dx[on_c] += shifts[cross[on_c], end]
        dx = dx / d0
        f = row_of[a_end]
        on = f >= 0
        for a in range(3):
            rows.append(m * f[on] + a)
            cols.append(p[on])
            vals.append(dx[on, a])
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


@njit(inline="always")
def _row_dot(d0, d1, d2, y, b, m):
    """The condition row of displacement (d0, d1, d2) (already / d0) dotted with y[b : b + m]."""
    s = d0 * y[b] + d1 * y[b + 1] + d2 * y[b + 2]
    if m == 4:
        s += 0.5 * (d0 * d0 + d1 * d1 + d2 * d2) * y[b + 3]
    elif m == 9:
        s += 0.5 * (d0 * d0 * y[b + 3] + d1 * d1 * y[b + 4] + d2 * d2 * y[b + 5])
        s += 0.5 * (d0 * d1 * y[b + 6] + d0 * d2 * y[b + 7] + d1 * d2 * y[b + 8])
    return s


@njit(inline="always")
def _row(d0, d1, d2, m, c):
    """c[:m] = the condition row of displacement (d0, d1, d2) (already / d0): the rows of :func:`conditions`."""
    c[0], c[1], c[2] = d0, d1, d2
    if m == 3:  # also a row block of 9 that imposes the first moments only (a row beside an interface)
        for a in range(3, 9):
            c[a] = 0.0
    elif m == 4:
        c[3] = 0.5 * (d0 * d0 + d1 * d1 + d2 * d2)
    elif m == 9:
        c[3], c[4], c[5] = 0.5 * d0 * d0, 0.5 * d1 * d1, 0.5 * d2 * d2
        c[6], c[7], c[8] = 0.5 * d0 * d1, 0.5 * d0 * d2, 0.5 * d1 * d2


@njit(inline="always")
def _seen(x, i, j, p, cross, shifts, d0):
    """The displacement x_j - x_i that i's conditions see (/ d0) in the pair p: with a material interface
    between them (``cross[p] >= 0``) the one of :mod:`cpsph.discretise.crossings`, ``shifts[c, 0]`` at the
    pair's lower end, ``shifts[c, 1]`` at its upper; ``cross`` empty: no interfaces."""
    e0, e1, e2 = x[j, 0] - x[i, 0], x[j, 1] - x[i, 1], x[j, 2] - x[i, 2]
    if len(cross):
        c = cross[p]
        if c >= 0:
            end = 0 if i < j else 1
            e0 += shifts[c, end, 0]
            e1 += shifts[c, end, 1]
            e2 += shifts[c, end, 2]
    return e0 / d0, e1 / d0, e2 / d0


@njit(inline="always")
def _rows_of(low, i, m):
    """The condition rows that particle i's block of m imposes: 3 (the first moments) where ``low[i]``
    (a row beside a material interface), else m; ``low`` empty: m everywhere."""
    if len(low) and low[i]:
        return 3
    return m


@njit(parallel=True)
def pair_values(I, J, x, row_of, d0, m, y, cross, shifts, low):
    """``B^T y`` without B: per pair (i, j), the rows of both free ends (those of x_ji at i, of x_ij at j)
    dotted with their particles' blocks of y."""
    out = np.zeros(len(I))
    for p in prange(len(I)):
        i, j = I[p], J[p]
        s = 0.0
        if row_of[i] >= 0:
            e0, e1, e2 = _seen(x, i, j, p, cross, shifts, d0)
            s += _row_dot(e0, e1, e2, y, m * row_of[i], _rows_of(low, i, m))
        if row_of[j] >= 0:
            e0, e1, e2 = _seen(x, j, i, p, cross, shifts, d0)
            s += _row_dot(e0, e1, e2, y, m * row_of[j], _rows_of(low, j, m))
        out[p] = s
    return out


@njit(parallel=True)
def row_sums(indptr, indices, pair, x, rows, d0, m, g, cross, shifts, low):
    """``B g`` without B: per free particle i (``rows``), ``sum_j g_(ij) c(x_ji)`` over its CSR entries, c
    the condition row (:func:`_row`), g one value per unordered pair."""
    out = np.zeros(m * len(rows))
    for f in prange(len(rows)):
        i = rows[f]
        c = np.empty(9)
        for e in range(indptr[i], indptr[i + 1]):
            j = indices[e]
            e0, e1, e2 = _seen(x, i, j, pair[e], cross, shifts, d0)
            _row(e0, e1, e2, _rows_of(low, i, m), c)
            w = g[pair[e]]
            for a in range(m):
                out[m * f + a] += w * c[a]
    return out


@njit(parallel=True)
def normal_product(indptr, indices, pair, De, x, rows, row_of, d0, m, v, cross, shifts, low):
    """``B diag(D) B^T v`` in one pass over the free rows' CSR entries: per entry (i, j) the pair's value
    ``D_(ij) (c(x_ji) . v_i + c(x_ij) . v_j)`` (``De``: D per entry), added to i's rows times ``c(x_ji)``.
    Each pair is evaluated from both ends, which costs fewer passes over memory than :func:`pair_values`
    then :func:`row_sums`."""
    out = np.zeros(m * len(rows))
    for f in prange(len(rows)):
        i = rows[f]
        c = np.zeros(9)
        acc = np.zeros(9)
        mi = _rows_of(low, i, m)
        for e in range(indptr[i], indptr[i + 1]):
            j = indices[e]
            e0, e1, e2 = _seen(x, i, j, pair[e], cross, shifts, d0)
            s = _row_dot(e0, e1, e2, v, m * f, mi)
            if row_of[j] >= 0:
                f0, f1, f2 = _seen(x, j, i, pair[e], cross, shifts, d0)
                s += _row_dot(f0, f1, f2, v, m * row_of[j], _rows_of(low, j, m))
            s *= De[e]
            _row(e0, e1, e2, mi, c)
            for a in range(m):
                acc[a] += s * c[a]
        for a in range(m):
            out[m * f + a] = acc[a]
        for a in range(mi, m):  # the rows not imposed: the identity (their unknowns decouple, at 0)
            out[m * f + a] = v[m * f + a]
    return out


@njit(parallel=True)
def diagonal_blocks(indptr, indices, pair, x, rows, d0, m, D, cross, shifts, low):
    """The m x m diagonal blocks of ``B diag(D) B^T``: per free particle, ``sum_j D_(ij) c c^T``."""
    out = np.zeros((len(rows), m, m))
    for f in prange(len(rows)):
        i = rows[f]
        c = np.empty(9)
        for e in range(indptr[i], indptr[i + 1]):
            j = indices[e]
            e0, e1, e2 = _seen(x, i, j, pair[e], cross, shifts, d0)
            _row(e0, e1, e2, _rows_of(low, i, m), c)
            w = D[pair[e]]
            for a in range(m):
                for b in range(m):
                    out[f, a, b] += w * c[a] * c[b]
        for a in range(_rows_of(low, i, m), m):
            out[f, a, a] = 1.0
    return out


class Conditions:
    """The condition matrix B of :func:`conditions` as operators on the CSR lists, never stored: ``B g``
    (:func:`row_sums`), ``B^T y`` (:func:`pair_values`) and ``B diag(D) B^T`` (:func:`normal_product`),
    each one pass over the pairs (B's rank-one blocks make the stored ``B D B^T`` about nine times the work
    per product). ``crossings`` (:class:`cpsph.discretise.crossings.Crossings`): the displacements each end
    of a pair across a material interface sees; None: one material."""

    def __init__(self, indptr, indices, pair, I, J, x, free, d0, order, crossings=None, ids=None, first_only=None):
        self.m = ROWS[order]
        self.row_of = np.full(len(free), -1, dtype=np.int64)
        self.rows = np.flatnonzero(free).astype(np.int64)
        self.row_of[self.rows] = np.arange(len(self.rows))
        self.args = (indptr, np.asarray(indices, dtype=np.int64), pair, np.ascontiguousarray(x, dtype=float))
        self.I, self.J, self.d0 = I, J, float(d0)
        self.shape = (self.m * len(self.rows), len(I))
        self.ids = ids  # the particles' materials (the null space's candidates), None: one material
        self.low = np.zeros(0, dtype=np.bool_)  # the rows beside an interface: first moments only
        if crossings is None or not len(crossings.pairs):
            self.cross, self.shifts = np.zeros(0, dtype=np.int64), np.zeros((0, 2, 3))
        else:
            self.cross = np.full(len(I), -1, dtype=np.int64)
            self.cross[crossings.pairs] = np.arange(len(crossings.pairs))
            self.shifts = np.ascontiguousarray(crossings.shift, dtype=float)
            if self.m > 3 and not INTERFACE_SECOND:
                self.low = np.zeros(len(free), dtype=np.bool_)
                self.low[I[crossings.pairs]] = True
                self.low[J[crossings.pairs]] = True
        if first_only is not None and self.m > 3 and first_only.any():
            self.low = (self.low if len(self.low) else np.zeros(len(free), dtype=np.bool_)) | first_only

    def times(self, g):
        """B g: (m n_free,)."""
        indptr, indices, pair, x = self.args
        g = np.ascontiguousarray(g, dtype=float)
        return row_sums(indptr, indices, pair, x, self.rows, self.d0, self.m, g, self.cross, self.shifts, self.low)

    def transpose_times(self, y):
        """B^T y: (pairs,)."""
        x = self.args[3]
        y = np.ascontiguousarray(y, dtype=float)
        return pair_values(self.I, self.J, x, self.row_of, self.d0, self.m, y, self.cross, self.shifts, self.low)

    def normal(self, D):
        """``v -> B diag(D) B^T v`` (:func:`normal_product`), D per pair."""
        indptr, indices, pair, x = self.args
        De = np.ascontiguousarray(np.asarray(D, dtype=float)[pair])
        return lambda v: normal_product(
            indptr, indices, pair, De, x, self.rows, self.row_of, self.d0, self.m,
            np.ascontiguousarray(v, dtype=float), self.cross, self.shifts, self.low,
        )  # fmt: skip

    def blocks(self, D):
        """The m x m diagonal blocks of B diag(D) B^T, (n_free, m, m)."""
        indptr, indices, pair, x = self.args
        D = np.ascontiguousarray(D, dtype=float)
        return diagonal_blocks(
            indptr, indices, pair, x, self.rows, self.d0, self.m, D, self.cross, self.shifts, self.low
        )

    def column_norm(self):
        """max over pairs of sum |B_(:, p)| (the scale of B^T)."""
        x = self.args[3]
        dx = np.abs(x[self.J] - x[self.I]) / self.d0
        first = dx.sum(axis=1)
        if self.m == 4:
            first = first + 0.5 * (dx * dx).sum(axis=1)
        elif self.m == 9:
            first = first + 0.5 * sum(dx[:, a] * dx[:, b] for a, b in SECOND)
        ends = (self.row_of[self.I] >= 0).astype(float) + (self.row_of[self.J] >= 0)
        return float((first * ends).max()) if len(ends) else 0.0


def _null_space(B, x_free, d0, order):
    """The motions that B^T maps to 0 on this particle set, orthonormal (columns); empty where none is (a held
    particle breaks them all). With no held particle: the translations and rotations of the moment rows;
    with the trace row also the dilation; with the second-moment rows every ``y_i = G x_i`` (sym(G) on the
    second-moment rows). ``B``: :class:`Conditions`."""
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
    norm_bt = B.column_norm()
    if B.ids is not None and len(B.cross):
        return _piecewise_null_space(B, cands, norm_bt)
    Y = np.column_stack([y.ravel() for y in cands])
    keep = [
        q for q in range(Y.shape[1])
        if np.abs(B.transpose_times(Y[:, q])).max() <= 1e-9 * norm_bt * np.abs(Y[:, q]).max()
    ]  # fmt: skip
    rest = [q for q in range(Y.shape[1]) if q not in keep]
    found = [Y[:, q] for q in keep]
    if rest and len(B.low) and not (B.ids is not None and len(B.cross)):
        # rows that impose fewer moments (B.low) break the G x candidates one by one but not the rotations,
        # their antisymmetric combinations: found among the rest as in the piecewise case
        extra = _combinations(B, Y[:, rest], norm_bt)
        found += [extra[:, q] for q in range(extra.shape[1])]
    if not found:
        return np.zeros((B.shape[0], 0))
    Q, _ = np.linalg.qr(np.column_stack(found))
    return Q


def _piecewise_null_space(B, cands, norm_bt, tol=1e-9):
    """The null space of B^T across material interfaces: the combinations of the motions of
    :func:`_null_space` taken on each material alone (the piecewise-linear fields of continuous flux: on
    parallel planar interfaces the translations of each layer combine into three) that B^T maps to 0, from
    the eigenvectors of the candidates' Gram matrix ``C^T C`` (``C = B^T Y``, columns scaled to 1) with
    eigenvalues below ``tol^2``, each kept where ``|B^T y|`` is below ``tol`` of B^T's scale as before."""
    ids = B.ids[B.rows]
    Y = []
    for mat in np.unique(ids):
        on = (ids == mat)[:, None]
        Y += [(y * on).ravel() for y in cands]
    return _combinations(B, np.column_stack(Y), norm_bt, tol)


def _combinations(B, Y, norm_bt, tol=1e-9):
    """The combinations of the candidate columns ``Y`` that B^T maps to 0 (orthonormal columns, possibly
    none), from the eigenvectors of the Gram matrix of ``B^T Y`` (columns scaled to 1) at eigenvalues near
    0, each kept where ``|B^T y|`` is below ``tol`` of B^T's scale."""
    C = np.column_stack([B.transpose_times(Y[:, q]) for q in range(Y.shape[1])])
    scale = np.linalg.norm(C, axis=0)
    scale = np.where(scale > 0, scale, 1.0)
    lam, vec = np.linalg.eigh((C / scale).T @ (C / scale))
    keep = []
    for q in np.flatnonzero(lam <= 1e-12 * len(lam)):  # the Gram matrix squares: its round-off is 1e-16
        y = Y @ (vec[:, q] / scale)
        if np.abs(B.transpose_times(y)).max() <= tol * norm_bt * np.abs(y).max():
            keep.append(y)
    if not keep:
        return np.zeros((B.shape[0], 0))
    Q, _ = np.linalg.qr(np.column_stack(keep))
    return Q


INTERFACE_SECOND = False  # True: the rows beside an interface impose the second moments too, in the
# displacements they see (stretched by the contrast: a 1:1430 steel bar in insulation then gives -492..411 C
# for data in [-5, 20]; a 1:1000 plane 4x lower errors than without): docs/materials.md
FALLBACK = 1e-10  # a fit whose residual stays above this falls back to the first moments (Weights.order says)


def correct(B, a0, x, free, target, d0, second=None, weighted=True, power=1.0):
    """a = a0 + delta on the pairs of ``B`` (:class:`Conditions`, its order): the least-norm (weighted by
    ``a0^power`` where ``weighted``: ``min sum delta^2 / a0^power``) symmetric correction meeting ``target`` ((n_free, 3): the first moments) and, for
    the orders "trace" or "second", the second moments ``sum_j a_ij x_ji x_ji^T / 2 = second_i I``
    ((n_free,), or ``= second_i`` as (n_free, 6) tensor components; "trace": their trace only). Returns (a, residual, inconsistency) (relative to max |r|)."""
    m = B.m
    active = free[B.I] | free[B.J]  # pairs between two held particles carry nothing
    a0 = np.where(active, a0, 0.0)
    r = np.zeros((int(free.sum()), m))
    r[:, :3] = target / d0
    second = None if second is None else np.asarray(second, dtype=float)
    tensor = second is not None and second.ndim == 2  # (n_free, 6): V K (xx, yy, zz, xy, xz, yz)
    if m == 4:
        r[:, 3] = (second[:, :3].sum(axis=1) if tensor else 3.0 * second) / d0**2
    elif m == 9:
        r[:, 3:6] = (second[:, :3] if tensor else second[:, None]) / d0**2
        if tensor:
            r[:, 6:9] = second[:, 3:6] / d0**2
    if len(B.low):  # the rows beside an interface impose the first moments only
        r[B.low[B.rows], 3:] = 0.0
    r = r.ravel()
    Ba0 = B.times(a0)
    scale = max(float(np.abs(r).max()), float(np.abs(Ba0).max()), 1e-300)
    Y = _null_space(B, x[free], d0, {3: "first", 4: "trace", 9: "second"}[m])
    inconsistency = 0.0
    if Y.shape[1]:
        removed = Y @ (Y.T @ r)
        inconsistency = float(np.abs(removed).max()) / scale
        r = r - removed
    rhs = r - Ba0
    D = (
        (a0 if power == 1 else a0 * (a0 / max(float(a0.max()), 1e-300)) ** (power - 1))
        if weighted
        else active.astype(float)
    )
    y = solve(B, D, rhs, Y)
    a = a0 + D * B.transpose_times(y)
    residual = float(np.abs(B.times(a) - r).max()) / scale
    return a, residual, inconsistency


def conservative_weights(
    indptr, indices, x, V, k, h, d0, free, S, grad_k=None, order="second", weighted=True, power=1.0,
    K=None, ids=None, crossings=None, flux_rows_first=False,
):  # fmt: skip
    """The conservative weights on symmetric CSR lists (one process): :class:`Weights`.

    ``V`` the particles' volumes (the quadrature of the heat), ``k`` their conductivity, ``free`` (N,) not
    Dirichlet, ``S`` (N, 3) their patches' area vectors on non-Dirichlet faces, ``grad_k`` (N, 3) or None
    (constant k; a tensor: ``div K``), ``order``: the moments imposed ("first", "trace" or "second"),
    ``power``: the least norm weighted by ``a0^power`` (1: the scheme's; 2 leaves the kernel's tail nearly
    as it is and moves the near pairs, which makes far fewer couplings negative: docs/method.md 8a).

    A tensor k (``K`` (N, 6): xx, yy, zz, xy, xz, yz) asks for the first moments ``-K_i S_i + V_i div K_i``
    and the second ``sum_j a_ij x_ji x_ji^T / 2 = V_i K_i``, and starts from the directional conductivity
    ``x^T K x / |x|^2`` of each end. Material interfaces (``ids`` the particles' materials, ``crossings``
    the function ``(I, J) -> Crossings`` of :mod:`cpsph.discretise.crossings`) give the pairs across them
    the displacements each end sees and their pieces' conductance in series; those rows impose the first
    moments only (:data:`INTERFACE_SECOND`). ``flux_rows_first``: the rows with flux patches (``S_i != 0``)
    impose the first moments only, the others the ``order`` asked (with no held particle the second
    moments' solve stalls at the flux faces otherwise)."""
    I, J, pair = pairs_of(indptr, indices)
    a0 = kernel_couplings(I, J, x, V, k, h)
    if K is not None:
        d = x[J] - x[I]
        d /= np.linalg.norm(d, axis=1)[:, None]
        ki, kj = _directional(K[I], d), _directional(K[J], d)
        a0 *= (2.0 * ki * kj / (ki + kj)) / (2.0 * k[I] * k[J] / (k[I] + k[J]))
        target = -np.einsum("nab,nb->na", _full(K[free]), S[free])
        second = V[free, None] * K[free]
    else:
        target = -k[free, None] * S[free]
        second = k[free] * V[free]
    if grad_k is not None:
        target = target + V[free, None] * grad_k[free]
    cross = crossings(I, J) if crossings is not None else None
    if cross is not None and len(cross.pairs):
        p = cross.pairs
        a0[p] *= cross.k_series / (2.0 * k[I[p]] * k[J[p]] / (k[I[p]] + k[J[p]]))
    first_only = (np.abs(S).sum(axis=1) > 0) if flux_rows_first else None
    B = Conditions(indptr, indices, pair, I, J, x, free, d0, order, cross, ids, first_only)
    a, residual, inconsistency = correct(B, a0, x, free, target, d0, second, weighted, power)
    flux_rows = np.abs(S).sum(axis=1) > 0
    if FLUX_ROWS_FALLBACK and order != "first" and not flux_rows_first and flux_rows.any() and (
        residual > FALLBACK or _wild(a, I, J, free)
    ):  # the second moments off the flux rows before none at all
        B = Conditions(indptr, indices, pair, I, J, x, free, d0, order, cross, ids, flux_rows)
        a, residual, inconsistency = correct(B, a0, x, free, target, d0, second, weighted, power)
    if order != "first" and (residual > FALLBACK or _wild(a, I, J, free)):  # first moments only
        order = "first"
        B = Conditions(indptr, indices, pair, I, J, x, free, d0, order, cross, ids)
        a, residual, inconsistency = correct(B, a0, x, free, target, d0, None, weighted, power)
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
        first_rows=int((B.low[free]).sum()) if len(B.low) else 0,
        crossings=0 if cross is None else cross.crossings,
        unresolved=0 if cross is None else cross.unresolved,
    )


FLUX_ROWS_FALLBACK = True  # where the second moments fail, try them off the flux rows before the first only
WILD = -0.25  # second-moment weights with a coupling below this fraction of its row's diagonal are not kept


def _wild(a, I, J, free) -> bool:
    """Whether the pair weights ``a`` (per unordered pair) are too far from an M-matrix to keep: a free row
    whose couplings sum to <= 0, or a coupling below :data:`WILD` of its row's sum. The second moments'
    least-norm correction can meet its conditions with such weights where the conditions are nearly
    dependent (the heat sink at 2 mm with no held face: a coupling -4.9 times its row's diagonal, the
    hottest point 0.8 K off); the first moments' weights are then taken instead."""
    on = free[I] | free[J]
    diag = np.bincount(I[on], a[on], minlength=len(free)) + np.bincount(J[on], a[on], minlength=len(free))
    if np.any(diag[free] <= 0):
        return True
    ratio = np.minimum(np.where(free[I], a / np.where(diag[I] > 0, diag[I], 1.0), 0.0),
                       np.where(free[J], a / np.where(diag[J] > 0, diag[J], 1.0), 0.0))  # fmt: skip
    return bool(ratio[on].min() < WILD) if on.any() else False


def _full(K):
    """(n, 3, 3) from the (n, 6) components xx, yy, zz, xy, xz, yz."""
    idx = ((0, 3, 4), (3, 1, 5), (4, 5, 2))
    return K[:, np.array(idx)]


def _directional(K, d):
    """d^T K d per row (unit d)."""
    return np.einsum("na,nab,nb->n", d, _full(K), d)
