"""``type = "dirichlet"``: the temperature ``T(x, y, z, t)`` is held on the region's patches' particles.

Its flow in a report is the reaction: the heat the held particles take from the rest (docs/boundaries.md).
"""

from ...errors import CaseError
from ..fields import expression
from .record import SPACE_TIME, Condition, part_keys, register


class Dirichlet(Condition):
    name = "dirichlet"
    held = True

    def parse(self, table, where):
        if "T" not in table:
            raise CaseError(f"{where}.T", "a dirichlet region needs T (an expression in x, y, z, t)")
        extra = [k for k in part_keys() if k in table]
        if extra:
            raise CaseError(f"{where}.{extra[0]}", "a dirichlet region takes only T")
        return {"T": expression(table["T"], f"{where}.T", SPACE_TIME)}


register(Dirichlet())
