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
# # 10 · How good is the answer? Refinement studies, error bands and runs that stop at a tolerance
#
# A user's own part has no exact solution. What engineers do instead is a **refinement study** (Roache; ASME
# V&V 20): run the case at three spacings $h_1 < h_2 < h_3$, and for every reported quantity $\phi$ take
# $\varepsilon_{21} = \phi_2 - \phi_1$, $\varepsilon_{32} = \phi_3 - \phi_2$. When they shrink monotonically
# ($0 < \varepsilon_{21}/\varepsilon_{32} < 1$) the observed order $p$ solves
# $|\varepsilon_{32}/\varepsilon_{21}| = r_{21}^p (r_{32}^p - 1)/(r_{21}^p - 1)$, the extrapolated value is
# $\phi_\mathrm{ext} = \phi_1 + (\phi_1 - \phi_2)/(r_{21}^p - 1)$ and the error band of the finest level is
# $U = F_s |\varepsilon_{21}|/(r_{21}^p - 1)$, the GCI $U/|\phi_1|$. The safety factor $F_s$ is 1.25 when
# $p$ lies within 20 % of the scheme's order (the levels are *asymptotic*), else 3 with $p$ capped at the
# scheme's. Oscillating values get half their range as the band and no order; diverging ones get no band.
# `cpsph.runner.verify.verify` (the CLI: `cpsph verify CASE`) does this for the case's `[report]`
# quantities and for the field as a whole (E2 of the differences between levels).
#
# **What this notebook shows.**
# 1. The FGM block (`fgm`, paper section 5) studied as if it had no exact solution: the table of its
#    quantities and `gallery/fig21.png`. Only at the end is the estimate set beside the error against the
#    case's 1-D reference (`exact = "fgm-1d"`), as a check.
# 2. A part from the geometry work: an L-bracket with a bolt hole (README's "Parts from surface files"),
#    `taylor2`, steady, the hole held at 80 °C and the faces convecting; a point, the hole's heat flow and a
#    face's extremes under refinement: `gallery/fig22.png`. What does not converge is shown as such.
# 3. The **effectivity** (the band $U$ over the true error) on the built-in cases with an exact solution,
#    per scheme and quantity: `gallery/fig23.png` (a); and one `run_to_tolerance` (`cpsph run CASE --tol`)
#    beside a sweep's cheapest run that meets the same tolerance: fig23 (b).
#
# **Size**: `CPSPH_SIZE` = `tiny` (finest levels n = 13 to 19; under two minutes on 2 cores) | `quick` (n = 17
# to 32, and the bracket at 41; some eight minutes) | `paper` (n = 21 and up); every run goes through the run
# cache, so a second execution only redraws.

# %%
import statistics
import time
import tomllib

from matplotlib.figure import Figure
from matplotlib.lines import Line2D
from matplotlib.ticker import FormatStrFormatter

import cpsph
from cpsph.problem.case import from_dict
from cpsph.runner.cache import cached_run
from cpsph.runner.tolerance import run_to_tolerance
from cpsph.runner.verify import cost, verify
from cpsph.viz import convergence, curves, gallery

SIZE = gallery.size()
N_EFF = {"tiny": 13, "quick": 17, "paper": 21}[SIZE]  # the finest level of the FGM study and the effectivity sweep
N_PART = {"tiny": 17, "quick": 25, "paper": 33}[SIZE]  # the bracket's (steady: cheap)
TOL = {"tiny": 0.03, "quick": 0.01, "paper": 0.005}[SIZE]  # the tolerance run's, on neumann-cube's T_max(field)
N_SWEEP = {"tiny": range(9, 34, 2), "quick": range(9, 46, 2), "paper": range(9, 66, 2)}[SIZE]
RATIO = 1.5  # refinement ratio of the spacings (verify's default)
FIGURES = {
    "fig21": {
        "title": "FGM block, refinement study without the exact solution: values against spacing, extrapolation, bands",
        "paper": "none (past the paper: a refinement study of its section 5 case)",
        "caption": (
            "The FGM block (c = exp(3z), k = 5 exp(3z), T = 10t on top), cpsph, at three spacings (ratio 1.5, "
            "dt auto): each scalar quantity at t = 1 against the spacing (markers), the extrapolated value at h = 0 "
            "(star) with the fitted curve where the levels converge, the finest level's error band U (orange "
            "bar); the dashed line is the 1-D reference, which the estimate does not use. Last panel: the "
            "relative changes of the axis profile and of the whole field between levels, log-log, with the "
            "finest level's true error against the reference (open black marker)."
        ),
    },
    "fig22": {
        "title": "an L-bracket with a bolt hole (constructive shape), taylor2, steady: refinement study",
        "paper": "none (past the paper: a part with no exact solution)",
        "caption": (
            "The bracket (a 1 x 0.6 x 0.3 foot and a 0.3 x 0.6 x 1 web, a bolt hole of radius 0.15 through the "
            "foot), k = 50, the hole held at 80, the faces convecting (h = 10 to 20; the foot's underside "
            "insulated), taylor2, steady, at three spacings (ratio 1.5): the temperature at a point high in the "
            "web, the heat flow through the hole, the web face's coldest and hottest surface temperature, and "
            "the field's relative changes between levels. Titles give verify's verdict: oscillating and "
            "diverging sequences are results (no order, no extrapolation)."
        ),
    },
    "fig23": {
        "title": "how honest the error bands are: effectivity per case, scheme and quantity; a run to a tolerance",
        "paper": "none (past the paper: the refinement study's estimates against the exact errors)",
        "caption": (
            "(a) The effectivity U / |true error| of every quantity with an exact value on the built-in cases "
            "with an exact (or reference) solution, per scheme, from verify's three levels (filled: in the "
            "asymptotic range; open: not, where the band is the cautious one, Fs = 3, or half the range of "
            "oscillating values); the band 0.5-3 is shaded. (b) neumann-cube, cpsph, T_max(field) at t = 0.5: "
            "the true error of single runs against their cost (particle-steps), the tolerance, and the run to "
            "that tolerance (cpsph run --tol): its finest level and the cost of all its levels."
        ),
    },
}
OUT = gallery.gallery_dir()
OUT.mkdir(parents=True, exist_ok=True)
T0 = time.perf_counter()


def cached_of(study) -> bool:
    """Whether every level of a study (and its time-step levels) came from the run cache."""
    levels = study["levels"] + ((study.get("time") or {}).get("levels") or [])
    return all(level["from_cache"] for level in levels)


def fmt(v, digits=6):
    return "-" if v is None else f"{v:.{digits}g}"


def study_table(study, *, truth=False) -> str:
    """A markdown table of a study's quantities (``truth``: with the true error and the effectivity)."""
    head = "| quantity | values, finest first | status | order | extrapolated | band U | Fs | GCI |"
    rule = "|---|---|---|---|---|---|---|---|"
    if truth:
        head, rule = head + " true error | effectivity |", rule + "---|---|"
    lines = [head, rule]
    for q in study["quantities"]:
        v = q["values"]
        if isinstance(v, dict):
            shown = "changes " + ", ".join(f"{c:.3g}" for c in v["relative_change"])
        else:
            shown = ", ".join(fmt(x) for x in v)
        row = (f"| {q['name']} | {shown} | {q['status']}{' (asymptotic)' if q['asymptotic'] else ''} | "
               f"{fmt(q['order'], 3)} | {fmt(q['extrapolated'], 7)} | {fmt(q['error_estimate'], 3)} | "
               f"{fmt(q['safety_factor'], 3)} | {fmt(q['gci'], 2)} |")  # fmt: skip
        if truth:
            row += f" {fmt(q.get('true_error'), 3)} | {fmt(q.get('effectivity'), 3)} |"
        lines.append(row)
    return "\n".join(lines)


def study_figure(study, filename):
    """verify's figure, its last (log-log) panel given margins: the finest level's true error, drawn at the
    finest spacing, would otherwise sit on the panel's corner."""
    fig = convergence.verification_figure(study)
    ax = [a for a in fig.axes if a.get_visible()][-1]
    if ax.get_xscale() == "log":
        ax.margins(0.12)
        ax.autoscale_view()
        ax.xaxis.set_minor_formatter(FormatStrFormatter("%g"))  # short labels: 6e-2 ... 9e-2 overlap
    fig.savefig(filename, dpi=curves.DPI)
    return fig


def levels_line(study) -> str:
    return ", ".join(
        f"n = {lv['n']} ({lv['particles']} particles, {lv['steps']} steps, {lv['seconds']:.1f} s)"
        for lv in study["levels"]
    )


# %% [markdown]
# ## 1 · The FGM block, as if no exact solution existed
#
# `verify` runs `fgm` at $n$ = N_EFF (13 tiny, 17 quick, 21 paper) and two coarser levels (ratio 1.5; `dt = "auto"`, so the step shrinks
# with the spacing and the band is that of space and time together). The table is what a user of a part
# without an exact solution would get: the values, the observed order, the extrapolated value, the band and
# the GCI. The case reports the temperature at the cube's centre, the profile along the axis (Fig 13's line)
# and the field's extremes at t = 1.

# %%
fgm_case = cpsph.load_case("fgm")
fgm = verify(fgm_case, n=N_EFF, ratio=RATIO, time_levels=0)
print(f"fgm ({fgm['method']}, formal order {fgm['formal_order']}): {levels_line(fgm)}; cached: {cached_of(fgm)}")
print(study_table(fgm))

# %%
fig = study_figure(fgm, OUT / "fig21.png")
fgm_rows = {q["name"]: q for q in fgm["quantities"]}
fgm_numbers = {
    "n": [lv["n"] for lv in fgm["levels"]],
    "particle_steps": fgm["particle_steps"],
    "quantities": {
        name: {k: q.get(k) for k in ("status", "order", "asymptotic", "extrapolated", "error_estimate", "gci",
                                     "true_error", "effectivity")}  # fmt: skip
        for name, q in fgm_rows.items()
    },
}
fig

# %% [markdown]
# ### The check: the estimate beside the error against the 1-D reference
#
# The case's reference (`fgm-1d`: the problem is 1-D in truth, $T_t = 15 T_z + 5 T_{zz}$, solved by a fine
# method of lines) gives the true error of the finest level. A band that *covers* the error
# ($U \ge$ true error) with an effectivity not far above 1 is what an honest estimate looks like.

# %%
print(study_table(fgm, truth=True))
covered = {
    name: q["error_estimate"] >= q["true_error"]
    for name, q in fgm_rows.items()
    if q.get("error_estimate") is not None and q.get("true_error") is not None and q["status"] != "exact"
}
no_band = [name for name, q in fgm_rows.items() if q.get("error_estimate") is None]
print("band covers the true error:", covered, "; no band (diverging):", no_band or "none")
fgm_numbers["covered"] = covered
gallery.record(
    "fig21",
    FIGURES["fig21"],
    resolution=f"n = {', '.join(str(lv['n']) for lv in fgm['levels'])}, cpsph, dt auto, t = 1",
    notebook="10_verification",
    comparison=(
        "no paper figure. Against the 1-D reference the bands "
        + ", ".join(f"{name}: U = {fmt(fgm_rows[name]['error_estimate'], 3)} against "
                    f"{fmt(fgm_rows[name]['true_error'], 3)}" for name in covered)  # fmt: skip
        + (f"; {', '.join(no_band)}: no band (diverging)" if no_band else "")
        + "."
    ),
    numbers=fgm_numbers,
)

# %% [markdown]
# ## 2 · A part from the geometry work: the L-bracket with a bolt hole
#
# The bracket of README's "Parts from surface files", made thicker (the foot and the web 0.3 thick) so that
# the coarsest level still has two spacings across them. The bolt holds the hole at 80 °C, the faces
# convect to 20 °C, the foot's underside is insulated; `taylor2` (second order near curved held faces),
# steady: each level is one sparse solve. The `[report]` names a point high in the web, the heat flow
# through the hole and the web face's extremes. There is no exact solution: the study is all there is.

# %%
PART_TOML = """
name = "l-bracket"
description = "An L-bracket with a bolt hole: the hole held at 80 C, the faces convecting"

[domain]
shape = "union"
segments = 48                 # the hole a 48-gon

[domain.parts.foot]
shape = "box"
lower = [0, 0, 0]
upper = [1.0, 0.6, 0.3]

[domain.parts.web]
shape = "box"
lower = [0, 0, 0]
upper = [0.3, 0.6, 1.0]

[domain.parts.hole]
shape = "cylinder"
start = [0.65, 0.3, -0.1]
end = [0.65, 0.3, 0.4]
radius = 0.15
operation = "subtract"

[particles]
n = 17                        # along the longest edge (1.0): spacing 1/16

[material]
k = "50"

[boundary.bolt]
faces = ["hole"]
type = "dirichlet"
T = "80"

[boundary.foot]
faces = ["foot"]
where = "nz > -0.9"           # not the underside
type = "convection"
h = "10"
T_inf = "20"

[boundary.web]
faces = ["web"]
where = "nz > -0.9"
type = "convection"
h = "10"
T_inf = "20"

[boundary.default]            # the foot's underside
type = "neumann"

[run]
method = "taylor2"
steady = true

[report]
points = { web-top = [0.15, 0.3, 0.9] }
flows = ["bolt"]
extremes = ["web"]
"""
print(PART_TOML)
part_case = from_dict(tomllib.loads(PART_TOML))
part = verify(part_case, n=N_PART, ratio=RATIO)
print(f"l-bracket ({part['method']}): {levels_line(part)}; cached: {cached_of(part)}")
print(study_table(part))
for q in part["quantities"]:
    print(f"  {q['name']}: {q['note']}")

# %% [markdown]
# At the larger sizes, one more study of the same part on levels whose spacings divide the foot's and the
# web's thickness (0.3) and the hole's centre line: n = 41, 21, 11 (ratio 2), so that every level's lattice
# meets the flat faces the same way. If the scatter above came from the faces cutting the lattice at a
# different fraction of a spacing at each level, these levels would converge.

# %%
aligned_numbers = None
if SIZE in ("quick", "paper"):
    aligned = verify(part_case, n=41, ratio=2.0)
    print(f"l-bracket, aligned levels: {levels_line(aligned)}; cached: {cached_of(aligned)}")
    print(study_table(aligned))
    aligned_numbers = {q["name"]: {"values": q["values"], "status": q["status"]} for q in aligned["quantities"]}

# %%
fig = study_figure(part, OUT / "fig22.png")
part_rows = {q["name"]: q for q in part["quantities"]}
verdicts = {name: q["status"] + (" (asymptotic)" if q["asymptotic"] else "") for name, q in part_rows.items()}
gallery.record(
    "fig22",
    FIGURES["fig22"],
    resolution=(f"n = {', '.join(str(lv['n']) for lv in part['levels'])} (spacing "
                + ", ".join(f"{lv['spacing']:.4g}" for lv in part["levels"]) + "), taylor2, steady"),  # fmt: skip
    notebook="10_verification",
    comparison="no paper figure. verify's verdicts: " + "; ".join(f"{k} {v}" for k, v in verdicts.items()) + ".",
    numbers={
        "n": [lv["n"] for lv in part["levels"]],
        "particles": [lv["particles"] for lv in part["levels"]],
        "quantities": {
            name: {k: q.get(k) for k in ("values", "status", "order", "asymptotic", "extrapolated",
                                         "error_estimate", "gci")}  # fmt: skip
            for name, q in part_rows.items()
        },
        "aligned": aligned_numbers,
    },
)
fig

# %% [markdown]
# ## 3 · How honest is the band? Effectivities on the cases with an exact solution
#
# Every built-in case with an exact or reference solution, at three levels (finest n = N_EFF; the FGM study
# above is reused), per scheme. `fo-ssph` differs from `cpsph` only through the convection term, so on
# constant conductivity it is the same scheme (identical fields): it is run on the two cases with variable
# k only. The steady cases are run with the Taylor schemes (the two-pass schemes' steady solve does not
# converge on them: their operators are nearly blind to the lattice's checkerboard modes), and
# `three-layer-wall` at ratio 2 (its 0.3 x 0.05 x 0.05 box takes only n with n - 1 a multiple of 6).
# Quantities without an exact value (the region flows, the surface extremes) have no effectivity; neither
# do quantities the scheme reproduces to round-off (a held face's temperature; `steady-block`'s quadratic
# under the Taylor schemes).

# %%
LARGER = ("quick", "paper")  # the combinations that take more than half a minute at n = 13 run at these sizes only
SWEEP = [  # (case, schemes, n, ratio)
    ("dirichlet-constant", ("cpsph", "taylor2", "taylor4"), N_EFF, RATIO),
    ("neumann-cube", ("cpsph", "taylor2", "taylor4"), N_EFF, RATIO),
    ("dirichlet-variable", ("cpsph", "fo-ssph") + (("taylor2", "taylor4") if SIZE in LARGER else ()), N_EFF, RATIO),
    ("cylinder-mixed", ("cpsph", "taylor2", "taylor4"), N_EFF, RATIO),
    ("fgm", ("cpsph",) + (("fo-ssph", "taylor2") if SIZE in LARGER else ()), N_EFF, RATIO),
    ("steady-block", ("taylor2", "taylor4"), N_EFF, RATIO),
    ("three-layer-wall", ("taylor2", "taylor4"), 25, 2.0),
]
studies = {("fgm", "cpsph"): fgm}  # the study of part 1
for name, schemes, n, ratio in SWEEP:
    for method in schemes:
        if (name, method) in studies:
            continue
        t1 = time.perf_counter()
        s = studies[name, method] = verify(cpsph.load_case(name, method=method), n=n, ratio=ratio, time_levels=0)
        print(f"{name:18s} {method:8s} n = {', '.join(str(lv['n']) for lv in s['levels'])}: "
              f"{s['particle_steps']:.3g} particle-steps, {time.perf_counter() - t1:.1f} s, cached: {cached_of(s)}")  # fmt: skip

rows = [
    {"case": c, "method": m, "name": q["name"], "effectivity": q["effectivity"], "asymptotic": q["asymptotic"],
     "status": q["status"], "order": q["order"], "formal_order": q["formal_order"]}  # fmt: skip
    for (c, m), s in studies.items()
    for q in s["quantities"]
    if q.get("effectivity") is not None and q["status"] != "exact"
]
exact_ones = sorted({f"{c} {m}: {q['name']}" for (c, m), s in studies.items() for q in s["quantities"]
                     if q["status"] == "exact" and q.get("true_error") is not None})  # fmt: skip
print(f"{len(rows)} effectivities; reproduced to round-off (no effectivity): {len(exact_ones)}")

# %% [markdown]
# ### The effectivities per scheme
#
# In the band 0.5-3 an estimate neither hides more than half the error nor overstates it more than three
# times (the test). The table counts the asymptotic ones (the observed order within 20 % of the
# scheme's), where the 1.25 safety factor is used, and gives the median over all.

# %%
LOW, HIGH = convergence.LOW, convergence.HIGH
per_scheme = {}
for m in sorted({r["method"] for r in rows}):
    mine = [r for r in rows if r["method"] == m]
    asym = [r["effectivity"] for r in mine if r["asymptotic"]]
    per_scheme[m] = {
        "count": len(mine),
        "median": statistics.median(r["effectivity"] for r in mine),
        "asymptotic": len(asym),
        "asymptotic_in_band": sum(LOW <= e <= HIGH for e in asym),
        "asymptotic_median": statistics.median(asym) if asym else None,
        "asymptotic_range": [min(asym), max(asym)] if asym else None,
        "covered": sum(r["effectivity"] >= 1 for r in mine),
    }
table = ["| scheme | quantities | median effectivity | asymptotic | of them in 0.5-3 | their median (range) | "
         "band >= error |", "|---|---|---|---|---|---|---|"]  # fmt: skip
for m, s in per_scheme.items():
    rng = f"{fmt(s['asymptotic_median'], 3)} ({', '.join(fmt(e, 3) for e in s['asymptotic_range'])})" if s[
        "asymptotic"] else "-"  # fmt: skip
    table.append(f"| {m} | {s['count']} | {s['median']:.3g} | {s['asymptotic']} | {s['asymptotic_in_band']} | {rng} | "
                 f"{s['covered']} of {s['count']} |")  # fmt: skip
TABLE = "\n".join(table)
print(TABLE)
print("\nper quantity:")
for r in sorted(rows, key=lambda r: (r["case"], r["name"], r["method"])):
    print(f"  {r['case']:18s} {r['method']:8s} {r['name']:22s} {r['status']:11s} p = {fmt(r['order'], 3):>5s} "
          f"(formal {r['formal_order']}) effectivity {r['effectivity']:.3g}{'' if r['asymptotic'] else ' (not asymptotic)'}")  # fmt: skip

# %% [markdown]
# ## A run that stops at the tolerance asked for
#
# `run_to_tolerance` (`cpsph run neumann-cube --tol TOL --quantity "T_max(field)"`) starts from three coarse
# levels (n = 15, 11, 8), estimates the band of the named quantity, and predicts from the observed order the
# spacing that meets the tolerance, $h = h_1 (0.95\,\mathrm{tol}/U)^{1/p}$. Beside it: a sweep of single
# runs, n = 9, 11, 13, ..., against the exact solution; its cheapest run whose *true* error meets the
# tolerance is what an oracle would have run. The costs are particle-steps (deterministic; the seconds of a
# shared machine are not).

# %%
tol_case = cpsph.load_case("neumann-cube")
QUANTITY = "T_max(field)"
tol_run = run_to_tolerance(tol_case, tol=TOL, quantity=QUANTITY)
q_tol = tol_run["quantities"][0]
print(f"run_to_tolerance: {tol_run['status']}{' (' + tol_run['reason'] + ')' if tol_run['reason'] else ''}, n = "
      f"{tol_run['n']} ({tol_run['particles']} particles), levels n = {[lv['n'] for lv in tol_run['levels']]}, "
      f"{tol_run['particle_steps']:.4g} particle-steps, cached: {all(lv['from_cache'] for lv in tol_run['levels'])}")  # fmt: skip
print(f"  {QUANTITY} = {q_tol['values'][0]:.6g}: band U = {q_tol['error_estimate']:.3g} (tolerance {TOL:g}), "
      f"true error {q_tol['true_error']:.3g} ({q_tol['status']}, p = {fmt(q_tol['order'], 3)})")  # fmt: skip


def true_error(result) -> float:
    """|T_max(field) - exact| at the last output (the quantity's own evaluation: verify's)."""
    from cpsph.runner.quantities import evaluate

    q = next(q for q in evaluate(result) if q["name"] == QUANTITY)
    return abs(q["value"] - q["exact"])


sweep = []
for n in N_SWEEP:
    r = cached_run(tol_case.replace(n=n, spacing=None))
    sweep.append({"n": n, "particle_steps": cost(r)["particle_steps"], "true_error": true_error(r),
                  "from_cache": r.from_cache})  # fmt: skip
    if sweep[-1]["true_error"] <= TOL:
        break
print("sweep:", ", ".join(f"n = {s['n']}: {s['true_error']:.3g}" for s in sweep),
      f"cached: {all(s['from_cache'] for s in sweep)}")  # fmt: skip
cheapest = next((s for s in sweep if s["true_error"] <= TOL), None)
ratio_cost = tol_run["particle_steps"] / cheapest["particle_steps"] if cheapest else None
fine_only = cost(cached_run(tol_case.replace(n=tol_run["n"], spacing=None)))["particle_steps"]
print(f"cheapest single run meeting {TOL:g}: n = {cheapest['n']} ({cheapest['particle_steps']:.4g} particle-steps); "
      f"the tolerance run cost {ratio_cost:.2f} times that (its finest level alone {fine_only / cheapest['particle_steps']:.2f})")  # fmt: skip

# %%
fig = Figure(figsize=(13.0, 5.0), dpi=curves.DPI, layout="constrained")
ax_a, ax_b = fig.subplots(1, 2, width_ratios=[1.6, 1.0])
convergence.effectivity_chart(rows, ax=ax_a)
# every scheme in the legend (the chart labels a scheme by its filled markers, so one with no asymptotic
# quantity would be left out): the markers are drawn scheme by scheme, in sorted order
colours = list(dict.fromkeys(line.get_color() for line in ax_a.lines if line.get_marker() == "o"))
handles = [Line2D([], [], ls="none", marker="o", color=c, label=m)
           for c, m in zip(colours, sorted({r["method"] for r in rows}))]  # fmt: skip
ax_a.legend(handles=handles, fontsize=7, loc="upper right")
ax_a.set_title(f"(a) effectivity, three levels, finest n = {N_EFF} (three-layer-wall: 25, ratio 2)", fontsize=9)
ax_b.loglog([s["particle_steps"] for s in sweep], [s["true_error"] for s in sweep], "o-", color="C0",
            label="single runs (sweep), true error")  # fmt: skip
for s in sweep:
    ax_b.annotate(str(s["n"]), (s["particle_steps"], s["true_error"]), fontsize=6, xytext=(2, 3),
                  textcoords="offset points")  # fmt: skip
ax_b.axhline(TOL, color="k", ls="--", lw=0.8, label=f"tolerance {TOL:g}")
ax_b.plot([fine_only], [q_tol["true_error"]], "s", color="C3", mfc="none", ms=9,
          label=f"--tol: its finest level n = {tol_run['n']} (true error)")  # fmt: skip
ax_b.plot([tol_run["particle_steps"]], [q_tol["true_error"]], "*", color="C3", ms=12,
          label=f"--tol: all its levels, {ratio_cost:.2f} x the cheapest")  # fmt: skip
ax_b.errorbar([tol_run["particle_steps"]], [q_tol["true_error"]], yerr=[[0], [q_tol["error_estimate"]]], fmt="none",
              ecolor="C1", capsize=3, label=f"its band U = {q_tol['error_estimate']:.2g}")  # fmt: skip
ax_b.set(xlabel="cost (particle-steps)", ylabel=f"|{QUANTITY} - exact|",
         title=f"(b) neumann-cube, cpsph: a run to tolerance {TOL:g}")  # fmt: skip
ax_b.title.set_fontsize(9)
ax_b.grid(alpha=0.3, which="both")
ax_b.legend(fontsize=7)
fig.suptitle(FIGURES["fig23"]["title"], fontsize=10)
fig.savefig(OUT / "fig23.png", dpi=curves.DPI)
asym_all = [r["effectivity"] for r in rows if r["asymptotic"]]
gallery.record(
    "fig23",
    FIGURES["fig23"],
    resolution=(f"finest n = {N_EFF} (three-layer-wall 25 at ratio 2), ratio {RATIO}, dt auto, "
                f"the cases' last output; the tolerance run from n = 15, 11, 8 (ratio 1.4)"),  # fmt: skip
    notebook="10_verification",
    comparison=(
        f"no paper figure. {sum(LOW <= e <= HIGH for e in asym_all)} of the {len(asym_all)} asymptotic "
        f"effectivities lie in 0.5-3 (median {statistics.median(asym_all):.2f}); of all {len(rows)}, "
        f"{sum(r['effectivity'] >= 1 for r in rows)} bands cover the error. The run to {TOL:g} stopped at "
        f"n = {tol_run['n']} with true error {q_tol['true_error']:.3g}, at {ratio_cost:.2f} times the cost of the "
        f"sweep's cheapest run meeting it (n = {cheapest['n']})."
    ),
    numbers={
        "rows": rows,
        "per_scheme": per_scheme,
        "table": TABLE,
        "asymptotic_effectivities": asym_all,
        "exact_to_roundoff": exact_ones,
        "tolerance": {
            "case": "neumann-cube", "method": tol_run["method"], "quantity": QUANTITY, "tol": TOL,
            "status": tol_run["status"], "n": tol_run["n"], "levels": [lv["n"] for lv in tol_run["levels"]],
            "error_estimate": q_tol["error_estimate"], "true_error": q_tol["true_error"],
            "particle_steps": tol_run["particle_steps"], "finest_particle_steps": fine_only,
            "cheapest_n": cheapest["n"], "cheapest_particle_steps": cheapest["particle_steps"],
            "cost_ratio": ratio_cost,
        },  # fmt: skip
        "sweep": sweep,
        "fgm_covered": covered,
    },
)
print(f"notebook wall time {time.perf_counter() - T0:.0f} s")
fig

# %% [markdown]
# ## Reading the results
#
# What the runs said at the tiny (finest n = 13) and quick (n = 17; the committed gallery) sizes:
#
# - **The FGM block, cpsph, is not in the asymptotic range at these spacings, and the study says so.** The
#   centre temperature converges with an observed order of 0.47 (tiny) and 0.80 (quick) against the scheme's
#   2, so the band is the cautious one ($F_s = 3$, $p$ capped at 2): $U$ = 0.070 and 0.032 K, against true
#   errors of 0.011 and 0.0087 K (effectivity 6.1 and 3.7). The extrapolated 9.7033 (quick) lies 0.0019 K
#   from the reference's 9.7052. The profile and the field converge at $p \approx 0.4$-0.6, their bands
#   again 4.6-6 times the error. The coldest temperature (at the insulated face $z = 0$, notebook 05's
#   slowly shrinking offset) is called *diverging*: its changes do shrink (0.0060 then 0.0051 K at quick),
#   but by less than the unequal ratios (1.57, 1.45) need for any positive order, so no band is given; its
#   true error is 0.016 K. Every band given covers its error. With `taylor2` the same case is asymptotic
#   ($p$ = 1.99-2.03) and its effectivities are 1.24-1.37 (fig23).
# - **The bracket does not converge at these spacings, and nothing here hides it.** At every size the point
#   high in the web, the hole's heat flow and the web face's extremes *oscillate* or *diverge*: the point
#   wanders over 40.98-41.35 °C, the hole's flow over 960-979 W (rising by 2 % from n = 17 to 41), the
#   web's hottest surface point over 58.3-59.2 °C, and the field changes by 0.6-1 % between any two levels
#   without shrinking. The levels aligned with the faces (n = 41, 21, 11, at quick and paper) oscillate
#   too, so it is not the faces cutting the lattice. What verify can give is an oscillation band (half the
#   range, 0.15-0.3 K on a 20-40 K rise, 6 W on 970 W): a statement of the scatter, not a proven bound.
#   The likely causes, not separated here: the particles the constructive surface gets change irregularly
#   with the spacing (the hole is a 48-gon), and the re-entrant edge where the web meets the foot, where
#   the exact field has a singular gradient.
# - **Where the levels are asymptotic, the bands are honest.** Quick: all 23 asymptotic effectivities lie
#   in 0.5-3, median per scheme cpsph 1.54 (6 quantities, 1.41-1.77), taylor2 1.24 (11, 1.03-1.48),
#   taylor4 1.16 (6, 0.87-1.83); tiny: all 13 in 0.76-1.97. Outside the asymptotic range the cautious band
#   ranges from 0.59 to 13 times the error (quick), mostly above 1: 35 of the 39 bands cover their error.
#   The oscillating ones are the worst-informed: dirichlet-constant's T_max(field) at n = 13, 9, 6 (tiny;
#   the coarsest level has no particle at the centre) gets 0.65, 3.8 and 13 by scheme. `fo-ssph` gives one effectivity only: on constant $k$
#   it is cpsph, and on `fgm` two of its levels are unstable (the growing modes of notebook 06), which
#   verify reports as no estimate.
# - **The run to a tolerance costs about what an oracle's single run does.** neumann-cube, T_max(field):
#   at tolerance 0.01 (quick) `run_to_tolerance` went from the start levels (15, 11, 8; $p$ = 2.09) straight
#   to n = 32, band 0.0094, true error 0.0086, and all its runs cost 1.19 times the sweep's cheapest single
#   run meeting 0.01 (n = 31). At 0.03 (tiny) it stopped at n = 19, the sweep's cheapest, at 1.41 times
#   its cost (the start levels). Tried once at 0.02: an intermediate level by the ratio (the start levels
#   not yet asymptotic), then n = 25, 2.65 times the cheapest (n = 23): the band, 1.25 times the estimated
#   error, asks for a little more resolution than the true error would.

# %% [markdown]
# ## Checks

# %%
assert fgm["levels"][0]["n"] == N_EFF and all(lv["status"] == "ok" for lv in fgm["levels"])
assert covered and all(covered.values()), covered  # where the FGM study gives a band, it covers the true error
assert all(lv["status"] == "ok" for lv in part["levels"])
assert part_rows["flow(bolt)"]["values"][0] > 0  # the bolt heats the bracket
assert all(LOW <= e <= HIGH for e in asym_all), asym_all  # asymptotic bands are honest to 0.5-3
assert tol_run["status"] == "met" and q_tol["error_estimate"] <= TOL, tol_run["reason"]
assert q_tol["true_error"] <= TOL, q_tol  # the tolerance holds against the exact solution
print("checks passed:", {"fgm_covered": covered, "asymptotic_effectivities": len(asym_all), "cost_ratio": ratio_cost})
