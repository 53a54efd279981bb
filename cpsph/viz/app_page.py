"""The case explorer's page (trame, vuetify 3): the controls, the run in a worker thread, the live view.

Element ids, for a browser (and the tests) to find: ``cpsph-case``, ``cpsph-method``, ``cpsph-n``,
``cpsph-sigma``, ``cpsph-integrator`` (the choices), ``cpsph-run`` (the button), ``cpsph-progress`` (the
bar, ``aria-valuenow`` 0-100), ``cpsph-status`` (one line: ``ready``, ``running ...``, ``done: ...``,
``error: ...``), ``cpsph-view`` (the 3-D view), ``cpsph-field`` and ``cpsph-time`` (what it shows),
``cpsph-chart`` (the speed-accuracy chart, an ``img``), ``cpsph-error`` (E2 at each output, an ``img``).
"""

from __future__ import annotations

import asyncio

FIELDS_SHOWN = ("T", "T_exact", "error")


def _data_url(png: bytes) -> str:
    import base64

    return "data:image/png;base64," + base64.b64encode(png).decode("ascii")


def _number(text, kind, name):
    from ..errors import CaseError

    if text is None or str(text).strip() == "":
        return None
    try:
        value = kind(float(text)) if kind is int else kind(text)
    except (TypeError, ValueError):
        raise CaseError(name, f"must be a number, got {text!r}") from None
    return value


def build(session, case=None, *, method=None, n=None, sigma=None, integrator=None):
    """The trame server of the case explorer around ``session`` (a :class:`cpsph.viz.app.CaseSession`)."""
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

    names = builtin_names()
    first = session.load(case if case is not None else names[0], method=method, n=n, sigma=sigma,
                         integrator=integrator)  # fmt: skip
    cases = names if case is None or case in names else [str(case), *names]
    server = get_server("cpsph-explore", client_type="vue3")
    state, ctrl = server.state, server.controller
    state.trame__title = "cpsph explore"
    state.update({
        "cases": cases, "case_choice": str(case) if case is not None else names[0],
        "methods": list(METHODS), "method": first.method,
        "n": first.n if first.n is not None else 21, "sigma": first.sigma,
        "integrators": list(INTEGRATORS), "integrator": first.integrator,
        "progress": 0, "running": False, "status": "ready: choose and press Run",
        "fields": ["T"], "field": "T", "k": 0, "k_max": 0, "t_label": "",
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
        ex.times.value = min(int(state.k or 0), len(ex.result.times) - 1)
        if state.field in ex.fields.options:
            ex.fields.value = state.field
        plotter.remove_actor("title", render=False)
        ex.draw(plotter)
        state.t_label = f"t = {ex.result.times[ex.k]:g}"
        ctrl.view_update()

    @state.change("k", "field")
    def _changed(**_):
        show()

    def set_progress(fraction):
        with state:
            state.progress = int(round(100 * fraction))

    async def run_case():
        loop = asyncio.get_running_loop()
        choice = {"method": state.method, "integrator": state.integrator}
        with state:
            state.running, state.progress, state.status = True, 0, "running ..."
        try:
            choice["n"] = _number(state.n, int, "n")
            choice["sigma"] = _number(state.sigma, float, "sigma")
            name = state.case_choice

            def work():  # in a worker thread: the run (or the cache), the scene's state, the charts
                result = session.run(name, progress=lambda f: loop.call_soon_threadsafe(set_progress, f), **choice)
                ex = Explorer(result, backend="none", plots=False)
                return result, ex, session.chart(result.case.name), session.error_chart()

            result, ex, chart, error_chart = await loop.run_in_executor(None, work)
        except CaseError as exc:
            with state:
                state.running, state.status = False, f"error: {exc}"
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
            state.status = (f"done: {result.case.name}, {result.case.method}, n = {result.n}, {e2}, "
                            f"{p['seconds']:.2f} s, {'from cache' if result.from_cache else 'computed'}")  # fmt: skip
        show()
        plotter.view_isometric()
        ctrl.view_update()

    def on_run():
        if not state.running:
            asynchronous.create_task(run_case())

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
                with v3.VRow(dense=True):
                    with html.Div(id="cpsph-view", style="width: 640px; height: 470px; position: relative"):
                        view = PyVistaRemoteView(plotter)
                        ctrl.view_update = view.update
                    with html.Div(classes="ml-2"):
                        html.Img(id="cpsph-chart", src=("chart",), style="width: 420px; display: block")
                        html.Img(id="cpsph-error", src=("error_chart",), style="width: 420px; display: block")
    return server
