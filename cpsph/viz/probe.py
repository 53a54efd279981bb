"""A probe's temperature history and a line's profile, numeric beside exact (numpy, scipy; matplotlib figures).

The numeric values at a point come from the particles by the same weighted least-squares fit as the
quantities ``cpsph run`` reports (:func:`cpsph.discretise.interpolate.at_points`, degree 3, or 4 for a
fourth-order scheme), every stored output in one call, so a probe and a ``[report]`` point agree. The exact values are the case's exact or reference solution evaluated at the point itself
(:func:`cpsph.problem.reference.reference_fn`), not interpolated from the particles: the gap between the
two curves is the method's error there plus the sampling's, which vanishes at a particle.
"""

from __future__ import annotations

import numpy as np


def sample(result, columns, pts) -> np.ndarray:
    """``columns`` (``(N,)`` or ``(N, k)`` values on the particles) at the points ``pts``."""
    from ..discretise.interpolate import at_points
    from ..runner.quantities import degree_for

    pts = np.atleast_2d(np.asarray(pts, dtype=float))
    return at_points(np.asarray(result.x, dtype=float), np.asarray(columns, dtype=float), pts, result.d0,
                     degree=degree_for(result.case.method))  # fmt: skip


def in_part(result, pts) -> np.ndarray:
    """Whether each of ``pts`` lies in the part (on its surface counts), judged from the particles alone.

    Outside the particles' bounding box (beyond a thousandth of a spacing) is outside. Within it, a point
    is outside when it lies beyond the nearest boundary particle along that particle's outward normal (the
    run's boundary report: ``result.boundary["normal"]``), so the corners a cylinder leaves in its box and
    the gaps between a heat sink's fins count as outside. Without boundary normals the box alone decides.
    """
    from scipy.spatial import cKDTree

    x = np.asarray(result.x, dtype=float)
    pts = np.atleast_2d(np.asarray(pts, dtype=float))
    tol = 1e-3 * result.d0
    inside = np.all((pts >= x.min(axis=0) - tol) & (pts <= x.max(axis=0) + tol), axis=1)
    b = result.boundary
    if b is None or "normal" not in b or not inside.any():
        return inside
    on = np.asarray(b["region"]) >= 0
    normals = np.asarray(b["normal"], dtype=float)[on]
    if not len(normals):
        return inside
    xb = x[on]
    _, j = cKDTree(xb).query(pts[inside])
    beyond = np.einsum("ij,ij->i", pts[inside] - xb[j], normals[j]) > tol
    inside[np.flatnonzero(inside)[beyond]] = False
    return inside


def place(result, point) -> tuple[np.ndarray, str | None]:
    """``(point, None)`` for a point in the part (:func:`in_part`); else the nearest particle and a note
    saying so: a probe or a line end never samples outside the part, where the fit would extrapolate."""
    point = np.asarray(point, dtype=float)
    if in_part(result, point)[0]:
        return point, None
    x = np.asarray(result.x, dtype=float)
    i = int(np.argmin(np.linalg.norm(x - point, axis=1)))
    return x[i].copy(), (f"({', '.join(f'{c:.3g}' for c in point)}) is outside the part: moved to the nearest "
                         f"particle ({', '.join(f'{c:.3g}' for c in x[i])})")  # fmt: skip


def history(result, point, name: str = "T") -> np.ndarray:
    """Field ``name`` (``T``, ``T_exact`` or ``error``) at ``point`` at every stored output."""
    T = sample(result, np.asarray(result.fields, dtype=float).T, [point])[0]
    if name == "T":
        return T
    known = [e for e in result.exact if e is not None]
    exact = np.full(len(result.times), np.nan)
    if known:
        at = sample(result, np.asarray(known, dtype=float).T, [point])[0]
        exact[[i for i, e in enumerate(result.exact) if e is not None]] = at
    return exact if name == "T_exact" else T - exact


def exact_function(result, pts):
    """``t -> T_exact`` at the points ``pts`` (an array ``(m, 3)``), or None without an exact solution."""
    from ..problem.reference import reference_fn

    if not result.exact or result.exact[0] is None:
        return None
    return reference_fn(result.case, np.atleast_2d(np.asarray(pts, dtype=float)))


def exact_history(result, point):
    """The exact solution at ``point`` at every stored output, or None."""
    fn = exact_function(result, [point])
    if fn is None:
        return None
    return np.array([float(np.asarray(fn(t), dtype=float).ravel()[0]) for t in result.times])


def line_points(result, p0, p1, samples: int | None = None) -> tuple[np.ndarray, np.ndarray]:
    """``(s, pts)``: ``samples`` points from p0 to p1 (default: two per particle spacing, at least 21)."""
    p0, p1 = np.asarray(p0, dtype=float), np.asarray(p1, dtype=float)
    length = float(np.linalg.norm(p1 - p0))
    if samples is None:
        samples = max(21, int(round(2 * length / result.d0)) + 1)
    pts = np.linspace(p0, p1, samples)
    return np.linspace(0.0, length, samples), pts


def profile(result, k: int, p0, p1, name: str = "T", samples: int | None = None):
    """``(s, v, exact)`` along p0-p1 at output ``k``: the numeric field sampled from the particles and the
    exact solution at the same points (None without one; for ``name = "error"`` the numeric error only)."""
    s, pts = line_points(result, p0, p1, samples)
    T = sample(result, result.fields[k], pts)
    fn = exact_function(result, pts)
    exact = np.asarray(fn(result.times[k]), dtype=float) if fn is not None else None
    if name == "error":
        return s, (T - exact if exact is not None else np.full_like(T, np.nan)), None
    if name == "T_exact":
        return s, exact if exact is not None else np.full_like(T, np.nan), None
    return s, T, exact


def _figure(size):
    """A matplotlib Figure outside pyplot (no global state: safe in the case explorer's worker thread)."""
    from matplotlib.figure import Figure

    fig = Figure(figsize=size)
    fig.subplots_adjust(left=0.18, right=0.97, bottom=0.16, top=0.9)
    return fig, fig.add_subplot()


def _png(fig) -> bytes:
    import io

    buf = io.BytesIO()
    fig.savefig(buf, format="png", dpi=80)
    return buf.getvalue()


def _note(fig, note):
    if note:
        import textwrap

        fig.text(0.5, 0.005, "\n".join(textwrap.wrap(note, 70)), ha="center", va="bottom", fontsize=7,
                 color="tab:red")  # fmt: skip
        fig.subplots_adjust(bottom=0.3)


def history_figure(result, point, values, exact=None, *, label: str = "T", note: str | None = None):
    """The probe's history: numeric markers, the exact line where known (a matplotlib Figure); ``note``
    (e.g. that the point was moved into the part) in red below."""
    fig, ax = _figure((4.6, 3.0))
    _note(fig, note)
    t = np.asarray(result.times, dtype=float)
    if exact is not None:
        ax.plot(t, exact, "-", color="black", lw=1.2, label="exact")
    ax.plot(t, values, "o", mfc="none", color="tab:red", label=result.case.method)
    ax.set_xlabel("t")
    ax.set_ylabel(label)
    ax.set_title("probe at (" + ", ".join(f"{c:.3g}" for c in point) + ")", fontsize=9)
    ax.grid(alpha=0.3)
    ax.legend(fontsize=8)
    return fig


def profile_figure(result, k, p0, p1, s, values, exact=None, *, label: str = "T", note: str | None = None):
    """The line's profile at output ``k``: numeric markers, the exact line where known; ``note`` below."""
    fig, ax = _figure((4.6, 3.0))
    _note(fig, note)
    if exact is not None:
        ax.plot(s, exact, "-", color="black", lw=1.2, label="exact")
    ax.plot(s, values, "o", ms=3.5, mfc="none", color="tab:blue", label=result.case.method)
    ax.set_xlabel("distance from (" + ", ".join(f"{c:.3g}" for c in p0) + ")")
    ax.set_ylabel(label)
    end = ", ".join(f"{c:.3g}" for c in p1)
    ax.set_title(f"line to ({end}), t = {result.times[k]:g}", fontsize=9)
    ax.grid(alpha=0.3)
    ax.legend(fontsize=8)
    return fig
