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
# # 01 · dirichlet-constant: paper section 4.1.1, Figs 1-3 and Table 1
#
# **Case**: the built-in `dirichlet-constant` (printed below): $T_t = \kappa \nabla^2 T$ on $[0,1]^3$,
# $\kappa = 0.1$, $T_0 = \sin\pi x + \sin\pi y + \sin\pi z$, Dirichlet data from the exact solution
# $(\sin\pi x + \sin\pi y + \sin\pi z)\,e^{-\kappa\pi^2 t}$ on every face.
#
# **Figures**: Fig 1 the section $x = 0.5$ at the four output times (3-D render); Fig 2 $T$ along $z$ at
# $(x, y) = (0.3, 0.3)$ and $(0.5, 0.5)$, numeric against exact; Fig 3 $E_2$ against the spacing;
# Table 1 the centre error beside the paper's, with the best scheme of notebook 07 (`taylor4`) beside it.
#
# **Size**: `CPSPH_SIZE` = `tiny` (tests), `quick` (the gallery default) or `paper` (the paper's
# resolutions). Runs are cached on disk (`cpsph.runner.cache`): a second run redraws without recomputing.
# `dt = "auto"` (half the explicit stability limit) replaces the paper's $10^{-4}$ at every size.

# %%
import cpsph
from cpsph.runner.cache import cached_run
from cpsph.viz import curves, gallery, render

print(gallery.case_text("dirichlet-constant"))

SIZE = gallery.size()
N_FIGURE, N_SERIES, N_TABLE = {
    "tiny": (11, (7, 9, 11), (11,)),
    "quick": (21, (11, 16, 21, 31, 41), (21, 41)),
    "paper": (41, (41, 51, 61, 81, 101), (41, 51, 61, 81, 101)),
}[SIZE]
FIGURES = {
    "fig01": {
        "title": "dirichlet-constant, the section x = 0.5 at t = 0.02, 0.1, 0.3, 0.5",
        "paper": "Fig. 1",
        "caption": "Temperature on the plane x = 0.5 of the unit cube, one colour range for the four times.",
    },
    "fig02": {
        "title": "dirichlet-constant, T along z at (x, y) = (0.3, 0.3) and (0.5, 0.5)",
        "paper": "Fig. 2",
        "caption": "Numeric values (markers) against the exact solution (lines) at the four output times.",
    },
    "fig03": {
        "title": "dirichlet-constant, E2 against the spacing",
        "paper": "Fig. 3",
        "caption": "Relative L2 error E2 over all particles, log-log, with a slope-2 guide; the order is fitted per time.",
    },
}
OUT = gallery.gallery_dir()
OUT.mkdir(parents=True, exist_ok=True)


def case(n):
    return cpsph.load_case("dirichlet-constant", n=n, dt="auto")


results = {n: cached_run(case(n)) for n in sorted(set(N_SERIES) | set(N_TABLE) | {N_FIGURE})}
for n, r in results.items():
    print(f"n = {n}: {len(r.x)} particles, dt = {r.dt:.4g}, {r.steps} steps, cached: {r.from_cache}")
result = results[N_FIGURE]
resolution = f"n = {N_FIGURE} ({len(result.x)} particles, d0 = {result.d0:.4g}), dt = {result.dt:.3g} (auto)"

# %% [markdown]
# ## Fig 1: the section x = 0.5

# %%
render.render_box(result, view="section", section=("x", 0.5), filename=OUT / "fig01.png")
e_last = result.errors[-1]
gallery.record(
    "fig01",
    FIGURES["fig01"],
    resolution=resolution,
    notebook="01_dirichlet_constant",
    comparison=(
        f"the same hump, peaked at the centre and decaying as exp(-0.1 pi^2 t); at t = {e_last['t']:g} the largest "
        f"error is {e_last['max_abs_error']:.2e} of a peak value {result.fields[-1].max():.3f}."
    ),
)

# %% [markdown]
# ## Fig 2: T along z

# %%
LINES = [((0.3, 0.3, 0.0), (0.3, 0.3, 1.0), "(0.3, 0.3)"), ((0.5, 0.5, 0.0), (0.5, 0.5, 1.0), "(0.5, 0.5)")]
fig = curves.profile_plot(result, LINES, coord="z", title=FIGURES["fig02"]["title"], filename=OUT / "fig02.png")
worst = max(
    float(abs(result.fields[k][idx] - result.exact[k][idx]).max())
    for k in range(len(result.times))
    for idx in [cpsph.viz.sample.on_line(result.x, p0, p1, 1e-6 * result.d0)[0] for p0, p1, _ in LINES]
)
gallery.record(
    "fig02",
    FIGURES["fig02"],
    resolution=resolution,
    notebook="01_dirichlet_constant",
    comparison=f"as in the paper the markers sit on the exact curves; the largest error on these lines is {worst:.2e}.",
    numbers={"max_line_error": worst},
)
fig

# %% [markdown]
# ## Fig 3: E2 against the spacing

# %%
table = gallery.e2_table(results[n] for n in N_SERIES)
fig = curves.e2_plot(table, title=FIGURES["fig03"]["title"], filename=OUT / "fig03.png")
orders = {
    t: curves.observed_order([d for _, d, _ in rows], [e for _, _, e in rows])
    for t, rows in table.items()
    if len(rows) > 1
}
finest = results[max(N_SERIES)]
gallery.record(
    "fig03",
    FIGURES["fig03"],
    resolution=f"n = {', '.join(map(str, N_SERIES))}, dt auto",
    notebook="01_dirichlet_constant",
    comparison=(
        "fitted orders "
        + ", ".join(f"{o:.2f} (t = {t:g})" for t, o in orders.items())
        + f"; E2 at t = 0.1, n = {finest.n}: {finest.errors[1]['e2']:.2e} (docs/method.md: 6.6e-4 at n = 41). The paper "
        "shows E2 falling with n at every time, as here; the order rises towards 2 as the start-up transient fades."
    ),
    numbers={"orders": orders, "e2_finest": [o["e2"] for o in finest.errors]},
)
fig

# %% [markdown]
# ## Table 1: the centre error, beside the paper's

# %%
rows = [(n, results[n].d0, results[n].dt, [o["centre_error"] for o in results[n].errors]) for n in N_TABLE]
# the best scheme of notebook 07 (taylor4: the most accurate on this case at every n), same n, times and dt rule
BEST = "taylor4"
best = {n: cached_run(case(n).replace(method=BEST)) for n in N_TABLE}
best_rows = {n: [o["centre_error"] for o in r.errors] for n, r in best.items()}
print(
    gallery.table1(
        rows,
        folder=OUT,
        note="dt = auto (about half the explicit limit), the particle nearest the centre.",
        best=(BEST, best_rows),
    )
)

# %% [markdown]
# ## Explore (interactive in Jupyter, a static picture elsewhere)

# %%
from cpsph.viz import explore, profiles

explore(result, field="error")

# %%
profiles(result, LINES, coord="z")

# %% [markdown]
# ## Checks (the test suite runs this notebook at `tiny` size)

# %%
E2_BOUND = {"tiny": 0.05, "quick": 0.01, "paper": 0.002}[SIZE]
assert finest.errors[-1]["e2"] < E2_BOUND, finest.errors[-1]
assert all(o > 0.8 for o in orders.values()), orders
if SIZE != "tiny":
    assert results[41].errors[1]["centre_error"] < 1.5 * 0.00105  # paper Table 1, n = 41, t = 0.1
print("checks passed:", {"e2": finest.errors[-1]["e2"], "orders": orders})
