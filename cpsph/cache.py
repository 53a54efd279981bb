"""An on-disk cache of runs, so that a notebook computes each (case, n, method) once.

The key is a SHA-256 of the case's own description (:func:`cpsph.case.dump_summary`, which holds the
method, n, dt, outputs and every expression) and ``cpsph.__version__``: any change of the case or of
the code version computes again. The description's ``source`` (where the case was read from) is left
out, so the same case read from its built-in name or from a copy of its file shares an entry. The
numba kernels keep their own cache; bumping the version after a change of the numerics is what
invalidates this one (``rm -r`` of the folder does too).

One entry is ``<dir>/<key>.npz``: the positions, the output times, fields and exact fields, and the
summary as JSON. Only serial runs are cached (under MPI only rank 0 holds the fields).
"""

from __future__ import annotations

import hashlib
import json
import os
from pathlib import Path

import numpy as np

DEFAULT_DIR = Path.home() / ".cache" / "cpsph"  # $CPSPH_CACHE overrides it


def cache_dir() -> Path:
    """The cache folder: ``$CPSPH_CACHE`` when set (read at each call), else ``~/.cache/cpsph``."""
    return Path(os.environ.get("CPSPH_CACHE", DEFAULT_DIR))


def key(case) -> str:
    """The hex key of ``case`` under this code version."""
    from . import __version__
    from .case import dump_summary

    description = dump_summary(case)
    description.pop("source", None)
    text = json.dumps({"case": description, "version": __version__}, sort_keys=True, default=str)
    return hashlib.sha256(text.encode()).hexdigest()[:24]


def _save(result, path: Path):
    times = np.asarray(result.times, dtype=float)
    N = len(result.x)
    fields = np.asarray(result.fields, dtype=float).reshape(len(times), N)
    has_exact = np.array([e is not None for e in result.exact], dtype=bool)
    exact = np.array([e if e is not None else np.full(len(result.x), np.nan) for e in result.exact], dtype=float)
    meta = {"summary": result.summary(), "d0": result.d0, "n": result.n, "neighbours_mean": result.neighbours_mean}
    tmp = path.with_suffix(".tmp.npz")
    np.savez_compressed(
        tmp,
        x=result.x,
        times=times,
        fields=fields,
        exact=exact.reshape(len(times), N),
        has_exact=has_exact,
        meta=np.array(json.dumps(meta)),
    )
    os.replace(tmp, path)  # atomic: a half-written entry is never read


def _load(case, path: Path):
    from .solver import Result

    with np.load(path) as z:
        meta = json.loads(str(z["meta"]))
        s = meta["summary"]
        result = Result(
            case,
            z["x"],
            meta["d0"],
            meta["n"],
            meta["neighbours_mean"],
            s["dt"],
            times=[float(t) for t in z["times"]],
            fields=list(z["fields"]),
            exact=[e if has else None for e, has in zip(z["exact"], z["has_exact"])],
            errors=s["outputs"],
            steps=s["steps"],
            setup_s=s["setup_s"],
            wall_s=s["wall_s"],
            status=s["status"],
            unstable_at=s["unstable_at"],
            spectral_radius=s["spectral_radius"],
            first_step_s=s["first_step_s"],
            reference_s=s.get("reference_s", 0.0),
            ranks=s["ranks"],
        )
    result.from_cache = True
    return result


def cached_run(case, *, directory=None, refresh: bool = False, quiet: bool = True):
    """``cpsph.run(case)``, or its stored result when this case has been run under this code version.

    ``refresh=True`` (or ``$CPSPH_REFRESH=1``) runs again and overwrites the entry. The returned
    :class:`~cpsph.solver.Result` has ``from_cache`` set to True or False.
    """
    from .solver import run

    folder = Path(directory) if directory is not None else cache_dir()
    path = folder / f"{case.name}-{key(case)}.npz"
    refresh = refresh or os.environ.get("CPSPH_REFRESH", "") not in ("", "0")
    if path.exists() and not refresh:
        return _load(case, path)
    result = run(case, quiet=quiet)
    folder.mkdir(parents=True, exist_ok=True)
    _save(result, path)
    result.from_cache = False
    return result
