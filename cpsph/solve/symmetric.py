"""Implicit steps of a symmetric operator: conjugate gradients with an AMG preconditioner built once.

A system whose operator is symmetric in the capacity-weighted inner product,

.. math::

    C \\dot T = K T + b(t), \\qquad C = \\mathrm{diag}(V \\rho c) > 0, \\qquad K = K^T \\le 0

on the free particles (the conservative scheme, :mod:`cpsph.system.conservative`: ``K_ij = a_ij``, the pair
conductances, and the flux faces' ``-h A`` on the diagonal), has implicit steps whose matrices

.. math::

    A = C - \\theta\\, dt\\, K \\qquad (\\theta = 1/2 \\text{ Crank-Nicolson}, \\ \\theta = 2/3 \\text{ BDF2})

are symmetric positive definite, so conjugate gradients solve them (from the last step's solution, the
result shifted by a constant so that the residual sums to zero: the step's heat balance exact to round-off
at any tolerance), preconditioned by one V-cycle of
smoothed-aggregation AMG (pyamg). The hierarchy is built from the first step's matrix and reused while
``theta dt`` stays the same; where a face radiates ``K`` is linearised about each step's start and the
hierarchy of the first matrix still preconditions the later ones (they differ on the radiating faces' rows
only). A system with no symmetric form (every other scheme) takes GMRES (:mod:`cpsph.solve.implicit`).
"""

from __future__ import annotations

import numpy as np
from scipy import sparse

from .krylov import StepError

SYMMETRY_TOL = 1e-10  # |C M - (C M)^T| relative to |C M|: symmetric to round-off


def symmetric_form(system):
    """``(free, c)`` when ``diag(c) M`` is symmetric on the free particles (``c = system.capacity``, the
    conservative scheme's ``V rho c``), else None: one process, the general path."""
    capacity = getattr(system, "capacity", None)
    if capacity is None or system.exchange is not None or system.path != "general":
        return None
    if system.flux is not None and system.flux.timed:  # K would change every step: GMRES applies it as it is
        return None
    free = np.flatnonzero(system.free[: system.n_rows])
    return free, np.asarray(capacity, dtype=float)[free]


class SymmetricSteps:
    """Solves ``(C - theta dt K) x = C r`` on the free particles by CG-AMG (:func:`solve`)."""

    def __init__(self, system, rtol: float = 1e-10, maxiter: int = 500):
        from ..system.general import operator_matrix

        form = symmetric_form(system)
        if form is None:
            raise ValueError("the system has no symmetric form (diag(V rho c) M symmetric)")
        self.system, (self.free, self.c) = system, form
        self._operator_matrix = operator_matrix
        self.rtol, self.maxiter = rtol, maxiter
        self.radiates = system.flux is not None and system.flux.radiates
        self._K = None
        self._hierarchy = None  # (theta dt, pyamg preconditioner)
        self._matrix = None  # (theta dt, C - theta dt K): kept while K and theta dt are
        self._last = None  # the last solve's x: the next one starts there (the steps' increments vary slowly)
        self.stats = {"iterations": 0, "hierarchies": 0, "asymmetry": 0.0}

    def stiffness(self, about=None):
        """``K = diag(c) M`` on the free particles (linearised about ``about`` where a face radiates)."""
        if self._K is not None and not self.radiates:
            return self._K
        M = self._operator_matrix(self.system, about)[self.free][:, self.free]
        K = (sparse.diags(self.c) @ M).tocsr()
        scale = max(float(abs(K).max()), 1e-300)
        asym = float(abs(K - K.T).max()) / scale if K.nnz else 0.0
        self.stats["asymmetry"] = max(self.stats["asymmetry"], asym)
        if not asym <= SYMMETRY_TOL:
            raise ValueError(f"diag(V rho c) M is not symmetric (relative asymmetry {asym:.2g})")
        self._K = 0.5 * (K + K.T)  # exactly symmetric for CG (the asymmetry is round-off)
        return self._K

    def solve(self, theta_dt: float, r, about=None, x0=None):
        """x with ``(C - theta_dt K) x = C r`` (r on the free particles)."""
        from scipy.sparse.linalg import cg

        K = self.stiffness(about)
        if self.radiates or self._matrix is None or self._matrix[0] != theta_dt:
            A = (sparse.diags(self.c) - theta_dt * K).tocsr()
            self._matrix = (theta_dt, A, float(A.sum()))  # with 1^T A 1, the residual's shift's denominator
        _, A, total = self._matrix
        if self._hierarchy is None or self._hierarchy[0] != theta_dt:
            import pyamg

            ml = pyamg.smoothed_aggregation_solver(A, symmetry="symmetric")
            self._hierarchy = (theta_dt, ml.aspreconditioner(cycle="V"))
            self.stats["hierarchies"] += 1
        count = [0]

        def callback(_):
            count[0] += 1

        b = self.c * r
        start = x0 if self._last is None or len(self._last) != len(b) else self._last
        x, info = cg(A, b, x0=start, rtol=self.rtol, atol=0.0, maxiter=self.maxiter, M=self._hierarchy[1],
                     callback=callback)  # fmt: skip
        self.stats["iterations"] += count[0]
        if info != 0:
            raise StepError(f"CG-AMG did not reach rtol {self.rtol:g} in {self.maxiter} iterations (info {info})")
        # the residual's sum to zero by a uniform shift: sum_i (b - A x)_i is the heat the step's balance would
        # miss (the sum of the rows of A is C's where no face or held particle takes heat), so the balance
        # holds to round-off whatever the tolerance
        x = x + float(np.sum(b - A @ x)) / total
        self._last = x
        return x
