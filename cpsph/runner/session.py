"""Runs for an interactive front end (the case explorer): a case through the run cache with a progress
callback, the seconds numba spent compiling during it, and the chart's points of this run and of the
earlier ones in the cache.

Why the compiling apart: a process's first run of a scheme compiles (or loads) numba's kernels, and that
is not the run's cost (it is all of a first run's time at a small n with an empty numba cache, and none
of the next). It is measured from numba's compile events (:func:`compile_seconds`) and kept beside the cache entry
(:func:`cpsph.runner.cache.store_compile`), so a run read back later, in another session, is charted at
its own seconds too. A run's own seconds are

.. math:: s = \\max(t_{set-up} + t_{stepping} - t_{compile}, 0),

or the stored total where the compiling is not known (an entry from before the sidecar). The front end
(:mod:`cpsph.viz.app`) asks this module for results and points and draws them; it reads no cache file.
"""

from __future__ import annotations

import time
from dataclasses import dataclass
from pathlib import Path

from .cache import cached_run, entry, store_compile, stored_compile, summaries


def progress_observer(callback, every: float = 0.2):
    """An :class:`~cpsph.runner.control.Observer` calling ``callback(fraction)`` (steps done over steps
    planned) at the start, at most every ``every`` seconds of the loop, and 1.0 at the end."""
    from .control import Observer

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


def compile_seconds(buffer) -> float:
    """The seconds numba spent compiling, from an ``install_recorder("numba:compile")`` buffer of
    ``(timestamp, event)``: the union of the outermost start-end spans (a compile nests the compiles of the
    functions it calls)."""
    total, depth, start = 0.0, 0, 0.0
    for ts, ev in buffer:
        if ev.is_start:
            if depth == 0:
                start = ts
            depth += 1
        elif depth > 0:
            depth -= 1
            if depth == 0:
                total += ts - start
    return total


def own_seconds(setup_s: float, wall_s: float, compile_s: float | None) -> float:
    """A run's own seconds: set-up plus stepping less its compiling (module docstring), the total where
    ``compile_s`` is None (not known)."""
    total = setup_s + wall_s
    return max(total - compile_s, 0.0) if compile_s is not None else total


def point(result, compile_s: float | None = None) -> dict:
    """What a speed-accuracy chart shows of a run: its choices, its own seconds (:func:`own_seconds`;
    ``compile_s`` None: not known, charted as stored), E2 at the last output, where it came from."""
    c = result.case
    e2 = result.errors[-1]["e2"] if result.errors else None
    seconds = own_seconds(float(result.setup_s), float(result.wall_s), compile_s)
    return {"case": c.name, "method": c.method, "n": result.n, "sigma": c.sigma, "integrator": c.integrator,
            "seconds": seconds, "compile_s": compile_s, "e2": e2, "from_cache": bool(result.from_cache),
            "status": result.status}  # fmt: skip


@dataclass
class TimedRun:
    """A run through the cache with its compiling seconds (None: read back, and not known) and its entry."""

    result: object  # the Result
    compile_s: float | None
    entry: Path

    def point(self) -> dict:
        """The chart's point of this run (:func:`point`), with its entry's file name (which identifies it)."""
        return point(self.result, self.compile_s) | {"entry": self.entry.name}


def timed_run(case, *, directory=None, progress=None) -> TimedRun:
    """Run ``case`` through the run cache (:func:`cpsph.runner.cache.cached_run`, folder ``directory``),
    timing numba's compiling during a computed run and keeping it beside the entry, or reading a cached
    run's stored compiling back. ``progress(fraction)`` is called from the loop of a computed run
    (:func:`progress_observer`)."""
    from numba.core import event

    observers = [progress_observer(progress)] if progress is not None else []
    with event.install_recorder("numba:compile") as recorder:  # what of the run's time was compiling
        result = cached_run(case, directory=directory, observers=observers)
    path = entry(case, directory)
    if result.from_cache:
        compile_s = stored_compile(path)
    else:
        compile_s = compile_seconds(recorder.buffer)
        store_compile(path, compile_s)  # a read-only cache: the run is charted, its compiling not remembered
    return TimedRun(result, compile_s, path)


def cached_points(case_name: str, directory=None) -> list[dict]:
    """The chart's points of the cached runs of ``case_name`` (read from the entries' summaries only, no
    field), each with its stored compiling seconds and its entry's file name."""
    out = []
    for path, s in summaries(case_name, directory):
        e2 = s["outputs"][-1]["e2"] if s.get("outputs") else None
        compile_s = stored_compile(path)
        out.append({"case": s["case"], "method": s["method"], "n": s["n"],
                    "seconds": own_seconds(s["setup_s"], s["wall_s"], compile_s), "compile_s": compile_s,
                    "e2": e2, "from_cache": True, "status": s["status"], "entry": path.name})  # fmt: skip
    return out
