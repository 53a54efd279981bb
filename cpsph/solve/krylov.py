"""The Krylov machinery the implicit step and the steady solve share: one matrix-free operator over the free
particles, one GMRES call, and the preconditioner set-up.

The operator is the system's homogeneous part (:meth:`cpsph.system.semidiscrete.Semidiscrete.homogeneous`,
the flux faces linearised about a field the caller names) restricted to the free particles ``f``:

.. math:: v \\mapsto M_{ff}\\, v \\quad \\text{(Newton's Jacobian)}, \\qquad
          v \\mapsto (I - a\\, M_{ff})\\, v \\quad \\text{(Crank-Nicolson, } a = dt/2\\text{)},

evaluated through the system's own right-hand side, so the stencil path, which never stores a matrix, is
solved the same way as the general path. GMRES (scipy, restarted) is the Krylov method for a
nonsymmetric operator (the corrected weights are not symmetric, nor the convection terms).

The preconditioner (:func:`preconditioner`) is the inverse of a compact operator with the same boundary
conditions, scaled by ``k / (rho c)`` (the schemes' operator is ``kc Lap + a . grad``): on a box lattice
whose faces are each wholly Dirichlet or not, the 7-point Laplacian (mirror rows on the zero-flux and flux
faces with the face's mean Robin term, Dirichlet rows removed) inverted exactly through its tensor
eigenvectors (``gmres+separable``: three m x m products per axis, no set-up to speak of); elsewhere one
V-cycle of algebraic multigrid (pyamg's smoothed aggregation, ``gmres+amg``) on that Laplacian made
symmetric by the trapezoidal weights, or on other layouts on the compact Laplacian of
:mod:`cpsph.discretise.compact`. Its Robin terms linearise radiation about ``about``.
"""

from __future__ import annotations

import numpy as np


class StepError(RuntimeError):
    """An implicit step's linear solve did not converge: the run ends ``unconverged`` (exit code 5), with the
    outputs it had reached, never with a field that is not the step's solution."""


class FreeOperator:
    """The matrix-free operator over the free particles ``free`` (row indices) of ``system``; its two work
    arrays of the system's length are allocated once and reused by every :meth:`linear` it makes."""

    def __init__(self, system, free):
        self.system, self.free = system, free
        self.full, self.out = np.zeros(system.N), np.zeros(system.N)

    def linear(self, t: float = 0.0, about=None, a: float | None = None):
        """The scipy LinearOperator of ``v -> M_ff v`` (``a`` None) or ``v -> v - a M_ff v``, with ``M`` the
        homogeneous operator at time ``t``, its flux faces linearised about ``about``."""
        from scipy.sparse.linalg import LinearOperator

        system, free, full, out = self.system, self.free, self.full, self.out

        def matvec(v):
            full[:] = 0.0
            full[free] = v
            system.homogeneous(full, out, t, about)
            return out[free].copy() if a is None else v - a * out[free]

        return LinearOperator((len(free), len(free)), matvec=matvec, dtype=float)


def gmres(A, b, *, rtol: float, restart: int, maxiter: int, x0=None, precondition=None):
    """Restarted GMRES (scipy) on ``A x = b`` to the relative residual ``rtol`` (``atol = 0``), started at
    ``x0`` (None: 0), right-preconditioned by ``precondition`` (``r -> z``, None: none). Returns
    ``(x, status, iterations)``: scipy's status (0: converged) and the inner iterations it took."""
    from scipy.sparse.linalg import LinearOperator
    from scipy.sparse.linalg import gmres as scipy_gmres

    n = A.shape[0]
    M = LinearOperator((n, n), matvec=precondition, dtype=float) if precondition is not None else None
    count = {"n": 0}

    def callback(_):
        count["n"] += 1

    x, status = scipy_gmres(A, b, x0=x0, M=M, rtol=rtol, atol=0.0, restart=restart, maxiter=maxiter,
                            callback=callback, callback_type="pr_norm")  # fmt: skip
    return x, status, count["n"]


def preconditioner(case, system, particles, free, about):
    """``(apply, name)``: ``r -> z ~ M_ff^-1 r`` for the free rows, and the solver's name for the summary
    (``gmres+separable`` or ``gmres+amg``; see the module)."""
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
        lam = flux.slope(about) / flux.k * flux.share  # <= 0; a split patch's pieces by their share of its area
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
        lam = flux.slope(about) / flux.k * flux.share  # a split patch's pieces by their share of its area
        diag = np.zeros(n)
        np.add.at(diag, flux.rows, 2.0 * lam / particles.d0)
        L = L + sparse.diags(diag)
    return L.tocsr()
