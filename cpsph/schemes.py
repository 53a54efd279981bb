"""The three schemes as right-hand sides ``F(T, t)`` of ``T_t = F`` (paper eq. 3), built from :mod:`operators`.

.. math::

    T_t = \\underbrace{\\frac{\\nabla k}{\\rho c} \\cdot \\nabla T}_{\\text{convection}}
        + \\frac{k}{\\rho c} \\nabla^2 T + \\frac{f}{\\rho c}

- ``sph``: traditional SPH, Brookshaw Laplacian and uncorrected kernel gradient, one scalar per pair;
- ``fo-ssph``: corrected gradient, two-pass Laplacian, central convection;
- ``cpsph``: fo-ssph with upwind convection (consistent by default, ``upwind = "literal"`` for the paper's text);
- ``taylor2``, ``taylor4``: one pass of Taylor-corrected (moment) weights, exact for quadratics / quartics
  (:mod:`cpsph.taylor`, which also describes their own boundary closures), one scalar per pair.

Boundary conditions (paper section 3.2): Dirichlet particles are set to the prescribed value at every
stage. On homogeneous-Neumann particles that are not Dirichlet, after the first pass the components of
``q = grad T`` along the outward normal of every Neumann face the particle lies on are removed; those
particles then evolve by the equation. On an edge or corner of orthogonal zero-flux faces this removes
each face's normal component (the exact solution satisfies all of them), a stronger condition than
removing only the component along the normalised sum of the normals. A constant ``k`` has no
convection term, and none is computed.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np
import sympy
from numba import prange

from . import operators as op
from . import taylor
from .case import Case, CaseError
from .config import njit
from .expr import Expr
from .kernels import SUPPORT
from .particles import Particles


@dataclass
class System:
    """The semi-discrete system dT/dt = F(T, t) with its boundary data; holds the precomputed weights.

    Arrays of the field have ``N`` entries: in one process every particle; on an MPI rank its local points,
    the ``n_rows`` owned ones first and then the halo, whose values ``exchange`` fills from their owners.
    """

    method: str
    N: int
    indptr: np.ndarray
    indices: np.ndarray
    kc: np.ndarray  # k / (rho c) per row
    w: np.ndarray | None = None  # (nnz, 3) corrected-gradient weights (two-pass schemes)
    c: np.ndarray | None = None  # (nnz,) convection weights, None when k is constant (two-pass schemes)
    e: np.ndarray | None = None  # (nnz,) sph, taylor2, taylor4: kc Lap + convection
    degree: np.ndarray | None = None  # taylor2, taylor4: the degree of each row's fit (0: Dirichlet)
    neumann_idx: np.ndarray = field(default_factory=lambda: np.zeros(0, np.int64))
    neumann_P: np.ndarray = field(default_factory=lambda: np.zeros((0, 3, 3)))
    source_fn: object = None  # t -> (n_rows,) array f/(rho c), or None
    dirichlet: list = field(default_factory=list)  # [(idx, values or None, expr, xyz)]
    free: np.ndarray | None = None  # bool (N,): not Dirichlet
    neighbours: op.Neighbours | None = None
    h: float = 0.0  # smoothing length
    n_rows: int | None = None  # particles whose F is computed here (default N)
    exchange: object = None  # MPI: fills halo entries of an (N,) or (N, 3) array; None in one process
    sigma: float = 0.0  # blend fraction of the compact Laplacian
    compact: tuple | None = None  # (indptr, indices, weights) of cpsph.compact
    _q: np.ndarray | None = None
    _s: np.ndarray | None = None
    _lc: np.ndarray | None = None

    def __post_init__(self):
        if self.n_rows is None:
            self.n_rows = self.N

    def rhs(self, T, t, out):
        """out <- F(T, t) on the rows; 0 on the Dirichlet rows (the integrator sets those particles itself)."""
        n = self.n_rows
        ip, ix = _unsigned(self.indptr), _unsigned(self.indices)
        if self.exchange is not None:
            self.exchange(T)
        if self.e is not None:  # sph, taylor2, taylor4: one scalar weight per pair
            op.scalar(ip, ix, self.e, T, out)
        else:
            if self.c is None:
                op.gradient(ip, ix, self.w, T, self._q)
            else:
                op.gradient_and_scalar(ip, ix, self.w, self.c, T, self._q, self._s)
            if len(self.neumann_idx):
                op.project(self.neumann_idx, self.neumann_P, self._q)
            if self.exchange is not None:
                self.exchange(self._q)
            op.divergence(ip, ix, self.w, self._q, out)
            rows = out[:n]
            if self.compact is not None:
                cp, ci, cw = self.compact
                op.scalar(_unsigned(cp), _unsigned(ci), cw, T, self._lc)
                rows *= 1.0 - self.sigma
                rows += self.sigma * self._lc
            rows *= self.kc
            if self.c is not None:
                rows += self._s
        if self.source_fn is not None:
            add_source(self.source_fn, out[:n], t)
        zero_dirichlet(self, out)
        return out

    def apply_dirichlet(self, T, t):
        for idx, values, value_at, _ in self.dirichlet:
            if values is not None:
                T[idx] = values
            elif isinstance(value_at, SeparableSource):
                value_at.assign(T, idx, t)
            else:
                T[idx] = value_at(t)
        return T

    def homogeneous(self, v, out):
        """The linear part M v (no source), with Dirichlet particles held at zero: for spectra and dt."""
        source, self.source_fn = self.source_fn, None
        try:
            v = np.where(self.free, v, 0.0)
            self.rhs(v, 0.0, out)
            out[~self.free] = 0.0
        finally:
            self.source_fn = source
        return out


def _unsigned(a: np.ndarray) -> np.ndarray:
    """The same non-negative indices viewed as unsigned (no copy): numba then emits no negative-index
    wraparound in the passes' loops, which kept LLVM from vectorising the gathers (general path at 81^3:
    gradient and divergence 1.4x each, measured)."""
    return a.view(np.uint64 if a.itemsize == 8 else np.uint32)


def coefficient(case: Case, name: str, x) -> np.ndarray:
    """Evaluate material ``name`` on the particles; must be finite and > 0 everywhere."""
    values = getattr(case, name).fn(x[:, 0], x[:, 1], x[:, 2])
    bad = ~(np.isfinite(values) & (values > 0))
    if bad.any():
        i = int(np.argmax(bad))
        raise CaseError(
            f"material.{name}",
            f"must be finite and > 0 at every particle; {name} = {values[i]:g} at ({x[i, 0]:g}, {x[i, 1]:g}, {x[i, 2]:g})",
        )
    return values


def make_system(case: Case, particles: Particles):
    """The system for ``case`` on ``particles`` by the storage path ``case.path`` asks for.

    "general" stores weights per pair (any layout); "stencil" one stencil per lattice class (unperturbed
    box lattices only); "auto" takes the stencil path where it applies.
    """
    if case.path == "stencil" and particles.lattice_shape is None:
        raise CaseError("run.path", '"stencil" needs an unperturbed box lattice; use "general" or "auto"')
    if case.path == "stencil" and case.sigma > 0:
        raise CaseError("run.path", '"stencil" has no stabilising blend yet; use "general" or "auto" with sigma')
    if case.path == "general" or case.sigma > 0:  # the blend lives on the general path only (for now)
        return build_system(case, particles)
    from . import stencil

    # auto: a lattice with 4R + 1 (13 for h = 1.1 d0) particles or more on every axis, so every class occurs
    if case.path == "stencil" or stencil.applies(particles, case.h_factor):
        return stencil.build_stencil_system(case, particles)
    return build_system(case, particles)


def build_system(case: Case, particles: Particles, layout=None, exchange=None) -> System:
    """Precompute neighbours, volumes and weights for ``case.method`` on ``particles``.

    With an MPI ``layout`` (:class:`cpsph.parallel.Layout`) only the rank's owned particles get rows, over
    its local points (owned, then halo); ``exchange`` fills halo values (the volumes here, T and q later).
    """
    d0 = particles.d0
    h = case.h_factor * d0
    if layout is None:
        local, n_rows = None, particles.N
        x = particles.x
        nb = op.find_neighbours(x, SUPPORT * h)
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
    rho, c, k = (coefficient(case, name, x_rows) for name in ("rho", "c", "k"))
    rho_c = rho * c
    kc = k / rho_c
    if case.k.is_constant:
        a = None
    else:
        a = np.column_stack([case.k.diff(axis).fn(x_rows[:, 0], x_rows[:, 1], x_rows[:, 2]) / rho_c for axis in "xyz"])
        if not np.all(np.isfinite(a)):
            raise CaseError("material.k", "its gradient is not finite at every particle")
    system = System(
        case.method, len(x), nb.indptr, nb.indices, kc, neighbours=nb, h=h, n_rows=n_rows, exchange=exchange
    )
    if case.method == "sph":
        system.e = op.sph_weights(x, nb, V, h, kc, a if a is not None else np.zeros((len(x), 3)))
    elif case.method in taylor.METHODS:
        rows = taylor.row_data(case, particles, case.method, local, n_rows)
        try:
            w, system.degree, _ = taylor.moment_weights(x, nb, V, h, *rows)
        except ValueError as exc:
            raise CaseError("particles", str(exc)) from None
        system.e = taylor.fold(w, np.repeat(np.arange(n_rows), np.diff(nb.indptr)), kc, a)
    else:
        try:
            system.w = op.corrected_gradient_weights(x, nb, V, h)
        except ValueError as exc:
            raise CaseError("particles", str(exc)) from None
        if a is not None:
            mode = op.CENTRAL if case.method == "fo-ssph" else op.UPWIND_MODES[case.upwind]
            system.c = op.convection_weights(x, nb, V, h, system.w, a, mode)
            system._s = np.zeros(n_rows)
        system._q = np.zeros((len(x), 3))
    _boundaries(system, case, particles, local)
    if case.sigma > 0:
        _blend(system, case, particles, x, local)
    _source(system, case, x_rows, rho_c)
    if len(x) < 2**31:  # the passes then stream half the index bytes (at 81^3: 297 MB less, 1.2x faster passes)
        system.indices = system.indices.astype(np.int32)
        system.neighbours = op.Neighbours(system.indptr, system.indices)
    return system


def _blend(system: System, case: Case, particles: Particles, x, local):
    """The compact Laplacian of the stabilising blend, with mirror ghosts on the zero-flux faces."""
    from .compact import compact_laplacian

    n = system.n_rows
    local = np.arange(particles.N) if local is None else local
    normals = np.zeros((n, 3, 3))
    count = np.zeros(n, dtype=np.int64)
    free = system.free[:n]
    for face in case.domain.faces:
        if case.boundary[face].type != "neumann":
            continue
        on = np.flatnonzero(particles.faces[face][local[:n]] & free)
        normals[on, count[on]] = particles.outward_normal(face)[local[on]]
        count[on] += 1
    system.compact = compact_laplacian(system.indptr, system.indices, x, particles.d0, normals, count, free)
    system.sigma = case.sigma
    system._lc = np.zeros(n)


def _boundaries(system: System, case: Case, particles: Particles, local=None):
    """Dirichlet groups (rows only), the free mask (all local points) and the Neumann projections (rows)."""
    local = np.arange(particles.N) if local is None else local
    n_rows = system.n_rows
    x = particles.x[local]
    faces = {face: particles.faces[face][local] for face in case.domain.faces}
    dirichlet = np.zeros(len(local), dtype=bool)
    groups: dict = {}  # one group per distinct expression (faces that share one, as boundary.default, merge)
    for face in case.domain.faces:
        bc = case.boundary[face]
        if bc.type != "dirichlet":
            continue
        on = faces[face] & ~dirichlet  # a particle on two Dirichlet faces: the first
        dirichlet |= on
        expr, group = groups.setdefault(bc.T.sym, (bc.T, np.zeros(len(local), dtype=bool)))
        group |= on
    for expr, on in groups.values():
        idx = np.flatnonzero(on[:n_rows])
        xyz = (x[idx, 0], x[idx, 1], x[idx, 2])
        values = expr.fn(*xyz, 0.0) if "t" not in expr.variables else None
        system.dirichlet.append((idx, values, _boundary_values(expr, xyz, len(idx)), xyz))
    system.free = ~dirichlet
    neumann = np.zeros(n_rows, dtype=bool)
    for face in case.domain.faces:
        if case.boundary[face].type == "neumann":
            neumann |= (faces[face] & ~dirichlet)[:n_rows]
    idx = np.flatnonzero(neumann)
    P = np.zeros((len(idx), 3, 3))  # only the Neumann rows: the boundary, not the volume
    for face in case.domain.faces:
        if case.boundary[face].type != "neumann":
            continue
        on = faces[face][idx]
        n = particles.outward_normal(face)[local[idx[on]]]
        P[on] += n[:, :, None] * n[:, None, :]
    system.neumann_idx = idx
    system.neumann_P = np.eye(3)[None] - P


def _source(system: System, case: Case, x, rho_c):
    f = case.f
    if f.is_constant and float(f.sym) == 0.0:
        return
    if "t" not in f.variables:
        s = f.fn(x[:, 0], x[:, 1], x[:, 2]) / rho_c
        system.source_fn = lambda t: s
    else:
        cols = (x[:, 0], x[:, 1], x[:, 2])
        parts = _separate_time(f.sym)
        if parts is None:
            system.source_fn = lambda t: f.fn(*cols, t) / rho_c
        else:
            S = np.array([Expr(str(s), s).fn(*cols) / rho_c for s, _ in parts])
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

    The general form evaluates f on every particle at every stage (at 81^3 a ``cos(10 t)`` broadcast to
    531,441 particles: 18 ms of a 0.17 s step on one thread); here a stage costs one fused sweep. A field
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
