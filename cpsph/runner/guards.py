"""Refusals before any work: a run that cannot fit in memory, an output directory of another case.

Both raise :class:`cpsph.errors.CaseError` (one line on stderr, exit code 2 from the CLI).
"""

from __future__ import annotations

import json
import math
import os
from pathlib import Path

from ..errors import CaseError
from ..problem.case import fingerprint
from ..system import BASE_BYTES, memory_bytes
from ..version import __version__
from .files import write_text_atomic

MARKER = "cpsph-run.json"  # in an output directory: which case's results it holds
CHECKPOINT = "checkpoint.npz"


def available_memory() -> int | None:
    """Bytes available on this machine: MemAvailable of /proc/meminfo, else sysconf, else None."""
    try:
        with open("/proc/meminfo") as fh:
            for line in fh:
                if line.startswith("MemAvailable:"):
                    return int(line.split()[1]) * 1024
    except OSError:
        pass
    try:
        return os.sysconf("SC_AVPHYS_PAGES") * os.sysconf("SC_PAGE_SIZE")
    except (ValueError, OSError, AttributeError):
        return None


def ranks_on_this_machine(ranks: int) -> int:
    """How many of the job's ranks share this machine (the process manager's MPI_LOCALNRANKS, else all)."""
    if ranks <= 1:
        return 1
    value = os.environ.get("MPI_LOCALNRANKS", "")
    return int(value) if value.isdigit() and int(value) > 0 else ranks


def guard_memory(case, ranks: int = 1, *, available: int | None = None):
    """Refuse (CaseError, one line) a run that needs more memory than this machine has available.

    The estimate is :func:`cpsph.system.memory_bytes`, on the storage path the run will take (MPI runs take
    the general path). ``available`` (bytes) replaces the machine's reading.
    """
    avail = available_memory() if available is None else available
    if avail is None:
        return
    here = ranks_on_this_machine(ranks)
    N, need, choice = memory_bytes(case, ranks, here)
    if need <= avail:
        return
    base = BASE_BYTES * here
    scale = ((avail - base) / max(need - base, 1.0)) ** (1 / 3) if avail > base else 0.0
    field = "particles.spacing" if case.spacing is not None else "particles.n"
    if case.spacing is not None:
        smaller = f"spacing >= {case.spacing / max(scale, 1e-12):.4g}"
    else:
        smaller = f"n <= {max(5, int((case.n - 1) * scale) + 1)}"
    machines = math.ceil(need / avail)
    raise CaseError(
        field,
        f"{N:.3g} particles on the {choice.path} path ({choice.reason}) need about {need / 2**30:.3g} GiB "
        f"on this machine, {avail / 2**30:.3g} GiB available; use {smaller}, "
        f"or more MPI ranks spread over {machines}+ machines",
    )


def guard_output_dir(directory, case, *, force: bool, write: bool = True):
    """Refuse to write into a directory holding another case's results (unless ``force``); mark it ours.

    With ``write`` (rank 0) the directory is created, marked with the case's fingerprint, and an old
    checkpoint (of an earlier run, which a restart would otherwise pick up) removed.
    """
    directory = Path(directory)
    mine = {"case": case.name, "case_hash": fingerprint(case), "version": __version__}
    if directory.exists() and not directory.is_dir():
        raise CaseError("--out", f"{str(directory)!r} exists and is not a directory")
    marker = directory / MARKER
    if directory.is_dir() and not force:
        theirs = None
        if marker.is_file():
            try:
                theirs = json.loads(marker.read_text())
            except (OSError, ValueError):
                theirs = {"case": "?"}
        results = [p.name for p in directory.iterdir() if p.suffix == ".xdmf" or p.name in ("summary.json", CHECKPOINT)]
        same = theirs is not None and (theirs.get("case_hash"), theirs.get("version")) == (
            mine["case_hash"],
            mine["version"],
        )
        if (theirs is not None and not same) or (theirs is None and results):
            what = ", ".join(sorted(results))
            if theirs:
                what = f"case {theirs.get('case')!r} (another case or other options)"
            raise CaseError(
                "--out", f"{str(directory)!r} holds the results of {what}; choose another directory or give --force"
            )
    if write:
        directory.mkdir(parents=True, exist_ok=True)
        write_text_atomic(marker, json.dumps(mine) + "\n")
        (directory / CHECKPOINT).unlink(missing_ok=True)
