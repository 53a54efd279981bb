"""numba flags from one place.

``CPSPH_FASTMATH=0`` turns fastmath off (bit-reproducible sums in one order); caching of compiled kernels
across processes is on (``cache=True``), so a second CLI call does not recompile.
"""

from __future__ import annotations

import os

import numba

FASTMATH = os.environ.get("CPSPH_FASTMATH", "1") != "0"
# reassociation only: no assumptions about NaN/inf, so blow-up detection stays reliable
FASTMATH_FLAGS = {"reassoc", "contract", "arcp", "nsz"} if FASTMATH else False


def njit(*args, **kwargs):
    """``numba.njit`` with the project's flags (cache, fastmath); parallel only where asked."""
    kwargs.setdefault("cache", True)
    kwargs.setdefault("fastmath", FASTMATH_FLAGS)
    if args and callable(args[0]) and len(args) == 1:
        return numba.njit(**kwargs)(args[0])
    return numba.njit(*args, **kwargs)


PARALLEL_MIN_PARTICLES = 20_000  # below this, one thread is faster than the fork-join of two (measured)


def threads_for(n_particles: int) -> int:
    """numba threads for a run on ``n_particles``: ``CPSPH_THREADS`` if set, else all for large runs, else 1."""
    env = os.environ.get("CPSPH_THREADS")
    if env:
        return max(1, min(int(env), numba.config.NUMBA_NUM_THREADS))
    return numba.config.NUMBA_NUM_THREADS if n_particles >= PARALLEL_MIN_PARTICLES else 1
