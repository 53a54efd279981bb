"""Closed triangulated surfaces: the boundary of a domain read from a file or built from shapes.

A :class:`Surface` is a closed, consistently oriented, non-self-intersecting triangle mesh whose
triangles are wound counter-clockwise seen from outside (right-hand rule: outward normals), each
triangle belonging to a named group (a multi-solid STL's solid, a gmsh physical group, a constructive
part). The groups become the domain's faces, which boundary regions select by name (docs/geometry.md).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from ..config import exact_njit as njit  # discrete decisions: the same however compiled
from ..errors import CaseError


@dataclass(frozen=True, eq=False)
class Surface:
    """A closed triangle mesh with named groups of triangles.

    ``vertices`` (V, 3) float64, ``triangles`` (T, 3) int64 indices into vertices (outward winding),
    ``groups`` (T,) int64 indices into ``names`` (every name has a triangle), ``source`` what it came
    from (a file name or "constructive shape"), for messages.
    """

    vertices: np.ndarray
    triangles: np.ndarray
    groups: np.ndarray
    names: tuple
    source: str = ""

    @property
    def corners(self) -> np.ndarray:
        """(T, 3, 3): the three corners of each triangle."""
        return self.vertices[self.triangles]

    @property
    def face_normals(self) -> np.ndarray:
        """(T, 3) unit outward normals of the triangles (zero for a degenerate one)."""
        c = self.corners
        n = np.cross(c[:, 1] - c[:, 0], c[:, 2] - c[:, 0])
        norm = np.linalg.norm(n, axis=1)
        return n / np.where(norm > 0, norm, 1.0)[:, None]

    @property
    def triangle_areas(self) -> np.ndarray:
        c = self.corners
        return 0.5 * np.linalg.norm(np.cross(c[:, 1] - c[:, 0], c[:, 2] - c[:, 0]), axis=1)

    @property
    def area(self) -> float:
        return float(self.triangle_areas.sum())

    @property
    def volume(self) -> float:
        """The enclosed volume (divergence theorem; positive for outward winding)."""
        c = self.corners
        return float(np.einsum("ij,ij->i", c[:, 0], np.cross(c[:, 1], c[:, 2])).sum() / 6.0)

    @property
    def bounds(self) -> tuple[np.ndarray, np.ndarray]:
        return self.vertices.min(axis=0), self.vertices.max(axis=0)


def canonical(vertices, triangles, groups):
    """``(vertices, triangles, groups)`` in one order: triangles stably sorted by group, vertices numbered by
    first use and unused ones dropped. Files and constructive shapes both give it, so writing a surface as a
    multi-solid STL (a solid per group) and reading it back gives the same arrays."""
    order = np.argsort(groups, kind="stable")
    t, g = np.asarray(triangles, dtype=np.int64)[order], np.asarray(groups, dtype=np.int64)[order]
    used, first = np.unique(t.ravel(), return_index=True)
    by_use = used[np.argsort(first, kind="stable")]
    number = np.empty(len(vertices), dtype=np.int64)
    number[by_use] = np.arange(len(by_use))
    return np.asarray(vertices, dtype=np.float64)[by_use], number[t], g


# ---------------------------------------------------------------------------------------------------------------
# checks: closed, manifold, consistently and outward oriented, not self-intersecting
# ---------------------------------------------------------------------------------------------------------------

TOUCH = 1e-12  # touching within TOUCH * (bounding-box diagonal) is not an intersection


def repair_hint(kind: str) -> str:
    """What to do about a surface refused for ``kind`` (open, manifold, orientation, inverted, intersecting).

    pymeshfix (``pip install pymeshfix``, optional, well kept, wraps MeshFix) repairs most defects in one call;
    cpsph never requires it.
    """
    fix = "pymeshfix.MeshFix(v, f).repair(); pymeshfix is an optional, well-kept library"
    return {
        "open": f"close it (e.g. {fix}) or export it as a closed solid",
        "manifold": f"export each solid separately or repair it (e.g. {fix})",
        "orientation": f"re-orient the triangles consistently (e.g. {fix}; or pyvista's "
        "compute_normals(auto_orient_normals=True))",
        "inverted": "flip the winding of every triangle (swap two corners of each; pyvista's "
        f"compute_normals(auto_orient_normals=True) orients it outwards, as does {fix})",
        "intersecting": "unite the overlapping solids with a boolean union (in the CAD tool, or manifold3d) "
        f"or repair it (e.g. {fix})",
        "flat": f"export it as a closed solid (e.g. {fix})",
    }[kind]


def _point(p) -> str:
    return "(" + ", ".join(f"{float(c):.6g}" for c in p) + ")"


def check_surface(surface: Surface, field: str = "domain.file") -> None:
    """Refuse (:class:`~cpsph.errors.CaseError` on ``field``, one line) a surface that does not bound a solid.

    In this order: an edge used by one triangle (open), by more than two (non-manifold); an edge traversed in
    the same direction by its two triangles (inconsistent orientation); a negative enclosed volume
    ``V = sum_t x_0 . (x_1 x x_2) / 6`` (inwards normals) or none at all; two triangles that cross or
    overlap (:func:`self_intersections`); last, a separate piece wound against its nesting
    (:func:`_wrongly_wound_piece`: a solid wound inwards, a cavity outwards).
    """
    v = np.asarray(surface.vertices, dtype=np.float64)
    t = np.asarray(surface.triangles)
    if v.ndim != 2 or v.shape[1] != 3 or t.ndim != 2 or t.shape[1] != 3 or len(t) == 0:
        raise CaseError(field, f"the surface has no triangles (vertices {v.shape}, triangles {t.shape})")
    if not np.isfinite(v).all():
        raise CaseError(field, "the surface has vertices that are not finite numbers (nan or inf)")
    if t.min() < 0 or t.max() >= len(v):
        raise CaseError(field, f"the surface's triangles index vertices outside 0..{len(v) - 1}")
    _check_edges(v, t.astype(np.int64), field)
    c = v[t] - 0.5 * (v.min(axis=0) + v.max(axis=0))  # centred: smaller round-off
    signed = np.einsum("ij,ij->i", c[:, 0], np.cross(c[:, 1], c[:, 2])) / 6.0
    volume = float(signed.sum())
    diag = float(np.linalg.norm(v.max(axis=0) - v.min(axis=0)))
    if abs(volume) <= 1e-12 * diag**3:
        raise CaseError(field, f"the surface encloses no volume (a flat or doubled sheet); {repair_hint('flat')}")
    if volume < 0:
        raise CaseError(field, f"the normals point inwards (enclosed volume {volume:.6g}): {repair_hint('inverted')}")
    count, first, where = self_intersections(v, t)
    if count:
        pairs = (
            "1 pair of triangles crosses or overlaps" if count == 1 else f"{count} pairs of triangles cross or overlap"
        )
        raise CaseError(
            field,
            f"the surface intersects itself: {pairs}, the first near {_point(where)} (triangles {first[0]} and "
            f"{first[1]}); {repair_hint('intersecting')}",
        )
    wrong = _wrongly_wound_piece(v, t, signed)
    if wrong is not None:
        pieces, point, piece_volume, depth = wrong
        raise CaseError(
            field,
            f"one of the surface's {pieces} separate pieces, the one through {_point(point)}, is wound the wrong way "
            f"(enclosed volume {piece_volume:.6g}, inside {depth} other pieces; a cavity's normals point into it): "
            f"{repair_hint('inverted')}",
        )


MAX_PIECES = 10_000  # the pieces' nesting is checked up to this many separate pieces,
MAX_WINDING_WORK = 20_000_000  # and while the (point, triangle) pairs of their winding numbers are fewer


def _wrongly_wound_piece(v, t, signed):
    """``(pieces, a point, volume, depth)`` of the first separate piece wound the wrong way, else None.

    A piece inside ``depth`` others (the generalized winding number |w| of one of its corners against each,
    ``w = sum_t Omega_t / (4 pi)`` with the solid angle of van Oosterom and Strackee (1983),
    ``tan(Omega / 2) = a . (b x c) / (|a||b||c| + (a.b)|c| + (a.c)|b| + (b.c)|a|)``) must enclose a positive
    volume for even depth (a solid) and a negative one for odd depth (a cavity). Checked only for up to
    MAX_PIECES pieces and MAX_WINDING_WORK (point, triangle) pairs, a bound on the work.
    """
    from scipy.sparse import coo_matrix
    from scipy.sparse.csgraph import connected_components

    n = len(v)
    edges = coo_matrix((np.ones(2 * len(t)), (np.r_[t[:, 0], t[:, 1]], np.r_[t[:, 1], t[:, 2]])), shape=(n, n))
    _, label = connected_components(edges, directed=False)
    _, piece = np.unique(label[t[:, 0]], return_inverse=True)
    pieces = int(piece.max()) + 1
    if pieces == 1 or pieces > MAX_PIECES:
        return None
    volumes = np.bincount(piece, weights=signed, minlength=pieces)
    order = np.argsort(piece, kind="stable")
    bounds = np.searchsorted(piece[order], np.arange(pieces + 1))
    corners = v[t]
    lo = np.stack([corners[order[bounds[k] : bounds[k + 1]]].min(axis=(0, 1)) for k in range(pieces)])
    hi = np.stack([corners[order[bounds[k] : bounds[k + 1]]].max(axis=(0, 1)) for k in range(pieces)])
    work = 0
    for k in range(pieces):
        point = corners[order[bounds[k]], 0]
        around = np.flatnonzero(((lo <= point) & (point <= hi)).all(axis=1))
        around = around[around != k]
        work += int((bounds[around + 1] - bounds[around]).sum())
        if work > MAX_WINDING_WORK:
            return None
        depth = 0
        for other in around:
            depth += int(round(abs(winding_number(point, corners[order[bounds[other] : bounds[other + 1]]]))))
        if (volumes[k] > 0) != (depth % 2 == 0):
            return pieces, point, float(volumes[k]), depth
    return None


def winding_number(point, corners) -> float:
    """The generalized winding number of ``point`` w.r.t. triangles ``corners`` (T, 3, 3): 1 inside a closed
    outward surface, 0 outside, -1 inside an inward one (solid angles of van Oosterom and Strackee)."""
    a, b, c = (corners[:, m] - point for m in range(3))
    la, lb, lc = (np.linalg.norm(x, axis=1) for x in (a, b, c))

    def dot(x, y):
        return np.einsum("ij,ij->i", x, y)

    den = la * lb * lc + dot(a, b) * lc + dot(a, c) * lb + dot(b, c) * la
    return float(2.0 * np.arctan2(dot(a, np.cross(b, c)), den).sum() / (4.0 * np.pi))


def _check_edges(v, t, field):
    """Open, non-manifold and inconsistently oriented edges, from the half-edges sorted by undirected edge."""
    he = t[:, [0, 1, 1, 2, 2, 0]].reshape(-1, 2)  # half-edge h of triangle h // 3
    lo, hi = he.min(axis=1), he.max(axis=1)
    order = np.argsort(lo * len(v) + hi, kind="stable")
    key = (lo * len(v) + hi)[order]
    starts = np.flatnonzero(np.r_[True, key[1:] != key[:-1]])
    counts = np.diff(np.r_[starts, len(key)])

    def first(mask):  # the lowest half-edge (in triangle order) of the edges selected by mask
        return he[order[starts[mask]].min()]

    for mask, what, hint in (
        (counts == 1, "the surface is not closed: {n} open edges", "open"),
        (counts > 2, "the surface is not manifold: {n} edges are shared by more than two triangles", "manifold"),
    ):
        if mask.any():
            a, b = first(mask)
            raise CaseError(
                field,
                f"{what.format(n=int(mask.sum()))}, the first from {_point(v[a])} to {_point(v[b])}; {repair_hint(hint)}",
            )
    forward = he[:, 0] < he[:, 1]
    pair = starts[counts == 2]
    same = forward[order[pair]] == forward[order[pair + 1]]
    if same.any():
        a, b = he[order[pair[same]].min()]
        raise CaseError(
            field,
            f"the triangles are not consistently oriented: {int(same.sum())} edges are traversed in the same "
            f"direction by both their triangles, the first from {_point(v[a])} to {_point(v[b])}; "
            f"{repair_hint('orientation')}",
        )


def self_intersections(vertices, triangles, tol: float = TOUCH):
    """Pairs of triangles that cross: ``(count, (t1, t2) of the first pair, a point of their crossing)``.

    Broad phase: sweep and prune on the triangles' boxes (grown by ``eps = tol * diagonal``) in strips.
    The sweep axis is the one on which boxes are shortest relative to the extent, the strip axis the next;
    strips are about four mean boxes wide, each box is in every strip it overlaps, and within a strip the
    boxes, sorted by their start on the sweep axis, are tested against those starting inside them (a pair
    counts only in the strip where its overlap begins). This keeps the sweep near O(N) where one strip
    would be O(N^1.5). Narrow phase (:func:`_crossing`): the triangle-triangle test of Moller (1997, "A
    fast triangle-triangle intersection test", J. Graphics Tools 2(2)) with signed distances to unit-normal
    planes snapped to zero within eps, so touching within eps is not a crossing. Triangles sharing an edge
    cross only where folded flat onto each other (:func:`_folded`); sharing all three corners, always.
    """
    v = np.asarray(vertices, dtype=np.float64)
    t = np.ascontiguousarray(triangles, dtype=np.int64)
    lo_v, hi_v = v.min(axis=0), v.max(axis=0)
    eps = tol * float(np.linalg.norm(hi_v - lo_v))
    c = np.ascontiguousarray(v[t] - 0.5 * (lo_v + hi_v))  # (T, 3, 3), centred: smaller round-off
    lo, hi = c.min(axis=1) - eps, c.max(axis=1) + eps
    span = np.maximum(hi.max(axis=0) - lo.min(axis=0), 1e-300)
    relative = (hi - lo).mean(axis=0) / span
    axis, b, d = (int(k) for k in np.argsort(relative, kind="stable"))
    rank = np.empty(len(t), dtype=np.int64)
    rank[np.argsort(lo[:, axis], kind="stable")] = np.arange(len(t))
    # 1. strips across b: each triangle in the strips its box overlaps
    width = max(4.0 * relative[b], 1.0 / 4096) * span[b]
    strips = max(1, int(np.ceil(span[b] / width)))
    first = np.clip(((lo[:, b] - lo[:, b].min()) / width).astype(np.int64), 0, strips - 1)
    last = np.clip(((hi[:, b] - lo[:, b].min()) / width).astype(np.int64), 0, strips - 1)
    many = last - first + 1
    entry = np.repeat(np.arange(len(t)), many)
    strip = first[entry] + np.arange(len(entry)) - np.repeat(np.cumsum(many) - many, many)
    # 2. within each strip in sweep order, contiguous: the inner loop reads memory in sequence
    order = np.lexsort((rank[entry], strip))
    entry, strip = entry[order], strip[order]
    ends = np.searchsorted(strip, strip, side="right")
    start, stop = lo[entry, axis].copy(), hi[entry, axis].copy()
    across = np.ascontiguousarray(np.stack([lo[entry, b], hi[entry, b], lo[entry, d], hi[entry, d]], axis=1))
    counts, partner, where = _sweep(c, t, entry, strip, ends, first, start, stop, across, eps)
    total = int(counts.sum())
    if total == 0:
        return 0, (-1, -1), np.zeros(3)
    hits = np.flatnonzero(counts)
    e = hits[np.lexsort((strip[hits], rank[entry[hits]]))[0]]  # the first in sweep order, then strip
    pair = tuple(sorted((int(entry[e]), int(partner[e]))))
    return total, pair, where[e] + 0.5 * (lo_v + hi_v)


@njit
def _sweep(c, t, entry, strip, ends, first, start, stop, across, eps):
    """Per entry (a triangle in a strip): how many triangles after it in its strip it crosses, the first of
    them, and a point of that crossing. ``start``/``stop``: its box on the sweep axis (ascending starts in a
    strip, which ends before ``ends``); ``across``: (lo, hi) on the strip axis, then on the third;
    ``first``: per triangle, the first strip its box is in."""
    n = len(entry)
    counts = np.zeros(n, dtype=np.int64)
    partner = np.full(n, -1, dtype=np.int64)
    where = np.zeros((n, 3))
    for e in range(n):
        p = entry[e]
        point = np.zeros(3)
        end = stop[e]
        b0, b1, d0, d1 = across[e, 0], across[e, 1], across[e, 2], across[e, 3]
        for f in range(e + 1, ends[e]):
            if start[f] > end:
                break
            if across[f, 0] > b1 or b0 > across[f, 1] or across[f, 2] > d1 or d0 > across[f, 3]:
                continue
            q = entry[f]
            if max(first[p], first[q]) != strip[e]:
                continue  # counted in the strip where the boxes' overlap begins
            shared = 0
            for k in range(3):
                for m in range(3):
                    if t[p, k] == t[q, m]:
                        shared += 1
            if shared == 3:
                hit = True
                for k in range(3):
                    point[k] = (c[p, 0, k] + c[p, 1, k] + c[p, 2, k]) / 3.0
            elif shared == 2:
                hit = _folded(c[p], c[q], t[p], t[q], eps, point)
            else:
                hit = _crossing(c[p], c[q], eps, point)
            if hit:
                if counts[e] == 0:
                    partner[e] = q
                    where[e] = point
                counts[e] += 1
    return counts, partner, where


@njit
def _unit_normal(P):
    """``(nx, ny, nz, k, |n|)``: the unit normal of triangle P from the two edges at its corner k opposite the
    longest edge (the largest angle: the best-conditioned cross product); (0, 0, 0) if degenerate."""
    best, k = -1.0, 0
    for m in range(3):
        i, j = (m + 1) % 3, (m + 2) % 3
        length = (P[j, 0] - P[i, 0]) ** 2 + (P[j, 1] - P[i, 1]) ** 2 + (P[j, 2] - P[i, 2]) ** 2
        if length > best:
            best, k = length, m
    i, j = (k + 1) % 3, (k + 2) % 3
    u0, u1, u2 = P[i, 0] - P[k, 0], P[i, 1] - P[k, 1], P[i, 2] - P[k, 2]
    w0, w1, w2 = P[j, 0] - P[k, 0], P[j, 1] - P[k, 1], P[j, 2] - P[k, 2]
    n0, n1, n2 = u1 * w2 - u2 * w1, u2 * w0 - u0 * w2, u0 * w1 - u1 * w0
    norm = np.sqrt(n0 * n0 + n1 * n1 + n2 * n2)
    if norm == 0.0:
        return 0.0, 0.0, 0.0, k, 0.0
    return n0 / norm, n1 / norm, n2 / norm, k, norm


@njit
def _distance(n0, n1, n2, O, X, eps):
    """The signed distance of point X to the plane through O with unit normal n, snapped to 0 within eps."""
    s = n0 * (X[0] - O[0]) + n1 * (X[1] - O[1]) + n2 * (X[2] - O[2])
    return 0.0 if abs(s) <= eps else s


@njit
def _straddles(d0, d1, d2):
    """Whether corners at signed distances d0, d1, d2 lie strictly on both sides of a plane."""
    return max(d0, max(d1, d2)) > 0.0 and min(d0, min(d1, d2)) < 0.0


@njit
def _chord(Q, dist):
    """The two ends of the segment where triangle Q, straddling a plane (signed distances ``dist``), meets it."""
    ends = np.empty((2, 3))
    n = 0
    for m in range(3):
        r = (m + 1) % 3
        if n < 2 and (dist[m] == 0.0 or dist[m] * dist[r] < 0.0):
            f = 0.0 if dist[m] == 0.0 else dist[m] / (dist[m] - dist[r])
            for k in range(3):
                ends[n, k] = Q[m, k] + f * (Q[r, k] - Q[m, k])
            n += 1
    return ends


@njit
def _crossing(P, Q, eps, point):
    """Whether triangles P and Q (at most one shared corner) cross; ``point`` gets a point of the crossing.

    Each must straddle the other's plane strictly (a corner on each side beyond eps); their chords on the
    line of the two planes must then overlap by more than eps. Coplanar triangles (all of one within eps of
    the other's plane) cross where their interiors overlap (:func:`_coplanar_overlap`).
    """
    p0, p1, p2, kp, ap = _unit_normal(P)
    if ap == 0.0:
        return False  # a degenerate triangle bounds nothing
    e0 = _distance(p0, p1, p2, P[kp], Q[0], eps)
    e1 = _distance(p0, p1, p2, P[kp], Q[1], eps)
    e2 = _distance(p0, p1, p2, P[kp], Q[2], eps)
    coplanar = e0 == 0.0 and e1 == 0.0 and e2 == 0.0
    if not coplanar and not _straddles(e0, e1, e2):
        return False  # Q on one side of P's plane (touching it at most)
    q0, q1, q2, kq, aq = _unit_normal(Q)
    if aq == 0.0:
        return False
    f0 = _distance(q0, q1, q2, Q[kq], P[0], eps)
    f1 = _distance(q0, q1, q2, Q[kq], P[1], eps)
    f2 = _distance(q0, q1, q2, Q[kq], P[2], eps)
    if coplanar or (f0 == 0.0 and f1 == 0.0 and f2 == 0.0):
        return _coplanar_overlap(P, Q, p0, p1, p2, eps, point)
    if not _straddles(f0, f1, f2):
        return False
    l0, l1, l2 = p1 * q2 - p2 * q1, p2 * q0 - p0 * q2, p0 * q1 - p1 * q0  # the line of the two planes
    norm = np.sqrt(l0 * l0 + l1 * l1 + l2 * l2)
    if norm == 0.0:
        return False
    l0, l1, l2 = l0 / norm, l1 / norm, l2 / norm
    p_ends = _chord(P, np.array([f0, f1, f2]))
    q_ends = _chord(Q, np.array([e0, e1, e2]))
    sp0 = p_ends[0, 0] * l0 + p_ends[0, 1] * l1 + p_ends[0, 2] * l2
    sp1 = p_ends[1, 0] * l0 + p_ends[1, 1] * l1 + p_ends[1, 2] * l2
    sq0 = q_ends[0, 0] * l0 + q_ends[0, 1] * l1 + q_ends[0, 2] * l2
    sq1 = q_ends[1, 0] * l0 + q_ends[1, 1] * l1 + q_ends[1, 2] * l2
    lo = max(min(sp0, sp1), min(sq0, sq1))
    hi = min(max(sp0, sp1), max(sq0, sq1))
    if hi - lo <= eps:
        return False
    g = 0.5 if sp1 == sp0 else (0.5 * (lo + hi) - sp0) / (sp1 - sp0)  # the overlap's midpoint, on P's chord
    for k in range(3):
        point[k] = p_ends[0, k] + g * (p_ends[1, k] - p_ends[0, k])
    return True


@njit
def _orient(a0, a1, b0, b1, c0, c1):
    """Twice the signed area of the 2-D triangle (a, b, c)."""
    return (b0 - a0) * (c1 - a1) - (b1 - a1) * (c0 - a0)


@njit
def _inside(T, x0, x1, eps):
    """Whether 2-D point x is inside 2-D triangle T (3, 2) by more than eps from every edge."""
    sign = 1.0 if _orient(T[0, 0], T[0, 1], T[1, 0], T[1, 1], T[2, 0], T[2, 1]) > 0 else -1.0
    for m in range(3):
        r = (m + 1) % 3
        length = np.sqrt((T[r, 0] - T[m, 0]) ** 2 + (T[r, 1] - T[m, 1]) ** 2)
        if sign * _orient(T[m, 0], T[m, 1], T[r, 0], T[r, 1], x0, x1) <= eps * length:
            return False
    return True


@njit
def _coplanar_overlap(P, Q, n0, n1, n2, eps, point):
    """Whether coplanar triangles P and Q overlap in more than a touch: two edges cross properly, or the
    centroid of one lies strictly inside the other. Tested in the coordinate plane most nearly parallel."""
    drop = 0
    if abs(n1) > abs(n0):
        drop = 1
    if abs(n2) > max(abs(n0), abs(n1)):
        drop = 2
    u, w = (drop + 1) % 3, (drop + 2) % 3
    A = np.empty((3, 2))
    B = np.empty((3, 2))
    for m in range(3):
        A[m, 0], A[m, 1], B[m, 0], B[m, 1] = P[m, u], P[m, w], Q[m, u], Q[m, w]
    for m in range(3):
        m1 = (m + 1) % 3
        la = np.sqrt((A[m1, 0] - A[m, 0]) ** 2 + (A[m1, 1] - A[m, 1]) ** 2)
        for r in range(3):
            r1 = (r + 1) % 3
            lb = np.sqrt((B[r1, 0] - B[r, 0]) ** 2 + (B[r1, 1] - B[r, 1]) ** 2)
            s1 = _orient(A[m, 0], A[m, 1], A[m1, 0], A[m1, 1], B[r, 0], B[r, 1])
            s2 = _orient(A[m, 0], A[m, 1], A[m1, 0], A[m1, 1], B[r1, 0], B[r1, 1])
            s3 = _orient(B[r, 0], B[r, 1], B[r1, 0], B[r1, 1], A[m, 0], A[m, 1])
            s4 = _orient(B[r, 0], B[r, 1], B[r1, 0], B[r1, 1], A[m1, 0], A[m1, 1])
            if min(abs(s1), abs(s2)) > eps * la and min(abs(s3), abs(s4)) > eps * lb and s1 * s2 < 0 and s3 * s4 < 0:
                f = s3 / (s3 - s4)
                for k in range(3):
                    point[k] = P[m, k] + f * (P[m1, k] - P[m, k])
                return True
    for X, Y, Z in ((A, B, Q), (B, A, P)):
        c0 = (Y[0, 0] + Y[1, 0] + Y[2, 0]) / 3.0
        c1 = (Y[0, 1] + Y[1, 1] + Y[2, 1]) / 3.0
        if _inside(X, c0, c1, eps):
            for k in range(3):
                point[k] = (Z[0, k] + Z[1, k] + Z[2, k]) / 3.0
            return True
    return False


@njit
def _folded(P, Q, tp, tq, eps, point):
    """Whether triangles sharing an edge fold flat onto each other: the far corner of Q within eps of P's
    plane and on the same side of the shared edge as P's far corner (both farther than eps from the edge)."""
    fp, fq = 0, 0
    for m in range(3):
        if tp[m] != tq[0] and tp[m] != tq[1] and tp[m] != tq[2]:
            fp = m
        if tq[m] != tp[0] and tq[m] != tp[1] and tq[m] != tp[2]:
            fq = m
    A, B = P[(fp + 1) % 3], P[(fp + 2) % 3]
    e0, e1, e2 = B[0] - A[0], B[1] - A[1], B[2] - A[2]
    length = np.sqrt(e0 * e0 + e1 * e1 + e2 * e2)
    e0, e1, e2 = e0 / length, e1 / length, e2 / length
    x0, x1, x2 = P[fp, 0] - A[0], P[fp, 1] - A[1], P[fp, 2] - A[2]
    y0, y1, y2 = Q[fq, 0] - A[0], Q[fq, 1] - A[1], Q[fq, 2] - A[2]
    sx, sy = x0 * e0 + x1 * e1 + x2 * e2, y0 * e0 + y1 * e1 + y2 * e2
    x0, x1, x2 = x0 - sx * e0, x1 - sx * e1, x2 - sx * e2  # the parts across the edge
    y0, y1, y2 = y0 - sy * e0, y1 - sy * e1, y2 - sy * e2
    lx = np.sqrt(x0 * x0 + x1 * x1 + x2 * x2)
    ly = np.sqrt(y0 * y0 + y1 * y1 + y2 * y2)
    if lx <= eps or ly <= eps or x0 * y0 + x1 * y1 + x2 * y2 <= 0.0:
        return False
    c0, c1, c2 = x1 * y2 - x2 * y1, x2 * y0 - x0 * y2, x0 * y1 - x1 * y0
    if np.sqrt(c0 * c0 + c1 * c1 + c2 * c2) > eps * lx:  # |x cross y| / |x|: Q's far corner off P's plane
        return False
    for k in range(3):
        point[k] = (P[0, k] + P[1, k] + P[2, k]) / 3.0
    return True
