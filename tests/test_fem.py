"""The finite-element comparison solver (cpsph.fem.box): its nodes, its convergence orders, its errors."""

import json
import math
import subprocess
import sys

import numpy as np
import pytest

from cpsph import CaseError, load_case
from cpsph.discretise.particles import box_lattice
from cpsph.fem import box as fem

pytest.importorskip("skfem")  # cpsph.fem.box itself imports scikit-fem only when it solves

# every observed order is checked from both sides, |slope - expected| <= WINDOW. Expected: Q1's O(d0^2) (nodal
# values and L2 norm alike, the theoretical order; the default dt makes Crank-Nicolson's O(dt^2) = O(d0^2)),
# Q2's O(h^4) nodal superconvergence on a uniform mesh (its default dt is O(d0^2), its time error O(d0^4)),
# below 4 on the sizes used (explained at the test)
WINDOW = 0.15


def observed_order(case_name, order, ns, t_end, **kw):
    """Least-squares slope of log E2 against log d0 at t_end."""
    d0, e2 = [], []
    for n in ns:
        result = fem.solve(load_case(case_name, n=n, t_end=t_end, outputs=(t_end,)), order=order, **kw)
        d0.append(box_lattice(load_case(case_name, n=n)).d0)
        e2.append(result.e2[-1])
    return np.polyfit(np.log(d0), np.log(e2), 1)[0], e2


@pytest.mark.parametrize("order", [1, 2])
def test_nodes_are_the_lattice(order):
    case = load_case("neumann-cube", n=9)
    lattice, basis = fem.lattice_basis(case, order)
    nodes = basis.doflocs.T
    assert len(nodes) == lattice.N
    key = lambda x: np.rint(x / lattice.d0).astype(int)
    assert {tuple(v) for v in key(nodes)} == {tuple(v) for v in key(lattice.x)}
    by_key = lambda x: x[np.lexsort(key(x).T)]
    assert np.abs(by_key(nodes) - by_key(lattice.x)).max() < 1e-12


def test_q1_is_second_order_on_dirichlet_constant():
    slope, e2 = observed_order("dirichlet-constant", 1, (9, 13, 17), 0.1)
    assert abs(slope - 2.0) <= WINDOW, (slope, e2)  # measured 1.98


def test_q2_nodal_errors_superconverge_on_dirichlet_constant():
    slope, e2 = observed_order("dirichlet-constant", 2, (9, 13, 17), 0.1)
    # O(h^4) at the nodes (the Lobatto points of Q2 on a uniform mesh superconverge, O(h^(k+2))), more than the
    # O(h^3) of the L2 norm; on these sizes pre-asymptotic: measured 3.66, the pairwise slopes rise towards 4,
    # 3.61, 3.75, 3.82, 3.86 from n = 9 to 25 (within 0.15 of 4 from n = 21 on, 30 s of solves): expected 3.7,
    # the measured value, so that both a slower and a faster Q2 fail
    assert abs(slope - 3.7) <= WINDOW, (slope, e2)
    q1 = fem.solve(load_case("dirichlet-constant", n=17, t_end=0.1), order=1)
    assert e2[-1] < q1.e2[-1] / 50


def test_q2_is_exact_in_space_on_dirichlet_variable():
    """T = x^2 + y^2 + z^2 + sin(10 t) lies in Q2 and the quadrature of k = x+y+z and f is exact, so only
    Crank-Nicolson's error is left. Its truncation is M (dt^2/12) T_ttt with |T_ttt| <= 1000; the slowest
    free mode decays at 3 pi^2 k_min = 89 >> 10, so the error follows quasi-statically:
    |e| <= (dt^2/12) 1000 w_max, where w solves -div(k grad w) = 1, w = 0 on the faces, and w_max <= 0.0563/k_min
    (0.0563: the torsion function of the unit cube, k_min = 3).
    """
    bound = lambda dt: dt**2 / 12 * 1000 * 0.0563 / 3
    runs = {
        (n, dt): fem.solve(load_case("dirichlet-variable", n=n, t_end=0.08), order=2, dt=dt)
        for n in (5, 9)
        for dt in (4e-3, 2e-3)
    }
    for (n, dt), r in runs.items():
        assert max(r.max_error) <= bound(dt), (n, dt, r.max_error)
        assert max(r.e2) < 1e-6
    for n in (5, 9):  # the error is the time error: O(dt^2) ...
        ratio = np.array(runs[n, 4e-3].e2) / np.array(runs[n, 2e-3].e2)
        assert np.all((3.9 < ratio) & (ratio < 4.1)), ratio
    ratio = np.array(runs[5, 2e-3].e2) / np.array(runs[9, 2e-3].e2)  # ... and nearly independent of the mesh
    assert np.all((0.7 < ratio) & (ratio < 1.3)), ratio


def test_q1_converges_on_neumann_cube():
    slope, e2 = observed_order("neumann-cube", 1, (9, 13, 17), 0.1)
    assert abs(slope - 2.0) <= WINDOW, (slope, e2)  # measured 2.04


def test_q1_converges_to_the_fgm_reference():
    slope, e2 = observed_order("fgm", 1, (9, 17), 0.1)
    assert abs(slope - 2.0) <= WINDOW, (slope, e2)  # measured 2.06
    assert e2[-1] < 1e-3


def test_linear_solvers_agree():
    """Time-dependent source and Dirichlet data (dirichlet-variable), variable k."""
    case = load_case("dirichlet-variable", n=9, t_end=0.04)
    results = {s: fem.solve(case, solver=s, dt=2e-3) for s in fem.SOLVERS}
    reference = results["direct"]
    assert reference.iterations == 0 and reference.steps == 20 and reference.dofs == 9**3
    for s in ("cg-jacobi", "cg-amg"):
        assert results[s].iterations > 0
        assert np.allclose(results[s].e2, reference.e2, rtol=1e-4, atol=0), s


def test_default_dt_lands_on_every_output():
    case = load_case("dirichlet-constant", n=9)  # outputs 0.02, 0.1, 0.3, 0.5
    r = fem.solve(case, times=(0.02, 0.1))
    assert r.times == [0.02, 0.1]
    assert math.isclose(r.steps * r.dt, 0.1) and r.dt <= fem.default_dt(1, 1 / 8, 1.0, 0.1)
    assert round(0.02 / r.dt) * r.dt == pytest.approx(0.02, rel=1e-12)


def test_bad_input_names_its_field():
    with pytest.raises(CaseError) as err:
        fem.solve(load_case("dirichlet-constant", n=10), order=2)
    assert err.value.field == "particles.n"
    with pytest.raises(CaseError) as err:
        fem.solve(load_case("cylinder-mixed", n=9))
    assert err.value.field == "domain.shape" and "box only" in str(err.value)
    with pytest.raises(CaseError) as err:
        fem.solve(load_case("dirichlet-constant", n=9, t_end=0.1), dt=0.03)
    assert err.value.field == "run.dt"
    with pytest.raises(CaseError) as err:
        fem.solve(load_case("dirichlet-constant", n=9), solver="gmres")
    assert err.value.field == "solver"


def test_a_missing_package_names_the_extra(monkeypatch):
    monkeypatch.setitem(sys.modules, "pyamg", None)  # makes `import pyamg` fail
    with pytest.raises(CaseError, match=r"cpsph\[compare\]") as err:
        fem.solve(load_case("dirichlet-constant", n=9, t_end=0.02), solver="cg-amg")
    assert err.value.field == "pyamg"


def test_import_cpsph_loads_neither_skfem_nor_pyamg():
    code = "import sys, cpsph, cpsph.fem; print(sorted({'skfem', 'pyamg'} & set(sys.modules)))"
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True).stdout
    assert out.strip() == "[]"


def fem_command(*args):
    return subprocess.run(
        [sys.executable, "-m", "cpsph.tools.fem", *map(str, args)], capture_output=True, text=True, timeout=120
    )


def test_command_prints_one_json_object_per_output():
    proc = fem_command("dirichlet-constant", "--n", 9, "--solver", "cg-amg", "--t-end", 0.1, "--json")
    assert proc.returncode == 0, proc.stderr
    rows = [json.loads(line) for line in proc.stdout.splitlines()]
    assert [row["t"] for row in rows] == [0.02, 0.1]
    keys = {"case", "n", "order", "solver", "dt", "t", "E2", "max_error", "setup_s", "step_s", "wall_s", "dofs"}
    assert all(keys <= set(row) for row in rows)
    assert rows[-1]["n"] == 9 and rows[-1]["solver"] == "cg-amg" and 0 < rows[-1]["E2"] < 2e-3


@pytest.mark.parametrize(
    "args, field",
    [
        (("dirichlet-constant", "--n", 10, "--order", 2), "particles.n"),
        (("cylinder-mixed",), "domain.shape"),
        (("dirichlet-constant", "--solver", "lu"), "--solver"),
        (("dirichlet-constant", "--dt", "-1"), "run.dt"),
        (("no-such-case",), "case"),
    ],
)
def test_command_bad_input_is_one_line_and_exit_2(args, field):
    proc = fem_command(*args)
    assert proc.returncode == 2, proc.stderr
    lines = proc.stderr.strip().splitlines()
    assert len(lines) == 1 and lines[0].startswith("cpsph.tools.fem: error:") and field in lines[0], proc.stderr
