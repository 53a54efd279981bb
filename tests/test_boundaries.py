"""Flux, convective and radiating faces on named regions: patch tests, manufactured solutions, the steady
solve, the heat flows and the energy balance, region selection and bad input (docs/boundaries.md)."""

import math
import tomllib

import numpy as np
import pytest

import cpsph
from cpsph.discretise.particles import make_particles
from cpsph.discretise.patches import patches_of
from cpsph.errors import CaseError
from cpsph.problem.case import from_dict
from cpsph.problem.conditions import STEFAN_BOLTZMANN
from cpsph.system import make_system

SCHEMES = ["cpsph", "fo-ssph", "taylor2", "taylor4"]
LINEAR = "300 + 2*x - y + 0.5*z"  # grad T = (2, -1, 0.5); k = 2: inward flux k grad T . n_out


def box_case(boundary: str, n=9, method="cpsph", path="auto", k="2", extra="", upper="[1, 1, 1]", **run):
    run_lines = "\n".join(f"{key} = {value!r}".replace("'", '"').replace("True", "true") for key, value in run.items())
    text = f"""
name = "test"
[domain]
shape = "box"
lower = [0, 0, 0]
upper = {upper}
[particles]
n = {n}
[material]
k = "{k}"
{extra}
{boundary}
[run]
method = "{method}"
path = "{path}"
{run_lines}
"""
    return from_dict(tomllib.loads(text))


# every face of the unit cube with another condition; each datum derived from the linear field
PATCH = f"""
[boundary.xmin]
type = "dirichlet"
T = "{LINEAR}"
[boundary.xmax]
type = "flux"
q = "4"
[boundary.ymax]
type = "convection"
h = "3"
T_inf = "({LINEAR}) - 2/3"
[boundary.zmin]
type = "radiation"
emissivity = "0.5"
T_amb = "(({LINEAR})**4 - 1/(0.5*{STEFAN_BOLTZMANN}))**0.25"
[boundary.ymin]
type = "convection"
R_s = "0.5"
T_inf = "({LINEAR}) + 1"
emissivity = "0.2"
T_amb = "({LINEAR})"
[boundary.zmax]
type = "flux"
q = "1"
"""
EXACT_FLOWS = {"xmin": -4.0, "xmax": 4.0, "ymin": 2.0, "ymax": -2.0, "zmin": -1.0, "zmax": 1.0}


CYLINDER = 'name = "{name}"\n[domain]\nshape = "cylinder"\nradius = 1.0\nz = [0.0, 1.0]\n[particles]'


def _linear(x):
    return 300 + 2 * x[:, 0] - x[:, 1] + 0.5 * x[:, 2]


def _patch_residual(case):
    """(max |F| of the linear field on case's particles, spacing, storage path)."""
    p = make_particles(case)
    system = make_system(case, p)
    out = np.zeros(system.N)
    system.rhs(_linear(p.x), 0.0, out)
    return np.abs(out).max(), p.d0, system.path


@pytest.mark.parametrize("path", ["general", "stencil"])
@pytest.mark.parametrize("method", SCHEMES)
def test_linear_field_with_every_face_type_is_a_steady_state(method, path):
    """The patch test: F(T) = 0 to round-off for the linear field and its consistent face data."""
    residual, d0, taken = _patch_residual(box_case(PATCH, n=13 if path == "stencil" else 9, method=method, path=path))
    assert taken == path and residual < 1e-9 * 300 / d0**2


def test_blend_takes_flux_faces():
    residual, d0, _ = _patch_residual(box_case(PATCH, method="cpsph", path="general", sigma=0.2))
    assert residual < 1e-9 * 300 / d0**2


def test_traditional_sph_fails_the_patch_test():
    """A finding kept: the Brookshaw Laplacian is not consistent for a linear field by a face (its
    truncated kernel), zero-flux or not; its flux faces are a surface source."""
    residual, _, _ = _patch_residual(box_case(PATCH, method="sph", path="general"))
    assert residual > 1.0


@pytest.mark.parametrize("method", ["cpsph", "taylor2", "taylor4"])
def test_linear_field_on_the_cylinder_with_a_convective_side_and_flux_caps(method):
    text = (
        CYLINDER.format(name="cyl")
        + f"""
n = 11
[material]
k = "2"
[boundary.side]
type = "convection"
h = "4"
T_inf = "({LINEAR}) + 2*(2*x - y)/4"
[boundary.bottom]
type = "flux"
q = "-1"
[boundary.top]
type = "dirichlet"
T = "{LINEAR}"
[run]
method = "{method}"
"""
    )
    residual, d0, _ = _patch_residual(from_dict(tomllib.loads(text)))
    assert residual < 1e-9 * 300 / d0**2


def test_areas_and_normals_of_the_patches():
    case = box_case(PATCH, n=9, upper="[1, 0.5, 0.75]")
    pt = patches_of(case, make_particles(case))
    areas = {face: pt.area[pt.face == f].sum() for f, face in enumerate(pt.faces)}
    assert areas["xmin"] == pytest.approx(0.375) and areas["zmax"] == pytest.approx(0.5)
    assert areas["ymin"] == pytest.approx(0.75)
    np.testing.assert_allclose(pt.normal[pt.face == pt.faces.index("ymin")], [[0, -1, 0]] * int((pt.face == 2).sum()))
    cyl = cpsph.load_case("cylinder-mixed", n=15)
    pt = patches_of(cyl, make_particles(cyl))
    assert pt.area[pt.face == 0].sum() == pytest.approx(2 * math.pi * 1.0 * 2.0)
    assert pt.area[pt.face == 1].sum() == pytest.approx(math.pi)


# ---- steady state, heat flows and the balance -----------------------------------------------------------

WALL = """
[boundary.inside]
faces = ["xmin"]
type = "convection"
h = "10"
T_inf = "100"
[boundary.outside]
faces = ["xmax"]
type = "convection"
R_s = "0.2"
T_inf = "0"
[boundary.default]
type = "neumann"
"""


@pytest.mark.parametrize("method, path", [("cpsph", "general"), ("taylor2", "general"), ("taylor2", "stencil")])
def test_steady_convective_wall_is_exact(method, path):
    """k = 2, 1 m: q = 100 / (1/10 + 1/2 + 1/5) = 125 W/m^2, surfaces at 87.5 and 25."""
    case = box_case(
        WALL, n=13 if path == "stencil" else 9, method=method, path=path, upper="[1, 0.5, 0.5]", steady=True
    )
    r = cpsph.run(case)
    assert r.status == "ok" and r.path == path
    np.testing.assert_allclose(r.fields[0], 87.5 - 62.5 * r.x[:, 0], atol=1e-7)
    regions = {e["region"]: e for e in r.reports[0]["regions"]}
    assert regions["inside"]["flow"] == pytest.approx(125 * 0.25, rel=1e-9)
    assert regions["outside"]["flow"] == pytest.approx(-125 * 0.25, rel=1e-9)
    assert regions["inside"]["T_mean"] == pytest.approx(87.5, rel=1e-9)
    assert regions["outside"]["T_max"] == pytest.approx(25.0, rel=1e-9)


def test_patch_flows_are_exact_and_balance_closes():
    case = box_case(PATCH, n=9, method="cpsph", path="general", steady=True)
    r = cpsph.run(case)
    np.testing.assert_allclose(r.fields[0], _linear(r.x), rtol=1e-12)
    flows = {e["region"]: e["flow"] for e in r.reports[0]["regions"]}
    for name, value in EXACT_FLOWS.items():
        assert flows[name] == pytest.approx(value, abs=1e-9)
    assert abs(r.reports[0]["balance"]["imbalance"]) < 1e-12


MMS = "sin(x) * cos(0.5*y) + exp(0.3*z)"  # steady manufactured field; k = 1 + 0.1 x


def mms_case(n, method, flux_type):
    """The manufactured field with f = -div(k grad T) and every non-Dirichlet face's data from it."""
    import sympy as sp

    x, y, z = sp.symbols("x y z", real=True)
    T = sp.sympify(MMS, locals=dict(x=x, y=y, z=z))
    k = 1 + x / 10
    f = -sum(sp.diff(k * sp.diff(T, v), v) for v in (x, y, z))
    faces = {"xmax": (1, 0, 0), "ymax": (0, 1, 0), "zmax": (0, 0, 1)}
    text = ""
    for face, n_out in faces.items():
        q = sp.simplify(k * sum(c * sp.diff(T, v) for c, v in zip(n_out, (x, y, z))))  # inward flux
        if flux_type == "flux":
            text += f'[boundary.{face}]\ntype = "flux"\nq = "{q}"\n'
        elif flux_type == "convection":  # h (T_inf - T) = q  ->  T_inf = T + q / h
            text += f'[boundary.{face}]\ntype = "convection"\nh = "5"\nT_inf = "{T + q / 5}"\n'
        else:  # eps sigma (T_amb^4 - T^4) = q with T + 300 in kelvin: shift the field by 300
            Tk = T + 300
            text += (
                f'[boundary.{face}]\ntype = "radiation"\nemissivity = "0.8"\n'
                f'T_amb = "(({Tk})**4 + ({q})/(0.8*{STEFAN_BOLTZMANN}))**0.25"\n'
            )
    shift = "300 + " if flux_type == "radiation" else ""
    text += f'[boundary.default]\ntype = "dirichlet"\nT = "{shift}{T}"\n[source]\nf = "{f}"\n'
    case = box_case(text, n=n, method=method, path="general", k="1 + x/10", steady=True)
    exact = sp.lambdify((x, y, z), sp.sympify(shift + "0") + T, "numpy")
    return case, exact


@pytest.mark.parametrize(
    "method, sigma, order, flux_type",
    [
        ("taylor2", 0.0, 2.0, "convection"),
        pytest.param("taylor2", 0.0, 2.0, "flux", marks=pytest.mark.slow),
        pytest.param("taylor2", 0.0, 2.0, "radiation", marks=pytest.mark.slow),
        ("cpsph", 0.1, 2.0, "convection"),
        pytest.param("cpsph", 0.1, 2.0, "flux", marks=pytest.mark.slow),
        pytest.param("cpsph", 0.1, 2.0, "radiation", marks=pytest.mark.slow),  # Newton: four splu of n = 17
    ],
)
def test_manufactured_steady_solutions_converge_at_the_scheme_order(method, sigma, order, flux_type):
    errors = []
    ns = (9, 13, 17)
    for n in ns:
        case, exact = mms_case(n, method, flux_type)
        r = cpsph.run(case.replace(sigma=sigma))
        errors.append(np.abs(r.fields[0] - exact(*r.x.T)).max())
    observed = math.log(errors[0] / errors[-1]) / math.log((ns[-1] - 1) / (ns[0] - 1))
    assert observed > order - 0.35, (errors, observed)


def test_two_pass_steady_state_without_the_blend_is_polluted():
    """A finding kept: the two-pass Laplacian is nearly blind to the lattice's checkerboard modes, so its
    steady operator is nearly singular and the truncation error near the faces is amplified into them
    (a transient run never excites them). The blend (sigma) removes the defect; taylor2 does not have it."""
    case, exact = mms_case(13, "cpsph", "flux")
    plain = np.abs(cpsph.run(case).fields[0] - exact(*make_particles(case).x.T)).max()
    blended = np.abs(cpsph.run(case.replace(sigma=0.1)).fields[0] - exact(*make_particles(case).x.T)).max()
    assert plain > 20 * blended


def test_steady_state_equals_a_long_transient_run():
    case = box_case(
        WALL.replace('"100"', '"100"'), n=7, method="taylor2", path="general", upper="[1, 0.5, 0.5]", steady=True
    )
    steady = cpsph.run(case)
    long = cpsph.run(case.replace(steady=False, integrator="rkc", t_end=40.0, outputs=(40.0,)))
    np.testing.assert_allclose(long.fields[-1], steady.fields[0], atol=1e-8 * 100)


SMOOTH_START = '[initial]\nT = "87.5 - 62.5*x + 20*cos(pi*x)"'


def test_balance_closes_in_transients_to_the_integrators_order():
    """E(t) - E(0) against the trapezoidal integral of the flows over the outputs: second order in the
    output spacing (the instantaneous balance closes to round-off by construction)."""
    case = box_case(WALL, n=7, method="cpsph", path="general", upper="[1, 0.5, 0.5]", extra=SMOOTH_START)
    misses = []
    for m in (10, 20):
        times = tuple(0.2 * (i + 1) / m for i in range(m))
        r = cpsph.run(case.replace(t_end=0.2, outputs=times, dt=0.2 / (4 * m)))
        E = np.array([rep["balance"]["stored"] for rep in r.reports])
        rate = np.array([rep["balance"]["boundary_flow"] + rep["balance"]["sources"] for rep in r.reports])
        for rep in r.reports:
            assert abs(rep["balance"]["stored_rate"] - rep["balance"]["boundary_flow"]) <= 1e-9 * abs(
                rep["balance"]["boundary_flow"]
            )
        dE = np.diff(E)
        integral = 0.5 * (rate[1:] + rate[:-1]) * np.diff(np.array(times))
        misses.append(np.abs(dE - integral).max() / np.abs(dE).max())
    assert misses[1] < misses[0] / 3.0, misses


def test_dt_auto_sees_a_stiff_convective_face():
    soft = box_case(WALL, n=9, method="cpsph", path="general", upper="[1, 0.5, 0.5]")
    stiff = box_case(WALL.replace('h = "10"', 'h = "1e5"'), n=9, method="cpsph", path="general", upper="[1, 0.5, 0.5]")
    a = cpsph.run(soft.replace(t_end=1e-6, outputs=(1e-6,)))
    b = cpsph.run(stiff.replace(t_end=1e-6, outputs=(1e-6,)))
    assert b.spectral_radius > 3 * a.spectral_radius


def test_radiation_steady_by_newton_matches_the_exact_1d_slab():
    """T = 300 on xmin, radiation to 1000 K on xmax (eps 0.9), k = 50, 1 m: the conducted flux equals the
    radiated one, k (T_s - 300) = eps sigma (1000^4 - T_s^4), solved here by bisection."""
    text = """
[boundary.cold]
faces = ["xmin"]
type = "dirichlet"
T = "300"
[boundary.hot]
faces = ["xmax"]
type = "radiation"
emissivity = "0.9"
T_amb = "1000"
[boundary.default]
type = "neumann"
"""
    case = box_case(text, n=9, method="taylor2", path="general", k="50", upper="[1, 0.5, 0.5]", steady=True)
    r = cpsph.run(case)
    lo, hi = 300.0, 1000.0
    for _ in range(200):
        mid = 0.5 * (lo + hi)
        lo, hi = (mid, hi) if 50 * (mid - 300) < 0.9 * STEFAN_BOLTZMANN * (1000**4 - mid**4) else (lo, mid)
    np.testing.assert_allclose(r.fields[0], 300 + (lo - 300) * r.x[:, 0], atol=1e-8)
    assert r.steady["newton_steps"] > 2
    flows = {e["region"]: e["flow"] for e in r.reports[0]["regions"]}
    assert flows["hot"] == pytest.approx(50 * (lo - 300) * 0.25, rel=1e-9)
    assert flows["cold"] == pytest.approx(-flows["hot"], rel=1e-9)


# ---- regions ----------------------------------------------------------------------------------------------


def test_regions_by_face_position_and_normal():
    text = """
[boundary.low]
faces = ["xmin", "xmax"]
where = "z < 0.5"
type = "flux"
q = "1"
[boundary.top]
where = "nz > 0.5"
type = "convection"
h = "2"
T_inf = "10"
[boundary.default]
type = "neumann"
"""
    case = box_case(text, n=9)
    pt = patches_of(case, make_particles(case))
    names = list(pt.names)
    low = pt.region == names.index("low")
    assert set(pt.face[low]) == {0, 1} and np.all(pt.normal[low, 0] != 0)
    # z in [0, 0.5] on each face: the row z = 0.5 (a lattice plane) is split in half (its particles' position alone
    # gave it wholly to default: z in [0, 0.4375])
    assert pt.area[low].sum() == pytest.approx(2 * 0.5 * 1.0)
    top = pt.region == names.index("top")
    assert set(pt.face[top]) == {5} and pt.area[top].sum() == pytest.approx(1.0)


@pytest.mark.parametrize(
    "boundary, field",
    [
        (
            '[boundary.a]\nfaces = ["xmin"]\nwhere = "z > 5"\ntype = "neumann"\n[boundary.default]\ntype = "neumann"',
            "boundary.a",
        ),
        (
            '[boundary.a]\nwhere = "x < 0.1"\ntype = "neumann"\n[boundary.b]\nfaces = ["xmin"]\ntype = "neumann"\n[boundary.default]\ntype = "neumann"',
            "boundary.b",
        ),
        ('[boundary.a]\nfaces = ["xmin"]\ntype = "neumann"', "boundary"),
        ('[boundary.a]\nfaces = ["front"]\ntype = "neumann"', "boundary.a.faces"),
        ('[boundary.default]\ntype = "convection"\nh = "-1"\nT_inf = "0"', "boundary.default.h"),
        ('[boundary.default]\ntype = "radiation"\nemissivity = "1.5"\nT_amb = "300"', "boundary.default.emissivity"),
        ('[boundary.default]\ntype = "radiation"\nemissivity = "-0.1"\nT_amb = "300"', "boundary.default.emissivity"),
        ('[boundary.default]\ntype = "convection"\nh = "1"\nT_inf = "1/(x-x)"', "boundary.default.T_inf"),
        ('[boundary.default]\ntype = "radiation"\nemissivity = "0.5"\nT_amb = "log(x - 2)"', "boundary.default.T_amb"),
        ('[boundary.default]\ntype = "convection"\nh = "10"', "boundary.default.T_inf"),
        ('[boundary.default]\ntype = "convection"\nh = "1"\nR_s = "1"\nT_inf = "0"', "boundary.default.R_s"),
        ('[boundary.default]\ntype = "flux"\nq = "1"\nT = "3"', "boundary.default.T"),
        ('[boundary.default]\ntype = "neumann"\nwhere = "x < 1"', "boundary.default"),
        ('[boundary.a]\nwhere = "x + 1"\ntype = "neumann"\n[boundary.default]\ntype = "neumann"', "boundary.a.where"),
        ('[boundary.default]\ntype = "convection"\nh = "1 - 2*x"\nT_inf = "0"', "boundary.default.h"),
    ],
)
def test_bad_regions_are_refused_naming_the_field(boundary, field):
    with pytest.raises(CaseError) as err:
        case = box_case(boundary)
        make_system(case, make_particles(case))
    assert err.value.field == field, str(err.value)
    assert "\n" not in str(err.value)


def test_cli_bad_region_is_one_line_and_exit_2(tmp_path, capsys):
    from cpsph.tools.cli import main

    path = tmp_path / "bad.toml"
    path.write_text(
        'name = "bad"\n[domain]\nshape = "box"\n[particles]\nn = 5\n'
        '[boundary.a]\nfaces = ["xmin"]\nwhere = "z > 5"\ntype = "neumann"\n[boundary.default]\ntype = "neumann"\n'
    )
    assert main(["run", str(path), "--quiet"]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and "boundary.a: selects no boundary particle" in err[0]


def test_reports_reach_the_summary_and_the_export(tmp_path):
    pytest.importorskip("meshio")
    from cpsph.runner.io import read_run, write_run

    case = box_case(WALL, n=7, method="cpsph", path="general", upper="[1, 0.5, 0.5]", t_end=0.01)
    r = cpsph.run(case)
    s = r.summary()
    assert [e["region"] for e in s["boundary"][0]["regions"]] == ["inside", "outside", "default"]
    assert set(s["boundary"][0]["balance"]) >= {"stored", "stored_rate", "boundary_flow", "sources", "imbalance"}
    paths = write_run(r, tmp_path)
    back = read_run(paths["xdmf"])
    data = back["point_data"][-1] if isinstance(back.get("point_data"), list) else None
    if data is None:
        import meshio

        with meshio.xdmf.TimeSeriesReader(str(paths["xdmf"])) as reader:
            reader.read_points_cells()
            _, data, _ = reader.read_data(0)
    assert {"region", "normal", "area", "flux"} <= set(data)
    assert data["normal"].shape == (len(r.x), 3)
    assert np.nansum(data["area"]) == pytest.approx(2 * (0.25 + 0.5 + 0.5))


def cylinder_mms_case(n, method, sigma):
    """The manufactured field on the cylinder (rings): a convective side, a flux top, a Dirichlet bottom."""
    import sympy as sp

    x, y, z = sp.symbols("x y z", real=True)
    T = sp.sympify(MMS, locals=dict(x=x, y=y, z=z))
    k = 1 + x / 10
    f = -sum(sp.diff(k * sp.diff(T, v), v) for v in (x, y, z))
    q_side = k * (x * sp.diff(T, x) + y * sp.diff(T, y))  # R = 1: n = (x, y, 0)
    text = (
        CYLINDER.format(name="cyl-mms")
        + f"""
n = {n}
[material]
k = "1 + x/10"
[source]
f = "{f}"
[boundary.side]
type = "convection"
h = "4"
T_inf = "{T + q_side / 4}"
[boundary.top]
type = "flux"
q = "{k * sp.diff(T, z)}"
[boundary.bottom]
type = "dirichlet"
T = "{T}"
[run]
method = "{method}"
sigma = {sigma}
steady = true
"""
    )
    return from_dict(tomllib.loads(text)), sp.lambdify((x, y, z), T, "numpy")


@pytest.mark.parametrize(
    "method, sigma, order", [("taylor2", 0.0, 2.0), pytest.param("cpsph", 0.1, 2.0, marks=pytest.mark.slow)]
)
def test_manufactured_steady_solution_on_the_cylinder(method, sigma, order):
    """Measured (max error, n = 9, 13, 17): taylor2 orders 2.11, 2.09; cpsph with sigma 0.1 1.78, 1.89."""
    ns, errors = (9, 13, 17), []
    for n in ns:
        case, exact = cylinder_mms_case(n, method, sigma)
        r = cpsph.run(case)
        errors.append(np.abs(r.fields[0] - exact(*r.x.T)).max())
    observed = math.log(errors[0] / errors[-1]) / math.log((ns[-1] - 1) / (ns[0] - 1))
    assert observed > order - 0.35, (errors, observed)


@pytest.mark.parametrize("jitter", [0.0, 0.2])
def test_krylov_steady_solves_equal_the_direct_one(monkeypatch, jitter):
    """GMRES with the lattice (separable) or the AMG preconditioner on the compact Laplacian (jittered
    particles, a face split between Dirichlet and convection) against splu of the same operator."""
    import cpsph.solve.steady as steady

    text = """
[boundary.held]
faces = ["xmin"]
where = "z < 0.5"
type = "dirichlet"
T = "10"
[boundary.cooled]
where = "nx < -0.5 and z >= 0.5"
type = "convection"
h = "10"
T_inf = "0"
[boundary.default]
type = "neumann"
[source]
f = "1 + x"
"""
    case = box_case(text, n=9, method="taylor2", path="general", steady=True)
    case = case.replace(jitter=jitter)
    direct = cpsph.run(case)
    monkeypatch.setattr(steady, "DIRECT_MAX", 0)
    krylov = cpsph.run(case)
    assert direct.steady["solver"] == "splu" and krylov.steady["solver"].startswith("gmres")
    np.testing.assert_allclose(krylov.fields[0], direct.fields[0], atol=1e-6 * np.abs(direct.fields[0]).max())


def test_cli_steady_flag(capsys):
    import json

    from cpsph.tools.cli import main

    assert main(["run", "steady-block", "--n", "9", "--steady", "--json", "--quiet"]) == 0
    summary = json.loads(capsys.readouterr().out.strip().splitlines()[-1])
    assert summary["steady"]["solver"] == "splu" and summary["outputs"][0]["max_abs_error"] < 1e-9
    flows = {r["region"]: r["flow"] for r in summary["boundary"][0]["regions"]}
    assert flows["held"] == pytest.approx(-16 / 11, rel=1e-9) and flows["cooled"] == pytest.approx(5 / 11, rel=1e-9)


def test_sph_with_flux_faces_takes_the_general_path_by_itself():
    case = box_case(WALL, n=13, method="sph", upper="[1, 0.5, 0.5]")
    system = make_system(case, make_particles(case))
    assert system.path == "general" and "volumes" in system.path_reason
