"""Look before running: a case's particle set with what each particle stands for, before any operator is
built (``cpsph particles CASE --out DIR``, ``cpsph.preview(case)``; docs/geometry.md).

The record holds, per particle, its position, whether it is on the boundary, its outward normal, the
area of its patches, its quadrature volume, its boundary region and face (its largest patch's; -1
inside) and its material; per patch (a particle on a sharp edge has one per side) the same for the
patch. Its ``summary()`` gives the counts, the sums (the domain's volume and each face's and region's
area) and the spacing statistics a user checks first: the least distance between two particles and the
largest gap between a surface point and the nearest boundary particle are what make or break the fits.
"""

from __future__ import annotations

import time
from dataclasses import dataclass, field

import numpy as np

from ..discretise.interfaces import material_ids
from ..discretise.particles import make_particles
from ..discretise.patches import patches_of, quadrature_volumes
from ..problem.case import Case
from ..problem.materials import all_materials


@dataclass
class Preview:
    """A case's particles and patches as arrays (see the module's docstring)."""

    case: Case
    x: np.ndarray
    boundary: np.ndarray  # (N,) bool
    normal: np.ndarray  # (N, 3): the area-weighted mean of the particle's patch normals (0 inside)
    area: np.ndarray  # (N,) the sum of its patches' areas
    volume: np.ndarray  # (N,) quadrature volume
    region: np.ndarray  # (N,) index into region_names (-1 inside)
    face: np.ndarray  # (N,) index into face_names (-1 inside)
    material: np.ndarray  # (N,) index into material_names
    patches: dict  # particle, normal, area, region, face: one entry per patch
    region_names: tuple
    face_names: tuple
    material_names: tuple
    d0: float
    seconds: float
    extra: dict = field(default_factory=dict)

    @property
    def N(self) -> int:
        return len(self.x)

    def summary(self) -> dict:
        """Counts, sums and spacing statistics (plain data, the ``particles.json`` of ``cpsph particles``)."""
        from scipy.spatial import cKDTree

        pt = self.patches
        dist, _ = cKDTree(self.x).query(self.x, k=2)
        nearest = dist[:, 1]
        out = {
            "case": self.case.name,
            "shape": self.case.domain.shape,
            "particles": int(self.N),
            "interior": int(np.count_nonzero(~self.boundary)),
            "boundary": int(np.count_nonzero(self.boundary)),
            "patches": int(len(pt["particle"])),
            "spacing": float(self.d0),
            "volume": float(self.volume.sum()),
            "area": float(pt["area"].sum()),
            "nearest_min": float(nearest.min() / self.d0),  # in spacings
            "nearest_median": float(np.median(nearest) / self.d0),
            "faces": {n: float(pt["area"][pt["face"] == f].sum()) for f, n in enumerate(self.face_names)},
            "regions": {n: float(pt["area"][pt["region"] == r].sum()) for r, n in enumerate(self.region_names)},
            "materials": {n: float(self.volume[self.material == m].sum()) for m, n in enumerate(self.material_names)},
            "seconds": float(self.seconds),
            "region_names": list(self.region_names),
            "face_names": list(self.face_names),
            "material_names": list(self.material_names),
        }
        surface = self.case.domain.surface()  # the closed surface the particles came from, if any
        if surface is not None:
            out["surface_volume"] = surface.volume
            out["surface_area"] = surface.area
            out["triangles"] = int(len(surface.triangles))
        return out


def preview(case: Case) -> Preview:
    """The particle set of ``case`` with its patches, regions and materials (nothing else is built)."""
    start = time.perf_counter()
    particles = make_particles(case)
    seconds = time.perf_counter() - start
    pt = patches_of(case, particles)
    N = particles.N
    boundary = np.zeros(N, dtype=bool)
    boundary[pt.particle] = True
    normal = np.zeros((N, 3))
    np.add.at(normal, pt.particle, pt.normal * pt.area[:, None])
    norm = np.linalg.norm(normal, axis=1)
    normal /= np.where(norm > 0, norm, 1.0)[:, None]
    area = np.bincount(pt.particle, weights=pt.area, minlength=N)
    # each particle's face: that of its largest patch (a split patch counts whole: its pieces' total)
    face = np.full(N, -1, dtype=np.int64)
    whole = np.bincount(pt.pieces, pt.area)[pt.pieces] if pt.split else pt.area
    order = np.lexsort((-whole, pt.particle))
    first = np.ones(len(order), dtype=bool)
    first[1:] = pt.particle[order[1:]] != pt.particle[order[:-1]]
    face[pt.particle[order[first]]] = pt.face[order[first]]
    mats = all_materials(case)
    return Preview(
        case=case,
        x=particles.x,
        boundary=boundary,
        normal=normal,
        area=area,
        volume=np.asarray(quadrature_volumes(case, particles), dtype=float),
        region=pt.particle_region(N),
        face=face,
        material=np.asarray(material_ids(case, particles), dtype=np.int64),
        patches={"particle": pt.particle, "normal": pt.normal, "area": pt.area, "region": pt.region, "face": pt.face},
        region_names=tuple(pt.names),
        face_names=tuple(pt.faces),
        material_names=tuple(m.name for m in mats),
        d0=float(particles.d0),
        seconds=seconds,
    )
