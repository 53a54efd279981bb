"""The case explorer: pick a case, method, n, blend and integrator, run, and see where the run lands.

``case_explorer(case)`` (and ``cpsph explore [CASE] --port P`` from the shell) serves a small web app on
127.0.0.1: the choices on the left, a Run button with a progress bar, the field of the last run in a live
3-D view (the same scene as :func:`cpsph.viz.explore`: the field ``T``, ``T_exact`` or ``error`` cut by a
plane, with a time slider), the E2 error at each output, and the speed-accuracy chart: wall seconds
(set-up + stepping, as notebook 07) against E2 at the last output, this run beside the runs made in this
session and those already in the run cache for the same case (:mod:`cpsph.runner.cache`, read from the
entries' JSON summaries only). Runs go through the cache, so a case already run comes back at once; a new
one runs in a worker thread while the page shows its progress (an :class:`~cpsph.runner.control.Observer`).

Why trame and not ipywidgets served by voila: the 3-D view is VTK rendered in the server either way
(pyvista's trame view), and a trame app is that view's own home: one process and one port serve the page,
the view's image stream and the controls, with no notebook, kernel or second server (voila would start a
kernel per visit, and the kernel would start a trame server on another port for the view). It also gives
stable element ids for a browser test to find. :class:`CaseSession` holds everything but the page (the
runs, the chart's points, the pictures), so it is tested without a browser.
"""

from __future__ import annotations

import json
import time
from pathlib import Path

import numpy as np

DEFAULT_PORT = 8765
HOST = "127.0.0.1"


def _progress_observer(callback, every: float = 0.2):
    """An Observer calling ``callback(fraction)`` at most every ``every`` seconds, and 1.0 at the end."""
    from ..runner.control import Observer

    class Progress(Observer):
        def begin(self, state):
            self.total, self.at = max(state.total_steps, 1), 0.0
            callback(state.step / self.total)

        def after_step(self, state):
            now = time.monotonic()
            if now - self.at >= every:
                self.at = now
                callback(min(state.step / self.total, 1.0))
            return 0

        def finish(self, state):
            callback(1.0)

    return Progress()


def point(result) -> dict:
    """What the chart shows of a run: its choices, seconds (set-up + stepping) and E2 at the last output."""
    c = result.case
    e2 = result.errors[-1]["e2"] if result.errors else None
    return {"case": c.name, "method": c.method, "n": result.n, "sigma": c.sigma, "integrator": c.integrator,
            "seconds": float(result.setup_s + result.wall_s), "e2": e2, "from_cache": bool(result.from_cache),
            "status": result.status}  # fmt: skip


class CaseSession:
    """The app without its page: loads and runs cases through the cache, keeps the runs, draws the charts."""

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
        from ..runner.cache import cached_run, entry

        c = self.load(case, method=method, n=n, sigma=sigma, integrator=integrator, **overrides)
        observers = [_progress_observer(progress)] if progress is not None else []
        result = cached_run(c, directory=self.directory, observers=observers)
        p = point(result)
        p["entry"] = entry(c, self.directory).name
        self.runs.append(p)
        self.result = result
        return result

    def cached(self, case_name: str) -> list[dict]:
        """The runs of ``case_name`` in the cache folder (their summaries only; no fields are read)."""
        from ..runner.cache import cache_dir
        from ..runner.files import safe_stem

        folder = Path(self.directory) if self.directory is not None else cache_dir()
        out = []
        for path in sorted(folder.glob(f"{safe_stem(case_name)}-*.npz")) if folder.is_dir() else []:
            try:
                with np.load(path, allow_pickle=False) as z:
                    s = json.loads(str(z["result"]))["summary"]
            except (OSError, ValueError, KeyError):
                continue
            if s.get("case") != case_name:
                continue
            e2 = s["outputs"][-1]["e2"] if s.get("outputs") else None
            out.append({"case": s["case"], "method": s["method"], "n": s["n"], "seconds": s["setup_s"] + s["wall_s"],
                        "e2": e2, "from_cache": True, "status": s["status"], "entry": path.name})  # fmt: skip
        return out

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
        for group, style in (("cache", {"mfc": "none", "alpha": 0.6}), ("session", {})):
            for p in pts[group]:
                if p["e2"] is None or not p["e2"] > 0:
                    continue
                colour = colours.setdefault(p["method"], f"C{len(colours) % 10}")
                label = p["method"] if p["method"] not in ax.get_legend_handles_labels()[1] else None
                ax.loglog(p["seconds"], p["e2"], "o", color=colour, label=label, **style)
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
        ax.set_xlabel("wall seconds (set-up + stepping)")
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


def case_explorer(case=None, *, port: int = DEFAULT_PORT, directory=None, method=None, n=None, sigma=None,
                  integrator=None, exec_mode: str = "main"):  # fmt: skip
    """Serve the case explorer on http://127.0.0.1:``port``/ (blocking with ``exec_mode="main"``; in a running
    event loop, e.g. a notebook, ``exec_mode="task"`` returns at once). ``case``: a built-in name or a TOML
    path (default: the first built-in); the other keywords preset the choices."""
    from .app_page import build

    server = build(CaseSession(directory), case, method=method, n=n, sigma=sigma, integrator=integrator)

    def ready(**_):
        print(f"cpsph explore: http://{HOST}:{port}/", flush=True)

    server.controller.on_server_ready.add(ready)
    import sys

    argv, sys.argv = sys.argv, sys.argv[:1]  # trame parses sys.argv for its own options: not cpsph's
    try:
        return server.start(port=port, host=HOST, open_browser=False, show_connection_info=False, timeout=0,
                            exec_mode=exec_mode)  # fmt: skip
    finally:
        sys.argv = argv
