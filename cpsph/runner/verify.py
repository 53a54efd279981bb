"""A refinement study of one case: how accurate its reported quantities are when no exact solution exists.

:func:`verify` runs the case at three spacings (refinement ratio ``ratio``, at least 1.3, finest level at the
case's ``n``) and, at the finest spacing, at two or three time steps (``dt``, ``dt/r_t``, ``dt/r_t^2``), through
the run cache. For every quantity of :func:`cpsph.runner.quantities.evaluate` (the case's ``[report]``, or the
default set: region flows and extremes, material means) and for the whole field (``E2`` of the differences
between levels) it gives the values, the observed order, the extrapolated value, the error band and GCI with
its safety factor, and whether the levels are in the asymptotic range (:mod:`cpsph.runner.richardson`). Where
the case has an exact or reference solution, each estimate is set beside the true error (the effectivity).

The levels are counts ``n`` (particles along the longest edge; across the diameter for the cylinder), so the
spacing is ``L / (n - 1)`` and the ratios are those of the spacings the runs took, not necessarily equal.
docs/verification.md has the procedure and its measured effectivities.
"""

from __future__ import annotations

import logging
import math

import numpy as np

from ..discretise.interpolate import at_points
from ..errors import CaseError
from ..schemes import scheme
from ..solve.registry import of_case, solver
from . import richardson
from .cache import cached_run, check_cache
from .quantities import evaluate

log = logging.getLogger("cpsph")
MIN_RATIO = 1.3  # below it the differences between levels are too small to carry an order
N_MIN = 5  # the coarsest level has at least this many particles along the longest edge
FINEST_WINDOW = 64  # a finest count the case does not take moves at most this far


def level_counts(n_fine: int, ratio: float, count: int = 3, accept=None) -> list[int]:
    """Particle counts per edge, finest first, whose spacings ``L/(n-1)`` grow by about ``ratio`` (each step
    at least :data:`MIN_RATIO`). ``accept(n)`` says whether the case takes ``n`` (a box's edges must be whole
    numbers of spacings); the nearest accepted count to the ratio's is taken, and a finest ``n_fine`` the case
    does not take moves to the nearest one it takes (the smaller on a tie). The search goes outwards from each
    target, so its cost is the distance to the nearest accepted count, not ``n_fine``. Raises CaseError when
    the coarsest would have fewer than :data:`N_MIN`."""
    if not (ratio >= MIN_RATIO and math.isfinite(ratio)):
        raise CaseError(
            "--ratio", f"must be a number from {MIN_RATIO} (the refinement ratio of the spacings), got {ratio}"
        )
    accept = accept or (lambda m: True)
    ns = [finest_count(n_fine, accept)]
    for _ in range(count - 1):
        target = (ns[-1] - 1) / ratio + 1
        top = int(math.floor((ns[-1] - 1) / MIN_RATIO)) + 1  # the largest count still MIN_RATIO coarser
        found = nearest_accepted(target, 2, top, accept)
        ns.append(found if found is not None else 1)
    if ns[-1] < N_MIN:
        finest = int(math.ceil((N_MIN - 1) * ratio ** (count - 1))) + 1
        raise CaseError(
            "--n",
            f"{n_fine} is too coarse for {count} levels at ratio {ratio:g}: the coarsest would have n = "
            f"{ns[-1]}; give --n {finest} or more",
        )
    return ns


def finest_count(n: int, accept) -> int:
    """``n``, or the nearest count within :data:`FINEST_WINDOW` of it that ``accept`` takes (the smaller on a
    tie: the cheaper run), logged; CaseError on ``--n`` when there is none."""
    found = nearest_accepted(int(n), max(2, int(n) - FINEST_WINDOW), int(n) + FINEST_WINDOW, accept,
                             larger_on_tie=False)  # fmt: skip
    if found is None:
        raise CaseError("--n", f"no count within {FINEST_WINDOW} of {n} is one this case takes (every edge of a box a "
                        "whole number of spacings, material boxes' faces on lattice planes)")  # fmt: skip
    if found != n:
        log.info(f"n = {n} is not a count this case takes (every edge a whole number of spacings): n = {found}")
    return found


def nearest_accepted(target: float, lo: int, hi: int, accept, *, larger_on_tie: bool = True) -> int | None:
    """The count in ``[lo, hi]`` nearest ``target`` that ``accept`` takes (None if none), searched in rings
    outwards from ``target``: every count of a ring is nearer than any of the next, so the search stops at the
    first ring holding an accepted count."""
    below, above = math.floor(target), math.ceil(target)
    r = 0
    while below - r >= lo or above + r <= hi:
        ring = sorted({m for m in (below - r, above + r) if lo <= m <= hi})
        fits = [m for m in ring if accept(m)]
        if fits:
            return min(fits, key=lambda m: (abs(m - target), -m if larger_on_tie else m))
        r += 1
    return None


def count_of(case) -> int:
    """The case's ``n``, or the count its ``spacing`` gives: particles along the longest edge of the box or the
    surface's bounding box (across the diameter for the cylinder), ``L / spacing + 1`` rounded."""
    if case.n is not None:
        return int(case.n)
    return int(round(case.domain.extent / case.spacing)) + 1


def accepts(case):
    """``accept(n)`` for :func:`level_counts`: whether ``case`` takes ``n`` particles along its longest edge."""

    def accept(n):
        try:
            level = case.replace(n=n, spacing=None)
            level.domain.count(level)  # a layout that can be made (a box's edges whole numbers of spacings)
        except CaseError:
            return False
        return True

    return accept


def run_level(case, n=None, dt=None, *, directory=None):
    """One level through the run cache (a cached run comes back at once); logs one line."""
    changes = {k: v for k, v in (("n", n), ("dt", dt)) if v is not None}
    if n is not None:
        changes["spacing"] = None
    level = case.replace(**changes) if changes else case
    logger = logging.getLogger("cpsph")
    before = logger.level
    logger.setLevel(max(before, logging.WARNING))  # one line per level here, not the run's own lines
    try:
        result = cached_run(level, directory=directory)
    finally:
        logger.setLevel(before)
    log.info(
        f"  n = {result.n}: {len(result.x)} particles, spacing {result.d0:.4g}, dt {result.dt:.3g}, "
        f"{result.steps} steps, {result.setup_s + result.wall_s:.2f} s"
        + (" (cached)" if result.from_cache else "")
        + (f", {result.status}" if result.status != "ok" else "")
    )
    return result


def cost(result) -> dict:
    """What a level cost: particles, steps, particle-steps (the deterministic measure) and seconds."""
    steps = max(int(result.steps), 1)
    return {
        "method": result.case.method,
        "n": result.n,
        "particles": len(result.x),
        "spacing": result.d0,
        "dt": result.dt,
        "steps": result.steps,
        "particle_steps": len(result.x) * steps,
        "seconds": round(result.setup_s + result.wall_s, 4),
        "from_cache": bool(result.from_cache),
        "status": result.status,
    }


def _output_index(result, t):
    return int(np.argmin(np.abs(np.asarray(result.times) - t)))


def _finite(result):
    return result.status == "ok"


def quantity_studies(results, spacings, formal_order, *, fields=True) -> list[dict]:
    """Per quantity, the study of its values at the levels ``results`` (finest first)."""
    per_level = [evaluate(r) if _finite(r) else None for r in results]
    names = [q["name"] for q in (per_level[0] or next((p for p in per_level if p), []))]
    out = []
    for name in names:
        qs = [None if p is None else next((q for q in p if q["name"] == name), None) for p in per_level]
        first = next(q for q in qs if q is not None)
        entry = {"name": name, "kind": first["kind"], "unit": first.get("unit", ""), "t": first.get("t")}
        if first["kind"] == "line":
            if len(qs) < 3:
                continue  # a profile's study takes three levels
            entry.update(_line_study(qs, spacings, formal_order))
        else:
            values = [q["value"] if q is not None and q["value"] is not None else math.nan for q in qs]
            entry["values"] = values
            entry.update(richardson.study(values, spacings, formal_order))
            exact = first.get("exact")
            entry["exact"] = exact
            if exact is not None and math.isfinite(values[0]):
                entry["true_error"] = abs(values[0] - exact)
                entry["effectivity"] = richardson.effectivity(entry["error_estimate"], entry["true_error"])
        entry["spacings"] = list(spacings)
        _failed_note(entry, results)
        out.append(entry)
    if fields:
        out.append(_failed_note(field_study(results, spacings, formal_order), results))
    return out


def _failed_note(entry, results):
    """Say which level did not finish (an unstable march, an unconverged steady solve): that is the result."""
    failed = [f"n = {r.n}, dt {r.dt:.3g} ({r.status})" for r in results if not _finite(r)]
    if failed:  # not a property of the sequence: the solver failed there (status "failed", no estimate)
        entry.update(status="failed", error_estimate=None, gci=None, extrapolated=None, order=None)
        entry["note"] = "no estimate: a level did not finish: " + "; ".join(failed)
    return entry


def _line_study(qs, spacings, formal_order) -> dict:
    if any(q is None for q in qs):
        return richardson.norm_study([math.nan, math.nan], spacings, formal_order) | {"values": None}
    v = [np.asarray(q["value"], dtype=float) for q in qs]
    scale = float(np.linalg.norm(v[0])) or 1.0
    diffs = [float(np.linalg.norm(v[0] - v[1])), float(np.linalg.norm(v[1] - v[2]))]
    entry = richardson.norm_study(diffs, spacings, formal_order, reference_norm=scale)
    entry["values"] = {"relative_change": [d / scale for d in diffs]}
    exact = qs[0].get("exact")
    if exact is not None:
        entry["true_error"] = float(np.linalg.norm(v[0] - np.asarray(exact, dtype=float))) / scale
        entry["effectivity"] = richardson.effectivity(entry["error_estimate"], entry["true_error"])
    return entry


def field_study(results, spacings, formal_order, t=None) -> dict:
    """``E2`` between levels: the finer fields interpolated to the coarsest level's particles,
    ``|F1 - F2| / |F1|`` and ``|F2 - F3| / |F1|`` there; the band bounds the finest level's relative E2."""
    entry = {"name": "E2(field)", "kind": "field", "unit": "", "spacings": list(spacings)}
    if not all(_finite(r) for r in results):
        return entry | richardson.norm_study([math.nan, math.nan], spacings, formal_order) | {"values": None}
    fine, mid, coarse = results
    t = fine.times[-1] if t is None else t
    k = [_output_index(r, t) for r in results]
    entry["t"] = float(fine.times[k[0]])
    degree = 4 if scheme(fine.case.method).order > 3 else 3
    target = coarse.x
    F1 = at_points(fine.x, fine.fields[k[0]], target, fine.d0, degree=degree)
    F2 = at_points(mid.x, mid.fields[k[1]], target, mid.d0, degree=degree)
    F3 = np.asarray(coarse.fields[k[2]], dtype=float)
    scale = float(np.linalg.norm(F1)) or 1.0
    diffs = [float(np.linalg.norm(F1 - F2)), float(np.linalg.norm(F2 - F3))]
    entry.update(richardson.norm_study(diffs, spacings, formal_order, reference_norm=scale))
    entry["values"] = {"relative_change": [d / scale for d in diffs]}
    errors = fine.errors[k[0]] if k[0] < len(fine.errors) else {}
    if errors.get("e2") is not None:
        entry["true_error"] = errors["e2"]
        entry["effectivity"] = richardson.effectivity(entry["error_estimate"], entry["true_error"])
    return entry


def guard_finest(case, n: int) -> int:
    """The finest count (``n``, or the nearest one the case takes, :func:`finest_count`), after refusing
    (CaseError) one the case cannot take or the machine cannot hold: before any loop over the counts below
    it (:func:`level_counts`) and before any run."""
    from .guards import guard_memory

    case.replace(n=n, spacing=None)  # the count's own range (particles.n), before any search near it
    first = finest_count(n, accepts(case))
    guard_memory(case.replace(n=first, spacing=None))
    return first


def verify(case, *, n: int | None = None, ratio: float = 1.5, time_levels: int = 3, time_ratio: float = 2.0,
           directory=None) -> dict:  # fmt: skip
    """The refinement study of ``case`` (finest level at ``n``, default the case's): a JSON-able dict with
    ``levels`` (cost per level), ``quantities`` (one study each), ``time`` (the time-step study at the
    finest spacing, or None for a steady case or ``time_levels = 0``), and ``status``: ``"ok"``, or
    ``"failed"`` with its ``reason`` when a level did not finish (unstable, unconverged): then the
    estimates are not estimates of anything."""
    n = n if n is not None else count_of(case)
    if time_levels not in (0, 2, 3):
        raise CaseError("--time-levels", f"must be 0, 2 or 3, got {time_levels}")
    if not (time_ratio >= MIN_RATIO and math.isfinite(time_ratio)):
        raise CaseError("--time-ratio", f"must be a number from {MIN_RATIO}, got {time_ratio}")
    if not (ratio >= MIN_RATIO and math.isfinite(ratio)):
        raise CaseError(
            "--ratio", f"must be a number from {MIN_RATIO} (the refinement ratio of the spacings), got {ratio}"
        )
    n = guard_finest(case, n)
    check_cache(directory)
    ns = level_counts(n, ratio, accept=accepts(case))
    log.info(f"{case.name} ({case.method}): spatial levels n = {', '.join(map(str, ns))}")
    results = [run_level(case, m, directory=directory) for m in ns]
    spacings = [r.d0 for r in results]
    order = scheme(case.method).order
    out = {
        "case": case.name,
        "method": case.method,
        "integrator": case.integrator,
        "ratio": ratio,
        "formal_order": order,
        "levels": [cost(r) for r in results],
        "quantities": quantity_studies(results, spacings, order),
        "time": None,
    }
    if time_levels and of_case(case).marches:  # a time-step study of a solver that marches
        out["time"] = time_study(case, results[0], time_levels, time_ratio, directory=directory)
    extra = (out["time"] or {}).get("levels", [])[:-1]  # the coarsest step is the finest spatial level's run
    out["particle_steps"] = sum(level["particle_steps"] for level in out["levels"] + extra)
    failed = failed_levels(out["levels"] + extra)
    out["status"] = "failed" if failed else "ok"
    out["reason"] = f"a level did not finish: {failed}" if failed else None
    return out


def failed_levels(levels) -> str | None:
    """The levels (:func:`cost` dicts) that did not finish (unstable, unconverged), as one phrase; None if all did."""
    bad = [f"n = {lv['n']}, dt {lv['dt']:.3g} ({lv['status']})" for lv in levels if lv["status"] != "ok"]
    return "; ".join(bad) if bad else None


def time_study(case, fine, levels: int, ratio: float, *, directory=None) -> dict:
    """The time-step study at the finest spacing: ``dt``, ``dt/ratio`` (and ``dt/ratio^2``)."""
    dts = [fine.dt / ratio**i for i in range(levels)]
    log.info(f"{case.name}: time steps {', '.join(f'{d:.3g}' for d in dts)} at n = {fine.n}")
    level_case = case.replace(n=fine.n, spacing=None)
    results = [fine] + [run_level(level_case, dt=d, directory=directory) for d in dts[1:]]
    results = results[::-1]  # finest step first
    dts = dts[::-1]
    order = solver(case.integrator).order
    return {
        "integrator": case.integrator,
        "formal_order": order,
        "levels": [cost(r) for r in results],
        # the true error of these levels is mostly the spacing's: an effectivity against it would mislead
        "quantities": [
            {k: v for k, v in q.items() if k not in ("true_error", "effectivity")}
            for q in quantity_studies(results, dts, order, fields=levels == 3)
        ],
    }
