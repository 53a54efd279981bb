"""Numba kernels of the surface filler (:mod:`.fill`): closest points on triangles, a uniform grid of bins,
ray crossings of lattice rows, dense samples of the surface, greedy thinning and nearest-particle volumes.

The grid is the lattice's: cell ``(a, b, c)`` (x fastest, flat index ``(c ny + b) nx + a``) is the cube of
side ``h = d0`` centred on the lattice point ``o + d0 (i0 + (a, b, c))``, so a lattice point and its cell
share one index. A triangle is registered in every cell it may touch: those of its bounding box whose
centre is within the half diagonal ``sqrt(3)/2 h`` of it (a cube that meets the triangle has its centre that
close, so nothing is missed, and a large inclined triangle fills a slab, not its whole box).

Closest point on a triangle: Ericson, *Real-Time Collision Detection*, section 5.1.5 (the Voronoi regions
of the vertices, then of the edges, else the face), returning barycentric coordinates and the region
(:data:`FACE`; ``1 + i`` vertex i; ``4 + e`` edge e, from corner e to corner e + 1).

Row crossings: a ray along +x at ``(y, z)`` crosses a triangle where ``(y, z)`` is inside its projection.
The three edge functions ``E_ab(p) = (b - a) x (p - a)`` are evaluated with each edge's end points in one
canonical order (lexicographic in (y, z)), so the two triangles of an edge see exactly opposite values and a
ray through the edge counts once; an exact zero takes the sign of the symbolic perturbation
``p + (eps, eps^2)`` (Simulation of Simplicity): ``-sign(b_z - a_z)``, else ``sign(b_y - a_y)``. A
triangle parallel to x projects to a segment and is never crossed. The caller also offsets every ray by a
tiny irrational fraction of d0, so lattice-aligned vertices and edges are not hit at all.
"""

from __future__ import annotations

import numpy as np
from numba import prange

from ..config import exact_njit as njit  # discrete decisions: the same however compiled

FACE = 0


@njit(inline="always")
def closest_point(px, py, pz, C, t):
    """The point of triangle ``C[t]`` (3 corners) nearest to p: (qx, qy, qz, u, v, w, region), q = u a + v b + w c."""
    a0, a1, a2 = C[t, 0, 0], C[t, 0, 1], C[t, 0, 2]
    b0, b1, b2 = C[t, 1, 0], C[t, 1, 1], C[t, 1, 2]
    c0, c1, c2 = C[t, 2, 0], C[t, 2, 1], C[t, 2, 2]
    ab0, ab1, ab2 = b0 - a0, b1 - a1, b2 - a2
    ac0, ac1, ac2 = c0 - a0, c1 - a1, c2 - a2
    ap0, ap1, ap2 = px - a0, py - a1, pz - a2
    d1 = ab0 * ap0 + ab1 * ap1 + ab2 * ap2
    d2 = ac0 * ap0 + ac1 * ap1 + ac2 * ap2
    if d1 <= 0.0 and d2 <= 0.0:
        return a0, a1, a2, 1.0, 0.0, 0.0, 1
    bp0, bp1, bp2 = px - b0, py - b1, pz - b2
    d3 = ab0 * bp0 + ab1 * bp1 + ab2 * bp2
    d4 = ac0 * bp0 + ac1 * bp1 + ac2 * bp2
    if d3 >= 0.0 and d4 <= d3:
        return b0, b1, b2, 0.0, 1.0, 0.0, 2
    vc = d1 * d4 - d3 * d2
    if vc <= 0.0 and d1 >= 0.0 and d3 <= 0.0:
        v = d1 / (d1 - d3)
        return a0 + v * ab0, a1 + v * ab1, a2 + v * ab2, 1.0 - v, v, 0.0, 4
    cp0, cp1, cp2 = px - c0, py - c1, pz - c2
    d5 = ab0 * cp0 + ab1 * cp1 + ab2 * cp2
    d6 = ac0 * cp0 + ac1 * cp1 + ac2 * cp2
    if d6 >= 0.0 and d5 <= d6:
        return c0, c1, c2, 0.0, 0.0, 1.0, 3
    vb = d5 * d2 - d1 * d6
    if vb <= 0.0 and d2 >= 0.0 and d6 <= 0.0:
        w = d2 / (d2 - d6)
        return a0 + w * ac0, a1 + w * ac1, a2 + w * ac2, 1.0 - w, 0.0, w, 6
    va = d3 * d6 - d5 * d4
    if va <= 0.0 and d4 - d3 >= 0.0 and d5 - d6 >= 0.0:
        w = (d4 - d3) / ((d4 - d3) + (d5 - d6))
        return b0 + w * (c0 - b0), b1 + w * (c1 - b1), b2 + w * (c2 - b2), 0.0, 1.0 - w, w, 5
    den = va + vb + vc
    v = vb / den
    w = vc / den
    return a0 + ab0 * v + ac0 * w, a1 + ab1 * v + ac1 * w, a2 + ab2 * v + ac2 * w, 1.0 - v - w, v, w, FACE


@njit
def register_triangles(C, ok, o, i0, d0, dims):
    """CSR (cell_start, cell_tris) of the triangles ``ok`` in the cells they may touch (ascending within a cell)."""
    nx, ny, nz = dims[0], dims[1], dims[2]
    lim = 0.75 * d0 * d0 * (1.0 + 1e-9)
    cap = 8 * C.shape[0] + 16
    cells = np.empty(cap, np.int64)
    tris = np.empty(cap, np.int64)
    n = 0
    lo = np.empty(3, np.int64)
    hi = np.empty(3, np.int64)
    for t in range(C.shape[0]):
        if not ok[t]:
            continue
        for d in range(3):
            mn = min(C[t, 0, d], C[t, 1, d], C[t, 2, d])
            mx = max(C[t, 0, d], C[t, 1, d], C[t, 2, d])
            lo[d] = max(int(np.floor((mn - o[d]) / d0 - i0[d] + 0.5)), 0)
            hi[d] = min(int(np.floor((mx - o[d]) / d0 - i0[d] + 0.5)), dims[d] - 1)
        for c in range(lo[2], hi[2] + 1):
            z = o[2] + d0 * (i0[2] + c)
            for b in range(lo[1], hi[1] + 1):
                y = o[1] + d0 * (i0[1] + b)
                for a in range(lo[0], hi[0] + 1):
                    x = o[0] + d0 * (i0[0] + a)
                    q0, q1, q2, _, _, _, _ = closest_point(x, y, z, C, t)
                    if (q0 - x) ** 2 + (q1 - y) ** 2 + (q2 - z) ** 2 <= lim:
                        if n == cap:
                            cap *= 2
                            cells2 = np.empty(cap, np.int64)
                            tris2 = np.empty(cap, np.int64)
                            cells2[:n] = cells[:n]
                            tris2[:n] = tris[:n]
                            cells, tris = cells2, tris2
                        cells[n] = (c * ny + b) * nx + a
                        tris[n] = t
                        n += 1
    return _csr(cells[:n], tris[:n], nx * ny * nz)


@njit
def _csr(keys, values, n_keys):
    """Counting sort of ``values`` by ``keys`` (stable): (start (n_keys+1,), values in key order)."""
    start = np.zeros(n_keys + 1, np.int64)
    for k in keys:
        start[k + 1] += 1
    for k in range(n_keys):
        start[k + 1] += start[k]
    fill = start[:-1].copy()
    out = np.empty(len(values), values.dtype)
    for p in range(len(keys)):
        out[fill[keys[p]]] = values[p]
        fill[keys[p]] += 1
    return start, out


@njit
def csr(keys, values, n_keys):
    return _csr(keys, values, n_keys)


@njit(inline="always")
def _edge(py, pz, V, i, j):
    """(E_ij(p), sign under the symbolic perturbation), the edge's end points taken in (y, z) order."""
    flip = 1.0
    if V[j, 1] < V[i, 1] or (V[j, 1] == V[i, 1] and V[j, 2] < V[i, 2]):
        i, j = j, i
        flip = -1.0
    ay, az, by, bz = V[i, 1], V[i, 2], V[j, 1], V[j, 2]
    e = (by - ay) * (pz - az) - (bz - az) * (py - ay)
    if e > 0.0:
        s = 1.0
    elif e < 0.0:
        s = -1.0
    elif bz != az:
        s = -1.0 if bz > az else 1.0
    else:
        s = 1.0 if by > ay else (-1.0 if by < ay else 0.0)
    return flip * e, flip * s


@njit
def row_crossings(V, F, ok, y0, z0, s, ny, nz, dy, dz):
    """Crossings of the rays along +x at ``(y0 + s j + dy, z0 + s k + dz)`` (row ``k ny + j``) with the
    triangles: (row_start, x sorted within each row, number of rows crossed an odd number of times)."""
    cap = 4 * F.shape[0] + 16
    rows = np.empty(cap, np.int64)
    xs = np.empty(cap)
    n = 0
    for t in range(F.shape[0]):
        if not ok[t]:
            continue
        ia, ib, ic = F[t, 0], F[t, 1], F[t, 2]
        ymn, ymx = min(V[ia, 1], V[ib, 1], V[ic, 1]), max(V[ia, 1], V[ib, 1], V[ic, 1])
        zmn, zmx = min(V[ia, 2], V[ib, 2], V[ic, 2]), max(V[ia, 2], V[ib, 2], V[ic, 2])
        j0 = max(int(np.floor((ymn - dy - y0) / s)), 0)
        j1 = min(int(np.ceil((ymx - dy - y0) / s)), ny - 1)
        k0 = max(int(np.floor((zmn - dz - z0) / s)), 0)
        k1 = min(int(np.ceil((zmx - dz - z0) / s)), nz - 1)
        for k in range(k0, k1 + 1):
            pz = z0 + s * k + dz
            for j in range(j0, j1 + 1):
                py = y0 + s * j + dy
                ebc, sa = _edge(py, pz, V, ib, ic)
                eca, sb = _edge(py, pz, V, ic, ia)
                eab, sc = _edge(py, pz, V, ia, ib)
                if sa == 0.0 or sa != sb or sb != sc:
                    continue
                den = ebc + eca + eab
                if den == 0.0:
                    continue
                if n == cap:
                    cap *= 2
                    rows2 = np.empty(cap, np.int64)
                    xs2 = np.empty(cap)
                    rows2[:n] = rows[:n]
                    xs2[:n] = xs[:n]
                    rows, xs = rows2, xs2
                rows[n] = k * ny + j
                xs[n] = (ebc * V[ia, 0] + eca * V[ib, 0] + eab * V[ic, 0]) / den
                n += 1
    start, out = _csr(rows[:n], xs[:n], ny * nz)
    odd = 0
    for r in range(ny * nz):
        out[start[r] : start[r + 1]].sort()
        odd += (start[r + 1] - start[r]) & 1
    return start, out, odd


@njit
def classify_rows(start, xs, x0, i0, s, nx):
    """(rows * nx,) bool: the points ``x0 + s (i0 + a)`` of each row inside (an odd number of crossings before
    them)."""
    nrows = len(start) - 1
    inside = np.zeros(nrows * nx, np.bool_)
    for r in range(nrows):
        c, hi = start[r], start[r + 1]
        if c == hi:
            continue
        for a in range(nx):
            x = x0 + s * (i0 + a)
            while c < hi and xs[c] < x:
                c += 1
            inside[r * nx + a] = ((c - start[r]) & 1) == 1
    return inside


@njit(parallel=True)
def band_distances(cells, dims, o, i0, d0, C, cell_start, cell_tris):
    """For lattice points (flat indices): distance to the nearest triangle in the 27 cells around, exact
    below d0 (inf where none), with that triangle, barycentric coordinates, region and closest point."""
    nx, ny, nz = dims[0], dims[1], dims[2]
    n = len(cells)
    dist = np.full(n, np.inf)
    tri = np.full(n, -1, np.int64)
    bary = np.zeros((n, 3))
    code = np.zeros(n, np.int64)
    q = np.zeros((n, 3))
    for m in prange(n):
        cc = cells[m]
        a, b, c = cc % nx, (cc // nx) % ny, cc // (nx * ny)
        px, py, pz = o[0] + d0 * (i0[0] + a), o[1] + d0 * (i0[1] + b), o[2] + d0 * (i0[2] + c)
        best, bt = np.inf, -1
        for k in range(max(c - 1, 0), min(c + 2, nz)):
            for j in range(max(b - 1, 0), min(b + 2, ny)):
                for i in range(max(a - 1, 0), min(a + 2, nx)):
                    cell = (k * ny + j) * nx + i
                    for e in range(cell_start[cell], cell_start[cell + 1]):
                        t = cell_tris[e]
                        q0, q1, q2, u, v, w, cd = closest_point(px, py, pz, C, t)
                        d2 = (q0 - px) ** 2 + (q1 - py) ** 2 + (q2 - pz) ** 2
                        if d2 < best or (d2 == best and t < bt):
                            best, bt = d2, t
                            bary[m, 0], bary[m, 1], bary[m, 2], code[m] = u, v, w, cd
                            q[m, 0], q[m, 1], q[m, 2] = q0, q1, q2
        if bt >= 0:
            dist[m] = np.sqrt(best)
            tri[m] = bt
    return dist, tri, bary, code, q


@njit(inline="always")
def _scan_cell(cell, px, py, pz, region, X, item_region, start, items, dense, use_dense, best, bi):
    """The nearer of (bi, best) and the items of one cell (its dense one and its CSR ones of ``region``)."""
    if use_dense:
        j = dense[cell]
        if j >= 0:
            d2 = (X[j, 0] - px) ** 2 + (X[j, 1] - py) ** 2 + (X[j, 2] - pz) ** 2
            if d2 < best or (d2 == best and j < bi):
                best, bi = d2, j
    for e in range(start[cell], start[cell + 1]):
        j = items[e]
        if region >= 0 and item_region[j] != region:
            continue
        d2 = (X[j, 0] - px) ** 2 + (X[j, 1] - py) ** 2 + (X[j, 2] - pz) ** 2
        if d2 < best or (d2 == best and j < bi):
            best, bi = d2, j
    return best, bi


@njit
def ring_nearest(px, py, pz, region, X, item_region, start, items, dense, g, h, dims):
    """Nearest item to p (its index, squared distance; -1 if none) over the cells in growing rings: the CSR
    ``items`` of the region ``region`` (any if < 0), and the ``dense`` one-per-cell items (-1: none; an array
    of length 1 disables them). Ties go to the lower index. Items in cells beyond ring k are farther than
    k h from p, so the search stops after ring k once the best is within k h."""
    nx, ny, nz = dims[0], dims[1], dims[2]
    ci = min(max(int(np.floor((px - g[0]) / h)), 0), nx - 1)
    cj = min(max(int(np.floor((py - g[1]) / h)), 0), ny - 1)
    ck = min(max(int(np.floor((pz - g[2]) / h)), 0), nz - 1)
    use_dense = len(dense) > 1
    best, bi = np.inf, -1
    for kk in range(max(ck - 1, 0), min(ck + 2, nz)):  # the 27 cells around first
        for jj in range(max(cj - 1, 0), min(cj + 2, ny)):
            for ii in range(max(ci - 1, 0), min(ci + 2, nx)):
                cell = (kk * ny + jj) * nx + ii
                best, bi = _scan_cell(cell, px, py, pz, region, X, item_region, start, items, dense, use_dense, best, bi)
    if bi >= 0 and best <= h * h:
        return bi, best
    for k in range(2, max(nx, ny, nz) + 1):
        for kk in range(max(ck - k, 0), min(ck + k, nz - 1) + 1):
            for jj in range(max(cj - k, 0), min(cj + k, ny - 1) + 1):
                full = abs(kk - ck) == k or abs(jj - cj) == k
                step = 1 if full or k == 0 else 2 * k
                for ii in range(ci - k, ci + k + 1, step):
                    if ii < 0 or ii >= nx:
                        continue
                    cell = (kk * ny + jj) * nx + ii
                    best, bi = _scan_cell(
                        cell, px, py, pz, region, X, item_region, start, items, dense, use_dense, best, bi
                    )
        if bi >= 0 and best <= (k * h) ** 2:
            break
    return bi, best


@njit(parallel=True)
def nearest_items(P, region, X, item_region, start, items, g, h, dims):
    """For each point P[i]: the nearest CSR item of region ``region[i]`` (any where < 0), and its distance."""
    n = len(P)
    out = np.empty(n, np.int64)
    dist = np.empty(n)
    none = np.full(1, -1, np.int64)
    for i in prange(n):
        j, d2 = ring_nearest(P[i, 0], P[i, 1], P[i, 2], region[i], X, item_region, start, items, none, g, h, dims)
        out[i] = j
        dist[i] = np.sqrt(d2)
    return out, dist


@njit(inline="always")
def _emit(C, t, B, w0, w1, w2, area, out_x, out_b, out_a, at, write):
    """One sample at the piece point with piece-barycentric weights (w0, w1, w2) of corners B (9 values)."""
    if write:
        for c in range(3):
            out_b[at, c] = w0 * B[c] + w1 * B[3 + c] + w2 * B[6 + c]
        for d in range(3):
            out_x[at, d] = out_b[at, 0] * C[t, 0, d] + out_b[at, 1] * C[t, 1, d] + out_b[at, 2] * C[t, 2, d]
        out_a[at] = area
    return 1


@njit
def _leaves(C, t, h, out_x, out_b, out_a, at, area, write):
    """The samples of triangle t, pieces at most about h across, one at each piece's centroid with the
    piece's exact area (they sum to the triangle's). A piece (barycentric corners) with longest edge L and
    ``k = ceil(L / h)``: if ``k^2`` is at most about twice the ``area / (sqrt(3)/4 h^2)`` of an ideal split
    (well shaped), k^2 similar triangles; else, if its shortest edge is at most h/2 (a needle), ``2L/h``
    slices parallel to that edge, each cut into two triangles; else (a flat cap) bisected at its longest
    edge (the halves are needles). Writes from ``at`` when ``write``; returns the number of samples."""
    st = np.empty((64, 10))
    st[0, :] = 0.0
    st[0, 0], st[0, 4], st[0, 8] = 1.0, 1.0, 1.0
    top, n = 1, 0
    ideal = area / (0.4330127018922193 * h * h)
    B = np.empty(10)
    L = np.empty(3)
    while top > 0:
        top -= 1
        B[:] = st[top]
        dp = int(B[9])
        piece = area * 0.5**dp
        for r in range(3):
            s = r + 1 if r < 2 else 0
            L[r] = 0.0
            for d in range(3):
                diff = 0.0
                for j in range(3):
                    diff += (B[3 * s + j] - B[3 * r + j]) * C[t, j, d]
                L[r] += diff * diff
        e = np.argmax(L)
        k = max(1, int(np.ceil(np.sqrt(L[e]) / h)))
        if k * k <= 2.0 * ideal * 0.5**dp + 4.0 or dp >= 60:
            a_leaf = piece / (k * k)
            for i in range(k):
                for j in range(k - i):
                    u, v = (i + 1.0 / 3.0) / k, (j + 1.0 / 3.0) / k
                    n += _emit(C, t, B, 1.0 - u - v, u, v, a_leaf, out_x, out_b, out_a, at + n, write)
                    if i + j <= k - 2:
                        u, v = (i + 2.0 / 3.0) / k, (j + 2.0 / 3.0) / k
                        n += _emit(C, t, B, 1.0 - u - v, u, v, a_leaf, out_x, out_b, out_a, at + n, write)
            continue
        r = np.argmin(L)
        if L[r] <= 0.25 * h * h:  # needle: slices from the tip o towards the short edge (r, s)
            s = r + 1 if r < 2 else 0
            o = 3 - r - s
            m = max(1, int(np.ceil(2.0 * np.sqrt(L[e]) / h)))
            for i in range(m):
                t0, t1 = i / m, (i + 1) / m
                # (P_i, P_i+1, Q_i+1), area (t1 - t0) t1; (P_i, Q_i+1, Q_i), area (t1 - t0) t0; P on o-r, Q on o-s
                w = np.zeros(3)
                w[o], w[r], w[s] = 1.0 - (t0 + 2 * t1) / 3.0, (t0 + t1) / 3.0, t1 / 3.0
                n += _emit(C, t, B, w[0], w[1], w[2], piece * (t1 - t0) * t1, out_x, out_b, out_a, at + n, write)
                if i > 0:
                    w[o], w[r], w[s] = 1.0 - (2 * t0 + t1) / 3.0, t0 / 3.0, (t0 + t1) / 3.0
                    n += _emit(C, t, B, w[0], w[1], w[2], piece * (t1 - t0) * t0, out_x, out_b, out_a, at + n, write)
            continue
        s = e + 1 if e < 2 else 0
        o = 3 - e - s
        for child in range(2):  # (B_e, mid, B_o) and (mid, B_s, B_o): the same winding
            for j in range(3):
                mid = 0.5 * (B[3 * e + j] + B[3 * s + j])
                st[top + child, j] = B[3 * e + j] if child == 0 else mid
                st[top + child, 3 + j] = mid if child == 0 else B[3 * s + j]
                st[top + child, 6 + j] = B[3 * o + j]
            st[top + child, 9] = dp + 1
        top += 2
    return n


@njit(parallel=True)
def surface_samples(C, A, ok, h):
    """Dense samples of the triangles ``ok`` at most h apart, each with its exact area (:func:`_leaves`).
    Returns (x, bary, area, tri)."""
    T = C.shape[0]
    counts = np.zeros(T + 1, np.int64)
    dummy_x = np.empty((1, 3))
    dummy_a = np.empty(1)
    for t in prange(T):
        if ok[t]:
            counts[t + 1] = _leaves(C, t, h, dummy_x, dummy_x, dummy_a, 0, A[t], False)
    start = np.cumsum(counts)
    n = start[-1]
    x = np.empty((n, 3))
    bary = np.empty((n, 3))
    area = np.empty(n)
    tri = np.empty(n, np.int64)
    for t in prange(T):
        if ok[t]:
            _leaves(C, t, h, x, bary, area, start[t], A[t], True)
            tri[start[t] : start[t + 1]] = t
    return x, bary, area, tri


@njit
def greedy_keep(order, start, nbr):
    """Greedy thinning: in priority ``order``, keep a point unless a kept point is its neighbour (CSR)."""
    n = len(start) - 1
    state = np.zeros(n, np.int8)  # 0 open, 1 kept, 2 dropped
    for i in order:
        if state[i] != 0:
            continue
        state[i] = 1
        for e in range(start[i], start[i + 1]):
            if state[nbr[e]] == 0:
                state[nbr[e]] = 2
    return state == 1


@njit(parallel=True)
def volume_owners(cells, dims, o, i0, d0, m, fstart, fxs, X, dense, start, items):
    """For each fine point of the given cells (``m^3`` per cell, at ``(b + 1/2)/m`` of the cell's side, x
    fastest): the nearest particle where the point is inside by the parity of its fine row, else -1."""
    nx, ny = dims[0], dims[1]
    g = np.array([o[0] + d0 * (i0[0] - 0.5), o[1] + d0 * (i0[1] - 0.5), o[2] + d0 * (i0[2] - 0.5)])
    m3 = m * m * m
    owner = np.full(len(cells) * m3, -1, np.int32)
    nrow = ny * m
    any_region = np.full(1, -1, np.int64)
    for n in prange(len(cells)):
        cc = cells[n]
        a, b, c = cc % nx, (cc // nx) % ny, cc // (nx * ny)
        cand = np.empty(0, np.int64)
        gathered = False
        for bz in range(m):
            pz = g[2] + d0 * (c + (bz + 0.5) / m)
            for by in range(m):
                py = g[1] + d0 * (b + (by + 0.5) / m)
                r = (c * m + bz) * nrow + b * m + by
                lo, hi = fstart[r], fstart[r + 1]
                if lo == hi:
                    continue
                for bx in range(m):
                    px = g[0] + d0 * (a + (bx + 0.5) / m)
                    cnt = 0
                    for e in range(lo, hi):
                        if fxs[e] < px:
                            cnt += 1
                    if cnt & 1 == 0:
                        continue
                    if not gathered:
                        cand = _gather(a, b, c, dims, dense, start, items)
                        gathered = True
                    best, bi = np.inf, -1
                    for j in cand:
                        d2 = (X[j, 0] - px) ** 2 + (X[j, 1] - py) ** 2 + (X[j, 2] - pz) ** 2
                        if d2 < best or (d2 == best and j < bi):
                            best, bi = d2, j
                    if bi < 0 or best > d0 * d0:
                        bi, best = ring_nearest(px, py, pz, -1, X, any_region, start, items, dense, g, d0, dims)
                    owner[n * m3 + (bz * m + by) * m + bx] = bi
    return owner


@njit
def _gather(a, b, c, dims, dense, start, items):
    """The items (dense and CSR) of the 27 cells around cell (a, b, c)."""
    nx, ny, nz = dims[0], dims[1], dims[2]
    cnt = 0
    for k in range(max(c - 1, 0), min(c + 2, nz)):
        for j in range(max(b - 1, 0), min(b + 2, ny)):
            for i in range(max(a - 1, 0), min(a + 2, nx)):
                cell = (k * ny + j) * nx + i
                cnt += (dense[cell] >= 0) + start[cell + 1] - start[cell]
    out = np.empty(cnt, np.int64)
    cnt = 0
    for k in range(max(c - 1, 0), min(c + 2, nz)):
        for j in range(max(b - 1, 0), min(b + 2, ny)):
            for i in range(max(a - 1, 0), min(a + 2, nx)):
                cell = (k * ny + j) * nx + i
                if dense[cell] >= 0:
                    out[cnt] = dense[cell]
                    cnt += 1
                for e in range(start[cell], start[cell + 1]):
                    out[cnt] = items[e]
                    cnt += 1
    return out
