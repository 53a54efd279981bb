"""The finite-element case solver (cpsph.fem.case): exact layered walls, region flows, the transient."""

import subprocess
import sys

import numpy as np
import pytest
import scipy.sparse as sp

pytest.importorskip("skfem")
pytest.importorskip("pyamg")

from cpsph.discretise.particles import box_axes, uniform  # noqa: E402
from cpsph.errors import CaseError
from cpsph.fem.case import solve_case_steady  # noqa: E402
from cpsph.fem.transient import solve_case_transient  # noqa: E402
from cpsph.problem.case import from_dict  # noqa: E402
from cpsph.problem.conditions import STEFAN_BOLTZMANN as SIGMA  # noqa: E402

# --- the three-layer wall: piecewise linear, exact on the aligned mesh ------------------------------------------

LAYERS = [(0.10, 1.0, 2000.0), (0.05, 0.04, 40.0), (0.15, 0.7, 1500.0)]  # thickness, k, rho c
H_OUT, T_OUT, H_IN, T_IN = 20.0, 0.0, 5.0, 20.0
SIDE = 0.03  # the wall's height and depth (thin: the field is 1-D)
AREA = SIDE**2


def wall_doc(n, boundary=None):
    edges = np.cumsum([0.0] + [t for t, _, _ in LAYERS])
    names = ["brick", "insulation", "plaster"]
    material = {"name": names[0], "k": str(LAYERS[0][1]), "rho": str(LAYERS[0][2]), "c": "1"}
    for name, (lo, hi), (_, k, rc) in zip(names[1:], zip(edges[1:-1], edges[2:]), LAYERS[1:]):
        material[name] = {"box": [[float(lo), 0, 0], [float(hi), SIDE, SIDE]], "k": str(k), "rho": str(rc)}
    if boundary is None:
        boundary = {
            "outside": {"faces": ["xmin"], "type": "convection", "h": str(H_OUT), "T_inf": str(T_OUT)},
            "inside": {"faces": ["xmax"], "type": "convection", "h": str(H_IN), "T_inf": str(T_IN)},
            "default": {"type": "neumann"},
        }
    return {
        "name": "wall",
        "domain": {"lower": [0, 0, 0], "upper": [float(edges[-1]), SIDE, SIDE]},
        "particles": {"n": n},
        "material": material,
        "boundary": boundary,
    }


def wall_exact(x):
    """Resistances in series: q = (T_in - T_out) / R, T piecewise linear."""
    R = 1 / H_OUT + sum(t / k for t, k, _ in LAYERS) + 1 / H_IN
    q = (T_IN - T_OUT) / R
    T, x0, T0 = np.empty_like(x), 0.0, T_OUT + q / H_OUT
    for thickness, k, _ in LAYERS:
        on = (x >= x0 - 1e-12) & (x <= x0 + thickness + 1e-12)
        T[on] = T0 + q * (x[on] - x0) / k
        x0, T0 = x0 + thickness, T0 + q * thickness / k
    return q, T


@pytest.mark.parametrize("n", [31, 21])  # 31: the spacing 0.01 divides the layers; 21: 0.015 does not
@pytest.mark.parametrize("order,solver", [(1, "direct"), (2, "direct"), (1, "amg"), (2, "amg")])
def test_three_layer_wall_is_exact(n, order, solver):
    case = from_dict(wall_doc(n))
    axes, _ = box_axes(case)
    assert uniform(axes) == (n == 31)  # n = 21: the layers get 7, 3 and 10 intervals of unequal lengths
    r = solve_case_steady(case, order=order, solver=solver)
    q, T = wall_exact(r.x[:, 0])
    np.testing.assert_allclose(r.T, T, rtol=0, atol=1e-9)
    out, inside = r.regions["outside"], r.regions["inside"]
    assert out.area == pytest.approx(AREA, rel=1e-13) and inside.area == pytest.approx(AREA, rel=1e-13)
    assert out.flow == pytest.approx(-q * AREA, rel=1e-10) and inside.flow == pytest.approx(q * AREA, rel=1e-10)
    for region, surface in ((out, q / H_OUT), (inside, T_IN - q / H_IN)):
        assert max(abs(region.T_min - surface), abs(region.T_max - surface), abs(region.T_mean - surface)) < 1e-9
    assert r.regions["default"].flow == 0.0 and abs(r.balance) < 1e-10 * q * AREA
    x0 = 0.0
    for (thickness, _, rho_c), m in zip(LAYERS, r.materials.values()):
        T_ends = wall_exact(np.array([x0, x0 + thickness]))[1]
        assert m.volume == pytest.approx(thickness * AREA, rel=1e-12)
        assert m.stored == pytest.approx(rho_c * AREA * thickness * T_ends.mean(), rel=1e-10)
        x0 += thickness
    assert r.dofs == r.T.size == len(r.x) and r.unknowns == r.dofs  # no Dirichlet node
    assert set(r.timings) == {"assemble", "setup", "solve", "report"} and r.total_s > 0
    assert (r.iterations > 0) == (solver == "amg")


# --- regions split by where: the flows balance -------------------------------------------------------------------

Q_PATCH = 50.0


def split_boundary(rest_where=True):
    return {
        "outside": {"faces": ["xmin"], "type": "convection", "h": str(H_OUT), "T_inf": str(T_OUT)},
        "patch": {"faces": ["xmax"], "where": "z < 0.01", "type": "flux", "q": str(Q_PATCH)},
        "inside": {"faces": ["xmax"], "type": "convection", "h": str(H_IN), "T_inf": str(T_IN)}
        | ({"where": "z >= 0.01"} if rest_where else {}),
        "sides": {"faces": ["ymin", "ymax", "zmin", "zmax"], "type": "neumann"},
    }


@pytest.mark.parametrize("order,solver", [(1, "direct"), (2, "amg")])
def test_split_face_flows_balance(order, solver):
    r = solve_case_steady(from_dict(wall_doc(31, split_boundary())), order=order, solver=solver)
    patch, inside = r.regions["patch"], r.regions["inside"]
    assert patch.area == pytest.approx(SIDE * 0.01, rel=1e-12)  # z = 0.01 is a lattice plane
    assert inside.area == pytest.approx(SIDE * 0.02, rel=1e-12)
    assert patch.flow == pytest.approx(Q_PATCH * patch.area, rel=1e-12)  # a prescribed flux keeps its data
    flows = [reg.flow for reg in r.regions.values()]
    assert abs(sum(flows)) < 1e-11 * max(map(abs, flows)) and r.state.imbalance < 1e-11
    assert patch.T_max - patch.T_min > 0.1  # a 3-D field: the patch is hotter than the convective rest


def test_first_region_wins():
    """Without its where, "inside" claims the whole of xmax; "patch", first, keeps its facets."""
    a = solve_case_steady(from_dict(wall_doc(31, split_boundary(rest_where=True))))
    b = solve_case_steady(from_dict(wall_doc(31, split_boundary(rest_where=False))))
    np.testing.assert_allclose(b.T, a.T, rtol=0, atol=1e-11)
    assert b.regions["patch"].facets == a.regions["patch"].facets > 0


# --- Dirichlet reactions, sources and radiation ------------------------------------------------------------------


def slab_doc(boundary, f="0", n=13, length=0.3, k="2"):
    return {
        "name": "slab",
        "domain": {"lower": [0, 0, 0], "upper": [length, 0.05, 0.05]},
        "particles": {"n": n},
        "material": {"k": k},
        "source": {"f": f},
        "boundary": boundary | {"default": {"type": "neumann"}},
    }


@pytest.mark.parametrize("order", [1, 2])
def test_dirichlet_reactions_take_the_source(order):
    """k T'' = -f, T = 0 at both ends: T = f x (L - x) / (2 k), each face removes f V / 2."""
    f, L, k = 1000.0, 0.3, 2.0
    held = {face: {"type": "dirichlet", "T": "0"} for face in ("xmin", "xmax")}
    r = solve_case_steady(from_dict(slab_doc(held, f=str(f))), order=order)
    x = r.x[:, 0]
    np.testing.assert_allclose(r.T, f * x * (L - x) / (2 * k), rtol=0, atol=1e-10)  # nodally exact (1-D)
    V = L * 0.05**2
    assert r.state.sources == pytest.approx(f * V, rel=1e-12)
    for face in ("xmin", "xmax"):
        assert r.regions[face].flow == pytest.approx(-f * V / 2, rel=1e-10)
    assert abs(r.balance) < 1e-10 * f * V and r.unknowns < r.dofs


def test_radiation_with_convection_is_exact():
    """T = 400 K held on xmin; xmax radiates to 300 K and convects to 290 K: one Newton solve, linear profile."""
    from scipy.optimize import brentq

    L, k, eps, h, T_amb, T_inf = 0.3, 2.0, 0.8, 10.0, 300.0, 290.0

    def excess(Ts):
        return k * (400 - Ts) / L - eps * SIGMA * (Ts**4 - T_amb**4) - h * (Ts - T_inf)

    Ts = brentq(excess, T_amb, 400)
    q = k * (400 - Ts) / L
    boundary = {
        "xmin": {"type": "dirichlet", "T": "400"},
        "xmax": {"type": "radiation", "emissivity": str(eps), "T_amb": str(T_amb), "h": str(h), "T_inf": str(T_inf)},
    }
    A = 0.05**2
    for solver in ("direct", "amg"):
        r = solve_case_steady(from_dict(slab_doc(boundary)), solver=solver)
        np.testing.assert_allclose(r.T, 400 + (Ts - 400) * r.x[:, 0] / L, rtol=0, atol=1e-8)
        assert r.newton >= 2
        assert r.regions["xmin"].flow == pytest.approx(q * A, rel=1e-9)
        assert r.regions["xmax"].flow == pytest.approx(-q * A, rel=1e-9)
        assert abs(r.balance) < 1e-9 * q * A


def test_refusals():
    steady_t = slab_doc({"xmin": {"type": "dirichlet", "T": "sin(t)"}})
    with pytest.raises(CaseError, match="boundary.xmin.T"):
        solve_case_steady(from_dict(steady_t))
    insulated = slab_doc({"xmin": {"type": "flux", "q": "1"}})
    with pytest.raises(CaseError, match="not unique"):  # the case loader refuses it now, before the FEM's own check
        solve_case_steady(from_dict(insulated))
    cylinder = {"domain": {"shape": "cylinder"}, "boundary": {"default": {"T": "0"}}}
    with pytest.raises(CaseError, match="domain.shape"):
        solve_case_steady(from_dict(cylinder))
    with pytest.raises(CaseError, match="order"):
        solve_case_steady(from_dict(slab_doc({"xmin": {"T": "0"}})), order=3)


def test_import_cpsph_stays_free_of_scikit_fem():
    code = "import sys, cpsph, cpsph.fem.case; assert 'skfem' not in sys.modules and 'pyamg' not in sys.modules"
    subprocess.run([sys.executable, "-c", code], check=True)


# --- the transient: a two-layer slab against a fine 1-D finite-volume reference -----------------------------------

TIMES = [0.05, 0.2]
K2, RC2 = (1.0, 0.1), (1.0, 3.0)  # the layers [0, 0.5] and [0.5, 1]
W = 0.05  # the slab's height and depth: one spacing


def two_layer_case():
    doc = {
        "name": "two-layer",
        "domain": {"lower": [0, 0, 0], "upper": [1, W, W]},
        "particles": {"spacing": W},
        "material": {
            "k": str(K2[0]),
            "c": str(RC2[0]),
            "right": {"box": [[0.5, 0, 0], [1, W, W]], "k": str(K2[1]), "c": str(RC2[1])},
        },
        "initial": {"T": "0"},
        "boundary": {"xmin": {"type": "dirichlet", "T": "1"}, "default": {"type": "neumann"}},
        "run": {"t_end": TIMES[-1]},
    }
    return from_dict(doc)


def finite_volumes(cells=1000):
    """Cell-centred finite volumes, harmonic face conductivities (series half-cells), T = 1 at x = 0 over half a
    cell, zero flux at x = 1, the method of lines by BDF. Returns per output time a callable T(x) (cubic
    splines per layer through the cell values and the face values the fluxes imply), the stored heat per
    unit area and the inward flux at x = 0."""
    from scipy.integrate import solve_ivp
    from scipy.interpolate import CubicSpline

    dx = 1.0 / cells
    xc = (np.arange(cells) + 0.5) * dx
    left = xc < 0.5
    k, rc = np.where(left, K2[0], K2[1]), np.where(left, RC2[0], RC2[1])
    g = 1.0 / (dx / (2 * k[:-1]) + dx / (2 * k[1:]))  # face conductances
    g0 = 2 * k[0] / dx
    diagonal = np.zeros(cells)
    diagonal[:-1] -= g
    diagonal[1:] -= g
    diagonal[0] -= g0
    A = sp.diags(1 / (rc * dx)) @ sp.diags([diagonal, g, g], [0, 1, -1]).tocsr()
    b = np.zeros(cells)
    b[0] = g0 / (rc[0] * dx)
    sol = solve_ivp(
        lambda t, T: A @ T + b, (0, TIMES[-1]), np.zeros(cells), "BDF", t_eval=TIMES, jac=A, rtol=1e-10, atol=1e-12
    )
    assert sol.success
    m = cells // 2
    out = []
    for T in sol.y.T:
        Ti = (K2[0] * T[m - 1] + K2[1] * T[m]) / (K2[0] + K2[1])  # flux continuity over the two half-cells
        lo = CubicSpline(np.r_[0, xc[:m], 0.5], np.r_[1.0, T[:m], Ti])
        hi = CubicSpline(np.r_[0.5, xc[m:]], np.r_[Ti, T[m:]])

        def field(x, lo=lo, hi=hi):
            return np.where(x <= 0.5, lo(x), hi(np.minimum(x, xc[-1])))

        out.append((field, float(np.sum(rc * dx * T)), float(g0 * (1 - T[0]))))
    return out


@pytest.fixture(scope="module")
def reference():
    return finite_volumes()


@pytest.mark.parametrize("order,refines,dt", [(1, (1, 2, 4), None), (2, (1, 2), 5e-4)])
def test_two_layer_transient_converges(reference, order, refines, dt):
    """Q1 (the default step): T, the stored heat and the held face's flow converge at second order (measured
    ratios 3.8 to 4.2); Q2 (dt = 5e-4): T 11x and 5.7x; its heat and flow are at the time error's floor."""
    area = W * W
    errors = []
    for refine in refines:
        r = solve_case_transient(two_layer_case(), order=order, dt=dt, times=TIMES, refine=refine)
        assert r.times == TIMES and r.scheme == "cn" and r.steps * r.dt == pytest.approx(TIMES[-1])
        row = []
        for s, (field, stored, flux) in zip(r.snapshots, reference):
            assert abs(s.balance) < 1e-12 * abs(s.rate)  # dE/dt = sum Q + S, semi-discretely
            row.append(
                (
                    np.max(np.abs(s.T - field(r.x[:, 0]))),
                    abs(s.stored - stored * area) / (stored * area),
                    abs(s.regions["xmin"].flow - flux * area) / (flux * area),
                )
            )
        errors.append(np.array(row))  # (times, [T max, stored rel, flow rel])
    for coarse, fine in zip(errors[:-1], errors[1:]):
        if order == 1:
            assert np.all(fine < coarse / 3)
        else:
            assert np.all(fine[:, 0] < coarse[:, 0] / 3) and np.all(fine[:, 1:] < 1e-4)
    assert errors[-1][:, 0].max() < (1e-3 if order == 1 else 3e-5)
