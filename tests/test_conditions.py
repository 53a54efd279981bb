"""Boundary condition types as registered records (cpsph.problem.conditions): the built-in five, their parts of
the inward flux shared by the particle operator and the FEM yardstick, and a new type added as one module."""

import numpy as np
import pytest

from cpsph.errors import CaseError
from cpsph.problem import conditions
from cpsph.problem.case import from_dict
from cpsph.problem.conditions.record import FluxCondition, FluxPart, register, register_part
from cpsph.runner.solver import run


def test_the_built_in_types_and_parts_are_registered_in_order():
    assert conditions.types() == ("dirichlet", "neumann", "flux", "convection", "radiation")
    assert conditions.flux_types() == ("flux", "convection", "radiation")
    assert conditions.held_types() == ("dirichlet",)
    assert conditions.part_keys() == ("q", "h", "R_s", "T_inf", "emissivity", "T_amb")
    assert [p.name for p in conditions.PARTS] == ["given", "convective", "radiative"]


def test_inflow_and_slope_are_the_sum_of_the_parts():
    """q + h (T_inf - T) + eps sigma (T_amb^4 - T^4) and its derivative -h - 4 eps sigma T^3."""
    T = np.array([250.0, 300.0, 410.0])
    c = {"q": 5.0, "h": 3.0, "T_inf": 280.0, "emissivity": 0.6, "T_amb": 400.0}
    s = conditions.STEFAN_BOLTZMANN
    np.testing.assert_allclose(conditions.inflow(c, T), 5 + 3 * (280 - T) + 0.6 * s * (400**4 - T**4), rtol=1e-15)
    np.testing.assert_allclose(conditions.slope(c, T), -3 - 4 * 0.6 * s * T**3, rtol=1e-15)
    assert np.all(conditions.slope({"q": 5.0}, T) == 0)


@pytest.mark.parametrize(
    "table,where,reason",
    [
        ({"type": "convection", "h": "-1", "T_inf": "0"}, "boundary.xmax.h", "must be >= 0"),
        ({"type": "radiation", "emissivity": "2", "T_amb": "300"}, "boundary.xmax.emissivity", "must be in [0, 1]"),
        ({"type": "convection", "h": "1"}, "boundary.xmax.T_inf", "needs T_inf"),
        ({"type": "convection", "T_inf": "1"}, "boundary.xmax.h", "needs h (or R_s)"),
        ({"type": "flux", "q": "1", "h": "2"}, "boundary.xmax.T_inf", "h and T_inf go together"),
        ({"type": "dirichlet", "T": "1", "q": "2"}, "boundary.xmax.q", "takes only T"),
    ],
)
def test_each_type_checks_its_own_table(table, where, reason):
    doc = {"name": "c", "particles": {"n": 5}, "boundary": {"xmax": table, "default": {"type": "neumann"}}}
    with pytest.raises(CaseError) as err:
        from_dict(doc)
    assert err.value.field == where and reason in err.value.reason


class Proportional(FluxPart):
    """q_in = -g T: a face that takes heat in proportion to its temperature (a test-only flux term)."""

    def inflow(self, c, T):
        return -c["g"] * T

    def slope(self, c, T):
        return -c["g"]


class Sink(FluxCondition):
    name = "sink"
    needs = ("g",)


@pytest.fixture
def sink_type():
    """Register the new type and its part as a module of cpsph.problem.conditions would, then remove them."""
    part = register_part(Proportional("proportional", ("g",), limits=(("g", 0.0, np.inf, "must be >= 0"),)))
    register(Sink())
    yield
    conditions.PARTS.remove(part)
    del conditions.CONDITIONS["sink"]


def _slab(method, steady=True, n=9):
    """T(0) = 1, a sink q_in = -g T at x = 1, k = 1, insulated sides: T = 1 - g x / (k + g) (linear)."""
    return {
        "name": "sink",
        "particles": {"n": n},
        "material": {"k": "1", "rho": "1", "c": "1"},
        "initial": {"T": "0"},
        "boundary": {
            "xmin": {"type": "dirichlet", "T": "1"},
            "xmax": {"type": "sink", "g": "2"},
            "default": {"type": "neumann"},
        },
        "exact": {"T": "1 - 2*x/3"},
        "run": {"method": method, "steady": steady, "t_end": 1.0},
    }


@pytest.mark.parametrize("method", ["cpsph", "taylor2"])
def test_a_new_type_is_one_record_and_runs_through_every_layer(sink_type, method):
    """Parsed, validated, taken as a flux face by both schemes' closures (the linear field is exact), reported:
    the flows are -k T' = 2/3 W in at x = 0 and out at x = 1 (the box's unit face)."""
    assert conditions.flux_types()[-1] == "sink"
    r = run(from_dict(_slab(method)))
    assert r.status == "ok" and r.errors[-1]["max_abs_error"] < 1e-9
    flows = {b["region"]: b for b in r.summary()["boundary"][-1]["regions"]}
    assert flows["xmax"]["type"] == "sink"
    assert flows["xmin"]["flow"] == pytest.approx(2 / 3, rel=1e-8)
    assert flows["xmax"]["flow"] == pytest.approx(-2 / 3, rel=1e-8)
    bad = _slab(method)
    bad["boundary"]["xmax"]["g"] = "-1"
    with pytest.raises(CaseError, match="must be >= 0"):
        from_dict(bad)
