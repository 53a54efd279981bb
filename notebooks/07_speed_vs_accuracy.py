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
# # 07 · Speed against accuracy: every method and integrator, and finite elements on the same nodes
#
# **Cases**: `dirichlet-constant`, `neumann-cube`, `dirichlet-variable` and `fgm`, errors at $t = 0.1$
# (E2 and the max error against the exact or 1-D reference solution); `dirichlet-constant` at $t = 0.5$ for
# the equal-accuracy race ($E_2 \le 10^{-4}$).
#
# **Methods**: `sph`, `fo-ssph`, `cpsph` (the paper's), `taylor2`, `taylor4` (`cpsph.discretise.taylor`) and
# `conservative` (on these box lattices the dual cells' two-point fluxes, docs/method.md 8c), each with the
# integrators `pc` (the paper's explicit predictor-corrector, dt = half the explicit limit), `rkc`
# (Runge-Kutta-Chebyshev) and `cn` (Crank-Nicolson) at `dt = "auto"`. Beside them scikit-fem Q1 and Q2 on
# hexahedra through the same nodes (`cpsph.fem.box`: Crank-Nicolson; CG with a Jacobi preconditioner for the
# chart, the fastest of its solvers here; direct, CG-AMG and CG-Jacobi in the race), from the optional
# `compare` extra.
#
# **Wall time**: set-up (neighbours, weights, spectral radius; numba compile excluded by a warm-up run) plus
# the time steps, one thread below 20,000 particles and two above, on this 2-core machine; FEM: assembly,
# factorisation and steps. Runs are cached: a cached run keeps the time measured when it ran.
#
# **Figure** `gallery/speed_accuracy.png`: per case, E2 (top) and max error (bottom) against wall seconds,
# one line per (method, integrator) over n, the Pareto front (no other run both faster and more accurate)
# in grey.
#
# **Size**: `CPSPH_SIZE` = `tiny` | `quick` | `paper` sets the range of n (paper: 11 to 61).

# %%
import matplotlib.pyplot as plt
import numpy as np

import cpsph
from cpsph.fem.cached import cached_box
from cpsph.runner.cache import cached_run
from cpsph.viz import gallery
from cpsph.viz.curves import pareto_front

SIZE = gallery.size()
CASES = ["dirichlet-constant", "neumann-cube", "dirichlet-variable", "fgm"]
METHODS = ["sph", "fo-ssph", "cpsph", "taylor2", "taylor4", "conservative"]  # conservative: the cells (8c)
INTEGRATORS = ["pc", "rkc", "cn"]
N = {"tiny": [7, 9], "quick": [11, 21, 31], "paper": [11, 21, 31, 41, 51, 61]}[SIZE]
N_FEM = {"tiny": [7, 9], "quick": [11, 21, 31, 41], "paper": [11, 21, 31, 41, 51, 61]}[SIZE]
N_Q2_MAX = {"tiny": 9, "quick": 31, "paper": 61}[SIZE]  # past 31 Q2 only refines an error already below 1e-6
N_Q2_OWN = {"tiny": [7], "quick": [11, 21], "paper": [11, 21, 31]}[SIZE]  # Q2 with its own (fine) step
T = 0.1
T_RACE, E2_RACE = 0.5, 1e-4
N_RACE = {"tiny": [7, 9], "quick": [11, 15, 21, 31, 41], "paper": [11, 15, 21, 31, 41, 51]}[SIZE]
N_RACE_FEM = {"tiny": [7, 9], "quick": [11, 21, 31, 41, 49], "paper": [11, 21, 31, 41, 49, 51]}[SIZE]  # Q1 needs 49
OUT = gallery.gallery_dir()
OUT.mkdir(parents=True, exist_ok=True)
FIGURE = {
    "title": "speed against accuracy: every method and integrator, and FEM on the same nodes",
    "paper": "none (past the paper: its method against finite elements and higher-order Taylor corrections)",
    "caption": f"E2 (top) and max error (bottom) at t = {T:g} against wall seconds on this machine, one line per "
    "(method, integrator) over n; scikit-fem Q1 and Q2 (Crank-Nicolson; Q2 at Q1's step, and dashed at its own "
    "finer step) in black; the Pareto front in grey.",
}
try:
    from cpsph.fem import box as fem

    fem.require("skfem", "compare")
    HAVE_FEM = True
except (ImportError, cpsph.CaseError) as exc:
    HAVE_FEM = False
    print(f"no FEM comparison: {exc}")


def total_seconds(r):
    return r.setup_s + r.wall_s


# %% [markdown]
# ## Warm-up: compile (or load) every kernel before anything is timed

# %%
for method in METHODS:
    for path in ("general",) if method == "conservative" else ("general", "stencil"):
        cpsph.run(cpsph.load_case("fgm", n=13, method=method, path=path, dt="auto", t_end=1e-3, outputs=(1e-3,)))
for integrator in INTEGRATORS[1:]:
    cpsph.run(cpsph.load_case("dirichlet-constant", n=13, integrator=integrator, t_end=1e-2, outputs=(1e-2,)))

# %% [markdown]
# ## The runs

# %%
runs, fem_runs = {}, {}


def cached_fem(name, n, order, solver="cg-jacobi", t=T, own_dt=False):
    """cpsph.fem.box.solve, cached as JSON beside the run cache (cpsph.fem.cached.cached_box: keyed by the case,
    the code version, the order, the solver and the step).

    Q1 takes cpsph.fem.box's default step (its Crank-Nicolson error a tenth of its spatial error). Q2 takes the
    Q1 step at the same n, or with ``own_dt`` its own rule, a tenth of its far smaller spatial error, which
    needs 20-100x more steps (on dirichlet-variable, where both are exact in space, that buys time accuracy).
    """
    case = cpsph.load_case(name, n=n, t_end=t, outputs=(t,))
    dt = None if order == 1 or own_dt else cached_fem(name, n, 1, solver, t).dt
    return cached_box(case, order=order, solver=solver, dt=dt, tag="-own" if own_dt else "")


def run_case(name):
    """Every (method, integrator, n) of one case, then FEM Q1 and Q2 on the same nodes."""
    hits = []
    for method in METHODS:
        for integrator in INTEGRATORS:
            for n in N:
                case = cpsph.load_case(
                    name, n=n, method=method, integrator=integrator, dt="auto", t_end=T, outputs=(T,)
                )
                r = cached_run(case)
                hits.append(r.from_cache)
                runs[name, method, integrator, n] = r
    failed = [(m, i, n, r.status) for (c, m, i, n), r in runs.items() if c == name and r.status != "ok"]
    print(f"{name}: {len(hits)} runs, cached: {all(hits)}; not ok: {failed or 'none'}")
    if HAVE_FEM:
        for order in (1, 2):
            for n in N_FEM:
                if order == 1 or (n % 2 == 1 and n <= N_Q2_MAX):  # Q2 elements span two spacings
                    fem_runs[name, order, n] = cached_fem(name, n, order)
        for n in N_Q2_OWN:
            fem_runs[name, "2f", n] = cached_fem(name, n, 2, own_dt=True)
        print(
            f"{name}: FEM "
            + ", ".join(f"Q{o} n={n} E2 {f.e2[-1]:.1e}" for (c, o, n), f in fem_runs.items() if c == name)
        )


# %%
run_case("dirichlet-constant")

# %%
run_case("neumann-cube")

# %%
run_case("dirichlet-variable")

# %%
run_case("fgm")

# %%
points = {name: [] for name in CASES}  # (seconds, e2, max error, label)
for (name, method, integrator, n), r in runs.items():
    if r.status == "ok":
        o = r.errors[-1]
        points[name].append((total_seconds(r), o["e2"], o["max_abs_error"], f"{method}/{integrator} n={n}"))
for (name, order, n), f in fem_runs.items():
    what = "FEM Q2 fine dt" if order == "2f" else f"FEM Q{order}"
    points[name].append((f.wall_s, f.e2[-1], f.max_error[-1], f"{what} n={n}"))
fronts = {name: pareto_front([(s, e) for s, e, _, _ in pts]) for name, pts in points.items()}
for name in CASES:
    print(f"{name}: Pareto front (E2 at t = {T:g}):")
    for i in fronts[name]:
        s, e, m, what = points[name][i]
        print(f"   {s:8.2f} s  E2 {e:.2e}  max {m:.2e}  {what}")

# %% [markdown]
# ## The figure

# %%
colours = dict(zip(METHODS, ["tab:red", "tab:orange", "tab:blue", "tab:green", "tab:purple", "tab:brown"]))
styles = {"pc": ("o", "-"), "rkc": ("s", "--"), "cn": ("^", ":")}
fig, axes = plt.subplots(2, len(CASES), figsize=(5.2 * len(CASES), 9), constrained_layout=True, squeeze=False)
for col, name in enumerate(CASES):
    for row, key in enumerate(("e2", "max_abs_error")):
        ax = axes[row, col]
        for method in METHODS:
            for integrator in INTEGRATORS:
                rs = [runs[name, method, integrator, n] for n in N]
                rs = [r for r in rs if r.status == "ok"]
                if not rs:
                    continue
                marker, line = styles[integrator]
                ax.loglog(
                    [total_seconds(r) for r in rs],
                    [r.errors[-1][key] for r in rs],
                    marker=marker,
                    ls=line,
                    color=colours[method],
                    ms=5,
                    label=f"{method} {integrator}" if col == 0 and row == 0 else None,
                )
        for order, marker in ((1, "P"), (2, "X"), ("2f", "D")):
            fs = [fem_runs[name, order, n] for n in sorted(N_FEM + N_Q2_OWN) if (name, order, n) in fem_runs]
            if fs:
                ax.loglog(
                    [f.wall_s for f in fs],
                    [f.e2[-1] if key == "e2" else f.max_error[-1] for f in fs],
                    marker=marker,
                    color="black",
                    ms=7,
                    ls="--" if order == "2f" else "-",
                    label=("FEM Q2 CN, its own dt" if order == "2f" else f"FEM Q{order} CN")
                    if col == 0 and row == 0
                    else None,
                )
        front = fronts[name]
        xs = [points[name][i][0] for i in front]
        ys = [points[name][i][1 if key == "e2" else 2] for i in front]
        if key == "e2":
            ax.step(
                xs, ys, where="post", color="0.6", lw=6, alpha=0.4, zorder=0, label="Pareto front" if col == 0 else None
            )
        ax.set_xlabel("wall seconds (set-up + steps)")
        ax.set_ylabel("E2" if key == "e2" else "max |error|")
        ax.set_title(f"{name}, t = {T:g}" + ("" if row == 0 else " (max error)"))
        ax.grid(True, which="both", alpha=0.3)
axes[0, 0].legend(fontsize=7, ncol=2)
fig.savefig(OUT / "speed_accuracy.png", dpi=110)

# %% [markdown]
# ## The race: the fastest way to $E_2 \le 10^{-4}$ at $t = 0.5$ on the Dirichlet cube

# %%
race = []
for method in ("cpsph", "taylor2", "taylor4", "conservative"):
    for integrator in INTEGRATORS:
        for n in N_RACE:
            case = cpsph.load_case("dirichlet-constant", n=n, method=method, integrator=integrator, dt="auto",
                                   t_end=T_RACE, outputs=(T_RACE,))  # fmt: skip
            r = cached_run(case)
            if r.status == "ok" and r.errors[-1]["e2"] <= E2_RACE:
                race.append((total_seconds(r), f"{method}/{integrator}", n, r.errors[-1]["e2"]))
                break

# %%
if HAVE_FEM:
    for order in (1, 2):
        for solver in ("direct", "cg-amg", "cg-jacobi"):
            for n in N_RACE_FEM:
                if order == 2 and n % 2 == 0:
                    continue
                f = cached_fem("dirichlet-constant", n, order, solver, t=T_RACE)
                if f.e2[-1] <= E2_RACE:
                    race.append((f.wall_s, f"FEM Q{order}/{solver}", n, f.e2[-1]))
                    break

# %%
race.sort()
for s, what, n, e in race:
    print(f"{s:8.2f} s  {what:22s} n = {n:3d}  E2 {e:.2e}")

# %% [markdown]
# ## Which method to pick
# The advice below is computed from the runs above (the fastest run on each case's Pareto front that reaches
# a tenth of the paper method's finest error), not written by hand.

# %%
advice = {}
for name in CASES:
    paper = [runs[name, "cpsph", "pc", n] for n in N if runs[name, "cpsph", "pc", n].status == "ok"]
    goal = min(r.errors[-1]["e2"] for r in paper) / 10 if paper else np.inf
    reach = sorted((points[name][i] for i in fronts[name] if points[name][i][1] <= goal), key=lambda p: p[0])
    meshfree = sorted((p for p in points[name] if p[1] <= goal and not p[3].startswith("FEM")), key=lambda p: p[0])
    best = min(points[name], key=lambda p: p[1])
    text = f"{name}: to a tenth of the paper method's best E2 here ({goal:.1e}) "
    if reach:
        s_, e, _, what = reach[0]
        text += f"the fastest run is {what} (E2 {e:.1e} in {s_:.2f} s)"
        if meshfree and meshfree[0][3] != what:
            s_, e, _, what = meshfree[0]
            text += f", the fastest particle method {what} (E2 {e:.1e} in {s_:.2f} s)"
    else:
        text += "no run gets"
    advice[name] = text + f"; the most accurate run is {best[3]} (E2 {best[1]:.1e} in {best[0]:.1f} s)."
    print(advice[name])

# %%
best = {name: min(points[name], key=lambda p: p[1]) for name in CASES}
gallery.record(
    "speed_accuracy",
    FIGURE,
    resolution=f"n = {', '.join(map(str, N))} (FEM: {', '.join(map(str, N_FEM))}), dt auto, t = {T:g}",
    notebook="07_speed_vs_accuracy",
    comparison=(
        "the paper has no such chart. "
        + "; ".join(f"{name}: most accurate {b[3]} (E2 {b[1]:.1e}, {b[0]:.1f} s)" for name, b in best.items())
        + ". Race to E2 <= 1e-4 at t = 0.5 on the Dirichlet cube: "
        + ", ".join(f"{what} n = {n} {s:.1f} s" for s, what, n, _ in race[:4])
        + "."
    ),
    numbers={
        "advice": advice,
        "race": [dict(seconds=s, method=what, n=n, e2=e) for s, what, n, e in race],
        "fronts": {name: [points[name][i] for i in fronts[name]] for name in CASES},
        "best": {name: dict(seconds=b[0], e2=b[1], max_error=b[2], run=b[3]) for name, b in best.items()},
        "best_particle": {
            name: dict(zip(("seconds", "e2", "max_error", "run"), min(particle, key=lambda p: p[1])))
            for name in CASES
            if (particle := [p for p in points[name] if not p[3].startswith("FEM")])
        },
        "fem": HAVE_FEM,
    },
)
fig
