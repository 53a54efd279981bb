"""``cpsph bench-fill``: the surface filler (:func:`cpsph.discretise.fill.fill`) on a sphere (a benchmark).

A geodesic sphere of radius 1 with about ``--triangles`` triangles (manifold3d) is filled at the spacing
d0 that gives about ``--particles`` particles (:func:`spacing`).
A small fill first compiles (or loads from numba's cache) the kernels; its time is printed apart. Then
``--repeat`` fills of the sphere: one line per stage with the median seconds, the total, the counts, the
errors of the volume and area sums against the exact sphere's and the triangulated one's, and the spacing
(least distance between particles, largest distance from a surface sample to a boundary particle, in d0).
"""

from __future__ import annotations

import argparse
import time

import numpy as np


def add_arguments(parser):
    from .args import ranged

    parser.add_argument("--triangles", type=ranged(8, 1e8, integer=True), default=100_000,
                        help="triangles of the sphere (about; 8 to 1e8)")  # fmt: skip
    parser.add_argument("--particles", type=ranged(1, 1e9), default=1e6,
                        help="particles to generate (about; 1 to 1e9)")  # fmt: skip
    parser.add_argument("--repeat", type=ranged(1, 100, integer=True), default=3,
                        help="timed fills (medians reported; 1 to 100)")  # fmt: skip


def sphere(triangles: int):
    """A manifold3d geodesic sphere of radius 1 with about ``triangles`` triangles (8 (q/4)^2 for quality q)."""
    import manifold3d

    from ..problem.surface import Surface

    q = 4 * max(1, round(np.sqrt(triangles / 8.0)))
    mesh = manifold3d.Manifold.sphere(1.0, q).to_mesh()
    F = np.asarray(mesh.tri_verts).astype(np.int64)
    V = np.asarray(mesh.vert_properties)[:, :3].astype(float)
    return Surface(V, F, np.zeros(len(F), dtype=np.int64), ("surface",), "sphere")


def spacing(particles: float) -> float:
    """d0 with 4/3 pi (1/d0 - 1/2)^3 + 4 pi / d0^2 = particles: the lattice points at least d0/2 inside the
    unit sphere and the boundary's 1/d0^2 per area."""
    roots = np.roots([4.0 / 3.0 * np.pi, 2 * np.pi, np.pi, -np.pi / 6 - particles])  # in s = 1/d0
    s = max(r.real for r in roots if abs(r.imag) < 1e-9 and r.real > 0)
    return float(1.0 / s)


def measure(triangles: int, particles: float, repeat: int) -> list[str]:
    from scipy.spatial import cKDTree

    from ..discretise import closest
    from ..discretise.fill import fill

    lines = []
    t = time.perf_counter()
    fill(sphere(512), 0.2)
    lines.append(f"compile (or cache load) and a 512-triangle fill: {time.perf_counter() - t:.2f} s")
    surface = sphere(triangles)
    d0 = spacing(particles)
    stages, totals = {}, []
    for _ in range(max(1, repeat)):
        timings = {}
        t = time.perf_counter()
        f = fill(surface, d0, timings=timings)
        totals.append(time.perf_counter() - t)
        for k, v in timings.items():
            stages.setdefault(k, []).append(v)
    for k, v in stages.items():
        lines.append(f"{k:<10} {np.median(v):8.3f} s")
    lines.append(f"{'total':<10} {np.median(totals):8.3f} s (median of {len(totals)})")
    nb = f.N - f.n_interior
    lines.append(
        f"triangles {len(surface.triangles)}, d0 {d0:.5g}: N {f.N} (interior {f.n_interior}, boundary {nb}), "
        f"patches {f.P}"
    )
    v, a = 4 / 3 * np.pi, 4 * np.pi
    lines.append(
        f"volume error {f.volume.sum() / v - 1:+.2e} (vs the triangulation {f.volume.sum() / surface.volume - 1:+.2e}); "
        f"area error {f.patch_area.sum() / a - 1:+.2e} (vs the triangulation {f.patch_area.sum() / surface.area - 1:+.2e})"
    )
    C = np.ascontiguousarray(surface.vertices[surface.triangles])
    samples = closest.surface_samples(C, surface.triangle_areas, surface.triangle_areas > 0, 0.25 * d0)[0]
    hole = cKDTree(f.x[f.n_interior :]).query(samples)[0].max()
    nearest = cKDTree(f.x).query(f.x, k=2)[0][:, 1]
    lines.append(f"least spacing {nearest.min() / d0:.3f} d0; largest hole {hole / d0:.3f} d0")
    return lines


def run(args) -> int:
    """``cpsph bench-fill``: print :func:`measure`'s lines as they come."""
    for line in measure(args.triangles, args.particles, args.repeat):
        print(line, flush=True)
    return 0


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(prog="cpsph bench-fill", description=__doc__.split("\n")[0])
    add_arguments(parser)
    return run(parser.parse_args(argv))


if __name__ == "__main__":
    raise SystemExit(main())
