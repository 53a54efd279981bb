"""Surface files: reading a closed triangulated surface with its named groups, and writing one.

Read: STL (ASCII, one group per ``solid <name>`` block; binary, one group) by :func:`_read_stl`; OBJ, PLY,
gmsh ``.msh`` and the other formats meshio reads through meshio (never VTK's readers for OBJ and PLY: a
damaged binary PLY crashes VTK's with a segmentation fault); VTK (``.vtk``, ``.vtu``, ``.vtp``) through
pyvista (VTK's own readers), meshio where pyvista is absent. Only triangles are kept (quads split in two);
points, lines and volume cells are ignored and other surface cells refused. Corners closer than
``WELD * diagonal`` are welded (an STL stores each triangle's corners apart) and triangles left degenerate
dropped. meshio and pyvista are imported only here, when a file needs them.

A surface file is untrusted input. Before any reader allocates, the counts a header declares (PLY
elements, VTK points, cells and arrays, gmsh nodes and elements) are checked against what the file's size
can hold (:func:`cpsph.problem.file_limits.check_declared`): VTK's C++ readers abort the process (``std::bad_alloc``) on a 200-byte
PLY that declares a billion vertices, which no ``except`` can catch. VTK's own messages are captured
(:func:`_quiet_vtk`) and the first error becomes the one-line reason.
"""

from __future__ import annotations

import contextlib
import io
import logging
import os
import re
import struct
import warnings
from pathlib import Path

import numpy as np

from ..errors import CaseError
from .file_limits import check_declared
from .surface import Surface, canonical

WELD = 1e-9  # corners closer than WELD * (bounding-box diagonal) are one vertex
FORMATS = "STL (ASCII or binary), OBJ, PLY, VTK (.vtk, .vtu, .vtp), gmsh (.msh) and the other surface formats of meshio"
GROUP_ARRAYS = re.compile(r"group|region|physical|entity|zone|ref", re.IGNORECASE)  # integer cell data naming groups
VTK_SUFFIXES = (".vtk", ".vtu", ".vtp")
MESHIO_ONLY = (".ply", ".obj", ".off", ".msh")  # VTK's C++ readers of these crash (SIGSEGV) on damaged files
IGNORED_CELLS = ("vertex", "line", "tetra", "hexahedron", "wedge", "pyramid", "polyhedron")  # meshio's, by prefix
COORDINATES = (1e-30, 1e30)  # the part's size and |coordinate| (cpsph.problem.case.LENGTHS: beyond, squares overflow)


def read_surface(path, scale: float = 1.0, field: str = "domain.file") -> Surface:
    """The surface in ``path``, its vertices multiplied by ``scale``, corners welded, groups named.

    Groups: an ASCII STL's solids; gmsh physical groups (``gmsh:physical`` with ``field_data`` names);
    named cell sets; an integer cell array called like group/region/RegionId (``group_<id>``, or the names
    of a ``group_names`` field array as :func:`write_surface` stores them); else one group ``surface``.
    Names are made TOML bare keys (other characters become ``_``, at most 40, unique).
    """
    path = Path(path)
    if isinstance(scale, bool) or not (isinstance(scale, (int, float)) and np.isfinite(scale) and scale > 0):
        raise CaseError(field, f"the scale must be a number > 0, got {scale!r}")
    if not path.is_file():
        raise CaseError(field, f"no file {str(path)!r}; the formats read are {FORMATS}")
    if path.stat().st_size == 0:
        raise CaseError(field, f"{path.name} is empty; the formats read are {FORMATS}")
    check_declared(path, field)
    suffix = path.suffix.lower()
    if suffix == ".stl":
        v, t, g, names = _read_stl(path, field)
    else:
        readers = (
            (_read_pyvista, _read_meshio)
            if suffix in VTK_SUFFIXES
            else (_read_meshio,)
            if suffix in MESHIO_ONLY
            else (_read_meshio, _read_pyvista)
        )
        reasons = []
        for reader in readers:
            try:
                v, t, g, names = reader(path, field)
                break
            except _Unread as exc:
                reasons.append(str(exc))
        else:
            raise CaseError(field, f"cannot read {path.name} ({'; '.join(reasons)}); the formats read are {FORMATS}")
    if len(t) == 0:
        raise CaseError(
            field,
            f"{path.name} has no triangles (points, lines and volume cells are not read): export the closed surface",
        )
    t = np.asarray(t, dtype=np.int64)
    if t.min() < 0 or t.max() >= len(v):
        raise CaseError(field, f"{path.name} has triangles with corners outside its {len(v)} vertices")
    v = np.asarray(v, dtype=np.float64)
    if not np.isfinite(v).all():
        raise CaseError(field, f"{path.name} has vertices that are not finite numbers (nan or inf)")
    with np.errstate(over="ignore"):
        v = v * float(scale)
    used = v[np.unique(t)]
    small, large = COORDINATES
    peak = float(np.abs(used).max()) if len(used) else 0.0
    if not peak <= large:
        raise CaseError(
            field,
            f"{path.name}: a vertex (times the scale {scale:g}) lies at {peak:.3g}; coordinates must be within "
            f"+-{large:g}: check domain.scale and the file's units",
        )
    extent = float((used.max(axis=0) - used.min(axis=0)).max()) if len(used) else 0.0
    if 0 < extent < small:
        raise CaseError(
            field,
            f"{path.name} (times the scale {scale:g}) is {extent:.3g} across; a part must be {small:g} to "
            f"{large:g} across: check domain.scale and the file's units",
        )
    v, t, g = weld(v, t, g)
    if len(t) == 0:
        far = (
            ""
            if extent == 0
            else (
                f"; corners closer than {WELD:g} of its size ({extent:.3g} across) are one: a vertex far from the "
                "others makes the rest one point"
            )
        )
        raise CaseError(field, f"{path.name} has only degenerate (zero-area) triangles{far}")
    g, names = _compact(g, clean_names(names))
    return Surface(*canonical(v, t, g), names, source=path.name)


class _Unread(Exception):
    """A reader could not read the file (the next one is tried)."""


def weld(vertices, triangles, groups, tol: float = WELD):
    """Merge vertices closer than ``tol * diagonal`` (exact duplicates, then a KD-tree's pairs joined into
    connected components), number them in order of first use, drop triangles with a repeated corner or zero
    area. Returns ``(vertices, triangles, groups)``."""
    from scipy.sparse import coo_matrix
    from scipy.sparse.csgraph import connected_components
    from scipy.spatial import cKDTree

    v = np.asarray(vertices, dtype=np.float64)
    t = np.asarray(triangles, dtype=np.int64)
    g = np.asarray(groups, dtype=np.int64)
    order = np.lexsort((v[:, 2], v[:, 1], v[:, 0]))  # exact duplicates: runs of equal rows once sorted
    fresh = np.r_[True, (v[order[1:]] != v[order[:-1]]).any(axis=1)]
    label = np.empty(len(v), dtype=np.int64)
    label[order] = np.cumsum(fresh) - 1
    unique = v[order[fresh]]
    diag = float(np.linalg.norm(unique.max(axis=0) - unique.min(axis=0))) if len(unique) else 0.0
    if diag > 0:
        pairs = cKDTree(unique).query_pairs(tol * diag, output_type="ndarray")
        if len(pairs):
            n = len(unique)
            graph = coo_matrix((np.ones(len(pairs)), (pairs[:, 0], pairs[:, 1])), shape=(n, n))
            _, component = connected_components(graph, directed=False)
            label = component[label]
    label = label[t]  # (T, 3) one label per welded vertex
    first = np.full(label.max() + 1, len(v), dtype=np.int64)
    np.minimum.at(first, label.ravel(), t.ravel())  # a label's vertex: its first in the file
    used = np.flatnonzero(first < len(v))
    rank = np.empty(label.max() + 1, dtype=np.int64)
    order = used[np.argsort(first[used], kind="stable")]
    rank[order] = np.arange(len(order))
    t = rank[label]
    v = v[first[order]]
    c = v[t]
    area2 = np.linalg.norm(np.cross(c[:, 1] - c[:, 0], c[:, 2] - c[:, 0]), axis=1)
    keep = (t[:, 0] != t[:, 1]) & (t[:, 1] != t[:, 2]) & (t[:, 2] != t[:, 0]) & (area2 > 0)
    t, g = t[keep], g[keep]
    used = np.unique(t)
    renumber = np.full(len(v), -1, dtype=np.int64)
    renumber[used] = np.arange(len(used))
    return v[used], renumber[t], g


def clean_names(names) -> tuple:
    """Group names as TOML bare keys: characters other than letters, digits, ``-`` and ``_`` become ``_``,
    at most 40 characters, unique (``_2``, ``_3``, ... appended), never empty."""
    out, seen = [], set()
    for raw in names:
        name = re.sub(r"[^A-Za-z0-9_-]", "_", str(raw).strip())[:40] or "surface"
        base, k = name, 1
        while name in seen:
            k += 1
            name = f"{base[: 40 - len(str(k)) - 1]}_{k}"
        seen.add(name)
        out.append(name)
    return tuple(out)


def _compact(groups, names):
    """Drop the names no triangle uses and renumber the groups, keeping the names' order."""
    used = np.unique(groups)
    renumber = np.full(len(names), -1, dtype=np.int64)
    renumber[used] = np.arange(len(used))
    return renumber[groups], tuple(names[i] for i in used)


# ---------------------------------------------------------------------------------------------------------------
# declared counts against the file's size
# ---------------------------------------------------------------------------------------------------------------

@contextlib.contextmanager
def _quiet_vtk():
    """VTK's messages captured instead of printed (yields the catcher: its ``events`` are the messages);
    VTK's logger, its output window and the ``logging`` records pyvista sends to the root logger are
    restored afterwards."""
    import pyvista

    root = logging.getLogger()
    null, drop = logging.NullHandler(), logging.Filter("\x00")  # the filter passes no record of the root logger
    root.addHandler(null)  # logging.error() on a root without handlers would configure one for good
    root.addFilter(drop)
    from vtkmodules.vtkCommonCore import vtkLogger

    verbosity = vtkLogger.GetCurrentVerbosityCutoff()
    vtkLogger.SetStderrVerbosity(vtkLogger.VERBOSITY_OFF)  # its own lines on stderr (allocation failures)
    try:
        with pyvista.VtkErrorCatcher(raise_errors=False, send_to_logging=False) as catcher:
            yield catcher
    finally:
        vtkLogger.SetStderrVerbosity(verbosity)
        root.removeFilter(drop)
        root.removeHandler(null)


def _vtk_reason(catcher) -> str:
    """VTK's first error (else warning) message, without its source location and object address."""
    errors = list(getattr(catcher, "error_events", None) or [])
    events = errors or list(getattr(catcher, "warning_events", None) or [])
    if not events:
        return ""
    text = str(getattr(events[0], "alert", events[0]))
    return re.sub(r"\s*\(0x[0-9a-fA-F]+\)", "", " ".join(text.split()))[:160]


# ---------------------------------------------------------------------------------------------------------------
# STL
# ---------------------------------------------------------------------------------------------------------------

SOLID = re.compile(rb"^[ \t]*solid\b[ \t]*([^\r\n]*)", re.MULTILINE)
VERTEX = re.compile(rb"vertex\s+(\S+)\s+(\S+)\s+(\S+)")


def _read_stl(path, field):
    """An STL's triangle corners (3 per triangle, not welded), triangles, groups and names.

    Binary when the size is ``84 + 50 n`` for the count ``n`` at byte 80; else ASCII, each
    ``solid <name>`` ... ``endsolid`` block one group (blocks of the same name one group).
    """
    data = path.read_bytes()
    if len(data) >= 84:
        (n,) = struct.unpack_from("<I", data, 80)
        if len(data) == 84 + 50 * n:
            record = np.dtype([("normal", "<f4", 3), ("corners", "<f4", (3, 3)), ("attribute", "<u2")])
            corners = np.frombuffer(data, dtype=record, count=n, offset=84)["corners"].reshape(-1, 3)
            return corners, np.arange(3 * n).reshape(-1, 3), np.zeros(n, dtype=np.int64), ("surface",)
    if not data.lstrip()[:5].lower() == b"solid":
        raise CaseError(field, f"{path.name} is neither an ASCII STL (it does not begin with 'solid') nor a binary one")
    starts = list(SOLID.finditer(data))
    corners, groups, names = [], [], {}  # names: name -> group, in order of first use
    for k, match in enumerate(starts):
        block = data[match.end() : starts[k + 1].start() if k + 1 < len(starts) else len(data)]
        found = VERTEX.findall(block)
        if not found and b"endloop" not in block:  # an empty solid: no group
            continue
        loops = block.count(b"endloop")
        if len(found) % 3 or (loops and len(found) != 3 * loops):
            raise CaseError(field, f"{path.name}: solid {k + 1} has facets that are not triangles of 3 vertices")
        try:
            xyz = np.array(found, dtype=np.float64).reshape(-1, 3)
        except ValueError:
            raise CaseError(field, f"{path.name}: solid {k + 1} has a vertex that is not 3 numbers") from None
        name = match.group(1).decode("utf-8", "replace").strip() or (
            "surface" if len(starts) == 1 else f"solid_{k + 1}"
        )
        group = names.setdefault(name, len(names))
        corners.append(xyz)
        groups.append(np.full(len(xyz) // 3, group, dtype=np.int64))
    if not corners:
        return np.zeros((0, 3)), np.zeros((0, 3), dtype=np.int64), np.zeros(0, dtype=np.int64), ()
    corners = np.concatenate(corners)
    return corners, np.arange(len(corners)).reshape(-1, 3), np.concatenate(groups), tuple(names)


def write_stl(surface: Surface, path, ascii: bool = True) -> None:
    """Write ``surface`` as STL: ASCII with one ``solid <name>`` per group (a round trip keeps the names),
    coordinates to 17 significant digits; or binary (float32, one solid, the group names lost)."""
    c = surface.corners
    n = surface.face_normals
    if not ascii:
        record = np.dtype([("normal", "<f4", 3), ("corners", "<f4", (3, 3)), ("attribute", "<u2")])
        out = np.zeros(len(c), dtype=record)
        out["normal"], out["corners"] = n, c
        header = b"binary STL written by cpsph".ljust(80, b" ")
        Path(path).write_bytes(header + struct.pack("<I", len(c)) + out.tobytes())
        return
    facet = "facet normal %.9g %.9g %.9g\n outer loop\n" + "  vertex %.17g %.17g %.17g\n" * 3 + " endloop\nendfacet\n"
    rows = np.concatenate([n, c.reshape(-1, 9)], axis=1)
    with open(path, "w") as f:
        for k, name in enumerate(surface.names):
            f.write(f"solid {name}\n")
            f.write("".join(facet % tuple(r) for r in rows[surface.groups == k].tolist()))
            f.write(f"endsolid {name}\n")


# ---------------------------------------------------------------------------------------------------------------
# meshio and pyvista
# ---------------------------------------------------------------------------------------------------------------


def _split(kind, cells, field, name):
    """Triangles (and the index of the cell each came from) of one block of cells of type ``kind``."""
    cells = np.asarray(cells, dtype=np.int64)
    index = np.arange(len(cells))
    if kind == "triangle":
        return cells, index
    if kind == "quad":  # (0, 1, 2) and (0, 2, 3): the quad's winding kept
        return np.concatenate([cells[:, [0, 1, 2]], cells[:, [0, 2, 3]]]), np.concatenate([index, index])
    if kind.startswith(IGNORED_CELLS):
        return np.zeros((0, 3), dtype=np.int64), np.zeros(0, dtype=np.int64)
    raise CaseError(field, f"{name} has cells of type {kind!r}, which are not read: export triangles (or quads)")


def _group_ids(per_block, blocks, names_by_id=None):
    """Per triangle, its group from per-cell integer ids (one array per block); names ``group_<id>``
    unless named; one id and no name gives ``surface``."""
    per_block = [np.asarray(a).reshape(-1) for a in per_block]
    if len(per_block) != len(blocks) or any(
        len(index) and (index.max() >= len(a)) for a, (_, index) in zip(per_block, blocks)
    ):
        raise _Unread("its array of groups has fewer values than it has cells")
    if not blocks:
        return np.zeros(0, dtype=np.int64), ("surface",)
    ids = np.concatenate([a[index] for a, (_, index) in zip(per_block, blocks)])
    values, groups = np.unique(ids.astype(np.int64), return_inverse=True)
    names_by_id = names_by_id or {}
    if len(values) == 1 and int(values[0]) not in names_by_id:
        return groups.reshape(-1), ("surface",)
    return groups.reshape(-1), tuple(names_by_id.get(int(i), f"group_{int(i)}") for i in values)


def _read_meshio(path, field):
    try:
        import meshio
    except ImportError:
        raise _Unread("reading it needs meshio: pip install meshio") from None
    try:
        with contextlib.redirect_stdout(io.StringIO()), contextlib.redirect_stderr(io.StringIO()):
            mesh = meshio.read(path)
    except (Exception, SystemExit) as exc:  # meshio exits on some files it cannot read
        reason = "cannot read it" if isinstance(exc, SystemExit) else " ".join(str(exc).split())[:120]
        raise _Unread(f"meshio: {reason or type(exc).__name__}") from None
    blocks = [_split(b.type, b.data, field, path.name) for b in mesh.cells]
    t = np.concatenate([tri for tri, _ in blocks]) if blocks else np.zeros((0, 3), dtype=np.int64)
    groups, names = np.zeros(len(t), dtype=np.int64), ("surface",)
    data = {k: v for k, v in mesh.cell_data.items() if all(np.issubdtype(np.asarray(a).dtype, np.integer) for a in v)}
    sets = {k: v for k, v in mesh.cell_sets.items() if not k.startswith("gmsh:")}
    if "gmsh:physical" in data:
        named = {int(v[0]): k for k, v in mesh.field_data.items() if len(np.atleast_1d(v)) >= 2 and int(v[1]) == 2}
        groups, names = _group_ids(data["gmsh:physical"], blocks, named)
    elif sets and len(t):
        groups = np.full(len(t), len(sets), dtype=np.int64)  # the triangles of no set: "surface"
        for k, members in enumerate(reversed(list(sets.values()))):  # the first set a triangle is in wins
            mask = np.concatenate(
                [
                    np.isin(index, np.asarray(m if m is not None else [], dtype=np.int64))
                    for m, (_, index) in zip(members, blocks)
                ]
            )
            groups[mask] = len(sets) - 1 - k
        names = (*sets, "surface")
    elif any(GROUP_ARRAYS.search(k) for k in data):
        key = next(k for k in data if GROUP_ARRAYS.search(k))
        named = _obj_groups(path) if key == "obj:group_ids" else {}
        groups, names = _group_ids(data[key], blocks, named)
    points = np.asarray(mesh.points, dtype=np.float64)
    if points.ndim != 2 or points.shape[1] not in (2, 3):
        raise _Unread(f"meshio: points of shape {points.shape}")
    return np.pad(points, ((0, 0), (0, 3 - points.shape[1]))), t, groups, names


def _obj_groups(path):
    """meshio's ``obj:group_ids`` numbers the ``g`` statements from 0; their names, by number."""
    names = []
    with open(path, errors="replace") as f:
        for line in f:
            words = line.split()
            if words and words[0] == "g":
                names.append("_".join(words[1:]) or f"group_{len(names)}")
    return {-1: "surface", **dict(enumerate(names))}  # -1: the faces before the first g


VTK_TRIANGLE, VTK_STRIP, VTK_POLYGON, VTK_PIXEL, VTK_QUAD = 5, 6, 7, 8, 9
VTK_IGNORED = {0, 1, 2, 3, 4, 10, 11, 12, 13, 14, 15, 16, 21, 24, 25, 26, 27, 29, 42}  # points, lines, volumes


def _read_pyvista(path, field):
    """A VTK file read by VTK's own reader in a child process (:func:`_isolated`): a damaged legacy file
    crashes that reader (SIGSEGV), which must not take the run with it."""
    try:
        import pyvista  # noqa: F401 (imported here, before the fork: the child only reads)
    except ImportError:
        raise _Unread("reading it needs pyvista: pip install pyvista") from None
    got = _isolated(_pyvista_arrays, path)
    if isinstance(got, str):
        raise _Unread(got)
    types, offset, conn, points, group, stored = got
    size = np.diff(offset)
    tri, index = [], []
    for kind, n, pattern in (
        (VTK_TRIANGLE, 3, [[0, 1, 2]]),
        (VTK_POLYGON, 3, [[0, 1, 2]]),
        (VTK_QUAD, 4, [[0, 1, 2], [0, 2, 3]]),
        (VTK_POLYGON, 4, [[0, 1, 2], [0, 2, 3]]),
        (VTK_PIXEL, 4, [[0, 1, 3], [0, 3, 2]]),  # a pixel's corners run (0, 1, 3, 2) around it
    ):
        cells = np.flatnonzero((types == kind) & (size == n))
        corners = conn[offset[cells][:, None] + np.arange(n)]
        for p in pattern:
            tri.append(corners[:, p])
            index.append(cells)
    for cell in np.flatnonzero(types == VTK_STRIP):  # a strip's triangle k is (k, k+1, k+2), every other flipped
        s = conn[offset[cell] : offset[cell + 1]]
        for k in range(len(s) - 2):
            tri.append(s[[k, k + 1, k + 2]][None] if k % 2 == 0 else s[[k + 1, k, k + 2]][None])
            index.append(np.array([cell]))
    handled = np.isin(types, [VTK_TRIANGLE, VTK_QUAD, VTK_PIXEL, VTK_STRIP]) | ((types == VTK_POLYGON) & (size <= 4))
    other = ~handled & ~np.isin(types, list(VTK_IGNORED))
    if other.any():
        kind, n = int(types[other][0]), int(size[other][0])
        raise CaseError(
            field, f"{path.name} has cells of VTK type {kind} ({n} points), which are not read: export triangles"
        )
    t = np.concatenate(tri) if tri else np.zeros((0, 3), dtype=np.int64)
    cell = np.concatenate(index) if index else np.zeros(0, dtype=np.int64)
    groups, names = np.zeros(len(t), dtype=np.int64), ("surface",)
    if group is not None:
        if len(group) != len(offset) - 1:
            raise _Unread(f"VTK: the cell array of groups has {len(group)} values for {len(offset) - 1} cells")
        named = {i: str(s) for i, s in enumerate(stored)}
        groups, names = _group_ids([group], [(None, cell)], named)
    return points, t, groups, names


def _pyvista_arrays(path):
    """What :func:`_read_pyvista` needs of a VTK file, as plain arrays: cell types, offsets, connectivity,
    points, the first integer cell array naming groups (or None) and the ``group_names`` field array; or
    the reason it cannot be read (a string)."""
    import pyvista

    catcher = None
    try:
        with warnings.catch_warnings(), _quiet_vtk() as catcher:  # VTK's complaints come back as the reason
            warnings.simplefilter("ignore")
            with contextlib.redirect_stdout(io.StringIO()), contextlib.redirect_stderr(io.StringIO()):
                mesh = pyvista.read(path)  # for formats VTK lacks pyvista calls meshio, which prints and exits
            if isinstance(mesh, pyvista.MultiBlock):
                mesh = mesh.combine()
            grid = mesh if isinstance(mesh, pyvista.UnstructuredGrid) else mesh.cast_to_unstructured_grid()
            reason = _vtk_reason(catcher)
            if reason and catcher.error_events and grid.n_cells == 0:
                return f"VTK: {reason}"
            offset = grid.cell_offsets if hasattr(grid, "cell_offsets") else grid.offset
            keys = [
                k
                for k in grid.cell_data
                if GROUP_ARRAYS.search(k) and np.issubdtype(grid.cell_data[k].dtype, np.integer)
            ]
            stored = mesh.field_data["group_names"] if "group_names" in getattr(mesh, "field_data", {}) else []
            return (
                np.asarray(grid.celltypes, dtype=np.int64),
                np.asarray(offset, dtype=np.int64),
                np.asarray(grid.cell_connectivity, dtype=np.int64),
                np.asarray(grid.points, dtype=np.float64),
                np.asarray(grid.cell_data[keys[0]], dtype=np.int64).reshape(-1) if keys else None,
                [str(x) for x in np.atleast_1d(stored)],
            )
    except (Exception, SystemExit) as exc:  # noqa: BLE001 (VTK raises many kinds; meshio exits)
        reason = (_vtk_reason(catcher) if catcher is not None else "") or " ".join(str(exc).split())
        reason = re.sub(r"\s*\(0x[0-9a-fA-F]+\)", "", reason)[:120]
        return f"pyvista: {reason or type(exc).__name__}"


def _isolated(function, *args):
    """``function(*args)`` in a forked child process, its result sent back pickled; where the child dies of
    a signal (a C++ reader's segmentation fault or abort on a damaged file), the reason as a string.
    Without ``os.fork`` (not POSIX), called here."""
    import pickle
    import signal

    if not hasattr(os, "fork"):
        return function(*args)
    read_end, write_end = os.pipe()
    pid = os.fork()
    if pid == 0:  # the child: read, send, leave without running the parent's exit handlers
        code = 0
        try:
            os.close(read_end)
            with os.fdopen(write_end, "wb") as out:
                pickle.dump(function(*args), out, protocol=pickle.HIGHEST_PROTOCOL)
        except BaseException:  # noqa: BLE001 (anything: the parent reports an unreadable file)
            code = 1
        finally:
            os._exit(code)
    os.close(write_end)
    with os.fdopen(read_end, "rb") as inp:
        data = inp.read()
    _, status = os.waitpid(pid, 0)
    code = os.waitstatus_to_exitcode(status)
    if code < 0:
        name = signal.Signals(-code).name if -code in signal.Signals._value2member_map_ else str(-code)
        return f"VTK's reader crashed on it ({name}): a damaged file"
    if code != 0 or not data:
        return "VTK's reader failed on it"
    return pickle.loads(data)  # our own child's arrays, over a pipe only it writes


# ---------------------------------------------------------------------------------------------------------------
# writing
# ---------------------------------------------------------------------------------------------------------------


def write_surface(surface: Surface, path) -> None:
    """Write ``surface`` in the format of ``path``'s suffix, keeping the group names where the format can:
    ``.stl`` (ASCII, one solid per group), ``.obj`` (a ``g <name>`` per group), ``.vtk``/``.vtu``/``.vtp``
    (pyvista: cell array ``group``, field array ``group_names``), ``.msh`` (gmsh 2.2, physical groups
    ``1..n`` with names), anything else meshio writes (``.ply``: vertices and triangles only)."""
    path = Path(path)
    suffix = path.suffix.lower()
    v, t, g = surface.vertices, surface.triangles, surface.groups
    if suffix == ".stl":
        return write_stl(surface, path)
    if suffix == ".obj":
        with open(path, "w") as f:
            f.write("".join(f"v {a:.17g} {b:.17g} {c:.17g}\n" for a, b, c in v.tolist()))
            for k, name in enumerate(surface.names):
                f.write(f"g {name}\n" + "".join(f"f {a} {b} {c}\n" for a, b, c in (t[g == k] + 1).tolist()))
        return None
    if suffix in VTK_SUFFIXES:
        with contextlib.suppress(ImportError):
            import pyvista

            mesh = pyvista.PolyData(v, np.hstack([np.full((len(t), 1), 3), t]).ravel())
            mesh.cell_data["group"] = g.astype(np.int32)
            mesh.field_data["group_names"] = np.array(surface.names)
            if suffix == ".vtu":
                mesh = mesh.cast_to_unstructured_grid()
                mesh.field_data["group_names"] = np.array(surface.names)
            mesh.save(path)
            return None
    import meshio

    if suffix == ".msh":
        ids = (g + 1).astype(np.int32)
        fields = {name: np.array([k + 1, 2]) for k, name in enumerate(surface.names)}
        mesh = meshio.Mesh(
            v, [("triangle", t)], cell_data={"gmsh:physical": [ids], "gmsh:geometrical": [ids]}, field_data=fields
        )
        return meshio.write(path, mesh, file_format="gmsh22", binary=False)
    data = {} if suffix == ".ply" else {"group": [g.astype(np.int32)]}  # PLY: meshio writes no cell data
    return meshio.write(path, meshio.Mesh(v, [("triangle", t.astype(np.int32))], cell_data=data))
