"""What every assembled system offers the integrators and the solver: ``dT/dt = F(T, t)`` with its data.

Both storage paths (:mod:`.general`, :mod:`.stencil`) subclass :class:`Semidiscrete`. A system has ``N``
field entries (one process: every particle; an MPI rank: its ``n_rows`` owned particles, then its halo),
the Dirichlet groups ``dirichlet`` (``[(idx, values or None, value_at, xyz)]``), the mask ``free`` of
particles that are not Dirichlet, an optional ``source_fn`` (``t -> f / (rho c)`` on the rows) and
``rhs(T, t, out)``.
"""

from __future__ import annotations

import numpy as np

from .boundary import SeparableSource


class Semidiscrete:
    """The shared behaviour: setting Dirichlet values and the homogeneous operator (spectra, dt)."""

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

    def homogeneous(self, v, out, t=0.0):
        """The linear part M v (no source), with Dirichlet particles held at zero: for spectra, dt, implicit
        steps and Newton. Flux faces enter linearised: ``d q_in / dT`` (``-h - 4 eps sigma T^3``) about
        ``flux.reference`` (:class:`cpsph.system.flux.FluxTerms`)."""
        source, self.source_fn = self.source_fn, None
        flux = getattr(self, "flux", None)
        if flux is not None:
            flux.mode = "linear"
        try:
            v = np.where(self.free, v, 0.0)
            self.rhs(v, t, out)
            out[~self.free] = 0.0
        finally:
            self.source_fn = source
            if flux is not None:
                flux.mode = None
        return out

    def conduction(self, v, out, t=0.0, g=None):
        """F(v) without the source and with the flux patches' normal gradients fixed at ``g`` (None: zero
        flux): the pieces the boundary report splits the heat flows into. Dirichlet entries of ``v`` are
        used as they are (they are columns of the rows); the Dirichlet rows of ``out`` are 0."""
        source, self.source_fn = self.source_fn, None
        flux = getattr(self, "flux", None)
        if flux is not None:
            flux.mode, flux.fixed = "fixed", (np.zeros(len(flux.rows)) if g is None else g)
        try:
            self.rhs(v, t, out)
        finally:
            self.source_fn = source
            if flux is not None:
                flux.mode, flux.fixed = None, None
        return out
