"""What every assembled system offers the integrators and the solver: ``dT/dt = F(T, t)`` with its data.

Both storage paths (:mod:`.general`, :mod:`.stencil`) subclass :class:`Semidiscrete`. A system has ``N``
field entries (one process: every particle; an MPI rank: its ``n_rows`` owned particles, then its halo),
the Dirichlet groups ``dirichlet`` (``[(idx, values or None, value_at, xyz)]``), the mask ``free`` of
particles that are not Dirichlet, an optional ``source_fn`` (``t -> f / (rho c)`` on the rows), the flux
faces ``flux`` (:class:`cpsph.system.flux.FluxTerms`, or None), and ``terms``: the operator as an immutable
tuple of terms (:mod:`cpsph.system.terms`), built once when the system is assembled.

``F`` is the sum of the terms; the homogeneous operator (spectra, dt, implicit steps, Newton) is the sum of
their linearisations about a field the caller names; the steady solves' matrix is the sum of their matrices
(:func:`cpsph.system.general.operator_matrix`). Nothing in the system is switched and restored to get them.
"""

from __future__ import annotations

import numpy as np

from .boundary import SeparableSource, zero_dirichlet
from .terms import evaluate, linearised


class Semidiscrete:
    """The shared behaviour: the full operator, the Dirichlet values and the homogeneous operator."""

    terms: tuple = ()

    def rhs(self, T, t, out):
        """out <- F(T, t) on the rows; 0 on the Dirichlet rows (the integrator sets those particles itself)."""
        return self._sum(self.terms, T, t, out)

    def linear_terms(self, about=None) -> tuple:
        """The terms linearised about ``about`` (the field on the flux patches' rows; None: the surroundings'
        temperature, :meth:`cpsph.system.flux.FluxTerms.ambient`), the source dropped."""
        return linearised(self.terms, about)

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
        ``about`` on the flux patches' rows (None: the surroundings' temperature)."""
        v = np.where(self.free, v, 0.0)
        self._sum(self.linear_terms(about), v, t, out)
        out[~self.free] = 0.0
        return out

    def _sum(self, terms, T, t, out):
        if self.exchange is not None:  # MPI: the halo's values from their owners
            self.exchange(T)
        evaluate(terms, T, t, out)
        zero_dirichlet(self, out)
        return out
