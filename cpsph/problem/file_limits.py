"""Declared counts against a file's size: a surface file's header says how many vertices, cells or values
follow, and a reader allocates that many before it reads them. A count that the file's bytes cannot hold
(a 200-byte PLY declaring 10^9 vertices) is refused here, in one line, before any reader runs."""

from __future__ import annotations

import mmap
import re
from pathlib import Path

import numpy as np

from ..errors import CaseError

COMPRESSED = 10_000  # at most this many bytes of data per byte of a compressed VTK XML file (zlib: 1032)

PLY_SIZES = {
    **dict.fromkeys(("char", "uchar", "int8", "uint8"), 1),
    **dict.fromkeys(("short", "ushort", "int16", "uint16"), 2),
    **dict.fromkeys(("int", "uint", "int32", "uint32", "float", "float32"), 4),
    **dict.fromkeys(("double", "float64"), 8),
}
LEGACY_COUNTS = re.compile(  # keyword, its counts (legacy VTK: every header line starts with its keyword)
    rb"^[ \t]*(POINTS|POLYGONS|CELLS|LINES|VERTICES|TRIANGLE_STRIPS|CELL_TYPES|POINT_DATA|CELL_DATA|DIMENSIONS"
    rb"|LOOKUP_TABLE[ \t]+\S+|SCALARS[ \t]+\S+[ \t]+\w+|FIELD[ \t]+\S+|[A-Za-z_][^\s]*(?=(?:[ \t]+\d+){2}[ \t]+[A-Za-z]))"
    rb"((?:[ \t]+\d+)+)",
    re.MULTILINE,
)
XML_COUNTS = re.compile(rb"""\b(NumberOf\w+|WholeExtent|Extent)\s*=\s*["']([-\d \t]+)["']""")
GMSH_COUNTS = re.compile(
    rb"^\$(Nodes|Elements|Entities|PhysicalNames)[ \t]*\r?\n[ \t]*(\d+(?:[ \t]+\d+)?)", re.MULTILINE
)


def check_declared(path, field: str = "domain.file") -> None:
    """Refuse ``path`` when its header declares more points, cells or values than its size can hold.

    Every declared value takes at least one byte of the file (a compressed VTK XML file: at most
    :data:`COMPRESSED` values per byte), so a count above that is a damaged or hostile header; it is
    refused here, before a reader allocates for it. PLY headers are parsed exactly (per element, the
    least bytes an element takes in its format).
    """
    path = Path(path)
    size = path.stat().st_size
    with open(path, "rb") as fh, mmap.mmap(fh.fileno(), 0, access=mmap.ACCESS_READ) as data:
        head = data[:4096]
        if head.startswith(b"ply"):
            return _check_ply(data, size, path.name, field)
        declared = []  # (what, values)
        if head.lstrip().startswith(b"# vtk DataFile"):
            largest = 0
            for match in LEGACY_COUNTS.finditer(data):
                word = match.group(1).split()[0].decode("ascii", "replace")
                numbers = [int(x) for x in match.group(2).split()]
                if word in ("POINTS", "POINT_DATA", "CELL_DATA", "CELL_TYPES"):
                    largest = max(largest, numbers[0])
                values = {
                    "POINTS": 3 * numbers[0],
                    "DIMENSIONS": int(np.prod(numbers, dtype=object)),
                    "LOOKUP_TABLE": 4 * numbers[0],
                    "SCALARS": numbers[0] * largest,
                    "FIELD": numbers[0],
                }.get(word, sum(numbers) if word in ("POLYGONS", "CELLS", "LINES", "VERTICES", "TRIANGLE_STRIPS")
                      else int(np.prod(numbers, dtype=object)))  # fmt: skip
                declared.append((f"{word} {' '.join(map(str, numbers))}", values))
            per_byte = 1
        elif b"<VTKFile" in head:
            per_byte = COMPRESSED if re.search(rb"""compressor\s*=\s*["']\w""", head) else 1
            counts, components = [], [1]
            for match in XML_COUNTS.finditer(data):
                word = match.group(1).decode()
                numbers = [int(x) for x in match.group(2).split() if x.lstrip(b"-").isdigit()]
                if not numbers:
                    continue
                if word == "NumberOfComponents":
                    components.append(numbers[0])
                elif word.endswith("Extent") and len(numbers) == 6:
                    lo, hi = numbers[0::2], numbers[1::2]
                    n = int(np.prod([max(b - a + 1, 0) for a, b in zip(lo, hi)], dtype=object))
                    counts.append(n)
                    declared.append((f'{word}="{" ".join(map(str, numbers))}"', n))
                elif word.startswith("NumberOf"):
                    n = numbers[0] * (3 if word == "NumberOfPoints" else 1)
                    counts.append(numbers[0])
                    declared.append((f'{word}="{numbers[0]}"', n))
            if counts:
                declared.append((f'NumberOfComponents="{max(components)}"', max(components) * max(counts)))
        elif head.startswith(b"$MeshFormat"):
            for match in GMSH_COUNTS.finditer(data):
                numbers = [int(x) for x in match.group(2).split()]
                declared.append((f"${match.group(1).decode()} {' '.join(map(str, numbers))}", sum(numbers)))
            per_byte = 1
        else:
            return None
    for what, values in declared:
        if values > per_byte * size:
            raise CaseError(
                field,
                f"{path.name} declares {what} ({values:.3g} values) in {size} bytes: a damaged or truncated file; "
                "export it again",
            )
    return None


def _check_ply(data, size, name, field):
    """A PLY header's elements against the bytes after it (ASCII: at least 2 characters a value; binary:
    the properties' sizes, a list's count alone)."""
    end = data.find(b"end_header", 0, 1 << 20)
    if end < 0:
        raise CaseError(field, f"{name} is not a PLY file: no end_header in its first megabyte")
    body = size - data.find(b"\n", end) - 1
    fmt, elements = None, []  # (name, count, least bytes per element)
    for raw in data[:end].split(b"\n"):
        words = raw.decode("ascii", "replace").split()
        if not words:
            continue
        if words[0] == "format" and len(words) >= 2:
            fmt = words[1]
        elif words[0] == "element" and len(words) >= 3:
            if not words[2].isdigit():
                raise CaseError(field, f"{name}: element {words[1]} has the count {words[2]!r}, not a number")
            elements.append([words[1], int(words[2]), 0])
        elif words[0] == "property" and elements:
            kind = words[2] if len(words) >= 3 and words[1] == "list" else words[1] if len(words) >= 2 else ""
            elements[-1][2] += 2 if fmt == "ascii" else PLY_SIZES.get(kind, 1)
    need = sum(count * max(least, 1) for _, count, least in elements)
    if need > body:
        what = ", ".join(f"{count} {element}" for element, count, _ in elements)
        raise CaseError(
            field,
            f"{name} declares {what} elements, at least {need:.3g} bytes, but holds {max(body, 0)} bytes after its "
            "header: a damaged or truncated file; export it again",
        )
