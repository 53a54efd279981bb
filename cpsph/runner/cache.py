"""An on-disk cache of runs, so that a notebook computes each (case, n, method) once.

An entry is keyed on the case's fingerprint (:func:`cpsph.problem.case.fingerprint`: the method, n, dt,
outputs and every expression, not where the case was read from) and the code version: any change of the
case or of the code version computes again (``rm -r`` of the folder does too). The numba kernels keep
their own cache.

One entry is ``<dir>/<case>-<fingerprint>-<version>.npz`` in the run result's encoding
(:mod:`cpsph.runner.result`). Only serial runs are cached (under MPI only rank 0 holds the fields).
"""

from __future__ import annotations

import os
from pathlib import Path

import numpy as np

from ..config import env
from ..problem.case import fingerprint
from ..version import __version__
from .files import safe_stem
from .result import decode, encode

DEFAULT_DIR = Path.home() / ".cache" / "cpsph"  # $CPSPH_CACHE overrides it


def cache_dir() -> Path:
    """The cache folder: ``$CPSPH_CACHE`` when set (read at each call), else ``~/.cache/cpsph``."""
    return Path(env("CPSPH_CACHE")).expanduser()


def key(case) -> str:
    """The entry's key of ``case`` under this code version: its fingerprint and the version."""
    return f"{fingerprint(case)}-{safe_stem(__version__)}"


def entry(case, directory=None) -> Path:
    """Where the entry of ``case`` lies (whether or not it exists)."""
    folder = Path(directory) if directory is not None else cache_dir()
    return folder / f"{safe_stem(case.name)}-{key(case)}.npz"


def _save(result, path: Path):
    tmp = path.with_suffix(".tmp.npz")
    np.savez_compressed(tmp, **encode(result))
    os.replace(tmp, path)  # atomic: a half-written entry is never read


def _load(case, path: Path):
    with np.load(path, allow_pickle=False) as z:
        result = decode(case, z)
    result.from_cache = True
    return result


def cached_run(case, *, directory=None, refresh: bool = False, quiet: bool = True, observers=()):
    """``cpsph.run(case)``, or its stored result when this case has been run under this code version.

    ``refresh=True`` (or ``$CPSPH_REFRESH=1``) runs again and overwrites the entry. The returned
    :class:`~cpsph.runner.result.Result` has ``from_cache`` set to True or False. ``observers`` see the
    loop of a run that is computed (a progress bar), none of a cached one.
    """
    from .solver import run

    path = entry(case, directory)
    refresh = refresh or env("CPSPH_REFRESH") not in ("", "0")
    if path.exists() and not refresh:
        return _load(case, path)
    result = run(case, quiet=quiet, observers=observers)
    path.parent.mkdir(parents=True, exist_ok=True)
    _save(result, path)
    result.from_cache = False
    return result
