"""``cpsph verify CASE`` (a refinement study) and the printing of ``cpsph run CASE --tol`` (runs to a tolerance).

The study and the driver live in :mod:`cpsph.runner.verify` and :mod:`cpsph.runner.tolerance`; here are the
arguments, the tables and the JSON. docs/verification.md says how to read them.
"""

from __future__ import annotations

import json
import math

from .args import number, positive_int

# 4: --tol refused (not converging, too large, runs used up, a level unstable or unconverged), or a study with a
# level that did not finish: the reason is printed
EXIT_OK, EXIT_NOT_MET = 0, 4


def add_arguments(p):
    from ..problem.case import INTEGRATORS
    from ..schemes import METHODS

    p.add_argument("case", help="built-in case name (see `cpsph cases`) or path to a .toml file")
    p.add_argument(
        "--n", type=positive_int, help="particles along the longest edge at the finest level (default: the case's)"
    )
    p.add_argument(
        "--ratio", type=number, default=1.5, help="refinement ratio of the spacings (at least 1.3; default 1.5)"
    )
    p.add_argument(
        "--time-levels", type=int, default=3, choices=(0, 2, 3), help="time steps of the time-step study (0: none)"
    )
    p.add_argument("--time-ratio", type=number, default=2.0, help="ratio of the time steps (default 2)")
    p.add_argument("--method", choices=METHODS, help="scheme (default: the case's)")
    p.add_argument("--sigma", type=number, help="stabilising blend (run.sigma)")
    p.add_argument("--integrator", choices=INTEGRATORS, help="time integrator (run.integrator)")
    p.add_argument("--json", action="store_true", help="print the study as one JSON object (last line of stdout)")
    p.add_argument("--figure", metavar="FILE", help="write the values against spacing with the extrapolation (PNG)")
    p.add_argument("--quiet", action="store_true", help="no progress lines on stderr")


def run(args) -> int:
    from ..errors import CaseError
    from ..problem.case import load_case
    from ..runner.verify import verify

    overrides = {k: getattr(args, k) for k in ("method", "sigma", "integrator") if getattr(args, k) is not None}
    case = load_case(args.case, **overrides)
    if args.figure is not None and not str(args.figure).lower().endswith(".png"):
        raise CaseError("--figure", f"must name a .png file, got {args.figure!r}")
    study = verify(case, n=args.n, ratio=args.ratio, time_levels=args.time_levels, time_ratio=args.time_ratio)
    if args.figure is not None:
        from ..viz.convergence import verification_figure

        verification_figure(study, filename=args.figure)
    if args.json:
        print(json.dumps(_plain(study)), flush=True)
    else:
        print_study(study)
    if study["status"] != "ok":
        import logging

        logging.getLogger("cpsph").error(f"error: the study failed: {study['reason']}")
        return EXIT_NOT_MET
    return EXIT_OK


def _plain(value):
    """JSON without NaN (null instead)."""
    if isinstance(value, float):
        return value if math.isfinite(value) else None
    if isinstance(value, dict):
        return {k: _plain(v) for k, v in value.items()}
    if isinstance(value, (list, tuple)):
        return [_plain(v) for v in value]
    return value


def _g(v, width=11, digits=6):
    if v is None or (isinstance(v, float) and not math.isfinite(v)):
        return f"{'-':>{width}}"
    return f"{v:{width}.{digits}g}"


def print_quantities(quantities, *, header="values, finest first"):
    print(f"{'quantity':<22} {header:>35} {'order':>6} {'extrapolated':>12} {'band U':>10} {'Fs':>4} "
          f"{'true error':>10} {'eff.':>5}  status")  # fmt: skip
    for q in quantities:
        values = q.get("values")
        if isinstance(values, dict):  # a profile or the field: the relative changes between levels
            shown = "changes " + ", ".join(f"{v:.3g}" for v in values["relative_change"])
        elif values:
            shown = " ".join(_g(v) for v in values)
        else:
            shown = "-"
        eff = q.get("effectivity")
        status = q["status"] + (" (asymptotic)" if q.get("asymptotic") else "")
        print(
            f"{q['name']:<22} {shown:>35} {_g(q.get('order'), 6, 3)} {_g(q.get('extrapolated'), 12, 7)} "
            f"{_g(q.get('error_estimate'), 10, 3)} {_g(q.get('safety_factor'), 4, 3)} "
            f"{_g(q.get('true_error'), 10, 3)} {_g(eff, 5, 2)}  {status}"
        )
    notes = [q for q in quantities if not q.get("asymptotic")]
    for q in notes:
        print(f"  {q['name']}: {q['note']}")


def _levels_line(levels):
    several = len({lv["method"] for lv in levels}) > 1
    return ", ".join(
        (f"{lv['method']} " if several else "")
        + f"n = {lv['n']} ({lv['particles']} particles, dt {lv['dt']:.3g}, {lv['steps']} steps, {lv['seconds']:.2f} s"
        + (", cached" if lv["from_cache"] else "")
        + (f", {lv['status']}" if lv["status"] != "ok" else "")
        + ")"
        for lv in levels
    )


def print_study(study: dict):
    print(f"{study['case']} ({study['method']}, formal order {study['formal_order']:g} in space): refinement "
          f"ratio {study['ratio']:g}")  # fmt: skip
    print("levels: " + _levels_line(study["levels"]))
    print_quantities(study["quantities"])
    time = study.get("time")
    if time:
        print(f"time steps ({time['integrator']}, formal order {time['formal_order']:g}), finest first: "
              + ", ".join(f"{lv['dt']:.3g}" for lv in time["levels"]))  # fmt: skip
        print_quantities(time["quantities"])
    print(f"cost of the study: {study['particle_steps']:.4g} particle-steps")
    if study.get("status", "ok") != "ok":
        print(f"failed: {study['reason']}")


def print_tolerance(out: dict):
    met = out["status"] == "met"
    asked = " + ".join(
        s for s in (f"{out['tol']:g}" if out["tol"] else "", f"{out['rtol']:g} |value|" if out["rtol"] else "") if s
    )
    if out.get("candidates"):
        print("scheme choice (the same coarse levels for each):")
        for c in out["candidates"]:
            why = f"refused: {c['refused']}" if c["refused"] else f"n = {c['n_predicted']}"
            print(f"  {c['method']:>8}: {why}, predicted {c['predicted_particle_steps']:.3g} particle-steps")
    print(f"{out['case']} ({out['method']}): tolerance {asked} {'met' if met else 'NOT met'} at n = {out['n']} "
          f"({out['particles']} particles, spacing {out['spacing']:.4g})")  # fmt: skip
    print_quantities(out["quantities"])
    print(f"runs: {_levels_line(out['levels'])}")
    print(f"cost: {out['particle_steps']:.4g} particle-steps, {out['seconds']:.2f} s")
    if out.get("note"):
        print(f"note: {out['note']}")
    if not met:
        print(f"refused: {out['reason']}")
