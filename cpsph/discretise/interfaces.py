"""Sharp material interfaces on lattices: each row sees its neighbours across an interface as its own
material would (docs/materials.md).

Where k jumps across a plane, T and the normal flux ``k dT/dn`` are continuous and the normal gradient is
not. A fit that takes the neighbours' values as they are mixes two different gradients. Instead row i
(material M) replaces a neighbour j across the interface by the value the field of M's side would have
there: walking from j along the lattice axis normal to the interface back to the first lattice point F
from which the way to i lies in M,

.. math::

    E_{ij} = T_F + \\sum_{l} \\frac{k_l}{k_M} (T_{p_l} - T_{p_{l+1}}),

summed over the lattice segments between j and F, each of material l (its midpoint's). For a field that is
linear on each side with continuous flux, ``E_ij`` is exactly M's linear field at ``x_j``; the row's
operator, exact for linear fields, then reproduces the field to round-off (the interface patch test). F
and every point of the walk lie on the lattice and within i's neighbourhood, so the new weights keep the
neighbour lists. The second pass of the two-pass schemes sees ``q_j`` across an interface with its normal
component scaled by ``k_j / k_i`` (the flux is continuous, the gradient jumps).

A particle on an interface plane belongs to the first region that holds it; its heat capacity is the mean
over the eight octants of its cell (the interface row's operator is the flux balance of its two halves).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from numba import prange

from ..config import njit
from ..errors import CaseError
from ..problem.fields import key
from ..problem.materials import all_materials, assign
from ..problem.materials import values as material_values

LATTICE_TOLERANCE = 1e-6  # coordinates closer than this fraction of d0 are one lattice plane


@dataclass
class Interfaces:
    """The material of every particle and how the rows see across interfaces."""

    ids: np.ndarray  # (N,) index into all_materials(case)
    names: tuple  # the materials' names, default first
    ijk: np.ndarray  # (N, 3) lattice indices (-1: not on the lattice)
    grid: np.ndarray  # (nx, ny, nz) particle at each lattice node, -1 where none
    seg_mat: np.ndarray  # (N, 3) material of the segment from each particle along +axis (-1: none)
    seg_k: np.ndarray  # (N, 3) its k at the midpoint
    k_own: np.ndarray  # (N,) k of each particle's own material at the particle
    on_plane: np.ndarray  # (N,) bool: the particle lies on an interface (a segment beside it is another material's)
    off_plane: int  # lattice segments that a material boundary cuts strictly inside
    unextended: int = 0  # cross-material pairs no lattice walk joins (corners, off-lattice particles)


def material_ids(case, particles) -> np.ndarray:
    """The material (index into :func:`cpsph.problem.materials.all_materials`) of each particle."""
    key = ("material_ids", _materials_key(case))
    ids = particles.cache.get(key)
    if ids is None:
        ids = particles.cache[key] = assign(case, particles.x)
    return ids


def check_materials(case, particles):
    """Refuse (CaseError, naming the region) a material region that takes no particle: outside the domain,
    between the particles, or behind the regions listed before it (the first that holds a point takes it)."""
    ids = material_ids(case, particles)
    taken = np.bincount(ids, minlength=len(case.materials) + 1)
    for m, region in enumerate(case.materials, start=1):
        if taken[m] == 0:
            holds = int(np.count_nonzero(region.contains(particles.x)))
            why = (
                f"the regions listed before it take all {holds} particles it holds (the first region that holds "
                "a particle takes it)"
                if holds
                else "it holds no particle (outside the domain or between the particles)"
            )
            raise CaseError(f"material.{key(region.name)}", f"selects no particle: {why}")


def _materials_key(case) -> tuple:
    return tuple(all_materials(case))


def interfaces_of(case, particles) -> Interfaces:
    """The lattice, segment materials and own k of ``particles`` (cached on them)."""
    key = ("interfaces", _materials_key(case))
    found = particles.cache.get(key)
    if found is not None:
        return found
    x, d0 = particles.x, particles.d0
    ids = material_ids(case, particles)
    ijk, grid = lattice_of(x, d0)
    on = ijk[:, 0] >= 0
    shape = grid.shape
    seg_mat = np.full((len(x), 3), -1, dtype=np.int64)
    seg_k = np.zeros((len(x), 3))
    off_plane = 0
    for a in range(3):
        nxt = ijk.copy()
        nxt[:, a] += 1
        has = on & (nxt[:, a] < shape[a])
        q = np.full(len(x), -1, dtype=np.int64)
        q[has] = grid[tuple(nxt[has].T)]
        has &= q >= 0
        p0, p1 = x[has], x[q[has]]
        mid = 0.5 * (p0 + p1)
        m = assign(case, mid)
        seg_mat[has, a] = m
        seg_k[has, a] = material_values(case, "k", mid, m)
        near, far = assign(case, p0 + 0.01 * (p1 - p0)), assign(case, p0 + 0.99 * (p1 - p0))
        off_plane += int(np.count_nonzero(near != far))
    k_own = material_values(case, "k", x, ids)
    names = tuple(m.name for m in all_materials(case))
    on_plane = np.zeros(len(x), dtype=bool)
    for a in range(3):
        up = seg_mat[:, a]
        on_plane |= (up >= 0) & (up != ids)
        below = ijk.copy()
        below[:, a] -= 1
        has = on & (below[:, a] >= 0)
        q = np.full(len(x), -1, dtype=np.int64)
        q[has] = grid[tuple(below[has].T)]
        has &= q >= 0
        dn = np.full(len(x), -1, dtype=np.int64)
        dn[has] = seg_mat[q[has], a]
        on_plane |= (dn >= 0) & (dn != ids)
    found = Interfaces(ids, names, ijk, grid, seg_mat, seg_k, k_own, on_plane, off_plane)
    particles.cache[key] = found
    return found


def lattice_of(x, d0) -> tuple:
    """``(ijk, grid)``: each particle's indices on the rectilinear lattice its coordinates form (the
    distinct values per axis, to :data:`LATTICE_TOLERANCE` d0) and the particle at each node (-1: none).
    Layouts that are no such lattice (jittered, rings) give ``ijk = -1`` everywhere."""
    tol = LATTICE_TOLERANCE * d0
    ijk = np.zeros((len(x), 3), dtype=np.int64)
    shape = []
    for a in range(3):
        u = np.unique(x[:, a])
        starts = u[np.concatenate([[True], np.diff(u) > tol])]
        ijk[:, a] = np.searchsorted(starts, x[:, a] + tol, side="right") - 1
        shape.append(len(starts))
    if np.prod(np.array(shape, dtype=float)) > 8.0 * len(x) + 1000:
        return np.full((len(x), 3), -1, dtype=np.int64), np.full((1, 1, 1), -1, dtype=np.int64)
    grid = np.full(tuple(shape), -1, dtype=np.int64)
    grid[tuple(ijk.T)] = np.arange(len(x))
    return ijk, grid


def heat_capacity(case, particles, ids) -> np.ndarray:
    """rho c per particle: its own material's, or the mean over its cell's eight octants (at +-d0/4 on each
    axis, weighted by their volumes; those inside the domain) where they differ."""
    return shares(case, particles, ids)[1].sum(axis=1)


def shares(case, particles, ids=None) -> tuple:
    """``(volume fraction, rho c contribution)``, each (N, materials): how much of each particle's cell
    each material fills (by the octants of :func:`heat_capacity`) and its share of the particle's rho c.
    The per-material reports split an interface particle's volume and heat by them (cached)."""
    ids = material_ids(case, particles) if ids is None else ids
    key = ("shares", _materials_key(case))
    if key not in particles.cache:
        particles.cache[key] = _shares(case, particles, ids)
    return particles.cache[key]


def _shares(case, particles, ids) -> tuple:
    x = particles.x
    n_mat = len(all_materials(case))
    rows = np.arange(len(x))
    fraction = np.zeros((len(x), n_mat))
    fraction[rows, ids] = 1.0
    capacity = np.zeros((len(x), n_mat))
    capacity[rows, ids] = material_values(case, "rho", x, ids) * material_values(case, "c", x, ids)
    itf = interfaces_of(case, particles)
    ijk, grid = itf.ijk, itf.grid
    on = ijk[:, 0] >= 0
    # the spacing to the lattice neighbour below and above along each axis (0: none)
    gap = np.zeros((len(x), 3, 2))
    for a in range(3):
        for side, step in enumerate((-1, 1)):
            nxt = ijk.copy()
            nxt[:, a] += step
            has = on & (nxt[:, a] >= 0) & (nxt[:, a] < grid.shape[a])
            q = np.full(len(x), -1, dtype=np.int64)
            q[has] = grid[tuple(nxt[has].T)]
            has &= q >= 0
            gap[has, a, side] = np.abs(x[q[has], a] - x[has, a])
    differ = np.zeros(len(x), dtype=bool)
    samples = []
    particles.cache[("octant_samples", _materials_key(case))] = samples
    for sx in (0, 1):
        for sy in (0, 1):
            for sz in (0, 1):
                sides = (sx, sy, sz)
                h = np.column_stack([gap[:, a, sides[a]] for a in range(3)])
                p = x + np.column_stack([(2 * sides[a] - 1) * 0.25 * h[:, a] for a in range(3)])
                vol = np.prod(h, axis=1)
                m = assign(case, p)
                differ |= (vol > 0) & (m != ids)
                samples.append((p, m, vol))
    particles.cache[("octant_rows", _materials_key(case))] = np.flatnonzero(differ)
    if not differ.any():
        return fraction, capacity
    fraction[differ] = 0.0
    capacity[differ] = 0.0
    weight = np.zeros(len(x))
    for p, m, vol in samples:
        sel = np.flatnonzero(differ & (vol > 0))
        ms = m[sel]
        rc = material_values(case, "rho", p[sel], ms) * material_values(case, "c", p[sel], ms)
        np.add.at(fraction, (sel, ms), vol[sel])
        np.add.at(capacity, (sel, ms), vol[sel] * rc)
        weight[sel] += vol[sel]
    fraction[differ] /= weight[differ, None]
    capacity[differ] /= weight[differ, None]
    return fraction, capacity


def octants(case, particles, local=None, n_rows=None) -> tuple:
    """``(rows, points (8, m, 3), volumes (8, m))``: the rows (of ``local[:n_rows]``, default every
    particle) whose cell holds several materials, with their octants' centres and volumes
    (:func:`heat_capacity`); the source is averaged over them."""
    shares(case, particles)
    key = _materials_key(case)
    rows = particles.cache[("octant_rows", key)]
    samples = particles.cache[("octant_samples", key)]
    local = np.arange(particles.N) if local is None else np.asarray(local)
    n_rows = len(local) if n_rows is None else n_rows
    inv = np.full(particles.N, -1, dtype=np.int64)
    inv[local[:n_rows]] = np.arange(n_rows)
    mine = rows[inv[rows] >= 0]
    pts = np.array([p[mine] for p, _, _ in samples]).reshape(8, len(mine), 3)
    vols = np.array([v[mine] for _, _, v in samples]).reshape(8, len(mine))
    return inv[mine], pts, vols


def one_sided(itf: Interfaces, indptr, indices, local=None, n_rows=None) -> np.ndarray:
    """(nnz,) bool: the pairs a row keeps when its fit is one-sided. A row off the interfaces drops the
    neighbours across one (those the walk would extend) and keeps the interface planes' particles, which
    close its material's side as a held face would: the fit is then exact for its own side's quadratics,
    not only its linears. Rows on an interface keep every pair (they carry the flux balance), and so do
    rows on a face of the domain one interval from an interface (:func:`_thin`)."""
    n_rows = len(indptr) - 1 if n_rows is None else n_rows
    local = np.arange(len(itf.ids)) if local is None else np.asarray(local, dtype=np.int64)
    keep = np.ones(len(indices), dtype=bool)
    _one_sided(indptr, indices, keep, local, itf.ids, itf.ijk, itf.grid, itf.seg_mat, itf.seg_k, itf.on_plane, n_rows)
    return keep


@njit(parallel=True)
def _one_sided(indptr, indices, keep, local, ids, ijk, grid, seg_mat, seg_k, on_plane, n_rows):
    for i in prange(n_rows):
        gi = local[i]
        if on_plane[gi] or ijk[gi, 0] < 0 or _thin(grid, ijk, on_plane, gi):
            continue
        M = ids[gi]
        pts = np.empty(64, dtype=np.int64)
        coefs = np.empty(64)
        axis_out = np.empty(1, dtype=np.int64)
        for p in range(indptr[i], indptr[i + 1]):
            gj = local[indices[p]]
            if ijk[gj, 0] < 0:
                keep[p] = ids[gj] == M
                continue
            K = _walk(gi, gj, M, ijk, grid, seg_mat, seg_k, pts, coefs, axis_out)
            keep[p] = K == 0 or (K < 0 and ids[gj] == M)


@njit
def _thin(grid, ijk, on_plane, p):
    """Whether particle p lies on a face of the domain one interval from an interface along its normal: its
    own side then has two lattice levels only, too few for a one-sided quadratic, so its row keeps every
    neighbour (and extends them)."""
    for a in range(3):
        c = ijk[p].copy()
        c[a] += 1
        up = _point(grid, c[0], c[1], c[2])
        c[a] -= 2
        dn = _point(grid, c[0], c[1], c[2])
        if (up < 0 and dn >= 0 and on_plane[dn]) or (dn < 0 and up >= 0 and on_plane[up]):
            return True
    return False


def normal_axes(itf: Interfaces, rows) -> np.ndarray:
    """(len(rows), 3) bool: the axes along which each particle's two lattice segments are of different
    materials (or one is missing and the other is not its own): the normals of the interfaces it lies on."""
    ijk, grid, seg_mat, ids = itf.ijk, itf.grid, itf.seg_mat, itf.ids
    out = np.zeros((len(rows), 3), dtype=bool)
    for a in range(3):
        up = seg_mat[rows, a]
        below = ijk[rows].copy()
        below[:, a] -= 1
        has = (ijk[rows, 0] >= 0) & (below[:, a] >= 0)
        q = np.full(len(rows), -1, dtype=np.int64)
        q[has] = grid[tuple(below[has].T)]
        dn = np.where(q >= 0, seg_mat[np.maximum(q, 0), a], -1)
        own = ids[rows]
        out[:, a] = (
            ((up >= 0) & (dn >= 0) & (up != dn))
            | ((up < 0) & (dn >= 0) & (dn != own))
            | ((dn < 0) & (up >= 0) & (up != own))
        )
    return out


def symmetric(case, particles, itf: Interfaces, indptr, indices, weights, local=None, n_rows=None):
    """One-pass weights extended as :func:`extend` does, with the rows on an interface made the mean over
    the materials filling their cell: ``sum_m f_m (k_m / k_i) E_m(w)``, ``E_m`` seeing every neighbour as
    material m would and ``f_m`` its volume fraction (:func:`shares`).

    A row on the plane fitted for one side sees the curvature along the plane with that side's k only;
    the cell's flux balance has each half's. Each ``k_m E_m`` gives the same normal balance
    ``(k_A T''_A + k_B T''_B) / 2`` and its own side's tangential term, so their mean has the cell's
    ``(f_A k_A + f_B k_B)`` along the plane: consistent for fields curved along the interface as well.

    Returns ``(weights, scale)``: ``scale`` (n_rows,) is ``sum_m f_m k_m / k_i`` (1 off the interfaces).
    Each ``E_m`` comes with its own copy of the row's flux terms: on a face across the interface the views
    share the normal gradient g (their flux terms scale by ``scale``); on a face parallel to it they share
    the flux ``q_in = k g`` (by ``k_patch / k_i``, :func:`cpsph.system.general` applies both)."""
    n_rows = len(indptr) - 1 if n_rows is None else n_rows
    local = np.arange(len(itf.ids)) if local is None else np.asarray(local, dtype=np.int64)
    rows = local[:n_rows]
    out = extend(itf, indptr, indices, weights, local, n_rows)
    total = np.ones(n_rows)
    on = np.flatnonzero(itf.on_plane[rows])
    if not len(on):
        return out, total
    total[on] = 0.0
    fraction, _ = shares(case, particles)
    entries = np.concatenate([np.arange(indptr[i], indptr[i + 1]) for i in on])
    mean = np.zeros(len(entries))
    g = rows[on]
    xg = particles.x[g]
    per_entry = np.repeat(np.arange(len(on)), np.diff(indptr)[on])
    counted = itf.unextended  # the rows' own views counted the pairs no walk joins; the other views repeat them
    for m, mat in enumerate(all_materials(case)):
        part = fraction[g, m]
        if not part.any():
            continue
        target = itf.ids[rows].copy()
        target[on[part > 0]] = m
        scale = part * np.broadcast_to(mat.k.fn(xg[:, 0], xg[:, 1], xg[:, 2]), (len(on),)) / itf.k_own[g]
        mean += scale[per_entry] * extend(itf, indptr, indices, weights, local, n_rows, target=target)[entries]
        total[on] += scale
    itf.unextended = counted
    out[entries] = mean
    return out, total


def extend(itf: Interfaces, indptr, indices, weights, local=None, n_rows=None, second_pass=False, target=None):
    """The weights of ``sum_j w_ij (T_j - T_i)`` rewritten so that each row sees its neighbours across an
    interface as its own material would (the module's walk), on the same CSR pattern.

    ``weights``: (nnz,) or (nnz, m). ``local``: the rows' and columns' particle numbers (MPI; default the
    identity). With ``second_pass`` the (nnz, 3) weights of the divergence pass are returned as
    ``(w2, b)``: ``w2`` with each cross pair's normal component scaled by ``k_j / k_i`` and the per-row
    vector ``b = sum_j (w2_ij - w_ij)`` that keeps ``sum_j w_ij q_i`` on the diagonal. ``target``: the
    material each row sees its neighbours as (default its own). Counts the cross-material pairs it could
    not join into ``itf.unextended``.
    """
    n_rows = len(indptr) - 1 if n_rows is None else n_rows
    local = np.arange(len(itf.ids)) if local is None else np.asarray(local, dtype=np.int64)
    w = np.ascontiguousarray(weights, dtype=float)
    flat = w.ndim == 1
    w2d = w.reshape(len(w), -1)
    out = w2d.copy()
    fails = np.zeros(n_rows, dtype=np.int64)
    if second_pass:
        b = np.zeros((n_rows, 3))
        _scale_normal(
            indptr,
            indices,
            w2d,
            out,
            b,
            local,
            itf.ids,
            itf.ijk,
            itf.grid,
            itf.seg_mat,
            itf.seg_k,
            itf.k_own,
            n_rows,
            fails,
        )
        itf.unextended += int(fails.sum())
        return out, b
    target = itf.ids[local[:n_rows]] if target is None else np.asarray(target, dtype=np.int64)
    _extend_rows(
        indptr,
        indices,
        w2d,
        out,
        local,
        target,
        itf.ids,
        itf.ijk,
        itf.grid,
        itf.seg_mat,
        itf.seg_k,
        itf.on_plane,
        n_rows,
        fails,
    )
    itf.unextended += int(fails.sum())
    return out.ravel() if flat else out


@njit
def _point(grid, i0, i1, i2):
    if i0 < 0 or i1 < 0 or i2 < 0 or i0 >= grid.shape[0] or i1 >= grid.shape[1] or i2 >= grid.shape[2]:
        return -1
    return grid[i0, i1, i2]


@njit
def _segment(grid, ijk, seg_mat, p, a, s):
    """The lattice segment from particle p one step s (+1/-1) along axis a: (its lower particle, or -1)."""
    if p < 0:
        return -1
    if s > 0:
        return p if seg_mat[p, a] >= 0 else -1
    c0, c1, c2 = ijk[p, 0], ijk[p, 1], ijk[p, 2]
    if a == 0:
        c0 -= 1
    elif a == 1:
        c1 -= 1
    else:
        c2 -= 1
    q = _point(grid, c0, c1, c2)
    return q if q >= 0 and seg_mat[q, a] >= 0 else -1


@njit
def _walk(gi, gj, M, ijk, grid, seg_mat, seg_k, pts, coefs, axis_out):
    """The walk from particle gj to row gi's material M: the number of points written into
    ``pts``/``coefs`` (0: the value is taken as it is; -1: no axis joins them); its axis in axis_out[0]."""
    best, best_axis = 1 << 30, -1
    for a in range(3):
        delta = ijk[gi, a] - ijk[gj, a]
        if delta == 0:
            continue
        s = 1 if delta > 0 else -1
        L = abs(delta)
        # p_L: i's coordinate along a, j's along the others
        c = ijk[gj].copy()
        c[a] += s * L
        pL = _point(grid, c[0], c[1], c[2])
        if pL < 0:
            continue
        near = _segment(grid, ijk, seg_mat, pL, a, -s)
        beyond = _segment(grid, ijk, seg_mat, pL, a, s)
        if not ((near >= 0 and seg_mat[near, a] == M) or (beyond >= 0 and seg_mat[beyond, a] == M)):
            continue
        F = L
        ok = True
        while F > 0:
            c = ijk[gj].copy()
            c[a] += s * F
            p = _point(grid, c[0], c[1], c[2])
            if p < 0:
                ok = False
                break
            sg = _segment(grid, ijk, seg_mat, p, a, -s)
            if sg < 0:
                ok = False
                break
            if seg_mat[sg, a] != M:
                break
            F -= 1
        if not ok:
            continue
        if F < best:
            best, best_axis = F, a
    axis_out[0] = best_axis
    if best_axis < 0:
        return -1
    if best == 0:
        return 0
    a, F = best_axis, best
    s = 1 if ijk[gi, a] > ijk[gj, a] else -1
    c = ijk[gj].copy()
    c[a] += s * F
    pF = _point(grid, c[0], c[1], c[2])
    # k of M at the foot: the M segment next to F towards i
    toward = _segment(grid, ijk, seg_mat, pF, a, s)
    if toward < 0 or seg_mat[toward, a] != M:
        toward = _segment(grid, ijk, seg_mat, pF, a, -s)
    kM = seg_k[toward, a]
    previous = 0.0
    for l in range(F):
        c = ijk[gj].copy()
        c[a] += s * l
        p = _point(grid, c[0], c[1], c[2])
        sg = _segment(grid, ijk, seg_mat, p, a, s)
        r = seg_k[sg, a] / kM
        pts[l] = p
        coefs[l] = r - previous
        previous = r
    pts[F] = pF
    coefs[F] = 1.0 - previous
    return F + 1


@njit(parallel=True)
def _extend_rows(indptr, indices, w, out, local, target, ids, ijk, grid, seg_mat, seg_k, on_plane, n_rows, fails):
    m = w.shape[1]
    for i in prange(n_rows):
        gi = local[i]
        if ijk[gi, 0] < 0:
            continue
        M = target[i]
        pts = np.empty(64, dtype=np.int64)
        coefs = np.empty(64)
        axis_out = np.empty(1, dtype=np.int64)
        lo, hi = indptr[i], indptr[i + 1]
        row = np.empty(hi - lo, dtype=np.int64)  # the row's columns as particle numbers: ascending (serial and MPI)
        for p in range(lo, hi):
            row[p - lo] = local[indices[p]]
        for p in range(lo, hi):
            gj = local[indices[p]]
            if ijk[gj, 0] < 0:
                if ids[gj] != M:
                    fails[i] += 1
                continue
            K = _walk(gi, gj, M, ijk, grid, seg_mat, seg_k, pts, coefs, axis_out)
            if K == 0:
                continue
            if K < 0:  # no walk: as it is (on an interface plane T is every side's)
                if ids[gj] != M and not on_plane[gj]:
                    fails[i] += 1
                continue
            slots = np.empty(K, dtype=np.int64)
            found = True
            for q in range(K):
                g = pts[q]
                if g == gi:
                    slots[q] = -2  # the row itself: w (T_i - T_i) = 0
                    continue
                t = np.searchsorted(row, g)
                if t >= len(row) or row[t] != g:
                    found = False
                    break
                slots[q] = lo + t
            if not found:
                fails[i] += 1
                continue
            for comp in range(m):
                out[p, comp] -= w[p, comp]
            for q in range(K):
                if slots[q] >= 0:
                    for comp in range(m):
                        out[slots[q], comp] += w[p, comp] * coefs[q]


@njit(parallel=True)
def _scale_normal(indptr, indices, w, out, b, local, ids, ijk, grid, seg_mat, seg_k, k_own, n_rows, fails):
    for i in prange(n_rows):
        gi = local[i]
        M = ids[gi]
        pts = np.empty(64, dtype=np.int64)
        coefs = np.empty(64)
        axis_out = np.empty(1, dtype=np.int64)
        for p in range(indptr[i], indptr[i + 1]):
            gj = local[indices[p]]
            if ids[gj] == M:
                continue
            axis = -1
            if ijk[gj, 0] >= 0 and ijk[gi, 0] >= 0:
                K = _walk(gi, gj, M, ijk, grid, seg_mat, seg_k, pts, coefs, axis_out)
                if K > 0:
                    axis = axis_out[0]
                elif K == 0:  # j on the interface plane: the axis along which its two segments differ
                    count = 0
                    for a in range(3):
                        up = _segment(grid, ijk, seg_mat, gj, a, 1)
                        dn = _segment(grid, ijk, seg_mat, gj, a, -1)
                        if up >= 0 and dn >= 0 and seg_mat[up, a] != seg_mat[dn, a]:
                            axis = a
                            count += 1
                    if count != 1:
                        axis = -1
            if axis < 0:
                fails[i] += 1
                continue
            r = k_own[gj] / k_own[gi]
            new = w[p, axis] * r
            b[i, axis] += new - w[p, axis]
            out[p, axis] = new
