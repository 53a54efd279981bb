"""What every assembled system offers the integrators and the solver: ``dT/dt = F(T, t)`` with its data.

Both storage paths (:mod:`.general`, :mod:`.stencil`) subclass :class:`Semidiscrete`. A system has ``N``
field entries (one process: every particle; an MPI rank: its ``n_rows`` owned particles, then its halo),
the Dirichlet groups ``dirichlet`` (``[(idx, values or None, value_at, xyz)]``), the mask ``free`` of
particles that are not Dirichlet, an optional ``source_fn`` (``t -> f / (rho c)`` on the rows) and the
flux faces ``flux`` (:class:`cpsph.system.flux.FluxTerms`, or None).

A path implements one evaluation, ``evaluate(T, t, out, closure, source_fn)``: the interior passes with the
flux faces' normal gradients from ``closure(T, t)`` (None: no flux faces) and the source ``source_fn``
(None: none). The full operator, its linearisation and the pieces of a report are that one evaluation
with other closures: nothing in the system is switched and restored to get them.
"""

from __future__ import annotations

import numpy as np

from .boundary import SeparableSource


class Semidiscrete:
    """The shared behaviour: the full operator, the Dirichlet values and the homogeneous operator."""

    def rhs(self, T, t, out):
        """out <- F(T, t) on the rows; 0 on the Dirichlet rows (the integrator sets those particles itself)."""
        closure = None if self.flux is None else self.flux.gradient
        return self.evaluate(T, t, out, closure, self.source_fn)

    def apply_dirichlet(self, T, t):
        """T <- the prescribed values at time t on the Dirichlet particles."""
        for idx, values, value_at, _ in self.dirichlet:
            if values is not None:
                T[idx] = values
            elif isinstance(value_at, SeparableSource):
                value_at.assign(T, idx, t)
            else:
                T[idx] = value_at(t)
        return T

    def homogeneous(self, v, out, t=0.0, about=None):
        """The linear part M v (no source), with Dirichlet particles held at zero: for spectra, dt, implicit
        steps and Newton. Flux faces enter linearised, ``d q_in / dT`` (``-h - 4 eps sigma T^3``) at the field
        ``about`` on the flux patches' rows (None: the surroundings' temperature,
        :meth:`cpsph.system.flux.FluxTerms.ambient`)."""
        flux = self.flux
        closure = None if flux is None else (lambda T, t: flux.linear_gradient(T, t, about))
        v = np.where(self.free, v, 0.0)
        self.evaluate(v, t, out, closure, None)
        out[~self.free] = 0.0
        return out
