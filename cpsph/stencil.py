"""The class-stencil path: one stencil per lattice class instead of one weight list per particle.

On an unperturbed box lattice (spacing d0, particles on the faces, x fastest) the neighbourhood of a
particle, and with it every weight of METHOD.md section 2, depends only on its distance to each face,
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
(:func:`cpsph.operators._corrected_weights`, :func:`cpsph.operators.convection_weights`' modes,
:func:`cpsph.operators.sph_weights`), so both paths give the same numbers to round-off.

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
  moment gradient of :mod:`cpsph.taylor` (mirror planes, constraints and the degree of each row follow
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
round-off weights, see :func:`_component_pairs`). The particles near the x faces, whose class changes
along x, are swept along y in a transposed copy of the x-end columns (:func:`_frames`).
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numba
import numpy as np
from numba import prange

from . import operators as op
from . import taylor
from .case import ONE_PASS, Case, CaseError
from .config import njit
from .kernels import SUPPORT
from .particles import Particles
from .schemes import System, _boundaries, _source, coefficient

U = np.uint64


@dataclass(frozen=True)
class StencilNeighbours:
    """What the solver reads of :class:`cpsph.operators.Neighbours`: the counts, without the lists."""

    nnz: int  # neighbour pairs over the whole lattice (self excluded)
    N: int

    @property
    def mean(self) -> float:
        """Mean number of neighbours per particle, self included (the paper's count)."""
        return 1.0 + self.nnz / self.N


@dataclass
class StencilSystem:
    """``dT/dt = F(T, t)`` on a box lattice from per-class stencils; the interface of :class:`schemes.System`."""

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

    apply_dirichlet = System.apply_dirichlet
    homogeneous = System.homogeneous

    def rhs(self, T, t, out):
        """out <- F(T, t) for all particles (Dirichlet rows as computed; the integrator resets them)."""
        g, tb, w = self.geo, self.tables, self.work
        Tp, fr, ft = w["Tp"], g["frame"], g["frame_t"]
        _scatter(T, Tp, g["nx"], g["ny"], g["nz"], g["sx"], g["sy"], g["cen"])
        if ft is not None:
            _scatter_ends(T, w["Tt"], *g["ends"])
        if self.method in ONE_PASS:
            _sph_pass(Tp, self.kc, self.coef, out, fr, tb["tab"], w["scratch"])
            if ft is not None:
                _sph_pass(w["Tt"], self.kc, self.coef, out, ft, tb["tab_t"], w["scratch"])
        else:
            q, s = w["q"], w["s"]
            _gradient_pass(Tp, q, s, self.coef, self.conv_mode, fr, tb["tab"], w["scratch"])
            if ft is not None:
                _gradient_pass(w["Tt"], q, s, self.coef, self.conv_mode, ft, tb["tab_t"], w["scratch"])
            if len(self.neumann_idx):
                _project(w["neumann_pidx"], self.neumann_P, q)
            has_s = self.conv_mode > 0
            _divergence_pass(q, self.kc, s, has_s, out, fr, tb["tab"], w["scratch"])
            if ft is not None:
                _transpose_ends(q, w["qt"], *g["ends"])
                _divergence_pass(w["qt"], self.kc, s, has_s, out, ft, tb["tab_t"], w["scratch"])
        if self.source_fn is not None:
            out += self.source_fn(t)
        return out

    @property
    def table_bytes(self) -> int:
        """Bytes of the per-class tables (independent of N)."""
        return sum(a.nbytes for a in _arrays(self.tables))

    @property
    def field_bytes(self) -> int:
        """Bytes of the per-particle arrays the step reads or writes (padded fields included)."""
        return (
            sum(a.nbytes for a in _arrays(self.work) if a is not self.work["scratch"])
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


def stencil_radius(h_over_d0: float) -> int:
    """Largest integer offset (in spacings) inside the support ``SUPPORT * h``."""
    return int(np.floor(SUPPORT * h_over_d0 * (1 - 1e-12)))


def applies(particles: Particles, h_factor: float = 1.1) -> bool:
    """Whether "auto" takes this path: an unperturbed lattice with ``4R + 1`` particles or more on every axis."""
    shape = particles.lattice_shape
    return shape is not None and min(shape) >= 4 * stencil_radius(h_factor) + 1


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
    rho, c, k = (coefficient(case, name, x) for name in ("rho", "c", "k"))
    rho_c = rho * c
    kc = k / rho_c
    if case.k.is_constant:
        a = None
    else:
        a = np.column_stack([case.k.diff(ax).fn(x[:, 0], x[:, 1], x[:, 2]) / rho_c for ax in "xyz"])
        if not np.all(np.isfinite(a)):
            raise CaseError("material.k", "its gradient is not finite at every particle")

    system = StencilSystem(case.method, len(x), shape, R, kc, h=h)
    tables = {}
    if case.method == "sph":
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
    elif case.method in taylor.METHODS:
        mini = _mini_lattice(xm, d0, m)
        try:
            wt, _, _ = taylor.moment_weights(xm, nb, Vm, h, *taylor.row_data(case, mini, case.method))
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
        if a is not None and case.method == "fo-ssph":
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
        system.coef = np.ascontiguousarray(np.array(coefs)) if coefs else np.zeros((0, 1))
        tables["Wc"] = dense(np.column_stack(conv_cols)) if conv_cols else np.zeros((1, 1, 1, 0, 1))

    # lattice geometry: padded strides, per-axis classes, x segments, corner-based offsets
    sx, sy = nx + 2 * R, (nx + 2 * R) * (ny + 2 * R)
    npad = sy * (nz + 2 * R)
    cen = R * sy + R * sx + R
    deltas = np.full(noff, cen, dtype=U)
    deltas[: len(offs)] = (offs[:, 2] + R) * sy + (offs[:, 1] + R) * sx + (offs[:, 0] + R)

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
    pair_p, pair_m = np.full(npair, cen, dtype=U), np.full(npair, cen, dtype=U)
    pair_p[: len(half)], pair_m[: len(half)] = deltas[half], deltas[neg]
    pair_w = np.zeros((npair, pw.shape[1]))
    pair_w[: len(half)] = pw
    tables["pairs"] = (pair_p, pair_m, pair_w)
    if case.method not in ONE_PASS:
        tables["pairs_div"] = _component_pairs(pair_p[: len(half)], pair_m[: len(half)], pw, cen)
    if case.method not in ONE_PASS:
        Wc = tables["Wc"]
        ncol = Wc.shape[3]
        int_n = np.zeros(ncol, dtype=U)
        int_d = np.full((ncol, noff), cen, dtype=U)
        int_w = np.zeros((ncol, noff))
        if interior:
            for col in range(ncol):
                nz_ = np.flatnonzero(Wc[L, L, :, col, L])
                int_n[col] = -(-len(nz_) // 4) * 4
                int_d[col, : len(nz_)] = deltas[nz_]
                int_w[col, : len(nz_)] = Wc[L, L, nz_, col, L]
        tables.update(int_d=int_d, int_w=int_w, int_n=int_n)
    system.tables = tables

    # neighbour count over the whole lattice: per-class counts times class multiplicities
    counts = np.bincount(row, minlength=len(xm)).reshape(m[2], m[1], m[0])
    nnz = int(np.einsum("kji,i,j,k->", counts, mult_x, mult_y, mult_z))
    system.neighbours = StencilNeighbours(nnz, len(x))

    _boundaries(system, case, particles)
    _source(system, case, x, rho_c)
    ncol_max = max(W.shape[3], 3 + (tables["Wc"].shape[3] if "Wc" in tables else 0))
    work = dict(
        Tp=np.zeros(npad),
        scratch=np.zeros((numba.config.NUMBA_NUM_THREADS, ncol_max, max(nx, ny))),
    )
    _frames(system, offs, seg, L, M, npad)
    if case.method not in ONE_PASS:
        work["q"] = np.zeros((3, npad))
        if system.geo["frame_t"] is not None:
            work["qt"] = np.zeros((3, system.geo["ends"][-1]))
        work["s"] = np.zeros(len(x) if system.conv_mode else 1)
        idx = system.neumann_idx
        i, j, kk = idx % nx, (idx // nx) % ny, idx // (nx * ny)
        work["neumann_pidx"] = ((kk + R) * sy + (j + R) * sx + (i + R)).astype(U)
    if system.geo["frame_t"] is not None:
        work["Tt"] = np.zeros(system.geo["ends"][-1])
    system.work = work
    return system


def _component_pairs(pair_p, pair_m, pw, cen, rtol=1e-12):
    """Per component alpha, the interior pairs with ``w_o^alpha != 0``: the divergence's pair lists.

    On the interior ``A`` is isotropic, so ``w_o^alpha`` is ``V W(|o|) o_alpha / A`` and vanishes for the
    18 pairs with ``o_alpha = 0``; the computed weights there are round-off (``|w| < 1e-16`` against
    ``max |w| = 2.2``; the smallest genuine weight is ``2e-6``). Dropping them saves a quarter of the
    divergence's loads and flops: ``(q_{i+o}^alpha - q_{i-o}^alpha) w_o^alpha`` over 3 x 55 pair terms
    instead of 3 x 73. Each list is padded to whole groups of 4 (zero weight, the centre as both ends).
    """
    keep = [np.flatnonzero(np.abs(pw[:, a]) > rtol * np.abs(pw[:, a]).max()) for a in range(3)]
    npc = max(-(-len(k) // 4) * 4 for k in keep)
    P, Mm, Wd = np.full((3, npc), cen, dtype=U), np.full((3, npc), cen, dtype=U), np.zeros((3, npc))
    for a, k in enumerate(keep):
        P[a, : len(k)], Mm[a, : len(k)], Wd[a, : len(k)] = pair_p[k], pair_m[k], pw[k, a]
    return P, Mm, Wd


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
    tail = (tb["Wc"], tb["int_d"], tb["int_w"], tb["int_n"], *tb["pairs_div"]) if "Wc" in tb else ()
    tb["tab"] = (g["deltas"], W, *tb["pairs"], *tail)
    g["frame_t"] = None
    if not ends:
        return
    B = L + 2 * R  # columns of one x-end block: x' in [-R, L + R) on the left, [nx - L - R, nx + R) on the right
    sxt = ny + 2 * R
    syt = 2 * B * sxt
    npad_t = syt * (nz + 2 * R)
    cen_t = R * syt + R * sxt + R
    deltas_t = np.full(len(g["deltas"]), cen_t, dtype=U)
    deltas_t[: len(offs)] = (offs[:, 2] + R) * syt + (offs[:, 0] + R) * sxt + (offs[:, 1] + R)
    jt = np.arange(2 * L)
    col = np.where(jt < L, jt, nx - 2 * L + jt)  # the lattice x of each transposed row
    cls_t = np.where(jt < L, jt, jt + 1).astype(U)  # x classes 0..L-1 and L+1..M-1
    irow = np.where(jt < L, jt, B + jt - L).astype(U) * U(sxt)
    if ny > M:
        seg_y = ([0, L, ny - L], [L, ny - L, ny], [0, L, L + 1], [False, True, False])
    else:
        seg_y = ([0], [ny], [0], [False])
    seg_y = tuple(np.array(a, dtype) for a, dtype in zip(seg_y, (U, U, U, np.bool_), strict=True))
    g["frame_t"] = (
        U(ny), U(2 * L), U(nz), U(sxt), U(syt), U(cen_t), cls_t, g["cls_z"], U(M + 1), *seg_y,
        irow, col.astype(U) + U(cen), col.astype(U), np.array([sy, sx, nx * ny, nx, 0, ny], U),
    )  # fmt: skip
    g["ends"] = (U(nx), U(ny), U(nz), U(sx), U(sy), U(cen), U(sxt), U(syt), U(R), U(L), U(B), npad_t)

    def transposed(a):
        return np.ascontiguousarray(a.transpose(0, 4, 2, 3, 1))  # [cz, cy, o, col, cx] -> [cz, cx, o, col, cy]

    no_pairs = (empty.reshape(0, 0), empty.reshape(0, 0), np.zeros((0, 0)))
    tail_t = (transposed(tb["Wc"]), empty.reshape(0, 0), np.zeros((0, 0)), empty, *no_pairs) if "Wc" in tb else ()
    pairs_t = (empty, empty, np.zeros((0, W.shape[3])))  # no interior rows in this frame
    tb["tab_t"] = (deltas_t, transposed(W), *pairs_t, *tail_t)


# ---- the passes ---------------------------------------------------------------------------------------
# Offsets and pairs come in groups of 4 (padded with zero weights): one sweep along the row accumulates
# four of them, which halves the accumulator traffic of one sweep per offset.


@njit(parallel=True)
def _scatter(T, Tp, nx, ny, nz, sx, sy, cen):
    """Tp[padded(i)] = T[i] (the pad stays zero)."""
    for rr in prange(ny * nz):
        r = U(rr)
        k = r // ny
        j = r - k * ny
        b = k * sy + j * sx + cen
        g = r * nx
        for i in range(nx):
            Tp[b + i] = T[g + i]


@njit(parallel=True)
def _scatter_ends(T, Tt, nx, ny, nz, sx, sy, cen, sxt, syt, R, L, B, npad_t):
    """Tt <- the x-end columns of T, y innermost (:func:`_frames`; pad columns and planes stay zero)."""
    for kk in prange(nz):
        k = U(kk)
        for p in range(2 * B):
            xs = np.int64(p) - np.int64(R) if p < B else np.int64(nx - L - R) + np.int64(p - B)
            if xs < 0 or xs >= np.int64(nx):
                continue
            src = k * nx * ny + U(xs)
            dst = (k + R) * syt + U(p) * sxt + R
            for j in range(ny):
                Tt[dst + j] = T[src + j * nx]


@njit(parallel=True)
def _transpose_ends(q, qt, nx, ny, nz, sx, sy, cen, sxt, syt, R, L, B, npad_t):
    """qt <- the x-end columns of the padded q, y innermost (the divergence's input in the transposed frame)."""
    for kk in prange(nz):
        k = U(kk)
        for p in range(2 * B):
            xs = np.int64(p) - np.int64(R) if p < B else np.int64(nx - L - R) + np.int64(p - B)
            if xs < 0 or xs >= np.int64(nx):
                continue
            src = k * sy + U(xs) + cen
            dst = (k + R) * syt + U(p) * sxt + R
            for a in range(3):
                for j in range(ny):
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
def _col_group4(F, d, w, g, base, cen, lo, hi, acc):
    """acc[i] += sum_{e=g..g+3} (F_{i+o_e} - F_i) w_e on a row segment of one class (w: per-offset scalars)."""
    C = F[base + cen :]
    A0, A1, A2, A3 = F[base + d[g] :], F[base + d[g + 1] :], F[base + d[g + 2] :], F[base + d[g + 3] :]
    w0, w1, w2, w3 = w[g], w[g + 1], w[g + 2], w[g + 3]
    for i in range(lo, hi):
        c = C[i]
        acc[i] += (A0[i] - c) * w0 + (A1[i] - c) * w1 + (A2[i] - c) * w2 + (A3[i] - c) * w3


@njit(inline="always")
def _grad_group4(T, P, M, Wp, g, base, lo, hi, a0, a1, a2):
    """Interior gradient: a += sum over 4 pairs of (T_{i+o} - T_{i-o}) w_o (P, M: corner offsets of +o, -o)."""
    A0, B0 = T[base + P[g] :], T[base + M[g] :]
    A1, B1 = T[base + P[g + 1] :], T[base + M[g + 1] :]
    A2, B2 = T[base + P[g + 2] :], T[base + M[g + 2] :]
    A3, B3 = T[base + P[g + 3] :], T[base + M[g + 3] :]
    u0, u1, u2, u3 = Wp[g, 0], Wp[g + 1, 0], Wp[g + 2, 0], Wp[g + 3, 0]
    v0, v1, v2, v3 = Wp[g, 1], Wp[g + 1, 1], Wp[g + 2, 1], Wp[g + 3, 1]
    s0, s1, s2, s3 = Wp[g, 2], Wp[g + 1, 2], Wp[g + 2, 2], Wp[g + 3, 2]
    for i in range(lo, hi):
        d0, d1, d2, d3 = A0[i] - B0[i], A1[i] - B1[i], A2[i] - B2[i], A3[i] - B3[i]
        a0[i] += d0 * u0 + d1 * u1 + d2 * u2 + d3 * u3
        a1[i] += d0 * v0 + d1 * v1 + d2 * v2 + d3 * v3
        a2[i] += d0 * s0 + d1 * s1 + d2 * s2 + d3 * s3


@njit(inline="always")
def _grad_dense4(T, deltas, W, cz, cy, wc, g, base, cen, lo, hi, a0, a1, a2):
    """Gradient on a row segment of one class: a += sum over 4 offsets of (T_{i+o} - T_i) w_o."""
    C = T[base + cen :]
    A0, A1, A2, A3 = (
        T[base + deltas[g] :],
        T[base + deltas[g + 1] :],
        T[base + deltas[g + 2] :],
        T[base + deltas[g + 3] :],
    )
    u0, u1, u2, u3 = W[cz, cy, g, 0, wc], W[cz, cy, g + 1, 0, wc], W[cz, cy, g + 2, 0, wc], W[cz, cy, g + 3, 0, wc]
    v0, v1, v2, v3 = W[cz, cy, g, 1, wc], W[cz, cy, g + 1, 1, wc], W[cz, cy, g + 2, 1, wc], W[cz, cy, g + 3, 1, wc]
    s0, s1, s2, s3 = W[cz, cy, g, 2, wc], W[cz, cy, g + 1, 2, wc], W[cz, cy, g + 2, 2, wc], W[cz, cy, g + 3, 2, wc]
    for i in range(lo, hi):
        c = C[i]
        d0, d1, d2, d3 = A0[i] - c, A1[i] - c, A2[i] - c, A3[i] - c
        a0[i] += d0 * u0 + d1 * u1 + d2 * u2 + d3 * u3
        a1[i] += d0 * v0 + d1 * v1 + d2 * v2 + d3 * v3
        a2[i] += d0 * s0 + d1 * s1 + d2 * s2 + d3 * s3


@njit(inline="always")
def _grad_vary4(T, deltas, W, cz, cy, wlo, g, base, cen, lo, hi, a0, a1, a2):
    """Gradient on a row segment whose class changes with i (the x-ends): 4 offsets per sweep."""
    C = T[base + cen :]
    A0, A1, A2, A3 = (
        T[base + deltas[g] :],
        T[base + deltas[g + 1] :],
        T[base + deltas[g + 2] :],
        T[base + deltas[g + 3] :],
    )
    W0, W1, W2, W3 = W[cz, cy, g], W[cz, cy, g + 1], W[cz, cy, g + 2], W[cz, cy, g + 3]
    for i in range(lo, hi):
        c = C[i]
        x = wlo + (i - lo)
        d0, d1, d2, d3 = A0[i] - c, A1[i] - c, A2[i] - c, A3[i] - c
        a0[i] += d0 * W0[0, x] + d1 * W1[0, x] + d2 * W2[0, x] + d3 * W3[0, x]
        a1[i] += d0 * W0[1, x] + d1 * W1[1, x] + d2 * W2[1, x] + d3 * W3[1, x]
        a2[i] += d0 * W0[2, x] + d1 * W1[2, x] + d2 * W2[2, x] + d3 * W3[2, x]


@njit(inline="always")
def _div_vary4(q0, q1, q2, deltas, W, cz, cy, wlo, g, base, cen, lo, hi, acc):
    """Divergence on a row segment whose class changes with i (the x-ends): 4 offsets per sweep."""
    for e in range(4):
        d = deltas[g + e]
        X, Y, Z = q0[base + d :], q1[base + d :], q2[base + d :]
        cx_, cy_, cz_ = q0[base + cen :], q1[base + cen :], q2[base + cen :]
        We = W[cz, cy, g + e]
        for i in range(lo, hi):
            x = wlo + (i - lo)
            acc[i] += (X[i] - cx_[i]) * We[0, x] + (Y[i] - cy_[i]) * We[1, x] + (Z[i] - cz_[i]) * We[2, x]


@njit(parallel=True)
def _gradient_pass(Tp, q, s, coef, conv_mode, fr, tab, scratch):
    """q_i = sum_o (T_{i+o} - T_i) w_o and the convection sum s_i (first pass of the two-pass schemes).

    ``fr`` is one frame (:func:`_frame`: the rows, their x segments, where each row's results go), ``Tp`` the
    padded field of that frame and ``tab`` its tables; q and s are the x-fastest arrays of the lattice.
    """
    nx, ny, nz, sx, sy, cen, cls_y, cls_z, interior, seg_lo, seg_hi, seg_w, seg_const, irow, orow, grow, omap = fr
    deltas, W, pair_p, pair_m, pair_w, Wc, int_d, int_w, int_n = tab[:9]
    osy, os, gz, gs, wlo_, whi_ = omap[0], omap[1], omap[2], omap[3], omap[4], omap[5]
    noff = len(deltas)
    npair = len(pair_p)
    nconv = Wc.shape[3]
    for rr in prange(ny * nz):
        r = U(rr)
        acc = scratch[numba.get_thread_id()]
        k = r // ny
        j = r - k * ny
        cy, cz = cls_y[j], cls_z[k]
        base = k * sy + irow[j]
        a0, a1, a2 = acc[0], acc[1], acc[2]
        for c in range(3 + nconv):
            acc[c, :] = 0.0
        inner = cy == interior and cz == interior
        for sg in range(len(seg_lo)):
            lo, hi, wlo, const = seg_lo[sg], seg_hi[sg], seg_w[sg], seg_const[sg]
            if const and inner:
                for g in range(0, npair, 4):
                    _grad_group4(Tp, pair_p, pair_m, pair_w, g, base, lo, hi, a0, a1, a2)
                for c in range(nconv):
                    for g in range(0, int_n[c], 4):
                        _col_group4(Tp, int_d[c], int_w[c], g, base, cen, lo, hi, acc[3 + c])
            elif const:
                for g in range(0, noff, 4):
                    _grad_dense4(Tp, deltas, W, cz, cy, wlo, g, base, cen, lo, hi, a0, a1, a2)
                for c in range(nconv):
                    wcol = Wc[cz, cy, :, c, wlo]
                    for g in range(0, noff, 4):
                        _col_group4(Tp, deltas, wcol, g, base, cen, lo, hi, acc[3 + c])
            else:
                for g in range(0, noff, 4):
                    _grad_vary4(Tp, deltas, W, cz, cy, wlo, g, base, cen, lo, hi, a0, a1, a2)
                for o in range(noff):
                    for c in range(nconv):
                        _col_varying(Tp, Wc, cz, cy, o, c, deltas[o], cen, base, lo, hi, wlo, acc[3 + c])
        pb = k * osy + orow[j]
        g = k * gz + grow[j]
        for i in range(wlo_, whi_):
            q[0, pb + i * os] = a0[i]
            q[1, pb + i * os] = a1[i]
            q[2, pb + i * os] = a2[i]
        if conv_mode == 1:  # central: a_i . q_i (before the Neumann projection, as the general path)
            for i in range(wlo_, whi_):
                m = g + i * gs
                s[m] = coef[0, m] * a0[i] + coef[1, m] * a1[i] + coef[2, m] * a2[i]
        elif conv_mode == 2:
            for i in range(wlo_, whi_):
                m = g + i * gs
                v = 0.0
                for c in range(nconv):
                    v += coef[c, m] * acc[3 + c, i]
                s[m] = v


@njit(inline="always")
def _anti_group4(F, P, M, w, g, base, lo, hi, acc):
    """Interior, one component: acc += sum over 4 pairs of (F_{i+o} - F_{i-o}) w_o (P, M: corner offsets)."""
    A0, B0, A1, B1 = F[base + P[g] :], F[base + M[g] :], F[base + P[g + 1] :], F[base + M[g + 1] :]
    A2, B2, A3, B3 = F[base + P[g + 2] :], F[base + M[g + 2] :], F[base + P[g + 3] :], F[base + M[g + 3] :]
    w0, w1, w2, w3 = w[g], w[g + 1], w[g + 2], w[g + 3]
    for i in range(lo, hi):
        acc[i] += (A0[i] - B0[i]) * w0 + (A1[i] - B1[i]) * w1 + (A2[i] - B2[i]) * w2 + (A3[i] - B3[i]) * w3


@njit(inline="always")
def _div_dense4(q0, q1, q2, deltas, W, cz, cy, wc, g, base, cen, lo, hi, acc):
    """Divergence on a row segment of one class: acc += sum over 4 offsets of (q_{i+o} - q_i) . w_o."""
    cx_, cy_, cz_ = q0[base + cen :], q1[base + cen :], q2[base + cen :]
    d0, d1, d2, d3 = deltas[g], deltas[g + 1], deltas[g + 2], deltas[g + 3]
    X0, Y0, Z0 = q0[base + d0 :], q1[base + d0 :], q2[base + d0 :]
    X1, Y1, Z1 = q0[base + d1 :], q1[base + d1 :], q2[base + d1 :]
    X2, Y2, Z2 = q0[base + d2 :], q1[base + d2 :], q2[base + d2 :]
    X3, Y3, Z3 = q0[base + d3 :], q1[base + d3 :], q2[base + d3 :]
    u0, u1, u2, u3 = W[cz, cy, g, 0, wc], W[cz, cy, g + 1, 0, wc], W[cz, cy, g + 2, 0, wc], W[cz, cy, g + 3, 0, wc]
    v0, v1, v2, v3 = W[cz, cy, g, 1, wc], W[cz, cy, g + 1, 1, wc], W[cz, cy, g + 2, 1, wc], W[cz, cy, g + 3, 1, wc]
    s0, s1, s2, s3 = W[cz, cy, g, 2, wc], W[cz, cy, g + 1, 2, wc], W[cz, cy, g + 2, 2, wc], W[cz, cy, g + 3, 2, wc]
    for i in range(lo, hi):
        a, b, c = cx_[i], cy_[i], cz_[i]
        acc[i] += (
            (X0[i] - a) * u0 + (Y0[i] - b) * v0 + (Z0[i] - c) * s0
            + (X1[i] - a) * u1 + (Y1[i] - b) * v1 + (Z1[i] - c) * s1
            + (X2[i] - a) * u2 + (Y2[i] - b) * v2 + (Z2[i] - c) * s2
            + (X3[i] - a) * u3 + (Y3[i] - b) * v3 + (Z3[i] - c) * s3
        )  # fmt: skip


@njit(parallel=True)
def _divergence_pass(q, kc, s, has_s, out, fr, tab, scratch):
    """out_i = kc_i sum_o (q_{i+o} - q_i) . w_o + s_i (second pass of the two-pass Laplacian); q of the frame."""
    nx, ny, nz, sx, sy, cen, cls_y, cls_z, interior, seg_lo, seg_hi, seg_w, seg_const, irow, orow, grow, omap = fr
    deltas, W, cp, cm, cw = tab[0], tab[1], tab[9], tab[10], tab[11]
    gz, gs, wlo_, whi_ = omap[2], omap[3], omap[4], omap[5]
    noff = len(deltas)
    npc = cp.shape[1]
    q0, q1, q2 = q[0], q[1], q[2]
    for rr in prange(ny * nz):
        r = U(rr)
        acc = scratch[numba.get_thread_id(), 0]
        k = r // ny
        j = r - k * ny
        cy, cz = cls_y[j], cls_z[k]
        base = k * sy + irow[j]
        acc[:] = 0.0
        inner = cy == interior and cz == interior
        for sg in range(len(seg_lo)):
            lo, hi, wlo, const = seg_lo[sg], seg_hi[sg], seg_w[sg], seg_const[sg]
            if const and inner:
                for g in range(0, npc, 4):
                    _anti_group4(q0, cp[0], cm[0], cw[0], g, base, lo, hi, acc)
                for g in range(0, npc, 4):
                    _anti_group4(q1, cp[1], cm[1], cw[1], g, base, lo, hi, acc)
                for g in range(0, npc, 4):
                    _anti_group4(q2, cp[2], cm[2], cw[2], g, base, lo, hi, acc)
            elif const:
                for g in range(0, noff, 4):
                    _div_dense4(q0, q1, q2, deltas, W, cz, cy, wlo, g, base, cen, lo, hi, acc)
            else:
                for g in range(0, noff, 4):
                    _div_vary4(q0, q1, q2, deltas, W, cz, cy, wlo, g, base, cen, lo, hi, acc)
        g = k * gz + grow[j]
        if has_s:
            for i in range(wlo_, whi_):
                m = g + i * gs
                out[m] = kc[m] * acc[i] + s[m]
        else:
            for i in range(wlo_, whi_):
                m = g + i * gs
                out[m] = kc[m] * acc[i]


@njit(parallel=True)
def _sph_pass(Tp, kc, coef, out, fr, tab, scratch):
    """out_i = kc_i sum_o (T_{i+o} - T_i) L_o + sum_c coef[c-1]_i sum_o (T_{i+o} - T_i) W_c,o (one pass: sph, taylor2, taylor4).

    Any number of columns: ``tab[1]`` (the "sph" table W) has column 0 symmetric on the interior (the
    Brookshaw weight, scaled by kc) and columns 1.. antisymmetric there (scaled by ``coef[c - 1]``).
    """
    nx, ny, nz, sx, sy, cen, cls_y, cls_z, interior, seg_lo, seg_hi, seg_w, seg_const, irow, orow, grow, omap = fr
    deltas, W, pair_p, pair_m, pair_w = tab[0], tab[1], tab[2], tab[3], tab[4]
    gz, gs, wlo_, whi_ = omap[2], omap[3], omap[4], omap[5]
    noff = len(deltas)
    npair = len(pair_p)
    ncol = W.shape[3]
    for rr in prange(ny * nz):
        r = U(rr)
        acc = scratch[numba.get_thread_id()]
        k = r // ny
        j = r - k * ny
        cy, cz = cls_y[j], cls_z[k]
        base = k * sy + irow[j]
        bc = base + cen
        for c in range(ncol):
            acc[c, :] = 0.0
        a0 = acc[0]
        inner = cy == interior and cz == interior
        for sg in range(len(seg_lo)):
            lo, hi, wlo, const = seg_lo[sg], seg_hi[sg], seg_w[sg], seg_const[sg]
            if const and inner:
                for p in range(npair):
                    bp, bm = base + pair_p[p], base + pair_m[p]
                    w = pair_w[p, 0]
                    for i in range(lo, hi):
                        a0[i] += (Tp[bp + i] + Tp[bm + i] - 2.0 * Tp[bc + i]) * w
                    for c in range(1, ncol):
                        ac = acc[c]
                        w = pair_w[p, c]
                        for i in range(lo, hi):
                            ac[i] += (Tp[bp + i] - Tp[bm + i]) * w
            elif const:
                for c in range(ncol):
                    wcol = W[cz, cy, :, c, wlo]
                    for g in range(0, noff, 4):
                        _col_group4(Tp, deltas, wcol, g, base, cen, lo, hi, acc[c])
            else:
                for o in range(noff):
                    for c in range(ncol):
                        _col_varying(Tp, W, cz, cy, o, c, deltas[o], cen, base, lo, hi, wlo, acc[c])
        g = k * gz + grow[j]
        for i in range(wlo_, whi_):
            m = g + i * gs
            v = kc[m] * a0[i]
            for c in range(1, ncol):
                v += coef[c - 1, m] * acc[c, i]
            out[m] = v
