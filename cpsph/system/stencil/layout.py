"""The lattice's layout for the passes: padded strides and classes, the frames, their blocks and the corners.

:func:`geometry` gives the padded strides, per-axis classes and x segments; :func:`_frames` the x frame
and, when x has ends, the transposed frame of the x-end columns; :func:`_edge_frame` the z frame of the
x-y edges and :func:`_corners` the corner particles; :func:`_blocks` splits a frame's rows into blocks
of one class, :func:`_mark_dirichlet` flags the blocks of Dirichlet particles only and :func:`_scratch`
lays out the sweeps' per-thread accumulator rows. Everything here is built once per system; the
geometry goes into ``system.geo`` as the records of :mod:`.records`, the frames' tables (from
:func:`.tables.frame_tables`) into ``system.tables``.
"""

from __future__ import annotations

import numpy as np

from .records import CornerConv, Corners, Ends, Frame, Gather, GatherX, Scatter, block_geometry, frame_geometry
from .tables import frame_tables

U = np.uint64
BLOCK_ROWS = 8  # rows per sweep of the x frame (:func:`_blocks`)


def geometry(shape, offs, R, noff):
    """The padded geometry of the lattice ``shape``: strides, per-axis classes, x segments, padded offsets.

    Returns ``(geo, seg, mults, npad)``: the ``system.geo`` entries, the x segments (lo, hi, in-row class
    at lo, class constant), the class multiplicities per axis (for the neighbour count) and the size of
    the padded q.
    """
    nx, ny, nz = shape
    L, M = 2 * R, 4 * R + 1  # class layers per face, classes per long axis
    m = tuple(min(n, M) for n in shape)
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
    geo["scatter"] = Scatter(U(nx), U(ny), U(nz), sx=U(sxc), sy=U(syc), off=U(cenc - xo), x0=U(x0), x1=U(x1))
    geo["gather_x"] = GatherX(
        U(ny), U(nz), U(sx), U(sy), U(cen), sxc=U(sxc), syc=U(syc), off=U(cenc - xo), x0=U(x0), x1=U(x1)
    )
    return geo, seg, (mult_x, mult_y, mult_z), npad


def _as_seg(seg):
    """Segments (lo, hi, in-row class at lo, class constant) as the arrays of a :class:`~.records.Frame`."""
    lo, hi, w, const = (np.array(a, dtype) for a, dtype in zip(seg, (U, U, U, np.bool_), strict=True))
    return dict(seg_lo=lo, seg_hi=hi, seg_w=w, seg_const=const)


def _frames(system, inner, offs, seg, L, M):
    """The two frames the passes sweep: x rows (x innermost) and, when x has ends, the x-end columns along y.

    The particles of the 2L x-end columns have a class that changes with x, so along an x row they are
    short runs (L particles) of per-particle weights that LLVM does not vectorise (docs/performance.md).
    Along y their class is constant except
    near the y faces, so they are swept as rows of a second, transposed frame: a padded copy of the x-end
    columns (2 blocks of L + 2R columns, y innermost), with the tables transposed to match
    (``W[cz, cx, o, col, cy]``). The x frame then covers only the x-interior segment ``[L, nx - L)``.
    A frame (:class:`~.records.Frame`, its scalars :data:`~.records.FRAME_GEOMETRY`) holds the row geometry
    and where row results go:
    ``q[k * q_plane + orow[j] + i * q_step]`` and ``out[k * out_plane + grow[j] + i * out_step]`` for ``i``
    in its segments. ``inner``: the interior pairs (:func:`.tables.interior_tables`).
    """
    g, tb = system.geo, system.tables
    nx, ny, nz = (int(v) for v in system.shape)
    R = system.R
    sx, sy, cen = int(g["sx"]), int(g["sy"]), int(g["cen"])
    ends = nx > M
    seg_x = _as_seg(seg)
    if ends:
        seg_x = _as_seg(([L], [nx - L], [L], [True]))
    j = np.arange(ny, dtype=U)
    geom = frame_geometry(
        nx=nx, ny=ny, nz=nz, sx=sx, sy=sy, cen=cen, interior=g["interior"],
        q_plane=sy, q_step=1, out_plane=nx * ny, out_step=1,
    )  # fmt: skip
    g["frame"] = Frame(geom, g["cls_y"], g["cls_z"], **seg_x, irow=j * U(sx), orow=j * U(sx) + U(cen), grow=j * U(nx))
    W = tb["W"]
    Wc = tb.get("Wc")  # the two-pass schemes' convection columns (None: a one-pass scheme)
    dx, cx = g["deltas_x"], int(g["cen_x"])
    tb["tab"] = frame_tables(W, Wc, dx, cx, offs, L, 0, inner)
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

    # the rows it sweeps row by row (y ends), if not edges
    geom = frame_geometry(
        nx=ny, ny=2 * L, nz=nz, sx=sxt, sy=sxt, cen=cen_t, interior=M + 1,
        q_plane=sy, q_step=sx, out_plane=nx * ny, out_step=nx,
    )  # fmt: skip
    g["frame_t"] = Frame(
        geom, cls_t, g["cls_z"], **_as_seg(seg_v), irow=irow, orow=col.astype(U) + U(cen), grow=col.astype(U)
    )
    g["ends"] = Ends(
        U(nx), U(ny), U(nz), U(sx), U(sy), U(cen), sxt=U(sxt), spt=U(spt), R=U(R), L=U(L), B=U(B), yo=U(yo), npad=npad_t
    )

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
    g["bgeo_t"] = block_geometry(
        row_len=max(ny - 2 * L, 0), row_stride=sxt, q_row=sy, q_step=sx, out_row=nx * ny, out_step=nx,
        row_class=L, cen=cen_t, interior=M + 1, axis=1, side0=0, side1=2,
    )  # fmt: skip

    def transposed(a):
        return np.ascontiguousarray(a.transpose(0, 4, 2, 3, 1))  # [cz, cy, o, col, cx] -> [cz, cx, o, col, cy]

    # no interior rows in this frame; y innermost: the blocks' mirror is across y
    Wct = transposed(Wc) if Wc is not None else None
    tb["tab_t"] = frame_tables(transposed(W), Wct, deltas_t, cen_t, offs, L, 1)
    g["frame_z"] = None
    if edges:
        _edge_frame(system, offs, L, M, B)


def _edge_frame(system, offs, L, M, B):
    """The z frame: the particles by the x-y edges with an interior z class, swept along z.

    By an x end and a y end at once the class changes along both x and y, so the transposed frame could
    only sweep them in runs of L = 6, costly beside their share of the particles (docs/performance.md).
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
    g["gather_z"] = Gather(((Z * ny + Y) * nx + X).astype(U), dst)  # T -> the z frame
    g["gather_qz"] = Gather((Z * sy + Y * sx + X + cen).astype(U), dst)  # padded q -> the z frame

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
    g["bgeo_z"] = block_geometry(
        row_len=nz - 2 * L, row_stride=spy, q_row=sy, q_step=sy, out_row=nx * ny, out_step=nx * ny,
        row_class=L, cen=cen_z, interior=M + 1, axis=2, side0=0, side1=1,
    )  # fmt: skip
    g["frame_z"] = True

    def to_z(a):
        return np.ascontiguousarray(a.transpose(1, 4, 2, 3, 0))  # [cz, cy, o, col, cx] -> [cy, cx, o, col, cz]

    # no interior rows here; z innermost: the blocks' mirror is across z
    Wc = tb.get("Wc")
    tb["tab_z"] = frame_tables(to_z(tb["W"]), to_z(Wc) if Wc is not None else None, deltas_z, cen_z, offs, L, 2)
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
    too, slower on the corners with convection). Reading the first corner's weights for all eight through the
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
    # one pass: every column
    g["corners"] = Corners(ptr, col, col_q, pc=pc.astype(U), lat=lat.astype(U), live=live.astype(U))
    tb["corner_w"] = w
    if Wc is not None:  # the convection columns apart, over their own offsets
        conv = Wc[cz, cy, :, :, cx] if Wc.shape[3] else np.zeros((len(X), W.shape[2], 0))
        cptr, ccol, _, wc = csr(conv)
        g["corner_conv"] = CornerConv(cptr, ccol)
        tb["corner_wc"] = wc


def _blocks(system, rows_max):
    """The x frame's blocks: runs of at most ``rows_max`` consecutive rows of one plane and one (y, z) class.

    A block is (st, rows, ca, cb, qb, lb): the sweep's first corner index in the frame's padded field, its
    rows, the classes indexing the tables (``W[cb, ca]``), and the padded index in q and the lattice index
    of its first particle (:func:`_mark_dirichlet` adds a 7th column). With it goes the frame's block
    geometry (:data:`~.records.BLOCK_GEOMETRY`): particles per row, the row stride of the sweep, the row
    and in-row strides in q and in the lattice, the in-row class L, the centre offset, the interior class
    (pairs when ``ca == cb == interior``) and the sweep axis with the two others.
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
    g["bgeo"] = block_geometry(
        row_len=nx - 2 * L, row_stride=sxc, q_row=sx, q_step=1, out_row=nx, out_step=1,
        row_class=L, cen=cenc, interior=g["interior"], axis=0, side0=1, side1=2,
    )  # fmt: skip


def _mark_dirichlet(blk, bg, free, chunk=2048):
    """The blocks with a 7th column: 1 where every particle of the block is a Dirichlet particle.

    Their F is not integrated (the integrator sets those particles), so the divergence and the one-pass
    sums skip them; the gradient pass still computes their q, which their neighbours read. On a box with
    Dirichlet faces these are the face rows: 14% of the particles at 41^3, 7% at 81^3.
    """
    m_r, lrs, lis = (int(bg[0][name]) for name in ("row_len", "out_row", "out_step"))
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
