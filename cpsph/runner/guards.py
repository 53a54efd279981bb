"""Refusals before any work: a run that cannot fit in memory, one of more steps than anyone would wait for,
an output directory of another case or one that cannot be written.

All raise :class:`cpsph.errors.CaseError` (one line on stderr, exit code 2 from the CLI).
"""

from __future__ import annotations

import json
import math
import os
from pathlib import Path

from ..config import env
from ..errors import CaseError
from ..problem.case import MAX_STEPS, fingerprint
from ..system import BASE_BYTES, memory_bytes
from ..version import __version__
from .files import write_text_atomic
from .plan import Plan, plan

MARKER = "cpsph-run.json"  # in an output directory: which case's results it holds
CHECKPOINT = "checkpoint.npz"


STEP_LIMIT = 10**8  # default of CPSPH_MAX_STEPS: more steps than a person would wait for
UNLIMITED = 2**60  # a cgroup or rlimit value this large is no limit ("max", RLIM_INFINITY, the page-rounded 2^63)


def max_steps() -> float:
    """The most steps a run may take: ``$CPSPH_MAX_STEPS`` (default :data:`STEP_LIMIT`), at most
    :data:`cpsph.problem.case.MAX_STEPS` (the step counter's range). CaseError naming the variable when
    it is not a number >= 1."""
    text = env("CPSPH_MAX_STEPS")
    try:
        value = float(text)
    except ValueError:
        value = math.nan
    if not 1 <= value <= MAX_STEPS:  # also NaN
        raise CaseError("CPSPH_MAX_STEPS", f"must be a number of steps from 1 to {MAX_STEPS:.0e}, got {text!r}")
    return value


def guard_steps(t_end: float, dt: float, rho: float | None = None):
    """Refuse (CaseError on ``run.dt``) a time step that is not a positive number or that needs more than
    :func:`max_steps` steps to reach ``t_end`` (a tiny part or a hot radiating face gives dt of 1e-20)."""
    limit = max_steps()
    steps = t_end / dt if math.isfinite(dt) and dt > 0 else math.inf
    if steps <= limit:
        return
    radius = f" (spectral radius {rho:.3g})" if rho is not None else ""
    raise CaseError(
        "run.dt",
        f"the time step {dt:.3g}{radius} needs t_end / dt = {steps:.3g} steps, more than the limit {limit:.3g}; "
        "check the part's size and the material's scale (k / (rho c)), give a larger dt or a shorter t_end, "
        "or raise the limit with CPSPH_MAX_STEPS",
    )


def _meminfo_available() -> int | None:
    """MemAvailable of /proc/meminfo, else sysconf's available pages, else None."""
    try:
        with open("/proc/meminfo") as fh:
            for line in fh:
                if line.startswith("MemAvailable:"):
                    return int(line.split()[1]) * 1024
    except (OSError, ValueError, IndexError):
        pass
    try:
        return os.sysconf("SC_AVPHYS_PAGES") * os.sysconf("SC_PAGE_SIZE")
    except (ValueError, OSError, AttributeError):
        return None


def _read_int(path) -> int | None:
    try:
        text = Path(path).read_text().split()[0]
    except (OSError, IndexError):
        return None
    return int(text) if text.isdigit() else None  # "max": no limit


def cgroup_available() -> int | None:
    """Bytes the cgroup still lets this process's group use: its limit less its usage (cgroup v2
    ``memory.max`` - ``memory.current``, else v1 ``memory.limit_in_bytes`` - ``memory.usage_in_bytes``);
    None where there is no limit."""
    for limit, usage in (
        ("/sys/fs/cgroup/memory.max", "/sys/fs/cgroup/memory.current"),
        ("/sys/fs/cgroup/memory/memory.limit_in_bytes", "/sys/fs/cgroup/memory/memory.usage_in_bytes"),
    ):
        top = _read_int(limit)
        if top is not None and top < UNLIMITED:
            return max(top - (_read_int(usage) or 0), 0)
    return None


def address_space_available() -> int | None:
    """Bytes of address space this process may still map: the soft ``RLIMIT_AS`` (``ulimit -v``) less its
    virtual size now (VmSize of /proc/self/status); None without a limit."""
    try:
        import resource

        soft, _ = resource.getrlimit(resource.RLIMIT_AS)
    except (ImportError, ValueError, OSError):
        return None
    if soft == resource.RLIM_INFINITY or soft < 0 or soft >= UNLIMITED:
        return None
    used = 0
    try:
        with open("/proc/self/status") as fh:
            for line in fh:
                if line.startswith("VmSize:"):
                    used = int(line.split()[1]) * 1024
                    break
    except (OSError, ValueError, IndexError):
        pass
    return max(soft - used, 0)


def available_memory(ranks_here: int = 1) -> int | None:
    """Bytes this run may use on this machine: the least of MemAvailable, the cgroup's limit less its usage,
    and ``ranks_here`` times this process's address space left under ``RLIMIT_AS`` (each rank has its own);
    None when none of them can be read."""
    found = [_meminfo_available(), cgroup_available()]
    space = address_space_available()
    found.append(space * ranks_here if space is not None else None)
    found = [v for v in found if v is not None]
    return min(found) if found else None


def ranks_on_this_machine(ranks: int) -> int:
    """How many of the job's ranks share this machine (the process manager's MPI_LOCALNRANKS, else all)."""
    if ranks <= 1:
        return 1
    value = os.environ.get("MPI_LOCALNRANKS", "")
    return int(value) if value.isdigit() and int(value) > 0 else ranks


def guard_memory(case, ranks: int = 1, *, available: int | None = None):
    """Refuse (CaseError, one line) a run that needs more memory than this machine has available.

    The estimate is :func:`cpsph.system.memory_bytes`, on the storage path the run will take (MPI runs take
    the general path). The memory available is :func:`available_memory` (MemAvailable, the cgroup's limit,
    ``ulimit -v``), the one place the machine is read; ``available`` (bytes) replaces that reading.
    """
    here = ranks_on_this_machine(ranks)
    avail = available_memory(here) if available is None else available
    if avail is None:
        return
    N, need, choice = memory_bytes(case, ranks, here)
    _refuse_beyond(case, N, need, choice, avail, here)


def checked_plan(case, ranks: int = 1, *, memory: bool = True) -> Plan:
    """The plan of ``case`` on ``ranks`` ranks (:func:`cpsph.runner.plan.plan`, with this machine's share
    of the ranks) after its refusals and, with ``memory``, the memory guard on its estimate: every verdict
    that needs no particle, in one call.

    A run makes it once: :func:`cpsph.runner.setup.prepare` does, unless its caller made it first and
    passes it on (``cpsph run``, which must refuse before it creates the output directory).
    """
    here = ranks_on_this_machine(ranks)
    planned = plan(case, ranks, here)
    avail = available_memory(here) if memory else None
    if avail is not None:
        _refuse_beyond(case, planned.particles, planned.bytes_here, planned.path, avail, here)
    return planned


def _refuse_beyond(case, N: float, need: float, choice, avail: float, here: int):
    """CaseError on the count field when ``need`` bytes exceed ``avail``, with the count that fits: the
    estimate less the fixed ``BASE_BYTES`` per rank scales as the particle count, so as ``(n - 1)^3``."""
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
    if not str(directory).strip():
        raise CaseError("--out", "is empty; give the directory to write into (it is created if needed)")
    try:
        _check_output_dir(Path(directory), case, force=force, write=write)
    except OSError as exc:  # a parent that is a file, no permission, a read-only file system, a full disk
        why = exc.strerror or type(exc).__name__
        raise CaseError("--out", f"cannot use {str(directory)!r} as the output directory: {why}") from None


def _check_output_dir(directory: Path, case, *, force: bool, write: bool):
    mine = {"case": case.name, "case_hash": fingerprint(case), "version": __version__}
    if directory.exists() and not directory.is_dir():
        raise CaseError("--out", f"{str(directory)!r} exists and is not a directory")
    # on every rank (only rank 0 writes): the nearest existing ancestor must be a directory we may write into
    above = directory.absolute()
    while not above.exists() and above != above.parent:
        above = above.parent
    if not above.is_dir():
        raise CaseError("--out", f"cannot create {str(directory)!r}: {str(above)!r} is not a directory")
    if not os.access(above, os.W_OK | os.X_OK) or (directory.is_dir() and not os.access(directory, os.R_OK)):
        raise CaseError("--out", f"cannot use {str(directory)!r} as the output directory: permission denied")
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
