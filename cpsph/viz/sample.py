"""Fields of a result on lattices, lines and sections (numpy and scipy only; no pictures).

Box cases sit on an unperturbed lattice, x fastest (:mod:`cpsph.discretise.particles`): :func:`lattice` recovers its
axes from ``result.x`` so a field reshapes to ``(nz, ny, nx)`` with no interpolation. Other layouts (the
cylinder's rings, jittered boxes) are sampled by linear interpolation of the scattered particles.
"""

from __future__ import annotations

import numpy as np

FIELDS = ("T", "T_exact", "error")  # the fields every view offers: numeric, exact/reference, T - T_exact
LABELS = {"T": "T", "T_exact": "T exact", "error": "T - T exact"}


def values(result, k: int, name: str = "T") -> np.ndarray:
    """Field ``name`` (one of :data:`FIELDS`) at output ``k``; raises ValueError without an exact field."""
    if name == "T":
        return np.asarray(result.fields[k], dtype=float)
    exact = result.exact[k] if k < len(result.exact) else None
    if exact is None:
        raise ValueError(f"{result.case.name} has no exact or reference field; choose from: T")
    if name == "T_exact":
        return np.asarray(exact, dtype=float)
    if name == "error":
        return np.asarray(result.fields[k], dtype=float) - np.asarray(exact, dtype=float)
    raise ValueError(f"unknown field {name!r}; known: {', '.join(FIELDS)}")


def available_fields(result) -> tuple:
    """:data:`FIELDS` when the result has exact fields, else only ``("T",)``."""
    return FIELDS if result.exact and result.exact[0] is not None else ("T",)


def output_index(result, t: float) -> int:
    """The index of the stored output nearest ``t``."""
    return int(np.argmin(np.abs(np.asarray(result.times) - t)))


def lattice(x: np.ndarray):
    """``(xs, ys, zs)`` when ``x`` is a full lattice with x fastest, else None."""
    axes = [np.unique(np.round(x[:, a], 12)) for a in range(3)]
    if np.prod([len(a) for a in axes]) != len(x):
        return None
    grid = np.stack(np.meshgrid(*axes, indexing="ij"), axis=-1).transpose(2, 1, 0, 3).reshape(-1, 3)
    return tuple(axes) if np.allclose(grid, x, atol=1e-9) else None


def on_line(x: np.ndarray, p0, p1, tol: float) -> tuple[np.ndarray, np.ndarray]:
    """Particles within ``tol`` of the segment p0-p1: their indices and arc lengths from p0, sorted."""
    p0, p1 = np.asarray(p0, float), np.asarray(p1, float)
    d = p1 - p0
    length = float(np.linalg.norm(d))
    s = (x - p0) @ d / length
    dist = np.linalg.norm(x - p0 - np.outer(s / length, d), axis=1)
    idx = np.flatnonzero((dist <= tol) & (s >= -tol) & (s <= length + tol))
    order = np.argsort(s[idx])
    return idx[order], s[idx][order]


def along_line(result, k: int, p0, p1, name: str = "T", samples: int = 0):
    """``(s, v)``: field ``name`` along the segment p0-p1 at output ``k``.

    The particles lying on the segment when there are at least three of them (``samples = 0``); otherwise,
    or with ``samples > 0``, ``samples`` points interpolated linearly from the particles.
    """
    x = result.x
    v = values(result, k, name)
    if samples == 0:
        idx, s = on_line(x, p0, p1, 1e-6 * result.d0)
        if len(idx) >= 3:
            return s, v[idx]
        samples = max(int(round(np.linalg.norm(np.subtract(p1, p0)) / result.d0)) + 1, 11)
    pts = np.linspace(p0, p1, samples)
    s = np.linalg.norm(pts - np.asarray(p0, float), axis=1)
    return s, interpolate(x, v, pts)


def interpolate(x: np.ndarray, v: np.ndarray, pts: np.ndarray) -> np.ndarray:
    """Field ``v`` on the particles ``x`` at points ``pts``: trilinear on a lattice, else scattered linear."""
    axes = lattice(x)
    if axes is not None:
        from scipy.interpolate import RegularGridInterpolator

        grid = v.reshape(len(axes[2]), len(axes[1]), len(axes[0])).transpose(2, 1, 0)
        return RegularGridInterpolator(axes, grid, bounds_error=False, fill_value=None)(pts)
    from scipy.interpolate import LinearNDInterpolator, NearestNDInterpolator

    out = LinearNDInterpolator(x, v)(pts)
    bad = ~np.isfinite(out)
    if bad.any():
        out[bad] = NearestNDInterpolator(x, v)(pts[bad])
    return out


def layer(x: np.ndarray, axis: int, at: float) -> np.ndarray:
    """Indices of the particles in the layer (a plane normal to ``axis``) nearest ``at``."""
    c = x[:, axis]
    nearest = c[np.argmin(np.abs(c - at))]
    return np.flatnonzero(np.abs(c - nearest) <= 1e-9 * max(1.0, abs(nearest)))


def ring_profile(result, k: int, z: float, name: str = "T"):
    """``(r, v)`` on the layer nearest ``z``: radii of the rings and the field averaged over each ring."""
    x = result.x
    idx = layer(x, 2, z)
    axis = np.asarray(result.case.domain.centre, float)
    r = np.round(np.hypot(x[idx, 0] - axis[0], x[idx, 1] - axis[1]), 9)
    v = values(result, k, name)[idx]
    radii, inverse = np.unique(r, return_inverse=True)
    return radii, np.bincount(inverse, weights=v) / np.bincount(inverse)


def disk_section(result, k: int, z: float, name: str = "T", nr: int = 60, ntheta: int = 181):
    """A polar grid ``(X, Y, V)`` (shape ``(nr, ntheta)``) on the x-y section nearest ``z`` of a cylinder.

    The section is the particle layer nearest ``z`` (the rings lie in layers), interpolated linearly in
    the plane; points outside the particles' hull take the nearest particle's value.
    """
    from scipy.interpolate import LinearNDInterpolator, NearestNDInterpolator

    d = result.case.domain
    x = result.x
    idx = layer(x, 2, z)
    xy = x[idx, :2]
    v = values(result, k, name)[idx]
    r = np.linspace(0.0, d.radius, nr)
    theta = np.linspace(0.0, 2.0 * np.pi, ntheta)
    R, TH = np.meshgrid(r, theta, indexing="ij")
    X, Y = d.centre[0] + R * np.cos(TH), d.centre[1] + R * np.sin(TH)
    pts = np.column_stack([X.ravel(), Y.ravel()])
    V = LinearNDInterpolator(xy, v)(pts)
    bad = ~np.isfinite(V)
    if bad.any():
        V[bad] = NearestNDInterpolator(xy, v)(pts[bad])
    return X, Y, V.reshape(X.shape), xy


def point_weights(x: np.ndarray, pts, neighbours: int = 16) -> tuple[np.ndarray, np.ndarray]:
    """``(idx, w)``, each ``(len(pts), m)``: a field ``v`` on the particles at ``pts`` is ``(w * v[idx]).sum(1)``.

    On a lattice the trilinear weights of the 8 nodes of the cell holding the point (points outside are
    clamped onto the box); elsewhere the moving least-squares fit of a linear function to the ``neighbours``
    nearest particles, weighted by :math:`w_j = (1 + (r_j/r_1)^2)^{-2}` (``r_1`` the nearest distance): the
    value at ``p`` is the constant term ``a`` of

    .. math:: \\min_{a, b} \\sum_j w_j \\, (v_j - a - b \\cdot (x_j - p))^2,

    exact for linear fields. A point on a particle (within ``1e-9`` of the spacing) takes that particle's
    value. The weights are computed once and apply to every output, so a probe's history over all outputs
    is one matrix product (``LinearNDInterpolator`` triangulates the whole set for each call instead).
    """
    pts = np.atleast_2d(np.asarray(pts, dtype=float))
    axes = lattice(x)
    if axes is not None:
        return _trilinear(axes, pts)
    from scipy.spatial import cKDTree

    m = min(neighbours, len(x))
    dist, idx = cKDTree(x).query(pts, k=m)
    dist, idx = dist.reshape(len(pts), m), idx.reshape(len(pts), m)
    w = np.zeros_like(dist)
    for i, p in enumerate(pts):
        scale = dist[i, -1] or 1.0
        if dist[i, 0] <= 1e-9 * scale:
            w[i, 0] = 1.0
            continue
        r1 = dist[i, 0]
        sw = np.sqrt((1.0 + (dist[i] / r1) ** 2) ** -2)
        A = np.column_stack([np.ones(m), (x[idx[i]] - p) / scale]) * sw[:, None]
        w[i] = np.linalg.pinv(A)[0] * sw
    return idx, w


def _trilinear(axes, pts):
    n = [len(a) for a in axes]
    corner, frac = [], []
    for a, ax in enumerate(axes):
        c = np.clip(pts[:, a], ax[0], ax[-1])
        i = np.clip(np.searchsorted(ax, c, side="right") - 1, 0, max(len(ax) - 2, 0))
        h = ax[np.minimum(i + 1, len(ax) - 1)] - ax[i]
        t = np.where(h > 0, (c - ax[i]) / np.where(h > 0, h, 1.0), 0.0)
        t[np.abs(t) < 1e-9] = 0.0
        t[np.abs(t - 1.0) < 1e-9] = 1.0
        corner.append(i)
        frac.append(t)
    idx, w = [], []
    for dz in (0, 1):
        for dy in (0, 1):
            for dx in (0, 1):
                ii = [np.minimum(corner[a] + d, n[a] - 1) for a, d in enumerate((dx, dy, dz))]
                idx.append(ii[0] + n[0] * (ii[1] + n[1] * ii[2]))
                wa = [frac[a] if d else 1.0 - frac[a] for a, d in enumerate((dx, dy, dz))]
                w.append(wa[0] * wa[1] * wa[2])
    return np.stack(idx, axis=1), np.stack(w, axis=1)
