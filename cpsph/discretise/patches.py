"""Boundary patches: the piece of surface each boundary particle stands for, and the region it belongs to.

A boundary particle on one face stands for one patch of it; on an edge or corner, where two or three faces
meet, it stands for one patch on each of them. A patch has the face's outward normal at the particle and
an area, the particle's weight in the trapezoidal rule over the face:

- box faces: the product over the face's two tangent axes of the trapezoidal weight (``d0``, halved on
  the face's rim; half the two neighbouring spacings where material planes make the lattice uneven), so
  a particle on an edge of a uniform lattice stands for ``d0^2/2`` on each of its two faces and one on a
  corner ``d0^2/4`` on each of its three; the areas of a face sum to its area exactly;
- the cylinder's side: ``2 pi R / m`` around (``m`` particles on the rim circle) times the axial spacing,
  halved at the caps;
- the caps: the rings layout gives each ring the annulus between the midpoints to its neighbours, shared
  equally by its particles (the outermost ring ``[R - d0/2, R]``); the clipped lattice gives its interior
  points ``d0^2`` each and shares the rest of the disc among the rim particles. Both sum to ``pi R^2``.
- a surface (docs/geometry.md): the patches the layout brings (:mod:`cpsph.discretise.fill`), a
  particle on a sharp edge or corner having one per side, their areas summing to the surface's.

Regions own patches, not particles (docs/boundaries.md): a region selects the patches of its faces where
its condition (in x, y, z and the patch's normal nx, ny, nz) holds, and every patch must be selected by
exactly one region (``default`` takes what no other region takes). A particle with a patch in a Dirichlet
region is a Dirichlet particle (its value is prescribed; on its other patches the flux is reported, not
imposed). A particle's own region (what the export shows) is that of its first Dirichlet patch, or else of
its largest patch.

A region's edge through a patch splits it (box lattices; the cylinder and surface layouts keep one patch per
particle and face, their regions taken at the particle). Each region's selection (its faces and ``where``,
with x, y, z at the points and nx, ny, nz the patch's normal) is tested at the centres of an ``S x S`` grid
(``SPLIT = 4``) of equal sub-rectangles of the patch's rectangle (along each tangent axis, from the
midpoint to the previous lattice plane to the midpoint to the next, or the face's rim: the trapezoidal
weight). Where all the sub-points fall to one region the patch is kept as it is, its region that at the
particle (so a case with no edge inside a patch has the patches it had before, bit for bit); where they
differ the patch is replaced by one patch per region (same particle, face and normal, ``parent`` the
unsplit patch's number) with the sub-rectangles' total area. An edge on a sub-grid line is exact, so an
edge through the particle (a lattice plane) halves its patch; any other edge is placed to within one
sub-rectangle, ``1 / S`` of the patch's width (a straight edge along a lattice axis to half that), where
the particle's position alone gave the whole patch to one side. Two regions that claim one sub-point, or a sub-point of a split patch that no region
takes (no ``default``), are refused as for patches. A particle with a Dirichlet piece is a Dirichlet
particle (as at edges). The operators that need one condition per particle and face (the projections,
the normal-gradient closures) take the pieces' area-weighted combination (:meth:`Patches.face_share`);
areas and flows add up per piece.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from ..errors import CaseError
from ..problem.case import Case
from .particles import Particles, box_axes


@dataclass(frozen=True)
class Patches:
    """The boundary patches of a particle set, face by face (arrays of length P)."""

    particle: np.ndarray  # (P,) int64 the particle of each patch
    face: np.ndarray  # (P,) int64 index into ``faces``
    normal: np.ndarray  # (P, 3) outward unit normal
    area: np.ndarray  # (P,) the area it stands for
    region: np.ndarray  # (P,) int64 index into ``names``
    names: tuple  # region names, in the case's order
    types: tuple  # region types, aligned with names
    faces: tuple  # the domain's face names
    parent: np.ndarray | None = None  # (P,) int64 the unsplit patch of each (non-decreasing; None: arange(P))

    @property
    def P(self) -> int:
        return len(self.particle)

    @property
    def pieces(self) -> np.ndarray:
        """(P,) int64: the unsplit patch each patch is a piece of (itself where no region's edge split it)."""
        return np.arange(self.P, dtype=np.int64) if self.parent is None else self.parent

    @property
    def split(self) -> bool:
        """Whether a region's edge split some patch (then a particle has several patches on one face)."""
        return self.parent is not None and len(self.parent) > 0 and bool(np.any(self.parent[1:] == self.parent[:-1]))

    def face_share(self) -> np.ndarray:
        """(P,) each patch's share of the area of its unsplit patch: 1.0 exactly where unsplit. The weight of
        the area-weighted combination of the pieces' conditions where a closure takes one per particle and face."""
        if not self.split:
            return np.ones(self.P)
        total = np.bincount(self.parent, self.area)
        return self.area / total[self.parent]

    def first_piece(self) -> np.ndarray:
        """(P,) bool: the first piece of each unsplit patch (all True where nothing was split): one normal per
        particle and face, for the projections and the mirror planes."""
        out = np.ones(self.P, dtype=bool)
        if self.split:
            out[1:] = self.parent[1:] != self.parent[:-1]
        return out

    def dirichlet_particles(self, N: int) -> np.ndarray:
        """(N,) bool: the particles with a patch in a Dirichlet region."""
        out = np.zeros(N, dtype=bool)
        out[self.particle[self.is_type("dirichlet")]] = True
        return out

    def is_type(self, *types) -> np.ndarray:
        """(P,) bool: the patches whose region has one of ``types``."""
        region_ok = np.array([t in types for t in self.types], dtype=bool)
        return region_ok[self.region]

    def particle_region(self, N: int) -> np.ndarray:
        """(N,) int64: each particle's own region (-1 off the boundary): its first Dirichlet patch's, else its
        largest patch's (the first face on a tie)."""
        out = np.full(N, -1, dtype=np.int64)
        score = np.where(self.is_type("dirichlet"), np.inf, self.area)
        # the best patch of each particle: by score, then the first (patches are in face order)
        order = np.lexsort((np.arange(self.P), -score, self.particle))
        first = np.ones(len(order), dtype=bool)
        first[1:] = self.particle[order[1:]] != self.particle[order[:-1]]
        best = order[first]
        out[self.particle[best]] = self.region[best]
        return out


def face_areas(case: Case, particles: Particles) -> dict:
    """Per face, the area of each of its particles (aligned with ``np.flatnonzero(particles.faces[face])``):
    those of the layout the domain names (:attr:`cpsph.problem.domain.Domain.generator`; a surface layout
    brings its patches instead)."""
    return _FACE_AREAS[case.domain.generator](case, particles)


def _box_areas(case: Case, particles: Particles) -> dict:
    """The product of the trapezoidal weights along each face's two tangent axes."""
    out = {}
    for face in case.domain.faces:
        idx = np.flatnonzero(particles.faces[face])
        axis = "xyz".index(face[0])
        area = np.ones(len(idx))
        for t in range(3):
            if t != axis:
                area *= _trapezoid_weights(case, t, particles.x[idx, t])
        out[face] = area
    return out


def box_widths(case: Case, particles: Particles) -> np.ndarray:
    """(N, 3) each box-lattice particle's trapezoidal width along each axis: the edges of its dual cell, whose
    product is its quadrature volume (:mod:`cpsph.discretise.cell_fluxes`)."""
    return np.column_stack([_trapezoid_weights(case, t, particles.x[:, t]) for t in range(3)])


def _trapezoid_weights(case: Case, axis: int, values) -> np.ndarray:
    """The trapezoidal weight along ``axis`` of the box lattice's plane nearest to each coordinate (half
    the distance between its two neighbouring planes; half the one spacing at the box's faces): exact on
    the lattices of :func:`cpsph.discretise.particles.box_axes`, uniform or not."""
    coords = box_axes(case)[0][axis]
    gaps = np.diff(coords)
    weights = 0.5 * (np.concatenate([[0.0], gaps]) + np.concatenate([gaps, [0.0]]))
    nearest = np.searchsorted(0.5 * (coords[:-1] + coords[1:]), values)
    return weights[nearest]


def _cylinder_areas(case: Case, particles: Particles) -> dict:
    d = case.domain
    R, (z0, z1) = d.radius, d.z
    x = particles.x
    if case.jitter > 0:  # the areas of the unperturbed layout (jitter moves particles, same order)
        from .particles import make_particles

        x = make_particles(case.replace(jitter=0.0)).x
    zs = np.unique(np.round(x[:, 2], 12))
    layer0 = np.abs(x[:, 2] - zs[0]) < 1e-9 * particles.d0
    xy = x[layer0, :2] - np.asarray(d.centre)
    r = np.hypot(xy[:, 0], xy[:, 1])
    rim = np.abs(r - R) < 1e-6 * particles.d0
    m = int(rim.sum())
    disc = np.zeros(len(xy))
    if d.layout == "rings":
        radii = np.unique(np.round(r, 12))[::-1]  # outermost first
        edges = [R] + [0.5 * (a + b) for a, b in zip(radii[:-1], radii[1:])] + [0.0]
        for k, rk in enumerate(radii):
            on = np.abs(r - rk) < 1e-9 * max(R, 1.0)
            disc[on] = np.pi * (edges[k] ** 2 - edges[k + 1] ** 2) / on.sum()
    else:
        inner = ~rim
        disc[inner] = particles.d0**2
        disc[rim] = (np.pi * R**2 - inner.sum() * particles.d0**2) / m
    per_layer = len(xy)
    layer = np.arange(len(x)) // per_layer
    dz = (z1 - z0) / (len(zs) - 1)
    wz = np.where((layer == 0) | (layer == len(zs) - 1), 0.5 * dz, dz)
    cap_area = np.tile(disc, len(zs))
    side_area = np.tile(np.where(rim, 2 * np.pi * R / m, 0.0), len(zs)) * wz
    out = {}
    for face in d.faces:
        idx = np.flatnonzero(particles.faces[face])
        out[face] = side_area[idx] if face == "side" else cap_area[idx]
    return out


def make_patches(case: Case, particles: Particles) -> Patches:
    """The patches of ``particles`` with their regions; CaseError where a patch has no region or two, or a
    region takes no patch."""
    faces = case.domain.faces
    if particles.patch_data is not None:  # a surface layout brings its patches (cpsph.discretise.fill)
        p, n, a, g = particles.patch_data
        order = np.argsort(g, kind="stable")  # face order, as below
        parts = [(p[order], g[order], n[order], a[order])]
    else:
        areas = face_areas(case, particles)
        parts = []
        for f, face in enumerate(faces):
            idx = np.flatnonzero(particles.faces[face])
            parts.append((idx, np.full(len(idx), f), particles.outward_normal(face)[idx], areas[face]))
    particle = np.concatenate([p[0] for p in parts]).astype(np.int64)
    face = np.concatenate([p[1] for p in parts]).astype(np.int64)
    normal = np.concatenate([p[2] for p in parts]).reshape(-1, 3)
    area = np.concatenate([p[3] for p in parts])
    names = tuple(case.boundary)
    region = np.full(len(particle), -1, dtype=np.int64)
    x = particles.x[particle]
    for r, name in enumerate(names):
        b = case.boundary[name]
        if name == "default":
            continue
        sel = _selects(b, faces, face, x, normal)
        twice = sel & (region >= 0)
        if twice.any():
            p = int(np.argmax(twice))
            raise CaseError(
                f"boundary.{name}",
                f"claims {int(twice.sum())} patches that boundary.{names[region[p]]} also claims, the first at "
                f"{_at(x[p])} on face {faces[face[p]]}; narrow one of them with where",
            )
        region[sel] = r
    parent = None
    if particles.patch_data is None and case.domain.generator == "box":
        split = _split(case, names, faces, particle, face, normal, area, x, region)
        if split is not None:
            particle, face, normal, area, region, parent = split
            x = particles.x[particle]
    for r, name in enumerate(names):
        if name != "default" and not (region == r).any():
            raise CaseError(f"boundary.{name}", "selects no boundary particle; check its faces and where")
    left = region < 0
    if left.any():
        if "default" in names:
            region[left] = names.index("default")
        else:
            p = int(np.argmax(left))
            raise CaseError(
                "boundary",
                f"{int(left.sum())} boundary patches belong to no region, the first at {_at(x[p])} on face "
                f"{faces[face[p]]}; add [boundary.default] or widen a region's where",
            )
    if "default" in names and not (region == names.index("default")).any():
        raise CaseError("boundary.default", "selects no boundary particle: the other regions take every patch")
    types = tuple(case.boundary[n].type for n in names)
    return Patches(particle, face, normal, area, region, names, types, faces, parent)


SPLIT = 4  # sub-rectangles per tangent axis where a region's edge may cross a patch (module docstring)
SPLIT_CHUNK = 65_536  # patches whose sub-points are tested at once


def _selects(b, faces, face, x, normal) -> np.ndarray:
    """(n,) bool: the points ``x`` (on faces ``face``, with normals ``normal``) that region ``b`` selects."""
    sel = np.isin(face, [faces.index(f) for f in b.faces]) if b.faces else np.ones(len(face), bool)
    if b.where is not None:
        values = dict(x=x[:, 0], y=x[:, 1], z=x[:, 2], nx=normal[:, 0], ny=normal[:, 1], nz=normal[:, 2])
        sel &= b.where.test(values)
    return sel


def _split(case, names, faces, particle, face, normal, area, x, region):
    """The box lattice's patches with those that a region's edge crosses split, one piece per region
    (module docstring): ``(particle, face, normal, area, region, parent)``, or None where no patch is split
    (then the patches stay as they are). ``region``: each patch's region at its particle (-1: none)."""
    if not any(case.boundary[n].where is not None for n in names if n != "default"):
        return None  # faces alone select whole faces: no edge inside a face
    S = SPLIT
    axes = box_axes(case)[0]
    P = len(particle)
    sub = np.empty((P, S * S), dtype=np.int32)  # each sub-point's region (-1: none, -2: two)
    for lo in range(0, P, SPLIT_CHUNK):  # bounded memory: S^2 points per patch
        on = slice(lo, min(lo + SPLIT_CHUNK, P))
        pts = _sub_points(axes, faces, x[on], face[on])
        sub[on] = _sub_regions(case, names, faces, pts, face[on], normal[on])
    mixed = np.flatnonzero(np.any(sub != sub[:, :1], axis=1))
    if not len(mixed):
        return None
    bad = sub[mixed] < 0
    if bad.any():
        m, k = np.unravel_index(int(np.argmax(bad)), bad.shape)
        p = mixed[m]
        pts = _sub_points(axes, faces, x[p : p + 1], face[p : p + 1])[0]
        where = _at(pts[k])
        if sub[p, k] == -2:
            claimants = [n for n in names if n != "default" and _selects(case.boundary[n], faces, face[p : p + 1],
                                                                        pts[k : k + 1], normal[p : p + 1])[0]]  # fmt: skip
            raise CaseError(
                f"boundary.{claimants[-1]}",
                f"claims a part of the patch of the particle at {_at(x[p])} on face {faces[face[p]]} (at {where}) that "
                f"boundary.{claimants[0]} also claims; narrow one of them with where",
            )
        raise CaseError(
            "boundary",
            f"a part of the patch of the particle at {_at(x[p])} on face {faces[face[p]]} (at {where}) belongs to no "
            "region; add [boundary.default] or widen a region's where",
        )
    # each patch becomes its pieces, in place (face order kept), a split one's in region order
    R = len(names)
    counts = np.zeros((len(mixed), R), dtype=np.int64)
    for r in range(R):
        counts[:, r] = (sub[mixed] == r).sum(axis=1)
    pieces = np.ones(P, dtype=np.int64)
    pieces[mixed] = (counts > 0).sum(axis=1)
    parent = np.repeat(np.arange(P, dtype=np.int64), pieces)
    new_region = region[parent].copy()
    new_area = area[parent].copy()
    start = np.concatenate([[0], np.cumsum(pieces)[:-1]])
    for m, p in enumerate(mixed):
        regions = np.flatnonzero(counts[m])
        shares = area[p] * (counts[m, regions] / (S * S))
        shares[-1] = area[p] - shares[:-1].sum()  # the pieces sum to the patch's area
        new_region[start[p] : start[p] + len(regions)] = regions
        new_area[start[p] : start[p] + len(regions)] = shares
    return particle[parent], face[parent], normal[parent], new_area, new_region, parent


def _sub_points(axes, faces, x, face) -> np.ndarray:
    """(n, S^2, 3): the centres of the ``S x S`` equal sub-rectangles of each patch's rectangle (the
    trapezoidal cell along its face's two tangent axes, :func:`_cell`; the face's own coordinate the
    particle's), sub-point ``(a, b)`` of the tangent axes ``t1 < t2`` at index ``a S + b``."""
    S = SPLIT
    frac = (np.arange(S) + 0.5) / S
    pts = np.repeat(x[:, None, :], S * S, axis=1)
    normal_axis = np.array(["xyz".index(f[0]) for f in faces])[face]
    first_tangent = np.array([1, 0, 0])[normal_axis]
    for t in range(3):
        on = np.flatnonzero(normal_axis != t)  # the patches for which axis t is tangent
        if not len(on):
            continue
        lo, hi = _cell(axes[t], x[on, t])
        u = lo[:, None] + (hi - lo)[:, None] * frac[None, :]  # (n, S)
        grid = np.where((first_tangent[on] == t)[:, None, None], u[:, :, None], u[:, None, :])  # (n, S, S)
        pts[on, :, t] = grid.reshape(len(on), S * S)
    return pts


def _sub_regions(case, names, faces, pts, face, normal) -> np.ndarray:
    """(n, S^2) int32: the region of each sub-point ``pts`` (n, S^2, 3) of patches on ``face`` with
    ``normal``: -1 where none takes it (and there is no ``default``), -2 where two do."""
    m = pts.shape[1]
    sub_x = pts.reshape(-1, 3)
    sub_face = np.repeat(face, m)
    sub_normal = np.repeat(normal, m, axis=0)
    sub = np.full(len(sub_x), -1, dtype=np.int32)
    for r, name in enumerate(names):
        if name == "default":
            continue
        sel = _selects(case.boundary[name], faces, sub_face, sub_x, sub_normal)
        sub[sel & (sub != -1)] = -2  # claimed twice: refused where it splits a patch
        sub[sel & (sub == -1)] = r
    if "default" in names:
        sub[sub == -1] = names.index("default")
    return sub.reshape(len(face), m)


def _cell(coords, values):
    """(lo, hi): the extent along one axis of the trapezoidal cell of the lattice plane nearest to each of
    ``values`` (from the midpoint to the previous plane to that to the next; the face at the box's ends):
    ``hi - lo`` is the plane's trapezoidal weight (:func:`_trapezoid_weights`)."""
    mid = 0.5 * (coords[:-1] + coords[1:])
    nearest = np.searchsorted(mid, values)
    edges = np.concatenate([[coords[0]], mid, [coords[-1]]])
    return edges[nearest], edges[nearest + 1]


def _at(p) -> str:
    return f"({p[0]:g}, {p[1]:g}, {p[2]:g})"


def patches_of(case: Case, particles: Particles) -> Patches:
    """The patches of ``particles`` under ``case``'s regions, computed once per particle set and regions."""
    key = ("patches", tuple(case.boundary.items()), case.domain)
    cache = particles.cache
    if key not in cache:
        cache[key] = make_patches(case, particles)
    return cache[key]


def quadrature_volumes(case: Case, particles: Particles) -> np.ndarray:
    """The volume each particle stands for in the reports' integrals (stored heat, sources): the
    trapezoidal weights of the layout, summing to the domain's volume exactly (boxes: the product of the
    axes' weights, ``d0`` halved on the faces; the cylinder: the cap area of its column times its axial
    weight, halved at the caps; a surface layout: the volumes of :mod:`cpsph.discretise.fill`). The
    solver's own volumes (``particles.volume``) are the operator's."""
    if particles.volumes is not None:
        return particles.volumes
    return _QUADRATURE[case.domain.generator](case, particles)


def _box_quadrature(case: Case, particles: Particles) -> np.ndarray:
    """The product of the three axes' trapezoidal weights."""
    out = np.ones(particles.N)
    for t in range(3):
        out *= _trapezoid_weights(case, t, particles.x[:, t])
    return out


def _cylinder_quadrature(case: Case, particles: Particles) -> np.ndarray:
    """The cap area of each particle's column times its axial weight, halved at the caps."""
    d = case.domain
    key = ("quadrature", d, case.n, case.spacing, case.jitter, case.seed)
    if key not in particles.cache:
        areas = _cylinder_areas(case, particles)  # the caps' areas are the columns' cross-sections
        cap = np.zeros(particles.N)
        bottom = np.flatnonzero(particles.faces["bottom"])
        per_layer = len(bottom)
        cap[bottom] = areas["bottom"]
        column = np.tile(cap[bottom], particles.N // per_layer)
        zs = particles.N // per_layer
        dz = (d.z[1] - d.z[0]) / (zs - 1)
        layer = np.arange(particles.N) // per_layer
        particles.cache[key] = column * np.where((layer == 0) | (layer == zs - 1), 0.5 * dz, dz)
    return particles.cache[key]


_FACE_AREAS = {"box": _box_areas, "cylinder": _cylinder_areas}  # per layout (cpsph.discretise.particles)
_QUADRATURE = {"box": _box_quadrature, "cylinder": _cylinder_quadrature}


def closures(case: Case, particles: Particles, from_case: bool = False):
    """(per face "dirichlet" | "closed" | "mixed", the Dirichlet particles): what the operators' boundary
    closures need. A face is "dirichlet" when all its patches are, "closed" (zero-flux or flux) when none
    is. ``from_case``: decide from the case's regions alone (for the stencil path's small lattice, where
    positions are not the case's), a face that regions split being "mixed"."""
    if from_case:
        kinds = {}
        dirichlet = np.zeros(particles.N, dtype=bool)
        for face, types in case.face_types().items():
            kinds[face] = "dirichlet" if types == {"dirichlet"} else ("mixed" if "dirichlet" in types else "closed")
            if kinds[face] == "dirichlet":
                dirichlet |= particles.faces[face]
        return kinds, dirichlet
    pt = patches_of(case, particles)
    is_dir = pt.is_type("dirichlet")
    kinds = {}
    for f, face in enumerate(pt.faces):
        on = pt.face == f
        kinds[face] = "dirichlet" if is_dir[on].all() else ("closed" if not is_dir[on].any() else "mixed")
    return kinds, pt.dirichlet_particles(particles.N)
