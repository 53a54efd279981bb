"""Particles from a closed triangulated surface: a lattice clipped by the surface plus particles on it.

:func:`fill` generalises the cylinder's ``lattice`` layout (:mod:`.particles`) to any closed
:class:`~cpsph.problem.surface.Surface`:

1. **Inside** (whole rows at once): the lattice ``origin + d0 (i, j, k)`` over the bounds; a ray along x
   per row, its crossings with the triangles sorted, so the points between crossing pairs are inside
   (robust edge rules and a tiny ray offset: :mod:`.closest`). A row with an odd count means the surface
   is not closed.
2. **Narrow band**: triangles binned in the lattice's cells (:mod:`.closest`); the points in the cells
   next to an occupied one (every point within d0 of the surface) get their exact distance (closest point on
   the triangles). Interior particles: inside points at distance >= ``clearance d0``.
3. **Boundary particles**, all ON the surface, in priority order, then thinned greedily so that none is
   closer than ``THIN d0`` to one kept before it: the *corners* (vertices where the creases, sharp edges
   (dihedral angle > ``feature_angle``) and group borders, do not continue smoothly), the *creases*
   sampled at the whole number of intervals nearest their length over d0, then the *shell*: the lattice
   points within d0/2 of the surface (a shell of thickness d0, so areal density 1/d0^2; on a face on a
   lattice plane exactly its lattice points) projected onto their closest surface points, nearest first.
   A crease's particles stand for a strip of width d0 along it, so no shell particle is kept within d0/2
   of a crease (nor one projected onto it). Interior particles are at least ``clearance d0`` from the
   surface, so from every boundary particle (with ``clearance < 1/2`` the shell's inner points are also
   interior particles: pairs closer than d0/2).
4. **Areas / patches**: dense samples (pieces of the triangles at most about d0/4 across, each with its
   exact area: :func:`.closest.surface_samples`) go to the nearest boundary particle lying on their
   *region* (a group's triangles joined across smooth edges); a sample farther than ``HOLE d0`` from
   every such particle marks a hole, and
   holes are filled with particles at samples (greedy, farthest first). A particle's samples of one region
   form one patch: one on a smooth surface, one per face at an edge (two) or corner (three). The areas sum to
   the triangulated area exactly.
5. **Normals**: vertex normals weighted by the triangles' angles, one per smooth fan of a vertex (split at
   sharp edges), interpolated barycentrically: exact on flat faces, O(h^2) on curved ones. A patch's normal
   is its region's at the particle; a particle's own normal is that at its position (on a crease: the
   patches' normals weighted by their areas).
6. **Volumes** (Voronoi quadrature): a particle whose cell is outside the band (its centre at least 1.5 d0
   from the surface) stands for d0^3: its fine points are nearer to it than to any other particle. The band's
   cells are sub-sampled on a lattice of spacing d0/FINE, each fine point inside (parity of its fine row)
   going to its nearest particle. The sum converges to the enclosed volume as the fine lattice's inside
   count does; it is never normalised.

Deterministic: the kernels write per-item results, ties go to the lower index.
"""

from __future__ import annotations

import time
from dataclasses import dataclass

import numpy as np

from ..errors import CaseError
from . import closest as K

PAD = 3  # lattice cells beyond the bounds on each side
FINE = 4  # fine points per d0 for the volumes
SAMPLE = 0.25  # longest sample-triangle edge / d0
THIN = 0.5  # the least distance between boundary particles / d0
HOLE = 0.85  # a surface sample farther than this from its region's particles is a hole / d0
SHELL = 0.5  # the shell of projected lattice points: |distance| < SHELL d0
RAY = (0.7548776662466927e-6, 0.5698402909980532e-6)  # the rays' (y, z) offset / d0 (plastic-number ratios)
MAX_CELLS = 150_000_000


@dataclass(frozen=True, eq=False)
class Fill:
    """A particle set of a closed surface: interior lattice particles, then boundary particles on the
    surface with their patches (P of them; 2-3 for a particle on an edge or corner, else 1)."""

    x: np.ndarray  # (N, 3) interior particles first, then boundary particles
    n_interior: int
    volume: np.ndarray  # (N,) Voronoi quadrature volumes (sum: the enclosed volume)
    patch_particle: np.ndarray  # (P,) int64 index into x
    patch_normal: np.ndarray  # (P, 3) unit outward normal
    patch_area: np.ndarray  # (P,) (sum: the surface area)
    patch_group: np.ndarray  # (P,) int64 index into surface.names
    normal: np.ndarray  # (N, 3) outward normal of boundary particles (0 for interior ones)
    d0: float

    @property
    def N(self) -> int:
        return len(self.x)

    @property
    def P(self) -> int:
        return len(self.patch_particle)


@dataclass
class _Topology:
    ok: np.ndarray  # (T,) triangles of nonzero area
    half_edge: np.ndarray  # (3T,) edge of half-edge 3t + e (corner e to e + 1)
    edge_halves: np.ndarray  # half-edges sorted by edge ...
    edge_start: np.ndarray  # ... the halves of edge i: edge_halves[edge_start[i]:edge_start[i + 1]]
    edge_v: np.ndarray  # (E, 2) end vertices, lower first
    crease: np.ndarray  # (E,) sharp or a group border or not shared by exactly two triangles
    region: np.ndarray  # (T,) smooth region of one group
    region_group: np.ndarray  # (R,)
    corner_normal: np.ndarray  # (T, 3, 3) the vertex normal of each triangle's corners (its fan's)
    tri_crease: np.ndarray  # (T, 3) whether local edge e is a crease
    vertex_crease: np.ndarray  # (V,) whether a crease ends at the vertex
    cos_feature: float


def fill(surface, d0, clearance=0.5, origin=None, *, feature_angle=30.0, timings=None) -> Fill:
    """The particles of the solid bounded by ``surface`` at spacing ``d0`` (module docstring).

    ``clearance`` (0 < c <= 1): interior particles keep at least ``c d0`` from the surface. ``origin``: a
    lattice point (default the bounds' lower corner). ``feature_angle`` (degrees): edges with a larger
    dihedral angle are sharp. ``timings``: a dict that receives the seconds of each stage."""
    clock = _Clock(timings)
    d0, o = _check(surface, d0, clearance, origin, feature_angle)
    topo = _topology(surface, np.cos(np.radians(feature_angle)))
    V, F = np.ascontiguousarray(surface.vertices, dtype=float), np.ascontiguousarray(surface.triangles)
    C = np.ascontiguousarray(V[F])
    lo, hi = surface.bounds
    i0 = (np.floor((lo - o) / d0) - PAD).astype(np.int64)
    dims = (np.ceil((hi - o) / d0) + PAD).astype(np.int64) - i0 + 1
    ncell = int(np.prod(dims))
    if ncell > MAX_CELLS:
        raise CaseError(
            "particles.spacing",
            f"{d0:g} needs {ncell:,} lattice cells over the bounds of {surface.source or 'the surface'} (at most {MAX_CELLS:,}); choose a larger spacing",
        )
    clock("topology")
    cell_start, cell_tris = K.register_triangles(C, topo.ok, o, i0, d0, dims)
    occupied = (np.diff(cell_start) > 0).reshape(dims[::-1])
    from scipy import ndimage

    cube = np.ones((3, 3, 3), dtype=bool)
    band_mask = ndimage.binary_dilation(occupied, cube).ravel()
    clock("grid")
    dy, dz = RAY[0] * d0, RAY[1] * d0
    start, xs, odd = K.row_crossings(V, F, topo.ok, o[1] + d0 * i0[1], o[2] + d0 * i0[2], d0, dims[1], dims[2], dy, dz)
    _closed(odd, surface)
    inside = K.classify_rows(start, xs, o[0], i0[0], d0, dims[0])
    clock("rows")
    band = np.flatnonzero(band_mask)
    dist, tri, bary, code, q = K.band_distances(band, dims, o, i0, d0, C, cell_start, cell_tris)
    far = np.ones(ncell, dtype=bool)
    # >= to rounding: a lattice half a spacing off the faces keeps the points half a spacing inside
    far[band] = dist >= clearance * d0 * (1 - 1e-9)
    interior_cells = np.flatnonzero(inside & far)
    clock("distances")
    bx, kind, mem = _boundary(surface, topo, d0, band, inside[band], dist, tri, bary, code, q)
    clock("boundary")
    bx, kind, mem, patches = _patches(surface, topo, C, d0, o, i0, dims, bx, kind, mem)
    clock("patches")
    n_int = len(interior_cells)
    x_int = o + d0 * (i0 + _unflatten(interior_cells, dims))
    x = np.vstack([x_int, bx]) if len(bx) else x_int
    volume = _volumes(V, F, topo.ok, x, n_int, interior_cells, band_mask, o, i0, d0, dims)
    clock("volumes")
    p_particle, p_region, p_area, p_normal = patches
    normal = np.zeros_like(x)
    normal[n_int:] = _particle_normals(topo, kind, mem, p_particle, p_area, p_normal, len(bx))
    return Fill(
        x=x,
        n_interior=n_int,
        volume=volume,
        patch_particle=p_particle + n_int,
        patch_normal=p_normal,
        patch_area=p_area,
        patch_group=topo.region_group[p_region],
        normal=normal,
        d0=d0,
    )


class _Clock:
    def __init__(self, timings):
        self.timings, self.t = timings, time.perf_counter()

    def __call__(self, stage):
        now = time.perf_counter()
        if self.timings is not None:
            self.timings[stage] = self.timings.get(stage, 0.0) + now - self.t
        self.t = now


def _check(surface, d0, clearance, origin, feature_angle):
    try:
        d0 = float(d0)
    except (TypeError, ValueError):
        raise CaseError("particles.spacing", f"must be a positive number, not {d0!r}") from None
    if not np.isfinite(d0) or d0 <= 0:
        raise CaseError("particles.spacing", f"must be a positive number, not {d0!r}")
    try:
        clearance = float(clearance)
    except (TypeError, ValueError):
        clearance = np.nan
    if not 0 < clearance <= 1:
        raise CaseError("particles.clearance", f"must be in (0, 1] (spacings from the surface), not {clearance!r}")
    if not 0 < feature_angle < 180:
        raise CaseError("particles.feature_angle", f"must be in (0, 180) degrees, not {feature_angle!r}")
    V, F = np.asarray(surface.vertices), np.asarray(surface.triangles)
    if len(F) < 4 or F.ndim != 2 or F.shape[1] != 3 or F.min() < 0 or F.max() >= len(V) or not np.isfinite(V).all():
        raise CaseError(
            "geometry",
            f"{surface.source or 'the surface'} is not a closed triangle mesh (at least 4 triangles indexing finite vertices)",
        )
    lo = np.asarray(surface.bounds[0], dtype=float)
    o = lo if origin is None else np.asarray(origin, dtype=float).reshape(-1)
    if o.shape != (3,) or not np.isfinite(o).all():
        raise CaseError("particles.origin", f"must be three finite coordinates, not {origin!r}")
    return d0, o


def _closed(odd, surface):
    if odd:
        raise CaseError(
            "geometry",
            f"{surface.source or 'the surface'} is not closed: {odd} lattice rows cross it an odd number of times; repair it (e.g. pymeshfix) or export a watertight solid",
        )


def _unflatten(cells, dims):
    nx, ny = int(dims[0]), int(dims[1])
    return np.column_stack([cells % nx, (cells // nx) % ny, cells // (nx * ny)])


def _topology(surface, cos_feature) -> _Topology:
    """Edges, creases, smooth regions and the fans' vertex normals (see the module docstring)."""
    from scipy.sparse import coo_matrix
    from scipy.sparse.csgraph import connected_components

    V, F, groups = surface.vertices, np.asarray(surface.triangles, dtype=np.int64), np.asarray(surface.groups)
    T = len(F)
    fn, area = surface.face_normals, surface.triangle_areas
    u, w = F.ravel(), F[:, [1, 2, 0]].ravel()
    lo, hi = np.minimum(u, w), np.maximum(u, w)
    order = np.lexsort((hi, lo))
    new = np.ones(3 * T, dtype=bool)
    new[1:] = (lo[order][1:] != lo[order][:-1]) | (hi[order][1:] != hi[order][:-1])
    half_edge = np.empty(3 * T, dtype=np.int64)
    half_edge[order] = np.cumsum(new) - 1
    edge_start = np.append(np.flatnonzero(new), 3 * T)
    E = len(edge_start) - 1
    edge_v = np.column_stack([lo[order][new], hi[order][new]])
    two = np.diff(edge_start) == 2
    open_edges = int((np.diff(edge_start) % 2).sum())
    if open_edges:
        raise CaseError(
            "geometry",
            f"{surface.source or 'the surface'} is not closed: {open_edges} edges belong to an odd number of triangles; repair it (e.g. pymeshfix) or export a watertight solid",
        )
    h1, h2 = order[edge_start[:-1][two]], order[edge_start[:-1][two] + 1]
    if np.any(u[h1] == u[h2]):
        raise CaseError(
            "geometry",
            f"{surface.source or 'the surface'} is not consistently oriented (two triangles run an edge the same way)",
        )
    t1, t2 = h1 // 3, h2 // 3
    sharp = np.ones(E, dtype=bool)
    sharp[two] = np.einsum("ij,ij->i", fn[t1], fn[t2]) < cos_feature
    crease = sharp.copy()
    crease[two] |= groups[t1] != groups[t2]
    joined = ~crease[two]
    graph = coo_matrix((np.ones(joined.sum()), (t1[joined], t2[joined])), shape=(T, T))
    _, region = connected_components(graph, directed=False)
    region_group = np.zeros(region.max() + 1, dtype=np.int64)
    region_group[region] = groups
    # fans: corner 3t + e is vertex F[t, e]; across a smooth edge u -> v (half h1) / v -> u (half h2) the
    # corners at u (h1's start, h2's end) and at v (h1's end, h2's start) are one fan
    smooth = ~sharp[two]
    e1, e2 = h1 % 3, h2 % 3
    a = np.concatenate([h1[smooth], 3 * t1[smooth] + (e1[smooth] + 1) % 3])
    b = np.concatenate([3 * t2[smooth] + (e2[smooth] + 1) % 3, h2[smooth]])
    _, fan = connected_components(coo_matrix((np.ones(len(a)), (a, b)), shape=(3 * T, 3 * T)), directed=False)
    C = V[F]
    angle = np.empty((T, 3))
    for e in range(3):
        p, q = C[:, (e + 1) % 3] - C[:, e], C[:, (e + 2) % 3] - C[:, e]
        angle[:, e] = np.arctan2(np.linalg.norm(np.cross(p, q), axis=1), np.einsum("ij,ij->i", p, q))
    weight = (angle[:, :, None] * fn[:, None, :]).reshape(-1, 3)
    fan_n = np.column_stack([np.bincount(fan, weight[:, d], fan.max() + 1) for d in range(3)])
    fan_n /= np.maximum(np.linalg.norm(fan_n, axis=1), 1e-300)[:, None]
    vertex_crease = np.zeros(len(V), dtype=bool)
    vertex_crease[edge_v[crease].ravel()] = True
    return _Topology(
        ok=area > 0,
        half_edge=half_edge,
        edge_halves=order,
        edge_start=edge_start,
        edge_v=edge_v,
        crease=crease,
        region=region.astype(np.int64),
        region_group=region_group,
        corner_normal=fan_n[fan].reshape(T, 3, 3),
        tri_crease=crease[half_edge].reshape(T, 3),
        vertex_crease=vertex_crease,
        cos_feature=float(cos_feature),
    )


def _features(surface, topo, d0, cos_feature):
    """Corner and crease particles: (positions, kind 0 corner / 1 crease, membership rows (particle, tri, bary))."""
    V, F = surface.vertices, np.asarray(surface.triangles)
    ce = np.flatnonzero(topo.crease)
    if not len(ce):
        return np.zeros((0, 3)), np.zeros(0, np.int64), (np.zeros(0, np.int64),) * 2 + (np.zeros((0, 3)),)
    ev = topo.edge_v[ce]
    deg = np.bincount(ev.ravel(), minlength=len(V))
    inc = np.argsort(ev.ravel(), kind="stable")
    inc_start = np.concatenate([[0], np.cumsum(deg)])
    corner = (deg > 0) & (deg != 2)
    v = np.flatnonzero(deg == 2)  # a crease that turns by more than the feature angle has a corner
    e0, e1 = inc[inc_start[v]] // 2, inc[inc_start[v] + 1] // 2
    d1, d2 = V[v] - V[ev[e0].sum(axis=1) - v], V[ev[e1].sum(axis=1) - v] - V[v]
    corner[v] = np.einsum("ij,ij->i", d1, d2) < cos_feature * np.linalg.norm(d1, axis=1) * np.linalg.norm(d2, axis=1)
    visited = np.zeros(len(ce), dtype=bool)
    seg_a, seg_b, seg_t, seg_e = [], [], [], []

    def walk(v, e, closed):
        path, edges = [v], []
        while True:
            visited[e] = True
            edges.append(e)
            v = ev[e].sum() - v
            path.append(v)
            if corner[v]:
                break
            nxt = [f for f in inc[inc_start[v] : inc_start[v + 1]] // 2 if not visited[f]]
            if not nxt:
                break
            e = nxt[0]
        path = np.array(path)
        lengths = np.linalg.norm(V[path[1:]] - V[path[:-1]], axis=1)
        cum = np.concatenate([[0.0], np.cumsum(lengths)])
        m = max(1, int(round(cum[-1] / d0)))
        s = cum[-1] * np.arange(0 if closed else 1, m) / m
        seg = np.clip(np.searchsorted(cum, s, side="right") - 1, 0, len(lengths) - 1)
        seg_a.append(path[seg])
        seg_b.append(path[seg + 1])
        seg_t.append((s - cum[seg]) / np.where(lengths[seg] > 0, lengths[seg], 1.0))
        seg_e.append(ce[np.array(edges)[seg]])

    for v in np.flatnonzero(corner):
        for e in inc[inc_start[v] : inc_start[v + 1]] // 2:
            if not visited[e]:
                walk(v, e, False)
    for e in range(len(ce)):
        if not visited[e]:
            walk(ev[e, 0], e, True)
    va, vb, t, eid = (np.concatenate(a) for a in (seg_a, seg_b, seg_t, seg_e))
    # corners: one membership per region around the vertex (its lowest triangle there)
    cv = np.flatnonzero(corner)
    corners_of = np.argsort(F.ravel(), kind="stable")
    counts = np.bincount(F.ravel(), minlength=len(V))
    first = np.concatenate([[0], np.cumsum(counts)])
    rows = np.concatenate([corners_of[first[v] : first[v + 1]] for v in cv]) if len(cv) else np.zeros(0, np.int64)
    owner = np.repeat(np.arange(len(cv)), counts[cv])
    ctri = rows // 3
    _, keep = np.unique(owner * (topo.region.max() + 1) + topo.region[ctri], return_index=True)
    c_p, c_tri = owner[keep], ctri[keep]
    c_bary = (F[c_tri] == cv[c_p][:, None]).astype(float)
    # crease samples: one membership per triangle of their mesh edge
    nh = np.diff(topo.edge_start)[eid]
    e_p = np.repeat(np.arange(len(eid)), nh)
    halves = topo.edge_halves[
        np.repeat(topo.edge_start[eid], nh) + np.arange(nh.sum()) - np.repeat(np.cumsum(nh) - nh, nh)
    ]
    e_tri = halves // 3
    e_bary = (F[e_tri] == va[e_p][:, None]) * (1 - t[e_p])[:, None] + (F[e_tri] == vb[e_p][:, None]) * t[e_p][:, None]
    x = np.vstack([V[cv], V[va] * (1 - t)[:, None] + V[vb] * t[:, None]])
    kind = np.concatenate([np.zeros(len(cv), np.int64), np.ones(len(va), np.int64)])
    mem = (np.concatenate([c_p, e_p + len(cv)]), np.concatenate([c_tri, e_tri]), np.vstack([c_bary, e_bary]))
    return x, kind, mem


def _boundary(surface, topo, d0, band, inside, dist, tri, bary, code, q):
    """The thinned corner, crease and shell particles: (positions, kind 0/1/2, membership rows)."""
    from scipy.spatial import cKDTree

    fx, fkind, (fp, ftri, fbary) = _features(surface, topo, d0, topo.cos_feature)
    shell = np.where(inside, dist < SHELL * d0 * (1 + 1e-6), dist < SHELL * d0 * (1 - 1e-6))
    F = np.asarray(surface.triangles)
    on_vertex = (code >= 1) & (code <= 3)
    on_edge = code >= 4
    t = np.where(tri >= 0, tri, 0)
    on_crease = (on_vertex & topo.vertex_crease[F[t, np.clip(code - 1, 0, 2)]]) | (
        on_edge & topo.tri_crease[t, np.clip(code - 4, 0, 2)]
    )
    pick = np.flatnonzero(shell & ~on_crease)
    if len(fx):  # the creases' particles stand for a strip of width d0: no shell particle within d0/2 of one
        pick = pick[_crease_distance(surface, topo, d0, q[pick]) >= SHELL * d0 * (1 - 1e-6)]
    pick = pick[np.lexsort((band[pick], dist[pick]))]
    x = np.vstack([fx, q[pick]])
    kind = np.concatenate([fkind, np.full(len(pick), 2, np.int64)])
    mp = np.concatenate([fp, len(fx) + np.arange(len(pick))])
    mtri = np.concatenate([ftri, tri[pick]])
    mbary = np.vstack([fbary, bary[pick]])
    pairs = cKDTree(x).query_pairs(THIN * d0 * (1 - 1e-9), output_type="ndarray")
    keep = K.greedy_keep(np.arange(len(x)), *_pairs_csr(pairs, len(x)))
    new = np.cumsum(keep) - 1
    m = keep[mp]
    return x[keep], kind[keep], (new[mp[m]], mtri[m], mbary[m])


def _crease_distance(surface, topo, d0, p):
    """Distance from points to the nearest crease, to within d0/16 (the creases sampled every d0/8)."""
    from scipy.spatial import cKDTree

    ends = surface.vertices[topo.edge_v[topo.crease]]
    m = np.maximum(1, np.ceil(np.linalg.norm(ends[:, 1] - ends[:, 0], axis=1) / (d0 / 8))).astype(np.int64)
    seg = np.repeat(np.arange(len(ends)), m + 1)
    t = (np.arange(len(seg)) - np.repeat(np.cumsum(m + 1) - m - 1, m + 1)) / np.repeat(m, m + 1)
    pts = ends[seg, 0] * (1 - t)[:, None] + ends[seg, 1] * t[:, None]
    return cKDTree(pts).query(p)[0]


def _pairs_csr(pairs, n):
    i = np.concatenate([pairs[:, 0], pairs[:, 1]]).astype(np.int64)
    j = np.concatenate([pairs[:, 1], pairs[:, 0]]).astype(np.int64)
    start, nbr = K.csr(i, j, n)
    return start, nbr


def _patches(surface, topo, C, d0, o, i0, dims, x, kind, mem):
    """Samples to particles, holes filled, patches formed; particles without a patch dropped.

    Returns (x, kind, memberships, (patch particle, region, area, normal))."""
    from scipy.spatial import cKDTree

    sx, sbary, sarea, stri = K.surface_samples(C, surface.triangle_areas, topo.ok, SAMPLE * d0)
    sregion = topo.region[stri]
    g = o + d0 * (i0 - 0.5)
    R = len(topo.region_group)
    for _ in range(3):
        item, dist, qregion = _assign(x, mem, topo, sx, sregion, g, d0, dims)
        hole = np.flatnonzero(dist > HOLE * d0)
        if not len(hole):
            break
        hole = hole[np.lexsort((hole, -dist[hole]))]
        pairs = cKDTree(sx[hole]).query_pairs(HOLE * d0, output_type="ndarray")
        pairs = pairs[sregion[hole[pairs[:, 0]]] == sregion[hole[pairs[:, 1]]]]
        # greedy in the order of hole (farthest first): positions in hole are the priorities
        add = hole[K.greedy_keep(np.arange(len(hole)), *_pairs_csr(pairs, len(hole)))]
        mem = (
            np.concatenate([mem[0], len(x) + np.arange(len(add))]),
            np.concatenate([mem[1], stri[add]]),
            np.vstack([mem[2], sbary[add]]),
        )
        x = np.vstack([x, sx[add]])
        kind = np.concatenate([kind, np.full(len(add), 3, np.int64)])
    mparticle, mtri, mbary = mem
    particle = mparticle[item]
    key = particle * R + sregion
    keys, inverse = np.unique(key, return_inverse=True)
    area = np.bincount(inverse, sarea, len(keys))
    p_particle, p_region = keys // R, keys % R
    # the normal of a patch: its region's at the particle (a membership row), else its samples' mean
    mkey = mparticle * R + topo.region[mtri]
    morder = np.argsort(mkey, kind="stable")
    at = np.searchsorted(mkey[morder], keys)
    found = (at < len(mkey)) & (mkey[morder][np.minimum(at, len(mkey) - 1)] == keys)
    row = morder[np.minimum(at, len(mkey) - 1)]
    normal = _interpolate(topo, mtri[row], mbary[row])
    if not found.all():
        fn = surface.face_normals[stri] * sarea[:, None]
        mean = np.column_stack([np.bincount(inverse, fn[:, d], len(keys)) for d in range(3)])
        normal[~found] = mean[~found] / np.linalg.norm(mean[~found], axis=1)[:, None]
    # drop particles with no samples, renumber
    used = np.zeros(len(x), dtype=bool)
    used[p_particle] = True
    new = np.cumsum(used) - 1
    m = used[mparticle]
    mem = (new[mparticle[m]], mtri[m], mbary[m])
    return x[used], kind[used], mem, (new[p_particle], p_region, area, normal)


def _assign(x, mem, topo, sx, sregion, g, d0, dims):
    """Each sample's nearest membership row of its region (any region where the region has none)."""
    mparticle, mtri, _ = mem
    mregion = topo.region[mtri]
    start, perm = K.csr(
        _cells(x[mparticle], g, d0, dims), np.arange(len(mparticle), dtype=np.int64), int(np.prod(dims))
    )
    mx = np.ascontiguousarray(x[mparticle[perm]])  # in cell order, for locality
    has = np.zeros(len(topo.region_group), dtype=bool)
    has[mregion] = True
    qregion = np.where(has[sregion], sregion, -1).astype(np.int64)
    item, dist = K.nearest_items(sx, qregion, mx, mregion[perm], start, np.arange(len(perm)), g, d0, dims)
    return perm[item], dist, qregion


def _cells(p, g, d0, dims):
    ijk = np.clip(np.floor((p - g) / d0).astype(np.int64), 0, dims - 1)
    return (ijk[:, 2] * dims[1] + ijk[:, 1]) * dims[0] + ijk[:, 0]


def _interpolate(topo, tri, bary):
    n = np.einsum("ij,ijk->ik", bary, topo.corner_normal[tri])
    return n / np.linalg.norm(n, axis=1)[:, None]


def _particle_normals(topo, kind, mem, p_particle, p_area, p_normal, nb):
    """Shell and hole particles: the interpolated normal at their point; corners and creases: their
    patches' normals weighted by area."""
    mparticle, mtri, mbary = mem
    out = np.zeros((nb, 3))
    first = np.unique(mparticle, return_index=True)[1]
    out[mparticle[first]] = _interpolate(topo, mtri[first], mbary[first])
    weighted = np.column_stack([np.bincount(p_particle, p_area * p_normal[:, d], nb) for d in range(3)])
    feature = kind <= 1
    norm = np.linalg.norm(weighted[feature], axis=1)
    out[feature] = np.where(norm[:, None] > 0, weighted[feature] / np.maximum(norm, 1e-300)[:, None], out[feature])
    return out


def _volumes(V, F, ok, x, n_int, interior_cells, band, o, i0, d0, dims):
    """Voronoi volumes: d0^3 for the particles of cells outside the band, fine points inside it."""
    ncell = int(np.prod(dims))
    dense = np.full(ncell, -1, dtype=np.int64)
    dense[interior_cells] = np.arange(n_int)
    g = o + d0 * (i0 - 0.5)
    start, items = K.csr(_cells(x[n_int:], g, d0, dims), np.arange(n_int, len(x), dtype=np.int64), ncell)
    s = d0 / FINE
    y0, z0 = o[1] + d0 * (i0[1] - 0.5 + 0.5 / FINE), o[2] + d0 * (i0[2] - 0.5 + 0.5 / FINE)
    fstart, fxs, odd = K.row_crossings(V, F, ok, y0, z0, s, dims[1] * FINE, dims[2] * FINE, RAY[0] * d0, RAY[1] * d0)
    if odd:
        raise CaseError("geometry", f"the surface is not closed: {odd} fine rows cross it an odd number of times")
    cells = np.flatnonzero(band)
    owner = K.volume_owners(cells, dims, o, i0, d0, FINE, fstart, fxs, np.ascontiguousarray(x), dense, start, items)
    volume = np.bincount(owner[owner >= 0], minlength=len(x)) * s**3
    whole = dense[interior_cells[~band[interior_cells]]]
    volume[whole] += d0**3
    return volume
