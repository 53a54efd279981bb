"""``cpsph explore [CASE] --port P``: the case explorer (:mod:`cpsph.viz.app`) served on 127.0.0.1."""

from __future__ import annotations

import argparse

from .args import positive_int


def port_number(text):
    try:
        value = int(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"must be an integer 1-65535, got {text!r}") from None
    if not 1 <= value <= 65535:
        raise argparse.ArgumentTypeError(f"must be an integer 1-65535, got {text!r}")
    return value


def add_arguments(p):
    from ..problem.case import INTEGRATORS
    from ..schemes import METHODS
    from ..viz.app import DEFAULT_PORT
    from .args import number

    p.add_argument("case", nargs="?", help="built-in case name (see `cpsph cases`) or a .toml file (default: the first)")
    p.add_argument("--port", type=port_number, default=DEFAULT_PORT, help=f"port on 127.0.0.1 (default {DEFAULT_PORT})")
    p.add_argument("--n", type=positive_int, help="preset n")
    p.add_argument("--method", choices=METHODS, help="preset method")
    p.add_argument("--sigma", type=number, help="preset blend")
    p.add_argument("--integrator", choices=INTEGRATORS, help="preset integrator")


def main(args) -> int:
    """Check the case and the port (CaseError: one stderr line, exit 2), then serve until interrupted."""
    import socket

    from ..errors import CaseError
    from ..viz.app import HOST, case_explorer

    if args.case is not None:
        from ..problem.case import load_case

        load_case(args.case, n=args.n, method=args.method, sigma=args.sigma, integrator=args.integrator)
    with socket.socket(socket.AF_INET, socket.SOCK_STREAM) as s:
        try:
            s.bind((HOST, args.port))
        except OSError:
            raise CaseError("--port", f"{args.port} is in use on {HOST}; give a free one") from None
    case_explorer(args.case, port=args.port, method=args.method, n=args.n, sigma=args.sigma,
                  integrator=args.integrator)  # fmt: skip
    return 0
