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
# # 09 · A heat sink read from an STL file: cpsph beside tetrahedral finite elements
#
# **Part** (SI units, printed below): an aluminium heat sink ($k = 200$ W/(m K), $\rho c = 2.43 \times 10^6$
# J/(m³K)), a base plate $60 \times 60 \times 6$ mm with four fins (5 mm thick, 24 mm tall, 40 mm long) on
# top, a contact pedestal $30 \times 24 \times 3$ mm under its centre, and two bolt holes (4.5 mm) through
# the flanges at the plate's ends. The notebook builds it as a constructive shape (`shape = "union"`),
# writes its surface as a multi-solid STL (one solid per part: the faces), then writes a case file that
# reads the part back from that STL (`shape = "surface"`) and runs it: the surface-file path is what runs.
#
# **Boundary conditions**: a 10 W power module on the pedestal's underside (`faces = ["pad"]`,
# `where = "nz < -0.9"`: $q = 13\,889$ W/m²); convection $h = 15$ W/(m²K) to 20 °C on the fins and on
# the rest of the exposed surface (the plate and the pedestal's sides); the bolt holes are insulated
# (filled by the bolts).
#
# **Methods**: cpsph `taylor2` (the scheme recommended for parts), steady (`run.steady`) and a warm-up
# from 20 °C (`rkc`, dt auto, safety 0.35); scikit-fem P1 and P2 tetrahedra (`cpsph.fem.tet.solve`,
# the same `case.boundary` regions) on tetgen meshes of the same STL surface (`cpsph.fem.tet.mesh_surface`
# with the coplanar facets merged, `merge=True`), steady and Crank-Nicolson (dt = 10 s). P1 meshes
# take cpsph's spacing, P2 meshes twice it (about as many unknowns as P1). The wall times include the
# particles and the meshing.
#
# **Yardsticks that need no solver.** In the steady state every watt the module puts in leaves by
# convection, so the area-weighted mean temperature of the convective surfaces is exactly
# $\bar T = T_\infty + P / (h A)$ for any conservative method; and the part, nearly isothermal (Biot
# number $h (V/A) / k \approx 2 \times 10^{-4}$), warms like one lump:
# $\bar T(t) \approx T_\infty + P/(hA)\,(1 - e^{-t/\tau})$, $\tau = \rho c V / (h A)$.
#
# **Reading the flows** (as notebook 08): cpsph's "surface flux" is $\sum_p A_p\,[q + h (T_\infty - T_p)]$
# at its surface temperatures; "reported" adds to the convective regions, by area, the scheme's *defect*
# (the heat its non-symmetric operator does not conserve), so that the reported flows balance $dE/dt$.
#
# **Figures**: `gallery/fig18.png` the particle set by region and the steady surface temperature, cpsph
# and FEM P2, and their difference; `gallery/fig19.png` the flows per region, two temperature profiles
# (up through the pedestal into a fin, across the plate), the temperatures under refinement and the
# comparison table; `gallery/fig20.png` the warm-up (the hottest point and the flows against time) and the
# wall times.
#
# **Size**: `CPSPH_SIZE` = `tiny` (one spacing, 2.5 mm; a 5-minute warm-up) | `quick` (2.5, 2 and 1.6 mm;
# 30 minutes) | `paper` (the same spacings; an hour at 2 mm); runs are cached, the FEM solutions as JSON.

# %%
import time
import tomllib

import numpy as np
from matplotlib.figure import Figure

import cpsph
from cpsph.discretise.interpolate import linear_at_points
from cpsph.fem.cached import cached_surface, time_parts
from cpsph.problem.case import from_dict
from cpsph.problem.domain import surface_of
from cpsph.problem.surface_files import write_surface
from cpsph.runner.cache import cache_dir, cached_run, entry
from cpsph.viz import cloud, curves, flows, gallery

PART_TOML = """
[domain]                      # the heat sink as constructive parts; each part's name is a face
shape = "union"
segments = 32                 # the bolt holes are 32-gons

[domain.parts.base]           # the plate, 60 x 60 x 6 mm
shape = "box"
lower = [0.0, 0.0, 0.0]
upper = [0.060, 0.060, 0.006]

[domain.parts.pad]            # the contact pedestal under the power module, 30 x 24 x 3 mm
shape = "box"
lower = [0.015, 0.018, -0.003]
upper = [0.045, 0.042, 0.0]

[domain.parts.fin1]           # 5 mm thick, 40 mm long, 24 mm tall, 5 mm in from the edges
shape = "box"
lower = [0.005, 0.010, 0.006]
upper = [0.010, 0.050, 0.030]

[domain.parts.fin2]
shape = "box"
lower = [0.020, 0.010, 0.006]
upper = [0.025, 0.050, 0.030]

[domain.parts.fin3]
shape = "box"
lower = [0.035, 0.010, 0.006]
upper = [0.040, 0.050, 0.030]

[domain.parts.fin4]
shape = "box"
lower = [0.050, 0.010, 0.006]
upper = [0.055, 0.050, 0.030]

[domain.parts.hole_a]         # a 4.5 mm bolt hole through the flange
shape = "cylinder"
start = [0.030, 0.005, -0.001]
end = [0.030, 0.005, 0.007]
radius = 0.00225
operation = "subtract"

[domain.parts.hole_b]
shape = "cylinder"
start = [0.030, 0.055, -0.001]
end = [0.030, 0.055, 0.007]
radius = 0.00225
operation = "subtract"
"""

CASE_TOML = """
name = "heat-sink"
description = "An aluminium heat sink with four fins, a pedestal and two bolt holes, read from its STL file"

[domain]
shape = "surface"
file = "heat_sink.stl"        # written from the constructive shape; its solids are the faces

[particles]
spacing = 0.0025

[material]
name = "aluminium"
rho = "2700"                  # kg/m^3
c = "900"                     # J/(kg K)
k = "200"                     # W/(m K)

[initial]
T = "20"                      # C: the part before the module is switched on

[boundary.module]             # the power module's 10 W through the pedestal's underside
faces = ["pad"]
where = "nz < -0.9"
type = "flux"
q = "10 / (0.030 * 0.024)"    # W/m^2

[boundary.fins]
faces = ["fin1", "fin2", "fin3", "fin4"]
type = "convection"
h = "15"                      # W/(m^2 K)
T_inf = "20"

[boundary.base]               # the rest of the exposed surface: the plate and the pedestal's sides
faces = ["base", "pad"]
where = "nz > -0.9 or z > -0.001"
type = "convection"
h = "15"
T_inf = "20"

[boundary.bolts]              # filled by the bolts: insulated
faces = ["hole_a", "hole_b"]
type = "neumann"

[run]
method = "taylor2"
steady = true
"""
print(PART_TOML)
print(CASE_TOML)
DOC = tomllib.loads(CASE_TOML)
CONVECTIVE = {name: DOC["boundary"][name] for name in ("fins", "base")}
REGIONS = ["module", "fins", "base", "bolts"]
T_INF, H_CONV, P_IN = 20.0, 15.0, 10.0
K = float(DOC["material"]["k"])
RHO_C = float(DOC["material"]["rho"]) * float(DOC["material"]["c"])
MINUTE = 60.0

SIZE = gallery.size()
SPACINGS = {"tiny": [0.0025], "quick": [0.0025, 0.002, 0.0016], "paper": [0.0025, 0.002, 0.0016]}[SIZE]
SPACING = SPACINGS[-1]  # the figures' steady resolution
SPACING_T = {"tiny": 0.0025, "quick": 0.0025, "paper": 0.002}[SIZE]  # the warm-up's
T_END = {"tiny": 3, "quick": 30, "paper": 60}[SIZE] * MINUTE
EVERY = {"tiny": 1, "quick": 2, "paper": 2}[SIZE] * MINUTE
OUTPUTS = [EVERY * k for k in range(1, round(T_END / EVERY) + 1)]
DT_FEM = 10.0  # s: the FEM warm-up's Crank-Nicolson step
SAFETY = 0.35  # rkc's dt = 0.35 x 20 x the explicit limit (at the default 0.5 this part's run blows up, see below)
FIGURES = {
    "fig18": {
        "title": "heat sink from an STL file: the particle set and the steady surface temperature, cpsph and FEM P2",
        "paper": "none (past the paper: a non-convex part read from a surface file)",
        "caption": (
            "Top row seen from above, bottom row from below (the pedestal). First column: cpsph's particles by "
            "boundary region (bottom: cut at y = 0.03, with the boundary normals). Then the steady temperature at "
            "the particles, cpsph taylor2 and FEM P2 (sampled at the same particles): each panel its own colour "
            "range, since cpsph's whole part sits some kelvin below FEM's; last column their difference."
        ),
    },
    "fig19": {
        "title": "heat sink, steady heat flows and temperatures: cpsph beside FEM P1 and P2",
        "paper": "none (past the paper: cpsph against tetrahedral finite elements on a part from a surface file)",
        "caption": (
            "(a) the steady heat flow per region (W, inward positive): cpsph's surface flux, cpsph as reported "
            "(the defect spread over the convective regions), FEM P1 and P2. (b) the temperature up the line "
            "x = 0.0225, y = 0.03 from the pedestal's underside through the plate and fin 2 to its tip; (c) across "
            "the plate at mid-thickness (z = 0.003, y = 0.03); both less each method's own convective mean (in the "
            "legend), to compare the shapes. (d) the hottest point and the convective surfaces' "
            "mean under refinement against the unknowns, with the exact mean P / (h A). (e) the comparison table."
        ),
    },
    "fig20": {
        "title": "heat sink, the warm-up from 20 C and the wall times",
        "paper": "none (past the paper: a transient of a part from a surface file)",
        "caption": (
            "The module switched on at t = 0: (a) the hottest point (on the pedestal) and the convective "
            "surfaces' mean temperature, cpsph taylor2 / rkc, FEM P1 and P2 (Crank-Nicolson), the lumped "
            "estimate (dotted) and the steady values on the right edge; (b) the heat flows of the fins and the "
            "plate and dE/dt (cpsph's surface flux as markers, its reported flows dashed; FEM P1 dotted, P2 "
            "solid); (c) the wall times of every run (cpsph: particles and set-up, solve; FEM: meshing, "
            "assembly, factorisation and solve), labelled "
            "with the unknowns and the hottest point's distance from FEM P2's finest."
        ),
    },
}
OUT = gallery.gallery_dir()
OUT.mkdir(parents=True, exist_ok=True)
BUILD = cache_dir() / "09_heat_sink"  # the STL and the case file that reads it
BUILD.mkdir(parents=True, exist_ok=True)
try:
    from cpsph.fem import box as fem

    for module, extra in (("skfem", "compare"), ("pyamg", "compare"), ("tetgen", "tetgen")):
        fem.require(module, extra)
    HAVE_FEM = True
except (ImportError, cpsph.CaseError) as exc:
    HAVE_FEM = False
    print(f"no FEM comparison: {exc}")

# %% [markdown]
# ## The part: constructive shape -> STL -> a case that reads the STL

# %%
union = from_dict({**DOC, **tomllib.loads(PART_TOML)})  # the same case on the constructive shape
STL = BUILD / "heat_sink.stl"
write_surface(surface_of(union.domain), STL)
CASE_FILE = BUILD / "heat_sink.toml"
CASE_FILE.write_text(CASE_TOML)
case = cpsph.load_case(str(CASE_FILE))
SURFACE = surface_of(case.domain)  # read back from the STL: what both methods mesh
group_area = {n: float(SURFACE.triangle_areas[SURFACE.groups == g].sum()) for g, n in enumerate(SURFACE.names)}
A_PAD = 0.030 * 0.024
AREA = {"module": A_PAD, "fins": sum(group_area[f"fin{i}"] for i in range(1, 5)),
        "bolts": group_area["hole_a"] + group_area["hole_b"]}  # fmt: skip
AREA["base"] = SURFACE.area - sum(AREA.values())  # the plate and the pedestal's sides
A_CONV = AREA["fins"] + AREA["base"]
T_LUMPED = T_INF + P_IN / (H_CONV * A_CONV)
TAU = RHO_C * SURFACE.volume / (H_CONV * A_CONV)
print(f"{STL.name}: {len(SURFACE.triangles)} triangles in {len(SURFACE.names)} solids {SURFACE.names}, volume "
      f"{SURFACE.volume * 1e6:.3f} cm^3, area {SURFACE.area * 1e4:.3f} cm^2 "
      f"(convective {A_CONV * 1e4:.3f})")  # fmt: skip
print(f"steady mean of the convective surfaces P / (h A) + T_inf = {T_LUMPED:.3f} C; lumped time constant "
      f"rho c V / (h A) = {TAU:.0f} s = {TAU / MINUTE:.1f} min; Biot number h (V / A) / k = "
      f"{H_CONV * SURFACE.volume / SURFACE.area / K:.1e}")  # fmt: skip


def variant(spacing, **run):
    """The STL case at ``spacing``; ``run`` replaces keys of its [run] table."""
    doc = tomllib.loads(CASE_FILE.read_text())
    doc["particles"] = {"spacing": spacing}
    doc["run"].update(run)
    return from_dict(doc, source=str(CASE_FILE))


def warmup(spacing):
    return variant(spacing, steady=False, integrator="rkc", dt="auto", safety=SAFETY, t_end=T_END, outputs=OUTPUTS)


# %% [markdown]
# ## The particle set: look before running

# %%
t0 = time.perf_counter()
found = cpsph.preview(variant(SPACING))
summary = found.summary()
print(f"spacing {SPACING:g}: {summary['particles']} particles ({summary['boundary']} on the surface, "
      f"{summary['patches']} patches) in {time.perf_counter() - t0:.1f} s; volume {summary['volume'] * 1e6:.4f} cm^3 "
      f"against the surface's {summary['surface_volume'] * 1e6:.4f}; nearest pair "
      f"{summary['nearest_min']:.2f} d0")  # fmt: skip
for name in REGIONS:
    print(f"   {name:7s} area {summary['regions'][name] * 1e4:9.5f} cm^2 (the surface's {AREA[name] * 1e4:9.5f})")

# %% [markdown]
# ## Warm-up: compile (or load) the kernels before anything is timed (skipped when every run is cached)

# %%
if not all(entry(c).exists() for c in [variant(sp) for sp in SPACINGS] + [warmup(SPACING_T)]):
    cpsph.run(variant(SPACINGS[0], steady=False, integrator="rkc", dt="auto", safety=SAFETY, t_end=2.0,
                      outputs=[2.0]))  # fmt: skip

# %% [markdown]
# ## Steady state: cpsph at each spacing, FEM P1 and P2 on tetgen meshes of the same STL


# %%
regions_of, defect_watts = flows.regions_of, flows.defect_watts
CONVECTIVE_AREA = {n: AREA[n] for n in CONVECTIVE}


def surface_flux(report):
    """Per region, the flux its condition gives at cpsph's surface temperatures (cpsph.viz.flows.surface_flux:
    A (q + h (T_inf - T_mean)), the data being constants); the module's is its reported flow, exact."""
    return {"module": regions_of(report)["module"]["flow"], **flows.surface_flux(report, CONVECTIVE), "bolts": 0.0}


def convective_mean(regions):
    """The area-weighted mean temperature over the convective regions (cpsph's report or a FEM record's)."""
    return flows.area_mean(regions, CONVECTIVE_AREA)


# the lines sampled in both solutions: up through the pedestal, the plate and fin 2; across the plate
LINES = {
    "fin": (np.array([0.0225, 0.03, -0.003]), np.array([0.0225, 0.03, 0.030])),
    "plate": (np.array([0.0, 0.03, 0.003]), np.array([0.06, 0.03, 0.003])),
}
SAMPLES = 61


def line_points(name):
    a, b = LINES[name]
    return a + np.linspace(0.0, 1.0, SAMPLES)[:, None] * (b - a)


MESHES = {}  # tetgen meshes by spacing, shared by the steady and warm-up solves


def fem_spacing(order, spacing):
    return spacing * order  # P2 on a mesh twice as coarse: about as many unknowns as P1


def cached_fem(case, order, kind="steady", points=None):
    """FEM P``order`` on the STL surface with the case's regions (cpsph.fem.cached.cached_surface): steady, with
    T on the profile lines (and at ``points``), or the warm-up to the outputs; kept as JSON beside the run cache."""
    steady = kind == "steady"
    samples = {n: line_points(n) for n in LINES} | ({"particles": points} if points is not None else {})
    return cached_surface(
        case, SURFACE, order=order, spacing=fem_spacing(order, case.spacing), k=K, rho_c=RHO_C, T0=T_INF,
        solver="auto" if order == 1 and steady else "direct",  # AMG-CG fails on P2 here (rtol 1e-12)
        times=None if steady else OUTPUTS, dt=None if steady else DT_FEM, samples=samples if steady else None,
        meshes=MESHES,
    )  # fmt: skip


steady, fems = {}, {}
for spacing in SPACINGS:
    c = variant(spacing)
    r = steady[spacing] = cached_run(c)
    rep = r.reports[-1]
    print(f"cpsph spacing {spacing:g}: {len(r.x)} particles, steady solver {r.steady['solver']}, "
          f"set-up {r.setup_s:.2f} s + solve {r.wall_s:.2f} s, status {r.status}, cached: {r.from_cache}")  # fmt: skip
    print(f"   defect {defect_watts(rep):+.4f} W; reported flows sum to {sum(g['flow'] for g in rep['regions']):.1e} W")
    if HAVE_FEM:
        for order in (1, 2):
            f = fems[spacing, order] = cached_fem(c, order, points=r.x if spacing == SPACING else None)
            print(f"FEM P{order} spacing {f['spacing']:g}: {f['nodes']} nodes, {f['elements']} tetrahedra, "
                  f"{f['dofs']} dofs ({f['solver']}), {f['total_s']:.2f} s (meshing {f['timings']['mesh']:.2f} s), "
                  f"balance {f['balance']:.1e} W, cached: {f['from_cache']}")  # fmt: skip
result = steady[SPACING]
report = result.reports[-1]
g = regions_of(report)

# %% [markdown]
# ## The conservative scheme on the same particles
#
# `conservative` (docs/method.md 8a) builds symmetric pair conductances corrected to be exact for linear fields:
# every pair's flux leaves one particle and enters the other, so the operator loses no heat and the steady
# convective mean is the exact $T_\infty + P/(hA)$ at every spacing, as FEM's is. Its steady solve is the same
# sparse LU; its warm-up (below) takes BDF2 steps of 10 s solved by CG-AMG, as FEM takes Crank-Nicolson ones.

# %%
cons = {}
for spacing in SPACINGS:
    r = cons[spacing] = cached_run(variant(spacing, method="conservative"))
    gc = regions_of(r.reports[-1])
    line = (f"conservative spacing {spacing:g}: {len(r.x)} particles, set-up {r.setup_s:.2f} s + solve {r.wall_s:.2f} s, "
            f"status {r.status}; convective mean {convective_mean(gc):.6f} C (exact {T_LUMPED:.6f}), "
            f"hottest {gc['module']['T_max']:.3f} C, defect {defect_watts(r.reports[-1]):+.1e} W")  # fmt: skip
    if HAVE_FEM:
        line += f"; FEM P2 hottest {fems[spacing, 2]['regions']['module']['T_max']:.3f} C"
    print(line)
    mono = r.reports[-1].get("monotonicity")
    if mono:
        print(
            f"   negative couplings: {mono['negative_couplings']} of {mono['couplings']} "
            f"({mono['negative_rows']} of {mono['rows']} rows), most negative a_ij / a_ii {mono['most_negative']:.3f}"
        )
CONSERVATIVE = {
    str(spacing): {
        "particles": len(r.x),
        "T_conv_mean": convective_mean(regions_of(r.reports[-1])),
        "T_max": regions_of(r.reports[-1])["module"]["T_max"],
        "T_min": regions_of(r.reports[-1])["fins"]["T_min"],
        "fins_flow": regions_of(r.reports[-1])["fins"]["flow"],
        "defect_W": defect_watts(r.reports[-1]),
        "wall_s": r.setup_s + r.wall_s,
        "fem_p2_T_max": fems[spacing, 2]["regions"]["module"]["T_max"] if HAVE_FEM else None,
        "fem_p2_fins_flow": fems[spacing, 2]["regions"]["fins"]["flow"] if HAVE_FEM else None,
    }
    for spacing, r in cons.items()
}

# %% [markdown]
# ## The comparison table

# %%
flux = surface_flux(report)
columns = {"cpsph surface flux": flux, "cpsph reported": {n: g[n]["flow"] for n in REGIONS}}
means = {"cpsph": {n: g[n]["T_mean"] for n in REGIONS}}
temps = {"cpsph": {n: (g[n]["T_min"], g[n]["T_max"]) for n in REGIONS}}
walls = {"cpsph": result.setup_s + result.wall_s}
counts = {"cpsph": len(result.x)}
if HAVE_FEM:
    for order in (1, 2):
        f = fems[SPACING, order]
        columns[f"FEM P{order}"] = {n: f["regions"][n]["flow"] for n in REGIONS}
        means[f"FEM P{order}"] = {n: f["regions"][n]["T_mean"] for n in REGIONS}
        temps[f"FEM P{order}"] = {n: (f["regions"][n]["T_min"], f["regions"][n]["T_max"]) for n in REGIONS}
        walls[f"FEM P{order}"] = f["total_s"]
        counts[f"FEM P{order}"] = f["dofs"]
conv_mean = {"cpsph": convective_mean(g)} | {
    f"FEM P{o}": convective_mean(fems[SPACING, o]["regions"]) for o in (1, 2) if HAVE_FEM
}
rows = [(f"{n} flow (W)", {c: v[n] for c, v in columns.items()}) for n in REGIONS]
rows.append(("net flow (W)", {c: sum(v.values()) for c, v in columns.items()}))
rows.append(("hottest, module T max (C)", {c: t["module"][1] for c, t in temps.items()}))
rows.append(("module T mean (C)", {c: m["module"] for c, m in means.items()}))
rows.append(("fins T min (C)", {c: t["fins"][0] for c, t in temps.items()}))
rows.append(("fins T mean (C)", {c: m["fins"] for c, m in means.items()}))
rows.append(("base T mean (C)", {c: m["base"] for c, m in means.items()}))
rows.append((f"convective mean (C; exact {T_LUMPED:.3f})", conv_mean))
rows.append(("wall s (everything)", walls))
rows.append(("particles / dofs", counts))
names = ["cpsph surface flux", "cpsph reported"] + [f"FEM P{o}" for o in (1, 2) if HAVE_FEM]

table = flows.table(rows, names)
print(f"spacing {SPACING:g} m (FEM P2 {fem_spacing(2, SPACING):g} m)\n")
print(flows.markdown(table, names))

# %% [markdown]
# ## Fig 18: the particle set and the steady surface temperature

# %%
from cpsph.viz import render_particles

CENTRE = np.array([0.03, 0.03, 0.0135])
VIEWS = {"above": (1.0, 1.0, 1.0), "below": (1.0, 1.0, -0.8)}  # above: render_particles' isometric view


def camera(view):
    return cloud.camera(CENTRE, VIEWS[view], 0.16)


T_cp = result.fields[-1]
panels = {("above", 0): render_particles(found, clip=None, normals=False, title=f"{found.N} particles by region"),
          ("below", 0): render_particles(found, clip="y", normals=True, title="cut at y = 0.03, normals")}  # fmt: skip
fields = [("cpsph taylor2", T_cp, "T (C)")]
if HAVE_FEM:
    T_fem = np.asarray(fems[SPACING, 2]["samples"]["particles"])
    fields += [("FEM P2", T_fem, "T (C)"), ("cpsph - FEM P2", T_cp - T_fem, "dT (K)")]
for col, (label, v, unit) in enumerate(fields, start=1):
    for view in VIEWS:  # each panel its own range (the difference's too: it has one sign here)
        panels[view, col] = cloud.render_values(result.x, v, (float(v.min()), float(v.max())), f"{label}, from {view}",
                                                "turbo" if unit == "T (C)" else "viridis", camera(view), label=unit)  # fmt: skip
ncol = 1 + len(fields)
fig = Figure(figsize=(4.2 * ncol, 7.2), dpi=curves.DPI, layout="constrained")
axes = fig.subplots(2, ncol, squeeze=False)
for (view, col), img in panels.items():
    ax = axes[list(VIEWS).index(view), col]
    ax.imshow(img)
    ax.set_axis_off()
fig.suptitle(FIGURES["fig18"]["title"])
fig.savefig(OUT / "fig18.png", dpi=curves.DPI)
resolution = (f"spacing {SPACING:g} m ({len(result.x)} particles); FEM P1 on a tetgen mesh of spacing {SPACING:g} m, "
              f"P2 of {fem_spacing(2, SPACING):g} m")  # fmt: skip
diff = (T_cp - T_fem) if HAVE_FEM else None
gallery.record(
    "fig18",
    FIGURES["fig18"],
    resolution=resolution,
    notebook="09_heat_sink",
    comparison=(
        f"no paper figure. The hottest point (the pedestal's centre): cpsph {g['module']['T_max']:.2f} C"
        + (
            f", FEM P2 {fems[SPACING, 2]['regions']['module']['T_max']:.2f} C; cpsph - FEM P2 at the particles "
            f"{diff.min():+.2f} to {diff.max():+.2f} K (mean {diff.mean():+.2f} K)"
            if HAVE_FEM
            else ""
        )
        + f". The part is nearly isothermal (cpsph spread {T_cp.max() - T_cp.min():.2f} K): the pattern agrees, "
        "cpsph's level sits below (its defect, fig19)."
    ),  # fmt: skip
    numbers={
        "T_max": g["module"]["T_max"],
        "T_spread": float(T_cp.max() - T_cp.min()),
        "T_max_fem_p2": fems[SPACING, 2]["regions"]["module"]["T_max"] if HAVE_FEM else None,
        "difference": {"min": float(diff.min()), "max": float(diff.max()), "mean": float(diff.mean())}
        if HAVE_FEM
        else None,
        "particles": int(found.N),
        "volume": summary["volume"],
        "surface_volume": summary["surface_volume"],
        "region_areas": summary["regions"],
    },
)
fig

# %% [markdown]
# ## Fig 19: the heat flows, the profiles, refinement and the table

# %%
fig = Figure(figsize=(16.0, 9.5), dpi=curves.DPI, layout="constrained")
ax = fig.subplot_mosaic([["a", "b", "c"], ["d", "e", "e"]])
colours = {"cpsph surface flux": "tab:blue", "cpsph reported": "tab:cyan", "FEM P1": "0.55", "FEM P2": "k"}
flows.flow_bars(ax["a"], columns, REGIONS, colours, title=f"(a) flow per region, spacing {SPACING:g} m")


profiles = {"cpsph": {n: linear_at_points(result.x, T_cp, line_points(n), result.d0) for n in LINES}}
for order in (1, 2):
    if HAVE_FEM:
        profiles[f"FEM P{order}"] = {n: np.asarray(fems[SPACING, order]["samples"][n]) for n in LINES}
for key, axis, panel, what in (("fin", 2, "b", "(b) up through the pedestal, the plate and fin 2"),
                               ("plate", 0, "c", "(c) across the plate, mid-thickness")):  # fmt: skip
    s_axis = line_points(key)[:, axis] * 1e3
    for label, prof in profiles.items():
        style = {"cpsph": dict(color="tab:blue", marker="o", ms=3, ls="none"), "FEM P1": dict(color="0.55", lw=1),
                 "FEM P2": dict(color="k", lw=1.2, ls="--")}[label]  # fmt: skip
        level = conv_mean["cpsph" if label == "cpsph" else label]
        ax[panel].plot(s_axis, np.asarray(prof[key]) - level, label=f"{label} - {level:.2f} C", **style)
    ax[panel].set(xlabel=f"{'xyz'[axis]} (mm)", ylabel="T - its convective mean (K)", title=what)
    ax[panel].grid(alpha=0.3)
    ax[panel].legend(fontsize=8)
for z in (0.0, 6.0):
    ax["b"].axvline(z, color="0.8", lw=0.8)  # the pedestal | the plate | the fin
for x0 in (5, 20, 35, 50):
    ax["c"].axvspan(x0, x0 + 5, color="0.93", zorder=0)  # under the fins

refine = []
for spacing in SPACINGS:
    rep = steady[spacing].reports[-1]
    gg = regions_of(rep)
    e = {"spacing": spacing, "particles": len(steady[spacing].x), "T_max": gg["module"]["T_max"],
         "T_conv_mean": convective_mean(gg),
         "defect_W": defect_watts(rep), "surface_total": sum(surface_flux(rep)[n] for n in CONVECTIVE),
         "wall_s": steady[spacing].setup_s + steady[spacing].wall_s}  # fmt: skip
    for order in (1, 2):
        if HAVE_FEM:
            f = fems[spacing, order]
            e[f"fem_p{order}"] = {"spacing": f["spacing"], "dofs": f["dofs"], "T_max": f["regions"]["module"]["T_max"],
                                  "T_conv_mean": convective_mean(f["regions"]),
                                  "fins": f["regions"]["fins"]["flow"], "wall_s": f["total_s"]}  # fmt: skip
    refine.append(e)
for e in refine:
    print(f"spacing {e['spacing']:g} ({e['particles']} particles): cpsph T max {e['T_max']:.3f} C, convective mean "
          f"{e['T_conv_mean']:.3f} C, defect {e['defect_W']:+.4f} W, {e['wall_s']:.1f} s"
          + "".join(f"; FEM P{o} ({e[f'fem_p{o}']['dofs']} dofs) T max {e[f'fem_p{o}']['T_max']:.3f} C, "
                    f"{e[f'fem_p{o}']['wall_s']:.1f} s" for o in (1, 2) if HAVE_FEM))  # fmt: skip
ax["d"].plot(
    [e["particles"] for e in refine], [e["T_max"] for e in refine], "o-", color="tab:blue", label="cpsph T max"
)
ax["d"].plot([e["particles"] for e in refine], [e["T_conv_mean"] for e in refine], "o--", color="tab:blue",
             label="cpsph convective mean")  # fmt: skip
for order, colour in ((1, "0.55"), (2, "k")):
    if HAVE_FEM:
        dofs = [e[f"fem_p{order}"]["dofs"] for e in refine]
        ax["d"].plot(
            dofs, [e[f"fem_p{order}"]["T_max"] for e in refine], "s-", color=colour, label=f"FEM P{order} T max"
        )
        ax["d"].plot(dofs, [e[f"fem_p{order}"]["T_conv_mean"] for e in refine], "s--", color=colour,
                     label=f"FEM P{order} convective mean")  # fmt: skip
ax["d"].axhline(T_LUMPED, color="tab:green", ls=":", label="exact mean T_inf + P / (h A)")
ax["d"].set_xscale("log")
ax["d"].set(xlabel="particles / dofs", ylabel="T (C)", title="(d) under refinement")
ax["d"].legend(fontsize=7)

ax["e"].axis("off")
tab = ax["e"].table(cellText=table, colLabels=[""] + names, loc="center", cellLoc="right",
                    colWidths=[0.3] + [0.7 / len(names)] * len(names))  # fmt: skip
tab.auto_set_font_size(False)
tab.set_fontsize(8)
tab.scale(1.0, 1.3)
ax["e"].set_title(f"(e) spacing {SPACING:g} m (FEM P2 {fem_spacing(2, SPACING):g} m); P = {P_IN:g} W")
fig.suptitle(FIGURES["fig19"]["title"])
fig.savefig(OUT / "fig19.png", dpi=curves.DPI)

slug = flows.slug
defect = defect_watts(report)
balance_rel = flows.balance_rel(report)
q2 = fems[SPACING, 2] if HAVE_FEM else None
gallery.record(
    "fig19",
    FIGURES["fig19"],
    resolution=resolution,
    notebook="09_heat_sink",
    comparison=(
        "no paper figure. Fins flow: cpsph "
        + f"{flux['fins']:.3f} W (surface flux), {g['fins']['flow']:.3f} W (reported)"
        + (f", FEM P1 {columns['FEM P1']['fins']:.3f} W, P2 {columns['FEM P2']['fins']:.3f} W" if HAVE_FEM else "")
        + f". The convective surfaces' mean: exactly {T_LUMPED:.3f} C for a conservative method; cpsph "
        + f"{conv_mean['cpsph']:.3f} C"
        + (f", FEM P2 {conv_mean['FEM P2']:.3f} C" if HAVE_FEM else "")
        + f": cpsph's defect {defect:+.3f} W of the {P_IN:g} W ("
        + ", ".join(f"{e['defect_W']:+.3f} W at {e['spacing']:g} m" for e in refine)
        + ") is heat its operator loses, and the whole part sits lower by defect / (h A)."
    ),
    numbers={
        "spacing": SPACING,
        "flows": {slug(label): v for label, v in columns.items()},
        "defect_W": defect,
        "balance_rel": balance_rel,
        "T_max": {slug(label): t["module"][1] for label, t in temps.items()},
        "T_mean": {slug(label): m for label, m in means.items()},
        "T_conv_mean": {slug(label): v for label, v in conv_mean.items()} | {"exact": T_LUMPED},
        "areas": {"cpsph": {n: g[n]["area"] for n in REGIONS}}
        | ({"fem_p2": {n: q2["regions"][n]["area"] for n in REGIONS}} if HAVE_FEM else {}),
        "profiles": {slug(label): {n: np.asarray(p[n]).tolist() for n in LINES} for label, p in profiles.items()},
        "wall_s": {slug(label): v for label, v in walls.items()},
        "particles_dofs": {slug(label): v for label, v in counts.items()},
        "fem_balance": {f"p{o}": fems[SPACING, o]["balance"] for o in (1, 2)} if HAVE_FEM else {},
        "refinement": refine,
        "fem": HAVE_FEM,
        "conservative": CONSERVATIVE,
        "T_exact_mean": T_LUMPED,
    },
)
fig

# %% [markdown]
# ## The warm-up: the module switched on at t = 0

# %%
run_t = cached_run(warmup(SPACING_T))
print(f"cpsph warm-up spacing {SPACING_T:g}: {len(run_t.x)} particles, rkc dt = {run_t.dt:.4g} s (safety {SAFETY}), "
      f"{run_t.steps} steps, set-up {run_t.setup_s:.2f} s + steps {run_t.wall_s:.2f} s, status {run_t.status}, "
      f"cached: {run_t.from_cache}")  # fmt: skip
minutes = np.asarray(run_t.times) / MINUTE
series = {
    "T_max": [regions_of(rep)["module"]["T_max"] for rep in run_t.reports],
    "T_conv_mean": [convective_mean(regions_of(rep)) for rep in run_t.reports],
    "surface": {n: [surface_flux(rep)[n] for rep in run_t.reports] for n in CONVECTIVE},
    "reported": {n: [regions_of(rep)[n]["flow"] for rep in run_t.reports] for n in CONVECTIVE},
    "rate": [rep["balance"]["stored_rate"] for rep in run_t.reports],
    "stored": [rep["balance"]["stored"] for rep in run_t.reports],
    "defect_W": [defect_watts(rep) for rep in run_t.reports],
}  # fmt: skip
fem_t = {}
if HAVE_FEM:
    for order in (1, 2):
        f = fem_t[order] = cached_fem(warmup(SPACING_T), order, kind="warmup")
        print(f"FEM P{order} warm-up spacing {f['spacing']:g}: {f['dofs']} dofs, CN dt = {f['dt']:g} s, "
              f"{f['steps']} steps, {f['total_s']:.2f} s, cached: {f['from_cache']}")  # fmt: skip
run_c = cached_run(warmup(SPACING_T).replace(method="conservative", integrator="bdf2", dt=DT_FEM))
print(f"conservative warm-up spacing {SPACING_T:g}: bdf2 dt = {run_c.dt:g} s, {run_c.steps} steps, set-up "
      f"{run_c.setup_s:.2f} s + steps {run_c.wall_s:.2f} s (CG-AMG), status {run_c.status}, cached: {run_c.from_cache}"
      + (f"; FEM P1 with its meshing {fem_t[1]['total_s']:.2f} s" if HAVE_FEM else ""))  # fmt: skip
series_c = {
    "T_max": [regions_of(rep)["module"]["T_max"] for rep in run_c.reports],
    "T_conv_mean": [convective_mean(regions_of(rep)) for rep in run_c.reports],
    "defect_W": [defect_watts(rep) for rep in run_c.reports],
}
lumped = [T_INF + P_IN / (H_CONV * A_CONV) * (1 - np.exp(-t / TAU)) for t in run_t.times]
marks = sorted({int(np.argmin(abs(minutes - m))) for m in (1, 5, 10, 30, 60) if m <= minutes[-1]} | {len(minutes) - 1})
print("  t (min) | hottest: cpsph" + ("   P1      P2" if HAVE_FEM else "") + " | convective mean: cpsph"
      + ("   P2" if HAVE_FEM else "") + "   lumped")  # fmt: skip
for k in marks:
    line = f"  {minutes[k]:7.1f} | {series['T_max'][k]:8.3f}"
    if HAVE_FEM:
        line += "".join(f" {fem_t[o]['snapshots'][k]['regions']['module']['T_max']:7.3f}" for o in (1, 2))
    line += f" | {series['T_conv_mean'][k]:8.3f}"
    if HAVE_FEM:
        s2 = fem_t[2]["snapshots"][k]["regions"]
        line += f" {convective_mean(s2):7.3f}"
    print(line + f" {lumped[k]:7.3f}")

# %% [markdown]
# ## Fig 20: the warm-up and the wall times

# %%
fig = Figure(figsize=(17.0, 4.8), dpi=curves.DPI, layout="constrained")
ax_a, ax_b, ax_c = fig.subplots(1, 3, width_ratios=[1.0, 1.0, 1.25])
rep_s = steady[SPACING_T].reports[-1]  # the state the warm-up tends to
end = minutes[-1] * 1.03
ax_a.plot(minutes, series["T_max"], "o-", color="tab:red", ms=3, label="hottest: cpsph")
ax_a.plot(minutes, series["T_conv_mean"], "o-", color="tab:blue", ms=3, label="convective mean: cpsph")
ax_a.plot(minutes, lumped, ":", color="tab:green", lw=1.5, label="lumped estimate")
region_colour = {"fins": "tab:orange", "base": "tab:purple"}
for n, colour in region_colour.items():
    ax_b.plot(minutes, series["surface"][n], "o", color=colour, ms=4, label=f"{n}: cpsph surface flux")
    ax_b.plot(minutes, series["reported"][n], "--", color=colour, lw=1, label=f"{n}: cpsph reported")
ax_b.plot(minutes, series["rate"], "o", color="tab:green", ms=4, label="dE/dt: cpsph")
for order, style in ((1, ":"), (2, "-")):
    if HAVE_FEM:
        f = fem_t[order]
        fm = np.asarray(f["times"]) / MINUTE
        snaps = [s["regions"] for s in f["snapshots"]]
        ax_a.plot(fm, [s["module"]["T_max"] for s in snaps], style, color="k", label=f"FEM P{order}")
        ax_a.plot(fm, [convective_mean(s) for s in snaps], style,
                  color="k", lw=0.8)  # fmt: skip
        for n, colour in region_colour.items():
            ax_b.plot(fm, [s[n]["flow"] for s in snaps], style, color=colour, lw=1.2, label=f"{n}: FEM P{order}")
        ax_b.plot(
            fm, [s["rate"] for s in f["snapshots"]], style, color="tab:green", lw=1.2, label=f"dE/dt: FEM P{order}"
        )
gs = regions_of(rep_s)
ax_a.plot([end], [gs["module"]["T_max"]], "<", color="tab:red", label="cpsph steady")
ax_a.plot([end], [T_LUMPED], "<", color="tab:green", label="exact steady mean")
if HAVE_FEM:
    ax_a.plot([end], [fems[SPACING_T, 2]["regions"]["module"]["T_max"]], "<", color="k", label="FEM P2 steady")
ax_a.set(xlabel="t (min)", ylabel="T (C)", title="(a) the hottest point and the convective mean")
ax_b.set(xlabel="t (min)", ylabel="W (inward positive)", title=f"(b) flows (the module: +{P_IN:g} W) and dE/dt")
for a in (ax_a, ax_b):
    a.grid(alpha=0.3)
    a.legend(fontsize=7)

best = fems[SPACINGS[-1], 2]["regions"]["module"]["T_max"] if HAVE_FEM else None


bars = []  # (label, {part: seconds}, unknowns, T max)
for spacing in SPACINGS:
    r = steady[spacing]
    bars.append((f"cpsph {spacing * 1e3:g} mm", {"set-up": r.setup_s, "solve": r.wall_s}, len(r.x),
                 regions_of(r.reports[-1])["module"]["T_max"]))  # fmt: skip
    for order in (1, 2):
        if HAVE_FEM:
            f = fems[spacing, order]
            bars.append((f"FEM P{order} {f['spacing'] * 1e3:g} mm", time_parts(f), f["dofs"],
                         f["regions"]["module"]["T_max"]))  # fmt: skip
bars.append((f"cpsph warm-up {T_END / MINUTE:g} min", {"set-up": run_t.setup_s, "solve": run_t.wall_s}, len(run_t.x),
             series["T_max"][-1]))  # fmt: skip
for order, f in fem_t.items():
    bars.append((f"FEM P{order} warm-up", time_parts(f), f["dofs"], f["snapshots"][-1]["regions"]["module"]["T_max"]))
part_colour = {"cpsph set-up (particles, fits)": "tab:cyan", "cpsph solve": "tab:blue", "FEM meshing": "tab:olive",
               "FEM assembly": "0.7", "FEM solve (factorise, solve, report)": "k"}  # fmt: skip
for i, (label, parts, unknowns, tmax) in enumerate(bars):
    left = 0.0
    for part, seconds in parts.items():
        key = next(k for k in part_colour if k.startswith(label.split()[0]) and part in k)
        ax_c.barh(i, seconds, left=left, color=part_colour[key], label=key)
        left += seconds
    note = f" {left:.1f} s, {unknowns}" + (
        f", {tmax - best:+.2f} K" if best is not None and "warm-up" not in label else ""
    )
    ax_c.text(left, i, note, va="center", fontsize=7)
handles, labels_ = ax_c.get_legend_handles_labels()
unique = dict(zip(labels_, handles))
ax_c.legend(unique.values(), unique.keys(), fontsize=7, loc="upper right")
ax_c.set_yticks(range(len(bars)), [b[0] for b in bars], fontsize=8)
ax_c.invert_yaxis()
ax_c.set_xscale("log")
ax_c.set_xlim(0.3, 8 * max(sum(b[1].values()) for b in bars))
ax_c.set(xlabel="wall time (s, log)", title="(c) wall times; unknowns, hottest point - FEM P2 finest")
fig.suptitle(f"{FIGURES['fig20']['title']}, spacing {SPACING_T:g} m")
fig.savefig(OUT / "fig20.png", dpi=curves.DPI)
at_marks = {
    "cpsph": {"T_max": [series["T_max"][k] for k in marks], "T_conv_mean": [series["T_conv_mean"][k] for k in marks]}
}
for order, f in fem_t.items():
    snaps = [f["snapshots"][k]["regions"] for k in marks]
    at_marks[f"fem_p{order}"] = {
        "T_max": [s["module"]["T_max"] for s in snaps],
        "T_conv_mean": [convective_mean(s) for s in snaps],
    }
at_marks["lumped"] = {"T_conv_mean": [lumped[k] for k in marks]}
fem_text = f" C, FEM P2 {', '.join(f'{v:.2f}' for v in at_marks['fem_p2']['T_max'])}" if HAVE_FEM else ""
gallery.record(
    "fig20",
    FIGURES["fig20"],
    resolution=(
        f"spacing {SPACING_T:g} m ({len(run_t.x)} particles), taylor2 / rkc dt = {run_t.dt:.3g} s (auto, safety "
        f"{SAFETY}), {run_t.steps} steps; FEM P1 {fem_spacing(1, SPACING_T):g} m and "
        f"P2 {fem_spacing(2, SPACING_T):g} m meshes, Crank-Nicolson dt = {DT_FEM:g} s"
    ),
    notebook="09_heat_sink",
    comparison=(
        f"no paper figure. The hottest point at {', '.join(f'{minutes[k]:g}' for k in marks)} min: cpsph "
        + ", ".join(f"{v:.2f}" for v in at_marks["cpsph"]["T_max"])
        + fem_text
        + f" C. The part warms as one lump (tau = {TAU / MINUTE:.1f} min); cpsph's lag grows with the stored heat's "
        "rise, as its defect does."
    ),
    numbers={
        "minutes": [float(minutes[k]) for k in marks],
        "series": at_marks,
        "defect_W": [series["defect_W"][k] for k in marks],
        "steps": run_t.steps,
        "dt": run_t.dt,
        "tau_s": TAU,
        "conservative": {
            "steps": run_c.steps,
            "dt": run_c.dt,
            "wall_s": run_c.setup_s + run_c.wall_s,
            "T_max": [series_c["T_max"][k] for k in marks],
            "T_conv_mean": [series_c["T_conv_mean"][k] for k in marks],
            "defect_W": [series_c["defect_W"][k] for k in marks],
        },  # fmt: skip
        "wall_s": {label: sum(parts.values()) for label, parts, _, _ in bars},
    },
)
fig

# %% [markdown]
# ## Reading the results
#
# The numbers are printed above; what they said at the tiny and quick sizes (spacings 2.5, 2 and 1.6 mm; the
# wall times on a shared 2-core machine):
#
# - **The finite elements are right, and cheap.** P1 and P2 agree within 0.02 K at every spacing, their
#   flows balance to round-off, and their convective mean is the exact $T_\infty + P/(hA)$ = 59.633 °C to
#   1e-11 K. The hottest point, the pedestal's centre, is 60.74 °C, the fin tips 59.15 °C: the part spans 1.6 K.
# - **cpsph gets the pattern and the split of the heat, not the level.** Its hottest point is 57.17, 57.31
#   and 58.35 °C at 2.5, 2 and 1.6 mm (3.6, 3.4 and 2.4 K below FEM's), its whole part as much lower (the
#   difference varies by under 0.5 K over the part, most at the pedestal's rim: fig18). Its operator loses
#   0.86, 0.84 and 0.58 W of the 10 W (the defect: 8.6, 8.4 and 5.8 %), so the surfaces convect only
#   9.1-9.4 W and the level falls by defect / (hA). On this thin part (fins two to three spacings thick) most
#   particles lie within a kernel radius of the surface, where taylor2 is not conservative. The profiles
#   (fig19 b, c) have FEM's shape with 10-16 % smaller gradients. The reported flows carry the defect by area and
#   so split the 10 W between the fins and the plate as FEM does (5.600 against 5.598 W).
# - **Cost.** At the same spacing cpsph (particles, set-up and the sparse LU of taylor2's wide stencil) and
#   FEM P1 (meshing included) take about as long: 2.4 / 10.6 / 13.1 s against 4.0 / 7.4 / 12.1 s. FEM P2 on
#   the coarsest mesh (21,000 unknowns, 2.3 s) is within 0.01 K of the finest; cpsph's finest is 2.4 K off.
#   The warm-up is where FEM wins outright: the part's time constant (6.9 min) is some 5,000 explicit steps,
#   so rkc takes 6,255 steps of 6 stages for 30 minutes (72 s) where Crank-Nicolson takes 180 steps of 10 s
#   (15 s for P1, 28 s for P2, most of it the 15 reports' mass solves). The warm-up curves (fig20) follow the
#   lumped estimate; cpsph's lag grows to FEM's steady offset.
# - **The conservative scheme closes the gap.** `conservative` on the same particles conserves the heat: its
#   convective mean is the exact 59.633 °C to 1e-9 K at 2.5, 2 and 1.6 mm (defect 1e-16 W), its hottest point
#   60.748, 60.768 and 60.746 °C (FEM P2 60.73-60.74), its fins' flow within 0.01 % of FEM P2's. Its steady solve
#   takes about as long as taylor2's plus a few seconds of set-up for the corrected weights; its warm-up takes
#   360 BDF2 steps of 10 s by CG-AMG, where taylor2's rkc takes some 12,500 explicit steps. It is what this
#   notebook recommends for parts; its one weakness here is monotonicity: 4-7 % of its couplings are negative
#   (printed above), so a maximum principle is not guaranteed, though no particle left the data's range here.
# - **Where cpsph is easier.** From the STL it places its particles in a second or two and needs no mesh;
#   tetgen had to be allowed to merge the coplanar facets (`mesh_surface(..., merge=True)`) to give a usable mesh of
#   manifold3d's triangulation.
# - **Found on the way.** (1) taylor2 fails (numba's `LinAlgError` inside the moment fit, not a CaseError) on a
#   part where two named faces meet in one plane, e.g. a fin flush with the plate's edge: the rows on the
#   border get the same constraint normal twice. Hence the fins stop 5 mm short of the plate's edges. (2) At
#   rkc's default safety 0.5 the warm-up blows up after a few minutes: taylor2's operator on these particles has
#   complex eigenvalues (-43.6 ± 5.2i /s at 2.5 mm) that rkc's stage count, chosen from the spectral radius
#   alone, leaves outside its stability region; safety 0.35 keeps them inside.

# %% [markdown]
# ## Explore

# %%
from cpsph.viz import explore

explore(result, field="T")

# %% [markdown]
# ## Checks

# %%
assert result.status == "ok" and run_t.status == "ok", (result.status, run_t.status)
assert balance_rel < 1e-6, balance_rel  # the reported flows balance dE/dt = 0 (the defect is spread over them)
assert abs(g["module"]["flow"] - P_IN) < 1e-9 and abs(g["module"]["area"] - A_PAD) < 1e-12  # the pedestal's face, exact
assert all(abs(summary["regions"][n] / AREA[n] - 1) < 1e-9 for n in REGIONS), summary["regions"]  # exact
assert np.all(np.diff(series["stored"]) > 0) and np.all(np.diff(series["T_max"]) > 0)  # the part warms all along
assert series["T_max"][-1] < gs["module"]["T_max"]  # and stays below its steady state
assert g["module"]["T_max"] > g["fins"]["T_max"] > g["fins"]["T_min"] > T_INF  # hottest at the module, fins cooler
if HAVE_FEM:
    q1, q2 = fems[SPACING, 1], fems[SPACING, 2]
    assert abs(q1["balance"]) < 1e-8 and abs(q2["balance"]) < 1e-8, (q1["balance"], q2["balance"])
    assert abs(conv_mean["FEM P2"] - T_LUMPED) < 1e-6, conv_mean  # a conservative method's exact mean
    assert abs(q1["regions"]["module"]["T_max"] - q2["regions"]["module"]["T_max"]) < 0.1  # FEM converged
    assert abs(g["fins"]["flow"] / q2["regions"]["fins"]["flow"] - 1) < 0.02, g["fins"]  # the split of the heat
    assert abs(g["module"]["T_max"] - q2["regions"]["module"]["T_max"]) < 5.0, g["module"]  # cpsph within 5 K
    surface_total = sum(flux[n] for n in CONVECTIVE)
    assert abs(surface_total / sum(q2["regions"][n]["flow"] for n in CONVECTIVE) - 1) < 0.12, surface_total
# the conservative scheme: the exact convective mean at every spacing, no defect, FEM P2's hottest point
assert run_c.status == "ok" and all(r.status == "ok" for r in cons.values())
for spacing, e in CONSERVATIVE.items():
    assert abs(e["T_conv_mean"] - T_LUMPED) < 0.05, (spacing, e)
    assert abs(e["defect_W"]) < 1e-10 * P_IN, (spacing, e)
    if HAVE_FEM:
        assert abs(e["T_max"] - e["fem_p2_T_max"]) < 0.3, (spacing, e)
        assert abs(e["fins_flow"] / e["fem_p2_fins_flow"] - 1) < 0.005, (spacing, e)
assert all(abs(v) < 1e-10 * P_IN for v in series_c["defect_W"]), series_c["defect_W"]
print("checks passed:", {"defect_W": defect, "T_max": g["module"]["T_max"], "T_conv_mean": conv_mean["cpsph"]})
