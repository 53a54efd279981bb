"""Crash-safe files: write under a temporary name, fsync, rename over the target, fsync the directory.

A crash at any moment leaves the previous file or the new one, never half of one. Every file cpsph
writes into an output directory goes through here, with a name from :func:`safe_stem` where a part of it
comes from a case.
"""

from __future__ import annotations

import os
import re
from pathlib import Path

_UNSAFE = re.compile(r"[^A-Za-z0-9._-]")


def safe_stem(name: str) -> str:
    """``name`` as a file stem that stays inside its folder: only ``A-Z a-z 0-9 . _ -``, no leading dot.

    Case names are validated (:func:`cpsph.problem.case.from_dict`); this is the second line of defence,
    so that no file name is ever built from unchecked data.
    """
    stem = _UNSAFE.sub("_", str(name)).lstrip(".") or "case"
    return stem[:100]


def _fsync_dir(path: Path):
    try:
        fd = os.open(path, os.O_RDONLY)
    except OSError:
        return
    try:
        os.fsync(fd)
    except OSError:
        pass
    finally:
        os.close(fd)


def fsync_file(path):
    fd = os.open(path, os.O_RDONLY)
    try:
        os.fsync(fd)
    finally:
        os.close(fd)


def commit(tmp, path):
    """fsync ``tmp``, rename it over ``path`` (atomic on POSIX) and fsync the directory."""
    tmp, path = Path(tmp), Path(path)
    fsync_file(tmp)
    os.replace(tmp, path)
    _fsync_dir(path.parent)


def tmp_name(path) -> Path:
    """A temporary name beside ``path`` (hidden, per process)."""
    path = Path(path)
    return path.with_name(f".{path.name}.{os.getpid()}.tmp")


def write_text_atomic(path, text: str):
    tmp = tmp_name(path)
    tmp.write_text(text)
    commit(tmp, path)
