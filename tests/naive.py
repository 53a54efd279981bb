"""Slow, plain references: an O(N^2) neighbour search and a loop per particle, written from the formulas.

They share nothing with cpsph.discretise.operators but the kernel's formula, which is rewritten here too.
"""

import numpy as np


def quintic_w(r, h):
    q = np.asarray(r, dtype=float) / h
    w = np.where(q < 3, (3 - q) ** 5, 0.0)
    w = w - np.where(q < 2, 6 * (2 - q) ** 5, 0.0)
    w = w + np.where(q < 1, 15 * (1 - q) ** 5, 0.0)
    return w * 1.0 / (120.0 * np.pi * h**3)


def quintic_dwdr(r, h):
    q = np.asarray(r, dtype=float) / h
    d = np.where(q < 3, -5 * (3 - q) ** 4, 0.0)
    d = d + np.where(q < 2, 30 * (2 - q) ** 4, 0.0)
    d = d - np.where(q < 1, 75 * (1 - q) ** 4, 0.0)
    return d * 1.0 / (120.0 * np.pi * h**4)


def neighbour_lists(x, h):
    """All j != i with |x_j - x_i| < 3h, by comparing every pair."""
    r = np.linalg.norm(x[:, None, :] - x[None, :, :], axis=2)
    return [np.flatnonzero((r[i] < 3 * h) & (np.arange(len(x)) != i)) for i in range(len(x))]


def volumes(x, h, nbrs):
    return np.array(
        [
            1.0 / (quintic_w(0.0, h) + quintic_w(np.linalg.norm(x[js] - x[i], axis=1), h).sum())
            for i, js in enumerate(nbrs)
        ]
    )


def corrected_gradient(x, h, nbrs, V, T, side=None, rows=None):
    """(grad T)_i = A_i^-1 sum_j (T_j - T_i) V_j W_ij x_ji at ``rows`` (default all);
    side = (axis, sign per particle) restricts the sum and A_i to the one-sided set."""
    rows = range(len(x)) if rows is None else rows
    g = np.zeros((len(rows), 3))
    for m, i in enumerate(rows):
        js = nbrs[i]
        if side is not None:
            axis, sign = side
            js = js[sign[i] * (x[js, axis] - x[i, axis]) > 1e-9 * h]
        x_ji = x[js] - x[i]
        vw = V[js] * quintic_w(np.linalg.norm(x_ji, axis=1), h)
        A = (vw[:, None, None] * x_ji[:, :, None] * x_ji[:, None, :]).sum(axis=0)
        g[m] = np.linalg.solve(A, ((T[js] - T[i]) * vw) @ x_ji)
    return g


def two_pass_laplacian(x, h, nbrs, V, T):
    q = corrected_gradient(x, h, nbrs, V, T)
    return sum(corrected_gradient(x, h, nbrs, V, q[:, a])[:, a] for a in range(3))


def sph_laplacian(x, h, nbrs, V, T):
    """Brookshaw: 2 sum_j V_j (T_i - T_j) x_ij . grad_i W_ij / (r^2 + (0.1 h)^2)."""
    out = np.zeros(len(x))
    for i, js in enumerate(nbrs):
        x_ij = x[i] - x[js]
        r = np.linalg.norm(x_ij, axis=1)
        out[i] = 2 * np.sum(V[js] * (T[i] - T[js]) * r * quintic_dwdr(r, h) / (r**2 + (0.1 * h) ** 2))
    return out
