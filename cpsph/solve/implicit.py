"""The implicit time integrator ``cn``, Crank-Nicolson, as a closure ``advance(T, t, dt)``.

.. math:: (I - \\tfrac{dt}{2} M)\\, T^{n+1} = (I + \\tfrac{dt}{2} M)\\, T^n + \\tfrac{dt}{2} (b^n + b^{n+1})

(linearised about the step's start where a face radiates), solved on the free particles by CG-AMG where the
operator is symmetric in the ``V rho c`` inner product (:mod:`cpsph.solve.symmetric`), else matrix-free by
GMRES (:mod:`cpsph.solve.krylov`), one process only; unconditionally stable (A-stable, not L-stable:
the stiffest modes are not damped, only kept bounded). Its record is in :mod:`cpsph.solve.registry`.
"""

from __future__ import annotations

import numpy as np

from .krylov import FreeOperator, StepError, gmres
from .symmetric import SymmetricSteps, symmetric_form


def linear_solver(system, rtol: float = 1e-10, name: str = "an implicit step"):
    """``(free, solve, stats)``: ``solve(a, r, t, about, x0) -> x`` with ``(I - a J) x = r`` on the free
    particles, ``J`` the homogeneous operator at time ``t`` linearised about ``about``. A system with a
    symmetric form (the conservative scheme) is solved by CG-AMG with its hierarchy built once
    (:mod:`cpsph.solve.symmetric`), any other by matrix-free GMRES (restart 60, 200 restarts at most)."""
    free = np.flatnonzero(system.free[: system.n_rows])
    if symmetric_form(system) is not None:
        steps = SymmetricSteps(system, rtol=rtol)

        def solve(a, r, t, about, x0):
            return steps.solve(a, r, about, x0)

        return free, solve, steps.stats
    operator = FreeOperator(system, free)
    stats = {"iterations": 0}

    def solve(a, r, t, about, x0):
        A = operator.linear(t, about, a=a)
        u, info, iterations = gmres(A, r, x0=x0, rtol=rtol, restart=60, maxiter=200)
        stats["iterations"] += iterations
        if info != 0:
            raise StepError(f"GMRES did not reach rtol {rtol:g} in {name} (info {info})")
        return u

    return free, solve, stats


def crank_nicolson(system, rtol: float = 1e-10):
    """Crank-Nicolson, linearly implicit, over the free particles (one process): CG-AMG where the operator has a
    symmetric form, matrix-free GMRES otherwise (:func:`linear_solver`).

    With ``T~`` the field at t^n with the Dirichlet values of t^{n+1} and ``J`` the homogeneous operator
    (flux faces linearised about ``T~``), the step solves

    .. math:: (I - \\tfrac{dt}{2} J)\\, \\delta = \\tfrac{dt}{2} \\left[F(T^n, t^n) + F(\\tilde T, t^{n+1})\\right],
              \\qquad T^{n+1} = \\tilde T + \\delta

    on the free particles: exactly the trapezoidal rule when F is affine (every case without radiation),
    and its second-order linearisation when a face radiates.
    """
    if system.exchange is not None:
        raise ValueError("cn runs in one process")
    free, solve, stats = linear_solver(system, rtol, "Crank-Nicolson's step")
    N = system.N
    F, G = np.zeros(N), np.zeros(N)
    flux = system.flux

    def advance(T, t, dt):
        system.rhs(T, t, F)
        T_next = T.copy()
        system.apply_dirichlet(T_next, t + dt)
        system.rhs(T_next, t + dt, G)
        about = T_next[flux.rows].copy() if flux is not None else None  # the step's linearisation point
        rhs = 0.5 * dt * (F[free] + G[free])
        x0 = 0.5 * dt * (F[free] + G[free])
        u = solve(0.5 * dt, rhs, t + dt, about, x0)
        T[:] = T_next
        T[free] += u
        return T

    advance.stats = stats
    return advance
