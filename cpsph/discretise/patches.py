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

    @property
    def P(self) -> int:
        return len(self.particle)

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
        sel = np.isin(face, [faces.index(f) for f in b.faces]) if b.faces else np.ones(len(particle), bool)
        if b.where is not None:
            values = dict(x=x[:, 0], y=x[:, 1], z=x[:, 2], nx=normal[:, 0], ny=normal[:, 1], nz=normal[:, 2])
            sel &= b.where.test(values)
        twice = sel & (region >= 0)
        if twice.any():
            p = int(np.argmax(twice))
            raise CaseError(
                f"boundary.{name}",
                f"claims {int(twice.sum())} patches that boundary.{names[region[p]]} also claims, the first at "
                f"{_at(x[p])} on face {faces[face[p]]}; narrow one of them with where",
            )
        if not sel.any():
            raise CaseError(f"boundary.{name}", "selects no boundary particle; check its faces and where")
        region[sel] = r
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
    return Patches(particle, face, normal, area, region, names, types, faces)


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
