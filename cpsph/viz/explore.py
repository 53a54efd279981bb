"""The 3-D explorer of a run in Jupyter: a live pyvista view with a cutting plane, a probe and a line.

:class:`Explorer` (what :func:`cpsph.viz.explore` returns in a notebook) is an ``ipywidgets.VBox``: the
time slider over the stored outputs, the field (``T``, ``T_exact``, ``error`` where the run has an exact or
reference solution) or a boundary quantity (``flux`` or ``region`` on the boundary particles, where the run
has boundary reports; it replaces the volume field while chosen), the
colour range (``fixed`` over all outputs, so a series compares, or ``per time``), the cut (``clip``: the
part behind the plane, ``slice``: the plane itself, ``none``) with its normal axis and position; the 3-D
view; and two linked matplotlib plots: the temperature history at a probe point and the profile along a
line at the current time, each beside the exact solution where there is one (:mod:`cpsph.viz.probe`).

The view is pyvista's trame backend in its ``server`` mode: VTK renders in the kernel (off-screen, EGL,
:mod:`cpsph.viz.offscreen`) and the browser shows the image stream in an iframe and sends the mouse
back. Server rendering is what makes VTK's own widgets work in the page: the plane is a VTK plane widget
the user drags (it moves the position slider), the line a VTK line widget with two handles (it fills the
line's end points), and a right click on the part picks the probe point; in client rendering (vtk.js) those
widgets are inert. It also needs no WebGL in the browser, so a headless Chromium shows it too. Every
control is also an ipywidget with a CSS class (``cpsph-time``, ``cpsph-field``, ``cpsph-boundary``, ``cpsph-clim``, ``cpsph-part-only``,
``cpsph-cut``, ``cpsph-plane-axis``, ``cpsph-plane``, ``cpsph-probe-x|y|z``, ``cpsph-line-a|b``; the view
``cpsph-view``, the plots ``cpsph-history``, ``cpsph-profile``, a one-line state ``cpsph-status``), so a
test or a script moves it the way a hand would.

Without trame (or outside a kernel) the view is the ``static`` backend: the same scene rendered off-screen
into an ``Image`` widget at each change; ``backend="none"`` keeps only the state and the plots (tests).
"""

from __future__ import annotations

import numpy as np

from ..config import env
from .sample import FIELDS, LABELS, lattice
from .views import explore_fields, field_limits, field_values, fmt_point, parse_point, region_colours, region_names

AXES = "xyz"
CUTS = ("clip", "slice", "none")
CLIM_MODES = ("fixed", "per time")
BOUNDARY_FIELDS = ("flux", "region")
VIEWS = {"cutaway": "clip", "section": "slice", "surface": "none", "clip": "clip", "slice": "slice", "none": "none"}
WINDOW = (680, 440)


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


def default_backend() -> str:
    """``"trame"`` in a Jupyter kernel with trame-pyvista installed, else ``"static"``."""
    if not in_jupyter():
        return "static"
    try:
        import trame_pyvista  # noqa: F401
    except ImportError:
        return "static"
    return "trame"


class Explorer:
    """The widget behind :func:`cpsph.viz.explore` in Jupyter; see the module's docstring.

    State: ``k`` (output index), ``field``, ``clim_mode``, ``cut``, ``axis``, ``position``, ``probe_point``,
    ``line``; the linked data: ``probe_values``/``probe_exact`` (per output) and ``profile_s``,
    ``profile_values``, ``profile_exact`` (at the current time); ``clim()`` the colour range shown.
    """

    def __init__(self, result, field: str = "T", view: str = "cutaway", backend: str | None = None,
                 window_size=WINDOW, plots: bool = True):  # fmt: skip
        import ipywidgets as w

        self.result = r = result
        self.plots = plots  # the probe and the line, their marks and linked plots (the case explorer has none)
        self._probe_key = None
        self.backend = backend or default_backend()
        self.window_size = tuple(window_size)
        self._live = self.view = None
        self._busy = False
        x = np.asarray(r.x, dtype=float)
        self.lo, self.hi = x.min(axis=0), x.max(axis=0)
        centre = 0.5 * (self.lo + self.hi)
        long = int(np.argmax(self.hi - self.lo))
        a, b = centre.copy(), centre.copy()
        a[long], b[long] = self.lo[long], self.hi[long]
        fields = explore_fields(r)
        if field not in fields:
            raise ValueError(f"field {field!r} not offered for {r.case.name}; choose from: {', '.join(fields)}")

        def cls(widget, name):
            widget.add_class(name)
            return widget

        self.times = cls(w.SelectionSlider(options=[(f"{t:g}", k) for k, t in enumerate(r.times)],
                                           value=len(r.times) - 1, description="t", continuous_update=False),
                         "cpsph-time")  # fmt: skip
        volume = [f for f in fields if f not in BOUNDARY_FIELDS]
        on_boundary = [f for f in fields if f in BOUNDARY_FIELDS]
        self.fields = cls(w.Dropdown(options=volume, value=field if field in volume else "T", description="field"),
                          "cpsph-field")  # fmt: skip
        # the boundary particles' quantities replace the volume field while chosen ("off": the volume field)
        self.boundary = cls(w.ToggleButtons(options=["off", *on_boundary], value=field if field in on_boundary
                                            else "off", description="boundary"), "cpsph-boundary")  # fmt: skip
        self.clim_mode = cls(w.ToggleButtons(options=list(CLIM_MODES), value="fixed", description="colours"),
                             "cpsph-clim")  # fmt: skip
        # the part alone, for a clean picture (and the browser tests' mask of the part's pixels)
        self.part_only = cls(w.Checkbox(value=False, description="part only", indent=False,
                                        layout=w.Layout(width="110px")), "cpsph-part-only")  # fmt: skip
        self.cut = cls(w.ToggleButtons(options=list(CUTS), value=VIEWS.get(view, "clip"), description="cut"),
                       "cpsph-cut")  # fmt: skip
        self.axis = cls(w.ToggleButtons(options=list(AXES), value="x", description="normal"), "cpsph-plane-axis")
        self.position = cls(w.FloatSlider(min=float(self.lo[0]), max=float(self.hi[0]), value=float(centre[0]),
                                          step=float(self.hi[0] - self.lo[0]) / 100 or 0.01, description="plane",
                                          continuous_update=False, readout_format=".3g"), "cpsph-plane")  # fmt: skip
        self.probe = [cls(w.FloatText(value=float(c), description=f"probe {n}", layout=w.Layout(width="170px")),
                          f"cpsph-probe-{n}") for c, n in zip(centre, AXES)]  # fmt: skip
        self.line_a = cls(w.Text(value=fmt_point(a), description="line from", continuous_update=False), "cpsph-line-a")
        self.line_b = cls(w.Text(value=fmt_point(b), description="to", continuous_update=False), "cpsph-line-b")
        self.history_image = cls(w.Image(format="png"), "cpsph-history")
        self.profile_image = cls(w.Image(format="png"), "cpsph-profile")
        self.status = cls(w.HTML(), "cpsph-status")
        # the static backend draws into an Image widget (a PNG), not display() into an Output widget: an
        # Output widget's clear_output(wait=True) under nbclient/nbconvert can leave execution waiting forever
        self.output = cls(w.Box(), "cpsph-view")
        self.probe_values = self.probe_exact = None
        self.probe_note = self.line_note = None  # why a probe or a line end was moved into the part
        self._line_widget = None
        self._point_size = 0
        self._exact_cache = {}
        self.widget = w.VBox([
            w.HBox([self.times, self.fields]), w.HBox([self.clim_mode, *([self.boundary] if on_boundary else []), self.part_only]),
            w.HBox([self.cut, self.axis]), self.position,
            self.output,
            w.HBox([w.VBox([w.HBox(self.probe[:2]), self.probe[2], self.history_image]),
                    w.VBox([self.line_a, self.line_b, self.profile_image])]),
            self.status,
        ])  # fmt: skip
        self.widget.add_class("cpsph-explorer")
        for c in (self.times, self.fields, self.boundary, self.clim_mode, self.cut, self.position, self.part_only):
            c.observe(lambda _change: self.update(), names="value")
        self.axis.observe(self._axis_changed, names="value")
        for c in self.probe:
            c.observe(lambda _change: self.update_probe(), names="value")
        for c in (self.line_a, self.line_b):
            c.observe(lambda _change: self.update_line(), names="value")
        self._start()

    # ------------------------------------------------------------------ state
    @property
    def k(self) -> int:
        return int(self.times.value)

    @property
    def field(self) -> str:
        """What the view shows: the boundary quantity when one is chosen, else the volume field."""
        return self.boundary.value if self.boundary.value != "off" else self.fields.value

    @property
    def probe_point(self) -> np.ndarray:
        return np.array([c.value for c in self.probe], dtype=float)

    @property
    def line(self):
        a, b = parse_point(self.line_a.value), parse_point(self.line_b.value)
        return (a, b) if a is not None and b is not None and np.linalg.norm(b - a) > 0 else None

    def clim(self) -> tuple[float, float]:
        """The colour range shown: over every output (``fixed``) or over the current one (``per time``)."""
        ks = range(len(self.result.times)) if self.clim_mode.value == "fixed" else [self.k]
        return field_limits(self.result, ks, self.field)

    def state(self) -> dict:
        """The explorer's state as plain values (what the status line shows)."""
        return {"k": self.k, "t": float(self.result.times[self.k]), "field": self.field,
                "clim_mode": self.clim_mode.value, "clim": self.clim(), "cut": self.cut.value,
                "axis": self.axis.value, "position": float(self.position.value),
                "probe": self.probe_point.tolist(), "line": [p.tolist() for p in self.line] if self.line else None,
                "part_only": bool(self.part_only.value)}  # fmt: skip

    # ------------------------------------------------------------------ the scene
    def _normal(self):
        n = np.zeros(3)
        n[AXES.index(self.axis.value)] = 1.0
        return n

    def _origin(self):
        o = 0.5 * (self.lo + self.hi)
        o[AXES.index(self.axis.value)] = self.position.value
        return o

    def meshes(self):
        """``(mesh, point_size)`` of the current field, time and cut (pyvista objects)."""
        from .render import to_image

        pv = _pv()
        r, k, name = self.result, self.k, self.field
        a, at, cut = AXES.index(self.axis.value), float(self.position.value), self.cut.value
        x = np.asarray(r.x, dtype=float)
        if lattice(x) is not None and name in FIELDS:
            grid = to_image(r, k)
            if cut == "clip":
                return grid.clip(normal=self._normal(), origin=self._origin(), invert=True), 0
            if cut == "slice":
                return grid.slice(normal=self._normal(), origin=self._origin()), 0
            return grid.extract_surface(algorithm="dataset_surface"), 0
        v = field_values(r, k, name)
        keep = np.isfinite(v)
        if cut == "clip":
            keep &= x[:, a] <= at + 1e-9 * r.d0
        elif cut == "slice":
            layer = np.abs(x[:, a] - at)
            keep &= layer <= max(0.5 * r.d0, float(layer[keep].min()) if keep.any() else 0.0) + 1e-9
        cloud = pv.PolyData(x[keep] if keep.any() else x[:1])
        cloud.point_data[name] = v[keep] if keep.any() else v[:1]
        return cloud, 6

    def draw(self, p):
        """Put the current scene into plotter ``p`` (its actors replaced; the widgets stay)."""
        from .render import CMAP

        r = self.result
        for name in ("field", "outline", "probe", "line", "title"):  # not clear_actors(): the widgets' are there
            p.remove_actor(name, render=False)
        for bar in list(p.scalar_bars.keys()):
            p.remove_scalar_bar(bar)
        mesh, size = self.meshes()
        self._point_size = size
        lo, hi = self.clim()
        kw = {"point_size": size, "render_points_as_spheres": True} if size else {}
        bar = {"title": LABELS.get(self.field, self.field), "fmt": "%.3g", "vertical": True, "color": "black",
               "position_x": 0.85, "position_y": 0.1, "height": 0.7}  # fmt: skip
        cmap = CMAP
        if self.field == "region":  # categories: one colour per region, labelled with its name
            names = region_names(r)
            cmap = region_colours(len(names))
            kw.update(n_colors=len(cmap), annotations={float(i): name for i, name in enumerate(names)})
            bar.update(n_labels=0, title="region")
        alone = bool(self.part_only.value)
        p.add_mesh(mesh, scalars=self.field, clim=(lo, hi), cmap=cmap, name="field", pickable=True,
                   scalar_bar_args=bar, show_scalar_bar=not alone, **kw)  # fmt: skip
        self._show_widgets(p, not alone)
        if alone:  # the part alone: no bar, outline, marks, text or widgets (a clean picture; the tests' mask)
            return
        p.add_mesh(pv_box(self.lo, self.hi), color="black", name="outline", pickable=False)
        if self.plots:
            p.add_mesh(_pv().Sphere(radius=0.35 * r.d0, center=self.probe_point), color="magenta", name="probe",
                       pickable=False)  # fmt: skip
        if self.plots and self.line is not None:
            p.add_mesh(_pv().Line(*self.line), color="blue", line_width=3, name="line", pickable=False)
        p.add_text(f"{r.case.name}: {self.field}, t = {r.times[self.k]:g}", position="lower_left", font_size=10,
                   color="black", name="title")  # fmt: skip

    def _show_widgets(self, p, on: bool):
        """The plane and line widgets of plotter ``p`` on or off (the part-only view hides them)."""
        widgets = list(p.widgets.plane_widgets) if hasattr(p, "widgets") else []
        if getattr(self, "_widget_plotter", None) is p and self._line_widget is not None:
            widgets.append(self._line_widget)
        for widget in widgets:
            if bool(widget.GetEnabled()) != on:
                widget.SetEnabled(on)

    def plotter(self, off_screen: bool = True):
        """A new pyvista Plotter of the current state (not shown)."""
        pv = _pv()
        p = pv.Plotter(off_screen=off_screen, window_size=list(self.window_size))
        p.set_background("white")
        self.draw(p)
        p.view_isometric()
        return p

    def _start(self):
        if self.backend == "trame":
            import ipywidgets as w

            pv = _pv()
            p = self._live = pv.Plotter(notebook=True, off_screen=True, window_size=list(self.window_size))
            p.set_background("white")
            self.draw(p)
            p.view_isometric()
            self.add_widgets(p)
            self.view = p.show(jupyter_backend="server", return_viewer=True)
            # an off-screen interactor starts disabled, and a disabled one drops the button events that the
            # view forwards (the camera still turns: that goes to the interactor style): picking needs them
            p.iren.interactor.Enable()
            self.view.add_class("cpsph-trame")
            self.output.children = [self.view]
            # a block of the view's size: in the flex box the iframe (width 100%) would shrink to nothing
            self.output.layout = w.Layout(display="block", width=f"{self.window_size[0] + 4}px")
            self.view.layout = w.Layout(width="100%")
            self._status()
            self._probe_plot()
            self.update_line(redraw=False)
        elif self.backend == "static":
            import ipywidgets as w

            self.image = w.Image(format="png")
            self.output.children = [self.image]
            self.update()
        else:
            self.update()

    def update(self):
        """Redraw after a change of time, field, colour range or cut."""
        if self._busy:
            return
        if self.backend == "trame":
            self._sync_plane_widget()
            self.draw(self._live)
            self.view.viewer.update()
        elif self.backend == "static":
            p = self.plotter()
            self.image.value = _png(p.screenshot(return_img=True))
            p.close()
        self._status()
        self._probe_plot()
        self.update_line(redraw=False)

    def _status(self):
        s = self.state()
        self.status.value = (f"<code>t = {s['t']:g}, field {s['field']}, colours {s['clim_mode']} "
                             f"[{s['clim'][0]:.4g}, {s['clim'][1]:.4g}], {s['cut']} {s['axis']} = "
                             f"{s['position']:.4g}{', part only' if s['part_only'] else ''}</code>")  # fmt: skip

    # ------------------------------------------------------------------ the plane
    def _axis_changed(self, _change):
        a = AXES.index(self.axis.value)
        self._busy = True
        try:
            self.position.min, self.position.max = -1e300, 1e300  # no clamping on the way
            self.position.min, self.position.max = float(self.lo[a]), float(self.hi[a])
            self.position.step = float(self.hi[a] - self.lo[a]) / 100 or 0.01
            self.position.value = float(0.5 * (self.lo[a] + self.hi[a]))
        finally:
            self._busy = False
        if self._live is not None:
            self._live.widgets.clear_plane_widgets()
            self._add_plane_widget()
        self.update()

    def add_widgets(self, p):
        """The view's VTK widgets on plotter ``p``: the plane, the line (two end handles), and the probe's
        right-click pick; the live view uses them, and the tests put them on an off-screen plotter."""
        self._widget_plotter = p
        self._add_plane_widget(p)
        self._add_line_widget(p)
        self._enable_pick(p)

    def _add_plane_widget(self, p=None):
        p = p if p is not None else self._live
        if self.cut.value == "none":
            return
        p.add_plane_widget(self._on_plane, normal=self.axis.value, origin=self._origin(),
                                    bounds=_bounds(self.lo, self.hi), assign_to_axis=self.axis.value,
                                    normal_rotation=False, outline_translation=False, implicit=True,
                                    color="grey")  # fmt: skip
        widget = p.widgets.plane_widgets[-1]
        widget.GetPlaneProperty().SetOpacity(0.15)  # the cut stays visible through it
        widget.GetOutlineProperty().SetOpacity(0.0)  # the particles' box is drawn already
        widget.ScaleEnabledOff()  # the right button is the probe's pick, not the widget's scaling

    def _sync_plane_widget(self):
        widgets = self._live.widgets.plane_widgets
        if self.cut.value == "none":
            if widgets:
                self._live.widgets.clear_plane_widgets()
            return
        if not widgets:
            self._add_plane_widget()
            return
        widgets[0].SetOrigin(*self._origin())

    def _on_plane(self, normal, origin):
        """The VTK plane widget moved: its position goes to the slider (which redraws)."""
        a = AXES.index(self.axis.value)
        value = float(np.clip(origin[a], self.lo[a], self.hi[a]))
        if abs(value - self.position.value) > 1e-12:
            self.position.value = value

    # ------------------------------------------------------------------ the probe and the line
    def _enable_pick(self, p):
        """A right click picks the part only: a cell picker whose pick list holds the field's actor alone,
        so the translucent plane, the line and its handles, the outline and the marks are never hit, and the
        point is on the part's surface or on the cut face. It observes the interactor ahead of the widgets."""
        from vtkmodules.vtkRenderingCore import vtkCellPicker

        picker = vtkCellPicker()
        picker.PickFromListOn()
        self._picker = picker

        def on_right(interactor, _event):
            x, y = interactor.GetEventPosition()
            self.pick(x, y, p)

        p.iren.interactor.AddObserver("RightButtonPressEvent", on_right, 10.0)

    def pick(self, x: float, y: float, p=None):
        """Pick the part at display pixel ``(x, y)`` (VTK's: from the bottom left) of plotter ``p`` and move
        the probe there; returns the point picked, or None when the part is not under the pixel."""
        p = p if p is not None else self._live
        actor = p.actors.get("field")
        if actor is None:
            return None
        picker = self._picker
        picker.InitializePickList()
        picker.AddPickList(actor)
        cloud = bool(self._point_size)
        # a surface: the ray's exact crossing (no tolerance, which would give points just off a grazed
        # edge); particles drawn as points: within a few pixels, then the particle itself
        picker.SetTolerance(0.01 if cloud else 0.0)
        if not picker.Pick(x, y, 0, p.renderer) or picker.GetCellId() < 0:
            return None
        point = np.array(picker.GetPickPosition(), dtype=float)
        if cloud and picker.GetPointId() >= 0:
            point = np.array(picker.GetDataSet().GetPoint(picker.GetPointId()), dtype=float)
        self._on_pick(point)
        return point

    def _on_pick(self, point):
        if point is None:
            return
        self._set_probe(point)
        self.update_probe(place=False)

    def _set_probe(self, point):
        """Put the probe at ``point``, or at the nearest particle when it is outside the part (the note says
        so in the plot): :func:`cpsph.viz.probe.place`."""
        from .probe import place

        point, self.probe_note = place(self.result, point)
        self._busy = True
        try:
            for c, v in zip(self.probe, point):
                c.value = float(v)
        finally:
            self._busy = False

    def update_probe(self, place: bool = True):
        """The history at the probe point, and its marker in the view (typed coordinates outside the part
        are moved to the nearest particle first)."""
        if self._busy:
            return
        if place:
            self._set_probe(self.probe_point)
        self._probe_plot()
        if self._live is not None:
            self.draw(self._live)
            self.view.viewer.update()

    def _probe_plot(self):
        from .probe import exact_history, history, history_figure

        r, p = self.result, self.probe_point
        name = self.field if self.field in FIELDS else "T"
        at = tuple(np.round(p, 12))
        if not self.plots or (at, name, self.probe_note) == self._probe_key:  # not the time shown
            return
        self._probe_key = (at, name, self.probe_note)
        self.probe_values = history(r, p, name)
        if name == "T" and at not in self._exact_cache:
            self._exact_cache[at] = exact_history(r, p)
        self.probe_exact = exact = self._exact_cache[at] if name == "T" else None
        self.history_image.value = _fig_png(history_figure(r, p, self.probe_values, exact, label=LABELS[name],
                                                           note=self.probe_note))  # fmt: skip

    def _add_line_widget(self, p):
        """The line as a VTK line widget (two end handles, the line between them to drag it whole). Its
        right button does nothing (VTK's default scales the line about its centre, which a right click meant
        as a probe's pick would do); the handles' moves end in :meth:`_on_line`."""
        from vtkmodules.vtkCommonCore import vtkCommand
        from vtkmodules.vtkInteractionWidgets import vtkLineRepresentation, vtkLineWidget2, vtkWidgetEvent

        if not self.plots or self.line is None:
            return
        rep = vtkLineRepresentation()
        rep.SetPoint1WorldPosition(list(self.line[0]))
        rep.SetPoint2WorldPosition(list(self.line[1]))
        rep.GetLineProperty().SetColor(0.0, 0.0, 1.0)
        rep.GetLineProperty().SetLineWidth(3)
        rep.SetHandleSize(8)
        widget = vtkLineWidget2()
        widget.SetInteractor(p.iren.interactor)
        widget.SetRepresentation(rep)
        translator = widget.GetEventTranslator()
        for event in (vtkCommand.RightButtonPressEvent, vtkCommand.RightButtonReleaseEvent):
            translator.RemoveTranslation(event)
            translator.SetTranslation(event, vtkWidgetEvent.NoEvent)
        widget.AddObserver("EndInteractionEvent", lambda *_: self._on_line(rep.GetPoint1WorldPosition(),
                                                                           rep.GetPoint2WorldPosition()))  # fmt: skip
        widget.On()
        self._line_widget = widget

    def _on_line(self, a, b):
        if self._busy:
            return
        self._busy = True
        try:
            self.line_a.value, self.line_b.value = fmt_point(a), fmt_point(b)
        finally:
            self._busy = False
        self.update_line()

    def _set_line_widget(self):
        widget = getattr(self, "_line_widget", None)
        if widget is None or self.line is None:
            return
        rep = widget.GetRepresentation()
        rep.SetPoint1WorldPosition(list(self.line[0]))
        rep.SetPoint2WorldPosition(list(self.line[1]))

    def _place_line(self):
        """Ends outside the part moved to their nearest particles (:func:`cpsph.viz.probe.place`); the
        notes, for the profile's plot."""
        from .probe import place

        a, b = self.line
        (a2, na), (b2, nb) = place(self.result, a), place(self.result, b)
        if na or nb:
            self._busy = True
            try:
                self.line_a.value, self.line_b.value = fmt_point(a2), fmt_point(b2)
            finally:
                self._busy = False
        return "; ".join(n for n in (na, nb) if n) or None

    def update_line(self, redraw: bool = True):
        """The profile along the line at the current time (and the line in the view)."""
        from .probe import profile, profile_figure

        if self._busy or self.line is None or not self.plots:
            return
        note = self._place_line()  # redraw: a new line (typed or dragged); else a new time, the same line
        if self.line is None:  # both ends moved to one particle
            return
        if note is not None or redraw:
            self.line_note = note
        a, b = self.line
        name = self.field if self.field in FIELDS else "T"
        self.profile_s, self.profile_values, self.profile_exact = profile(self.result, self.k, a, b, name)
        fig = profile_figure(self.result, self.k, a, b, self.profile_s, self.profile_values, self.profile_exact,
                             label=LABELS[name], note=self.line_note)  # fmt: skip
        self.profile_image.value = _fig_png(fig)
        if self._live is not None and redraw:
            self._set_line_widget()
            self.draw(self._live)
            self.view.viewer.update()

    def _ipython_display_(self):
        from IPython.display import display

        display(self.widget)


def _pv():
    from .offscreen import pyvista

    return pyvista()


def _bounds(lo, hi):
    return [float(lo[0]), float(hi[0]), float(lo[1]), float(hi[1]), float(lo[2]), float(hi[2])]


def pv_box(lo, hi):
    """The outline of the particles' bounding box."""
    return _pv().Box(bounds=_bounds(lo, hi)).outline()


def _png(image) -> bytes:
    import io

    import matplotlib.image

    buf = io.BytesIO()
    matplotlib.image.imsave(buf, image, format="png")
    return buf.getvalue()


def _fig_png(fig) -> bytes:
    from .probe import _png as fig_png

    return fig_png(fig)
