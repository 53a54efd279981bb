"""matplotlib curves as in the paper's figures: numeric values as markers against the exact line.

- :func:`profile_plot`: a field along straight lines at several times; the exact (or reference) solution
  is evaluated densely on the line (through :func:`cpsph.runner.solver.reference_fn`, so the cylinder series
  and the fgm 1-D reference work as expressions do).
- :func:`refinement_plot`: the same line and time for several resolutions.
- :func:`radial_plot`: the cylinder's ring averages against the series, ``T(r)`` on a section.
- :func:`e2_plot`: log-log E2 against the spacing, with a slope-2 guide and the fitted order per time.

Each takes an optional ``ax`` and returns the matplotlib Figure; ``filename`` writes a PNG.
"""

from __future__ import annotations

import numpy as np

from .sample import along_line, output_index, ring_profile

MARKERS = "os^Dv<>p"
DPI = 110


def _axes(ax, size=(6.0, 4.2)):
    if ax is not None:
        return ax.figure, ax
    from matplotlib.figure import Figure  # no pyplot: no GUI backend, no global state

    fig = Figure(figsize=size, dpi=DPI, layout="constrained")
    return fig, fig.add_subplot()


def _save(fig, filename):
    if filename:
        fig.savefig(filename, dpi=DPI)
    return fig


def _colours(n):
    from matplotlib import colormaps

    cmap = colormaps["viridis"]
    return [cmap(v) for v in np.linspace(0.0, 0.85, max(n, 1))]


def exact_on(case, pts: np.ndarray):
    """``t -> T_exact`` at points ``pts`` (M, 3), or None when the case has none."""
    from ..problem.reference import reference_fn

    return reference_fn(case, np.asarray(pts, float))


def _abscissa(p0, p1, s, coord):
    if coord == "s":
        return s
    a = "xyz".index(coord)
    p0, p1 = np.asarray(p0, float), np.asarray(p1, float)
    return p0[a] + (p1[a] - p0[a]) * s / np.linalg.norm(p1 - p0)


def profile_plot(
    result,
    lines,
    times=None,
    *,
    coord: str = "s",
    ax=None,
    xlabel=None,
    ylabel="T",
    title=None,
    dense: int = 201,
    filename=None,
):
    """Field ``T`` along each line of ``lines`` (``[(p0, p1, label), ...]``) at ``times`` (default: all).

    Numeric values are markers (the particles on the line); the exact solution is a line. ``coord``
    names the abscissa: ``"s"`` (arc length from p0) or one of ``"x" "y" "z"``.
    """
    fig, ax = _axes(ax, size=(8.4, 4.4))
    ks = range(len(result.times)) if times is None else [output_index(result, t) for t in times]
    ks = list(ks)
    colours = _colours(len(ks))
    for li, (p0, p1, name) in enumerate(lines):
        pts = np.linspace(p0, p1, dense)
        s_dense = np.linalg.norm(pts - np.asarray(p0, float), axis=1)
        ref = exact_on(result.case, pts)
        for j, k in enumerate(ks):
            t = result.times[k]
            s, v = along_line(result, k, p0, p1)
            tag = f"{name}, t = {t:g}" if name else f"t = {t:g}"
            ax.plot(
                _abscissa(p0, p1, s, coord),
                v,
                MARKERS[li % len(MARKERS)],
                color=colours[j],
                mfc="none",
                ms=5,
                label=f"{tag} (SPH)",
            )
            if ref is not None:
                ls = ("-", "--", ":", "-.")[li % 4]
                ax.plot(_abscissa(p0, p1, s_dense, coord), ref(t), ls, color=colours[j], lw=1.2, label=f"{tag} (exact)")
    ax.set_xlabel(xlabel or (coord if coord != "s" else "distance along the line"))
    ax.set_ylabel(ylabel)
    if title:
        ax.set_title(title)
    ax.grid(alpha=0.3)
    ax.legend(fontsize=7, loc="center left", bbox_to_anchor=(1.01, 0.5))
    return _save(fig, filename)


def refinement_plot(results, line, t, *, coord="s", ax=None, xlabel=None, title=None, dense=201, filename=None):
    """One line at time ``t`` for several results (resolutions): markers per resolution, one exact line."""
    fig, ax = _axes(ax)
    p0, p1 = line[0], line[1]
    colours = _colours(len(results))
    for j, r in enumerate(results):
        k = output_index(r, t)
        s, v = along_line(r, k, p0, p1)
        ax.plot(
            _abscissa(p0, p1, s, coord),
            v,
            MARKERS[j % len(MARKERS)],
            color=colours[j],
            mfc="none",
            ms=5,
            label=f"n = {r.n} (d0 = {r.d0:.3g})",
        )
    pts = np.linspace(p0, p1, dense)
    ref = exact_on(results[-1].case, pts)
    if ref is not None:
        s_dense = np.linalg.norm(pts - np.asarray(p0, float), axis=1)
        ax.plot(_abscissa(p0, p1, s_dense, coord), ref(results[-1].times[output_index(results[-1], t)]), "k-", lw=1.2)
        ax.lines[-1].set_label("reference")
    ax.set_xlabel(xlabel or coord)
    ax.set_ylabel("T")
    ax.set_title(title or f"t = {t:g}")
    ax.grid(alpha=0.3)
    ax.legend(fontsize=8)
    return _save(fig, filename)


def radial_plot(result, times=None, *, z: float = 1.0, ax=None, title=None, dense: int = 201, filename=None):
    """Cylinder: the ring averages of ``T`` on the layer nearest ``z`` (markers) against the series (lines)."""
    fig, ax = _axes(ax)
    d = result.case.domain
    ks = range(len(result.times)) if times is None else [output_index(result, t) for t in times]
    ks = list(ks)
    colours = _colours(len(ks))
    r_dense = np.linspace(0.0, d.radius, dense)
    pts = np.column_stack([d.centre[0] + r_dense, np.full(dense, d.centre[1]), np.full(dense, z)])
    ref = exact_on(result.case, pts)
    for j, k in enumerate(ks):
        t = result.times[k]
        r, v = ring_profile(result, k, z)
        ax.plot(r, v, MARKERS[j % len(MARKERS)], color=colours[j], mfc="none", ms=5, label=f"t = {t:g} (SPH)")
        if ref is not None:
            ax.plot(r_dense, ref(t), "-", color=colours[j], lw=1.2, label=f"t = {t:g} (series)")
    ax.set_xlabel("r")
    ax.set_ylabel("T")
    if title:
        ax.set_title(title)
    ax.grid(alpha=0.3)
    ax.legend(fontsize=8)
    return _save(fig, filename)


def observed_order(d0s, e2s) -> float:
    """The slope of log E2 against log d0 (least squares)."""
    return float(np.polyfit(np.log(d0s), np.log(e2s), 1)[0])


def pareto_front(points) -> list[int]:
    """Indices of the (cost, error) pairs that no other pair beats in both, by increasing cost.

    A point is on the front when every cheaper point has a larger error (ties in cost: the smaller error).
    """
    order = sorted(range(len(points)), key=lambda i: (points[i][0], points[i][1]))
    front, best = [], np.inf
    for i in order:
        if points[i][1] < best:
            front.append(i)
            best = points[i][1]
    return front


def e2_plot(table, *, ax=None, title=None, filename=None):
    """Log-log E2 against the spacing d0 from ``table = {t: [(n, d0, e2), ...]}``, with a slope-2 guide.

    Each time's legend entry carries its fitted order; the markers are labelled with n.
    """
    fig, ax = _axes(ax)
    colours = _colours(len(table))
    all_d0, all_e2 = [], []
    for j, (t, rows) in enumerate(sorted(table.items())):
        rows = sorted(rows, key=lambda r: r[1])
        n, d0, e2 = (np.array(c, float) for c in zip(*rows))
        order = observed_order(d0, e2) if len(rows) > 1 else float("nan")
        ax.loglog(
            d0,
            e2,
            MARKERS[j % len(MARKERS)] + "-",
            color=colours[j],
            mfc="none",
            label=f"t = {t:g} (order {order:.2f})",
        )
        all_d0.extend(d0)
        all_e2.extend(e2)
    if all_d0:
        d = np.array([min(all_d0), max(all_d0)])
        anchor = np.exp(np.mean(np.log(all_e2))) / np.exp(np.mean(np.log(all_d0))) ** 2
        ax.loglog(d, 0.5 * anchor * d**2, "k--", lw=1, label="slope 2")
        for nv, dv, ev in rows:
            ax.annotate(f"n={int(nv)}", (dv, ev), textcoords="offset points", xytext=(4, -10), fontsize=7)
    ax.set_xlabel("spacing d0")
    ax.set_ylabel("E2")
    if title:
        ax.set_title(title)
    ax.grid(alpha=0.3, which="both")
    ax.legend(fontsize=8)
    return _save(fig, filename)
