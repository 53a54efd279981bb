"""An independent finite-element solver for cpsph's box cases as they are: materials by region and boundary
regions (scikit-fem hexahedra), steady and transient, with the per-region heat flows and per-material stored
heat that cpsph reports (docs/boundaries.md), to check cpsph's reports against.

Problem. Find T in the Lagrange space V_h of Q1 (8-node) or Q2 (27-node) hexahedra, T = g on the Dirichlet
regions, with, for every v in V_h vanishing there,

    (rho c T_t, v) + (k grad T, grad v) = (f, v) + sum_r (q_in,r(T), v)_r,
    q_in = q + h (T_inf - T) + eps sigma (T_amb^4 - T^4)          (each term where the region gives it),

the sum over the flux-type regions (flux, convection, radiation; neumann regions add nothing). In matrix
form M T' + G(T, t) = 0 on the free nodes, with G(T, t) = K T + sum_r [H_r T + N_r(T)] - F(t) - B(t),
K = (k grad phi_j, grad phi_i), M = (rho c phi_j, phi_i), H_r = (h phi_j, phi_i)_r,
N_r(T) = (eps sigma (T^4 - T_amb^4), phi_i)_r, F = (f, phi_i), B = sum_r (q + h T_inf, phi_i)_r.

Mesh, aligned with the materials. The Q1 nodes are the lattice of
:func:`cpsph.discretise.particles.box_axes` (each interval cut into ``refine`` equal ones), whose planes
include the faces of every material box, so no element straddles a box interface and the coefficients,
taken from :func:`cpsph.problem.materials.values` at the quadrature points (inside the elements), are
each element's own material's. Q2 uses the same element grid (its dofs: those nodes plus the edge, face
and cell midpoints), not elements spanning two intervals: box_axes gives each layer the whole number of
intervals nearest its thickness over d0 (the n = 21 wall gets 7, 3 and 10), so pairing intervals would
cross material planes; the price is 8x the Q1 dofs on the same grid. Materials selected by ``where``
alone are not aligned: their elements see the jump at the quadrature points (first order there).

Boundary regions own facets. A boundary facet belongs to the first region (in the case's order,
``default`` last) whose faces include its face and whose ``where`` holds at the facet's centre with its
face's outward normal (nx, ny, nz): cpsph's rule for patches (:mod:`cpsph.discretise.patches`), taken at
facet centres, which lie strictly between lattice planes, so a ``where`` split on a lattice plane is
exact (no ties) and a region's area is the sum of its facets' (staircase otherwise). cpsph refuses two
regions that claim one patch; here the first wins. The nodes of a Dirichlet region's facets are held
(strong imposition); a node on two Dirichlet regions takes the first in face order xmin ... zmax, then
region order. Boundary integrals use each region's facets with the volume's Gauss rule.

Flows (W, inward positive) and balance. A flux-type region's flow is its inward flux at the solution,
Q_r = integral_r q_in(T_h) dA (its held edge nodes included); neumann: 0; a Dirichlet region's is the
reaction R_i = (M T' + G(T))_i summed over the nodes it holds. Since sum_i phi_i = 1, summing the rows
gives dE/dt = S + sum_r Q_r with E = (rho c T, 1), S = (f, 1): ``balance`` = sum_r Q_r + S - dE/dt is
minus the sum of the free rows' residuals, round-off with "direct". In the transient, T' at an output is
the semi-discrete rate, M_ff T'_f = -G_f(T) - M_fd g'(t) (g' the Dirichlet expression's t-derivative;
Jacobi-preconditioned CG to 1e-13), so the Dirichlet flows and dE/dt are instantaneous values at the
output time, and the trapezoidal rule on dE/dt over one Crank-Nicolson step is the step's change of E. Per material: its volume and stored heat (rho c T, 1)_m at
the quadrature points it holds. Surface temperatures: min and max over the nodes of a region's facets,
the mean area-weighted (integral_r T dA / A_r); a region that owns no facet reports area 0, flow 0 and
NaN temperatures.

Steady: G(T) = 0; linear in one solve, with radiation by Newton's method from T = mean(T_amb), whose
first step is the solution linearised about T_amb (as :func:`cpsph.fem.steady.steady_box`). Transient: Crank-Nicolson (theta = 1/2, second order)
with a Rannacher start, the first two steps taken as four backward-Euler half-steps: a Dirichlet value
that differs from T0 is a jump at t = 0, whose stiff modes Crank-Nicolson (amplification -> -1) would
carry undamped; backward Euler with dt/2 has the matrix M + dt/2 J of Crank-Nicolson's own, so the start
costs no factorisation. Each step solves

    M (T1 - T0) / dt_s + theta G(T1, t1) + (1 - theta) G(T0, t0) = 0 on the free nodes, T1 = g(t1) held,

by Newton's method (one step when G is linear; the matrix M + theta dt_s dG/dT factorised once when h does
not depend on t and nothing radiates). ``scheme="euler"`` gives backward Euler throughout.

scikit-fem and pyamg (the ``compare`` extra) are imported inside the functions only.
"""

from __future__ import annotations

import math
import time
from dataclasses import dataclass, field

import numpy as np
import scipy.sparse as sp

from ..errors import CaseError
from ..problem import conditions
from ..problem.case import Case, check_steady
from ..problem.domain import BOX_FACES
from ..problem.materials import all_materials, assign
from ..problem.materials import values as material_values
from ..problem.regions import check_flux_values
from .box import INTORDER, ORDERS, require
from .steady import NEWTON_MAX, NEWTON_RTOL, STEADY_SOLVERS, SteadyLinear

RTOL = 1e-12  # the "amg" CG's relative residual
_NORMALS = {f: np.eye(3)[("xyz".index(f[0]))] * (-1.0 if f.endswith("min") else 1.0) for f in BOX_FACES}


@dataclass
class RegionFlow:
    """One boundary region at one instant: ``area`` (m^2, its facets'), ``flow`` (W, inward positive),
    ``T_min`` / ``T_max`` over the nodes of its facets, ``T_mean`` area-weighted; ``facets`` its count."""

    name: str
    type: str
    area: float
    flow: float
    T_min: float
    T_max: float
    T_mean: float
    facets: int


@dataclass
class MaterialHeat:
    """One material at one instant: ``volume`` (m^3, of its quadrature points) and ``stored`` heat
    (J, integral of rho c T over it; relative to T = 0)."""

    name: str
    volume: float
    stored: float


@dataclass
class Snapshot:
    """The reports at one instant ``t`` (None: steady): ``T`` at the dofs, ``regions`` and ``materials``
    by name, ``sources`` = (f, 1) (W), ``rate`` = dE/dt (W; 0 in the steady state)."""

    t: float | None
    T: np.ndarray
    regions: dict
    materials: dict
    sources: float
    rate: float

    @property
    def flow(self) -> float:
        """The total inward heat flow through the boundary (W)."""
        return float(sum(r.flow for r in self.regions.values()))

    @property
    def stored(self) -> float:
        return float(sum(m.stored for m in self.materials.values()))

    @property
    def balance(self) -> float:
        """sum_r Q_r + S - dE/dt (W): zero up to the solver's residual."""
        return self.flow + self.sources - self.rate

    @property
    def imbalance(self) -> float:
        """``balance`` relative to the largest of the flows, the sources and the rate."""
        scale = max([abs(r.flow) for r in self.regions.values()] + [abs(self.sources), abs(self.rate)])
        return abs(self.balance) / scale if scale > 0 else 0.0


@dataclass
class CaseSteadyResult:
    """:func:`solve_case_steady`: ``x`` (N, 3) the dofs' coordinates, ``state`` the :class:`Snapshot`
    (``T``, ``regions``, ``materials``, ``balance`` also as attributes here), ``axes`` the Q1 node
    coordinates per axis; ``timings`` seconds of "assemble" (mesh, bases, coefficients, matrices,
    condensation), "setup" (factorisation or AMG hierarchy; per Newton step for "direct"), "solve"
    (triangular or CG solves, Newton's residuals), "report" (flows, heat); ``dofs`` all nodes,
    ``unknowns`` the free ones, ``nnz`` the condensed matrix's entries; ``newton`` steps after the first
    solve; ``iterations`` CG iterations (0 for "direct")."""

    x: np.ndarray
    state: Snapshot
    axes: list
    order: int
    solver: str
    timings: dict
    dofs: int
    unknowns: int
    nnz: int
    elements: int
    newton: int = 0
    iterations: int = 0

    @property
    def T(self) -> np.ndarray:
        return self.state.T

    @property
    def regions(self) -> dict:
        return self.state.regions

    @property
    def materials(self) -> dict:
        return self.state.materials

    @property
    def balance(self) -> float:
        return self.state.balance

    @property
    def total_s(self) -> float:
        return float(sum(self.timings.values()))


@dataclass
class Region:
    """A boundary region's facets and its facet quadrature: ``I`` (points x dofs) interpolates, ``w`` the
    points' weights, ``xq`` (3, points) their coordinates, ``dofs`` the nodes of its facets."""

    name: str
    bc: object
    facets: np.ndarray
    I: sp.csr_matrix | None = None
    w: np.ndarray | None = None
    xq: np.ndarray | None = None
    dofs: np.ndarray | None = None
    cache: dict = field(default_factory=dict)


def interpolation(basis) -> sp.csr_matrix:
    """I with I @ T = T at the basis's quadrature points (element-major, as ``basis.dx.ravel()``)."""
    nel, nqp = basis.dx.shape
    rows = np.arange(nel * nqp).reshape(nel, nqp)
    parts_r, parts_c, parts_v = [], [], []
    for i, phi in enumerate(basis.basis):
        parts_r.append(rows.ravel())
        parts_c.append(np.broadcast_to(basis.element_dofs[i][:, None], (nel, nqp)).ravel())
        parts_v.append(np.asarray(phi[0]).ravel())
    I = sp.csr_matrix(
        (np.concatenate(parts_v), (np.concatenate(parts_r), np.concatenate(parts_c))), shape=(nel * nqp, basis.N)
    )
    I.eliminate_zeros()  # a facet basis carries the element's dofs that vanish on the facet
    return I


def aligned_axes(case: Case, refine: int = 1) -> list:
    """The Q1 node coordinates per axis: :func:`box_axes`'s lattice with every interval cut in ``refine``."""
    from ..discretise.particles import box_axes

    axes, _ = box_axes(case)
    if refine == 1:
        return [np.asarray(a, dtype=float) for a in axes]
    out = []
    for a in axes:
        a = np.asarray(a, dtype=float)
        steps = np.linspace(0.0, 1.0, refine + 1)[:-1]
        fine = (a[:-1, None] + np.diff(a)[:, None] * steps[None, :]).ravel()
        out.append(np.concatenate([fine, a[-1:]]))
    return out


class Problem:
    """A case assembled on the aligned mesh: matrices, regions, and G(T, t), its Jacobian and the reports."""

    def __init__(self, case: Case, order: int, refine: int):
        if order not in ORDERS:
            raise CaseError("order", f"must be one of {', '.join(map(str, ORDERS))}, got {order!r}")
        if isinstance(refine, bool) or not isinstance(refine, int) or refine < 1:
            raise CaseError("refine", f"must be an integer >= 1, got {refine!r}")
        if case.domain.shape != "box":
            raise CaseError("domain.shape", f"the FEM case solver meshes a box only, got {case.domain.shape!r}")
        skfem = require("skfem", "scikit-fem")
        from skfem.helpers import dot, grad

        self.case, self.order, self.skfem = case, order, skfem
        self.axes = aligned_axes(case, refine)
        mesh = skfem.MeshHex.init_tensor(*self.axes)
        element = skfem.ElementHex1() if order == 1 else skfem.ElementHex2()
        basis = skfem.Basis(mesh, element, intorder=INTORDER[order])
        self.mesh, self.element, self.basis = mesh, element, basis
        self.N = basis.N
        self.x = np.ascontiguousarray(basis.doflocs.T)
        self.h_min = float(min(np.diff(a).min() for a in self.axes))

        xq = np.asarray(basis.global_coordinates())  # (3, nel, nqp)
        self.xq = xq.reshape(3, -1)
        self.dx = np.asarray(basis.dx).ravel()
        self.ids = assign(case, self.xq.T)
        self.materials = all_materials(case)
        coefficient = {name: self._coefficient(name) for name in ("rho", "c", "k")}
        self.k = coefficient["k"]
        self.rho_c = coefficient["rho"] * coefficient["c"]
        shape = np.shape(basis.dx)

        @skfem.BilinearForm
        def stiffness(u, v, w):
            return w.k * dot(grad(u), grad(v))

        @skfem.BilinearForm
        def mass(u, v, w):
            return w.rho_c * u * v

        @skfem.LinearForm
        def load(v, w):
            return w.f * v

        self._load = load
        self.K = skfem.asm(stiffness, basis, k=self.k.reshape(shape)).tocsr()
        self._mass, self._M = mass, None
        self._source_cache = {}
        self._lattice_ijk()
        self._regions()

    @property
    def M(self) -> sp.csr_matrix:
        """The mass matrix (rho c phi_j, phi_i), assembled when first asked for (the transient's)."""
        if self._M is None:
            self._M = self.skfem.asm(self._mass, self.basis, rho_c=self.rho_c.reshape(np.shape(self.basis.dx))).tocsr()
        return self._M

    # --- set-up -------------------------------------------------------------------------------------------

    def _coefficient(self, name: str) -> np.ndarray:
        v = material_values(self.case, name, self.xq.T, self.ids)
        bad = ~(np.isfinite(v) & (v > 0))
        if bad.any():
            i = int(np.argmax(bad))
            m = int(self.ids[i])
            where = f"material.{name}" if m == 0 else f"material.{self.materials[m].name}.{name}"
            at = ", ".join(f"{c:g}" for c in self.xq[:, i])
            raise CaseError(where, f"must be finite and > 0 at every quadrature point; {v[i]:g} at ({at})")
        return v

    def _lattice_ijk(self):
        """Integer lattice indices of the dofs (per axis, the rank of the coordinate): the nested-dissection
        order of the direct solver (an element edge every ``order`` indices)."""
        ijk = np.empty((3, self.N), dtype=np.int64)
        for a in range(3):
            keys = np.rint((self.x[:, a] - self.axes[a][0]) / (1e-6 * self.h_min)).astype(np.int64)
            _, ijk[a] = np.unique(keys, return_inverse=True)
        self.ijk = ijk

    def _regions(self):
        """Each boundary facet's region (the ownership rule at facet centres), the regions' facet bases and
        the held nodes with the region holding each."""
        case, mesh, skfem = self.case, self.mesh, self.skfem
        lower, upper = np.array(case.domain.lower), np.array(case.domain.upper)
        facets = mesh.boundary_facets()
        centre = mesh.p[:, mesh.facets[:, facets]].mean(axis=1)  # (3, nb)
        face_of = np.full(len(facets), -1, dtype=np.int64)
        tol = 1e-6 * self.h_min
        for f, face in enumerate(BOX_FACES):
            a = "xyz".index(face[0])
            plane = lower[a] if face.endswith("min") else upper[a]
            face_of[np.abs(centre[a] - plane) < tol] = f
        if (face_of < 0).any():
            raise RuntimeError("a boundary facet off the box's faces")  # a scikit-fem layout change
        normal = np.array([_NORMALS[f] for f in BOX_FACES])[face_of].T  # (3, nb)
        owner = np.full(len(facets), -1, dtype=np.int64)
        names = list(case.boundary)
        for r, name in enumerate(names):
            b = case.boundary[name]
            sel = owner < 0
            if b.faces:
                sel &= np.isin(face_of, [BOX_FACES.index(f) for f in b.faces])
            if b.where is not None and sel.any():
                at = dict(x=centre[0], y=centre[1], z=centre[2], nx=normal[0], ny=normal[1], nz=normal[2])
                sel &= b.where.test(at)
            owner[sel] = r
        if (owner < 0).any():
            i = int(np.argmax(owner < 0))
            at = ", ".join(f"{c:g}" for c in centre[:, i])
            raise CaseError(
                "boundary",
                f"{int((owner < 0).sum())} boundary facets belong to no region, the first centred at ({at}) on "
                f"{BOX_FACES[face_of[i]]}; add [boundary.default] or widen a region's where",
            )
        self.regions = []
        for r, name in enumerate(names):
            region = Region(name, case.boundary[name], facets[owner == r])
            if len(region.facets):
                fb = skfem.FacetBasis(mesh, self.element, facets=region.facets, intorder=INTORDER[self.order])
                region.I = interpolation(fb)
                region.w = np.asarray(fb.dx).ravel()
                region.xq = np.asarray(fb.global_coordinates()).reshape(3, -1)
                region.dofs = np.unique(self.basis.get_dofs(facets=region.facets).flatten())
            self.regions.append(region)
        # held nodes: face by face (xmin ... zmax), then the regions in order, the first to hold a node keeps it
        self.holder = np.full(self.N, -1, dtype=np.int64)
        self.held = []  # (region index, its held dofs, its Dirichlet expression)
        for f in range(len(BOX_FACES)):
            for r, region in enumerate(self.regions):
                if not region.bc.held:
                    continue
                mine = facets[(owner == r) & (face_of == f)]
                if not len(mine):
                    continue
                dofs = np.unique(self.basis.get_dofs(facets=mine).flatten())
                dofs = dofs[self.holder[dofs] < 0]
                self.holder[dofs] = r
                self.held.append((r, dofs))
        self.fixed = np.flatnonzero(self.holder >= 0)
        self.free = np.flatnonzero(self.holder < 0)
        self.fluxing = [r for r in self.regions if r.bc.is_flux and r.I is not None]
        self.radiating = [r for r in self.fluxing if r.bc.emissivity is not None]
        self.time_dependent_h = any(r.bc.h is not None and "t" in r.bc.h.variables for r in self.fluxing)

    # --- data at an instant ---------------------------------------------------------------------------------

    def flux_data(self, region: Region, t: float) -> dict:
        """The region's flux coefficients at its quadrature points at time ``t`` (q, h, T_inf, emissivity, T_amb,
        each present when given), checked; kept while they do not depend on t."""
        key = region.cache.get("key")
        if key is not None and (key == t or not region.cache["timed"]):
            return region.cache["data"]
        b, x = region.bc, region.xq
        data, timed = {}, False
        for name, e in b.coefficients().items():
            v = np.asarray(e.fn(x[0], x[1], x[2], t), dtype=float)
            check_flux_values(name, v, f"boundary.{region.name}.{name}", x.T)
            data[name] = v
            timed |= "t" in e.variables
        region.cache.update(key=t, timed=timed, data=data)
        return data

    def inward_flux(self, region: Region, Tq: np.ndarray, t: float) -> np.ndarray:
        """q_in = q + h (T_inf - T) + eps sigma (T_amb^4 - T^4) at the region's quadrature points: the sum of the
        region's flux parts (:mod:`cpsph.problem.conditions`), as the particle operator sums them."""
        return conditions.inflow(self.flux_data(region, t), Tq)

    def source(self, t: float):
        """(F, f at the quadrature points): the load (f, phi_i) at time t; kept when f does not depend on t."""
        f = self.case.f
        key = t if "t" in f.variables else None
        if key not in self._source_cache:
            fq = np.asarray(f.fn(*self.xq, t), dtype=float) * np.ones(self.xq.shape[1])
            if not np.isfinite(fq).all():
                raise CaseError("source.f", "is not finite at every quadrature point")
            F = np.zeros(self.N)
            if fq.any():
                F = self.skfem.asm(self._load, self.basis, f=fq.reshape(np.shape(self.basis.dx)))
            if key is not None:
                self._source_cache.clear()
            self._source_cache[key] = (F, fq)
        return self._source_cache[key]

    def dirichlet(self, t: float, derivative: bool = False) -> np.ndarray:
        """The held values g(t) (or dg/dt) at the fixed dofs, in ``self.fixed``'s order."""
        out = np.zeros(self.N)
        for r, dofs in self.held:
            e = self.regions[r].bc.T
            if derivative:
                if "t" not in e.variables:
                    continue
                key = ("dT/dt", r)
                if key not in self.regions[r].cache:
                    self.regions[r].cache[key] = e.diff("t")
                e = self.regions[r].cache[key]
            out[dofs] = e.fn(*self.x[dofs].T, t)
        return out[self.fixed]

    def G(self, T: np.ndarray, t: float) -> np.ndarray:
        """G(T, t) = K T - F(t) - sum_r (q_in,r(T), phi_i)_r: the steady residual on every dof."""
        out = self.K @ T - self.source(t)[0]
        for r in self.fluxing:
            out -= r.I.T @ (r.w * self.inward_flux(r, r.I @ T, t))
        return out

    def jacobian(self, T: np.ndarray, t: float) -> sp.csr_matrix:
        """dG/dT = K + sum_r (h + 4 eps sigma T^3) (phi_j, phi_i)_r."""
        J = self.K
        for r in self.fluxing:
            s = -conditions.slope(self.flux_data(r, t), r.I @ T)  # -d q_in / dT
            if s.any():
                J = J + r.I.T @ sp.diags(r.w * s) @ r.I
        return J.tocsr()

    def report(self, T: np.ndarray, t: float, rate: np.ndarray | None, time_of: float | None) -> Snapshot:
        """The :class:`Snapshot` of T (with T' = ``rate`` at every dof, None in the steady state)."""
        residual = self.G(T, t)
        if rate is not None:
            residual += self.M @ rate
        regions = {}
        for r, region in enumerate(self.regions):
            if region.I is None:
                regions[region.name] = RegionFlow(region.name, region.bc.type, 0.0, 0.0, *(math.nan,) * 3, 0)
                continue
            Tq = region.I @ T
            area = float(region.w.sum())
            if region.bc.held:
                flow = float(residual[self.holder == r].sum())
            elif region.bc.is_flux:
                flow = float(np.dot(region.w, self.inward_flux(region, Tq, t)))
            else:
                flow = 0.0
            Tn = T[region.dofs]
            regions[region.name] = RegionFlow(
                region.name,
                region.bc.type,
                area,
                flow,
                float(Tn.min()),
                float(Tn.max()),
                float(np.dot(region.w, Tq) / area),
                len(region.facets),
            )
        Tv = np.asarray(self.basis.interpolate(T)).ravel()
        heat = self.dx * self.rho_c * Tv
        materials = {}
        for m, mat in enumerate(self.materials):
            on = self.ids == m
            materials[mat.name] = MaterialHeat(mat.name, float(self.dx[on].sum()), float(heat[on].sum()))
        sources = float(np.dot(self.dx, self.source(t)[1]))
        return Snapshot(
            time_of, T.copy(), regions, materials, sources, 0.0 if rate is None else float((self.M @ rate).sum())
        )

    def linear(self, solver: str, free: np.ndarray) -> SteadyLinear:
        return SteadyLinear(solver, RTOL, self.ijk[:, free], self.order)


def check_solver(solver):
    if solver not in STEADY_SOLVERS:
        raise CaseError("solver", f"must be one of {', '.join(STEADY_SOLVERS)}, got {solver!r}")
    if solver == "amg":
        require("pyamg", "pyamg")


def solve_case_steady(case: Case, order: int = 1, solver: str = "direct", refine: int = 1) -> CaseSteadyResult:
    """The steady state G(T) = 0 of a box case by Q1 or Q2 hexahedra on the material-aligned mesh.

    Parameters
    ----------
    case : Case
        A box case (any particle settings but the spacing are ignored); its data must not depend on t.
    order : {1, 2}
        Q1 (8-node) or Q2 (27-node) elements, on the same element grid (see the module docstring).
    solver : {"direct", "amg"}
        SuperLU in nested-dissection order, or CG preconditioned by pyamg's smoothed aggregation
        (relative residual 1e-12), as :func:`cpsph.fem.steady.steady_box`.
    refine : int
        Cut every interval of the :func:`box_axes` lattice into this many.

    Returns
    -------
    CaseSteadyResult
        T at the dofs, per-region flows and surface temperatures, per-material volume and stored heat,
        the balance sum_r Q_r + S, timings and counts.

    Linear problems take one solve from T = 0 on the free nodes. With radiation, Newton's method from
    T = mean(T_amb) on the free nodes, whose first step is the solution linearised about T_amb,
    eps sigma T^4 ~ eps sigma T_amb^4 + 4 eps sigma T_amb^3 (T - T_amb), to max|dT| <= 1e-10 max|T|.
    """
    check_solver(solver)
    check_steady(case)
    timings = {"assemble": 0.0, "setup": 0.0, "solve": 0.0, "report": 0.0}
    start = time.perf_counter()
    p = Problem(case, order, refine)
    if not p.fixed.size and not any(r.bc.type in ("convection", "radiation") or r.bc.h is not None for r in p.fluxing):
        raise CaseError("boundary", "no dirichlet, convection or radiation region: the steady problem is singular")
    free, fixed = p.free, p.fixed
    T = np.zeros(p.N)
    T[fixed] = p.dirichlet(0.0)
    if p.radiating:  # the first iterate: G linearised about T_amb (the residual's Jacobian there)
        T_amb = np.concatenate([p.flux_data(r, 0.0)["T_amb"] for r in p.radiating])
        T[free] = float(np.mean(T_amb))
    J = p.jacobian(T, 0.0)[free][:, free].tocsr()
    timings["assemble"] = time.perf_counter() - start

    linear = p.linear(solver, free)
    iterations, newton = 0, 0
    while True:
        if newton == 0 or solver == "direct":  # "amg" keeps the first hierarchy as Newton's preconditioner
            start = time.perf_counter()
            linear.setup(J)
            timings["setup"] += time.perf_counter() - start
        start = time.perf_counter()
        step, its = linear.solve(J, -p.G(T, 0.0)[free])
        T[free] += step
        iterations += its
        done = not p.radiating or np.max(np.abs(step)) <= NEWTON_RTOL * max(np.max(np.abs(T)), 1e-300)
        if not done:
            if newton >= NEWTON_MAX:
                raise RuntimeError(f"radiation: Newton did not converge in {NEWTON_MAX} steps")
            newton += 1
            J = p.jacobian(T, 0.0)[free][:, free].tocsr()
        timings["solve"] += time.perf_counter() - start
        if done:
            break

    start = time.perf_counter()
    state = p.report(T, 0.0, None, None)
    timings["report"] = time.perf_counter() - start
    return CaseSteadyResult(
        x=p.x,
        state=state,
        axes=p.axes,
        order=order,
        solver=solver,
        timings=timings,
        dofs=int(p.N),
        unknowns=int(free.size),
        nnz=int(J.nnz),
        elements=int(p.mesh.nelements),
        newton=newton,
        iterations=int(iterations),
    )
