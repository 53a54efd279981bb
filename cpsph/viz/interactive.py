"""Interactive exploration in Jupyter, static images everywhere else.

``explore(result)`` opens the 3-D explorer (:mod:`cpsph.viz.explore`: a live pyvista view through trame with
a draggable cutting plane, a time slider, the field and colour range, a probe's history and a line's
profile in linked plots); ``profiles(result, lines)`` gives the linked profile plots (time slider and field,
matplotlib). In a Jupyter kernel with ipywidgets they return widgets. With no front end (scripts, the
gallery's renders, tests, CI, ``CPSPH_HEADLESS=1``) the same calls return the static picture: an image
array (explore) or a matplotlib Figure (profiles). ``frontend=True``/``False`` forces either path.
"""

from __future__ import annotations

from .explore import Explorer, in_jupyter
from .sample import available_fields, lattice

__all__ = ["Explorer", "Profiles", "explore", "in_jupyter", "profiles"]


def _controls(result, field):
    import ipywidgets as w

    times = w.SelectionSlider(
        options=[(f"{t:g}", k) for k, t in enumerate(result.times)],
        value=len(result.times) - 1,
        description="t",
        continuous_update=False,
    )
    fields = w.Dropdown(options=list(available_fields(result)), value=field, description="field")
    times.add_class("cpsph-time")
    fields.add_class("cpsph-field")
    return times, fields


def _static_3d(result, k, field, view, **kw):
    from .render import render_box, render_points

    if lattice(result.x) is not None:
        return render_box(result, [result.times[k]], field=field, view=view, **kw)
    return render_points(result, [result.times[k]], field=field, **kw)


def explore(result, *, field: str = "T", view: str = "cutaway", frontend: bool | None = None, backend=None,
            **static):  # fmt: skip
    """The 3-D explorer of ``result`` (Jupyter: an :class:`~cpsph.viz.explore.Explorer`) or its static render
    at the last output (elsewhere).

    ``view`` is the initial cut: ``"cutaway"``/``"clip"``, ``"section"``/``"slice"`` or ``"surface"``/``"none"``.
    ``backend``: ``"trame"`` (the live view, default in a kernel with trame-pyvista), ``"static"`` (a picture
    redrawn at each change) or ``"none"`` (controls and plots only). ``static`` keywords go to
    :func:`cpsph.viz.render.render_box` (or ``render_points``) on the static path, e.g. ``filename="view.png"``.
    """
    if frontend is None:
        frontend = in_jupyter()
    if not frontend:
        return _static_3d(result, len(result.times) - 1, field, view, **static)
    return Explorer(result, field=field, view=view, backend=backend)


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
