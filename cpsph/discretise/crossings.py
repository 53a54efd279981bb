"""Where the segments between neighbours cross material interfaces, and what the crossing does to a linear
field (arrays in, arrays out; the conservative scheme's sharp interfaces, docs/materials.md).

Across an interface of normal n between materials A and B, T and the normal flux ``k dT/dn`` are
continuous, so a field linear on each side has the gradients ``b_B = b_A + (k_A / k_B - 1) (b_A . n) n``.
Along the segment from particle i (material M) to j, split by its crossings into pieces ``d_l`` of
materials ``l``,

.. math::

    T_j - T_i = \\sum_l b_l \\cdot d_l = b_i \\cdot \\tilde{x}_{ji}, \\qquad
    \\tilde{x}_{ji} = x_j - x_i + \\sum_{l \\ne M} \\Big(\\frac{k_M}{k_l} - 1\\Big) n_l (n_l \\cdot d_l),

exactly for parallel planar interfaces (each piece's ``n_l`` the normal of the interface it is entered
through from i's side). ``x~_ji`` is the displacement that i's moment conditions see: weights exact for
linear fields in these displacements are exact for the piecewise-linear field of continuous flux (the
interface patch test). The pair's conductance is its pieces' in series, ``k_s = |x_ji| / sum_l |d_l| / k_l``.

Crossings are found by sampling each candidate segment (the pairs with an end beside another material) at
:data:`SAMPLES` points and bisecting between samples of different materials; a layer thinner than a
sample's interval is missed. The normal at a crossing on a box region's face is the face's; elsewhere (a
``where`` region) it is fitted from four more crossings, on lines parallel to the segment :data:`OFFSET` d0
to its sides (central differences: exact on planes); where one of them is not found (an edge of a region,
a segment nearly in the interface), the segment's own direction is taken and the crossing counted in
``unresolved``.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from ..problem.materials import all_materials, assign

SAMPLES = 8  # points per segment, ends included (a layer thinner than a 1/7 of a pair's length is missed)
BISECTIONS = 52  # halvings of each bracket (a fraction 2e-16 of it)
OFFSET = 1e-2  # the normal's side lines: this many d0 from the crossing
AROUND = 8  # points about a segment that runs along an interface (its materials' shares)
ALONGSIDE = True  # such segments take their materials' conductances in parallel
REACH = 0.25  # and searched this many d0 along the segment on either side of it (angles up to 87.7 degrees)


@dataclass
class Crossings:
    """The pairs whose segment crosses an interface, and what each end's moment conditions see."""

    pairs: np.ndarray  # (C,) index of the crossing pairs in (I, J)
    shift: np.ndarray  # (C, 2, 3): x~ - x at the I end (for x_J - x_I) and at the J end (for x_I - x_J)
    k_series: np.ndarray  # (C,) the pieces' conductances in series
    crossings: int  # interface crossings found
    unresolved: int  # of them, those whose normal could not be fitted (the segment's direction taken)


def _first_change(case, a, b, m, steps=BISECTIONS):
    """Per row, the fraction s in [0, 1] along a -> b where the material stops being ``m`` (held at a, not
    at b): bisection on ``assign(case, .) == m``."""
    lo, hi = np.zeros(len(a)), np.ones(len(a))
    for _ in range(steps):
        mid = 0.5 * (lo + hi)
        same = assign(case, a + mid[:, None] * (b - a)) == m
        lo = np.where(same, mid, lo)
        hi = np.where(same, hi, mid)
    return 0.5 * (lo + hi)


def _normals(case, xs, u, before, after, d0):
    """(n (C, 3), ok (C,)): the interface normal at the crossings ``xs`` of lines along ``u`` from material
    ``before`` into another, from the crossings of four parallel lines :data:`OFFSET` d0 to the sides."""
    C = len(xs)
    if not C:
        return np.zeros((0, 3)), np.zeros(0, dtype=bool)
    axis = np.argmin(np.abs(u), axis=1)
    t1 = np.cross(u, np.eye(3)[axis])
    t1 /= np.linalg.norm(t1, axis=1)[:, None]
    t2 = np.cross(u, t1)
    reach, off = REACH * d0, OFFSET * d0
    points, ok = [], np.ones(C, dtype=bool)
    for t in (t1, -t1, t2, -t2):
        c = xs + off * t
        a, b = c - reach * u, c + reach * u
        ok &= (assign(case, a) == before) & (assign(case, b) == after)
        s = _first_change(case, a, b, before)
        points.append(a + s[:, None] * (b - a))
    n = np.cross(points[0] - points[1], points[2] - points[3])
    norm = np.linalg.norm(n, axis=1)
    ok &= norm > 0
    n = np.where(ok[:, None], n / np.where(norm > 0, norm, 1.0)[:, None], u)
    return n, ok


def _box_normals(materials, xs, before, after, n, ok):
    """The normals at crossings on a box region's face, exactly: a change between two materials lies on the
    boundary of the one listed first (the later one holds only what it leaves; the default material is
    last), and where that region is a box alone, on the face whose plane is nearest the crossing."""
    owner = np.where(before == 0, after, np.where(after == 0, before, np.minimum(before, after)))
    for q, mat in enumerate(materials):
        on = np.flatnonzero(owner == q)
        if q == 0 or not len(on) or mat.box is None or mat.where is not None:
            continue
        lo, hi = np.asarray(mat.box[0], dtype=float), np.asarray(mat.box[1], dtype=float)
        gap = np.concatenate([np.abs(xs[on] - lo), np.abs(xs[on] - hi)], axis=1)  # (c, 6): the six planes
        axis = np.argmin(gap, axis=1) % 3
        n[on] = np.eye(3)[axis]
        ok[on] = True
    return n, ok


def crossings(case, x, I, J, ids, k_own, d0) -> Crossings:
    """The crossings of the segments (I, J) (unordered pairs, ``I < J``) over the points ``x`` of material
    ``ids`` and own conductivity ``k_own``: the candidates are the pairs with an end that has a neighbour
    of another material."""
    materials = all_materials(case)
    N = len(x)
    other = np.zeros(N, dtype=bool)
    diff = ids[I] != ids[J]
    other[I[diff]] = True
    other[J[diff]] = True
    cand = np.flatnonzero(other[I] | other[J])
    if not len(cand):
        return Crossings(cand, np.zeros((0, 2, 3)), np.zeros(0), 0, 0)
    xi, xj = x[I[cand]], x[J[cand]]
    t = np.linspace(0.0, 1.0, SAMPLES)
    mats = np.empty((len(cand), SAMPLES), dtype=np.int64)
    mats[:, 0], mats[:, -1] = ids[I[cand]], ids[J[cand]]
    for s in range(1, SAMPLES - 1):
        mats[:, s] = assign(case, xi + t[s] * (xj - xi))
    change = mats[:, 1:] != mats[:, :-1]  # (C, SAMPLES - 1): an interval with a crossing
    rows, cols = np.nonzero(change)  # row-major: a segment's crossings in order along it
    keep = np.flatnonzero(change.any(axis=1))
    if not len(rows):
        return _with_alongside(case, materials, x, I, J, k_own, d0, cand, change,
                               Crossings(cand[:0], np.zeros((0, 2, 3)), np.zeros(0), 0, 0))  # fmt: skip
    before = mats[rows, cols]
    after = mats[rows, cols + 1]
    a = xi[rows] + t[cols, None] * (xj[rows] - xi[rows])
    b = xi[rows] + t[cols + 1, None] * (xj[rows] - xi[rows])
    s = _first_change(case, a, b, before)
    frac = t[cols] + s * (t[cols + 1] - t[cols])  # the crossing's fraction along its segment
    d = xj[rows] - xi[rows]
    length = np.linalg.norm(d, axis=1)
    u = d / length[:, None]
    xs = xi[rows] + frac[:, None] * d
    n, ok = _normals(case, xs, u, before, after, d0)
    n, ok = _box_normals(materials, xs, before, after, n, ok)
    # the pieces between crossings: piece q of a segment runs from crossing q-1 (or the I end) to crossing q
    # (or the J end); its material is the one after crossing q-1 (or I's)
    C = len(cand)
    count = change.sum(axis=1)
    first = np.concatenate([[0], np.cumsum(count)])[:-1]  # each segment's first crossing (in rows order)
    shift = np.zeros((C, 2, 3))
    resistance = np.zeros(C)
    k_i, k_j = k_own[I[cand]], k_own[J[cand]]
    seg = rows  # the candidate of each crossing
    q = np.arange(len(rows)) - first[seg]  # its rank along its segment
    # the piece that starts at each crossing ends at the next crossing of its segment, or at J
    nxt = np.where(q + 1 < count[seg], frac[np.minimum(np.arange(len(rows)) + 1, len(rows) - 1)], 1.0)
    piece_mat = after
    mid = xi[seg] + (0.5 * (frac + nxt))[:, None] * d
    k_piece = _material_k(materials, piece_mat, mid)
    piece = (nxt - frac)[:, None] * d  # the piece's vector, from I's side
    # the pieces' shifts in each end's frame (pieces of the frame's own material add nothing): at the I end
    # each piece is entered through the crossing at its start, at the J end through the crossing at its end
    n_next = np.where((q + 1 < count[seg])[:, None], n[np.minimum(np.arange(len(rows)) + 1, len(rows) - 1)], n)
    for end, frame_k, frame_m, normal, sign in ((0, k_i, mats[:, 0], n, 1.0), (1, k_j, mats[:, -1], n_next, -1.0)):
        scale = np.where(piece_mat != frame_m[seg], frame_k[seg] / k_piece - 1.0, 0.0)
        contrib = (scale * np.einsum("ij,ij->i", normal, sign * piece))[:, None] * normal
        np.add.at(shift[:, end], seg, contrib)
    # the J end's frame: the first piece (from I to the first crossing) is I's material, entered through
    # the first crossing from J's side
    head = first[keep]
    head_piece = frac[head][:, None] * d[head]
    frame_m, frame_k = mats[keep, -1], k_j[keep]
    scale = np.where(mats[keep, 0] != frame_m, frame_k / k_i[keep] - 1.0, 0.0)
    shift[keep, 1] += (scale * np.einsum("ij,ij->i", n[head], -head_piece))[:, None] * n[head]
    # the conductance in series: I's piece, then the pieces after each crossing
    np.add.at(resistance, seg, (nxt - frac) / k_piece)
    resistance[keep] += frac[head] / k_i[keep]
    k_series = 1.0 / resistance[keep]
    found = Crossings(cand[keep], shift[keep], k_series, int(len(rows)), int((~ok).sum()))
    return _with_alongside(case, materials, x, I, J, k_own, d0, cand, change, found)


def _with_alongside(case, materials, x, I, J, k_own, d0, cand, change, found):
    """``found`` and the pairs that run along an interface without crossing it (both ends of one material,
    the segment on a material's face, edge or in its corner): their conductance is the mean of the
    materials around the segment's midpoint (conductances in parallel, the dual cell's face shared as the
    materials share it), from :data:`AROUND` points on a circle of :data:`OFFSET` d0 about the midpoint
    square to the segment (at angles off the lattice directions: a face takes half, an edge a quarter)."""
    if not ALONGSIDE:
        return found
    along = cand[~change.any(axis=1)]
    if not len(along):
        return found
    a, b = x[I[along]], x[J[along]]
    u = (b - a) / np.linalg.norm(b - a, axis=1)[:, None]
    axis = np.argmin(np.abs(u), axis=1)
    t1 = np.cross(u, np.eye(3)[axis])
    t1 /= np.linalg.norm(t1, axis=1)[:, None]
    t2 = np.cross(u, t1)
    mid = 0.5 * (a + b)
    own = assign(case, mid)
    k_mid = _material_k(materials, own, mid)
    total = np.zeros(len(along))
    apart = np.zeros(len(along), dtype=bool)
    for q in range(AROUND):
        angle = 2 * np.pi * (q + 0.5) / AROUND
        p = mid + OFFSET * d0 * (np.cos(angle) * t1 + np.sin(angle) * t2)
        m = assign(case, p)
        apart |= m != own
        total += _material_k(materials, m, p)
    k = total / AROUND
    keep = np.flatnonzero(apart)
    # the kernel coupling (the harmonic mean of the ends' k) times the mean about the midpoint over its own
    ki, kj = k_own[I[along[keep]]], k_own[J[along[keep]]]
    k_parallel = (2.0 * ki * kj / (ki + kj)) * k[keep] / k_mid[keep]
    return Crossings(
        np.concatenate([found.pairs, along[keep]]),
        np.concatenate([found.shift, np.zeros((len(keep), 2, 3))]),
        np.concatenate([found.k_series, k_parallel]),
        found.crossings,
        found.unresolved,
    )


def _material_k(materials, m, x):
    """k of material ``m[i]`` at ``x[i]``."""
    out = np.empty(len(x))
    for q, mat in enumerate(materials):
        on = m == q
        if on.any():
            out[on] = mat.k.fn(x[on, 0], x[on, 1], x[on, 2])
    return out
