"""Boundary condition types, one module each, registered by name (:mod:`.record`).

The built-in types: :mod:`.dirichlet`, :mod:`.neumann`, :mod:`.flux`, :mod:`.convection`, :mod:`.radiation`
(the last three also register their parts of the inward flux). A new type or flux term is a module here that
registers itself, imported below.
"""

# isort: off
from . import dirichlet, neumann, flux, convection, radiation  # noqa: F401  (they register themselves, in this order)

# isort: on
from .radiation import STEFAN_BOLTZMANN
from .record import CONDITIONS, PARTS, Condition, FluxPart, coefficient_keys, inflow, part_keys, part_of, slope


def types() -> tuple:
    """The registered condition types, in registration order."""
    return tuple(CONDITIONS)


def flux_types() -> tuple:
    """The types that prescribe an inward flux (flux, convection, radiation and any registered later)."""
    return tuple(name for name, c in CONDITIONS.items() if c.prescribes_flux)


def held_types() -> tuple:
    """The types that hold the temperature (dirichlet)."""
    return tuple(name for name, c in CONDITIONS.items() if c.held)


def condition(name: str) -> Condition:
    """The record of the condition type ``name``."""
    return CONDITIONS[name]


__all__ = [
    "CONDITIONS", "PARTS", "STEFAN_BOLTZMANN", "Condition", "FluxPart", "coefficient_keys", "condition",
    "flux_types", "held_types", "inflow", "part_keys", "part_of", "slope", "types",
]  # fmt: skip
