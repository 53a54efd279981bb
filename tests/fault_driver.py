"""Faults injected from the tests, never from the package: ``fault_driver.py [--signal-at STEP [--signal-rank R]]
[--fail-rank R] -- <cpsph arguments>`` runs the ``cpsph`` command with them.

- ``--signal-at STEP``: a real SIGTERM to this process after step STEP (on rank R only, default 0), through an
  observer placed before the run's own, so the run's signal handler sees it after that step;
- ``--fail-rank R``: rank R raises during the decomposition (the failing-rank test).
"""

import os
import signal
import sys

from cpsph.runner import parallel
from cpsph.runner.control import Observer
from cpsph.tools.cli import main


class SignalAt(Observer):
    def __init__(self, step, rank):
        self.at, self.rank = step, rank

    def after_step(self, state):
        if state.step == self.at and state.rank == self.rank:
            os.kill(os.getpid(), signal.SIGTERM)
        return 0


def fail_on(rank):
    original = parallel.MPIContext.decompose

    def decompose(self, particles, radius):
        if self.rank == rank:
            raise RuntimeError(f"injected failure on rank {rank}")
        return original(self, particles, radius)

    parallel.MPIContext.decompose = decompose


if __name__ == "__main__":
    argv = sys.argv[1:]
    split = argv.index("--")
    opts, args = argv[:split], argv[split + 1 :]
    values = dict(zip(opts[::2], opts[1::2]))
    observers = []
    if "--signal-at" in values:
        observers.append(SignalAt(int(values["--signal-at"]), int(values.get("--signal-rank", 0))))
    if "--fail-rank" in values:
        fail_on(int(values["--fail-rank"]))
    sys.exit(main(args, observers=observers))
