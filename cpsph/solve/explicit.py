"""The explicit time integrators, as closures ``advance(T, t, dt)`` that update ``T`` in place.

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
sqrt(rho) instead of rho. Their records (order, stability interval, the factor of ``dt = "auto"``) are in
:mod:`cpsph.solve.registry`; the implicit ``cn`` is in :mod:`cpsph.solve.implicit`.
"""

from __future__ import annotations

import math

import numpy as np
from numba import prange

from ..config import njit
from .registry import solver


def amplification(name: str):
    """R(z) with T^{n+1} = R(dt lambda) T^n for one eigenmode (explicit schemes)."""
    if solver(name).stability_radius is None:
        raise ValueError(f"no fixed amplification polynomial for {name!r}")
    return lambda z: 1 + z + z * z / 2


@njit(parallel=True)
def _axpy(x, a, y, out):
    """out = x + a y in one sweep (numpy's multiply-then-add makes two)."""
    for i in prange(len(out)):
        out[i] = x[i] + a * y[i]


def predictor_corrector(system):
    """The paper's predictor-corrector (the module's first equation): two right-hand sides per step."""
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
