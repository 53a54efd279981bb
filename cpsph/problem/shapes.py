"""Constructive shapes: a domain built from boxes, cylinders, spheres, extrusions and tori by booleans.

A case's ``[domain.parts.<name>]`` tables, in file order, each ``add`` (union, the default), ``subtract``
(difference) or ``intersect`` one primitive with what the parts before it built; the first must add.
:func:`parse_parts` checks the tables into hashable :class:`Part` records, :func:`build` makes the closed,
outward-wound :class:`~cpsph.problem.surface.Surface` with manifold3d (imported only there), each triangle in
the group of the part it came from (a subtracted part's triangles are its own face: ``hole``'s wall).

Curved primitives are polygonal with ``segments`` edges around a full circle; their volumes, with
``n = segments`` and ``theta = 2 pi / n``:

- cylinder: a prism on the inscribed regular n-gon, ``V = h (n / 2) r^2 sin(theta)``, exactly;
- torus: the circle of n edges revolved in n steps, ``V = n sin(theta) R (n / 2) r^2 sin(theta)``, exactly
  (Pappus for a discrete revolve: each wedge holds ``sin(theta) A x_c``, A the section's area, x_c = R);
- sphere: manifold's geodesic sphere (a refined octahedron, n rounded up to a multiple of 4) inscribed in the
  exact one, ``V = (4/3) pi r^3 (1 - e)`` with ``0 < e <= 0.59 theta^2`` (e = 1.4e-3 at n = 128).
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import ClassVar

import numpy as np

from ..errors import CaseError
from .fields import BARE_KEY, choice, key, number, show, vector
from .surface import Surface, canonical

SEGMENTS = 128  # segments of a full circle for cylinders, spheres and tori (domain.segments)
SEGMENT_RANGE = (16, 2048)
OPERATIONS = ("add", "subtract", "intersect")
AXES = ("x", "y", "z")
MAX_PARTS = 1000  # a case file is untrusted: bounded work
MAX_POLYGON = 1000  # points of an extrusion's polygon (its simplicity check is quadratic)
MAX_COORDINATE = 1e9  # |coordinates| and lengths: far beyond any part, far below overflow
MAX_TRIANGLES = 2_000_000  # the parts' primitives together (a torus at 1000 segments): the fill's work
# the columns map a shape's local (a, b, c) onto the world: c along the axis, (a, b) the cyclic pair before it,
# so every map is a rotation (determinant +1) and outward winding stays outward
FRAMES = {
    "x": ((0.0, 1.0, 0.0), (0.0, 0.0, 1.0), (1.0, 0.0, 0.0)),  # (a, b, c) -> (y, z, x)
    "y": ((0.0, 0.0, 1.0), (1.0, 0.0, 0.0), (0.0, 1.0, 0.0)),  # (a, b, c) -> (z, x, y)
    "z": ((1.0, 0.0, 0.0), (0.0, 1.0, 0.0), (0.0, 0.0, 1.0)),
}


@dataclass(frozen=True)
class Part:
    """A primitive and how it combines with the parts before it (``operation``: add, subtract, intersect).

    Each primitive is one subclass: its ``shape`` (the case-file name), its ``keys`` besides shape and
    operation, :meth:`values` (its keys checked), :meth:`triangles` (about how many its mesh has at ``n``
    segments: a bound on the work of a case) and :meth:`primitive` (its manifold, outward wound; only
    rotations and translations are applied)."""

    name: str
    operation: str

    shape: ClassVar[str]
    keys: ClassVar[tuple]

    @classmethod
    def values(cls, doc: dict, where: str) -> dict:
        raise NotImplementedError

    def triangles(self, n: int) -> int:
        raise NotImplementedError

    def primitive(self, segments: int, manifold3d):
        raise NotImplementedError


def _radius(doc, k, where) -> float:
    return float(number(doc[k], f"{where}.{k}", positive=True))


@dataclass(frozen=True)
class Box(Part):
    lower: tuple
    upper: tuple

    shape = "box"
    keys = ("lower", "upper")

    @classmethod
    def values(cls, doc, where):
        lower, upper = vector(doc["lower"], f"{where}.lower", 3), vector(doc["upper"], f"{where}.upper", 3)
        if not all(u > l for l, u in zip(lower, upper)):
            raise CaseError(
                f"{where}.upper", f"the box is empty: upper {upper} must exceed lower {lower} in x, y and z"
            )
        return {"lower": lower, "upper": upper}

    def triangles(self, n):
        return 12

    def primitive(self, segments, manifold3d):
        """The unit cube's triangles on the exact corners (lower + (upper - lower) may round)."""
        Manifold = manifold3d.Manifold
        unit = Manifold.cube().to_mesh64()
        corners = np.where(np.asarray(unit.vert_properties) > 0.5, self.upper, self.lower)
        return Manifold(manifold3d.Mesh64(np.ascontiguousarray(corners), np.asarray(unit.tri_verts, dtype=np.uint64)))


@dataclass(frozen=True)
class Cylinder(Part):
    start: tuple  # the centre of one end
    end: tuple  # the centre of the other
    radius: float

    shape = "cylinder"
    keys = ("start", "end", "radius")

    @classmethod
    def values(cls, doc, where):
        start, end = vector(doc["start"], f"{where}.start", 3), vector(doc["end"], f"{where}.end", 3)
        if start == end:
            raise CaseError(f"{where}.end", f"must differ from start {start} (the cylinder's axis)")
        return {"start": start, "end": end, "radius": _radius(doc, "radius", where)}

    def triangles(self, n):
        return 4 * n

    def primitive(self, segments, manifold3d):
        axis = np.subtract(self.end, self.start)
        height = float(np.linalg.norm(axis))
        c = axis / height
        a = np.array([1.0, 0.0, 0.0]) if abs(c[0]) < 0.9 else np.array([0.0, 1.0, 0.0])
        u = a - np.dot(a, c) * c
        u /= np.linalg.norm(u)
        w = np.cross(c, u)  # (u, w, c) right-handed: a rotation taking z onto the axis
        prism = manifold3d.Manifold.cylinder(height, self.radius, -1.0, segments)
        return prism.transform(_rigid((u, w, c), self.start))


@dataclass(frozen=True)
class Sphere(Part):
    centre: tuple
    radius: float

    shape = "sphere"
    keys = ("centre", "radius")

    @classmethod
    def values(cls, doc, where):
        return {"centre": vector(doc["centre"], f"{where}.centre", 3), "radius": _radius(doc, "radius", where)}

    def triangles(self, n):
        return n * n // 2

    def primitive(self, segments, manifold3d):
        return manifold3d.Manifold.sphere(self.radius, segments).translate(self.centre)


@dataclass(frozen=True)
class Extrusion(Part):
    polygon: tuple  # ((a, b), ...) counter-clockwise, in the plane across the axis (x: (y, z); y: (z, x); z: (x, y))
    axis: str
    range: tuple  # (from, to) along the axis

    shape = "extrusion"
    keys = ("polygon", "axis", "range")

    @classmethod
    def values(cls, doc, where):
        axis = choice(doc["axis"], f"{where}.axis", AXES)
        extent = vector(doc["range"], f"{where}.range", 2)
        if not extent[1] > extent[0]:
            raise CaseError(f"{where}.range", f"must be [from, to] with to > from, got {list(extent)}")
        return {"polygon": polygon(doc["polygon"], f"{where}.polygon"), "axis": axis, "range": extent}

    def triangles(self, n):
        return 4 * len(self.polygon)

    def primitive(self, segments, manifold3d):
        prism = manifold3d.Manifold.extrude(
            manifold3d.CrossSection([list(self.polygon)]), self.range[1] - self.range[0]
        )
        frame = FRAMES[self.axis]
        return prism.transform(_rigid(frame, np.multiply(frame[2], self.range[0])))


@dataclass(frozen=True)
class Torus(Part):
    centre: tuple
    axis: str
    major: float  # the distance of the tube's centre line from the axis
    minor: float  # the tube's radius

    shape = "torus"
    keys = ("centre", "axis", "major", "minor")

    @classmethod
    def values(cls, doc, where):
        axis = choice(doc["axis"], f"{where}.axis", AXES)
        major, minor = _radius(doc, "major", where), _radius(doc, "minor", where)
        if minor >= major:
            raise CaseError(f"{where}.minor", f"must be < major = {major} (else the tube meets itself), got {minor}")
        return {"centre": vector(doc["centre"], f"{where}.centre", 3), "axis": axis, "major": major, "minor": minor}

    def triangles(self, n):
        return 2 * n * n

    def primitive(self, segments, manifold3d):
        circle = manifold3d.CrossSection.circle(self.minor, segments).translate((self.major, 0.0))
        return manifold3d.Manifold.revolve(circle, segments).transform(_rigid(FRAMES[self.axis], self.centre))


SHAPES = {cls.shape: cls for cls in (Box, Cylinder, Sphere, Extrusion, Torus)}  # a part's shape -> its class


def parse_segments(value, field: str = "domain.segments") -> int:
    """``domain.segments``: an integer in 16..2048 (default 128), the edges of a full circle."""
    if value is None:
        return SEGMENTS
    number(value, field, integer=True)
    if not SEGMENT_RANGE[0] <= value <= SEGMENT_RANGE[1]:
        raise CaseError(field, f"must be an integer in {SEGMENT_RANGE[0]}..{SEGMENT_RANGE[1]}, got {show(value)}")
    return int(value)


def parse_parts(parts_doc, segments: int = SEGMENTS) -> tuple:
    """The ``[domain.parts.<name>]`` tables as :class:`Part` records, in file order (``segments`` checked too)."""
    parse_segments(segments)
    if not isinstance(parts_doc, dict) or not parts_doc:
        raise CaseError("domain.parts", f"must be tables [domain.parts.<name>], at least one, got {show(parts_doc)}")
    if len(parts_doc) > MAX_PARTS:
        raise CaseError("domain.parts", f"at most {MAX_PARTS} parts, got {len(parts_doc)}")
    parts = []
    for name, doc in parts_doc.items():
        where = f"domain.parts.{key(name)}"
        if not isinstance(name, str) or not BARE_KEY.fullmatch(name):
            raise CaseError(where, "a part's name must be 1 to 40 letters, digits, '-' or '_'")
        if not isinstance(doc, dict):
            raise CaseError(where, f"must be a table with shape = {' | '.join(map(repr, SHAPES))}, got {show(doc)}")
        if "shape" not in doc:
            raise CaseError(f"{where}.shape", f"missing: one of {', '.join(map(repr, SHAPES))}")
        shape = choice(doc["shape"], f"{where}.shape", tuple(SHAPES))
        cls = SHAPES[shape]
        keys = cls.keys
        known = ("shape", "operation", *keys)
        for k in doc:
            if k not in known:
                raise CaseError(f"{where}.{key(k)}", f"unknown key for a {shape}; known: {', '.join(known)}")
        for k in keys:
            if k not in doc:
                raise CaseError(f"{where}.{k}", f"missing: a {shape} needs {', '.join(keys)}")
        operation = choice(doc.get("operation", "add"), f"{where}.operation", OPERATIONS)
        if not parts and operation != "add":
            raise CaseError(
                f"{where}.operation", f"the first part must be 'add' (there is nothing to {operation} from)"
            )
        values = cls.values(doc, where)
        for k, value in values.items():
            numbers = np.ravel(value) if k != "axis" else ()
            if len(numbers) and np.abs(np.asarray(numbers, dtype=np.float64)).max() > MAX_COORDINATE:
                raise CaseError(
                    f"{where}.{k}", f"coordinates and lengths must be within +-{MAX_COORDINATE:g}, got {show(doc[k])}"
                )
        parts.append(cls(name, operation, **values))
    triangles = sum(p.triangles(segments) for p in parts)
    if triangles > MAX_TRIANGLES:
        raise CaseError(
            "domain.segments",
            f"the parts would have about {triangles:,} triangles at {segments} segments, more than {MAX_TRIANGLES:,}: "
            "use fewer segments or parts",
        )
    return tuple(parts)


def polygon(value, where) -> tuple:
    """A simple polygon of 3 to 1000 points ``[[a, b], ...]`` (a repeated first point at the end dropped), as
    counter-clockwise ``((a, b), ...)``: no edge meets another except its two neighbours at their shared
    corners, and the area ``A = sum (a_i b_{i+1} - a_{i+1} b_i) / 2`` is not zero."""
    if not isinstance(value, list) or not 3 <= len(value) <= MAX_POLYGON + 1:
        raise CaseError(where, f"must be a list of 3 to {MAX_POLYGON} points [a, b], got {show(value)}")
    points = [vector(p, where, 2) for p in value]
    if len(points) > 3 and points[-1] == points[0]:
        points = points[:-1]
    if not 3 <= len(points) <= MAX_POLYGON:
        raise CaseError(where, f"must be a list of 3 to {MAX_POLYGON} points [a, b], got {len(points)}")
    p = np.array(points)
    q = np.roll(p, -1, axis=0)
    size = float(np.ptp(p, axis=0).max())
    spread = np.linalg.svd(p - p.mean(axis=0), compute_uv=False)
    if spread[1] <= 1e-12 * max(spread[0], 1e-300):
        raise CaseError(where, f"has zero area (its points are on one line): {show(value)}")
    crossing = _first_crossing(p, q, 1e-12 * size)
    if crossing is not None:
        i, j = crossing
        raise CaseError(
            where, f"is not simple: edge {i + 1} ({points[i]} to {points[(i + 1) % len(points)]}) meets edge {j + 1}"
        )
    area = 0.5 * float(np.sum(p[:, 0] * q[:, 1] - q[:, 0] * p[:, 1]))  # a simple polygon off one line: A != 0
    return tuple(points if area > 0 else points[::-1])


def _first_crossing(p, q, tol):
    """The first pair (i, j), i < j, of edges ``p_i q_i`` that meet where they should not, else None: two
    edges that are not neighbours meet (orientation tests, collinear overlaps by their boxes), or two
    neighbours fold back along one line."""
    n = len(p)
    d = q - p
    length = np.linalg.norm(d, axis=1)
    if (length <= tol).any():
        i = int(np.flatnonzero(length <= tol)[0])
        return i, (i + 1) % n
    nxt = np.roll(d, -1, axis=0)  # edge k + 1 starts where edge k ends
    folds = (np.abs(d[:, 0] * nxt[:, 1] - d[:, 1] * nxt[:, 0]) <= tol * (length + np.roll(length, -1))) & (
        np.einsum("ij,ij->i", d, nxt) < 0
    )
    if folds.any():
        k = int(np.flatnonzero(folds)[0])
        return (k, k + 1) if k + 1 < n else (0, k)

    def orient(a, b, c):  # twice the signed area of (a, b, c), broadcast; 0 within tol of the line
        o = (b[..., 0] - a[..., 0]) * (c[..., 1] - a[..., 1]) - (b[..., 1] - a[..., 1]) * (c[..., 0] - a[..., 0])
        return np.where(np.abs(o) <= tol * (length[:, None] + length[None, :]), 0.0, o)

    A, B, C, D = p[:, None], q[:, None], p[None, :], q[None, :]
    lo_ab, hi_ab, lo_cd, hi_cd = np.minimum(A, B), np.maximum(A, B), np.minimum(C, D), np.maximum(C, D)
    boxes = ((lo_ab <= hi_cd + tol) & (lo_cd <= hi_ab + tol)).all(axis=-1)
    meet = (orient(A, B, C) * orient(A, B, D) <= 0) & (orient(C, D, A) * orient(C, D, B) <= 0) & boxes
    i, j = np.meshgrid(np.arange(n), np.arange(n), indexing="ij")
    apart = (j > i + 1) & ~((i == 0) & (j == n - 1))  # pairs that are not neighbours
    found = np.argwhere(meet & apart)
    return (int(found[0, 0]), int(found[0, 1])) if len(found) else None


def build(parts, segments: int = SEGMENTS) -> Surface:
    """The closed surface of ``parts`` combined in order (manifold3d's exact booleans), grouped by part.

    Each primitive is made an original mesh (its own id); the triangles of the result keep the id of the
    mesh they came from (manifold's run_original_id), which names their group. Parts with no triangle left
    are not in the surface's names (:func:`missing_parts`). An empty result is refused.
    """
    try:
        import manifold3d
    except ImportError:
        raise CaseError("domain.shape", 'a union needs manifold3d: pip install "cpsph[geometry]"') from None

    solid, owner = None, {}
    try:
        for part in parts:
            piece = part.primitive(segments, manifold3d).as_original()
            owner[piece.original_id()] = part.name
            if solid is None:
                solid = piece
            elif part.operation == "add":
                solid = solid + piece
            elif part.operation == "subtract":
                solid = solid - piece
            else:
                solid = solid ^ piece
        empty = solid is None or solid.is_empty()
    except manifold3d.ManifoldError as exc:
        raise CaseError(
            "domain.parts", f"manifold3d cannot build the parts: {' '.join(str(exc).split())[:120]}"
        ) from None
    if empty:
        names = ", ".join(p.name for p in parts)
        raise CaseError(
            "domain.parts", f"the parts ({names}) leave nothing: check the subtracted and intersected parts"
        )
    mesh = solid.to_mesh64()
    v = np.asarray(mesh.vert_properties, dtype=np.float64)[:, :3]
    t = np.asarray(mesh.tri_verts, dtype=np.int64)
    merge_from, merge_to = (
        np.asarray(mesh.merge_from_vert, dtype=np.int64),
        np.asarray(mesh.merge_to_vert, dtype=np.int64),
    )
    if len(merge_from):  # vertices split for their properties: one again
        target = np.arange(len(v))
        target[merge_from] = merge_to
        t = target[t]
    runs = np.diff(np.asarray(mesh.run_index, dtype=np.int64)) // 3
    run_ids = np.asarray(mesh.run_original_id, dtype=np.int64)
    runs, run_ids = runs[runs > 0], run_ids[runs > 0]  # a part that leaves nothing keeps an empty run
    ids, run_id = np.unique(run_ids, return_inverse=True)
    present = {owner[int(i)] for i in ids}
    names = tuple(p.name for p in parts if p.name in present)  # in the parts' order
    group_of = {name: k for k, name in enumerate(names)}
    per_id = np.array([group_of[owner[int(i)]] for i in ids], dtype=np.int64)
    groups = np.repeat(per_id[run_id.reshape(-1)], runs)  # per triangle: the group of the run it is in
    return Surface(*canonical(v, t, groups), names, source="constructive shape")


def missing_parts(parts, surface: Surface) -> tuple:
    """The names of the parts that have no triangle in ``surface`` (e.g. a subtracted part that misses)."""
    return tuple(p.name for p in parts if p.name not in surface.names)


def _rigid(frame, origin):
    """The 3 x 4 affine matrix ``x -> F x + origin`` of manifold's ``transform``, F's columns ``frame``."""
    f = np.array(frame, dtype=np.float64).T
    return np.hstack([f, np.asarray(origin, dtype=np.float64)[:, None]]).tolist()
