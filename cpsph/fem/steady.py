"""An independent steady finite-element solver for boxes (scikit-fem), the reference and the yardstick
of cpsph's steady solver (:mod:`cpsph.solve.steady`); decoupled from cpsph's case format.

Steady reference. :func:`steady_box` solves (k grad T, grad v) + boundary terms = (f, v) on a box given by its
corners and lattice counts, decoupled from the case format: k, f and the face data are numpy callables,
each face dirichlet (strong), neumann, flux, convection or radiation (Newton), the boundary integrals on a
FacetBasis of the face's facets with the volume's Gauss rule. Linear solvers "direct" (SuperLU, nested
dissection) and "amg" (pyamg smoothed aggregation preconditioning pyamg's CG); :class:`SteadyResult` keeps
the nodal T in lattice order and the assemble / setup / solve times, the yardstick of cpsph's steady solver.
"""

from __future__ import annotations

import time
from dataclasses import dataclass

import numpy as np
import scipy.sparse.linalg as spla

from ..problem.domain import BOX_FACES
from .box import INTORDER, ORDERS, box_basis, nested_dissection, require

SIGMA = 5.670374419e-8  # Stefan-Boltzmann constant, W m^-2 K^-4 (CODATA 2018, exact)
STEADY_SOLVERS = ("direct", "amg")
FACE_TYPES = ("dirichlet", "neumann", "flux", "convection", "radiation")
NEWTON_RTOL = 1e-10  # the radiation Newton iteration stops at max|dT| <= NEWTON_RTOL max|T| ...
NEWTON_MAX = 30  # ... or after this many steps
CG_MAXITER = 2000


@dataclass
class SteadyResult:
    """One :func:`steady_box` solve.

    ``T``: the temperature at every lattice node, in lattice order (x fastest: i + nx (j + ny k)).
    ``iterations``: CG iterations summed over all linear solves (0 for "direct"). ``newton``: Newton steps
    after the initial linearised solve (0 without radiation faces). ``timings``: seconds (time.perf_counter)
    for "assemble" (mesh, bases, the data at the quadrature points, matrix and vector assembly, condensation),
    "setup" (AMG hierarchy, or the LU factorisations: one per Newton step for "direct") and "solve" (the CG
    or triangular solves; with radiation also the Newton steps' facet assembly). ``nnz`` and ``unknowns``:
    the condensed matrix's stored entries and rows (the free nodes); ``dofs``: all nodes.
    """

    T: np.ndarray
    iterations: int
    newton: int
    timings: dict
    nnz: int
    unknowns: int
    dofs: int
    order: int
    solver: str

    @property
    def total_s(self) -> float:
        return float(sum(self.timings.values()))


def box_nodes(lower, upper, counts) -> np.ndarray:
    """(N, 3) coordinates of the box lattice in cpsph's order (x fastest), as ``box_lattice`` lays it out."""
    axes = [np.linspace(lo, hi, m) for lo, hi, m in zip(lower, upper, counts)]
    Z, Y, X = np.meshgrid(axes[2], axes[1], axes[0], indexing="ij")
    return np.column_stack([X.ravel(), Y.ravel(), Z.ravel()])


def checked_values(fn, x, name: str, positive: bool = False) -> np.ndarray:
    """``fn(*x)`` (a callable, or a number taken as a constant) broadcast to the points' shape; finite, checked."""
    shape = np.shape(x[0])
    v = fn(*x) if callable(fn) else fn
    v = np.array(np.broadcast_to(np.asarray(v, dtype=float), shape))
    bad = ~np.isfinite(v) | ((v <= 0) if positive else False)
    if bad.any():
        i = np.unravel_index(int(np.argmax(bad)), shape)
        where = ", ".join(f"{c[i]:g}" for c in x)
        raise ValueError(f"{name} must be finite{' and > 0' if positive else ''}; {v[i]:g} at ({where})")
    return v


def _faces(faces: dict) -> dict:
    """The six faces' conditions, validated; a face not given is neumann."""
    unknown = set(faces) - set(BOX_FACES)
    if unknown:
        raise ValueError(f"unknown face(s) {sorted(unknown)}; the faces are {', '.join(BOX_FACES)}")
    arity = {"dirichlet": (2,), "neumann": (1,), "flux": (2,), "convection": (3,), "radiation": (3, 5)}
    out = {}
    for face in BOX_FACES:
        bc = tuple(faces.get(face, ("neumann",)))
        if not bc or bc[0] not in FACE_TYPES:
            raise ValueError(f"{face}: the condition must start with one of {', '.join(FACE_TYPES)}, got {bc!r}")
        if len(bc) not in arity[bc[0]]:
            raise ValueError(
                f"{face}: {bc[0]} takes {' or '.join(str(n - 1) for n in arity[bc[0]])} data, got {len(bc) - 1}"
            )
        out[face] = bc
    return out


def _lattice_index(doflocs, lower, upper, counts) -> np.ndarray:
    """For each FE dof, the index of its lattice node (i + nx (j + ny k))."""
    lower, upper, counts = np.asarray(lower, float), np.asarray(upper, float), np.asarray(counts)
    ijk = np.rint((doflocs - lower[:, None]) / ((upper - lower) / (counts - 1))[:, None]).astype(np.int64)
    index = ijk[0] + counts[0] * (ijk[1] + counts[1] * ijk[2])
    if np.unique(index).size != index.size or index.size != np.prod(counts):
        raise RuntimeError("the finite-element nodes are not the lattice nodes")  # a scikit-fem layout change
    return index, ijk


class SteadyLinear:
    """The linear solver of :func:`steady_box`: ``setup(A)`` once (or per matrix for "direct"), ``solve(A, b)``."""

    def __init__(self, solver: str, rtol: float, ijk: np.ndarray, stride: int):
        self.solver, self.rtol, self.ijk, self.stride = solver, rtol, ijk, stride
        self.perm = None

    def setup(self, A):
        if self.solver == "direct":
            if self.perm is None:
                self.perm = nested_dissection(self.ijk, self.stride)
                self.inverse = np.empty_like(self.perm)
                self.inverse[self.perm] = np.arange(len(self.perm))
            Ap = A[self.perm][:, self.perm].tocsc()
            self.lu = spla.splu(Ap, permc_spec="NATURAL", diag_pivot_thresh=0.0, options={"SymmetricMode": True})
        else:
            import pyamg

            self.ml = pyamg.smoothed_aggregation_solver(A, symmetry="symmetric")
            self.M = self.ml.aspreconditioner(cycle="V")

    def solve(self, A, b):
        """(x, CG iterations) with A x = b; "amg": CG preconditioned by the hierarchy of the last setup."""
        if self.solver == "direct":
            return self.lu.solve(b[self.perm])[self.inverse], 0
        from pyamg.krylov import cg

        residuals = []
        x, info = cg(A, b, x0=np.zeros_like(b), tol=self.rtol, maxiter=CG_MAXITER, M=self.M, residuals=residuals)
        if info != 0:
            raise RuntimeError(f"amg: CG did not reach rtol = {self.rtol:g} in {CG_MAXITER} iterations")
        return x, len(residuals) - 1


def steady_box(lower, upper, counts, k, f, faces, order=1, solver="amg", rtol=1e-10) -> SteadyResult:
    """Steady heat conduction on a box by Q1 or Q2 finite elements (scikit-fem) on cpsph's lattice nodes.

    Find T in V_h, T = g on the Dirichlet faces, with, for every v in V_h vanishing there,

        (k grad T, grad v) + sum_conv (h T, v)_F + sum_rad (eps sigma T^4 + h T, v)_F
            = (f, v) + sum_flux (q, v)_F + sum_conv (h T_inf, v)_F + sum_rad (eps sigma T_amb^4 + h T_inf, v)_F.

    ``lower``, ``upper``: the box's corners; ``counts`` (nx, ny, nz): lattice nodes per axis, the lattice of
    :func:`cpsph.discretise.particles.box_lattice` (Q1: every lattice line an element edge; Q2: every second,
    odd counts). ``k``, ``f``: vectorised callables of (x, y, z), or numbers, evaluated at the quadrature points.
    ``faces``: face name ("xmin" ... "zmax") -> condition, a face not named being neumann:

        ("dirichlet", g)                  T = g(x, y, z) at the face's nodes (strong; condensed out)
        ("neumann",)                      zero flux (natural)
        ("flux", q)                       inward heat flux q (W/m^2): k dT/dn_out = q
        ("convection", h, T_inf)          inward flux h (T_inf - T)
        ("radiation", eps, T_amb[, h, T_inf])  inward flux eps sigma (T_amb^4 - T^4) [+ h (T_inf - T)]

    Boundary integrals use a FacetBasis on each face's facets with the volume's Gauss rule; a node on two
    faces gets both faces' integrals; a node on a Dirichlet face is fixed (the first Dirichlet face in
    xmin ... zmax order gives its value). Radiation: Newton's method from the solution linearised about
    T_amb (eps sigma (T^4 - T_amb^4) ~ 4 eps sigma T_amb^3 (T - T_amb)), the Jacobian adding (4 eps sigma T^3 T', v)_F,
    to max|dT| <= 1e-10 max|T| or 30 steps; "amg" keeps the first hierarchy as the preconditioner of every
    Newton step's CG (the Jacobian changes on the radiating facets only), "direct" refactorises each step.

    ``solver``: "direct" (SuperLU in nested-dissection order, symmetric mode) or "amg" (pyamg smoothed
    aggregation as the preconditioner of pyamg's CG, relative residual ||b - A x|| < rtol ||b||).
    Returns a :class:`SteadyResult`. Timing: the caller sets OPENBLAS_NUM_THREADS (see the module docstring).
    """
    if order not in ORDERS:
        raise ValueError(f"order must be one of {ORDERS}, got {order!r}")
    if solver not in STEADY_SOLVERS:
        raise ValueError(f"solver must be one of {STEADY_SOLVERS}, got {solver!r}")
    if not (isinstance(rtol, (int, float)) and 0 < rtol < 1):
        raise ValueError(f"rtol must be in (0, 1), got {rtol!r}")
    lower, upper = tuple(float(v) for v in lower), tuple(float(v) for v in upper)
    counts = tuple(int(m) for m in counts)
    if len(lower) != 3 or len(upper) != 3 or len(counts) != 3 or any(hi <= lo for lo, hi in zip(lower, upper)):
        raise ValueError(f"need 3-D corners with lower < upper, got {lower}, {upper}")
    if any(m < 2 for m in counts) or (order == 2 and any(m < 3 or m % 2 == 0 for m in counts)):
        raise ValueError(f"counts {counts}: Q1 needs >= 2 nodes per axis, Q2 an odd number >= 3")
    conditions = _faces(faces)
    skfem = require("skfem", "scikit-fem")
    if solver == "amg":
        require("pyamg", "pyamg")
    from skfem.helpers import dot, grad

    @skfem.BilinearForm
    def stiffness(u, v, w):
        return w.k * dot(grad(u), grad(v))

    @skfem.BilinearForm
    def boundary_mass(u, v, w):
        return w.h * u * v

    @skfem.LinearForm
    def load(v, w):
        return w.f * v

    timings = {"assemble": 0.0, "setup": 0.0, "solve": 0.0}
    start = time.perf_counter()
    mesh, element, basis = box_basis(skfem, lower, upper, counts, order)
    nodes = basis.doflocs
    index, ijk = _lattice_index(nodes, lower, upper, counts)
    xq = np.asarray(basis.global_coordinates())
    A = skfem.asm(stiffness, basis, k=checked_values(k, xq, "k", positive=True))
    F = skfem.asm(load, basis, f=checked_values(f, xq, "f"))
    spacing = min((hi - lo) / (m - 1) for lo, hi, m in zip(lower, upper, counts))
    fixed = np.zeros(basis.N, dtype=bool)
    g = np.zeros(basis.N)
    radiating = []  # (facet basis, eps sigma, T_amb) at the facets' quadrature points
    for face, bc in conditions.items():
        a = "xyz".index(face[0])
        plane = lower[a] if face.endswith("min") else upper[a]
        kind = bc[0]
        if kind == "dirichlet":
            on = (np.abs(nodes[a] - plane) < 1e-9 * spacing) & ~fixed
            g[on] = checked_values(bc[1], nodes[:, on], f"{face}: g")
            fixed |= on
            continue
        if kind == "neumann":
            continue
        facets = mesh.facets_satisfying(
            lambda x, a=a, plane=plane: np.abs(x[a] - plane) < 1e-9 * spacing, boundaries_only=True
        )
        fb = skfem.FacetBasis(mesh, element, facets=facets, intorder=INTORDER[order])
        xf = np.asarray(fb.global_coordinates())
        if kind == "flux":
            F += skfem.asm(load, fb, f=checked_values(bc[1], xf, f"{face}: q"))
            continue
        if kind == "radiation":
            es = SIGMA * checked_values(bc[1], xf, f"{face}: eps")
            if (es < 0).any():
                raise ValueError(f"{face}: eps must be >= 0")
            radiating.append((fb, es, checked_values(bc[2], xf, f"{face}: T_amb")))
            if len(bc) == 3:
                continue
            bc = bc[2:]
        h, T_inf = checked_values(bc[1], xf, f"{face}: h"), checked_values(bc[2], xf, f"{face}: T_inf")
        if (h < 0).any():
            raise ValueError(f"{face}: h must be >= 0")
        A = A + skfem.asm(boundary_mass, fb, h=h)
        F += skfem.asm(load, fb, f=h * T_inf)
    if not fixed.any() and all(bc[0] in ("neumann", "flux") for bc in conditions.values()):
        raise ValueError("no dirichlet, convection or radiation face: the steady problem is singular")
    A = A.tocsr()
    free = np.flatnonzero(~fixed)
    A_rows = A[free]
    A_II = A_rows[:, free].tocsr()
    b = F[free] - A_rows[:, np.flatnonzero(fixed)] @ g[fixed]
    if radiating:  # the linearisation about T_amb: the first iterate, and the matrix of the AMG hierarchy
        A0, b0 = A_II.copy(), b.copy()
        for fb, es, Ta in radiating:
            hr = 4 * es * Ta**3
            A0 = A0 + skfem.asm(boundary_mass, fb, h=hr)[free][:, free]
            b0 += skfem.asm(load, fb, f=hr * Ta)[free]
        A0 = A0.tocsr()
    else:
        A0, b0 = A_II, b
    timings["assemble"] = time.perf_counter() - start

    linear = SteadyLinear(solver, rtol, ijk[:, free], order)
    start = time.perf_counter()
    linear.setup(A0)
    timings["setup"] += time.perf_counter() - start
    start = time.perf_counter()
    T = g.copy()
    T[free], iterations = linear.solve(A0, b0)
    timings["solve"] += time.perf_counter() - start

    newton = 0
    while radiating and newton < NEWTON_MAX:
        start = time.perf_counter()
        newton += 1
        J, residual = A_II, A_II @ T[free] - b
        for fb, es, Ta in radiating:
            Tq = np.asarray(fb.interpolate(T))
            J = J + skfem.asm(boundary_mass, fb, h=4 * es * Tq**3)[free][:, free]
            residual += skfem.asm(load, fb, f=es * (Tq**4 - Ta**4))[free]
        J = J.tocsr()
        if solver == "direct":
            timings["solve"] += time.perf_counter() - start
            start = time.perf_counter()
            linear.setup(J)
            timings["setup"] += time.perf_counter() - start
            start = time.perf_counter()
        step, its = linear.solve(J, -residual)
        T[free] += step
        iterations += its
        timings["solve"] += time.perf_counter() - start
        if np.max(np.abs(step)) <= NEWTON_RTOL * np.max(np.abs(T)):
            break
    else:
        if radiating:
            raise RuntimeError(f"radiation: Newton did not converge in {NEWTON_MAX} steps")

    out = np.empty(basis.N)
    out[index] = T
    return SteadyResult(
        T=out,
        iterations=int(iterations),
        newton=newton,
        timings=timings,
        nnz=int(A_II.nnz),
        unknowns=int(free.size),
        dofs=int(basis.N),
        order=order,
        solver=solver,
    )
