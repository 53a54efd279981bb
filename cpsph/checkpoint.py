"""Long runs: checkpoints and restart, clean interruption (SIGINT/SIGTERM), progress, the memory guard.

A checkpoint is one file, ``DIR/checkpoint.npz`` (``DIR`` is the run's ``--out``): the whole field ``T``
(gathered on rank 0 under MPI), the step, the output segment and the step within it, ``dt`` and the
spectral radius, the outputs reached so far (fields, exact fields, errors), the hash of the case and the
code version, and how the run was started (case and overrides), so that ``cpsph run --restart DIR`` alone
continues. It is written to a temporary name, fsynced and renamed over the old one (and the directory
fsynced): a crash leaves the previous checkpoint or the new one, never half of one. It is read with
``allow_pickle=False``: nothing in it is ever executed.

Why rank 0 gathers instead of one file per rank: the integrators keep no state but ``T`` (``pc``, ``rkc``,
``cn``), and the field is N doubles, small beside the operator (about 150 neighbours x 5 doubles per
particle), so gathering at checkpoint times only costs little; in return a checkpoint restarts on any
number of ranks (each rank takes its rows, and its halo, from the full field) and is the same file
serial and parallel. The time stepping itself never gathers.

Interruption: the signal handler only sets a flag. After every step each rank reports
``signal * 4 + checkpoint_due`` and the ranks take the maximum (one ``allreduce`` of one number per step,
a few microseconds), so all of them stop, or checkpoint, after the same step. ``--checkpoint-seconds`` is
decided by rank 0's clock through the same reduction.

Nothing here imports meshio, h5py, mpi4py or tqdm at module level.
"""

from __future__ import annotations

import hashlib
import json
import math
import os
import signal
import sys
import time
from pathlib import Path

import numpy as np

from .case import CaseError

CHECKPOINT = "checkpoint.npz"
MARKER = "cpsph-run.json"  # in an output directory: which case's results it holds
FORMAT = 1

# memory model (bytes), calibrated on `cpsph bench` (README "Performance": peak RSS 4.6-4.8 kB per particle
# on the general path, about 180 B per particle on the stencil path at 301^3): the general path stores
# per pair of neighbours 3 gradient weights, 1 Laplacian weight and 1 column (5 x 8 bytes)
BYTES_PER_PAIR = 5 * 8
BYTES_PER_PARTICLE_STENCIL = 200
BASE_BYTES = 300 * 2**20  # the interpreter, numpy, scipy, numba and its compiled kernels


# ---------------------------------------------------------------------------------------------- files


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
    path = Path(path)
    return path.with_name(f".{path.name}.{os.getpid()}.tmp")


def write_text_atomic(path, text: str):
    tmp = tmp_name(path)
    tmp.write_text(text)
    commit(tmp, path)


# ----------------------------------------------------------------------------------------------- hashes


def case_hash(case) -> str:
    """SHA-256 (24 hex digits) of the case's description, without where it was read from."""
    from .case import dump_summary

    description = dump_summary(case)
    description.pop("source", None)
    text = json.dumps(description, sort_keys=True, default=str)
    return hashlib.sha256(text.encode()).hexdigest()[:24]


def code_version() -> str:
    from . import __version__

    return __version__


# ---------------------------------------------------------------------------------------- checkpoints


def save(directory, *, T, t, step, segment, k, dt, rho, result, meta_extra: dict):
    """Write ``directory/checkpoint.npz`` atomically (rank 0 only)."""
    directory = Path(directory)
    N = len(T)
    fields = np.asarray([np.asarray(f, dtype=float) for f in result.fields], dtype=float).reshape(-1, N)
    has_exact = np.array([e is not None for e in result.exact], dtype=bool)
    exact = np.asarray(
        [np.asarray(e, dtype=float) if e is not None else np.full(N, np.nan) for e in result.exact], dtype=float
    ).reshape(-1, N)
    meta = {
        "format": FORMAT,
        "t": t,
        "step": step,
        "segment": segment,
        "k": k,
        "dt": dt,
        "rho": rho,
        "N": N,
        "times": list(result.times),
        "errors": list(result.errors),
        "case_hash": case_hash(result.case),
        "version": code_version(),
        "case_name": result.case.name,
        **meta_extra,
    }
    path = directory / CHECKPOINT
    tmp = tmp_name(path)
    with open(tmp, "wb") as fh:
        np.savez(
            fh,
            T=np.asarray(T, dtype=float),
            fields=fields,
            exact=exact,
            has_exact=has_exact,
            meta=np.array(json.dumps(meta)),
        )
        fh.flush()
        os.fsync(fh.fileno())
    commit(tmp, path)
    return path


def load(directory) -> dict:
    """The checkpoint in ``directory`` as a dict (meta keys plus the arrays); CaseError when absent or broken."""
    path = Path(directory) / CHECKPOINT
    if not path.is_file():
        raise CaseError("--restart", f"no checkpoint in {str(directory)!r} (expected {path.name})")
    try:
        with np.load(path, allow_pickle=False) as z:
            meta = json.loads(str(z["meta"]))
            out = dict(meta)
            out["T"] = np.array(z["T"])
            out["fields"] = list(np.array(z["fields"]))
            has_exact = np.array(z["has_exact"])
            exact = np.array(z["exact"])
            out["exact"] = [exact[i] if has_exact[i] else None for i in range(len(has_exact))]
    except (OSError, ValueError, KeyError) as exc:
        raise CaseError("--restart", f"cannot read the checkpoint {str(path)!r}: {exc}") from None
    if out.get("format") != FORMAT:
        raise CaseError("--restart", f"checkpoint format {out.get('format')!r}, this code reads {FORMAT}")
    return out


def check_matches(state: dict, case, *, force: bool, directory):
    """A clear error when the checkpoint is of another case or code version, unless ``force``."""
    problems = []
    if state["case_hash"] != case_hash(case):
        problems.append(f"another case (checkpoint: {state['case_name']!r}, hash {state['case_hash']})")
    if state["version"] != code_version():
        problems.append(f"another code version (checkpoint: {state['version']}, this code: {code_version()})")
    if problems and not force:
        raise CaseError(
            "--restart",
            f"the checkpoint in {str(directory)!r} is of {' and of '.join(problems)}; "
            "give the same case and options, or --force to continue anyway",
        )


# ------------------------------------------------------------------------------------- output guard


def guard_output_dir(directory, case, *, force: bool, write: bool = True):
    """Refuse to write into a directory holding another case's results (unless ``force``); mark it ours.

    With ``write`` (rank 0) the directory is created, marked with the case's key, and an old checkpoint
    (of an earlier run, which a restart would otherwise pick up) removed.
    """
    from .cache import key

    directory = Path(directory)
    mine = {"case": case.name, "key": key(case), "case_hash": case_hash(case), "version": code_version()}
    if directory.exists() and not directory.is_dir():
        raise CaseError("--out", f"{str(directory)!r} exists and is not a directory")
    marker = directory / MARKER
    if directory.is_dir() and not force:
        theirs = None
        if marker.is_file():
            try:
                theirs = json.loads(marker.read_text())
            except (OSError, ValueError):
                theirs = {"case": "?", "key": "?"}
        results = [p.name for p in directory.iterdir() if p.suffix == ".xdmf" or p.name in ("summary.json", CHECKPOINT)]
        if (theirs is not None and theirs.get("key") != mine["key"]) or (theirs is None and results):
            what = (
                f"case {theirs.get('case')!r} (another case or other options)"
                if theirs
                else f"{', '.join(sorted(results))}"
            )
            raise CaseError(
                "--out", f"{str(directory)!r} holds the results of {what}; choose another directory or give --force"
            )
    if write:
        directory.mkdir(parents=True, exist_ok=True)
        write_text_atomic(marker, json.dumps(mine) + "\n")
        (directory / CHECKPOINT).unlink(missing_ok=True)


# --------------------------------------------------------------------------------------- memory guard


def available_memory() -> int | None:
    """Bytes available on this machine: ``$CPSPH_MEMORY_AVAILABLE`` (a test hook), MemAvailable, or sysconf."""
    forced = os.environ.get("CPSPH_MEMORY_AVAILABLE")
    if forced:
        try:
            return int(float(forced))
        except ValueError:
            pass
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


def estimate_particles(case) -> tuple[float, float]:
    """(particle count, spacing) of ``case`` from its geometry, without generating the particles."""
    d = case.domain
    if d.shape == "box":
        lengths = np.subtract(d.upper, d.lower)
        d0 = case.spacing if case.spacing is not None else float(lengths.max()) / (case.n - 1)
        return float(np.prod(np.round(lengths / d0) + 1)), d0
    R, (z0, z1) = d.radius, d.z
    d0 = case.spacing if case.spacing is not None else 2 * R / (case.n - 1)
    layers = max(2, round((z1 - z0) / d0) + 1)
    return (math.pi * (R / d0 + 0.5) ** 2 + 1) * layers, d0


def estimate_bytes(case, N: float) -> tuple[float, str]:
    """Bytes a run of ``N`` particles needs, and the storage path assumed."""
    from .kernels import SUPPORT

    stencil = case.path == "stencil" or (
        case.path == "auto" and case.domain.shape == "box" and case.jitter == 0 and case.sigma == 0
    )
    if stencil:
        return BASE_BYTES + N * BYTES_PER_PARTICLE_STENCIL, "stencil"
    neighbours = 4.0 / 3.0 * math.pi * (SUPPORT * case.h_factor) ** 3  # about 150 at h = 1.1 d0
    return BASE_BYTES + N * neighbours * BYTES_PER_PAIR, "general"


def guard_memory(case, ranks: int = 1):
    """Refuse (CaseError, one line) a run that needs more memory than this machine has available."""
    avail = available_memory()
    if avail is None:
        return
    N, _d0 = estimate_particles(case)
    need, path = estimate_bytes(case, N)
    local = int(os.environ.get("MPI_LOCALNRANKS", ranks)) if ranks > 1 else 1
    halo = 1.0 + (0.3 if ranks > 1 else 0.0)  # halo copies of the neighbours' particles
    on_this_machine = BASE_BYTES * local + (need - BASE_BYTES) * halo * local / ranks
    if on_this_machine <= avail:
        return
    scale = ((avail - BASE_BYTES * local) / max(on_this_machine - BASE_BYTES * local, 1.0)) ** (1 / 3)
    field = "particles.spacing" if case.spacing is not None else "particles.n"
    if case.spacing is not None:
        smaller = f"spacing >= {case.spacing / max(scale, 1e-12):.4g}"
    else:
        smaller = f"n <= {max(5, int((case.n - 1) * max(scale, 0.0)) + 1)}"
    machines = math.ceil(on_this_machine / avail)
    raise CaseError(
        field,
        f"{N:.3g} particles on the {path} path need about {on_this_machine / 2**30:.3g} GiB, "
        f"{avail / 2**30:.3g} GiB available; use {smaller}, or more MPI ranks spread over {machines}+ machines",
    )


# ------------------------------------------------------------------------------------------- control


class Control:
    """What the CLI hands the solver for a long run: checkpoints, signals, streamed outputs, progress.

    The solver calls :meth:`begin`, :meth:`poll` after every step, :meth:`checkpoint` when the ranks
    agree one is due, :meth:`output` at every output time and :meth:`finish`. Only rank 0 writes files.
    """

    def __init__(
        self,
        out_dir=None,
        *,
        every: int | None = None,
        seconds: float | None = None,
        resume: dict | None = None,
        progress: bool = False,
        quiet: bool = True,
        run_args: dict | None = None,
        rank: int = 0,
        ranks: int = 1,
        signals: bool = True,
    ):
        self.out_dir = Path(out_dir) if out_dir is not None else None
        self.every, self.seconds = every, seconds
        self.resume = resume
        self.progress_on = progress and rank == 0
        self.quiet = quiet or rank != 0
        self.run_args = run_args or {}
        self.rank, self.ranks = rank, ranks
        self.signal = 0
        self.writer = None
        self.bar = None
        self._last = time.monotonic()
        self._postfix_at = 0.0
        self._old_handlers = {}
        self.checkpoints = 0
        self.test_signal_at = int(os.environ.get("CPSPH_TEST_SIGNAL_AT_STEP", "0") or 0)
        self.test_signal_rank = int(os.environ.get("CPSPH_TEST_SIGNAL_RANK", "0") or 0)
        if signals:
            for sig in (signal.SIGINT, signal.SIGTERM):
                try:
                    self._old_handlers[sig] = signal.signal(sig, self._handler)
                except ValueError:  # not the main thread
                    pass

    def _handler(self, signum, _frame):
        self.signal = max(self.signal, int(signum))

    def restore_signals(self):
        for sig, old in self._old_handlers.items():
            signal.signal(sig, old)
        self._old_handlers = {}

    # -- called by the solver

    def log(self, message: str):
        if self.quiet:
            return
        if self.bar is not None:
            self.bar.write(f"cpsph: {message}", file=sys.stderr)
        else:
            print(f"cpsph: {message}", file=sys.stderr, flush=True)

    def begin(self, result, *, total_steps: int, step: int, t_end: float):
        self.t_end = t_end
        if self.out_dir is not None and self.rank == 0:
            from .io import SeriesWriter

            self.writer = SeriesWriter(self.out_dir, result.case.name, result.x)
            for k in range(len(result.times)):  # a restart rewrites the outputs it had reached (the same data)
                self.writer.append(result, k)
        if self.progress_on:
            from tqdm import tqdm

            self.bar = tqdm(
                total=total_steps,
                initial=step,
                unit="step",
                file=sys.stderr,
                dynamic_ncols=True,
                mininterval=0.5,
                desc=result.case.name,
            )
        self._last = time.monotonic()

    def poll(self, step: int, t: float) -> int:
        """This rank's ``signal * 4 + checkpoint_due`` after ``step`` (the ranks reduce it with max)."""
        if self.bar is not None:
            self.bar.update(1)
            now = time.monotonic()
            if now - self._postfix_at > 0.5:
                self.bar.set_postfix_str(f"t = {t:.4g} / {self.t_end:.4g}", refresh=False)
                self._postfix_at = now
        if self.test_signal_at and step == self.test_signal_at and self.rank == self.test_signal_rank:
            os.kill(os.getpid(), signal.SIGTERM)  # test hook: a real signal, delivered after this step
        due = 0
        if self.out_dir is not None:
            if self.every and step % self.every == 0:
                due = 1
            if self.seconds and self.rank == 0 and time.monotonic() - self._last >= self.seconds:
                due = 1
        return self.signal * 4 + due

    def checkpoint(self, T_full, *, t, step, segment, k, dt, rho, result):
        """Rank 0 writes the checkpoint (``T_full`` is None on the other ranks)."""
        self._last = time.monotonic()
        if self.out_dir is None or self.rank != 0:
            return
        extra = {
            "run_args": self.run_args,
            "every": self.every,
            "seconds": self.seconds,
            "ranks": self.ranks,
        }
        save(
            self.out_dir,
            T=T_full,
            t=t,
            step=step,
            segment=segment,
            k=k,
            dt=dt,
            rho=rho,
            result=result,
            meta_extra=extra,
        )
        self.checkpoints += 1

    def output(self, result, k: int):
        """Output ``k`` was reached: write it now (rank 0), before it is reported."""
        if self.writer is not None:
            self.writer.append(result, k)

    def finish(self):
        if self.bar is not None:
            if self.signal == 0:
                self.bar.update(max(0, self.bar.total - self.bar.n))
            self.bar.close()
            self.bar = None
        self.restore_signals()

    def resume_command(self) -> str:
        prefix = f"mpiexec -n {self.ranks} " if self.ranks > 1 else ""
        return f"{prefix}cpsph run --restart {self.out_dir}"
