"""``python -m cpsph.tools.fem``: the box cases by Q1/Q2 finite elements (:mod:`cpsph.fem.box`) from the command line."""

from __future__ import annotations

import json
import sys

from ..errors import CaseError
from ..fem.box import CG_RTOL, ORDERS, SOLVERS, positive, solve
from ..problem.case import load_case


def main(argv=None) -> int:
    """``python -m cpsph.tools.fem CASE [--n N] [--order 1|2] [--solver ...] [--t-end T] [--dt DT] [--json]``.

    Exit codes as the ``cpsph`` command's: 0 ok, 2 bad input (one line on stderr naming the field).
    """
    from ..errors import BadInput
    from .args import Parser, metavar_error, number, positive_int, times

    p = Parser(
        prog="python -m cpsph.tools.fem", description="Q1/Q2 finite elements on a box case's lattice (scikit-fem)."
    )
    p.add_argument("case", help="built-in case name or path to a .toml file (box cases only)")
    p.add_argument("--n", type=positive_int, help="nodes along the longest edge (the case's particles.n)")
    p.add_argument("--order", type=positive_int, choices=ORDERS, default=1, help="1: Q1 (8-node), 2: Q2 (27-node)")
    p.add_argument("--solver", choices=SOLVERS, default="direct", help="linear solver (default direct)")
    p.add_argument("--t-end", type=number, help="final time")
    p.add_argument("--outputs", type=times, help="comma-separated output times (<= t_end)")
    p.add_argument("--dt", type=number, help="fixed time step (default: the module's rule; see its docstring)")
    p.add_argument("--rtol", type=number, default=CG_RTOL, help=f"CG relative residual (default {CG_RTOL:g})")
    p.add_argument("--json", action="store_true", help="one JSON object per output time")
    try:
        args = p.parse_args(argv)
        case = load_case(args.case, n=args.n, t_end=args.t_end, outputs=args.outputs)
        result = solve(case, order=args.order, solver=args.solver, dt=args.dt, rtol=positive(args.rtol, "--rtol"))
    except BadInput as exc:
        print(f"cpsph.tools.fem: error: {metavar_error(str(exc))}", file=sys.stderr)
        return 2
    except CaseError as exc:
        print(f"cpsph.tools.fem: error: {exc}", file=sys.stderr)
        return 2
    for row in result.rows():
        if args.json:
            print(json.dumps(row), flush=True)
        else:
            e2 = "-" if row["E2"] is None else f"{row['E2']:.3e}"
            print(
                f"{row['case']} Q{row['order']} n={row['n']} {row['solver']} dt={row['dt']:.4g} t={row['t']:g} "
                f"E2={e2} setup={row['setup_s']:.2f}s steps={row['step_s']:.2f}s dofs={row['dofs']}"
            )
    return 0


if __name__ == "__main__":
    sys.exit(main())
