"""``dt = "auto"`` of an implicit integrator from the accuracy asked for (``run.time_tol``), not its stability.

An implicit step is stable at any size, so its size is a matter of accuracy. For a second-order integrator the
error a step of size ``h`` leaves per unit time is ``r(h) = C h^2``. Step doubling measures it: from the start,
the field after ``2 h`` in two steps of ``h`` (``A``) and in four of ``h / 2`` (``B``) differ by
``|A - B| = (3/4) C h^2 (2 h)`` (max norm), so

.. math:: r(h) = \\frac{|A - B|_\\infty}{(3/4)\\, 2h}, \\qquad
          \\text{error at } t_{end} \\le r(h)\\, t_{end}, \\qquad
          h_{new} = s\\, h \\sqrt{\\frac{tol}{r(h)\\, t_{end}}}

(errors of a diffusion problem are damped, not amplified, so summing them bounds the error at ``t_end``), with
the controller's safety ``s = 0.8`` (the estimate of a few steps, BDF2's first of them Crank-Nicolson, is
itself uncertain: without it a tolerance of 1e-4 was missed by 40 % on dirichlet-constant). The
estimate is made at the start, where a heat problem changes fastest, so the step it gives is on the safe side
later on; it is repeated once at the new step, and the step is kept within ``[h / 100, t_end]``.
"""

from __future__ import annotations

import numpy as np

SAFETY = 0.8  # on the step: the estimated error is SAFETY^2 of the tolerance


def error_rate(build, system, T0, t0: float, h: float) -> float:
    """``r(h)``: the time error per unit time of steps of size ``h`` from ``(T0, t0)`` by step doubling;
    ``build(system)`` gives a fresh ``advance(T, t, dt)``."""
    A = T0.copy()
    advance = build(system)
    for k in range(2):
        advance(A, t0 + k * h, h)
    B = T0.copy()
    advance = build(system)
    for k in range(4):
        advance(B, t0 + k * 0.5 * h, 0.5 * h)
    n = system.n_rows
    return float(np.max(np.abs(A[:n] - B[:n]))) / (0.75 * 2.0 * h)


def accurate_dt(build, system, T0, tol: float, t_end: float, h0: float) -> tuple[float, list]:
    """(dt, [(h, r(h)), ...]): the largest step whose estimated error at ``t_end`` is at most ``tol``,
    from a first step ``h0`` and one correction."""
    h, trials = min(h0, t_end), []
    for _ in range(2):
        rate = error_rate(build, system, T0, 0.0, h)
        trials.append((h, rate))
        if not rate > 0.0:  # no measurable error (a steady start): the longest step
            return t_end, trials
        h = min(t_end, max(h / 100.0, SAFETY * h * float(np.sqrt(tol / (rate * t_end)))))
    return h, trials
