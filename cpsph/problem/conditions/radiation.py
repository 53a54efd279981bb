"""``type = "radiation"``: grey-body exchange with surroundings at ``T_amb`` (kelvin),
``q_in = emissivity sigma (T_amb^4 - T^4)``; its linearisation is taken about ``T_amb`` by default."""

from .record import FluxCondition, FluxPart, register, register_part

STEFAN_BOLTZMANN = 5.670374419e-8  # W m^-2 K^-4 (CODATA 2018, exact in the 2019 SI)


class Radiative(FluxPart):
    """``eps sigma (T_amb^4 - T^4)``: slope ``-4 eps sigma T^3``."""

    def inflow(self, c, T):
        return c["emissivity"] * STEFAN_BOLTZMANN * (c["T_amb"] ** 4 - T**4)

    def slope(self, c, T):
        return -(4.0 * c["emissivity"] * STEFAN_BOLTZMANN * T**3)

    def ambient(self, c):
        return c["T_amb"]


class Radiation(FluxCondition):
    name = "radiation"
    needs = ("emissivity", "T_amb")


register_part(
    Radiative(
        "radiative",
        ("emissivity", "T_amb"),
        radiates=True,
        limits=(
            ("emissivity", 0.0, 1.0, "must be in [0, 1]"),
            ("T_amb", 0.0, float("inf"), "must be >= 0: radiation needs absolute temperatures (kelvin)"),
        ),
    )  # fmt: skip
)
register(Radiation())
