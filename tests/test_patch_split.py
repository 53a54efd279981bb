"""Patches that a region's edge crosses are split between the regions (cpsph/discretise/patches.py,
docs/boundaries.md "Regions own patches"): the areas, the unchanged patches where no edge crosses one, the
linear patch test and the region flows across a split face."""

import re
import tomllib
from pathlib import Path

import numpy as np
import pytest

import cpsph
from cpsph.discretise.particles import make_particles
from cpsph.discretise.patches import SPLIT, face_areas, make_patches
from cpsph.problem.case import from_dict
from cpsph.system import make_system

NOTEBOOK = Path(__file__).resolve().parents[1] / "notebooks" / "08_bracket_wall.py"
LINEAR = "300 + 2*x - y + 0.5*z"  # grad T = (2, -1, 0.5); k = 2: inward flux k grad T . n_out


def _linear(x):
    return 300 + 2 * x[:, 0] - x[:, 1] + 0.5 * x[:, 2]


def bracket_wall(spacing=0.02):
    """Notebook 08's case from its CASE_TOML (taylor2, steady) at ``spacing``."""
    text = re.search(r'CASE_TOML = """(.*?)"""', NOTEBOOK.read_text(), re.S).group(1)
    doc = tomllib.loads(text)
    doc["particles"] = {"spacing": spacing}
    assert doc["run"]["method"] == "taylor2" and doc["run"]["steady"] is True
    return from_dict(doc)


def box_case(boundary: str, n=9, method="taylor2", path="general", steady=False):
    text = f"""
name = "split"
[domain]
shape = "box"
lower = [0, 0, 0]
upper = [1, 1, 1]
[particles]
n = {n}
[material]
k = "2"
{boundary}
[run]
method = "{method}"
path = "{path}"
steady = {str(steady).lower()}
"""
    return from_dict(tomllib.loads(text))


def test_bracket_wall_sun_and_outside_each_take_half_the_outer_face():
    """``where = "z > 0.1"`` / ``"z <= 0.1"`` at 0.02 m: the particles' row at z = 0.1 is split in half, so
    each region has 0.02 m^2, as finite elements on the aligned mesh have (the whole row went to "outside":
    0.018 and 0.022)."""
    case = bracket_wall()
    particles = make_particles(case)
    pt = make_patches(case, particles)
    area = {name: pt.area[pt.region == r].sum() for r, name in enumerate(pt.names)}
    assert area["sun"] == pytest.approx(0.02, rel=1e-12)
    assert area["outside"] == pytest.approx(0.02, rel=1e-12)
    xmax = pt.faces.index("xmax")
    assert pt.area[pt.face == xmax].sum() == pytest.approx(0.04, rel=1e-12)
    for f, face in enumerate(pt.faces):  # every face still sums to its area
        assert pt.area[pt.face == f].sum() == pytest.approx(face_areas(case, particles)[face].sum(), rel=1e-12)
    # the split patches: the 11 particles of the row z = 0.1 on xmax, each in two halves (same particle, normal)
    split = np.flatnonzero(np.bincount(pt.pieces) > 1)
    assert len(split) == 11
    on_row = np.isin(pt.pieces, split)
    assert np.allclose(particles.x[pt.particle[on_row], 2], 0.1) and np.all(pt.face[on_row] == xmax)
    assert np.all(pt.normal[on_row] == [1.0, 0.0, 0.0])
    whole = np.bincount(pt.pieces, pt.area)
    assert np.allclose(pt.area[on_row], 0.5 * whole[pt.pieces[on_row]], rtol=1e-14)
    # the reported areas (and a run that closes its balance with them)
    report = cpsph.run(case).reports[-1]
    regions = {g["region"]: g for g in report["regions"]}
    assert regions["sun"]["area"] == pytest.approx(0.02, rel=1e-12)
    assert regions["outside"]["area"] == pytest.approx(0.02, rel=1e-12)
    assert abs(sum(g["flow"] for g in report["regions"])) < 1e-9 * max(abs(g["flow"]) for g in report["regions"])


def _old_rule(case, particles):
    """The patches as they were before the split (one per particle and face, the region at the particle)."""
    faces = case.domain.faces
    areas = face_areas(case, particles)
    particle, face, normal, area = [], [], [], []
    for f, name in enumerate(faces):
        idx = np.flatnonzero(particles.faces[name])
        particle.append(idx)
        face.append(np.full(len(idx), f))
        normal.append(particles.outward_normal(name)[idx])
        area.append(areas[name])
    particle, face = np.concatenate(particle), np.concatenate(face)
    normal, area = np.concatenate(normal), np.concatenate(area)
    names = tuple(case.boundary)
    region = np.full(len(particle), names.index("default") if "default" in names else -1)
    x = particles.x[particle]
    for r, name in enumerate(names):
        b = case.boundary[name]
        if name == "default":
            continue
        sel = np.isin(face, [faces.index(f) for f in b.faces]) if b.faces else np.ones(len(particle), bool)
        if b.where is not None:
            sel &= b.where.test(
                dict(x=x[:, 0], y=x[:, 1], z=x[:, 2], nx=normal[:, 0], ny=normal[:, 1], nz=normal[:, 2])
            )
        region[sel] = r
    return particle, face, normal, area, region


# edges that cross no patch: on the midplanes between lattice planes (n = 9: d0 = 1/8), by normal, by faces
UNSPLIT = """
[boundary.upper]
faces = ["xmax", "zmin"]
where = "y > 0.5625"
type = "flux"
q = "1"
[boundary.front]
where = "ny < -0.5 or (nx < -0.5 and z < 0.3125)"
type = "convection"
h = "2"
T_inf = "3"
[boundary.default]
type = "neumann"
"""


@pytest.mark.parametrize("jitter", [0.0, 0.1])
def test_a_case_with_no_edge_inside_a_patch_keeps_its_patches(jitter):
    """Bit for bit the patches of the old rule: one per particle and face (the count of face memberships),
    the region at the particle, no parent."""
    case = box_case(UNSPLIT)
    case = case.replace(jitter=jitter) if jitter else case
    particles = make_particles(case)
    pt = make_patches(case, particles)
    assert pt.parent is None and not pt.split
    assert pt.P == sum(int(particles.faces[f].sum()) for f in case.domain.faces)
    for got, want in zip((pt.particle, pt.face, pt.normal, pt.area, pt.region), _old_rule(case, particles)):
        assert np.array_equal(got, want)
    assert np.array_equal(pt.face_share(), np.ones(pt.P)) and pt.first_piece().all()


def test_an_edge_off_the_sub_grid_is_placed_to_a_sub_rectangle():
    """An edge at z = 0.53 on the n = 9 lattice (d0 = 0.125): the patch of the row z = 0.5 spans
    [0.4375, 0.5625], its sub-points at 0.453, 0.484, 0.516, 0.547: one of four above 0.53. The region's area
    is within a patch's width / (2 S) of the exact 0.47 (here 0.46875)."""
    case = box_case('[boundary.top]\nfaces = ["xmax"]\nwhere = "z > 0.53"\ntype = "neumann"\n'
                    '[boundary.default]\ntype = "neumann"')  # fmt: skip
    pt = make_patches(case, make_particles(case))
    top = pt.area[pt.region == pt.names.index("top")].sum()
    assert top == pytest.approx(0.4375 + 0.125 / SPLIT, rel=1e-12)
    assert abs(top - 0.47) <= 0.125 / (2 * SPLIT)


# the linear field on the unit cube with the xmax face split at the lattice plane y = 0.5 between a flux
# region and a convective one, each with the field's own data (inward flux k * 2 = 4 on xmax)
SPLIT_FACE = f"""
[boundary.xmin]
type = "dirichlet"
T = "{LINEAR}"
[boundary.hot]
faces = ["xmax"]
where = "y > 0.5"
type = "flux"
q = "4"
[boundary.cool]
faces = ["xmax"]
where = "y <= 0.5"
type = "convection"
h = "3"
T_inf = "({LINEAR}) + 4/3"
[boundary.ymin]
type = "flux"
q = "2"
[boundary.ymax]
type = "convection"
h = "3"
T_inf = "({LINEAR}) - 2/3"
[boundary.zmin]
type = "flux"
q = "-1"
[boundary.zmax]
type = "flux"
q = "1"
"""
EXACT_FLOWS = {"xmin": -4.0, "hot": 2.0, "cool": 2.0, "ymin": 2.0, "ymax": -2.0, "zmin": -1.0, "zmax": 1.0}


def test_the_split_face_patches():
    case = box_case(SPLIT_FACE)
    pt = make_patches(case, make_particles(case))
    hot, cool = (pt.region == pt.names.index(n) for n in ("hot", "cool"))
    assert pt.area[hot].sum() == pytest.approx(0.5, rel=1e-12) and pt.area[cool].sum() == pytest.approx(0.5, rel=1e-12)
    assert pt.split and len(np.flatnonzero(np.bincount(pt.pieces) > 1)) == 9  # the row y = 0.5 of xmax


@pytest.mark.parametrize(
    "method, path", [("taylor2", "general"), ("taylor2", "stencil"), ("conservative", "general"), ("cpsph", "general")]
)
def test_linear_field_across_a_split_face_is_a_steady_state(method, path):
    """F(T) = 0 to round-off for the linear field and its data on both halves of the split face."""
    case = box_case(SPLIT_FACE, n=13 if path == "stencil" else 9, method=method, path=path)
    p = make_particles(case)
    system = make_system(case, p)
    assert system.path == path
    out = np.zeros(system.N)
    system.rhs(_linear(p.x), 0.0, out)
    assert np.abs(out).max() < 1e-9 * 300 / p.d0**2


@pytest.mark.parametrize("method", ["taylor2", "conservative"])
def test_steady_linear_field_and_the_flows_of_each_half(method):
    """The steady solution is the linear field to round-off, and each region's flow is the exact integral of
    its flux (hot and cool: 4 W/m^2 on 0.5 m^2 each)."""
    r = cpsph.run(box_case(SPLIT_FACE, method=method, steady=True))
    np.testing.assert_allclose(r.fields[-1], _linear(r.x), rtol=1e-12)
    regions = {g["region"]: g for g in r.reports[-1]["regions"]}
    for name, value in EXACT_FLOWS.items():
        assert regions[name]["flow"] == pytest.approx(value, abs=1e-9), name
    assert regions["hot"]["area"] == pytest.approx(0.5, rel=1e-12)
    assert regions["cool"]["area"] == pytest.approx(0.5, rel=1e-12)


def test_two_regions_that_claim_one_part_of_a_patch_are_refused():
    """No particle is claimed twice, but the patch of the row z = 0.5 is: its sub-points at z = 0.516 lie in
    both (the old rule took this case, the row wholly to b)."""
    case = box_case('[boundary.a]\nfaces = ["xmax"]\nwhere = "z > 0.5"\ntype = "neumann"\n'
                    '[boundary.b]\nfaces = ["xmax"]\nwhere = "z < 0.52"\ntype = "neumann"\n'
                    '[boundary.default]\ntype = "neumann"')  # fmt: skip
    with pytest.raises(cpsph.CaseError) as err:
        make_patches(case, make_particles(case))
    assert err.value.field == "boundary.b" and "boundary.a also claims" in str(err.value)
