"""A run's heat flows as the notebooks set them beside finite elements': per region, the report's defect in
watts, the flux the boundary conditions give at cpsph's surface temperatures, area-weighted means, the
comparison table and its bar chart (matplotlib, on the caller's axes).

The boundary report (:mod:`cpsph.runner.report`) gives per region its area, its reported flow and its surface
temperatures, and a balance whose ``defect`` is relative to the largest of the flows, the stored rate and
the sources; the reported flows of the held and convective regions carry that defect by area, so that they
balance dE/dt. What an engineer compares with a conservative method is then both: the reported flow, and
the *surface flux* of a region with constant data, the condition's own flux at the report's area-weighted
mean temperature,

.. math:: Q_r = A_r \\, \\big[ q + h (T_\\infty - \\bar T_r) \\big],

which the defect does not enter (a convective or flux region; exact where q, h and T_inf are constants on it).
"""

from __future__ import annotations

import numpy as np


def regions_of(report: dict) -> dict:
    """A report's regions by name (each the report's dict: area, flow, T_min, T_max, T_mean, ...)."""
    return {g["region"]: g for g in report["regions"]}


def defect_watts(report: dict) -> float:
    """The report's defect in W: the relative ``defect`` times its scale, the largest of |dE/dt|, |sources|
    and every region's |flow|."""
    b = report["balance"]
    scale = max([abs(b["stored_rate"]), abs(b["sources"])] + [abs(g["flow"]) for g in report["regions"]])
    return b["defect"] * scale


def balance_rel(report: dict) -> float:
    """|sum of the reported flows| over the largest |flow|: the reported flows' balance (steady: dE/dt = 0)."""
    flows = [g["flow"] for g in report["regions"]]
    return abs(sum(flows)) / max(abs(f) for f in flows)


def surface_flux(report: dict, tables: dict) -> dict:
    """Per region named in ``tables`` (name -> its ``[boundary.<name>]`` table as in the case file, with
    constant ``q``, ``h`` and ``T_inf``; ``q`` 0 and ``h`` 0 where absent), the surface flux
    ``A (q + h (T_inf - T_mean))`` (W, inward positive) at the report's area-weighted mean temperature."""
    g = regions_of(report)
    out = {}
    for name, b in tables.items():
        q, h = float(b.get("q", 0)), float(b.get("h", 0))
        inflow = q + h * (float(b["T_inf"]) - g[name]["T_mean"]) if h else q
        out[name] = g[name]["area"] * inflow
    return out


def area_mean(regions: dict, areas: dict, key: str = "T_mean") -> float:
    """The area-weighted mean of ``key`` over the regions named in ``areas`` (name -> area): ``regions``
    name -> a dict with ``key`` (cpsph's report or a FEM record's regions)."""
    return sum(regions[n][key] * a for n, a in areas.items()) / sum(areas.values())


def cell(row: dict, column: str) -> str:
    """One cell of a comparison table: the value of ``column`` in ``row`` (a column starting "cpsph" falls
    back to the row's "cpsph" value); integers as they are, |v| >= 100 to 4 significant digits, else 3
    decimals; "-" for none."""
    v = row.get(column, row.get("cpsph") if column.startswith("cpsph") else None)
    if v is None:
        return "-"
    return f"{v:d}" if isinstance(v, (int, np.integer)) else f"{v:.4g}" if abs(v) >= 100 else f"{v:.3f}"


def table(rows, columns) -> list[list[str]]:
    """``rows`` (what, {column: value}) as text: per row its label then :func:`cell` of each of ``columns``."""
    return [[what] + [cell(row, c) for c in columns] for what, row in rows]


def markdown(text_rows, columns) -> str:
    """:func:`table`'s rows as a Markdown table under the header ``columns`` (first column unnamed)."""
    lines = ["| | " + " | ".join(columns) + " |", "|---|" + "---|" * len(columns)]
    return "\n".join(lines + ["| " + " | ".join(line) + " |" for line in text_rows])


def flow_bars(ax, columns: dict, regions, colours: dict, *, title: str = "",
              ylabel: str = "steady heat flow (W, inward positive)"):  # fmt: skip
    """The flow per region of each column (label -> {region: W}) as grouped bars on ``ax``: one group per
    region, the columns side by side within 0.8 of a tick (coloured by ``colours[label]``), a zero line,
    the regions as tick labels, a legend."""
    width = 0.8 / len(columns)
    for i, (label, v) in enumerate(columns.items()):
        ax.bar(np.arange(len(regions)) + (i - (len(columns) - 1) / 2) * width, [v[n] for n in regions], width,
               label=label, color=colours[label])  # fmt: skip
    ax.axhline(0.0, color="k", lw=0.6)
    ax.set_xticks(range(len(regions)), regions)
    ax.set(ylabel=ylabel, title=title)
    ax.legend(fontsize=8)


def slug(label: str) -> str:
    """A column label as a JSON key: spaces to underscores, ``FEM_P`` / ``FEM_Q`` to ``fem_p`` / ``fem_q``."""
    return label.replace(" ", "_").replace("FEM_P", "fem_p").replace("FEM_Q", "fem_q")
