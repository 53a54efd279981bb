"""``cpsph bench``: seconds per step against the machine's own memory bandwidth (a benchmark, not a test).

For every lattice size n and storage path ("stencil": one stencil per lattice class, :mod:`cpsph.system.stencil`;
"general": weights per pair, :func:`cpsph.system.general.build_system`) a fresh child process builds the case's
system and times the paper's predictor-corrector step (two right-hand sides, docs/method.md section 4), so
that compile time and peak memory belong to that one (n, path):

- ``setup_s``: building the system (neighbours, volumes, weights, boundary data), compile excluded;
- ``compile_s``: the same build plus two steps on a 15^3 lattice, run first (numba compile or cache load);
- ``s_per_step``: the median of ``--steps`` steps after one warm-up step;
- ``bytes_per_step``: the bytes the step must move at least, from the array sizes: every array a pass reads
  or writes counted once per pass (weights per pair, CSR indices, fields, the per-class tables), plus the
  integrator's vector updates; ``achieved_gbs = bytes_per_step / s_per_step``;
- ``triad_gbs``: a STREAM triad ``a = b + s c`` (numba ``prange``, arrays far larger than the caches, 24
  bytes per element, best of several), measured in the same run on the same number of threads;
- ``peak_rss_mb``: the child's peak resident memory (``getrusage``);
- the paper's per-step times (docs/method.md section 6, Tables 2-3: 1 and 60 CPUs; n = 61, 81, 101) and its
  first step at 81^3 beside ours, with the ratios (paper / ours).
"""

from __future__ import annotations

import json
import logging
import os
import resource
import subprocess
import sys
import time

import numpy as np
from numba import prange

from .. import paper
from ..config import njit
from ..schemes import ONE_PASS

# paper, Tables 2-3: seconds per step on 1 and on 60 CPUs; first step (all-pairs neighbour marking) at 81^3
PAPER_STEP = {n: (paper.s_per_step(n, 1), paper.s_per_step(n, 60)) for n in paper.S_PER_STEP}
PAPER_FIRST_STEP = {n: (paper.FIRST_STEP[(n, 1)], paper.FIRST_STEP[(n, 60)]) for n, _ in paper.FIRST_STEP}
TRIAD_ELEMENTS = 1 << 26  # 3 arrays of 512 MiB
KEYS = (
    "case", "n", "path", "method", "threads", "particles", "neighbours_mean", "setup_s", "compile_s", "s_per_step",
    "particle_steps_per_s", "bytes_per_step", "achieved_gbs", "triad_gbs", "bandwidth_fraction", "peak_rss_mb",
)  # fmt: skip


def add_arguments(parser):
    parser.add_argument("--n", default="41,61,81", help="comma-separated lattice sizes")
    parser.add_argument("--case", default="dirichlet-constant", help="built-in case or TOML path")
    parser.add_argument("--steps", type=int, default=10, help="timed steps per size (median reported)")
    parser.add_argument("--json", action="store_true", help="one JSON object per line per (n, path)")
    parser.add_argument("--paths", default="stencil,general", help="storage paths to time (stencil, general)")
    parser.add_argument("--method", default=None, help="override the case's scheme")
    parser.add_argument(
        "--triad-elements", type=int, default=TRIAD_ELEMENTS, help="elements per STREAM-triad array (2^26: 512 MiB)"
    )


def threads() -> int:
    """The thread count of every timing in one bench run: ``CPSPH_THREADS`` if set, else numba's maximum."""
    import numba

    from ..config import env

    value = env("CPSPH_THREADS")
    return (
        max(1, min(int(value), numba.config.NUMBA_NUM_THREADS)) if value.isdigit() else numba.config.NUMBA_NUM_THREADS
    )


def run(args) -> int:
    from ..errors import CaseError
    from ..problem.case import load_case

    try:
        sizes = [int(v) for v in str(args.n).split(",") if v.strip()]
    except ValueError:
        raise CaseError("--n", f"must be comma-separated integers >= 2, got {args.n!r}") from None
    paths = [p.strip() for p in args.paths.split(",") if p.strip()]
    if not sizes or any(n < 2 for n in sizes):
        raise CaseError("--n", f"must be comma-separated integers >= 2, got {args.n!r}")
    if not paths or any(p not in ("stencil", "general") for p in paths):
        raise CaseError("--paths", f"must be a comma-separated subset of stencil,general, got {args.paths!r}")
    if args.steps < 1:
        raise CaseError("--steps", f"must be >= 1, got {args.steps}")
    load_case(args.case)  # fail early on a bad case (the CLI reports it in one line)
    nthreads = threads()
    triad = _run_child(dict(triad=args.triad_elements, threads=nthreads, n=0, path="triad"))
    triad = triad["triad_gbs"] if triad else float("nan")
    rows = []
    if not args.json:
        print(f"cpsph bench: case {args.case}, {nthreads} threads, STREAM triad {triad:.1f} GB/s", flush=True)
        print(_HEADER, flush=True)
    for n in sizes:
        for path in paths:
            spec = dict(case=args.case, n=n, path=path, steps=args.steps, threads=nthreads, method=args.method)
            row = _run_child(spec)
            if row is None:
                continue
            row["triad_gbs"] = round(triad, 2)
            row["bandwidth_fraction"] = round(row["achieved_gbs"] / triad, 3) if triad > 0 else None  # nan: None
            _add_paper(row)
            rows.append(row)
            print(json.dumps(row) if args.json else _format(row), flush=True)
    return 0


def _run_child(spec):
    code = "import sys, json; from cpsph.tools.bench import _child; _child(json.loads(sys.argv[1]))"
    env = dict(os.environ, CPSPH_THREADS=str(spec["threads"]))
    proc = subprocess.run([sys.executable, "-c", code, json.dumps(spec)], capture_output=True, text=True, env=env)
    if proc.returncode != 0:
        last = proc.stderr.strip().splitlines()[-1:] or ["(no message)"]
        logging.getLogger("cpsph").warning(f"bench: n = {spec['n']}, path {spec['path']}: skipped: {last[0]}")
        return None
    return json.loads(proc.stdout.strip().splitlines()[-1])


def _child(spec):
    """One (n, path) in this process: build, warm up, time; prints one JSON object.

    A child of its own, so that ``peak_rss_mb`` (``getrusage``, which Linux carries over a fork and exec)
    starts from a small parent and not from the triad's arrays.
    """
    import numba

    if "triad" in spec:
        print(json.dumps(dict(triad_gbs=triad_gbs(spec["threads"], spec["triad"]))), flush=True)
        return

    from ..discretise.particles import make_particles
    from ..problem.case import load_case
    from ..solve.explicit import predictor_corrector
    from ..system import make_system

    numba.set_num_threads(spec["threads"])
    overrides = dict(n=spec["n"], path=spec["path"])
    if spec.get("method"):
        overrides["method"] = spec["method"]
    case = load_case(spec["case"], **overrides)

    def prepare(case):
        particles = make_particles(case)
        t0 = time.perf_counter()
        system = make_system(case, particles)
        setup = time.perf_counter() - t0
        x = particles.x
        T = case.T0.fn(x[:, 0], x[:, 1], x[:, 2])
        system.apply_dirichlet(T, 0.0)
        return particles, system, T, setup, predictor_corrector(system)

    t0 = time.perf_counter()
    _, small, T_small, _, advance = prepare(case.replace(n=15))
    for _ in range(2):
        advance(T_small, 0.0, 1e-6)
    compile_s = time.perf_counter() - t0
    del small, T_small, advance

    particles, system, T, setup_s, advance = prepare(case)
    dt = 1e-6 if case.dt == "auto" else float(case.dt)
    t = 0.0
    t0 = time.perf_counter()
    advance(T, t, dt)
    first = time.perf_counter() - t0
    times = []
    for _ in range(spec["steps"]):
        t += dt
        t0 = time.perf_counter()
        advance(T, t, dt)
        times.append(time.perf_counter() - t0)
    s = float(np.median(times))
    nbytes = step_bytes(system)
    row = dict(
        case=case.name,
        n=spec["n"],
        path=spec["path"],
        method=case.method,
        threads=numba.get_num_threads(),
        particles=system.N,
        neighbours_mean=round(system.neighbours.mean, 2),
        setup_s=round(setup_s, 3),
        compile_s=round(compile_s, 3),
        s_per_step=round(s, 5),
        s_per_step_min=round(min(times), 5),
        first_step_s=round(setup_s + first, 3),
        particle_steps_per_s=round(system.N / s, 1),
        bytes_per_step=int(nbytes),
        achieved_gbs=round(nbytes / s / 1e9, 3),
        peak_rss_mb=round(resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024, 1),
        finite=bool(np.all(np.isfinite(T))),
    )
    print(json.dumps(row), flush=True)


def step_bytes(system) -> int:
    """The bytes one predictor-corrector step must move: two right-hand sides plus the vector updates.

    Each array a pass touches is counted once per pass (a lower bound on the traffic: gathers of T and q
    that miss the caches would add to it). General path, two-pass schemes, per right-hand side: pass 1
    reads indptr, indices, w (and c), T and writes q (and s); pass 2 reads indptr, indices, w, q and writes
    out; then ``out *= kc`` (and ``out += s``) read and write out. Stencil path: the copy of T into the
    padded field, then the same passes over the padded fields with the per-class tables instead of the
    per-pair arrays (with x ends, the x frame's divergence reads a copy of q: written and read once more).
    The integrator adds 6 vector sweeps of N doubles per step (two fused updates, 2 reads and 1 write each).
    """
    N, f8 = system.N, 8 * system.N
    src = 3 * f8 if system.source_fn is not None else 0
    if system.path == "stencil":
        w = system.work
        tables = system.table_bytes
        coef = system.coef.nbytes if system.coef is not None and system.coef.shape[-1] == N else 0
        if system.method in ONE_PASS:
            rhs = 2 * f8 + w["Tp"].nbytes + tables + coef + system.kc.nbytes + f8
        else:
            conv = (coef + 2 * f8) if system.conv_mode else 0  # coefficients in, s out and back in
            rhs = 2 * f8 + w["Tp"].nbytes + w["q"].nbytes + tables + conv
            rhs += w["q"].nbytes + tables + system.kc.nbytes + f8 + (2 * w["qc"].nbytes if "qc" in w else 0)
    else:
        csr = system.indptr.nbytes + system.indices.nbytes
        if system.method in ONE_PASS:
            rhs = csr + system.e.nbytes + 2 * f8
        else:
            c = system.c.nbytes + f8 if system.c is not None else 0
            rhs = (csr + system.w.nbytes + c + f8 + system._q.nbytes) + (csr + system.w.nbytes + system._q.nbytes + f8)
            rhs += 2 * f8 + system.kc.nbytes + (3 * f8 if system.c is not None else 0)
    return int(2 * (rhs + src) + 6 * f8)


def triad_gbs(nthreads: int, elements: int = TRIAD_ELEMENTS, repeats: int = 8) -> float:
    """STREAM triad bandwidth in GB/s (24 bytes per element, best of ``repeats``) on ``nthreads`` threads."""
    import numba

    numba.set_num_threads(nthreads)
    a, b, c = np.empty(elements), np.empty(elements), np.empty(elements)
    _fill(a, 0.0)
    _fill(b, 1.0)
    _fill(c, 2.0)
    _triad(a, b, c, 3.0)
    best = np.inf
    for _ in range(repeats):
        t0 = time.perf_counter()
        _triad(a, b, c, 3.0)
        best = min(best, time.perf_counter() - t0)
    return 24.0 * elements / best / 1e9


@njit(parallel=True)
def _fill(a, v):
    for i in prange(len(a)):
        a[i] = v


@njit(parallel=True)
def _triad(a, b, c, s):
    """STREAM triad a = b + s c."""
    for i in prange(len(a)):
        a[i] = b[i] + s * c[i]


def _add_paper(row):
    n = row["n"]
    p1, p60 = PAPER_STEP.get(n, (None, None))
    row["paper_s_per_step_1cpu"], row["paper_s_per_step_60cpu"] = p1, p60
    row["speedup_vs_paper_1cpu"] = round(p1 / row["s_per_step"], 1) if p1 else None
    row["speedup_vs_paper_60cpu"] = round(p60 / row["s_per_step"], 1) if p60 else None
    f1, f60 = PAPER_FIRST_STEP.get(n, (None, None))
    row["paper_first_step_s_1cpu"], row["paper_first_step_s_60cpu"] = f1, f60
    row["first_step_speedup_vs_paper_60cpu"] = round(f60 / row["first_step_s"], 1) if f60 else None


_HEADER = (
    f"{'n':>4} {'path':>8} {'particles':>10} {'nbrs':>6} {'setup s':>8} {'compile s':>9} {'s/step':>9} "
    f"{'Mpart-st/s':>10} {'MB/step':>9} {'GB/s':>6} {'triad':>6} {'frac':>5} {'RSS MB':>7} "
    f"{'paper 1cpu':>10} {'x':>6} {'paper 60':>8} {'x':>5}"
)


def _format(r):
    def opt(v, fmt):
        return format(v, fmt) if v is not None else format("-", fmt[: fmt.index(".")] if "." in fmt else fmt)

    return (
        f"{r['n']:>4} {r['path']:>8} {r['particles']:>10} {r['neighbours_mean']:>6.1f} {r['setup_s']:>8.2f} "
        f"{r['compile_s']:>9.2f} {r['s_per_step']:>9.4f} {r['particle_steps_per_s'] / 1e6:>10.2f} "
        f"{r['bytes_per_step'] / 1e6:>9.1f} {r['achieved_gbs']:>6.2f} {r['triad_gbs']:>6.1f} "
        f"{r['bandwidth_fraction']:>5.2f} {r['peak_rss_mb']:>7.0f} {opt(r['paper_s_per_step_1cpu'], '>10.3f')} "
        f"{opt(r['speedup_vs_paper_1cpu'], '>6.0f')} {opt(r['paper_s_per_step_60cpu'], '>8.3f')} "
        f"{opt(r['speedup_vs_paper_60cpu'], '>5.1f')}"
    )
