"""The steady finite-element reference (cpsph.tools.steady_box): exact fields, convergence, radiation balance."""

import numpy as np
import pytest

pytest.importorskip("skfem")
pytest.importorskip("pyamg")

from cpsph.fem.steady import SIGMA, box_nodes, steady_box  # noqa: E402

SOLVERS = [("direct", 1e-10), ("amg", 1e-13)]  # (solver, rtol): amg tight enough for round-off comparisons


def const(value):
    return lambda x, y, z: np.full(np.shape(x), float(value))


def face_nodes(x, lower, upper, face):
    a = "xyz".index(face[0])
    plane = lower[a] if face.endswith("min") else upper[a]
    return np.abs(x[:, a] - plane) < 1e-12


# --- the patch test: a linear field with every kind of face --------------------------------------------------


K_PATCH = 1.5
GRAD = np.array([2.0, -1.0, 0.5])


def linear(x, y, z):
    return 1 + GRAD[0] * x + GRAD[1] * y + GRAD[2] * z


def patch_faces(h=3.0):
    """Dirichlet xmin, zmin; flux q = k dT/dn_out on xmax, ymin; convection with T_inf = T + k dT/dn_out / h."""
    dn = {"xmax": GRAD[0], "ymin": -GRAD[1], "ymax": GRAD[1], "zmax": GRAD[2]}  # dT/dn_out
    return {
        "xmin": ("dirichlet", linear),
        "zmin": ("dirichlet", linear),
        "xmax": ("flux", const(K_PATCH * dn["xmax"])),
        "ymin": ("flux", const(K_PATCH * dn["ymin"])),
        "ymax": ("convection", const(h), lambda x, y, z: linear(x, y, z) + K_PATCH * dn["ymax"] / h),
        "zmax": ("convection", const(h), lambda x, y, z: linear(x, y, z) + K_PATCH * dn["zmax"] / h),
    }


@pytest.mark.parametrize("solver,rtol", SOLVERS)
@pytest.mark.parametrize("order", [1, 2])
def test_patch_linear_field_is_exact(order, solver, rtol):
    lower, upper, counts = (0.0, -0.2, 0.1), (1.0, 0.6, 1.3), (9, 7, 11)
    r = steady_box(
        lower, upper, counts, const(K_PATCH), const(0.0), patch_faces(), order=order, solver=solver, rtol=rtol
    )
    x = box_nodes(lower, upper, counts)
    assert r.T.shape == (9 * 7 * 11,) and r.dofs == r.T.size
    np.testing.assert_allclose(r.T, linear(*x.T), rtol=0, atol=1e-12)
    assert r.unknowns == r.dofs - np.count_nonzero(
        face_nodes(x, lower, upper, "xmin") | face_nodes(x, lower, upper, "zmin")
    )
    assert r.nnz > r.unknowns and set(r.timings) == {"assemble", "setup", "solve"}
    assert (r.iterations > 0) == (solver == "amg") and r.newton == 0


def test_lattice_order_matches_box_lattice():
    """box_nodes is box_lattice's layout, and T comes back in that order (x fastest)."""
    from cpsph import load_case
    from cpsph.discretise.particles import box_lattice

    case = load_case("neumann-cube", n=9)
    lattice = box_lattice(case)
    lower, upper, counts = case.domain.lower, case.domain.upper, lattice.lattice_shape
    x = box_nodes(lower, upper, counts)
    np.testing.assert_allclose(x, lattice.x, rtol=0, atol=1e-12)
    g = lambda x, y, z: x + 2 * y + 3 * z  # noqa: E731
    r = steady_box(lower, upper, counts, 1.0, 0.0, {f: ("dirichlet", g) for f in ("xmin", "xmax")})
    on = face_nodes(x, lower, upper, "xmin") | face_nodes(x, lower, upper, "xmax")
    np.testing.assert_array_equal(r.T[on], g(*x[on].T))


# --- a 1-D convective wall --------------------------------------------------------------------------------------


@pytest.mark.parametrize("solver,rtol", SOLVERS)
def test_convective_wall_is_exact(solver, rtol):
    k, h1, T1, h2, T2 = 2.0, 10.0, 100.0, 5.0, 0.0
    q = (T1 - T2) / (1 / h1 + 1.0 / k + 1 / h2)  # 125 W/m^2 through the wall
    lower, upper, counts = (0.0, 0.0, 0.0), (1.0, 0.5, 0.5), (13, 5, 5)
    faces = {"xmin": ("convection", const(h1), const(T1)), "xmax": ("convection", const(h2), const(T2))}
    r = steady_box(lower, upper, counts, const(k), const(0.0), faces, solver=solver, rtol=rtol)  # y, z: neumann
    x = box_nodes(lower, upper, counts)
    np.testing.assert_allclose(r.T, T1 - q / h1 - q / k * x[:, 0], rtol=0, atol=1e-10)
    assert r.unknowns == r.dofs


# --- a manufactured smooth solution: second order, the solvers agree --------------------------------------------


def exact(x, y, z):
    return np.sin(x) * np.cos(y) + z**2


def conductivity(x, y, z):
    return 1 + x


def source(x, y, z):  # -div((1 + x) grad T)
    return -(np.cos(x) * np.cos(y) - 2 * (1 + x) * np.sin(x) * np.cos(y) + 2 * (1 + x))


def manufactured_faces(h=2.0):
    """Dirichlet on the min faces; convection on the max faces, T_inf = T + k dT/dn_out / h."""
    dn = {
        "xmax": lambda x, y, z: np.cos(x) * np.cos(y),
        "ymax": lambda x, y, z: -np.sin(x) * np.sin(y),
        "zmax": lambda x, y, z: 2 * z,
    }
    faces = {f: ("dirichlet", exact) for f in ("xmin", "ymin", "zmin")}
    for f, d in dn.items():
        faces[f] = (
            "convection",
            const(h),
            lambda x, y, z, d=d: exact(x, y, z) + conductivity(x, y, z) * d(x, y, z) / h,
        )
    return faces


def test_manufactured_is_second_order_and_solvers_agree():
    errors = []
    for n in (9, 17):
        counts = (n, n, n)
        x = box_nodes((0, 0, 0), (1, 1, 1), counts)
        results = {
            s: steady_box(
                (0, 0, 0), (1, 1, 1), counts, conductivity, source, manufactured_faces(), solver=s
            )  # default rtol 1e-10
            for s in ("direct", "amg")
        }
        np.testing.assert_allclose(results["amg"].T, results["direct"].T, rtol=0, atol=1e-8)
        errors.append(np.max(np.abs(results["direct"].T - exact(*x.T))))
    slope = np.log2(errors[0] / errors[1])
    assert 1.8 < slope < 2.3, (errors, slope)  # 1.994 measured


def test_q2_is_fourth_order_at_the_nodes():
    """Q2's nodal errors on the uniform mesh tend to O(h^4) (superconvergence), above 3.5 already from 9 to 17 nodes."""
    errors = []
    for n in (9, 17):
        x = box_nodes((0, 0, 0), (1, 1, 1), (n, n, n))
        r = steady_box(
            (0, 0, 0), (1, 1, 1), (n, n, n), conductivity, source, manufactured_faces(), order=2, solver="direct"
        )
        errors.append(np.max(np.abs(r.T - exact(*x.T))))
    assert np.log2(errors[0] / errors[1]) > 3.3, errors  # 3.61 measured (3.71 from 17 to 33)


# --- radiation: the balance at the radiating face --------------------------------------------------------------


@pytest.mark.parametrize("solver,rtol", SOLVERS)
@pytest.mark.parametrize("h", [None, 20.0])
def test_radiating_slab_balance(solver, rtol, h):
    k, T0, eps, T_amb, T_inf = 50.0, 300.0, 0.9, 1000.0, 400.0
    lower, upper, counts = (0.0, 0.0, 0.0), (1.0, 0.25, 0.25), (9, 3, 3)
    rad = ("radiation", const(eps), const(T_amb)) + (() if h is None else (const(h), const(T_inf)))
    faces = {"xmin": ("dirichlet", const(T0)), "xmax": rad}
    r = steady_box(lower, upper, counts, const(k), const(0.0), faces, solver=solver, rtol=rtol)
    x = box_nodes(lower, upper, counts)
    np.testing.assert_allclose(r.T, np.polyval(np.polyfit(x[:, 0], r.T, 1), x[:, 0]), rtol=1e-11)  # linear in x
    Ts = r.T[face_nodes(x, lower, upper, "xmax")]
    assert np.ptp(Ts) < 1e-9 * Ts[0]
    conducted = k * (Ts[0] - T0) / (upper[0] - lower[0])
    received = eps * SIGMA * (T_amb**4 - Ts[0] ** 4) + (0.0 if h is None else h * (T_inf - Ts[0]))
    assert abs(conducted - received) <= 1e-8 * abs(received)
    assert 1 <= r.newton <= 10


# --- input checks --------------------------------------------------------------------------------------------


@pytest.mark.parametrize(
    "kw,message",
    [
        (dict(faces={"left": ("neumann",)}), "unknown face"),
        (dict(faces={"xmin": ("robin", 1.0, 2.0)}), "must start with"),
        (dict(faces={"xmin": ("convection", 1.0)}), "takes 2 data"),
        (dict(faces={}), "singular"),
        (dict(k=lambda x, y, z: x - 0.5), "k must be finite and > 0"),
        (dict(order=2, counts=(4, 5, 5)), "odd"),
        (dict(solver="cg"), "solver"),
    ],
)
def test_bad_input(kw, message):
    args = dict(lower=(0, 0, 0), upper=(1, 1, 1), counts=(5, 5, 5), k=1.0, f=0.0, faces={"xmin": ("dirichlet", 0.0)})
    args.update(kw)
    with pytest.raises(ValueError, match=message):
        steady_box(**args)


def test_solvers_listed():
    from cpsph.fem.steady import STEADY_SOLVERS

    assert STEADY_SOLVERS == ("direct", "amg")
