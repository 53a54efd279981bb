"""The ``conservative`` scheme on the general path: the pair weights of :mod:`cpsph.discretise.conservative`
put into a :class:`cpsph.system.general.System` (one scalar weight per pair, ``e_ij = a_ij / (V_i rho_i c_i)``),
its flux patches as a surface source ``A_p q_in,p / (V_i rho_i c_i)`` on their own particle, and the held
regions' flows as reactions: the sum of the pair fluxes into each Dirichlet particle, less what its own
source and flux patches bring, plus the heat its prescribed change stores.

Material regions give the pairs across an interface the displacements each end's material sees
(:mod:`cpsph.discretise.crossings`, docs/materials.md); a tensor k asks for its own moments. What it does
not take is refused here in one line naming the field (:func:`refuse`): the stencil path and the blend
(validation refuses it first). The negative couplings (where
the operator is not an M-matrix) are counted in ``system.monotonicity`` (:func:`monotonicity`), which every
output's report carries.
"""

from __future__ import annotations

import logging

import numpy as np

from ..discretise.cell_fluxes import cell_couplings, lattice_pairs, moment_residual, quadrant_couplings
from ..discretise.conservative import Weights, conservative_weights
from ..discretise.crossings import crossings
from ..discretise.interfaces import material_ids
from ..discretise.particles import box_axes
from ..discretise.patches import box_widths, quadrature_volumes
from ..errors import CaseError
from ..problem.materials import all_materials
from ..schemes import scheme
from .boundary import coefficient, conductivity
from .flux import surface_matrix

ORDER = "second"  # the moments imposed: "first", "trace" or "second" (measured in docs/method.md)
POWER = 1.0  # the correction's least norm weighted by a0^POWER (2: fewer negative couplings; docs/method.md 8a)
UNHELD_ORDER = "second"  # with no held particle: the second moments, on the rows without flux patches only
# (with them too the CG stalls; first moments everywhere made neumann-cube first order: docs/method.md 8a).
# On a part from a surface the first moments: there the second moments' solve took 4x to 7x the set-up and
# gave wild weights or none (the heat sink at 2 mm, a sphere), for a hottest point 0.015 K nearer FEM P2's
CELLS = True  # on a whole box lattice of one material: the dual cells' two-point fluxes (on_cells); False: never
EXACT = 1e-8  # the first moments' relative residual above which the weights are not linearly exact: refused
log = logging.getLogger("cpsph")


def takes(case) -> bool:
    """Whether ``case`` runs the conservative scheme."""
    return scheme(case.method).weights == "conservative"


def refuse(case, ranks: int = 1) -> None:
    """CaseError, naming the field, for what the conservative scheme does not take."""
    if case.path == "stencil":
        raise CaseError(
            "run.path",
            '"stencil" has no conservative scheme (on a box lattice its weights are the cells\' 7-point stencil, '
            'stored on the general path); use "general" or "auto"',
        )
    if case.sigma > 0:
        raise CaseError("run.sigma", '"conservative" takes no blend')


def on_cells(case, particles) -> bool:
    """Whether the weights are the dual cells' two-point fluxes (:mod:`cpsph.discretise.cell_fluxes`): an
    unperturbed box lattice of one material (a tensor: constant and diagonal). With a constant k they meet
    every moment condition exactly with no solve, with a k that varies to O(d0^2); every coupling is
    positive. The least-norm weights of the kernel's couplings need a global solve and have negative
    couplings (docs/method.md 8c). Elsewhere (and with :data:`CELLS` off) the least-norm weights.

    ``run.weights``: "auto" takes the cells on one material; "cells" also where the materials are boxes of
    constant k (each lattice cell one material: exact across their faces, first order at the bars' edges
    and corners where the least-norm weights are nearer at the same spacing, far cheaper at the same
    accuracy: docs/materials.md), and refuses a case the cells cannot take; "least-norm" never."""
    wanted = getattr(case, "weights", "auto")
    if wanted == "least-norm" or not CELLS:
        return False
    fits = _nodes(case, particles) is not None
    if fits and case.k_tensor is not None:
        comps = case.k_tensor
        fits = all(c.is_constant for c in comps) and all(float(c.sym) == 0.0 for c in comps[3:])
    elif fits and case.layered:  # material boxes: their faces are lattice planes, each lattice cell one material
        fits = wanted == "cells" and all(m.box is not None and m.where is None and m.k.is_constant
                                         for m in case.materials) and case.k.is_constant  # fmt: skip
    # one isotropic material: a k that varies takes its faces' k at their quadrants (O(d0^2) in the first
    # moments, exact for a linear k and a quadratic T; 18 times below taylor2's error on dirichlet-variable)
    if wanted == "cells" and not fits:
        raise CaseError(
            "run.weights",
            '"cells" takes an unjittered box lattice of one material (a tensor k constant and diagonal) or with '
            'material boxes of constant k (not where regions); use "auto" or "least-norm"',
        )
    return fits


def _nodes(case, particles):
    """(nx, ny, nz) where every particle is a node of the box's rectilinear lattice, x fastest (uniform or
    with material boxes' planes between, :func:`cpsph.discretise.particles.box_axes`; not jittered), else
    None."""
    if particles.lattice_shape is not None:
        return particles.lattice_shape
    if case.domain.generator != "box" or case.jitter != 0:
        return None
    shape = tuple(len(c) for c in box_axes(case)[0])
    return shape if int(np.prod(shape)) == particles.N else None


def cell_neighbours(case, particles):
    """The CSR lists of the two-point fluxes: each node's neighbours along the axes (:func:`on_cells`)."""
    from ..discretise.operators import Neighbours

    return Neighbours(*lattice_pairs(_nodes(case, particles)))


def build(system, case, particles, x, rho_c, layout=None, order=None, weighted=True, power=None):
    """Set the conservative weights, the flux map and the reactions on ``system`` (after its boundaries).

    On an MPI rank (``layout``) the weights are those of the whole particle set, built on every rank alike
    (:func:`_global_weights`: the correction couples every pair, so a rank's share alone would not give the
    one-process weights), and the rank keeps its rows' entries: the same operator as one process, the set-up
    not divided among the ranks."""
    refuse(case, 1 if layout is None else 2)
    n = system.n_rows
    V = np.asarray(quadrature_volumes(case, particles), dtype=float)
    wanted = None
    if layout is None:
        free = system.free
        pt, lp = system.patches
        k = coefficient(case, "k", x)
        if on_cells(case, particles):
            w, wanted = _cell_weights(case, particles, system.indptr, system.indices, x, V, k, free, pt, lp), "second"
        else:
            w, wanted = _weights(case, particles, system.indptr, system.indices, x, V, k, free, pt, lp, system.h,
                                 order, weighted, power)  # fmt: skip
        a = w.a
        rows = np.repeat(np.arange(n), np.diff(system.indptr))
        capacity = V * rho_c
        system.monotonicity = monotonicity(a, rows, free, n)
    else:
        w, wanted, a, mono = _global_weights(case, particles, system, layout, V, order, weighted, power)
        rows = np.repeat(np.arange(n), np.diff(system.indptr))
        capacity = np.zeros(len(x))
        capacity[:n] = V[layout.local[:n]] * rho_c
        V = V[layout.local]
        system.monotonicity = mono
    system.e = a / capacity[rows]
    system.capacity = capacity  # V rho c: diag(capacity) M is symmetric (cpsph.solve.symmetric)
    system.conservative = w
    system.monotonicity = {**system.monotonicity, "moments": w.order, "first_moment_rows": w.first_rows}
    mono = system.monotonicity
    log.info(
        f"conservative: {mono['negative_rows']} of {mono['rows']} free particles have a negative coupling "
        f"(the most negative {mono['most_negative']:.3g} of its row's diagonal)"
    )
    if not w.exact:
        log.info(f"conservative: the cells with a k that varies meet the moment conditions to {w.residual:.2g} (O(d0^2))")
    elif not w.residual <= EXACT:  # also NaN: a run on these weights would not be exact for linear fields
        raise CaseError(
            "run.method",
            f'"conservative": the moment conditions are not met on these particles (relative residual '
            f"{w.residual:.2g}); use taylor2, or another spacing",
        )
    if w.first_rows and w.order != "first":
        log.info(
            f"conservative: {w.first_rows} free rows (beside flux faces or interfaces) impose the first moments "
            f"only, the others the {w.order}"
        )
    if w.order != wanted:
        log.warning(
            f"conservative: the {wanted} moments could not be met on these particles; the weights meet the "
            f"{w.order} moments only (exact for linear fields, below second order)"
        )
    pt, lp = system.patches
    if system.flux is not None:
        system.flux_matrix = surface_matrix(system.flux, system.kc, V, n)
    estimate = _inner_faces(system, x, a, pt, lp) if on_cells(case, particles) else None
    system.reactions = _reactions(system, a, rows, capacity, pt, lp, estimate)
    return system


def _area_vectors(x, free, pt, lp):
    """S (N, 3): each free particle's patches' area vectors on non-Dirichlet faces (``lp``: each patch's point)."""
    closed = ~pt.is_type("dirichlet") & (lp >= 0)
    closed[closed] &= free[lp[closed]]
    S = np.zeros((len(x), 3))
    np.add.at(S, lp[closed], pt.area[closed, None] * pt.normal[closed])
    return S


def _cell_weights(case, particles, indptr, indices, x, V, k, free, pt, lp):
    """The dual cells' two-point fluxes (:func:`on_cells`) as :class:`Weights` on the CSR lists, with the
    moment conditions' residual measured as the least-norm weights' is: round-off for a constant k (on
    material boxes over the rows of one material), O(d0^2) for a k that varies (``Weights.exact`` False)."""
    K = conductivity(case, x)
    k_axes = np.ascontiguousarray(np.repeat(k[:, None], 3, axis=1) if K is None else K[:, :3], dtype=float)
    varying = not case.layered and K is None and not case.k.is_constant
    if case.layered or varying:
        a = quadrant_couplings(indptr, indices, x, box_axes(case)[0], lambda p: coefficient(case, "k", p),
                               particles.d0)  # fmt: skip
    else:
        a = cell_couplings(indptr, np.asarray(indices, dtype=np.int64), np.ascontiguousarray(x, dtype=float),
                           box_widths(case, particles), k_axes, float(particles.d0))  # fmt: skip
    S = _area_vectors(x, free, pt, lp)
    second = np.zeros((len(x), 6))
    second[:, :3] = V[:, None] * k_axes
    one = free & _one_material(case, particles) if case.layered else free  # an interface row's k is its cell's
    target = -k_axes * S + (V[:, None] * _k_gradient(case, x, None) if varying else 0.0)
    residual = moment_residual(indptr, indices, x, a, one, target, second, particles.d0)
    rows = np.repeat(np.arange(len(indptr) - 1, dtype=np.int64), np.diff(indptr))
    cols = np.asarray(indices, dtype=np.int64)
    axis = np.argmax(np.abs(x[cols] - x[rows]), axis=1)
    pair = 3 * np.minimum(rows, cols) + axis  # an id per unordered pair along the axes (not compact)
    active = free[rows] | free[cols]
    neg = active & (a < 0)
    return Weights(
        a=a, pair=pair, residual=residual, inconsistency=0.0, negative=int(neg.sum()) // 2,
        pairs=int(active.sum()) // 2, negative_rows=int(np.unique(rows[neg & free[rows]]).size), order="second",
        exact=not varying,
    )  # fmt: skip


def _one_material(case, particles):
    """(N,) bool: the particles whose dual cell lies in one material (the other rows' moment conditions
    are those of the piecewise-linear field, which the interface patch test checks instead)."""
    from ..discretise.interfaces import shares

    return (shares(case, particles)[0] > 1.0 - 1e-12).any(axis=1)


def _weights(case, particles, indptr, indices, x, V, k, free, pt, lp, h, order, weighted, power):
    """(Weights, the moments asked for) on the CSR lists ``indptr, indices`` over the points ``x`` (``lp``: each
    patch's point, -1 off them). ``k``: each particle's own material's (isotropic part of a tensor)."""
    S = _area_vectors(x, free, pt, lp)
    held = bool((~free).any())
    unheld = UNHELD_ORDER if not case.domain.curved else "first"  # a part from a surface: see UNHELD_ORDER
    wanted = (ORDER if held else unheld) if order is None else order
    ids = cross = None
    if case.layered:
        ids = material_ids(case, particles)
        d0 = particles.d0
        cross = lambda I, J: crossings(case, x, I, J, ids, k, d0)  # noqa: E731
    w = conservative_weights(
        indptr, indices, x, V, k, h, particles.d0, free, S, _k_gradient(case, x, ids), order=wanted,
        weighted=weighted, power=POWER if power is None else power, K=conductivity(case, x), ids=ids,
        crossings=cross, flux_rows_first=not held,
    )  # fmt: skip
    if w.crossings:
        log.info(
            f"conservative: {w.crossings} crossings of material interfaces by neighbour pairs"
            + (f", {w.unresolved} with the pair's direction for the interface's normal" if w.unresolved else "")
        )
    return w, wanted


def _k_gradient(case, x, ids):
    """grad k of each particle's own material (a tensor: div K, its rows' divergence), (N, 3); None where k
    is constant everywhere."""
    if case.k_tensor is not None:
        from ..problem.materials import TENSOR_INDEX

        comps = case.k_tensor
        if all(c.is_constant for c in comps):
            return None
        out = np.zeros((len(x), 3))
        for a in range(3):
            for b, axis in enumerate("xyz"):
                out[:, a] += comps[TENSOR_INDEX[a][b]].diff(axis).fn(x[:, 0], x[:, 1], x[:, 2])
        return out
    materials = all_materials(case)
    if all(m.k.is_constant for m in materials):
        return None
    ids = np.zeros(len(x), dtype=np.int64) if ids is None else ids
    out = np.zeros((len(x), 3))
    for m, mat in enumerate(materials):
        on = ids == m
        if on.any() and not mat.k.is_constant:
            out[on] = np.column_stack(
                [np.broadcast_to(mat.k.diff(a).fn(x[on, 0], x[on, 1], x[on, 2]), (int(on.sum()),)) for a in "xyz"]
            )
    return out


def _global_weights(case, particles, system, layout, V, order, weighted, power):
    """The one-process weights on every particle, and the entries of this rank's rows: (Weights, the moments
    asked for, a per local CSR entry, the monotonicity of the whole set)."""
    from ..discretise import operators as op
    from ..discretise.kernels import SUPPORT
    from ..discretise.patches import patches_of

    N = particles.N
    x = particles.x
    cells = on_cells(case, particles)
    nb = cell_neighbours(case, particles) if cells else op.find_neighbours(x, SUPPORT * system.h)
    pt = patches_of(case, particles)
    free = ~pt.dirichlet_particles(N)
    k = coefficient(case, "k", x)
    if cells:
        w, wanted = _cell_weights(case, particles, nb.indptr, nb.indices, x, V, k, free, pt, pt.particle), "second"
    else:
        w, wanted = _weights(case, particles, nb.indptr, nb.indices, x, V, k, free, pt, pt.particle, system.h,
                             order, weighted, power)  # fmt: skip
    rows = np.repeat(np.arange(N, dtype=np.int64), np.diff(nb.indptr))
    keys = rows * N + nb.indices.astype(np.int64)  # ascending: rows in order, columns ascending within a row
    n = system.n_rows
    local = np.asarray(layout.local, dtype=np.int64)
    mine = local[np.repeat(np.arange(n), np.diff(system.indptr))] * N + local[system.indices.astype(np.int64)]
    at = np.minimum(np.searchsorted(keys, mine), len(keys) - 1)
    found = keys[at] == mine
    if cells:  # the rank's lists hold the kernel's support: the pairs off the axes carry nothing
        return w, wanted, np.where(found, w.a[at], 0.0), monotonicity(w.a, rows, free, N)
    if not found.all():
        raise RuntimeError("a rank's neighbour pair is not a pair of the whole set")  # the halo is one support deep
    return w, wanted, w.a[at], monotonicity(w.a, rows, free, N)


def monotonicity(a, rows, free, n) -> dict:
    """How far the pair couplings are from an M-matrix, on the free rows (JSON-ready): ``negative_rows`` of
    ``rows`` free particles have a coupling ``a_ij < 0`` (there the discrete maximum principle can fail),
    ``negative_couplings`` of their ``couplings`` (CSR entries: a pair of two free particles counts at both
    ends), and ``most_negative = min a_ij / a_ii`` over the free rows whose diagonal ``a_ii = sum_j a_ij``
    (the conduction part of ``-V rho c L_ii``) is positive: 0 where every coupling is non-negative, -0.1
    where a neighbour takes a tenth of the row's weight with the wrong sign; ``no_diagonal`` counts the free
    rows whose couplings sum to <= 0. ``a``: per CSR entry, ``rows`` its row."""
    on = free[rows] & (rows < n)
    diag = np.bincount(rows[on], a[on], minlength=len(free))
    neg = on & (a < 0)
    bad = np.zeros(len(free), dtype=bool)
    bad[rows[neg]] = True
    seen = neg & (diag[rows] > 0)
    return {
        "rows": int(free[:n].sum()),
        "negative_rows": int(bad.sum()),
        "couplings": int(on.sum()),
        "negative_couplings": int(neg.sum()),
        "most_negative": float(min((a[seen] / diag[rows[seen]]).min(), 0.0)) if seen.any() else 0.0,
        "no_diagonal": int((free[:n] & ~(diag[:n] > 0)).sum()),
    }


def _inner_faces(system, x, a, pt, lp):
    """The two-point fluxes' estimate of each Dirichlet patch's flow (:func:`_reactions`), as the sparse map
    ``T -> E`` (patches x points): the flux ``a_ji (T_j - T_i)`` through the face of the particle's dual
    cell opposite the patch (i its neighbour along the patch's inward normal), times the patch's share of
    that face (its area over the particle's Dirichlet patches' with the same normal); 0 for the others."""
    from scipy import sparse

    n = system.n_rows
    on = np.flatnonzero(pt.is_type("dirichlet") & (lp >= 0) & (lp < n))
    if not len(on):
        return None
    indptr, cols = system.indptr, np.asarray(system.indices, dtype=np.int64)
    j = lp[on]
    counts = indptr[j + 1] - indptr[j]
    of = np.repeat(np.arange(len(on)), counts)  # each candidate entry's patch
    e = indptr[j][of] + np.arange(int(counts.sum())) - np.repeat(np.cumsum(counts) - counts, counts)
    d = x[cols[e]] - x[j[of]]
    r = np.linalg.norm(d, axis=1)
    hit = np.flatnonzero(np.einsum("ij,ij->i", d / r[:, None], pt.normal[on][of]) < -1.0 + 1e-9)  # inward
    hit = hit[np.argsort(-r[hit], kind="stable")]  # the nearest last: it is the one kept (an MPI rank's lists
    entry = np.full(len(on), -1, dtype=np.int64)  # hold the kernel's support, the farther pairs along it too)
    entry[of[hit]] = e[hit]
    normal = pt.normal[on]
    axis = np.argmax(np.abs(normal), axis=1)
    code = 6 * j + 2 * axis + (normal[np.arange(len(on)), axis] > 0)  # the particle's face of that normal
    _, group = np.unique(code, return_inverse=True)
    share = pt.area[on] / np.bincount(group, pt.area[on])[group]
    has = entry >= 0
    w = share[has] * a[entry[has]]
    rows_p = np.concatenate([on[has], on[has]])
    cols_p = np.concatenate([j[has], cols[entry[has]]])
    return sparse.csr_matrix((np.concatenate([w, -w]), (rows_p, cols_p)), shape=(pt.P, len(x)))


def _reactions(system, a, rows, capacity, pt, lp, estimate=None):
    """``(T, t, rate, inflow) -> (P,)`` the flow into each Dirichlet patch (W, inward positive): per Dirichlet
    particle j, ``R_j = V_j rho_j c_j dT_j/dt - V_j f_j - sum_i a_ji (T_i - T_j) - (its flux patches' A q_in)``,
    shared among its Dirichlet patches by area. ``rate``: dT/dt on the rows (0 off the Dirichlet ones),
    ``inflow``: A_p q_in,p per patch (0 off the flux patches).

    ``estimate`` (sparse, patches x points; None: none) shares ``R_j`` otherwise: each patch first takes
    its estimate ``E_p = (estimate T)_p`` and only what is left, ``R_j - sum_p E_p``, goes by area. By area
    alone the heat that enters through one face of an edge and leaves through the other is split evenly, an
    error of O(d0^2) per edge particle: the regions' flows first order. With the two-point fluxes
    (:func:`_inner_faces`) ``E_p`` is the flux through the dual cell's face opposite the patch, and the
    rest the cell's storage and source, O(V): the flows second order (docs/method.md 8c). The least-norm
    weights have none: there the pair fluxes of the free particles near an edge into the held particles of
    both faces, kernel-long, are split by no condition, and a patch flux from a gradient fitted at the edge
    particle (tried) moved the box's errors by 1.1 to 4 times but left them first order."""
    n = system.n_rows
    held = ~system.free[:n]
    cols = system.indices
    capacity = capacity[:n]
    dir_patch = pt.is_type("dirichlet") & (lp >= 0) & (lp < n)
    dir_area = np.bincount(lp[dir_patch], pt.area[dir_patch], minlength=n)
    on_rows = (lp >= 0) & (lp < n)

    def reactions(T, t, rate, inflow):
        pair_in = np.bincount(rows, a * (T[cols] - T[rows]), minlength=n)  # sum_i a_ji (T_i - T_j)
        R = capacity * rate - pair_in - np.bincount(lp[on_rows], inflow[on_rows], minlength=n)
        if system.source_fn is not None:
            from .boundary import add_source

            src = np.zeros(n)
            add_source(system.source_fn, src, t)
            R -= capacity * src
        R = np.where(held, R, 0.0)
        out = np.zeros(pt.P)
        if estimate is not None:
            E = estimate @ T
            has = E != 0
            R = R - np.bincount(lp[has], E[has], minlength=n)
            out += E
        share = np.zeros(n)
        np.divide(R, dir_area, out=share, where=dir_area > 0)
        out[dir_patch] += share[lp[dir_patch]] * pt.area[dir_patch]
        return out

    return reactions
