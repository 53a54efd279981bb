"""The conservative scheme on a box lattice of one constant k: the dual cells' two-point fluxes
(cpsph.discretise.cell_fluxes, cpsph.system.conservative.on_cells; docs/method.md section 8c).

What is asserted: every moment condition met with no solve, every coupling positive (an M-matrix: the
maximum principle), symmetry, the patch test with every face type, conservation, second order in the field
and in every region's flow (the held ones included, where held faces meet at an edge), and which cases take
the cells. The measured tables are in the docstrings; ``python tests/test_cell_fluxes.py`` prints them.
"""

from __future__ import annotations

import numpy as np
import pytest
import sympy as sp
import test_conservative_orders as orders
from test_anisotropic import ALL_DIRICHLET, _linear_doc
from test_anisotropic import MIXED as ANISOTROPIC_MIXED
from test_conservative import build, heat, march, patch_residual

import cpsph
from cpsph.discretise.patches import quadrature_volumes
from cpsph.problem.case import from_dict
from cpsph.system import conservative as scheme_module
from cpsph.system.general import operator_matrix

BOX = {"shape": "box", "lower": [0, 0, 0], "upper": [1, 1, 1]}
X, Y, Z, T_EXACT = orders.X, orders.Y, orders.Z, orders.T_EXACT  # the orders file's solution and its data
K = 2.0
FACES = {"xmin": (0, -1), "xmax": (0, 1), "ymin": (1, -1), "ymax": (1, 1), "zmin": (2, -1), "zmax": (2, 1)}
K_VARYING = 1 + X / 10  # tests/test_conservative_orders.py's k


def _grads(k):
    return [sp.lambdify((X, Y, Z), k * sp.diff(T_EXACT, v), "numpy") for v in (X, Y, Z)]


def exact_flow(face, k=K):
    """The integral of k dT/dn over the unit square ``face`` (Gauss-Legendre, 40 x 40)."""
    axis, side = FACES[face]
    t, w = np.polynomial.legendre.leggauss(40)
    u, wu = 0.5 * t + 0.5, 0.5 * w
    U, V = np.meshgrid(u, u, indexing="ij")
    C = np.full_like(U, 0.0 if side < 0 else 1.0)
    xyz = {0: (C, U, V), 1: (U, C, V), 2: (U, V, C)}[axis]
    return float(np.sum(np.outer(wu, wu) * np.broadcast_to(_grads(k)[axis](*xyz), U.shape)) * side)


def region(kind, face, k=K):
    """Face ``face`` of type ``kind`` with its data from T_EXACT (q = k dT/dn): the orders file's."""
    axis, side = FACES[face]
    return orders.region(kind, {"faces": [face]}, tuple(side if a == axis else 0 for a in range(3)), k)


def steady(kinds, n, k=K):
    """One steady run with the faces' types ``kinds`` (in FACES' order): d0, max and rms field errors, each
    region's |flow - exact|, the defect."""
    source = -sum(sp.diff(k * sp.diff(T_EXACT, v), v) for v in (X, Y, Z))
    doc = {"domain": BOX, "particles": {"n": n}, "material": {"k": str(k)}, "source": {"f": str(source)},
           "initial": {"T": "300"}, "boundary": {f: region(t, f, k) for f, t in zip(FACES, kinds)},
           "exact": {"T": str(T_EXACT)}, "run": {"method": "conservative", "steady": True}}  # fmt: skip
    r = cpsph.run(from_dict(doc))
    assert r.status == "ok", r.status
    x = r.x
    err = np.abs(r.fields[-1] - sp.lambdify((X, Y, Z), T_EXACT, "numpy")(x[:, 0], x[:, 1], x[:, 2]))
    flows = {g["region"]: abs(g["flow"] - exact_flow(g["region"], k)) for g in r.reports[-1]["regions"]}
    return r.d0, float(err.max()), float(np.sqrt(np.mean(err**2))), flows, r.reports[-1]["balance"]["defect"]


def slopes(kinds, ns, k=K):
    runs = [steady(kinds, n, k) for n in ns]
    ld = np.log([m[0] for m in runs])

    def fit(e):
        return float(np.polyfit(ld, np.log(e), 1)[0])

    out = {"field": fit([m[1] for m in runs]), "rms": fit([m[2] for m in runs])}
    out.update({f: fit([m[3][f] for m in runs]) for f in FACES})
    return runs, out


# ------------------------------------------------------------------------------------------ the weights

MIXED = {"xmin": {"faces": ["xmin"], "type": "dirichlet", "T": "1 + 2*x - y + 3*z"},
         "xmax": {"faces": ["xmax"], "type": "convection", "h": "10", "T_inf": "20"},
         "ymin": {"faces": ["ymin"], "type": "radiation", "emissivity": "0.5", "T_amb": "300"},
         "default": {"type": "flux", "q": "1"}}  # fmt: skip


def test_the_cells_meet_every_moment_condition_with_positive_couplings():
    """Held, convective, radiating and flux faces at n = 7: the first and second moments met to round-off
    with no solve (measured 1e-16), no negative coupling, at most the six axis neighbours per particle."""
    case, p, s = build({"domain": BOX, "particles": {"n": 7}, "boundary": MIXED, "run": {"method": "conservative"}})
    assert scheme_module.on_cells(case, p)
    w = s.conservative
    assert w.residual < 1e-13 and w.order == "second" and w.negative == 0
    assert s.monotonicity["negative_rows"] == 0 and s.monotonicity["most_negative"] == 0.0
    assert np.diff(s.indptr).max() == 6 and np.diff(s.indptr).min() == 3  # a corner has 3


def test_the_operator_is_symmetric_and_negative_semidefinite():
    """``V rho c L`` on the free particles: symmetric to round-off, eigenvalues <= 0 (the convective faces
    add -h A to its diagonal)."""
    case, p, s = build({"domain": BOX, "particles": {"n": 7}, "boundary": MIXED, "run": {"method": "conservative"}})
    A = ((quadrature_volumes(case, p) * s.rho_c)[:, None] * operator_matrix(s).toarray())[np.ix_(s.free, s.free)]
    scale = np.abs(A).max()
    assert np.abs(A - A.T).max() <= 1e-13 * scale
    assert np.linalg.eigvalsh(0.5 * (A + A.T)).max() <= 1e-12 * scale


@pytest.mark.parametrize("n", [7, 10])
def test_the_patch_test_with_held_and_flux_faces(n):
    """A linear field with one held face and flux patches carrying its exact flux elsewhere: F = 0 to
    round-off (n = 10: an even count, the centre between planes)."""
    case, p, s = build({"domain": BOX, "particles": {"n": n}, "run": {"method": "conservative"},
                        "boundary": {"held": {"faces": ["xmin"], "type": "dirichlet", "T": "1 + 2*x - y + 3*z"},
                                     "default": {"type": "flux", "q": "0"}}})  # fmt: skip
    assert scheme_module.on_cells(case, p)
    assert patch_residual(case, p, s) < 1e-12


def test_an_insulated_box_keeps_its_heat_explicit_and_implicit():
    """Zero flux everywhere, no source: 1,000 forward Euler steps and 200 BDF2 steps keep the heat to 1e-12
    of itself (measured 1e-16 and 4e-16)."""
    case, p, s = build({"domain": BOX, "particles": {"n": 11}, "initial": {"T": "x + y*z + 1"},
                        "boundary": {"default": {"type": "neumann"}}, "run": {"method": "conservative"}})  # fmt: skip
    T0 = case.T0.fn(p.x[:, 0], p.x[:, 1], p.x[:, 2]) + np.zeros(p.N)
    T = march(s, T0.copy(), 1000, 0.9 * p.d0**2 / 6.0)  # the 7-point limit: d0^2 / 6
    assert np.abs(T - T0).max() > 0.01
    assert abs(heat(case, p, s, T) - heat(case, p, s, T0)) <= 1e-12 * abs(heat(case, p, s, T0))
    doc = {"domain": BOX, "particles": {"n": 11}, "initial": {"T": "x + y*z + 1"}, "boundary": {"default": {
        "type": "neumann"}}, "run": {"method": "conservative", "integrator": "bdf2", "dt": 0.001, "t_end": 0.2}}  # fmt: skip
    r = cpsph.run(from_dict(doc))
    assert r.steps == 200 and np.abs(r.fields[-1] - T0).max() > 0.01
    E0 = heat(case, p, s, T0)
    assert abs(heat(case, p, s, r.fields[-1]) - E0) <= 1e-12 * abs(E0)


def test_the_maximum_principle_holds():
    """Steady, no source, held at 0 C, convection to 20 C and to -5 C, flux 0 elsewhere: every particle
    within [-5, 20] (an M-matrix; the least-norm weights of dirichlet-constant's box have 236 of 343 free
    rows with a negative coupling)."""
    doc = {"domain": BOX, "particles": {"n": 13}, "initial": {"T": "0"}, "run": {"method": "conservative", "steady": True},
           "boundary": {"a": {"faces": ["xmin"], "type": "dirichlet", "T": "0"},
                        "b": {"faces": ["xmax"], "type": "convection", "h": "50", "T_inf": "20"},
                        "c": {"faces": ["zmax"], "type": "convection", "h": "5", "T_inf": "-5"},
                        "default": {"type": "flux", "q": "0"}}}  # fmt: skip
    T = cpsph.run(from_dict(doc)).fields[-1]
    assert T.min() >= -5.0 - 1e-12 and T.max() <= 20.0 + 1e-12
    assert T.max() > 5.0 and T.min() < -0.1  # it is not trivially inside


# ------------------------------------------------------------------------------------------ orders


def test_every_face_held_is_second_order_in_the_field_and_every_flow():
    """Every face held, n = 9, 13, 17. Measured (the held regions' flows second order: each edge or corner
    particle's reaction shared by the pair flux through its cell's inner faces first, what is left by
    area; by area alone they were 0.96 to 1.0):

    n = 9: max 3.8e-05, rms 1.33e-05; xmin 0.00632, xmax 0.0079, ymin 0.000922, ymax 0.000291, zmin 0.00553, zmax 0.00567
    n = 13: max 1.7e-05, rms 6.35e-06; xmin 0.00282, xmax 0.00359, ymin 0.000415, ymax 0.000134, zmin 0.00249, zmax 0.00256
    n = 17: max 9.67e-06, rms 3.7e-06; xmin 0.00159, xmax 0.00204, ymin 0.000235, ymax 7.65e-05, zmin 0.00141, zmax 0.00145
    slopes: field 1.98, rms 1.85, xmin 2.0, xmax 1.95, ymin 1.97, ymax 1.93, zmin 1.97, zmax 1.97

    (The least-norm weights on the same box with k = 1 + x/10, tests/test_conservative_orders.py: max
    1.8e-4 at n = 9, five times this one's.)"""
    runs, s = slopes(["dirichlet"] * 6, (9, 13, 17))
    assert all(m[4] is None or abs(m[4]) < 1e-12 for m in runs)  # the defect: round-off
    assert min(s.values()) > 1.8, s


def test_every_face_type_is_second_order_in_the_field_and_every_flow():
    """xmin held, xmax flux, ymin convection, ymax radiation, zmin held, zmax convection; n = 9, 13, 17.
    Measured:

    n = 9: max 0.000625, rms 0.000212; xmin 0.00559, xmax 0.000337, ymin 0.000581, ymax 0.000205, zmin 0.00201, zmax 0.00064
    n = 13: max 0.000279, rms 9.4e-05; xmin 0.00249, xmax 0.00015, ymin 0.000259, ymax 9.18e-05, zmin 0.000892, zmax 0.000284
    n = 17: max 0.000158, rms 5.28e-05; xmin 0.0014, xmax 8.43e-05, ymin 0.000146, ymax 5.18e-05, zmin 0.000502, zmax 0.00016
    slopes: field 1.98, rms 2.0, xmin 2.0, xmax 2.0, ymin 1.99, ymax 1.98, zmin 2.0, zmax 2.0"""
    runs, s = slopes(["dirichlet", "flux", "convection", "radiation", "dirichlet", "convection"], (9, 13, 17))
    assert min(s.values()) > 1.8, s


@pytest.mark.parametrize("every", ["held", "type"])
def test_a_k_that_varies_keeps_second_order_in_the_field_and_every_flow(every):
    """k = 1 + x/10 (tests/test_conservative_orders.py's box, where the least-norm weights give max 1.75e-4
    at n = 9 and held flows at 0.77 to 0.96): the faces' k at their quadrants. Measured, n = 9, 13, 17:

    every face held: max 2.78e-05, 1.27e-05, 7.17e-06; slopes field 1.95, flows 1.95 to 2.03
    held, flux, convection, radiation, held, convection: max 6.68e-04, 3.0e-04, 1.69e-04; field 1.98,
    flows 1.99 to 2.01 (set-up 0.02 to 0.04 s; the least-norm weights 4 to 30 s)"""
    kinds = ["dirichlet"] * 6 if every == "held" else ["dirichlet", "flux", "convection", "radiation", "dirichlet",
                                                        "convection"]  # fmt: skip
    runs, s = slopes(kinds, (9, 13, 17), K_VARYING)
    assert min(s.values()) > 1.8, s
    assert all(abs(m[4]) < 1e-12 for m in runs)


def test_a_linear_k_and_a_quadratic_field_are_exact():
    """dirichlet-variable (k = x + y + z, T = x^2 + y^2 + z^2 + sin 10t, the paper's 4.1.2): the face's k at
    its quadrants is exact for a linear k, and the two-point difference for a quadratic T, so
    F(T_exact) = dT/dt exactly on the free particles; the run's E2 is then the time integration's (8.3e-8
    at n = 9, where taylor2's is 1.5e-6)."""
    from cpsph.discretise.particles import make_particles
    from cpsph.system import make_system

    case = cpsph.load_case("dirichlet-variable", n=9, method="conservative")
    p = make_particles(case)
    s = make_system(case, p)
    assert scheme_module.on_cells(case, p) and not s.conservative.exact
    t = 0.3
    T = (p.x**2).sum(axis=1) + np.sin(10 * t)
    out = np.zeros(s.N)
    s.rhs(T, t, out)
    assert np.abs(out[s.free] - 10 * np.cos(10 * t)).max() < 1e-10


# ------------------------------------------------------------------------------------------ which cases


@pytest.mark.parametrize(
    "material, cells",
    [
        ({"k": "3"}, True),
        ({"k": "1 + x/10"}, True),  # a k that varies: its first moments V grad k met to O(h^2)
        ({"k": ["1", "4", "0.25"]}, True),  # a constant diagonal tensor
        ({"k": [["1", "0.5", "0"], ["0.5", "4", "0"], ["0", "0", "0.25"]]}, False),
    ],
)
def test_which_cases_take_the_cells(material, cells):
    case = from_dict({"domain": BOX, "particles": {"n": 5}, "material": material, "run": {"method": "conservative"},
                      "boundary": {"default": {"type": "dirichlet", "T": "0"}}})  # fmt: skip
    from cpsph.discretise.particles import make_particles

    assert scheme_module.on_cells(case, make_particles(case)) is cells
    jittered = case.replace(jitter=0.1)
    assert not scheme_module.on_cells(jittered, make_particles(jittered))
    if cells:  # run.weights = "least-norm" keeps the least-norm weights there
        kept = case.replace(weights="least-norm")
        assert not scheme_module.on_cells(kept, make_particles(kept))


@pytest.mark.parametrize("faces", [ALL_DIRICHLET, ANISOTROPIC_MIXED], ids=["dirichlet", "mixed"])
def test_a_diagonal_tensor_passes_the_patch_test(faces):
    """A constant diagonal tensor on the cells (tests/test_anisotropic.py's linear case, conormal data on its
    flux faces): F = 0 to round-off on the free particles."""
    doc, a = _linear_doc("diagonal", faces, method="conservative")
    case, p, s = build(doc)
    assert scheme_module.on_cells(case, p) and np.diff(s.indptr).max() == 6
    out = np.zeros(s.N)
    s.rhs(300 + p.x @ a, 0.0, out)
    assert np.abs(out[s.free]).max() < 1e-12 * 300 / p.d0**2


if __name__ == "__main__":
    for kinds in (["dirichlet"] * 6, ["dirichlet", "flux", "convection", "radiation", "dirichlet", "convection"]):
        runs, s = slopes(kinds, (9, 13, 17))
        for n, m in zip((9, 13, 17), runs):
            print(f"n = {n}: max {m[1]:.3g}, rms {m[2]:.3g}; " + ", ".join(f"{f} {v:.3g}" for f, v in m[3].items()))
        print("slopes: " + ", ".join(f"{k} {v:.3g}" for k, v in s.items()))


# ------------------------------------------------------------------------------------------ material boxes


def test_material_boxes_pass_the_interface_patch_test():
    """``run.weights = "cells"`` with a material box [0.37, 1] x [0, 1] x [0, 1] of k 1000 in k 1 (its face
    x = 0.37 a lattice plane, the axis then uneven): the field linear on each side with the normal flux
    continuous, plus a tangential gradient, held on every face: F = 0 to round-off on the free particles,
    every coupling positive."""
    kA, kB, x0 = 1.0, 1000.0, 0.37
    field = f"where(x < {x0}, 2*x, 2*{x0} + 2*{kA / kB}*(x - {x0})) - y + 3*z"
    doc = {"domain": BOX, "particles": {"n": 9}, "material": {"k": str(kA), "far": {"box": [[x0, 0, 0], [1, 1, 1]],
           "k": str(kB)}}, "boundary": {"default": {"type": "dirichlet", "T": field}},
           "run": {"method": "conservative", "weights": "cells"}}  # fmt: skip
    case, p, s = build(doc)
    assert scheme_module.on_cells(case, p) and np.any(np.isclose(p.x[:, 0], x0))
    T = case.boundary["default"].T.fn(p.x[:, 0], p.x[:, 1], p.x[:, 2])
    out = np.zeros(s.N)
    s.rhs(T, 0.0, out)
    assert np.abs(out[s.free]).max() < 1e-12 * np.abs(T).max() / p.d0**2
    assert s.monotonicity["negative_rows"] == 0


def test_a_bar_in_insulation_conserves_and_converges_from_above():
    """Notebook 08's wall (a steel bar through insulation, convective faces) with ``weights = "cells"``: the
    defect at round-off, every particle within the fluids' range, the inside flow converging to FEM Q2's
    (1.8511 W at 0.005 m). Measured (inside, sun, outside W; FEM Q2 at 0.005 m 1.8511, -0.4049, -1.4461):

    0.02 m: 1.9681, -0.3967, -1.5714 (0.5 s set-up; the least-norm weights 1.7884, -0.4139, -1.3746 in 7.8 s)
    0.01 m: 1.8912, -0.4039, -1.4873 (0.1 s; least-norm 1.8458, -0.4094, -1.4364 in 63 s)
    0.005 m: 1.8649, -0.4049, -1.4601 (1.9 s); 0.0025 m: 1.8554, -0.4050, -1.4504 (12 s)

    The two-point fluxes are first order at the bar's edges (2.2 times FEM Q1's error, 1.870 W at 0.01 m),
    so they are no nearer at a spacing, but a hundred times cheaper at an accuracy."""
    import tomllib
    from pathlib import Path

    text = (Path(__file__).parent.parent / "notebooks" / "08_bracket_wall.py").read_text()
    doc = tomllib.loads(text.split('CASE_TOML = """')[1].split('"""')[0])
    flows = []
    for spacing in (0.02, 0.01):
        d = {**doc, "particles": {"spacing": spacing}, "run": {**doc["run"], "method": "conservative",
                                                                "weights": "cells"}}  # fmt: skip
        r = cpsph.run(from_dict(d))
        rep = r.reports[-1]
        assert abs(rep["balance"]["defect"]) < 1e-10
        T = r.fields[-1]
        assert T.min() >= -5.0 and T.max() <= 20.0
        flows.append({g["region"]: g["flow"] for g in rep["regions"]}["inside"])
    assert 1.8511 < flows[1] < flows[0]  # from above
    assert abs(flows[1] / 1.8511 - 1) < 0.025


@pytest.mark.parametrize(
    "run, material, message",
    [
        ({"method": "taylor2", "weights": "cells"}, {"k": "1"}, "conservative"),
        ({"method": "conservative", "weights": "cells"}, {"k": "1", "core": {"where": "x < 0.5", "k": "3"}}, "boxes"),
        ({"method": "conservative", "weights": "cells"}, {"k": ["1", "1", "1 + x"]}, "diagonal"),
        ({"method": "conservative", "weights": "tpfa"}, {"k": "1"}, "least-norm"),
    ],
)
def test_weights_the_cells_cannot_take_are_refused(run, material, message):
    from cpsph import CaseError
    from cpsph.discretise.particles import make_particles
    from cpsph.system import make_system

    doc = {"domain": BOX, "particles": {"n": 5}, "material": material, "run": run,
           "boundary": {"default": {"type": "dirichlet", "T": "0"}}}  # fmt: skip
    with pytest.raises(CaseError) as info:
        case = from_dict(doc)
        make_system(case, make_particles(case))
    assert info.value.field == "run.weights" and message in str(info.value)


def test_the_command_line_takes_weights():
    """``cpsph run --weights least-norm`` on a box runs the least-norm weights (its summary's neighbours the
    kernel's, where the cells' are 6 and self); with another method one line naming the field, exit 2."""
    import json
    import subprocess
    import sys

    def run(*extra):
        return subprocess.run([sys.executable, "-m", "cpsph", "run", "steady-block", "--n", "7", "--json", "--quiet",
                               *extra], capture_output=True, text=True, timeout=300)  # fmt: skip

    kernel = run("--method", "conservative", "--weights", "least-norm")
    assert kernel.returncode == 0, kernel.stderr
    assert json.loads(kernel.stdout.strip().splitlines()[-1])["neighbours_mean"] > 20
    cells = cpsph.run(cpsph.load_case("steady-block", n=7, method="conservative", t_end=1e-9))
    assert cells.neighbours_mean < 7
    proc = run("--method", "taylor2", "--weights", "cells")
    lines = [ln for ln in proc.stderr.splitlines() if ln.strip()]
    assert proc.returncode == 2 and len(lines) == 1 and lines[0].startswith("cpsph: error: run.weights")
