"""The box: ``lower`` to ``upper``, faces ``xmin ... zmax``; filled by the lattice of
:func:`cpsph.discretise.particles.box_lattice` (particles on the faces, material boxes' planes kept)."""

from __future__ import annotations

from dataclasses import dataclass

from ...errors import CaseError
from ..domain import BOX_FACES, Domain, register
from ..fields import vector


@register
@dataclass(frozen=True)
class Box(Domain):
    lower: tuple = (0.0, 0.0, 0.0)
    upper: tuple = (1.0, 1.0, 1.0)

    shape = "box"
    keys = ("lower", "upper")
    generator = "box"

    @classmethod
    def parse(cls, table: dict, source: str) -> Box:
        return cls(
            vector(table.get("lower", list(cls.lower)), "domain.lower", 3),
            vector(table.get("upper", list(cls.upper)), "domain.upper", 3),
        )

    @property
    def faces(self) -> tuple:
        return BOX_FACES

    @property
    def bounds(self) -> tuple:
        return self.lower, self.upper

    @property
    def volume(self) -> float:
        """``(x1 - x0) (y1 - y0) (z1 - z0)``."""
        (x0, y0, z0), (x1, y1, z1) = self.lower, self.upper
        return (x1 - x0) * (y1 - y0) * (z1 - z0)

    def check(self, check_lengths):
        for axis, (a, b) in zip("xyz", zip(self.lower, self.upper)):
            if not b > a:
                raise CaseError("domain.upper", f"must exceed domain.lower along {axis}, got {a} .. {b}")
        check_lengths("domain.upper", [*self.lower, *self.upper], [b - a for a, b in zip(self.lower, self.upper)])
