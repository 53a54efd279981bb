"""Runs that stop at the accuracy asked for: refine, guided by the observed order, until the estimate meets it.

:func:`run_to_tolerance` starts from three coarse levels (``n_start`` and two coarser by ``ratio``), estimates
each target quantity's error band ``U`` at the finest of them (:mod:`cpsph.runner.richardson`), and when a
band exceeds its tolerance ``tol + rtol |phi|`` predicts the spacing that meets it from the observed order,
``h_new = h1 (0.95 tol_q / U)^(1/p)`` (``p`` the scheme's order in the asymptotic range, else the band's order,
the observed one capped at the scheme's), not a blind halving. It runs that level, estimates again from the three finest
levels, and repeats (at most ``max_runs`` runs in all). It stops with a refusal, and says why, when a
quantity's levels still oscillate or diverge after ``MAX_BLIND`` levels added by the ratio (the estimate
does not converge), when the predicted level does not
fit in this machine's memory (:func:`cpsph.runner.guards.guard_memory`), or when the runs are used up.

``method="auto"`` chooses the scheme: every scheme the case takes runs the same three coarse levels, and the
one whose predicted cost (particle-steps, extrapolated from its own levels' costs against spacing) to meet
the tolerance is least goes on. The cost of all the runs, the coarse ones of every candidate included, is
reported. Spatial levels use the case's time step rule: with ``dt = "auto"`` the step shrinks with the
spacing (``dt ~ h^2`` for the explicit integrators), so the band is that of space and time together.
docs/verification.md has the procedure and the measured costs against a sweep.
"""

from __future__ import annotations

import logging
import math

from ..errors import CaseError
from ..schemes import METHODS, scheme
from . import richardson
from .cache import check_cache
from .guards import guard_memory
from .quantities import names as quantity_names
from .verify import (
    FINEST_WINDOW,
    accepts,
    cost,
    failed_levels,
    guard_finest,
    level_counts,
    nearest_accepted,
    quantity_studies,
    run_level,
)

log = logging.getLogger("cpsph")
TARGET = 0.95  # aim the predicted band at this fraction of the tolerance
MIN_STEP = 1.1  # a new level's spacing is at least this much finer than the finest so far
MAX_BLIND = 3  # levels added by the ratio while the levels oscillate, diverge or are pre-asymptotic


def tolerance_of(q: dict, tol: float | None, rtol: float | None) -> float:
    """``tol + rtol |phi1|`` of a studied quantity (numpy's allclose convention)."""
    phi1 = q["values"][0] if isinstance(q.get("values"), list) else 1.0  # a profile or field: relative already
    return (tol or 0.0) + (rtol or 0.0) * abs(phi1)


class Trial:
    """One scheme's levels (finest first) and the study of its target quantities."""

    def __init__(self, case, ns, names, directory):
        self.case, self.names, self.directory = case, names, directory
        self.results = [run_level(case, n, directory=directory) for n in ns]

    def studies(self) -> list[dict]:
        results = self.results[:3]
        fields = self.names is not None and "E2(field)" in self.names  # the field's study interpolates: only if named
        studied = quantity_studies(results, [r.d0 for r in results], scheme(self.case.method).order, fields=fields)
        by_name = {q["name"]: q for q in studied}
        if self.names is None:
            return [q for q in studied if q["kind"] not in ("line", "field")]
        missing = [name for name in self.names if name not in by_name]
        if missing:
            known = ", ".join(by_name)
            raise CaseError("--quantity", f"{missing[0]!r} is not a quantity of this case; it has {known}")
        return [by_name[name] for name in self.names]

    def predict(self, studied, tol, rtol) -> int | None:
        """The ``n`` whose predicted bands meet every tolerance (None when they are met now)."""
        fine = self.results[0]
        spacing = fine.d0
        for q in studied:
            U, target = q["error_estimate"], tolerance_of(q, tol, rtol)
            if U is None or U <= target:
                continue
            # in the asymptotic range the scheme's order carries the band to finer levels (the observed one, from
            # coarser levels, is within 20% of it and wanders); outside it, the band's own capped order
            p = q["formal_order"] if q["asymptotic"] else (q.get("order_used") or q["formal_order"])
            spacing = min(spacing, richardson.predict_spacing(U, fine.d0, p, TARGET * target))
        if spacing >= fine.d0:
            return None
        spacing = min(spacing, fine.d0 / MIN_STEP)
        return int(math.ceil((fine.n - 1) * fine.d0 / spacing - 1e-9)) + 1

    def predicted_cost(self, n: int) -> float:
        """Particle-steps at ``n``, from a power law in the spacing through this trial's two finest levels."""
        a, b = self.results[0], self.results[1]
        ca, cb = cost(a)["particle_steps"], cost(b)["particle_steps"]
        q = math.log(ca / cb) / math.log(b.d0 / a.d0) if ca > cb else 3.0
        return ca * ((n - 1) / (a.n - 1)) ** q


def _failed(studied, results) -> str | None:
    """A level that did not finish (unstable, unconverged), or nothing left to estimate: refining cannot mend
    it, and a tolerance "met" on no quantity would be a success signal with no answer behind it."""
    bad = failed_levels([cost(r) for r in results[:3]])
    if bad:
        return f"a level did not finish: {bad}"
    q = next((q for q in studied if q["status"] == "failed"), None)
    if q:
        return f"{q['name']}: {q['note']}"
    if not studied:
        return "no quantity to estimate: the levels gave no values"
    return None


def _blocked(studied, tol, rtol) -> str | None:
    for q in studied:
        if q["status"] in ("oscillating", "diverging"):
            values = ", ".join(f"{v:.6g}" for v in q["values"]) if isinstance(q.get("values"), list) else ""
            return f"{q['name']} does not converge ({q['status']}: {q['note']}{'; values ' + values if values else ''})"
    return None


def candidates(case) -> list[str]:
    """The schemes ``case`` takes (its own first)."""
    out = []
    for m in (case.method, *METHODS):
        if m in out:
            continue
        try:
            case.replace(method=m)
        except CaseError:
            continue
        out.append(m)
    return out


def run_to_tolerance(case, *, tol=None, rtol=None, quantity=None, method=None, n_start: int = 15,
                     ratio: float = 1.4, max_runs: int = 8, directory=None) -> dict:  # fmt: skip
    """Refine ``case`` until the named quantities' (``quantity``: a name or a list; default every scalar one)
    error bands meet ``tol + rtol |phi|``. Returns a JSON-able dict: ``status`` ("met" | "refused"),
    ``reason``, ``method``, ``n``, ``quantities`` (the finest triple's studies), ``levels``, ``particle_steps``
    and ``seconds`` (every run), and ``candidates`` (the scheme choice, for ``method="auto"``)."""
    if tol is None and rtol is None:
        raise CaseError("--tol", "give --tol (absolute, in the quantity's units) or --rtol (relative), or both")
    for flag, value in (("--tol", tol), ("--rtol", rtol)):
        if value is not None and not (value > 0 and math.isfinite(value)):
            raise CaseError(flag, f"must be a finite number > 0, got {value!r}")
    names = [quantity] if isinstance(quantity, str) else (list(quantity) if quantity else None)
    known = [*quantity_names(case), "E2(field)"]
    for name in names or ():
        if name not in known:  # before any run
            raise CaseError("--quantity", f"{name!r} is not a quantity of this case; it has {', '.join(known)}")
    n_start = guard_finest(case, n_start)  # before any loop over the counts
    check_cache(directory)
    ns = level_counts(n_start, ratio, accept=accepts(case))
    methods = candidates(case) if method == "auto" else [method or case.method]
    trials, chosen, table = [], None, []
    for m in methods:
        log.info(f"{case.name} ({m}): start levels n = {', '.join(map(str, ns))}")
        trial = Trial(case.replace(method=m), ns, names, directory)
        trials.append(trial)
        studied = trial.studies()
        reason = _failed(studied, trial.results) or _blocked(studied, tol, rtol)
        n_next = None if reason else trial.predict(studied, tol, rtol)
        predicted = trial.predicted_cost(n_next) if n_next else cost(trial.results[0])["particle_steps"]
        table.append({"method": m, "n_predicted": n_next or trial.results[0].n, "predicted_particle_steps": predicted,
                      "refused": reason})  # fmt: skip
        if reason is None and (chosen is None or predicted < chosen[1]):
            chosen = (trial, predicted)
    out = {"case": case.name, "tol": tol, "rtol": rtol, "candidates": table if method == "auto" else None, "note": None}
    if not case.steady and not isinstance(case.dt, str):
        out["note"] = (f"run.dt = {case.dt:g} is fixed: every level takes it, so the bands cover the spacing's error,"
                       " not the time step's; `cpsph verify` measures the time step's share")  # fmt: skip
    trial = chosen[0] if chosen else trials[0]
    status, reason, blind = "met", None, 0
    while True:
        studied = trial.studies()
        reason = _blocked(studied, tol, rtol)
        if _failed(studied, trial.results):
            status, reason = "refused", _failed(studied, trial.results)
            break
        if reason and blind >= MAX_BLIND:
            status = "refused"
            break
        n_next = None if reason else trial.predict(studied, tol, rtol)
        early = [q["name"] for q in studied if not q["asymptotic"] and q["status"] == "converging"]
        by_ratio = None
        if (reason or (early and n_next is not None)) and blind < MAX_BLIND:
            # not converging, or not yet asymptotic (its band is a cautious one, Fs = 3): the coarse levels may be
            # pre-asymptotic, so one more level by the ratio, unless the cautious prediction is cheaper still
            blind += 1
            fine = trial.results[0]
            step = int(round((fine.n - 1) * ratio)) + 1
            if n_next is None or step < n_next:
                n_next, by_ratio = step, reason or f"{', '.join(early)} not yet in the asymptotic range"
        if n_next is None:
            break
        runs = len(trial.results)  # the chosen scheme's levels (the other candidates' start levels not counted)
        if runs >= max_runs:
            status, reason = "refused", f"the tolerance is not met after {runs} runs (at most {max_runs})"
            break
        # a box's edges are whole numbers of spacings: the first count from n_next up that the case takes, searched
        # after the count's own range is checked (the search is bounded) and guarded for memory before it runs
        try:
            trial.case.replace(n=n_next, spacing=None)
        except CaseError as exc:
            status, reason = "refused", f"the predicted level n = {n_next} cannot run: {exc}"
            break
        taken = nearest_accepted(n_next, n_next, n_next + FINEST_WINDOW, accepts(trial.case))
        if taken is None:
            status, reason = "refused", f"no count from n = {n_next} to {n_next + FINEST_WINDOW} is one this case takes"
            break
        try:
            guard_memory(trial.case.replace(n=taken, spacing=None))
        except CaseError as exc:
            status, reason = "refused", f"the predicted level n = {taken} does not fit: {exc}"
            break
        n_next = taken
        if by_ratio:
            log.info(f"  {by_ratio}; refining by the ratio to n = {n_next}")
        else:
            log.info(f"  predicted n = {n_next} (about {trial.predicted_cost(n_next):.3g} particle-steps)")
        trial.results.insert(0, run_level(trial.case, n_next, directory=directory))
    levels = [cost(r) for t in trials for r in t.results]
    fine = trial.results[0]
    return out | {
        "status": status,
        "reason": reason,
        "method": trial.case.method,
        "n": fine.n,
        "spacing": fine.d0,
        "particles": len(fine.x),
        "quantities": [q | {"tolerance": tolerance_of(q, tol, rtol)} for q in studied],
        "levels": levels,
        "particle_steps": sum(level["particle_steps"] for level in levels),
        "seconds": round(sum(level["seconds"] for level in levels), 3),
    }
