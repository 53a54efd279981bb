"""The paper's cylinder (section 4.2): axis along z through ``centre``, ``radius``, from ``z[0]`` to
``z[1]``; faces ``side`` (curved), ``bottom`` and ``top``. Filled by
:func:`cpsph.discretise.particles.cylinder`: concentric rings (``layout = "rings"``, the paper's) or a
box lattice clipped to it with a ring on its side (``"lattice"``). ``n`` counts particles across the
diameter: ``d0 = 2 R / (n - 1)``."""

from __future__ import annotations

import math
from dataclasses import dataclass

from ...errors import CaseError
from ..domain import CYLINDER_FACES, Domain, register
from ..fields import choice, number, vector

ARRANGEMENTS = ("rings", "lattice")  # domain.layout


@register
@dataclass(frozen=True)
class Cylinder(Domain):
    centre: tuple = (0.0, 0.0)
    radius: float = 1.0
    z: tuple = (0.0, 1.0)
    layout: str = "rings"  # "rings" (concentric, the paper's) | "lattice"

    shape = "cylinder"
    keys = ("centre", "radius", "z", "layout")
    generator = "cylinder"

    @classmethod
    def parse(cls, table: dict, source: str) -> Cylinder:
        return cls(
            centre=vector(table.get("centre", list(cls.centre)), "domain.centre", 2),
            radius=float(number(table.get("radius", cls.radius), "domain.radius", positive=True)),
            z=vector(table.get("z", list(cls.z)), "domain.z", 2),
            layout=choice(table.get("layout", cls.layout), "domain.layout", ARRANGEMENTS),
        )

    @property
    def faces(self) -> tuple:
        return CYLINDER_FACES

    @property
    def curved_faces(self) -> tuple:
        return ("side",)

    @property
    def bounds(self) -> tuple:
        c, r = self.centre, self.radius
        return (c[0] - r, c[1] - r, self.z[0]), (c[0] + r, c[1] + r, self.z[1])

    @property
    def centre_point(self) -> tuple:
        return (*self.centre, 0.5 * (self.z[0] + self.z[1]))

    @property
    def extent(self) -> float:
        """The diameter ``2 R``."""
        return 2 * self.radius

    def edges(self) -> dict:
        return {"the diameter": 2 * self.radius, "z": self.z[1] - self.z[0]}

    @property
    def volume(self) -> float:
        """``pi R^2 (z1 - z0)``."""
        return math.pi * self.radius**2 * (self.z[1] - self.z[0])

    def check(self, check_lengths):
        if not self.z[1] > self.z[0]:
            raise CaseError("domain.z", f"must be [z_bottom, z_top] with z_top > z_bottom, got {list(self.z)}")
        check_lengths("domain", [*self.centre, *self.z], [self.radius, self.z[1] - self.z[0]])
