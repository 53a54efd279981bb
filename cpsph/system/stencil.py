"""The class-stencil path: one stencil per lattice class instead of one weight list per particle.

On an unperturbed box lattice (spacing d0, particles on the faces, x fastest) the neighbourhood of a
particle, and with it every weight of docs/method.md section 2, depends only on its distance to each face,
counted in spacings. With the support radius ``R`` spacings (``R = 3`` for the paper's ``h = 1.1 d0``,
``3h = 3.3 d0``), the weights of particle i,

.. math::

    w_{ij} = A_i^{-1} V_j W_{ij} x_{ji}, \\qquad A_i = \\sum_j V_j W_{ij} x_{ji} x_{ji}^T, \\qquad
    V_j = 1 / \\textstyle\\sum_k W_{jk},

involve the neighbours j within R of i and, through the volumes ``V_j``, the neighbours k within R of
those: the distance to a face matters up to ``2R`` spacings. Per axis there are therefore ``2R`` classes
near each face plus one interior class, ``4R + 1 = 13`` classes and ``13^3 = 2197`` in all; an axis
with at most ``4R + 1`` particles has one class per particle. Every weight of a class is taken from the
matching particle of a small ``m_x x m_y x m_z`` lattice (``m = min(n, 4R + 1)`` per axis) built with
the same spacing, smoothing length and volumes, by the same builders as the general path
(:func:`cpsph.discretise.operators._corrected_weights`, :func:`cpsph.discretise.operators.convection_weights`' modes,
:func:`cpsph.discretise.operators.sph_weights`), so both paths give the same numbers to round-off.

Per class and neighbour offset ``o`` (146 offsets for ``h = 1.1 d0``) the tables hold:

- the corrected-gradient weights ``w_o`` (3 numbers; ``fo-ssph``, ``cpsph``);
- for the convection term ``a . grad T``, ``a = grad k / (rho c)`` (only when k is not constant), one
  column per axis alpha and sign of ``a^alpha`` present in the data: the consistent one-sided weights
  (``A`` built from the one-sided set ``sign x_ji^alpha > 0``; the central weight where that set is
  degenerate), or the literal variant (``A`` from all neighbours, the sum over the one-sided ones).
  The coefficient ``a_i^alpha`` varies per particle and multiplies the column's sum at run time. The
  central convection of ``fo-ssph`` is ``a_i . q_i`` with ``q_i`` the gradient of the first pass;
- ``sph``: the Brookshaw Laplacian weight (scaled by ``k_i / (rho c)_i`` at run time) and, for variable
  k, the three components of the uncorrected kernel gradient (scaled by ``a_i``);
- ``taylor2``, ``taylor4``: in the same layout and pass, the moment Laplacian and, for variable k, the
  moment gradient of :mod:`cpsph.discretise.taylor` (mirror planes, constraints and the degree of each row follow
  the class too: the small lattice carries the box's faces).

The operator's memory is independent of N (a few MB); the step moves only the fields. The passes run on
a zero-padded copy of the field (R layers on every side, so no bounds logic), row by row with x
innermost and contiguous, unsigned (uint64) indices so that LLVM vectorises the stencil loops, and on
interior rows an interior fast path over the antisymmetric pairs ``w_{-o} = -w_o`` (73 pairs):

.. math::

    q_i = \\sum_{o \\in H} (T_{i+o} - T_{i-o}) \\, w_o, \\qquad
    (\\nabla \\cdot q)_i = \\sum_{o \\in H} (q_{i+o} - q_{i-o}) \\cdot w_o,

with H one offset of each +-pair (the Brookshaw weights are symmetric: ``(T_{i+o} + T_{i-o} - 2T_i) L_o``);
the divergence sums each component alpha over the 55 pairs with ``o_alpha != 0`` only (the others have
round-off weights, see :func:`_component_pairs`). Rows of other classes sum over the offsets that carry
weight in their class (:func:`_lists`); in the two-pass schemes' blocks, which sweep along an axis where
their class is interior, over the offsets paired with their mirror image across that axis instead
(:func:`_mirror`: the axis component odd, the other two even, every term still a difference).

Where a class changes along a row the row cannot be one sweep, so the particles are split by frame:

- the x frame: x-interior particles, rows along x in blocks of consecutive rows of one class
  (:func:`_blocks`), on a copy of the columns ``[L - R, nx - L + R)`` only;
- the transposed frame: the 2L x-end columns, laid out [column][z][y] and swept along y in blocks of
  consecutive z rows of one class (:func:`_frames`);
- when y and z are long too: the z frame for the x-y edges, swept along z (:func:`_edge_frame`), and the
  8 L^3 corners with weights of their own (:func:`_corners`); otherwise the transposed frame sweeps its
  y ends row by row.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numba
import numpy as np
from numba import prange

from ..config import njit
from ..discretise import operators as op
from ..discretise import taylor
from ..discretise.kernels import SUPPORT, stencil_radius
from ..discretise.particles import Particles
from ..errors import CaseError
from ..problem.case import Case
from ..schemes import ONE_PASS, scheme
from .boundary import NO_SOURCE, SeparableSource, add_source, boundaries, material, source, zero_dirichlet
from .semidiscrete import Semidiscrete

U = np.uint64
BLOCK_ROWS = 8  # rows per sweep of the x frame (:func:`_blocks`)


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
    dirichlet: list = field(default_factory=list)
    free: np.ndarray | None = None
    geo: dict = field(default_factory=dict)  # lattice geometry: strides, classes, segments, offsets
    tables: dict = field(default_factory=dict)  # per-class weights and interior pair weights
    conv_mode: int = 0  # 0 none, 1 central (a . q), 2 one-sided columns
    coef: np.ndarray | None = None  # (ncol, N) per-particle multipliers of the convection columns
    work: dict = field(default_factory=dict)  # padded fields and per-thread row scratch
    n_rows: int | None = None  # rows computed here: all N (one process; no halo)
    exchange: object = None  # no MPI halo on this path

    def __post_init__(self):
        if self.n_rows is None:
            self.n_rows = self.N

    def rhs(self, T, t, out):
        """out <- F(T, t) for all particles; 0 on the Dirichlet rows, whose sums are skipped where a block holds
        only Dirichlet particles. A separable source is added in the passes' own sweeps."""
        g, tb, w = self.geo, self.tables, self.work
        fused = self.source_fn is None or isinstance(self.source_fn, SeparableSource)
        src = NO_SOURCE if self.source_fn is None or not fused else self.source_fn.parts(t)
        Tp, fr, ft = w["Tp"], g["frame"], g["frame_t"]
        _scatter(T, Tp, *g["scatter"])
        if ft is not None:
            _scatter_ends(T, w["Tt"], *g["ends"])
        if self.method in ONE_PASS:
            kc, cf, bs = self.kc, self.coef, w.get("bscratch")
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
            q, s, cf, cm, bs = w["q"], w["s"], self.coef, self.conv_mode, w.get("bscratch")
            has_s = cm > 0
            if ft is None:
                _gradient_pass(Tp, q, s, cf, cm, fr, tb["tab"], w["scratch"])
            else:  # x frame in blocks; t frame: its y-ends row by row, the rest in blocks
                _gradient_blocks(Tp, q, s, cf, cm, g["blocks"], g["bgeo"], tb["tab"], bs)
                _gradient_blocks(w["Tt"], q, s, cf, cm, g["blocks_t"], g["bgeo_t"], tb["tab_t"], bs)
                if g["frame_z"] is None:
                    _gradient_pass(w["Tt"], q, s, cf, cm, ft, tb["tab_t"], w["scratch"])
                else:
                    _gather(T, w["Tz"], *g["gather_z"])
                    _gradient_blocks(w["Tz"], q, s, cf, cm, g["blocks_z"], g["bgeo_z"], tb["tab_z"], bs)
                    _corner_gradient(T, q, s, cf, cm, g["corners"], g["corner_conv"], tb["corner_w"], tb["corner_wc"])
            if len(self.neumann_idx):
                _project(w["neumann_pidx"], self.neumann_P, q)
            kc = self.kc
            if ft is None:
                _divergence_pass(q, kc, s, has_s, src, out, fr, tb["tab"], w["scratch"])
            else:
                _gather_x(q, w["qc"], *g["gather_x"])
                _divergence_blocks(w["qc"], kc, s, has_s, src, out, g["blocks"], g["bgeo"], tb["tab"], bs)
                _transpose_ends(q, w["qt"], *g["ends"])
                _divergence_blocks(w["qt"], kc, s, has_s, src, out, g["blocks_t"], g["bgeo_t"], tb["tab_t"], bs)
                if g["frame_z"] is None:
                    _divergence_pass(w["qt"], kc, s, has_s, src, out, ft, tb["tab_t"], w["scratch"])
                else:
                    _gather3(q, w["qz"], *g["gather_qz"])
                    _divergence_blocks(w["qz"], kc, s, has_s, src, out, g["blocks_z"], g["bgeo_z"], tb["tab_z"], bs)
                    _corner_divergence(q, kc, s, has_s, src, out, g["corners"], tb["corner_w"])
        if not fused:
            add_source(self.source_fn, out, t)
        zero_dirichlet(self, out)
        return out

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
    """The distinct arrays of a dict of arrays and tuples (a table shared by two frames counted once)."""
    seen = set()
    for v in d.values():
        for a in v if isinstance(v, tuple) else (v,):
            if isinstance(a, np.ndarray) and id(a) not in seen:
                seen.add(id(a))
                yield a


def _offsets(h_over_d0):
    """The integer offsets o != 0 with |o| d0 inside the support (the same test as ``find_neighbours``)."""
    R = stencil_radius(h_over_d0)
    r = np.arange(-R, R + 1)
    oz, oy, ox = np.meshgrid(r, r, r, indexing="ij")
    o = np.column_stack([ox.ravel(), oy.ravel(), oz.ravel()])
    d = np.sqrt((o**2).sum(axis=1))
    keep = (d > 0) & (d < SUPPORT * h_over_d0 * (1 - 1e-12))
    return o[keep], R


def _mini_lattice(xm, d0, m):
    """The small lattice as :class:`Particles`, its faces where the box's are (its extreme planes)."""
    tol = 1e-9 * d0
    faces = {}
    for a, name in enumerate("xyz"):
        faces[f"{name}min"] = np.abs(xm[:, a] - xm[:, a].min()) < tol
        faces[f"{name}max"] = np.abs(xm[:, a] - xm[:, a].max()) < tol
    return Particles(xm, d0, faces, max(m), lattice_shape=tuple(m))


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
    m = tuple(min(n, M) for n in shape)

    # the small lattice: one particle per class, same spacing, smoothing length and volumes
    axes = [particles.x[:, a].min() + d0 * np.arange(m[a]) for a in range(3)]
    Z, Y, X = np.meshgrid(axes[2], axes[1], axes[0], indexing="ij")
    xm = np.column_stack([X.ravel(), Y.ravel(), Z.ravel()])
    nb = op.find_neighbours(xm, SUPPORT * h)
    if case.volume == "density":
        Vm = 1.0 / op.number_density(nb.indptr, nb.indices, xm, h)
    else:
        Vm = np.full(len(xm), d0**3)
    row = np.repeat(np.arange(len(xm)), np.diff(nb.indptr))
    ci = np.column_stack(np.unravel_index(row, m[::-1])[::-1])  # (i, j, k) of the particle
    cj = np.column_stack(np.unravel_index(nb.indices, m[::-1])[::-1])  # of the neighbour
    lut = -np.ones((2 * R + 1,) * 3, dtype=np.int64)
    lut[offs[:, 0] + R, offs[:, 1] + R, offs[:, 2] + R] = np.arange(len(offs))
    o = cj - ci
    oidx = lut[o[:, 0] + R, o[:, 1] + R, o[:, 2] + R]
    if np.any(oidx < 0):
        raise RuntimeError("stencil: a neighbour outside the offset table (kernel support and lattice disagree)")
    noff = -(-len(offs) // 4) * 4  # padded to whole groups of 4 (zero weights, the centre as offset)

    def dense(values):
        """(nnz_mini, ncol) per-pair values -> (mz, my, noff, ncol, mx) per-class table."""
        values = values.reshape(len(row), -1)
        W = np.zeros((m[2], m[1], noff, values.shape[1], m[0]))
        W[ci[:, 2], ci[:, 1], oidx, :, ci[:, 0]] = values
        return W

    # per-particle coefficients of the case
    rho_c, kc, a = material(case, x)

    system = StencilSystem(case.method, len(x), shape, R, kc, h=h)
    sch = scheme(case.method)
    tables = {}
    if sch.weights == "kernel":
        cols = [op.sph_weights(xm, nb, Vm, h, np.ones(len(xm)), np.zeros((len(xm), 3)))]
        kinds = ["sym"]
        if a is not None:
            for ax in range(3):
                e = np.zeros((len(xm), 3))
                e[:, ax] = 1.0
                cols.append(op.sph_weights(xm, nb, Vm, h, np.zeros(len(xm)), e))
                kinds.append("anti")
            system.coef = np.ascontiguousarray(a.T)
        else:
            system.coef = np.zeros((0, 1))
        tables["W"] = dense(np.column_stack(cols))
    elif sch.weights == "moment":
        mini = _mini_lattice(xm, d0, m)
        try:
            wt, _, _ = taylor.moment_weights(xm, nb, Vm, h, *taylor.row_data(case, mini, sch.degree))
        except ValueError as exc:
            raise CaseError("particles", str(exc)) from None
        kinds = ["sym"] + (["anti"] * 3 if a is not None else [])
        system.coef = np.ascontiguousarray(a.T) if a is not None else np.zeros((0, 1))
        tables["W"] = dense(wt[:, : len(kinds)])
    else:
        wm, ok = op._corrected_weights(nb.indptr, nb.indices, xm, Vm, h, -1, np.ones(len(xm)))
        if not ok.all():
            raise CaseError(
                "particles", f"{np.count_nonzero(~ok)} particles have too few neighbours for the corrected gradient"
            )
        kinds = ["anti"] * 3
        tables["W"] = dense(wm)
        conv_cols, coefs = [], []
        if a is not None and sch.convection == "central":
            system.conv_mode = 1
            coefs = [a[:, ax] for ax in range(3)]
        elif a is not None:
            system.conv_mode = 2
            mode = op.UPWIND_MODES[case.upwind]
            x_ji = xm[nb.indices] - xm[row]
            for ax in range(3):
                for sign in (1.0, -1.0):
                    mask = sign * a[:, ax] > 0
                    if not mask.any():
                        continue
                    if mode == op.LITERAL:
                        col = np.where(sign * x_ji[:, ax] > 1e-9 * h, wm[:, ax], 0.0)
                    else:
                        w_side, ok_side = op._corrected_weights(
                            nb.indptr, nb.indices, xm, Vm, h, ax, np.full(len(xm), sign)
                        )
                        col = np.where(ok_side[row], w_side[:, ax], wm[:, ax])
                    conv_cols.append(col)
                    coefs.append(np.where(mask, a[:, ax], 0.0))
            conv_cols, coefs = _fold_columns(conv_cols, coefs)
        system.coef = np.ascontiguousarray(np.array(coefs)) if coefs else np.zeros((0, 1))
        tables["Wc"] = dense(np.column_stack(conv_cols)) if conv_cols else np.zeros((1, 1, 1, 0, 1))

    # lattice geometry: padded strides, per-axis classes, x segments, corner-based offsets
    sx, sy = nx + 2 * R, (nx + 2 * R) * (ny + 2 * R)
    npad = sy * (nz + 2 * R)
    cen = R * sy + R * sx + R
    deltas = np.full(noff, cen, dtype=U)
    deltas[: len(offs)] = (offs[:, 2] + R) * sy + (offs[:, 1] + R) * sx + (offs[:, 0] + R)
    # the x frame's own padded copy: with x ends, only the columns [L - R, nx - L + R) (its rows and their
    # neighbours), so that a block's sweep crosses 2R pad columns between rows instead of 2L + 2R
    xo = L if nx > M else 0  # column x sits at x - xo + R
    sxc = nx - 2 * xo + 2 * R
    syc = sxc * (ny + 2 * R)
    cenc = R * syc + R * sxc + R
    deltas_x = np.full(noff, cenc, dtype=U)
    deltas_x[: len(offs)] = (offs[:, 2] + R) * syc + (offs[:, 1] + R) * sxc + (offs[:, 0] + R)

    def classes(n):
        i = np.arange(n)
        if n <= M:
            return i.astype(U), np.ones(n, dtype=np.int64)
        cls = np.where(i < L, i, np.where(i >= n - L, i - (n - M), L))
        return cls.astype(U), np.bincount(cls, minlength=M)

    (_, mult_x), (cls_y, mult_y), (cls_z, mult_z) = classes(nx), classes(ny), classes(nz)
    if nx > M:
        seg = ([0, L, nx - L], [L, nx - L, nx], [0, L, L + 1], [0, 1, 0])
    else:
        seg = ([0], [nx], [0], [0])
    interior = min(m) == M
    geo = dict(nx=U(nx), ny=U(ny), nz=U(nz), sx=U(sx), sy=U(sy), cen=U(cen), cls_y=cls_y, cls_z=cls_z)
    geo.update(seg_lo=np.array(seg[0], U), seg_hi=np.array(seg[1], U), seg_w=np.array(seg[2], U))
    geo.update(seg_const=np.array(seg[3], np.bool_), deltas=deltas, interior=U(L) if interior else U(M + 1))
    x0, x1 = max(xo - R, 0), min(nx - xo + R, nx)
    geo.update(deltas_x=deltas_x, cen_x=U(cenc), sxc=U(sxc), syc=U(syc), npad_x=syc * (nz + 2 * R))
    geo["scatter"] = (U(nx), U(ny), U(nz), U(sxc), U(syc), U(cenc - xo), U(x0), U(x1))
    geo["gather_x"] = (U(ny), U(nz), U(sx), U(sy), U(cen), U(sxc), U(syc), U(cenc - xo), U(x0), U(x1))
    system.geo = geo

    # interior pairs: w_{-o} = -w_o (gradient, kernel gradient), L_{-o} = L_o (Brookshaw)
    key = offs[:, 2] * (2 * R + 1) ** 2 + offs[:, 1] * (2 * R + 1) + offs[:, 0]
    half = np.flatnonzero(key > 0)
    neg = lut[-offs[half, 0] + R, -offs[half, 1] + R, -offs[half, 2] + R]
    W = tables["W"]
    if interior:
        Wi = W[L, L, :, :, L]
        pw = np.column_stack(
            [0.5 * (Wi[half, col] - Wi[neg, col]) if kind == "anti" else 0.5 * (Wi[half, col] + Wi[neg, col])
             for col, kind in enumerate(kinds)]
        )  # fmt: skip
    else:
        pw = np.zeros((len(half), W.shape[3]))
    npair = -(-len(half) // 4) * 4
    pair_p, pair_m = np.full(npair, cenc, dtype=U), np.full(npair, cenc, dtype=U)
    pair_p[: len(half)], pair_m[: len(half)] = deltas_x[half], deltas_x[neg]
    pair_w = np.zeros((npair, pw.shape[1]))
    pair_w[: len(half)] = pw
    tables["pairs"] = (pair_p, pair_m, pair_w)
    if sch.passes == 2:
        tables["pairs_div"] = _component_pairs(pair_p[: len(half)], pair_m[: len(half)], pw, cenc)
    if sch.passes == 2:
        Wc = tables["Wc"]
        ncol = Wc.shape[3]
        int_n = np.zeros(ncol, dtype=U)
        int_d = np.full((ncol, noff), cenc, dtype=U)
        int_w = np.zeros((ncol, noff))
        if interior:
            for col in range(ncol):
                nz_ = np.flatnonzero(Wc[L, L, :, col, L])
                int_n[col] = -(-len(nz_) // 4) * 4
                int_d[col, : len(nz_)] = deltas_x[nz_]
                int_w[col, : len(nz_)] = Wc[L, L, nz_, col, L]
        tables.update(int_d=int_d, int_w=int_w, int_n=int_n)
    system.tables = tables

    # neighbour count over the whole lattice: per-class counts times class multiplicities
    counts = np.bincount(row, minlength=len(xm)).reshape(m[2], m[1], m[0])
    nnz = int(np.einsum("kji,i,j,k->", counts, mult_x, mult_y, mult_z))
    system.neighbours = StencilNeighbours(nnz, len(x))

    boundaries(system, case, particles)
    source(system, case, x, rho_c)
    ncol_max = max(W.shape[3], 3 + (tables["Wc"].shape[3] if "Wc" in tables else 0))
    work = dict(
        Tp=np.zeros(syc * (nz + 2 * R)),
        scratch=_scratch(numba.config.NUMBA_NUM_THREADS, ncol_max, max(nx, ny)),
    )
    _frames(system, offs, seg, L, M, npad)
    if sch.passes == 2:
        work["q"] = np.zeros((3, npad))
        if system.geo["frame_t"] is not None:
            work["qt"] = np.zeros((3, system.geo["ends"][-1]))
            work["qc"] = np.zeros((3, system.geo["npad_x"]))
        work["s"] = np.zeros(len(x) if system.conv_mode else 1)
        idx = system.neumann_idx
        i, j, kk = idx % nx, (idx // nx) % ny, idx // (nx * ny)
        work["neumann_pidx"] = ((kk + R) * sy + (j + R) * sx + (i + R)).astype(U)
    if system.geo["frame_t"] is not None:
        work["Tt"] = np.zeros(system.geo["ends"][-1])
        _blocks(system, BLOCK_ROWS)
        geo = system.geo
        frames = [("blocks", "bgeo"), ("blocks_t", "bgeo_t")]
        if geo["frame_z"] is not None:
            work["Tz"], work["qz"] = np.zeros(geo["npad_z"]), np.zeros((3, geo["npad_z"]))
            frames.append(("blocks_z", "bgeo_z"))
        for b, bg in frames:
            geo[b] = _mark_dirichlet(geo[b], geo[bg], system.free)
        longest = max(int(((geo[b][:, 1] - 1) * geo[bg][1] + geo[bg][0]).max()) for b, bg in frames if len(geo[b]))
        work["bscratch"] = _scratch(numba.config.NUMBA_NUM_THREADS, ncol_max, longest)
    system.work = work
    return system


def _fold_columns(cols, coefs):
    """One convection column instead of several when their coefficients are proportional on every particle.

    The upwind term is ``sum_c a_c(x_i) sum_j w^c_ij (T_j - T_i)``, one column per axis and sign of ``a``.
    When ``a = grad k / (rho c)`` keeps one direction, ``a(x) = alpha(x) (r_1, r_2, r_3)`` (k linear in x,
    as in the paper's pyramid and FGM cases, with any rho c), the columns fold into one with weights
    ``sum_c r_c w^c``: the per-pair form of the general path, and one sum over the union of the one-sided
    sets (112 offsets in the interior, padded to groups of 4) instead of three over 56 each. Kept apart otherwise.
    """
    if len(cols) < 2:
        return cols, coefs
    C = np.array(coefs)
    j = int(np.argmax(np.abs(C[0])))
    if C[0, j] == 0.0:
        return cols, coefs
    r = C[:, j] / C[0, j]
    if not np.all(np.abs(C - r[:, None] * C[0]) <= 4 * np.finfo(float).eps * np.abs(C)):
        return cols, coefs
    return [sum(rc * col for rc, col in zip(r, cols, strict=True))], [C[0]]


def _mark_dirichlet(blk, bg, free, chunk=2048):
    """The blocks with a 7th column: 1 where every particle of the block is a Dirichlet particle.

    Their F is not integrated (the integrator sets those particles), so the divergence and the one-pass
    sums skip them; the gradient pass still computes their q, which their neighbours read. On a box with
    Dirichlet faces these are the face rows: 14% of the particles at 41^3, 7% at 81^3.
    """
    m_r, lrs, lis = int(bg[0]), int(bg[4]), int(bg[5])
    flags = np.zeros(len(blk), dtype=U)
    if len(blk) and m_r:
        nr_max = int(blk[:, 1].max())
        r, i = np.arange(nr_max), np.arange(m_r)
        off = r[:, None] * lrs + i[None, :] * lis
        for c0 in range(0, len(blk), chunk):
            b = blk[c0 : c0 + chunk]
            idx = b[:, 5].astype(np.int64)[:, None, None] + off[None]
            inside = r[None, :, None] < b[:, 1].astype(np.int64)[:, None, None]
            live = (free[np.where(inside, idx, 0)] & inside).any(axis=(1, 2))
            flags[c0 : c0 + chunk] = ~live
    return np.ascontiguousarray(np.column_stack([blk, flags]).astype(U))


def _component_pairs(pair_p, pair_m, pw, cen, rtol=1e-12):
    """Per component alpha, the interior pairs with ``w_o^alpha != 0``: the divergence's pair lists.

    On the interior ``A`` is isotropic, so ``w_o^alpha`` is ``V W(|o|) o_alpha / A`` and vanishes for the
    18 pairs with ``o_alpha = 0``; the computed weights there are round-off (``|w| < 1e-16`` against
    ``max |w| = 2.2``; the smallest genuine weight is ``2e-6``). Dropping them saves a quarter of the
    divergence's loads and flops: ``(q_{i+o}^alpha - q_{i-o}^alpha) w_o^alpha`` over 3 x 55 pair terms
    instead of 3 x 73. Each list is padded to whole groups of 4 (zero weight, the centre as both ends).
    """
    keep = [np.flatnonzero(np.abs(pw[:, a]) > rtol * np.abs(pw[:, a]).max()) for a in range(3)]
    npc = max(-(-len(k) // 8) * 8 for k in keep)
    P, Mm, Wd = np.full((3, npc), cen, dtype=U), np.full((3, npc), cen, dtype=U), np.zeros((3, npc))
    for a, k in enumerate(keep):
        P[a, : len(k)], Mm[a, : len(k)], Wd[a, : len(k)] = pair_p[k], pair_m[k], pw[k, a]
    return P, Mm, Wd


def _nonzero(Wc, deltas, L, cen, rtol=0.0):
    """Per class (a, b) and convection column, the offsets with a nonzero weight at in-row class L.

    The one-sided columns are zero on about 60% of the offsets; rows of one class (the sweeps of
    :func:`_gradient_blocks` and the y-interior segments of the transposed frame) then sum over these only.
    Returns counts (A, B, ncol) padded to whole groups of 4, offsets and weights (A, B, ncol, noff).
    """
    A, B, noff, ncol = Wc.shape[:4]
    cnt = np.zeros((A, B, ncol), dtype=U)
    d = np.full((A, B, ncol, noff), cen, dtype=U)
    w = np.zeros((A, B, ncol, noff))
    if Wc.shape[4] <= L:
        return cnt, d, w
    for a in range(A):
        for b in range(B):
            for c in range(ncol):
                col = Wc[a, b, :, c, L]
                nz_ = np.flatnonzero(np.abs(col) > rtol * np.abs(col).max())
                cnt[a, b, c] = -(-len(nz_) // 4) * 4
                d[a, b, c, : len(nz_)] = deltas[nz_]
                w[a, b, c, : len(nz_)] = col[nz_]
    return cnt, d, w


def _lists(W, deltas, L, cen, two_pass):
    """Per class, the offsets that carry weight: the tables' dense rows sum over these only.

    A class by a face has fewer neighbours than offsets (a particle on a face 91 of 146; the others fall
    in the zero pad), and on a class with mirror symmetry in an axis (every class of the x frame is
    symmetric in x) the component of the corrected gradient along an axis vanishes, up to round-off
    (|w| < 1e-16 max|w|), on the offsets with no component there, as in the interior
    (:func:`_component_pairs`). One-pass schemes: one list per column. Two-pass: the union over the three
    components for the gradient (counts (A, B), offsets (A, B, noff), weights (A, B, noff, 3)) and one list
    per component for the divergence.
    """
    if not two_pass:
        return _nonzero(W, deltas, L, cen, rtol=0.0)
    A, B, noff = W.shape[:3]
    cnt = np.zeros((A, B), dtype=U)
    d = np.full((A, B, noff), cen, dtype=U)
    w = np.zeros((A, B, noff, 3))
    if W.shape[4] > L:
        for a in range(A):
            for b in range(B):
                blk = W[a, b, :, :3, L]
                keep = np.flatnonzero((np.abs(blk) > 1e-12 * np.abs(blk).max(axis=0)).any(axis=1))
                cnt[a, b] = -(-len(keep) // 4) * 4
                d[a, b, : len(keep)] = deltas[keep]
                w[a, b, : len(keep)] = blk[keep]
    return (cnt, d, w, *_nonzero(W, deltas, L, cen, rtol=1e-12))


def _scratch(nthreads, nrows, n, line=64, page=4096, apart=1024):
    """Per-thread accumulator rows ``(nthreads, nrows, m)``, ``m >= n``, laid out for the sweeps' stores.

    A sweep adds into ``nrows`` rows at once while it loads the field. Rows packed end to end cost up to
    1.4x on the interior gradient (measured, 41^3 and 81^3): a thread's last row shared a cache line with
    the next thread's first (the rows were not whole lines), and rows whose starts fall within a few
    hundred bytes modulo 4 KiB make the loads wait on unrelated stores (4K aliasing). So every row is
    whole cache lines starting on one, a line of slack ends it, and its length is chosen so that the
    starts of any two rows of a thread lie at least ``apart`` bytes (or 4 KiB / nrows) apart modulo 4 KiB.
    """
    per = line // 8
    apart = min(apart, page // max(nrows, 1) // line * line)  # as far apart as nrows rows can be
    m = -(-(n + per) // per) * per
    for _ in range(page // line):
        if all(min((c * m * 8) % page, page - (c * m * 8) % page) >= apart for c in range(1, nrows)):
            break
        m += per
    size = nthreads * nrows * m
    buf = np.zeros(size + per)
    start = (-(buf.ctypes.data // 8)) % per  # the first row on a cache line
    return buf[start : start + size].reshape(nthreads, nrows, m)


def _mirror(W, deltas, offs, axis, L, cen, rtol=1e-12):
    """Per class of a frame's blocks, the offsets paired with their mirror image across the sweep axis.

    A block sweeps along an axis on which its class is interior, so its weights are symmetric under
    ``o -> o'`` (``o`` with the sweep component negated): the component of the corrected gradient along
    the axis is odd, the other two are even (the volumes of ``i + o`` and ``i + o'`` agree, ``A_i`` has no
    cross terms with the axis). With ``A = (w_o - w_o') / 2`` and ``S = (w_o + w_o') / 2`` the identity

        ``w_o (T_{i+o} - T_i) + w_o' (T_{i+o'} - T_i) = A (T_{i+o} - T_{i+o'}) + S (T_{i+o} + T_{i+o'} - 2 T_i)``

    is exact, and the parts that vanish by symmetry (``S`` of the axis component, ``A`` of the others,
    the axis component on offsets with no sweep component: ``|.| < 1e-16 max|w|``) are dropped below
    ``rtol`` as in :func:`_lists`. The gradient then needs one FMA per pair and component instead of two,
    and the divergence sums the axis component of q over ``(q_{i+o} - q_{i+o'})`` and the others over
    ``(q_{i+o} + q_{i+o'} - 2 q_i)``, every term still a difference (a constant field gives zero exactly).
    A class where a dropped part is larger than ``rtol`` keeps the lists (``ok`` is 0 there).

    Returns, per class (A, B): ok; the gradient's pairs (count, P, M, weights (A_axis, S_1, S_2)) and its
    offsets on the mirror plane (count, offsets, weights of the two other components); the divergence's
    axis pairs (count, P, M, A) and per other component its pairs (count, P, M, S) and plane offsets
    (count, offsets, w). Counts are padded to whole groups of 4 (zero weight, the centre as offset).
    """
    nA, nB, noff = W.shape[:3]
    n = len(offs)
    R = int(np.abs(offs).max())
    lut = -np.ones((2 * R + 1,) * 3, dtype=np.int64)
    lut[offs[:, 0] + R, offs[:, 1] + R, offs[:, 2] + R] = np.arange(n)
    flip = offs.copy()
    flip[:, axis] *= -1
    mir = lut[flip[:, 0] + R, flip[:, 1] + R, flip[:, 2] + R]
    pos, plane = np.flatnonzero(offs[:, axis] > 0), np.flatnonzero(offs[:, axis] == 0)
    neg = mir[pos]
    others = [c for c in range(3) if c != axis]
    npr, npl = -(-len(pos) // 4) * 4, -(-len(plane) // 4) * 4

    def arrays(*lead, width=None):
        shape = (nA, nB, *lead)
        d = np.full(shape, cen, dtype=U)
        return d, np.zeros(shape if width is None else (*shape, width))

    ok = np.zeros((nA, nB), dtype=U)
    g_cnt, s_cnt, a_cnt = (np.zeros((nA, nB), dtype=U) for _ in range(3))
    y_cnt, z_cnt = np.zeros((nA, nB, 2), dtype=U), np.zeros((nA, nB, 2), dtype=U)
    g_P, g_w = arrays(npr, width=3)
    g_M = g_P.copy()
    s_d, s_w = arrays(npl, width=2)
    a_P, a_w = arrays(npr)
    a_M = a_P.copy()
    y_P, y_w = arrays(2, npr)
    y_M = y_P.copy()
    z_d, z_w = arrays(2, npl)
    if W.shape[4] <= L:
        return (ok, g_cnt, g_P, g_M, g_w, s_cnt, s_d, s_w, a_cnt, a_P, a_M, a_w, y_cnt, y_P, y_M, y_w, z_cnt, z_d, z_w)

    def put(at, cnt, P, M, w, keep, cols):
        """Row ``at`` of a list: the kept pairs (M given) or plane offsets, their weights ``cols[keep]``."""
        k = len(keep)
        cnt[at] = -(-k // 4) * 4
        P[at][:k] = deltas[pos[keep]] if M is not None else deltas[plane[keep]]
        if M is not None:
            M[at][:k] = deltas[neg[keep]]
        w[at][:k] = cols[keep]

    for a in range(nA):
        for b in range(nB):
            w = W[a, b, :n, :3, L]
            tol = rtol * np.abs(w).max(axis=0)
            if not np.any(tol):
                continue
            Aw, Sw = 0.5 * (w[pos] - w[neg]), 0.5 * (w[pos] + w[neg])
            if (
                np.any(np.abs(Sw[:, axis]) > tol[axis])
                or any(np.any(np.abs(Aw[:, c]) > tol[c]) for c in others)
                or np.any(np.abs(w[plane, axis]) > tol[axis])
            ):
                continue
            ok[a, b] = 1
            big_a = np.abs(Aw[:, axis]) > tol[axis]
            big_s = [np.abs(Sw[:, c]) > tol[c] for c in others]
            big_z = [np.abs(w[plane, c]) > tol[c] for c in others]
            grad_cols = np.column_stack([Aw[:, axis], Sw[:, others[0]], Sw[:, others[1]]])
            put((a, b), g_cnt, g_P, g_M, g_w, np.flatnonzero(big_a | big_s[0] | big_s[1]), grad_cols)
            put((a, b), s_cnt, s_d, None, s_w, np.flatnonzero(big_z[0] | big_z[1]), w[plane][:, others])
            put((a, b), a_cnt, a_P, a_M, a_w, np.flatnonzero(big_a), Aw[:, axis])
            for k, c in enumerate(others):
                put((a, b, k), y_cnt, y_P, y_M, y_w, np.flatnonzero(big_s[k]), Sw[:, c])
                put((a, b, k), z_cnt, z_d, None, z_w, np.flatnonzero(big_z[k]), w[plane, c])
    return (ok, g_cnt, g_P, g_M, g_w, s_cnt, s_d, s_w, a_cnt, a_P, a_M, a_w, y_cnt, y_P, y_M, y_w, z_cnt, z_d, z_w)


def _frames(system, offs, seg, L, M, npad):
    """The two frames the passes sweep: x rows (x innermost) and, when x has ends, the x-end columns along y.

    The particles of the 2L x-end columns have a class that changes with x, so along an x row they are
    short runs (L particles) of per-particle weights that LLVM does not vectorise (measured: ~5x the cost
    of an interior particle, 40% of a right-hand side at 81^3). Along y their class is constant except
    near the y faces, so they are swept as rows of a second, transposed frame: a padded copy of the x-end
    columns (2 blocks of L + 2R columns, y innermost), with the tables transposed to match
    (``W[cz, cx, o, col, cy]``). The x frame then covers only the x-interior segment ``[L, nx - L)``.
    A frame tuple holds the row geometry and where row results go:
    ``q[k * osy + orow[j] + i * os]`` and ``out[k * gz + grow[j] + i * gs]`` for ``i`` in ``[wlo, whi)``.
    """
    g, tb = system.geo, system.tables
    nx, ny, nz = (int(v) for v in system.shape)
    R = system.R
    sx, sy, cen = int(g["sx"]), int(g["sy"]), int(g["cen"])
    ends = nx > M
    seg_x = tuple(np.array(a, dtype) for a, dtype in zip(seg, (U, U, U, np.bool_), strict=True))
    if ends:
        seg_x = (np.array([L], U), np.array([nx - L], U), np.array([L], U), np.array([True]))
    j = np.arange(ny, dtype=U)
    lo_x, hi_x = (L, nx - L) if ends else (0, nx)
    g["frame"] = (
        U(nx), U(ny), U(nz), U(sx), U(sy), U(cen), g["cls_y"], g["cls_z"], g["interior"], *seg_x,
        j * U(sx), j * U(sx) + U(cen), j * U(nx), np.array([sy, 1, nx * ny, 1, lo_x, hi_x], U),
    )  # fmt: skip
    W = tb["W"]
    empty = np.zeros(0, U)
    dx, cx = g["deltas_x"], int(g["cen_x"])
    tail = (
        (tb["Wc"], tb["int_d"], tb["int_w"], tb["int_n"], *tb["pairs_div"], *_nonzero(tb["Wc"], dx, L, cx))
        if "Wc" in tb
        else ()
    )
    two_pass = "Wc" in tb
    tb["tab"] = (dx, W, *tb["pairs"], *tail, *_lists(W, dx, L, cx, two_pass))
    if two_pass:
        tb["tab"] += _mirror(W, dx, offs, 0, L, cx)
    g["frame_t"] = None
    if not ends:
        return
    B = L + 2 * R  # columns of one x-end block: x' in [-R, L + R) on the left, [nx - L - R, nx + R) on the right
    edges = ny > M and nz > M  # then the x-y edges and corners are swept apart (_edge_frame, _corners)
    # with the edges apart the copy holds only y in [L - R, ny - L + R): the blocks' rows and their
    # neighbours, so that a block's sweep crosses no pad between its z rows (as the x frame's copy)
    yo = L if edges else 0  # lattice y sits at y - yo + R in the copy
    sxt = ny - 2 * yo + 2 * R  # stride of z in the transposed copy (y innermost, then z, then the column p)
    spt = (nz + 2 * R) * sxt  # stride of p
    npad_t = 2 * B * spt
    cen_t = R * spt + R * sxt + R
    deltas_t = np.full(len(g["deltas"]), cen_t, dtype=U)
    deltas_t[: len(offs)] = (offs[:, 0] + R) * spt + (offs[:, 2] + R) * sxt + (offs[:, 1] + R)
    jt = np.arange(2 * L)
    col = np.where(jt < L, jt, nx - 2 * L + jt)  # the lattice x of each transposed row
    cls_t = np.where(jt < L, jt, jt + 1).astype(U)  # x classes 0..L-1 and L+1..M-1
    prow = np.where(jt < L, jt, B + jt - L).astype(U)  # the padded column p of each transposed row
    irow = prow * U(spt)
    if ny > M:  # the y ends row by row (the y interior in blocks)
        seg_v = ([0, ny - L], [L, ny], [0, L + 1], [False, False])
    else:
        seg_v = ([0], [ny], [0], [False])

    def as_seg(seg):
        return tuple(np.array(a, dtype) for a, dtype in zip(seg, (U, U, U, np.bool_), strict=True))

    head = (U(ny), U(2 * L), U(nz), U(sxt), U(sxt), U(cen_t), cls_t, g["cls_z"], U(M + 1))
    tail_f = (irow, col.astype(U) + U(cen), col.astype(U), np.array([sy, sx, nx * ny, nx, 0, ny], U))
    g["frame_t"] = (*head, *as_seg(seg_v), *tail_f)  # the rows it sweeps row by row (y ends), if not edges
    g["ends"] = (U(nx), U(ny), U(nz), U(sx), U(sy), U(cen), U(sxt), U(spt), U(R), U(L), U(B), U(yo), npad_t)

    # blocks of the transposed frame: the y-interior segment of consecutive z rows of one column and z class
    blocks_t = []
    if ny > M:
        cls_z = g["cls_z"]
        for p_, x_, cx in zip(prow, col, cls_t, strict=True):
            k = 0
            while k < nz:
                k1 = k + 1
                while k1 < nz and k1 - k < BLOCK_ROWS and cls_z[k1] == cls_z[k]:
                    k1 += 1
                st = int(p_) * spt + k * sxt + L - yo
                qb = k * sy + L * sx + int(x_) + cen
                lb = k * nx * ny + L * nx + int(x_)
                blocks_t.append((st, k1 - k, int(cx), int(cls_z[k]), qb, lb))
                k = k1
    g["blocks_t"] = np.array(blocks_t, dtype=U).reshape(-1, 6)
    g["bgeo_t"] = np.array([max(ny - 2 * L, 0), sxt, sy, sx, nx * ny, nx, L, cen_t, M + 1, 1, 0, 2], dtype=U)

    def transposed(a):
        return np.ascontiguousarray(a.transpose(0, 4, 2, 3, 1))  # [cz, cy, o, col, cx] -> [cz, cx, o, col, cy]

    no_pairs = (empty.reshape(0, 0), empty.reshape(0, 0), np.zeros((0, 0)))
    if "Wc" in tb:
        Wct = transposed(tb["Wc"])
        tail_t = (Wct, empty.reshape(0, 0), np.zeros((0, 0)), empty, *no_pairs, *_nonzero(Wct, deltas_t, L, cen_t))
    else:
        tail_t = ()
    pairs_t = (empty, empty, np.zeros((0, W.shape[3])))  # no interior rows in this frame
    Wt = transposed(W)
    tb["tab_t"] = (deltas_t, Wt, *pairs_t, *tail_t, *_lists(Wt, deltas_t, L, cen_t, two_pass))
    if two_pass:  # y innermost: the blocks' mirror is across y
        tb["tab_t"] += _mirror(Wt, deltas_t, offs, 1, L, cen_t)
    g["frame_z"] = None
    if edges:
        _edge_frame(system, offs, L, M, B)


def _edge_frame(system, offs, L, M, B):
    """The z frame: the particles by the x-y edges with an interior z class, swept along z.

    By an x end and a y end at once the class changes along both x and y, so the transposed frame could
    only sweep them in runs of L = 6 (measured at 81^3: 13% of a right-hand side for 2% of the particles).
    Along z their class is constant, so they get a third padded copy (the 2L x 2L edge columns with R
    neighbours on each side, z innermost) swept as single-row blocks of nz - 2L particles; the corners
    get weights of their own (:func:`_corners`).
    """
    g, tb = system.geo, system.tables
    nx, ny, nz = (int(v) for v in system.shape)
    R = system.R
    sx, sy, cen = int(g["sx"]), int(g["sy"]), int(g["cen"])
    spy = nz + 2 * R
    spx = 2 * B * spy
    cen_z = R * spx + R * spy + R
    deltas_z = np.full(len(g["deltas"]), cen_z, dtype=U)
    deltas_z[: len(offs)] = (offs[:, 0] + R) * spx + (offs[:, 1] + R) * spy + (offs[:, 2] + R)

    def axis(n):
        """Per padded column p of the two end blocks: the lattice coordinate (or -1 in the pad)."""
        p = np.arange(2 * B)
        c = np.where(p < B, p - R, n - L - R + (p - B))
        return np.where((c >= 0) & (c < n), c, -1)

    cx_, cy_ = axis(nx), axis(ny)
    PX, PY, Z = np.meshgrid(np.arange(2 * B), np.arange(2 * B), np.arange(nz), indexing="ij")
    ok = (cx_[PX] >= 0) & (cy_[PY] >= 0)
    X, Y, Z, PX, PY = cx_[PX[ok]], cy_[PY[ok]], Z[ok], PX[ok], PY[ok]
    dst = (PX * spx + PY * spy + Z + R).astype(U)
    g["gather_z"] = (((Z * ny + Y) * nx + X).astype(U), dst)  # T -> the z frame
    g["gather_qz"] = ((Z * sy + Y * sx + X + cen).astype(U), dst)  # padded q -> the z frame

    jt = np.arange(2 * L)
    prow = np.where(jt < L, jt, B + jt - L)  # corner column of each end row
    cls_e = np.where(jt < L, jt, jt + 1)  # classes 0..L-1 and L+1..M-1
    blocks = []
    for px, x, cx in zip(prow, np.where(jt < L, jt, nx - 2 * L + jt), cls_e, strict=True):
        for py, y, cy in zip(prow, np.where(jt < L, jt, ny - 2 * L + jt), cls_e, strict=True):
            st = int(px) * spx + int(py) * spy + L
            blocks.append(
                (st, 1, int(cx), int(cy), L * sy + int(y) * sx + int(x) + cen, L * nx * ny + int(y) * nx + int(x))
            )
    g["blocks_z"] = np.array(blocks, dtype=U)
    g["bgeo_z"] = np.array([nz - 2 * L, spy, sy, sy, nx * ny, nx * ny, L, cen_z, M + 1, 2, 0, 1], dtype=U)
    g["frame_z"] = True

    def to_z(a):
        return np.ascontiguousarray(a.transpose(1, 4, 2, 3, 0))  # [cz, cy, o, col, cx] -> [cy, cx, o, col, cz]

    empty = np.zeros(0, U)
    W = tb["W"]
    tb["tab_z"] = (deltas_z, to_z(W), empty, empty, np.zeros((0, W.shape[3])))  # no interior rows here
    if "Wc" in tb:  # the two-pass schemes' convection columns
        Wcz = to_z(tb["Wc"])
        no_pairs = (empty.reshape(0, 0), empty.reshape(0, 0), np.zeros((0, 0)))
        tail = (empty.reshape(0, 0), np.zeros((0, 0)), empty, *no_pairs, *_nonzero(Wcz, deltas_z, L, cen_z))
        tb["tab_z"] += (Wcz, *tail)
    tb["tab_z"] += _lists(tb["tab_z"][1], deltas_z, L, cen_z, "Wc" in tb)
    if "Wc" in tb:  # z innermost: the blocks' mirror is across z
        tb["tab_z"] += _mirror(tb["tab_z"][1], deltas_z, offs, 2, L, cen_z)
    g["npad_z"] = 2 * B * spx
    _corners(system, offs, L, M)


def _corners(system, offs, L, M):
    """The 8 L^3 corner particles (class changes along every axis) with weights of their own, CSR-style.

    The transposed frame swept them as 2 x L-particle row ends, one per (x end, z end) row and four offsets
    per sweep: at 41^3 that was 18% of a right-hand side for 2.5% of the particles. Here each corner
    particle sums over the offsets that carry weight, like the general path; the weights are taken from the
    class tables, so their size (8 L^3 rows) does not grow with N.

    The two-pass schemes keep the gradient's and the convection columns' weights in two CSR sets, each over
    its own nonzero offsets (one set over the union summed the gradient over the upwind columns' offsets
    too: 1.5x slower on the corners at 81^3 with convection). Reading the first corner's weights for all eight through the
    mirror symmetry of the box (``w_{S o}^alpha = s_alpha w_o^alpha``, the class tables agree to 3e-15)
    streams 8x fewer weight bytes, but the offset indirection made the sweeps 1.1-1.4x slower (measured
    at 41^3), so each corner particle has its own rows. Rows run corner by corner, ``r = c L^3 + (k L + j) L + i``.
    """
    g, tb = system.geo, system.tables
    nx, ny, nz = (int(v) for v in system.shape)
    sx, sy, cen = int(g["sx"]), int(g["sy"]), int(g["cen"])
    signs = np.array([(ax, ay, az) for az in (1, -1) for ay in (1, -1) for ax in (1, -1)])  # corner c's S
    k0, j0, i0 = (a.ravel() for a in np.meshgrid(np.arange(L), np.arange(L), np.arange(L), indexing="ij"))

    def mirror(i, n, s):
        return np.where(s > 0, i, n - 1 - i)

    X = np.concatenate([mirror(i0, nx, S[0]) for S in signs])
    Y = np.concatenate([mirror(j0, ny, S[1]) for S in signs])
    Z = np.concatenate([mirror(k0, nz, S[2]) for S in signs])
    cx, cy, cz = (np.where(c < L, c, c - (n - M)) for c, n in ((X, nx), (Y, ny), (Z, nz)))
    lat = (Z * ny + Y) * nx + X
    pc = Z * sy + Y * sx + X + cen
    live = np.flatnonzero(system.free[lat])  # the divergence skips the Dirichlet corner particles

    def csr(rows):
        """(nrows, noff, ncol) per-row weights -> CSR over the offsets with a nonzero weight: ptr, the
        neighbours in T (unpadded) and in the padded q, the weights component by component."""
        keep = (rows != 0).any(axis=2)
        keep[:, len(offs) :] = False  # the padding offsets (zero weights)
        r, o = np.nonzero(keep)
        ptr = np.zeros(len(rows) + 1, dtype=U)  # unsigned: no wraparound checks in the sweeps over a row
        np.cumsum(keep.sum(axis=1), out=ptr[1:])
        col = lat[r] + (offs[o, 2] * ny + offs[o, 1]) * nx + offs[o, 0]  # kept offsets are inside
        col_q = pc[r] + (offs[o, 2] * sy + offs[o, 1] * sx + offs[o, 0])
        return ptr, col.astype(U), col_q.astype(U), np.asfortranarray(rows[r, o])

    W, Wc = tb["W"], tb.get("Wc")
    ptr, col, col_q, w = csr(W[cz, cy, :, :, cx] if Wc is None else W[cz, cy, :, :3, cx])
    g["corners"] = (ptr, col, col_q, pc.astype(U), lat.astype(U), live.astype(U))  # one pass: every column
    tb["corner_w"] = w
    if Wc is not None:  # the convection columns apart, over their own offsets
        conv = Wc[cz, cy, :, :, cx] if Wc.shape[3] else np.zeros((len(X), W.shape[2], 0))
        cptr, ccol, _, wc = csr(conv)
        g["corner_conv"] = (cptr, ccol)
        tb["corner_wc"] = wc


@njit(parallel=True)
def _gather(src, dst, isrc, idst):
    """dst[idst] = src[isrc]."""
    for m in prange(len(isrc)):
        dst[idst[m]] = src[isrc[m]]


@njit(parallel=True)
def _gather3(src, dst, isrc, idst):
    """dst[:, idst] = src[:, isrc] (the three components of q)."""
    for m in prange(len(isrc)):
        i, j = isrc[m], idst[m]
        dst[0, j], dst[1, j], dst[2, j] = src[0, i], src[1, i], src[2, i]


# ---- the passes ---------------------------------------------------------------------------------------
# Offsets and pairs come in groups of 4 (padded with zero weights): one sweep along the row accumulates
# four of them, which halves the accumulator traffic of one sweep per offset.


@njit(parallel=True)
def _scatter(T, Tp, nx, ny, nz, sx, sy, off, x0, x1):
    """Tp[padded(i)] = T[i] for the columns [x0, x1) of the x frame's copy (the pad stays zero)."""
    for rr in prange(ny * nz):
        r = U(rr)
        k = r // ny
        j = r - k * ny
        b = k * sy + j * sx + off
        g = r * nx
        for i in range(x0, x1):
            Tp[b + i] = T[g + i]


@njit(parallel=True)
def _gather_x(q, qc, ny, nz, sx, sy, cen, sxc, syc, off, x0, x1):
    """qc <- the columns [x0, x1) of the padded q (the x frame's divergence input)."""
    for rr in prange(ny * nz):
        r = U(rr)
        k = r // ny
        j = r - k * ny
        b, bc = k * sy + j * sx + cen, k * syc + j * sxc + off
        for a in range(3):
            for i in range(x0, x1):
                qc[a, bc + i] = q[a, b + i]


@njit(inline="always")
def _end_span(ny, R, yo):
    """The y rows the transposed copy holds, [yo - R, ny - yo + R) within the lattice: the first, where it
    sits in a copy row, and how many (unsigned, so that the copy loops carry no wraparound checks)."""
    j0 = max(np.int64(yo) - np.int64(R), 0)
    j1 = min(np.int64(ny) + np.int64(R) - np.int64(yo), np.int64(ny))
    return j0, U(np.int64(R) + j0 - np.int64(yo)), U(j1 - j0)


@njit(parallel=True)
def _scatter_ends(T, Tt, nx, ny, nz, sx, sy, cen, sxt, spt, R, L, B, yo, npad_t):
    """Tt <- the x-end columns of T, y innermost, y in [yo - R, ny - yo + R) (:func:`_frames`; pads stay zero)."""
    j0, off, cnt = _end_span(ny, R, yo)
    for kk in prange(nz):
        k = U(kk)
        for p in range(2 * B):
            xs = np.int64(p) - np.int64(R) if p < B else np.int64(nx - L - R) + np.int64(p - B)
            if xs < 0 or xs >= np.int64(nx):
                continue
            src = k * nx * ny + U(xs) + U(j0) * nx
            dst = U(p) * spt + (k + R) * sxt + off
            for j in range(cnt):
                Tt[dst + j] = T[src + j * nx]


@njit(parallel=True)
def _transpose_ends(q, qt, nx, ny, nz, sx, sy, cen, sxt, spt, R, L, B, yo, npad_t):
    """qt <- the x-end columns of the padded q, y innermost (the divergence's input in the transposed frame)."""
    j0, off, cnt = _end_span(ny, R, yo)
    for kk in prange(nz):
        k = U(kk)
        for p in range(2 * B):
            xs = np.int64(p) - np.int64(R) if p < B else np.int64(nx - L - R) + np.int64(p - B)
            if xs < 0 or xs >= np.int64(nx):
                continue
            src = k * sy + U(xs) + cen + U(j0) * sx
            dst = U(p) * spt + (k + R) * sxt + off
            for a in range(3):
                for j in range(cnt):
                    qt[a, dst + j] = q[a, src + j * sx]


@njit
def _project(pidx, P, q):
    """q_i <- P_i q_i on the Neumann particles (padded indices)."""
    for m in range(len(pidx)):
        i = pidx[m]
        qx, qy, qz = q[0, i], q[1, i], q[2, i]
        for a in range(3):
            q[a, i] = P[m, a, 0] * qx + P[m, a, 1] * qy + P[m, a, 2] * qz


@njit(inline="always")
def _col_varying(F, W, cz, cy, o, col, d, cen, base, lo, hi, wlo, acc):
    """acc[i] += (F_{i+o} - F_i) W[class(i), o, col] on a row segment whose class changes with i (x-ends)."""
    for i in range(lo, hi):
        acc[i] += (F[base + d + i] - F[base + cen + i]) * W[cz, cy, o, col, wlo + (i - lo)]


@njit(inline="always")
def _grad_vary4(T, deltas, W, cz, cy, wlo, g, base, cen, lo, hi, a0, a1, a2):
    """Gradient on a row segment whose class changes with i (the x-ends): 4 offsets per sweep.

    Indexed directly (no slices): on these 6-particle segments a slice's set-up cost more than the loop.
    """
    c = base + cen
    e0, e1, e2, e3 = base + deltas[g], base + deltas[g + 1], base + deltas[g + 2], base + deltas[g + 3]
    g1, g2, g3 = g + 1, g + 2, g + 3
    for i in range(lo, hi):
        tc = T[c + i]
        x = wlo + (i - lo)
        d0, d1, d2, d3 = T[e0 + i] - tc, T[e1 + i] - tc, T[e2 + i] - tc, T[e3 + i] - tc
        a0[i] += (
            d0 * W[cz, cy, g, 0, x] + d1 * W[cz, cy, g1, 0, x] + d2 * W[cz, cy, g2, 0, x] + d3 * W[cz, cy, g3, 0, x]
        )
        a1[i] += (
            d0 * W[cz, cy, g, 1, x] + d1 * W[cz, cy, g1, 1, x] + d2 * W[cz, cy, g2, 1, x] + d3 * W[cz, cy, g3, 1, x]
        )
        a2[i] += (
            d0 * W[cz, cy, g, 2, x] + d1 * W[cz, cy, g1, 2, x] + d2 * W[cz, cy, g2, 2, x] + d3 * W[cz, cy, g3, 2, x]
        )


@njit(inline="always")
def _div_vary4(q0, q1, q2, deltas, W, cz, cy, wlo, g, base, cen, lo, hi, acc):
    """Divergence on a row segment whose class changes with i (the x-ends): 4 offsets per sweep."""
    c = base + cen
    for e in range(4):
        d = base + deltas[g + e]
        o = g + e
        for i in range(lo, hi):
            x = wlo + (i - lo)
            acc[i] += (
                (q0[d + i] - q0[c + i]) * W[cz, cy, o, 0, x]
                + (q1[d + i] - q1[c + i]) * W[cz, cy, o, 1, x]
                + (q2[d + i] - q2[c + i]) * W[cz, cy, o, 2, x]
            )


@njit(inline="always")
def _source_at(src, m):
    """The separable source at particle m: ``c0 + sum_k tau_k S_k[m]`` (``src`` = S, tau, c0)."""
    S, tau, v = src
    for k in range(S.shape[0]):
        v += tau[k] * S[k, m]
    return v


@njit(inline="always")
def _add_source_run(src, out, lr, lis, n):
    """out[lr + i lis] += c0 + sum_k tau_k S_k[.] for i in [0, n): field by field, so that the loops vectorise."""
    S, tau, c0 = src
    for i in range(n):
        out[lr + i * lis] += c0
    for k in range(S.shape[0]):
        t, Sk = tau[k], S[k]
        for i in range(n):
            m = lr + i * lis
            out[m] += t * Sk[m]


@njit(inline="always")
def _row(r, ny, cls_y, cls_z, sy, irow):
    """Row r of a frame: its plane k, its row j in the plane, their classes and its corner base."""
    k = r // ny
    j = r - k * ny
    return k, j, cls_y[j], cls_z[k], k * sy + irow[j]


@njit(parallel=True)
def _gradient_pass(Tp, q, s, coef, conv_mode, fr, tab, scratch):
    """q_i = sum_o (T_{i+o} - T_i) w_o and the convection sum s_i (first pass of the two-pass schemes).

    ``fr`` is one frame (:func:`_frame`: the rows, their x segments, where each row's results go), ``Tp`` the
    padded field of that frame and ``tab`` its tables; q and s are the x-fastest arrays of the lattice.
    """
    nx, ny, nz, sx, sy, cen, cls_y, cls_z, interior, seg_lo, seg_hi, seg_w, seg_const, irow, orow, grow, omap = fr
    deltas, W, Wc = tab[0], tab[1], tab[5]
    osy, os, gz, gs = omap[0], omap[1], omap[2], omap[3]
    noff = len(deltas)
    nconv = Wc.shape[3]
    for rr in prange(ny * nz):
        k, j, cy, cz, base = _row(U(rr), ny, cls_y, cls_z, sy, irow)
        acc = scratch[numba.get_thread_id()]
        a0, a1, a2 = acc[0], acc[1], acc[2]
        for c in range(3 + nconv):
            acc[c, :] = 0.0
        for sg in range(len(seg_lo)):
            lo, hi, wlo = seg_lo[sg], seg_hi[sg], seg_w[sg]
            for g in range(0, noff, 4):
                _grad_vary4(Tp, deltas, W, cz, cy, wlo, g, base, cen, lo, hi, a0, a1, a2)
            for o in range(noff):
                for c in range(nconv):
                    _col_varying(Tp, Wc, cz, cy, o, c, deltas[o], cen, base, lo, hi, wlo, acc[3 + c])
        pb = k * osy + orow[j]
        g = k * gz + grow[j]
        for sg in range(len(seg_lo)):  # the segments swept (frame_t: the y ends only)
            for i in range(seg_lo[sg], seg_hi[sg]):
                q[0, pb + i * os] = a0[i]
                q[1, pb + i * os] = a1[i]
                q[2, pb + i * os] = a2[i]
        if conv_mode == 1:  # central: a_i . q_i (before the Neumann projection, as the general path)
            for sg in range(len(seg_lo)):  # the segments swept (frame_t: the y ends only)
                for i in range(seg_lo[sg], seg_hi[sg]):
                    m = g + i * gs
                    s[m] = coef[0, m] * a0[i] + coef[1, m] * a1[i] + coef[2, m] * a2[i]
        elif conv_mode == 2:
            for sg in range(len(seg_lo)):  # the segments swept (frame_t: the y ends only)
                for i in range(seg_lo[sg], seg_hi[sg]):
                    m = g + i * gs
                    v = 0.0
                    for c in range(nconv):
                        v += coef[c, m] * acc[3 + c, i]
                    s[m] = v


@njit(parallel=True)
def _divergence_pass(q, kc, s, has_s, src, out, fr, tab, scratch):
    """out_i = kc_i sum_o (q_{i+o} - q_i) . w_o + s_i + f_i (second pass of the two-pass Laplacian); q of the frame.

    ``src`` is a separable source's ``parts`` (:class:`cpsph.system.boundary.SeparableSource`), added here.
    """
    nx, ny, nz, sx, sy, cen, cls_y, cls_z, interior, seg_lo, seg_hi, seg_w, seg_const, irow, orow, grow, omap = fr
    deltas, W = tab[0], tab[1]
    gz, gs = omap[2], omap[3]
    noff = len(deltas)
    q0, q1, q2 = q[0], q[1], q[2]
    for rr in prange(ny * nz):
        k, j, cy, cz, base = _row(U(rr), ny, cls_y, cls_z, sy, irow)
        acc = scratch[numba.get_thread_id(), 0]
        acc[:] = 0.0
        for sg in range(len(seg_lo)):
            lo, hi, wlo = seg_lo[sg], seg_hi[sg], seg_w[sg]
            for g in range(0, noff, 4):
                _div_vary4(q0, q1, q2, deltas, W, cz, cy, wlo, g, base, cen, lo, hi, acc)
        g = k * gz + grow[j]
        if has_s:
            for sg in range(len(seg_lo)):  # the segments swept (frame_t: the y ends only)
                for i in range(seg_lo[sg], seg_hi[sg]):
                    m = g + i * gs
                    out[m] = kc[m] * acc[i] + s[m] + _source_at(src, m)
        else:
            for sg in range(len(seg_lo)):  # the segments swept (frame_t: the y ends only)
                for i in range(seg_lo[sg], seg_hi[sg]):
                    m = g + i * gs
                    out[m] = kc[m] * acc[i] + _source_at(src, m)


@njit(parallel=True)
def _sph_pass(Tp, kc, coef, src, out, fr, tab, scratch):
    """out_i = kc_i sum_o (T_{i+o} - T_i) L_o + sum_c coef[c-1]_i sum_o (T_{i+o} - T_i) W_c,o (one pass: sph, taylor2, taylor4).

    Any number of columns: ``tab[1]`` (the "sph" table W) has column 0 symmetric on the interior (the
    Brookshaw weight, scaled by kc) and columns 1.. antisymmetric there (scaled by ``coef[c - 1]``).
    """
    nx, ny, nz, sx, sy, cen, cls_y, cls_z, interior, seg_lo, seg_hi, seg_w, seg_const, irow, orow, grow, omap = fr
    deltas, W = tab[0], tab[1]
    gz, gs = omap[2], omap[3]
    noff = len(deltas)
    ncol = W.shape[3]
    for rr in prange(ny * nz):
        k, j, cy, cz, base = _row(U(rr), ny, cls_y, cls_z, sy, irow)
        acc = scratch[numba.get_thread_id()]
        for c in range(ncol):
            acc[c, :] = 0.0
        a0 = acc[0]
        for sg in range(len(seg_lo)):
            lo, hi, wlo = seg_lo[sg], seg_hi[sg], seg_w[sg]
            for o in range(noff):
                for c in range(ncol):
                    _col_varying(Tp, W, cz, cy, o, c, deltas[o], cen, base, lo, hi, wlo, acc[c])
        g = k * gz + grow[j]
        for sg in range(len(seg_lo)):  # the segments swept (frame_t: the y ends only)
            for i in range(seg_lo[sg], seg_hi[sg]):
                m = g + i * gs
                v = kc[m] * a0[i]
                for c in range(1, ncol):
                    v += coef[c - 1, m] * acc[c, i]
                out[m] = v + _source_at(src, m)


# ---- the x frame in blocks ------------------------------------------------------------------------------
# Rows of the x frame that share a class (y, z) are consecutive in the padded field (stride sx), so one
# sweep can cover several of them: the loop runs over t in [0, n) from the first row's x = L to the last
# row's x = nx - L, through the x-end columns and the pad in between (their results are dropped: the
# transposed frame computes the x-ends). Measured at 81^3: per-row sweeps of 69 particles spent about as
# much in each sweep's set-up (pointers, weights, LLVM's run-time alias checks) as in its loop.


def _blocks(system, rows_max):
    """The x frame's blocks: runs of at most ``rows_max`` consecutive rows of one plane and one (y, z) class.

    A block is (st, rows, ca, cb, qb, lb): the sweep's first corner index in the frame's padded field, its
    rows, the classes indexing the tables (``W[cb, ca]``), and the padded index in q and the lattice index
    of its first particle. With it goes the frame's block geometry ``bgeo``: particles per row, the row
    stride of the sweep, the row and in-row strides in q and in the lattice, the in-row class L, the
    centre offset and the interior class (pairs when ``ca == cb == interior``).
    """
    g = system.geo
    nx, ny, nz = (int(v) for v in system.shape)
    sx, sy, cen = int(g["sx"]), int(g["sy"]), int(g["cen"])
    sxc, syc, cenc = int(g["sxc"]), int(g["syc"]), int(g["cen_x"])
    L = 2 * system.R
    cls_y, cls_z = g["cls_y"], g["cls_z"]
    out = []
    for k in range(nz):
        j = 0
        while j < ny:
            j1 = j + 1
            while j1 < ny and j1 - j < rows_max and cls_y[j1] == cls_y[j]:
                j1 += 1
            st = k * syc + j * sxc  # the x frame's copy starts at x = L - R: (L, j, k) is at st + cenc
            qb = k * sy + j * sx + L + cen
            out.append((st, j1 - j, int(cls_y[j]), int(cls_z[k]), qb, (k * ny + j) * nx + L))
            j = j1
    g["blocks"] = np.array(out, dtype=U).reshape(-1, 6)
    g["bgeo"] = np.array([nx - 2 * L, sxc, sx, 1, nx, 1, L, cenc, int(g["interior"]), 0, 1, 2], dtype=U)


@njit(inline="always")
def _pairs4(T, P, M, Wp, g, st, n, a0, a1, a2):
    """a += sum over 4 interior pairs of (T_{t+o} - T_{t-o}) w_o for t in [0, n) (indices from st)."""
    p0, p1, p2, p3 = st + P[g], st + P[g + 1], st + P[g + 2], st + P[g + 3]
    m0, m1, m2, m3 = st + M[g], st + M[g + 1], st + M[g + 2], st + M[g + 3]
    u0, u1, u2, u3 = Wp[g, 0], Wp[g + 1, 0], Wp[g + 2, 0], Wp[g + 3, 0]
    v0, v1, v2, v3 = Wp[g, 1], Wp[g + 1, 1], Wp[g + 2, 1], Wp[g + 3, 1]
    s0, s1, s2, s3 = Wp[g, 2], Wp[g + 1, 2], Wp[g + 2, 2], Wp[g + 3, 2]
    for t in range(n):
        d0, d1 = T[p0 + t] - T[m0 + t], T[p1 + t] - T[m1 + t]
        d2, d3 = T[p2 + t] - T[m2 + t], T[p3 + t] - T[m3 + t]
        a0[t] += d0 * u0 + d1 * u1 + d2 * u2 + d3 * u3
        a1[t] += d0 * v0 + d1 * v1 + d2 * v2 + d3 * v3
        a2[t] += d0 * s0 + d1 * s1 + d2 * s2 + d3 * s3


@njit(inline="always")
def _list4(T, d, w, g, st, cen, n, a0, a1, a2):
    """a += sum over 4 listed offsets of (T_{t+o} - T_t) w_o (d: offsets, w: (noff, 3) weights)."""
    c = st + cen
    e0, e1, e2, e3 = st + d[g], st + d[g + 1], st + d[g + 2], st + d[g + 3]
    u0, u1, u2, u3 = w[g, 0], w[g + 1, 0], w[g + 2, 0], w[g + 3, 0]
    v0, v1, v2, v3 = w[g, 1], w[g + 1, 1], w[g + 2, 1], w[g + 3, 1]
    s0, s1, s2, s3 = w[g, 2], w[g + 1, 2], w[g + 2, 2], w[g + 3, 2]
    for t in range(n):
        tc = T[c + t]
        d0, d1, d2, d3 = T[e0 + t] - tc, T[e1 + t] - tc, T[e2 + t] - tc, T[e3 + t] - tc
        a0[t] += d0 * u0 + d1 * u1 + d2 * u2 + d3 * u3
        a1[t] += d0 * v0 + d1 * v1 + d2 * v2 + d3 * v3
        a2[t] += d0 * s0 + d1 * s1 + d2 * s2 + d3 * s3


@njit(inline="always")
def _scalar4(F, d, w, g, st, cen, n, acc):
    """acc += sum over 4 offsets of (F_{t+o} - F_t) w_e (w: per-offset scalars)."""
    c = st + cen
    e0, e1, e2, e3 = st + d[g], st + d[g + 1], st + d[g + 2], st + d[g + 3]
    w0, w1, w2, w3 = w[g], w[g + 1], w[g + 2], w[g + 3]
    for t in range(n):
        fc = F[c + t]
        acc[t] += (F[e0 + t] - fc) * w0 + (F[e1 + t] - fc) * w1 + (F[e2 + t] - fc) * w2 + (F[e3 + t] - fc) * w3


@njit(inline="always")
def _anti4(F, P, M, w, g, st, n, acc):
    """acc += sum over 4 pairs of (F_{t+o} - F_{t-o}) w_o (one component)."""
    p0, p1, p2, p3 = st + P[g], st + P[g + 1], st + P[g + 2], st + P[g + 3]
    m0, m1, m2, m3 = st + M[g], st + M[g + 1], st + M[g + 2], st + M[g + 3]
    w0, w1, w2, w3 = w[g], w[g + 1], w[g + 2], w[g + 3]
    for t in range(n):
        acc[t] += (
            (F[p0 + t] - F[m0 + t]) * w0
            + (F[p1 + t] - F[m1 + t]) * w1
            + ((F[p2 + t] - F[m2 + t]) * w2 + (F[p3 + t] - F[m3 + t]) * w3)
        )


@njit(inline="always")
def _anti8(F, P, M, w, g, st, n, acc):
    """acc += sum over 8 pairs of (F_{t+o} - F_{t-o}) w_o (one component)."""
    p0, p1, p2, p3 = st + P[g], st + P[g + 1], st + P[g + 2], st + P[g + 3]
    p4, p5, p6, p7 = st + P[g + 4], st + P[g + 5], st + P[g + 6], st + P[g + 7]
    m0, m1, m2, m3 = st + M[g], st + M[g + 1], st + M[g + 2], st + M[g + 3]
    m4, m5, m6, m7 = st + M[g + 4], st + M[g + 5], st + M[g + 6], st + M[g + 7]
    w0, w1, w2, w3, w4, w5, w6, w7 = w[g], w[g + 1], w[g + 2], w[g + 3], w[g + 4], w[g + 5], w[g + 6], w[g + 7]
    for t in range(n):
        acc[t] += (
            ((F[p0 + t] - F[m0 + t]) * w0 + (F[p1 + t] - F[m1 + t]) * w1)
            + ((F[p2 + t] - F[m2 + t]) * w2 + (F[p3 + t] - F[m3 + t]) * w3)
            + ((F[p4 + t] - F[m4 + t]) * w4 + (F[p5 + t] - F[m5 + t]) * w5)
            + ((F[p6 + t] - F[m6 + t]) * w6 + (F[p7 + t] - F[m7 + t]) * w7)
        )


@njit(inline="always")
def _mirror4(T, P, M, w, g, st, cen, n, a_s, a_1, a_2):
    """Over 4 mirror pairs (:func:`_mirror`): a_s += A (T_{t+o} - T_{t+o'}), a_1, a_2 += S (T_{t+o} + T_{t+o'} - 2 T_t)."""
    c = st + cen
    p0, p1, p2, p3 = st + P[g], st + P[g + 1], st + P[g + 2], st + P[g + 3]
    m0, m1, m2, m3 = st + M[g], st + M[g + 1], st + M[g + 2], st + M[g + 3]
    u0, u1, u2, u3 = w[g, 0], w[g + 1, 0], w[g + 2, 0], w[g + 3, 0]
    v0, v1, v2, v3 = w[g, 1], w[g + 1, 1], w[g + 2, 1], w[g + 3, 1]
    s0, s1, s2, s3 = w[g, 2], w[g + 1, 2], w[g + 2, 2], w[g + 3, 2]
    for t in range(n):
        tc2 = 2.0 * T[c + t]
        x0, y0, x1, y1 = T[p0 + t], T[m0 + t], T[p1 + t], T[m1 + t]
        x2, y2, x3, y3 = T[p2 + t], T[m2 + t], T[p3 + t], T[m3 + t]
        d0, d1, d2, d3 = x0 - y0, x1 - y1, x2 - y2, x3 - y3
        e0, e1, e2, e3 = x0 + y0 - tc2, x1 + y1 - tc2, x2 + y2 - tc2, x3 + y3 - tc2
        a_s[t] += d0 * u0 + d1 * u1 + d2 * u2 + d3 * u3
        a_1[t] += e0 * v0 + e1 * v1 + e2 * v2 + e3 * v3
        a_2[t] += e0 * s0 + e1 * s1 + e2 * s2 + e3 * s3


@njit(inline="always")
def _list2(T, d, w, g, st, cen, n, a_1, a_2):
    """a_1, a_2 += sum over 4 listed offsets of (T_{t+o} - T_t) w_o (w: (noff, 2) weights)."""
    c = st + cen
    e0, e1, e2, e3 = st + d[g], st + d[g + 1], st + d[g + 2], st + d[g + 3]
    v0, v1, v2, v3 = w[g, 0], w[g + 1, 0], w[g + 2, 0], w[g + 3, 0]
    s0, s1, s2, s3 = w[g, 1], w[g + 1, 1], w[g + 2, 1], w[g + 3, 1]
    for t in range(n):
        tc = T[c + t]
        d0, d1, d2, d3 = T[e0 + t] - tc, T[e1 + t] - tc, T[e2 + t] - tc, T[e3 + t] - tc
        a_1[t] += d0 * v0 + d1 * v1 + d2 * v2 + d3 * v3
        a_2[t] += d0 * s0 + d1 * s1 + d2 * s2 + d3 * s3


@njit(parallel=True)
def _gradient_blocks(Tp, q, s, coef, conv_mode, blk, bg, tab, scratch):
    """The gradient pass (:func:`_gradient_pass`) on a frame's blocks of one class (:func:`_blocks`)."""
    pair_p, pair_m, pair_w, Wc, int_d, int_w, int_n = tab[2:9]
    nz_n, nz_d, nz_w = tab[12], tab[13], tab[14]
    m_r, rs, qrs, qis, lrs, lis, cen, interior = bg[0], bg[1], bg[2], bg[3], bg[4], bg[5], bg[7], bg[8]
    npair = len(pair_p)
    nconv = Wc.shape[3]
    for b in prange(blk.shape[0]):
        st, nr, ca, cb, qb, lb = blk[b, 0], blk[b, 1], blk[b, 2], blk[b, 3], blk[b, 4], blk[b, 5]
        live = blk[b, 6] == U(0)  # not all Dirichlet: the divergence reads its convection sum
        ncv = nconv if live else 0
        acc = scratch[numba.get_thread_id()]
        n = (nr - U(1)) * rs + m_r
        for c in range(3 + ncv):
            for t in range(n):
                acc[c, t] = 0.0
        a0, a1, a2 = acc[0], acc[1], acc[2]
        if ca == interior and cb == interior:
            for g in range(0, npair, 4):
                _pairs4(Tp, pair_p, pair_m, pair_w, g, st, n, a0, a1, a2)
            for c in range(ncv):
                for g in range(0, int_n[c], 4):
                    _scalar4(Tp, int_d[c], int_w[c], g, st, cen, n, acc[3 + c])
        elif tab[21][cb, ca] != U(0):  # the sweep axis's mirror pairs (_mirror)
            a_s, a_1, a_2 = acc[bg[9]], acc[bg[10]], acc[bg[11]]
            mp, mm, mw = tab[23][cb, ca], tab[24][cb, ca], tab[25][cb, ca]
            for g in range(0, tab[22][cb, ca], 4):
                _mirror4(Tp, mp, mm, mw, g, st, cen, n, a_s, a_1, a_2)
            sd, sw = tab[27][cb, ca], tab[28][cb, ca]
            for g in range(0, tab[26][cb, ca], 4):
                _list2(Tp, sd, sw, g, st, cen, n, a_1, a_2)
        else:
            gd, gw = tab[16][cb, ca], tab[17][cb, ca]
            for g in range(0, tab[15][cb, ca], 4):
                _list4(Tp, gd, gw, g, st, cen, n, a0, a1, a2)
        if ca != interior or cb != interior:
            for c in range(ncv):
                nzd, nzw = nz_d[cb, ca, c], nz_w[cb, ca, c]
                for g in range(0, nz_n[cb, ca, c], 4):
                    _scalar4(Tp, nzd, nzw, g, st, cen, n, acc[3 + c])
        for r in range(nr):
            pb = qb + r * qrs
            lr = lb + r * lrs
            o = r * rs
            for i in range(m_r):
                q[0, pb + i * qis] = a0[o + i]
                q[1, pb + i * qis] = a1[o + i]
                q[2, pb + i * qis] = a2[o + i]
            if not live:
                continue
            if conv_mode == 1:
                for i in range(m_r):
                    m = lr + i * lis
                    s[m] = coef[0, m] * a0[o + i] + coef[1, m] * a1[o + i] + coef[2, m] * a2[o + i]
            elif conv_mode == 2:
                for i in range(m_r):
                    m = lr + i * lis
                    v = 0.0
                    for c in range(nconv):
                        v += coef[c, m] * acc[3 + c, o + i]
                    s[m] = v


@njit(parallel=True)
def _divergence_blocks(q, kc, s, has_s, src, out, blk, bg, tab, scratch):
    """The divergence pass (:func:`_divergence_pass`) on a frame's blocks of one class; q of the frame.

    Blocks of Dirichlet particles only are skipped (their rows of F are zeroed after the passes).
    """
    cp, cm, cw = tab[9], tab[10], tab[11]
    m_r, rs, lrs, lis, cen, interior = bg[0], bg[1], bg[4], bg[5], bg[7], bg[8]
    npc = cp.shape[1]
    q0, q1, q2 = q[0], q[1], q[2]
    for b in prange(blk.shape[0]):
        if blk[b, 6] != U(0):
            continue
        st, nr, ca, cb, lb = blk[b, 0], blk[b, 1], blk[b, 2], blk[b, 3], blk[b, 5]
        acc = scratch[numba.get_thread_id(), 0]
        n = (nr - U(1)) * rs + m_r
        for t in range(n):
            acc[t] = 0.0
        if ca == interior and cb == interior:
            for g in range(0, npc, 8):
                _anti8(q0, cp[0], cm[0], cw[0], g, st, n, acc)
            for g in range(0, npc, 8):
                _anti8(q1, cp[1], cm[1], cw[1], g, st, n, acc)
            for g in range(0, npc, 8):
                _anti8(q2, cp[2], cm[2], cw[2], g, st, n, acc)
        elif tab[21][cb, ca] != U(0):  # the sweep axis's mirror pairs (_mirror)
            ap, am, aw = tab[30][cb, ca], tab[31][cb, ca], tab[32][cb, ca]
            for g in range(0, tab[29][cb, ca], 4):
                _anti4(q[bg[9]], ap, am, aw, g, st, n, acc)
            for k in range(2):
                qk = q[bg[10 + k]]
                yp, ym, yw = tab[34][cb, ca, k], tab[35][cb, ca, k], tab[36][cb, ca, k]
                for g in range(0, tab[33][cb, ca, k], 4):
                    _sym4(qk, yp, ym, yw, g, st, cen, n, acc)
                zd, zw = tab[38][cb, ca, k], tab[39][cb, ca, k]
                for g in range(0, tab[37][cb, ca, k], 4):
                    _scalar4(qk, zd, zw, g, st, cen, n, acc)
        else:
            cnt, dd, dw = tab[18][cb, ca], tab[19][cb, ca], tab[20][cb, ca]
            for g in range(0, cnt[0], 4):
                _scalar4(q0, dd[0], dw[0], g, st, cen, n, acc)
            for g in range(0, cnt[1], 4):
                _scalar4(q1, dd[1], dw[1], g, st, cen, n, acc)
            for g in range(0, cnt[2], 4):
                _scalar4(q2, dd[2], dw[2], g, st, cen, n, acc)
        for r in range(nr):
            lr = lb + r * lrs
            o = r * rs
            if has_s:
                for i in range(m_r):
                    m = lr + i * lis
                    out[m] = kc[m] * acc[o + i] + s[m]
            else:
                for i in range(m_r):
                    m = lr + i * lis
                    out[m] = kc[m] * acc[o + i]
            _add_source_run(src, out, lr, lis, m_r)


@njit(inline="always")
def _sym4(T, P, M, w, g, st, cen, n, acc):
    """acc += sum over 4 interior pairs of (T_{t+o} + T_{t-o} - 2 T_t) w_o (a symmetric column)."""
    c = st + cen
    p0, p1, p2, p3 = st + P[g], st + P[g + 1], st + P[g + 2], st + P[g + 3]
    m0, m1, m2, m3 = st + M[g], st + M[g + 1], st + M[g + 2], st + M[g + 3]
    w0, w1, w2, w3 = w[g], w[g + 1], w[g + 2], w[g + 3]
    for t in range(n):
        tc2 = 2.0 * T[c + t]
        acc[t] += (
            (T[p0 + t] + T[m0 + t] - tc2) * w0
            + (T[p1 + t] + T[m1 + t] - tc2) * w1
            + ((T[p2 + t] + T[m2 + t] - tc2) * w2 + (T[p3 + t] + T[m3 + t] - tc2) * w3)
        )


@njit(parallel=True)
def _sph_blocks(Tp, kc, coef, src, out, blk, bg, tab, scratch):
    """The one-pass schemes (:func:`_sph_pass`) on a frame's blocks of one class (:func:`_blocks`)."""
    W, pair_p, pair_m, pair_w = tab[1], tab[2], tab[3], tab[4]
    m_r, rs, lrs, lis, cen, interior = bg[0], bg[1], bg[4], bg[5], bg[7], bg[8]
    npair = len(pair_p)
    ncol = W.shape[3]
    for b in prange(blk.shape[0]):
        if blk[b, 6] != U(0):  # Dirichlet particles only
            continue
        st, nr, ca, cb, lb = blk[b, 0], blk[b, 1], blk[b, 2], blk[b, 3], blk[b, 5]
        acc = scratch[numba.get_thread_id()]
        n = (nr - U(1)) * rs + m_r
        for c in range(ncol):
            for t in range(n):
                acc[c, t] = 0.0
        if ca == interior and cb == interior:
            for g in range(0, npair, 4):
                _sym4(Tp, pair_p, pair_m, pair_w[:, 0], g, st, cen, n, acc[0])
            for c in range(1, ncol):
                for g in range(0, npair, 4):
                    _anti4(Tp, pair_p, pair_m, pair_w[:, c], g, st, n, acc[c])
        else:
            for c in range(ncol):
                ld, lw = tab[6][cb, ca, c], tab[7][cb, ca, c]
                for g in range(0, tab[5][cb, ca, c], 4):
                    _scalar4(Tp, ld, lw, g, st, cen, n, acc[c])
        for r in range(nr):
            lr = lb + r * lrs
            o = r * rs
            for i in range(m_r):
                m = lr + i * lis
                v = kc[m] * acc[0, o + i]
                for c in range(1, ncol):
                    v += coef[c - 1, m] * acc[c, o + i]
                out[m] = v
            _add_source_run(src, out, lr, lis, m_r)


@njit(parallel=True)
def _corner_gradient(T, q, s, coef, conv_mode, corners, conv, w, wc):
    """The gradient pass on the corner particles (:func:`_corners`): q_i and the convection sum s_i (T unpadded)."""
    ptr, col, _, pc, lat, _ = corners
    cptr, ccol = conv
    nconv = wc.shape[1]
    for r in prange(len(lat)):
        m = lat[r]
        tc = T[m]
        gx = gy = gz = 0.0
        for p in range(ptr[r], ptr[r + 1]):
            d = T[col[p]] - tc
            gx += d * w[p, 0]
            gy += d * w[p, 1]
            gz += d * w[p, 2]
        i = pc[r]
        q[0, i], q[1, i], q[2, i] = gx, gy, gz
        if conv_mode == 1:
            s[m] = coef[0, m] * gx + coef[1, m] * gy + coef[2, m] * gz
        elif conv_mode == 2:
            v = 0.0
            for k in range(nconv):
                a = 0.0
                for p in range(cptr[r], cptr[r + 1]):
                    a += (T[ccol[p]] - tc) * wc[p, k]
                v += coef[k, m] * a
            s[m] = v


@njit(parallel=True)
def _corner_divergence(q, kc, s, has_s, src, out, corners, w):
    """The divergence pass on the corner particles that are not Dirichlet particles."""
    ptr, _, col, pc, lat, live = corners
    for rr in prange(len(live)):
        r = live[rr]
        c, m = pc[r], lat[r]
        qx, qy, qz = q[0, c], q[1, c], q[2, c]
        acc = 0.0
        for p in range(ptr[r], ptr[r + 1]):
            j = col[p]
            acc += (q[0, j] - qx) * w[p, 0] + (q[1, j] - qy) * w[p, 1] + (q[2, j] - qz) * w[p, 2]
        out[m] = kc[m] * acc + (s[m] if has_s else 0.0) + _source_at(src, m)


@njit(parallel=True)
def _corner_sph(T, kc, coef, src, out, corners, w):
    """The one-pass schemes on the corner particles that are not Dirichlet particles (T unpadded)."""
    ptr, col, _, _, lat, live = corners
    ncol = w.shape[1]
    for rr in prange(len(live)):
        r = live[rr]
        m = lat[r]
        tc = T[m]
        v = 0.0
        for k in range(ncol):
            a = 0.0
            for p in range(ptr[r], ptr[r + 1]):
                a += (T[col[p]] - tc) * w[p, k]
            v += (kc[m] if k == 0 else coef[k - 1, m]) * a
        out[m] = v + _source_at(src, m)
