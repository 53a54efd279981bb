"""The domains from a closed surface: a surface file (``shape = "surface"``) and a constructive shape
(``shape = "union"``: parts added to, subtracted from or intersected with what comes before them,
:mod:`cpsph.problem.shapes`), docs/geometry.md. Both are filled by
:func:`cpsph.discretise.particles.surface_layout` (:mod:`cpsph.discretise.fill`); ``n`` counts particles
along the bounding box's longest edge.

A surface's faces are its named groups of triangles (a multi-solid STL's solids, a gmsh file's physical
groups; ``surface`` when the file names none) and a constructive shape's are its parts' names (the surface a
part leaves on the result).

A surface file is read relative to the case file's folder (whatever the case file's name ends in) and
must lie inside it: a case file is untrusted input and names no file elsewhere. The file's SHA-256 is part
of the domain, so the run cache and the checkpoints know when the file changes.
"""

from __future__ import annotations

import functools
import hashlib
from dataclasses import dataclass
from pathlib import Path

from ...errors import CaseError
from ..builtins import builtin_names
from ..domain import Domain, register
from ..fields import number, show

MAX_SURFACE_BYTES = 2_000_000_000  # a surface file (a 100,000-triangle binary STL is 5 MB)
CLEARANCE = (0.2, 0.8)  # domain.clearance, a fraction of the spacing
SEGMENTS = (16, 2048)  # domain.segments


@dataclass(frozen=True)
class Closed(Domain):
    """What the domains from a closed surface share: the surface's bounding box (computed), ``clearance``
    and the faces (the surface's groups, computed)."""

    lower: tuple = (0.0, 0.0, 0.0)  # the bounding box (computed)
    upper: tuple = (1.0, 1.0, 1.0)
    clearance: float = 0.5  # the least distance of an interior particle to the surface / d0
    names: tuple = ()  # the faces (named groups of triangles), computed

    generator = "surface"
    curved = True
    field = "domain.file"  # the field its surface's refusals name

    @property
    def faces(self) -> tuple:
        return self.names

    @property
    def curved_faces(self) -> tuple:
        return self.names

    @property
    def bounds(self) -> tuple:
        return self.lower, self.upper

    @property
    def volume(self) -> float:
        """The volume the triangulated surface encloses."""
        return float(self.surface().volume)

    def check(self, check_lengths):
        check_lengths(self.field, [*self.lower, *self.upper], [b - a for a, b in zip(self.lower, self.upper)])


def clearance_of(table: dict) -> float:
    clearance = float(number(table.get("clearance", Closed.clearance), "domain.clearance"))
    if not CLEARANCE[0] <= clearance <= CLEARANCE[1]:
        raise CaseError("domain.clearance", f"must be in [0.2, 0.8] (a fraction of the spacing), got {show(clearance)}")
    return clearance


@register
@dataclass(frozen=True)
class SurfaceFile(Closed):
    """A closed surface read from a file (STL, OBJ, PLY, VTK, gmsh: :mod:`cpsph.problem.surface_files`)."""

    file: str = ""  # the file as the case names it
    scale: float = 1.0  # coordinates are multiplied by it (0.001: a file in millimetres)
    digest: str = ""  # SHA-256 of the file, computed
    path: str = ""  # where the file was read (absolute), computed; not part of the fingerprint

    shape = "surface"
    keys = ("file", "scale", "clearance")

    @classmethod
    def parse(cls, table: dict, source: str) -> SurfaceFile:
        clearance = clearance_of(table)
        if "file" not in table:
            raise CaseError("domain.file", 'a surface domain needs file = "part.stl" (relative to the case file)')
        scale = float(number(table.get("scale", 1.0), "domain.scale", positive=True))
        path = surface_path(table["file"], source)
        digest = _digest(path)
        surface = _read_checked(str(path), digest, scale)
        lo, hi = surface.bounds
        return cls(
            tuple(map(float, lo)), tuple(map(float, hi)), clearance=clearance, names=tuple(surface.names),
            file=table["file"], scale=scale, digest=digest, path=str(path),
        )  # fmt: skip

    def surface(self):
        """The file's surface (read once per process), refused when the file changed since the case was read."""
        path = Path(self.path)
        digest = _digest(path) if path.is_file() else ""
        if digest != self.digest:
            raise CaseError("domain.file", f"{self.file} changed (or went) since the case was read; read it again")
        return _read_checked(self.path, self.digest, self.scale)

    @property
    def source_file(self) -> dict:
        return {"file": self.file, "digest": self.digest}


@register
@dataclass(frozen=True)
class Constructive(Closed):
    """A constructive shape: its parts (:class:`cpsph.problem.shapes.Part`, in the file's order) built with
    manifold3d, curved primitives with ``segments`` segments of a full circle."""

    parts: tuple = ()
    segments: int = 128  # segments of a full circle (cylinders, spheres, tori)

    shape = "union"
    keys = ("parts", "segments", "clearance")
    field = "domain.parts"

    @classmethod
    def parse(cls, table: dict, source: str) -> Constructive:
        from .. import shapes

        clearance = clearance_of(table)
        segments = number(table.get("segments", cls.segments), "domain.segments", integer=True)
        if not SEGMENTS[0] <= segments <= SEGMENTS[1]:
            raise CaseError("domain.segments", f"must be an integer from 16 to 2048, got {show(segments)}")
        if "parts" not in table:
            raise CaseError("domain.parts", "a union needs its parts: [domain.parts.<name>] tables with a shape each")
        parts = shapes.parse_parts(table["parts"], segments)
        surface = _built(parts, segments)
        for p in parts:
            if p.name not in surface.names:
                verb = "removes" if getattr(p, "operation", "add") == "subtract" else "adds"
                raise CaseError(
                    f"domain.parts.{p.name}",
                    f"{verb} nothing to the shape: it leaves no surface on the result (it misses, or lies inside, "
                    "what comes before it); move or drop it",
                )
        lo, hi = surface.bounds
        return cls(
            tuple(map(float, lo)), tuple(map(float, hi)), clearance=clearance, names=tuple(surface.names),
            parts=parts, segments=segments,
        )  # fmt: skip

    def surface(self):
        """The parts' surface (built once per process)."""
        return _built(self.parts, self.segments)


def surface_path(file, source: str) -> Path:
    """The surface file named by a case: relative to the folder of the case file ``source`` (whatever its
    suffix), inside that folder, an existing regular file. Only a case that is no file (a built-in
    name, ``"<dict>"``) names its file relative to the working folder."""
    if not isinstance(file, str) or not file or "\x00" in file:
        raise CaseError("domain.file", f"must be a file name relative to the case file, got {show(file)}")
    given = Path(file)
    if given.is_absolute() or ".." in given.parts:
        raise CaseError(
            "domain.file", f"{show(file)} must be a relative path inside the case file's folder (no '..', not absolute)"
        )
    base = case_folder(source)
    try:
        path = (base / given).resolve(strict=True)
    except FileNotFoundError:
        raise CaseError("domain.file", f"no file {show(file)} in {base}") from None
    except (OSError, RuntimeError) as exc:  # RuntimeError: a symlink loop (Python < 3.13)
        reason = "a symbolic link loop" if "loop" in str(exc).lower() else (getattr(exc, "strerror", "") or str(exc))
        raise CaseError("domain.file", f"cannot open {show(file)}: {reason}") from None
    if base not in path.parents:
        raise CaseError("domain.file", f"{show(file)} leads outside the case file's folder {base}")
    if not path.is_file():
        raise CaseError("domain.file", f"{show(file)} in {base} is not a regular file")
    if path.stat().st_size > MAX_SURFACE_BYTES:
        raise CaseError("domain.file", f"{show(file)} is larger than {MAX_SURFACE_BYTES} bytes")
    return path


def case_folder(source: str) -> Path:
    """The folder a case's files are named relative to: the case file's own (resolved), whatever its
    name ends in; the working folder for a case that is no file (a built-in name, ``"<dict>"``)."""
    where = Path(str(source))
    try:
        if str(source) not in builtin_names() and (where.suffix == ".toml" or where.exists()):
            return where.resolve().parent
        return Path.cwd().resolve()
    except (OSError, RuntimeError) as exc:  # a working folder since removed; a symlink loop
        raise CaseError("domain.file", f"cannot find the case file's folder: {exc}") from None


def _digest(path: Path) -> str:
    h = hashlib.sha256()
    with open(path, "rb") as fh:
        for block in iter(lambda: fh.read(1 << 20), b""):
            h.update(block)
    return h.hexdigest()


@functools.lru_cache(maxsize=4)
def _read_checked(path: str, digest: str, scale: float):
    from ..surface import check_surface
    from ..surface_files import read_surface

    surface = read_surface(path, scale=scale, field="domain.file")
    check_surface(surface, field="domain.file")
    return surface


@functools.lru_cache(maxsize=4)
def _built(parts: tuple, segments: int):
    from .. import shapes
    from ..surface import check_surface

    surface = shapes.build(parts, segments)
    check_surface(surface, field="domain.parts")
    return surface
