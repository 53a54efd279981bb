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


def on_grid(x: np.ndarray, v: np.ndarray, decimals: int = 10):
    """``v`` (one value per node of ``x``) on the lattice through every node: ``(axes, grid)``, ``axes`` the
    sorted distinct coordinates per axis (rounded to ``decimals``), ``grid[i, j, k]`` the value at
    ``(axes[0][i], axes[1][j], axes[2][k])``, NaN where no node is. For any tensor-product node set (cpsph's
    box particles, the Q1 and Q2 dofs of an aligned mesh alike), in any order."""
    x = np.asarray(x, dtype=float)
    axes = [np.unique(np.round(x[:, a], decimals)) for a in range(3)]
    grid = np.full([len(a) for a in axes], np.nan)
    grid[tuple(np.searchsorted(axes[a], np.round(x[:, a], decimals)) for a in range(3))] = v
    return axes, grid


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
