"""What a result offers the explorers to draw: its fields, their colour limits, the region names and colours,
and the probe's point text. Arrays in, arrays out; matplotlib only for the region colours."""

from __future__ import annotations

import numpy as np

from .sample import available_fields, values


def explore_fields(result) -> tuple:
    """The fields the explorer offers for ``result``: :data:`cpsph.viz.sample.FIELDS` where known, and the
    boundary particles' ``flux`` (W/m^2, inward) and ``region`` where the run has boundary reports."""
    out = list(available_fields(result))
    if result.boundary_flux and len(result.boundary_flux) == len(result.times):
        out.append("flux")
    if result.boundary is not None and "region" in result.boundary:
        out.append("region")
    return tuple(out)


def field_values(result, k: int, name: str) -> np.ndarray:
    """Field ``name`` on the particles at output ``k``: NaN off the boundary for ``flux`` and ``region``."""
    if name == "flux":
        return np.asarray(result.boundary_flux[k], dtype=float)
    if name == "region":
        r = np.asarray(result.boundary["region"], dtype=float).copy()
        r[r < 0] = np.nan
        return r
    return values(result, k, name)


def region_names(result) -> list[str]:
    """The boundary regions' names, in their index order (``region`` values 0, 1, ...)."""
    b = result.boundary or {}
    names = [str(n) for n in b.get("names", [])]
    r = np.asarray(b.get("region", []), dtype=float)
    count = int(np.nanmax(r)) + 1 if r.size and np.nanmax(r) >= 0 else 0
    return names + [f"region {i}" for i in range(len(names), count)]


def region_colours(count: int) -> list:
    """One distinct colour per region (tab10, tab20 past ten)."""
    import matplotlib
    from matplotlib.colors import to_hex

    cmap = matplotlib.colormaps["tab10" if count <= 10 else "tab20"]
    return [to_hex(cmap(i % cmap.N)) for i in range(max(count, 1))]


def field_limits(result, ks, name: str) -> tuple[float, float]:
    """The range of ``name`` over outputs ``ks``, ignoring NaN (symmetric about 0 for the error; for
    ``region`` the categories' span, -0.5 to count - 0.5, one colour each)."""
    if name == "region":
        return (-0.5, max(len(region_names(result)), 1) - 0.5)
    vs = [field_values(result, k, name) for k in ks]
    finite = [v[np.isfinite(v)] for v in vs]
    lo = min((float(v.min()) for v in finite if len(v)), default=0.0)
    hi = max((float(v.max()) for v in finite if len(v)), default=1.0)
    if name == "error":
        m = max(abs(lo), abs(hi)) or 1.0
        return (-m, m)
    return (lo, hi) if hi > lo else (lo - 0.5, hi + 0.5)


def parse_point(text: str):
    try:
        p = [float(v) for v in str(text).replace("(", "").replace(")", "").split(",")]
    except ValueError:
        return None
    return np.array(p) if len(p) == 3 else None


def fmt_point(p) -> str:
    return ", ".join(f"{float(c):.4g}" for c in p)
