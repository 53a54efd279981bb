"""The finite-element yardstick for parts given by their surface: scikit-fem P1 or P2 tetrahedra on a tetgen
mesh of a closed triangulated :class:`~cpsph.problem.surface.Surface`, steady and transient, with boundary
regions (:class:`~cpsph.problem.regions.Boundary`) on the surface's named groups, and the per-region heat
flows and surface temperatures, the stored heat and the wall times (meshing included) that cpsph reports.

Problem, as :mod:`cpsph.fem.case` (whose ``Problem`` gives the residual G, its Jacobian, the Dirichlet
values and the reports; here the mesh, coefficients, regions and held dofs are built): T in V_h (P1 or P2 on
straight-sided tetrahedra), T = g on the Dirichlet regions, for every v in V_h vanishing there
(rho c T_t, v) + (k grad T, grad v) = (f, v) + sum_r (q_in,r(T), v)_r, q_in = q + h (T_inf - T)
+ eps sigma (T_amb^4 - T^4). Convection adds h (phi_j, phi_i)_r to the matrix (Robin), flux (q, phi_i)_r
to the load, neumann nothing; radiation: Newton's method on G.

Mesh. tetgen meshes the surface as a piecewise-linear complex (``-pq`` with a minimum dihedral angle and
radius-edge ratio, ``-a`` a volume bound, ``-M``: no merging of nearly coplanar input facets, so the
boundary is the input polygon exactly); a spacing s asks for the regular tetrahedron's volume s^3/(6 sqrt 2).
Each boundary facet's group comes from tetgen's facet markers (input triangles marked group + 1); one
without a valid marker gets the group of the input triangle holding its centroid (KD-tree candidates, then
a plane-distance and barycentric test, then every triangle). The mesh's volume must be the surface's
(divergence theorem). On a curved part the error includes the polygon's chordal error, O(surface edge^2).

Regions own facets. A boundary facet belongs to the region whose ``faces`` hold its group (every group
when empty) and whose ``where`` holds at the facet's centroid with its outward unit normal (nx, ny, nz);
``default`` takes the facets no other takes; a facet taken by two regions, or by none, is refused. The dofs
of a Dirichlet region's facets are held (strong imposition), a dof on two such regions by the first.

Flows (W, inward positive), as fem_case: a flux-type region's integral of q_in(T_h) over its facets, a
neumann region's 0, a Dirichlet region's reaction (M T' + G(T))_i summed over the dofs it holds; hence
sum_r Q_r + S = dE/dt to the solver's residual, S = (f, 1), E = (rho c T, 1). Surface T: min and max over
the dofs of a region's facets, the mean area-weighted.

Steady: one solve (Newton from T = mean(T_amb) with radiation). Transient: Crank-Nicolson with Rannacher's
start (the first two steps as four backward-Euler half-steps, whose matrix M + dt/2 J is Crank-Nicolson's)
or backward Euler, as :mod:`cpsph.fem.transient`, the reports at each output using the semi-discrete
rate T'. tetgen, scikit-fem and pyamg are imported inside the functions only.
"""

from __future__ import annotations

import math
import time
from dataclasses import dataclass, field
from types import SimpleNamespace

import numpy as np
import scipy.sparse as sp

from ..errors import CaseError
from ..problem.surface import Surface
from .box import INTORDER, ORDERS, require, time_grid
from .case import RTOL, Problem, Region, Snapshot, interpolation
from .steady import NEWTON_MAX, NEWTON_RTOL, SteadyLinear, checked_values
from .transient import SCHEMES, MassSolver, default_step, march

MIN_DIHEDRAL = 10.0  # tetgen -q: the smallest dihedral angle (degrees) ...
MIN_RATIO = 1.5  # ... and the largest radius-edge ratio it keeps
VOLUME_RTOL = 1e-8  # the tet mesh's volume against the surface's
AREA_RTOL = 1e-9  # a merged mesh's facet area per group against the surface's
SOLVERS = ("auto", "direct", "amg", "jacobi")
DIRECT_MAX = 5_000  # "auto": SuperLU up to this many unknowns (3-D fill grows fast), CG above
_EDGES = ((0, 1), (0, 2), (0, 3), (1, 2), (1, 3), (2, 3))
_CANDIDATES = 16  # nearest centroids tried per point before trying every triangle or tetrahedron
_DATA = ("T", "q", "h", "T_inf", "emissivity", "T_amb")


# --- meshing ------------------------------------------------------------------------------------------------


def mesh_surface(surface: Surface, max_volume=None, spacing=None, mindihedral=MIN_DIHEDRAL, minratio=MIN_RATIO,
                 merge: bool = False):  # fmt: skip
    """Tetrahedralise a closed surface with tetgen: ``(nodes (M, 3), tets (E, 4), (faces (B, 3), groups (B,)),
    seconds)``: the boundary facets (node triples) with their groups (indices into ``surface.names``) and the
    meshing wall time. ``spacing`` s bounds the volume by s^3 / (6 sqrt 2) (tetgen's mean edge is near
    0.85 s), ``max_volume`` directly; neither: quality refinement only.

    ``merge=True`` lets tetgen merge adjacent coplanar input facets (its default; without it ``-M``), so that
    it re-triangulates each planar face in its plane. Why: manifold3d triangulates a holed face as a fan of
    slivers, and kept as separate facets tetgen refines around them to tens of thousands of nodes at any
    spacing (a P1 system that defeats the AMG-CG solve). The boundary is then no longer the input's triangles,
    so each group's facet area is checked against the surface's (relative 1e-9) besides the volume."""
    if not isinstance(surface, Surface):
        raise CaseError("surface", f"must be a cpsph.problem.surface.Surface, got {type(surface).__name__}")
    if spacing is not None and max_volume is not None:
        raise CaseError("spacing", "give spacing or max_volume, not both")
    if spacing is not None:
        max_volume = _positive(spacing, "spacing") ** 3 / (6 * math.sqrt(2))
    elif max_volume is not None:
        max_volume = _positive(max_volume, "max_volume")
    tetgen = require("tetgen", "tetgen")
    start = time.perf_counter()
    tg = tetgen.TetGen(
        np.ascontiguousarray(surface.vertices, dtype=np.float64),
        np.ascontiguousarray(surface.triangles, dtype=np.int32),
        (np.asarray(surface.groups) + 1).astype(np.int32),
    )
    options = dict(order=1, quality=True, mindihedral=float(mindihedral), minratio=float(minratio))
    if not merge:
        options["nomergefacet"] = True
    if max_volume is not None:
        options.update(fixedvolume=True, maxvolume=float(max_volume))
    try:
        nodes, tets, _, markers = tg.tetrahedralize(**options)
    except RuntimeError as exc:
        raise CaseError("surface", f"tetgen could not mesh {surface.source or 'the surface'}: {exc}") from None
    nodes, tets = np.asarray(nodes, dtype=np.float64), np.asarray(tets, dtype=np.int64)
    faces, groups = np.asarray(tg.trifaces, dtype=np.int64), np.asarray(markers, dtype=np.int64) - 1
    p = nodes[tets]
    volume = np.abs(np.einsum("ij,ij->i", p[:, 1] - p[:, 0], np.cross(p[:, 2] - p[:, 0], p[:, 3] - p[:, 0])))
    if not abs(volume.sum() / 6 - surface.volume) <= VOLUME_RTOL * abs(surface.volume):
        raise CaseError(
            "surface",
            f"the tet mesh's volume {volume.sum() / 6:.9g} differs from the surface's {surface.volume:.9g}: "
            "the surface must be closed, outward-wound and free of self-intersections",
        )
    bad = (groups < 0) | (groups >= len(surface.names))
    if bad.any():  # tetgen gave no marker: the input triangle that holds the facet's centroid
        groups[bad] = _groups_by_geometry(surface, nodes[faces[bad]].mean(axis=1))
    if merge:
        _check_group_areas(surface, nodes, faces, groups)
    return nodes, tets, (faces, groups), time.perf_counter() - start


def _check_group_areas(surface: Surface, nodes, faces, groups, rtol=AREA_RTOL):
    """Refuse a mesh whose boundary facets of some group do not cover that group's area of ``surface``."""
    c = nodes[faces]
    area = 0.5 * np.linalg.norm(np.cross(c[:, 1] - c[:, 0], c[:, 2] - c[:, 0]), axis=1)
    for g, name in enumerate(surface.names):
        want = float(surface.triangle_areas[surface.groups == g].sum())
        got = float(area[groups == g].sum())
        if not abs(got - want) <= rtol * abs(want):
            raise CaseError("surface", f"the tet mesh's facets of {name!r} cover {got:.9g}, the surface's {want:.9g}")


def _locate(centres, points, score, threshold, what, name="points"):
    """Per point, the candidate (an index into ``centres``) of highest ``score(points, cand) >= threshold``
    among the nearest centres, or among all for the points none of those passes; none at all is refused."""
    from scipy.spatial import cKDTree

    _, cand = cKDTree(centres).query(points, min(_CANDIDATES, len(centres)))
    best, value = score(points, np.asarray(cand).reshape(len(points), -1))
    for i in np.flatnonzero(value < threshold):
        b, v = score(points[i : i + 1], np.arange(len(centres))[None, :])
        best[i], value[i] = b[0], v[0]
    if (value < threshold).any():
        i = int(np.argmax(value < threshold))
        raise CaseError(name, f"{int((value < threshold).sum())} points lie {what}, the first ({_point(points[i])})")
    return best


def _groups_by_geometry(surface: Surface, points: np.ndarray) -> np.ndarray:
    """The group of the input triangle holding each point: within 1e-7 of the bounding box's diagonal of its
    plane, barycentric coordinates of its projection >= -1e-7; the nearest such plane wins."""
    corners, (lo, hi) = surface.corners, surface.bounds
    tol = 1e-7 * float(np.linalg.norm(hi - lo))

    def score(x, cand):
        a, b, c = (corners[cand, i] for i in range(3))  # (P, k, 3)
        e1, e2, d = b - a, c - a, x[:, None, :] - a
        n = np.cross(e1, e2)
        nn = np.einsum("pki,pki->pk", n, n)
        safe = np.where(nn > 0, nn, 1.0)
        dist = np.abs(np.einsum("pki,pki->pk", d, n)) / np.sqrt(safe)
        u = np.einsum("pki,pki->pk", np.cross(d, e2), n) / safe  # d ~ u e1 + v e2
        v = np.einsum("pki,pki->pk", np.cross(e1, d), n) / safe
        ok = (nn > 0) & (dist <= tol) & (u >= -1e-7) & (v >= -1e-7) & (u + v <= 1 + 1e-7)
        return _best(cand, np.where(ok, -dist, -np.inf))

    at = _locate(
        corners.mean(axis=1), np.asarray(points, dtype=float).reshape(-1, 3), score, -tol, "on no triangle", "surface"
    )
    return np.asarray(surface.groups, dtype=np.int64)[at]


def _best(cand, value):
    j = np.argmax(value, axis=1)
    rows = np.arange(len(cand))
    return cand[rows, j], value[rows, j]


def _positive(value, name):
    if isinstance(value, bool) or not isinstance(value, (int, float)) or not (math.isfinite(value) and value > 0):
        raise CaseError(name, f"must be a number > 0, got {value!r}")
    return float(value)


# --- the problem on the tet mesh ----------------------------------------------------------------------------


class _TetProblem(Problem):
    """fem_case's problem (G, its Jacobian, the Dirichlet values, the reports) on a tet mesh: only the set-up
    differs (mesh, coefficients at the quadrature points, the regions' facets, the held dofs)."""

    def __init__(self, surface, regions, mesh, k, rho_c, f, order):
        if order not in ORDERS:
            raise CaseError("order", f"must be one of {', '.join(map(str, ORDERS))}, got {order!r}")
        skfem = require("skfem", "scikit-fem")
        from skfem.helpers import dot, grad

        nodes, tets, (faces, groups) = mesh
        self.skfem, self.order, self._f = skfem, order, f
        self.mesh = skfem.MeshTet(np.ascontiguousarray(nodes.T), np.ascontiguousarray(tets.T))
        self.element = skfem.ElementTetP1() if order == 1 else skfem.ElementTetP2()
        self.basis = skfem.Basis(self.mesh, self.element, intorder=INTORDER[order])
        self.N, self.x = self.basis.N, np.ascontiguousarray(self.basis.doflocs.T)
        self.xq = np.asarray(self.basis.global_coordinates()).reshape(3, -1)
        self.dx = np.asarray(self.basis.dx).ravel()
        self.k = _at(k, self.xq, "k", positive=True)
        nan = np.full(len(self.dx), np.nan)  # no rho c (steady): the stored heat is NaN
        self.rho_c = _at(rho_c, self.xq, "rho_c", positive=True) if rho_c is not None else nan
        self.ids, self.materials = np.zeros(len(self.dx), dtype=np.int64), [SimpleNamespace(name="body")]
        corners = nodes[tets]  # the mean over the tetrahedra's six edges (scikit-fem's edge list costs a sort)
        self.h_mean = float(np.mean([np.linalg.norm(corners[:, i] - corners[:, j], axis=1) for i, j in _EDGES]))

        stiffness = skfem.BilinearForm(lambda u, v, w: w.k * dot(grad(u), grad(v)))
        self._mass = skfem.BilinearForm(lambda u, v, w: w.rho_c * u * v)
        self._load, self._M, self._source_cache = skfem.LinearForm(lambda v, w: w.f * v), None, {}
        self.K = skfem.asm(stiffness, self.basis, k=self.k.reshape(np.shape(self.basis.dx))).tocsr()
        self._facets(surface, faces, groups)
        self._regions(surface, regions)

    def _facets(self, surface, faces, groups):
        """The boundary facets (scikit-fem's numbering), their vertices, groups, centroids, outward normals."""
        mesh = self.mesh
        facets = mesh.boundary_facets()
        tri = np.sort(mesh.facets[:, facets].T, axis=1)
        _, inverse = np.unique(np.vstack([tri, np.sort(faces, axis=1)]), axis=0, return_inverse=True)
        inverse = inverse.ravel()
        lookup = np.full(inverse.max() + 1, -1, dtype=np.int64)
        lookup[inverse[len(tri) :]] = groups
        group = lookup[inverse[: len(tri)]]
        p = mesh.p.T
        centre = p[tri].mean(axis=1)
        if (group < 0).any():  # a boundary facet tetgen did not list: its group by geometry
            group[group < 0] = _groups_by_geometry(surface, centre[group < 0])
        normal = np.cross(p[tri[:, 1]] - p[tri[:, 0]], p[tri[:, 2]] - p[tri[:, 0]])
        inside = p[mesh.t[:, mesh.f2t[0, facets]].T].mean(axis=1)
        normal *= np.where(np.einsum("ij,ij->i", normal, centre - inside) < 0, -1.0, 1.0)[:, None]
        self.normal = normal / np.linalg.norm(normal, axis=1)[:, None]
        self.facets, self.facet_nodes, self.facet_group, self.centre = facets, tri, group, centre

    def _regions(self, surface, regions):
        """Each boundary facet's region, the regions' facet bases, and the held dofs (first region first)."""
        if not isinstance(regions, dict) or not regions:
            raise CaseError("boundary", "must be a non-empty dict of region name -> Boundary")
        names = [n for n in regions if n != "default"] + (["default"] if "default" in regions else [])
        owner = np.full(len(self.facets), -1, dtype=np.int64)
        c, n = self.centre.T, self.normal.T
        at = dict(x=c[0], y=c[1], z=c[2], nx=n[0], ny=n[1], nz=n[2])
        for r, name in enumerate(names):
            b = regions[name]
            if not hasattr(b, "type") or not hasattr(b, "faces"):
                raise CaseError(f"boundary.{name}", f"must be a cpsph.problem.regions.Boundary, got {type(b).__name__}")
            if b.type == "dirichlet" and b.T is None:
                raise CaseError(f"boundary.{name}.T", "a dirichlet region needs T")
            unknown = [g for g in b.faces if g not in surface.names]
            if unknown:
                raise CaseError(
                    f"boundary.{name}.faces", f"unknown face {unknown[0]!r}; faces: {', '.join(surface.names)}"
                )
            if name == "default" and (b.faces or b.where is not None):
                raise CaseError("boundary.default", "the default region takes what no other takes: no faces or where")
            sel = np.isin(self.facet_group, [surface.names.index(g) for g in b.faces]) if b.faces else owner == owner
            if name == "default":
                sel = owner < 0
            elif b.where is not None and sel.any():
                sel &= b.where.test(at)
            clash = sel & (owner >= 0)
            if clash.any():
                i = int(np.argmax(clash))
                raise CaseError(
                    "boundary",
                    f"regions {names[owner[i]]!r} and {name!r} both take the facet centred at ({_point(c[:, i])}); "
                    "narrow their faces or where",
                )
            owner[sel] = r
        if (owner < 0).any():
            i = int(np.argmax(owner < 0))
            raise CaseError(
                "boundary",
                f"{int((owner < 0).sum())} boundary facets belong to no region, the first centred at ({_point(c[:, i])})"
                f" on {surface.names[self.facet_group[i]]!r}; add a 'default' region or widen a region's where",
            )
        self.owner, self.region_names, self.regions, self.held = owner, names, [], []
        self.holder = np.full(self.N, -1, dtype=np.int64)
        for r, name in enumerate(names):
            region = Region(name, regions[name], self.facets[owner == r])
            if len(region.facets):
                fb = self.skfem.FacetBasis(self.mesh, self.element, facets=region.facets, intorder=INTORDER[self.order])
                region.I, region.w = interpolation(fb), np.asarray(fb.dx).ravel()
                region.xq = np.asarray(fb.global_coordinates()).reshape(3, -1)
                if self.order == 1:  # the facets' vertices (get_dofs builds scikit-fem's facet-to-edge map)
                    region.dofs = np.unique(self.mesh.facets[:, region.facets])
                else:
                    region.dofs = np.unique(self.basis.get_dofs(facets=region.facets).flatten())
                if region.bc.type == "dirichlet":
                    dofs = region.dofs[self.holder[region.dofs] < 0]
                    self.holder[dofs] = r
                    self.held.append((r, dofs))
            self.regions.append(region)
        self.fixed, self.free = np.flatnonzero(self.holder >= 0), np.flatnonzero(self.holder < 0)
        self.fluxing = [r for r in self.regions if r.bc.is_flux and r.I is not None]
        self.radiating = [r for r in self.fluxing if r.bc.emissivity is not None]
        self.time_dependent_h = any(r.bc.h is not None and "t" in r.bc.h.variables for r in self.fluxing)

    def source(self, t: float):
        """(F, f at the quadrature points) at time t; kept when f does not depend on t."""
        f = self._f
        timed = hasattr(f, "variables") and "t" in f.variables
        key = t if timed else None
        if key not in self._source_cache:
            fq = _at(np.asarray(f.fn(*self.xq, t)) * np.ones(self.xq.shape[1]) if timed else f, self.xq, "f")
            F = np.zeros(self.N)
            if fq.any():
                F = self.skfem.asm(self._load, self.basis, f=fq.reshape(np.shape(self.basis.dx)))
            if timed:
                self._source_cache.clear()
            self._source_cache[key] = (F, fq)
        return self._source_cache[key]

    def linear(self, solver: str, free: np.ndarray, mass_dominated: bool = False):
        """ "auto": SuperLU up to DIRECT_MAX unknowns; above, Jacobi-preconditioned CG for a transient's
        mass-dominated step matrix (dt kappa / h^2 <= 1), AMG-preconditioned CG otherwise."""
        if solver == "auto":
            solver = "direct" if len(free) <= DIRECT_MAX else "jacobi" if mass_dominated else "amg"
        if solver == "direct":
            return _Direct()
        return _Jacobi() if solver == "jacobi" else SteadyLinear("amg", RTOL, None, self.order)


def _at(value, x, name: str, positive: bool = False) -> np.ndarray:
    """fem.steady.checked_values (a number, an array or a callable of (x, y, z); an Expr by its fn), checked, with
    its complaint as a CaseError."""
    if hasattr(value, "fn"):
        if "t" in value.variables:
            raise CaseError(name, "must not depend on t")
        value = value.fn(*x)
    elif (
        value is None or isinstance(value, bool) or not (callable(value) or isinstance(value, (int, float, np.ndarray)))
    ):
        raise CaseError(name, f"must be a number or a callable of (x, y, z), got {value!r}")
    try:
        return checked_values(value, x, name, positive)
    except ValueError as exc:
        raise CaseError(name, str(exc).removeprefix(f"{name} ")) from None


def _point(x) -> str:
    return ", ".join(f"{v:g}" for v in x)


class _Direct:
    """SuperLU of a symmetric positive definite matrix: minimum-degree order on A + A^T, no pivoting."""

    name = "direct"

    def setup(self, A):
        import scipy.sparse.linalg as spla

        self.lu = spla.splu(
            A.tocsc(), permc_spec="MMD_AT_PLUS_A", diag_pivot_thresh=0.0, options={"SymmetricMode": True}
        )

    def solve(self, A, b):
        return self.lu.solve(b), 0


class _Jacobi:
    """fem_transient's Jacobi-preconditioned CG (relative residual 1e-13): a step matrix M + theta dt J whose
    mass dominates is spectrally close to its diagonal, as the mass matrix is."""

    name = "jacobi"

    def setup(self, A):
        self.cg = MassSolver(A)

    def solve(self, A, b):
        before = self.cg.iterations
        return self.cg.solve(b), self.cg.iterations - before


# --- results and the solver ---------------------------------------------------------------------------------


@dataclass
class TetResult:
    """:func:`solve`'s answer. ``nodes`` (M, 3), ``tets`` (E, 4): the mesh; ``x`` (N, 3) the dofs' coordinates;
    ``snapshots``: one :class:`~cpsph.fem.case.Snapshot` per output time (steady: one, t = None), with T
    at the dofs, ``regions`` name -> RegionFlow (area, flow inward, T_min / T_max / T_mean), ``materials``
    {"body": volume, stored heat (NaN without rho_c)}, ``sources`` (f, 1), ``rate`` dE/dt and ``balance``;
    ``initial`` the transient's t = 0 snapshot; ``facet_nodes`` (B, 3) the boundary facets' vertices,
    ``facet_group`` / ``facet_region`` their surface groups and regions (indices into the surface's names and
    ``region_names``); ``timings`` seconds of "mesh", "assemble", "setup" (factorisations, AMG hierarchies,
    Jacobians), "solve" (solves, or time steps less their factorisations) and "report"; ``h_mean`` the mean
    edge; ``volume`` the mesh's; ``iterations`` CG iterations (0 for "direct"); ``newton`` Newton steps."""

    nodes: np.ndarray
    tets: np.ndarray
    x: np.ndarray
    order: int
    snapshots: list
    timings: dict
    dofs: int
    unknowns: int
    elements: int
    h_mean: float
    volume: float
    facet_nodes: np.ndarray
    facet_group: np.ndarray
    facet_region: np.ndarray
    region_names: tuple
    solver: str
    basis: object = field(repr=False)
    steady: bool = True
    initial: Snapshot | None = None
    dt: float | None = None
    steps: int = 0
    scheme: str | None = None
    newton: int = 0
    iterations: int = 0

    @property
    def state(self) -> Snapshot:
        """The last snapshot (the steady state, or the last output time)."""
        return self.snapshots[-1]

    @property
    def T(self) -> np.ndarray:
        return self.state.T

    @property
    def regions(self) -> dict:
        return self.state.regions

    @property
    def times(self) -> list:
        return [s.t for s in self.snapshots]

    @property
    def total_s(self) -> float:
        return float(sum(self.timings.values()))


def solve(
    surface: Surface,
    regions: dict,
    k,
    rho_c=None,
    f=0.0,
    T0=0.0,
    order: int = 1,
    spacing=None,
    times=None,
    steady: bool = True,
    dt=None,
    *,
    max_volume=None,
    mesh=None,
    solver: str = "auto",
    scheme: str = "cn",
) -> TetResult:
    """Heat conduction in the solid bounded by ``surface``, P1 or P2 tetrahedra (the module docstring).

    ``regions``: name -> :class:`~cpsph.problem.regions.Boundary` (T and coefficients Exprs in x, y, z, t,
    ``where`` a condition in x, y, z, nx, ny, nz), ``default`` taking what no other takes. ``k``, ``rho_c``
    (the transient's; optional when steady): numbers or callables of (x, y, z); ``f`` also an Expr in
    x, y, z, t; ``T0`` the transient's initial T at the dofs (the held ones take g(0)). ``spacing`` or
    ``max_volume``: :func:`mesh_surface`'s; or ``mesh``, its whole answer, reused (its seconds reported as
    "mesh" again). ``steady=False``: the transient to the output ``times`` (> 0) with the fixed step ``dt``
    (every output a whole number of steps; None: fem_transient's :func:`default_step` with the mean edge,
    shortened to land on the outputs). ``solver``: "direct" (SuperLU), "amg" (CG with pyamg's smoothed
    aggregation, relative residual 1e-12), "jacobi" (Jacobi CG, for mass-dominated steps) or "auto"
    (:meth:`_TetProblem.linear`). ``scheme``: "cn" (Crank-Nicolson, Rannacher's start) or "euler".
    """
    if solver not in SOLVERS:
        raise CaseError("solver", f"must be one of {', '.join(SOLVERS)}, got {solver!r}")
    if solver == "amg":
        require("pyamg", "pyamg")
    if steady and times is not None:
        raise CaseError("times", "output times are the transient's: give steady=False")
    if not steady:
        if scheme not in SCHEMES:
            raise CaseError("scheme", f"must be one of {', '.join(SCHEMES)}, got {scheme!r}")
        if rho_c is None:
            raise CaseError("rho_c", "the transient needs rho_c (a number > 0 or a callable of x, y, z)")
        times = sorted(float(t) for t in (times if times is not None else ()))
        if not times or times[0] <= 0:
            raise CaseError("times", f"the transient needs output times > 0, got {times!r}")
    if mesh is None:
        mesh = mesh_surface(surface, max_volume=max_volume, spacing=spacing)
    timings = {"mesh": float(mesh[3]), "assemble": 0.0, "setup": 0.0, "solve": 0.0, "report": 0.0}
    start = time.perf_counter()
    p = _TetProblem(surface, regions, mesh[:3], k, rho_c, f, order)
    timings["assemble"] = time.perf_counter() - start
    common = {a: getattr(p, a) for a in ("x", "order", "h_mean", "facet_nodes", "facet_group", "basis")}
    common.update(nodes=mesh[0], tets=mesh[1], dofs=int(p.N), unknowns=int(p.free.size), volume=float(p.dx.sum()))
    common.update(elements=int(p.mesh.nelements), facet_region=p.owner, region_names=tuple(p.region_names))
    if steady:
        linear = p.linear(solver, p.free)
        out = _steady(p, linear, timings)
    else:
        kappa = float(np.max(p.k / p.rho_c))
        if dt is None:
            extent = float(np.max(mesh[0].max(axis=0) - mesh[0].min(axis=0)))
            dt, marks = time_grid(times, default_step(order, p.h_mean, extent, kappa), False)
        else:
            dt, marks = time_grid(times, _positive(dt, "dt"), True)
        linear = p.linear(solver, p.free, mass_dominated=dt * kappa <= p.h_mean**2)
        out = _transient(p, linear, T0, times, marks, dt, scheme, timings) | dict(steady=False, dt=dt, scheme=scheme)
    return TetResult(timings=timings, solver=getattr(linear, "name", "amg"), **out, **common)


def _steady(p: _TetProblem, linear, timings) -> dict:
    """G(T) = 0: one solve, or Newton's method with radiation from T = mean(T_amb) (as fem_case's)."""
    data = {f"boundary.{r.name}.{n}": getattr(r.bc, n, None) for r in p.regions for n in _DATA} | {"f": p._f}
    for name, e in data.items():
        if "t" in getattr(e, "variables", ()):
            raise CaseError(name, "depends on t: the steady state needs data constant in t")
    if not p.fixed.size and not any(r.bc.h is not None or r.bc.emissivity is not None for r in p.fluxing):
        raise CaseError("boundary", "no dirichlet, convection or radiation region: the steady problem is singular")
    free, T = p.free, np.zeros(p.N)
    T[p.fixed] = p.dirichlet(0.0)
    if p.radiating:
        T[free] = float(np.mean(np.concatenate([p.flux_data(r, 0.0)["T_amb"] for r in p.radiating])))
    iterations = 0
    for newton in range(NEWTON_MAX + 1):
        tick = time.perf_counter()
        J = p.jacobian(T, 0.0)[free][:, free].tocsr()
        if newton == 0 or not isinstance(linear, SteadyLinear):  # AMG keeps its first hierarchy
            linear.setup(J)
        timings["setup"] += time.perf_counter() - tick
        tick = time.perf_counter()
        step, its = linear.solve(J, -p.G(T, 0.0)[free])
        T[free] += step
        iterations += its
        timings["solve"] += time.perf_counter() - tick
        if not p.radiating or np.max(np.abs(step)) <= NEWTON_RTOL * max(np.max(np.abs(T)), 1e-300):
            break
    else:
        raise RuntimeError(f"radiation: Newton did not converge in {NEWTON_MAX} steps")
    tick = time.perf_counter()
    snapshot = p.report(T, 0.0, None, None)
    timings["report"] = time.perf_counter() - tick
    return dict(snapshots=[snapshot], newton=newton, iterations=int(iterations))


def _transient(p: _TetProblem, linear, T0, times, marks, dt, scheme, timings) -> dict:
    """Crank-Nicolson (Rannacher's start) or backward Euler: :func:`cpsph.fem.transient.march`."""
    T = _at(T0, p.x.T, "T0")
    initial, snapshots, n, counts = march(p, linear, T, marks, times, dt, scheme, timings, "solve")
    return dict(snapshots=snapshots, initial=initial, steps=n, newton=counts["newton"], iterations=counts["iterations"])


# --- sampling -----------------------------------------------------------------------------------------------


def sample(result: TetResult, points, index=None) -> np.ndarray:
    """T at points (P, 3) in the mesh by the elements' own interpolation: (P,) for the steady state or
    snapshot ``index``, (outputs, P) for all of a transient's. A point outside the mesh is refused."""
    points = np.asarray(points, dtype=float).reshape(-1, 3)
    basis = result.basis
    corners = basis.mesh.p.T[basis.mesh.t.T]  # (E, 4, 3)

    def score(x, cand):  # the smallest barycentric coordinate in each candidate
        a = corners[cand]
        D = np.stack([a[:, :, 1] - a[:, :, 0], a[:, :, 2] - a[:, :, 0], a[:, :, 3] - a[:, :, 0]], axis=-1)
        lam = np.linalg.solve(D, (x[:, None, :] - a[:, :, 0])[..., None])[..., 0]
        return _best(cand, np.minimum(lam.min(axis=-1), 1 - lam.sum(axis=-1)))

    cells = _locate(corners.mean(axis=1), points, score, -1e-9, "outside the mesh")
    local = basis.mapping.invF(points.T[:, :, None], tind=cells)
    phi = np.array([basis.elem.gbasis(basis.mapping, local, j, tind=cells)[0] for j in range(basis.Nbfun)])
    rows = np.tile(np.arange(len(points)), basis.Nbfun)
    P = sp.csr_matrix((phi.reshape(-1), (rows, basis.element_dofs[:, cells].ravel())), shape=(len(points), basis.N))
    if index is not None:
        return P @ result.snapshots[index].T
    return P @ result.T if result.steady else np.stack([P @ s.T for s in result.snapshots])
