"""The domain of a case: a box, the paper's cylinder, a closed surface from a file, or a constructive
shape (parts added to, subtracted from or intersected with what comes before them), docs/geometry.md.

A box's faces are ``xmin ... zmax``, the cylinder's ``side, bottom, top``; a surface's faces are its
named groups of triangles (a multi-solid STL's solids, a gmsh file's physical groups; ``surface`` when
the file names none) and a constructive shape's are its parts' names (the surface a part leaves on the
result). Boundary regions select faces by these names.

A surface file is read relative to the case file's folder (whatever the case file's name ends in) and
must lie inside it: a case file is untrusted input and names no file elsewhere. The file's SHA-256 is part
of the domain, so the run cache and the checkpoints know when the file changes.
"""

from __future__ import annotations

import functools
import hashlib
from dataclasses import dataclass
from pathlib import Path

from ..errors import CaseError
from .builtins import builtin_names
from .fields import choice, number, show, vector

BOX_FACES = ("xmin", "xmax", "ymin", "ymax", "zmin", "zmax")
CYLINDER_FACES = ("side", "bottom", "top")
SHAPES = ("box", "cylinder", "surface", "union")
DOMAIN_KEYS = (
    "shape",  # box | cylinder | surface (a closed surface file) | union (constructive parts)
    "lower", "upper",  # box
    "centre", "radius", "z", "layout",  # cylinder
    "file", "scale",  # surface: the file (relative to the case file) and a factor on its coordinates
    "parts", "segments",  # union: [domain.parts.<name>] tables, the segments of a full circle
    "clearance",  # surface, union: no interior particle closer than this fraction of the spacing to the surface
)  # fmt: skip
_KEYS = {
    "box": ("lower", "upper"),
    "cylinder": ("centre", "radius", "z", "layout"),
    "surface": ("file", "scale", "clearance"),
    "union": ("parts", "segments", "clearance"),
}
MAX_SURFACE_BYTES = 2_000_000_000  # a surface file (a 100,000-triangle binary STL is 5 MB)


@dataclass(frozen=True)
class Domain:
    shape: str  # "box" | "cylinder" | "surface" | "union"
    lower: tuple = (0.0, 0.0, 0.0)  # box; surface, union: the bounding box (computed)
    upper: tuple = (1.0, 1.0, 1.0)
    centre: tuple = (0.0, 0.0)  # cylinder
    radius: float = 1.0
    z: tuple = (0.0, 1.0)
    layout: str = "rings"  # cylinder: "rings" (concentric, the paper's) | "lattice"
    file: str = ""  # surface: the file as the case names it
    scale: float = 1.0  # surface: coordinates are multiplied by it (0.001: a file in millimetres)
    parts: tuple = ()  # union: the parts (cpsph.problem.shapes.Part), in the file's order
    segments: int = 128  # union: segments of a full circle (cylinders, spheres, tori)
    clearance: float = 0.5  # surface, union: the least distance of an interior particle to the surface / d0
    names: tuple = ()  # surface, union: the faces (named groups of triangles), computed
    digest: str = ""  # surface: SHA-256 of the file, computed
    path: str = ""  # surface: where the file was read (absolute), computed; not part of the fingerprint

    @property
    def faces(self) -> tuple:
        if self.shape == "box":
            return BOX_FACES
        if self.shape == "cylinder":
            return CYLINDER_FACES
        return self.names

    @property
    def curved(self) -> bool:
        """A domain whose particles come from a surface (docs/geometry.md)."""
        return self.shape in ("surface", "union")

    @property
    def centre_point(self) -> tuple:
        if self.shape == "cylinder":
            return (*self.centre, 0.5 * (self.z[0] + self.z[1]))
        return tuple(0.5 * (a + b) for a, b in zip(self.lower, self.upper))

    def spacing(self, n: int) -> float:
        """d0 of ``n`` particles along the domain's longest extent: the longest edge of the bounding box (box,
        surface, constructive shape) or the diameter (cylinder). The one place d0 is derived from ``n``."""
        if self.shape == "cylinder":
            return 2 * self.radius / (n - 1)
        return float(max(u - lo for lo, u in zip(self.lower, self.upper))) / (n - 1)

    @property
    def bounds(self) -> tuple:
        """(lower, upper) of the domain's bounding box."""
        if self.shape == "cylinder":
            c, r = self.centre, self.radius
            return (c[0] - r, c[1] - r, self.z[0]), (c[0] + r, c[1] + r, self.z[1])
        return self.lower, self.upper


_DEFAULTS = Domain("box")


def parse_domain(dom, source: str) -> Domain:
    """The ``[domain]`` table as a :class:`Domain`; a surface is read and checked, a constructive shape built."""
    if not isinstance(dom, dict):
        raise CaseError("domain", "must be a table")
    for k in dom:
        if k not in DOMAIN_KEYS:
            raise CaseError(f"domain.{show(k)}", f"unknown key; known keys of [domain]: {', '.join(DOMAIN_KEYS)}")
    shape = choice(dom.get("shape", "box"), "domain.shape", SHAPES)
    extra = sorted(set(dom) - {"shape", *_KEYS[shape]})
    if extra:
        owner = next(s for s, keys in _KEYS.items() if extra[0] in keys)
        raise CaseError(f"domain.{extra[0]}", f'only for shape = "{owner}"; a {shape} takes {", ".join(_KEYS[shape])}')
    if shape == "box":
        return Domain(
            "box",
            vector(dom.get("lower", list(_DEFAULTS.lower)), "domain.lower", 3),
            vector(dom.get("upper", list(_DEFAULTS.upper)), "domain.upper", 3),
        )
    if shape == "cylinder":
        return Domain(
            "cylinder",
            centre=vector(dom.get("centre", list(_DEFAULTS.centre)), "domain.centre", 2),
            radius=float(number(dom.get("radius", _DEFAULTS.radius), "domain.radius", positive=True)),
            z=vector(dom.get("z", list(_DEFAULTS.z)), "domain.z", 2),
            layout=choice(dom.get("layout", _DEFAULTS.layout), "domain.layout", ("rings", "lattice")),
        )
    clearance = float(number(dom.get("clearance", _DEFAULTS.clearance), "domain.clearance"))
    if not 0.2 <= clearance <= 0.8:
        raise CaseError("domain.clearance", f"must be in [0.2, 0.8] (a fraction of the spacing), got {show(clearance)}")
    if shape == "surface":
        if "file" not in dom:
            raise CaseError("domain.file", 'a surface domain needs file = "part.stl" (relative to the case file)')
        scale = float(number(dom.get("scale", 1.0), "domain.scale", positive=True))
        path = surface_path(dom["file"], source)
        digest = _digest(path)
        surface = _read_checked(str(path), digest, scale)
        lo, hi = surface.bounds
        return Domain(
            "surface", tuple(map(float, lo)), tuple(map(float, hi)), file=dom["file"], scale=scale,
            clearance=clearance, names=tuple(surface.names), digest=digest, path=str(path),
        )  # fmt: skip
    from . import shapes

    segments = number(dom.get("segments", _DEFAULTS.segments), "domain.segments", integer=True)
    if not 16 <= segments <= 2048:
        raise CaseError("domain.segments", f"must be an integer from 16 to 2048, got {show(segments)}")
    if "parts" not in dom:
        raise CaseError("domain.parts", "a union needs its parts: [domain.parts.<name>] tables with a shape each")
    parts = shapes.parse_parts(dom["parts"], segments)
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
    return Domain(
        "union", tuple(map(float, lo)), tuple(map(float, hi)), parts=parts, segments=segments,
        clearance=clearance, names=tuple(surface.names),
    )  # fmt: skip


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
    from .surface import check_surface
    from .surface_files import read_surface

    surface = read_surface(path, scale=scale, field="domain.file")
    check_surface(surface, field="domain.file")
    return surface


@functools.lru_cache(maxsize=4)
def _built(parts: tuple, segments: int):
    from . import shapes
    from .surface import check_surface

    surface = shapes.build(parts, segments)
    check_surface(surface, field="domain.parts")
    return surface


def surface_of(domain: Domain):
    """The closed surface of a surface or constructive domain (read or built once per process)."""
    if domain.shape == "surface":
        path = Path(domain.path)
        digest = _digest(path) if path.is_file() else ""
        if digest != domain.digest:
            raise CaseError("domain.file", f"{domain.file} changed (or went) since the case was read; read it again")
        return _read_checked(domain.path, domain.digest, domain.scale)
    if domain.shape == "union":
        return _built(domain.parts, domain.segments)
    raise ValueError(f"a {domain.shape} domain has no surface file")


def check_domain(d: Domain, check_lengths):
    """The box's and cylinder's extents (``check_lengths(field, coordinates, lengths)``); a surface's bounds."""
    if d.shape == "box":
        for axis, (a, b) in zip("xyz", zip(d.lower, d.upper)):
            if not b > a:
                raise CaseError("domain.upper", f"must exceed domain.lower along {axis}, got {a} .. {b}")
        check_lengths("domain.upper", [*d.lower, *d.upper], [b - a for a, b in zip(d.lower, d.upper)])
    elif d.shape == "cylinder":
        if not d.z[1] > d.z[0]:
            raise CaseError("domain.z", f"must be [z_bottom, z_top] with z_top > z_bottom, got {list(d.z)}")
        check_lengths("domain", [*d.centre, *d.z], [d.radius, d.z[1] - d.z[0]])
    else:
        field = "domain.file" if d.shape == "surface" else "domain.parts"
        check_lengths(field, [*d.lower, *d.upper], [b - a for a, b in zip(d.lower, d.upper)])


def edges(d: Domain) -> dict:
    """The lengths that ``n`` and the per-axis limit count along (the cylinder's diameter first)."""
    if d.shape == "cylinder":
        return {"the diameter": 2 * d.radius, "z": d.z[1] - d.z[0]}
    return {axis: b - a for axis, a, b in zip("xyz", d.lower, d.upper)}


def dump_domain(d: Domain) -> dict:
    """The domain as plain data (the parts as tables); the file's location is not part of it."""
    import dataclasses

    out = dataclasses.asdict(d)
    out.pop("path")
    if d.shape in ("box", "cylinder"):  # the description (and fingerprint) of the domains before surfaces
        for k in ("file", "scale", "parts", "segments", "clearance", "names", "digest"):
            out.pop(k)
    return out
