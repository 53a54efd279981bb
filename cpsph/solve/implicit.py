"""The implicit time integrator ``cn``, Crank-Nicolson, as a closure ``advance(T, t, dt)``.

.. math:: (I - \\tfrac{dt}{2} M)\\, T^{n+1} = (I + \\tfrac{dt}{2} M)\\, T^n + \\tfrac{dt}{2} (b^n + b^{n+1})

(linearised about the step's start where a face radiates), solved matrix-free by GMRES on the free
particles (:mod:`cpsph.solve.krylov`), one process only; unconditionally stable (A-stable, not L-stable:
the stiffest modes are not damped, only kept bounded). Its record is in :mod:`cpsph.solve.registry`.
"""

from __future__ import annotations

import numpy as np

from .krylov import FreeOperator, gmres


class StepError(RuntimeError):
    """An implicit step's linear solve did not converge: the run ends ``unconverged`` (exit code 5), with the
    outputs it had reached, never with a field that is not the step's solution."""


def crank_nicolson(system, rtol: float = 1e-10):
    """Crank-Nicolson, linearly implicit, with matrix-free GMRES over the free particles (one process).

    With ``T~`` the field at t^n with the Dirichlet values of t^{n+1} and ``J`` the homogeneous operator
    (flux faces linearised about ``T~``), the step solves

    .. math:: (I - \\tfrac{dt}{2} J)\\, \\delta = \\tfrac{dt}{2} \\left[F(T^n, t^n) + F(\\tilde T, t^{n+1})\\right],
              \\qquad T^{n+1} = \\tilde T + \\delta

    on the free particles: exactly the trapezoidal rule when F is affine (every case without radiation),
    and its second-order linearisation when a face radiates.
    """
    if system.exchange is not None:
        raise ValueError("cn runs in one process")
    free = np.flatnonzero(system.free[: system.n_rows])
    N = system.N
    F, G = np.zeros(N), np.zeros(N)
    stats = {"iterations": 0}
    flux = system.flux
    operator = FreeOperator(system, free)

    def advance(T, t, dt):
        system.rhs(T, t, F)
        T_next = T.copy()
        system.apply_dirichlet(T_next, t + dt)
        system.rhs(T_next, t + dt, G)
        about = T_next[flux.rows].copy() if flux is not None else None  # the step's linearisation point
        A = operator.linear(t + dt, about, a=0.5 * dt)
        rhs = 0.5 * dt * (F[free] + G[free])
        x0 = 0.5 * dt * (F[free] + G[free])
        u, info, iterations = gmres(A, rhs, x0=x0, rtol=rtol, restart=60, maxiter=200)
        stats["iterations"] += iterations
        if info != 0:
            raise StepError(f"GMRES did not reach rtol {rtol:g} in Crank-Nicolson's step (info {info})")
        T[:] = T_next
        T[free] += u
        return T

    advance.stats = stats
    return advance
