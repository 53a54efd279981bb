"""Particle layouts: box lattices, the cylinder's concentric rings, and lattices clipped by a closed
surface, with boundary tags and normals.

Particles are fixed (paper section 3.1): a uniform lattice of spacing d0 with particles ON the boundary
faces. The cylinder of the paper's section 4.2 (example 2) uses a non-uniform layout of concentric rings;
``layout = "lattice"`` gives a box lattice clipped to the cylinder plus a ring of particles on its side.
A surface or constructive domain (docs/geometry.md) gives the lattice inside its surface, no closer than
``clearance * d0`` to it, and boundary particles on the surface, each with its patches (normal, area,
face) and every particle with its quadrature volume (:mod:`cpsph.discretise.fill`).
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from ..errors import CaseError
from ..problem.case import Case
from ..problem.domain import register_layout

_TOL = 1e-9  # relative tolerance (in spacings) for "on a face"


@dataclass(frozen=True)
class Particles:
    """Positions ``x`` (N, 3), spacing ``d0``, and for each face a boolean mask of the particles on it."""

    x: np.ndarray
    d0: float
    faces: dict  # face name -> (N,) bool
    n: int  # box: particles along the longest edge; cylinder: across the diameter
    lattice_shape: tuple | None = None  # (nx, ny, nz) for an unperturbed box lattice, x fastest
    axis: tuple = (0.0, 0.0)  # cylinder: (x, y) of its axis
    patch_data: tuple | None = None  # surface: (particle, normal, area, face index) per boundary patch
    volumes: np.ndarray | None = None  # surface: the quadrature volume of each particle
    cache: dict = field(default_factory=dict, compare=False, repr=False)  # derived data (patches.patches_of)

    @property
    def N(self) -> int:
        return len(self.x)

    def outward_normal(self, face: str) -> np.ndarray:
        """Unit outward normals (N, 3) of ``face`` at every particle (meaningful where the mask is set)."""
        n = np.zeros_like(self.x)
        axis = {"x": 0, "y": 1, "z": 2}
        if self.patch_data is not None:  # a surface: the mean normal of the particle's patches on the face
            particle, normal, _, index = self.patch_data
            on = index == list(self.faces).index(face)
            np.add.at(n, particle[on], normal[on])
            norm = np.linalg.norm(n, axis=1)
            return n / np.where(norm > 0, norm, 1.0)[:, None]
        if face in ("side",):
            r = self.x[:, :2] - np.asarray(self.axis)
            norm = np.linalg.norm(r, axis=1)
            n[:, :2] = r / np.where(norm > 0, norm, 1.0)[:, None]
        elif face in ("bottom", "top"):
            n[:, 2] = -1.0 if face == "bottom" else 1.0
        else:
            n[:, axis[face[0]]] = -1.0 if face.endswith("min") else 1.0
        return n


def make_particles(case: Case) -> Particles:
    """The particles of ``case``: its domain's layout (:meth:`cpsph.problem.domain.Domain.particles`)."""
    return case.domain.particles(case)


def surface_spacing(case: Case) -> float:
    """d0 of a surface or constructive domain: ``spacing``, or ``n`` particles along its bounding box's
    longest edge."""
    return case.d0


def surface_layout(case: Case) -> Particles:
    """The lattice of spacing d0 (from the bounding box's lower corner) inside the domain's surface, no
    closer than ``clearance * d0`` to it, then the boundary particles on the surface (:func:`fill.fill`).
    Faces are the surface's named groups; jitter moves interior particles only (at most clearance / 2)."""
    from ..problem.domain import surface_of
    from .fill import fill

    d = case.domain
    d0 = surface_spacing(case)
    if case.jitter > 0.5 * d.clearance:
        raise CaseError(
            "particles.jitter",
            f"at most half domain.clearance ({0.5 * d.clearance:g}) on a surface domain, got {case.jitter:g}",
        )
    made = fill(surface_of(d), d0, clearance=d.clearance)
    x = made.x
    faces = {}
    for g, name in enumerate(d.names):
        mask = np.zeros(len(x), dtype=bool)
        mask[made.patch_particle[made.patch_group == g]] = True
        faces[name] = mask
    if case.jitter > 0:
        rng = np.random.default_rng(case.seed)
        dx = rng.uniform(-1.0, 1.0, x.shape) * case.jitter * d0
        dx[made.n_interior :] = 0.0
        x = x + dx
    n = int(round(float(np.max(np.array(d.upper) - np.array(d.lower))) / d0)) + 1
    patch = (
        made.patch_particle.astype(np.int64),
        made.patch_normal,
        made.patch_area,
        made.patch_group.astype(np.int64),
    )
    return Particles(x, d0, faces, n, patch_data=patch, volumes=made.volume)


def box_axes(case: Case) -> tuple[list, float]:
    """The lattice coordinates along each axis and the spacing d0 (from ``n`` along the longest edge or
    ``spacing``).

    Every edge must be a whole number of spacings. The faces of material boxes (``[material.<name>] box``)
    inside the domain are lattice planes too, so that interfaces lie on them: each stretch between two such
    planes takes the whole number of intervals nearest to its length over d0 (at least one), so the
    spacing there may differ from d0 (docs/materials.md)."""
    lower, upper = np.array(case.domain.lower), np.array(case.domain.upper)
    lengths = upper - lower
    d0 = case.d0
    axes = []
    for a, (axis, length) in enumerate(zip("xyz", lengths)):
        m = length / d0
        if abs(m - round(m)) > 1e-6 * max(1.0, m) or round(m) < 1:
            field = "particles.n" if case.spacing is None else "particles.spacing"
            raise CaseError(
                field,
                f"edge {axis} (length {length:g}) is not a whole number of spacings {d0:g} ({m:.4g} spacings); "
                "choose n or spacing so that every edge of the box is a multiple of the spacing",
            )
        breaks = {float(lower[a]), float(upper[a])}
        for region in getattr(case, "materials", ()):
            if region.box is not None:
                for v in (region.box[0][a], region.box[1][a]):
                    if lower[a] + 1e-9 * length < v < upper[a] - 1e-9 * length:
                        breaks.add(float(v))
        breaks = sorted(breaks)
        pieces = []
        for lo, hi in zip(breaks[:-1], breaks[1:]):
            if hi - lo <= 1e-9 * length:
                continue
            count = max(1, int(round((hi - lo) / d0)))
            pieces.append(np.linspace(lo, hi, count + 1)[:-1])
        coords = np.concatenate([*pieces, [upper[a]]])
        even = np.linspace(lower[a], upper[a], len(coords))
        if np.allclose(coords, even, rtol=0, atol=1e-9 * d0):  # the uniform lattice where the planes fall on it
            coords = even
        axes.append(coords)
    if min(len(c) for c in axes) < 2:
        raise CaseError("particles.n", "every edge needs at least 2 particles")
    return axes, float(d0)


def uniform(axes) -> bool:
    """Whether lattice coordinates are evenly spaced on every axis."""
    return all(np.allclose(np.diff(c), (c[-1] - c[0]) / (len(c) - 1), rtol=1e-9, atol=0) for c in axes)


def layout_size(case: Case) -> tuple[float, float, tuple | None]:
    """(particle count, spacing, lattice shape or None) of ``case``'s layout, without generating it
    (:meth:`cpsph.problem.domain.Domain.count`: the count of the layout its domain names).

    Exact for boxes; for a surface the volume over d0^3 plus the area over d0^2; for the cylinder the count of a disc of radius R + d0/2 times the layers (within a few
    percent). The shape is that of an unperturbed box lattice (what the stencil path needs), else None.
    """
    return case.domain.count(case)


def _box_count(case: Case) -> tuple[float, float, tuple | None]:
    """The box lattice's count, ``nx ny nz`` (:func:`box_axes`), and its shape where it is uniform and unjittered."""
    axes, d0 = box_axes(case)
    counts = tuple(len(a) for a in axes)
    return float(np.prod(counts)), d0, (counts if case.jitter == 0 and uniform(axes) else None)


def _surface_count(case: Case) -> tuple[float, float, None]:
    """A surface layout's count, ``V / d0^3 + A / d0^2``: the volume's lattice points and the surface's."""
    surface, d0 = case.domain.surface(), surface_spacing(case)
    return surface.volume / d0**3 + surface.area / d0**2, d0, None


def _cylinder_count(case: Case) -> tuple[float, float, None]:
    """The cylinder's count, ``(pi (R / d0 + 1/2)^2 + 1) layers``: a disc of radius R + d0/2 per layer."""
    d = case.domain
    R, (z0, z1) = d.radius, d.z
    d0 = case.d0
    layers = max(2, round((z1 - z0) / d0) + 1)
    return (np.pi * (R / d0 + 0.5) ** 2 + 1) * layers, d0, None


def box_lattice(case: Case) -> Particles:
    """The lattice on the box, x fastest (:func:`box_axes`: uniform, spacing from ``n`` along the longest
    edge or ``spacing``, with the faces of material boxes as lattice planes)."""
    lower, upper = np.array(case.domain.lower), np.array(case.domain.upper)
    axes, d0 = box_axes(case)
    counts = [len(a) for a in axes]
    Z, Y, X = np.meshgrid(axes[2], axes[1], axes[0], indexing="ij")
    x = np.column_stack([X.ravel(), Y.ravel(), Z.ravel()])
    tol = _TOL * d0
    faces = {}
    for a, name in enumerate("xyz"):
        faces[f"{name}min"] = np.abs(x[:, a] - lower[a]) < tol
        faces[f"{name}max"] = np.abs(x[:, a] - upper[a]) < tol
    n = max(counts)
    shape = tuple(counts) if uniform(axes) else None
    if case.jitter > 0:
        x = _jitter(x, faces, d0, case, fixed_axes={f: "xyz".index(f[0]) for f in faces})
        shape = None
    return Particles(x, d0, faces, n, shape)


def cylinder(case: Case) -> Particles:
    """Cylinder particles: concentric rings (the paper's layout) or a clipped lattice plus a side ring.

    Rings: spacing d0 = 2R/(n-1); ring radii k*d0 (n odd, with a particle on the axis) or (k+1/2)*d0 (n even),
    the outermost on r = R; ring of radius r holds round(2 pi r/d0) particles, alternate rings rotated by half
    their angular step; layers in z at the spacing closest to d0 that divides the height.
    """
    d = case.domain
    R, (z0, z1) = d.radius, d.z
    d0 = case.d0
    n = case.n if case.spacing is None else int(round(2 * R / d0)) + 1
    nz = max(2, int(round((z1 - z0) / d0)) + 1)
    zs = np.linspace(z0, z1, nz)
    if d.layout == "rings":
        m = (n - 1) / 2
        radii = [R - k * d0 for k in range(int(np.floor(m)) + 1)]
        pts = []
        for k, r in enumerate(radii):
            if r < 0.25 * d0:
                pts.append((0.0, 0.0))
                continue
            count = max(3, int(round(2 * np.pi * r / d0)))
            phase = 0.5 * (k % 2) * 2 * np.pi / count
            th = phase + 2 * np.pi * np.arange(count) / count
            pts.extend(zip(r * np.cos(th), r * np.sin(th)))
        xy = np.array(pts)
    else:
        g = np.arange(-np.floor(R / d0), np.floor(R / d0) + 1) * d0
        X, Y = np.meshgrid(g, g, indexing="xy")
        xy = np.column_stack([X.ravel(), Y.ravel()])
        xy = xy[np.hypot(xy[:, 0], xy[:, 1]) < R - 0.5 * d0]
        count = int(round(2 * np.pi * R / d0))
        th = 2 * np.pi * np.arange(count) / count
        xy = np.vstack([xy, np.column_stack([R * np.cos(th), R * np.sin(th)])])
    xy = xy + np.array(d.centre)
    x = np.column_stack([np.tile(xy, (nz, 1)), np.repeat(zs, len(xy))])
    tol = _TOL * d0
    r = np.hypot(x[:, 0] - d.centre[0], x[:, 1] - d.centre[1])
    faces = {"side": np.abs(r - R) < 1e-6 * d0, "bottom": np.abs(x[:, 2] - z0) < tol, "top": np.abs(x[:, 2] - z1) < tol}
    if case.jitter > 0:
        x = _jitter(x, faces, d0, case, fixed_axes={"bottom": 2, "top": 2, "side": None})
    return Particles(x, d0, faces, n, axis=tuple(d.centre))


def _jitter(x, faces, d0, case, fixed_axes):
    """Displace particles by up to ``jitter * d0`` per coordinate, keeping boundary particles on their faces."""
    rng = np.random.default_rng(case.seed)
    dx = rng.uniform(-1.0, 1.0, x.shape) * case.jitter * d0
    for face, mask in faces.items():
        axis = fixed_axes[face]
        if axis is None:  # a curved face: keep its particles where they are
            dx[mask] = 0.0
        else:
            dx[mask, axis] = 0.0
    return x + dx


register_layout("box", box_lattice, _box_count)
register_layout("cylinder", cylinder, _cylinder_count)
register_layout("surface", surface_layout, _surface_count)
