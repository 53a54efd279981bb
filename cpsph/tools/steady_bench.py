"""``cpsph bench-steady``: cpsph's steady solve beside scikit-fem Q1 with AMG on the same nodes (a benchmark).

The problem is the built-in ``steady-block`` (unit cube, k = 1, f = 1, T = 0 on xmin, convection h = 10 to
T_inf = 1 on xmax, zero flux elsewhere; exact 1-D solution ``x (16/11 - x/2)``) on an n^3 lattice. Each
measurement runs in a fresh child process, cpsph and FEM alternating (interleaved) ``--repeats`` times:

- cpsph: ``setup_s`` (particles, system, boundary data, compile excluded by a warm-up child) plus the
  steady solve (:mod:`cpsph.solve.steady`: preconditioner set-up and GMRES), as ``cpsph run`` reports them;
- FEM: scikit-fem Q1 on the lattice nodes (:mod:`cpsph.fem.steady`), AMG set-up (pyamg smoothed
  aggregation) plus preconditioned CG to the same relative residual; its assembly is reported apart and
  not counted (it is scikit-fem's Python assembly, far slower than either solve).

Printed: the medians, the ratio cpsph / FEM of set-up plus solve, and each method's maximum nodal error
against the exact solution. Set ``OPENBLAS_NUM_THREADS=1`` on a shared machine (see cpsph.fem.box).
"""

from __future__ import annotations

import json
import subprocess
import sys
import time

import numpy as np

CASE = "steady-block"
RTOL = 1e-8


def add_arguments(parser):
    parser.add_argument("--n", type=int, default=81, help="particles (nodes) per axis")
    parser.add_argument("--method", default="taylor2", help="cpsph's scheme")
    parser.add_argument("--repeats", type=int, default=3, help="interleaved repeats (medians reported)")
    parser.add_argument("--json", action="store_true", help="print the result as one JSON object")
    parser.add_argument("--child", choices=("cpsph", "fem"), help=None)


def _exact(x):
    return x[:, 0] * (16.0 / 11.0 - x[:, 0] / 2.0)


def child(which: str, n: int, method: str) -> dict:
    """One measurement in this process."""
    from ..problem.case import load_case

    case = load_case(CASE, n=n, method=method)
    if which == "cpsph":
        from ..runner.solver import run

        r = run(case)
        return {
            "setup_s": r.setup_s,
            "solve_s": r.wall_s,
            "iterations": r.steady["iterations"],
            "solver": r.steady["solver"],
            "error": float(np.max(np.abs(r.fields[0] - _exact(r.x)))),
        }
    from ..fem.steady import box_nodes, steady_box

    counts = (n, n, n)
    faces = {"xmin": ("dirichlet", 0.0), "xmax": ("convection", 10.0, 1.0)}
    res = steady_box((0, 0, 0), (1, 1, 1), counts, 1.0, 1.0, faces, order=1, solver="amg", rtol=RTOL)
    return {
        "assemble_s": res.timings["assemble"],
        "setup_s": res.timings["setup"],
        "solve_s": res.timings["solve"],
        "iterations": res.iterations,
        "solver": "cg+amg",
        "error": float(np.max(np.abs(res.T - _exact(box_nodes((0, 0, 0), (1, 1, 1), counts))))),
    }


def _spawn(which, n, method):
    cmd = [sys.executable, "-m", "cpsph", "bench-steady", "--child", which, "--n", str(n), "--method", method]
    proc = subprocess.run(cmd, capture_output=True, text=True, timeout=1800)
    if proc.returncode != 0:
        raise RuntimeError(f"{which} child failed: {proc.stderr.strip().splitlines()[-1:]}")
    return json.loads(proc.stdout.strip().splitlines()[-1])


def run(args) -> int:
    if args.child:
        print(json.dumps(child(args.child, args.n, args.method)))
        return 0
    _spawn("cpsph", 15, args.method)  # compile (or load) the kernels once, outside the timings
    rows = {"cpsph": [], "fem": []}
    t0 = time.perf_counter()
    for _ in range(max(1, args.repeats)):
        for which in ("cpsph", "fem"):
            rows[which].append(_spawn(which, args.n, args.method))
    out = {"n": args.n, "method": args.method, "repeats": args.repeats, "wall_s": time.perf_counter() - t0}
    for which, runs in rows.items():
        med = {k: float(np.median([r[k] for r in runs])) for k in runs[0] if isinstance(runs[0][k], (int, float))}
        med["solver"] = runs[0]["solver"]
        med["total_s"] = float(np.median([r["setup_s"] + r["solve_s"] for r in runs]))
        out[which] = med
    out["ratio"] = out["cpsph"]["total_s"] / out["fem"]["total_s"]
    if args.json:
        print(json.dumps(out))
    else:
        c, f = out["cpsph"], out["fem"]
        print(f"steady-block n={args.n}^3, medians of {args.repeats} (interleaved, fresh processes)")
        print(f"  cpsph {args.method} {c['solver']}: set-up {c['setup_s']:.2f} s + solve {c['solve_s']:.2f} s "
              f"= {c['total_s']:.2f} s ({c['iterations']:.0f} iterations), max error {c['error']:.2e}")  # fmt: skip
        print(f"  FEM Q1 {f['solver']}: AMG set-up {f['setup_s']:.2f} s + solve {f['solve_s']:.2f} s "
              f"= {f['total_s']:.2f} s ({f['iterations']:.0f} iterations), max error {f['error']:.2e}; "
              f"assembly {f['assemble_s']:.1f} s not counted")  # fmt: skip
        print(f"  ratio cpsph / FEM: {out['ratio']:.2f}")
    return 0
