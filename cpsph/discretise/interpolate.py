"""Values of a particle field at arbitrary points: a weighted least-squares polynomial fit of the nearest
particles (moving least squares evaluated at the point), arrays in and out.

At a point ``q`` with its ``m`` nearest particles ``x_j`` (about 2.5 times as many as the monomials of the
degree), scaled coordinates ``u_j = (x_j - q) / r_q`` (``r_q`` the distance of the farthest of them, so that
every monomial lies in [-1, 1] and the fit stays conditioned at a face or a corner), and the Wendland C2
weights ``w_j = (1 - s)^4 (1 + 4 s)``, ``s = |x_j - q| / (1.5 r_q)``, the fit

.. math:: \\min_c \\sum_j w_j \\Big( \\sum_{|\\alpha| \\le p} c_\\alpha u_j^\\alpha - T_j \\Big)^2

gives ``T(q) = c_0`` (the monomials are centred at ``q``), solved per point by a Householder QR of the
weighted design matrix (a numba kernel, parallel over the points). It reproduces every polynomial of degree ``p``
exactly, so its error is ``O(d0^(p+1))`` for a smooth field; ``p = 3`` suits the second-order schemes and
``p = 4`` the fourth-order one. Where the neighbours cannot determine the degree (a part two spacings thick
has three layers, too few for a cubic across them) the fit drops a degree there, down to a constant.
A point within ``1e-9 d0`` of a particle takes that particle's value.
"""

from __future__ import annotations

from itertools import combinations_with_replacement

import numpy as np
from numba import prange
from scipy.spatial import cKDTree

from ..config import exact_njit

NEIGHBOURS_PER_MONOMIAL = 2.5
REACH = 1.5  # a point farther than this many spacings from every particle is outside the particles
COINCIDENT = 1e-9  # in spacings: a point this close to a particle takes its value
_CHUNK = 2000  # points per batch (the batch's design matrices: CHUNK x m x monomials floats)
_RCOND = 1e-8  # a monomial this close to the span of those before it: the degree is not determined


def exponents(degree: int) -> np.ndarray:
    """The exponents (n, 3) of the monomials of total degree <= ``degree`` in x, y, z, the constant first."""
    out = [(0, 0, 0)]
    for d in range(1, degree + 1):
        for combo in combinations_with_replacement(range(3), d):
            e = [0, 0, 0]
            for axis in combo:
                e[axis] += 1
            out.append(tuple(e))
    return np.array(out, dtype=np.int64)


def neighbours_for(degree: int) -> int:
    """How many particles the fit of ``degree`` takes: about 2.5 per monomial."""
    return int(np.ceil(NEIGHBOURS_PER_MONOMIAL * len(exponents(degree))))


def nearest(x, points):
    """The distance from each point to its nearest particle (and that particle's index)."""
    return cKDTree(np.asarray(x, dtype=float)).query(np.atleast_2d(np.asarray(points, dtype=float)), k=1)


def reach_ok(x, points, d0, *, reach=REACH) -> np.ndarray:
    """Whether each point lies within ``reach * d0`` of a particle (False: outside the particles' body)."""
    distance, _ = nearest(x, points)
    return np.asarray(distance <= reach * d0)


def at_points(x, values, points, d0, *, degree=3, tree=None) -> np.ndarray:
    """``values`` (one per particle of ``x``, shape (N,) or (N, k) for k fields) at ``points`` (M, 3) by the
    weighted least-squares fit of degree ``degree`` (module docstring). ``tree``: a cKDTree of ``x`` to reuse."""
    x = np.asarray(x, dtype=float)
    values = np.asarray(values, dtype=float)
    points = np.atleast_2d(np.asarray(points, dtype=float))
    single = values.ndim == 1
    V = values[:, None] if single else values
    out = np.empty((len(points), V.shape[1]))
    if not len(points):
        return out[:, 0] if single else out
    tree = cKDTree(x) if tree is None else tree
    for start in range(0, len(points), _CHUNK):
        out[start : start + _CHUNK] = _fit(tree, x, V, points[start : start + _CHUNK], degree, d0)
    return out[:, 0] if single else out


def linear_at_points(x, values, points, d0, *, radius=2.0, tree=None) -> np.ndarray:
    """``values`` (N,) at ``points`` (M, 3) by a local weighted *linear* least-squares fit over the particles
    within ``radius * d0`` of each point, with the weights ``w_j = (1 - |x_j - p| / (radius d0))^4``:

    .. math:: \\min_{a, b} \\sum_j w_j \\big( a + b \\cdot (x_j - p) / d0 - T_j \\big)^2, \\qquad T(p) = a,

    solved per point by ``numpy.linalg.lstsq`` (SVD) of the weighted design matrix. Exact for a linear field,
    and a cheaper, lower-order companion of :func:`at_points`: it needs no degree to be determined, so it
    stays defined on parts a few spacings thick. Why not a Delaunay interpolant: among the slivers of a
    lattice-aligned particle set's Delaunay tetrahedra, locating the points is the slow part. A point
    with no particle within the radius is NaN."""
    x = np.asarray(x, dtype=float)
    values = np.asarray(values, dtype=float)
    points = np.atleast_2d(np.asarray(points, dtype=float))
    tree = cKDTree(x) if tree is None else tree
    reach, out = radius * d0, np.full(len(points), np.nan)
    for i, (p, near) in enumerate(zip(points, tree.query_ball_point(points, reach))):
        if not near:
            continue
        rel = x[near] - p
        w = (1.0 - np.linalg.norm(rel, axis=1) / reach) ** 4
        A = np.column_stack([np.ones(len(near)), rel / d0]) * np.sqrt(w)[:, None]
        out[i] = np.linalg.lstsq(A, values[near] * np.sqrt(w), rcond=None)[0][0]
    return out


def _fit(tree, x, V, q, degree, d0):
    """The fit at the points ``q``: the degree with the nearest 2.5 per monomial, else with twice and four
    times as many (a face or a corner leaves too few layers across it), else one degree lower."""
    out = np.empty((len(q), V.shape[1]))
    m = neighbours_for(degree)
    distance, index = tree.query(q, k=1)
    hit = np.asarray(distance).reshape(-1) <= COINCIDENT * d0
    out[hit] = V[np.asarray(index).reshape(-1)[hit]]
    pending = np.flatnonzero(~hit)
    for p in range(degree, -1, -1):
        for count in (m, 2 * m, 4 * m):
            if not len(pending):
                return out
            count = min(count, len(x))
            values, good = _solve(tree, x, V, q[pending], p, count)
            out[pending[good]] = values[good]
            pending = pending[~good]
            if count == len(x):
                break
    return out


def _solve(tree, x, V, q, p, count):
    """(the fitted values, whether each fit determined degree ``p``) with ``count`` neighbours."""
    distance, index = tree.query(q, k=count)
    distance = np.ascontiguousarray(distance.reshape(len(q), count))
    index = np.ascontiguousarray(index.reshape(len(q), count), dtype=np.int64)
    out = np.zeros((len(q), V.shape[1]))
    good = np.zeros(len(q), dtype=np.bool_)
    _householder_fits(x, np.ascontiguousarray(V), q, distance, index, exponents(p), _RCOND, out, good)
    return out, good


@exact_njit(parallel=True)
def _householder_fits(x, V, q, distance, index, e, rcond, out, good):
    """Per point: the weighted design matrix ``A`` (neighbours x monomials) and right-hand sides ``B``,
    Householder QR of ``[A | B]``, ``c = R^-1 (Q^T B)`` and ``out = c_0``. ``good`` is False where a column of
    ``A`` lies within ``rcond`` of the span of the ones before it (the neighbours cannot fix the degree)."""
    M, m = index.shape
    n, k = len(e), V.shape[1]
    top = 0
    for a in range(n):
        top = max(top, e[a, 0], e[a, 1], e[a, 2])
    for i in prange(M):
        r = max(distance[i, m - 1], 1e-300)
        A = np.empty((m, n + k))
        powers = np.empty((top + 1, 3))
        for j in range(m):
            s = distance[i, j] / (1.5 * r)
            w = np.sqrt((1 - s) ** 4 * (1 + 4 * s))
            p = index[i, j]
            for d in range(3):
                u = (x[p, d] - q[i, d]) / r
                powers[0, d] = 1.0
                for t in range(1, top + 1):
                    powers[t, d] = powers[t - 1, d] * u
            for a in range(n):
                A[j, a] = w * powers[e[a, 0], 0] * powers[e[a, 1], 1] * powers[e[a, 2], 2]
            for b in range(k):
                A[j, n + b] = w * V[p, b]
        ok = True
        for a in range(n):  # Householder step a on the columns a.. of [A | B]
            column = 0.0
            for j in range(m):
                column += A[j, a] * A[j, a]
            tail = 0.0
            for j in range(a, m):
                tail += A[j, a] * A[j, a]
            norm = np.sqrt(tail)
            if norm <= rcond * np.sqrt(column) or norm == 0.0:
                ok = False
                break
            alpha = -norm if A[a, a] >= 0 else norm
            v0 = A[a, a] - alpha
            vv = v0 * v0 + tail - A[a, a] * A[a, a]
            A[a, a] = v0
            for c in range(a + 1, n + k):
                dot = 0.0
                for j in range(a, m):
                    dot += A[j, a] * A[j, c]
                f = 2.0 * dot / vv
                for j in range(a, m):
                    A[j, c] -= f * A[j, a]
            A[a, a] = alpha
            for j in range(a + 1, m):
                A[j, a] = 0.0
        good[i] = ok
        if not ok:
            continue
        for b in range(k):  # back substitution R c = (Q^T B)[:n]; only c_0 is kept
            c = np.empty(n)
            for a in range(n - 1, -1, -1):
                acc = A[a, n + b]
                for t in range(a + 1, n):
                    acc -= A[a, t] * c[t]
                c[a] = acc / A[a, a]
            out[i, b] = c[0]
