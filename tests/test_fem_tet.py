"""The tetrahedral finite-element yardstick (cpsph.fem.tet): tetgen meshes of closed surfaces with their
groups, exact polynomial fields, the convected sphere, Crank-Nicolson's order, region flows and balances."""

import math

import numpy as np
import pytest

pytest.importorskip("skfem")
pytest.importorskip("pyamg")
pytest.importorskip("tetgen")
manifold3d = pytest.importorskip("manifold3d")

from cpsph.errors import CaseError  # noqa: E402
from cpsph.fem import tet as fem_tet  # noqa: E402
from cpsph.problem.conditions import STEFAN_BOLTZMANN  # noqa: E402
from cpsph.problem.expr import parse, parse_condition  # noqa: E402
from cpsph.problem.regions import Boundary  # noqa: E402
from cpsph.problem.surface import Surface  # noqa: E402

CUBE_FACES = ("xmin", "xmax", "ymin", "ymax", "zmin", "zmax")


def surface_of(manifold, groups=None, names=("surface",)) -> Surface:
    m = manifold.to_mesh()
    tri = m.tri_verts.astype(np.int64)
    g = np.zeros(len(tri), np.int64) if groups is None else groups
    return Surface(m.vert_properties[:, :3].astype(float), tri, g, names, "test shape")


def boxy(manifold, hole_radius=None) -> Surface:
    """A surface grouped by the dominant axis of each triangle's normal (xmin ... zmax); with ``hole_radius``,
    the triangles nearer the z axis than it form the group "hole"."""
    s = surface_of(manifold)
    n = s.face_normals
    axis = np.abs(n).argmax(axis=1)
    groups = 2 * axis + (n[np.arange(len(n)), axis] > 0)
    names = CUBE_FACES
    if hole_radius is not None:
        c = s.corners.mean(axis=1)
        groups = np.where(np.hypot(c[:, 0], c[:, 1]) < hole_radius, 6, groups)
        names = CUBE_FACES + ("hole",)
    return Surface(s.vertices, s.triangles, groups.astype(np.int64), names, "test shape")


def cube():
    return boxy(manifold3d.Manifold.cube((1.0, 1.0, 1.0), True))


def holed_cube():
    body = manifold3d.Manifold.cube((1.0, 1.0, 1.0), True) - manifold3d.Manifold.cylinder(2.0, 0.25, -1.0, 16, True)
    return boxy(body, hole_radius=0.26)


@pytest.fixture(scope="module")
def holed():
    """A unit cube with a cylindrical hole along z, its groups xmin ... zmax and "hole", and its mesh."""
    s = holed_cube()
    return s, fem_tet.mesh_surface(s, spacing=0.4)


def sphere(spacing, radius=1.0):
    segments = 4 * math.ceil(2 * math.pi * radius / spacing / 4)  # surface edges ~ the volume spacing
    return surface_of(manifold3d.Manifold.sphere(radius, segments))


def const(value):
    return parse(str(value))


# --- meshing and the facets' groups -----------------------------------------------------------------------------


def test_mesh_keeps_the_surface_and_its_groups(holed):
    s, (nodes, tets, (faces, groups), seconds) = holed
    p = nodes[tets]
    volume = np.abs(np.einsum("ij,ij->i", p[:, 1] - p[:, 0], np.cross(p[:, 2] - p[:, 0], p[:, 3] - p[:, 0]))).sum() / 6
    assert volume == pytest.approx(s.volume, rel=1e-12)
    assert seconds > 0
    c = nodes[faces]
    area = 0.5 * np.linalg.norm(np.cross(c[:, 1] - c[:, 0], c[:, 2] - c[:, 0]), axis=1)
    for g, name in enumerate(s.names):  # each group's area is its input triangles'
        assert area[groups == g].sum() == pytest.approx(s.triangle_areas[s.groups == g].sum(), rel=1e-12), name
    # the geometric recovery (used where tetgen gives no marker) agrees with tetgen's markers everywhere
    assert np.array_equal(fem_tet._groups_by_geometry(s, c.mean(axis=1)), groups)


def test_mesh_refuses_bad_input():
    s = cube()
    with pytest.raises(CaseError, match="spacing"):
        fem_tet.mesh_surface(s, spacing=-1.0)
    with pytest.raises(CaseError, match="not both"):
        fem_tet.mesh_surface(s, spacing=0.5, max_volume=0.1)
    flipped = Surface(s.vertices, s.triangles[:, ::-1].copy(), s.groups, s.names, "inside out")
    with pytest.raises(CaseError, match="surface"):
        fem_tet.mesh_surface(flipped, spacing=0.5)


# --- exact fields ---------------------------------------------------------------------------------------------


@pytest.mark.parametrize("order", [1, 2])
def test_linear_field_is_exact(order, holed):
    """T = 1 + 2x - y + 3z with Dirichlet data everywhere, on a cube with a cylindrical hole."""
    s, mesh = holed
    T = parse("1 + 2*x - y + 3*z")
    r = fem_tet.solve(s, {"default": Boundary("dirichlet", T=T)}, k=1.5, order=order, mesh=mesh)
    assert np.abs(r.T - T.fn(*r.x.T)).max() < 1e-10
    points = np.array([[0.4, 0.1, 0.2], [-0.3, -0.35, -0.45], [0.0, 0.45, 0.0], [0.49, 0.49, 0.49]])
    assert np.abs(fem_tet.sample(r, points) - T.fn(*points.T)).max() < 1e-10
    region = r.regions["default"]
    assert region.area == pytest.approx(s.area, rel=1e-12)
    assert abs(region.flow) < 1e-9  # k grad T is divergence-free: no net reaction
    assert r.volume == pytest.approx(s.volume, rel=1e-12)
    assert set(r.timings) == {"mesh", "assemble", "setup", "solve", "report"}


@pytest.mark.parametrize("solver", ["direct", "amg"])
def test_quadratic_field_with_robin_faces_is_exact_for_p2(solver):
    """T = x^2 + y^2 + z^2, f = -6 k, convection on every face with T_inf = T + k dT/dn / h (dT/dn = 1 on
    the unit cube's faces): P2 reproduces it; the heat leaving equals the source's (f, 1)."""
    k, h = 2.0, 4.0
    regions = {"default": Boundary("convection", h=const(h), T_inf=parse(f"x**2 + y**2 + z**2 + {k / h}"))}
    r = fem_tet.solve(cube(), regions, k=k, f=-6 * k, order=2, spacing=0.4, solver=solver)
    assert np.abs(r.T - (r.x**2).sum(axis=1)).max() < 1e-9
    assert r.regions["default"].flow == pytest.approx(6 * k * r.volume, rel=1e-10)
    assert abs(r.state.balance) < 1e-9


# --- the sphere with a source, cooled by convection ---------------------------------------------------------------

R, K, H, F, T_INF = 1.0, 2.0, 5.0, 10.0, 1.0


def sphere_exact(x):
    return T_INF + F * R / (3 * H) + F * (R**2 - (x**2).sum(axis=1)) / (6 * K)


def test_sphere_converges_and_conserves():
    regions = {"skin": Boundary("convection", h=const(H), T_inf=const(T_INF))}
    rows = []
    for spacing in (0.4, 0.2):
        r = fem_tet.solve(sphere(spacing), regions, k=K, f=F, order=2, spacing=spacing)
        skin = r.regions["skin"]
        assert -skin.flow == pytest.approx(F * r.volume, rel=1e-10)  # conservation, to the solver's tolerance
        # the discrete balance fixes the mean surface temperature: h (T_mean - T_inf) A = f V
        assert skin.T_mean == pytest.approx(T_INF + F * r.volume / (H * skin.area), rel=1e-12)
        rows.append((r.h_mean, np.abs(r.T - sphere_exact(r.x)).max()))
    (h1, e1), (h2, e2) = rows
    assert e1 < 0.1 and e2 < 0.025
    assert math.log(e1 / e2) / math.log(h1 / h2) > 1.7  # the polygonal boundary's chordal error: second order


def test_sphere_radiation_by_newton():
    """A radiating sphere with a source: eps sigma (T_s^4 - T_amb^4) = f R / 3 at its surface."""
    eps, T_amb, f, k = 0.8, 300.0, 2.0e4, 20.0
    regions = {"skin": Boundary("radiation", emissivity=const(eps), T_amb=const(T_amb))}
    r = fem_tet.solve(sphere(0.3), regions, k=k, f=f, order=1, spacing=0.3)
    assert r.newton >= 2
    skin = r.regions["skin"]
    assert -skin.flow == pytest.approx(f * r.volume, rel=1e-9)
    T_s = (T_amb**4 + f * R / (3 * eps * STEFAN_BOLTZMANN)) ** 0.25
    assert skin.T_mean == pytest.approx(T_s, rel=5e-3)  # the polygonal sphere's smaller volume per area


# --- regions -----------------------------------------------------------------------------------------------------


def test_regions_by_face_steady_balance():
    """Flux q in through xmax, convection out through xmin, zero flux elsewhere: T = T_inf + q/h + q (x + 1/2)/k
    exactly (P1), the flows +-q A and their sum 0."""
    q, h, T_inf, k = 30.0, 10.0, 5.0, 3.0
    regions = {
        "heater": Boundary("flux", q=const(q), faces=("xmax",)),
        "cooler": Boundary("convection", h=const(h), T_inf=const(T_inf), faces=("xmin",)),
        "default": Boundary("neumann"),
    }
    r = fem_tet.solve(cube(), regions, k=k, order=1, spacing=0.3)
    exact = T_inf + q / h + q * (r.x[:, 0] + 0.5) / k
    assert np.abs(r.T - exact).max() < 1e-10
    assert r.regions["heater"].flow == pytest.approx(q, rel=1e-12)
    assert r.regions["cooler"].flow == pytest.approx(-q, rel=1e-10)
    assert r.regions["default"].area == pytest.approx(4.0, rel=1e-12)
    assert abs(r.state.flow) < 1e-10
    assert r.regions["heater"].T_min == pytest.approx(T_inf + q / h + q / k, rel=1e-12)
    assert r.regions["cooler"].T_mean == pytest.approx(T_inf + q / h, rel=1e-12)


def test_regions_by_group_on_a_curved_face(holed):
    """Heat in through zmax, out through the hole by convection: the flows balance, the areas are the groups'."""
    s, mesh = holed
    regions = {
        "top": Boundary("flux", q=const(40.0), faces=("zmax",)),
        "bore": Boundary("convection", h=const(25.0), T_inf=const(15.0), faces=("hole",)),
        "default": Boundary("neumann"),
    }
    r = fem_tet.solve(s, regions, k=5.0, order=2, mesh=mesh)
    for name, group in (("top", "zmax"), ("bore", "hole")):
        assert r.regions[name].area == pytest.approx(
            s.triangle_areas[s.groups == s.names.index(group)].sum(), rel=1e-12
        )
    assert r.regions["top"].flow == pytest.approx(40.0 * r.regions["top"].area, rel=1e-12)
    assert r.regions["bore"].flow == pytest.approx(-r.regions["top"].flow, rel=1e-10)
    assert r.regions["bore"].T_min > 15.0 and r.regions["top"].T_max > r.regions["bore"].T_max
    assert math.isnan(r.state.stored)  # no rho_c: no stored heat


def test_where_regions_follow_centroids_and_normals():
    s = sphere(0.4)
    regions = {
        "north": Boundary("flux", q=const(100.0), where=parse_condition("z > 0", ("x", "y", "z"))),
        "band": Boundary("dirichlet", T=const(20.0), where=parse_condition("z <= 0 and nz > -0.5", ("z", "nz"))),
        "default": Boundary("convection", h=const(10.0), T_inf=const(0.0)),
    }
    r = fem_tet.solve(s, regions, k=1.0, order=1, spacing=0.4)
    assert sum(v.area for v in r.regions.values()) == pytest.approx(s.area, rel=1e-12)
    assert r.regions["band"].T_min == r.regions["band"].T_max == 20.0
    assert abs(r.state.balance) < 1e-9 * max(abs(v.flow) for v in r.regions.values())
    centre = r.nodes[r.facet_nodes].mean(axis=1)
    region = np.array(r.region_names)[r.facet_region]
    assert np.array_equal(region == "north", centre[:, 2] > 0)
    assert (centre[region == "band", 2] <= 0).all() and (region == "band").any()
    assert r.regions["north"].facets == int((region == "north").sum())


def test_region_errors():
    s = cube()
    mesh = fem_tet.mesh_surface(s, spacing=0.5)
    flux = Boundary("flux", q=const(1.0))
    with pytest.raises(CaseError, match="belong to no region"):
        fem_tet.solve(s, {"a": Boundary("flux", q=const(1.0), faces=("xmin",))}, k=1.0, mesh=mesh)
    with pytest.raises(CaseError, match="both take"):
        fem_tet.solve(s, {"a": flux, "b": Boundary("neumann", faces=("xmax",))}, k=1.0, mesh=mesh)
    with pytest.raises(CaseError, match="unknown face 'top'"):
        fem_tet.solve(s, {"a": Boundary("neumann", faces=("top",)), "default": flux}, k=1.0, mesh=mesh)
    with pytest.raises(CaseError, match="singular"):
        fem_tet.solve(s, {"default": flux}, k=1.0, mesh=mesh)
    with pytest.raises(CaseError, match="k"):
        fem_tet.solve(s, {"default": Boundary("dirichlet", T=const(0.0))}, k=-1.0, mesh=mesh)
    with pytest.raises(CaseError, match="rho_c"):
        fem_tet.solve(s, {"default": flux}, k=1.0, steady=False, times=[1.0], mesh=mesh)
    r = fem_tet.solve(s, {"default": Boundary("dirichlet", T=const(0.0))}, k=1.0, mesh=mesh)
    with pytest.raises(CaseError, match="outside the mesh"):
        fem_tet.sample(r, [[0.0, 0.0, 0.6]])


# --- the transient ------------------------------------------------------------------------------------------------


def test_crank_nicolson_is_second_order_in_time():
    """A cube heated through xmin (T = 1 there from t = 0, a jump from T0 = 0) on one mesh: the error against
    a 32x finer step falls as dt^2 (Rannacher's start damps the jump)."""
    s = cube()
    mesh = fem_tet.mesh_surface(s, spacing=0.3)
    regions = {"hot": Boundary("dirichlet", T=const(1.0), faces=("xmin",)), "default": Boundary("neumann")}
    runs = {
        n: fem_tet.solve(s, regions, k=1.0, rho_c=1.0, order=1, mesh=mesh, steady=False, times=[0.1, 0.2], dt=0.2 / n)
        for n in (4, 8, 16, 256)
    }
    errors = [np.abs(runs[n].T - runs[256].T).max() for n in (4, 8, 16)]
    orders = [math.log2(errors[i] / errors[i + 1]) for i in range(2)]
    assert all(1.8 < p < 2.4 for p in orders), (errors, orders)
    assert runs[16].times == [0.1, 0.2] and runs[16].steps == 16
    for snap in runs[16].snapshots:
        assert abs(snap.balance) < 1e-9 * abs(snap.regions["hot"].flow)


@pytest.mark.parametrize("solver", ["amg", "jacobi"])
def test_transient_solvers_agree(solver):
    """The iterative solvers give the direct solver's transient; a source varying in time and a callable T0."""
    s = cube()
    mesh = fem_tet.mesh_surface(s, spacing=0.4)
    regions = {"cold": Boundary("dirichlet", T=parse("sin(10*t)"), faces=("zmin",)), "default": Boundary("neumann")}
    kw = dict(k=1.0, rho_c=2.0, f=parse("4*cos(3*t)*x"), T0=lambda x, y, z: 1 + x * y, order=2, mesh=mesh)
    runs = [
        fem_tet.solve(s, regions, steady=False, times=[0.05, 0.1], dt=0.01, solver=m, **kw) for m in (solver, "direct")
    ]
    assert runs[0].solver == solver and runs[0].iterations > 0
    assert np.abs(runs[0].T - runs[1].T).max() < 1e-9
    points = np.array([[0.1, 0.2, 0.3], [-0.2, 0.0, 0.45]])
    values = fem_tet.sample(runs[0], points)
    assert values.shape == (2, 2)
    assert np.allclose(values[1], fem_tet.sample(runs[0], points, index=1))
    assert all(abs(snap.balance) < 1e-9 for snap in runs[0].snapshots)


def test_transient_energy_balance_step_by_step():
    """Flux in, convection out and a source: over each Crank-Nicolson step the stored heat changes by the
    trapezoidal rule on sum_r Q_r + S (summing the scheme's rows), the reports' flows from the residual."""
    s = cube()
    regions = {
        "heater": Boundary("flux", q=const(50.0), faces=("xmax",)),
        "cooler": Boundary("convection", h=const(20.0), T_inf=const(0.0), faces=("xmin", "ymin")),
        "default": Boundary("neumann"),
    }
    dt = 0.02
    times = [dt * (i + 1) for i in range(6)]
    r = fem_tet.solve(s, regions, k=2.0, rho_c=3.0, f=4.0, T0=parse("10*x"), order=2, spacing=0.4, steady=False,
                      times=times, dt=dt)  # fmt: skip
    snaps = [r.initial, *r.snapshots]
    for a, b in zip(snaps[2:], snaps[3:]):  # after the Rannacher start's two steps: Crank-Nicolson's
        gain = 0.5 * dt * (a.flow + a.sources + b.flow + b.sources)
        assert b.stored - a.stored == pytest.approx(gain, rel=1e-9, abs=1e-11)
    assert r.snapshots[-1].materials["body"].volume == pytest.approx(1.0, rel=1e-12)
    assert r.snapshots[-1].regions["heater"].flow == pytest.approx(50.0, rel=1e-12)
