"""The steady state: solve the discrete steady problem ``F(T) = 0`` on the free particles directly.

``F`` is the semi-discrete right-hand side of the run's scheme (:mod:`cpsph.system`), so the steady state
is the one a long transient run reaches, to round-off. It is affine in T unless a region radiates; then
Newton's method, each step a linear solve with the Jacobian ``J = M + B diag(dq/dT / k) S`` (the flux
patches' ``-h - 4 eps sigma T^3`` about the current iterate, :class:`cpsph.system.flux.FluxTerms`):

.. math:: J(T_k)\\, \\delta = -F(T_k), \\qquad T_{k+1} = T_k + \\delta ,

until ``|delta| <= 1e-12 (1 + |T|)``; a linear problem takes one step. Newton starts from the case's
initial field, or from the mean ambient temperature of the radiating faces where the initial field lies
below half of it there (the default ``T = 0`` is no temperature a radiating part has).

Linear solvers (the operator is not symmetric: the corrected weights are not, nor the convection terms):

- ``splu`` (SuperLU, scipy) of the assembled sparse matrix
  (:func:`cpsph.system.general.operator_matrix`), for general-path systems of up to ``DIRECT_MAX`` free
  particles;
- otherwise restarted GMRES (scipy), matrix-free through the system's own right-hand side (the stencil
  path never stores a matrix), preconditioned by the inverse of a compact operator with the same
  boundary conditions, scaled by ``k / (rho c)`` (the schemes' operator is ``kc Lap + a . grad``):
  on a box lattice whose faces are each wholly Dirichlet or not, the 7-point Laplacian (mirror rows on
  the zero-flux and flux faces with the face's mean Robin term, Dirichlet rows removed) inverted
  exactly through its tensor eigenvectors (``gmres+separable``: three m x m products per axis, no set-up
  to speak of); elsewhere one V-cycle of algebraic multigrid (pyamg's smoothed aggregation,
  ``gmres+amg``) on that Laplacian made symmetric by the trapezoidal weights, or on other layouts on the
  compact Laplacian of :mod:`cpsph.discretise.compact`. GMRES is the Krylov method for a nonsymmetric
  operator. The compact operator sees every mode the scheme's operator does but one:
  the two-pass schemes (cpsph, fo-ssph) are nearly blind to the lattice's checkerboard modes, so their
  steady operator is nearly singular and GMRES needs many more iterations (the measured counts are in
  docs/boundaries.md); taylor2 and taylor4, or the blend, do not have that defect.
"""

from __future__ import annotations

import time

import numpy as np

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
        precondition, info["solver"] = _preconditioner(case, system, particles, free, about)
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


def _direct(system, free, b, about):
    from scipy.sparse.linalg import splu

    from ..system.general import operator_matrix

    M = operator_matrix(system, about)[free][:, free].tocsc()
    try:
        return splu(M).solve(b)
    except RuntimeError as exc:  # "Factor is exactly singular"
        raise SteadyError(f"sparse LU: {exc}") from None


def _gmres(system, free, b, precondition, rtol, about):
    from scipy.sparse.linalg import LinearOperator, gmres

    full, out = np.zeros(system.N), np.zeros(system.N)
    n = len(free)

    def matvec(v):
        full[:] = 0.0
        full[free] = v
        system.homogeneous(full, out, about=about)
        return out[free].copy()

    count = {"n": 0}

    def callback(_):
        count["n"] += 1

    A = LinearOperator((n, n), matvec=matvec, dtype=float)
    M = LinearOperator((n, n), matvec=precondition, dtype=float)
    x, status = gmres(A, b, M=M, rtol=rtol, atol=0.0, restart=RESTART, maxiter=40, callback=callback,
                      callback_type="pr_norm")  # fmt: skip
    if status != 0:
        r = np.linalg.norm(A @ x - b) / max(np.linalg.norm(b), 1e-300)
        raise SteadyError(f"GMRES did not reach rtol {rtol:g} in {count['n']} iterations (residual {r:.3g})",
                          {"gmres_iterations": count["n"], "gmres_residual": float(r)})  # fmt: skip
    return x, count["n"]


def _preconditioner(case, system, particles, free, about):
    """``r -> z ~ M^-1 r`` for the free rows: one AMG V-cycle on a compact operator (see the module)."""
    import pyamg

    kc = system.kc[: system.n_rows]
    separable = _separable(case, system, particles, free, about) if particles.lattice_shape is not None else None
    if separable is not None:
        return separable, "gmres+separable"
    if particles.lattice_shape is not None:
        A, W = lattice_laplacian(particles.lattice_shape, particles.d0, system, about)
        A = A[free][:, free].tocsr()
        ml = pyamg.smoothed_aggregation_solver(A, symmetry="symmetric", max_coarse=500)
        cycle = ml.aspreconditioner(cycle="V")
        w = W[free] / kc[free]
        return (lambda r: -cycle.matvec(w * r)), "gmres+amg"
    L = _compact(case, system, particles, about)
    A = (-L)[free][:, free].tocsr()
    ml = pyamg.smoothed_aggregation_solver(A, symmetry="nonsymmetric", max_coarse=500)
    cycle = ml.aspreconditioner(cycle="V")
    return (lambda r: -cycle.matvec(r / kc[free])), "gmres+amg"


def _separable(case, system, particles, free, about):
    """The 7-point Laplacian of the box lattice inverted exactly by its tensor eigenvectors, where the
    free particles are a tensor product (every face wholly Dirichlet or wholly not): the 1-D operators
    are tridiagonal (mirror rows on closed faces, with the face's mean Robin term ``2 lambda / d0``,
    ``lambda = dq/dT / k``), symmetric under the trapezoidal weights, diagonalised once (m x m ``eigh``);
    applying the inverse is three small matrix products per axis. None where it does not apply."""
    from ..discretise.patches import closures

    kinds, _ = closures(case, particles)
    if any(kind == "mixed" for kind in kinds.values()):
        return None
    shape, d0 = particles.lattice_shape, particles.d0
    lam = dict.fromkeys(case.domain.faces, 0.0)
    flux = system.flux
    if flux is not None:
        values = flux.slope(about) / flux.k
        for f, face in enumerate(case.domain.faces):
            on = flux.face == f
            if on.any():
                lam[face] = float(values[on].mean())
    axes = []
    for a, name in enumerate("xyz"):
        m = shape[a]
        lo, hi = kinds[f"{name}min"], kinds[f"{name}max"]
        main = np.full(m, -2.0)
        off = np.ones(m - 1)
        w = np.ones(m)
        if lo != "dirichlet":
            w[0] = 0.5
            main[0] += 2.0 * d0 * lam[f"{name}min"]
        if hi != "dirichlet":
            w[-1] = 0.5
            main[-1] += 2.0 * d0 * lam[f"{name}max"]
        # W L is symmetric: its off-diagonal is 1 (the mirror row's 2 halved); S = W^1/2 L W^-1/2
        WL = np.diag(w * main) + np.diag(off, 1) + np.diag(off, -1)
        keep = np.ones(m, dtype=bool)
        keep[0] &= lo != "dirichlet"
        keep[-1] &= hi != "dirichlet"
        WL, w = WL[np.ix_(keep, keep)], w[keep]
        S = WL / np.sqrt(np.outer(w, w))
        evals, Q = np.linalg.eigh(S / d0**2)
        axes.append((keep, evals, (Q / np.sqrt(w)[:, None]), (Q.T * np.sqrt(w)[None, :])))
    (kx, ex, Bx, Fx), (ky, ey, By, Fy), (kz, ez, Bz, Fz) = axes
    denom = ez[:, None, None] + ey[None, :, None] + ex[None, None, :]
    if np.any(np.abs(denom) < 1e-12 * np.abs(denom).max()):
        return None  # a singular Laplacian (no face fixes the level): left to AMG, which reports it
    inside = np.zeros(shape[::-1], dtype=bool)
    inside[np.ix_(kz, ky, kx)] = True
    if not np.array_equal(np.flatnonzero(inside.ravel()), free):
        return None
    kc = system.kc[free]
    dims = (int(kz.sum()), int(ky.sum()), int(kx.sum()))

    def apply(r):
        v = (r / kc).reshape(dims)
        v = v @ Fx.T
        v = np.einsum("ij,ajk->aik", Fy, v, optimize=True)
        v = np.tensordot(Fz, v, axes=(1, 0))
        v /= denom
        v = np.tensordot(Bz, v, axes=(1, 0))
        v = np.einsum("ij,ajk->aik", By, v, optimize=True)
        return (v @ Bx.T).ravel()

    return apply


def lattice_laplacian(shape, d0, system, about=None):
    """(A, W): ``A = -W L`` with L the 7-point Laplacian of the box lattice (mirror rows on every face), its
    Robin terms on the flux patches (``2 dq/dT / (k d0)`` on the diagonal), and W the trapezoidal weights
    that make A symmetric; positive semi-definite, definite once Dirichlet rows are removed."""
    from scipy import sparse

    def one_d(m):
        main = np.full(m, -2.0)
        upper = np.ones(m - 1)
        lower = np.ones(m - 1)
        upper[0] = 2.0
        lower[-1] = 2.0
        w = np.ones(m)
        w[0] = w[-1] = 0.5
        return sparse.diags([lower, main, upper], [-1, 0, 1], format="csr") / d0**2, w

    (Lx, wx), (Ly, wy), (Lz, wz) = (one_d(m) for m in shape)
    Ix, Iy, Iz = (sparse.identity(m, format="csr") for m in shape)
    L = (
        sparse.kron(Iz, sparse.kron(Iy, Lx))
        + sparse.kron(Iz, sparse.kron(Ly, Ix))
        + sparse.kron(Lz, sparse.kron(Iy, Ix))
    )
    W = np.kron(wz, np.kron(wy, wx))
    diag = np.zeros(len(W))
    flux = system.flux
    if flux is not None:
        lam = flux.slope(about) / flux.k  # <= 0
        np.add.at(diag, flux.rows, 2.0 * lam / d0)
    L = L + sparse.diags(diag)
    return (-(sparse.diags(W) @ L)).tocsr(), W


def _compact(case, system, particles, about):
    """The compact Laplacian (sparse) of :mod:`cpsph.discretise.compact` on the system's neighbours, with
    mirrors on the zero-flux and flux patches."""
    from scipy import sparse

    from ..system.general import compact_of
    from ..system.terms import difference

    n = system.n_rows
    cp, ci, cw = system.compact if system.compact is not None else compact_of(system, particles.x, particles.d0)
    L = difference(cp, ci, cw, n, system.N)
    if system.flux is not None:
        flux = system.flux
        lam = flux.slope(about) / flux.k
        diag = np.zeros(n)
        np.add.at(diag, flux.rows, 2.0 * lam / particles.d0)
        L = L + sparse.diags(diag)
    return L.tocsr()
