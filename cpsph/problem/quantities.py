"""The quantities of interest a case reports: its ``[report]`` table (docs/cases.md, "[report]").

::

    [report]
    points = { centre = [0.5, 0.5, 0.5] }                                   # T at named points
    lines = { diagonal = { from = [0, 0, 0], to = [1, 1, 1], points = 21 } }  # T along straight lines
    flows = ["xmin", "hole"]       # boundary regions' heat flow (W, inward positive)
    extremes = ["hole", "field"]   # regions' min and max surface T; "field": over every particle
    averages = ["steel", "xmax"]   # a material's volume-mean T, or a region's area-mean surface T
                                   # (a name that is both, "default" often, is the material)
    time = 0.1                     # which output (default: the last); one of run.outputs

Here the table is read and checked, each refusal one line naming the field (``report.points.hot: ...``).
What the names evaluate to on a run is :mod:`cpsph.runner.quantities`; the table does not change the
run, so it stays out of the case's fingerprint (:func:`cpsph.problem.case.fingerprint`).
"""

from __future__ import annotations

import math
import re
from dataclasses import dataclass

from ..errors import CaseError
from .fields import key, number, show

REPORT_KEYS = (
    "points",  # { name = [x, y, z], ... }: the temperature at each point (interpolated)
    "lines",  # { name = { from = [x, y, z], to = [x, y, z], points = N }, ... }: profiles
    "flows",  # [region, ...]: each boundary region's heat flow (W)
    "extremes",  # [region or "field", ...]: min and max temperature on the region's surface (or everywhere)
    "averages",  # [material or region, ...]: a material's volume-mean T, a region's area-mean surface T
    "time",  # the output reported (default: the last); one of run.outputs
)
LINE_KEYS = ("from", "to", "points")
FIELD = "field"  # the extremes' name for the whole field
MAX_POINTS = 1000  # named points
MAX_LINE_POINTS = 10_000  # the points of every line together
BOX_TOLERANCE = 1e-9  # a point this fraction of the box's size outside it is in it
_NAME = re.compile(r"[A-Za-z0-9_-][A-Za-z0-9._-]{0,99}")  # the case's name rule (cpsph.problem.case.check_name)
NAME_RULE = "a word of ASCII letters, digits, '-', '_' and '.', not starting with '.', 1 to 100 characters"


@dataclass(frozen=True)
class Report:
    """What a case reports (its ``[report]``): names in the file's order."""

    points: tuple = ()  # ((name, (x, y, z)), ...)
    lines: tuple = ()  # ((name, (x0, y0, z0), (x1, y1, z1), npoints), ...)
    flows: tuple = ()  # region names
    extremes: tuple = ()  # region names, or FIELD
    averages: tuple = ()  # material or region names
    time: float | None = None  # the output reported; None: the last


def parse_report(doc, *, bounds, regions, materials) -> Report:
    """The ``[report]`` table as a :class:`Report`. ``bounds``: the domain's bounding box ``(lower, upper)``;
    ``regions``: the case's boundary region names; ``materials``: its material names."""
    if not isinstance(doc, dict):
        raise CaseError("report", "must be a table (points, lines, flows, extremes, averages, time)")
    for k in doc:
        if k not in REPORT_KEYS:
            raise CaseError(f"report.{key(k)}", f"unknown key; known keys of [report]: {', '.join(REPORT_KEYS)}")
    regions, materials = tuple(regions), tuple(materials)
    points = _points(doc.get("points", {}), bounds)
    lines = _lines(doc.get("lines", {}), bounds)
    flows = _names(doc.get("flows", []), "report.flows", regions, "boundary regions")
    extremes = _names(doc.get("extremes", []), "report.extremes", (*regions, FIELD), "boundary regions, or 'field'")
    averages = _names(doc.get("averages", []), "report.averages", (*materials, *regions), "materials, regions")
    time = doc.get("time")
    if time is not None:
        time = float(number(time, "report.time", positive=True))
    return Report(points, lines, flows, extremes, averages, time)


def check_time(report: Report | None, outputs) -> None:
    """``report.time`` must be one of the run's output times (after overrides)."""
    if report is None or report.time is None:
        return
    if not any(abs(report.time - t) <= 1e-9 * max(abs(t), 1e-300) for t in outputs):
        raise CaseError(
            "report.time",
            f"{report.time:g} is not an output time; run.outputs: {', '.join(f'{t:g}' for t in outputs)}",
        )


def output_index(report: Report | None, times) -> int:
    """The index into ``times`` of the output the report reads: ``report.time``'s, or the last."""
    if not len(times):
        raise CaseError("report.time", "the run has no outputs to report")
    if report is None or report.time is None:
        return len(times) - 1
    for k, t in enumerate(times):
        if abs(report.time - t) <= 1e-9 * max(abs(t), 1e-300):
            return k
    raise CaseError(
        "report.time", f"{report.time:g} is not among the run's outputs {', '.join(f'{t:g}' for t in times)}"
    )


def dump_report(report: Report) -> dict:
    """The report as plain data (the summary's description of the case)."""
    return {
        "points": {name: list(p) for name, p in report.points},
        "lines": {name: {"from": list(a), "to": list(b), "points": n} for name, a, b, n in report.lines},
        "flows": list(report.flows),
        "extremes": list(report.extremes),
        "averages": list(report.averages),
        "time": report.time,
    }


# ---- pieces ---------------------------------------------------------------------------------------


def _name(name, where) -> str:
    if not isinstance(name, str) or not _NAME.fullmatch(name):
        raise CaseError(where, f"a name must be {NAME_RULE}, got {show(name)}")
    return name


def _point(value, where, bounds) -> tuple:
    lo, hi = bounds
    size = max(max(b - a for a, b in zip(lo, hi)), 1e-300)
    box = ", ".join(f"[{a:g}, {b:g}]" for a, b in zip(lo, hi))
    ok = isinstance(value, list) and len(value) == 3
    ok = ok and all(not isinstance(v, bool) and isinstance(v, (int, float)) for v in value)
    ok = ok and all(isinstance(v, float) or v.bit_length() < 1000 for v in value)
    p = tuple(float(v) for v in value) if ok else ()
    ok = ok and all(math.isfinite(c) for c in p)
    ok = ok and all(a - BOX_TOLERANCE * size <= c <= b + BOX_TOLERANCE * size for c, a, b in zip(p, lo, hi))
    if not ok:
        raise CaseError(where, f"must be 3 numbers inside the domain's bounding box {box}, got {show(value)}")
    return p


def _table(value, where, what):
    if not isinstance(value, dict):
        raise CaseError(where, f"must be a table of {what}, got {show(value)}")
    return value


def _points(doc, bounds) -> tuple:
    doc = _table(doc, "report.points", "named points: { name = [x, y, z], ... }")
    if len(doc) > MAX_POINTS:
        raise CaseError("report.points", f"at most {MAX_POINTS} points, got {len(doc)}")
    return tuple((_name(n, "report.points"), _point(p, f"report.points.{key(n)}", bounds)) for n, p in doc.items())


def _lines(doc, bounds) -> tuple:
    doc = _table(doc, "report.lines", "named lines: { name = { from = [x, y, z], to = [x, y, z], points = N } }")
    out, total = [], 0
    for name, line in doc.items():
        where = f"report.lines.{key(name)}"
        _name(name, "report.lines")
        line = _table(line, where, "from, to, points")
        for k in line:
            if k not in LINE_KEYS:
                raise CaseError(f"{where}.{key(k)}", f"unknown key; known keys of a line: {', '.join(LINE_KEYS)}")
        for k in LINE_KEYS:
            if k not in line:
                raise CaseError(f"{where}.{k}", "a line needs from = [x, y, z], to = [x, y, z] and points = N")
        a, b = _point(line["from"], f"{where}.from", bounds), _point(line["to"], f"{where}.to", bounds)
        n = line["points"]
        if isinstance(n, bool) or not isinstance(n, int) or not 2 <= n <= MAX_LINE_POINTS:
            raise CaseError(f"{where}.points", f"must be an integer from 2 to {MAX_LINE_POINTS}, got {show(n)}")
        if a == b:
            raise CaseError(f"{where}.to", "must differ from the line's from")
        total += n
        if total > MAX_LINE_POINTS:
            raise CaseError(f"{where}.points", f"at most {MAX_LINE_POINTS} line points in all, got {total} so far")
        out.append((name, a, b, n))
    return tuple(out)


def _names(value, where, accepted, what) -> tuple:
    if isinstance(value, str):
        value = [value]
    if not isinstance(value, list):
        raise CaseError(where, f"must be a list of names ({what}), got {show(value)}")
    for name in value:
        if name not in accepted:
            raise CaseError(where, f"unknown name {show(name)}; accepted ({what}): {', '.join(accepted)}")
    return tuple(dict.fromkeys(value))
