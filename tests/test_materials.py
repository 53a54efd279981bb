"""Materials by region with sharp interfaces (docs/materials.md): the interface patch test, the three-layer
wall and the two-layer slab against their exact solutions, manufactured solutions across an interface,
energy conservation, the per-material reports and export, MPI, and bad input."""

import subprocess
import sys

import numpy as np
import pytest
import sympy as sp

from cpsph.discretise.particles import make_particles
from cpsph.errors import CaseError
from cpsph.problem.case import from_dict, load_case
from cpsph.problem.layered import wall_steady
from cpsph.runner.solver import run
from cpsph.system import make_system

CONSISTENT = [("taylor2", 0.0), ("taylor4", 0.0), ("cpsph", 0.0), ("cpsph", 0.2), ("fo-ssph", 0.0)]


def two_materials(axis: int, ratio: float, method="taylor2", sigma=0.0, n=9, boundary=None, **run):
    """A unit cube, k = 1 below the plane {axis} = 0.5 (the region "low", a box) and ``ratio`` above it, and
    the field linear on each side with the flux continuous across: the interface patch test's data."""
    v = "xyz"[axis]
    t = [a for a in "xyz" if a != v]
    g_low, g_high = 1.0, 1.0 / ratio  # k grad T . n continuous: 1 * 1 = ratio * (1 / ratio)
    T_low = f"1 + {g_low}*({v} - 0.5) + 0.3*{t[0]} - 0.2*{t[1]}"
    T_high = f"1 + {g_high}*({v} - 0.5) + 0.3*{t[0]} - 0.2*{t[1]}"
    T = f"where({v} <= 0.5, {T_low}, {T_high})"
    upper = [1.0, 1.0, 1.0]
    upper[axis] = 0.5
    doc = {
        "particles": {"n": n},
        "material": {"name": "high", "k": str(ratio), "low": {"box": [[0, 0, 0], upper], "k": "1"}},
        "boundary": boundary or {"default": {"type": "dirichlet", "T": T}},
        "exact": {"T": T},
        "run": {"method": method, "sigma": sigma, "path": "general", **run},
    }
    return from_dict(doc)


def residual(case):
    """max |F| of the exact field on the case's particles, relative to k_max max|T| / (rho c d0^2)."""
    p = make_particles(case)
    system = make_system(case, p)
    T = case.exact.fn(p.x[:, 0], p.x[:, 1], p.x[:, 2], 0.0)
    out = np.zeros(system.N)
    system.rhs(T, 0.0, out)
    k_max = max(float(m.k.sym) for m in (case.default_material, *case.materials))
    return np.abs(out).max() / (k_max * np.abs(T).max() / p.d0**2), system


@pytest.mark.parametrize("ratio", [1, 10, 100])
@pytest.mark.parametrize("axis", [0, 1, 2])
@pytest.mark.parametrize("method,sigma", CONSISTENT)
def test_interface_patch_test(method, sigma, axis, ratio):
    """A field linear on each side of a plane interface with continuous flux is a steady state to round-off,
    at contrasts 1:1, 1:10 and 1:100 across x, y and z interfaces."""
    rel, system = residual(two_materials(axis, ratio, method, sigma))
    assert rel < 1e-13
    assert system.interfaces.unextended == 0 and system.interfaces.off_plane == 0


@pytest.mark.parametrize("method,sigma", [("taylor2", 0.0), ("cpsph", 0.2)])
def test_interface_patch_test_with_a_convective_face_across_it(method, sigma):
    """The interface meets a convective face (ymax) and zero-flux faces; the fluid temperature is derived
    from the field on each side (q_in = k dT/dy differs by side)."""
    h = 7.0
    T_inf = "where(x <= 0.5, 1 + (x - 0.5) - 0.2*y + 1*(-0.2)/7, 1 + 0.1*(x - 0.5) - 0.2*y + 10*(-0.2)/7)"
    T = "where(x <= 0.5, 1 + (x - 0.5) - 0.2*y, 1 + 0.1*(x - 0.5) - 0.2*y)"
    boundary = {
        "ends": {"faces": ["xmin", "xmax", "ymin"], "type": "dirichlet", "T": T},
        "side": {"faces": ["ymax"], "type": "convection", "h": str(h), "T_inf": T_inf},
        "default": {"type": "neumann"},
    }
    case = two_materials(0, 10, method, sigma, boundary=boundary)
    case = case.replace(exact=case.boundary["ends"].T)
    rel, _ = residual(case)
    assert rel < 1e-13


def test_traditional_sph_fails_the_interface_patch_test():
    """sph's Brookshaw Laplacian is not exact for linear fields near faces: it fails with or without an
    interface (kept as a finding; measured 1.74, 6.97, 59.2 absolute at 1:1, 1:10, 1:100, n = 9)."""
    rel, _ = residual(two_materials(0, 10, "sph"))
    assert rel > 1e-4


@pytest.mark.parametrize("method,sigma", [("taylor2", 0.0), ("cpsph", 0.1), ("taylor4", 0.0)])
@pytest.mark.parametrize("n", [13, 49, 21])
def test_three_layer_wall_is_exact(method, sigma, n):
    """Brick 0.10 m (k 1.0), insulation 0.05 m (0.04), concrete 0.15 m (0.7) between h = 20 to 0 C and
    h = 5 to 20 C: the heat flow per m^2 and both surface temperatures to round-off, at 2 and at 8 spacings
    across the insulation (n = 13, 49) and on a lattice whose spacing does not divide the layers (n = 21:
    the layers' faces become lattice planes)."""
    case = load_case("three-layer-wall", n=n, method=method, sigma=sigma)
    d0 = 0.3 / (n - 1)
    case = case.replace(domain=type(case.domain)((0, 0, 0), (0.3, 2 * d0, 2 * d0)))
    exact = wall_steady([1.0, 0.04, 0.7], [0.10, 0.05, 0.15], h_left=20, T_left=0, h_right=5, T_right=20)
    result = run(case)
    area = (2 * d0) ** 2
    regions = {r["region"]: r for r in result.reports[-1]["regions"]}
    q = -exact.q  # exact.q runs in +x, from the outside (x = 0) inwards; the heat flows outwards
    assert regions["inside"]["flow"] / area == pytest.approx(q, rel=1e-11)
    assert -regions["outside"]["flow"] / area == pytest.approx(q, rel=1e-11)
    assert regions["outside"]["T_min"] == pytest.approx(exact.T_interfaces[0], rel=1e-11)
    assert regions["outside"]["T_max"] == pytest.approx(exact.T_interfaces[0], rel=1e-11)
    assert regions["inside"]["T_mean"] == pytest.approx(exact.T_interfaces[-1], rel=1e-12)
    assert result.errors[-1]["max_abs_error"] < 1e-10


@pytest.mark.parametrize("method,sigma", [("taylor2", 0.0), ("cpsph", 0.1)])
def test_a_layer_one_interval_thick_at_a_convective_face_is_exact(method, sigma):
    """0.28 m of insulation (k 0.035) and 0.02 m of render (0.8) at a spacing of 0.02 m: the render is one
    interval, its face row has two lattice levels on its side and the interface row sees the face's flux in
    both materials' views (the flux is shared across a parallel interface; taylor2 lost 8.9 % before)."""
    W = 0.04
    doc = {
        "particles": {"spacing": 0.02},
        "domain": {"upper": [0.3, W, W]},
        "material": {"name": "insulation", "k": "0.035", "render": {"box": [[0.28, 0, 0], [0.3, W, W]], "k": "0.8"}},
        "boundary": {
            "inside": {"type": "convection", "faces": ["xmin"], "h": "7.7", "T_inf": "20"},
            "outside": {"type": "convection", "faces": ["xmax"], "h": "25", "T_inf": "-5"},
            "default": {"type": "neumann"},
        },
        "run": {"method": method, "sigma": sigma, "steady": True},
    }
    report = run(from_dict(doc)).reports[-1]
    exact = wall_steady([0.035, 0.8], [0.28, 0.02], h_left=7.7, T_left=20, h_right=25, T_right=-5)
    regions = {r["region"]: r for r in report["regions"]}
    assert regions["outside"]["T_mean"] == pytest.approx(exact.T_interfaces[-1], rel=1e-12)
    assert regions["inside"]["flow"] / W**2 == pytest.approx(exact.q, rel=1e-11)  # left to right: inwards
    assert abs(report["balance"]["defect"]) < 1e-12


def test_three_layer_wall_materials_report():
    """Per material: the exact volume and the exact stored heat (T is linear in each layer, so the
    trapezoidal rule with each interface particle's cell split between its two materials is exact)."""
    case = load_case("three-layer-wall")
    result = run(case)
    exact = wall_steady([1.0, 0.04, 0.7], [0.10, 0.05, 0.15], h_left=20, T_left=0, h_right=5, T_right=20)
    area = 0.05 * 0.05
    rho_c = {"brick": 1800 * 840, "insulation": 30 * 1400, "concrete": 2300 * 880}
    planes = exact.interfaces
    for layer, m in enumerate(result.reports[-1]["materials"]):
        a, b = planes[layer], planes[layer + 1]
        Ta, Tb = exact.T_interfaces[layer], exact.T_interfaces[layer + 1]
        assert m["material"] == ("brick", "insulation", "concrete")[layer]
        assert m["volume"] == pytest.approx((b - a) * area, rel=1e-12)
        assert m["stored"] == pytest.approx(rho_c[m["material"]] * area * (b - a) * 0.5 * (Ta + Tb), rel=1e-11)
        assert m["T_min"] == pytest.approx(Ta, rel=1e-11) and m["T_max"] == pytest.approx(Tb, rel=1e-11)


def slab_case(n, method="taylor2", sigma=0.0):
    """Two layers along z (k 1, rho c 1 below z = 0.5; k 0.1, rho c 3 above), T = 1 held at z = 0 and
    convection h = 2 to 0 at z = 1, from T0 = 0: the exact layered series (reference layered-1d)."""
    doc = {
        "particles": {"n": n},
        "domain": {"upper": [0.25, 0.25, 1.0]},
        "material": {"name": "B", "k": "0.1", "rho": "3", "A": {"box": [[0, 0, 0], [0.25, 0.25, 0.5]], "k": "1"}},
        "boundary": {
            "left": {"faces": ["zmin"], "type": "dirichlet", "T": "1"},
            "right": {"faces": ["zmax"], "type": "convection", "h": "2", "T_inf": "0"},
            "default": {"type": "neumann"},
        },
        "exact": {"T": "layered-1d"},
        "run": {"method": method, "sigma": sigma, "t_end": 1.0, "outputs": [0.2, 1.0], "dt": 0.002},
    }
    return from_dict(doc)


def test_two_layer_slab_warms_up_as_the_exact_series():
    """The transient warm-up against the exact series (the layered eigenvalues): taylor2 at n = 9, 17
    (dt = 0.002; measured max errors at t = 1: 1.09e-2, 2.01e-3 and 4.9e-4 at n = 33, orders 2.4, 2.0; at
    t = 0.2, where the start's jump at the held face still shows: 2.0e-2, 7.3e-3, 2.2e-3)."""
    errors = [run(slab_case(n)).errors for n in (9, 17)]
    late = [e[-1]["max_abs_error"] for e in errors]
    assert late[1] < 2.5e-3 and late[0] / late[1] > 4
    assert errors[1][0]["max_abs_error"] < 1e-2


def _manufactured(r):
    """T = c(y, z) + g(x) s(y, z) with g piecewise so that k T_x is continuous at x = 0.5 (k = 1 | r),
    curved along and across the interface; the source f = -div(k grad T) jumps with k."""
    x, y, z = sp.symbols("x y z")
    c = sp.cos(y + z / 2)
    s = 1 + sp.sin(sp.pi * y) * sp.cos(sp.pi * z / 2) / 2
    u = x - sp.Rational(1, 2)
    T_low, T_high = c + (u + u**2) * s, c + (u / r + 2 * u**2) * s
    f_low = -sum(sp.diff(T_low, v, 2) for v in (x, y, z))
    f_high = -r * sum(sp.diff(T_high, v, 2) for v in (x, y, z))
    return f"where(x <= 0.5, {T_low}, {T_high})", f"where(x <= 0.5, {f_low}, {f_high})"


def manufactured_case(n, r, method, sigma=0.0):
    T, f = _manufactured(r)
    doc = {
        "particles": {"n": n},
        "material": {"k": str(r), "A": {"box": [[0, 0, 0], [0.5, 1, 1]], "k": "1"}},
        "source": {"f": f},
        "boundary": {"default": {"type": "dirichlet", "T": T}},
        "exact": {"T": T},
        "run": {"method": method, "sigma": sigma, "steady": True},
    }
    return from_dict(doc)


def _orders(method, sigma, r, ns=(9, 13, 17)):
    errors = np.array([run(manufactured_case(n, r, method, sigma)).errors[-1]["max_abs_error"] for n in ns])
    h = 1.0 / (np.array(ns) - 1)
    return np.log(errors[1:] / errors[:-1]) / np.log(h[1:] / h[:-1]), errors


@pytest.mark.parametrize("r", [10, 100])
def test_taylor2_keeps_its_order_across_an_interface(r):
    """Curved on both sides and along the interface: taylor2 converges at order 2 whatever the contrast
    (measured at 1:10 and 1:100, n = 9/13/17/21: 2.02, 1.97, 2.00; the error nearly that of 1:1)."""
    orders, errors = _orders("taylor2", 0.0, r)
    assert orders.min() > 1.9
    assert errors[-1] < 1.2e-3


def test_a_jump_in_the_expression_of_one_material_does_not_converge():
    """The same solution with k = where(x <= 0.5, 1, 10) on one material (no region): the fit mixes the two
    sides' gradients and the error stays (measured 0.141, 0.150 at n = 9, 13; regions: 3.6e-3, 1.6e-3)."""
    T, f = _manufactured(10)
    errors = []
    for n in (9, 13):
        doc = {
            "particles": {"n": n},
            "material": {"k": "where(x <= 0.5, 1, 10)"},
            "source": {"f": f},
            "boundary": {"default": {"type": "dirichlet", "T": T}},
            "exact": {"T": T},
            "run": {"method": "taylor2", "steady": True},
        }
        errors.append(run(from_dict(doc)).errors[-1]["max_abs_error"])
    assert min(errors) > 0.1 and errors[1] > 0.9 * errors[0]


@pytest.mark.slow
def test_cpsph_across_an_interface_converges_more_slowly():
    """cpsph with the blend: measured orders 1.68, 1.73, 1.80 at 1:10 (1.98 at 1:1) and an error that grows
    with the contrast (its flux error on the conductive side is felt by the resistive side)."""
    orders, _ = _orders("cpsph", 0.1, 10)
    assert orders.min() > 1.6


@pytest.mark.parametrize("method,sigma,bound", [("taylor2", 0.0, 2e-4), ("cpsph", 0.1, 2e-4)])
def test_heat_is_conserved_with_insulated_faces(method, sigma, bound):
    """A conductive block round a resistive core (k 10 | 0.5, rho c 3 | 1.5), every face insulated, no
    source: the heat over all materials stays constant to the scheme's conservation error (the operators
    are not symmetric). Measured drift to t = 0.2 at n = 13: taylor2 6.3e-5, cpsph + sigma 0.1 5.2e-5
    (n = 9: 1.1e-4, 6.5e-4; n = 17: 4.0e-5, 1.2e-5)."""
    doc = {
        "particles": {"n": 13},
        "material": {
            "k": "10",
            "rho": "2",
            "c": "1.5",
            "core": {"box": [[0.25, 0.25, 0.25], [0.75, 0.75, 0.75]], "k": "0.5", "rho": "1"},
        },
        "initial": {"T": "1 + x + 2*y*y - z"},
        "boundary": {"default": {"type": "neumann"}},
        "run": {"method": method, "sigma": sigma, "t_end": 0.2, "outputs": [0.1, 0.2]},
    }
    result = run(from_dict(doc))
    E = [sum(m["stored"] for m in rep["materials"]) for rep in result.reports]
    drift = max(abs(e - E[0]) for e in E) / E[0]
    assert drift < bound
    assert {m["material"] for m in result.reports[0]["materials"]} == {"default", "core"}


def test_export_names_each_particles_material(tmp_path):
    from cpsph.tools.cli import main

    assert main(["run", "three-layer-wall", "--out", str(tmp_path), "--quiet"]) == 0
    import h5py

    with h5py.File(tmp_path / "three-layer-wall-0000.h5") as f:
        material = np.array(f["material"])
    with h5py.File(tmp_path / "three-layer-wall.h5") as f:
        x = np.array(f["points"])
    assert set(material) == {0, 1, 2}
    assert np.all(material[x[:, 0] < 0.099] == 0) and np.all(material[x[:, 0] > 0.151] == 2)
    assert "material" in (tmp_path / "three-layer-wall.xdmf").read_text()


@pytest.mark.parametrize("method", ["taylor2", pytest.param("cpsph", marks=pytest.mark.slow)])
def test_materials_under_mpi_equal_serial(tmp_path, method):
    """Two ranks give the same field and flows as one process on a two-material case (a bar through a
    block, its edges included), the walks' points found in each rank's halo."""
    from test_mpi import MPIEXEC, assert_equal_serial

    if MPIEXEC is None:
        pytest.skip("no mpiexec")
    text = (
        'name = "mpi-materials"\n[particles]\nn = 11\n[material]\nk = "2"\n[material.core]\n'
        'box = [[0.3, 0.3, 0], [0.7, 0.7, 1]]\nk = "0.2"\nrho = "3"\n[initial]\nT = "300 + 10*x"\n'
        '[boundary.hot]\nfaces = ["xmin"]\ntype = "dirichlet"\nT = "320"\n[boundary.cool]\nfaces = ["xmax"]\n'
        'type = "convection"\nh = "20"\nT_inf = "290"\n[boundary.default]\ntype = "neumann"\n'
    )
    assert_equal_serial(tmp_path, "mpi-materials", text, method)


BAD = [
    ({"a": {"box": [[2, 0, 0], [3, 1, 1]]}}, "material.a.box", "outside the domain"),
    ({"a": {"box": [[0, 0, 0], [1, 1]]}}, "material.a.box", "must be"),
    ({"a": {"box": [[0.5, 0, 0], [0.2, 1, 1]]}}, "material.a.box", "must exceed"),
    ({"a": {"k": "2"}}, "material.a", "selects nothing"),
    ({"a": {"where": "x + 1"}}, "material.a.where", "not a condition"),
    ({"a": {"where": "x < 0.5", "color": "red"}}, "material.a.color", "unknown key"),
    ({"colour": 3}, "material.colour", "unknown key"),
    ({"name": "a", "a": {"where": "x < 0.5"}}, "material.a", "named 'a' already"),
]


@pytest.mark.parametrize("table,field,words", BAD)
def test_bad_material_tables_are_refused_naming_the_field(table, field, words):
    doc = {"particles": {"n": 5}, "material": table, "boundary": {"default": {"type": "neumann"}}}
    with pytest.raises(CaseError) as err:
        run(from_dict(doc))
    assert err.value.field == field and words in str(err.value)


@pytest.mark.parametrize(
    "region,field,words",
    [
        ({"box": [[0, 0, 0], [0.5, 1, 1]], "rho": "-1"}, "material.a.rho", "> 0"),
        ({"box": [[0, 0, 0], [0.5, 1, 1]], "c": "0"}, "material.a.c", "> 0"),
        ({"box": [[0, 0, 0], [0.5, 1, 1]], "k": "x - 0.25"}, "material.a.k", "> 0"),
        ({"where": "x > 0.4 and x < 0.45"}, "material.a", "holds no particle"),
    ],
)
def test_bad_material_values_are_refused_on_the_particles(region, field, words):
    doc = {"particles": {"n": 5}, "material": {"a": region}, "boundary": {"default": {"type": "neumann"}}}
    with pytest.raises(CaseError) as err:
        run(from_dict(doc))
    assert err.value.field == field and words in str(err.value)


def test_a_region_behind_an_earlier_one_is_refused():
    doc = {
        "particles": {"n": 5},
        "material": {"a": {"box": [[0, 0, 0], [1, 1, 1]]}, "b": {"box": [[0, 0, 0], [0.5, 1, 1]]}},
        "boundary": {"default": {"type": "neumann"}},
    }
    with pytest.raises(CaseError) as err:
        run(from_dict(doc))
    assert err.value.field == "material.b" and "listed before it" in str(err.value)


def test_cli_bad_material_is_one_line_and_exit_2(tmp_path):
    path = tmp_path / "bad.toml"
    path.write_text('[particles]\nn = 5\n[material.a]\nbox = [[0, 0, 0], [0.5, 1, 1]]\nk = "-1"\n'
                    '[boundary.default]\ntype = "neumann"\n')  # fmt: skip
    proc = subprocess.run(
        [sys.executable, "-m", "cpsph", "run", str(path), "--quiet"], capture_output=True, text=True, timeout=120
    )
    assert proc.returncode == 2
    lines = proc.stderr.strip().splitlines()
    assert len(lines) == 1 and lines[0].startswith("cpsph: error: material.a.k:")
