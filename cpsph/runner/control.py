"""Long-run control as observers of the solver loop: progress, outputs written as reached, checkpoints, signals.

The loop (:func:`cpsph.runner.solver.run`) knows none of them by name. It calls, on every observer,
:meth:`Observer.begin` once, :meth:`Observer.after_step` after every step (each returns a request:
``signal * 4 + checkpoint_due``; the loop takes the maximum over the observers and over the ranks, one
``allreduce`` of one number per step, so all ranks stop, or checkpoint, after the same step),
:meth:`Observer.checkpoint` with the gathered field when a request came, :meth:`Observer.output` at
every output time and :meth:`Observer.finish` at the end. Only rank 0 writes files.

Interruption: the signal handler of :class:`Signals` only sets a flag; ``--checkpoint-seconds`` is decided
by rank 0's clock through the same reduction.
"""

from __future__ import annotations

import logging
import signal
import sys
import time
from dataclasses import dataclass, field

from . import checkpoint as _checkpoint

log = logging.getLogger("cpsph")


@dataclass
class LoopState:
    """What the observers may read of the running loop."""

    result: object  # the Result being filled
    total_steps: int
    step: int = 0
    t: float = 0.0
    segment: int = 0  # the output segment and the step within it (a restart continues from there)
    k: int = 0
    dt: float = 0.0
    rho: float | None = None
    rank: int = 0
    ranks: int = 1
    step_seconds: list = field(default_factory=list)  # each step's advance alone, this run's steps


class Observer:
    """No-op hooks; subclasses override what they need."""

    def begin(self, state: LoopState):
        pass

    def after_step(self, state: LoopState) -> int:
        return 0

    def checkpoint(self, state: LoopState, T_full):
        pass

    def output(self, state: LoopState, k: int):
        pass

    def finish(self, state: LoopState):
        pass


class Progress(Observer):
    """A tqdm bar on stderr (rank 0); log lines are written through it while it is shown."""

    def __init__(self):
        self.bar = None
        self._postfix_at = 0.0

    def begin(self, state):
        if state.rank != 0:
            return
        from tqdm import tqdm

        self.bar = tqdm(
            total=state.total_steps,
            initial=state.step,
            unit="step",
            file=sys.stderr,
            dynamic_ncols=True,
            mininterval=0.5,
            desc=state.result.case.name,
        )
        _TqdmHandler.bar = self.bar

    def after_step(self, state):
        if self.bar is not None:
            self.bar.update(1)
            now = time.monotonic()
            if now - self._postfix_at > 0.5:
                self.bar.set_postfix_str(f"t = {state.t:.4g} / {state.result.case.t_end:.4g}", refresh=False)
                self._postfix_at = now
        return 0

    def finish(self, state):
        if self.bar is not None:
            if state.result.status == "ok":
                self.bar.update(max(0, self.bar.total - self.bar.n))
            self.bar.close()
            self.bar = _TqdmHandler.bar = None


class SeriesOutput(Observer):
    """Each output time written to ``out_dir`` as it is reached, before it is reported (:mod:`.io`)."""

    def __init__(self, out_dir):
        self.out_dir = out_dir
        self.writer = None

    def begin(self, state):
        if state.rank != 0:
            return
        from .io import SeriesWriter

        result = state.result
        self.writer = SeriesWriter(self.out_dir, result.case.name, result.x)
        for k in range(len(result.times)):  # a restart rewrites the outputs it had reached (the same data)
            self.writer.append(result, k)

    def output(self, state, k):
        if self.writer is not None:
            self.writer.append(state.result, k)


class Checkpoints(Observer):
    """``out_dir/checkpoint.npz`` every ``every`` steps and/or every ``seconds`` (rank 0's clock), and
    whenever another observer asks (an interruption)."""

    def __init__(self, out_dir, *, every: int | None = None, seconds: float | None = None, run_args=None):
        self.out_dir = out_dir
        self.every, self.seconds = every, seconds
        self.run_args = run_args or {}
        self.written = 0
        self._last = time.monotonic()

    def begin(self, state):
        self._last = time.monotonic()

    def after_step(self, state):
        if self.every and state.step % self.every == 0:
            return 1
        if self.seconds and state.rank == 0 and time.monotonic() - self._last >= self.seconds:
            return 1
        return 0

    def checkpoint(self, state, T_full):
        self._last = time.monotonic()
        if state.rank != 0:
            return
        extra = {"run_args": self.run_args, "every": self.every, "seconds": self.seconds, "ranks": state.ranks}
        _checkpoint.save(
            self.out_dir,
            T=T_full,
            t=state.t,
            step=state.step,
            segment=state.segment,
            k=state.k,
            dt=state.dt,
            rho=state.rho,
            result=state.result,
            meta_extra=extra,
        )
        self.written += 1


class Signals(Observer):
    """SIGINT and SIGTERM end the run cleanly after the current step: the handler only sets a flag."""

    def __init__(self):
        self.signal = 0
        self._old = {}

    def _handler(self, signum, _frame):
        self.signal = max(self.signal, int(signum))

    def begin(self, state):
        for sig in (signal.SIGINT, signal.SIGTERM):
            try:
                self._old[sig] = signal.signal(sig, self._handler)
            except ValueError:  # not the main thread
                pass

    def after_step(self, state):
        return self.signal * 4

    def finish(self, state):
        for sig, old in self._old.items():
            signal.signal(sig, old)
        self._old = {}


class _TqdmHandler(logging.StreamHandler):
    """A stderr handler that writes through the progress bar while one is shown (the bar stays whole)."""

    bar = None

    def emit(self, record):
        if _TqdmHandler.bar is not None:
            try:
                _TqdmHandler.bar.write(self.format(record), file=sys.stderr)
            except Exception:  # noqa: BLE001 (logging never raises)
                self.handleError(record)
        else:
            super().emit(record)


def configure_logging(*, quiet: bool = False, rank: int = 0, ranks: int = 1):
    """Messages of the ``cpsph`` logger to stderr, one line each: ``cpsph: ...`` (rank-stamped
    ``cpsph[rank r]: ...`` on the other ranks of an MPI job, which only report warnings and errors).
    ``quiet`` keeps warnings and errors only."""
    logger = logging.getLogger("cpsph")
    for h in list(logger.handlers):
        if isinstance(h, _TqdmHandler):
            logger.removeHandler(h)
    handler = _TqdmHandler(sys.stderr)
    prefix = "cpsph" if rank == 0 else f"cpsph[rank {rank}]"
    handler.setFormatter(logging.Formatter(f"{prefix}: %(message)s"))
    logger.addHandler(handler)
    logger.setLevel(logging.WARNING if quiet or rank != 0 else logging.INFO)
    logger.propagate = False
    return logger
