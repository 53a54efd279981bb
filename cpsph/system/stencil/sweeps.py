"""The class-stencil passes (numba): the row-by-row passes, the block sweeps and the corners.

Each pass reads one frame's padded field, its geometry (a :class:`~.records.Frame`, or the blocks with
their :data:`~.records.BLOCK_GEOMETRY`) and its tables (:class:`~.records.SphTables` for the one-pass
schemes; :class:`~.records.GradientTables` and :class:`~.records.DivergenceTables` for the two passes of
the others); the records' fields are resolved by name at compile time. Indices are unsigned (uint64)
throughout, so that LLVM vectorises the stencil loops. The inlined helpers live beside the passes that
inline them: numba's on-disk cache tracks a kernel's own module only (``make clean`` after editing a helper
elsewhere).
"""

from __future__ import annotations

import numba
import numpy as np
from numba import prange

from ...config import njit

U = np.uint64

# Offsets and pairs come in groups of 4 (padded with zero weights): one sweep along the row accumulates
# four of them, which halves the accumulator traffic of one sweep per offset.


@njit(inline="always")
def _col_varying(F, W, cz, cy, o, col, d, cen, base, lo, hi, wlo, acc):
    """acc[i] += (F_{i+o} - F_i) W[class(i), o, col] on a row segment whose class changes with i (x-ends)."""
    for i in range(lo, hi):
        acc[i] += (F[base + d + i] - F[base + cen + i]) * W[cz, cy, o, col, wlo + (i - lo)]


@njit(inline="always")
def _grad_vary4(T, deltas, W, cz, cy, wlo, g, base, cen, lo, hi, a0, a1, a2):
    """Gradient on a row segment whose class changes with i (the x-ends): 4 offsets per sweep.

    Indexed directly (no slices): on these 6-particle segments a slice's set-up cost more than the loop.
    """
    c = base + cen
    e0, e1, e2, e3 = base + deltas[g], base + deltas[g + 1], base + deltas[g + 2], base + deltas[g + 3]
    g1, g2, g3 = g + 1, g + 2, g + 3
    for i in range(lo, hi):
        tc = T[c + i]
        x = wlo + (i - lo)
        d0, d1, d2, d3 = T[e0 + i] - tc, T[e1 + i] - tc, T[e2 + i] - tc, T[e3 + i] - tc
        a0[i] += (
            d0 * W[cz, cy, g, 0, x] + d1 * W[cz, cy, g1, 0, x] + d2 * W[cz, cy, g2, 0, x] + d3 * W[cz, cy, g3, 0, x]
        )
        a1[i] += (
            d0 * W[cz, cy, g, 1, x] + d1 * W[cz, cy, g1, 1, x] + d2 * W[cz, cy, g2, 1, x] + d3 * W[cz, cy, g3, 1, x]
        )
        a2[i] += (
            d0 * W[cz, cy, g, 2, x] + d1 * W[cz, cy, g1, 2, x] + d2 * W[cz, cy, g2, 2, x] + d3 * W[cz, cy, g3, 2, x]
        )


@njit(inline="always")
def _div_vary4(q0, q1, q2, deltas, W, cz, cy, wlo, g, base, cen, lo, hi, acc):
    """Divergence on a row segment whose class changes with i (the x-ends): 4 offsets per sweep."""
    c = base + cen
    for e in range(4):
        d = base + deltas[g + e]
        o = g + e
        for i in range(lo, hi):
            x = wlo + (i - lo)
            acc[i] += (
                (q0[d + i] - q0[c + i]) * W[cz, cy, o, 0, x]
                + (q1[d + i] - q1[c + i]) * W[cz, cy, o, 1, x]
                + (q2[d + i] - q2[c + i]) * W[cz, cy, o, 2, x]
            )


@njit(inline="always")
def _source_at(src, m):
    """The separable source at particle m: ``c0 + sum_k tau_k S_k[m]`` (``src`` = S, tau, c0)."""
    S, tau, v = src
    for k in range(S.shape[0]):
        v += tau[k] * S[k, m]
    return v


@njit(inline="always")
def _add_source_run(src, out, lr, lis, n):
    """out[lr + i lis] += c0 + sum_k tau_k S_k[.] for i in [0, n): field by field, so that the loops vectorise."""
    S, tau, c0 = src
    for i in range(n):
        out[lr + i * lis] += c0
    for k in range(S.shape[0]):
        t, Sk = tau[k], S[k]
        for i in range(n):
            m = lr + i * lis
            out[m] += t * Sk[m]


@njit(inline="always")
def _row(r, ny, cls_y, cls_z, sy, irow):
    """Row r of a frame: its plane k, its row j in the plane, their classes and its corner base."""
    k = r // ny
    j = r - k * ny
    return k, j, cls_y[j], cls_z[k], k * sy + irow[j]


@njit(parallel=True)
def _gradient_pass(Tp, q, s, coef, conv_mode, fr, tab, scratch):
    """q_i = sum_o (T_{i+o} - T_i) w_o and the convection sum s_i (first pass of the two-pass schemes).

    ``fr`` is one frame (:class:`~.records.Frame`: the rows, their x segments, where each row's results go), ``Tp`` the
    padded field of that frame and ``tab`` its tables; q and s are the x-fastest arrays of the lattice.
    """
    fg = fr.geom[0]  # the frame's scalars (records.FRAME_GEOMETRY)
    ny, nz, sy, cen = fg.ny, fg.nz, fg.sy, fg.cen
    cls_y, cls_z, irow = fr.cls_y, fr.cls_z, fr.irow
    seg_lo, seg_hi, seg_w, orow, grow = fr.seg_lo, fr.seg_hi, fr.seg_w, fr.orow, fr.grow
    deltas, W, Wc = tab.deltas, tab.W, tab.Wc
    osy, os, gz, gs = fg.q_plane, fg.q_step, fg.out_plane, fg.out_step
    noff = len(deltas)
    nconv = Wc.shape[3]
    for rr in prange(ny * nz):
        k, j, cy, cz, base = _row(U(rr), ny, cls_y, cls_z, sy, irow)
        acc = scratch[numba.get_thread_id()]
        a0, a1, a2 = acc[0], acc[1], acc[2]
        for c in range(3 + nconv):
            acc[c, :] = 0.0
        for sg in range(len(seg_lo)):
            lo, hi, wlo = seg_lo[sg], seg_hi[sg], seg_w[sg]
            for g in range(0, noff, 4):
                _grad_vary4(Tp, deltas, W, cz, cy, wlo, g, base, cen, lo, hi, a0, a1, a2)
            for o in range(noff):
                for c in range(nconv):
                    _col_varying(Tp, Wc, cz, cy, o, c, deltas[o], cen, base, lo, hi, wlo, acc[3 + c])
        pb = k * osy + orow[j]
        g = k * gz + grow[j]
        for sg in range(len(seg_lo)):  # the segments swept (frame_t: the y ends only)
            for i in range(seg_lo[sg], seg_hi[sg]):
                q[0, pb + i * os] = a0[i]
                q[1, pb + i * os] = a1[i]
                q[2, pb + i * os] = a2[i]
        if conv_mode == 1:  # central: a_i . q_i (before the Neumann projection, as the general path)
            for sg in range(len(seg_lo)):  # the segments swept (frame_t: the y ends only)
                for i in range(seg_lo[sg], seg_hi[sg]):
                    m = g + i * gs
                    s[m] = coef[0, m] * a0[i] + coef[1, m] * a1[i] + coef[2, m] * a2[i]
        elif conv_mode == 2:
            for sg in range(len(seg_lo)):  # the segments swept (frame_t: the y ends only)
                for i in range(seg_lo[sg], seg_hi[sg]):
                    m = g + i * gs
                    v = 0.0
                    for c in range(nconv):
                        v += coef[c, m] * acc[3 + c, i]
                    s[m] = v


@njit(parallel=True)
def _divergence_pass(q, kc, s, has_s, src, out, fr, tab, scratch):
    """out_i = kc_i sum_o (q_{i+o} - q_i) . w_o + s_i + f_i (second pass of the two-pass Laplacian); q of the frame.

    ``src`` is a separable source's ``parts`` (:class:`cpsph.system.boundary.SeparableSource`), added here.
    """
    fg = fr.geom[0]  # the frame's scalars (records.FRAME_GEOMETRY)
    ny, nz, sy, cen = fg.ny, fg.nz, fg.sy, fg.cen
    cls_y, cls_z, irow = fr.cls_y, fr.cls_z, fr.irow
    seg_lo, seg_hi, seg_w, grow = fr.seg_lo, fr.seg_hi, fr.seg_w, fr.grow
    deltas, W = tab.deltas, tab.W
    gz, gs = fg.out_plane, fg.out_step
    noff = len(deltas)
    q0, q1, q2 = q[0], q[1], q[2]
    for rr in prange(ny * nz):
        k, j, cy, cz, base = _row(U(rr), ny, cls_y, cls_z, sy, irow)
        acc = scratch[numba.get_thread_id(), 0]
        acc[:] = 0.0
        for sg in range(len(seg_lo)):
            lo, hi, wlo = seg_lo[sg], seg_hi[sg], seg_w[sg]
            for g in range(0, noff, 4):
                _div_vary4(q0, q1, q2, deltas, W, cz, cy, wlo, g, base, cen, lo, hi, acc)
        g = k * gz + grow[j]
        if has_s:
            for sg in range(len(seg_lo)):  # the segments swept (frame_t: the y ends only)
                for i in range(seg_lo[sg], seg_hi[sg]):
                    m = g + i * gs
                    out[m] = kc[m] * acc[i] + s[m] + _source_at(src, m)
        else:
            for sg in range(len(seg_lo)):  # the segments swept (frame_t: the y ends only)
                for i in range(seg_lo[sg], seg_hi[sg]):
                    m = g + i * gs
                    out[m] = kc[m] * acc[i] + _source_at(src, m)


@njit(parallel=True)
def _sph_pass(Tp, kc, coef, src, out, fr, tab, scratch):
    """out_i = kc_i sum_o (T_{i+o} - T_i) L_o + sum_c coef[c-1]_i sum_o (T_{i+o} - T_i) W_c,o (one pass: sph, taylor2, taylor4).

    Any number of columns: ``tab.W`` (the "sph" table W) has column 0 symmetric on the interior (the
    Brookshaw weight, scaled by kc) and columns 1.. antisymmetric there (scaled by ``coef[c - 1]``).
    """
    fg = fr.geom[0]  # the frame's scalars (records.FRAME_GEOMETRY)
    ny, nz, sy, cen = fg.ny, fg.nz, fg.sy, fg.cen
    cls_y, cls_z, irow = fr.cls_y, fr.cls_z, fr.irow
    seg_lo, seg_hi, seg_w, grow = fr.seg_lo, fr.seg_hi, fr.seg_w, fr.grow
    deltas, W = tab.deltas, tab.W
    gz, gs = fg.out_plane, fg.out_step
    noff = len(deltas)
    ncol = W.shape[3]
    for rr in prange(ny * nz):
        k, j, cy, cz, base = _row(U(rr), ny, cls_y, cls_z, sy, irow)
        acc = scratch[numba.get_thread_id()]
        for c in range(ncol):
            acc[c, :] = 0.0
        a0 = acc[0]
        for sg in range(len(seg_lo)):
            lo, hi, wlo = seg_lo[sg], seg_hi[sg], seg_w[sg]
            for o in range(noff):
                for c in range(ncol):
                    _col_varying(Tp, W, cz, cy, o, c, deltas[o], cen, base, lo, hi, wlo, acc[c])
        g = k * gz + grow[j]
        for sg in range(len(seg_lo)):  # the segments swept (frame_t: the y ends only)
            for i in range(seg_lo[sg], seg_hi[sg]):
                m = g + i * gs
                v = kc[m] * a0[i]
                for c in range(1, ncol):
                    v += coef[c - 1, m] * acc[c, i]
                out[m] = v + _source_at(src, m)


# ---- the frames in blocks (layout._blocks) --------------------------------------------------------------
# Rows of the x frame that share a class (y, z) are consecutive in the padded field (stride sx), so one
# sweep can cover several of them: the loop runs over t in [0, n) from the first row's x = L to the last
# row's x = nx - L, through the x-end columns and the pad in between (their results are dropped: the
# transposed frame computes the x-ends). Per-row sweeps spend about as much in each sweep's set-up (pointers,
# weights, LLVM's run-time alias checks) as in its loop (docs/performance.md).


@njit(inline="always")
def _pairs4(T, P, M, Wp, g, st, n, a0, a1, a2):
    """a += sum over 4 interior pairs of (T_{t+o} - T_{t-o}) w_o for t in [0, n) (indices from st)."""
    p0, p1, p2, p3 = st + P[g], st + P[g + 1], st + P[g + 2], st + P[g + 3]
    m0, m1, m2, m3 = st + M[g], st + M[g + 1], st + M[g + 2], st + M[g + 3]
    u0, u1, u2, u3 = Wp[g, 0], Wp[g + 1, 0], Wp[g + 2, 0], Wp[g + 3, 0]
    v0, v1, v2, v3 = Wp[g, 1], Wp[g + 1, 1], Wp[g + 2, 1], Wp[g + 3, 1]
    s0, s1, s2, s3 = Wp[g, 2], Wp[g + 1, 2], Wp[g + 2, 2], Wp[g + 3, 2]
    for t in range(n):
        d0, d1 = T[p0 + t] - T[m0 + t], T[p1 + t] - T[m1 + t]
        d2, d3 = T[p2 + t] - T[m2 + t], T[p3 + t] - T[m3 + t]
        a0[t] += d0 * u0 + d1 * u1 + d2 * u2 + d3 * u3
        a1[t] += d0 * v0 + d1 * v1 + d2 * v2 + d3 * v3
        a2[t] += d0 * s0 + d1 * s1 + d2 * s2 + d3 * s3


@njit(inline="always")
def _list4(T, d, w, g, st, cen, n, a0, a1, a2):
    """a += sum over 4 listed offsets of (T_{t+o} - T_t) w_o (d: offsets, w: (noff, 3) weights)."""
    c = st + cen
    e0, e1, e2, e3 = st + d[g], st + d[g + 1], st + d[g + 2], st + d[g + 3]
    u0, u1, u2, u3 = w[g, 0], w[g + 1, 0], w[g + 2, 0], w[g + 3, 0]
    v0, v1, v2, v3 = w[g, 1], w[g + 1, 1], w[g + 2, 1], w[g + 3, 1]
    s0, s1, s2, s3 = w[g, 2], w[g + 1, 2], w[g + 2, 2], w[g + 3, 2]
    for t in range(n):
        tc = T[c + t]
        d0, d1, d2, d3 = T[e0 + t] - tc, T[e1 + t] - tc, T[e2 + t] - tc, T[e3 + t] - tc
        a0[t] += d0 * u0 + d1 * u1 + d2 * u2 + d3 * u3
        a1[t] += d0 * v0 + d1 * v1 + d2 * v2 + d3 * v3
        a2[t] += d0 * s0 + d1 * s1 + d2 * s2 + d3 * s3


@njit(inline="always")
def _scalar4(F, d, w, g, st, cen, n, acc):
    """acc += sum over 4 offsets of (F_{t+o} - F_t) w_e (w: per-offset scalars)."""
    c = st + cen
    e0, e1, e2, e3 = st + d[g], st + d[g + 1], st + d[g + 2], st + d[g + 3]
    w0, w1, w2, w3 = w[g], w[g + 1], w[g + 2], w[g + 3]
    for t in range(n):
        fc = F[c + t]
        acc[t] += (F[e0 + t] - fc) * w0 + (F[e1 + t] - fc) * w1 + (F[e2 + t] - fc) * w2 + (F[e3 + t] - fc) * w3


@njit(inline="always")
def _anti4(F, P, M, w, g, st, n, acc):
    """acc += sum over 4 pairs of (F_{t+o} - F_{t-o}) w_o (one component)."""
    p0, p1, p2, p3 = st + P[g], st + P[g + 1], st + P[g + 2], st + P[g + 3]
    m0, m1, m2, m3 = st + M[g], st + M[g + 1], st + M[g + 2], st + M[g + 3]
    w0, w1, w2, w3 = w[g], w[g + 1], w[g + 2], w[g + 3]
    for t in range(n):
        acc[t] += (
            (F[p0 + t] - F[m0 + t]) * w0
            + (F[p1 + t] - F[m1 + t]) * w1
            + ((F[p2 + t] - F[m2 + t]) * w2 + (F[p3 + t] - F[m3 + t]) * w3)
        )


@njit(inline="always")
def _anti8(F, P, M, w, g, st, n, acc):
    """acc += sum over 8 pairs of (F_{t+o} - F_{t-o}) w_o (one component)."""
    p0, p1, p2, p3 = st + P[g], st + P[g + 1], st + P[g + 2], st + P[g + 3]
    p4, p5, p6, p7 = st + P[g + 4], st + P[g + 5], st + P[g + 6], st + P[g + 7]
    m0, m1, m2, m3 = st + M[g], st + M[g + 1], st + M[g + 2], st + M[g + 3]
    m4, m5, m6, m7 = st + M[g + 4], st + M[g + 5], st + M[g + 6], st + M[g + 7]
    w0, w1, w2, w3, w4, w5, w6, w7 = w[g], w[g + 1], w[g + 2], w[g + 3], w[g + 4], w[g + 5], w[g + 6], w[g + 7]
    for t in range(n):
        acc[t] += (
            ((F[p0 + t] - F[m0 + t]) * w0 + (F[p1 + t] - F[m1 + t]) * w1)
            + ((F[p2 + t] - F[m2 + t]) * w2 + (F[p3 + t] - F[m3 + t]) * w3)
            + ((F[p4 + t] - F[m4 + t]) * w4 + (F[p5 + t] - F[m5 + t]) * w5)
            + ((F[p6 + t] - F[m6 + t]) * w6 + (F[p7 + t] - F[m7 + t]) * w7)
        )


@njit(inline="always")
def _mirror4(T, P, M, w, g, st, cen, n, a_s, a_1, a_2):
    """Over 4 mirror pairs (:func:`~.tables._mirror`): a_s += A (T_{t+o} - T_{t+o'}), a_1, a_2 += S (T_{t+o} + T_{t+o'} - 2 T_t)."""
    c = st + cen
    p0, p1, p2, p3 = st + P[g], st + P[g + 1], st + P[g + 2], st + P[g + 3]
    m0, m1, m2, m3 = st + M[g], st + M[g + 1], st + M[g + 2], st + M[g + 3]
    u0, u1, u2, u3 = w[g, 0], w[g + 1, 0], w[g + 2, 0], w[g + 3, 0]
    v0, v1, v2, v3 = w[g, 1], w[g + 1, 1], w[g + 2, 1], w[g + 3, 1]
    s0, s1, s2, s3 = w[g, 2], w[g + 1, 2], w[g + 2, 2], w[g + 3, 2]
    for t in range(n):
        tc2 = 2.0 * T[c + t]
        x0, y0, x1, y1 = T[p0 + t], T[m0 + t], T[p1 + t], T[m1 + t]
        x2, y2, x3, y3 = T[p2 + t], T[m2 + t], T[p3 + t], T[m3 + t]
        d0, d1, d2, d3 = x0 - y0, x1 - y1, x2 - y2, x3 - y3
        e0, e1, e2, e3 = x0 + y0 - tc2, x1 + y1 - tc2, x2 + y2 - tc2, x3 + y3 - tc2
        a_s[t] += d0 * u0 + d1 * u1 + d2 * u2 + d3 * u3
        a_1[t] += e0 * v0 + e1 * v1 + e2 * v2 + e3 * v3
        a_2[t] += e0 * s0 + e1 * s1 + e2 * s2 + e3 * s3


@njit(inline="always")
def _list2(T, d, w, g, st, cen, n, a_1, a_2):
    """a_1, a_2 += sum over 4 listed offsets of (T_{t+o} - T_t) w_o (w: (noff, 2) weights)."""
    c = st + cen
    e0, e1, e2, e3 = st + d[g], st + d[g + 1], st + d[g + 2], st + d[g + 3]
    v0, v1, v2, v3 = w[g, 0], w[g + 1, 0], w[g + 2, 0], w[g + 3, 0]
    s0, s1, s2, s3 = w[g, 1], w[g + 1, 1], w[g + 2, 1], w[g + 3, 1]
    for t in range(n):
        tc = T[c + t]
        d0, d1, d2, d3 = T[e0 + t] - tc, T[e1 + t] - tc, T[e2 + t] - tc, T[e3 + t] - tc
        a_1[t] += d0 * v0 + d1 * v1 + d2 * v2 + d3 * v3
        a_2[t] += d0 * s0 + d1 * s1 + d2 * s2 + d3 * s3


@njit(parallel=True)
def _gradient_blocks(Tp, q, s, coef, conv_mode, blk, bg, tab, scratch):
    """The gradient pass (:func:`_gradient_pass`) on a frame's blocks of one class (:func:`~.layout._blocks`)."""
    pair_p, pair_m, pair_w, Wc = tab.pair_p, tab.pair_m, tab.pair_w, tab.Wc
    int_d, int_w, int_n = tab.int_d, tab.int_w, tab.int_n
    nz_n, nz_d, nz_w = tab.conv_n, tab.conv_d, tab.conv_w
    g0 = bg[0]  # the blocks' geometry (records.BLOCK_GEOMETRY)
    m_r, rs, qrs, qis = g0.row_len, g0.row_stride, g0.q_row, g0.q_step
    lrs, lis, cen, interior = g0.out_row, g0.out_step, g0.cen, g0.interior
    npair = len(pair_p)
    nconv = Wc.shape[3]
    for b in prange(blk.shape[0]):
        st, nr, ca, cb, qb, lb = blk[b, 0], blk[b, 1], blk[b, 2], blk[b, 3], blk[b, 4], blk[b, 5]
        live = blk[b, 6] == U(0)  # not all Dirichlet: the divergence reads its convection sum
        ncv = nconv if live else 0
        acc = scratch[numba.get_thread_id()]
        n = (nr - U(1)) * rs + m_r
        for c in range(3 + ncv):
            for t in range(n):
                acc[c, t] = 0.0
        a0, a1, a2 = acc[0], acc[1], acc[2]
        if ca == interior and cb == interior:
            for g in range(0, npair, 4):
                _pairs4(Tp, pair_p, pair_m, pair_w, g, st, n, a0, a1, a2)
            for c in range(ncv):
                for g in range(0, int_n[c], 4):
                    _scalar4(Tp, int_d[c], int_w[c], g, st, cen, n, acc[3 + c])
        elif tab.mirror_ok[cb, ca] != U(0):  # the sweep axis's mirror pairs (_mirror)
            a_s, a_1, a_2 = acc[bg[0].axis], acc[bg[0].side0], acc[bg[0].side1]
            mp, mm, mw = tab.mirror_p[cb, ca], tab.mirror_m[cb, ca], tab.mirror_w[cb, ca]
            for g in range(0, tab.mirror_n[cb, ca], 4):
                _mirror4(Tp, mp, mm, mw, g, st, cen, n, a_s, a_1, a_2)
            sd, sw = tab.plane_d[cb, ca], tab.plane_w[cb, ca]
            for g in range(0, tab.plane_n[cb, ca], 4):
                _list2(Tp, sd, sw, g, st, cen, n, a_1, a_2)
        else:
            gd, gw = tab.grad_d[cb, ca], tab.grad_w[cb, ca]
            for g in range(0, tab.grad_n[cb, ca], 4):
                _list4(Tp, gd, gw, g, st, cen, n, a0, a1, a2)
        if ca != interior or cb != interior:
            for c in range(ncv):
                nzd, nzw = nz_d[cb, ca, c], nz_w[cb, ca, c]
                for g in range(0, nz_n[cb, ca, c], 4):
                    _scalar4(Tp, nzd, nzw, g, st, cen, n, acc[3 + c])
        for r in range(nr):
            pb = qb + r * qrs
            lr = lb + r * lrs
            o = r * rs
            for i in range(m_r):
                q[0, pb + i * qis] = a0[o + i]
                q[1, pb + i * qis] = a1[o + i]
                q[2, pb + i * qis] = a2[o + i]
            if not live:
                continue
            if conv_mode == 1:
                for i in range(m_r):
                    m = lr + i * lis
                    s[m] = coef[0, m] * a0[o + i] + coef[1, m] * a1[o + i] + coef[2, m] * a2[o + i]
            elif conv_mode == 2:
                for i in range(m_r):
                    m = lr + i * lis
                    v = 0.0
                    for c in range(nconv):
                        v += coef[c, m] * acc[3 + c, o + i]
                    s[m] = v


@njit(parallel=True)
def _divergence_blocks(q, kc, s, has_s, src, out, blk, bg, tab, scratch):
    """The divergence pass (:func:`_divergence_pass`) on a frame's blocks of one class; q of the frame.

    Blocks of Dirichlet particles only are skipped (their rows of F are zeroed after the passes).
    """
    cp, cm, cw = tab.div_pair_p, tab.div_pair_m, tab.div_pair_w
    g0 = bg[0]  # the blocks' geometry (records.BLOCK_GEOMETRY)
    m_r, rs, lrs, lis, cen, interior = g0.row_len, g0.row_stride, g0.out_row, g0.out_step, g0.cen, g0.interior
    npc = cp.shape[1]
    q0, q1, q2 = q[0], q[1], q[2]
    for b in prange(blk.shape[0]):
        if blk[b, 6] != U(0):
            continue
        st, nr, ca, cb, lb = blk[b, 0], blk[b, 1], blk[b, 2], blk[b, 3], blk[b, 5]
        acc = scratch[numba.get_thread_id(), 0]
        n = (nr - U(1)) * rs + m_r
        for t in range(n):
            acc[t] = 0.0
        if ca == interior and cb == interior:
            for g in range(0, npc, 8):
                _anti8(q0, cp[0], cm[0], cw[0], g, st, n, acc)
            for g in range(0, npc, 8):
                _anti8(q1, cp[1], cm[1], cw[1], g, st, n, acc)
            for g in range(0, npc, 8):
                _anti8(q2, cp[2], cm[2], cw[2], g, st, n, acc)
        elif tab.mirror_ok[cb, ca] != U(0):  # the sweep axis's mirror pairs (_mirror)
            ap, am, aw = tab.axis_p[cb, ca], tab.axis_m[cb, ca], tab.axis_w[cb, ca]
            for g in range(0, tab.axis_n[cb, ca], 4):
                _anti4(q[bg[0].axis], ap, am, aw, g, st, n, acc)
            for k in range(2):
                qk = q[bg[0].side0] if k == 0 else q[bg[0].side1]
                yp, ym, yw = tab.side_p[cb, ca, k], tab.side_m[cb, ca, k], tab.side_w[cb, ca, k]
                for g in range(0, tab.side_n[cb, ca, k], 4):
                    _sym4(qk, yp, ym, yw, g, st, cen, n, acc)
                zd, zw = tab.side_plane_d[cb, ca, k], tab.side_plane_w[cb, ca, k]
                for g in range(0, tab.side_plane_n[cb, ca, k], 4):
                    _scalar4(qk, zd, zw, g, st, cen, n, acc)
        else:
            cnt, dd, dw = tab.div_n[cb, ca], tab.div_d[cb, ca], tab.div_w[cb, ca]
            for g in range(0, cnt[0], 4):
                _scalar4(q0, dd[0], dw[0], g, st, cen, n, acc)
            for g in range(0, cnt[1], 4):
                _scalar4(q1, dd[1], dw[1], g, st, cen, n, acc)
            for g in range(0, cnt[2], 4):
                _scalar4(q2, dd[2], dw[2], g, st, cen, n, acc)
        for r in range(nr):
            lr = lb + r * lrs
            o = r * rs
            if has_s:
                for i in range(m_r):
                    m = lr + i * lis
                    out[m] = kc[m] * acc[o + i] + s[m]
            else:
                for i in range(m_r):
                    m = lr + i * lis
                    out[m] = kc[m] * acc[o + i]
            _add_source_run(src, out, lr, lis, m_r)


@njit(inline="always")
def _sym4(T, P, M, w, g, st, cen, n, acc):
    """acc += sum over 4 interior pairs of (T_{t+o} + T_{t-o} - 2 T_t) w_o (a symmetric column)."""
    c = st + cen
    p0, p1, p2, p3 = st + P[g], st + P[g + 1], st + P[g + 2], st + P[g + 3]
    m0, m1, m2, m3 = st + M[g], st + M[g + 1], st + M[g + 2], st + M[g + 3]
    w0, w1, w2, w3 = w[g], w[g + 1], w[g + 2], w[g + 3]
    for t in range(n):
        tc2 = 2.0 * T[c + t]
        acc[t] += (
            (T[p0 + t] + T[m0 + t] - tc2) * w0
            + (T[p1 + t] + T[m1 + t] - tc2) * w1
            + ((T[p2 + t] + T[m2 + t] - tc2) * w2 + (T[p3 + t] + T[m3 + t] - tc2) * w3)
        )


@njit(parallel=True)
def _sph_blocks(Tp, kc, coef, src, out, blk, bg, tab, scratch):
    """The one-pass schemes (:func:`_sph_pass`) on a frame's blocks of one class (:func:`~.layout._blocks`)."""
    W, pair_p, pair_m, pair_w = tab.W, tab.pair_p, tab.pair_m, tab.pair_w
    g0 = bg[0]  # the blocks' geometry (records.BLOCK_GEOMETRY)
    m_r, rs, lrs, lis, cen, interior = g0.row_len, g0.row_stride, g0.out_row, g0.out_step, g0.cen, g0.interior
    npair = len(pair_p)
    ncol = W.shape[3]
    for b in prange(blk.shape[0]):
        if blk[b, 6] != U(0):  # Dirichlet particles only
            continue
        st, nr, ca, cb, lb = blk[b, 0], blk[b, 1], blk[b, 2], blk[b, 3], blk[b, 5]
        acc = scratch[numba.get_thread_id()]
        n = (nr - U(1)) * rs + m_r
        for c in range(ncol):
            for t in range(n):
                acc[c, t] = 0.0
        if ca == interior and cb == interior:
            for g in range(0, npair, 4):
                _sym4(Tp, pair_p, pair_m, pair_w[:, 0], g, st, cen, n, acc[0])
            for c in range(1, ncol):
                for g in range(0, npair, 4):
                    _anti4(Tp, pair_p, pair_m, pair_w[:, c], g, st, n, acc[c])
        else:
            for c in range(ncol):
                ld, lw = tab.list_d[cb, ca, c], tab.list_w[cb, ca, c]
                for g in range(0, tab.list_n[cb, ca, c], 4):
                    _scalar4(Tp, ld, lw, g, st, cen, n, acc[c])
        for r in range(nr):
            lr = lb + r * lrs
            o = r * rs
            for i in range(m_r):
                m = lr + i * lis
                v = kc[m] * acc[0, o + i]
                for c in range(1, ncol):
                    v += coef[c - 1, m] * acc[c, o + i]
                out[m] = v
            _add_source_run(src, out, lr, lis, m_r)


@njit(parallel=True)
def _corner_gradient(T, q, s, coef, conv_mode, corners, conv, w, wc):
    """The gradient pass on the corner particles (:func:`~.layout._corners`): q_i and the convection sum s_i
    (T unpadded)."""
    ptr, col, pc, lat = corners.ptr, corners.col, corners.pc, corners.lat
    cptr, ccol = conv.ptr, conv.col
    nconv = wc.shape[1]
    for r in prange(len(lat)):
        m = lat[r]
        tc = T[m]
        gx = gy = gz = 0.0
        for p in range(ptr[r], ptr[r + 1]):
            d = T[col[p]] - tc
            gx += d * w[p, 0]
            gy += d * w[p, 1]
            gz += d * w[p, 2]
        i = pc[r]
        q[0, i], q[1, i], q[2, i] = gx, gy, gz
        if conv_mode == 1:
            s[m] = coef[0, m] * gx + coef[1, m] * gy + coef[2, m] * gz
        elif conv_mode == 2:
            v = 0.0
            for k in range(nconv):
                a = 0.0
                for p in range(cptr[r], cptr[r + 1]):
                    a += (T[ccol[p]] - tc) * wc[p, k]
                v += coef[k, m] * a
            s[m] = v


@njit(parallel=True)
def _corner_divergence(q, kc, s, has_s, src, out, corners, w):
    """The divergence pass on the corner particles that are not Dirichlet particles."""
    ptr, col, pc, lat, live = corners.ptr, corners.col_q, corners.pc, corners.lat, corners.live
    for rr in prange(len(live)):
        r = live[rr]
        c, m = pc[r], lat[r]
        qx, qy, qz = q[0, c], q[1, c], q[2, c]
        acc = 0.0
        for p in range(ptr[r], ptr[r + 1]):
            j = col[p]
            acc += (q[0, j] - qx) * w[p, 0] + (q[1, j] - qy) * w[p, 1] + (q[2, j] - qz) * w[p, 2]
        out[m] = kc[m] * acc + (s[m] if has_s else 0.0) + _source_at(src, m)


@njit(parallel=True)
def _corner_sph(T, kc, coef, src, out, corners, w):
    """The one-pass schemes on the corner particles that are not Dirichlet particles (T unpadded)."""
    ptr, col, lat, live = corners.ptr, corners.col, corners.lat, corners.live
    ncol = w.shape[1]
    for rr in prange(len(live)):
        r = live[rr]
        m = lat[r]
        tc = T[m]
        v = 0.0
        for k in range(ncol):
            a = 0.0
            for p in range(ptr[r], ptr[r + 1]):
                a += (T[col[p]] - tc) * w[p, k]
            v += (kc[m] if k == 0 else coef[k - 1, m]) * a
        out[m] = v + _source_at(src, m)
