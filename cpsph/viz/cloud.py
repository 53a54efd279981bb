"""Any values at the particles (a field, another method's field sampled at them, their difference) as
spheres off-screen, from a camera aimed at a point: the panels where two methods' fields on a part are set
side by side, each with its own colour range.

:func:`cpsph.viz.render.render_particles` draws a particle set by region, face or material before a run,
from the isometric view; here the values are the caller's and the view is a direction from a centre, so
that one part is seen from above and from below alike.
"""

from __future__ import annotations

import numpy as np

from .offscreen import pyvista as _pyvista


def camera(centre, direction, distance: float, up=(0.0, 0.0, 1.0)) -> list:
    """A pyvista camera position ``[eye, focus, up]``: the eye at ``distance`` from ``centre`` along the unit
    vector of ``direction``, looking at ``centre``."""
    c = np.asarray(centre, float)
    d = np.asarray(direction, float)
    return [tuple(c + distance * d / np.linalg.norm(d)), tuple(c), tuple(float(u) for u in up)]


def render_values(x, values, clim, title: str, cmap: str, camera_position, *, label: str = "T (C)",
                  window_size=(620, 520), point_size: int = 7, filename=None):  # fmt: skip
    """The particles ``x`` (N, 3) as spheres coloured by ``values`` (N,) in the range ``clim`` with the map
    ``cmap``, a vertical colour bar named ``label`` (two decimals), ``title`` on the upper edge, seen from
    ``camera_position`` (:func:`camera`): the image as an array (and a PNG at ``filename`` when given)."""
    pv = _pyvista()
    p = pv.Plotter(off_screen=pv.OFF_SCREEN, window_size=list(window_size))
    p.set_background("white")
    cloud = pv.PolyData(np.asarray(x, float))
    cloud.point_data[label] = np.asarray(values, float)
    p.add_mesh(cloud, scalars=label, clim=clim, cmap=cmap, point_size=point_size, render_points_as_spheres=True,
               scalar_bar_args={"title": label, "vertical": True, "color": "black", "fmt": "%.2f",
                                "label_font_size": 12, "position_x": 0.8, "position_y": 0.12, "height": 0.7,
                                "width": 0.07})  # fmt: skip
    p.add_text(title, position="upper_edge", font_size=11, color="black")
    p.camera_position = camera_position
    img = p.screenshot(str(filename) if filename else None, return_img=True)
    p.close()
    return img
