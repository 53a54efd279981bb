"""An on-disk cache of runs, so that a notebook computes each (case, n, method) once.

An entry is keyed on the case's fingerprint (:func:`cpsph.problem.case.fingerprint`: the method, n, dt,
outputs and every expression, not where the case was read from) and the code version: any change of the
case or of the code version computes again (``rm -r`` of the folder does too). The numba kernels keep
their own cache.

One entry is ``<dir>/<case>-<fingerprint>-<version>.npz`` in the run result's encoding
(:mod:`cpsph.runner.result`). Only serial runs are cached (under MPI only rank 0 holds the fields).
Beside an entry may lie its timing sidecar ``<entry>.compile.json`` (the seconds numba spent compiling
during the run, which the entry's own timings include: :mod:`cpsph.runner.session` writes it), and
:func:`summaries` reads the entries of a case without their fields (a chart of earlier runs). Results that
are not runs (a finite-element yardstick's JSON) are kept beside the entries by :func:`cached_json`.
"""

from __future__ import annotations

import json
import logging
import os
import zipfile
from pathlib import Path

import numpy as np

from ..config import env
from ..errors import CaseError
from ..problem.case import fingerprint
from ..version import __version__
from .files import safe_stem
from .result import decode, encode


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
    check_cache(directory)
    refresh = refresh or env("CPSPH_REFRESH") not in ("", "0")
    if path.is_file() and not refresh:
        try:
            return _load(case, path)
        except (OSError, ValueError, KeyError, EOFError, zipfile.BadZipFile) as exc:  # a broken entry: run again
            logging.getLogger("cpsph").warning(f"run cache: {path.name} is unreadable ({exc}); running again")
    result = run(case, quiet=quiet, observers=observers)
    try:
        _save(result, path)
    except OSError as exc:  # a full disk: the run stands, uncached
        logging.getLogger("cpsph").warning(f"run cache: could not write {path}: {exc.strerror or exc}")
    result.from_cache = False
    return result


def check_cache(directory=None):
    """Refuse (CaseError) a cache folder (``directory``, else ``$CPSPH_CACHE``) that cannot be created or
    written, before the runs that would fill it."""
    if directory is not None:
        check_folder(Path(directory), "cache directory")
    else:
        check_folder(cache_dir(), "CPSPH_CACHE")


def check_folder(folder: Path, name: str):
    """Create the cache folder, or refuse (CaseError naming ``name``) one that cannot be: a path through a
    file, no permission. Before any run, so that no work is lost to a cache that cannot hold it."""
    try:
        folder.mkdir(parents=True, exist_ok=True)
        if not os.access(folder, os.W_OK | os.X_OK):
            raise PermissionError(13, "permission denied")
    except OSError as exc:
        why = "it is a file, or a path through one" if isinstance(exc, (FileExistsError, NotADirectoryError)) else (
            exc.strerror or type(exc).__name__)  # fmt: skip
        raise CaseError(name, f"cannot use {str(folder)!r} as the run cache's folder: {why}") from None


def timing_path(entry_path: Path) -> Path:
    """The sidecar of the cache entry ``entry_path`` that holds its run's compiling seconds."""
    return Path(entry_path).with_suffix(".compile.json")


def stored_compile(entry_path: Path) -> float | None:
    """The compiling seconds stored beside ``entry_path``; None where none (or an unreadable one) is."""
    try:
        return float(json.loads(timing_path(entry_path).read_text())["compile_s"])
    except (OSError, ValueError, KeyError, TypeError):
        return None


def store_compile(entry_path: Path, compile_s: float) -> bool:
    """Keep ``compile_s`` beside ``entry_path`` (rounded to 0.1 ms); False where the folder is read-only."""
    try:
        timing_path(entry_path).write_text(json.dumps({"compile_s": round(compile_s, 4)}) + "\n")
    except OSError:
        return False
    return True


def summary(path: Path) -> dict:
    """The JSON summary of the entry at ``path`` (:meth:`~cpsph.runner.result.Result.summary`), without its
    fields; OSError, ValueError or KeyError for an unreadable one."""
    with np.load(path, allow_pickle=False) as z:
        return json.loads(str(z["result"]))["summary"]


def summaries(case_name: str, directory=None) -> list[tuple[Path, dict]]:
    """``(path, summary)`` of every readable entry of the case named ``case_name`` in the cache folder, by
    file name (entries of any code version; a file whose summary names another case is left out)."""
    folder = Path(directory) if directory is not None else cache_dir()
    out = []
    for path in sorted(folder.glob(f"{safe_stem(case_name)}-*.npz")) if folder.is_dir() else []:
        try:
            s = summary(path)
        except (OSError, ValueError, KeyError, EOFError, zipfile.BadZipFile):
            continue
        if s.get("case") == case_name:
            out.append((path, s))
    return out


def cached_json(name: str, compute, *, directory=None) -> dict:
    """``compute()`` (a dict that JSON holds), or the one stored as ``<dir>/<name>.json``: a result that is not
    a run (a finite-element yardstick) kept beside the run cache. ``name`` must key everything the result
    depends on (the case's :func:`key` among it). The returned dict has ``from_cache`` set to True or False
    (not stored); ``$CPSPH_REFRESH=1`` computes again."""
    folder = Path(directory) if directory is not None else cache_dir()
    path = folder / f"{safe_stem(name)}.json"
    if path.is_file() and env("CPSPH_REFRESH") in ("", "0"):
        try:
            out = json.loads(path.read_text())
            out["from_cache"] = True
            return out
        except (OSError, ValueError) as exc:  # a broken file: compute again
            logging.getLogger("cpsph").warning(f"run cache: {path.name} is unreadable ({exc}); computing again")
    out = compute()
    try:
        folder.mkdir(parents=True, exist_ok=True)
        tmp = path.with_suffix(".tmp.json")
        tmp.write_text(json.dumps(out))
        os.replace(tmp, path)
    except OSError as exc:
        logging.getLogger("cpsph").warning(f"run cache: could not write {path}: {exc.strerror or exc}")
    out["from_cache"] = False
    return out
