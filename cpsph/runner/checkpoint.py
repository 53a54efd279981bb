"""Checkpoints: one file per run directory from which ``cpsph run --restart DIR`` continues bit for bit.

``DIR/checkpoint.npz`` holds the whole field ``T`` (gathered on rank 0 under MPI), the step, the output
segment and the step within it, ``dt`` and the spectral radius, the outputs reached so far (in the run
result's encoding, :mod:`.result`), the case's fingerprint and the code version, and how the run was
started (case and overrides). It is written crash-safely (:mod:`.files`) and read with
``allow_pickle=False``: nothing in it is ever executed.

Why rank 0 gathers instead of one file per rank: the integrators keep no state but ``T``, and the field
is N doubles, small beside the operator (about 150 neighbours x 5 doubles per particle), so gathering at
checkpoint times costs little; in return a checkpoint restarts on any number of ranks (each rank takes
its rows, and its halo, from the full field) and is the same file serial and parallel.
"""

from __future__ import annotations

import json
import os
from pathlib import Path

import numpy as np

from ..errors import CaseError
from ..problem.case import fingerprint
from ..version import __version__
from .files import commit, tmp_name
from .result import decode, encode

CHECKPOINT = "checkpoint.npz"
FORMAT = 2  # 2: the outputs in the run result's encoding


def save(directory, *, T, t, step, segment, k, dt, rho, result, meta_extra: dict):
    """Write ``directory/checkpoint.npz`` atomically (rank 0 only)."""
    N = len(T)
    state = {
        "format": FORMAT,
        "t": t,
        "step": step,
        "segment": segment,
        "k": k,
        "dt": dt,
        "rho": rho,
        "N": N,
        "case_hash": fingerprint(result.case),
        "version": __version__,
        "case_name": result.case.name,
        **meta_extra,
    }
    path = Path(directory) / CHECKPOINT
    tmp = tmp_name(path)
    with open(tmp, "wb") as fh:
        np.savez(fh, T=np.asarray(T, dtype=float), state=np.array(json.dumps(state)), **encode(result, N))
        fh.flush()
        os.fsync(fh.fileno())
    commit(tmp, path)
    return path


def load(directory) -> dict:
    """The checkpoint in ``directory``: its state (a dict), ``T``, the output ``times`` reached and ``outputs``
    (a function ``case -> Result`` of those outputs). CaseError when absent, broken or of another format."""
    path = Path(directory) / CHECKPOINT
    if not path.is_file():
        raise CaseError("--restart", f"no checkpoint in {str(directory)!r} (expected {path.name})")
    try:
        with np.load(path, allow_pickle=False) as z:
            out = dict(json.loads(str(z["state"])))
            if out.get("format") != FORMAT:
                raise CaseError("--restart", f"checkpoint format {out.get('format')!r}, this code reads {FORMAT}")
            out["T"] = np.array(z["T"])
            arrays = {name: np.array(z[name]) for name in ("x", "fields", "exact", "has_exact", "result")}
    except (OSError, ValueError, KeyError) as exc:
        raise CaseError("--restart", f"cannot read the checkpoint {str(path)!r}: {exc}") from None
    out["times"] = json.loads(str(arrays["result"]))["times"]  # the output times reached
    out["outputs"] = lambda case: decode(case, arrays)
    return out


def check_matches(state: dict, case, *, force: bool, directory):
    """A clear error when the checkpoint is of another case or code version, unless ``force``."""
    problems = []
    if state["case_hash"] != fingerprint(case):
        problems.append(f"another case (checkpoint: {state['case_name']!r}, hash {state['case_hash']})")
    if state["version"] != __version__:
        problems.append(f"another code version (checkpoint: {state['version']}, this code: {__version__})")
    if problems and not force:
        raise CaseError(
            "--restart",
            f"the checkpoint in {str(directory)!r} is of {' and of '.join(problems)}; "
            "give the same case and options, or --force to continue anyway",
        )
