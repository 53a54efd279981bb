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
# # 02 · dirichlet-variable: paper section 4.1.2, Figs 4-6
#
# **Case**: the built-in `dirichlet-variable` (printed below) on $[1,2]^3$: $k = x + y + z$, $c = 1$,
# $f = -8(x+y+z) + 10\cos 10t$, the "pyramid" solution $x^2 + y^2 + z^2 + \sin 10t$, Dirichlet on every face.
#
# **Figures**: Fig 4 the 3-D temperature at $t = 0.16$; Fig 5 $T$ along the diagonal $l_1$ of the section
# $x = 1.5$ and along the body diagonal $l_2$ from $(1,1,1)$ to $(2,2,2)$; Fig 6 $E_2$ against the spacing.
#
# **Size**: `CPSPH_SIZE` = `tiny` | `quick` | `paper`; runs are cached on disk.

# %%
import numpy as np

import cpsph
from cpsph.runner.cache import cached_run
from cpsph.viz import curves, gallery, render
from cpsph.viz.sample import along_line, output_index

print(gallery.case_text("dirichlet-variable"))

SIZE = gallery.size()
N_FIGURE, N_SERIES = {"tiny": (9, (7, 9)), "quick": (21, (11, 16, 21)), "paper": (41, (21, 31, 41, 51))}[SIZE]
FIGURES = {
    "fig04": {
        "title": "dirichlet-variable, the temperature at t = 0.16",
        "paper": "Fig. 4",
        "caption": "The cube [1,2]^3 with its upper octant cut away, T at t = 0.16.",
    },
    "fig05": {
        "title": "dirichlet-variable, T along l1 (diagonal of x = 1.5) and l2 (body diagonal)",
        "paper": "Fig. 5",
        "caption": "Numeric values (markers) against the exact solution (lines) at t = 0.04 and 0.16, against the distance along each line.",
    },
    "fig06": {
        "title": "dirichlet-variable, E2 against the spacing",
        "paper": "Fig. 6",
        "caption": "E2 over all particles, log-log, with a slope-2 guide.",
    },
}
OUT = gallery.gallery_dir()
OUT.mkdir(parents=True, exist_ok=True)

results = {n: cached_run(cpsph.load_case("dirichlet-variable", n=n)) for n in sorted(set(N_SERIES) | {N_FIGURE})}
for n, r in results.items():
    print(f"n = {n}: {len(r.x)} particles, dt = {r.dt:.4g}, {r.steps} steps, cached: {r.from_cache}")
result = results[N_FIGURE]
resolution = f"n = {N_FIGURE} ({len(result.x)} particles, d0 = {result.d0:.4g}), dt = {result.dt:.3g} (auto)"

# %% [markdown]
# ## Fig 4: the temperature at t = 0.16

# %%
render.render_box(result, [0.16], view="cutaway", filename=OUT / "fig04.png")
e = result.errors[output_index(result, 0.16)]
gallery.record(
    "fig04",
    FIGURES["fig04"],
    resolution=resolution,
    notebook="02_dirichlet_variable",
    comparison=(
        f"the same pyramid, coldest at (1,1,1) and hottest at (2,2,2); E2 = {e['e2']:.2e}, largest error "
        f"{e['max_abs_error']:.2e} on values from 3 to 12."
    ),
)

# %% [markdown]
# ## Fig 5: along l1 and l2

# %%
LINES = [((1.5, 1.0, 1.0), (1.5, 2.0, 2.0), "l1"), ((1.0, 1.0, 1.0), (2.0, 2.0, 2.0), "l2")]
fig = curves.profile_plot(result, LINES, [0.04, 0.16], title=FIGURES["fig05"]["title"], filename=OUT / "fig05.png")
k = output_index(result, 0.16)
worst = max(
    float(np.max(np.abs(along_line(result, k, p0, p1)[1] - along_line(result, k, p0, p1, "T_exact")[1])))
    for p0, p1, _ in LINES
)
gallery.record(
    "fig05",
    FIGURES["fig05"],
    resolution=resolution,
    notebook="02_dirichlet_variable",
    comparison=f"as in the paper the markers follow the exact parabolas; the largest error on l1 and l2 at t = 0.16 is {worst:.2e}.",
    numbers={"max_line_error": worst},
)
fig

# %% [markdown]
# ## Fig 6: E2 against the spacing

# %%
table = gallery.e2_table(results[n] for n in N_SERIES)
fig = curves.e2_plot(table, title=FIGURES["fig06"]["title"], filename=OUT / "fig06.png")
finest = results[max(N_SERIES)]
gallery.record(
    "fig06",
    FIGURES["fig06"],
    resolution=f"n = {', '.join(map(str, N_SERIES))}, dt auto",
    notebook="02_dirichlet_variable",
    comparison=(
        f"E2 at t = 0.16 is {finest.errors[-1]['e2']:.2e} at n = {finest.n} and nearly flat in n: the solution "
        "is quadratic, which the corrected operators nearly reproduce, so little spatial error is left to fall "
        "as d0^2 (the paper gives no numbers for Fig 6 to set beside these)."
    ),
    numbers={"e2_finest": [o["e2"] for o in finest.errors]},
)
fig

# %% [markdown]
# ## Explore

# %%
from cpsph.viz import explore, profiles

explore(result, field="error")

# %%
profiles(result, LINES)

# %% [markdown]
# ## Checks

# %%
E2_BOUND = {"tiny": 0.01, "quick": 0.002, "paper": 0.001}[SIZE]
assert finest.errors[-1]["e2"] < E2_BOUND, finest.errors[-1]
print("checks passed:", finest.errors[-1]["e2"])
