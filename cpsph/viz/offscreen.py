"""pyvista configured to render with no display.

EGL (Mesa's ``libEGL`` with ``libgl1-mesa-dri``) is tried first through ``VTK_DEFAULT_OPENGL_WINDOW =
vtkEGLRenderWindow``; when it cannot open a context, OSMesa (``libosmesa6``, or the ``vtk-osmesa`` wheel)
is the fallback. ``CPSPH_VTK_WINDOW`` picks the window class explicitly. The choice must be made before
vtk is first imported, so call :func:`pyvista` before any other pyvista import.
"""

from __future__ import annotations

import os

WINDOWS = ("vtkEGLRenderWindow", "vtkOSOpenGLRenderWindow")  # EGL, then OSMesa


def _headless() -> bool:
    return not os.environ.get("DISPLAY") and not os.environ.get("WAYLAND_DISPLAY")


def pyvista(off_screen: bool | None = None):
    """The pyvista module, off-screen unless a display is present (``off_screen`` forces either way)."""
    if _headless() or off_screen:
        os.environ.setdefault("VTK_DEFAULT_OPENGL_WINDOW", os.environ.get("CPSPH_VTK_WINDOW") or WINDOWS[0])
    import pyvista as pv

    pv.OFF_SCREEN = _headless() if off_screen is None else off_screen
    return pv


def check() -> str:
    """Render one frame off-screen; returns the render window's class (raises when none can render)."""
    pv = pyvista(off_screen=True)
    p = pv.Plotter(off_screen=True, window_size=(64, 64))
    p.add_mesh(pv.Sphere())
    p.screenshot(None, return_img=True)
    name = p.render_window.GetClassName()
    p.close()
    return name
