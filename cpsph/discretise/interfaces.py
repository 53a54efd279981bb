"""Sharp material interfaces on lattices: each row sees its neighbours across an interface as its own
material would (docs/materials.md).

Where k jumps across a plane, T and the normal flux ``k dT/dn`` are continuous and the normal gradient is
not. A fit that takes the neighbours' values as they are mixes two different gradients. Instead row i
(material M) replaces a neighbour j across the interface by the value the field of M's side would have
there: walking from j along the lattice axis normal to the interface back to the first lattice point F
from which the way to i lies in M,

.. math::

    E_{ij} = T_F + \\sum_{l} \\frac{k_l}{k_M} (T_{p_l} - T_{p_{l+1}}),

summed over the lattice segments between j and F, each of material l (its midpoint's; a segment that an
interface cuts between its particles has its two pieces' k in series, :mod:`cpsph.discretise.lattice`, and
the walk stops beyond it). For a field that is linear on each side with continuous flux, ``E_ij`` is
exactly M's linear field at ``x_j``, wherever the interface falls between the planes; the row's operator,
exact for linear fields, then reproduces the field to round-off (the interface patch test). F and every
point of the walk lie on the lattice and within i's neighbourhood, so the new weights keep the neighbour
lists. The second pass of the two-pass schemes sees ``q_j`` across an interface with its normal component
scaled by ``k_j / k_i`` (the flux is continuous, the gradient jumps).

A particle on an interface belongs to the first region that holds it (to a tolerance,
:func:`cpsph.problem.materials.assign`); its heat capacity is the mean over the octants of its cell (the
interface row's operator is the flux balance of its two halves). The rows that carry an interface's flux
balance, those on its plane and those at the ends of a cut segment, keep every neighbour a walk joins.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from numba import prange

from ..config import njit
from ..errors import CaseError
from ..problem.fields import key
from ..problem.materials import all_materials, assign, tolerance
from ..problem.materials import values as material_values
from .lattice import CUT, lattice_of, segments, steps_of


@dataclass
class Interfaces:
    """The material of every particle and how the rows see across interfaces."""

    ids: np.ndarray  # (N,) index into all_materials(case)
    names: tuple  # the materials' names, default first
    ijk: np.ndarray  # (N, 3) lattice indices (-1: not on the lattice)
    grid: np.ndarray  # (nx, ny, nz) particle at each lattice node, -1 where none
    step: np.ndarray  # (N, 3, 2) the particle before / after each one along each axis (-1: none; .lattice)
    seg_mat: np.ndarray  # (N, 3) material of the segment from each particle along +axis (-1: none, -2: cut)
    seg_k: np.ndarray  # (N, 3) its k at the midpoint (a cut segment: its pieces' k in series)
    k_own: np.ndarray  # (N,) k of each particle's own material at the particle
    on_plane: np.ndarray  # (N,) bool: the row carries an interface: on its plane (``plane``) or beside a cut
    off_plane: int  # lattice segments with a layer inside them (the material changes and changes back)
    unextended: int = 0  # cross-material pairs no lattice walk joins (corners, off-lattice particles)
    cut_row: np.ndarray | None = None  # (N,) bool: an interface cuts a segment beside the particle
    plane: np.ndarray | None = None  # (N,) bool: on an interface (a segment beside it another material's)
    theta: np.ndarray | None = None  # (N, 3) where an interface cuts the segment along +axis (fraction; NaN: not cut)
    cuts: int = 0  # lattice segments an interface cuts between their particles (each walked through in series)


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
            holds = int(np.count_nonzero(region.contains(particles.x, tolerance(case))))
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
    """The lattice, segment materials and own k of ``particles`` (cached on them): the lattice and the
    segments of :mod:`cpsph.discretise.lattice`, a particle on an interface where a segment beside it is
    of another material, and a cut row where an interface cuts a segment beside it."""
    key = ("interfaces", _materials_key(case))
    found = particles.cache.get(key)
    if found is not None:
        return found
    x, d0 = particles.x, particles.d0
    ids = material_ids(case, particles)
    ijk, grid = lattice_of(x, d0)
    step = steps_of(x, d0, ijk, grid, _normals(particles))
    seg_mat, seg_k, theta, off_plane = segments(case, x, step)
    k_own = material_values(case, "k", x, ids)
    names = tuple(m.name for m in all_materials(case))
    on_plane = np.zeros(len(x), dtype=bool)
    cut_row = np.zeros(len(x), dtype=bool)
    for a in range(3):
        below = step[:, a, 0]
        dn = np.where(below >= 0, seg_mat[np.maximum(below, 0), a], -1)
        for seg in (seg_mat[:, a], dn):
            on_plane |= (seg >= 0) & (seg != ids)
            cut_row |= seg == CUT
    cuts = int(np.count_nonzero(seg_mat == CUT))
    rows = on_plane | cut_row
    found = Interfaces(ids, names, ijk, grid, step, seg_mat, seg_k, k_own, rows, off_plane, 0, cut_row, on_plane)
    found.theta, found.cuts = theta, cuts
    particles.cache[key] = found
    return found


def _normals(particles):
    """(N, 3): each surface particle's unit mean outward normal over its patches (0 elsewhere); None on a
    box lattice or the cylinder (no gaps to skip)."""
    if particles.patch_data is None:
        return None
    particle, normal, area, _ = particles.patch_data
    n = np.zeros_like(particles.x)
    np.add.at(n, particle, normal * area[:, None])
    norm = np.linalg.norm(n, axis=1)
    return n / np.where(norm > 0, norm, 1.0)[:, None]


def heat_capacity(case, particles, ids) -> np.ndarray:
    """rho c per particle: its own material's, or the mean over its cell's eight octants (at +-d0/4 on each
    axis, weighted by their volumes; those inside the domain) where they differ, an octant that an
    interface cuts split at the cut (:func:`_octant_pieces`)."""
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
    step = itf.step
    # the spacing to the lattice neighbour below and above along each axis (0: none), and how far from the
    # particle an interface cuts that segment (inf: not cut)
    gap = np.zeros((len(x), 3, 2))
    cut = np.full((len(x), 3, 2), np.inf)
    for a in range(3):
        for side in (0, 1):
            q = step[:, a, side]
            has = q >= 0
            gap[has, a, side] = np.abs(x[q[has], a] - x[has, a])
            theta = itf.theta[has, a] if side else 1.0 - itf.theta[q[has], a]
            cut[has, a, side] = np.where(np.isnan(theta), np.inf, theta * gap[has, a, side])
    differ = np.zeros(len(x), dtype=bool)
    samples = []
    particles.cache[("octant_samples", _materials_key(case))] = samples
    for sx in (0, 1):
        for sy in (0, 1):
            for sz in (0, 1):
                for piece in _octant_pieces(x, gap, cut, (sx, sy, sz)):
                    p, vol = piece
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


def _octant_pieces(x, gap, cut, sides) -> tuple:
    """The octant ``sides`` (0: below, 1: above, per axis) of each particle's cell as two pieces
    ``(centres (N, 3), volumes (N,))``: where an interface cuts the octant's extent along an axis (a cut
    segment, the cut within half the gap), the parts before and after the cut, else the whole octant and an
    empty piece. The cell then splits between its materials by the cut's position, not by the octants'
    centres."""
    N = len(x)
    h = np.column_stack([gap[:, a, sides[a]] for a in range(3)])
    sign = np.array([2.0 * s - 1.0 for s in sides])
    centre = x + sign * 0.25 * h
    vol = np.prod(0.5 * h, axis=1)
    near, far = centre.copy(), centre.copy()
    share = np.ones(N)  # of the octant, before the cut
    for a in range(3):
        c = cut[:, a, sides[a]]
        split = (share == 1.0) & (c < 0.5 * h[:, a]) & (h[:, a] > 0)
        f = np.where(split, c / np.where(h[:, a] > 0, 0.5 * h[:, a], 1.0), 1.0)
        near[split, a] = x[split, a] + sign[a] * 0.5 * c[split]
        far[split, a] = x[split, a] + sign[a] * 0.5 * (c[split] + 0.5 * h[split, a])
        share = np.where(split, f, share)
    return (near, vol * share), (far, vol * (1.0 - share))


def octants(case, particles, local=None, n_rows=None) -> tuple:
    """``(rows, points (16, m, 3), volumes (16, m))``: the rows (of ``local[:n_rows]``, default every
    particle) whose cell holds several materials, with their octants' pieces' centres and volumes
    (:func:`heat_capacity`, :func:`_octant_pieces`); the source is averaged over them."""
    shares(case, particles)
    key = _materials_key(case)
    rows = particles.cache[("octant_rows", key)]
    samples = particles.cache[("octant_samples", key)]
    local = np.arange(particles.N) if local is None else np.asarray(local)
    n_rows = len(local) if n_rows is None else n_rows
    inv = np.full(particles.N, -1, dtype=np.int64)
    inv[local[:n_rows]] = np.arange(n_rows)
    mine = rows[inv[rows] >= 0]
    pts = np.array([p[mine] for p, _, _ in samples]).reshape(len(samples), len(mine), 3)
    vols = np.array([v[mine] for _, _, v in samples]).reshape(len(samples), len(mine))
    return inv[mine], pts, vols


def one_sided(itf: Interfaces, indptr, indices, local=None, n_rows=None) -> np.ndarray:
    """(nnz,) bool: the pairs a row keeps when its fit is one-sided. A row off the interfaces drops the
    neighbours across one (those the walk would extend) and keeps the interface planes' particles, which
    close its material's side as a held face would: the fit is then exact for its own side's quadratics,
    not only its linears. Rows on an interface keep every pair (they carry the flux balance), and so do
    the rows beside a cut segment (whose walks carry it across the cut) and rows on a face of the domain
    one interval from either (:func:`_thin`)."""
    n_rows = len(indptr) - 1 if n_rows is None else n_rows
    local = np.arange(len(itf.ids)) if local is None else np.asarray(local, dtype=np.int64)
    keep = np.ones(len(indices), dtype=bool)
    lattice = (itf.ijk, itf.grid, itf.step, itf.seg_mat, itf.seg_k)
    plane = itf.on_plane if itf.plane is None else itf.plane
    cut_row = np.zeros(len(itf.ids), dtype=bool) if itf.cut_row is None else itf.cut_row
    _one_sided(indptr, indices, keep, local, itf.ids, itf.k_own, *lattice, itf.on_plane, plane, cut_row, n_rows)
    return keep


@njit(parallel=True)
def _one_sided(indptr, indices, keep, local, ids, k_own, ijk, grid, step, seg_mat, seg_k, rows, plane, cut_row, n_rows):
    for i in prange(n_rows):
        gi = local[i]
        if ijk[gi, 0] < 0:
            continue
        if not cut_row[gi] and (plane[gi] or _thin(step, plane, gi)):
            continue  # a row on an interface plane (or one interval from it) with no cut beside it: every pair
        whole = rows[gi] or _thin(step, rows, gi)
        M = ids[gi]
        pts = np.empty(64, dtype=np.int64)
        coefs = np.empty(64)
        axis_out = np.empty(1, dtype=np.int64)
        for p in range(indptr[i], indptr[i + 1]):
            gj = local[indices[p]]
            if ids[gj] == M and whole:
                continue
            if ijk[gj, 0] < 0:
                keep[p] = ids[gj] == M
                continue
            K = _walk(gi, gj, M, ids, k_own, ijk, grid, step, seg_mat, seg_k, pts, coefs, axis_out)
            if whole:  # every pair a walk joins; one across that none does would be taken as it is
                keep[p] = K >= 0 or plane[gj]
            else:
                keep[p] = K == 0 or (K < 0 and ids[gj] == M)


@njit
def _thin(step, rows, p):
    """Whether particle p lies on a face of the domain one interval from an interface row along its
    normal: its own side then has two lattice levels only, too few for a one-sided quadratic, so its row
    keeps every neighbour (and extends them). So does a particle with no lattice segment along an axis
    (a crease's sample on a plane of its own): its side's extent along that axis is unknown."""
    for a in range(3):
        up, dn = step[p, a, 1], step[p, a, 0]
        if (up < 0 and dn >= 0 and rows[dn]) or (dn < 0 and up >= 0 and rows[up]) or (up < 0 and dn < 0):
            return True
    return False


def normal_axes(itf: Interfaces, rows) -> np.ndarray:
    """(len(rows), 3) bool: the axes along which each particle's two lattice segments are of different
    materials (or one is missing and the other is not its own), or one is cut: the normals of the
    interfaces it lies on or beside."""
    step, seg_mat, ids = itf.step, itf.seg_mat, itf.ids
    out = np.zeros((len(rows), 3), dtype=bool)
    for a in range(3):
        up = seg_mat[rows, a]
        q = step[rows, a, 0]
        dn = np.where(q >= 0, seg_mat[np.maximum(q, 0), a], -1)
        own = ids[rows]
        out[:, a] = (
            ((up >= 0) & (dn >= 0) & (up != dn))
            | ((up < 0) & (dn >= 0) & (dn != own))
            | ((dn < 0) & (up >= 0) & (up != own))
            | (up == CUT)
            | (dn == CUT)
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
    on = np.flatnonzero(itf.plane[rows] & ~itf.cut_row[rows])  # a row beside a cut takes its own view only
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
    lattice = (itf.ijk, itf.grid, itf.step, itf.seg_mat, itf.seg_k)
    if second_pass:
        b = np.zeros((n_rows, 3))
        _scale_normal(indptr, indices, w2d, out, b, local, itf.ids, itf.k_own, *lattice, n_rows, fails)
        itf.unextended += int(fails.sum())
        return out, b
    target = itf.ids[local[:n_rows]] if target is None else np.asarray(target, dtype=np.int64)
    plane = itf.on_plane if itf.plane is None else itf.plane
    _extend_rows(indptr, indices, w2d, out, local, target, itf.ids, itf.k_own, *lattice, plane, n_rows, fails)
    itf.unextended += int(fails.sum())
    return out.ravel() if flat else out


@njit
def _point(grid, c):
    """The particle at lattice node ``c`` (-1: none, or outside the grid)."""
    for a in range(3):
        if c[a] < 0 or c[a] >= grid.shape[a]:
            return -1
    return grid[c[0], c[1], c[2]]


@njit
def _segment(step, seg_mat, p, a, s):
    """The lattice segment from particle p one step s (+1/-1) along axis a: its lower particle, or -1."""
    if p < 0:
        return -1
    q = p if s > 0 else step[p, a, 0]
    return q if q >= 0 and seg_mat[q, a] != -1 else -1


@njit
def _walk(gi, gj, M, ids, k_own, ijk, grid, step, seg_mat, seg_k, pts, coefs, axis_out):
    """The walk from particle gj to row gi's material M: the number of points written into
    ``pts``/``coefs`` (0: the value is taken as it is; -1: no axis joins them); its axis in axis_out[0].
    Along each axis on which i and j differ: ``p_L``, the node with i's coordinate on it and j's on the
    others, must lie in M (a segment beside it of M); the chain of particles from j to ``p_L`` is walked
    back from ``p_L`` to the first point F from which the way to ``p_L`` lies in M; the shortest wins."""
    best, best_axis = 1 << 30, -1
    chain = np.empty(64, dtype=np.int64)
    best_chain = np.empty(64, dtype=np.int64)
    for a in range(3):
        delta = ijk[gi, a] - ijk[gj, a]
        if delta == 0:
            continue
        s = 1 if delta > 0 else -1
        c = ijk[gj].copy()
        c[a] = ijk[gi, a]
        pL = _point(grid, c)
        if pL < 0:
            continue
        near, beyond = _segment(step, seg_mat, pL, a, -s), _segment(step, seg_mat, pL, a, s)
        beside = (near >= 0 and seg_mat[near, a] == M) or (beyond >= 0 and seg_mat[beyond, a] == M)
        at_cut = ids[pL] == M and (
            (near >= 0 and seg_mat[near, a] == CUT) or (beyond >= 0 and seg_mat[beyond, a] == CUT)
        )
        if not (beside or at_cut):
            continue
        L, p = 0, gj
        chain[0] = gj
        while p != pL and p >= 0 and L < 62:
            p = step[p, a, 1 if s > 0 else 0]
            L += 1
            chain[L] = p
            if p >= 0 and (ijk[p, a] - ijk[gi, a]) * s > 0:
                p = -1
        if p != pL:
            continue
        F = L
        while F > 0 and seg_mat[chain[F - 1] if s > 0 else chain[F], a] == M:
            F -= 1
        if F < best:
            best, best_axis = F, a
            best_chain[: F + 1] = chain[: F + 1]
    axis_out[0] = best_axis
    if best_axis < 0:
        return -1
    if best == 0:
        return 0
    a, F = best_axis, best
    s = 1 if ijk[gi, a] > ijk[gj, a] else -1
    pF = best_chain[F]
    # k of M at the foot: the M segment next to F towards i (or the other one), else F's own where it is M's
    toward = _segment(step, seg_mat, pF, a, s)
    if toward < 0 or seg_mat[toward, a] != M:
        toward = _segment(step, seg_mat, pF, a, -s)
    if toward >= 0 and seg_mat[toward, a] == M:
        kM = seg_k[toward, a]
    elif ids[pF] == M:
        kM = k_own[pF]
    else:
        return -1
    previous = 0.0
    for l in range(F):
        sg = best_chain[l] if s > 0 else best_chain[l + 1]
        r = seg_k[sg, a] / kM
        pts[l] = best_chain[l]
        coefs[l] = r - previous
        previous = r
    pts[F] = pF
    coefs[F] = 1.0 - previous
    return F + 1


@njit
def _weighs(w, p):
    """Whether pair p has a weight that is not 0 (a pair a one-sided fit dropped weighs 0)."""
    for comp in range(w.shape[1]):
        if w[p, comp] != 0.0:
            return True
    return False


@njit(parallel=True)
def _extend_rows(
    indptr, indices, w, out, local, target, ids, k_own, ijk, grid, step, seg_mat, seg_k, on_plane, n_rows, fails
):
    m = w.shape[1]
    for i in prange(n_rows):
        gi = local[i]
        M = target[i]
        lo, hi = indptr[i], indptr[i + 1]
        if ijk[gi, 0] < 0:  # off the lattice: every neighbour as it is
            for p in range(lo, hi):
                if ids[local[indices[p]]] != M and _weighs(w, p):
                    fails[i] += 1
            continue
        pts = np.empty(64, dtype=np.int64)
        coefs = np.empty(64)
        axis_out = np.empty(1, dtype=np.int64)
        row = np.empty(hi - lo, dtype=np.int64)  # the row's columns as particle numbers: ascending (serial and MPI)
        for p in range(lo, hi):
            row[p - lo] = local[indices[p]]
        for p in range(lo, hi):
            gj = local[indices[p]]
            if not _weighs(w, p):  # a pair the one-sided fit dropped
                continue
            if ijk[gj, 0] < 0:
                if ids[gj] != M:
                    fails[i] += 1
                continue
            K = _walk(gi, gj, M, ids, k_own, ijk, grid, step, seg_mat, seg_k, pts, coefs, axis_out)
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
def _scale_normal(indptr, indices, w, out, b, local, ids, k_own, ijk, grid, step, seg_mat, seg_k, n_rows, fails):
    for i in prange(n_rows):
        gi = local[i]
        M = ids[gi]
        pts = np.empty(64, dtype=np.int64)
        coefs = np.empty(64)
        axis_out = np.empty(1, dtype=np.int64)
        for p in range(indptr[i], indptr[i + 1]):
            gj = local[indices[p]]
            if ids[gj] == M or not _weighs(w, p):
                continue
            axis = -1
            if ijk[gj, 0] >= 0 and ijk[gi, 0] >= 0:
                K = _walk(gi, gj, M, ids, k_own, ijk, grid, step, seg_mat, seg_k, pts, coefs, axis_out)
                if K > 0:
                    axis = axis_out[0]
                elif K == 0:  # j on the interface plane: the axis along which its two segments differ
                    count = 0
                    for a in range(3):
                        up = _segment(step, seg_mat, gj, a, 1)
                        dn = _segment(step, seg_mat, gj, a, -1)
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
