"""pyvista renders, off-screen by default: box fields as ``ImageData``, sections, 3-D views, the cylinder.

A figure shows one or several output times side by side (one panel each) with one fixed isometric view
and by default one colour range shared by all panels, so a series compares; a labelled colour bar sits in
the last panel and each panel's title carries its time. ``clim="per-panel"`` gives each panel its own
range and its own colour bar instead, for times whose values differ by orders of magnitude (one shared
range would paint the early panels in one colour). Box lattices map onto ``pyvista.ImageData`` directly (no
interpolation); the cylinder's ring particles are interpolated onto a polar grid of the plane (with the
particles drawn over it), see :func:`cpsph.viz.sample.disk_section`.
"""

from __future__ import annotations

import numpy as np

from .offscreen import pyvista as _pyvista
from .sample import LABELS, available_fields, lattice, output_index, values

CMAP = "turbo"  # a perceptually ordered jet: the paper's figures use a rainbow map
PANEL = (420, 400)  # pixels per panel
PER_PANEL = "per-panel"  # clim: each panel its own range and colour bar


def to_image(result, k: int):
    """Output ``k`` of a box-lattice result as ``pyvista.ImageData`` with point data ``T`` (``T_exact``,
    ``error`` where known). Raises ValueError when the particles are not a full lattice."""
    pv = _pyvista()
    axes = lattice(result.x)
    if axes is None:
        raise ValueError(f"{result.case.name}: the particles are not a box lattice; render them as points")
    spacing = [float(a[1] - a[0]) if len(a) > 1 else 1.0 for a in axes]
    grid = pv.ImageData(
        dimensions=[len(a) for a in axes], spacing=spacing, origin=[float(a[0]) for a in axes]
    )  # VTK's point order is x fastest, as the lattice's
    for name in available_fields(result):
        grid.point_data[name] = values(result, k, name)
    return grid


def to_points(result, k: int):
    """Output ``k`` as ``pyvista.PolyData`` of the particles, any layout."""
    pv = _pyvista()
    cloud = pv.PolyData(np.asarray(result.x, float))
    for name in available_fields(result):
        cloud.point_data[name] = values(result, k, name)
    return cloud


def colour_limits(result, ks, field: str) -> tuple[float, float]:
    """The range of ``field`` over outputs ``ks`` (symmetric about 0 for the error)."""
    lo = min(float(np.min(values(result, k, field))) for k in ks)
    hi = max(float(np.max(values(result, k, field))) for k in ks)
    if field == "error":
        m = max(abs(lo), abs(hi)) or 1.0
        return (-m, m)
    return (lo, hi) if hi > lo else (lo - 0.5, hi + 0.5)


def panel_limits(result, ks, field: str, clim=None) -> tuple[list, bool]:
    """The colour range of each panel, and whether they differ: ``clim`` given, the range over all panels
    (``None``), or each panel's own (``"per-panel"``)."""
    if isinstance(clim, str):
        if clim != PER_PANEL:
            raise ValueError(f"clim must be (low, high), None or {PER_PANEL!r}, got {clim!r}")
        return [colour_limits(result, [k], field) for k in ks], True
    shared = tuple(clim) if clim is not None and len(clim) else colour_limits(result, ks, field)
    return [shared] * len(ks), False


def _bar(label: str, j: int, per_panel: bool) -> dict:
    """The colour bar of panel ``j``: pyvista shares a bar between meshes of the same title, so per-panel
    bars get titles made distinct by trailing spaces (drawn the same)."""
    return _bar_args(label + " " * j if per_panel else label)


def _times(result, times):
    if times is None:
        return list(range(len(result.times)))
    times = [times] if np.isscalar(times) else times
    return [output_index(result, t) for t in times]


def _plotter(pv, panels: int, window_size):
    size = window_size or (PANEL[0] * panels, PANEL[1])
    p = pv.Plotter(shape=(1, panels), off_screen=pv.OFF_SCREEN, window_size=list(size), border=False)
    p.set_background("white")
    return p


def _bar_args(label):
    return {
        "title": label,
        "vertical": True,
        "color": "black",
        "title_font_size": 16,
        "label_font_size": 13,
        "fmt": "%.3g",
        "position_x": 0.84,
        "position_y": 0.12,
        "height": 0.7,
        "width": 0.07,
    }


def _shading(view: str) -> dict:
    """Flat colours on a section (they read against the colour bar); soft light on a 3-D view."""
    if view == "section":
        return {"lighting": False}
    return {"ambient": 0.45, "diffuse": 0.55, "specular": 0.0}


def _finish(p, filename):
    p.link_views()
    img = p.screenshot(str(filename) if filename else None, return_img=True)
    p.close()
    return img


def box_mesh(grid, view: str, section=("x", 0.5)):
    """What a panel of ``render_box`` shows: ``"surface"`` (the box), ``"cutaway"`` (the box with the
    octant at its upper corner removed, to see inside) or ``"section"`` (the plane ``axis = value``)."""
    if view == "surface":
        return grid.extract_surface(algorithm="dataset_surface")
    if view == "section":
        axis, at = section
        origin = list(grid.center)
        origin["xyz".index(axis)] = at
        return grid.slice(normal=axis, origin=origin)
    if view == "cutaway":
        b = grid.bounds
        centre = grid.center
        octant = [centre[0], b[1] + 1, b[2] - 1, centre[1], centre[2], b[5] + 1]
        return grid.clip_box(octant, invert=True).extract_surface(algorithm="dataset_surface")
    raise ValueError(f"unknown view {view!r}; known: surface, cutaway, section")


def render_box(
    result,
    times=None,
    *,
    field: str = "T",
    view: str = "cutaway",
    section=("x", 0.5),
    clim=None,
    cmap: str = CMAP,
    scalar_bar: bool = True,
    label: str | None = None,
    filename=None,
    window_size=None,
):
    """Render a box-lattice result at ``times`` (default: every output), one panel per time.

    ``view``: ``"surface"``, ``"cutaway"`` or ``"section"`` (with ``section = (axis, value)``); ``clim``:
    ``(low, high)``, default the range over the panels, or ``"per-panel"`` (each panel its own range, with
    its own colour bar). Writes ``filename`` (PNG) when given; returns the image as an ``(height, width, 3)``
    uint8 array.
    """
    pv = _pyvista()
    ks = _times(result, times)
    limits, per_panel = panel_limits(result, ks, field, clim)
    label = label or LABELS[field]
    p = _plotter(pv, len(ks), window_size)
    for j, k in enumerate(ks):
        p.subplot(0, j)
        grid = to_image(result, k)
        mesh = box_mesh(grid, view, section)
        last = j == len(ks) - 1
        p.add_mesh(
            mesh,
            scalars=field,
            clim=limits[j],
            cmap=cmap,
            show_scalar_bar=scalar_bar and (last or per_panel),
            scalar_bar_args=_bar(label, j, per_panel),
            **_shading(view),
        )
        p.add_mesh(grid.outline(), color="black", line_width=1)
        p.add_text(f"t = {result.times[k]:g}", position="upper_edge", font_size=12, color="black")
        p.add_axes(color="black", line_width=2)
        p.view_isometric()
        p.camera.zoom(0.8 if per_panel and scalar_bar else 0.95)  # room for every panel's bar
    return _finish(p, filename)


def render_points(
    result, times=None, *, field="T", clim=None, cmap=CMAP, scalar_bar=True, label=None, filename=None, window_size=None
):
    """The particles as points (any layout, e.g. the cylinder's rings), one panel per time (``clim`` as in
    :func:`render_box`)."""
    pv = _pyvista()
    ks = _times(result, times)
    limits, per_panel = panel_limits(result, ks, field, clim)
    p = _plotter(pv, len(ks), window_size)
    for j, k in enumerate(ks):
        p.subplot(0, j)
        p.add_mesh(
            to_points(result, k),
            scalars=field,
            clim=limits[j],
            cmap=cmap,
            point_size=4,
            render_points_as_spheres=True,
            show_scalar_bar=scalar_bar and (j == len(ks) - 1 or per_panel),
            scalar_bar_args=_bar(label or LABELS[field], j, per_panel),
        )
        p.add_text(f"t = {result.times[k]:g}", position="upper_edge", font_size=12, color="black")
        p.view_isometric()
    return _finish(p, filename)


def render_cylinder_section(
    result,
    times=None,
    *,
    z: float = 1.0,
    field: str = "T",
    clim=None,
    cmap: str = CMAP,
    scalar_bar: bool = True,
    particles: bool = True,
    label: str | None = None,
    filename=None,
    window_size=None,
):
    """The x-y section nearest ``z`` of a cylinder result, seen from above, one panel per time.

    The layer's particles are interpolated onto a polar grid; ``particles=True`` draws them on top (the
    rings of the paper's non-uniform layout). ``clim`` as in :func:`render_box` (the ranges are those of the
    whole field at each time).
    """
    from .sample import disk_section

    pv = _pyvista()
    ks = _times(result, times)
    limits, per_panel = panel_limits(result, ks, field, clim)
    p = _plotter(pv, len(ks), window_size)
    for j, k in enumerate(ks):
        p.subplot(0, j)
        X, Y, V, xy = disk_section(result, k, z, field)
        mesh = pv.StructuredGrid(X, Y, np.zeros_like(X))
        mesh.point_data[field] = V.ravel(order="F")
        p.add_mesh(
            mesh,
            scalars=field,
            clim=limits[j],
            cmap=cmap,
            show_scalar_bar=scalar_bar and (j == len(ks) - 1 or per_panel),
            scalar_bar_args=_bar(label or LABELS[field], j, per_panel),
            lighting=False,
        )
        if particles:
            dots = pv.PolyData(np.column_stack([xy, np.full(len(xy), 1e-3)]))
            p.add_mesh(dots, color="black", point_size=2.5, render_points_as_spheres=True)
        p.add_text(f"z = {z:g}, t = {result.times[k]:g}", position="upper_edge", font_size=12, color="black")
        p.view_xy()
        p.camera.zoom(0.95)
    return _finish(p, filename)


def render_particles(
    found, *, field="region", clip="x", normals=True, cmap=None, filename=None, window_size=(720, 560), title=None
):
    """A case's particle set before any run (:func:`cpsph.runner.preview.preview`): the particles coloured by
    ``field`` (``region``, ``face``, ``material``, ``volume``, ``area`` or ``boundary``), cut by the plane
    through the centre normal to ``clip`` (``None``: no cut) to show the interior, the boundary particles'
    normals as arrows (``normals``). Regions, faces and materials get one colour each, with their names."""
    pv = _pyvista()
    x = np.asarray(found.x, float)
    keep = np.ones(len(x), dtype=bool)
    if clip is not None:
        a = "xyz".index(clip)
        keep = x[:, a] <= 0.5 * (x[:, a].min() + x[:, a].max()) + 1e-9 * found.d0
    values = {
        "region": found.region, "face": found.face, "material": found.material, "volume": found.volume,
        "area": found.area, "boundary": found.boundary.astype(float),
    }[field]  # fmt: skip
    names = {"region": found.region_names, "face": found.face_names, "material": found.material_names}.get(field)
    p = pv.Plotter(off_screen=pv.OFF_SCREEN, window_size=list(window_size))
    p.set_background("white")
    if names is not None:  # categories: one colour each ("inside" for -1), with a legend
        from matplotlib import colormaps

        palette = colormaps[cmap or "tab10"].colors
        legend = []
        for code in np.unique(values[keep]):
            label = "inside" if code < 0 else names[code]
            colour = (0.6, 0.6, 0.6) if code < 0 else palette[code % len(palette)][:3]
            part = pv.PolyData(x[keep & (values == code)])
            p.add_mesh(part, color=colour, point_size=6, render_points_as_spheres=True)
            legend.append([label, colour])
        p.add_legend(legend, bcolor="white", face="circle", size=(0.22, 0.05 * len(legend) + 0.04))
    else:
        cloud = pv.PolyData(x[keep])
        cloud.point_data[field] = np.asarray(values, float)[keep]
        p.add_mesh(
            cloud, scalars=field, cmap=cmap or CMAP, point_size=6, render_points_as_spheres=True,
            scalar_bar_args=_bar_args(field),
        )  # fmt: skip
    if normals:
        on = keep & found.boundary
        arrows = pv.PolyData(x[on])
        arrows.point_data["normal"] = found.normal[on]
        p.add_mesh(arrows.glyph(orient="normal", scale=False, factor=0.8 * found.d0), color="black", opacity=0.6)
    p.add_text(title or f"{found.case.name}: {found.N} particles", position="upper_edge", font_size=12, color="black")
    p.view_isometric()
    img = p.screenshot(str(filename) if filename else None, return_img=True)
    p.close()
    return img
