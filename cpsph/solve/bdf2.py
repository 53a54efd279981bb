"""The implicit integrator ``bdf2``: the two-step backward differentiation formula, L-stable, second order.

With the step ratio ``w = dt_n / dt_{n-1}`` (variable steps: the last step before an output is shorter),

.. math::

    T^{n+1} = \\tilde T + \\delta, \\qquad
    \\tilde T = \\frac{(1 + w)^2 T^n - w^2 T^{n-1}}{1 + 2w}, \\qquad
    (I - \\theta\\, dt\\, J)\\, \\delta = \\theta\\, dt\\, F(\\tilde T, t^{n+1}), \\qquad \\theta = \\frac{1 + w}{1 + 2w}

(``theta = 2/3`` at equal steps), ``J`` the homogeneous operator linearised about ``T~`` (exact when ``F`` is
affine). Unlike Crank-Nicolson it damps the stiffest modes (L-stable), so large steps leave no ringing at
held faces. The first step, and the first after a restart, is a Crank-Nicolson step (it has no ``T^{n-1}``);
a restarted run is therefore not bit for bit the uninterrupted one (it differs at the order of the local
error). A symmetric system (the conservative scheme) solves each step by CG-AMG with the hierarchy built
once (:mod:`cpsph.solve.symmetric`), any other by matrix-free GMRES (:mod:`cpsph.solve.krylov`). One process.
"""

from __future__ import annotations

import numpy as np

from .implicit import linear_solver


def bdf2(system, rtol: float = 1e-10):
    """The ``advance(T, t, dt)`` closure of BDF2 (its first step Crank-Nicolson)."""
    if system.exchange is not None:
        raise ValueError("bdf2 runs in one process")
    free, solve, stats = linear_solver(system, rtol, "a BDF2 step")
    N = system.N
    F, G = np.zeros(N), np.zeros(N)
    flux = system.flux
    history = {"T": None, "dt": None, "t": None}  # the step before: T^{n-1}, dt_{n-1}, t^n it ended at

    def advance(T, t, dt):
        previous = history["T"]
        if previous is None or history["t"] != t:  # the first step (or a restart): Crank-Nicolson
            system.rhs(T, t, F)
            T_next = T.copy()
            system.apply_dirichlet(T_next, t + dt)
            system.rhs(T_next, t + dt, G)
            about = T_next[flux.rows].copy() if flux is not None else None
            r = 0.5 * dt * (F[free] + G[free])
            u = solve(0.5 * dt, r, t + dt, about, r.copy())
        else:
            w = dt / history["dt"]
            theta = (1.0 + w) / (1.0 + 2.0 * w)
            T_next = ((1.0 + w) ** 2 * T - w**2 * previous) / (1.0 + 2.0 * w)
            system.apply_dirichlet(T_next, t + dt)
            system.rhs(T_next, t + dt, G)
            about = T_next[flux.rows].copy() if flux is not None else None
            r = theta * dt * G[free]
            u = solve(theta * dt, r, t + dt, about, r.copy())
        history.update(T=T.copy(), dt=dt, t=t + dt)
        T[:] = T_next
        T[free] += u
        return T

    advance.stats = stats
    return advance
