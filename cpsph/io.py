"""Output: a run as an XDMF/HDF5 time series of its particles (ParaView, ``pyvista``) and its JSON summary.

The solver never picks a file format; this module is the one room that does (STYLE.md). meshio and h5py
load inside the functions, so ``import cpsph`` stays light.

Layout written by :func:`write_run` into ``out_dir``::

    <case>.xdmf     the time series (XDMF 3): one grid of N vertex cells (one per particle), per output time
    <case>.h5       its heavy data: points, cells, and per time the point data
                    T, and where the case has an exact or reference solution T_exact and error = T - T_exact
    summary.json    ``result.summary()`` (the ``cpsph run --json`` line)

Read it back with :func:`read_run`, ``meshio.xdmf.TimeSeriesReader``, ``pyvista.get_reader`` (all times)
or ``pyvista.read`` (the first time).
"""

from __future__ import annotations

import json
import os
from pathlib import Path

import numpy as np


def point_data(result, k: int) -> dict:
    """The point data of output ``k``: ``T``, and ``T_exact`` and ``error`` where the exact field is known."""
    T = np.asarray(result.fields[k], dtype=float)
    data = {"T": T}
    exact = result.exact[k] if k < len(result.exact) else None
    if exact is not None:
        exact = np.asarray(exact, dtype=float)
        data["T_exact"] = exact
        data["error"] = T - exact
    return data


def write_run(result, out_dir) -> dict:
    """Write ``out_dir/<case>.xdmf`` (+ ``.h5``) and ``out_dir/summary.json``; returns the paths written.

    The particles are vertex cells so that ParaView shows them with "Points" or "Point Gaussian" and
    filters (``Delaunay 3D``, ``Resample To Image``) apply directly. The XDMF names its HDF5 file
    relatively, so the pair can be moved together.
    """
    import meshio  # lazy: an optional dependency (the `viz` extra)

    out = Path(out_dir)
    out.mkdir(parents=True, exist_ok=True)
    xdmf = out / f"{result.case.name}.xdmf"
    x = np.ascontiguousarray(result.x, dtype=float)
    cells = [("vertex", np.arange(len(x), dtype=np.int64).reshape(-1, 1))]
    cwd = os.getcwd()
    # meshio writes the .h5 beside the .xdmf, named relative to the working directory: write from out_dir
    os.chdir(out)
    try:
        with meshio.xdmf.TimeSeriesWriter(xdmf.name) as writer:
            writer.write_points_cells(x, cells)
            for k, t in enumerate(result.times):
                writer.write_data(float(t), point_data=point_data(result, k))
    finally:
        os.chdir(cwd)
    summary = out / "summary.json"
    summary.write_text(json.dumps(result.summary()) + "\n")
    return {"xdmf": xdmf, "h5": xdmf.with_suffix(".h5"), "summary": summary}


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
