"""The functions the notebooks once carried themselves, now in cpsph: the linear point fit, tetgen with merged
coplanar facets, the FEM records kept beside the run cache, the report's flows and the comparison table, the
particle-cloud renders. Each against an exact value or an invariant."""

import json

import numpy as np
import pytest

from cpsph.discretise.interpolate import linear_at_points
from cpsph.runner.cache import cached_json
from cpsph.viz import flows
from cpsph.viz.sample import on_grid

# --- the linear point fit (notebook 09's profiles) ---------------------------------------------------------------


def jittered_lattice(n=7, d0=0.1, seed=3):
    g = np.arange(n) * d0
    x = np.stack(np.meshgrid(g, g, g, indexing="ij"), axis=-1).reshape(-1, 3)
    return x + np.random.default_rng(seed).uniform(-0.2, 0.2, x.shape) * d0, d0


def test_linear_fit_is_exact_for_a_linear_field():
    x, d0 = jittered_lattice()
    T = 2.0 + x @ [0.3, -1.1, 0.7]
    points = np.random.default_rng(4).uniform(0.05, 0.55, (40, 3))
    np.testing.assert_allclose(linear_at_points(x, T, points, d0), 2.0 + points @ [0.3, -1.1, 0.7], rtol=1e-12)
    near_a_face = np.array([[0.0, 0.3, 0.3], [0.6, 0.6, 0.6]])  # one-sided neighbourhoods: still exact
    np.testing.assert_allclose(linear_at_points(x, T, near_a_face, d0), 2.0 + near_a_face @ [0.3, -1.1, 0.7])


def test_linear_fit_weights_and_reach():
    """A quadratic's fit at a lattice point with a symmetric neighbourhood is the weighted mean of the
    quadratic's values (the linear terms cancel by symmetry); a point with no particle within 2 d0 is NaN."""
    d0 = 0.1
    g = np.arange(-3, 4) * d0
    x = np.stack(np.meshgrid(g, g, g, indexing="ij"), axis=-1).reshape(-1, 3)
    T = (x**2).sum(axis=1)
    r = np.linalg.norm(x, axis=1)
    near = r < 2 * d0
    w = (1 - r[near] / (2 * d0)) ** 4
    assert linear_at_points(x, T, [[0.0, 0.0, 0.0]], d0)[0] == pytest.approx((w * T[near]).sum() / w.sum(), rel=1e-12)
    assert np.isnan(linear_at_points(x, T, [[5.0, 5.0, 5.0]], d0)).all()


# --- the report's flows and the comparison table (notebooks 08, 09) ---------------------------------------------

REPORT = {
    "regions": [
        {"region": "heater", "area": 0.5, "flow": 6.0, "T_mean": 40.0},
        {"region": "fins", "area": 2.0, "flow": -4.0, "T_mean": 30.0},
        {"region": "base", "area": 1.0, "flow": -1.5, "T_mean": 35.0},
    ],
    "balance": {"stored_rate": 0.25, "sources": 0.0, "defect": 0.125},
}


def test_report_flows():
    g = flows.regions_of(REPORT)
    assert list(g) == ["heater", "fins", "base"] and g["fins"]["area"] == 2.0
    assert flows.defect_watts(REPORT) == 0.125 * 6.0  # relative to the largest |flow|
    assert flows.balance_rel(REPORT) == 0.5 / 6.0
    tables = {"fins": {"h": "10", "T_inf": "20"}, "base": {"h": "4", "T_inf": "25", "q": "3"}}
    assert flows.surface_flux(REPORT, tables) == {"fins": 2.0 * 10 * (20 - 30), "base": 1.0 * (3 + 4 * (25 - 35))}
    assert flows.surface_flux(REPORT, {"heater": {"q": "12"}}) == {"heater": 6.0}  # a flux region: A q
    assert flows.area_mean(g, {"fins": 2.0, "base": 1.0}) == (30.0 * 2 + 35.0) / 3


def test_comparison_table():
    rows = [("flow (W)", {"cpsph": 1.23456, "FEM P1": 123.456, "FEM P2": None}), ("dofs", {"cpsph": 7, "FEM P1": 9})]
    columns = ["cpsph surface flux", "FEM P1", "FEM P2"]
    text = flows.table(rows, columns)
    assert text == [["flow (W)", "1.235", "123.5", "-"], ["dofs", "7", "9", "-"]]
    assert flows.markdown(text, columns).splitlines() == [
        "| | cpsph surface flux | FEM P1 | FEM P2 |",
        "|---|---|---|---|",
        "| flow (W) | 1.235 | 123.5 | - |",
        "| dofs | 7 | 9 | - |",
    ]
    assert [flows.slug(s) for s in ("cpsph surface flux", "FEM P2", "FEM Q1")] == [
        "cpsph_surface_flux",
        "fem_p2",
        "fem_q1",
    ]


def test_flow_bars_group_the_columns_by_region():
    pytest.importorskip("matplotlib")
    from matplotlib.figure import Figure

    ax = Figure().subplots()
    columns = {"cpsph": {"in": 2.0, "out": -1.5}, "FEM": {"in": 1.0, "out": -1.0}}
    flows.flow_bars(ax, columns, ["in", "out"], {"cpsph": "tab:blue", "FEM": "k"}, title="flows")
    bars = [(round(b.get_x() + b.get_width() / 2, 12), b.get_height()) for b in ax.patches]
    assert bars == [(-0.2, 2.0), (0.8, -1.5), (0.2, 1.0), (1.2, -1.0)]  # 0.8 of a tick shared by two columns
    assert [t.get_text() for t in ax.get_xticklabels()] == ["in", "out"] and ax.get_title() == "flows"
    assert [t.get_text() for t in ax.get_legend().get_texts()] == ["cpsph", "FEM"]


# --- JSON records beside the run cache ---------------------------------------------------------------------------


def test_cached_json_computes_once(tmp_path, monkeypatch):
    calls = []

    def compute():
        calls.append(1)
        return {"value": 1.5, "list": [1, 2]}

    first = cached_json("fem-thing", compute, directory=tmp_path)
    second = cached_json("fem-thing", compute, directory=tmp_path)
    assert not first["from_cache"] and second["from_cache"] and len(calls) == 1
    assert second == {"value": 1.5, "list": [1, 2], "from_cache": True}
    assert json.loads((tmp_path / "fem-thing.json").read_text()) == {"value": 1.5, "list": [1, 2]}  # flag not stored
    monkeypatch.setenv("CPSPH_REFRESH", "1")
    assert not cached_json("fem-thing", compute, directory=tmp_path)["from_cache"] and len(calls) == 2
    monkeypatch.delenv("CPSPH_REFRESH")
    (tmp_path / "fem-thing.json").write_text("{broken")
    assert not cached_json("fem-thing", compute, directory=tmp_path)["from_cache"] and len(calls) == 3
    assert cached_json("../../escape", compute, directory=tmp_path)["value"] == 1.5
    assert {p.name for p in tmp_path.iterdir()} == {"fem-thing.json", "_.._escape.json"}  # a stem, never a path


def test_points_digest_and_time_parts():
    from cpsph.fem.cached import points_digest, time_parts

    a, b = np.zeros((3, 3)), np.ones((2, 3))
    assert points_digest(None) == "" and points_digest({}) == ""
    assert points_digest({"a": a, "b": b}) == points_digest({"b": b, "a": a})  # the sets' order does not count
    assert points_digest({"a": a, "b": b}) != points_digest({"a": a, "b": b + 1e-12})
    assert points_digest({"a": a}) != points_digest({"c": a})
    assert points_digest(None, [200.0, None]) != points_digest(None, [201.0, None]) != ""
    assert points_digest({"a": a}, [1.0]) != points_digest({"a": a})
    record = {"timings": {"mesh": 0.5, "assemble": 0.25, "setup": 1.0, "solve": 2.0, "report": 0.125}}
    assert time_parts(record) == {"meshing": 0.5, "assembly": 0.25, "solve": 3.125}


# --- tetgen with merged facets and the cached FEM solve (notebook 09) ---------------------------------------------

CUBE_FACES = ("xmin", "xmax", "ymin", "ymax", "zmin", "zmax")


def holed_cube(hole=True):
    """A unit cube (centred) with a cylindrical hole along z, grouped by each triangle's dominant normal axis,
    the hole's triangles their own group: manifold3d's triangulation, a fan of slivers on the holed faces."""
    manifold3d = pytest.importorskip("manifold3d")
    from cpsph.problem.surface import Surface

    body = manifold3d.Manifold.cube((1.0, 1.0, 1.0), True)
    if hole:
        body = body - manifold3d.Manifold.cylinder(2.0, 0.25, -1.0, 16, True)
    m = body.to_mesh()
    v, tri = m.vert_properties[:, :3].astype(float), m.tri_verts.astype(np.int64)
    c = v[tri]
    n = np.cross(c[:, 1] - c[:, 0], c[:, 2] - c[:, 0])
    axis = np.abs(n).argmax(axis=1)
    groups = 2 * axis + (n[np.arange(len(n)), axis] > 0)
    centre = c.mean(axis=1)
    groups = np.where(np.hypot(centre[:, 0], centre[:, 1]) < 0.26, 6, groups)
    return Surface(v, tri, groups.astype(np.int64), CUBE_FACES + ("hole",), "holed cube")


@pytest.fixture(scope="module")
def fem_tet():
    pytest.importorskip("skfem")
    pytest.importorskip("tetgen")
    from cpsph.fem import tet

    return tet


def test_merged_mesh_keeps_the_volume_and_every_group(fem_tet):
    s = holed_cube()
    nodes, tets, (faces, groups), seconds = fem_tet.mesh_surface(s, spacing=0.4, merge=True)
    p = nodes[tets]
    volume = np.abs(np.einsum("ij,ij->i", p[:, 1] - p[:, 0], np.cross(p[:, 2] - p[:, 0], p[:, 3] - p[:, 0]))).sum() / 6
    assert volume == pytest.approx(s.volume, rel=1e-12) and seconds > 0
    c = nodes[faces]
    area = 0.5 * np.linalg.norm(np.cross(c[:, 1] - c[:, 0], c[:, 2] - c[:, 0]), axis=1)
    for g, name in enumerate(s.names):
        assert area[groups == g].sum() == pytest.approx(s.triangle_areas[s.groups == g].sum(), rel=1e-9), name
    from cpsph.errors import CaseError

    with pytest.raises(CaseError, match="facets of 'zmin' cover"):  # a facet moved to another group: refused
        wrong = groups.copy()
        wrong[np.flatnonzero(groups == 5)[0]] = 4
        fem_tet._check_group_areas(s, nodes, faces, wrong)


def test_cached_surface_is_exact_and_computed_once(fem_tet, tmp_path):
    """Flux q in through xmax, convection out through xmin, insulated elsewhere, on the unit cube: P1 holds
    T = T_inf + q / h + q (x + 1/2) / k exactly, at the dofs and at sampled points; the record comes back
    from the cache on the second call with the same numbers, and meshes nothing then."""
    from cpsph.fem.cached import cached_surface
    from cpsph.problem.case import from_dict

    q, h, T_inf, k = 30.0, 10.0, 5.0, 3.0
    case = from_dict({
        "name": "holed-cube", "domain": {"lower": [-0.5] * 3, "upper": [0.5] * 3}, "particles": {"n": 5},
        "material": {"k": str(k)},
        "boundary": {"heater": {"faces": ["xmax"], "type": "flux", "q": str(q)},
                     "cooler": {"faces": ["xmin"], "type": "convection", "h": str(h), "T_inf": str(T_inf)},
                     "default": {"type": "neumann"}},
    })  # fmt: skip
    s = holed_cube(hole=False)
    points = {"line": np.array([[-0.4, 0.4, 0.0], [0.0, 0.4, 0.3], [0.45, -0.4, -0.2]])}
    meshes = {}
    kw = dict(order=1, spacing=0.4, k=k, rho_c=1.0, samples=points, meshes=meshes, directory=tmp_path)
    first = cached_surface(case, s, **kw)
    exact = T_inf + q / h + q * (points["line"][:, 0] + 0.5) / k
    np.testing.assert_allclose(first["samples"]["line"], exact, rtol=1e-10)
    assert first["regions"]["heater"]["flow"] == pytest.approx(q, rel=1e-10)
    assert first["regions"]["cooler"]["T_mean"] == pytest.approx(T_inf + q / h, rel=1e-10)
    assert abs(first["balance"]) < 1e-9 and not first["from_cache"] and list(meshes) == [0.4]
    meshes.clear()
    second = cached_surface(case, s, **kw)
    assert second["from_cache"] and not meshes
    stored = {key: v for key, v in first.items() if key != "from_cache"}
    assert second == json.loads(json.dumps(stored)) | {"from_cache": True}
    other = cached_surface(case, s, **(kw | {"samples": {"line": points["line"][:2]}}))
    assert not other["from_cache"]  # other points: another record
    assert not cached_surface(case, s, **(kw | {"k": 2 * k}))["from_cache"]  # another k: another record
    # the transient from the steady field stays there: every output's flows are the steady ones, dE/dt ~ 0
    steady_T = lambda x, y, z: T_inf + q / h + q * (x + 0.5) / k  # noqa: E731
    tr = cached_surface(case, s, **(kw | {"T0": steady_T, "times": [0.5, 1.0], "dt": 0.25}))
    assert tr["times"] == [0.5, 1.0] and tr["steps"] == 4 and len(tr["snapshots"]) == 2
    np.testing.assert_allclose(tr["samples"]["line"], exact, rtol=1e-9)  # T at the last output
    for snap in tr["snapshots"]:
        assert snap["regions"]["heater"]["flow"] == pytest.approx(q, rel=1e-10) and abs(snap["rate"]) < 1e-8


# --- particle clouds off-screen (notebook 09's fig18) -----------------------------------------------------------


def test_camera_and_cloud_render():
    from cpsph.viz import cloud

    eye, focus, up = cloud.camera((1.0, 2.0, 3.0), (3.0, 0.0, 4.0), 10.0)
    assert eye == pytest.approx((7.0, 2.0, 11.0)) and focus == (1.0, 2.0, 3.0) and up == (0.0, 0.0, 1.0)
    pytest.importorskip("pyvista")
    x, _ = jittered_lattice(4)
    img = cloud.render_values(x, x[:, 2], (0.0, 0.3), "z", "viridis", cloud.camera(x.mean(axis=0), (1, 1, 1), 1.5),
                              window_size=(160, 120), label="z (m)")  # fmt: skip
    assert img.shape[:2] == (120, 160) and img.std() > 0  # drawn: not one colour


# --- box FEM records (notebooks 07, 08) and the lattice grid ----------------------------------------------------


def test_cached_case_steady_and_transient(tmp_path):
    """k T'' = -f between two held faces (T = 0): the steady record's flows take the source, half each, and
    its extra (T on the lattice) is kept; the transient record has one snapshot per output, from the cache
    the second time."""
    pytest.importorskip("skfem")
    from cpsph.fem.cached import cached_case
    from cpsph.problem.case import from_dict

    f, L, k = 1000.0, 0.3, 2.0
    case = from_dict({
        "name": "slab", "domain": {"lower": [0, 0, 0], "upper": [L, 0.05, 0.05]}, "particles": {"n": 7},
        "material": {"k": str(k)}, "source": {"f": str(f)},
        "boundary": {"xmin": {"type": "dirichlet", "T": "0"}, "xmax": {"type": "dirichlet", "T": "0"},
                     "default": {"type": "neumann"}},
    })  # fmt: skip
    extra = lambda r: {"grid": on_grid(r.x, r.T)[1][:, 0, 0].tolist()}  # noqa: E731
    rec = cached_case(case, order=1, solver="direct", extra=extra, tag="-grid", directory=tmp_path)
    V = L * 0.05**2
    assert rec["regions"]["xmin"]["flow"] == pytest.approx(-f * V / 2, rel=1e-10) and abs(rec["imbalance"]) < 1e-10
    xs = np.linspace(0, L, len(rec["grid"]))
    np.testing.assert_allclose(rec["grid"], f * xs * (L - xs) / (2 * k), atol=1e-10)  # nodally exact (1-D)
    assert not rec["from_cache"] and cached_case(case, order=1, solver="direct", extra=extra, tag="-grid",
                                                 directory=tmp_path)["from_cache"]  # fmt: skip
    tr = cached_case(case, order=1, solver="direct", times=[0.1, 0.2], dt=0.05, directory=tmp_path)
    assert tr["times"] == [0.1, 0.2] and tr["steps"] == 4 and len(tr["snapshots"]) == 2
    assert all(abs(s["imbalance"]) < 1e-8 for s in tr["snapshots"])


def test_cached_box_round_trips_the_fem_result(tmp_path):
    pytest.importorskip("skfem")
    import cpsph
    from cpsph.fem import box
    from cpsph.fem.cached import cached_box

    case = cpsph.load_case("dirichlet-constant", n=5, t_end=0.05, outputs=(0.05,))
    first = cached_box(case, order=1, directory=tmp_path)
    again = cached_box(case, order=1, directory=tmp_path)
    direct = box.solve(case, order=1)
    assert isinstance(again, box.FemResult) and again.e2 == first.e2 == direct.e2 and again.dt == direct.dt
    q2 = cached_box(case, order=2, dt=first.dt, directory=tmp_path)
    assert q2.dt == first.dt and len(list(tmp_path.glob("fem-*.json"))) == 2


def test_on_grid_reorders_and_marks_holes():
    g = np.array([0.0, 0.1, 0.2])
    x = np.stack(np.meshgrid(g, g[:2], g[:1], indexing="ij"), axis=-1).reshape(-1, 3)
    v = x[:, 0] + 10 * x[:, 1]
    order = np.random.default_rng(0).permutation(len(x))[:-1]  # shuffled, one node missing
    axes, grid = on_grid(x[order], v[order])
    assert [len(a) for a in axes] == [3, 2, 1]
    missing = x[np.setdiff1d(np.arange(len(x)), order)[0]]
    for i, j in np.ndindex(3, 2):
        if np.allclose([g[i], g[j]], missing[:2]):
            assert np.isnan(grid[i, j, 0])
        else:
            assert grid[i, j, 0] == pytest.approx(g[i] + 10 * g[j], abs=1e-15)
