"""``cpsph scaling``: set-up and seconds per step on 1..N MPI ranks, beside the paper's Tables 2-3.

A benchmark, not a test: it runs ``mpiexec -n R cpsph run CASE --n N`` for every (n, R) as a subprocess,
with ``--threads`` numba threads per rank (default 1, so that ranks, not threads, are measured), and
reads the JSON summary. Seconds per step are the median of the steps after the first (which loads the compiled
kernels), each step's advance alone, the slowest rank's: one slow step on a shared machine does not move it;
the set-up column is neighbours + weights + that first step, the paper's "num = 1" column.
"""

from __future__ import annotations

import json
import logging
import os
import shutil
import subprocess
import sys
from pathlib import Path

from .. import paper
from ..errors import CaseError
from .args import integers, positive_int

# docs/method.md section 6: seconds per step on 1 / 2 / 12 / 24 / 36 / 60 CPUs, and the first step at 81^3
PAPER_CPUS = paper.CPUS
PAPER_S_PER_STEP = paper.S_PER_STEP
PAPER_FIRST_STEP = paper.FIRST_STEP


def add_arguments(parser):
    parser.add_argument("--n", default="41,61,81", help="comma-separated lattice sizes")
    parser.add_argument("--ranks", default="1,2,4", help="comma-separated MPI rank counts")
    parser.add_argument(
        "--steps", type=positive_int, default=40, help="steps per run (the first is excluded from s/step)"
    )
    parser.add_argument("--case", default="dirichlet-constant", help="built-in case or TOML path")
    parser.add_argument("--threads", type=positive_int, default=1, help="numba threads per rank")
    parser.add_argument(
        "--bind", choices=("core", "none"), default="core",
        help="bind each rank to a core (mpiexec -bind-to; default core: unbound ranks migrate and share cores)",
    )  # fmt: skip
    parser.add_argument(
        "--oversubscribe", action="store_true", help="allow more ranks x threads than this machine has cores"
    )
    parser.add_argument("--json", action="store_true", help="one JSON object per line per (n, ranks)")


def mpiexec_path():
    return shutil.which("mpiexec", path=str(Path(sys.executable).parent)) or shutil.which("mpiexec")


def measure(case: str, n: int, ranks: int, steps: int, threads: int, bind: str = "core") -> dict:
    """One run of ``steps`` steps of dt = 1e-4 on ``ranks`` ranks; its summary plus the derived timings."""
    mpiexec = mpiexec_path()
    if mpiexec is None:
        raise RuntimeError("no mpiexec: install mpi4py and mpich (make test does) or load your site MPI")
    t_end = steps * 1e-4
    cmd = [
        mpiexec,
        "-bind-to",
        bind,
        "-n",
        str(ranks),
        sys.executable,
        "-m",
        "cpsph",
        "run",
        case,
        "--n",
        str(n),
        "--dt",
        "1e-4",
        "--t-end",
        repr(t_end),
        "--outputs",
        repr(t_end),
        "--json",
        "--quiet",
        "--path",
        "general",
    ]
    env = {**os.environ, "CPSPH_THREADS": str(threads)}
    proc = subprocess.run(cmd, capture_output=True, text=True, env=env, timeout=3600)
    if proc.returncode != 0:
        raise RuntimeError(f"{' '.join(cmd)} failed: {proc.stderr.strip().splitlines()[-1:]}")
    s = json.loads(proc.stdout.strip().splitlines()[-1])
    per_step = s["step_s"]  # the median of the steps after the first, the slowest rank's
    return {
        "case": s["case"],
        "n": n,
        "ranks": ranks,
        "threads_per_rank": threads,
        "particles": s["particles"],
        "setup_s": s["setup_s"] + s["first_step_s"],
        "s_per_step": per_step,
        "steps": s["steps"],
    }


def cores() -> int:
    """The cores this process may run on (its CPU affinity where the system says, else ``os.cpu_count``)."""
    try:
        return len(os.sched_getaffinity(0))
    except (AttributeError, OSError):
        return os.cpu_count() or 1


def run(args) -> int:
    from ..problem.case import load_case
    from ..runner.guards import guard_memory

    ns, ranks = integers(args.n, "--n"), integers(args.ranks, "--ranks")
    have = cores()
    if not args.oversubscribe and max(ranks) * args.threads > have:
        raise CaseError(
            "--ranks",
            f"{max(ranks)} ranks x {args.threads} threads is more than the {have} cores of this machine (the "
            "timings would measure the contention); give fewer, or --oversubscribe",
        )
    for n in ns:  # refuse a bad case or a size that does not fit before any rank starts
        case = load_case(args.case, n=n, path="general")
        guard_memory(case, ranks=min(ranks))
    rows = []
    for n in ns:
        base = None
        for r in ranks:
            try:
                row = measure(args.case, n, r, args.steps, args.threads, args.bind)
            except (RuntimeError, subprocess.TimeoutExpired) as exc:
                logging.getLogger("cpsph").error(f"error: scaling: {exc}")
                return 1
            base = base or (r, row["s_per_step"])
            # relative to one rank (the first count given is taken as perfectly scaled when it is not 1)
            row["speedup"] = base[0] * base[1] / row["s_per_step"]
            row["efficiency"] = row["speedup"] / r
            paper = PAPER_S_PER_STEP.get(n)
            row["paper_s_per_step"] = paper[PAPER_CPUS.index(r)] if paper and r in PAPER_CPUS else None
            row["paper_first_step_s"] = PAPER_FIRST_STEP.get((n, r))
            rows.append(row)
            if args.json:
                print(json.dumps(row), flush=True)
    if not args.json:
        _table(rows)
    return 0


def _table(rows):
    print(
        f"{'n':>4} {'particles':>10} {'ranks':>5} {'set-up s':>9} {'s/step':>9} {'speed-up':>8} {'effic.':>7}"
        f" {'paper s/step':>12} {'paper/ours':>10}"
    )
    for r in rows:
        paper = r["paper_s_per_step"]
        ratio = f"{paper / r['s_per_step']:.1f}" if paper else "-"
        print(
            f"{r['n']:>4} {r['particles']:>10} {r['ranks']:>5} {r['setup_s']:>9.3f} {r['s_per_step']:>9.4f}"
            f" {r['speedup']:>8.2f} {r['efficiency']:>7.2f}"
            f" {paper if paper is not None else '-':>12} {ratio:>10}"
        )
    print(
        "s/step: median of the steps after the first (the slowest rank's); set-up: neighbours, weights and the first step "
        "(the paper's num = 1 column: 3182 s on 1 CPU at n = 81). Paper: Jiang et al. 2017, Tables 2-3."
    )
