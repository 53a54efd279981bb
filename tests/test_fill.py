"""The surface filler (cpsph.discretise.fill): lattice-aligned boxes come out exactly (counts, patches,
normals, volumes), curved solids converge (volume, area, normals at 20 particles across), the particles keep
their distances, rotation changes little, and bad surfaces are refused in one line."""

import numpy as np
import pytest
from scipy.spatial import cKDTree
from scipy.spatial.transform import Rotation

from cpsph.discretise import closest
from cpsph.discretise.fill import fill
from cpsph.errors import CaseError
from cpsph.problem.surface import Surface

m3 = pytest.importorskip("manifold3d")


def surface_of(manifold, groups=None, names=("surface",)):
    mesh = manifold.to_mesh()
    V = np.asarray(mesh.vert_properties)[:, :3].astype(float)
    F = np.asarray(mesh.tri_verts).astype(np.int64)
    return Surface(V, F, np.zeros(len(F), np.int64) if groups is None else groups(V[F]), names, "test")


def rotated(s, angles):
    R = Rotation.from_euler("zyx", angles).as_matrix()
    return Surface(s.vertices @ R.T, s.triangles, s.groups, s.names, s.source), R


def samples(s, d0):
    C = np.ascontiguousarray(s.vertices[s.triangles])
    return closest.surface_samples(C, s.triangle_areas, s.triangle_areas > 0, 0.25 * d0)[0]


def distance_to(s, points):
    """Unsigned distance to the triangles by VTK (an independent implementation)."""
    vtk = pytest.importorskip("vtk")
    from vtk.util.numpy_support import numpy_to_vtk, numpy_to_vtkIdTypeArray

    pts = vtk.vtkPoints()
    pts.SetData(numpy_to_vtk(s.vertices, deep=True))
    cells = vtk.vtkCellArray()
    offsets = numpy_to_vtkIdTypeArray(np.arange(0, 3 * len(s.triangles) + 1, 3, dtype=np.int64), deep=True)
    cells.SetData(offsets, numpy_to_vtkIdTypeArray(s.triangles.ravel().astype(np.int64), deep=True))
    poly = vtk.vtkPolyData()
    poly.SetPoints(pts)
    poly.SetPolys(cells)
    d = vtk.vtkImplicitPolyDataDistance()
    d.SetInput(poly)
    return np.abs(np.array([d.EvaluateFunction(p) for p in points]))


def L_inside(p):
    a = np.all((p >= 0) & (p <= [2, 1, 1]), axis=1)
    b = np.all((p >= 0) & (p <= [1, 1, 2]), axis=1)
    return a | b


def L_faces(p, e=1e-6):
    """The outward axis normals of the L's faces through each point (a face holds p where a point beside
    p, moved tangentially, is inside with its step along the normal outside)."""
    out = []
    for q in p:
        found = set()
        for ax in range(3):
            t = [i for i in range(3) if i != ax]
            for sign in (-1.0, 1.0):
                n = np.zeros(3)
                n[ax] = sign
                for a in (-1, 1):
                    for b in (-1, 1):
                        r = q.copy()
                        r[t[0]] += a * e
                        r[t[1]] += b * e
                        if (
                            L_inside(r[None])[0]
                            and L_inside((r - e * n)[None])[0]
                            and not L_inside((r + e * n)[None])[0]
                        ):
                            found.add(tuple(n))
        out.append(found)
    return out


@pytest.fixture(scope="module")
def bracket():
    s = surface_of(m3.Manifold.cube([2, 1, 1]) + m3.Manifold.cube([1, 1, 2]))
    return s, fill(s, 0.1)


def test_an_aligned_cube_is_the_lattice_with_trapezoidal_volumes():
    d0 = 0.1
    f = fill(surface_of(m3.Manifold.cube([1, 1, 1])), d0)
    assert f.N == 11**3 and f.n_interior == 9**3
    g = np.arange(11) * d0
    lattice = np.stack(np.meshgrid(g, g, g, indexing="ij"), -1).reshape(-1, 3)
    assert cKDTree(lattice).query(f.x)[0].max() < 1e-12
    faces = ((np.abs(f.x) < 1e-12) | (np.abs(f.x - 1) < 1e-12)).sum(axis=1)
    assert np.allclose(f.volume, d0**3 / 2.0**faces, rtol=1e-12, atol=0)  # the Voronoi cells clipped by the cube
    assert np.array_equal(np.bincount(f.patch_particle, minlength=f.N), faces)
    assert f.patch_area.sum() == pytest.approx(6.0, rel=1e-13)
    assert np.abs(np.abs(f.patch_normal).max(axis=1) - 1).max() == 0.0


def test_an_aligned_bracket_has_the_exact_interior_patches_and_volume(bracket):
    s, f = bracket
    d0 = f.d0
    g = np.arange(-2, 23) * d0
    P = np.stack(np.meshgrid(g, g, g, indexing="ij"), -1).reshape(-1, 3)
    strictly = np.ones(len(P), bool)
    for sign in np.array(np.meshgrid([-1, 1], [-1, 1], [-1, 1])).reshape(3, -1).T:
        strictly &= L_inside(P + 1e-6 * sign)
    assert f.n_interior == strictly.sum()  # the lattice points at distance >= d0/2 (so >= d0) from the faces
    assert cKDTree(P[strictly]).query(f.x[: f.n_interior])[0].max() < 1e-12
    on = L_inside(P) & ~strictly
    xb = f.x[f.n_interior :]
    assert len(xb) == on.sum() and cKDTree(P[on]).query(xb)[0].max() < 1e-12
    expected = L_faces(xb)
    for i, faces in enumerate(expected):
        mine = {tuple(n) for n in f.patch_normal[f.patch_particle == f.n_interior + i]}
        assert mine == faces, (xb[i], mine, faces)
    counts = np.bincount([len(e) for e in expected])
    assert counts[2] > 0 and counts[3] == 12  # edges two patches, the 12 corners three
    assert f.volume.sum() == pytest.approx(3.0, rel=1e-13)
    assert f.patch_area.sum() == pytest.approx(14.0, rel=1e-13)


def test_rotation_changes_the_count_and_volume_little(bracket):
    s, f = bracket
    for angles in ([0.37, 0.91, -0.52], [1.1, -0.3, 0.7]):
        s2, R = rotated(s, angles)
        f2 = fill(s2, f.d0)
        assert abs(f2.N / f.N - 1) < 0.02
        assert f2.volume.sum() == pytest.approx(3.0, rel=1e-3)
        assert f2.patch_area.sum() == pytest.approx(14.0, rel=1e-12)
        per = np.bincount(f2.patch_particle - f2.n_interior)
        assert (per == 3).sum() == 12  # the corners
        axes = f2.patch_normal @ R  # back in the bracket's frame: axis normals
        assert np.abs(np.abs(axes).max(axis=1) - 1).max() < 1e-12
        spacing = cKDTree(f2.x).query(f2.x, k=2)[0][:, 1]
        assert spacing.min() >= 0.5 * f.d0 * (1 - 1e-9)


def sphere_normal(x):
    return x / np.linalg.norm(x, axis=1)[:, None]


def torus_normal(x, R=2.0):
    ring = np.column_stack([x[:, :2] * (R / np.linalg.norm(x[:, :2], axis=1))[:, None], np.zeros(len(x))])
    return sphere_normal(x - ring)


CURVED = {
    # name: (solid, spacing (20 particles across), exact volume, exact area, exact normal)
    "sphere": (lambda: m3.Manifold.sphere(1.0, 128), 2 / 19, 4 / 3 * np.pi, 4 * np.pi, sphere_normal),
    "torus": (
        lambda: m3.Manifold.revolve(m3.CrossSection.circle(0.7, 64).translate([2.0, 0.0]), 128),
        1.4 / 19,
        2 * np.pi**2 * 2.0 * 0.7**2,
        4 * np.pi**2 * 2.0 * 0.7,
        torus_normal,
    ),
}


@pytest.mark.parametrize("name", list(CURVED))
def test_curved_solids_at_twenty_across(name):
    solid, d0, volume, area, exact_normal = CURVED[name]
    s = surface_of(solid())
    f = fill(s, d0)
    assert f.volume.sum() == pytest.approx(volume, rel=0.01)
    assert f.volume.sum() == pytest.approx(s.volume, rel=0.002)
    assert f.patch_area.sum() == pytest.approx(area, rel=0.01)
    assert f.patch_area.sum() == pytest.approx(s.area, rel=1e-12)
    xb = f.x[f.n_interior :]
    nb = f.normal[f.n_interior :]
    angle = np.degrees(np.arccos(np.clip(np.einsum("ij,ij->i", nb, exact_normal(xb)), -1, 1)))
    assert angle.max() < 2.0
    assert np.array_equal(np.bincount(f.patch_particle - f.n_interior), np.ones(len(xb), int))  # smooth: one each
    assert np.allclose(f.patch_normal, f.normal[f.patch_particle], rtol=0, atol=0)
    assert distance_to(s, xb).max() < 1e-9
    assert distance_to(s, f.x[: f.n_interior]).min() >= 0.5 * d0 * (1 - 1e-9)
    hole = cKDTree(xb).query(samples(s, d0))[0].max()
    assert hole < 0.9 * d0
    assert cKDTree(f.x).query(f.x, k=2)[0][:, 1].min() >= 0.5 * d0 * (1 - 1e-9)
    assert np.all(f.volume > 0) and np.all(f.normal[: f.n_interior] == 0)


def test_the_sphere_is_on_its_facets_and_groups_split_the_patches():
    """Two named halves: a border loop of particles with one patch per half, areas per group exact."""
    s = surface_of(
        m3.Manifold.sphere(1.0, 96), lambda c: (c[:, :, 2].mean(axis=1) > 0).astype(np.int64), ("lower", "upper")
    )
    d0 = 2 / 15
    f = fill(s, d0)
    r = np.linalg.norm(f.x[f.n_interior :], axis=1)
    vertex = np.linalg.norm(s.vertices, axis=1)  # 1 to float32 rounding
    plane = np.abs(np.einsum("ij,ij->i", s.face_normals, s.corners[:, 0]))  # the facets' planes' distances
    assert r.max() <= vertex.max() + 1e-12 and r.min() >= plane.min() - 1e-12
    for g in range(2):
        assert f.patch_area[f.patch_group == g].sum() == pytest.approx(s.triangle_areas[s.groups == g].sum(), rel=1e-12)
    two = np.flatnonzero(np.bincount(f.patch_particle) == 2)
    assert len(two) > 0 and np.abs(f.x[two, 2]).max() < 1e-9  # the border is the equator
    assert np.allclose(f.patch_normal, f.normal[f.patch_particle], atol=1e-12)  # smooth across the border


def test_the_same_output_every_run(bracket):
    s, _ = bracket
    s2, _ = rotated(s, [0.2, 0.4, 0.6])
    a, b = fill(s2, 0.1), fill(s2, 0.1)
    for field in ("x", "volume", "patch_particle", "patch_normal", "patch_area", "patch_group", "normal"):
        assert np.array_equal(getattr(a, field), getattr(b, field)), field


def test_an_origin_shifts_the_lattice():
    s = surface_of(m3.Manifold.cube([1, 1, 1]))
    f = fill(s, 0.1, origin=(0.05, 0.05, 0.05))
    assert f.n_interior == 10**3  # the points 0.05 + 0.1 i are all d0/2 from the faces
    assert f.volume.sum() == pytest.approx(1.0, rel=1e-12)
    assert np.all(f.volume[: f.n_interior] <= f.d0**3 * (1 + 1e-12))


def test_bad_input_is_one_line():
    cube = surface_of(m3.Manifold.cube([1, 1, 1]))
    open_box = Surface(cube.vertices, cube.triangles[1:], cube.groups[1:], cube.names, "box.stl")
    with pytest.raises(CaseError, match="not closed"):
        fill(open_box, 0.1)
    flipped = Surface(cube.vertices, np.vstack([cube.triangles[:1, ::-1], cube.triangles[1:]]), cube.groups, cube.names)
    with pytest.raises(CaseError, match="consistently oriented"):
        fill(flipped, 0.1)
    for kwargs, field in ((dict(d0=0.0), "particles.spacing"), (dict(d0=0.1, clearance=0.0), "particles.clearance")):
        with pytest.raises(CaseError, match=field) as info:
            fill(cube, **kwargs)
        assert "\n" not in str(info.value)
    with pytest.raises(CaseError, match="particles.spacing"):
        fill(cube, 1e-4)  # too many lattice cells


@pytest.mark.slow
def test_the_sphere_volume_converges():
    s = surface_of(m3.Manifold.sphere(1.0, 256))
    errors = [abs(fill(s, 2 / (n - 1)).volume.sum() / s.volume - 1) for n in (10, 20, 40)]
    assert errors[2] < errors[0] and errors[2] < 5e-4
