"""Output: a run as an XDMF/HDF5 time series of its particles (ParaView, ``pyvista``) and its JSON summary.

The solver never picks an output format; this module is the one room that does (STYLE.md). meshio and h5py
load inside the functions, so ``import cpsph`` stays light.

Layout written by :func:`write_run` (or, one output time at a time as the run reaches it, by
:class:`SeriesWriter`) into ``out_dir``::

    <case>.xdmf         the time series (XDMF 3): a temporal collection of one grid of N vertex cells (one
                        per particle) per output time, each naming the same points and cells in <case>.h5
    <case>.h5           the points and cells
    <case>-<k>.h5       output k's point data (k = 0000, 0001, ...): T, and where the case has an exact or
                        reference solution T_exact and error = T - T_exact; the boundary: region (the
                        index of the particle's region in summary.json's names, -1 inside), normal
                        (3 components), area and flux (inward, W/m^2; NaN inside)
    summary.json        ``result.summary()`` (the ``cpsph run --json`` line)

Crash-safe: each ``.h5`` is written under a temporary name, fsynced and renamed; then the ``.xdmf``
index is rewritten the same way to list it. After a ``kill -9`` at any moment the index names only
complete files: every output time already reported reads back, a half-written one is never visible.

Read it back with :func:`read_run`, ``meshio.xdmf.TimeSeriesReader``, ``pyvista.get_reader`` (all times)
or ``pyvista.read`` (the first time): one UnstructuredGrid. ParaView 5.11's three XDMF readers (XDMF Reader,
Xdmf3ReaderS, Xdmf3ReaderT) give the same arrays and times (tests/test_paraview.py).
"""

from __future__ import annotations

import json
import os
from pathlib import Path

import numpy as np

from .files import commit, safe_stem, tmp_name, write_text_atomic


def point_data(result, k: int) -> dict:
    """The point data of output ``k``: ``T``, and ``T_exact`` and ``error`` where the exact field is known."""
    T = np.asarray(result.fields[k], dtype=float)
    data = {"T": T}
    exact = result.exact[k] if k < len(result.exact) else None
    if exact is not None:
        exact = np.asarray(exact, dtype=float)
        data["T_exact"] = exact
        data["error"] = T - exact
    b = getattr(result, "boundary", None)
    if b is not None:  # each boundary particle's region (-1 inside), normal, area and inward flux
        data["region"] = np.asarray(b["region"], dtype=np.int64)
        data["normal"] = np.asarray(b["normal"], dtype=float)
        data["area"] = np.asarray(b["area"], dtype=float)
        if k < len(result.boundary_flux):
            data["flux"] = np.asarray(result.boundary_flux[k], dtype=float)
        if "material" in b:  # each particle's material (index into summary.json's materials)
            data["material"] = np.asarray(b["material"], dtype=np.int64)
    return data


def _h5_write(path: Path, datasets: dict):
    import h5py  # lazy: an optional dependency (the `viz` extra)

    tmp = tmp_name(path)
    with h5py.File(tmp, "w") as f:
        for name, value in datasets.items():
            f.create_dataset(name, data=value)
    commit(tmp, path)


_XDMF_TYPES = {"f": "Float", "i": "Int", "u": "UInt"}


def _data_item(file: str, name: str, a: np.ndarray) -> str:
    dims = " ".join(str(d) for d in a.shape)
    return (
        f'<DataItem DataType="{_XDMF_TYPES[a.dtype.kind]}" Dimensions="{dims}" Format="HDF" '
        f'Precision="{a.dtype.itemsize}">{file}:/{name}</DataItem>'
    )


class SeriesWriter:
    """Append output times to ``out_dir/<case>.xdmf`` one at a time, crash-safely (see the module)."""

    def __init__(self, out_dir, name: str, x: np.ndarray):
        self.out = Path(out_dir)
        self.out.mkdir(parents=True, exist_ok=True)
        self.name = safe_stem(name)
        self.xdmf = self.out / f"{self.name}.xdmf"
        self.h5 = self.out / f"{self.name}.h5"
        x = np.ascontiguousarray(x, dtype=float)
        self.points, self.cells = x, np.arange(len(x), dtype=np.int64).reshape(-1, 1)
        _h5_write(self.h5, {"points": self.points, "cells": self.cells})
        self.grids = []
        self._write_index()

    def append(self, result, k: int):
        """Write output ``k`` of ``result`` (its own .h5, then the index); rewriting an output k replaces it."""
        data = point_data(result, k)
        file = f"{self.name}-{k:04d}.h5"
        _h5_write(self.out / file, data)
        attrs = "".join(
            f'<Attribute Name="{n}" AttributeType="{"Vector" if v.ndim == 2 else "Scalar"}" Center="Node">'
            f"{_data_item(file, n, v)}</Attribute>"
            for n, v in data.items()
        )
        # each time's grid names the points and cells itself (a few hundred bytes of XML, no data copied): meshio's
        # layout (a separate "mesh" grid XIncluded by every time) reads as a second, frozen block of all the
        # particles in ParaView's "XDMF Reader" (XDMF 2; also pyvista's reader), drawn over the series
        h5 = self.h5.name
        grid = (
            f'<Grid Name="t{k:04d}" GridType="Uniform"><Geometry GeometryType="XYZ">'
            f"{_data_item(h5, 'points', self.points)}</Geometry>"
            f'<Topology TopologyType="Polyvertex" NumberOfElements="{len(self.points)}">'
            f"{_data_item(h5, 'cells', self.cells)}</Topology>"
            f'<Time Value="{float(result.times[k])!r}" />{attrs}</Grid>'
        )
        del self.grids[k:]
        self.grids.append(grid)
        self._write_index()

    def _write_index(self):
        text = (
            '<?xml version="1.0"?>\n<Xdmf Version="3.0"><Domain>'
            '<Grid Name="TimeSeries_meshio" GridType="Collection" CollectionType="Temporal">'
            + "".join(self.grids)
            + "</Grid></Domain></Xdmf>\n"
        )
        write_text_atomic(self.xdmf, text)


def write_summary(result, out_dir, quantities=None) -> Path:
    """``out_dir/summary.json``: ``result.summary()`` with the run's ``quantities`` (default: those of
    :func:`cpsph.runner.quantities.evaluate`, none where they cannot be evaluated)."""
    from ..errors import CaseError
    from .quantities import evaluate

    data = result.summary()
    if quantities is None:
        try:
            quantities = evaluate(result)
        except CaseError:  # a point outside the part, a report.time the run did not reach: the caller says so
            quantities = None
    data["quantities"] = quantities
    summary = Path(out_dir) / "summary.json"
    write_text_atomic(summary, json.dumps(data) + "\n")
    return summary


def write_run(result, out_dir) -> dict:
    """Write ``out_dir/<case>.xdmf`` (+ ``.h5``) and ``out_dir/summary.json``; returns the paths written.

    The particles are vertex cells so that ParaView shows them with "Points" or "Point Gaussian" and
    filters (``Delaunay 3D``, ``Resample To Image``) apply directly. The XDMF names its HDF5 file
    relatively, so the pair can be moved together.
    """
    writer = SeriesWriter(out_dir, result.case.name, result.x)
    for k in range(len(result.times)):
        writer.append(result, k)
    summary = write_summary(result, out_dir)
    return {"xdmf": writer.xdmf, "h5": writer.h5, "summary": summary}


def read_run(path) -> dict:
    """Read a time series written by :func:`write_run`: ``{"x", "times", "point_data": [dict per time]}``."""
    import meshio

    path = Path(path)
    cwd = os.getcwd()
    os.chdir(path.parent)
    try:
        with meshio.xdmf.TimeSeriesReader(path.name) as reader:
            points, _cells = reader.read_points_cells()
            times, data = [], []
            for k in range(reader.num_steps):
                t, pd, _cd = reader.read_data(k)
                times.append(float(t))
                data.append({name: np.asarray(v) for name, v in pd.items()})
    finally:
        os.chdir(cwd)
    return {"x": np.asarray(points), "times": times, "point_data": data}


def write_particles(preview, out_dir) -> dict:
    """Write a case's particle set for ParaView before any run (``cpsph particles CASE --out DIR``):

    ``<case>-particles.vtu`` one vertex per particle with point data ``boundary`` (0/1), ``normal``,
    ``area``, ``volume``, ``region`` and ``face`` (indices into particles.json's names, -1 inside) and
    ``material``; ``<case>-patches.vtu`` one vertex per boundary patch (at its particle) with its
    ``normal``, ``area``, ``region``, ``face`` and ``particle``; ``particles.json`` the names and
    :meth:`cpsph.runner.preview.Preview.summary`. ParaView's Glyph filter on ``normal`` draws the normals.
    """
    import meshio

    out_dir = Path(out_dir)
    stem = safe_stem(preview.case.name)
    pt = preview.patches
    files = {
        "particles": (
            out_dir / f"{stem}-particles.vtu",
            preview.x,
            {
                "boundary": preview.boundary.astype(np.int8),
                "normal": preview.normal,
                "area": preview.area,
                "volume": preview.volume,
                "region": preview.region,
                "face": preview.face,
                "material": preview.material,
            },
        ),
        "patches": (
            out_dir / f"{stem}-patches.vtu",
            preview.x[pt["particle"]],
            {k: np.asarray(pt[k]) for k in ("normal", "area", "region", "face", "particle")},
        ),
    }
    written = {}
    for kind, (path, points, data) in files.items():
        cells = [("vertex", np.arange(len(points), dtype=np.int64).reshape(-1, 1))]
        tmp = tmp_name(path)
        meshio.write(tmp, meshio.Mesh(np.asarray(points, dtype=float), cells, point_data=data), file_format="vtu")
        commit(tmp, path)
        written[kind] = path
    summary = preview.summary()
    written["summary"] = out_dir / "particles.json"
    write_text_atomic(written["summary"], json.dumps(summary) + "\n")
    return written
