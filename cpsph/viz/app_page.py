"""The case explorer's page (trame, vuetify 3): the controls, the run in a worker thread, the live view.

Element ids, for a browser (and the tests) to find: ``cpsph-case``, ``cpsph-method``, ``cpsph-n``,
``cpsph-sigma``, ``cpsph-integrator`` (the choices), ``cpsph-run`` (the button), ``cpsph-progress`` (the
bar, ``aria-valuenow`` 0-100), ``cpsph-status`` (one line: ``ready``, ``running ...``, ``done: ...``,
``error: ...``), ``cpsph-view`` (the 3-D view), ``cpsph-field`` and ``cpsph-time`` (what it shows),
``cpsph-part-only`` (the part alone: no colour bar or text), ``cpsph-chart`` (the speed-accuracy chart, an
``img``), ``cpsph-error`` (E2 at each output, an ``img``).
"""

from __future__ import annotations

import asyncio

FIELDS_SHOWN = ("T", "T_exact", "error")


def _data_url(png: bytes) -> str:
    import base64

    return "data:image/png;base64," + base64.b64encode(png).decode("ascii")


def _number(text, kind, name):
    """The page's ``text`` as a number (``None`` when empty): an ``int`` only when it is a whole number >= 1,
    as the CLI takes ``--n`` (2.5 is refused, not read as 2)."""
    import math

    from ..errors import CaseError

    if text is None or str(text).strip() == "":
        return None
    if isinstance(text, bool) or not isinstance(text, (str, int, float)):
        raise CaseError(name, "must be a number")
    try:
        value = float(text)
    except (TypeError, ValueError, OverflowError):
        raise CaseError(name, f"must be a number, got {str(text)[:40]!r}") from None
    if not math.isfinite(value):
        raise CaseError(name, f"must be a finite number, got {str(text)[:40]!r}")
    if kind is int:
        if value != int(value) or value < 1:
            raise CaseError(name, f"must be an integer >= 1, got {str(text)[:40]!r}")
        return int(value)
    return value


def _choice(value, options, name):
    """``value`` if it is one of ``options`` (the server's own list, not the page's), else a CaseError."""
    from ..errors import CaseError

    if value is None or value == "":
        return None
    if isinstance(value, str) and value in options:
        return value
    raise CaseError(name, f"choose from: {', '.join(options)}")


def build(session, case=None, *, method=None, n=None, sigma=None, integrator=None, allowed=None,
          name: str = "cpsph-explore"):  # fmt: skip
    """The trame server of the case explorer around ``session`` (a :class:`cpsph.viz.app.CaseSession`).

    ``allowed`` (:func:`cpsph.viz.served.allowed_cases`, default the built-ins and ``case``) is the only table
    from the page's case name to what is loaded; the page's other choices are checked against the server's
    own lists too, since a client can send any state.
    """
    from .offscreen import pyvista

    pv = pyvista(off_screen=True)
    from trame.app import asynchronous, get_server
    from trame.ui.vuetify3 import SinglePageWithDrawerLayout
    from trame.widgets import html
    from trame.widgets import vuetify3 as v3

    try:
        from trame_pyvista.widgets import PyVistaRemoteView
    except ImportError:  # pyvista < 0.47 carries its trame views itself
        from pyvista.trame.ui import PyVistaRemoteView

    from ..errors import CaseError
    from ..problem.case import INTEGRATORS, builtin_names
    from ..schemes import METHODS
    from .explore import Explorer
    from .served import allowed_cases, resolve_case

    names = builtin_names()
    if allowed is None:
        allowed = allowed_cases([case] if case is not None else [])
    case = str(case) if case is not None else names[0]
    first = session.load(resolve_case(case, allowed), method=method, n=n, sigma=sigma, integrator=integrator)
    cases = list(allowed)
    server = get_server(name, client_type="vue3")
    state, ctrl = server.state, server.controller
    state.trame__title = "cpsph explore"
    state.update({
        "cases": cases, "case_choice": case,
        "methods": list(METHODS), "method": first.method,
        "n": first.n if first.n is not None else 21, "sigma": first.sigma,
        "integrators": list(INTEGRATORS), "integrator": first.integrator,
        "progress": 0, "running": False, "status": "ready: choose and press Run",
        "fields": ["T"], "field": "T", "k": 0, "k_max": 0, "t_label": "", "part_only": False,
        "chart": _data_url(session.chart(first.name)), "error_chart": _data_url(session.error_chart()),
    })  # fmt: skip
    plotter = pv.Plotter(off_screen=True, window_size=[640, 470])
    plotter.set_background("white")
    plotter.add_text("press Run", position="upper_edge", color="black", font_size=12, name="title")
    view_box = {"explorer": None}

    def show():
        ex = view_box["explorer"]
        if ex is None:
            return
        try:  # the page's value: any type may come
            k = int(state.k or 0)
        except (TypeError, ValueError, OverflowError):
            k = len(ex.result.times) - 1
        ex.times.value = min(max(k, 0), len(ex.result.times) - 1)
        if state.field in ex.fields.options:
            ex.fields.value = state.field
        ex.part_only.value = bool(state.part_only)
        plotter.remove_actor("title", render=False)
        ex.draw(plotter)
        state.t_label = f"t = {ex.result.times[ex.k]:g}"
        ctrl.view_update()

    @state.change("k", "field", "part_only")
    def _changed(**_):
        show()

    def set_progress(fraction):
        with state:
            state.progress = int(round(100 * fraction))

    def choices():
        """The page's choices, checked here (CaseError): the case through ``allowed`` only, nothing opened."""
        spec = resolve_case(state.case_choice, allowed)
        return spec, {"method": _choice(state.method, list(METHODS), "method"),
                      "integrator": _choice(state.integrator, list(INTEGRATORS), "integrator"),
                      "n": _number(state.n, int, "n"), "sigma": _number(state.sigma, float, "sigma")}  # fmt: skip

    async def run_case(name, choice):
        loop = asyncio.get_running_loop()
        with state:
            state.running, state.progress, state.status = True, 0, "running ..."
        try:

            def work():  # in a worker thread: the run (or the cache), the scene's state, the charts
                result = session.run(name, progress=lambda f: loop.call_soon_threadsafe(set_progress, f), **choice)
                ex = Explorer(result, backend="none", plots=False)
                return result, ex, session.chart(result.case.name), session.error_chart()

            result, ex, chart, error_chart = await loop.run_in_executor(None, work)
        except CaseError as exc:
            with state:
                state.running, state.status = False, f"error: {exc}"
            return
        except Exception as exc:  # a run that fails: the page says so and stays usable
            with state:
                state.running, state.status = False, f"error: the run failed: {type(exc).__name__}: {exc}"
            return
        view_box["explorer"] = ex
        fields = [f for f in FIELDS_SHOWN if f in ex.fields.options]
        p = session.runs[-1]
        e2 = f"E2 = {p['e2']:.3e}" if p["e2"] is not None else "no exact solution"
        with state:
            state.fields = fields
            state.field = state.field if state.field in fields else "T"
            state.k_max = len(result.times) - 1
            state.k = state.k_max
            state.chart = _data_url(chart)
            state.error_chart = _data_url(error_chart)
            state.progress = 100
            state.running = False
            compiling = f" (+ {p['compile_s']:.1f} s compiling)" if p["compile_s"] else ""
            state.status = (f"done: {result.case.name}, {result.case.method}, n = {result.n}, {e2}, "
                            f"{p['seconds']:.2f} s{compiling}, {'from cache' if result.from_cache else 'computed'}")  # fmt: skip
        show()
        plotter.view_isometric()
        ctrl.view_update()

    @server.trigger("cpsph_run")
    def on_run():
        if state.running:
            return
        try:
            name, choice = choices()
        except CaseError as exc:
            state.status = f"error: {exc}"
            return
        asynchronous.create_task(run_case(name, choice))

    with SinglePageWithDrawerLayout(server) as layout:
        layout.title.set_text("cpsph explore")
        with layout.drawer as drawer:
            drawer.width = 300
            with v3.VContainer(classes="pa-3"):
                v3.VSelect(id="cpsph-case", label="case", v_model=("case_choice",), items=("cases",), density="compact")
                v3.VSelect(id="cpsph-method", label="method", v_model=("method",), items=("methods",),
                           density="compact")  # fmt: skip
                v3.VTextField(id="cpsph-n", label="n (particles along the longest edge)", v_model=("n",),
                              type="number", density="compact")  # fmt: skip
                v3.VTextField(id="cpsph-sigma", label="blend sigma (0 = none)", v_model=("sigma",), type="number",
                              step="0.05", density="compact")  # fmt: skip
                v3.VSelect(id="cpsph-integrator", label="integrator", v_model=("integrator",),
                           items=("integrators",), density="compact")  # fmt: skip
                v3.VBtn("Run", id="cpsph-run", click=on_run, disabled=("running",), color="primary", block=True)
                v3.VProgressLinear(id="cpsph-progress", model_value=("progress",), height=10, classes="my-3",
                                   color="primary")  # fmt: skip
                html.Div("{{ status }}", id="cpsph-status", classes="text-body-2")
        with layout.content:
            with v3.VContainer(fluid=True, classes="pa-2"):
                with v3.VRow(dense=True):
                    v3.VSelect(id="cpsph-field", label="field", v_model=("field",), items=("fields",),
                               density="compact", style="max-width: 160px")  # fmt: skip
                    v3.VSlider(id="cpsph-time", v_model=("k",), min=0, max=("k_max",), step=1,
                               label=("t_label",), density="compact", classes="ml-4")  # fmt: skip
                    v3.VCheckbox(id="cpsph-part-only", label="part only", v_model=("part_only",), density="compact",
                                 hide_details=True, classes="ml-4", style="max-width: 140px")  # fmt: skip
                with v3.VRow(dense=True):
                    with html.Div(id="cpsph-view", style="width: 640px; height: 470px; position: relative"):
                        view = PyVistaRemoteView(plotter)
                        ctrl.view_update = view.update
                    with html.Div(classes="ml-2"):
                        html.Img(id="cpsph-chart", src=("chart",), style="width: 420px; display: block")
                        html.Img(id="cpsph-error", src=("error_chart",), style="width: 420px; display: block")
    return server
