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
# # 05 · fgm: paper section 5, Figs 12-14
#
# **Case**: the built-in `fgm` (printed below), a functionally graded cube: $c = e^{3z}$, $k = 5e^{3z}$,
# $T_0 = 0$, $T = 10t$ on $z = 1$, zero flux on the other five faces. It is 1-D in truth
# ($T_t = 15 T_z + 5 T_{zz}$); the reference is a fine 1-D method-of-lines solution (the paper compares with
# FDM and FEM).
#
# **Figures**: Fig 12 the 3-D temperature at $t = 0.1, 0.5, 1$; Fig 13 $T$ along $z$ at $x = y = 0.5$
# against the reference; Fig 14 the same under refinement.
#
# **Size**: `CPSPH_SIZE` = `tiny` | `quick` | `paper`; runs are cached on disk.

# %%
from matplotlib.figure import Figure

import cpsph
from cpsph.runner.cache import cached_run
from cpsph.viz import curves, gallery, render

print(gallery.case_text("fgm"))

SIZE = gallery.size()
N_FIGURE, N_SERIES = {"tiny": (9, (7, 9)), "quick": (21, (11, 16, 21)), "paper": (41, (21, 31, 41))}[SIZE]
FIGURES = {
    "fig12": {
        "title": "fgm, the temperature at t = 0.1, 0.5, 1",
        "paper": "Fig. 12",
        "caption": (
            "The graded cube with its upper octant cut away at t = 0.1, 0.5, 1. Each panel has its own colour "
            "range and colour bar (the top face holds T = 10t, so one range over the three times would paint the "
            "early ones in a single colour and hide the layering in z); read values off each panel's bar."
        ),
    },
    "fig13": {
        "title": "fgm, T along z at x = y = 0.5",
        "paper": "Fig. 13",
        "caption": "Numeric values (markers) against the 1-D reference (lines) at t = 0.1, 0.5, 1.",
    },
    "fig14": {
        "title": "fgm, T along z at x = y = 0.5 under refinement",
        "paper": "Fig. 14",
        "caption": "Several resolutions (markers) against the 1-D reference (line) at t = 0.1 and t = 1.",
    },
}
OUT = gallery.gallery_dir()
OUT.mkdir(parents=True, exist_ok=True)

results = {n: cached_run(cpsph.load_case("fgm", n=n)) for n in sorted(set(N_SERIES) | {N_FIGURE})}
for n, r in results.items():
    print(f"n = {n}: {len(r.x)} particles, dt = {r.dt:.4g}, {r.steps} steps, status {r.status}, cached: {r.from_cache}")
result = results[N_FIGURE]
resolution = f"n = {N_FIGURE} ({len(result.x)} particles, d0 = {result.d0:.4g}), dt = {result.dt:.3g} (auto)"

# %% [markdown]
# ## Fig 12: the temperature at three times

# %%
# each panel its own colour range: T = 10t on the top face, so one range would hide the early panels' layering
render.render_box(result, [0.1, 0.5, 1.0], view="cutaway", clim="per-panel", filename=OUT / "fig12.png")
gallery.record(
    "fig12",
    FIGURES["fig12"],
    resolution=resolution,
    notebook="05_fgm",
    comparison="layered in z only, heated from the top face, as in the paper; the cube is uniform in x and y.",
)

# %% [markdown]
# ## Fig 13: along z against the 1-D reference

# %%
LINE = ((0.5, 0.5, 0.0), (0.5, 0.5, 1.0), "x = y = 0.5")
fig = curves.profile_plot(result, [LINE], coord="z", title=FIGURES["fig13"]["title"], filename=OUT / "fig13.png")
gallery.record(
    "fig13",
    FIGURES["fig13"],
    resolution=resolution,
    notebook="05_fgm",
    comparison=(
        "the markers follow the reference as the paper's SPH follows its FDM/FEM curves; E2 = "
        + ", ".join(f"{o['e2']:.2e} (t = {o['t']:g})" for o in result.errors)
        + "."
    ),
    numbers={"e2": [o["e2"] for o in result.errors]},
)
fig

# %% [markdown]
# ## Fig 14: under refinement

# %%
fig = Figure(figsize=(10.0, 4.2), dpi=curves.DPI, layout="constrained")
series = [results[n] for n in N_SERIES]
for ax, t in zip(fig.subplots(1, 2), (0.1, 1.0)):
    curves.refinement_plot(series, LINE, t, coord="z", ax=ax, title=f"t = {t:g}")
fig.suptitle(FIGURES["fig14"]["title"])
fig.savefig(OUT / "fig14.png", dpi=curves.DPI)
e2_at_01 = {r.n: r.errors[0]["e2"] for r in series}
gallery.record(
    "fig14",
    FIGURES["fig14"],
    resolution=f"n = {', '.join(map(str, N_SERIES))}, dt auto",
    notebook="05_fgm",
    comparison=(
        "the profiles approach the reference as n grows, as in the paper's refinement study; E2 at t = 0.1: "
        + ", ".join(f"{e:.2e} (n = {n})" for n, e in e2_at_01.items())
        + f" (order {curves.observed_order([r.d0 for r in series], list(e2_at_01.values())):.2f}): the "
        "largest offset sits at the insulated face z = 0 and shrinks slowly."
    ),
    numbers={"e2_t01": e2_at_01},
)
fig

# %% [markdown]
# ## Explore

# %%
from cpsph.viz import explore, profiles

explore(result, field="T")

# %%
profiles(result, [LINE], coord="z")

# %% [markdown]
# ## Checks

# %%
assert all(r.status == "ok" for r in results.values())
E2_BOUND = {"tiny": 0.05, "quick": 0.005, "paper": 0.002}[SIZE]
assert result.errors[-1]["e2"] < E2_BOUND, result.errors[-1]
assert e2_at_01[max(N_SERIES)] < e2_at_01[min(N_SERIES)], e2_at_01  # refinement helps
print("checks passed:", result.errors[-1]["e2"], e2_at_01)
