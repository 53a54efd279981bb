"""Boundary and source data shared by both storage paths: the material coefficients on the particles,
the Dirichlet groups, the zero-flux projections, the flux terms and the source term ``f / (rho c)``.

Boundary conditions (paper section 3.2, and docs/boundaries.md for the flux faces): Dirichlet particles
are set to the prescribed value at every stage. On the other boundary particles, after the first pass the
components of ``q = grad T`` along the outward normal of every zero-flux or flux patch the particle has are
removed, and on a flux patch replaced by the prescribed normal gradient ``g = q_in / k``; those particles
then evolve by the equation. With a tensor k the same acts on the flux ``F = K q`` instead (its normal
component removed, then ``n q_in`` added: ``n . K grad T = q_in``, the conormal condition). On an edge or corner of orthogonal faces this imposes each face's condition
(the exact solution satisfies all of them), a stronger condition than one along the normalised sum of the
normals.
"""

from __future__ import annotations

import numpy as np
import sympy
from numba import prange

from ..config import njit
from ..discretise.interfaces import heat_capacity, interfaces_of
from ..discretise.particles import Particles
from ..discretise.patches import patches_of
from ..errors import CaseError
from ..problem import conditions
from ..problem.case import Case
from ..problem.expr import Expr
from ..problem.fields import key
from ..problem.materials import TENSOR_INDEX, all_materials, assign
from ..problem.materials import values as material_values
from ..schemes import scheme
from .flux import FluxTerms

TENSOR_CHUNK = 65_536  # rows per eigenvalue solve of the positive-definiteness check (bounded memory)


def coefficient(case: Case, name: str, x, ids=None) -> np.ndarray:
    """Evaluate material coefficient ``name`` at the points ``x``, each from the material holding it
    (``ids``: :func:`cpsph.problem.materials.assign`, computed when not given); must be finite and > 0.
    A tensor k (``case.k_tensor``) must be positive definite at every point (:func:`conductivity`); its
    value here is the isotropic part ``tr K / 3``."""
    if name == "k" and case.k_tensor is not None:
        conductivity(case, x)
    if not case.layered:
        values = getattr(case, name).fn(x[:, 0], x[:, 1], x[:, 2])
        ids = np.zeros(len(x), dtype=np.int64)
    else:
        ids = assign(case, x) if ids is None else ids
        values = material_values(case, name, x, ids)
    bad = ~(np.isfinite(values) & (values > 0))
    if bad.any():
        i = int(np.argmax(bad))
        raise CaseError(
            _field(case, ids[i], name),
            f"must be finite and > 0 at every particle; {name} = {values[i]:g} at ({x[i, 0]:g}, {x[i, 1]:g}, {x[i, 2]:g})",
        )
    return values


def conductivity(case: Case, x) -> np.ndarray | None:
    """The tensor k at the points ``x`` as ``(n, 6)`` (xx, yy, zz, xy, xz, yz), or None for an isotropic k.

    Refuses (CaseError, ``material.k``) a component that is not finite, or a tensor that is not positive
    definite (smallest eigenvalue <= 0: heat would flow up the gradient along its eigenvector), naming the
    point and the eigenvalue."""
    if case.k_tensor is None:
        return None
    x = np.asarray(x, dtype=float)
    K = np.empty((len(x), 6))
    for m, e in enumerate(case.k_tensor):
        K[:, m] = np.broadcast_to(e.fn(x[:, 0], x[:, 1], x[:, 2]), (len(x),))
    finite = np.all(np.isfinite(K), axis=1)
    if not finite.all():
        i = int(np.argmin(finite))
        raise CaseError("material.k", f"must be finite at every particle; not at ({_point(x[i])})")
    for start in range(0, len(x), TENSOR_CHUNK):
        block = K[start : start + TENSOR_CHUNK]
        smallest = np.linalg.eigvalsh(tensor_matrices(block))[:, 0]
        bad = ~(smallest > 0)
        if bad.any():
            i = int(np.argmax(bad))
            raise CaseError(
                "material.k",
                f"must be positive definite at every particle; its smallest eigenvalue is {smallest[i]:g} "
                f"at ({_point(x[start + i])})",
            )
    return K


def tensor_matrices(K) -> np.ndarray:
    """``(n, 3, 3)`` symmetric matrices from the ``(n, 6)`` components (xx, yy, zz, xy, xz, yz)."""
    return np.asarray(K)[:, np.array(TENSOR_INDEX)]


def _point(p) -> str:
    return f"{p[0]:g}, {p[1]:g}, {p[2]:g}"


def _field(case: Case, m: int, name: str) -> str:
    """The case-file field of coefficient ``name`` of material number ``m`` (0: the default)."""
    return f"material.{name}" if m == 0 else f"material.{key(case.materials[m - 1].name)}.{name}"


def material(case: Case, x, particles: Particles | None = None, rows=None) -> tuple:
    """``(rho c, k / (rho c), a)`` on the particles ``x``, with ``a = grad k / (rho c)`` as (n, 3), or None
    when k is constant (then there is no convection term).

    With material regions (``case.layered``) the particles' own materials (``rows``: the particle numbers
    of ``x`` in ``particles``), rho c averaged over an interface particle's cell
    (:mod:`cpsph.discretise.interfaces`), and ``a`` from each material's own k.

    A tensor k (checked positive definite here) has no convection term: its flux form ``div(K grad T)``
    holds ``grad K . grad T`` already; ``k`` is then its isotropic part ``tr K / 3``."""
    if case.layered:
        return _layered(case, particles, np.arange(particles.N) if rows is None else rows)
    rho, c, k = (coefficient(case, name, x) for name in ("rho", "c", "k"))
    rho_c = rho * c
    if case.k.is_constant or case.k_tensor is not None:
        return rho_c, k / rho_c, None
    a = np.column_stack([case.k.diff(axis).fn(x[:, 0], x[:, 1], x[:, 2]) / rho_c for axis in "xyz"])
    if not np.all(np.isfinite(a)):
        raise CaseError("material.k", "its gradient is not finite at every particle")
    return rho_c, k / rho_c, a


def _layered(case: Case, particles: Particles, rows) -> tuple:
    itf = interfaces_of(case, particles)
    x = particles.x
    for name in ("rho", "c", "k"):
        coefficient(case, name, x, itf.ids)  # every material positive where it holds a particle
    rho_c = heat_capacity(case, particles, itf.ids)[rows]
    k = itf.k_own[rows]
    ids = itf.ids[rows]
    materials = all_materials(case)
    if all(m.k.is_constant for m in materials):
        return rho_c, k / rho_c, None
    a = np.zeros((len(rows), 3))
    xr = x[rows]
    for m, mat in enumerate(materials):
        on = ids == m
        if on.any() and not mat.k.is_constant:
            a[on] = np.column_stack([mat.k.diff(axis).fn(xr[on, 0], xr[on, 1], xr[on, 2]) for axis in "xyz"])
    a /= rho_c[:, None]
    if not np.all(np.isfinite(a)):
        raise CaseError("material.k", "its gradient is not finite at every particle")
    return rho_c, k / rho_c, a


def boundaries(system, case: Case, particles: Particles, local=None):
    """Dirichlet groups (rows only), the free mask (all local points), the projections and the flux terms
    (rows), from the boundary patches of :mod:`cpsph.discretise.patches`.

    A particle with a patch in a Dirichlet region is held at the value of its first one. On every other
    boundary row the normal components of ``q = grad T`` along the normals of its zero-flux and flux patches
    are removed (``P = I - sum n n^T``, the patches of one particle lie on orthogonal faces; the pieces of
    a split patch count once); the flux patches then put back ``n g`` with ``g = q_in / k``
    (:class:`FluxTerms`; the pieces of a split patch by their share of its area). On an MPI rank whose flux faces
    enter through the one-pass map, the flux terms hold the halo particles' flux patches after the rows'
    (:func:`halo_flux_patches`).
    """
    local = np.arange(particles.N) if local is None else local
    n_rows = system.n_rows
    x = particles.x[local]
    pt = patches_of(case, particles)
    inv = np.full(particles.N, -1, dtype=np.int64)
    inv[local] = np.arange(len(local))
    lp = inv[pt.particle]  # each patch's local point (-1: not on this rank)
    on_rank = lp >= 0
    is_dir = pt.is_type("dirichlet") & on_rank
    dirichlet = np.zeros(len(local), dtype=bool)
    dirichlet[lp[is_dir]] = True
    first = np.flatnonzero(is_dir)
    _, keep = np.unique(lp[first], return_index=True)
    first = first[keep]  # the first Dirichlet patch of each Dirichlet point (patches are in face order)
    groups: dict = {}  # one group per distinct expression (regions that share one merge)
    for p in first:
        b = case.boundary[pt.names[pt.region[p]]]
        groups.setdefault(b.T.sym, (b.T, []))[1].append(lp[p])
    for expr, members in groups.values():
        idx = np.sort(np.array(members, dtype=np.int64))
        idx = idx[idx < n_rows]
        xyz = (x[idx, 0], x[idx, 1], x[idx, 2])
        values = expr.fn(*xyz, 0.0) if "t" not in expr.variables else None
        system.dirichlet.append((idx, values, _boundary_values(expr, xyz, len(idx)), xyz))
    system.free = ~dirichlet
    closed = on_rank & ~pt.is_type("dirichlet")  # zero-flux and flux patches
    closed[closed] &= (lp[closed] < n_rows) & ~dirichlet[lp[closed]]
    rows = lp[closed]
    idx = np.unique(rows)
    P = np.zeros((len(idx), 3, 3))  # only those rows: the boundary, not the volume
    # one normal per particle and face: the pieces of a patch a region's edge split share theirs
    once = closed & pt.first_piece()
    n = pt.normal[once]
    np.add.at(P, np.searchsorted(idx, lp[once]), n[:, :, None] * n[:, None, :])
    system.neumann_idx = idx
    system.neumann_P = np.eye(3)[None] - P
    flux = closed & pt.is_type(*conditions.flux_types())
    sel = np.flatnonzero(flux)
    if n_rows < len(local) and _maps_to_nearest(case):
        sel = np.concatenate([sel, halo_flux_patches(pt, lp, n_rows, dirichlet)])
    if len(sel):
        system.flux = FluxTerms(case, pt, sel, lp, particles.x, coefficient(case, "k", particles.x[pt.particle[sel]]))
    else:
        system.flux = None
    system.patches = (pt, lp)


def _maps_to_nearest(case: Case) -> bool:
    """Whether the case's flux faces enter through the one-pass map of :func:`cpsph.system.flux.affine_matrix`
    (``taylor2``, ``taylor4``, and the blend's compact Laplacian), whose rows take the nearest patch."""
    return scheme(case.method).weights == "moment" or case.sigma > 0


def halo_flux_patches(pt, lp, n_rows: int, dirichlet) -> np.ndarray:
    """The flux patches of an MPI rank's halo particles (``lp >= n_rows``) that are not held (``dirichlet``:
    the local points with a Dirichlet patch), in patch order.

    The one-pass map gives row i the flux patch of each face nearest to it within one support, a patch that
    may sit on another particle (a row inside the part, or a boundary row beside a flux region that does not
    cover its own face), and near a rank's boundary on a particle of another rank. Such a patch's particle is a
    neighbour of the row (the blend's map reaches ``3 d0``: beyond the halo's ``3 h`` when ``h < d0``, a case
    left uncovered), so in the halo: a rank that holds these patches after its own chooses from the
    same patches as one process and builds the same map, and their ``g = q_in / k`` comes from the halo's
    field, which the exchange fills before every evaluation. Their owners count their flows (the reports
    build their flux terms from the owned patches only)."""
    on = (lp >= n_rows) & pt.is_type(*conditions.flux_types())
    on[on] &= ~dirichlet[lp[on]]
    return np.flatnonzero(on)


def source(system, case: Case, x, rho_c, octants=None):
    """``f / (rho c)`` on the rows ``x``. ``octants``: ``(rows, points (8, m, 3), volumes (8, m))`` of the
    interface particles (:func:`cpsph.discretise.interfaces.octants`), where f is the volume mean over the
    cell's octants, as rho c is (a source that jumps with the material enters each half of the cell)."""
    f = case.f
    if f.is_constant and float(f.sym) == 0.0:
        return

    def at_rows(fn, *t):
        values = np.broadcast_to(np.asarray(fn(x[:, 0], x[:, 1], x[:, 2], *t), dtype=float), (len(x),)).copy()
        if octants is not None and len(octants[0]):
            rows, pts, vols = octants
            samples = np.array([np.broadcast_to(fn(p[:, 0], p[:, 1], p[:, 2], *t), (len(rows),)) for p in pts])
            values[rows] = (vols * samples).sum(axis=0) / vols.sum(axis=0)
        return values

    if "t" not in f.variables:
        s = at_rows(f.fn) / rho_c
        system.source_fn = lambda t: s
    else:
        parts = _separate_time(f.sym)
        if parts is None:
            system.source_fn = lambda t: at_rows(f.fn, t) / rho_c
        else:
            S = np.array([at_rows(Expr(str(s), s).fn) / rho_c for s, _ in parts])
            system.source_fn = SeparableSource(S, [Expr(str(tau), tau) for _, tau in parts])


def _boundary_values(expr: Expr, xyz, n: int):
    """``t -> T_b(x, t)`` on one Dirichlet group: the space x time parts evaluated once where they separate.

    Evaluating the whole expression at every stage cost 0.28 ms per stage on the 9,600 boundary particles
    of a 41^3 box (``dirichlet-constant``: a sum of sines times ``exp(-0.1 pi^2 t)``), 4% of a step.
    """
    parts = _separate_time(expr.sym) if "t" in expr.variables else None
    if parts is None:
        return lambda t: expr.fn(*xyz, t)
    S = np.array([np.broadcast_to(np.asarray(Expr(str(s), s).fn(*xyz), dtype=float), (n,)) for s, _ in parts])
    return SeparableSource(S, [Expr(str(tau), tau) for _, tau in parts])


def _separate_time(sym, max_terms: int = 4):
    """``f = sum_m s_m(x) tau_m(t)`` from the additive terms of f, or None (then f is evaluated as a whole).

    Each term splits as (factor free of t) x (factor of t alone); terms with the same time factor share one
    spatial field. A term whose t factor also holds x, y or z (``sin(x + t)``) is not separable.
    """
    t = next(s for s in sym.free_symbols if s.name == "t")
    groups: dict = {}
    for term in sympy.Add.make_args(sym):
        s_part, t_part = term.as_independent(t, as_Add=False)
        if not t_part.free_symbols <= {t}:
            return None
        groups[t_part] = groups.get(t_part, 0) + s_part
    return list((s, tau) for tau, s in groups.items()) if len(groups) <= max_terms else None


class SeparableSource:
    """``t -> sum_m tau_m(t) S_m`` with the spatial fields ``S_m = s_m(x) / (rho c)`` evaluated once.

    The general form evaluates f on every particle at every stage (docs/performance.md); here a stage costs
    one fused sweep. A field
    that is the same on every particle (``10 cos(10 t)`` with rho c constant) is kept as one number, so the
    sweep reads only the fields that vary. Returns the same buffer on every call (read it before the next call).
    """

    def __init__(self, S, taus):
        S = np.asarray(S, dtype=float)
        uniform = np.array([bool(np.all(row == row[0])) for row in S]) if S.shape[1] else np.ones(len(S), bool)
        self.S = np.ascontiguousarray(S[~uniform])  # (K, n) the fields that vary
        self.taus = [tau for tau, u in zip(taus, uniform, strict=True) if not u]
        self.uniform = S[uniform, 0] if S.shape[1] else np.zeros(0)
        self.utaus = [tau for tau, u in zip(taus, uniform, strict=True) if u]
        self._tau = [_scalar_in_t(tau) for tau in self.taus]
        self._utau = [_scalar_in_t(tau) for tau in self.utaus]
        self.buffer = np.empty(S.shape[1])

    def __call__(self, t):
        _combine(self.S, self.coefficients(t), self.constant(t), self.buffer, False)
        return self.buffer

    def coefficients(self, t):
        """tau_m(t) of the fields that vary."""
        return np.array([tau(t) for tau in self._tau], dtype=float)

    def constant(self, t) -> float:
        """The uniform part, sum over the uniform fields of tau_m(t) S_m."""
        return float(sum(u * tau(t) for u, tau in zip(self.uniform, self._utau)))

    def assign(self, T, idx, t):
        """T[idx] = the values at t, in one sweep (the Dirichlet particles of one group)."""
        _assign(T, idx, self.S, self.coefficients(t), self.constant(t))

    def parts(self, t):
        """(S, tau(t), constant): what a kernel needs to add the source in its own sweep."""
        return self.S, self.coefficients(t), self.constant(t)


NO_SOURCE = (np.zeros((0, 1)), np.zeros(0), 0.0)  # the ``parts`` of no source


def _scalar_in_t(tau: Expr):
    """``t -> float(tau(t))`` through the math module (0.1 us a call against 13 us for numpy's broadcast,
    which at six Dirichlet groups and a few terms was 5% of a step at 41^3); numpy where math refuses."""
    t_sym = next((v for v in tau.sym.free_symbols if v.name == "t"), sympy.Symbol("t"))
    fn = sympy.lambdify([t_sym], tau.sym, modules="math")

    def value(t):
        try:
            return float(fn(t))
        except Exception:  # a domain error (numpy gives inf / nan) or a function math lacks (sign, Heaviside)
            return float(tau.fn(0.0, 0.0, 0.0, t))

    return value


def add_source(source_fn, out, t):
    """out += source_fn(t); a :class:`SeparableSource` adds its terms in the same sweep (no buffer pass)."""
    if isinstance(source_fn, SeparableSource):
        _combine(source_fn.S, source_fn.coefficients(t), source_fn.constant(t), out, True)
    else:
        out += source_fn(t)


def zero_dirichlet(system, out):
    """F = 0 on the Dirichlet rows: their values are set, not integrated (the class-stencil path skips them)."""
    for idx, *_ in system.dirichlet:
        _zero(out, idx)


@njit(parallel=True)
def _zero(out, idx):
    """out[idx] = 0 (a numpy fancy assignment is serial: 50 us at 41^3)."""
    for m in prange(len(idx)):
        out[idx[m]] = 0.0


@njit(parallel=True)
def _assign(T, idx, S, coeffs, c0):
    """T[idx[m]] = c0 + sum_k coeffs[k] S[k, m]."""
    for m in prange(len(idx)):
        v = c0
        for k in range(S.shape[0]):
            v += coeffs[k] * S[k, m]
        T[idx[m]] = v


@njit(parallel=True)
def _combine(S, coeffs, c0, out, add):
    """out = c0 + sum_m coeffs[m] S[m], or out += that when ``add`` (one sweep)."""
    for i in prange(len(out)):
        v = (out[i] if add else 0.0) + c0
        for m in range(S.shape[0]):
            v += coeffs[m] * S[m, i]
        out[i] = v
