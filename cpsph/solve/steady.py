"""The steady state: solve the discrete steady problem ``F(T) = 0`` on the free particles directly.

``F`` is the semi-discrete right-hand side of the run's scheme (:mod:`cpsph.system`), so the steady state
is the one a long transient run reaches, to round-off. It is affine in T unless a region radiates; then
Newton's method, each step a linear solve with the Jacobian ``J = M + B diag(dq/dT / k) S`` (the flux
patches' ``-h - 4 eps sigma T^3`` about the current iterate, :class:`cpsph.system.flux.FluxTerms`):

.. math:: J(T_k)\\, \\delta = -F(T_k), \\qquad T_{k+1} = T_k + \\delta ,

until ``|delta| <= 1e-12 (1 + |T|)``; a linear problem takes one step. Newton starts from the case's
initial field, or from the mean ambient temperature of the radiating faces where the initial field lies
below half of it there (the default ``T = 0`` is no temperature a radiating part has).

Linear solvers:

- ``splu`` (SuperLU, scipy) of the assembled sparse matrix
  (:func:`cpsph.system.general.operator_matrix`), for general-path systems of up to ``DIRECT_MAX`` free
  particles;
- otherwise restarted GMRES, matrix-free through the system's own right-hand side and preconditioned by
  the inverse of a compact operator with the same boundary conditions (:mod:`cpsph.solve.krylov`:
  ``gmres+separable`` on a box lattice whose faces are each wholly Dirichlet or not, ``gmres+amg``
  elsewhere). The compact operator sees every mode the scheme's operator does but one:
  the two-pass schemes (cpsph, fo-ssph) are nearly blind to the lattice's checkerboard modes, so their
  steady operator is nearly singular and GMRES needs many more iterations (the measured counts are in
  docs/boundaries.md); taylor2 and taylor4, or the blend, do not have that defect.

The steady record of :mod:`cpsph.solve.registry` builds :func:`settle`, the closure the run calls.
"""

from __future__ import annotations

import time

import numpy as np

from .krylov import FreeOperator, gmres, preconditioner

DIRECT_MAX = 20_000  # free particles solved by sparse LU on the general path
RESTART = 60
# The final residual |F(T)| / |F(T0)| above which a solve is not a steady state: GMRES stops at rtol = 1e-9
# and sparse LU leaves round-off (1e-15 on the built-in cases); a singular operator leaves residuals of order 1.
RESIDUAL_TOL = 1e-6


class SteadyError(RuntimeError):
    """The steady solve did not converge (the message says how far it got). ``info`` is what :func:`solve`
    would have returned (solver, steps, iterations) with the last ``residual`` where one was computed, so
    that the run's summary says how far from a steady state it ended."""

    def __init__(self, message: str, info: dict | None = None):
        super().__init__(message)
        self.info = dict(info or {})


def solve(case, system, particles, T, rtol: float = 1e-9, max_newton: int = 30,
          residual_tol: float = RESIDUAL_TOL, about=None) -> dict:  # fmt: skip
    """Replace the free entries of ``T`` by the steady state of ``system``; returns what it did.

    ``T`` holds the Dirichlet values (and a first guess elsewhere); ``about`` is the field on the flux
    patches' rows that the preconditioner's Robin terms linearise radiation about (None: the
    surroundings), Newton's steps then linearise about each iterate. Returns a dict: solver, newton steps,
    Krylov iterations, the final relative residual, and the set-up and solve seconds. Raises
    :class:`SteadyError` (its ``info`` holding the residual) when Newton does not converge in ``max_newton``
    steps, GMRES does not reach ``rtol``, sparse LU finds the matrix singular, or the final relative residual
    is above ``residual_tol`` (or not finite): the field is then not a steady state.
    """
    t0 = time.perf_counter()
    free = np.flatnonzero(system.free[: system.n_rows])
    flux = system.flux
    nonlinear = flux is not None and flux.radiates
    direct = system.path == "general" and len(free) <= DIRECT_MAX
    F = np.zeros(system.N)
    info = {"solver": "splu" if direct else "gmres+amg", "unknowns": int(len(free)), "newton_steps": 0,
            "iterations": 0}  # fmt: skip
    precondition = None
    if not direct:
        precondition, info["solver"] = preconditioner(case, system, particles, free, about)
    info["setup_s"] = time.perf_counter() - t0
    t1 = time.perf_counter()
    if nonlinear:  # a start below the surroundings' temperature (T0 = 0 by default) is far from the state
        ambient = flux.ambient() if about is None else about
        if np.any(T[flux.rows] < 0.5 * ambient):
            T[free] = float(np.mean(ambient[ambient > 0])) if np.any(ambient > 0) else T[free]
    system.rhs(T, 0.0, F)
    scale = max(float(np.linalg.norm(F[free])), 1e-300)
    for step in range(max_newton):
        iterate = T[flux.rows].copy() if flux is not None else None  # the Jacobian's linearisation point
        try:
            if direct:
                delta = _direct(system, free, -F[free], iterate)
            else:
                delta, its = _gmres(system, free, -F[free], precondition, rtol, iterate)
                info["iterations"] += its
        except SteadyError as exc:
            exc.info = info | {"residual": float(np.linalg.norm(F[free])) / scale} | exc.info
            raise
        T[free] += delta
        info["newton_steps"] = step + 1
        system.rhs(T, 0.0, F)
        small = float(np.max(np.abs(delta))) <= 1e-12 * (1.0 + float(np.max(np.abs(T))))
        if not nonlinear or small:
            break
    else:
        info["residual"] = float(np.linalg.norm(F[free])) / scale
        raise SteadyError(
            f"Newton did not converge in {max_newton} steps (last update {np.max(np.abs(delta)):.3g}, "
            f"residual {info['residual']:.3g})",
            info,
        )
    info["residual"] = float(np.linalg.norm(F[free])) / scale
    info["solve_s"] = time.perf_counter() - t1
    if not info["residual"] <= residual_tol:  # also NaN
        raise SteadyError(
            f"the final relative residual {info['residual']:.3g} is above {residual_tol:g}: not a steady state", info
        )
    return info


def settle(case, system, particles, about=None):
    """The steady record's closure (:mod:`cpsph.solve.registry`): ``settle(T) -> info`` replaces the free
    entries of ``T`` by the steady state (:func:`solve`, with ``about`` the field radiation is first
    linearised about) and returns what it did; raises :class:`SteadyError` where it does not converge."""
    return lambda T: solve(case, system, particles, T, about=about)


def _direct(system, free, b, about):
    from scipy.sparse.linalg import splu

    from ..system.general import operator_matrix

    M = operator_matrix(system, about)[free][:, free].tocsc()
    try:
        return splu(M).solve(b)
    except RuntimeError as exc:  # "Factor is exactly singular"
        raise SteadyError(f"sparse LU: {exc}") from None


def _gmres(system, free, b, precondition, rtol, about):
    """The Newton step's ``J(T_k) delta = b`` by preconditioned GMRES on the free particles (:mod:`.krylov`)."""
    A = FreeOperator(system, free).linear(about=about)
    x, status, iterations = gmres(A, b, rtol=rtol, restart=RESTART, maxiter=40, precondition=precondition)
    if status != 0:
        r = np.linalg.norm(A @ x - b) / max(np.linalg.norm(b), 1e-300)
        raise SteadyError(f"GMRES did not reach rtol {rtol:g} in {iterations} iterations (residual {r:.3g})",
                          {"gmres_iterations": iterations, "gmres_residual": float(r)})  # fmt: skip
    return x, iterations
