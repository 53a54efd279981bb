"""``run(case) -> Result``: set up, march to the output times, compare with the exact or reference solution.

No plotting and no file formats here. A run whose field becomes non-finite or exceeds a bound derived
from its data (ten times the maximum-principle bound ``max|T0| + max|T_D| + t_end max|f/(rho c)|``)
stops with status ``"unstable"`` and keeps the outputs it had reached.
"""

from __future__ import annotations

import math
import sys
import time
from dataclasses import dataclass, field

import numba
import numpy as np

from . import reference as _reference
from .case import Case, CaseError
from .config import threads_for
from .integrate import INTEGRATORS, STABILITY_RADIUS
from .particles import Particles, make_particles
from .schemes import System, make_system

BLOWUP_FACTOR = 10.0  # times the maximum-principle bound
CHECK_EVERY = 10  # steps between blow-up checks


@dataclass
class Result:
    """What a run produced: positions, the fields at the output times, their errors and the timings."""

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
    status: str = "ok"
    unstable_at: float | None = None
    spectral_radius: float | None = None  # of the semi-discrete operator, where estimated (dt = "auto")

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
            "outputs": self.errors,
        }


def spectral_radius(system: System, iterations: int = 60, seed: int = 0) -> float:
    """Estimate max |lambda| of the homogeneous operator by power iteration (a lower bound, close after ~50)."""
    rng = np.random.default_rng(seed)
    v = np.where(system.free, rng.standard_normal(system.N), 0.0)
    out = np.empty(system.N)
    estimates = []
    for _ in range(iterations):
        norm = np.linalg.norm(v)
        if norm == 0.0 or not np.isfinite(norm):
            break
        v /= norm
        system.homogeneous(v, out)
        estimates.append(np.linalg.norm(out))
        v, out = out, v
    return max(estimates[-10:]) if estimates else 0.0


def reference_fn(case: Case, x: np.ndarray):
    """A function ``t -> T_exact`` on the particles, or None when the case has no exact or reference solution."""
    if case.exact is None:
        return None
    cols = (x[:, 0], x[:, 1], x[:, 2])
    if case.exact == "cylinder-series":
        return _cylinder_reference(case, x)
    if case.exact == "fgm-1d":
        return _heat_1d_reference(case, x)
    return lambda t: case.exact.fn(*cols, t)


def _constant(expr, where, what):
    if not expr.is_constant:
        raise CaseError(where, f"the reference {what} needs a constant here, got {expr}")
    return float(expr.sym)


def _cylinder_reference(case: Case, x):
    """The infinite-cylinder series: constant k/(rho c), constant wall value and initial value, insulated caps."""
    d = case.domain
    kappa = _constant(case.k, "material.k", "cylinder-series") / (
        _constant(case.rho, "material.rho", "cylinder-series") * _constant(case.c, "material.c", "cylinder-series")
    )
    side = case.boundary["side"]
    if side.type != "dirichlet":
        raise CaseError("boundary.side", "the reference cylinder-series needs a dirichlet side")
    T_wall = _constant(side.T, "boundary.side.T", "cylinder-series")
    T0 = _constant(case.T0, "initial.T", "cylinder-series")
    for cap in ("bottom", "top"):
        if case.boundary[cap].type != "neumann":
            raise CaseError(
                f"boundary.{cap}", "the reference cylinder-series needs zero-flux caps (an infinite cylinder)"
            )
    if not _constant(case.f, "source.f", "cylinder-series") == 0.0:
        raise CaseError("source.f", "the reference cylinder-series needs f = 0")
    r = np.hypot(x[:, 0] - d.centre[0], x[:, 1] - d.centre[1])
    return lambda t: _reference.cylinder_series(r, t, radius=d.radius, kappa=kappa, T_wall=T_wall, T0=T0)


def _heat_1d_reference(case: Case, x):
    """The 1-D method-of-lines reference along z, for a case that is 1-D in truth (the paper's fgm)."""
    lower, upper = case.domain.lower, case.domain.upper
    for name in ("rho", "c", "k", "T0", "f"):
        expr = getattr(case, name)
        if expr.variables & {"x", "y"}:
            raise CaseError(
                f"{'initial.T' if name == 'T0' else 'source.f' if name == 'f' else 'material.' + name}",
                "the reference fgm-1d needs a function of z (and t) only",
            )
    for face in ("xmin", "xmax", "ymin", "ymax"):
        if case.boundary[face].type != "neumann":
            raise CaseError(f"boundary.{face}", "the reference fgm-1d needs zero-flux x and y faces")

    def end(face):
        bc = case.boundary[face]
        if bc.type == "neumann":
            return ("neumann", None)
        if bc.T.variables - {"t"}:
            raise CaseError(f"boundary.{face}.T", "the reference fgm-1d needs a value depending on t only")
        return ("dirichlet", lambda t: float(bc.T.fn(0.0, 0.0, 0.0, t)))

    ref = _reference.heat_1d(
        lower[2],
        upper[2],
        rho_c_fn=lambda z: case.rho.fn(0.0, 0.0, z) * case.c.fn(0.0, 0.0, z),
        k_fn=lambda z: case.k.fn(0.0, 0.0, z),
        f_fn=lambda z, t: case.f.fn(0.0, 0.0, z, t),
        T0_fn=lambda z: case.T0.fn(0.0, 0.0, z),
        lower=end("zmin"),
        upper=end("zmax"),
        times=list(case.outputs),
    )
    z = x[:, 2]
    return lambda t: ref(z, t)


def _errors(t, T, T_ref, centre):
    if T_ref is None:
        return {"t": t, "e2": None, "max_abs_error": None, "centre_error": None}
    diff = T - T_ref
    norm = np.linalg.norm(T_ref)
    return {
        "t": t,
        "e2": float(np.linalg.norm(diff) / norm) if norm > 0 else float(np.linalg.norm(diff)),
        "max_abs_error": float(np.max(np.abs(diff))),
        "centre_error": float(abs(diff[centre])),
    }


def _blowup_bound(case: Case, system: System, T0: np.ndarray) -> float:
    """Ten times the maximum-principle bound of the data over [0, t_end]."""
    scale = float(np.max(np.abs(T0)))
    for tau in np.linspace(0.0, case.t_end, 21):
        for idx, values, expr, xyz in system.dirichlet:
            if len(idx):
                v = values if values is not None else expr.fn(*xyz, tau)
                scale = max(scale, float(np.max(np.abs(v))))
        if system.source_fn is not None:
            scale = max(scale, case.t_end * float(np.max(np.abs(system.source_fn(tau)))))
    return BLOWUP_FACTOR * scale + 1e-12


def _log(quiet, message):
    if not quiet:
        print(f"cpsph: {message}", file=sys.stderr, flush=True)


def run(case: Case, *, quiet: bool = True, particles: Particles | None = None) -> Result:
    """Run ``case``; returns a :class:`Result` (status ``"unstable"`` instead of an exception on blow-up)."""
    t_start = time.perf_counter()
    particles = particles if particles is not None else make_particles(case)
    x = particles.x
    numba.set_num_threads(threads_for(len(x)))
    system = make_system(case, particles)
    T = case.T0.fn(x[:, 0], x[:, 1], x[:, 2])
    if not np.all(np.isfinite(T)):
        raise CaseError("initial.T", "is not finite at every particle")
    system.apply_dirichlet(T, 0.0)
    ref_fn = reference_fn(case, x)
    rho = None
    if case.dt == "auto":
        rho = spectral_radius(system)
        dt = case.safety * STABILITY_RADIUS["pc"] / rho if rho > 0 else case.t_end
    else:
        dt = float(case.dt)
    bound = _blowup_bound(case, system, T)
    centre = int(np.argmin(np.linalg.norm(x - np.array(case.domain.centre_point), axis=1)))
    advance = INTEGRATORS["pc"](system)
    result = Result(case, x, particles.d0, particles.n, system.neighbours.mean, dt, spectral_radius=rho)
    result.setup_s = time.perf_counter() - t_start
    _log(
        quiet,
        f"{case.name}: {len(x)} particles, {system.neighbours.mean:.1f} neighbours, dt = {dt:.4g}, "
        f"set-up {result.setup_s:.2f} s",
    )

    t_loop = time.perf_counter()
    t, step = 0.0, 0
    for t_out in case.outputs:
        # steps of equal length that land exactly on the output time
        m = max(1, math.ceil((t_out - t) / dt - 1e-9))
        h = (t_out - t) / m
        t_seg = t
        for k in range(1, m + 1):
            advance(T, t, h)
            t = t_seg + k * h
            step += 1
            if k % CHECK_EVERY == 0 or k == m:
                peak = float(np.max(np.abs(T)))
                if not (math.isfinite(peak) and peak <= bound):
                    result.status, result.unstable_at = "unstable", t
                    _log(quiet, f"unstable at t = {t:.6g} (max |T| = {peak:.3g}, bound {bound:.3g})")
                    break
        result.steps = step
        if result.status == "unstable":
            break
        t = t_out
        T_ref = ref_fn(t) if ref_fn is not None else None
        result.times.append(t)
        result.fields.append(T.copy())
        result.exact.append(T_ref)
        result.errors.append(_errors(t, T, T_ref, centre))
        e = result.errors[-1]
        _log(quiet, f"t = {t:.6g}: E2 = {e['e2']}, max error = {e['max_abs_error']}")
    result.wall_s = time.perf_counter() - t_loop
    return result
