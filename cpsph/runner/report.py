"""What a run reports about its boundary and materials: per region the heat flow, the area and the surface
temperatures; per material the stored heat; for the domain the energy balance. The method is in docs/boundaries.md ("Heat flows").

- A flux-type region's flow is its prescribed inward flux integrated over its patches,
  ``Q_r = sum_p A_p q_in(T_p)``: what the equations impose there. A zero-flux region's is 0.
- A Dirichlet region's flow is a reaction, as in finite elements: the heat the boundary must supply to
  hold the values, estimated locally as ``k grad T . n`` integrated over its patches (the gradient of a
  kernel-weighted quadratic fit at its particles, exact for quadratics). A conservative scheme
  (``system.reactions``, :mod:`cpsph.system.conservative`) gives it exactly: the pair fluxes into the held
  particles, and then ``D`` is round-off.
- Per material: its volume, heat capacity and stored heat; an interface particle's cell is split between
  the materials that fill it.
- The equations fix the total: with ``w_i = V_i rho_i c_i`` (the trapezoidal volumes of
  :func:`cpsph.discretise.patches.quadrature_volumes`), ``E = sum_i w_i T_i`` and the sources
  ``S = sum_i w_i f_i / (rho_i c_i)`` (over every particle: a held boundary removes the heat released in
  its particles' volumes, as a finite-element reaction does),

  .. math:: \\dot E = \\sum_{i\\,\\mathrm{free}} w_i F_i + \\sum_{j\\,\\mathrm{Dirichlet}} w_j \\dot T_j ,
            \\qquad D = \\dot E - S - \\sum_r Q_r .

  ``D`` is the scheme's non-conservation (its operators are not symmetric near faces; zero in the patch
  tests, of the scheme's order otherwise): reported as ``defect`` (relative), and given to the regions
  whose flow is an unknown of the problem, in proportion to their area: the Dirichlet regions, or where
  there are none the convective and radiating ones. Prescribed-flux and zero-flux regions keep their
  data exactly.

So ``dE/dt = sum_r Q_r + S`` holds to round-off at every instant, the steady state included, unless the
case has only prescribed-flux and zero-flux regions; then ``imbalance`` shows ``D``.
Cost: one right-hand side and a small fit per Dirichlet particle per output.
"""

from __future__ import annotations

import numpy as np
from numba import prange
from scipy.spatial import cKDTree

from ..config import njit
from ..discretise.interfaces import material_ids, shares
from ..discretise.kernels import SUPPORT, quintic_w
from ..discretise.patches import patches_of, quadrature_volumes
from ..problem import conditions
from ..problem.materials import all_materials
from ..system.boundary import add_source, coefficient
from ..system.flux import FluxTerms


class BoundaryReport:
    """Per-output reports of a run's system: ``report(T, t)`` -> dict (JSON-ready)."""

    def __init__(self, case, particles, system, ctx):
        self.case, self.system, self.ctx = case, system, ctx
        self.pt = patches_of(case, particles)
        pt = self.pt
        local = ctx.local
        n = system.n_rows
        self.n = n
        self.w = (quadrature_volumes(case, particles)[local[:n]] * system.rho_c).astype(float)
        self.free = system.free[:n].copy()
        self.lp = system.patches[1]
        self.rows_of_patch = (self.lp >= 0) & (self.lp < n)
        self.x = particles.x
        self._out = np.zeros(system.N)
        self.x_local = particles.x[local]
        self.reach = SUPPORT * case.h_factor * particles.d0
        self.k_patch = np.zeros(len(self.lp))
        on = self.lp >= 0
        self.k_patch[on] = coefficient(case, "k", self.x_local[self.lp[on]])
        sel = np.flatnonzero(self.rows_of_patch & pt.is_type(*conditions.flux_types()))
        self.flux = FluxTerms(case, pt, sel, self.lp, particles.x, self.k_patch[sel]) if len(sel) else None
        self._materials_setup(case, particles, local[:n])

    def _materials_setup(self, case, particles, rows):
        """Each row's volume and heat capacity per material (an interface particle's split by the octants
        of its cell, :func:`cpsph.discretise.interfaces.shares`)."""
        V = quadrature_volumes(case, particles)[rows]
        self.material_names = [m.name for m in all_materials(case)]
        self.ids_local = material_ids(case, particles)[self.ctx.local] if case.layered else None
        if case.layered:
            fraction, capacity = shares(case, particles)
            self.material_volume = V[:, None] * fraction[rows]
            self.material_w = V[:, None] * capacity[rows]
        else:
            self.material_volume = V[:, None]
            self.material_w = self.w[:, None]

    def materials(self, T) -> list:
        """Per material: name, volume, heat capacity (J/K), stored heat ``sum_i V_i (rho c)_i,m T_i`` and the
        mean, min and max temperature of the particles it fills (the interface ones included)."""
        ctx = self.ctx
        Tn = T[: self.n]
        out = []
        for m, name in enumerate(self.material_names):
            w = self.material_w[:, m]
            mine = self.material_volume[:, m] > 0
            capacity = ctx.total(w)
            stored = ctx.dot(w, Tn)
            lo = float(Tn[mine].min()) if mine.any() else np.inf
            hi = float(Tn[mine].max()) if mine.any() else -np.inf
            out.append(
                {
                    "material": name,
                    "volume": ctx.total(self.material_volume[:, m]),
                    "heat_capacity": capacity,
                    "stored": stored,
                    "T_mean": stored / capacity if capacity > 0 else None,
                    "T_min": -ctx.max(-lo),
                    "T_max": ctx.max(hi),
                }
            )
        return out

    # ---- pieces -----------------------------------------------------------------------------------

    def _wdot(self, values) -> float:
        """sum over the free rows of w_i values_i, over every rank."""
        return self.ctx.dot(self.w[self.free], values[: self.n][self.free])

    def _dirichlet_rate(self, t: float) -> np.ndarray:
        """dT/dt on the Dirichlet rows (central difference of their prescribed values), 0 elsewhere."""
        rate = np.zeros(self.n)
        delta = 1e-6 * max(abs(t), 1.0)
        for idx, values, value_at, _ in self.system.dirichlet:
            if values is not None or not len(idx):
                continue
            ahead, behind = (
                np.array(value_at(t + delta), dtype=float),
                np.array(value_at(max(t - delta, 0.0)), dtype=float),
            )
            rate[idx] = (ahead - behind) / (t + delta - max(t - delta, 0.0))
        return rate

    def flows(self, T, t, stored_rate: float, sources: float):
        """(Q_r per region (W, inward positive), the defect spread over the absorbing regions)."""
        pt, ctx, flux = self.pt, self.ctx, self.flux
        Q = np.zeros(len(pt.names))
        self.patch_flux = np.zeros(pt.P)  # W/m^2 per patch (the export's)
        if any(
            kind in conditions.flux_types() for kind in pt.types
        ):  # on every rank (a collective), flux patches or not
            flow, region = np.zeros(0), np.zeros(0, dtype=pt.region.dtype)
            if flux is not None:  # every flux patch of the rows, those on Dirichlet particles (edges) included
                q = flux.flux(T[flux.rows], t)
                self.patch_flux[flux.sel] = q
                flow, region = q * flux.area, pt.region[flux.sel]
            for r in range(len(pt.names)):
                Q[r] = ctx.total(flow[region == r])
        dirichlet = [r for r, kind in enumerate(pt.types) if kind == "dirichlet"]
        if dirichlet:
            mine = pt.is_type("dirichlet") & self.rows_of_patch
            reactions = getattr(self.system, "reactions", None)
            if reactions is not None:  # a conservative scheme: the reactions of its equations (no defect)
                estimate = reactions(T, t, self._dirichlet_rate(t), self.patch_flux * pt.area)[mine]
            else:
                grad = _fit_gradients(self.x_local, T, self.lp[mine], self.reach, self.ids_local)
                estimate = self.k_patch[mine] * pt.area[mine] * np.einsum("ij,ij->i", grad, pt.normal[mine])
            self.patch_flux[mine] = estimate / pt.area[mine]
            for r in dirichlet:
                Q[r] = ctx.total(estimate[pt.region[mine] == r])
        absorbers = dirichlet or [r for r, kind in enumerate(pt.types) if kind in ("convection", "radiation")]
        defect = stored_rate - sources - float(Q.sum())
        if absorbers:
            areas = np.array([ctx.total(pt.area[(pt.region == r) & self.rows_of_patch]) for r in absorbers])
            for r, area in zip(absorbers, areas):
                Q[r] += defect * area / areas.sum()
        else:
            defect = 0.0  # nothing to absorb it: it stays in the imbalance
        return Q, defect

    def regions(self, T, Q) -> list:
        """Per region: name, type, area, flow, and min / max / mean temperature of its patches (with where)."""
        pt, ctx = self.pt, self.ctx
        out = []
        for r, name in enumerate(pt.names):
            mine = (pt.region == r) & self.rows_of_patch
            idx = self.lp[mine]
            area = pt.area[mine]
            Tp = T[idx]
            total_area = ctx.total(area)
            mean = ctx.dot(area, Tp) / total_area if total_area > 0 else None
            lo = float(Tp.min()) if len(Tp) else np.inf
            hi = float(Tp.max()) if len(Tp) else -np.inf
            lo_all, hi_all = -ctx.max(-lo), ctx.max(hi)
            entry = {
                "region": name,
                "type": pt.types[r],
                "area": total_area,
                "flow": float(Q[r]),
                "T_min": lo_all,
                "T_max": hi_all,
                "T_mean": mean,
            }
            ids = pt.particle[mine]
            for key, value, target in (("at_min", lo, lo_all), ("at_max", hi, hi_all)):
                first, point = None, None
                if len(Tp) and value == target:  # ties go to the least global particle index, on any rank count
                    first = int(ids[Tp == target].min())
                    point = [float(c) for c in self.x[first]]
                entry[key] = ctx.least(first, point)
            out.append(entry)
        return out

    def rates(self, T, t):
        """(E, dE/dt, S): the stored heat, its rate from the equations, the sources."""
        s, ctx = self.system, self.ctx
        out = self._out
        s.rhs(T, t, out)
        rate_dir = self._dirichlet_rate(t)
        rate = self._wdot(out) + ctx.dot(self.w[~self.free], rate_dir[~self.free])
        sources = 0.0
        if s.source_fn is not None:
            src = np.zeros(self.n)
            add_source(s.source_fn, src, t)
            sources = ctx.dot(self.w, src)  # every particle's, the Dirichlet ones' included
        else:
            sources = ctx.total(np.zeros(0))
        return ctx.dot(self.w, T[: self.n]), rate, sources

    def particle_flux(self) -> np.ndarray:
        """Inward flux (W/m^2) per local point of the last report: its patches' area-weighted mean (the
        Dirichlet patches' local estimates); NaN off the boundary."""
        on = self.rows_of_patch
        lp = self.lp[on]
        A = self.pt.area[on]
        total = np.bincount(lp, A, minlength=self.system.N)
        flow = np.bincount(lp, A * self.patch_flux[on], minlength=self.system.N)
        with np.errstate(invalid="ignore", divide="ignore"):
            return np.where(total > 0, flow / total, np.nan)

    def __call__(self, T, t) -> dict:
        stored, rate, sources = self.rates(T, t)
        Q, defect = self.flows(T, t, rate, sources)
        total = float(Q.sum())
        scale = max(abs(rate), abs(sources), float(np.abs(Q).max()) if len(Q) else 0.0, 1e-300)
        out = {
            "t": t,
            "regions": self.regions(T, Q),
            "materials": self.materials(T),
            "balance": {
                "stored": stored,
                "stored_rate": rate,
                "boundary_flow": total,
                "sources": sources,
                "imbalance": (rate - total - sources) / scale,
                "defect": defect / scale,
            },
        }
        if getattr(self.system, "monotonicity", None) is not None:  # the conservative scheme's negative couplings
            out["monotonicity"] = self.system.monotonicity
        return out


MAX_CONDITION = 1e12  # above it, a fit's normal matrix is singular to working precision


def _fit_gradients(x, T, idx, reach, ids=None):
    """grad T at the points ``idx`` of ``x`` from a kernel-weighted least-squares quadratic (linear where
    fewer than 12 neighbours lie within ``reach``) through T at the point: exact for quadratics. With
    material ``ids`` only the neighbours of the point's own material count (the gradient jumps across an
    interface). Where the neighbours do not span 3-D (a plate one or two spacings thick: all of them on a
    plane), the normal matrix is singular and the fit is the least-squares one of least norm: no gradient
    across what the particles do not resolve, instead of an error after the run."""
    if not len(idx):
        return np.zeros((0, 3))
    ids = np.zeros(len(x), dtype=np.int64) if ids is None else np.asarray(ids, dtype=np.int64)
    lists = cKDTree(x).query_ball_point(x[idx], reach)
    counts = np.array([len(nb) for nb in lists], dtype=np.int64)
    indptr = np.concatenate([[0], np.cumsum(counts)])
    indices = np.concatenate([np.asarray(nb, dtype=np.int64) for nb in lists])
    return _fit(np.asarray(idx, dtype=np.int64), indptr, indices, x, np.asarray(T, dtype=float), reach, ids)


@njit(parallel=True)
def _fit(idx, indptr, indices, x, T, reach, ids):
    out = np.zeros((len(idx), 3))
    h = 0.5 * reach
    for m in prange(len(idx)):
        i = idx[m]
        count = 0
        for p in range(indptr[m], indptr[m + 1]):
            if indices[p] != i and ids[indices[p]] == ids[i]:
                count += 1
        k = 9 if count >= 12 else 3
        M = np.zeros((k, k))
        b = np.zeros(k)
        P = np.zeros(9)
        for p in range(indptr[m], indptr[m + 1]):
            j = indices[p]
            if j == i or ids[j] != ids[i]:
                continue
            u0, u1, u2 = (x[j, 0] - x[i, 0]) / reach, (x[j, 1] - x[i, 1]) / reach, (x[j, 2] - x[i, 2]) / reach
            r = np.sqrt(u0 * u0 + u1 * u1 + u2 * u2) * reach
            wt = quintic_w(r, h)
            P[0], P[1], P[2] = u0, u1, u2
            P[3], P[4], P[5], P[6], P[7], P[8] = u0 * u0, u1 * u1, u2 * u2, u0 * u1, u0 * u2, u1 * u2
            d = T[j] - T[i]
            for a in range(k):
                b[a] += wt * P[a] * d
                for c in range(k):
                    M[a, c] += wt * P[a] * P[c]
        if np.linalg.cond(M) < MAX_CONDITION:
            c = np.linalg.solve(M, b)
        else:  # neighbours on a plane or a line (a part about one spacing thin): the least-squares fit of least norm
            c = np.linalg.lstsq(M, b, rcond=1.0 / MAX_CONDITION)[0]
        out[m, 0], out[m, 1], out[m, 2] = c[0] / reach, c[1] / reach, c[2] / reach
    return out


def boundary_static(case, particles) -> dict:
    """What the export shows of the boundary and the materials, per particle: region (index into ``names``,
    -1 inside), the area-weighted outward normal (unit; 0 inside), the area it stands for (0 inside) and
    its material (index into ``materials``)."""
    pt = patches_of(case, particles)
    N = particles.N
    area = np.bincount(pt.particle, pt.area, minlength=N)
    normal = np.zeros((N, 3))
    for a in range(3):
        normal[:, a] = np.bincount(pt.particle, pt.area * pt.normal[:, a], minlength=N)
    norm = np.linalg.norm(normal, axis=1)
    normal[norm > 0] /= norm[norm > 0, None]
    return {
        "names": list(pt.names),
        "types": list(pt.types),
        "region": pt.particle_region(N),
        "normal": normal,
        "area": area,
        "materials": [m.name for m in all_materials(case)],
        "material": material_ids(case, particles) if case.layered else np.zeros(N, dtype=np.int64),
    }
