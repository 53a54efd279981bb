"""The conservative scheme with material regions and a tensor k (cpsph.discretise.crossings,
cpsph.discretise.conservative): the interface patch test wherever the interface falls, conservation on a
two-material part, a tensor k's patch test and order, the issue's two-box part and notebook 08's wall. The
numbers measured are in docs/materials.md ("The conservative scheme across interfaces")."""

import json
import sys
import tomllib
from pathlib import Path

import numpy as np
import pytest

import cpsph
from cpsph.discretise.particles import make_particles
from cpsph.discretise.patches import quadrature_volumes
from cpsph.problem.case import from_dict
from cpsph.system import make_system

ROOT = Path(__file__).resolve().parents[1]
B = (2.0, -1.0, 3.0)  # the gradient on the default material's side
C = 0.37  # the interface, between the lattice planes at n = 11 (0.3, 0.4)


def piecewise(kA, kB, c=C):
    """(T text, T at points): linear on each side of x = c with T and k dT/dx continuous."""
    bx, by, bz = B
    bxB = bx * kA / kB
    TA = f"(1 + {bx}*x + {by}*y + {bz}*z)"
    TB = f"(1 + {bx * c!r} + {bxB!r}*(x - {c}) + {by}*y + {bz}*z)"

    def at(x):
        left = 1 + bx * x[:, 0] + by * x[:, 1] + bz * x[:, 2]
        right = 1 + bx * c + bxB * (x[:, 0] - c) + by * x[:, 1] + bz * x[:, 2]
        return np.where(x[:, 0] <= c, left, right)

    return f"where(x <= {c}, {TA}, {TB})", TA, TB, at


def interface_doc(n, kA, kB, faces, region="where"):
    """The unit cube, material B beyond x = C (a where region or a box), the piecewise-linear field's data on
    every face: held all round, or flux faces (y, z) and convective faces (x) only (no held particle)."""
    T, TA, TB, _ = piecewise(kA, kB)
    bx, by, bz = B
    select = {"where": f"x > {C}"} if region == "where" else {"box": [[C, -1, -1], [2, 2, 2]]}
    doc = {
        "name": "interface",
        "particles": {"n": n},
        "material": {"k": str(kA), "rho": "1", "c": "1", "B": {**select, "k": str(kB)}},
        "initial": {"T": "0"},
        "run": {"method": "conservative", "steady": True},
    }
    if faces == "held":
        doc["boundary"] = {"default": {"type": "dirichlet", "T": T}}
    else:
        k = f"where(x < {C - 1e-12!r}, {kA}, {kB})"  # a particle on the plane is B's (a box is closed)
        h = 10.0
        doc["boundary"] = {  # q_in = k grad T . n_out
            "xmin": {"faces": ["xmin"], "type": "convection", "h": str(h), "T_inf": f"{TA} - {kA * bx / h!r}"},
            "xmax": {"faces": ["xmax"], "type": "convection", "h": str(h), "T_inf": f"{TB} + {kA * bx / h!r}"},
            "ymin": {"faces": ["ymin"], "type": "flux", "q": f"-{k}*({by})"},
            "ymax": {"faces": ["ymax"], "type": "flux", "q": f"{k}*({by})"},
            "zmin": {"faces": ["zmin"], "type": "flux", "q": f"-{k}*({bz})"},
            "zmax": {"faces": ["zmax"], "type": "flux", "q": f"{k}*({bz})"},
        }
    return doc


# ------------------------------------------------------------------------------------------ patch tests


@pytest.mark.parametrize("faces", ["held", "flux"])
@pytest.mark.parametrize("kA,kB", [(1.0, 1000.0), pytest.param(1.0, 0.001, marks=pytest.mark.slow), (1.0, 10.0)])
def test_the_interface_patch_test_between_lattice_planes(kA, kB, faces):
    """The piecewise-linear field of continuous flux across x = 0.37 (0.7 of a spacing past the plane at 0.3,
    n = 11) is the steady state to round-off, at contrasts up to 1:1000 either way, held all round or with
    flux and convective faces only (no held particle: the null space of B^T is the layers' piecewise
    translations). Measured max errors 1.6e-10 (1:1000) and 1.9e-7 (1000:1, of T up to 1265: the where
    region's 1e-9 d0 tolerance times the contrast)."""
    r = cpsph.run(from_dict(interface_doc(11, kA, kB, faces)))
    assert r.status == "ok"
    exact = piecewise(kA, kB)[3](r.x)
    assert np.abs(r.fields[-1] - exact).max() <= 1e-9 * np.abs(exact).max() * max(kA / kB, 1.0)
    if faces == "flux":  # held all round, the flows sum to round-off and the relative defect means nothing
        balance = r.reports[-1]["balance"]
        assert abs(balance["defect"]) < 1e-10 and abs(balance["imbalance"]) < 1e-10, balance


def test_the_interface_patch_test_on_a_box_region():
    """A box region's face gives the crossings its own normal: the same field, exact."""
    r = cpsph.run(from_dict(interface_doc(11, 1.0, 1000.0, "flux", region="box")))
    assert r.status == "ok"
    exact = piecewise(1.0, 1000.0)[3](r.x)
    assert np.abs(r.fields[-1] - exact).max() < 1e-8


# ------------------------------------------------------------------------------------------ conservation


@pytest.mark.parametrize("integrator", ["euler", pytest.param("bdf2", marks=pytest.mark.slow)])  # 12 s: budget
def test_an_insulated_two_material_part_keeps_its_heat(integrator):
    """Insulated all round, no source, k 1 and 50 (rho c 1 and 3) across x = 0.37: the total heat
    sum V rho c T is constant to 1e-12 of itself over 1,000 steps, forward Euler on the semi-discrete system
    and bdf2 through the runner (measured 2e-15 and 4e-15)."""
    doc = {
        "name": "insulated",
        "particles": {"n": 9},
        "material": {"k": "1", "rho": "1", "c": "1", "B": {"where": f"x > {C}", "k": "50", "c": "3"}},
        "initial": {"T": "1 + x + sin(3*y)*z"},
        "boundary": {"default": {"type": "neumann"}},
        "run": {"method": "conservative", "t_end": 1.0},
    }
    case = from_dict(doc)
    p = make_particles(case)
    s = make_system(case, p)
    w = quadrature_volumes(case, p) * s.rho_c
    T = case.T0.fn(p.x[:, 0], p.x[:, 1], p.x[:, 2]) + 0 * p.x[:, 0]
    E0 = float(np.dot(w, T))
    if integrator == "euler":
        dt = 0.2 * p.d0**2 / 50.0 / 3.0
        out = np.zeros(s.N)
        for m in range(1000):
            s.rhs(T, m * dt, out)
            T = T + dt * out
        E1 = float(np.dot(w, T))
        assert np.abs(T - T.mean()).max() > 1e-3  # the field still moves
    else:
        r = cpsph.run(case.replace(integrator="bdf2", dt=1e-3, t_end=1.0, outputs=(1.0,)))
        assert r.status == "ok" and r.steps == 1000
        E1 = float(np.dot(w, r.fields[-1]))
    assert abs(E1 - E0) <= 1e-12 * abs(E0), (E0, E1)


# ------------------------------------------------------------------------------------------ a tensor k


sys.path.insert(0, str(Path(__file__).parent))
from test_anisotropic import ALL_DIRICHLET, MIXED, ROTATED, SINES, _linear_doc, manufactured_doc  # noqa: E402


@pytest.mark.parametrize("faces", [ALL_DIRICHLET, MIXED], ids=["dirichlet", "mixed"])
@pytest.mark.parametrize("shape", ["diagonal", "full"])  # full-mixed takes 6-9 s: still in the default suite
def test_a_tensor_k_passes_the_patch_test(shape, faces):
    """F(T) = 0 for the linear field with the conormal data (measured 5e-17 to 6e-16 of T / d0^2)."""
    doc, a = _linear_doc(shape, faces, method="conservative")
    case = from_dict(doc)
    p = make_particles(case)
    s = make_system(case, p)
    out = np.zeros(s.N)
    s.rhs(300 + p.x @ a, 0.0, out)
    assert np.abs(out[s.free]).max() < 1e-12 * 300 / p.d0**2


def test_a_rotated_orthotropic_tensor_converges_at_second_order():
    """K = R diag(10, 1, 0.1) R^T: max error at t = 0.02 measured 0.042, 0.018 at n = 9, 13 (order 2.09;
    0.0099 at n = 17, 2.08), five times below cpsph's 0.202, 0.087 on the same case."""
    errors, spacings = [], []
    for n in (9, 13):
        doc = manufactured_doc(ROTATED, SINES, n, 0.02)
        doc["run"]["method"] = "conservative"
        r = cpsph.run(from_dict(doc))
        assert r.status == "ok"
        errors.append(r.errors[-1]["max_abs_error"])
        spacings.append(r.d0)
    order = np.log(errors[0] / errors[1]) / np.log(spacings[0] / spacings[1])
    assert order >= 1.8 and errors[1] < 0.025, (errors, order)


# ------------------------------------------------------------------------------------------ parts


from test_interface_spacing import flows, two_boxes  # noqa: E402


@pytest.mark.parametrize("n", [16, pytest.param(20, marks=pytest.mark.slow)])
def test_the_two_box_part_has_no_spacing_where_the_interface_stops_counting(n):
    """The issue's two-box part (insulation where x < 0.1, not on a lattice plane at n = 16 or 20): the
    flow is 6.2076, 6.2111, 6.2083, 6.2107, 6.2120 W at n = 16, 20, 25, 30, 36 (within 0.07% of each
    other; taylor2 5.73 to 6.02 over n = 16 to 50); the defect is round-off."""
    flow, _, defect = flows(cpsph.run(two_boxes(n, method="conservative")))
    assert abs(flow / 6.212 - 1) < 0.002 and abs(defect) < 1e-10, (flow, defect)


def _wall(spacing, method):
    source = (ROOT / "notebooks" / "08_bracket_wall.py").read_text()
    doc = tomllib.loads(source.split('CASE_TOML = """')[1].split('"""')[0])
    doc = json.loads(json.dumps(doc))
    doc["particles"] = {"spacing": spacing}
    doc["run"]["method"] = method
    return from_dict(doc)


@pytest.mark.parametrize(
    "spacing,inside_tol",
    [pytest.param(0.02, 0.04, marks=pytest.mark.slow), pytest.param(0.01, 0.01, marks=pytest.mark.slow)],
    ids=["2cm", "1cm"],
)  # 2 cm is also bounded in tests/test_notebooks.py (notebook 08 at tiny runs it), so both under slow
def test_notebook_08s_wall(spacing, inside_tol):
    """Notebook 08's steel bar through the insulation (k 50 in k 0.035, convective faces only) against FEM Q2
    on the aligned mesh. Measured, inside / sun / outside flows (W): at 0.02 m 1.7884, -0.4139, -1.3746
    against Q2's 1.8584, -0.4045, -1.4539 (-3.8%, +2.3%, -5.5%: the bar is two spacings wide; FEM Q1's
    inside +2.9% there); at 0.01 m 1.8458, -0.4094, -1.4364 against 1.8528, -0.4050, -1.4478 (-0.4%,
    +1.1%, -0.8%; 143 s with other jobs running, 116 s of it the weights). No particle outside the fluids'
    range [-5, 20] C (-4.082 to 14.259, -4.143 to 14.073; Q2 -4.069 to 14.043); the defect is round-off.
    Before the pairs along the bar's faces took the faces' mean conductance (cpsph.discretise.crossings,
    ALONGSIDE) the 0.01 m flow was 1.9254 (+3.9%); with the first moments on every row (no held face), 1.8609
    (+0.4%), -0.4145, -1.4464."""
    pytest.importorskip("skfem")
    from cpsph.fem.case import solve_case_steady

    r = cpsph.run(_wall(spacing, "conservative"))
    assert r.status == "ok"
    regions = {g["region"]: g for g in r.reports[-1]["regions"]}
    solver = "direct" if spacing >= 0.02 else "amg"
    q2 = solve_case_steady(_wall(spacing, "taylor2"), order=2, solver=solver).regions
    assert abs(regions["inside"]["flow"] / q2["inside"].flow - 1) < inside_tol
    for name in ("sun", "outside"):
        assert abs(regions[name]["flow"] / q2[name].flow - 1) < 0.06
    assert -5.0 <= r.fields[-1].min() and r.fields[-1].max() <= 20.0
    assert abs(r.reports[-1]["balance"]["defect"]) < 1e-10
