"""Surfaces: files read and written with their groups, the checks that refuse what bounds no solid, and
constructive shapes built into closed surfaces of the analytic (or exactly known polygonal) volume."""

import math
import subprocess
import sys
import time

import numpy as np
import pytest

from cpsph.errors import CaseError
from cpsph.problem.shapes import build, missing_parts, parse_parts, parse_segments
from cpsph.problem.surface import Surface, check_surface, self_intersections
from cpsph.problem.surface_files import read_surface, weld, write_stl, write_surface

manifold3d = pytest.importorskip("manifold3d")
pytest.importorskip("meshio")

BRACKET = {
    "plate": {"shape": "box", "lower": [0, 0, 0], "upper": [0.1, 0.06, 0.01]},
    "web": {"shape": "box", "lower": [0, 0, 0], "upper": [0.01, 0.06, 0.08]},
    "hole": {
        "shape": "cylinder",
        "start": [0.05, 0.03, -0.01],
        "end": [0.05, 0.03, 0.02],
        "radius": 0.005,
        "operation": "subtract",
    },
}


def bracket_volume(n):
    """Plate + web less their overlap, less the hole: a prism on the inscribed n-gon through the plate."""
    return 0.1 * 0.06 * 0.01 + 0.01 * 0.06 * 0.07 - 0.01 * (n / 2) * 0.005**2 * math.sin(2 * math.pi / n)


def of_manifold(solid, name="surface"):
    mesh = solid.to_mesh64()
    t = np.asarray(mesh.tri_verts, dtype=np.int64)
    return Surface(np.asarray(mesh.vert_properties)[:, :3].copy(), t, np.zeros(len(t), dtype=np.int64), (name,))


def concatenated(*surfaces):
    """Surfaces side by side in one mesh, without a boolean (what a careless export gives)."""
    offsets = np.cumsum([0] + [len(s.vertices) for s in surfaces])
    v = np.concatenate([s.vertices for s in surfaces])
    t = np.concatenate([s.triangles + o for s, o in zip(surfaces, offsets)])
    return Surface(v, t, np.zeros(len(t), dtype=np.int64), ("surface",))


def with_triangles(surface, triangles):
    return Surface(surface.vertices, triangles, np.zeros(len(triangles), dtype=np.int64), ("surface",))


def refusal(surface, field="domain.file"):
    with pytest.raises(CaseError) as info:
        check_surface(surface, field)
    assert info.value.field == field
    assert "\n" not in str(info.value)
    return info.value.reason


@pytest.fixture(scope="module")
def bracket():
    return build(parse_parts(BRACKET, 128), 128)


@pytest.fixture(scope="module")
def sphere():
    return of_manifold(manifold3d.Manifold.sphere(1.0, 64))


# ---------------------------------------------------------------------------------------------------------------
# files
# ---------------------------------------------------------------------------------------------------------------


@pytest.mark.parametrize("suffix", [".stl", ".obj", ".vtu", ".vtk", ".vtp", ".msh", ".ply"])
def test_round_trip_keeps_the_surface_and_where_it_can_the_names(bracket, tmp_path, suffix):
    if suffix in (".vtu", ".vtk", ".vtp"):
        pytest.importorskip("pyvista")
    path = tmp_path / f"bracket{suffix}"
    write_surface(bracket, path)
    back = read_surface(path)
    check_surface(back)
    assert np.array_equal(back.vertices, bracket.vertices)  # one order (canonical): the same arrays
    assert np.array_equal(back.triangles, bracket.triangles)
    assert back.volume == pytest.approx(bracket.volume, rel=1e-13)
    assert back.area == pytest.approx(bracket.area, rel=1e-13)
    if suffix == ".ply":  # meshio's PLY keeps no cell data
        assert back.names == ("surface",)
    else:
        assert back.names == ("plate", "web", "hole") and np.array_equal(back.groups, bracket.groups)
        for k, name in enumerate(bracket.names):
            assert back.triangle_areas[back.groups == back.names.index(name)].sum() == pytest.approx(
                bracket.triangle_areas[bracket.groups == k].sum(), rel=1e-12
            )
    assert back.source == path.name


def test_binary_stl_is_welded_into_a_closed_sphere(tmp_path):
    sphere = of_manifold(manifold3d.Manifold.sphere(0.3, 96))
    write_stl(sphere, tmp_path / "ball.stl", ascii=False)
    assert (tmp_path / "ball.stl").stat().st_size == 84 + 50 * len(sphere.triangles)
    back = read_surface(tmp_path / "ball.stl", scale=2.0)
    check_surface(back)
    assert len(back.vertices) == len(back.triangles) // 2 + 2  # Euler: V - E + T = 2, E = 3T/2
    assert back.names == ("surface",)
    assert back.volume == pytest.approx(8 * sphere.volume, rel=1e-6)  # float32 corners


def test_msh_physical_groups_are_the_names(tmp_path):
    import meshio

    cube = of_manifold(manifold3d.Manifold.cube((1.0, 2.0, 3.0)))
    top = (cube.corners[:, :, 2] == 3.0).all(axis=1)
    physical = np.where(top, 7, 3).astype(np.int32)
    fields = {"lid": np.array([7, 2]), "walls and floor": np.array([3, 2]), "body": np.array([1, 3])}
    mesh = meshio.Mesh(
        cube.vertices,
        [("triangle", cube.triangles)],
        cell_data={"gmsh:physical": [physical], "gmsh:geometrical": [physical]},
        field_data=fields,
    )
    meshio.write(tmp_path / "box.msh", mesh, file_format="gmsh22", binary=False)
    back = read_surface(tmp_path / "box.msh")
    check_surface(back)
    assert back.names == ("walls_and_floor", "lid")  # ordered by id; a bare key; the volume group has no triangle
    assert (back.groups == 1).sum() == 2 and back.volume == pytest.approx(6.0, rel=1e-14)


def test_ascii_stl_solids_are_groups_with_clean_unique_names(tmp_path):
    v = np.array([[0, 0, 0], [1, 0, 0], [0, 1, 0], [0, 0, 1.0]])
    tris = [(0, 2, 1), (0, 1, 3), (0, 3, 2), (1, 2, 3)]

    def facets(ts):
        return "".join(
            "facet normal 0 0 0\r\n outer loop\r\n"
            + "".join(f"  vertex {x!r} {y!r} {z!r}\r\n" for x, y, z in v[list(t)].tolist())
            + " endloop\r\nendfacet\r\n"
            for t in ts
        )

    text = (
        f"solid my part!\r\n{facets(tris[:1])}endsolid my part!\r\n"
        f"solid my part?\r\n{facets(tris[1:2])}endsolid\r\n"
        f"solid\r\n{facets(tris[2:3])}endsolid\r\n"
        f"solid my part!\r\n{facets(tris[3:])}endsolid my part!\r\n"
    )
    (tmp_path / "tet.stl").write_text(text)
    back = read_surface(tmp_path / "tet.stl")
    check_surface(back)
    assert back.names == ("my_part_", "my_part__2", "solid_3")  # the same name twice is one group
    assert np.bincount(back.groups).tolist() == [2, 1, 1]
    assert len(back.vertices) == 4 and back.volume == pytest.approx(1 / 6, rel=1e-15)


def test_quads_are_split_and_other_cells_refused(tmp_path):
    corners = [[x, y, z] for x in (0, 1) for y in (0, 1) for z in (0, 1)]
    quads = [(0, 1, 3, 2), (4, 6, 7, 5), (0, 4, 5, 1), (2, 3, 7, 6), (0, 2, 6, 4), (1, 5, 7, 3)]  # outward
    obj = "".join(f"v {x} {y} {z}\n" for x, y, z in corners) + "".join(
        "f " + " ".join(str(i + 1) for i in q) + "\n" for q in quads
    )
    (tmp_path / "cube.obj").write_text(obj)
    cube = read_surface(tmp_path / "cube.obj")
    check_surface(cube)
    assert len(cube.triangles) == 12 and cube.volume == pytest.approx(1.0, rel=1e-15)
    (tmp_path / "penta.obj").write_text(
        "".join(f"v {math.cos(a)} {math.sin(a)} 0\n" for a in range(5)) + "f 1 2 3 4 5\n"
    )
    with pytest.raises(CaseError, match=r"type 'polygon'.*export triangles") as info:
        read_surface(tmp_path / "penta.obj", field="domain.file")
    assert info.value.field == "domain.file"


def test_files_that_cannot_be_read_are_refused_in_one_line(tmp_path):
    import meshio

    (tmp_path / "empty.stl").write_bytes(b"")
    (tmp_path / "junk.stl").write_bytes(b"\x00\x01 not an stl")
    (tmp_path / "junk.ply").write_text("this is not a ply file\n")
    (tmp_path / "model.xyz").write_text("1 2 3\n")
    (tmp_path / "solid.stl").write_text("solid nothing\nendsolid nothing\n")
    (tmp_path / "bad.obj").write_text("v 0 0 0\nv 1 0 0\nv 0 1 0\nf 1 2 9\n")
    meshio.write(tmp_path / "lines.vtu", meshio.Mesh(np.eye(3), [("line", np.array([[0, 1], [1, 2]]))]))
    cases = {
        "missing.stl": "no file",
        "empty.stl": "is empty",
        "junk.stl": "neither an ASCII STL",
        "junk.ply": "cannot read junk.ply|has no triangles",
        "model.xyz": "cannot read model.xyz",
        "solid.stl": "has no triangles",
        "bad.obj": "corners outside its 3 vertices",
        "lines.vtu": "has no triangles",
    }
    for name, message in cases.items():
        with pytest.raises(CaseError, match=message) as info:
            read_surface(tmp_path / name, field="domain.file")
        assert info.value.field == "domain.file" and "\n" not in str(info.value)
        if "cannot read" in str(info.value):
            assert "STL (ASCII or binary), OBJ, PLY" in str(info.value)


def test_weld_merges_near_duplicates_and_drops_degenerate_triangles():
    v = np.array([[0, 0, 0], [1, 0, 0], [0, 1, 0], [1e-12, 0, 0], [0.5, 0, 0], [2, 0, 0]], dtype=float)
    t = np.array([[0, 1, 2], [3, 1, 2], [0, 3, 1], [0, 4, 5]])  # 2 repeats 0 after welding; 3 has no area
    v2, t2, g2 = weld(v, t, np.array([0, 1, 2, 3]))
    assert len(v2) == 3 and t2.tolist() == [[0, 1, 2], [0, 1, 2]] and g2.tolist() == [0, 1]


def test_importing_the_readers_loads_no_optional_dependency():
    code = (
        "import sys, cpsph.problem.surface_files, cpsph.problem.shapes; "
        "bad = [m for m in ('pyvista', 'vtk', 'meshio', 'manifold3d') if m in sys.modules]; assert not bad, bad"
    )
    subprocess.run([sys.executable, "-c", code], check=True, timeout=120)


# ---------------------------------------------------------------------------------------------------------------
# checks
# ---------------------------------------------------------------------------------------------------------------


def test_an_open_surface_is_refused_with_its_first_open_edge(sphere):
    gone = sphere.triangles[5]
    reason = refusal(with_triangles(sphere, np.delete(sphere.triangles, 5, axis=0)))
    assert reason.startswith("the surface is not closed: 3 open edges, the first from (")
    assert "pymeshfix.MeshFix(v, f).repair()" in reason and "export it as a closed solid" in reason
    corners = {"(" + ", ".join(f"{c:.6g}" for c in sphere.vertices[i]) + ")" for i in gone}
    assert sum(c in reason for c in corners) == 2  # the open edge is one of the removed triangle's


def test_a_flipped_triangle_is_refused_as_inconsistent(sphere):
    t = sphere.triangles.copy()
    t[7] = t[7, ::-1]
    reason = refusal(with_triangles(sphere, t), field="domain.parts")
    assert reason.startswith("the triangles are not consistently oriented: 3 edges are traversed in the same")
    assert "auto_orient_normals=True" in reason


def test_inward_normals_are_refused_with_the_volume(sphere):
    reason = refusal(with_triangles(sphere, sphere.triangles[:, ::-1]))
    assert reason.startswith(f"the normals point inwards (enclosed volume {-sphere.volume:.6g}): flip the winding")
    assert "optional" in reason  # pymeshfix is suggested, never required


def test_each_separate_piece_is_wound_for_its_nesting(sphere):
    small = Surface(0.5 * sphere.vertices, sphere.triangles, sphere.groups, sphere.names)
    cavity = Surface(small.vertices, small.triangles[:, ::-1], small.groups, small.names)
    hollow = concatenated(sphere, cavity)  # a shell: the cavity's normals point into it
    check_surface(hollow)
    assert hollow.volume == pytest.approx(sphere.volume * (1 - 0.125), rel=1e-14)
    reason = refusal(concatenated(sphere, small))  # the cavity wound as a solid
    assert reason.startswith("one of the surface's 2 separate pieces, the one through (")
    assert f"is wound the wrong way (enclosed volume {small.volume:.6g}, inside 1 other pieces" in reason
    away = Surface(small.vertices + [3.0, 0, 0], cavity.triangles, cavity.groups, cavity.names)
    assert "inside 0 other pieces" in refusal(concatenated(sphere, away))  # total volume > 0, one piece inwards
    shell = {"ball": {"shape": "sphere", "centre": [0, 0, 0], "radius": 1.0}}
    shell["void"] = {"shape": "sphere", "centre": [0.1, 0, 0], "radius": 0.5, "operation": "subtract"}
    check_surface(build(parse_parts(shell, 32), 32))


def test_edges_of_more_than_two_triangles_are_refused():
    a = of_manifold(manifold3d.Manifold.cube((1.0, 1.0, 1.0)))
    b = of_manifold(manifold3d.Manifold.cube((1.0, 1.0, 1.0)).translate((1.0, 1.0, 0.0)))
    both = concatenated(a, b)  # two cubes on one edge, welded: that edge has four triangles
    v, t, g = weld(both.vertices, both.triangles, both.groups)
    reason = refusal(Surface(v, t, g, ("surface",)))
    assert reason.startswith("the surface is not manifold: 1 edges are shared by more than two triangles, the first")
    assert "(1, 1, 0)" in reason and "(1, 1, 1)" in reason


def test_a_doubled_sheet_encloses_no_volume():
    v = np.array([[0, 0, 0], [1, 0, 0], [0, 1, 0.0]])
    reason = refusal(Surface(v, np.array([[0, 1, 2], [0, 2, 1]]), np.zeros(2, dtype=np.int64), ("s",)))
    assert reason.startswith("the surface encloses no volume")


def test_overlapping_spheres_without_a_boolean_intersect(sphere):
    shifted = Surface(sphere.vertices + [0.5, 0.0, 0.0], sphere.triangles, sphere.groups, sphere.names)
    reason = refusal(concatenated(sphere, shifted))
    count = int(reason.split(": ")[1].split()[0])
    assert count > 50 and "boolean union" in reason
    assert "pairs of triangles cross or overlap, the first near (0.25, " in reason  # on the plane x = 0.25


def test_a_box_with_a_corner_pushed_through_the_opposite_face_intersects():
    box = of_manifold(manifold3d.Manifold.cube((1.0, 1.0, 1.0)))
    v = box.vertices.copy()
    corner = int(np.flatnonzero((v == 1.0).all(axis=1))[0])
    v[corner] = [0.8, 0.7, -0.5]  # through the floor z = 0
    reason = refusal(Surface(v, box.triangles, box.groups, box.names))
    assert reason.startswith("the surface intersects itself: ")


def test_coincident_solids_intersect_and_touching_ones_do_not():
    box = of_manifold(manifold3d.Manifold.cube((1.0, 1.0, 1.0)))
    assert refusal(concatenated(box, box)).startswith("the surface intersects itself")
    cases = (
        ((1.0, 1.0, 0.0), False),  # along an edge: touching
        ((1.0, 1.0, 1.0), False),  # at a corner: touching
        ((1.0, 0.2, 0.3), True),  # face to face: the two faces overlap (a union has no face there)
        ((0.0, 0.0, 1.0 - 1e-9), True),  # overlapping by 1e-9: crossing
        ((0.0, 0.0, 1.0 + 1e-9), False),  # apart by 1e-9
    )
    for shift, crossings in cases:
        other = of_manifold(manifold3d.Manifold.cube((1.0, 1.0, 1.0)).translate(shift))
        both = concatenated(box, other)
        assert (self_intersections(both.vertices, both.triangles)[0] > 0) == crossings, shift


def test_self_intersection_check_of_a_100k_triangle_sphere():
    big = of_manifold(manifold3d.Manifold.sphere(1.0, 448))
    assert len(big.triangles) > 100_000
    self_intersections(big.vertices[:10], big.triangles[:4] % 10)  # compiled
    times = []
    for _ in range(3):
        start = time.perf_counter()
        found = self_intersections(big.vertices, big.triangles)
        times.append(time.perf_counter() - start)
    start = time.perf_counter()
    check_surface(big)
    print(
        f"\nself-intersection test of {len(big.triangles)} triangles: {np.median(times):.3f} s (median of 3); "
        f"check_surface {time.perf_counter() - start:.3f} s"
    )
    assert found[0] == 0


def test_long_slivers_are_not_taken_for_crossings():
    for length, radius, n in [(100.0, 0.01, 64), (1000.0, 0.001, 16), (10.0, 1e-4, 128)]:
        rod = manifold3d.Manifold.cylinder(length, radius, -1.0, n).rotate((31.0, 47.0, 13.0)).translate((5, -3, 2))
        check_surface(of_manifold(rod))


# ---------------------------------------------------------------------------------------------------------------
# constructive shapes
# ---------------------------------------------------------------------------------------------------------------


def test_l_bracket_with_a_bolt_hole(bracket):
    check_surface(bracket, "domain.parts")
    assert bracket.names == ("plate", "web", "hole") and bracket.source == "constructive shape"
    assert bracket.volume == pytest.approx(bracket_volume(128), rel=1e-12)
    assert bracket.volume == pytest.approx(bracket_volume(10**9), rel=1e-3)  # the round hole
    hole = bracket.triangle_areas[bracket.groups == 2].sum()
    assert hole == pytest.approx(0.01 * 128 * 2 * 0.005 * math.sin(math.pi / 128), rel=1e-12)  # its wall
    normals = bracket.face_normals[bracket.groups == 2]
    centres = bracket.corners[bracket.groups == 2].mean(axis=1)
    inward = np.einsum("ij,ij->i", normals[:, :2], centres[:, :2] - [0.05, 0.03])
    assert (inward < 0).all()  # the hole's wall faces into the hole: out of the solid


def test_a_subtraction_that_misses_is_reported():
    doc = dict(BRACKET, hole=dict(BRACKET["hole"], start=[0.5, 0.5, 0.0], end=[0.5, 0.5, 0.1]))
    parts = parse_parts(doc, 64)
    surface = build(parts, 64)
    assert surface.names == ("plate", "web") and missing_parts(parts, surface) == ("hole",)
    assert surface.volume == pytest.approx(bracket_volume(10**9) + 0.01 * math.pi * 0.005**2, rel=1e-12)
    check_surface(surface)


@pytest.mark.parametrize("axis", ["x", "y", "z"])
@pytest.mark.parametrize("clockwise", [False, True])
def test_extrusions_along_each_axis(axis, clockwise):
    points = [[0, 0], [0.05, 0], [0.05, 0.02], [0.02, 0.02], [0.0, 0.05]]
    doc = {
        "rib": {
            "shape": "extrusion",
            "polygon": points[::-1] if clockwise else points,
            "axis": axis,
            "range": [0.01, 0.03],
        }
    }
    surface = build(parse_parts(doc))
    check_surface(surface)
    area = 0.5 * abs(sum(a0 * b1 - a1 * b0 for (a0, b0), (a1, b1) in zip(points, points[1:] + points[:1])))
    assert surface.volume == pytest.approx(area * 0.02, rel=1e-12)
    lo, hi = surface.bounds
    a, b, c = {"x": (1, 2, 0), "y": (2, 0, 1), "z": (0, 1, 2)}[axis]  # (a, b) the polygon's plane, c the axis
    assert [lo[a], lo[b], lo[c], hi[a], hi[b], hi[c]] == pytest.approx([0, 0, 0.01, 0.05, 0.05, 0.03])


@pytest.mark.parametrize("segments", [16, 64, 128])
def test_torus_volume(segments):
    doc = {"ring": {"shape": "torus", "centre": [1.0, -2.0, 0.5], "axis": "y", "major": 0.03, "minor": 0.01}}
    surface = build(parse_parts(doc, segments), segments)
    check_surface(surface)
    theta = 2 * math.pi / segments
    polygonal = segments * math.sin(theta) * 0.03 * (segments / 2) * 0.01**2 * math.sin(theta)
    assert surface.volume == pytest.approx(polygonal, rel=1e-12)  # Pappus for the discrete revolve
    exact = 2 * math.pi**2 * 0.03 * 0.01**2
    assert 0 < 1 - surface.volume / exact <= theta**2 / 3
    lo, hi = surface.bounds
    assert [lo[1], hi[1]] == pytest.approx([-2.01, -1.99])  # the ring lies across y


@pytest.mark.parametrize("segments", [16, 128])
def test_sphere_and_oblique_cylinder_volumes(segments):
    theta = 2 * math.pi / segments
    ball = build(parse_parts({"ball": {"shape": "sphere", "centre": [1, 2, 3], "radius": 0.02}}), segments)
    check_surface(ball)
    error = 1 - ball.volume / (4 / 3 * math.pi * 0.02**3)
    assert 0 < error <= 0.59 * theta**2
    assert np.linalg.norm(ball.vertices - [1, 2, 3], axis=1) == pytest.approx(0.02, rel=1e-14)
    start, end = np.array([0.1, -0.2, 0.3]), np.array([-0.4, 0.5, 0.9])
    doc = {"rod": {"shape": "cylinder", "start": start.tolist(), "end": end.tolist(), "radius": 0.05}}
    rod = build(parse_parts(doc, segments), segments)
    check_surface(rod)
    length = np.linalg.norm(end - start)
    assert rod.volume == pytest.approx(length * segments / 2 * 0.05**2 * math.sin(theta), rel=1e-12)
    axial = (rod.vertices - start) @ ((end - start) / length)
    assert [axial.min(), axial.max()] == pytest.approx([0, length], abs=1e-14)
    radial = np.linalg.norm(rod.vertices - start - axial[:, None] * (end - start) / length, axis=1)
    assert radial == pytest.approx(0.05, rel=1e-12)


def test_union_intersection_and_an_empty_result():
    doc = {
        "block": {"shape": "box", "lower": [-1, -1, -1], "upper": [1, 1, 1]},
        "ball": {"shape": "sphere", "centre": [1, 1, 1], "radius": 0.5},
        "cap": {"shape": "box", "lower": [-2, -2, -2], "upper": [2, 2, 1.2], "operation": "intersect"},
    }
    surface = build(parse_parts(doc, 32), 32)
    check_surface(surface)
    assert surface.names == ("block", "ball", "cap")  # the cap's top plane cuts the ball
    empty = {"a": doc["block"], "b": dict(doc["block"], operation="subtract")}
    with pytest.raises(CaseError, match="leave nothing") as info:
        build(parse_parts(empty))
    assert info.value.field == "domain.parts"


def test_parts_are_hashable_and_equal_when_parsed_twice():
    a, b = parse_parts(BRACKET, 128), parse_parts(BRACKET, 128)
    assert a == b and hash(a) == hash(b)
    assert all(isinstance(x, float) for part in a for x in getattr(part, "lower", (0.0,)))


BAD_PARTS = [
    ({"p q": {"shape": "box"}}, "domain.parts.'p q'", "1 to 40 letters"),
    ({"a": {"shape": "cone"}}, "domain.parts.a.shape", "must be one of"),
    ({"a": {"lower": [0, 0, 0]}}, "domain.parts.a.shape", "missing"),
    ({"a": {"shape": "box", "lower": [0, 0, 0]}}, "domain.parts.a.upper", "missing"),
    (
        {"a": {"shape": "box", "lower": [0, 0, 0], "upper": [1, 1, 1], "colour": 3}},
        "domain.parts.a.colour",
        "unknown key",
    ),
    ({"a": {"shape": "box", "lower": [0, 0], "upper": [1, 1, 1]}}, "domain.parts.a.lower", "list of 3 numbers"),
    ({"a": {"shape": "box", "lower": [0, 0, 0], "upper": [1, 0, 1]}}, "domain.parts.a.upper", "empty"),
    ({"a": {"shape": "sphere", "centre": [0, 0, 0], "radius": 0}}, "domain.parts.a.radius", "> 0"),
    ({"a": {"shape": "sphere", "centre": [0, 0, 0], "radius": -1.0}}, "domain.parts.a.radius", "> 0"),
    ({"a": {"shape": "cylinder", "start": [0, 0, 0], "end": [0, 0, 0], "radius": 1}}, "domain.parts.a.end", "differ"),
    (
        {"a": {"shape": "sphere", "centre": [0, 0, 0], "radius": 1, "operation": "subtract"}},
        "domain.parts.a.operation",
        "first part",
    ),
    (
        {"a": {"shape": "sphere", "centre": [0, 0, 0], "radius": 1, "operation": "xor"}},
        "domain.parts.a.operation",
        "one of",
    ),
    (
        {"a": {"shape": "torus", "centre": [0, 0, 0], "axis": "z", "major": 1, "minor": 1}},
        "domain.parts.a.minor",
        "< major",
    ),
    (
        {"a": {"shape": "torus", "centre": [0, 0, 0], "axis": "w", "major": 2, "minor": 1}},
        "domain.parts.a.axis",
        "one of",
    ),
    (
        {"a": {"shape": "extrusion", "polygon": [[0, 0], [1, 0]], "axis": "z", "range": [0, 1]}},
        "domain.parts.a.polygon",
        "3 to",
    ),
    (
        {"a": {"shape": "extrusion", "polygon": [[0, 0], [1, 0], [2, 0]], "axis": "z", "range": [0, 1]}},
        "domain.parts.a.polygon",
        "zero area",
    ),
    (
        {"a": {"shape": "extrusion", "polygon": [[0, 0], [1, 1], [1, 0], [0, 1]], "axis": "z", "range": [0, 1]}},
        "domain.parts.a.polygon",
        "not simple",
    ),
    (
        {"a": {"shape": "extrusion", "polygon": [[0, 0], [2, 0], [1, 0], [1, 1]], "axis": "z", "range": [0, 1]}},
        "domain.parts.a.polygon",
        "not simple",
    ),
    (
        {
            "a": {
                "shape": "extrusion",
                "polygon": [[0, 0], [1, 0], [1, 1], [1, 1], [0, 1]],
                "axis": "z",
                "range": [0, 1],
            }
        },
        "domain.parts.a.polygon",
        "not simple",
    ),
    (
        {"a": {"shape": "extrusion", "polygon": [[0, 0], [1, 0], [0, 1]], "axis": "z", "range": [1, 1]}},
        "domain.parts.a.range",
        "to > from",
    ),
    (
        {"a": {"shape": "extrusion", "polygon": [[0, 0], [1, 0], ["x", 1]], "axis": "z", "range": [0, 1]}},
        "domain.parts.a.polygon",
        "number",
    ),
    ({"a": 3}, "domain.parts.a", "must be a table"),
    ({"a": {"shape": "sphere", "centre": [0, 0, 0], "radius": 1e308}}, "domain.parts.a.radius", "within"),
    ({}, "domain.parts", "at least one"),
]


@pytest.mark.parametrize(("doc", "field", "message"), BAD_PARTS)
def test_bad_parts_are_refused_naming_the_key(doc, field, message):
    with pytest.raises(CaseError, match=message) as info:
        parse_parts(doc)
    assert info.value.field == field
    assert "\n" not in str(info.value)


def test_box_corners_are_exact_and_the_work_is_bounded():
    box = build(parse_parts({"b": {"shape": "box", "lower": [0.1, 0.2, 0.3], "upper": [0.3, 0.7, 1.1]}}))
    assert [v.tolist() for v in box.bounds] == [[0.1, 0.2, 0.3], [0.3, 0.7, 1.1]]  # not lower + (upper - lower)
    assert set(np.unique(box.vertices).tolist()) == {0.1, 0.2, 0.3, 0.7, 1.1}
    ring = {"shape": "torus", "centre": [0, 0, 0], "axis": "z", "major": 2, "minor": 1}
    with pytest.raises(CaseError, match="about 16,777,216 triangles") as info:
        parse_parts({"a": ring, "b": dict(ring, axis="x")}, 2048)
    assert info.value.field == "domain.segments"


def test_segments_are_checked():
    assert parse_segments(None) == 128 and parse_segments(16) == 16
    for bad in (8, 4096, 64.0, True, "128"):
        with pytest.raises(CaseError) as info:
            parse_segments(bad)
        assert info.value.field == "domain.segments"
