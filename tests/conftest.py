import numpy as np
import pytest

import cpsph
from cpsph.discretise import operators as op
from cpsph.discretise.kernels import SUPPORT
from cpsph.discretise.particles import make_particles


class Layout:
    """Particles with their neighbours, volumes and corrected-gradient weights."""

    def __init__(self, case):
        self.case = case
        self.p = make_particles(case)
        self.x = self.p.x
        self.h = case.h_factor * self.p.d0
        self.nb = op.find_neighbours(self.x, SUPPORT * self.h)
        self.V = 1.0 / op.number_density(self.nb.indptr, self.nb.indices, self.x, self.h)
        self.w = op.corrected_gradient_weights(self.x, self.nb, self.V, self.h)

    def gradient(self, T):
        q = np.zeros((len(T), 3))
        op.gradient(self.nb.indptr, self.nb.indices, self.w, T, q)
        return q

    def apply(self, e, T):
        out = np.zeros(len(T))
        op.scalar(self.nb.indptr, self.nb.indices, e, T, out)
        return out

    def laplacian(self, T):
        out = np.zeros(len(T))
        op.divergence(self.nb.indptr, self.nb.indices, self.w, self.gradient(T), out)
        return out


LAYOUTS = {
    "lattice": dict(case="dirichlet-constant", n=11),
    "perturbed": dict(case="dirichlet-constant", n=11, jitter=0.25, seed=3),
    "box-aniso": dict(case="dirichlet-constant", spacing=0.125),
    "rings": dict(case="cylinder-mixed", n=11),
    "cylinder-lattice": dict(case="cylinder-mixed", n=11),
}


@pytest.fixture(scope="session", params=list(LAYOUTS))
def layout(request):
    spec = dict(LAYOUTS[request.param])
    case = cpsph.load_case(spec.pop("case"), **spec)
    if request.param == "cylinder-lattice":
        from dataclasses import replace

        case = replace(case, domain=replace(case.domain, layout="lattice"))
    return Layout(case)


@pytest.fixture(scope="session")
def layout_factory():
    return Layout


@pytest.fixture
def memory_available(monkeypatch):
    """``memory_available(bytes)``: the memory the guards read for the rest of the test (None: none can be
    read), set by replacing the one function that measures it, ``cpsph.runner.guards.available_memory``."""
    from cpsph.runner import guards

    def set_to(value):
        monkeypatch.setattr(guards, "available_memory", lambda ranks_here=1: value)

    return set_to
