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
# # 04 · cylinder-mixed: paper section 4.2 example 2, Figs 10-11
#
# **Case**: the built-in `cylinder-mixed` (printed below): $r \le 1$, $z \in [0, 2]$, $T_t = 5\nabla^2 T$,
# $T_0 = 0$, $T = 100$ on the side, zero flux on the caps; the particles lie on concentric rings (the paper's
# non-uniform layout). Reference: the infinite-cylinder Bessel series.
#
# **Figures**: Fig 10 the x-y section at $z = 1$ (the ring particles interpolated onto the plane, drawn on
# top); Fig 11 the radial profile at $z = 1$ against the series.
#
# **Size**: `CPSPH_SIZE` = `tiny` | `quick` | `paper`; runs are cached on disk.

# %%
import cpsph
from cpsph.runner.cache import cached_run
from cpsph.viz import curves, gallery, render
from cpsph.viz.sample import ring_profile

print(gallery.case_text("cylinder-mixed"))

SIZE = gallery.size()
N_FIGURE = {"tiny": 11, "quick": 21, "paper": 41}[SIZE]
FIGURES = {
    "fig10": {
        "title": "cylinder-mixed, the x-y section at z = 1",
        "paper": "Fig. 10",
        "caption": "T on the plane z = 1 at t = 0.01, 0.05, 0.1; the dots are the particles of the ring layout.",
    },
    "fig11": {
        "title": "cylinder-mixed, T against r at z = 1",
        "paper": "Fig. 11",
        "caption": "Ring averages of the numeric T (markers) against the infinite-cylinder series (lines).",
    },
}
OUT = gallery.gallery_dir()
OUT.mkdir(parents=True, exist_ok=True)

result = cached_run(cpsph.load_case("cylinder-mixed", n=N_FIGURE))
print(
    f"n = {N_FIGURE}: {len(result.x)} particles, dt = {result.dt:.4g}, {result.steps} steps, cached: {result.from_cache}"
)
resolution = f"n = {N_FIGURE} across the diameter ({len(result.x)} particles on rings), dt = {result.dt:.3g} (auto)"

# %% [markdown]
# ## Fig 10: the section z = 1

# %%
render.render_cylinder_section(result, z=1.0, filename=OUT / "fig10.png")
gallery.record(
    "fig10",
    FIGURES["fig10"],
    resolution=resolution,
    notebook="04_cylinder_mixed",
    comparison="the heat enters from the wall and the section fills in concentric bands, as in the paper.",
)

# %% [markdown]
# ## Fig 11: the radial profile at z = 1

# %%
fig = curves.radial_plot(result, z=1.0, title=FIGURES["fig11"]["title"], filename=OUT / "fig11.png")
ring_errors = []
for k in range(len(result.times)):
    r, v = ring_profile(result, k, 1.0)
    _, ve = ring_profile(result, k, 1.0, name="T_exact")
    ring_errors.append(float(abs(v - ve).max()))
gallery.record(
    "fig11",
    FIGURES["fig11"],
    resolution=resolution,
    notebook="04_cylinder_mixed",
    comparison=(
        "the ring averages follow the series as the paper's markers do; the largest ring error is "
        + ", ".join(f"{e:.2f} (t = {t:g})" for e, t in zip(ring_errors, result.times))
        + " on a 0-100 scale."
    ),
    numbers={"ring_errors": ring_errors, "e2": [o["e2"] for o in result.errors]},
)
fig

# %% [markdown]
# ## Explore

# %%
from cpsph.viz import explore

explore(result, field="error")

# %% [markdown]
# ## Checks

# %%
E2_BOUND = {"tiny": 0.05, "quick": 0.01, "paper": 0.005}[SIZE]
assert result.errors[-1]["e2"] < E2_BOUND, result.errors[-1]
assert ring_errors[-1] < {"tiny": 10.0, "quick": 3.0, "paper": 1.5}[SIZE], ring_errors
print("checks passed:", result.errors[-1]["e2"], ring_errors)
