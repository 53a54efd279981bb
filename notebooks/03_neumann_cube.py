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
# # 03 · neumann-cube: paper section 4.2 example 1, Figs 7-9
#
# **Case**: the built-in `neumann-cube` (printed below): $T_t = \nabla^2 T$ on $[0,\pi]^3$, zero flux on every
# face, $T_0 = 1 + 2\cos x\cos y\cos z$, exact $1 + 2e^{-3t}\cos x\cos y\cos z$.
#
# **Figures**: Fig 7 the 3-D temperature at $t = 0.1$; Fig 8 $T$ along $z$ at $(x, y) = (9\pi/10, 9\pi/10)$
# and $(\pi/5, \pi/5)$; Fig 9 $E_2$ against the spacing.
#
# **Size**: `CPSPH_SIZE` = `tiny` | `quick` | `paper`; runs are cached on disk.

# %%
from math import pi

import cpsph
from cpsph.runner.cache import cached_run
from cpsph.viz import curves, gallery, render
from cpsph.viz.sample import output_index

print(gallery.case_text("neumann-cube"))

SIZE = gallery.size()
N_FIGURE, N_SERIES = {"tiny": (11, (7, 9, 11)), "quick": (21, (11, 16, 21, 31)), "paper": (41, (21, 31, 41, 51))}[SIZE]
FIGURES = {
    "fig07": {
        "title": "neumann-cube, the temperature at t = 0.1",
        "paper": "Fig. 7",
        "caption": "The cube [0, pi]^3 with its upper octant cut away, T at t = 0.1 (zero flux on every face).",
    },
    "fig08": {
        "title": "neumann-cube, T along z at (9pi/10, 9pi/10) and (pi/5, pi/5)",
        "paper": "Fig. 8",
        "caption": "Numeric values (markers) against the exact solution (lines) at t = 0.1, 0.3, 0.5.",
    },
    "fig09": {
        "title": "neumann-cube, E2 against the spacing",
        "paper": "Fig. 9",
        "caption": "E2 over all particles, log-log, with a slope-2 guide.",
    },
}
OUT = gallery.gallery_dir()
OUT.mkdir(parents=True, exist_ok=True)

results = {n: cached_run(cpsph.load_case("neumann-cube", n=n)) for n in sorted(set(N_SERIES) | {N_FIGURE})}
for n, r in results.items():
    print(f"n = {n}: {len(r.x)} particles, dt = {r.dt:.4g}, {r.steps} steps, cached: {r.from_cache}")
result = results[N_FIGURE]
resolution = f"n = {N_FIGURE} ({len(result.x)} particles, d0 = {result.d0:.4g}), dt = {result.dt:.3g} (auto)"

# %% [markdown]
# ## Fig 7: the temperature at t = 0.1

# %%
render.render_box(result, [0.1], view="cutaway", filename=OUT / "fig07.png")
e = result.errors[output_index(result, 0.1)]
gallery.record(
    "fig07",
    FIGURES["fig07"],
    resolution=resolution,
    notebook="03_neumann_cube",
    comparison=(
        f"hot and cold corners alternate as cos x cos y cos z, as in the paper; E2 = {e['e2']:.2e}, largest error "
        f"{e['max_abs_error']:.2e}."
    ),
)

# %% [markdown]
# ## Fig 8: along z

# %%
LINES = [
    ((9 * pi / 10, 9 * pi / 10, 0.0), (9 * pi / 10, 9 * pi / 10, pi), "(9pi/10, 9pi/10)"),
    ((pi / 5, pi / 5, 0.0), (pi / 5, pi / 5, pi), "(pi/5, pi/5)"),
]
fig = curves.profile_plot(result, LINES, coord="z", title=FIGURES["fig08"]["title"], filename=OUT / "fig08.png")
gallery.record(
    "fig08",
    FIGURES["fig08"],
    resolution=resolution,
    notebook="03_neumann_cube",
    comparison="as in the paper, the markers follow the decaying cosines, with zero slope at z = 0 and z = pi.",
)
fig

# %% [markdown]
# ## Fig 9: E2 against the spacing

# %%
table = gallery.e2_table(results[n] for n in N_SERIES)
fig = curves.e2_plot(table, title=FIGURES["fig09"]["title"], filename=OUT / "fig09.png")
orders = {
    t: curves.observed_order([d for _, d, _ in rows], [e for _, _, e in rows])
    for t, rows in table.items()
    if len(rows) > 1
}
finest = results[max(N_SERIES)]
gallery.record(
    "fig09",
    FIGURES["fig09"],
    resolution=f"n = {', '.join(map(str, N_SERIES))}, dt auto",
    notebook="03_neumann_cube",
    comparison=(
        "fitted orders "
        + ", ".join(f"{o:.2f} (t = {t:g})" for t, o in orders.items())
        + f"; E2 at t = 0.1, n = {finest.n}: {finest.errors[0]['e2']:.2e}. The paper's Fig 9 falls with n likewise."
    ),
    numbers={"orders": orders, "e2_finest": [o["e2"] for o in finest.errors]},
)
fig

# %% [markdown]
# ## Explore

# %%
from cpsph.viz import explore, profiles

explore(result, field="T")

# %%
profiles(result, LINES, coord="z")

# %% [markdown]
# ## Checks

# %%
E2_BOUND = {"tiny": 0.05, "quick": 0.01, "paper": 0.003}[SIZE]
assert finest.errors[0]["e2"] < E2_BOUND, finest.errors[0]
assert orders[0.1] > 1.0, orders
print("checks passed:", finest.errors[0]["e2"], orders)
