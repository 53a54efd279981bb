"""An independent finite-element solver for the box cases, to compare cpsph against (scikit-fem).

Method. Find T(t) in the Lagrange space V_h of trilinear (Q1, 8-node) or triquadratic (Q2, 27-node)
hexahedra with T = g(t) on the Dirichlet faces and, for every v in V_h vanishing there,

    (rho c T_t, v) + (k grad T, grad v) = (f(t), v).

Zero-flux faces are natural: the boundary term (k dT/dn, v) of the integration by parts is dropped, so
nothing is assembled for them. The semi-discrete system M T' + K T = F(t), with M = (rho c phi_j, phi_i),
K = (k grad phi_j, grad phi_i) and F = (f(t), phi_i), is advanced by Crank-Nicolson (theta = 1/2) with a
fixed step,

    (M + dt/2 K) T^{n+1} = (M - dt/2 K) T^n + dt/2 (F^n + F^{n+1}),

whose rows at Dirichlet nodes are replaced by T^{n+1} = g(t^{n+1}) (strong imposition; the coupling
columns move to the right-hand side). rho c, k and f are the case's expressions evaluated at the
quadrature points (tensor Gauss rules: 2 points per axis for Q1, 3 for Q2, exact for the mass and stiffness
of constant or linear coefficients); f is re-evaluated every step when it depends on t, and so is g.

Nodes. The mesh is cpsph's box lattice (:func:`cpsph.discretise.particles.box_lattice`): Q1 takes every lattice
line as an element edge; Q2 every second one, so that its vertex, edge, face and cell nodes are exactly
the lattice nodes (an odd number of nodes per axis). Errors are measured at the nodes against
:func:`cpsph.problem.reference.reference_fn`, with cpsph's own E2 and maximum (all nodes, boundary nodes included).

Default step. Crank-Nicolson multiplies the decay rate lambda of a mode by 1 + (lambda dt)^2/12; the
Galerkin eigenvalue of a mode with wavenumber kw along each axis is lambda (1 + (kw h)^2/12) for Q1 (h the
node spacing d0) and lambda (1 + (kw h)^4/720) for Q2 (h the element edge 2 d0), consistent mass, in 1-D
(checked numerically) and, the matrices being tensor products, in 3-D. With kappa the largest k/(rho c)
at the quadrature points, kw = pi/L (L the longest edge: the slowest mode, which carries the error at the
output times) and lambda = 3 kappa kw^2 (a mode varying along all three axes, as neumann-cube's
cos x cos y cos z; dirichlet-constant's modes vary along one axis and get a 9x smaller time error),
asking the time error to be 1/r of the spatial one, r = TIME_TO_SPACE, gives

    Q1: dt = d0 L / (3 pi sqrt(r) kappa),        Q2: dt = (2 d0)^2 / (3 sqrt(60 r) kappa),

then shortened so that every output time is a whole number of steps. The rule knows the diffusion time
scales only, not those of the data (the sin(10 t) of dirichlet-variable): give ``dt`` for those.

Linear solvers for the fixed matrix A_II = (M + dt/2 K) on the free nodes: "direct" (SuperLU, factorised
once, in a geometric nested-dissection order of the lattice), "cg-jacobi" and "cg-amg" (conjugate
gradients preconditioned by the diagonal or by one V-cycle of pyamg's smoothed aggregation, relative
residual ``rtol``, started from the previous step's solution). A_II is mass-dominated (dt kappa/d0^2 is
O(1/d0) for Q1's default dt), so Jacobi needs few iterations; AMG pays off for larger dt. Timing on a
shared machine: set OPENBLAS_NUM_THREADS=1 (CG's dot products are threaded BLAS calls that spin when the
cores are busy; measured 75x slower with 2 threads on a loaded 2-core machine).

Steady reference: :mod:`cpsph.fem.steady`.

Sources: Thomee, Galerkin Finite Element Methods for Parabolic Problems (2006), ch. 1 and 7;
Gustafsson & McBain, scikit-fem: A Python package for finite element assembly, JOSS 5, 2369 (2020);
Vanek, Mandel & Brezina, Computing 56, 179 (1996) (smoothed aggregation). scikit-fem and pyamg are the
``compare`` extra and are imported only here, inside the functions.
"""

from __future__ import annotations

import importlib
import math
import time
from dataclasses import asdict, dataclass
from fractions import Fraction

import numpy as np
import scipy.sparse as sp
import scipy.sparse.linalg as spla

from ..discretise.particles import box_lattice
from ..errors import CaseError
from ..problem.case import Case
from ..problem.domain import BOX_FACES
from ..problem.reference import reference_fn
from ..runner.parallel import SerialContext
from ..runner.result import error_norms

ORDERS = (1, 2)
SOLVERS = ("direct", "cg-jacobi", "cg-amg")
TIME_TO_SPACE = 10.0  # r: the default dt makes the time error of the slowest mode 1/r of its spatial error
CG_RTOL = 1e-12  # relative residual of the CG solves: 1e-10 moved Q2 E2 of 1e-7 in its third digit
INTORDER = {1: 3, 2: 5}  # Gauss rules exact to degree 3 (2 points per axis) and 5 (3 points per axis)
MAX_STEPS = 10_000_000


@dataclass
class FemResult:
    """One FEM run: errors at the output times and the wall time split into set-up and stepping.

    ``setup_s`` is the mesh, assembly and factorisation (or AMG hierarchy); ``step_s`` the time steps.
    Neither includes the reference solution or the error evaluation. ``dofs`` counts all nodes (the
    lattice's particles); ``iterations`` the CG iterations summed over the steps (0 for "direct").
    """

    case: str
    n: int
    order: int
    solver: str
    dt: float
    steps: int
    dofs: int
    times: list
    e2: list
    max_error: list
    setup_s: float
    step_s: float
    iterations: int

    @property
    def wall_s(self) -> float:
        return self.setup_s + self.step_s

    def rows(self) -> list[dict]:
        """One record per output time (the command's JSON lines)."""
        fixed = {k: v for k, v in asdict(self).items() if k not in ("times", "e2", "max_error")}
        return [
            {**fixed, "t": t, "E2": e2, "max_error": peak, "wall_s": self.wall_s}
            for t, e2, peak in zip(self.times, self.e2, self.max_error)
        ]


def require(module: str, package: str):
    try:
        return importlib.import_module(module)
    except ImportError:
        raise CaseError(package, "not installed; the FEM comparison needs it: pip install 'cpsph[compare]'") from None


def default_dt(order: int, d0: float, length: float, kappa: float) -> float:
    """The step at which the slowest mode's Crank-Nicolson error is 1/TIME_TO_SPACE of its spatial error."""
    r = TIME_TO_SPACE
    if order == 1:
        return d0 * length / (3 * math.pi * math.sqrt(r) * kappa)
    return (2 * d0) ** 2 / (3 * math.sqrt(60 * r) * kappa)


def time_grid(outputs, dt_target: float, explicit: bool):
    """(dt, step index of each output): a fixed dt on which every output time is a whole number of steps.

    ``explicit``: dt is dt_target, or an error; otherwise the largest dt <= dt_target that lands on every output.
    """
    t_end = outputs[-1]
    q = math.lcm(*(Fraction(t / t_end).limit_denominator(10**6).denominator for t in outputs))
    steps = q * math.ceil(t_end / dt_target / q - 1e-9)  # the least multiple of q at or above t_end/dt_target
    if steps > MAX_STEPS:
        raise CaseError("run.dt", f"{steps} steps to t = {t_end:g}; give a larger dt (at most {MAX_STEPS} steps)")
    landing = t_end / steps
    dt = dt_target if explicit else landing
    marks = [round(t / dt) for t in outputs]
    if marks[-1] < 1 or any(abs(m * dt - t) > 1e-9 * t_end for m, t in zip(marks, outputs)):
        raise CaseError(
            "run.dt" if explicit else "run.outputs",
            f"the output times {list(outputs)} are not whole numbers of steps dt = {dt:g}"
            + (f"; dt = {landing:g} is" if explicit else ""),
        )
    return dt, marks


def _at_quadrature(case: Case, name: str, xq) -> np.ndarray:
    values = getattr(case, name).fn(*xq)
    bad = ~(np.isfinite(values) & (values > 0))
    if bad.any():
        i = np.unravel_index(int(np.argmax(bad)), values.shape)
        where = ", ".join(f"{c[i]:g}" for c in xq)
        raise CaseError(
            f"material.{name}", f"must be finite and > 0 at every quadrature point; {values[i]:g} at ({where})"
        )
    return values


def _dirichlet(case: Case, nodes: np.ndarray, d0: float):
    """Dirichlet nodes and their expressions, face by face; a node on two Dirichlet faces takes the first."""
    lower, upper = case.domain.lower, case.domain.upper
    taken = np.zeros(nodes.shape[1], dtype=bool)
    parts = []
    for face in BOX_FACES:
        bc = case.face_condition(face)
        if bc is None:
            raise CaseError(
                "boundary", f"the FEM comparison needs one condition on the whole of each face; {face} is split"
            )
        if bc.type not in ("dirichlet", "neumann"):
            raise CaseError(
                "boundary", f"the transient FEM comparison takes dirichlet and neumann faces only, {face} is {bc.type}"
            )
        if bc.type != "dirichlet":
            continue
        a = "xyz".index(face[0])
        plane = lower[a] if face.endswith("min") else upper[a]
        on = (np.abs(nodes[a] - plane) < 1e-9 * d0) & ~taken
        taken |= on
        parts.append((np.flatnonzero(on), bc.T))
    return taken, parts


def _load_operator(basis) -> sp.csr_matrix:
    """P with P @ f(x_q) = (f, phi_i): the load vector from the source at the quadrature points."""
    nel, nqp = basis.dx.shape
    cols = np.arange(nel * nqp).reshape(nel, nqp)
    rows, cols_all, data = [], [], []
    for i, phi in enumerate(basis.basis):
        rows.append(np.broadcast_to(basis.element_dofs[i][:, None], (nel, nqp)).ravel())
        cols_all.append(cols.ravel())
        data.append((np.array(phi[0]) * basis.dx).ravel())
    return sp.csr_matrix(
        (np.concatenate(data), (np.concatenate(rows), np.concatenate(cols_all))), shape=(basis.N, nel * nqp)
    )


def nested_dissection(ijk: np.ndarray, stride: int, leaf: int = 16) -> np.ndarray:
    """A fill-reducing ordering of lattice nodes (George 1973): halves first, the separating plane last.

    ``ijk`` (3, N) are integer lattice indices; a plane at an index that is a multiple of ``stride`` (the
    element edge in spacings) separates the nodes on its two sides, since only nodes of one element couple.
    """

    def order(idx):
        c = ijk[:, idx]
        lo, hi = c.min(axis=1), c.max(axis=1)
        for a in np.argsort(lo - hi):  # the longest extent first
            mid = stride * round((lo[a] + hi[a]) / (2 * stride))
            if len(idx) > leaf and lo[a] < mid < hi[a]:
                side = c[a]
                return [*order(idx[side < mid]), *order(idx[side > mid]), idx[side == mid]]
        return [idx]

    return np.concatenate(order(np.arange(ijk.shape[1])))


def _load_vector(f, basis, xq, free):
    """``t -> (f(t), phi_i)`` on the free nodes (None for f = 0); computed once when f does not depend on t."""
    if f.is_constant and float(f.sym) == 0.0:
        return None
    P = _load_operator(basis)[free]
    if "t" not in f.variables:
        constant = P @ f.fn(*xq).ravel()
        return lambda t: constant
    return lambda t: P @ f.fn(*xq, t).ravel()


def _linear_solver(A: sp.csr_matrix, solver: str, rtol: float, ijk: np.ndarray, stride: int):
    """``solve(b, x0) -> (x, iterations)`` for the fixed SPD matrix A on the lattice nodes ``ijk``.

    "direct": SuperLU on A in nested-dissection order, symmetric mode without pivoting (A is SPD); on the
    41^3 lattice this factorises 3x faster than SuperLU's minimum degree ordering, 10x faster than COLAMD.
    """
    if solver == "direct":
        perm = nested_dissection(ijk, stride)
        lu = spla.splu(
            A[perm][:, perm].tocsc(), permc_spec="NATURAL", diag_pivot_thresh=0.0, options={"SymmetricMode": True}
        )
        inverse = np.empty_like(perm)
        inverse[perm] = np.arange(len(perm))
        return lambda b, x0: (lu.solve(b[perm])[inverse], 0)
    if solver == "cg-jacobi":
        preconditioner = sp.diags(1.0 / A.diagonal())
    else:
        pyamg = require("pyamg", "pyamg")
        preconditioner = pyamg.smoothed_aggregation_solver(A, symmetry="symmetric").aspreconditioner(cycle="V")

    def solve(b, x0):
        count = [0]

        def tick(_):
            count[0] += 1

        x, info = spla.cg(A, b, x0=x0, rtol=rtol, atol=0.0, M=preconditioner, callback=tick)
        if info != 0:
            raise RuntimeError(f"{solver}: CG did not reach rtol = {rtol:g} in {info} iterations")
        return x, count[0]

    return solve


def lattice_basis(case: Case, order: int):
    """cpsph's box lattice of ``case`` and the Q1 or Q2 basis whose nodes are exactly its particles."""
    if case.domain.shape != "box":
        raise CaseError("domain.shape", f"the FEM comparison meshes a box only, got {case.domain.shape!r}")
    if case.jitter > 0:
        raise CaseError("particles.jitter", "the FEM comparison meshes the unperturbed lattice; set jitter = 0")
    skfem = require("skfem", "scikit-fem")
    lattice = box_lattice(case)
    lower, upper = case.domain.lower, case.domain.upper
    if order == 2 and any(m % 2 == 0 for m in lattice.lattice_shape):
        field = "particles.n" if case.spacing is None else "particles.spacing"
        raise CaseError(
            field,
            f"Q2 needs an odd number of nodes along every edge (its elements span two spacings), got {lattice.lattice_shape}",
        )
    return lattice, box_basis(skfem, lower, upper, lattice.lattice_shape, order)[2]


def box_basis(skfem, lower, upper, counts, order: int):
    """(mesh, element, basis): Q1 hexahedra on every line of the ``counts`` lattice, Q2 on every second one."""
    axes = [np.linspace(lo, hi, m) for lo, hi, m in zip(lower, upper, counts)]
    if order == 2:
        axes = [a[::2] for a in axes]
    mesh = skfem.MeshHex.init_tensor(*axes)
    element = skfem.ElementHex1() if order == 1 else skfem.ElementHex2()
    return mesh, element, skfem.Basis(mesh, element, intorder=INTORDER[order])


def solve(case: Case, *, order: int = 1, solver: str = "direct", dt=None, times=None, rtol: float = CG_RTOL):
    """Solve ``case`` by Q1 or Q2 finite elements and Crank-Nicolson; returns a :class:`FemResult`.

    ``dt``: the fixed step (every output time must be a whole number of steps); None: the module's
    default rule. ``times``: the output times (default: the case's outputs). ``rtol``: the CG residual.
    """
    if order not in ORDERS:
        raise CaseError("order", f"must be one of {', '.join(map(str, ORDERS))}, got {order!r}")
    if solver not in SOLVERS:
        raise CaseError("solver", f"must be one of {', '.join(SOLVERS)}, got {solver!r}")
    if dt is not None:
        dt = float(positive(dt, "run.dt"))
    if times is not None:
        times = sorted(float(t) for t in times)
        case = case.replace(outputs=tuple(times), t_end=times[-1])
    skfem = require("skfem", "scikit-fem")
    if solver == "cg-amg":
        require("pyamg", "pyamg")
    from skfem.helpers import dot, grad

    start = time.perf_counter()
    lattice, basis = lattice_basis(case, order)
    nodes = basis.doflocs
    lower, upper = case.domain.lower, case.domain.upper
    mesh_s = time.perf_counter() - start

    reference = reference_fn(case, nodes.T)  # outside the timing (fgm's 1-D reference is an ODE solve)

    start = time.perf_counter()
    xq = np.array(basis.global_coordinates())
    rho_c = _at_quadrature(case, "rho", xq) * _at_quadrature(case, "c", xq)
    k = _at_quadrature(case, "k", xq)

    @skfem.BilinearForm
    def mass(u, v, w):
        return w.rho_c * u * v

    @skfem.BilinearForm
    def stiffness(u, v, w):
        return w.k * dot(grad(u), grad(v))

    M = skfem.asm(mass, basis, rho_c=rho_c)
    K = skfem.asm(stiffness, basis, k=k)
    if dt is None:
        kappa = float(np.max(k / rho_c))
        dt, marks = time_grid(case.outputs, default_dt(order, lattice.d0, max(np.subtract(upper, lower)), kappa), False)
    else:
        dt, marks = time_grid(case.outputs, dt, True)

    dirichlet, parts = _dirichlet(case, nodes, lattice.d0)
    free = np.flatnonzero(~dirichlet)
    fixed = np.concatenate([idx for idx, _ in parts]) if parts else np.zeros(0, dtype=int)

    def boundary_values(t):
        return np.concatenate([expr.fn(*nodes[:, idx], t) for idx, expr in parts]) if parts else np.zeros(0)

    A = (M + 0.5 * dt * K).tocsr()
    B_free = (M - 0.5 * dt * K).tocsr()[free]
    A_free = A[free][:, free]
    A_coupling = A[free][:, fixed]
    ijk = np.rint((nodes[:, free] - np.array(lower)[:, None]) / lattice.d0).astype(int)
    linear_solve = _linear_solver(A_free, solver, rtol, ijk, order)

    load = _load_vector(case.f, basis, xq, free)
    setup_s = mesh_s + time.perf_counter() - start

    T = case.T0.fn(*nodes)
    time_dependent_g = any("t" in expr.variables for _, expr in parts)
    g = boundary_values(0.0)
    T[fixed] = g
    F_old = load(0.0) if load is not None else None
    out_times, e2, peak = [], [], []
    step_s, iterations, step = 0.0, 0, 0
    for mark, t_out in zip(marks, case.outputs):
        start = time.perf_counter()
        while step < mark:
            step += 1
            t = step * dt
            rhs = B_free @ T
            if load is not None:
                F_new = load(t)
                rhs += 0.5 * dt * (F_old + F_new)
                F_old = F_new
            if time_dependent_g:
                g = boundary_values(t)
            rhs -= A_coupling @ g
            T[free], its = linear_solve(rhs, T[free])
            T[fixed] = g
            iterations += its
        step_s += time.perf_counter() - start
        errors = error_norms(t_out, T, reference(t_out) if reference is not None else None, None, SerialContext())
        out_times.append(t_out)
        e2.append(errors["e2"])
        peak.append(errors["max_abs_error"])
    return FemResult(
        case=case.name,
        n=lattice.n,
        order=order,
        solver=solver,
        dt=dt,
        steps=step,
        dofs=int(basis.N),
        times=out_times,
        e2=e2,
        max_error=peak,
        setup_s=setup_s,
        step_s=step_s,
        iterations=iterations,
    )


def positive(value, where):
    """``value`` if it is a finite number > 0, else CaseError naming ``where``."""
    if isinstance(value, bool) or not isinstance(value, (int, float)) or not math.isfinite(value) or value <= 0:
        raise CaseError(where, f"must be a number > 0, got {value!r}")
    return value
