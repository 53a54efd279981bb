"""The general storage path: weights per pair of neighbours, on any particle set, serial or one MPI rank.

The right-hand side of ``T_t = F`` (paper eq. 3),

.. math::

    T_t = \\underbrace{\\frac{\\nabla k}{\\rho c} \\cdot \\nabla T}_{\\text{convection}}
        + \\frac{k}{\\rho c} \\nabla^2 T + \\frac{f}{\\rho c},

is built by the weight family of the case's scheme (:mod:`cpsph.schemes`): ``kernel`` (traditional SPH,
Brookshaw Laplacian and the uncorrected kernel gradient) and ``moment`` (the Taylor-corrected weights of
:mod:`cpsph.discretise.taylor`) fold everything into one scalar weight per pair; ``corrected`` stores
the corrected-gradient weights for the two-pass Laplacian and, for variable k, one convection weight per
pair (central or upwind). A constant ``k`` has no convection term, and none is computed. Boundary data
come from :mod:`.boundary`.

A tensor k (``case.k_tensor``, two-pass schemes without the blend) takes the flux form

.. math::

    T_t = \\frac{1}{\\rho c} \\left[ \\nabla \\cdot (K \\nabla T) + f \\right], \\qquad
    q_i = (G T)_i, \\quad F_i = K_i q_i, \\quad T_t = \\frac{(D F)_i + f_i}{(\\rho c)_i}:

the gradient pass as for a scalar k, the flux ``F = K q`` per particle (K at the particle), the boundary
conditions on ``F`` (zero-flux and flux patches remove ``n . F`` and put back ``n q_in``: the conormal
condition ``n . K grad T = q_in``), then the divergence pass with the same weights. ``div F`` holds
``grad K . grad T`` itself: there is no convection term. A field linear in space has a constant ``F``
and is reproduced exactly (``D`` of a constant is 0).
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from ..discretise import operators as op
from ..discretise import taylor
from ..discretise.interfaces import extend, interfaces_of, normal_axes, octants, one_sided, symmetric
from ..discretise.kernels import SUPPORT
from ..discretise.particles import Particles
from ..errors import CaseError
from ..problem.case import Case
from ..schemes import scheme
from .boundary import boundaries, conductivity, material, source
from .flux import affine_matrix, surface_matrix
from .semidiscrete import Semidiscrete
from .terms import FluxMap, NormalGradient, PairSum, Source, TwoPass, assembled


@dataclass
class System(Semidiscrete):
    """The semi-discrete system dT/dt = F(T, t) with its boundary data; holds the precomputed weights.

    Arrays of the field have ``N`` entries: in one process every particle; on an MPI rank its local points,
    the ``n_rows`` owned ones first and then the halo, whose values ``exchange`` fills from their owners.
    """

    method: str
    N: int
    indptr: np.ndarray
    indices: np.ndarray
    kc: np.ndarray  # k / (rho c) per row (a tensor k: tr K / (3 rho c), the scale of preconditioners and spectra)
    w: np.ndarray | None = None  # (nnz, 3) corrected-gradient weights (two-pass schemes)
    w_div: np.ndarray | None = None  # material interfaces: the divergence pass's own weights ...
    div_b: np.ndarray | None = None  # ... and its diagonal term b_i . q_i (cpsph.discretise.interfaces)
    interfaces: object = None  # cpsph.discretise.interfaces.Interfaces of a case with material regions
    c: np.ndarray | None = None  # (nnz,) convection weights, None when k is constant (two-pass schemes)
    e: np.ndarray | None = None  # (nnz,) sph, taylor2, taylor4: kc Lap + convection
    degree: np.ndarray | None = None  # taylor2, taylor4: the degree of each row's fit (0: Dirichlet)
    neumann_idx: np.ndarray = field(default_factory=lambda: np.zeros(0, np.int64))
    neumann_P: np.ndarray = field(default_factory=lambda: np.zeros((0, 3, 3)))
    source_fn: object = None  # t -> (n_rows,) array f/(rho c), or None
    flux: object = None  # boundary.FluxTerms of the flux patches on the rows, or None
    flux_matrix: object = None  # one-pass schemes: (n_rows, patches) sparse map of the patches' g onto F
    compact_flux: object = None  # the blend: the same for its compact Laplacian
    patches: tuple | None = None  # (Patches, local point of each patch or -1)
    rho_c: np.ndarray | None = None  # rho c on the rows (the reports' heat capacity)
    dirichlet: list = field(default_factory=list)  # [(idx, values or None, expr, xyz)]
    free: np.ndarray | None = None  # bool (N,): not Dirichlet
    neighbours: op.Neighbours | None = None
    h: float = 0.0  # smoothing length
    n_rows: int | None = None  # particles whose F is computed here (default N)
    exchange: object = None  # MPI: fills halo entries of an (N,) or (N, 3) array; None in one process
    sigma: float = 0.0  # blend fraction of the compact Laplacian
    compact: tuple | None = None  # (indptr, indices, weights) of cpsph.discretise.compact
    K: np.ndarray | None = None  # a tensor k: (n_rows, 6) xx, yy, zz, xy, xz, yz per row (flux form); None: scalar
    path: str = "general"  # the storage path (cpsph.system.choose_path)
    path_reason: str = ""
    terms: tuple = ()  # the operator (cpsph.system.terms), set once the system is assembled
    _q: np.ndarray | None = None
    _s: np.ndarray | None = None

    def __post_init__(self):
        if self.n_rows is None:
            self.n_rows = self.N


def _terms(system: System) -> tuple:
    """The operator of an assembled system as terms (:mod:`cpsph.system.terms`), in the order ``rhs`` adds
    them: the interior pass or passes (for two-pass schemes their boundary closures and the blend's compact
    Laplacian and its flux map inside), the flux faces' map (one-pass schemes), the source."""
    n = system.n_rows
    closure = None if system.flux is None else NormalGradient(system.flux)
    if system.e is not None:
        terms = [PairSum(system.indptr, system.indices, system.e, n)]
        if closure is not None:
            terms.append(FluxMap(system.flux_matrix, closure, n))
    else:
        blend = ()
        if system.compact is not None:  # the blend's compact Laplacian and its flux map, weighed by sigma inside
            cp, ci, cw = system.compact
            blend = (PairSum(cp, ci, cw, n),)
            if closure is not None and system.compact_flux is not None:
                blend += (FluxMap(system.compact_flux, closure, n),)
        terms = [
            TwoPass(
                system.indptr,
                system.indices,
                system.w,
                n,
                system.kc,
                system._q,
                w_div=system.w_div,
                div_b=system.div_b,
                c=system.c,
                s=system._s,
                K=system.K,
                rho_c=system.rho_c,
                neumann_idx=system.neumann_idx,
                neumann_P=system.neumann_P,
                closure=closure,
                blend=system.sigma,
                blend_terms=blend,
                exchange=system.exchange,
            )
        ]
    if system.source_fn is not None:
        terms.append(Source(system.source_fn, n))
    return tuple(terms)


def build_system(case: Case, particles: Particles, layout=None, exchange=None) -> System:
    """Precompute neighbours, volumes and weights for ``case.method`` on ``particles``.

    With an MPI ``layout`` (:class:`cpsph.runner.parallel.Layout`) only the rank's owned particles get rows, over
    its local points (owned, then halo); ``exchange`` fills halo values (the volumes here, T and q later).
    """
    d0 = particles.d0
    h = case.h_factor * d0
    if layout is None:
        local, n_rows = None, particles.N
        x = particles.x
        nb = _conservative_cells(case, particles) or op.find_neighbours(x, SUPPORT * h)
    else:
        local, n_rows = layout.local, layout.n_rows
        x = particles.x[local]
        nb = layout.neighbours
    if case.volume == "density":
        V = np.zeros(len(x))
        V[:n_rows] = 1.0 / op.number_density(nb.indptr, nb.indices, x, h)
        if exchange is not None:
            exchange(V)
    else:
        V = np.full(len(x), d0**3)
    x_rows = x[:n_rows]
    rho_c, kc, a = material(case, x_rows, particles, None if local is None else local[:n_rows])
    system = System(
        case.method, len(x), nb.indptr, nb.indices, kc, neighbours=nb, h=h, n_rows=n_rows, exchange=exchange
    )
    sch = scheme(case.method)
    if case.k_tensor is not None:
        if sch.weights not in ("corrected", "conservative") or case.sigma > 0 or case.layered:  # validate first
            raise CaseError(
                "material.k", "a tensor k is taken by the two-pass schemes, without the blend, on one material"
            )
        system.K = np.ascontiguousarray(conductivity(case, x_rows))
    if sch.weights == "conservative":
        pass  # cpsph.system.conservative, after the boundaries: its moment conditions need the patches
    elif sch.weights == "kernel":
        system.e = op.sph_weights(x, nb, V, h, kc, a if a is not None else np.zeros((len(x), 3)))
    elif sch.weights == "moment":
        rows = taylor.row_data(case, particles, sch.degree, local, n_rows)
        try:
            w, system.degree = _moment_fit(case, particles, x, nb, V, h, rows, local, n_rows)
        except ValueError as exc:
            raise CaseError("particles", str(exc)) from None
        system.e = taylor.fold(w, np.repeat(np.arange(n_rows), np.diff(nb.indptr)), kc, a)
    else:
        try:
            system.w = _one_sided_fit(
                case, particles, nb, local, n_rows, lambda reduced: op.corrected_gradient_weights(x, reduced, V, h)
            )
        except ValueError as exc:
            raise CaseError("particles", str(exc)) from None
        if a is not None:
            mode = op.CENTRAL if sch.convection == "central" else op.UPWIND_MODES[case.upwind]
            system.c = op.convection_weights(x, nb, V, h, system.w, a, mode)
            system._s = np.zeros(n_rows)
        system._q = np.zeros((len(x), 3))
    boundaries(system, case, particles, local)
    if sch.weights == "conservative":
        from .conservative import build as conservative

        conservative(system, case, particles, x, rho_c, layout)
    elif system.flux is not None and system.e is not None:
        if sch.weights == "kernel":
            system.flux_matrix = surface_matrix(system.flux, kc, V, n_rows)
        else:
            system.flux_matrix = _affine(system, (system.indptr, system.indices, system.e), x, a, h)
    if case.sigma > 0:
        _blend(system, case, particles, x, local)
        if system.flux is not None:
            system.compact_flux = _affine(system, system.compact, x, None, particles.d0)
    if case.layered and sch.weights != "conservative":  # after the flux maps, which the fit's closure sets
        _sharp_interfaces(system, case, particles, local)  # for the row's own material's field
    source(system, case, x_rows, rho_c, octants(case, particles, local, n_rows) if case.layered else None)
    system.rho_c = rho_c
    if len(x) < 2**31:  # the passes then stream half the index bytes
        system.indices = system.indices.astype(np.int32)
        system.neighbours = op.Neighbours(system.indptr, system.indices)
    system.terms = _terms(system)
    return system


def _conservative_cells(case, particles):
    """The axis neighbours of the conservative scheme's two-point fluxes on a box lattice, or None
    (:func:`cpsph.system.conservative.on_cells`)."""
    if scheme(case.method).weights != "conservative":
        return None
    from .conservative import cell_neighbours, on_cells

    return cell_neighbours(case, particles) if on_cells(case, particles) else None


def _moment_fit(case, particles, x, nb, V, h, rows, local, n_rows):
    """The moment weights (nnz, 4) and the degree per row (one-sided off the interfaces, :func:`_one_sided_fit`)."""
    degree = []

    def fit(neighbours):
        w, used, _ = taylor.moment_weights(x, neighbours, V, h, *rows)
        degree.append(used)
        return w

    return _one_sided_fit(case, particles, nb, local, n_rows, fit), degree[0]


def _one_sided_fit(case, particles, nb, local, n_rows, fit):
    """``fit(neighbours)`` -> per-pair weights; with material regions the rows off the interfaces fit on
    their own side (:func:`cpsph.discretise.interfaces.one_sided`), their dropped pairs weighing 0."""
    if not case.layered:
        return fit(nb)
    keep = one_sided(interfaces_of(case, particles), nb.indptr, nb.indices, local, n_rows)
    counts = np.diff(np.concatenate([[0], np.cumsum(keep)])[nb.indptr])
    indptr = np.concatenate([[0], np.cumsum(counts)]).astype(nb.indptr.dtype)
    w_kept = fit(op.Neighbours(indptr, np.ascontiguousarray(nb.indices[keep])))
    w = np.zeros((len(nb.indices), *w_kept.shape[1:]))
    w[keep] = w_kept
    return w


def _sharp_interfaces(system: System, case: Case, particles: Particles, local):
    """Every row sees its neighbours across a material interface as its own material would
    (:func:`cpsph.discretise.interfaces.extend`): the one-pass weights, the gradient and convection weights
    of the two-pass schemes and their divergence pass, and the blend's compact Laplacian; the one-pass rows
    on an interface take the mean over their cell's materials (:func:`cpsph.discretise.interfaces.symmetric`)."""
    itf = interfaces_of(case, particles)
    itf.unextended = 0
    csr = (system.indptr, system.indices)
    n = system.n_rows
    if system.e is not None:
        system.e, scale = symmetric(case, particles, itf, *csr, system.e, local, n)
        if system.flux_matrix is not None:
            system.flux_matrix = _interface_flux(system, itf, scale, local)
    else:
        raw = system.w
        system.w = extend(itf, *csr, raw, local, n)
        system.w_div, system.div_b = extend(itf, *csr, raw, local, n, second_pass=True)
        if system.c is not None:
            system.c = extend(itf, *csr, system.c, local, n)
    if system.compact is not None:
        cp, ci, cw = system.compact
        system.compact = (cp, ci, extend(itf, cp, ci, cw, local, n))
    system.interfaces = itf


def _interface_flux(system: System, itf, scale, local):
    """The one-pass flux map with the rows on an interface scaled as their materials' views take it
    (:func:`cpsph.discretise.interfaces.symmetric`): by ``scale`` for a patch across the interface (the
    views share g), by ``k_patch / k_i`` for a patch parallel to it (they share the flux)."""
    n = system.n_rows
    rows = np.arange(len(itf.ids)) if local is None else np.asarray(local)
    rows = rows[:n]
    F = system.flux_matrix.tocoo()
    flux = system.flux
    factor = scale[F.row].copy()
    on = itf.on_plane[rows[F.row]]
    if on.any():
        axes = normal_axes(itf, rows[F.row[on]])
        axis = np.argmax(np.abs(flux.normal[F.col[on]]), axis=1)
        parallel = axes[np.arange(len(axis)), axis]
        ratio = flux.k[F.col[on]] / itf.k_own[rows[F.row[on]]]
        factor[np.flatnonzero(on)[parallel]] = ratio[parallel]
    from scipy import sparse

    return sparse.csr_matrix((F.data * factor, (F.row, F.col)), shape=F.shape)


def _affine(system: System, csr, x, a, reach):
    """The flux map of a one-pass operator with CSR weights ``(indptr, indices, e)``
    (:func:`cpsph.system.flux.affine_matrix`)."""
    n = system.n_rows
    ip, ix, e = csr
    S = np.zeros((n, 3))
    col = np.zeros(n)
    for axis in range(3):
        op.scalar(ip, ix, e, np.ascontiguousarray(x[:, axis]), col)
        S[:, axis] = col
    exact = np.zeros((n, 3)) if a is None else a[:n]
    return affine_matrix(system.flux, S, exact, n, system.free, x, SUPPORT * reach)


def closed_normals(system):
    """(normals (n, 3, 3), count (n,)): the outward normals of each free row's zero-flux and flux patches,
    the mirror planes of the compact Laplacian (:mod:`cpsph.discretise.compact`)."""
    n = system.n_rows
    normals = np.zeros((n, 3, 3))
    count = np.zeros(n, dtype=np.int64)
    free = system.free[:n]
    pt, lp = system.patches
    for p in np.flatnonzero(~pt.is_type("dirichlet") & (lp >= 0) & pt.first_piece()):  # a split patch's once
        i = lp[p]
        if i < n and free[i] and count[i] < 3:
            normals[i, count[i]] = pt.normal[p]
            count[i] += 1
    return normals, count


def compact_of(system, x, d0):
    """The compact Laplacian's CSR ``(indptr, indices, weights)`` on the system's neighbours."""
    from ..discretise.compact import compact_laplacian

    normals, count = closed_normals(system)
    return compact_laplacian(system.indptr, system.indices, x, d0, normals, count, system.free[: system.n_rows])


def _blend(system: System, case: Case, particles: Particles, x, local):
    """The compact Laplacian of the stabilising blend, with mirror ghosts on the zero-flux and flux faces."""
    system.compact = compact_of(system, x, particles.d0)
    system.sigma = case.sigma


def operator_matrix(system: System, about=None):
    """The homogeneous operator ``M`` of :meth:`System.homogeneous` (flux faces linearised at ``about``, the
    field on the flux patches' rows; None: the surroundings) as a sparse matrix (one process; every row, the
    Dirichlet rows included as computed, before they are zeroed): for direct steady solves. The sum of the
    terms' matrices (:func:`cpsph.system.terms.assembled`), each built from the stored weights as the term
    applies them."""
    if system.exchange is not None:
        raise ValueError("the operator matrix is assembled in one process")
    return assembled(system.terms, about, system.N)
