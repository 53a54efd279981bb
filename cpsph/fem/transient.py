"""The transient of :mod:`cpsph.fem.case`: Crank-Nicolson (Rannacher's start) or backward Euler on
the material-aligned hexahedral mesh, M T' + G(T, t) = 0 on the free nodes, with the per-region heat flows
and per-material stored heat at each output time (the transient yardstick of notebook 08).
"""

from __future__ import annotations

import math
import time
from dataclasses import dataclass

import numpy as np
import scipy.sparse as sp

from ..errors import CaseError
from ..problem.case import Case
from .box import TIME_TO_SPACE, time_grid
from .case import Problem, Snapshot, check_solver
from .steady import NEWTON_MAX, NEWTON_RTOL

SCHEMES = ("cn", "euler")
RANNACHER_STEPS = 2  # Crank-Nicolson's first steps taken as twice as many backward-Euler half-steps
MASS_RTOL, MASS_MAXITER = 1e-13, 1000  # the reports' mass solves (Jacobi CG)


@dataclass
class CaseTransientResult:
    """:func:`solve_case_transient`: ``snapshots`` one :class:`Snapshot` per output time (``initial`` at
    t = 0, the Dirichlet values applied), ``dt`` the step, ``steps`` their number; ``timings`` seconds of
    "assemble", "setup" (factorisations or AMG hierarchies), "step" (the time steps without their
    factorisations), "report" (the rates' mass solves, flows, heat); ``newton`` Newton iterations summed
    over the steps (0 without radiation); other counts as :class:`CaseSteadyResult`'s (``nnz``: M_ff's)."""

    x: np.ndarray
    snapshots: list
    initial: Snapshot
    axes: list
    order: int
    scheme: str
    dt: float
    steps: int
    timings: dict
    dofs: int
    unknowns: int
    nnz: int
    elements: int
    newton: int = 0
    iterations: int = 0

    @property
    def times(self) -> list:
        return [s.t for s in self.snapshots]

    @property
    def total_s(self) -> float:
        return float(sum(self.timings.values()))


class MassSolver:
    """M^-1 b for the free nodes' mass matrix by CG preconditioned by its diagonal: a mass matrix is spectrally
    equivalent to its diagonal with constants of the reference element's, whatever the jumps of rho c, so a
    few tens of iterations reach round-off (a factorisation would cost as much as the step matrix's)."""

    def __init__(self, M: sp.csr_matrix):
        self.M, self.inverse_diagonal = M, sp.diags(1.0 / M.diagonal())
        self.iterations = 0

    def solve(self, b: np.ndarray) -> np.ndarray:
        import scipy.sparse.linalg as spla

        if not np.any(b):
            return np.zeros_like(b)
        count = [0]
        x, info = spla.cg(
            self.M,
            b,
            rtol=MASS_RTOL,
            atol=0.0,
            maxiter=MASS_MAXITER,
            M=self.inverse_diagonal,
            callback=lambda _: count.__setitem__(0, count[0] + 1),
        )
        if info != 0:
            raise RuntimeError(f"mass solve: CG did not reach rtol = {MASS_RTOL:g} in {MASS_MAXITER} iterations")
        self.iterations += count[0]
        return x


def default_step(order: int, h_min: float, length: float, kappa: float) -> float:
    """:func:`cpsph.fem.box.default_dt`'s rule on the aligned mesh (h_min its shortest element edge):
    Crank-Nicolson's time error of the slowest mode 1/TIME_TO_SPACE of the spatial one,
    Q1: dt = h L / (3 pi sqrt(r) kappa), Q2: dt = h^2 / (3 sqrt(60 r) kappa), kappa = max k/(rho c)."""
    r = TIME_TO_SPACE
    if order == 1:
        return h_min * length / (3 * math.pi * math.sqrt(r) * kappa)
    return h_min**2 / (3 * math.sqrt(60 * r) * kappa)


def solve_case_transient(
    case: Case,
    order: int = 1,
    dt: float | None = None,
    times=None,
    solver: str = "direct",
    refine: int = 1,
    scheme: str = "cn",
) -> CaseTransientResult:
    """The transient of a box case from its initial T0 to its output times, Q1 or Q2 on the aligned mesh.

    Parameters
    ----------
    case : Case
        A box case; T0 is interpolated at the dofs, the held nodes taking g(0).
    order : {1, 2}
        As :func:`solve_case_steady`.
    dt : float, optional
        The fixed step; every output time must be a whole number of steps. None: :func:`default_step`,
        shortened so that the outputs are whole numbers of steps (the rule knows the diffusion time
        scales only; give dt for data that vary faster, or for ``scheme="euler"``).
    times : sequence of float, optional
        Output times (default: the case's outputs).
    solver, refine
        As :func:`solve_case_steady`.
    scheme : {"cn", "euler"}
        Crank-Nicolson with a Rannacher start (the first two steps as four backward-Euler half-steps), or
        backward Euler; see the module docstring.

    Returns
    -------
    CaseTransientResult
        One :class:`Snapshot` per output time: T, per-region flows (Dirichlet: the semi-discrete
        reaction M T' + G(T) at the output time), per-material stored heat, dE/dt and the balance.
    """
    check_solver(solver)
    if scheme not in SCHEMES:
        raise CaseError("scheme", f"must be one of {', '.join(SCHEMES)}, got {scheme!r}")
    if times is not None:
        times = sorted(float(t) for t in times)
        if not times or times[0] <= 0:
            raise CaseError("times", f"must be output times > 0, got {times!r}")
        case = case.replace(outputs=tuple(times), t_end=times[-1])
    timings = {"assemble": 0.0, "setup": 0.0, "step": 0.0, "report": 0.0}
    start = time.perf_counter()
    p = Problem(case, order, refine)
    if dt is None:
        L = float(max(np.subtract(case.domain.upper, case.domain.lower)))
        target = default_step(order, p.h_min, L, float(np.max(p.k / p.rho_c)))
        dt, marks = time_grid(case.outputs, target, False)
    else:
        if isinstance(dt, bool) or not isinstance(dt, (int, float)) or not (math.isfinite(dt) and dt > 0):
            raise CaseError("dt", f"must be a number > 0, got {dt!r}")
        dt, marks = time_grid(case.outputs, float(dt), True)
    free = p.free
    timings["assemble"] = time.perf_counter() - start
    linear = p.linear(solver, free)
    T = np.asarray(p.case.T0.fn(*p.x.T), dtype=float) * np.ones(p.N)
    if not np.isfinite(T).all():
        raise CaseError("initial.T", "is not finite at every node")
    initial, snapshots, n, counts = march(p, linear, T, marks, case.outputs, dt, scheme, timings, "step")
    M_ff = p.M[free][:, free]
    return CaseTransientResult(
        x=p.x,
        snapshots=snapshots,
        initial=initial,
        axes=p.axes,
        order=order,
        scheme=scheme,
        dt=float(dt),
        steps=n,
        timings=timings,
        dofs=int(p.N),
        unknowns=int(free.size),
        nnz=int(M_ff.nnz),
        elements=int(p.mesh.nelements),
        newton=counts["newton"],
        iterations=counts["iterations"],
    )


def march(p, linear, T, marks, times, dt, scheme, timings, clock="step"):
    """The time loop of a finite-element problem ``p`` (:class:`cpsph.fem.case.Problem` or one built
    like it): from ``T`` (Dirichlet values set here) to each output time ``times[k]`` at step ``marks[k]``,
    Crank-Nicolson with Rannacher's start or backward Euler (``scheme``), each theta-step
    ``(M_ff + theta h J_ff) delta = -(M (T1 - T0) + h (theta G1 + (1 - theta) G0))_f`` (Newton's method
    with radiation), factorised again only when the matrix may change. The stepping's seconds go to
    ``timings[clock]`` (the factorisations to ``timings["setup"]``, the reports to ``timings["report"]``).
    Returns (the snapshot at t = 0, one per output time, the steps, the Newton and linear iteration counts)."""
    free, fixed = p.free, p.fixed
    M_ff = p.M[free][:, free].tocsr()
    M_fd = p.M[free][:, fixed].tocsr()
    constant_matrix = not p.radiating and not p.time_dependent_h
    mass = MassSolver(M_ff)
    factored = {"key": None}
    counts = {"newton": 0, "iterations": 0}

    def solve(theta_dt, T, t, rhs):
        """(M_ff + theta_dt J_ff)^-1 rhs, factorising again only when the matrix may have changed."""
        key = theta_dt if constant_matrix else None
        if key is None or factored["key"] != key:
            tick = time.perf_counter()
            B = (M_ff + theta_dt * p.jacobian(T, t)[free][:, free]).tocsr()
            linear.setup(B)
            factored.update(key=key, B=B)
            timings["setup"] += time.perf_counter() - tick
        x, its = linear.solve(factored["B"], rhs)
        counts["iterations"] += its
        return x

    def step(T0, t0, h, theta, G0):
        """One theta-step of length h from (T0, t0); returns (T1, G(T1, t1))."""
        t1 = t0 + h
        T1 = T0.copy()
        T1[fixed] = p.dirichlet(t1)
        for _ in range(NEWTON_MAX + 1):
            G1 = p.G(T1, t1)
            phi = (p.M @ (T1 - T0))[free] + h * (theta * G1[free] + (1 - theta) * G0[free])
            delta = solve(theta * h, T1, t1, -phi)
            T1[free] += delta
            if not p.radiating:
                break
            counts["newton"] += 1
            if np.max(np.abs(delta)) <= NEWTON_RTOL * max(np.max(np.abs(T1)), 1e-300):
                break
        else:
            raise RuntimeError(f"radiation: Newton did not converge in {NEWTON_MAX} steps at t = {t1:g}")
        return T1, p.G(T1, t1)

    def snapshot(T, t):
        """The reports at t with the semi-discrete rate: M_ff T'_f = -G_f(T) - M_fd g'(t), T'_d = g'(t)."""
        tick = time.perf_counter()
        G = p.G(T, t)
        rate = np.zeros(p.N)
        rate[fixed] = p.dirichlet(t, derivative=True)
        rate[free] = mass.solve(-G[free] - M_fd @ rate[fixed])
        out = p.report(T, t, rate, t)
        timings["report"] += time.perf_counter() - tick
        return out

    T = np.array(T, dtype=float)
    T[fixed] = p.dirichlet(0.0)
    initial = snapshot(T, 0.0)
    G = p.G(T, 0.0)
    snapshots, n = [], 0
    for mark, t_out in zip(marks, times):
        tick, setup = time.perf_counter(), timings["setup"]
        while n < mark:
            t = n * dt
            if scheme == "cn" and n < RANNACHER_STEPS:
                for half in range(2):
                    T, G = step(T, t + half * dt / 2, dt / 2, 1.0, G)
            else:
                T, G = step(T, t, dt, 0.5 if scheme == "cn" else 1.0, G)
            n += 1
        timings[clock] += time.perf_counter() - tick - (timings["setup"] - setup)  # factorisations: "setup"
        snapshots.append(snapshot(T, t_out))
    return initial, snapshots, n, counts
