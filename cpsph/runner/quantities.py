"""The quantities of interest of a run: what its case's ``[report]`` names (:mod:`cpsph.problem.quantities`),
or a default set, evaluated on a :class:`cpsph.runner.result.Result` (a fresh or a cached one) at one output.

:func:`evaluate` returns one dict per quantity::

    {"name": "T(centre)", "kind": "point", "of": "centre", "value": 1.23, "unit": "K", "t": 0.5,
     "exact": 1.2301, "x": [0.5, 0.5, 0.5]}

Names and kinds:

- ``T(<point>)``, kind ``point``: the field at a named point, by the weighted least-squares fit of
  :func:`cpsph.discretise.interpolate.at_points` (degree 3, or 4 for a scheme of order above 3). With
  material regions the fit takes only the particles of the point's material (the field's gradient jumps
  across an interface).
- ``profile(<line>)``, kind ``line``: the field at the line's evenly spaced points; ``value`` and ``exact``
  are lists, ``s`` the distances from the line's start, ``x`` the points.
- ``flow(<region>)``, kind ``flow`` (W, inward positive): the region's heat flow of the run's report
  (:mod:`cpsph.runner.report`).
- ``T_min(<region>)``, ``T_max(<region>)``, kinds ``min``, ``max``: the extremes on the region's surface;
  ``T_min(field)``, ``T_max(field)``: over every particle.
- ``T_mean(<material>)``: the material's heat-capacity-weighted mean (its stored heat over its heat
  capacity: the volume mean where rho c is uniform in it); ``T_mean(<region>)``: the region's area-mean
  surface temperature (a name that is both, ``default`` often, is the material). Kind ``mean``.

``exact`` is the exact value where it comes cheaply: for points and lines from the case's exact expression
(a named reference, known only on the particles, is interpolated there like the field), for the field's
extremes from the exact field on the particles, for a flow on a box whose regions take whole faces by Gauss
quadrature of the exact flux (:func:`exact_flow`); None otherwise (region extremes, means).

Without a ``[report]`` the default set: the flow of every region that is not zero-flux, every region's
``T_min`` and ``T_max``, every material's ``T_mean``, and the field's extremes.
"""

from __future__ import annotations

import math

import numpy as np

from ..discretise.interpolate import REACH, at_points, nearest
from ..errors import CaseError
from ..problem import expr as _expr
from ..problem.fields import key
from ..problem.materials import all_materials, assign
from ..problem.quantities import FIELD, Report, output_index
from ..schemes import scheme


def degree_for(method: str) -> int:
    """The interpolation degree for a scheme: 3 for order <= 3, 4 above."""
    return 4 if scheme(method).order > 3 else 3


def default_report(result) -> Report:
    """The quantities a case without ``[report]`` reports (module docstring); ``result`` may be the case."""
    case = getattr(result, "case", result)
    regions = tuple(case.boundary)
    flows = tuple(name for name in regions if case.boundary[name].type != "neumann")
    materials = tuple(m.name for m in all_materials(case))
    return Report(flows=flows, extremes=(*regions, FIELD), averages=materials)


def evaluate(result, report: Report | None = None) -> list[dict]:
    """The quantities of ``report`` (default: the case's ``[report]``, else :func:`default_report`) at its
    output (``report.time``, else the last), one dict each (module docstring)."""
    case = result.case
    report = report if report is not None else (case.report or default_report(result))
    if not result.times:
        return []
    k = output_index(report, result.times)
    t = float(result.times[k])
    T = np.asarray(result.fields[k], dtype=float)
    exact_field = result.exact[k] if k < len(result.exact) else None
    entry = result.reports[k] if k < len(result.reports) else None
    regions = {r["region"]: r for r in entry["regions"]} if entry else {}
    materials = {m["material"]: m for m in entry.get("materials", [])} if entry else {}
    out = []
    sampled = _sample(result, report, T, exact_field, t)
    for name, p in report.points:
        value, exact = sampled[("point", name)]
        out.append(_q(f"T({name})", "point", name, float(value[0]), "K", t, _float(exact), x=list(p)))
    for name, a, b, n in report.lines:
        value, exact = sampled[("line", name)]
        s = np.linspace(0.0, 1.0, n) * math.dist(a, b)
        x = _line_points(a, b, n)
        out.append(
            _q(f"profile({name})", "line", name, [float(v) for v in value], "K", t,
               None if exact is None else [float(v) for v in exact], s=[float(v) for v in s], x=x.tolist())
        )  # fmt: skip
    for name in report.flows:
        r = regions.get(name)
        out.append(_q(f"flow({name})", "flow", name, _float(r["flow"]) if r else None, "W", t, exact_flow(case, name, t)))
    for name in report.extremes:
        if name == FIELD:
            ex = np.asarray(exact_field, dtype=float) if exact_field is not None else None
            lo, hi = (float(ex.min()), float(ex.max())) if ex is not None and len(ex) else (None, None)
            out.append(_q(f"T_min({FIELD})", "min", FIELD, float(T.min()), "K", t, lo))
            out.append(_q(f"T_max({FIELD})", "max", FIELD, float(T.max()), "K", t, hi))
            continue
        r = regions.get(name)
        out.append(_q(f"T_min({name})", "min", name, _float(r["T_min"]) if r else None, "K", t, None))
        out.append(_q(f"T_max({name})", "max", name, _float(r["T_max"]) if r else None, "K", t, None))
    for name in report.averages:
        source = materials.get(name) or regions.get(name)
        out.append(_q(f"T_mean({name})", "mean", name, _float(source["T_mean"]) if source else None, "K", t, None))
    return out


def names(case) -> list[str]:
    """The names :func:`evaluate` gives for ``case``'s quantities, in its order, before any run."""
    report = case.report or default_report(case)
    out = [f"T({name})" for name, _ in report.points] + [f"profile({line[0]})" for line in report.lines]
    out += [f"flow({name})" for name in report.flows]
    out += [f"{which}({name})" for name in report.extremes for which in ("T_min", "T_max")]
    return out + [f"T_mean({name})" for name in report.averages]


GAUSS_PANELS, GAUSS_POINTS = 6, 6  # per face direction: composite Gauss-Legendre, exact to ~1e-12 on smooth fields


def exact_flow(case, region: str, t: float) -> float | None:
    """The exact inward heat flow of a region, ``int k grad T_exact . n_out dA``, or None where it does not come
    cheaply: only on a box whose regions take whole faces, with an exact expression and one isotropic material.

    Composite Gauss-Legendre on each face the region takes (``GAUSS_PANELS`` panels of ``GAUSS_POINTS`` points per
    direction), with the exact gradient from the expression's symbolic derivatives.
    """
    from ..problem.domain import BOX_FACES

    exact = case.exact
    if not isinstance(exact, _expr.Expr) or case.domain.shape != "box" or case.materials or case.k_tensor is not None:
        return None
    takers = {face: case.face_condition(face) for face in BOX_FACES}
    if any(b is None for b in takers.values()):
        return None  # a face split between regions: its share of the flow needs the split's geometry
    faces = [face for face, b in takers.items() if b.name == region]
    if not faces:
        return None
    lo, hi = np.asarray(case.domain.lower, float), np.asarray(case.domain.upper, float)
    g, w = np.polynomial.legendre.leggauss(GAUSS_POINTS)
    total = 0.0
    for face in faces:
        axis, upper = "xyz".index(face[0]), face.endswith("max")
        a, b = [i for i in range(3) if i != axis]
        ua, wa = _composite(lo[a], hi[a], g, w)
        ub, wb = _composite(lo[b], hi[b], g, w)
        P = np.zeros((len(ua) * len(ub), 3))
        P[:, a], P[:, b] = np.repeat(ua, len(ub)), np.tile(ub, len(ua))
        P[:, axis] = hi[axis] if upper else lo[axis]
        weights = np.repeat(wa, len(ub)) * np.tile(wb, len(ua))
        cols = (P[:, 0], P[:, 1], P[:, 2])
        dT = np.broadcast_to(np.asarray(exact.diff("xyz"[axis]).fn(*cols, t), dtype=float), weights.shape)
        k = np.broadcast_to(np.asarray(case.k.fn(*cols, t), dtype=float), weights.shape)
        total += (1.0 if upper else -1.0) * float(np.sum(weights * k * dT))
    return total


def _composite(a, b, g, w):
    edges = np.linspace(a, b, GAUSS_PANELS + 1)
    half = 0.5 * np.diff(edges)
    mid = 0.5 * (edges[1:] + edges[:-1])
    return (mid[:, None] + half[:, None] * g).ravel(), (half[:, None] * w).ravel()


def _q(name, kind, of, value, unit, t, exact, **extra) -> dict:
    return {"name": name, "kind": kind, "of": of, "value": value, "unit": unit, "t": t, "exact": exact, **extra}


def _float(value):
    """A JSON-ready float: None for None, NaN and the infinities (a region with no patches)."""
    if value is None:
        return None
    value = float(np.asarray(value).reshape(-1)[0])
    return value if math.isfinite(value) else None


def _line_points(a, b, n) -> np.ndarray:
    s = np.linspace(0.0, 1.0, n)[:, None]
    return (1 - s) * np.asarray(a, dtype=float) + s * np.asarray(b, dtype=float)


def _sample(result, report: Report, T, exact_field, t) -> dict:
    """(value, exact) per named point and line: one interpolation of every point together."""
    groups = [
        (("point", name), f"report.points.{key(name)}", np.asarray([p], dtype=float)) for name, p in report.points
    ]
    groups += [(("line", name), f"report.lines.{key(name)}", _line_points(a, b, n)) for name, a, b, n in report.lines]
    if not groups:
        return {}
    case = result.case
    x = np.asarray(result.x, dtype=float)
    P = np.concatenate([g[2] for g in groups])
    _refuse_outside(x, P, result.d0, groups)
    columns = [T]
    named_reference = exact_field is not None and not isinstance(case.exact, _expr.Expr)
    if named_reference:  # known on the particles only: interpolated like the field
        columns.append(np.asarray(exact_field, dtype=float))
    values = _interpolate(result, x, np.stack(columns, axis=1), P)
    exact = None
    if isinstance(case.exact, _expr.Expr):
        exact = np.asarray(case.exact.fn(P[:, 0], P[:, 1], P[:, 2], t), dtype=float) * np.ones(len(P))
    elif named_reference:
        exact = values[:, 1]
    out, start = {}, 0
    for ident, _, pts in groups:
        end = start + len(pts)
        out[ident] = (values[start:end, 0], None if exact is None else exact[start:end])
        start = end
    return out


def _refuse_outside(x, P, d0, groups):
    distance, _ = nearest(x, P)
    far = np.flatnonzero(distance > REACH * d0)
    if not len(far):
        return
    i, start = int(far[0]), 0
    for _, where, pts in groups:
        if i < start + len(pts):
            p = P[i]
            at = f" (its point {i - start} of {len(pts)})" if len(pts) > 1 else ""
            raise CaseError(
                where,
                f"({p[0]:g}, {p[1]:g}, {p[2]:g}){at} lies outside the body: the nearest particle is "
                f"{distance[i] / d0:.3g} spacings away (at most {REACH:g}); give points inside the part",
            )
        start += len(pts)


def _interpolate(result, x, V, P) -> np.ndarray:
    """``V`` (N, k) at the points ``P``; with material regions each point from its own material's particles."""
    case = result.case
    degree = degree_for(case.method)
    ids = (result.boundary or {}).get("material")
    if not case.layered or ids is None:
        return at_points(x, V, P, result.d0, degree=degree)
    ids = np.asarray(ids)
    own = assign(case, P)
    out = np.empty((len(P), V.shape[1]))
    for m in np.unique(own):
        mine, rows = ids == m, own == m
        source = x[mine] if mine.sum() >= 4 else x  # a material with (almost) no particles: every particle
        values = V[mine] if mine.sum() >= 4 else V
        out[rows] = at_points(source, values, P[rows], result.d0, degree=degree)
    return out
