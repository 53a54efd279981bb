"""The class-stencil system: :class:`StencilSystem` (its right-hand side) and :func:`build_stencil_system`."""

from __future__ import annotations

from dataclasses import dataclass, field

import numba
import numpy as np

from ...discretise.kernels import SUPPORT
from ...discretise.particles import Particles
from ...errors import CaseError
from ...problem.case import Case
from ...schemes import ONE_PASS, scheme
from ..boundary import NO_SOURCE, SeparableSource, boundaries, material, source, zero_dirichlet
from ..flux import add_flux, affine_matrix, surface_matrix
from ..semidiscrete import Semidiscrete
from ..terms import FluxMap, NormalGradient, Source, Term
from .copies import _gather, _gather3, _gather_x, _project, _scatter, _scatter_ends, _transpose_ends
from .layout import BLOCK_ROWS, _blocks, _frames, _mark_dirichlet, _scratch, geometry
from .sweeps import (
    _corner_divergence,
    _corner_gradient,
    _corner_sph,
    _divergence_blocks,
    _divergence_pass,
    _gradient_blocks,
    _gradient_pass,
    _sph_blocks,
    _sph_pass,
)
from .tables import _offsets, class_weights, interior_tables

U = np.uint64


@dataclass(frozen=True)
class StencilNeighbours:
    """What the solver reads of :class:`cpsph.discretise.operators.Neighbours`: the counts, without the lists."""

    nnz: int  # neighbour pairs over the whole lattice (self excluded)
    N: int

    @property
    def mean(self) -> float:
        """Mean number of neighbours per particle, self included (the paper's count)."""
        return 1.0 + self.nnz / self.N


@dataclass
class StencilSystem(Semidiscrete):
    """``dT/dt = F(T, t)`` on a box lattice from per-class stencils; the interface of :class:`cpsph.system.general.System`."""

    method: str
    N: int
    shape: tuple  # (nx, ny, nz)
    R: int  # stencil half-width in spacings
    kc: np.ndarray  # k / (rho c) per particle
    h: float = 0.0
    neighbours: StencilNeighbours | None = None
    neumann_idx: np.ndarray = field(default_factory=lambda: np.zeros(0, np.int64))
    neumann_P: np.ndarray = field(default_factory=lambda: np.zeros((0, 3, 3)))
    source_fn: object = None
    flux: object = None  # ..flux.FluxTerms, or None
    flux_matrix: object = None  # one-pass schemes: the flux patches' g onto the rows (sparse)
    patches: tuple | None = None
    rho_c: np.ndarray | None = None  # rho c on the rows (the reports' heat capacity)
    dirichlet: list = field(default_factory=list)
    free: np.ndarray | None = None
    # lattice geometry: strides, classes, segments, offsets; the frames (records.Frame), blocks with their
    # records.BLOCK_GEOMETRY, corners (records.Corners) and the copies' records (Scatter, GatherX, Ends, Gather)
    geo: dict = field(default_factory=dict)
    # per-class weights W (and Wc) and each frame's tables: "tab", "tab_t", "tab_z" (records.SphTables or
    # records.TwoPassTables), the corners' weights "corner_w" (and "corner_wc")
    tables: dict = field(default_factory=dict)
    conv_mode: int = 0  # 0 none, 1 central (a . q), 2 one-sided columns
    coef: np.ndarray | None = None  # (ncol, N) per-particle multipliers of the convection columns
    work: dict = field(default_factory=dict)  # padded fields and per-thread row scratch
    n_rows: int | None = None  # rows computed here: all N (one process; no halo)
    exchange: object = None  # no MPI halo on this path
    path: str = "stencil"  # the storage path (cpsph.system.choose_path)
    path_reason: str = ""
    terms: tuple = ()  # the operator (cpsph.system.terms), set once the system is assembled

    def __post_init__(self):
        if self.n_rows is None:
            self.n_rows = self.N

    @property
    def table_bytes(self) -> int:
        """Bytes of the per-class tables (independent of N)."""
        return sum(a.nbytes for a in _arrays(self.tables))

    @property
    def field_bytes(self) -> int:
        """Bytes of the per-particle arrays the step reads or writes (padded fields included)."""
        return (
            sum(
                a.nbytes
                for a in _arrays(self.work)
                if a is not self.work["scratch"] and a is not self.work.get("bscratch")
            )
            + self.kc.nbytes
            + (self.coef.nbytes if self.coef is not None and self.coef.shape[1] == self.N else 0)
        )


def _arrays(d):
    """The distinct arrays of a dict of arrays and (named) tuples of them (an array shared by two frames
    counted once)."""
    seen = set()

    def walk(v):
        if isinstance(v, np.ndarray):
            if id(v) not in seen:
                seen.add(id(v))
                yield v
        elif isinstance(v, tuple):
            for a in v:
                yield from walk(a)

    for v in d.values():
        yield from walk(v)


@dataclass(frozen=True, eq=False)
class StencilPasses(Term):
    """The class-stencil path's interior term (:mod:`cpsph.system.terms`): the one-pass sweep, or the two
    passes with the zero-flux projections and the flux patches' ``n g`` (``closure``) on the gradient between
    them; a separable source (``source``) is added in the passes' own sweeps. The one-pass schemes' flux map
    is a :class:`cpsph.system.terms.FluxMap` of its own."""

    system: object
    n: int
    closure: NormalGradient | None = None
    source: SeparableSource | None = None

    def assign(self, T, t, out):
        """out <- the passes at (T, t) for all particles; the sums of blocks that hold only Dirichlet particles
        are skipped (``rhs`` zeroes those rows)."""
        system, closure = self.system, self.closure
        g, tb, w = system.geo, system.tables, system.work
        src = NO_SOURCE if self.source is None else self.source.parts(t)
        Tp, fr, ft = w["Tp"], g["frame"], g["frame_t"]
        _scatter(T, Tp, *g["scatter"])
        if ft is not None:
            _scatter_ends(T, w["Tt"], *g["ends"])
        if system.method in ONE_PASS:
            kc, cf, bs = system.kc, system.coef, w.get("bscratch")
            if ft is None:
                _sph_pass(Tp, kc, cf, src, out, fr, tb["tab"], w["scratch"])
            else:
                _sph_blocks(Tp, kc, cf, src, out, g["blocks"], g["bgeo"], tb["tab"], bs)
                _sph_blocks(w["Tt"], kc, cf, src, out, g["blocks_t"], g["bgeo_t"], tb["tab_t"], bs)
                if g["frame_z"] is None:
                    _sph_pass(w["Tt"], kc, cf, src, out, ft, tb["tab_t"], w["scratch"])
                else:
                    _gather(T, w["Tz"], *g["gather_z"])
                    _sph_blocks(w["Tz"], kc, cf, src, out, g["blocks_z"], g["bgeo_z"], tb["tab_z"], bs)
                    _corner_sph(T, kc, cf, src, out, g["corners"], tb["corner_w"])
        else:
            q, s, cf, cm, bs = w["q"], w["s"], system.coef, system.conv_mode, w.get("bscratch")
            has_s = cm > 0
            grad, grad_t, grad_z = (tb[k].gradient if k in tb else None for k in ("tab", "tab_t", "tab_z"))
            if ft is None:
                _gradient_pass(Tp, q, s, cf, cm, fr, grad, w["scratch"])
            else:  # x frame in blocks; t frame: its y-ends row by row, the rest in blocks
                _gradient_blocks(Tp, q, s, cf, cm, g["blocks"], g["bgeo"], grad, bs)
                _gradient_blocks(w["Tt"], q, s, cf, cm, g["blocks_t"], g["bgeo_t"], grad_t, bs)
                if g["frame_z"] is None:
                    _gradient_pass(w["Tt"], q, s, cf, cm, ft, grad_t, w["scratch"])
                else:
                    _gather(T, w["Tz"], *g["gather_z"])
                    _gradient_blocks(w["Tz"], q, s, cf, cm, g["blocks_z"], g["bgeo_z"], grad_z, bs)
                    _corner_gradient(T, q, s, cf, cm, g["corners"], g["corner_conv"], tb["corner_w"], tb["corner_wc"])
            if len(system.neumann_idx):
                _project(w["neumann_pidx"], system.neumann_P, q)
            if closure is not None:
                add_flux(w["flux_pidx"], system.flux.closure_normal, closure(T, t), q)
            kc = system.kc
            div, div_t, div_z = (tb[k].divergence if k in tb else None for k in ("tab", "tab_t", "tab_z"))
            if ft is None:
                _divergence_pass(q, kc, s, has_s, src, out, fr, div, w["scratch"])
            else:
                _gather_x(q, w["qc"], *g["gather_x"])
                _divergence_blocks(w["qc"], kc, s, has_s, src, out, g["blocks"], g["bgeo"], div, bs)
                _transpose_ends(q, w["qt"], *g["ends"])
                _divergence_blocks(w["qt"], kc, s, has_s, src, out, g["blocks_t"], g["bgeo_t"], div_t, bs)
                if g["frame_z"] is None:
                    _divergence_pass(w["qt"], kc, s, has_s, src, out, ft, div_t, w["scratch"])
                else:
                    _gather3(q, w["qz"], *g["gather_qz"])
                    _divergence_blocks(w["qz"], kc, s, has_s, src, out, g["blocks_z"], g["bgeo_z"], div_z, bs)
                    _corner_divergence(q, kc, s, has_s, src, out, g["corners"], tb["corner_w"])
        return out

    def linearise(self, about=None):
        closure = None if self.closure is None else self.closure.linearise(about)
        return StencilPasses(self.system, self.n, closure, None)


def _terms(system: StencilSystem) -> tuple:
    """The system's operator as terms: the passes (a separable source fused), the one-pass flux map, a
    source that is not separable."""
    closure = None if system.flux is None else NormalGradient(system.flux)
    src = system.source_fn
    fused = src if isinstance(src, SeparableSource) else None
    two_pass = system.method not in ONE_PASS
    terms = [StencilPasses(system, system.N, closure if two_pass else None, fused)]
    if closure is not None and not two_pass:
        terms.append(FluxMap(system.flux_matrix, closure, system.N))
    if src is not None and fused is None:
        terms.append(Source(src, system.N))
    return tuple(terms)


def build_stencil_system(case: Case, particles: Particles) -> StencilSystem:
    """Per-class stencils for ``case.method`` on the box lattice ``particles`` (``lattice_shape`` set)."""
    shape = particles.lattice_shape
    if shape is None:
        raise CaseError("run.path", '"stencil" needs an unperturbed box lattice; use "general" or "auto"')
    nx, ny, nz = shape
    x, d0 = particles.x, particles.d0
    h = case.h_factor * d0
    offs, R = _offsets(case.h_factor)
    L, M = 2 * R, 4 * R + 1  # class layers per face, classes per long axis
    noff = -(-len(offs) // 4) * 4  # padded to whole groups of 4 (zero weights, the centre as offset)

    # per-particle coefficients of the case, then every class's weights from the small lattice
    rho_c, kc, a = material(case, x)
    system = StencilSystem(case.method, len(x), shape, R, kc, h=h)
    sch = scheme(case.method)
    two_pass = sch.passes == 2
    cw = class_weights(case, particles, offs, R, a)
    system.coef, system.conv_mode = cw.coef, cw.conv_mode
    tables = dict(W=cw.W)
    if cw.Wc is not None:
        tables["Wc"] = cw.Wc

    # lattice geometry: padded strides, per-axis classes, x segments, corner-based offsets
    geo, seg, (mult_x, mult_y, mult_z), npad = geometry(shape, offs, R, noff)
    sx, sy, syc = int(geo["sx"]), int(geo["sy"]), int(geo["syc"])
    system.geo = geo
    interior = int(geo["interior"]) == L
    inner = interior_tables(cw, offs, R, geo["deltas_x"], int(geo["cen_x"]), interior, two_pass)
    system.tables = tables

    # neighbour count over the whole lattice: per-class counts times class multiplicities
    nnz = int(np.einsum("kji,i,j,k->", cw.counts, mult_x, mult_y, mult_z))
    system.neighbours = StencilNeighbours(nnz, len(x))

    boundaries(system, case, particles)
    source(system, case, x, rho_c)
    system.rho_c = rho_c
    W = cw.W
    ncol_max = max(W.shape[3], 3 + (tables["Wc"].shape[3] if "Wc" in tables else 0))
    work = dict(
        Tp=np.zeros(syc * (nz + 2 * R)),
        scratch=_scratch(numba.config.NUMBA_NUM_THREADS, ncol_max, max(nx, ny)),
    )
    _frames(system, inner, offs, seg, L, M)
    if two_pass:
        work["q"] = np.zeros((3, npad))
        if system.geo["frame_t"] is not None:
            work["qt"] = np.zeros((3, system.geo["ends"].npad))
            work["qc"] = np.zeros((3, system.geo["npad_x"]))
        work["s"] = np.zeros(len(x) if system.conv_mode else 1)
        idx = system.neumann_idx
        i, j, kk = idx % nx, (idx // nx) % ny, idx // (nx * ny)
        work["neumann_pidx"] = ((kk + R) * sy + (j + R) * sx + (i + R)).astype(U)
        if system.flux is not None:
            idx = system.flux.rows
            i, j, kk = idx % nx, (idx // nx) % ny, idx // (nx * ny)
            work["flux_pidx"] = ((kk + R) * sy + (j + R) * sx + (i + R)).astype(np.int64)
    if system.geo["frame_t"] is not None:
        work["Tt"] = np.zeros(system.geo["ends"].npad)
        _blocks(system, BLOCK_ROWS)
        frames = [("blocks", "bgeo"), ("blocks_t", "bgeo_t")]
        if geo["frame_z"] is not None:
            work["Tz"], work["qz"] = np.zeros(geo["npad_z"]), np.zeros((3, geo["npad_z"]))
            frames.append(("blocks_z", "bgeo_z"))
        for b, bg in frames:
            geo[b] = _mark_dirichlet(geo[b], geo[bg], system.free)
        longest = max(
            int(((geo[b][:, 1] - 1) * geo[bg][0]["row_stride"] + geo[bg][0]["row_len"]).max())
            for b, bg in frames
            if len(geo[b])
        )
        work["bscratch"] = _scratch(numba.config.NUMBA_NUM_THREADS, ncol_max, longest)
    system.work = work
    if system.flux is not None and not two_pass:
        _one_pass_flux(system, case, x, a, rho_c, h, d0)
    system.terms = _terms(system)
    return system


def _one_pass_flux(system: StencilSystem, case: Case, x, a, rho_c, h, d0):
    """The flux map of the one-pass schemes (:mod:`cpsph.system.flux`), from the operator applied to x, y, z."""
    flux = system.flux
    if scheme(case.method).weights == "kernel":
        V = np.full(system.N, d0**3) if case.volume == "lattice" else None
        if V is None:
            raise CaseError(
                "run.path", 'sph with flux faces on the stencil path needs volume = "lattice"; use path = "general"'
            )
        system.flux_matrix = surface_matrix(flux, system.kc, V, system.N)
        return
    S = np.zeros((system.N, 3))
    out = np.zeros(system.N)
    passes = StencilPasses(system, system.N)  # the homogeneous closures only: no flux patches, no source
    for axis in range(3):
        passes.assign(np.ascontiguousarray(x[:, axis]), 0.0, out)
        zero_dirichlet(system, out)
        S[:, axis] = out
    exact = np.zeros((system.N, 3)) if a is None else a
    system.flux_matrix = affine_matrix(flux, S, exact, system.N, system.free, x, SUPPORT * h)
