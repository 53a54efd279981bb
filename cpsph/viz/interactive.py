"""Interactive exploration in Jupyter, static images everywhere else.

``explore(result)`` opens a 3-D view (particles, box cut-away or section) with a time slider over the stored
outputs and a choice of field (``T``, ``T_exact``, ``error``); ``profiles(result, lines)`` gives the linked
profile plots (same slider and field, matplotlib). In a Jupyter kernel with ipywidgets they return an
``ipywidgets.VBox``; the 3-D view is pyvista's Jupyter backend (``trame`` when installed, else its
``static`` backend: a picture redrawn at each change). With no front end (scripts, the gallery's renders,
tests, CI) the same calls return the static picture: an image array (explore) or a matplotlib Figure
(profiles). ``frontend=True``/``False`` forces either path.
"""

from __future__ import annotations

from ..config import env
from .sample import available_fields, lattice


def in_jupyter() -> bool:
    """True inside a Jupyter kernel with ipywidgets importable, unless ``CPSPH_HEADLESS=1``.

    Headless execution (``make gallery``, the tests: :mod:`cpsph.viz.notebook` sets it) takes the static
    path: a cell that displays ipywidgets can leave nbclient waiting for a reply forever (jupyter/nbclient#312;
    seen here twice), and there is nobody to move a slider anyway.
    """
    if env("CPSPH_HEADLESS") == "1":
        return False
    try:
        from IPython import get_ipython

        shell = get_ipython()
        if shell is None or not hasattr(shell, "kernel"):
            return False
        import ipywidgets  # noqa: F401
    except ImportError:
        return False
    return True


def _controls(result, field):
    import ipywidgets as w

    times = w.SelectionSlider(
        options=[(f"{t:g}", k) for k, t in enumerate(result.times)],
        value=len(result.times) - 1,
        description="t",
        continuous_update=False,
    )
    fields = w.Dropdown(options=list(available_fields(result)), value=field, description="field")
    return times, fields


def _static_3d(result, k, field, view, **kw):
    from .render import render_box, render_points

    if lattice(result.x) is not None:
        return render_box(result, [result.times[k]], field=field, view=view, **kw)
    return render_points(result, [result.times[k]], field=field, **kw)


class Explorer:
    """The widget behind :func:`explore`: ``.widget`` (a VBox), ``.times``, ``.fields`` and ``.update()``."""

    def __init__(self, result, field="T", view="cutaway", backend=None):
        import ipywidgets as w

        self.result, self.view = result, view
        self.backend = backend or _backend()
        self.times, self.fields = _controls(result, field)
        # the static backend draws into an Image widget (a PNG), not display() into an Output widget: an
        # Output widget's clear_output(wait=True) under nbclient/nbconvert can leave execution waiting forever
        self.output = w.Image(format="png") if self.backend == "static" else w.Output()
        self.widget = w.VBox([w.HBox([self.times, self.fields]), self.output])
        self.times.observe(lambda _change: self.update(), names="value")
        self.fields.observe(lambda _change: self.update(), names="value")
        self.update()

    def plotter(self):
        """A pyvista Plotter of the current time and field (not shown)."""
        from .offscreen import pyvista
        from .render import CMAP, box_mesh, colour_limits, to_image, to_points

        pv = pyvista()
        r, k, field = self.result, self.times.value, self.fields.value
        clim = colour_limits(r, range(len(r.times)), field)  # fixed over the slider: the series compares
        p = pv.Plotter(notebook=self.backend != "none", off_screen=pv.OFF_SCREEN or self.backend == "static")
        if lattice(r.x) is not None:
            grid = to_image(r, k)
            p.add_mesh(box_mesh(grid, self.view), scalars=field, clim=clim, cmap=CMAP)
            p.add_mesh(grid.outline(), color="black")
        else:
            p.add_mesh(to_points(r, k), scalars=field, clim=clim, cmap=CMAP, point_size=5)
        p.add_text(f"{r.case.name}: {field}, t = {r.times[k]:g}", font_size=10)
        p.view_isometric()
        return p

    def update(self):
        from IPython.display import display

        if self.backend == "static":
            import io

            import matplotlib.image

            p = self.plotter()
            image = p.screenshot(return_img=True)
            p.close()
            buf = io.BytesIO()
            matplotlib.image.imsave(buf, image, format="png")
            self.output.value = buf.getvalue()
            return
        self.output.clear_output(wait=True)
        with self.output:
            display(self.plotter().show(jupyter_backend=self.backend, return_viewer=True))

    def _ipython_display_(self):
        from IPython.display import display

        display(self.widget)


def _backend() -> str:
    try:
        import trame  # noqa: F401

        return "trame"
    except ImportError:
        return "static"


def explore(result, *, field: str = "T", view: str = "cutaway", frontend: bool | None = None, **static):
    """An interactive 3-D view of ``result`` (Jupyter) or its static render at the last output (elsewhere).

    ``static`` keywords go to :func:`cpsph.viz.render.render_box` (or ``render_points``) on the static path,
    e.g. ``filename="view.png"``.
    """
    if frontend is None:
        frontend = in_jupyter()
    if not frontend:
        return _static_3d(result, len(result.times) - 1, field, view, **static)
    return Explorer(result, field=field, view=view)


class Profiles:
    """The widget behind :func:`profiles`: ``.widget``, ``.times``, ``.fields``, ``.figure`` and ``.update()``."""

    def __init__(self, result, lines, field="T", coord="s"):
        import ipywidgets as w

        self.result, self.lines, self.coord = result, lines, coord
        self.times, self.fields = _controls(result, field)
        # the figure as a PNG in an Image widget, not display() into an Output widget: an Output widget's
        # clear_output(wait=True) under nbclient/nbconvert can leave the execution waiting forever
        self.image = w.Image(format="png")
        self.figure = None
        self.widget = w.VBox([w.HBox([self.times, self.fields]), self.image])
        self.times.observe(lambda _change: self.update(), names="value")
        self.fields.observe(lambda _change: self.update(), names="value")
        self.update()

    def update(self):
        import io

        import matplotlib.pyplot as plt

        if self.figure is not None:
            plt.close(self.figure)
        self.figure = _profile_figure(self.result, self.lines, self.times.value, self.fields.value, self.coord)
        buf = io.BytesIO()
        self.figure.savefig(buf, format="png", dpi=80)
        self.image.value = buf.getvalue()

    def _ipython_display_(self):
        from IPython.display import display

        display(self.widget)


def _profile_figure(result, lines, k, field, coord):
    from .curves import _axes, profile_plot
    from .sample import LABELS, along_line

    if field == "T":
        return profile_plot(result, lines, [result.times[k]], coord=coord)
    fig, ax = _axes(None)
    for p0, p1, name in lines:
        s, v = along_line(result, k, p0, p1, name=field)
        ax.plot(s, v, "o-", mfc="none", ms=4, label=name)
    ax.set_xlabel("distance along the line")
    ax.set_ylabel(LABELS[field])
    ax.set_title(f"t = {result.times[k]:g}")
    ax.grid(alpha=0.3)
    ax.legend(fontsize=8)
    return fig


def profiles(result, lines, *, field: str = "T", coord: str = "s", frontend: bool | None = None, filename=None):
    """Linked profile plots along ``lines`` (``[(p0, p1, label), ...]``) with a time slider and field choice
    (Jupyter), or the matplotlib Figure at every output (elsewhere; ``filename`` writes it)."""
    if frontend is None:
        frontend = in_jupyter()
    if not frontend:
        from .curves import profile_plot

        return profile_plot(result, lines, coord=coord, filename=filename)
    return Profiles(result, lines, field=field, coord=coord)
