"""The spectrum of the homogeneous operator, and the time step it allows.

:func:`spectral_radius` estimates ``rho = max |lambda|`` of ``M`` by power iteration, identically on any
rank count; :func:`choose_dt` turns it into the step of ``dt = "auto"``: ``safety * auto_factor * 2 / rho``
(the explicit midpoint rule is stable for ``dt rho <= 2``; the solver's record says how many such steps
one of its steps takes, :mod:`cpsph.solve.registry`).
"""

from __future__ import annotations

import math

import numpy as np

from .registry import of_case, solver


def spectral_radius(system, ctx, N_total: int, iterations: int = 40, seed: int = 0, about=None) -> float:
    """Estimate max |lambda| of the homogeneous operator by power iteration (a lower bound, close after ~30).

    ``ctx`` is the run's parallel context (:mod:`cpsph.runner.parallel`): the start vector is the one of
    ``N_total`` random numbers restricted to the context's ``local`` points, and the norms are reductions
    over the owned rows, so every number of ranks estimates the same radius. Radiating faces enter
    linearised at ``about`` (:meth:`cpsph.system.semidiscrete.Semidiscrete.homogeneous`).
    """
    rng = np.random.default_rng(seed)
    start = rng.standard_normal(N_total)
    v = np.where(system.free, start[ctx.local], 0.0)
    out = np.zeros(system.N)
    n = system.n_rows

    def norm_of(a):
        with np.errstate(over="ignore", invalid="ignore"):  # a radius beyond floating point: inf, refused later
            return math.sqrt(ctx.dot(a[:n], a[:n]))  # rounded once: the same dt on any rank count

    estimates = []
    for _ in range(iterations):
        norm = norm_of(v)
        if norm == 0.0 or not np.isfinite(norm):
            break
        v /= norm
        system.homogeneous(v, out, about=about)
        estimates.append(norm_of(out))
        v, out = out, v
    return max(estimates[-10:]) if estimates else 0.0


def choose_dt(case, rho: float | None) -> float:
    """The time step of ``case``: its number, or for ``dt = "auto"`` the fraction ``safety`` of the explicit
    limit ``2 / rho`` times the integrator's factor (:attr:`cpsph.solve.registry.Solver.auto_factor`), at most
    ``t_end``. A solver that does not march (the steady solve) takes no step: ``t_end``, its one output."""
    record = of_case(case)
    if not record.marches:
        return case.t_end
    if case.dt != "auto":
        return float(case.dt)
    explicit = (
        solver("pc").stability_radius / rho if rho > 0 and math.isfinite(rho) else (0.0 if rho > 0 else case.t_end)
    )
    return min(case.t_end, case.safety * explicit * record.auto_factor)
