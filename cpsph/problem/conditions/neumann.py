"""``type = "neumann"``: zero normal flux (an insulated or symmetry face): no data."""

from ...errors import CaseError
from .record import Condition, part_keys, register


class Neumann(Condition):
    name = "neumann"

    def parse(self, table, where):
        given = [k for k in ("T", *part_keys()) if k in table]
        if given:
            raise CaseError(f"{where}.{given[0]}", "a neumann region (zero normal flux) takes no T, q, h or emissivity")
        return {}


register(Neumann())
