"""``type = "flux"``: a prescribed inward heat flux ``q`` (W/m^2), and its part of ``q_in``."""

from .record import FluxCondition, FluxPart, register, register_part


class Given(FluxPart):
    """``q``: independent of T."""

    def inflow(self, c, T):
        return c["q"]


class Flux(FluxCondition):
    name = "flux"
    needs = ("q",)


register_part(Given("given", ("q",)))
register(Flux())
