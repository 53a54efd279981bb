# ---
# jupyter:
#   jupytext:
#     formats: ipynb,py:percent
#     text_representation:
#       extension: .py
#       format_name: percent
#       format_version: '1.3'
#       jupytext_version: 1.19.8
#   kernelspec:
#     display_name: Python 3 (ipykernel)
#     language: python
#     name: python3
# ---

# %% [markdown]
# # 08 · A wall with a steel bracket through its insulation: cpsph beside finite elements
#
# **Case** (printed below; SI units, x through the wall from the room at $x = 0$ to the outside at
# $x = 0.30$): one symmetry cell $0.30 \times 0.20 \times 0.20$ m of a wall of concrete (0.15 m, k 2.0),
# insulation (0.12 m, k 0.035) and render (0.03 m, k 0.8), with a steel bracket (k 50), a square bar
# $y, z \in [0.08, 0.12]$ from $x = 0.10$ (anchored in the concrete) through the insulation and the render
# to the outer face. It is listed first among the material regions, so it wins where it overlaps the
# layers. Inside: convection $h = 7.7$ W/(m²K) to 20 °C. Outside: $h = 25$ to −5 °C, and on the sunlit
# upper half (`where = "z > 0.1"`) an absorbed solar flux of 150 W/m² on top (a region's inward flux is
# the sum of its terms). The four cut faces are insulated (symmetry: brackets every 0.2 m both ways).
#
# **Methods**: cpsph `taylor2` (the fast scheme for several materials) and `conservative` (no defect; its
# steady state at each spacing, docs/materials.md), steady
# (`run.steady`) and transient (`rkc`, dt auto) from $T_0 = 20$ °C everywhere when the cold snap starts;
# scikit-fem Q1 and Q2 hexahedra on meshes aligned with the material planes (`cpsph.fem.case`: the
# same case object, the same regions and reports), steady and Crank-Nicolson (dt = 300 s; tiny 600 s).
#
# **Reading the flows.** cpsph reports per region the flux its boundary condition gives at the surface
# temperatures, plus a share (by area, over the convective regions) of the scheme's *defect*, the heat its
# operator does not conserve, so that the reported flows balance $dE/dt$ exactly (docs/boundaries.md).
# Both are shown: "surface flux" is $\sum_p A_p\,[q + h(T_\infty - T_p)]$, "reported" adds the defect.
# A finite-element solution conserves heat to round-off, so its two are one.
#
# **Figures**: `gallery/fig15.png` the steady temperature on the section $z = 0.10$ through the bracket and
# on the inside face, cpsph and FEM Q2; `gallery/fig16.png` the heat flow per region, the inside surface
# along lines through the bracket's footprint, the flows under refinement and the comparison table;
# `gallery/fig17.png` the cold snap over 24 h: the coldest inside-surface temperature and the flows.
#
# **Size**: `CPSPH_SIZE` = `tiny` | `quick` | `paper` sets the spacings (tiny 0.02 m, quick 0.02 and
# 0.01 m, paper down to 0.005 m); runs are cached on disk, the FEM solutions beside them as JSON.

# %%
import json
import tomllib

import numpy as np
from matplotlib.figure import Figure

import cpsph
from cpsph.fem.cached import cached_case
from cpsph.problem.case import from_dict
from cpsph.runner.cache import cached_run
from cpsph.viz import curves, flows, gallery
from cpsph.viz.sample import on_grid

CASE_TOML = """
name = "bracket-wall"
description = "A concrete wall, insulated and rendered, with a steel bracket through the insulation"

[domain]                      # one symmetry cell; x from the room (0) to the outside (0.30)
shape = "box"
lower = [0.0, 0.0, 0.0]
upper = [0.30, 0.20, 0.20]

[particles]
spacing = 0.01                # every material plane on the lattice: 31 x 21 x 21

[material]                    # the default material: what no region takes
name = "concrete"
rho = "2400"                  # kg/m^3
c = "880"                     # J/(kg K)
k = "2.0"                     # W/(m K)

[material.bracket]            # listed first: it wins where it overlaps the layers
box = [[0.10, 0.08, 0.08], [0.30, 0.12, 0.12]]
rho = "7850"
c = "460"
k = "50"

[material.insulation]
box = [[0.15, 0.0, 0.0], [0.27, 0.2, 0.2]]
rho = "30"
c = "1400"
k = "0.035"

[material.render]
box = [[0.27, 0.0, 0.0], [0.30, 0.2, 0.2]]
rho = "1800"
c = "1000"
k = "0.8"

[initial]
T = "20"                      # C: the wall before the cold snap

[boundary.inside]
faces = ["xmin"]
type = "convection"
h = "7.7"                     # W/(m^2 K)
T_inf = "20"

[boundary.sun]                # the sunlit upper half of the outer face: convection plus absorbed sun
faces = ["xmax"]
where = "z > 0.1"
type = "convection"
h = "25"
T_inf = "-5"
q = "150"                     # W/m^2

[boundary.outside]            # the rest of the outer face
faces = ["xmax"]
where = "z <= 0.1"
type = "convection"
h = "25"
T_inf = "-5"

[boundary.default]            # the four cut faces: symmetry
type = "neumann"

[run]
method = "taylor2"
steady = true
"""
print(CASE_TOML)
DOC = tomllib.loads(CASE_TOML)
CONVECTIVE = {name: DOC["boundary"][name] for name in ("inside", "sun", "outside")}
REGIONS = list(CONVECTIVE)
T_IN, T_OUT = 20.0, -5.0
H = 3600.0  # s

SIZE = gallery.size()
SPACINGS = {"tiny": [0.02], "quick": [0.02, 0.01], "paper": [0.02, 0.01, 0.005]}[SIZE]  # steady
SPACING = SPACINGS[-1]  # the figures' steady resolution
SPACING_T = {"tiny": 0.02, "quick": 0.02, "paper": 0.01}[SIZE]  # the transient's
EVERY = {"tiny": 3, "quick": 1, "paper": 1}[SIZE]  # hours between the transient's outputs (tiny: cheaper FEM reports)
T_END, OUTPUTS = 24 * H, [k * H for k in range(EVERY, 25, EVERY)]
DT_FEM = {"tiny": 600.0, "quick": 300.0, "paper": 300.0}[SIZE]  # the FEM transient's Crank-Nicolson step
FIGURES = {
    "fig15": {
        "title": "bracket wall, the steady temperature through the bracket and on the inside face",
        "paper": "none (past the paper: a multi-material part with convective, flux and insulated faces)",
        "caption": (
            "Left: the section z = 0.10 through the bracket (the room on the left, the outside on the right; "
            "material planes and the bracket outlined). Middle: the inside face x = 0, the cold bridge's "
            "footprint, with the bracket's outline projected (dashed) and the coldest point marked. Right: the "
            "outer face x = 0.30 with the bracket's end (the sunlit half above the dotted line) and the warmest "
            "point marked. Top cpsph taylor2, bottom FEM Q2 on the aligned mesh; one colour range per column."
        ),
    },
    "fig16": {
        "title": "bracket wall, steady heat flows and the inside surface: cpsph, conservative, FEM Q1 and Q2",
        "paper": "none (past the paper: cpsph against finite elements on a part of four materials)",
        "caption": (
            "(a) the steady heat flow per region (W, inward positive): cpsph's surface flux, cpsph as reported "
            "(the defect spread over the convective regions), the conservative scheme (no defect), FEM Q1 and "
            "Q2. (b) the inside surface temperature along y at z = 0.10 and along z at y = 0.10 through the "
            "bracket's footprint (cpsph taylor2). (c) the inside flow under refinement. (d) the comparison table."
        ),
    },
    "fig17": {
        "title": "bracket wall, the cold snap: 24 h from 20 C",
        "paper": "none (past the paper: a transient of a multi-material part)",
        "caption": (
            "From T = 20 C everywhere, the outside at -5 C (and the sun) from t = 0: (a) the coldest "
            "inside-surface temperature (the bracket's footprint), (b) the inside heat flow, (c) the outside "
            "and sun flows and the rate of change of the stored heat; cpsph taylor2 / rkc (surface flux solid, "
            "reported dashed) against FEM Q1 and Q2 (Crank-Nicolson); the steady values on the "
            "right edge."
        ),
    },
}
OUT = gallery.gallery_dir()
OUT.mkdir(parents=True, exist_ok=True)
try:
    from cpsph.fem import box as fem

    fem.require("skfem", "compare")
    fem.require("pyamg", "compare")
    HAVE_FEM = True
except (ImportError, cpsph.CaseError) as exc:
    HAVE_FEM = False
    print(f"no FEM comparison: {exc}")


def wall(spacing, **run):
    """The case at ``spacing``; ``run`` replaces the [run] table's keys (a transient: steady = False ...)."""
    doc = json.loads(json.dumps(DOC))
    doc["particles"] = {"spacing": spacing}
    doc["run"].update(run)
    return from_dict(doc)


def transient(spacing):
    return wall(spacing, steady=False, integrator="rkc", dt="auto", t_end=T_END, outputs=OUTPUTS)


# the clear wall (no bracket, no sun), 1-D: the reference a cold bridge is measured against
R_CLEAR = 1 / 7.7 + 0.15 / 2.0 + 0.12 / 0.035 + 0.03 / 0.8 + 1 / 25.0  # m^2 K / W
U_CLEAR = 1 / R_CLEAR
T_SI_CLEAR = T_IN - U_CLEAR * (T_IN - T_OUT) / 7.7
print(f"clear wall: U = {U_CLEAR:.4f} W/(m^2 K), {U_CLEAR * (T_IN - T_OUT) * 0.04:.4f} W through the cell's 0.04 m^2, "
      f"inside surface {T_SI_CLEAR:.3f} C")  # fmt: skip

# %% [markdown]
# ## Warm-up: compile (or load) the kernels before anything is timed

# %%
for run_keys in ({}, {"steady": False, "integrator": "rkc", "dt": "auto", "t_end": 600.0, "outputs": [600.0]}):
    cpsph.run(wall(0.05, **run_keys))

# %% [markdown]
# ## Steady state: cpsph at each spacing, FEM Q1 and Q2 on the same aligned lattices


# %%
regions_of, defect_watts = flows.regions_of, flows.defect_watts


def surface_flux(report):
    """Per convective region, A [q + h (T_inf - T_mean)] at the report's area-weighted mean (cpsph.viz.flows;
    h, T_inf and q are constants here): the flux the boundary condition gives at cpsph's temperatures."""
    return flows.surface_flux(report, CONVECTIVE)


def views(x, T):
    """The section z = 0.10, the inside face x = 0, the outer face x = 0.30 and the lines through the
    bracket's inner footprint."""
    (xs, ys, zs), grid = on_grid(x, T)
    kz, jy = int(np.argmin(abs(zs - 0.1))), int(np.argmin(abs(ys - 0.1)))
    return {
        "x": xs.tolist(), "y": ys.tolist(), "z": zs.tolist(),
        "section": grid[:, :, kz].tolist(), "face": grid[0].tolist(), "outer": grid[-1].tolist(),
        "line_y": grid[0, :, kz].tolist(), "line_z": grid[0, jy, :].tolist(),
    }  # fmt: skip


def fem_solver(order, spacing):
    """SuperLU where the system is small, CG with smoothed-aggregation AMG above (faster there)."""
    return "direct" if (order == 1 and spacing >= 0.01) or spacing >= 0.02 else "amg"


def cached_fem(case, order, kind="steady"):
    """cpsph.fem.case's steady solution (with T on the sections of ``views``) or the transient's, kept as JSON
    beside the run cache (cpsph.fem.cached.cached_case, keyed by the case and the code version)."""
    if kind == "steady":
        return cached_case(case, order=order, solver=fem_solver(order, case.spacing),
                           extra=lambda f: {"views": views(f.x, f.T)}, tag="-views")  # fmt: skip
    return cached_case(case, order=order, solver=fem_solver(order, case.spacing), times=OUTPUTS, dt=DT_FEM)


steady, fems = {}, {}
for spacing in SPACINGS:
    r = steady[spacing] = cached_run(wall(spacing))
    rep = r.reports[-1]
    print(
        f"cpsph spacing {spacing:g}: {len(r.x)} particles, {r.path} path, steady solver {r.steady['solver']}, "
        f"set-up {r.setup_s:.2f} s + solve {r.wall_s:.2f} s, status {r.status}, cached: {r.from_cache}"
    )
    print(f"   defect {defect_watts(rep):+.4f} W, reported flows sum to {sum(g['flow'] for g in rep['regions']):.2e} W")
    if HAVE_FEM:
        for order in (1, 2):
            f = fems[spacing, order] = cached_fem(wall(spacing), order)
            print(
                f"FEM Q{order} spacing {spacing:g}: {f['dofs']} dofs ({f['solver']}), {f['total_s']:.2f} s, "
                f"balance {f['balance']:.1e} W, cached: {f['from_cache']}"
            )
result = steady[SPACING]
report = result.reports[-1]
g = regions_of(report)

# %% [markdown]
# ## The conservative scheme on the same particles
#
# `conservative` (docs/method.md 8a; across interfaces docs/materials.md) builds symmetric pair conductances
# exact for the piecewise-linear field of continuous flux: a pair across an interface sees its far end as
# its own material's field would, with its pieces' conductances in series, and a pair along the bar's
# faces takes the two materials in parallel. Its heat balance is exact, so the reported flows are the
# surface fluxes and there is no defect to spread.

# %%
cons = {}
for spacing in SPACINGS:
    r = cons[spacing] = cached_run(wall(spacing, method="conservative"))
    rep = r.reports[-1]
    line = (f"conservative spacing {spacing:g}: set-up {r.setup_s:.2f} s + solve {r.wall_s:.2f} s, defect "
            f"{defect_watts(rep):+.1e} W, T {r.fields[-1].min():.3f} .. {r.fields[-1].max():.3f} C, flows "
            + ", ".join(f"{n} {regions_of(rep)[n]['flow']:+.4f}" for n in REGIONS))  # fmt: skip
    if HAVE_FEM:
        line += " W; FEM Q2 " + ", ".join(f"{n} {fems[spacing, 2]['regions'][n]['flow']:+.4f}" for n in REGIONS)
    print(line + " W")
result_c = cons[SPACING]
g_c = regions_of(result_c.reports[-1])

# %% [markdown]
# ## The cells: the cheap road to an accuracy
#
# Every material here is a box of constant k, so `run.weights = "cells"` (docs/method.md 8c) takes the
# two-point fluxes between the lattice nodes' dual cells: each face's four quadrants conduct in parallel,
# each with its own lattice cell's k. They conserve heat, every coupling is positive (no particle can leave
# the fluids' range), and they are built with no solve, but they are first order at the bar's edges and
# corners. So at a spacing they are further from FEM Q2 than the least-norm weights, and at an accuracy
# far cheaper: they are run here one spacing finer too.

# %%
CELL_SPACINGS = SPACINGS + [SPACINGS[-1] / 2]
cells = {}
for spacing in CELL_SPACINGS:
    r = cells[spacing] = cached_run(wall(spacing, method="conservative", weights="cells"))
    rep = r.reports[-1]
    print(f"cells spacing {spacing:g}: {len(r.x)} particles, set-up {r.setup_s:.2f} s + solve {r.wall_s:.2f} s, "
          f"defect {defect_watts(rep):+.1e} W, T {r.fields[-1].min():.3f} .. {r.fields[-1].max():.3f} C, flows "
          + ", ".join(f"{n} {regions_of(rep)[n]['flow']:+.4f}" for n in REGIONS) + " W")  # fmt: skip

# %% [markdown]
# ## The comparison table


# %%
def fem_temps(f, name):
    return f["regions"][name]["T_min"], f["regions"][name]["T_max"]


def outer(temps):
    """The outer face's extremes over its two regions (sun and outside)."""
    return min(temps("sun")[0], temps("outside")[0]), max(temps("sun")[1], temps("outside")[1])


flux = surface_flux(report)
columns = {"cpsph surface flux": {**flux}, "cpsph reported": {n: g[n]["flow"] for n in REGIONS},
           "conservative": {n: g_c[n]["flow"] for n in REGIONS}}  # fmt: skip
temps = {
    "cpsph": lambda n: (g[n]["T_min"], g[n]["T_max"]),
    "conservative": lambda n: (g_c[n]["T_min"], g_c[n]["T_max"]),
}
walls = {"cpsph": result.setup_s + result.wall_s, "conservative": result_c.setup_s + result_c.wall_s}
counts = {"cpsph": len(result.x), "conservative": len(result_c.x)}
if HAVE_FEM:
    for order in (1, 2):
        f = fems[SPACING, order]
        columns[f"FEM Q{order}"] = {n: f["regions"][n]["flow"] for n in REGIONS}
        temps[f"FEM Q{order}"] = lambda n, f=f: fem_temps(f, n)
        walls[f"FEM Q{order}"] = f["total_s"]
        counts[f"FEM Q{order}"] = f["dofs"]
rows = [(f"{n} flow (W)", {c: v[n] for c, v in columns.items()}) for n in REGIONS]
rows.append(("net flow (W)", {c: sum(v.values()) for c, v in columns.items()}))
for what, pick in (("inside T min (C)", lambda t: t("inside")[0]), ("inside T max (C)", lambda t: t("inside")[1]),
                   ("outer T min (C)", lambda t: outer(t)[0]), ("outer T max (C)", lambda t: outer(t)[1])):  # fmt: skip
    rows.append((what, {c: pick(t) for c, t in temps.items()}))
rows.append(("wall s (set-up + solve)", walls))
rows.append(("particles / dofs", counts))
names = ["cpsph surface flux", "cpsph reported", "conservative"] + [f"FEM Q{o}" for o in (1, 2) if HAVE_FEM]
table = flows.table(rows, names)
print(f"spacing {SPACING:g} m; the clear wall (1-D, no bracket, no sun): {U_CLEAR * 25 * 0.04:.4f} W inside, "
      f"inside surface {T_SI_CLEAR:.3f} C\n")  # fmt: skip
print(flows.markdown(table, names))

# %% [markdown]
# ## Fig 15: the steady temperature through the bracket and on the inside face


# %%
def outline(ax, where):
    style = dict(color="k", lw=0.8)
    if where == "section":
        for xp in (0.15, 0.27):
            ax.axvline(xp, ls=":", **style)
        ax.plot([0.10, 0.30, 0.30, 0.10, 0.10], [0.08, 0.08, 0.12, 0.12, 0.08], **style)
        ax.set(xlabel="x (m)", ylabel="y (m)")
    else:
        ax.plot([0.08, 0.12, 0.12, 0.08, 0.08], [0.08, 0.08, 0.12, 0.12, 0.08], ls="--" if where == "face" else "-",
                **style)  # fmt: skip
        if where == "outer":
            ax.axhline(0.1, ls=":", **style)  # the sunlit half above
        ax.set(xlabel="y (m)", ylabel="z (m)")
    ax.set_aspect("equal")


cp_views = views(result.x, result.fields[-1])
panels = [("cpsph", cp_views)]
if HAVE_FEM:
    panels.append(("FEM Q2", fems[SPACING, 2]["views"]))
KEYS = {"section": "section z = 0.10", "face": "inside x = 0", "outer": "outside x = 0.30"}
ranges = {key: (min(np.nanmin(v[key]) for _, v in panels), max(np.nanmax(v[key]) for _, v in panels)) for key in KEYS}
fig = Figure(figsize=(15.0, 3.7 * len(panels)), dpi=curves.DPI, layout="constrained")
axes = fig.subplots(len(panels), 3, squeeze=False, width_ratios=[1.5, 1.0, 1.0])
for row, (label, v) in enumerate(panels):
    for col, (key, title) in enumerate(KEYS.items()):
        ax = axes[row, col]
        a, b = (v["x"], v["y"]) if key == "section" else (v["y"], v["z"])
        A, B = np.meshgrid(a, b, indexing="ij")
        C = np.asarray(v[key])
        mesh = ax.pcolormesh(A, B, C, shading="gouraud", cmap="coolwarm", vmin=ranges[key][0], vmax=ranges[key][1])
        fig.colorbar(mesh, ax=ax, label="T (C)")
        outline(ax, key)
        if key == "section":
            ax.set_title(f"{label}: {title}")
        else:
            i, j = np.unravel_index(np.nanargmin(C) if key == "face" else np.nanargmax(C), C.shape)
            ax.plot(a[i], b[j], "kx", ms=8)
            ax.set_title(f"{label}: {title}, {'min' if key == 'face' else 'max'} {C[i, j]:.2f} C", fontsize=10)
fig.savefig(OUT / "fig15.png", dpi=curves.DPI)
resolution = f"spacing {SPACING:g} m ({len(result.x)} particles); FEM on the same aligned lattice"
gallery.record(
    "fig15",
    FIGURES["fig15"],
    resolution=resolution,
    notebook="08_bracket_wall",
    comparison=(
        f"no paper figure. The bracket carries the cold through the insulation: the inside face falls to "
        f"{g['inside']['T_min']:.2f} C (cpsph) / "
        + (f"{fems[SPACING, 2]['regions']['inside']['T_min']:.2f} C (FEM Q2)" if HAVE_FEM else "-")
        + f" against {T_SI_CLEAR:.2f} C on a clear wall (temperature factor f_Rsi "
        + f"{(g['inside']['T_min'] - T_OUT) / (T_IN - T_OUT):.3f}; the concrete, k 2, spreads the cold over the "
        + "whole face). The bracket's outer end is warmest: "
        + f"{np.nanmax(cp_views['outer']):.2f} C (cpsph) / "
        + (f"{np.nanmax(fems[SPACING, 2]['views']['outer']):.2f} C (FEM Q2)" if HAVE_FEM else "-")
        + ": less of the heat that enters inside reaches it in cpsph (its defect, fig16)."
    ),
    numbers={
        "T_min_inside": g["inside"]["T_min"],
        "at_min": g["inside"]["at_min"],
        "f_Rsi": (g["inside"]["T_min"] - T_OUT) / (T_IN - T_OUT),
        "T_max_outer": float(np.nanmax(cp_views["outer"])),
        "T_min_inside_fem_q2": fems[SPACING, 2]["regions"]["inside"]["T_min"] if HAVE_FEM else None,
        "T_max_outer_fem_q2": float(np.nanmax(fems[SPACING, 2]["views"]["outer"])) if HAVE_FEM else None,
        "T_si_clear_wall": T_SI_CLEAR,
    },
)
fig

# %% [markdown]
# ## Fig 16: the heat flows, the inside surface and the table

# %%
fig = Figure(figsize=(13.0, 9.5), dpi=curves.DPI, layout="constrained")
(ax_a, ax_b), (ax_c, ax_d) = fig.subplots(2, 2)
colours = {"cpsph surface flux": "tab:blue", "cpsph reported": "tab:cyan", "conservative": "tab:green", "FEM Q1": "0.55",
           "FEM Q2": "k"}  # fmt: skip
flows.flow_bars(ax_a, columns, REGIONS, colours, title=f"(a) flow per region, spacing {SPACING:g} m")

for key, axis, style in (("line_y", "y", "o"), ("line_z", "z", "s")):
    ax_b.plot(cp_views[axis], cp_views[key], style, color="tab:blue", ms=4, label=f"cpsph, along {axis}")
    for order, colour in ((1, "0.55"), (2, "k")):
        if HAVE_FEM:
            v = fems[SPACING, order]["views"]
            ax_b.plot(v[axis], v[key], "-" if axis == "y" else "--", color=colour, lw=1,
                      label=f"FEM Q{order}, along {axis}")  # fmt: skip
ax_b.axvspan(0.08, 0.12, color="0.9", zorder=0)
ax_b.set(xlabel="y at z = 0.10, or z at y = 0.10 (m)", ylabel="inside surface T (C)",
         title="(b) the inside face through the bracket's footprint (shaded)")  # fmt: skip
ax_b.legend(fontsize=8)

refine = []
for spacing in SPACINGS:
    rep = steady[spacing].reports[-1]
    entry = {"spacing": spacing, "particles": len(steady[spacing].x), "surface": surface_flux(rep)["inside"],
             "reported": regions_of(rep)["inside"]["flow"], "defect_W": defect_watts(rep),
             "T_min": regions_of(rep)["inside"]["T_min"],
             "conservative": regions_of(cons[spacing].reports[-1])["inside"]["flow"]}  # fmt: skip
    for order in (1, 2):
        if HAVE_FEM:
            entry[f"fem_q{order}"] = fems[spacing, order]["regions"]["inside"]["flow"]
            entry[f"fem_q{order}_T_min"] = fems[spacing, order]["regions"]["inside"]["T_min"]
    refine.append(entry)
for e in refine:
    print(f"spacing {e['spacing']:g} ({e['particles']} particles): inside flow cpsph {e['surface']:.4f} W (surface flux), "
          f"{e['reported']:.4f} W (reported), defect {e['defect_W']:+.4f} W, T min {e['T_min']:.3f} C"
          + "".join(f"; FEM Q{o} {e[f'fem_q{o}']:.4f} W, T min {e[f'fem_q{o}_T_min']:.3f} C" for o in (1, 2) if HAVE_FEM))  # fmt: skip
sp = [e["spacing"] for e in refine]
ax_c.plot(sp, [e["surface"] for e in refine], "o-", color="tab:blue", label="cpsph surface flux")
ax_c.plot(sp, [e["reported"] for e in refine], "o--", color="tab:cyan", label="cpsph reported")
ax_c.plot(sp, [e["conservative"] for e in refine], "^-", color="tab:green", label="conservative")
ax_c.plot(CELL_SPACINGS, [regions_of(cells[s].reports[-1])["inside"]["flow"] for s in CELL_SPACINGS], "v:",
          color="tab:olive", label="conservative, cells")  # fmt: skip
for order, colour in ((1, "0.55"), (2, "k")):
    if HAVE_FEM:
        ax_c.plot(sp, [e[f"fem_q{order}"] for e in refine], "s-", color=colour, label=f"FEM Q{order}")
ax_c.set_xscale("log")
ax_c.set_xticks(CELL_SPACINGS, [f"{s:g}" for s in CELL_SPACINGS])
ax_c.minorticks_off()
ax_c.invert_xaxis()
ax_c.set(xlabel="spacing (m)", ylabel="inside heat flow (W)", title="(c) the inside flow under refinement")
ax_c.legend(fontsize=8)

ax_d.axis("off")
tab = ax_d.table(cellText=table, colLabels=[""] + names, loc="center", cellLoc="right",
                 colWidths=[0.27] + [0.73 / len(names)] * len(names))  # fmt: skip
tab.auto_set_font_size(False)
tab.set_fontsize(8)
tab.scale(1.0, 1.35)
ax_d.set_title(f"(d) spacing {SPACING:g} m; the clear wall: {U_CLEAR * 25 * 0.04:.3f} W, {T_SI_CLEAR:.2f} C inside")
fig.suptitle(FIGURES["fig16"]["title"])
fig.savefig(OUT / "fig16.png", dpi=curves.DPI)

slug = flows.slug
flows_by_column = {slug(label): v for label, v in columns.items()}
defect = defect_watts(report)
balance_rel = flows.balance_rel(report)
q2 = fems[SPACING, 2] if HAVE_FEM else None
gallery.record(
    "fig16",
    FIGURES["fig16"],
    resolution=resolution,
    notebook="08_bracket_wall",
    comparison=(
        "no paper figure. Inside flow: cpsph "
        + f"{flux['inside']:.3f} W (surface flux), {g['inside']['flow']:.3f} W (reported)"
        + (f", FEM Q1 {columns['FEM Q1']['inside']:.3f} W, Q2 {columns['FEM Q2']['inside']:.3f} W" if HAVE_FEM else "")
        + f"; cpsph's defect {defect:+.3f} W (the heat its operator loses at the bracket's edges, where three "
        "materials meet and no lattice walk makes the interface sharp) is "
        + ", ".join(f"{e['defect_W']:+.3f} W at {e['spacing']:g} m" for e in refine)
        + "; the finite elements conserve heat to round-off, and so does the conservative scheme: "
        + f"{g_c['inside']['flow']:.3f} W inside with no defect"
        + (f" ({g_c['inside']['flow'] / columns['FEM Q2']['inside'] - 1:+.1%} of Q2's)" if HAVE_FEM else "")
        + "."
    ),
    numbers={
        "spacing": SPACING,
        "flows": flows_by_column,
        "defect_W": defect,
        "balance_rel": balance_rel,
        "T_min_inside": {slug(label): t("inside")[0] for label, t in temps.items()} | {"clear_wall": T_SI_CLEAR},
        "T_max_inside": {slug(label): t("inside")[1] for label, t in temps.items()},
        "T_outer": {slug(label): outer(t) for label, t in temps.items()},
        "areas": {"cpsph": {n: g[n]["area"] for n in REGIONS}}
        | ({"fem_q2": {n: q2["regions"][n]["area"] for n in REGIONS}} if HAVE_FEM else {}),
        "wall_s": {slug(label): v for label, v in walls.items()},
        "particles_dofs": {slug(label): v for label, v in counts.items()},
        "fem_balance": {f"q{o}": fems[SPACING, o]["balance"] for o in (1, 2)} if HAVE_FEM else {},
        "refinement": refine,
        "conservative": {
            "defect_rel": cons[SPACING].reports[-1]["balance"]["defect"],
            "T_range": [float(cons[SPACING].fields[-1].min()), float(cons[SPACING].fields[-1].max())],
        },
        "cells": [
            {"spacing": s, "setup_s": cells[s].setup_s, "defect_rel": cells[s].reports[-1]["balance"]["defect"],
             "T_range": [float(cells[s].fields[-1].min()), float(cells[s].fields[-1].max())],
             "flows": {n: regions_of(cells[s].reports[-1])[n]["flow"] for n in REGIONS}}
            for s in CELL_SPACINGS
        ],  # fmt: skip
        "fem": HAVE_FEM,
    },
)
fig

# %% [markdown]
# ## The cold snap: 24 h from 20 °C

# %%
run_t = cached_run(transient(SPACING_T))
print(
    f"cpsph transient spacing {SPACING_T:g}: {len(run_t.x)} particles, rkc dt = {run_t.dt:.4g} s, {run_t.steps} "
    f"steps, set-up {run_t.setup_s:.2f} s + steps {run_t.wall_s:.2f} s, status {run_t.status}, "
    f"cached: {run_t.from_cache}"
)
hours = np.asarray(run_t.times) / H
marks = sorted({int(np.argmin(abs(hours - h))) for h in (1, 4, 12, 24)})  # the outputs nearest 1, 4, 12, 24 h
series = {
    "T_min": [regions_of(rep)["inside"]["T_min"] for rep in run_t.reports],
    "surface": {n: [surface_flux(rep)[n] for rep in run_t.reports] for n in REGIONS},
    "reported": {n: [regions_of(rep)[n]["flow"] for rep in run_t.reports] for n in REGIONS},
    "rate": [rep["balance"]["stored_rate"] for rep in run_t.reports],
    "defect_W": [defect_watts(rep) for rep in run_t.reports],
}
fem_t = {}
if HAVE_FEM:
    for order in (1, 2):
        f = fem_t[order] = cached_fem(transient(SPACING_T), order, kind="transient")
        print(
            f"FEM Q{order} transient: {f['dofs']} dofs, CN dt = {f['dt']:g} s, {f['steps']} steps, "
            f"{f['total_s']:.2f} s, cached: {f['from_cache']}"
        )
print("  t (h) | inside T min: cpsph" + ("  Q1     Q2" if HAVE_FEM else "") + " | inside flow: cpsph surface, reported"
      + ("   Q1     Q2" if HAVE_FEM else ""))  # fmt: skip
for k in marks:
    line = f"  {hours[k]:5.0f} | {series['T_min'][k]:8.3f}"
    if HAVE_FEM:
        line += "".join(f" {fem_t[o]['snapshots'][k]['regions']['inside']['T_min']:7.3f}" for o in (1, 2))
    line += f" | {series['surface']['inside'][k]:8.4f} {series['reported']['inside'][k]:8.4f}"
    if HAVE_FEM:
        line += "".join(f" {fem_t[o]['snapshots'][k]['regions']['inside']['flow']:7.4f}" for o in (1, 2))
    print(line)

# %% [markdown]
# ## Fig 17: the cold snap

# %%
fig = Figure(figsize=(15.0, 4.4), dpi=curves.DPI, layout="constrained")
ax_a, ax_b, ax_c = fig.subplots(1, 3)
rep_s = steady[SPACING_T].reports[-1]  # the state the cold snap tends to
ax_a.plot(hours, series["T_min"], "o-", color="tab:blue", ms=3, label="cpsph")
ax_b.plot(hours, series["surface"]["inside"], "o-", color="tab:blue", ms=3, label="cpsph surface flux")
ax_b.plot(hours, series["reported"]["inside"], "--", color="tab:cyan", label="cpsph reported")
region_colour = {"sun": "tab:orange", "outside": "tab:purple"}
for n, colour in region_colour.items():
    ax_c.plot(hours, series["surface"][n], "o-", color=colour, ms=3, label=f"{n}: cpsph surface flux")
    ax_c.plot(hours, series["reported"][n], "--", color=colour, lw=1, label=f"{n}: cpsph reported")
ax_c.plot(hours, series["rate"], "-", color="tab:green", lw=1, label="dE/dt: cpsph")
for order, style in ((1, ":"), (2, "-")):
    if HAVE_FEM:
        f = fem_t[order]
        fh = np.asarray(f["times"]) / H
        snaps = [s["regions"] for s in f["snapshots"]]
        ax_a.plot(fh, [s["inside"]["T_min"] for s in snaps], style, color="k", label=f"FEM Q{order}")
        ax_b.plot(fh, [s["inside"]["flow"] for s in snaps], style, color="k", label=f"FEM Q{order}")
        for n in region_colour:
            ax_c.plot(fh, [s[n]["flow"] for s in snaps], style, color="k", lw=1,
                      label="FEM Q1, Q2" if n == "sun" and order == 2 else None)  # fmt: skip
        ax_c.plot(fh, [s["rate"] for s in f["snapshots"]], style, color="tab:green", lw=0.8)
ax_a.plot([24.5], [regions_of(rep_s)["inside"]["T_min"]], "<", color="tab:blue", label="cpsph steady")
ax_b.plot([24.5], [surface_flux(rep_s)["inside"]], "<", color="tab:blue", label="cpsph steady")
if HAVE_FEM:
    ax_a.plot([24.5], [fems[SPACING_T, 2]["regions"]["inside"]["T_min"]], "<", color="k", label="FEM Q2 steady")
    ax_b.plot([24.5], [fems[SPACING_T, 2]["regions"]["inside"]["flow"]], "<", color="k", label="FEM Q2 steady")
ax_a.set(xlabel="t (h)", ylabel="T (C)", title="(a) the coldest point of the inside face")
ax_b.set(xlabel="t (h)", ylabel="W (inward positive)", title="(b) the inside heat flow")
ax_c.set(xlabel="t (h)", ylabel="W (inward positive)", title="(c) outer flows and dE/dt")
for ax in (ax_a, ax_b, ax_c):
    ax.grid(alpha=0.3)
    ax.legend(fontsize=7)
fig.suptitle(f"{FIGURES['fig17']['title']}, spacing {SPACING_T:g} m")
fig.savefig(OUT / "fig17.png", dpi=curves.DPI)
at_marks = {"cpsph": {"T_min": [series["T_min"][k] for k in marks],
                      "surface": [series["surface"]["inside"][k] for k in marks],
                      "reported": [series["reported"]["inside"][k] for k in marks]}}  # fmt: skip
for order, f in fem_t.items():
    at_marks[f"fem_q{order}"] = {
        "T_min": [f["snapshots"][k]["regions"]["inside"]["T_min"] for k in marks],
        "flow": [f["snapshots"][k]["regions"]["inside"]["flow"] for k in marks],
    }
fem_text = f" C, FEM Q2 {', '.join(f'{v:.2f}' for v in at_marks['fem_q2']['T_min'])}" if HAVE_FEM else ""
gallery.record(
    "fig17",
    FIGURES["fig17"],
    resolution=(
        f"spacing {SPACING_T:g} m ({len(run_t.x)} particles), taylor2 / rkc dt = {run_t.dt:.3g} s (auto), "
        f"{run_t.steps} steps; FEM Crank-Nicolson dt = {DT_FEM:g} s"
    ),
    notebook="08_bracket_wall",
    comparison=(
        f"no paper figure. The coldest inside point at {', '.join(f'{hours[k]:g}' for k in marks)} h: cpsph "
        + ", ".join(f"{v:.2f}" for v in at_marks["cpsph"]["T_min"])
        + fem_text
        + " C. cpsph's reported inside flow carries its share of the defect and starts below zero (heat "
        "apparently leaving a wall that is as warm as the room); its surface flux does not."
    ),
    numbers={
        "hours": [float(hours[k]) for k in marks],
        "inside": at_marks,
        "defect_W": [series["defect_W"][k] for k in marks],
        "steps": run_t.steps,
        "dt": run_t.dt,
        "wall_s": {"cpsph": run_t.setup_s + run_t.wall_s} | {f"fem_q{o}": f["total_s"] for o, f in fem_t.items()},
    },
)
fig

# %% [markdown]
# ## Reading the results
#
# The numbers are printed above; what they said at the tiny and quick sizes (0.02 m and 0.01 m):
#
# - **The bracket is a strong cold bridge.** The cell loses about 1.9 W through its inside face instead of
#   the clear wall's 0.27 W, and the whole inside face sits near 14 °C instead of 19.1 °C (a temperature
#   factor $f_{Rsi}$ near 0.75). The concrete (k 2) spreads the cold: the face varies by less than 0.2 K,
#   coldest over the bracket's end.
# - **The finite elements agree with themselves**: Q1 and Q2 within 3 % on the inside flow, and their
#   flows balance to round-off.
# - **cpsph is not conservative on this part.** The heat its operator loses (the defect, about 0.65-0.7 W:
#   a third of the inside flow) barely shrinks from 0.02 m to 0.01 m. Its operators are not symmetric, so
#   they conserve heat to their truncation error only, and in a bar 2-4 intervals wide at a contrast of
#   1:1400 that error is large; it sits in the bar's rows where it leaves the concrete (docs/materials.md,
#   "Limits"). So cpsph's inside surface is 0.3-0.5 K colder than
#   FEM's, its inside surface flux 5-8 % higher, and less of that heat reaches the bracket's outer end
#   (3-4 K colder than FEM's).
# - **Reported flows and surface fluxes differ by the defect's share.** cpsph spreads the defect over the
#   convective regions by area so that the reported flows balance $dE/dt$; the reported inside flow is then
#   10-12 % below FEM's, and in the first hours of the cold snap it is negative, heat apparently leaving a
#   wall that is as warm as the room. On a part like this, read cpsph's surface flux, with the defect as
#   its error bar.
# - **The conservative scheme loses no heat.** Its flows balance with no defect and every particle stays
#   between the fluids' temperatures; its inside flow is 3.8% below FEM Q2's at 0.02 m (the bar two
#   spacings wide; FEM Q1 is 2.9% above there) and 0.4% below it at 0.01 m, the sun and outside flows
#   within 1.1% at 0.01 m. Its set-up (the corrected weights) is the slowest part at 0.01 m (about two
#   minutes). Across an interface it is exact for the piecewise-linear field but not yet cleanly second
#   order (docs/materials.md).
# - **The sunlit half's area.** A patch that the sun's edge z = 0.10 crosses is split between the two
#   regions by area (docs/boundaries.md), as the finite elements' facets are: both regions are 0.020 m².
# - **Cost.** The cpsph steady solve takes SuperLU on the general path up to 20,000 unknowns, which at
#   13,671 particles of taylor2's wide stencil is the slowest part here (tens of seconds); FEM Q1 on the
#   same nodes takes seconds.

# %% [markdown]
# ## Explore

# %%
from cpsph.viz import explore

explore(result, field="T")

# %% [markdown]
# ## Checks

# %%
assert result.status == "ok" and run_t.status == "ok"
assert balance_rel < 1e-6, balance_rel  # the reported flows balance dE/dt = 0 (the defect is spread over them)
assert T_SI_CLEAR - g["inside"]["T_min"] > 4.0, g["inside"]  # the bracket is a strong cold bridge
assert np.all(np.diff([rep["balance"]["stored"] for rep in run_t.reports]) < 0)  # the wall cools all day
assert series["T_min"][-1] < series["T_min"][0] < T_IN  # and its inside face with it
if HAVE_FEM:
    q1, q2 = fems[SPACING, 1], fems[SPACING, 2]
    assert abs(q2["imbalance"]) < 1e-8 and abs(q1["imbalance"]) < 1e-8, (q1["imbalance"], q2["imbalance"])
    assert abs(q1["regions"]["inside"]["flow"] / q2["regions"]["inside"]["flow"] - 1) < 0.05  # FEM converged
    assert abs(g["inside"]["T_min"] - q2["regions"]["inside"]["T_min"]) < 1.0, g["inside"]  # within 1 K
    assert abs(flux["inside"] / q2["regions"]["inside"]["flow"] - 1) < 0.15, flux  # surface flux within 15%
rep_c = result_c.reports[-1]
assert abs(rep_c["balance"]["defect"]) < 1e-10, rep_c["balance"]  # conservative: no defect
assert -5.0 <= result_c.fields[-1].min() and result_c.fields[-1].max() <= 20.0  # within the fluids' range
if HAVE_FEM:
    assert abs(g_c["inside"]["flow"] / q2["regions"]["inside"]["flow"] - 1) < 0.05, g_c["inside"]
print("checks passed:", {"defect_W": defect, "inside": flux["inside"], "T_min": g["inside"]["T_min"],
                         "conservative_inside": g_c["inside"]["flow"]})  # fmt: skip
