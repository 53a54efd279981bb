"""``cpsph explore [CASE ...] --port P [--host H]``: the case explorer (:mod:`cpsph.viz.app`).

It serves the cases named here (built-in names, ``.toml`` files, folders of them) and the built-ins, and
nothing else, on 127.0.0.1 unless ``--host`` says otherwise; the URL it prints carries the token that its
page needs.
"""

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
    from ..viz.app import DEFAULT_PORT, HOST
    from .args import number

    p.add_argument("case", nargs="*", help="the cases it serves besides the built-ins: built-in names, .toml files "
                   "or folders of them (the first is shown first; default: the first built-in)")  # fmt: skip
    p.add_argument("--port", type=port_number, default=DEFAULT_PORT, help=f"port (default {DEFAULT_PORT})")
    p.add_argument("--host", default=HOST, help=f"address to listen on (default {HOST}, this machine only; "
                   "another serves beyond it, with a warning)")  # fmt: skip
    p.add_argument("--n", type=positive_int, help="preset n")
    p.add_argument("--method", choices=METHODS, help="preset method")
    p.add_argument("--sigma", type=number, help="preset blend")
    p.add_argument("--integrator", choices=INTEGRATORS, help="preset integrator")


def main(args) -> int:
    """Check the cases, the address and the port (CaseError: one stderr line, exit 2), then serve until
    interrupted."""
    import socket

    from ..errors import CaseError
    from ..viz.app import HOST, case_explorer
    from ..viz.served import allowed_cases

    specs = args.case if isinstance(args.case, list) else [args.case] if args.case is not None else []
    host = getattr(args, "host", None) or HOST
    allowed = allowed_cases(specs)
    if specs:
        from ..problem.case import load_case

        load_case(allowed[next(iter(allowed))], n=args.n, method=args.method, sigma=args.sigma,
                  integrator=args.integrator)  # fmt: skip
    try:
        infos = socket.getaddrinfo(host, args.port, type=socket.SOCK_STREAM)
    except (socket.gaierror, UnicodeError):
        raise CaseError("--host", f"{host!r} is not an address of this machine") from None
    family, _, _, _, address = infos[0]
    with socket.socket(family, socket.SOCK_STREAM) as s:
        try:
            s.bind(address)
        except OSError as exc:
            if exc.errno == 98:  # EADDRINUSE
                raise CaseError("--port", f"{args.port} is in use on {host}; give a free one") from None
            raise CaseError("--host", f"cannot listen on {host}: {exc.strerror}") from None
    case_explorer(specs, port=args.port, host=host, method=args.method, n=args.n, sigma=args.sigma,
                  integrator=args.integrator)  # fmt: skip
    return 0
