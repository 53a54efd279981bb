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
round-off weights, see :func:`.tables._component_pairs`). Rows of other classes sum over the offsets that carry
weight in their class (:func:`.tables._lists`); in the two-pass schemes' blocks, which sweep along an axis where
their class is interior, over the offsets paired with their mirror image across that axis instead
(:func:`.tables._mirror`: the axis component odd, the other two even, every term still a difference).

Where a class changes along a row the row cannot be one sweep, so the particles are split by frame:

- the x frame: x-interior particles, rows along x in blocks of consecutive rows of one class
  (:func:`.layout._blocks`), on a copy of the columns ``[L - R, nx - L + R)`` only;
- the transposed frame: the 2L x-end columns, laid out [column][z][y] and swept along y in blocks of
  consecutive z rows of one class (:func:`.layout._frames`);
- when y and z are long too: the z frame for the x-y edges, swept along z (:func:`.layout._edge_frame`), and the
  8 L^3 corners with weights of their own (:func:`.layout._corners`); otherwise the transposed frame sweeps its
  y ends row by row.

The package, one concept a module (none imports ``cpsph.system`` itself, nor a layer above it):

- :mod:`.records`: the named records the passes read (frames, block geometry, tables, corners, copies);
- :mod:`.tables`: the per-class weights from the small lattice, and the lists and pairs built from them;
- :mod:`.layout`: the padded geometry, the frames, their blocks, the corners and the sweeps' scratch;
- :mod:`.copies`, :mod:`.sweeps`: the numba kernels (the copies into the padded fields; the passes);
- :mod:`.system`: :class:`StencilSystem` with its right-hand side, and :func:`build_stencil_system`.
"""

from .layout import _scratch
from .system import StencilNeighbours, StencilSystem, build_stencil_system

__all__ = ["StencilNeighbours", "StencilSystem", "build_stencil_system", "_scratch"]
