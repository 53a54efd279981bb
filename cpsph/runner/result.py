"""What a run produced (:class:`Result`), its error norms, and its one on-disk encoding.

The encoding (:func:`encode`, :func:`decode`) is shared by the run cache and the checkpoints: the
positions, the output times, the fields and exact fields at them, and the summary as JSON, as plain
numpy arrays (read back with ``allow_pickle=False``: nothing in a file is ever executed).
"""

from __future__ import annotations

import json
import math
from dataclasses import dataclass, field

import numpy as np

from ..problem.case import Case


@dataclass
class Result:
    """Positions, the fields at the output times, their errors and the timings of one run."""

    case: Case
    x: np.ndarray
    d0: float
    n: int
    neighbours_mean: float
    dt: float
    times: list = field(default_factory=list)
    fields: list = field(default_factory=list)
    exact: list = field(default_factory=list)  # arrays, or None where no exact/reference solution exists
    errors: list = field(default_factory=list)  # dicts t, e2, max_abs_error, centre_error
    steps: int = 0
    setup_s: float = 0.0
    wall_s: float = 0.0
    status: str = "ok"  # "ok" | "unstable" | "interrupted"
    unstable_at: float | None = None
    spectral_radius: float | None = None  # of the semi-discrete operator, where estimated (dt = "auto")
    first_step_s: float = 0.0  # the first step alone: it includes loading or compiling the numba kernels
    step_s: float | None = None  # the median of the steps after the first (the slowest rank's), outputs excluded
    ranks: int = 1
    reference_s: float = 0.0  # building and evaluating the exact or reference solution (not in setup_s, wall_s)
    signal: int = 0  # the signal (SIGINT 2, SIGTERM 15) that interrupted the run (status "interrupted")
    path: str = ""  # the storage path the run took ("stencil" | "general")
    from_cache: bool = False  # read back from the run cache (cpsph.runner.cache) instead of computed
    reports: list = field(default_factory=list)  # per output: regions and balance (cpsph.runner.report)
    boundary: dict | None = None  # per particle: region, normal, area (report.boundary_static), names, types
    boundary_flux: list = field(default_factory=list)  # per output: inward flux per particle (W/m^2; NaN inside)
    steady: dict | None = None  # a steady solve: solver, iterations, residual, timings (cpsph.solve.steady)

    def field_at(self, t: float) -> np.ndarray:
        return self.fields[int(np.argmin(np.abs(np.array(self.times) - t)))]

    def summary(self) -> dict:
        """The ``--json`` summary."""
        c = self.case
        return {
            "case": c.name,
            "method": c.method,
            "upwind": c.upwind,
            "n": self.n,
            "particles": len(self.x),
            "spacing": self.d0,
            "neighbours_mean": round(self.neighbours_mean, 3),
            "dt": self.dt,
            "steps": self.steps,
            "setup_s": round(self.setup_s, 4),
            "wall_s": round(self.wall_s, 4),
            "status": self.status,
            "unstable_at": self.unstable_at,
            "spectral_radius": self.spectral_radius,
            "first_step_s": round(self.first_step_s, 4),
            "step_s": None if self.step_s is None else round(self.step_s, 6),
            "reference_s": round(self.reference_s, 4),
            "ranks": self.ranks,
            "path": self.path,
            "outputs": self.errors,
            "boundary": self.reports,
            "steady": self.steady,
        }


def error_norms(t, T, T_ref, centre, ctx) -> dict:
    """E2 (docs/method.md section 6), the maximum and the centre error at time ``t``, reduced over ``ctx``'s ranks.

    .. math:: E_2 = \\sqrt{\\sum_i (T_i - T_i^{exact})^2 / \\sum_i (T_i^{exact})^2}
    """
    if T_ref is None:
        return {"t": t, "e2": None, "max_abs_error": None, "centre_error": None}
    diff = T - T_ref
    sums = [ctx.dot(diff, diff), ctx.dot(T_ref, T_ref)]  # rounded once: equal on any rank count
    peak = ctx.max(float(np.max(np.abs(diff))) if len(diff) else 0.0)
    at_centre = ctx.sum(float(abs(diff[centre])) if centre is not None else 0.0)
    diff_norm, ref_norm = math.sqrt(sums[0]), math.sqrt(sums[1])
    return {
        "t": t,
        "e2": diff_norm / ref_norm if ref_norm > 0 else diff_norm,
        "max_abs_error": peak,
        "centre_error": at_centre,
    }


def encode(result: Result, N: int | None = None) -> dict:
    """The arrays that store ``result`` (``N`` particles; default ``len(result.x)``)."""
    N = len(result.x) if N is None else N
    fields = np.asarray([np.asarray(f, dtype=float) for f in result.fields], dtype=float).reshape(-1, N)
    has_exact = np.array([e is not None for e in result.exact], dtype=bool)
    exact = np.asarray(
        [np.asarray(e, dtype=float) if e is not None else np.full(N, np.nan) for e in result.exact], dtype=float
    ).reshape(-1, N)
    b = result.boundary
    meta = {
        "boundary": {"names": b["names"], "types": b["types"], "materials": b.get("materials", [])}
        if b is not None
        else None,
        "summary": result.summary(),
        "times": [float(t) for t in result.times],
        "d0": result.d0,
        "n": result.n,
        "neighbours_mean": result.neighbours_mean,
    }
    extra = {}
    if b is not None:
        extra = {
            "boundary_region": np.asarray(b["region"], dtype=np.int64),
            "boundary_normal": np.asarray(b["normal"], dtype=float),
            "boundary_area": np.asarray(b["area"], dtype=float),
            "boundary_material": np.asarray(b.get("material", np.zeros(N)), dtype=np.int64),
            "boundary_flux": np.asarray(
                [np.asarray(f, dtype=float) for f in result.boundary_flux], dtype=float
            ).reshape(-1, N),
        }
    return {
        **extra,
        "x": np.asarray(result.x, dtype=float),
        "fields": fields,
        "exact": exact,
        "has_exact": has_exact,
        "result": np.array(json.dumps(meta)),
    }


def decode(case: Case, arrays) -> Result:
    """The :class:`Result` stored in ``arrays`` (an ``np.load`` of :func:`encode`'s arrays), for ``case``."""
    meta = json.loads(str(arrays["result"]))
    s = meta["summary"]
    has_exact = np.array(arrays["has_exact"])
    exact = np.array(arrays["exact"])
    return Result(
        case,
        np.array(arrays["x"]),
        meta["d0"],
        meta["n"],
        meta["neighbours_mean"],
        s["dt"],
        times=list(meta["times"]),
        fields=list(np.array(arrays["fields"])),
        exact=[exact[i] if has_exact[i] else None for i in range(len(has_exact))],
        errors=s["outputs"],
        steps=s["steps"],
        setup_s=s["setup_s"],
        wall_s=s["wall_s"],
        status=s["status"],
        unstable_at=s["unstable_at"],
        spectral_radius=s["spectral_radius"],
        first_step_s=s["first_step_s"],
        step_s=s.get("step_s"),
        reference_s=s["reference_s"],
        ranks=s["ranks"],
        path=s.get("path", ""),
        reports=s.get("boundary") or [],
        steady=s.get("steady"),
        boundary=_boundary(meta, arrays),
        boundary_flux=list(np.array(arrays["boundary_flux"])) if "boundary_flux" in arrays else [],
    )


def _boundary(meta, arrays):
    b = meta.get("boundary")
    if b is None or "boundary_region" not in arrays:
        return None
    return {
        **b,
        "region": np.array(arrays["boundary_region"]),
        "normal": np.array(arrays["boundary_normal"]),
        "area": np.array(arrays["boundary_area"]),
        **({"material": np.array(arrays["boundary_material"])} if "boundary_material" in arrays else {}),
    }
