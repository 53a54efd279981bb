"""The case explorer: pick a case, method, n, blend and integrator, run, and see where the run lands.

``case_explorer(case)`` (and ``cpsph explore [CASE] --port P`` from the shell) serves a small web app on
127.0.0.1: the choices on the left, a Run button with a progress bar, the field of the last run in a live
3-D view (the same scene as :func:`cpsph.viz.explore`: the field ``T``, ``T_exact`` or ``error`` cut by a
plane, with a time slider), the E2 error at each output, and the speed-accuracy chart: wall seconds
(set-up + stepping, as notebook 07) against E2 at the last output, this run beside the runs made in this
session and those already in the run cache for the same case (read from the entries' JSON summaries only).
Runs go through the cache, so a case already run comes back at once; a new one runs in a worker thread
while the page shows its progress. Running, the cache, the compiling seconds and the chart's points are
:mod:`cpsph.runner.session`'s; this module asks it for them and draws them.

Why trame and not ipywidgets served by voila: the 3-D view is VTK rendered in the server either way
(pyvista's trame view), and a trame app is that view's own home: one process and one port serve the page,
the view's image stream and the controls, with no notebook, kernel or second server (voila would start a
kernel per visit, and the kernel would start a trame server on another port for the view). It also gives
stable element ids for a browser test to find. :class:`CaseSession` holds everything but the page (the
runs, the chart's points, the pictures), so it is tested without a browser.

Only its own page drives it. The page's state is whatever a client sends, so the server trusts none of it:

- it runs only the cases it was started with (:func:`cpsph.viz.served.allowed_cases`: the built-ins, the files named, the
  ``.toml`` files of a folder named), looked up by name in a table the page cannot change; any other name is
  refused before anything is opened, with the same words whether or not such a file exists;
- it requires a token (printed with the URL at start-up, ``?token=...``, as Jupyter does): the page's first
  request with it sets a same-site cookie, and the websocket is refused without that cookie or with an
  ``Origin`` other than its own host and port (a page elsewhere in the user's browser cannot open it); the
  token is also wslink's secret, so a socket without it gets no method run (:func:`guard`);
- it listens on 127.0.0.1 unless told otherwise, with a warning then (:func:`case_explorer`).
"""

from __future__ import annotations

import hmac
import secrets
import sys
from pathlib import Path

import numpy as np

DEFAULT_PORT = 8765
HOST = "127.0.0.1"
LOOPBACK = ("127.0.0.1", "localhost", "::1")
COOKIE = "cpsph-explore-token"


def is_loopback(host: str) -> bool:
    return host in LOOPBACK or host.startswith("127.")


def guard(token: str, port: int, host: str = HOST):
    """The aiohttp middleware that keeps the server to its own page.

    - ``Host`` must name this server (on a loopback address: 127.0.0.1, localhost or ::1 with its port), so
      a rebound DNS name cannot reach it;
    - the page (``/``, ``/index.html``) needs the token, in the query (``?token=``) or in the cookie that the
      first such visit sets (``SameSite=Strict``, ``HttpOnly``); it is then sent on to the page as the
      ``secret`` that trame's client gives wslink;
    - the websocket (``/ws``) needs that cookie and an ``Origin`` equal to ``http://`` + its own ``Host``.

    Anything else under those paths is 403 with one line of text; the client's static files are served to
    anyone (they are trame's own, the same for every app).
    """
    from urllib.parse import urlsplit

    from aiohttp import web

    def ok(value) -> bool:
        return isinstance(value, str) and hmac.compare_digest(value.encode(), token.encode())

    def host_ok(request) -> bool:
        if not is_loopback(host):
            return True  # served on purpose beyond this machine: any name it is reached by
        try:
            name, at = urlsplit(f"//{request.host}").hostname, urlsplit(f"//{request.host}").port
        except ValueError:
            return False
        return name is not None and is_loopback(name) and at == port

    def refuse(why):
        return web.Response(status=403, text=f"cpsph explore: {why}\n")

    @web.middleware
    async def middleware(request, handler):
        if not host_ok(request):
            return refuse("this server answers only as 127.0.0.1 / localhost")
        path = request.path
        if path == "/ws":
            origin = request.headers.get("Origin")
            if origin is None or origin != f"{request.scheme}://{request.host}":
                return refuse("a websocket from another origin")
            if not ok(request.cookies.get(COOKIE)):
                return refuse("a websocket without the token")
            return await handler(request)
        if path in ("/", "/index.html"):
            given, cookie = request.query.get("token"), request.cookies.get(COOKIE)
            if not (ok(given) or ok(cookie)):
                return refuse("open the URL printed at start-up (with its ?token=...)")
            if given is not None or not ok(request.query.get("secret")):
                # the client reads the secret from the query, then drops it from the address bar
                response = web.Response(status=302, headers={"Location": f"/index.html?secret={token}"})
                response.set_cookie(COOKIE, token, httponly=True, samesite="Strict", path="/")
                return response
        return await handler(request)

    return middleware


class CaseSession:
    """The app without its page: loads cases, runs them through :mod:`cpsph.runner.session`, keeps the runs,
    draws the charts."""

    def __init__(self, directory=None):
        self.directory = directory
        self.runs: list[dict] = []  # this session's runs, in order (the chart's filled markers)
        self.result = None

    def load(self, case, *, method=None, n=None, sigma=None, integrator=None, **overrides):
        """The case with the choices (and any other :func:`cpsph.load_case` overrides, e.g. ``t_end``) applied;
        :class:`cpsph.errors.CaseError` on a bad one."""
        from ..problem.case import load_case

        return load_case(case, method=method or None, n=n, sigma=sigma, integrator=integrator or None, **overrides)

    def run(self, case, *, method=None, n=None, sigma=None, integrator=None, progress=None, **overrides):
        """Run (or read back) the case; the run is added to :attr:`runs` and becomes :attr:`result`.
        ``progress(fraction)`` is called from the loop of a computed run."""
        from ..runner.session import timed_run

        c = self.load(case, method=method, n=n, sigma=sigma, integrator=integrator, **overrides)
        run = timed_run(c, directory=self.directory, progress=progress)
        self.runs.append(run.point())
        self.result = run.result
        return run.result

    def cached(self, case_name: str) -> list[dict]:
        """The runs of ``case_name`` in the cache folder (their summaries only; no fields are read)."""
        from ..runner.session import cached_points

        return cached_points(case_name, self.directory)

    def chart_points(self, case_name: str) -> dict:
        """``{"session": [...], "cache": [...]}`` for ``case_name``: the cache's entries not run in this session."""
        latest = {p.get("entry"): p for p in self.runs if p["case"] == case_name}  # a run repeated: once
        session = list(latest.values())
        seen = set(latest)
        return {"session": session, "cache": [p for p in self.cached(case_name) if p["entry"] not in seen]}

    def chart(self, case_name: str) -> bytes:
        """The speed-accuracy chart (PNG): seconds against E2, log-log; the latest run starred."""
        pts = self.chart_points(case_name)
        fig, ax = _figure((5.0, 3.6))
        colours = {}
        unknown = False
        for group, style in (("cache", {"mfc": "none", "alpha": 0.6}), ("session", {})):
            for p in pts[group]:
                if p["e2"] is None or not p["e2"] > 0:
                    continue
                colour = colours.setdefault(p["method"], f"C{len(colours) % 10}")
                label = p["method"] if p["method"] not in ax.get_legend_handles_labels()[1] else None
                marker = "o" if p.get("compile_s") is not None else "^"  # ^: compiling not known, not taken off
                unknown |= marker == "^"
                ax.loglog(p["seconds"], p["e2"], marker, color=colour, label=label, **style)
                ax.annotate(f"n={p['n']}", (p["seconds"], p["e2"]), fontsize=7, xytext=(3, 3),
                            textcoords="offset points")  # fmt: skip
        last = self.runs[-1] if self.runs and self.runs[-1]["case"] == case_name else None
        if last is not None and last["e2"]:
            ax.loglog(last["seconds"], last["e2"], "*", color="red", ms=14, mfc="none", label="this run")
        xs = [p["seconds"] for g in pts.values() for p in g if p["e2"]]
        ys = [p["e2"] for g in pts.values() for p in g if p["e2"]]
        if xs:  # whole decades on each axis, so the log axes get labelled major ticks at their ends
            from matplotlib.ticker import NullFormatter

            ax.set_xlim(*_decades(xs))
            ax.set_ylim(*_decades(ys))
            ax.xaxis.set_minor_formatter(NullFormatter())
            ax.yaxis.set_minor_formatter(NullFormatter())
        ax.set_xlabel("the run's wall seconds (set-up + stepping, without compiling)", fontsize=8)
        if unknown:
            ax.text(0.01, 0.01, "^: an earlier entry whose compiling is not known (included)", fontsize=6,
                    transform=ax.transAxes)  # fmt: skip
        ax.set_ylabel("E2 at the last output")
        ax.set_title(f"{case_name}: speed and accuracy (open: cached, earlier)", fontsize=9)
        ax.grid(alpha=0.3, which="both")
        if ax.get_legend_handles_labels()[1]:
            ax.legend(fontsize=8)
        else:
            ax.text(0.5, 0.5, "no runs with an exact solution yet", ha="center", transform=ax.transAxes)
        return _png(fig)

    def error_chart(self) -> bytes:
        """E2 at each output of the latest run (PNG)."""
        fig, ax = _figure((5.0, 2.6))
        r = self.result
        e2 = [o["e2"] for o in r.errors] if r is not None else []
        if r is not None and e2 and all(v is not None for v in e2):
            ax.semilogy([o["t"] for o in r.errors], e2, "o-")
            ax.set_title(f"{r.case.name} ({r.case.method}, n = {r.n}): E2 at each output", fontsize=9)
        else:
            ax.text(0.5, 0.5, "no exact or reference solution" if r is not None else "no run yet", ha="center",
                    transform=ax.transAxes)  # fmt: skip
        ax.set_xlabel("t")
        ax.set_ylabel("E2")
        ax.grid(alpha=0.3)
        return _png(fig)


def _decades(values) -> tuple[float, float]:
    """The powers of ten around ``values`` (at least one decade apart)."""
    lo, hi = np.floor(np.log10(min(values))), np.ceil(np.log10(max(values)))
    return 10.0**lo, 10.0 ** max(hi, lo + 1)


def _png(fig) -> bytes:
    from .probe import _png as fig_png

    return fig_png(fig)


def _figure(size):
    from .probe import _figure as figure

    return figure(size)


def case_explorer(cases=None, *, port: int = DEFAULT_PORT, host: str = HOST, token: str | None = None,
                  directory=None, method=None, n=None, sigma=None, integrator=None,
                  exec_mode: str = "main"):  # fmt: skip
    """Serve the case explorer on http://``host``:``port``/ (blocking with ``exec_mode="main"``; in a running
    event loop, e.g. a notebook, ``exec_mode="task"`` returns at once).

    ``cases``: a built-in name, a TOML path or a folder of them, or a list of those (:func:`cpsph.viz.served.allowed_cases`;
    the first is shown first, default the first built-in); the page can run these and the built-ins, nothing
    else. ``token`` (default: a fresh random one) is printed in the URL; ``host`` other than a loopback
    address serves beyond this machine, with a warning on stderr. The other keywords preset the choices.
    """
    from .app_page import build
    from .served import allowed_cases

    specs = [cases] if isinstance(cases, (str, Path)) else list(cases or [])
    allowed = allowed_cases(specs)
    token = token or secrets.token_urlsafe(24)
    if not is_loopback(host):
        print(f"cpsph explore: warning: serving on {host}, beyond this machine: whoever reaches it with the token "
              "can run cases here", file=sys.stderr, flush=True)  # fmt: skip
    first = next(iter(allowed)) if specs else None
    server = build(CaseSession(directory), first, method=method, n=n, sigma=sigma, integrator=integrator,
                   allowed=allowed)  # fmt: skip
    shown = "127.0.0.1" if host in ("0.0.0.0", "::") else host
    shown = f"[{shown}]" if ":" in shown else shown

    def bind(wslink_server):  # before the app starts: the guard sees every request
        wslink_server.app.middlewares.append(guard(token, port, host))

    def ready(**_):
        print(f"cpsph explore: http://{shown}:{port}/?token={token}", flush=True)

    server.controller.on_server_bind.add(bind)
    server.controller.on_server_ready.add(ready)
    # trame parses sys.argv: only wslink's secret, as one "--authKey=..." (a token_urlsafe token may begin with
    # "-", which argparse takes for an option after a separate "--authKey": 1 start in 64 failed so)
    argv, sys.argv = sys.argv, [sys.argv[0], f"--authKey={token}"]
    try:
        return server.start(port=port, host=host, open_browser=False, show_connection_info=False, timeout=0,
                            exec_mode=exec_mode)  # fmt: skip
    finally:
        sys.argv = argv
