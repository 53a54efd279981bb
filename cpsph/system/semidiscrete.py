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

    def homogeneous(self, v, out):
        """The linear part M v (no source), with Dirichlet particles held at zero: for spectra and dt."""
        source, self.source_fn = self.source_fn, None
        try:
            v = np.where(self.free, v, 0.0)
            self.rhs(v, 0.0, out)
            out[~self.free] = 0.0
        finally:
            self.source_fn = source
        return out
