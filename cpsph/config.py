"""Settings from one place: numba's flags and the one table of environment variables a user may set.

``CPSPH_FASTMATH=0`` turns fastmath off (bit-reproducible sums in one order); caching of compiled kernels
across processes is on (``cache=True``), so a second CLI call does not recompile. Every ``CPSPH_*``
environment variable the package reads is in :data:`ENVIRONMENT` (the table is also in
``docs/architecture.md``; a test keeps the two in step). Beyond these it reads only what process managers
and desktops set (``PMI_SIZE``, ``OMPI_COMM_WORLD_RANK``, ``MPI_LOCALNRANKS``, ``SLURM_PROCID``, ``DISPLAY``, ...).
"""

from __future__ import annotations

import os

import numba

# name -> (default, what it does); the only environment variables cpsph reads
ENVIRONMENT = {
    "CPSPH_FASTMATH": ("1", "0 turns numba's fastmath off (sums in one fixed order)"),
    "CPSPH_THREADS": ("", "numba threads per process (default: all for runs of 20,000 particles or more, else 1)"),
    "CPSPH_CACHE": ("~/.cache/cpsph", "folder of the run cache that notebooks and the gallery use"),
    "CPSPH_REFRESH": ("0", "1 recomputes cached runs and overwrites their entries"),
    "CPSPH_PROGRESS": ("0", "1 shows the progress bar of `cpsph run` even when stderr is not a terminal"),
    "CPSPH_MAX_STEPS": ("1e8", "the most time steps a run may take (more is refused before the run, exit code 2)"),
    "CPSPH_SIZE": ("quick", "the notebooks' size: tiny | quick | paper"),
    "CPSPH_GALLERY": ("", "folder the notebooks write their figures to (make gallery sets it; unset: the per-user cache)"),
    "CPSPH_HEADLESS": ("0", "1 makes the interactive views static pictures (set when notebooks run headless)"),
    "CPSPH_VTK_WINDOW": ("vtkEGLRenderWindow", "VTK's off-screen window class when no display is present"),
}


def env(name: str) -> str:
    """The value of environment variable ``name`` (one of :data:`ENVIRONMENT`), else its default."""
    default, _ = ENVIRONMENT[name]
    return os.environ.get(name, default)


FASTMATH = env("CPSPH_FASTMATH") != "0"
# reassociation only: no assumptions about NaN/inf, so blow-up detection stays reliable
FASTMATH_FLAGS = {"reassoc", "contract", "arcp", "nsz"} if FASTMATH else False


def njit(*args, **kwargs):
    """``numba.njit`` with the project's flags (cache, fastmath); parallel only where asked."""
    kwargs.setdefault("cache", True)
    kwargs.setdefault("fastmath", FASTMATH_FLAGS)
    if args and callable(args[0]) and len(args) == 1:
        return numba.njit(**kwargs)(args[0])
    return numba.njit(*args, **kwargs)


def exact_njit(*args, **kwargs):
    """:func:`njit` with fastmath off, whatever ``CPSPH_FASTMATH`` says: for kernels whose discrete decisions
    (inside or outside, which particle is kept, which triangles cross) must not depend on how the kernel was
    compiled. With fastmath a kernel compiled afresh and the same kernel loaded from numba's cache were seen
    to round differently, so the surface filler kept other particles on a sphere's symmetric ties."""
    kwargs["fastmath"] = False
    return njit(*args, **kwargs)


PARALLEL_MIN_PARTICLES = 20_000  # below this, one thread is faster than the fork-join of two (measured)


def threads_for(n_particles: int) -> int:
    """numba threads for a run on ``n_particles``: ``CPSPH_THREADS`` if set, else all for large runs, else 1."""
    value = env("CPSPH_THREADS")
    if value:
        try:
            return max(1, min(int(value), numba.config.NUMBA_NUM_THREADS))
        except ValueError:
            pass  # not a number: the default, as if unset
    return numba.config.NUMBA_NUM_THREADS if n_particles >= PARALLEL_MIN_PARTICLES else 1
