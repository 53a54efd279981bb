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
# # 06 · Where the methods fail: spectra, a stability map and long runs
#
# **Cases**: the five built-in cases for the spectra; the fgm family ($c = e^{3z}$, $k = (k/c)\,e^{3z}$,
# so $\nabla k / c = (0, 0, 3\,k/c)$) for the map; `dirichlet-constant` to $t = 10$ and `neumann-cube` to
# $t = 20$ for the long runs.
#
# **Methods**: `sph`, `fo-ssph` (central convection), `cpsph` (consistent upwind), and the two-pass
# schemes with the stabilising blend `sigma = 0.03` (`cpsph.discretise.compact`: a compact corrected Laplacian).
#
# **Figure** `gallery/stability.png`: (a) the rightmost eigenvalue of the assembled operator against n,
# scaled by $(k/c)_{max}/d_0^2$; (b) the map over $k/c$ and $dt$: bounded to $t = 1$, or the time of
# blow-up; (c) $E_2$ against time in the long runs.
#
# **Size**: `CPSPH_SIZE` = `tiny` | `quick` | `paper`; spectra and runs are cached on disk.

# %%
import json

import matplotlib.pyplot as plt
import numpy as np

import cpsph
from cpsph.problem.expr import parse
from cpsph.runner.cache import cache_dir, cached_run
from cpsph.tools import spectrum
from cpsph.viz import gallery

SIZE = gallery.size()
SIGMA = 0.03
CASES = ["dirichlet-constant", "dirichlet-variable", "neumann-cube", "cylinder-mixed", "fgm"]
METHODS = [("sph", 0.0), ("fo-ssph", 0.0), ("cpsph", 0.0), ("fo-ssph", SIGMA), ("cpsph", SIGMA)]
N_SPECTRUM = {"tiny": [7, 9], "quick": [7, 9, 11], "paper": [9, 11, 13, 15]}[SIZE]
N_MAP = {"tiny": 7, "quick": 9, "paper": 13}[SIZE]
KC = {"tiny": [0.1, 10.0], "quick": [0.1, 0.3, 1.0, 3.0, 10.0], "paper": [0.1, 0.3, 1.0, 3.0, 10.0]}[SIZE]
DT = {"tiny": [0.5, 3.0], "quick": [0.1, 0.5, 1.0, 2.0, 3.0], "paper": [0.1, 0.5, 1.0, 2.0, 2.5, 3.0]}[SIZE]
N_LONG = {"tiny": 7, "quick": 11, "paper": 21}[SIZE]
OUT = gallery.gallery_dir()
OUT.mkdir(parents=True, exist_ok=True)
FIGURE = {
    "title": "where the methods fail: spectra, stability map, long runs",
    "paper": "none (past the paper; its runs stop at t = 1)",
    "caption": "(a) rightmost eigenvalue against n; (b) bounded to t = 1 (green) or the time of blow-up, over k/c "
    "and dt on the fgm family; (c) E2 against time in long runs, with and without the blend.",
}


def label(method, sigma):
    return method + (f" + blend {sigma:g}" if sigma else "")


def cached_spectrum(name, n, method, sigma):
    """spectrum.analyse, cached as JSON beside the run cache (keyed by the case and the code version)."""
    case = cpsph.load_case(name, n=n, method=method, sigma=sigma, path="general")
    path = cache_dir() / f"spectrum-{name}-{n}-{method}-{sigma:g}-{cpsph.__version__}.json"
    if path.exists():
        return json.loads(path.read_text()), True
    out = spectrum.analyse(case, k=4)
    path.parent.mkdir(parents=True, exist_ok=True)
    path.write_text(json.dumps(out))
    return out, False


# %% [markdown]
# ## (a) The rightmost eigenvalue against n

# %%
spectra = {}
hits = []
for name in CASES:
    for method, sigma in METHODS:
        for n in N_SPECTRUM:
            s, hit = cached_spectrum(name, n, method, sigma)
            spectra[name, method, sigma, n] = s
            hits.append(hit)
print(f"{len(spectra)} spectra, cached: {all(hits)}")
for name in CASES:
    row = [f"{label(m, s)} {spectra[name, m, s, N_SPECTRUM[-1]]['scaled_max_real']:+.2e}" for m, s in METHODS]
    print(f"{name:20s} n = {N_SPECTRUM[-1]}: " + "; ".join(row))

# %% [markdown]
# ## (b) The stability map on the fgm family

# %%
MAP_METHODS = [("fo-ssph", 0.0), ("cpsph", 0.0), ("fo-ssph", SIGMA), ("cpsph", SIGMA)]
base = cpsph.load_case("fgm", n=N_MAP, t_end=1.0, outputs=(1.0,))
d0 = 1.0 / (N_MAP - 1)
outcome = {}
map_hits = []
for method, sigma in MAP_METHODS:
    for kc in KC:
        case_kc = base.replace(k=parse(f"{kc}*exp(3*z)"), method=method, sigma=sigma, name=f"fgm-kc{kc:g}", exact=None)
        for f in DT:
            r = cached_run(case_kc.replace(dt=f * d0**2 / kc))
            map_hits.append(r.from_cache)
            outcome[method, sigma, kc, f] = r.unstable_at if r.status == "unstable" else None
print(f"{len(outcome)} runs, cached: {all(map_hits)}")

# %% [markdown]
# ## (c) Long runs

# %%
LONG = {"dirichlet-constant": 10.0, "neumann-cube": 20.0}
long_runs = {}
long_hits = []
for name, t_end in LONG.items():
    times = tuple(np.round(np.linspace(t_end / 20, t_end, 20), 10))
    for sigma in (0.0, SIGMA):
        r = cached_run(cpsph.load_case(name, n=N_LONG, dt="auto", t_end=t_end, outputs=times, sigma=sigma))
        long_runs[name, sigma] = r
        long_hits.append(r.from_cache)
print(f"long runs cached: {all(long_hits)}")
for (name, sigma), r in long_runs.items():
    print(f"{name:20s} sigma {sigma:g}: E2 at t = {r.times[-1]:g}: {r.errors[-1]['e2']:.3e} ({r.status})")

# %% [markdown]
# ## The figure

# %%
fig = plt.figure(figsize=(20, 12), constrained_layout=True)
grid = fig.add_gridspec(3, 5)
markers = dict(zip(CASES, "osD^v"))
for col, (method, sigma) in enumerate(METHODS):
    ax = fig.add_subplot(grid[0, col])
    for name in CASES:
        values = [spectra[name, method, sigma, n]["scaled_max_real"] for n in N_SPECTRUM]
        ax.plot(N_SPECTRUM, values, marker=markers[name], label=name)
    ax.axhline(0.0, color="k", lw=0.8)
    ax.set_yscale("symlog", linthresh=1e-3)
    ax.set_title(f"(a) {label(method, sigma)}")
    ax.set_xlabel("n")
    if col == 0:
        ax.set_ylabel("max Re(lambda) / ((k/c)max / d0^2)")
        ax.legend(fontsize=7)
cmap = plt.get_cmap("inferno")
for col, (method, sigma) in enumerate(MAP_METHODS):
    ax = fig.add_subplot(grid[1, col])
    for i, kc in enumerate(KC):
        for j, f in enumerate(DT):
            t = outcome[method, sigma, kc, f]
            colour = (0.3, 0.75, 0.4) if t is None else cmap(0.15 + 0.7 * t)
            ax.add_patch(plt.Rectangle((j, i), 1, 1, color=colour))
            ax.text(
                j + 0.5,
                i + 0.5,
                "ok" if t is None else f"{t:.2f}",
                ha="center",
                va="center",
                fontsize=8,
                color="k" if t is None else "w",
            )
    ax.set_xlim(0, len(DT))
    ax.set_ylim(0, len(KC))
    ax.set_xticks(np.arange(len(DT)) + 0.5, [f"{f:g}" for f in DT])
    ax.set_yticks(np.arange(len(KC)) + 0.5, [f"{k:g}" for k in KC])
    ax.set_xlabel("dt / (d0^2 / (k/c))")
    ax.set_title(f"(b) {label(method, sigma)}, n = {N_MAP}")
    if col == 0:
        ax.set_ylabel("k/c (fgm family)")
ax = fig.add_subplot(grid[1, 4])
ax.axis("off")
ax.text(
    0,
    0.9,
    "green 'ok': bounded to t = 1\nnumber: time of blow-up\n(non-finite, or 10x the\nmaximum-principle bound)",
    va="top",
    fontsize=10,
)
for col, name in enumerate(LONG):
    ax = fig.add_subplot(grid[2, 2 * col : 2 * col + 2])
    for sigma in (0.0, SIGMA):
        r = long_runs[name, sigma]
        ax.semilogy(r.times, [e["e2"] for e in r.errors], marker="o", ms=3, label=label("fo-ssph = cpsph", sigma))
    ax.set_title(f"(c) {name}, n = {N_LONG}: E2 against time")
    ax.set_xlabel("t")
    ax.set_ylabel("E2")
    ax.legend()
fig.savefig(OUT / "stability.png", dpi=80)

# %% [markdown]
# ## What fails where, and why

# %%
n_last = N_SPECTRUM[-1]
growing = {name: spectra[name, "fo-ssph", 0.0, n_last]["scaled_max_real"] for name in CASES}
blended = max(
    spectra[name, m, s, n_last]["max_real"] / spectra[name, m, s, n_last]["spectral_radius"]
    for name in CASES
    for m, s in METHODS
    if s > 0
)
central_fails = [(kc, f) for kc in KC for f in DT if outcome["fo-ssph", 0.0, kc, f] is not None]
upwind_fails = [(kc, f) for kc in KC for f in DT if outcome["cpsph", 0.0, kc, f] is not None]
blend_fails = [(kc, f) for kc in KC for f in DT if outcome["fo-ssph", SIGMA, kc, f] is not None]
long_plain = long_runs["dirichlet-constant", 0.0].errors[-1]["e2"]
long_blend = long_runs["dirichlet-constant", SIGMA].errors[-1]["e2"]
explicit = spectra["fgm", "cpsph", 0.0, n_last]["dt_stable_scaled"]


def describe(fails):
    if not fails:
        return "no failure"
    by_kc = {}
    for kc, f in fails:
        by_kc.setdefault(kc, []).append(f)
    return "; ".join(f"k/c = {kc:g} at dt = {', '.join(f'{f:g}' for f in fs)}" for kc, fs in sorted(by_kc.items()))


summary = (
    f"The two-pass Laplacian alone has a growing mode on every case (rightmost eigenvalue at n = {n_last}: "
    + ", ".join(f"{name} {v:+.1e}" for name, v in growing.items())
    + " (k/c)/d0^2): a near-boundary, checkerboard-like mode the wide stencil cannot see, so fo-ssph and cpsph "
    f"on constant-k cases drift in long runs (dirichlet-constant E2 {long_plain:.2g} at t = 10). On the map "
    f"(dt in units of d0^2/(k/c); the explicit limit of cpsph on fgm is {explicit:.2f} of them), central "
    f"convection (fo-ssph) fails at {describe(central_fails)}: its growing modes grow with grad k / c. "
    f"Consistent upwinding (cpsph) fails at {describe(upwind_fails)}. The blend sigma = {SIGMA} moves every "
    f"eigenvalue into the left half-plane (largest Re/rho {blended:+.1e}) and keeps central convection second "
    f"order; on the map fo-ssph with the blend fails at {describe(blend_fails)}. It holds dirichlet-constant at "
    f"E2 {long_blend:.2g} at t = 10. Traditional sph has no growing mode but is inconsistent at the faces (it "
    "converges at order 0.8, tests/test_solver.py)."
)
print(summary)
gallery.record(
    "stability",
    FIGURE,
    resolution=f"spectra n = {', '.join(map(str, N_SPECTRUM))} (dense eigen-solve); map n = {N_MAP}; long runs "
    f"n = {N_LONG}, dt = auto",
    notebook="06_stability",
    comparison=summary,
    numbers={
        "growing": growing,
        "blended_max_real_over_rho": blended,
        "central_failures": len(central_fails),
        "upwind_failures": upwind_fails,
        "blend_failures": blend_fails,
        "long_e2": {"plain": long_plain, "blend": long_blend},
    },
)
fig

# %% [markdown]
# ## Checks

# %%
assert blended <= 1e-8, blended  # the blend leaves no growing mode (a constant mode at 0 with zero-flux faces)
assert all(v > 0 for v in growing.values()), growing  # the finding: the two-pass Laplacian alone has one
assert outcome["fo-ssph", 0.0, KC[-1], DT[0]] is not None  # central convection fails at k/c = 10
assert long_blend < long_plain
print("checks passed")
