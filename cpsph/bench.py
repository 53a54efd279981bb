"""``cpsph bench``: seconds per step against the machine's own memory bandwidth (a benchmark, not a test)."""

from __future__ import annotations


def add_arguments(parser):
    parser.add_argument("--n", default="41,61,81", help="comma-separated lattice sizes")
    parser.add_argument("--case", default="dirichlet-constant", help="built-in case or TOML path")
    parser.add_argument("--steps", type=int, default=10, help="timed steps per size (median reported)")
    parser.add_argument("--json", action="store_true", help="one JSON object per line per (n, path)")


def run(args) -> int:
    raise NotImplementedError("cpsph bench: not written yet")
