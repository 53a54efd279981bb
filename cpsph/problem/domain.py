"""The domain of a case behind one protocol, :class:`Domain`; each shape is one module of
:mod:`cpsph.problem.domains` (docs/geometry.md).

A shape registers itself by its case-file name (``shape = "box"`` in ``[domain]``) with :func:`register`.
What the rest of the code asks of a domain, and each shape answers once:

- its **faces** (the names boundary regions select) and which of them are curved;
- its **spacing** from ``n``: ``d0 = extent / (n - 1)``, ``n`` particles along its :attr:`Domain.extent`
  (the bounding box's longest edge; the cylinder's diameter): the one place d0 is derived from ``n``;
- its **count** of particles before any particle exists, and its **particles**: both from the particle
  generator the shape names (:attr:`Domain.generator`), which :mod:`cpsph.discretise.particles` registers
  with :func:`register_layout` (the problem layer names the layout; the layer above makes it);
- its **volume** and bounding box, the lengths ``n`` and the per-axis limit count along
  (:meth:`Domain.edges`), its own checks, and its plain-data description (:meth:`Domain.dump`, the
  fingerprint's).

A box's faces are ``xmin ... zmax``, the cylinder's ``side, bottom, top``; a surface's faces are its
named groups of triangles and a constructive shape's its parts' names. The ``[domain]`` table is read by
:func:`cpsph.problem.domains.parse_domain`.
"""

from __future__ import annotations

from abc import ABC, abstractmethod
from collections.abc import Callable
from dataclasses import dataclass
from typing import ClassVar

BOX_FACES = ("xmin", "xmax", "ymin", "ymax", "zmin", "zmax")
CYLINDER_FACES = ("side", "bottom", "top")
DOMAIN_KEYS = (
    "shape",  # box | cylinder | surface (a closed surface file) | union (constructive parts)
    "lower", "upper",  # box
    "centre", "radius", "z", "layout",  # cylinder
    "file", "scale",  # surface: the file (relative to the case file) and a factor on its coordinates
    "parts", "segments",  # union: [domain.parts.<name>] tables, the segments of a full circle
    "clearance",  # surface, union: no interior particle closer than this fraction of the spacing to the surface
)  # fmt: skip
# The description every domain carried when one record held every shape's fields (the fingerprint of a case,
# so its run cache entries and checkpoints, is that description): the analytic shapes' fields ...
ANALYTIC_FIELDS = {
    "lower": (0.0, 0.0, 0.0), "upper": (1.0, 1.0, 1.0), "centre": (0.0, 0.0), "radius": 1.0, "z": (0.0, 1.0),
    "layout": "rings",
}  # fmt: skip
# ... and, for the domains from a surface, these besides
SURFACE_FIELDS = {"file": "", "scale": 1.0, "parts": (), "segments": 128, "clearance": 0.5, "names": (), "digest": ""}

SHAPES: dict = {}  # case-file name -> the Domain class, in registration order (the order of the messages)
LAYOUTS: dict = {}  # layout name -> Layout (registered by cpsph.discretise.particles)


@dataclass(frozen=True)
class Layout:
    """A particle layout: ``make(case) -> Particles`` and ``count(case) -> (N, d0, lattice shape or None)``."""

    make: Callable
    count: Callable


def register(cls):
    """Class decorator: the domain class ``cls`` answers ``shape = cls.shape`` in ``[domain]``."""
    SHAPES[cls.shape] = cls
    return cls


def register_layout(name: str, make: Callable, count: Callable):
    """The particle layout ``name`` (what a domain's :attr:`Domain.generator` names)."""
    LAYOUTS[name] = Layout(make, count)


class Domain(ABC):
    """The protocol of a domain shape (module docstring). Subclasses are frozen dataclasses of their own
    ``[domain]`` keys."""

    shape: ClassVar[str]  # the case-file name
    keys: ClassVar[tuple]  # the [domain] keys it takes besides shape (a subset of DOMAIN_KEYS)
    generator: ClassVar[str]  # the particle layout that fills it (registered by cpsph.discretise.particles)
    curved: ClassVar[bool] = False  # its particles and patches come from a closed surface (cpsph.discretise.fill)

    @classmethod
    @abstractmethod
    def parse(cls, table: dict, source: str) -> Domain:
        """The domain of a ``[domain]`` table whose keys are known and its own (``source``: the case file)."""

    @property
    @abstractmethod
    def faces(self) -> tuple:
        """The names of its faces, in order."""

    @property
    def curved_faces(self) -> tuple:
        """The faces whose normal varies along them (none of a box's)."""
        return ()

    @property
    @abstractmethod
    def bounds(self) -> tuple:
        """(lower, upper) of its bounding box."""

    @property
    def centre_point(self) -> tuple:
        """The point the summaries' centre value is read nearest to: the middle of the bounding box."""
        lo, hi = self.bounds
        return tuple(0.5 * (a + b) for a, b in zip(lo, hi))

    @property
    def extent(self) -> float:
        """The length ``n`` counts particles along: the bounding box's longest edge."""
        lo, hi = self.bounds
        return float(max(u - lo for lo, u in zip(lo, hi)))

    def spacing(self, n: int) -> float:
        """d0 of ``n`` particles along :attr:`extent`, ``d0 = extent / (n - 1)``: the one place d0 is derived
        from ``n``."""
        return self.extent / (n - 1)

    def edges(self) -> dict:
        """The lengths ``n`` and the per-axis particle limit count along: the bounding box's edges."""
        lo, hi = self.bounds
        return {axis: b - a for axis, a, b in zip("xyz", lo, hi)}

    @property
    @abstractmethod
    def volume(self) -> float:
        """The volume it encloses (a triangulated surface's, for the domains from one)."""

    @abstractmethod
    def check(self, check_lengths: Callable):
        """Its own refusals (``check_lengths(field, coordinates, lengths)``: the case's length limits)."""

    def surface(self):
        """The closed surface its particles come from (:class:`cpsph.problem.surface.Surface`), None for an
        analytic shape."""
        return None

    @property
    def source_file(self) -> dict | None:
        """``{"file", "digest"}`` of the file it was read from (checkpoints name a file that changed), or None."""
        return None

    def dump(self) -> dict:
        """Its description as plain data (the fingerprint's): :data:`ANALYTIC_FIELDS` (and
        :data:`SURFACE_FIELDS` for a domain from a surface) with its own values over them."""
        import dataclasses

        out = {"shape": self.shape, **ANALYTIC_FIELDS, **(SURFACE_FIELDS if self.curved else {})}
        own = dataclasses.asdict(self)
        return {k: own.get(k, v) for k, v in out.items()}

    def count(self, case) -> tuple:
        """(particle count, spacing, lattice shape or None) of ``case``'s layout, before any particle exists."""
        return _layout(self.generator).count(case)

    def particles(self, case):
        """``case``'s particles (:class:`cpsph.discretise.particles.Particles`) from its layout."""
        return _layout(self.generator).make(case)


def _layout(name: str) -> Layout:
    if name not in LAYOUTS:  # cpsph.discretise.particles registers them; importing cpsph imports it
        raise LookupError(f"no particle layout {name!r}: import cpsph.discretise.particles")
    return LAYOUTS[name]


def surface_of(domain: Domain):
    """The closed surface of a surface or constructive domain (read or built once per process)."""
    surface = domain.surface()
    if surface is None:
        raise ValueError(f"a {domain.shape} domain has no surface file")
    return surface
