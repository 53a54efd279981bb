"""Taylor-corrected (moment) operators: ``taylor2`` (quadratic-exact) and ``taylor4`` (quartic interior).

Both replace the two-pass Laplacian by one pass with one scalar weight per pair. For particle i, the
Taylor expansion of T about x_i to degree p, ``T_j - T_i = sum_m c_m P_m(x_ji / h) + O(h^{p+1})`` over the
monomials P_m of degree 1..p in the scaled offsets (9 of them for p = 2, 34 for p = 4), is fitted in the
kernel-weighted least-squares sense over the neighbours (the moment construction of Liu & Liu 2003,
section 6.3; Zhang & Batra 2004, "Modified smoothed particle hydrodynamics method"):

.. math::

    M_i c = \\sum_j (T_j - T_i) \\, \\omega_{ij} P(x_{ji}/h), \\qquad
    M_i = \\sum_j \\omega_{ij} P(x_{ji}/h) P(x_{ji}/h)^T, \\qquad \\omega_{ij} = V_j W_{ij},

so that ``(Lap T)_i = (2/h^2)(c_xx + c_yy + c_zz)`` and ``(grad T)_i = (c_x, c_y, c_z)/h``. The rows of
``M_i^{-1}`` that give them, times ``omega_ij P(x_ji/h)``, are the weights: ``(Lap T)_i = sum_j l_ij
(T_j - T_i)``, ``(grad T)_i = sum_j g_ij (T_j - T_i)``, exact for every polynomial of degree p wherever the
fit has degree p (a test). The convection term ``a . grad T`` (``a = grad k / (rho c)``) takes ``g_ij`` from
the same system, central, folded with the Laplacian into ``e_ij = (k/rho c)_i l_ij + a_i . g_ij``: one
scalar pass per stage. No upwind is needed: the rightmost eigenvalue of the fgm operator, the case where
central convection fails for the two-pass scheme, is negative with both fits (tests/test_taylor.py);
a Laplacian exact for quadratics sees the checkerboard mode the two-pass one is blind to.

Boundary closures, in the order they apply:

- Dirichlet particles get no row (they are set, not evolved).
- Flat zero-flux faces (every box face, the cylinder's caps): mirror ghosts. Every point within the
  support of particle i (its neighbours and i itself) is reflected across the face plane, images of images
  giving edges and corners, and the images within the support join the fit with ``T_ghost = T_owner`` and
  the owner's volume; their weights are folded back onto the owners (Randles & Libersky 1996; Libersky et
  al. 1993). The even extension makes every odd normal derivative vanish at the face, so the fit is exact
  for the polynomials of its degree that satisfy the condition, and near the face it sees a full,
  symmetric neighbourhood: ``taylor4`` keeps its quartic rows up to a zero-flux face.
- Zero-flux faces that are not flat (a Neumann cylinder side): the particles on them fit with the
  constraint ``n . grad T = 0`` (the normal-gradient unknown removed; a Lagrange multiplier per normal),
  the neighbourhood stays one-sided.
- Inhomogeneous Neumann data ``n . grad T = g`` (``g`` = prescribed flux / k) makes both operators
  affine, ``(Lap T)_i = sum_j l_ij (T_j - T_i) + sum_f a_if g_f`` (the gradient likewise); the weights are
  those of ``g = 0``, ``moment_weights(..., affine=True)`` adds the coefficients. On a mirror plane f an
  image at distance s from the plane takes ``T_image = T_source + 2 s g_f`` (exact for a linear field whose
  normal derivative on f is g_f), an image of images the sum over its reflections, so that
  ``a_if = sum_k omega_k P_k . u * off_kf`` over the images k (``u`` the output's column of ``M_i^{-1}``,
  ``off_kf`` the summed ``2 s`` of its reflections across f); the closure is exact for every linear field
  with the given constant normal derivative on each plane, and for the polynomials of the fit's degree
  whose odd normal derivatives of order 3 and more vanish on the planes (a quadratic with constant normal
  derivative: ``taylor2`` rows stay exact). A constraint ``C c = h g`` on the scaled gradient unknowns
  adds ``h Y S^{-1} g`` (``Y = M^{-1} C^T``, ``S = C Y``) to the solution: its coefficient in output
  ``e^T c`` is ``h (S^{-1} C U)^T`` with ``U = M^{-1} e`` (M symmetric), the h from the scaled basis.
- ``taylor4`` near a boundary without mirrors (a Dirichlet face, a curved zero-flux face): rows closer
  than ``QUADRATIC_LAYERS`` spacings to a particle of such a face (on a lattice: the first two layers
  inside) keep the quadratic fit, and so does every other quartic row whose moment matrix has an estimated
  condition number above ``COND_MAX`` (10x that of a full lattice neighbourhood, about 200 at
  ``h = 1.1 d0``): one-sided, sparse or irregular neighbourhoods (the cylinder's rings by the wall reach
  4e4, a lattice with ``h = 0.8 d0`` 1.7e4). Measured on the Dirichlet cube: the condition rule alone sends
  only the first layer to the quadratic fit; quartic rows from the second layer on keep the spectrum in the
  left half-plane but their one-sided truncation error converges at second order only (E2 at t = 0.1:
  1.4e-4, 8.2e-5, 5.0e-5 at n = 16, 21, 26 over the off-face particles, against 2.3e-4, 8.4e-5, 3.7e-5
  with two quadratic layers, and 5.9e-6 at n = 41), so the layer rule stays.

The moment matrix is assembled in the scaled basis ``x/h``: on a lattice with ``h = 1.1 d0`` its condition
number is about 5 for the quadratic fit (corners included) and 200 for the quartic one; a row whose matrix is numerically singular
(too few neighbours) is an input error (``CaseError("particles", ...)``).
"""

from __future__ import annotations

import numpy as np
from numba import prange
from scipy.spatial import cKDTree

from ..config import njit
from .kernels import SUPPORT, quintic_w

QUADRATIC_LAYERS = 3.0  # taylor4: quadratic rows closer than this many spacings to an unmirrored boundary
COND_MAX = 2e3  # taylor4: a quartic row with a worse conditioned moment matrix fits quadratics


def exponents(degree: int) -> np.ndarray:
    """(m, 3) exponents of the monomials of degree 1..``degree``, by degree: x, y, z, x^2, xy, xz, y^2, ..."""
    out = []
    for d in range(1, degree + 1):
        for a in range(d, -1, -1):
            for b in range(d - a, -1, -1):
                out.append((a, b, d - a - b))
    return np.array(out, dtype=np.int64)


EXPONENTS = exponents(4)  # the first 9 rows are the quadratic basis
N2, N4 = 9, len(EXPONENTS)
_LAP = np.array([m for m, e in enumerate(EXPONENTS[:N2]) if sorted(e) == [0, 0, 2]], dtype=np.int64)


@njit(inline="always")
def _cholesky(M, m, L):
    """L L^T = M[:m, :m] in place of L; False when a pivot is not positive (numerically singular)."""
    scale = 0.0
    for u in range(m):
        scale = max(scale, M[u, u])
    for u in range(m):
        s = M[u, u]
        for v in range(u):
            s -= L[u, v] * L[u, v]
        if s <= 1e-13 * scale:
            return False
        L[u, u] = np.sqrt(s)
        for w in range(u + 1, m):
            t = M[w, u]
            for v in range(u):
                t -= L[w, v] * L[u, v]
            L[w, u] = t / L[u, u]
    return True


@njit(inline="always")
def _solve(L, m, b, x):
    """x <- (L L^T)^{-1} b over the first m entries."""
    for u in range(m):
        t = b[u]
        for v in range(u):
            t -= L[u, v] * x[v]
        x[u] = t / L[u, u]
    for u in range(m - 1, -1, -1):
        t = x[u]
        for v in range(u + 1, m):
            t -= L[v, u] * x[v]
        x[u] = t / L[u, u]


@njit
def _condition(M, L, m, iterations):
    """Estimated 2-norm condition number of the SPD M[:m, :m]: power iteration for the largest eigenvalue,
    inverse iteration (through its Cholesky factor L) for the smallest."""
    v = np.empty(m)
    y = np.empty(m)
    for u in range(m):
        v[u] = 1.0 + 0.1 * u
    lam_max = 0.0
    for _ in range(iterations):
        nrm = np.sqrt(np.sum(v[:m] ** 2))
        for u in range(m):
            v[u] /= nrm
        for u in range(m):
            s = 0.0
            for w in range(m):
                s += M[u, w] * v[w]
            y[u] = s
        lam_max = np.sqrt(np.sum(y[:m] ** 2))
        v[:m] = y[:m]
    for u in range(m):
        v[u] = 1.0 - 0.07 * u * (u % 3)
    mu = 0.0
    for _ in range(iterations):
        nrm = np.sqrt(np.sum(v[:m] ** 2))
        for u in range(m):
            v[u] /= nrm
        _solve(L, m, v, y)
        mu = np.sqrt(np.sum(y[:m] ** 2))  # -> 1 / lam_min
        v[:m] = y[:m]
    return lam_max * mu


@njit(parallel=True)
def _moment_weights(indptr, indices, x, V, h, degree, plane_n, plane_c, cons_n, n_cons, exps, lap, cond_max, affine):
    """Per-pair weights (nnz, 4): the Laplacian l_ij and the gradient g_ij (3), and the degree used per row.

    ``degree[i]``: 0 (no row), 2 or 4; ``plane_n, plane_c``: the mirror planes ``n . x = c`` (outward n);
    ``cons_n[i, :n_cons[i]]``: normals of the constraints ``n . grad T = g`` of row i.
    Returns (weights, used degree, condition estimate per row; -1 where the fit is singular, A_plane, A_cons):
    with ``affine`` the coefficients (n_rows, P, 4) of the planes' normal gradients g_f and (n_rows, 3, 4) of
    the constraints' g_r in the four outputs (see the module docstring); without, (n_rows, 0, 4) arrays.
    """
    n_rows = len(indptr) - 1
    out = np.zeros((len(indices), 4))
    used = np.zeros(n_rows, dtype=np.int64)
    cond = np.zeros(n_rows)
    n_pl = len(plane_c)
    A_plane = np.zeros((n_rows, n_pl if affine else 0, 4))
    A_cons = np.zeros((n_rows, 3 if affine else 0, 4))
    radius = SUPPORT * h * (1 - 1e-12)
    tiny = 1e-9 * h
    m_all = exps.shape[0]
    for i in prange(n_rows):
        deg = degree[i]
        if deg == 0:
            continue
        start, stop = indptr[i], indptr[i + 1]
        close = 0
        for f in range(len(plane_c)):
            dist = plane_c[f] - (plane_n[f, 0] * x[i, 0] + plane_n[f, 1] * x[i, 1] + plane_n[f, 2] * x[i, 2])
            if dist < 0.5 * radius:
                close += 1
        cap = (stop - start + 1) << close
        rel = np.empty((cap, 3))
        vol = np.empty(cap)
        own = np.empty(cap, dtype=np.int64)
        off = np.zeros((cap, n_pl if affine else 0))  # T_k - T_owner = sum_f off[k, f] g_f (linear fields)
        rel[0, 0] = rel[0, 1] = rel[0, 2] = 0.0  # i itself: no term of its own, a source of images
        vol[0] = V[i]
        own[0] = -1
        cnt = 1
        for p in range(start, stop):
            j = indices[p]
            rel[cnt, 0], rel[cnt, 1], rel[cnt, 2] = x[j, 0] - x[i, 0], x[j, 1] - x[i, 1], x[j, 2] - x[i, 2]
            vol[cnt] = V[j]
            own[cnt] = p
            cnt += 1
        for f in range(len(plane_c)):
            nx_, ny_, nz_ = plane_n[f, 0], plane_n[f, 1], plane_n[f, 2]
            dist = plane_c[f] - (nx_ * x[i, 0] + ny_ * x[i, 1] + nz_ * x[i, 2])
            if dist >= 0.5 * radius:
                continue
            base = cnt
            for k in range(base):
                s = dist - (nx_ * rel[k, 0] + ny_ * rel[k, 1] + nz_ * rel[k, 2])  # distance of point k to the plane
                if s <= tiny:
                    continue
                ax, ay, az = rel[k, 0] + 2 * s * nx_, rel[k, 1] + 2 * s * ny_, rel[k, 2] + 2 * s * nz_
                if ax * ax + ay * ay + az * az >= radius * radius:
                    continue
                rel[cnt, 0], rel[cnt, 1], rel[cnt, 2] = ax, ay, az
                vol[cnt] = vol[k]
                own[cnt] = own[k]
                if affine:
                    for q in range(n_pl):
                        off[cnt, q] = off[k, q]
                    off[cnt, f] += 2 * s
                cnt += 1
        wt = np.empty(cnt)
        P = np.empty((cnt, m_all))
        pw = np.empty((3, 5))
        for k in range(cnt):
            wt[k] = vol[k] * quintic_w(np.sqrt(rel[k, 0] ** 2 + rel[k, 1] ** 2 + rel[k, 2] ** 2), h)
            for a in range(3):
                pw[a, 0] = 1.0
                for e in range(1, 5):
                    pw[a, e] = pw[a, e - 1] * rel[k, a] / h
            for u in range(m_all):
                P[k, u] = pw[0, exps[u, 0]] * pw[1, exps[u, 1]] * pw[2, exps[u, 2]]
        M = np.zeros((m_all, m_all))
        L = np.zeros((m_all, m_all))
        while True:
            m = 9 if deg == 2 else m_all
            M[:, :] = 0.0
            L[:, :] = 0.0
            for k in range(cnt):
                for u in range(m):
                    pu = wt[k] * P[k, u]
                    for v in range(u + 1):
                        M[u, v] += pu * P[k, v]
            for u in range(m):
                for v in range(u):
                    M[v, u] = M[u, v]
            good = _cholesky(M, m, L)
            c_est = _condition(M, L, m, 30) if good else np.inf
            if deg == 4 and not c_est <= cond_max:
                deg = 2
                continue
            break
        if not good:
            cond[i] = -1.0
            continue
        used[i] = deg
        cond[i] = c_est
        # U[:, 0] = M^-1 e_lap, U[:, 1 + a] = M^-1 e_a (the gradient rows)
        U = np.zeros((m, 4))
        e = np.zeros(m)
        for col in range(4):
            e[:] = 0.0
            if col == 0:
                for t in range(len(lap)):
                    e[lap[t]] = 2.0 / (h * h)
            else:
                e[col - 1] = 1.0 / h
            _solve(L, m, e, U[:, col])
        nc = n_cons[i]
        if nc > 0:  # constraints C c = 0, C = the normals on the gradient unknowns: U <- U - Y S^-1 C U
            Y = np.zeros((m, nc))
            for r in range(nc):
                e[:] = 0.0
                e[0], e[1], e[2] = cons_n[i, r, 0], cons_n[i, r, 1], cons_n[i, r, 2]
                _solve(L, m, e, Y[:, r])
            S = np.zeros((nc, nc))
            CU = np.zeros((nc, 4))
            for r in range(nc):
                for s_ in range(nc):
                    S[r, s_] = cons_n[i, r, 0] * Y[0, s_] + cons_n[i, r, 1] * Y[1, s_] + cons_n[i, r, 2] * Y[2, s_]
                for col in range(4):
                    CU[r, col] = cons_n[i, r, 0] * U[0, col] + cons_n[i, r, 1] * U[1, col] + cons_n[i, r, 2] * U[2, col]
            Z = np.linalg.solve(S, CU)
            U -= Y @ Z
            if affine:  # C c = h g on the scaled unknowns adds Y S^-1 h g: h Z[r, col] per unit g_r
                for r in range(nc):
                    for col in range(4):
                        A_cons[i, r, col] = h * Z[r, col]
        for k in range(1, cnt):
            p = own[k]
            if p < 0:
                continue
            for col in range(4):
                s = 0.0
                for u in range(m):
                    s += P[k, u] * U[u, col]
                out[p, col] += wt[k] * s
        if affine:  # the images (from index stop - start + 1 on) carry the offsets
            for k in range(stop - start + 1, cnt):
                for col in range(4):
                    s = 0.0
                    for u in range(m):
                        s += P[k, u] * U[u, col]
                    for f in range(n_pl):
                        A_plane[i, f, col] += wt[k] * s * off[k, f]
    return out, used, cond, A_plane, A_cons


def mirror_planes(particles, case, kinds):
    """The flat closed faces (zero-flux or flux, no Dirichlet patch) as planes ``n . x = c`` (outward n),
    and the faces whose non-Dirichlet particles take the constraint instead.

    A closed face is flat when all its particles share one outward normal and lie on one plane; a face
    that regions split between Dirichlet and other conditions ("mixed") is never mirrored: its images
    would stand for particles whose values are prescribed, not reflected.
    Returns (plane_n (P, 3), plane_c (P,), constrained: list of face names).
    """
    normals, offsets, curved = [], [], []
    for face in case.domain.faces:
        if kinds[face] == "mixed":
            curved.append(face)
            continue
        if kinds[face] != "closed":
            continue
        on = particles.faces[face]
        if not on.any():
            continue
        n = particles.outward_normal(face)[on]
        c = np.einsum("ij,ij->i", n, particles.x[on])
        if np.ptp(n, axis=0).max() < 1e-12 and np.ptp(c) < 1e-9 * particles.d0:
            normals.append(n[0])
            offsets.append(c.mean())
        else:
            curved.append(face)
    return np.array(normals, dtype=float).reshape(-1, 3), np.array(offsets, dtype=float), curved


def row_data(case, particles, degree: int, local=None, n_rows=None, closure=None):
    """What a fit of ``degree`` (2 or 4) needs per row besides geometry: the degree of each row (0 =
    Dirichlet; 2 for quartic rows near an unmirrored boundary), constraint normals, mirror planes.

    ``closure``: ``(kinds per face, Dirichlet particles)`` of :func:`cpsph.discretise.patches.closures`
    (computed from the particles' patches when not given)."""
    from .patches import closures

    fit = degree
    local = np.arange(particles.N) if local is None else local
    n_rows = len(local) if n_rows is None else n_rows
    rows = local[:n_rows]
    kinds, dirichlet = closure if closure is not None else closures(case, particles)
    plane_n, plane_c, curved = mirror_planes(particles, case, kinds)
    degree = np.where(dirichlet[rows], 0, fit).astype(np.int64)
    if fit == 4:
        hard = dirichlet.copy()
        for face in curved:
            hard |= particles.faces[face]
        if hard.any():
            dist, _ = cKDTree(particles.x[hard]).query(particles.x[rows])
            degree[(degree == 4) & (dist < (QUADRATIC_LAYERS - 1e-9) * particles.d0)] = 2
    cons_n = np.zeros((n_rows, 3, 3))
    n_cons = np.zeros(n_rows, dtype=np.int64)
    for face in curved:
        on = np.flatnonzero(particles.faces[face][rows] & (degree > 0) & ~dirichlet[rows])
        normal = particles.outward_normal(face)[rows[on]]
        # a particle on the border of two faces in one plane (a surface's groups) has one constraint, not two;
        # normals within 5 degrees of one already taken would leave the constraints' system near singular
        same = np.einsum("ijk,ik->ij", cons_n[on], normal) > np.cos(np.radians(5.0))
        fresh = ~same.any(axis=1) & (n_cons[on] < 3)
        on, normal = on[fresh], normal[fresh]
        cons_n[on, n_cons[on]] = normal
        n_cons[on] += 1
    return degree, plane_n, plane_c, cons_n, n_cons


def moment_weights(x, nb, V, h, degree, plane_n, plane_c, cons_n, n_cons, affine=False):
    """The per-pair Laplacian and gradient weights (nnz, 4), the degree used per row and its condition estimate.

    With ``affine``, also the coefficients of inhomogeneous Neumann data ``n . grad T = g``:
    ``A_plane`` (n_rows, P, 4) per mirror plane f (its g_f) and ``A_cons`` (n_rows, 3, 4) per constraint r
    of the row (its g_r; zero beyond ``n_cons[i]``), columns Laplacian, gradient x, y, z, so that
    ``(Lap T)_i = sum_j l_ij (T_j - T_i) + sum_f A_plane[i, f, 0] g_f + sum_r A_cons[i, r, 0] g_ir``
    (the gradient likewise with columns 1-3). Returns (w, used, cond) or (w, used, cond, A_plane, A_cons).
    Raises ValueError where a row's moment matrix is singular (too few neighbours for the fit).
    """
    fit = (degree, plane_n, plane_c, cons_n, n_cons, EXPONENTS, _LAP, COND_MAX, bool(affine))
    w, used, cond, A_plane, A_cons = _moment_weights(nb.indptr, nb.indices, x, V, h, *fit)
    bad = cond < 0
    if bad.any():
        raise ValueError(f"{np.count_nonzero(bad)} particles have too few neighbours for the Taylor fit")
    if affine:
        return w, used, cond, A_plane, A_cons
    return w, used, cond


def fold(w, row, kc, a):
    """e_ij = kc_i l_ij + a_i . g_ij (a None when k is constant)."""
    e = kc[row] * w[:, 0]
    if a is not None:
        e += np.einsum("pk,pk->p", a[row], w[:, 1:])
    return e
