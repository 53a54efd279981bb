"""The assembled system ``dT/dt = F(T, t)``, and the one place that decides how it is stored.

Two storage paths give the same operator: :mod:`.general` keeps weights per pair of neighbours (any
particle set, MPI), :mod:`.stencil` one stencil per lattice class (unperturbed box lattices, one process).
:func:`choose_path` makes the choice for a case before any particle exists; the solver, the memory guard,
``cpsph bench`` and the CLI's messages all ask it, and :func:`memory_bytes` is its cost model.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

from ..discretise.kernels import SUPPORT, stencil_radius
from ..discretise.particles import layout_size
from ..errors import CaseError
from ..schemes import scheme

# the memory model, calibrated on `cpsph bench` (docs/performance.md): per pair of neighbours the general
# path stores 3 gradient weights, 1 Laplacian weight and 1 column (5 x 8 bytes); the stencil path's tables
# do not grow with N and its fields take about 200 bytes per particle
BYTES_PER_PAIR = 5 * 8
BYTES_PER_PARTICLE_STENCIL = 200
BASE_BYTES = 300 * 2**20  # the interpreter, numpy, scipy, numba and its compiled kernels
HALO_FACTOR = 1.3  # under MPI: each rank also holds the halo copies of its neighbours' particles


@dataclass(frozen=True)
class Choice:
    """Which storage path a run takes, and why (the CLI's messages quote ``reason``)."""

    path: str  # "stencil" | "general"
    reason: str


def choose_path(case, shape: tuple | None, ranks: int = 1) -> Choice:
    """The storage path of ``case`` on a layout of lattice ``shape`` (None: not an unperturbed box lattice).

    "auto" takes the stencil path on a lattice with ``4R + 1`` particles or more on every axis (13 at
    ``h = 1.1 d0``: every class occurs); the blend, MPI runs and a tensor k (``case.k_tensor``: the flux
    form ``div(K grad T)``, :mod:`.general`) take the general path.
    Raises CaseError where ``run.path = "stencil"`` cannot be honoured.
    """
    tensor = case.k_tensor is not None
    if scheme(case.method).weights == "conservative":  # the general path only (cpsph.system.conservative)
        from .conservative import refuse

        refuse(case, ranks)
        return Choice("general", "the conservative scheme lives on the general path")
    split = [face for face, types in case.face_types().items() if "dirichlet" in types and len(types) > 1]
    if case.path == "stencil":
        if split:
            raise CaseError(
                "run.path", f'"stencil" needs whole Dirichlet faces; regions split {split[0]}; use "general"'
            )
        if shape is None:
            raise CaseError("run.path", '"stencil" needs an unperturbed box lattice; use "general" or "auto"')
        if case.sigma > 0:
            raise CaseError("run.path", '"stencil" has no stabilising blend yet; use "general" or "auto" with sigma')
        if ranks > 1:
            raise CaseError("run.path", '"stencil" runs in one process; under MPI use "general" or "auto"')
        if case.layered:
            raise CaseError("run.path", '"stencil" has one material; material regions need "general" or "auto"')
        if tensor:
            raise CaseError(
                "run.path", '"stencil" takes an isotropic k; a tensor k (material.k) needs "general" or "auto"'
            )
        return Choice("stencil", "asked for (run.path)")
    if case.path == "general":
        return Choice("general", "asked for (run.path)")
    if ranks > 1:
        return Choice("general", "MPI runs take the general path")
    if tensor:
        return Choice("general", "a tensor k (material.k) lives on the general path")
    if case.sigma > 0:
        return Choice("general", "the blend (run.sigma) lives on the general path")
    if shape is None:
        return Choice("general", "not an unperturbed box lattice")
    if case.layered:
        return Choice("general", "material regions (sharp interfaces) live on the general path")
    if split:
        return Choice("general", f"regions split face {split[0]} between Dirichlet and other conditions")
    if case.method == "sph" and case.volume == "density" and any(b.is_flux for b in case.boundary.values()):
        return Choice("general", "sph's flux faces need the particles' own volumes (the general path)")
    need = 4 * stencil_radius(case.h_factor) + 1
    if min(shape) < need:
        return Choice("general", f"fewer than {need} particles on an axis")
    return Choice("stencil", "an unperturbed box lattice")


def memory_bytes(case, ranks: int = 1, ranks_here: int | None = None) -> tuple[float, float, Choice]:
    """(particles, bytes on this machine, path) of a run of ``case`` on ``ranks`` ranks.

    ``ranks_here`` is how many of the ranks share this machine (default all of them).
    """
    N, _d0, shape = layout_size(case)
    choice = choose_path(case, shape, ranks)
    if choice.path == "stencil":
        need = N * BYTES_PER_PARTICLE_STENCIL
    else:
        neighbours = 4.0 / 3.0 * math.pi * (SUPPORT * case.h_factor) ** 3  # about 150 at h = 1.1 d0
        need = N * neighbours * BYTES_PER_PAIR
    here = ranks if ranks_here is None else ranks_here
    if ranks > 1:
        need *= HALO_FACTOR
    return N, BASE_BYTES * here + need * here / ranks, choice


def make_system(case, particles, layout=None, exchange=None):
    """The system for ``case`` on ``particles`` by the path :func:`choose_path` picks.

    With an MPI ``layout`` (:class:`cpsph.runner.parallel.Layout`) and its halo ``exchange``, the rank's
    share on the general path.
    """
    from .general import build_system

    ranks = 1 if layout is None else 2
    choice = choose_path(case, particles.lattice_shape, ranks)
    if choice.path == "stencil":
        from .stencil import build_stencil_system

        system = build_stencil_system(case, particles)
    else:
        system = build_system(case, particles, layout, exchange)
    system.path, system.path_reason = choice.path, choice.reason
    return system
