"""``type = "convection"``: Newton's law of cooling, ``q_in = h (T_inf - T)``, with ``h`` or the surface
resistance ``R_s = 1 / h`` (building physics)."""

from ...errors import CaseError
from .record import FluxCondition, FluxPart, reciprocal, register, register_part


class Convective(FluxPart):
    """``h (T_inf - T)``: slope ``-h``."""

    def inflow(self, c, T):
        return c["h"] * (c["T_inf"] - T)

    def slope(self, c, T):
        return -c["h"]

    def prepare(self, terms, where):
        if "h" in terms and "R_s" in terms:
            raise CaseError(f"{where}.R_s", "give h or R_s = 1/h, not both")
        if "R_s" in terms:
            r = terms.pop("R_s")
            if r.is_constant and float(r.sym) <= 0:
                raise CaseError(f"{where}.R_s", f"must be > 0 (a surface resistance, m^2 K/W), got {r.text}")
            terms["h"] = reciprocal(r, r.text)
        return terms


class Convection(FluxCondition):
    name = "convection"
    needs = ("h", "T_inf")


register_part(
    Convective(
        "convective",
        ("h", "T_inf"),
        aliases=("R_s",),
        limits=(("h", 0.0, float("inf"), "must be >= 0 (a heat-transfer coefficient, W/(m^2 K))"),),
    )  # fmt: skip
)
register(Convection())
