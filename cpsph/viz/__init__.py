"""Pictures of runs: pyvista off-screen renders, matplotlib curves, interactive views (all imports lazy).

The viz room reads :class:`cpsph.Result` objects (or arrays) and never runs the solver. Every module
here imports pyvista, vtk, matplotlib or ipywidgets inside its functions only, so importing
``cpsph.viz`` is as light as importing ``cpsph``.

- :mod:`cpsph.viz.offscreen`: the pyvista module configured for rendering with no display (EGL, OSMesa).
- :mod:`cpsph.viz.sample`: fields on lattices, lines and sections (numpy and scipy only).
- :mod:`cpsph.viz.render`: box fields as ``pyvista.ImageData``, sections and 3-D renders, the cylinder's
  x-y section, a case's particle set before a run; fixed views and colour limits per figure.
- :mod:`cpsph.viz.curves`: profiles with numeric markers against the exact line, log-log E2 with a
  slope-2 guide.
- :mod:`cpsph.viz.interactive`: ``explore(result)`` and ``profiles(result)``, widgets in Jupyter, static
  images elsewhere.
- :mod:`cpsph.viz.gallery`: figure records, ``gallery/README.md`` and the tables.
"""

from .curves import e2_plot, profile_plot, radial_plot
from .interactive import explore, profiles
from .render import render_box, render_cylinder_section, render_particles, to_image

__all__ = [
    "e2_plot",
    "explore",
    "profile_plot",
    "profiles",
    "radial_plot",
    "render_box",
    "render_cylinder_section",
    "render_particles",
    "to_image",
]
