"""Time integrators, as closures ``advance(T, t, dt)`` that update ``T`` in place; a registry by name.

``pc`` is the predictor-corrector of Liu & Liu (2003) used by the paper (section 3.3):

.. math::

    T^* = T^n + \\tfrac{dt}{2} F(T^n, t^n), \\quad
    T^{n+1/2} = T^n + \\tfrac{dt}{2} F(T^*, t^{n+1/2}), \\quad
    T^{n+1} = 2 T^{n+1/2} - T^n,

i.e. the explicit midpoint rule: amplification ``1 + z + z^2/2`` (z = dt lambda), second order, stable on
the negative real axis for ``dt |lambda| <= 2``. Dirichlet particles are reset at every stage.

``rkc`` is the second-order Runge-Kutta-Chebyshev method (Sommeijer, Shampine & Verwer 1997, eqs. 2.5-2.9,
damping eps = 2/13): s stages with a real stability interval of about 0.653 s^2, s chosen from the
spectral radius rho as ``s = 1 + ceil(sqrt(1 + 1.54 dt rho))`` (their eq. 3.3): the cost per unit time grows as
sqrt(rho) instead of rho. ``cn`` is Crank-Nicolson, ``(I - dt/2 M) T^{n+1} = (I + dt/2 M) T^n + dt/2 (b^n + b^{n+1})`` (linearised
about the step's start where a face radiates), solved matrix-free by GMRES (scipy) on the free particles, one process only; unconditionally stable
(A-stable, not L-stable: the stiffest modes are not damped, only kept bounded).
"""

from __future__ import annotations

import math

import numpy as np
from numba import prange

from ..config import njit
from .registry import STEPPERS, stepper


class StepError(RuntimeError):
    """An implicit step's linear solve did not converge: the run ends ``unconverged`` (exit code 5), with the
    outputs it had reached, never with a field that is not the step's solution."""


def amplification(name: str):
    """R(z) with T^{n+1} = R(dt lambda) T^n for one eigenmode (explicit schemes)."""
    if stepper(name).stability_radius is None:
        raise ValueError(f"no fixed amplification polynomial for {name!r}")
    return lambda z: 1 + z + z * z / 2


@njit(parallel=True)
def _axpy(x, a, y, out):
    """out = x + a y in one sweep (numpy's multiply-then-add makes two)."""
    for i in prange(len(out)):
        out[i] = x[i] + a * y[i]


def predictor_corrector(system):
    N = system.N
    F = np.zeros(N)  # entries past the rows (an MPI halo) stay 0
    T_star = np.empty(N)

    def advance(T, t, dt):
        # 1. predictor: half step with the slope at t^n
        system.rhs(T, t, F)
        _axpy(T, 0.5 * dt, F, T_star)
        system.apply_dirichlet(T_star, t + 0.5 * dt)
        # 2. corrector: the slope at the midpoint, over the whole step (= 2 T^{n+1/2} - T^n)
        system.rhs(T_star, t + 0.5 * dt, F)
        _axpy(T, dt, F, T)
        system.apply_dirichlet(T, t + dt)
        return T

    return advance


def _chebyshev(s, w0):
    """T_j(w0), T_j'(w0), T_j''(w0) for j = 0..s."""
    T, dT, ddT = np.zeros(s + 1), np.zeros(s + 1), np.zeros(s + 1)
    T[0], T[1], dT[1] = 1.0, w0, 1.0
    for j in range(2, s + 1):
        T[j] = 2 * w0 * T[j - 1] - T[j - 2]
        dT[j] = 2 * T[j - 1] + 2 * w0 * dT[j - 1] - dT[j - 2]
        ddT[j] = 4 * dT[j - 1] + 2 * w0 * ddT[j - 1] - ddT[j - 2]
    return T, dT, ddT


def rkc_stages(dt: float, rho: float) -> int:
    return max(2, 1 + math.ceil(math.sqrt(1.0 + 1.54 * dt * rho)))


def rkc_coefficients(s: int):
    """w0, w1 and the a_j, b_j, c_j of RKC2 with s stages (Sommeijer, Shampine & Verwer 1997)."""
    eps = 2.0 / 13.0
    w0 = 1 + eps / s**2
    T, dT, ddT = _chebyshev(s, w0)
    w1 = dT[s] / ddT[s]
    b = np.zeros(s + 1)
    b[2:] = ddT[2:] / dT[2:] ** 2
    b[0] = b[1] = b[2]
    a = 1 - b * T
    c = np.zeros(s + 1)
    c[2:] = w1 * ddT[2:] / dT[2:]
    c[1] = c[2] / dT[2]
    c[s] = 1.0
    return w0, w1, a, b, c


def rkc_amplification(s: int, z):
    """R_s(z) = a_s + b_s T_s(w0 + w1 z), the growth of one eigenmode over a step."""
    w0, w1, a, b, _ = rkc_coefficients(s)
    return a[s] + b[s] * np.polynomial.chebyshev.chebval(w0 + w1 * np.asarray(z, dtype=complex), [0] * s + [1])


def rkc(system, rho: float):
    """RKC2 with the stage count from the spectral radius ``rho`` (recomputed when dt changes)."""
    N = system.N
    F0, F = np.zeros(N), np.zeros(N)
    Y0 = np.zeros(N)
    buffers = [np.zeros(N), np.zeros(N), np.zeros(N)]  # stage j lives in buffers[j % 3]
    cache = {}

    def coefficients(dt):
        s = rkc_stages(dt, rho)
        if s not in cache:
            cache[s] = (s, *rkc_coefficients(s))
        return cache[s]

    def advance(T, t, dt):
        s, w0, w1, a, b, c = coefficients(dt)
        system.rhs(T, t, F0)
        Y0[:] = T
        prev2, prev1 = Y0, buffers[1]
        np.multiply(F0, b[1] * w1 * dt, out=prev1)  # Y1 = Y0 + mu~_1 dt F0, mu~_1 = b_1 w_1
        prev1 += Y0
        system.apply_dirichlet(prev1, t + c[1] * dt)
        for j in range(2, s + 1):
            mu, nu = 2 * b[j] * w0 / b[j - 1], -b[j] / b[j - 2]
            mu_t = 2 * b[j] * w1 / b[j - 1]
            gamma_t = -a[j - 1] * mu_t
            system.rhs(prev1, t + c[j - 1] * dt, F)
            out = buffers[j % 3]  # not Y0, nor stages j-1 and j-2
            np.multiply(Y0, 1 - mu - nu, out=out)
            out += mu * prev1
            out += nu * prev2
            out += (mu_t * dt) * F
            out += (gamma_t * dt) * F0
            system.apply_dirichlet(out, t + c[j] * dt)
            prev2, prev1 = prev1, out
        T[:] = prev1
        return T

    advance.stages = lambda dt: rkc_stages(dt, rho)
    return advance


def crank_nicolson(system, rtol: float = 1e-10):
    """Crank-Nicolson, linearly implicit, with matrix-free GMRES over the free particles (one process).

    With ``T~`` the field at t^n with the Dirichlet values of t^{n+1} and ``J`` the homogeneous operator
    (flux faces linearised about ``T~``), the step solves

    .. math:: (I - \\tfrac{dt}{2} J)\\, \\delta = \\tfrac{dt}{2} \\left[F(T^n, t^n) + F(\\tilde T, t^{n+1})\\right],
              \\qquad T^{n+1} = \\tilde T + \\delta

    on the free particles: exactly the trapezoidal rule when F is affine (every case without radiation),
    and its second-order linearisation when a face radiates.
    """
    from scipy.sparse.linalg import LinearOperator, gmres

    if system.exchange is not None:
        raise ValueError("cn runs in one process")
    free = np.flatnonzero(system.free[: system.n_rows])
    N = system.N
    full, out, F, G = np.zeros(N), np.zeros(N), np.zeros(N), np.zeros(N)
    stats = {"iterations": 0}
    flux = system.flux

    def advance(T, t, dt):
        system.rhs(T, t, F)
        T_next = T.copy()
        system.apply_dirichlet(T_next, t + dt)
        system.rhs(T_next, t + dt, G)
        about = T_next[flux.rows].copy() if flux is not None else None  # the step's linearisation point

        def matvec(v):
            full[:] = 0.0
            full[free] = v
            system.homogeneous(full, out, t + dt, about)
            return v - 0.5 * dt * out[free]

        A = LinearOperator((len(free), len(free)), matvec=matvec, dtype=float)
        rhs = 0.5 * dt * (F[free] + G[free])
        x0 = 0.5 * dt * (F[free] + G[free])

        def count(_):
            stats["iterations"] += 1

        u, info = gmres(
            A, rhs, x0=x0, rtol=rtol, atol=0.0, restart=60, maxiter=200, callback=count, callback_type="pr_norm"
        )
        if info != 0:
            raise StepError(f"GMRES did not reach rtol {rtol:g} in Crank-Nicolson's step (info {info})")
        T[:] = T_next
        T[free] += u
        return T

    advance.stats = stats
    return advance


INTEGRATORS = {"pc": predictor_corrector, "rkc": rkc, "cn": crank_nicolson}  # the builders of cpsph.timesteppers
assert set(INTEGRATORS) == set(STEPPERS), "every registered stepper has a builder"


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
    limit ``2 / rho`` times the integrator's factor (:attr:`cpsph.timesteppers.Stepper.auto_factor`), at most
    ``t_end``."""
    if case.dt != "auto":
        return float(case.dt)
    explicit = (
        stepper("pc").stability_radius / rho if rho > 0 and math.isfinite(rho) else (0.0 if rho > 0 else case.t_end)
    )
    return min(case.t_end, case.safety * explicit * stepper(case.integrator).auto_factor)


def make_integrator(case, system, rho: float | None):
    """The closure ``advance(T, t, dt)`` of ``case.integrator`` on ``system`` (``rho``: its spectral radius)."""
    if stepper(case.integrator).needs_radius:
        return INTEGRATORS[case.integrator](system, rho * 1.05)  # power iteration approaches rho from below
    return INTEGRATORS[case.integrator](system)
