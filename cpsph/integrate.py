"""Time integrators, as closures ``advance(T, t, dt)`` that update ``T`` in place; a registry by name.

``pc`` is the predictor-corrector of Liu & Liu (2003) used by the paper (section 3.3):

.. math::

    T^* = T^n + \\tfrac{dt}{2} F(T^n, t^n), \\quad
    T^{n+1/2} = T^n + \\tfrac{dt}{2} F(T^*, t^{n+1/2}), \\quad
    T^{n+1} = 2 T^{n+1/2} - T^n,

i.e. the explicit midpoint rule: amplification ``1 + z + z^2/2`` (z = dt lambda), second order, stable on
the negative real axis for ``dt |lambda| <= 2``. Dirichlet particles are reset at every stage.
"""

from __future__ import annotations

import numpy as np

STABILITY_RADIUS = {"pc": 2.0}  # |dt lambda| allowed on the negative real axis


def predictor_corrector(system):
    N = system.N
    F = np.zeros(N)  # entries past the rows (an MPI halo) stay 0
    T_star = np.empty(N)

    def advance(T, t, dt):
        # 1. predictor: half step with the slope at t^n
        system.rhs(T, t, F)
        np.multiply(F, 0.5 * dt, out=T_star)
        np.add(T_star, T, out=T_star)
        system.apply_dirichlet(T_star, t + 0.5 * dt)
        # 2. corrector: the slope at the midpoint, over the whole step (= 2 T^{n+1/2} - T^n)
        system.rhs(T_star, t + 0.5 * dt, F)
        np.multiply(F, dt, out=F)
        np.add(T, F, out=T)
        system.apply_dirichlet(T, t + dt)
        return T

    return advance


INTEGRATORS = {"pc": predictor_corrector}
