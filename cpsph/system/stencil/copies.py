"""The copies between the lattice's fields and the frames' padded fields (numba, parallel over rows).

The passes read zero-padded copies (R layers on every side, so no bounds logic): the x frame's copy of T
(:func:`_scatter`) and of q (:func:`_gather_x`), the transposed frame's x-end columns with y innermost
(:func:`_scatter_ends`, :func:`_transpose_ends`) and the z frame's edge columns (:func:`_gather`,
:func:`_gather3`); their geometry is in the records :class:`~.records.Scatter`, :class:`~.records.GatherX`,
:class:`~.records.Ends` and :class:`~.records.Gather`, whose fields are these kernels' arguments in order.
Indices are unsigned (uint64) so that the copy loops carry no wraparound checks.
"""

from __future__ import annotations

import numpy as np
from numba import prange

from ...config import njit

U = np.uint64


@njit(parallel=True)
def _gather(src, dst, isrc, idst):
    """dst[idst] = src[isrc]."""
    for m in prange(len(isrc)):
        dst[idst[m]] = src[isrc[m]]


@njit(parallel=True)
def _gather3(src, dst, isrc, idst):
    """dst[:, idst] = src[:, isrc] (the three components of q)."""
    for m in prange(len(isrc)):
        i, j = isrc[m], idst[m]
        dst[0, j], dst[1, j], dst[2, j] = src[0, i], src[1, i], src[2, i]


@njit(parallel=True)
def _scatter(T, Tp, nx, ny, nz, sx, sy, off, x0, x1):
    """Tp[padded(i)] = T[i] for the columns [x0, x1) of the x frame's copy (the pad stays zero)."""
    for rr in prange(ny * nz):
        r = U(rr)
        k = r // ny
        j = r - k * ny
        b = k * sy + j * sx + off
        g = r * nx
        for i in range(x0, x1):
            Tp[b + i] = T[g + i]


@njit(parallel=True)
def _gather_x(q, qc, ny, nz, sx, sy, cen, sxc, syc, off, x0, x1):
    """qc <- the columns [x0, x1) of the padded q (the x frame's divergence input)."""
    for rr in prange(ny * nz):
        r = U(rr)
        k = r // ny
        j = r - k * ny
        b, bc = k * sy + j * sx + cen, k * syc + j * sxc + off
        for a in range(3):
            for i in range(x0, x1):
                qc[a, bc + i] = q[a, b + i]


@njit(inline="always")
def _end_span(ny, R, yo):
    """The y rows the transposed copy holds, [yo - R, ny - yo + R) within the lattice: the first, where it
    sits in a copy row, and how many (unsigned, so that the copy loops carry no wraparound checks)."""
    j0 = max(np.int64(yo) - np.int64(R), 0)
    j1 = min(np.int64(ny) + np.int64(R) - np.int64(yo), np.int64(ny))
    return j0, U(np.int64(R) + j0 - np.int64(yo)), U(j1 - j0)


@njit(parallel=True)
def _scatter_ends(T, Tt, nx, ny, nz, sx, sy, cen, sxt, spt, R, L, B, yo, npad_t):
    """Tt <- the x-end columns of T, y innermost, y in [yo - R, ny - yo + R) (:func:`_frames`; pads stay zero)."""
    j0, off, cnt = _end_span(ny, R, yo)
    for kk in prange(nz):
        k = U(kk)
        for p in range(2 * B):
            xs = np.int64(p) - np.int64(R) if p < B else np.int64(nx - L - R) + np.int64(p - B)
            if xs < 0 or xs >= np.int64(nx):
                continue
            src = k * nx * ny + U(xs) + U(j0) * nx
            dst = U(p) * spt + (k + R) * sxt + off
            for j in range(cnt):
                Tt[dst + j] = T[src + j * nx]


@njit(parallel=True)
def _transpose_ends(q, qt, nx, ny, nz, sx, sy, cen, sxt, spt, R, L, B, yo, npad_t):
    """qt <- the x-end columns of the padded q, y innermost (the divergence's input in the transposed frame)."""
    j0, off, cnt = _end_span(ny, R, yo)
    for kk in prange(nz):
        k = U(kk)
        for p in range(2 * B):
            xs = np.int64(p) - np.int64(R) if p < B else np.int64(nx - L - R) + np.int64(p - B)
            if xs < 0 or xs >= np.int64(nx):
                continue
            src = k * sy + U(xs) + cen + U(j0) * sx
            dst = U(p) * spt + (k + R) * sxt + off
            for a in range(3):
                for j in range(cnt):
                    qt[a, dst + j] = q[a, src + j * sx]


@njit
def _project(pidx, P, q):
    """q_i <- P_i q_i on the Neumann particles (padded indices)."""
    for m in range(len(pidx)):
        i = pidx[m]
        qx, qy, qz = q[0, i], q[1, i], q[2, i]
        for a in range(3):
            q[a, i] = P[m, a, 0] * qx + P[m, a, 1] * qy + P[m, a, 2] * qz
