"""The rectilinear lattice a particle set lies on, its segments, and where material interfaces cut them
(the walks of :mod:`cpsph.discretise.interfaces`; docs/materials.md).

**The lattice.** Per axis the distinct coordinates (to :data:`LATTICE_TOLERANCE` d0) are the lattice's
planes. A box lattice is one whole (every particle a node). A part filled from a surface
(:mod:`cpsph.discretise.fill`) is a lattice inside with particles on the surface: those projected onto a
face keep the lattice's two coordinates along the face, but a crease's samples and a curved face's points
lie anywhere. Their coordinates would make a grid too large to hold, so the planes that hold the fewest
particles are dropped (whole counts at a time) until the grid is at most ``8 N + 1000`` nodes; a particle
with a coordinate off the kept planes is off the lattice (``ijk = -1``).

**Segments.** The segment of a particle along +axis joins it to the next particle on its grid line (the
nearest node that holds one), at most :data:`MAX_STEP` d0 away: a face off the lattice's planes (x = 1 on
a lattice of spacing 1.2 / 19) is joined to the interior across the plane its own particles leave empty.
Two surface particles whose normals face each other along the axis, with empty nodes between them, are
not joined (the gap between them is outside the part: across a slot).

**Cut segments.** A segment whose two ends lie in different materials is cut at the fraction
``theta`` of its length where the material changes (bisection to round-off). For the walks its conductance is
that of the two pieces in series,

.. math::

    k_{seg} = \\left(\\frac{\\theta}{k_A} + \\frac{1 - \\theta}{k_B}\\right)^{-1},

so that ``(k_seg / k_M) (T_1 - T_0)`` is the difference material M's linear field has over the segment
when T is linear on each side with the normal flux continuous: the walk through a cut segment is exact
for that field, wherever the interface falls between the planes. A segment within which the material
changes and changes back (a layer thinner than a segment) is not resolved: it takes its midpoint's
material and is counted.
"""

from __future__ import annotations

import numpy as np

from ..problem.materials import assign
from ..problem.materials import values as material_values

LATTICE_TOLERANCE = 1e-6  # coordinates closer than this fraction of d0 are one lattice plane
MAX_STEP = 1.5  # the longest segment, in d0 (a stretch of a box lattice between material planes is at most 1.5 d0)
NONE, CUT = -1, -2  # seg_mat: no segment; a segment cut by an interface (its k: the pieces in series)
INSIDE = 1e-6  # the ends of a segment are sampled this fraction of its length inside it
BISECTIONS = 60


def lattice_of(x, d0) -> tuple:
    """``(ijk, grid)``: each particle's indices on the rectilinear lattice of its coordinates (the planes
    of the module's text) and the particle at each node (-1: none). Particles off the kept planes, and
    every particle of a layout with too few particles on planes (jittered, rings), get ``ijk = -1``."""
    tol = LATTICE_TOLERANCE * d0
    N = len(x)
    starts, counts, index = [], [], []
    for a in range(3):
        u, inverse, count = np.unique(x[:, a], return_inverse=True, return_counts=True)
        first = np.concatenate([[True], np.diff(u) > tol])
        group = np.cumsum(first) - 1
        starts.append(u[first])
        counts.append(np.bincount(group, weights=count).astype(np.int64))
        index.append(group[inverse])
    bound = 8.0 * N + 1000
    keep = [np.ones(len(c), dtype=bool) for c in counts]
    levels = np.unique(np.concatenate(counts))
    for level in levels:
        if np.prod([float(k.sum()) for k in keep]) <= bound:
            break
        keep = [k & (c > level) for k, c in zip(keep, counts)]
    if np.prod([float(k.sum()) for k in keep]) > bound or min(k.sum() for k in keep) == 0:
        return np.full((N, 3), -1, dtype=np.int64), np.full((1, 1, 1), -1, dtype=np.int64)
    ijk = np.full((N, 3), -1, dtype=np.int64)
    on = np.ones(N, dtype=bool)
    for a in range(3):
        renumber = np.cumsum(keep[a]) - 1
        on &= keep[a][index[a]]
        ijk[:, a] = renumber[index[a]]
    ijk[~on] = -1
    grid = np.full(tuple(int(k.sum()) for k in keep), -1, dtype=np.int64)
    grid[tuple(ijk[on].T)] = np.flatnonzero(on)
    return ijk, grid


def steps_of(x, d0, ijk, grid, normal=None) -> np.ndarray:
    """(N, 3, 2): the particle before (0) and after (1) each one on its grid line along each axis, the
    nearest occupied node at most :data:`MAX_STEP` d0 away (-1: none). ``normal`` (N, 3): the surface
    particles' outward normals (0 inside); two whose normals face each other along the axis with empty
    nodes between them are not joined (the gap between them is outside the part)."""
    N = len(x)
    step = np.full((N, 3, 2), -1, dtype=np.int64)
    on = np.flatnonzero(ijk[:, 0] >= 0)
    if not len(on):
        return step
    reach = MAX_STEP * d0 * (1 + 1e-9)
    for a in range(3):
        others = [b for b in range(3) if b != a]
        order = on[np.lexsort((ijk[on, a], ijk[on, others[1]], ijk[on, others[0]]))]
        p, q = order[:-1], order[1:]
        same = np.all(ijk[p][:, others] == ijk[q][:, others], axis=1)
        same &= np.abs(x[q, a] - x[p, a]) <= reach
        if normal is not None:
            facing = (normal[p, a] > 0.5) & (normal[q, a] < -0.5)
            same &= ~(facing & (ijk[q, a] - ijk[p, a] > 1))
        step[p[same], a, 1] = q[same]
        step[q[same], a, 0] = p[same]
    return step


def segments(case, x, step) -> tuple:
    """``(seg_mat, seg_k, theta, unresolved)``: per particle and axis the material of its segment along
    +axis (:data:`NONE`, or :data:`CUT` where an interface cuts it), its k (a cut one's: the pieces in
    series), the cut's fraction of the segment from the particle (NaN: not cut), and the count of segments
    with a layer inside them (not resolved)."""
    N = len(x)
    seg_mat = np.full((N, 3), NONE, dtype=np.int64)
    seg_k = np.zeros((N, 3))
    theta = np.full((N, 3), np.nan)
    unresolved = 0
    for a in range(3):
        has = np.flatnonzero(step[:, a, 1] >= 0)
        if not len(has):
            continue
        p0, p1 = x[has], x[step[has, a, 1]]
        d = p1 - p0
        lo, hi, mid = assign(case, p0 + INSIDE * d), assign(case, p1 - INSIDE * d), assign(case, p0 + 0.5 * d)
        whole = lo == hi
        m = np.where(whole, mid, lo)
        unresolved += int(np.count_nonzero(whole & (mid != lo)))
        seg_mat[has, a] = m
        seg_k[has, a] = material_values(case, "k", p0 + 0.5 * d, m)
        cut = np.flatnonzero(~whole)
        if not len(cut):
            continue
        t, k = _cut(case, p0[cut], d[cut], lo[cut], hi[cut])
        seg_mat[has[cut], a] = CUT
        seg_k[has[cut], a] = k
        theta[has[cut], a] = t
    return seg_mat, seg_k, theta, unresolved


def _cut(case, p0, d, m0, m1) -> tuple:
    """``(theta, k in series)`` of segments ``p0 + s d`` (s in [0, 1]) of material m0 at their start and
    m1 at their end: the material's change located by bisection, each piece's k at its midpoint."""
    a = np.full(len(p0), INSIDE)
    b = np.full(len(p0), 1.0 - INSIDE)
    for _ in range(BISECTIONS):
        s = 0.5 * (a + b)
        first = assign(case, p0 + s[:, None] * d) == m0
        a = np.where(first, s, a)
        b = np.where(first, b, s)
    t = 0.5 * (a + b)
    k0 = material_values(case, "k", p0 + (0.5 * t)[:, None] * d, m0)
    k1 = material_values(case, "k", p0 + (0.5 * (1.0 + t))[:, None] * d, m1)
    return t, 1.0 / (t / k0 + (1.0 - t) / k1)
