"""The per-class weight tables: weights from a small lattice, then the lists and pairs the passes sum over.

:func:`class_weights` builds every weight of a class from the matching particle of a small
``m_x x m_y x m_z`` lattice (``m = min(n, 4R + 1)`` per axis) by the general path's builders, as dense
tables ``W[cz, cy, o, col, cx]``. :func:`interior_tables` takes the interior class's antisymmetric pairs
and lists; :func:`frame_tables` gives one frame (its layout of the tables and its padded deltas) the
records its passes read (:class:`~.records.SphTables`, :class:`~.records.TwoPassTables`), with the per-class
lists (:func:`_lists`, :func:`_nonzero`) and the mirror pairs of the blocks' sweep axis (:func:`_mirror`).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from ...discretise import operators as op
from ...discretise import taylor
from ...discretise.kernels import SUPPORT, stencil_radius
from ...discretise.particles import Particles
from ...discretise.patches import closures
from ...errors import CaseError
from ...problem.case import Case
from ...schemes import scheme
from .records import DivergenceTables, GradientTables, Interior, Lists, Mirror, SphTables, TwoPassTables

U = np.uint64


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


@dataclass(frozen=True)
class ClassWeights:
    """The dense per-class tables of a case and what goes with them (set-up only; no kernel reads this)."""

    W: np.ndarray  # (mz, my, noff, ncol, mx): gradient (3 columns) or the one-pass columns
    Wc: np.ndarray | None  # (mz, my, noff, nconv, mx) convection columns (two-pass schemes), else None
    kinds: list  # per column of W: "sym" or "anti" on the interior
    coef: np.ndarray  # (ncoef, N) per-particle multipliers of the columns (or (0, 1))
    conv_mode: int  # 0 none, 1 central (a . q), 2 one-sided columns
    counts: np.ndarray  # (mz, my, mx) neighbours per class (self excluded)
    lut: np.ndarray  # (2R + 1,) * 3 offset (ox, oy, oz) + R -> its index in ``offs`` (-1 outside)


def class_weights(case: Case, particles: Particles, offs, R, a) -> ClassWeights:
    """Every weight of every class from the small lattice, by the same builders as the general path.

    ``a`` is ``grad k / (rho c)`` on the particles (None for constant k, :func:`cpsph.system.boundary.material`).
    """
    shape = particles.lattice_shape
    d0 = particles.d0
    h = case.h_factor * d0
    M = 4 * R + 1  # classes per long axis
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

    sch = scheme(case.method)
    conv_mode, Wc = 0, None
    if sch.weights == "kernel":
        cols = [op.sph_weights(xm, nb, Vm, h, np.ones(len(xm)), np.zeros((len(xm), 3)))]
        kinds = ["sym"]
        if a is not None:
            for ax in range(3):
                e = np.zeros((len(xm), 3))
                e[:, ax] = 1.0
                cols.append(op.sph_weights(xm, nb, Vm, h, np.zeros(len(xm)), e))
                kinds.append("anti")
            coef = np.ascontiguousarray(a.T)
        else:
            coef = np.zeros((0, 1))
        W = dense(np.column_stack(cols))
    elif sch.weights == "moment":
        mini = _mini_lattice(xm, d0, m)
        try:
            closure = closures(case, mini, from_case=True)
            wt, _, _ = taylor.moment_weights(xm, nb, Vm, h, *taylor.row_data(case, mini, sch.degree, closure=closure))
        except ValueError as exc:
            raise CaseError("particles", str(exc)) from None
        kinds = ["sym"] + (["anti"] * 3 if a is not None else [])
        coef = np.ascontiguousarray(a.T) if a is not None else np.zeros((0, 1))
        W = dense(wt[:, : len(kinds)])
    else:
        wm, ok = op._corrected_weights(nb.indptr, nb.indices, xm, Vm, h, -1, np.ones(len(xm)))
        if not ok.all():
            raise CaseError(
                "particles", f"{np.count_nonzero(~ok)} particles have too few neighbours for the corrected gradient"
            )
        kinds = ["anti"] * 3
        W = dense(wm)
        conv_cols, coefs = [], []
        if a is not None and sch.convection == "central":
            conv_mode = 1
            coefs = [a[:, ax] for ax in range(3)]
        elif a is not None:
            conv_mode = 2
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
        coef = np.ascontiguousarray(np.array(coefs)) if coefs else np.zeros((0, 1))
        Wc = dense(np.column_stack(conv_cols)) if conv_cols else np.zeros((1, 1, 1, 0, 1))
    counts = np.bincount(row, minlength=len(xm)).reshape(m[2], m[1], m[0])
    return ClassWeights(W, Wc, kinds, coef, conv_mode, counts, lut)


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


def interior_tables(cw: ClassWeights, offs, R, deltas, cen, interior, two_pass) -> Interior:
    """The interior class's pairs ``w_{-o} = -w_o`` (gradient, kernel gradient), ``L_{-o} = L_o`` (Brookshaw)
    and, for the two-pass schemes, the divergence's component pairs and the convection columns' lists.

    ``deltas``, ``cen``: the x frame's padded deltas and centre; ``interior``: whether the interior class
    occurs (every axis longer than ``4R``); without it the weights are zero (no row sums over them).
    """
    L = 2 * R
    lut = cw.lut
    key = offs[:, 2] * (2 * R + 1) ** 2 + offs[:, 1] * (2 * R + 1) + offs[:, 0]
    half = np.flatnonzero(key > 0)
    neg = lut[-offs[half, 0] + R, -offs[half, 1] + R, -offs[half, 2] + R]
    W = cw.W
    if interior:
        Wi = W[L, L, :, :, L]
        pw = np.column_stack(
            [0.5 * (Wi[half, col] - Wi[neg, col]) if kind == "anti" else 0.5 * (Wi[half, col] + Wi[neg, col])
             for col, kind in enumerate(cw.kinds)]
        )  # fmt: skip
    else:
        pw = np.zeros((len(half), W.shape[3]))
    npair = -(-len(half) // 4) * 4
    pair_p, pair_m = np.full(npair, cen, dtype=U), np.full(npair, cen, dtype=U)
    pair_p[: len(half)], pair_m[: len(half)] = deltas[half], deltas[neg]
    pair_w = np.zeros((npair, pw.shape[1]))
    pair_w[: len(half)] = pw
    if not two_pass:
        return Interior(pair_p, pair_m, pair_w, *_no_interior(0)[3:])
    div = _component_pairs(pair_p[: len(half)], pair_m[: len(half)], pw, cen)
    Wc = cw.Wc
    noff = len(deltas)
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
    return Interior(pair_p, pair_m, pair_w, *div, int_d, int_w, int_n)


def _no_interior(ncol):
    """The :class:`~.records.Interior` of a frame without interior rows: empty arrays of the same kinds."""
    empty = np.zeros(0, U)
    no_pairs = (empty.reshape(0, 0), empty.reshape(0, 0), np.zeros((0, 0)))
    return Interior(empty, empty, np.zeros((0, ncol)), *no_pairs, empty.reshape(0, 0), np.zeros((0, 0)), empty)


def frame_tables(W, Wc, deltas, cen, offs, L, axis, inner=None):
    """The tables one frame's passes read, with ``W`` (and ``Wc``) in the frame's layout (the in-row class
    last) and ``deltas``, ``cen`` its padded offsets and centre.

    ``axis`` is the lattice axis its blocks sweep along (that of the in-row class: the mirror axis of
    :func:`_mirror`), ``inner`` the interior pairs (:func:`interior_tables`; None where the frame has no
    interior rows). One-pass schemes (``Wc`` None): :class:`~.records.SphTables`; two-pass:
    :class:`~.records.TwoPassTables` (a record per pass).
    """
    inner = _no_interior(W.shape[3]) if inner is None else inner
    pairs = dict(pair_p=inner.pair_p, pair_m=inner.pair_m, pair_w=inner.pair_w)
    if Wc is None:
        lists = _lists(W, deltas, L, cen, False)
        return SphTables(deltas, W, **pairs, list_n=lists.n, list_d=lists.d, list_w=lists.w)
    conv = _nonzero(Wc, deltas, L, cen)
    grad, div = _lists(W, deltas, L, cen, True)
    mirror = _mirror(W, deltas, offs, axis, L, cen)._asdict()
    gradient = GradientTables(
        deltas, W, Wc, **pairs, int_d=inner.int_d, int_w=inner.int_w, int_n=inner.int_n,
        conv_n=conv.n, conv_d=conv.d, conv_w=conv.w, grad_n=grad.n, grad_d=grad.d, grad_w=grad.w,
        **{name: mirror[name] for name in GradientTables._fields if name in mirror},
    )  # fmt: skip
    divergence = DivergenceTables(
        deltas, W, div_pair_p=inner.div_pair_p, div_pair_m=inner.div_pair_m, div_pair_w=inner.div_pair_w,
        div_n=div.n, div_d=div.d, div_w=div.w,
        **{name: mirror[name] for name in DivergenceTables._fields if name in mirror},
    )  # fmt: skip
    return TwoPassTables(gradient, divergence)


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
    :func:`~.sweeps._gradient_blocks` and the y-interior segments of the transposed frame) then sum over these only.
    Returns :class:`~.records.Lists`: counts (A, B, ncol) padded to whole groups of 4, offsets and weights
    (A, B, ncol, noff).
    """
    A, B, noff, ncol = Wc.shape[:4]
    cnt = np.zeros((A, B, ncol), dtype=U)
    d = np.full((A, B, ncol, noff), cen, dtype=U)
    w = np.zeros((A, B, ncol, noff))
    if Wc.shape[4] <= L:
        return Lists(cnt, d, w)
    for a in range(A):
        for b in range(B):
            for c in range(ncol):
                col = Wc[a, b, :, c, L]
                nz_ = np.flatnonzero(np.abs(col) > rtol * np.abs(col).max())
                cnt[a, b, c] = -(-len(nz_) // 4) * 4
                d[a, b, c, : len(nz_)] = deltas[nz_]
                w[a, b, c, : len(nz_)] = col[nz_]
    return Lists(cnt, d, w)


def _lists(W, deltas, L, cen, two_pass):
    """Per class, the offsets that carry weight: the tables' dense rows sum over these only.

    A class by a face has fewer neighbours than offsets (a particle on a face 91 of 146; the others fall
    in the zero pad), and on a class with mirror symmetry in an axis (every class of the x frame is
    symmetric in x) the component of the corrected gradient along an axis vanishes, up to round-off
    (|w| < 1e-16 max|w|), on the offsets with no component there, as in the interior
    (:func:`_component_pairs`). One-pass schemes: one list per column (:class:`~.records.Lists`). Two-pass:
    the union over the three components for the gradient (counts (A, B), offsets (A, B, noff), weights
    (A, B, noff, 3)) and one list per component for the divergence: two :class:`~.records.Lists`.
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
    return Lists(cnt, d, w), _nonzero(W, deltas, L, cen, rtol=1e-12)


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

    Returns, per class (A, B), a :class:`~.records.Mirror`: ok; the gradient's pairs (count, P, M, weights
    (A_axis, S_1, S_2)) and its offsets on the mirror plane (count, offsets, weights of the two other
    components); the divergence's axis pairs (count, P, M, A) and per other component its pairs (count, P,
    M, S) and plane offsets (count, offsets, w). Counts are padded to whole groups of 4 (zero weight, the
    centre as offset).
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
    result = Mirror(
        ok, g_cnt, g_P, g_M, g_w, s_cnt, s_d, s_w, a_cnt, a_P, a_M, a_w, y_cnt, y_P, y_M, y_w, z_cnt, z_d, z_w
    )
    if W.shape[4] <= L:
        return result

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
    return result
