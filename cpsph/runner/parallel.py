"""MPI parallelism (the paper's "P"): decomposition, halos and their exchange. The only module using mpi4py.

Design:

- Every rank generates the (deterministic) particle positions and evaluates the case's expressions itself;
  nothing of the set-up is broadcast.
- The particles are split by recursive coordinate bisection, balanced by particle count, into any number
  of parts (not only powers of two): the longest extent of the box of the particles is cut at the count
  that splits the ranks proportionally.
- Each rank owns its particles, finds their neighbours with a KD-tree over the candidates within one
  support of its box, and computes weights for its own particles only. Its halo is exactly the off-rank
  neighbours of its owned particles: one support deep. For the one-pass flux maps the rank also holds the
  flux patches of its halo particles (:func:`cpsph.system.boundary.halo_flux_patches`).
- Two exchanges per stage of the two-pass schemes, T before the first pass and q = grad T before the
  second (one for the one-pass schemes: ``sph``, ``taylor2``, ``taylor4``). The alternative, a two-support halo with one exchange, would redo the gradient
  on the first halo layer, about 2.3x the halo volume of work and weights per rank at n = 81 on 2 ranks;
  the second message is small beside that. Exchanges are point-to-point with the neighbouring ranks only
  (Isend/Irecv into buffers allocated once); the step loop never gathers the field.
- One process is the null case of the same interface (:class:`SerialContext`), so the solver has no
  serial branch.
- Within each row the neighbours are kept in ascending global order, the serial order, so every sum is
  done in the same order as in one process and the fields agree to round-off (bit for bit in practice).
"""

from __future__ import annotations

import logging
import os
import sys
import time
from dataclasses import dataclass

import numpy as np
from scipy.spatial import cKDTree

from .. import sums
from ..config import threads_for
from ..discretise.operators import Neighbours, csr_from_rows


def mpi_size_from_environment() -> int:
    """The world size a process manager announced, without importing mpi4py (1 when not under mpiexec)."""
    for key in ("PMI_SIZE", "OMPI_COMM_WORLD_SIZE", "MPI_LOCALNRANKS", "PMIX_SIZE", "SLURM_NTASKS_MPI"):
        value = os.environ.get(key)
        if value and value.isdigit():
            return int(value)
    return 1


def mpi_rank_from_environment() -> int:
    """This process's rank as the process manager announced it (0 when not under mpiexec)."""
    for key in ("PMI_RANK", "OMPI_COMM_WORLD_RANK", "PMIX_RANK", "SLURM_PROCID"):
        value = os.environ.get(key)
        if value and value.isdigit():
            return int(value)
    return 0


def rcb(x: np.ndarray, parts: int) -> np.ndarray:
    """Recursive coordinate bisection by count: the part (0..parts-1) of every particle."""
    part = np.zeros(len(x), dtype=np.int64)

    def split(idx, first, count):
        if count == 1 or len(idx) == 0:
            part[idx] = first
            return
        left = count // 2
        pts = x[idx]
        axis = int(np.argmax(pts.max(axis=0) - pts.min(axis=0)))
        # stable order by coordinate, ties by index: deterministic on every rank
        order = np.lexsort((idx, pts[:, axis]))
        cut = int(round(len(idx) * left / count))
        split(idx[order[:cut]], first, left)
        split(idx[order[cut:]], first + left, count - left)

    split(np.arange(len(x)), 0, parts)
    return part


@dataclass
class Layout:
    """One rank's share: local points are ``local = [owned..., halo...]`` (global ids, each part ascending)."""

    rank: int
    owned: np.ndarray
    halo: np.ndarray
    neighbours: Neighbours  # rows: owned particles; columns: local indices
    part: np.ndarray  # (N,) owner of every particle

    @property
    def local(self) -> np.ndarray:
        return np.concatenate([self.owned, self.halo])

    @property
    def n_rows(self) -> int:
        return len(self.owned)


def local_layout(x: np.ndarray, part: np.ndarray, rank: int, radius: float) -> Layout:
    """Owned particles of ``rank``, their neighbours (in local indices, ascending global order) and the halo."""
    owned = np.flatnonzero(part == rank)
    lo, hi = x[owned].min(axis=0) - radius, x[owned].max(axis=0) + radius
    cand = np.flatnonzero(np.all((x >= lo) & (x <= hi), axis=1))
    pairs = cKDTree(x[owned]).sparse_distance_matrix(cKDTree(x[cand]), radius * (1 - 1e-12), output_type="ndarray")
    i, j = pairs["i"], cand[pairs["j"]]
    keep = owned[i] != j
    rows = csr_from_rows(i[keep], j[keep], len(owned))  # columns in ascending global order, as in one process
    halo = np.setdiff1d(np.unique(rows.indices), owned)
    to_local = np.full(len(x), -1, dtype=np.int64)
    to_local[owned] = np.arange(len(owned))
    to_local[halo] = len(owned) + np.arange(len(halo))
    return Layout(rank, owned, halo, Neighbours(rows.indptr, to_local[rows.indices]), part)


class Halo:
    """Point-to-point exchange of halo values with the neighbouring ranks (buffers allocated once per shape)."""

    def __init__(self, comm, layout: Layout):
        from mpi4py import MPI

        self.MPI = MPI
        self.comm = comm
        n_own = layout.n_rows
        owners = layout.part[layout.halo]
        self.recv = {int(r): n_own + np.flatnonzero(owners == r) for r in np.unique(owners)}
        # tell each neighbour which of its particles we need (global ids); learn what they need from us
        requests = {r: layout.halo[idx - n_own] for r, idx in self.recv.items()}
        counts = np.zeros(comm.size, dtype=np.int64)
        for r, ids in requests.items():
            counts[r] = len(ids)
        incoming = np.empty(comm.size, dtype=np.int64)
        comm.Alltoall(counts, incoming)
        reqs = [comm.Isend(np.ascontiguousarray(ids, dtype=np.int64), dest=r, tag=11) for r, ids in requests.items()]
        to_local = {int(g): k for k, g in enumerate(layout.owned)}
        self.send = {}
        for r in np.flatnonzero(incoming):
            buf = np.empty(incoming[r], dtype=np.int64)
            comm.Recv(buf, source=int(r), tag=11)
            self.send[int(r)] = np.array([to_local[int(g)] for g in buf], dtype=np.int64)
        for q in reqs:
            q.Wait()
        self._buffers = {}

    def _bufs(self, tail):
        if tail not in self._buffers:
            self._buffers[tail] = (
                {r: np.empty((len(idx), *tail)) for r, idx in self.send.items()},
                {r: np.empty((len(idx), *tail)) for r, idx in self.recv.items()},
            )
        return self._buffers[tail]

    def __call__(self, a: np.ndarray) -> np.ndarray:
        """Fill the halo entries of ``a`` (shape (n_local,) or (n_local, 3)) from their owners."""
        send_bufs, recv_bufs = self._bufs(a.shape[1:])
        reqs = [self.comm.Irecv(recv_bufs[r], source=r, tag=22) for r in self.recv]
        for r, idx in self.send.items():
            np.take(a, idx, axis=0, out=send_bufs[r])
            reqs.append(self.comm.Isend(send_bufs[r], dest=r, tag=22))
        self.MPI.Request.Waitall(reqs)
        for r, idx in self.recv.items():
            a[idx] = recv_bufs[r]
        return a


class SerialContext:
    """The null parallel context: one process owns every particle, reductions are the identity.

    The solver talks to this and to :class:`MPIContext` alike, so its loop has no serial branch.
    """

    rank, size = 0, 1
    exchange = None  # no halo

    def decompose(self, particles, radius: float):
        """Own every particle: ``local`` is all of them, no layout for the system builder."""
        self.local = np.arange(particles.N)
        self.n_rows = particles.N
        return None

    def threads(self) -> int:
        return threads_for(len(self.local))

    def agree(self, failure):
        """The first of the ranks' failures (here: this process's own), or None."""
        return failure

    def sum(self, value: float) -> float:
        return float(value)

    def total(self, values) -> float:
        """The exactly rounded sum of ``values`` over every rank (:mod:`cpsph.sums`): the same number in one
        process and on any number of ranks, whatever the threads or the machine. Summaries use this."""
        return sums.total(values)

    def dot(self, a, b) -> float:
        """``total(a * b)``: a dot product over every rank, rounded once."""
        return self.total(np.multiply(a, b))

    def max(self, value: float) -> float:
        return float(value)

    def barrier(self):
        pass

    def least(self, key, value):
        """The ``value`` whose ``key`` (an int, or None: this rank has none) is least over the ranks."""
        return value

    def gather_field(self, values: np.ndarray, N: int):
        """The field in global order (a copy)."""
        return np.array(values, copy=True)


class MPIContext(SerialContext):
    """What the solver needs of MPI: rank, size, the decomposition, the halo exchange and the reductions."""

    def __init__(self, comm):
        from mpi4py import MPI

        self.MPI = MPI
        self.comm = comm
        self.rank, self.size = comm.rank, comm.size
        self.layout = None

    def decompose(self, particles, radius: float) -> Layout:
        """Split the particles by recursive coordinate bisection; this rank's layout and its halo exchange."""
        part = rcb(particles.x, self.size)
        self.layout = local_layout(particles.x, part, self.rank, radius)
        self.exchange = Halo(self.comm, self.layout)
        self.local = self.layout.local
        self.n_rows = self.layout.n_rows
        return self.layout

    def threads(self) -> int:
        return min(threads_per_rank(self.size), threads_for(len(self.local)))

    def agree(self, failure):
        """Every rank's failure (or None) gathered: the first one, the same verdict on every rank."""
        failures = [f for f in self.comm.allgather(failure) if f is not None]
        return failures[0] if failures else None

    def sum(self, value: float) -> float:
        return self.comm.allreduce(float(value), op=self.MPI.SUM)

    def total(self, values) -> float:
        return sums.combine(self.comm.allgather(sums.partials(values)))

    def max(self, value: float) -> float:
        return self.comm.allreduce(float(value), op=self.MPI.MAX)

    def barrier(self):
        self.comm.barrier()

    def least(self, key, value):
        found = [(k, v) for k, v in self.comm.allgather((key, value)) if k is not None]
        return min(found, key=lambda kv: kv[0])[1] if found else None

    def gather_field(self, values: np.ndarray, N: int):
        """The owned values of every rank, in global order, on rank 0 (None elsewhere). Outputs only."""
        own = np.ascontiguousarray(values[: self.layout.n_rows])
        counts = self.comm.gather(len(own), root=0)
        ids = self.comm.gather(self.layout.owned, root=0)
        if self.rank == 0:
            buf = np.empty(sum(counts))
            self.comm.Gatherv(own, (buf, counts), root=0)
            out = np.empty(N)
            out[np.concatenate(ids)] = buf
            return out
        self.comm.Gatherv(own, None, root=0)
        return None


def context(comm=None) -> SerialContext:
    """The parallel context for ``comm``: MPI for a communicator of more than one rank, else the serial one."""
    return MPIContext(comm) if comm is not None and comm.size > 1 else SerialContext()


# Abort kills every rank at once, and mpiexec's proxy may go before it has forwarded the line just written
# to stderr (seen once under load: the failing-rank test got an empty stderr); a moment's grace lets it through.
ABORT_GRACE_S = 0.3


def world():
    """COMM_WORLD with an excepthook that ends every rank when one fails (never a hang)."""
    from mpi4py import MPI

    comm = MPI.COMM_WORLD
    if comm.size > 1:

        def abort_all(kind, value, tb):
            logging.getLogger("cpsph").error(f"error: rank {comm.rank}: {kind.__name__}: {value}")
            for handler in logging.getLogger("cpsph").handlers:
                handler.flush()
            time.sleep(ABORT_GRACE_S)
            comm.Abort(1)
            os._exit(1)

        sys.excepthook = abort_all
    return comm


def threads_per_rank(size: int) -> int:
    """numba threads per rank: the cores this process may use, shared among the ranks on the machine."""
    try:
        cores = len(os.sched_getaffinity(0))
    except AttributeError:
        cores = os.cpu_count() or 1
    local = int(os.environ.get("MPI_LOCALNRANKS", size))
    return max(1, cores // max(1, local))
