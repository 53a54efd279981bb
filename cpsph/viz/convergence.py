"""The pictures of a refinement study (:func:`cpsph.runner.verify.verify`) and of estimates against true errors.

- :func:`verification_figure`: one panel per scalar quantity, its values against the spacing, the
  extrapolated value at ``h = 0`` with the error band of the finest level, and the curve
  ``phi_ext + (phi1 - phi_ext) (h / h1)^p`` through the levels where they converge; a last panel gives the
  relative changes of the field (and profiles) between levels, log-log.
- :func:`effectivity_chart`: the effectivity (estimate over true error) per case, scheme and quantity, on a
  log axis with the band 0.5-3 shaded and 1 marked.

Each returns a matplotlib Figure (no pyplot); ``filename`` writes a PNG.
"""

from __future__ import annotations

import math

import numpy as np

from .curves import DPI, MARKERS, _colours, _save

MAX_PANELS = 8


def _figure(panels, width=3.3, height=2.8):
    from matplotlib.figure import Figure

    cols = min(panels, 4)
    rows = int(math.ceil(panels / cols))
    fig = Figure(figsize=(width * cols, height * rows), dpi=DPI, layout="constrained")
    axes = fig.subplots(rows, cols, squeeze=False).ravel()
    for ax in axes[panels:]:
        ax.set_visible(False)
    return fig, axes


def _scalar_panel(ax, q):
    h = np.asarray(q["spacings"], dtype=float)
    v = np.asarray(q["values"], dtype=float)
    ax.plot(h, v, "o", color="C0", label="levels")
    ext, U, p = q.get("extrapolated"), q.get("error_estimate"), q.get("order")
    if q["status"] == "converging" and ext is not None and p:
        s = np.linspace(0.0, h.max(), 60)
        ax.plot(s, ext + (v[0] - ext) * (s / h[0]) ** p, "-", color="C0", lw=1, alpha=0.7)
        ax.plot([0.0], [ext], "*", color="C3", ms=9, label=f"extrapolated (p = {p:.2f})")
    if U is not None and np.isfinite(v[0]):
        ax.errorbar([h[0]], [v[0]], yerr=[U], fmt="none", ecolor="C1", capsize=4, label=f"band U = {U:.2g}")
    if q.get("exact") is not None:
        ax.axhline(q["exact"], color="k", lw=0.8, ls="--", label="exact")
    ax.set_xlim(left=0.0)
    ax.set_xlabel("spacing" if q.get("kind") != "time" else "dt")
    unit = f" ({q['unit']})" if q.get("unit") else ""
    ax.set_title(f"{q['name']}{unit}: {q['status']}", fontsize=9)
    ax.grid(alpha=0.3)
    ax.legend(fontsize=6)


def _changes_panel(ax, qs):
    for i, q in enumerate(qs):
        ch = (q.get("values") or {}).get("relative_change")
        if not ch:
            continue
        h = np.asarray(q["spacings"], dtype=float)
        mid = np.sqrt(h[:-1] * h[1:])  # a change between two levels, at their geometric mean spacing
        label = q["name"] + (f" (p = {q['order']:.2f})" if q.get("order") else f" ({q['status']})")
        ax.loglog(mid, ch, MARKERS[i % len(MARKERS)] + "-", label=label)
        if q.get("true_error") is not None:
            ax.loglog([h[0]], [q["true_error"]], MARKERS[i % len(MARKERS)], mfc="none", color="k")
    ax.set_xlabel("spacing")
    ax.set_ylabel("relative change between levels")
    ax.set_title("fields and profiles", fontsize=9)
    ax.grid(alpha=0.3, which="both")
    ax.legend(fontsize=6)


def verification_figure(study: dict, *, filename=None, time: bool = False):
    """The study's quantities (``time=True``: its time-step study's) against spacing (or dt)."""
    part = study["time"] if time else study
    qs = part["quantities"]
    scalars = [q for q in qs if isinstance(q.get("values"), list) and q.get("values")][: MAX_PANELS - 1]
    vectors = [q for q in qs if isinstance(q.get("values"), dict)]
    fig, axes = _figure(len(scalars) + (1 if vectors else 0))
    for ax, q in zip(axes, scalars):
        _scalar_panel(ax, q | ({"kind": "time"} if time else {}))
    if vectors:
        _changes_panel(axes[len(scalars)], vectors)
    fig.suptitle(f"{study['case']} ({study['method']}): refinement study", fontsize=10)
    return _save(fig, filename)


LOW, HIGH = 0.5, 3.0  # the band the estimates should fall in (issue: 0.5-3 in the asymptotic range)


def effectivity_chart(rows, *, filename=None, ax=None):
    """``rows``: dicts with ``case``, ``method``, ``name``, ``effectivity``, ``asymptotic`` (from
    :func:`cpsph.runner.verify.verify`'s quantities). Filled markers: levels in the asymptotic range."""
    from .curves import _axes

    rows = [r for r in rows if r.get("effectivity") is not None]
    fig, ax = _axes(ax, size=(8.0, 4.4))
    methods = sorted({r["method"] for r in rows})
    colours = dict(zip(methods, _colours(len(methods))))
    labels = sorted({f"{r['case']}: {r['name']}" for r in rows})
    where = {label: i for i, label in enumerate(labels)}
    offset = {m: (i - (len(methods) - 1) / 2) * 0.12 for i, m in enumerate(methods)}
    for m in methods:
        labelled = False
        for filled in (True, False):
            sel = [r for r in rows if r["method"] == m and bool(r.get("asymptotic")) == filled]
            if not sel:
                continue
            y = [where[f"{r['case']}: {r['name']}"] + offset[m] for r in sel]
            ax.semilogx([r["effectivity"] for r in sel], y, "o", color=colours[m], mfc=colours[m] if filled else "none",
                        label=None if labelled else m)  # fmt: skip
            labelled = True
    ax.axvspan(LOW, HIGH, color="C2", alpha=0.12, lw=0)
    ax.axvline(1.0, color="k", lw=0.8)
    ax.set_yticks(range(len(labels)), labels, fontsize=7)
    ax.set_xlabel("effectivity: estimated error band / true error (open: not asymptotic)")
    ax.grid(alpha=0.3, axis="x", which="both")
    ax.legend(fontsize=7, loc="lower right")
    return _save(fig, filename)
