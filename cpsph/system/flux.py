"""The flux faces: the prescribed inward flux of each flux patch, and how each scheme takes it.

Two-pass schemes (``cpsph``, ``fo-ssph``): after the gradient pass, the normal components of ``q`` on a
flux patch's particle are set to ``g = q_in / k`` (:func:`add_flux`, after the zero-flux projection of
:mod:`.boundary`), so the divergence pass sees the prescribed flux; a field linear in space with a
consistent flux is reproduced exactly.

One-pass schemes take the same ``g`` through a sparse map ``Z`` onto the rows (:func:`one_pass_matrix`):

- ``taylor2``, ``taylor4``: their homogeneous closures (mirror ghosts with ``T_ghost = T_owner``, the
  constraint ``n . grad T = 0``) are exact for every linear field with zero normal derivative. With a
  normal derivative ``g`` the fit is affine in it, and the coefficient is what the homogeneous operator
  misses on the linear field ``phi = n . x``: ``Z_ip = a_i . n_p - (L phi)_i`` where
  ``L phi = sum_j e_ij (phi_j - phi_i)`` and ``a_i . n_p`` the exact value of ``kc Lap phi + a . grad phi``.
  One pass over the pairs with ``T = x, y, z`` gives it for every row and face. Row i takes ``g`` of the
  patch of face f nearest to it (the foot of its normal on a lattice): exact for fields whose normal
  gradient is constant along the face, first order in the tangential variation of ``g`` in the rows by it.
- ``sph``: a surface source, ``Z_ip = A_p kc_i / V_i`` on the patch's own particle (the Brookshaw
  Laplacian has no consistent boundary closure to extend).
- the blend's compact Laplacian: the same construction on its weights (its mirrors sit at the face).
"""

from __future__ import annotations

import numpy as np
from scipy import sparse
from scipy.spatial import cKDTree

from ..config import njit
from ..problem import conditions
from ..problem.case import Case
from ..problem.expr import Expr
from ..problem.regions import check_flux_values


class FluxTerms:
    """The prescribed inward flux of the flux patches on this process's rows, and its normal gradient.

    .. math::

        q_{in} = q + h (T_\\infty - T) + \\varepsilon \\sigma (T_{amb}^4 - T^4), \\qquad
        g = \\partial T / \\partial n = q_{in} / k,

    per patch (each term where its region gives its coefficients; expressions of x, y, z, t evaluated at
    the patch's particle). It holds no state that changes during a run: :meth:`gradient` is the closure of
    the full operator, :meth:`linear_gradient` that of its linearisation about a field the caller names
    (the homogeneous operator of spectra, implicit steps and Newton).
    """

    def __init__(self, case: Case, pt, sel, lp, x_all, k):
        self.sel = sel  # indices into the patches
        self.rows = lp[sel]  # local row of each flux patch
        self.normal = np.ascontiguousarray(pt.normal[sel])
        self.area = pt.area[sel]
        self.face = pt.face[sel]
        # Where a region's edge split a patch, its pieces (one particle, one face, one normal) have each their
        # own q_in (A_p q_in,p in the flows), but a closure takes one normal gradient per particle and face:
        # the pieces' area-weighted combination sum_p (A_p / A) g_p, A the unsplit patch's area (a zero-flux
        # piece adding 0). ``share`` is A_p / A (1.0 exactly where unsplit: the products below are then the
        # unsplit ones bit for bit), ``parent`` the unsplit patch's number.
        self.share = pt.face_share()[sel]
        self.parent = pt.pieces[sel]
        self.split = pt.split
        self.closure_normal = self.normal * self.share[:, None]  # n_p A_p / A: the two-pass closure's add_flux
        xp = x_all[pt.particle[sel]]
        self.x = xp
        self.k = k  # at the patches' particles
        self.groups = []
        self.timed = False  # some coefficient depends on t (the linearisation changes with time)
        for r, name in enumerate(pt.names):
            members = np.flatnonzero(pt.region[sel] == r)
            if not len(members):
                continue
            b = case.boundary[name]
            xyz = (xp[members, 0], xp[members, 1], xp[members, 2])
            self.timed = self.timed or any("t" in e.variables for e in b.coefficients().values())
            ev = {}
            for key, e in b.coefficients().items():
                ev[key] = _coefficient_values(e, xyz, len(members))
                check_flux_values(key, ev[key](0.0), f"boundary.{name}.{key}", xp[members])
            self.groups.append((members, ev))
        self.radiates = any(part.radiates and part.present(ev) for _, ev in self.groups for part in conditions.PARTS)

    def _values(self, ev, t):
        return {key: value(t) for key, value in ev.items()}

    def flux(self, T_rows, t):
        """q_in per patch (W/m^2, inward positive) of the field values ``T_rows`` at the patches' particles: the
        sum of the flux parts each region gives (:mod:`cpsph.problem.conditions`)."""
        out = np.zeros(len(self.rows))
        for members, ev in self.groups:
            out[members] = conditions.inflow(self._values(ev, t), T_rows[members])
        return out

    def dflux(self, T_rows, t):
        """d q_in / dT per patch (-h - 4 eps sigma T^3): the sum of the parts' slopes."""
        out = np.zeros(len(self.rows))
        for members, ev in self.groups:
            out[members] = conditions.slope(self._values(ev, t), T_rows[members])
        return out

    def ambient(self, t=0.0):
        """The default linearisation point per patch: the parts' (T_amb where the patch radiates), else 0."""
        ref = np.zeros(len(self.rows))
        for members, ev in self.groups:
            c = self._values(ev, t)
            for part in conditions.PARTS:
                point = part.ambient(c) if part.present(c) else None
                if point is not None:
                    ref[members] = point
        return ref

    def slope(self, about=None, t=0.0):
        """``d q_in / dT`` per patch at the field ``about`` on the patches' rows (None: :meth:`ambient`)."""
        return self.dflux(self.ambient(t) if about is None else about, t)

    def gradient(self, T, t):
        """g = q_in / k per patch for the field ``T`` (local points): the closure of the full operator."""
        return self.flux(T[self.rows], t) / self.k

    def linear_gradient(self, T, t, about=None):
        """``(d q_in / dT)(about) T / k`` per patch: the closure of the operator linearised about ``about``
        (the field on the patches' rows; None: :meth:`ambient`), applied to the perturbation ``T``."""
        return self.slope(about, t) * T[self.rows] / self.k


def _coefficient_values(expr: Expr, xyz, n: int):
    """``t -> values`` of a flux coefficient on n patches: evaluated once unless it depends on t."""
    if "t" in expr.variables:
        return lambda t: expr.fn(*xyz, t)
    values = np.broadcast_to(np.asarray(expr.fn(*xyz, 0.0), dtype=float), (n,)).copy()
    return lambda t: values


@njit
def add_flux(pidx, normal, g, q3):
    """q_i += n_p g_p for every flux patch p of particle i (``q3`` as (3, n): serial, patches share rows). The
    callers pass :attr:`FluxTerms.closure_normal` (the pieces of a split patch weighted by area)."""
    for m in range(len(pidx)):
        i = pidx[m]
        for a in range(3):
            q3[a, i] += normal[m, a] * g[m]


TIES = 4  # patches of one face first compared at a row's nearest distance (seen: up to 3, on a sphere)
_LAST = np.iinfo(np.int64).max


def affine_matrix(flux, S, exact, n_rows, free, x, reach):
    """``Z`` (n_rows x flux patches): ``Z_ip = (exact_i - S_i) . n_p`` for p the flux patch of each face
    nearest to row i, over the free rows within ``reach`` of that face's patches; S_i the operator applied to
    the coordinates (``(n_rows, 3)``), ``exact`` its exact value on them (``a``, or zeros).

    The choice depends on the row and the patches alone, never on how a KD-tree was built over them:
    patches within ``reach (1 - 1e-12)`` (the neighbour search's radius, :func:`cpsph.discretise.operators.
    find_neighbours`), the nearest, and of those at exactly that distance the lowest patch number (``sel``).
    An MPI rank whose ``flux`` holds its halo's flux patches after its own
    (:func:`cpsph.system.boundary.halo_flux_patches`) thus picks what one process picks, and its map is
    the one process's rows."""
    defect = exact - S
    scale = max(float(np.abs(S).max()) if S.size else 0.0, float(np.abs(exact).max()) if exact.size else 0.0, 1e-300)
    bound = reach * (1 - 1e-12)
    free_rows = np.flatnonzero(free[:n_rows])
    xr = x[:n_rows]
    rows_out, cols_out, vals_out = [], [], []
    for f in np.unique(flux.face):
        cols = np.flatnonzero(flux.face == f)
        tree = cKDTree(flux.x[cols])
        dist, nearest = tree.query(xr[free_rows], distance_upper_bound=bound)
        near = np.isfinite(dist)
        rows, pick = free_rows[near], nearest[near]
        if len(cols) > 1 and len(rows):
            pick = _lowest_of_nearest(tree, xr[rows], bound, flux.sel[cols])
        cols_f = cols[pick]
        vals = np.einsum("ij,ij->i", defect[rows], flux.normal[cols_f])
        if flux.split:  # the nearest particle's pieces on the face, each by its share (area-weighted g)
            rows, cols_f, vals = _pieces(flux, cols, rows, cols_f, vals)
        keep = np.abs(vals) > 1e-10 * scale
        rows_out.append(rows[keep])
        cols_out.append(cols_f[keep])
        vals_out.append(vals[keep])
    r, c, v = (np.concatenate(a) if a else np.zeros(0) for a in (rows_out, cols_out, vals_out))
    return sparse.csr_matrix((v, (r.astype(np.int64), c.astype(np.int64))), shape=(n_rows, len(flux.rows)))


def _pieces(flux, cols, rows, picked, vals):
    """The entries of :func:`affine_matrix` on face columns ``cols`` with each row's picked patch replaced
    by every flux piece of its unsplit patch (the pieces sit at one particle: the nearest-patch rule picks
    one of them), each entry times the piece's share of the patch's area: the row takes the pieces'
    area-weighted g, as the two-pass closure does."""
    parent = flux.parent[cols]
    order = np.argsort(parent, kind="stable")
    start = np.searchsorted(parent[order], flux.parent[picked], side="left")
    stop = np.searchsorted(parent[order], flux.parent[picked], side="right")
    count = stop - start
    at = np.repeat(start - np.cumsum(count) + count, count) + np.arange(count.sum())
    out_cols = cols[order[at]]
    out_rows = np.repeat(rows, count)
    out_vals = np.repeat(vals, count) * flux.share[out_cols]
    return out_rows, out_cols, out_vals


def _lowest_of_nearest(tree, points, bound, number, k=TIES):
    """Per point, the tree's entry nearest to it (each point has one within ``bound``), of those at exactly
    the nearest distance the one of lowest ``number``: the same whatever else the tree holds. Points where
    all the ``k`` entries compared are at that distance are compared again with twice as many."""
    n = tree.n
    k = min(k, n)
    d, idx = tree.query(points, k=k, distance_upper_bound=bound)
    tied = d == d[:, :1]
    pick = idx[np.arange(len(points)), np.argmin(np.where(tied, number[np.minimum(idx, n - 1)], _LAST), axis=1)]
    again = np.flatnonzero(tied[:, -1])
    if len(again) and k < n:
        pick[again] = _lowest_of_nearest(tree, points[again], bound, number, 2 * k)
    return pick


def surface_matrix(flux, kc, V, n_rows):
    """``Z_ip = A_p kc_i / V_i`` on each flux patch's own particle (traditional SPH)."""
    rows = flux.rows
    vals = flux.area * kc[rows] / V[rows]
    return sparse.csr_matrix((vals, (rows, np.arange(len(rows)))), shape=(n_rows, len(rows)))
