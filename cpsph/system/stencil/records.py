"""The named records the class-stencil passes read: frames, block geometry, per-class tables, corners, copies.

Every record is a :class:`typing.NamedTuple` or, for the scalar geometry of a frame or of its blocks, a
one-element structured array (:data:`FRAME_GEOMETRY`, :data:`BLOCK_GEOMETRY`), built once when the system
is assembled. numba passes a NamedTuple to a kernel as a heterogeneous tuple and resolves each field by
name at compile time, and reads a structured field at a fixed offset, so a field read costs what the
positional slot it replaces did. Index and stride fields are ``uint64`` (numpy ``uint64``
scalars or arrays): the sweeps' index arithmetic stays unsigned, which lets LLVM drop the wraparound
checks and vectorise the stencil loops. Shapes use ``A, B`` for the two class axes that index a table
(``W[cb, ca]``: the class across the rows' planes, then along them), ``noff`` for the offsets padded to
whole groups of 4 and ``ncol`` for the weight columns.
"""

from __future__ import annotations

from typing import NamedTuple

import numpy as np


class Lists(NamedTuple):
    """Per class, offset lists padded to whole groups of 4 (zero weight, the centre as offset); set-up only."""

    n: np.ndarray  # uint64 counts, padded to multiples of 4
    d: np.ndarray  # uint64 offsets from a row's corner index (the frame's padded deltas)
    w: np.ndarray  # float64 weights, one per listed offset (and column)


class Interior(NamedTuple):
    """The interior class's pair and list weights (x frame; empty where a frame has no interior rows).

    Set-up only: its fields go into the passes' tables (:class:`SphTables`, :class:`GradientTables`,
    :class:`DivergenceTables`)."""

    pair_p: np.ndarray  # (npair,) uint64 deltas of o for one offset o of each +-pair, padded to groups of 4
    pair_m: np.ndarray  # (npair,) uint64 deltas of -o
    pair_w: np.ndarray  # (npair, ncol) w_o (antisymmetric columns) or L_o (symmetric, Brookshaw) per pair
    div_pair_p: np.ndarray  # (3, npc) uint64 per component alpha, the pairs with w_o^alpha != 0 (o)
    div_pair_m: np.ndarray  # (3, npc) uint64 their -o
    div_pair_w: np.ndarray  # (3, npc) w_o^alpha, padded to groups of 8
    int_d: np.ndarray  # (nconv, noff) uint64 per convection column, its nonzero offsets on the interior
    int_w: np.ndarray  # (nconv, noff) their weights
    int_n: np.ndarray  # (nconv,) uint64 their counts, padded to groups of 4


class Mirror(NamedTuple):
    """Per class (A, B) of a frame's blocks, its offsets paired with their mirror image across the sweep axis.

    See :func:`cpsph.system.stencil.tables._mirror`: with ``o'`` the offset ``o`` with its sweep component
    negated, ``A = (w_o - w_o') / 2`` and ``S = (w_o + w_o') / 2``. "plane" offsets have no sweep
    component (``o = o'``). The two "side" components are the axes other than the sweep axis, in order.
    """

    mirror_ok: np.ndarray  # (A, B) uint64: 1 where the class passed the symmetry check (else: the lists)
    mirror_n: np.ndarray  # (A, B) uint64 gradient: count of mirror pairs
    mirror_p: np.ndarray  # (A, B, npr) uint64 their o (sweep component > 0)
    mirror_m: np.ndarray  # (A, B, npr) uint64 their o'
    mirror_w: np.ndarray  # (A, B, npr, 3) weights (A of the axis component, S of the two side components)
    plane_n: np.ndarray  # (A, B) uint64 gradient: count of plane offsets
    plane_d: np.ndarray  # (A, B, npl) uint64 the plane offsets
    plane_w: np.ndarray  # (A, B, npl, 2) their weights of the two side components
    axis_n: np.ndarray  # (A, B) uint64 divergence, axis component: count of pairs
    axis_p: np.ndarray  # (A, B, npr) uint64 their o
    axis_m: np.ndarray  # (A, B, npr) uint64 their o'
    axis_w: np.ndarray  # (A, B, npr) A of the axis component
    side_n: np.ndarray  # (A, B, 2) uint64 divergence, per side component: count of pairs
    side_p: np.ndarray  # (A, B, 2, npr) uint64 their o
    side_m: np.ndarray  # (A, B, 2, npr) uint64 their o'
    side_w: np.ndarray  # (A, B, 2, npr) S of that component
    side_plane_n: np.ndarray  # (A, B, 2) uint64 divergence, per side component: count of plane offsets
    side_plane_d: np.ndarray  # (A, B, 2, npl) uint64 the plane offsets
    side_plane_w: np.ndarray  # (A, B, 2, npl) that component's weight


class SphTables(NamedTuple):
    """One frame's tables for the one-pass schemes (``sph``, ``taylor2``, ``taylor4``)."""

    deltas: np.ndarray  # (noff,) uint64 offset o -> index delta from a row's corner in the frame's padded copy
    W: np.ndarray  # (A, B, noff, ncol, C) per-class weights, C the in-row class; column 0 symmetric (kc)
    pair_p: np.ndarray  # (npair,) uint64 interior pairs (:class:`Interior`; empty without interior rows)
    pair_m: np.ndarray  # (npair,) uint64
    pair_w: np.ndarray  # (npair, ncol)
    list_n: np.ndarray  # (A, B, ncol) uint64 per class and column at in-row class L: offsets with weight
    list_d: np.ndarray  # (A, B, ncol, noff) uint64
    list_w: np.ndarray  # (A, B, ncol, noff)


class GradientTables(NamedTuple):
    """One frame's tables for the first pass of the two-pass schemes (``fo-ssph``, ``cpsph``): the gradient
    and the convection columns.

    Per class lists are taken at the in-row class L (the blocks' sweeps); the mirror fields are those of
    :class:`Mirror`, the interior ones those of :class:`Interior`.
    """

    deltas: np.ndarray  # (noff,) uint64 offset o -> index delta in the frame's padded copy
    W: np.ndarray  # (A, B, noff, 3, C) corrected-gradient weights w_o
    Wc: np.ndarray  # (A, B, noff, nconv, C) convection columns (nconv = 0: none or central)
    pair_p: np.ndarray  # interior pairs and convection lists (empty without interior rows)
    pair_m: np.ndarray
    pair_w: np.ndarray
    int_d: np.ndarray
    int_w: np.ndarray
    int_n: np.ndarray
    conv_n: np.ndarray  # (A, B, nconv) uint64 per class and convection column: offsets with weight
    conv_d: np.ndarray  # (A, B, nconv, noff) uint64
    conv_w: np.ndarray  # (A, B, nconv, noff)
    grad_n: np.ndarray  # (A, B) uint64 offsets where any component carries weight
    grad_d: np.ndarray  # (A, B, noff) uint64
    grad_w: np.ndarray  # (A, B, noff, 3)
    mirror_ok: np.ndarray
    mirror_n: np.ndarray
    mirror_p: np.ndarray
    mirror_m: np.ndarray
    mirror_w: np.ndarray
    plane_n: np.ndarray
    plane_d: np.ndarray
    plane_w: np.ndarray


class DivergenceTables(NamedTuple):
    """One frame's tables for the second pass of the two-pass schemes: the divergence of q.

    The mirror fields are those of :class:`Mirror` (``mirror_ok`` the same array as the gradient's), the
    interior pairs those of :class:`Interior`.
    """

    deltas: np.ndarray  # (noff,) uint64
    W: np.ndarray  # (A, B, noff, 3, C) the gradient's weights, read as w_o . q
    div_pair_p: np.ndarray  # interior component pairs (empty without interior rows)
    div_pair_m: np.ndarray
    div_pair_w: np.ndarray
    div_n: np.ndarray  # (A, B, 3) uint64 per component, offsets where it carries weight
    div_d: np.ndarray  # (A, B, 3, noff) uint64
    div_w: np.ndarray  # (A, B, 3, noff)
    mirror_ok: np.ndarray
    axis_n: np.ndarray
    axis_p: np.ndarray
    axis_m: np.ndarray
    axis_w: np.ndarray
    side_n: np.ndarray
    side_p: np.ndarray
    side_m: np.ndarray
    side_w: np.ndarray
    side_plane_n: np.ndarray
    side_plane_d: np.ndarray
    side_plane_w: np.ndarray


class TwoPassTables(NamedTuple):
    """One frame's tables for the two-pass schemes: each pass is handed only its own record (fewer arrays
    to unbox per call)."""

    gradient: GradientTables
    divergence: DivergenceTables


def _geometry_dtype(fields):
    return np.dtype([(name, np.uint64) for name in fields], align=True)


# The scalar geometry of a frame or of its blocks is a one-element structured array of uint64 fields, read
# by name (in a kernel ``bg[0].row_len``, in Python ``bg[0]["row_len"]``), rather than a NamedTuple of numpy
# scalars: a kernel call unboxes one array instead of a dozen scalars (docs/performance.md).
FRAME_GEOMETRY = _geometry_dtype(
    ["nx", "ny", "nz", "sx", "sy", "cen", "interior", "q_plane", "q_step", "out_plane", "out_step"]
)
"""The scalars of a :class:`Frame`: row r is row ``j = r % ny`` of plane ``k = r // ny``.

``nx`` particles per row, ``ny`` rows per plane, ``nz`` planes; ``sx``, ``sy`` the row and plane strides of
the frame's padded copy, ``cen`` the delta of the centre (offset 0) from a row's corner; ``interior`` the
interior class; a row's results go to ``q[k * q_plane + orow[j] + i * q_step]`` and
``out[k * out_plane + grow[j] + i * out_step]`` for ``i`` in its segments.
"""

BLOCK_GEOMETRY = _geometry_dtype(
    ["row_len", "row_stride", "q_row", "q_step", "out_row", "out_step", "row_class", "cen", "interior", "axis"]
    + ["side0", "side1"]
)
"""What every block of one frame shares (:func:`cpsph.system.stencil.layout._blocks`).

A block sweeps ``t`` in ``[0, (rows - 1) * row_stride + row_len)`` from its first corner index; row r's
particle i is at ``t = r * row_stride + i`` and goes to ``q[qb + r * q_row + i * q_step]`` and
``out[lb + r * out_row + i * out_step]``. ``row_class`` is the in-row class (L: interior along the sweep),
``cen`` the delta of the centre from a corner in the frame's padded copy, ``interior`` the interior class
(pairs where ``ca == cb == interior``), ``axis`` the sweep axis (the component odd under the mirror,
:class:`Mirror`) and ``side0``, ``side1`` the two other axes in order (the mirror's side components).
"""


def _pack(dtype, fields) -> np.ndarray:
    if set(fields) != set(dtype.names):
        raise TypeError(f"fields {sorted(set(fields) ^ set(dtype.names))} missing or unknown")
    out = np.zeros(1, dtype)
    for name, value in fields.items():
        out[name] = value
    return out


def frame_geometry(**fields) -> np.ndarray:
    """The one-element :data:`FRAME_GEOMETRY` array of the given fields (every field, by name)."""
    return _pack(FRAME_GEOMETRY, fields)


def block_geometry(**fields) -> np.ndarray:
    """The one-element :data:`BLOCK_GEOMETRY` array of the given fields (every field, by name)."""
    return _pack(BLOCK_GEOMETRY, fields)


class Frame(NamedTuple):
    """A frame swept row by row (:func:`~.sweeps._gradient_pass` ...): its scalars and per-row arrays."""

    geom: np.ndarray  # (1,) FRAME_GEOMETRY
    cls_y: np.ndarray  # (ny,) uint64 class of row j
    cls_z: np.ndarray  # (nz,) uint64 class of plane k
    seg_lo: np.ndarray  # (nseg,) uint64 first particle of each in-row segment
    seg_hi: np.ndarray  # (nseg,) uint64 one past its last
    seg_w: np.ndarray  # (nseg,) uint64 the in-row class of its first particle (the tables' last index)
    seg_const: np.ndarray  # (nseg,) bool: the class is the same along the segment
    irow: np.ndarray  # (ny,) uint64 corner index of row j in the padded copy (plane 0)
    orow: np.ndarray  # (ny,) uint64 index of row j's first particle in the padded q (plane 0)
    grow: np.ndarray  # (ny,) uint64 lattice index of row j's first particle (plane 0)


class Corners(NamedTuple):
    """The corner particles in CSR form over the offsets with a nonzero weight (:func:`~.layout._corners`)."""

    ptr: np.ndarray  # (nrows + 1,) uint64 row pointers
    col: np.ndarray  # (nnz,) uint64 neighbour indices in T (unpadded)
    col_q: np.ndarray  # (nnz,) uint64 neighbour indices in the padded q
    pc: np.ndarray  # (nrows,) uint64 the corner particle's index in the padded q
    lat: np.ndarray  # (nrows,) uint64 its lattice index
    live: np.ndarray  # (nlive,) uint64 the rows that are not Dirichlet particles


class CornerConv(NamedTuple):
    """The corners' convection columns in CSR form, over their own nonzero offsets."""

    ptr: np.ndarray  # (nrows + 1,) uint64
    col: np.ndarray  # (nnz,) uint64 neighbour indices in T


class Scatter(NamedTuple):
    """T -> the x frame's padded copy (:func:`~.copies._scatter`): its arguments after T and Tp."""

    nx: np.uint64
    ny: np.uint64
    nz: np.uint64
    sx: np.uint64  # row stride of the copy
    sy: np.uint64  # plane stride of the copy
    off: np.uint64  # index of lattice x = 0 of row (0, 0) in the copy
    x0: np.uint64  # the copied columns [x0, x1)
    x1: np.uint64


class GatherX(NamedTuple):
    """The padded q -> the x frame's copy of its columns (:func:`~.copies._gather_x`)."""

    ny: np.uint64
    nz: np.uint64
    sx: np.uint64  # row and plane strides of the padded q
    sy: np.uint64
    cen: np.uint64
    sxc: np.uint64  # row and plane strides of the copy
    syc: np.uint64
    off: np.uint64  # index of lattice x = 0 of row (0, 0) in the copy
    x0: np.uint64  # the copied columns [x0, x1)
    x1: np.uint64


class Ends(NamedTuple):
    """The transposed frame's copy of the x-end columns (:func:`~.copies._scatter_ends`, ``_transpose_ends``)."""

    nx: np.uint64
    ny: np.uint64
    nz: np.uint64
    sx: np.uint64  # row and plane strides of the padded q
    sy: np.uint64
    cen: np.uint64
    sxt: np.uint64  # stride of z in the copy (y innermost)
    spt: np.uint64  # stride of the column p in the copy
    R: np.uint64
    L: np.uint64
    B: np.uint64  # columns of one x-end block (L + 2R)
    yo: np.uint64  # lattice y sits at y - yo + R in a copy row
    npad: int  # entries of the copy


class Gather(NamedTuple):
    """``dst[dst_idx] = src[src_idx]`` (:func:`~.copies._gather`, ``_gather3``)."""

    src: np.ndarray  # uint64
    dst: np.ndarray  # uint64
