"""The Domain protocol (cpsph/problem/domain.py) and its shapes (cpsph/problem/domains/): each shape
registered by its case-file name; its faces, spacing from n, count before any particle, particles and
volume; its description as before shapes were classes; a new shape as one class."""

import hashlib
import math
from dataclasses import dataclass

import numpy as np
import pytest

from cpsph.discretise.particles import make_particles
from cpsph.discretise.patches import quadrature_volumes
from cpsph.errors import CaseError
from cpsph.problem.case import from_dict, load_case
from cpsph.problem.domain import (
    ANALYTIC_FIELDS,
    BOX_FACES,
    CYLINDER_FACES,
    DOMAIN_KEYS,
    LAYOUTS,
    SHAPES,
    SURFACE_FIELDS,
    Domain,
)
from cpsph.problem.domains import parse_domain
from cpsph.problem.domains.box import Box
from cpsph.problem.domains.cylinder import Cylinder
from cpsph.problem.surface_files import write_surface

NEUMANN = {"boundary": {"default": {"type": "neumann"}}}
BRACKET = {  # tests/test_geometry.py's L-bracket with a bolt hole
    "shape": "union",
    "parts": {
        "foot": {"shape": "box", "lower": [0, 0, 0], "upper": [1.0, 0.6, 0.2]},
        "web": {"shape": "box", "lower": [0, 0, 0], "upper": [0.2, 0.6, 1.0]},
        "hole": {"shape": "cylinder", "start": [0.6, 0.3, -0.1], "end": [0.6, 0.3, 0.3], "radius": 0.15,
                 "operation": "subtract"},
    },
}  # fmt: skip
BRACKET_VOLUME = 1.0 * 0.6 * 0.2 + 0.2 * 0.6 * 0.8 - np.pi * 0.15**2 * 0.2


def test_every_shape_is_registered_by_its_case_file_name():
    assert tuple(SHAPES) == ("box", "cylinder", "surface", "union")
    assert all(cls.shape == name and issubclass(cls, Domain) for name, cls in SHAPES.items())
    assert all(cls.generator in LAYOUTS for cls in SHAPES.values())  # cpsph.discretise.particles registered them
    keys = [k for cls in SHAPES.values() for k in cls.keys]
    assert set(keys) | {"shape"} == set(DOMAIN_KEYS)  # the schema's keys are the shapes' keys


def test_faces_and_curved_faces():
    assert Box().faces == BOX_FACES and Box().curved_faces == () and not Box.curved
    assert Cylinder().faces == CYLINDER_FACES and Cylinder().curved_faces == ("side",) and not Cylinder.curved
    union = from_dict({"domain": BRACKET, **NEUMANN}).domain
    assert union.faces == ("foot", "web", "hole") and union.curved_faces == union.faces and union.curved


def test_spacing_is_the_extent_over_n_minus_one():
    box = Box((0.0, 0.0, 0.0), (2.0, 1.0, 0.5))
    assert box.extent == 2.0 and box.spacing(21) == 2.0 / 20
    cyl = Cylinder(radius=0.5, z=(0.0, 3.0))
    assert cyl.extent == 1.0 and cyl.spacing(11) == 1.0 / 10  # n counts across the diameter, not along z
    case = load_case("cylinder-mixed", n=11)
    assert case.d0 == case.domain.spacing(11) == 2 * case.domain.radius / 10
    assert load_case("cylinder-mixed", spacing=0.125).d0 == 0.125


def test_edges_and_bounds():
    cyl = Cylinder(centre=(1.0, 2.0), radius=0.5, z=(-1.0, 3.0))
    assert cyl.edges() == {"the diameter": 1.0, "z": 4.0}
    assert cyl.bounds == ((0.5, 1.5, -1.0), (1.5, 2.5, 3.0)) and cyl.centre_point == (1.0, 2.0, 1.0)
    box = Box((0.0, -1.0, 0.0), (1.0, 1.0, 0.5))
    assert box.edges() == {"x": 1.0, "y": 2.0, "z": 0.5} and box.centre_point == (0.5, 0.0, 0.25)


@pytest.mark.parametrize("name, n", [("dirichlet-constant", 9), ("three-layer-wall", 31), ("cylinder-mixed", 11)])
def test_volume_is_the_sum_of_the_quadrature_volumes(name, n):
    """The layouts' trapezoidal volumes sum to the domain's volume (a box's edges product, pi R^2 h)."""
    case = load_case(name, n=n)
    total = quadrature_volumes(case, make_particles(case)).sum()
    assert total == pytest.approx(case.domain.volume, rel=1e-12)


def test_volumes_of_each_shape():
    assert Box((0.0, 0.0, 0.0), (1.0, 2.0, 3.0)).volume == 6.0
    assert Cylinder(radius=2.0, z=(1.0, 4.0)).volume == pytest.approx(12 * math.pi, rel=1e-15)
    union = from_dict({"domain": BRACKET, **NEUMANN}).domain
    assert union.volume == pytest.approx(BRACKET_VOLUME, rel=2e-3)  # the hole is a 128-gon's prism


@pytest.mark.parametrize("name, n", [("dirichlet-constant", 9), ("three-layer-wall", 31), ("cylinder-mixed", 11)])
def test_count_before_any_particle(name, n):
    """A box's count and lattice shape are exact; the cylinder's within 2% (a disc of radius R + d0/2)."""
    case = load_case(name, n=n)
    N, d0, shape = case.domain.count(case)
    p = case.domain.particles(case)
    assert d0 == p.d0 == case.d0
    if case.domain.shape == "box":
        assert N == p.N and shape == p.lattice_shape
    else:
        assert shape is None and abs(N / p.N - 1) < 0.02


def test_count_of_a_constructive_shape_bounds_its_particles():
    """``V / d0^3 + A / d0^2`` is not below the fill's count (the memory guard's estimate)."""
    case = from_dict({"domain": BRACKET, "particles": {"n": 11}, **NEUMANN})
    N, d0, shape = case.domain.count(case)
    p = case.domain.particles(case)
    assert shape is None and d0 == p.d0 and p.N <= N <= 1.5 * p.N


def test_description_is_the_one_before_shapes_were_classes(tmp_path):
    """The fingerprint's description: every shape carries the same keys as the one record did."""
    box = load_case("dirichlet-constant").domain.dump()
    assert box == {"shape": "box", **ANALYTIC_FIELDS}  # the unit cube: the defaults
    cyl = load_case("cylinder-mixed").domain
    assert cyl.dump() == {**ANALYTIC_FIELDS, "shape": "cylinder", "centre": cyl.centre, "radius": cyl.radius,
                          "z": cyl.z}  # fmt: skip
    union = from_dict({"domain": BRACKET, **NEUMANN}).domain
    write_surface(union.surface(), tmp_path / "part.stl")
    surface = from_dict(
        {"domain": {"shape": "surface", "file": "part.stl"}, **NEUMANN}, source=str(tmp_path / "c.toml")
    )
    for d in (union, surface.domain):
        out = d.dump()
        assert list(out) == ["shape", *ANALYTIC_FIELDS, *SURFACE_FIELDS] and out["names"] == ("foot", "web", "hole")
    assert surface.domain.dump()["digest"] == hashlib.sha256((tmp_path / "part.stl").read_bytes()).hexdigest()
    assert union.dump()["parts"][2] == {"name": "hole", "operation": "subtract", "start": (0.6, 0.3, -0.1),
                                        "end": (0.6, 0.3, 0.3), "radius": 0.15}  # fmt: skip
    assert surface.domain.source_file == {"file": "part.stl", "digest": surface.domain.digest}
    assert union.source_file is None and Box().source_file is None and Box().surface() is None


@pytest.mark.parametrize(
    "table, message",
    [
        ({"shape": "sphere"}, "domain.shape: must be one of 'box', 'cylinder', 'surface', 'union', got 'sphere'"),
        ({"shape": "box", "radius": 1.0}, 'domain.radius: only for shape = "cylinder"; a box takes lower, upper'),
        ({"shape": "cylinder", "clearance": 0.5},
         'domain.clearance: only for shape = "surface"; a cylinder takes centre, radius, z, layout'),
        ({"shape": "union", "file": "x.stl"}, 'domain.file: only for shape = "surface"; a union takes parts, segments, clearance'),
        ({"colour": 1}, "domain.'colour': unknown key; known keys of [domain]: " + ", ".join(DOMAIN_KEYS)),
        ({"shape": "cylinder", "layout": "hex"}, "domain.layout: must be one of 'rings', 'lattice', got 'hex'"),
        ({"shape": "surface"}, 'domain.file: a surface domain needs file = "part.stl" (relative to the case file)'),
        ({"shape": "union", "segments": 8}, "domain.segments: must be an integer from 16 to 2048, got 8"),
        ({"shape": "union", "clearance": 0.9}, "domain.clearance: must be in [0.2, 0.8] (a fraction of the spacing), got 0.9"),
    ],
)  # fmt: skip
def test_refusals_name_their_field(table, message):
    with pytest.raises(CaseError) as err:
        parse_domain(table, "<dict>")
    assert str(err.value) == message


@dataclass(frozen=True)
class Cube(Box):
    """A new shape as one class: a cube of edge 1 from ``lower``, filled by the box's lattice."""

    shape = "cube"
    keys = ("lower",)

    @classmethod
    def parse(cls, table, source):
        lower = tuple(float(v) for v in table.get("lower", [0.0, 0.0, 0.0]))
        return cls(lower, tuple(v + 1.0 for v in lower))


def test_a_new_shape_is_one_registered_class(monkeypatch):
    """Registered by its name, a shape is read, checked, counted and filled through the protocol alone."""
    monkeypatch.setitem(SHAPES, "cube", Cube)
    case = from_dict({"domain": {"shape": "cube", "lower": [1.0, 2.0, 3.0]}, "particles": {"n": 5}, **NEUMANN})
    assert isinstance(case.domain, Cube) and case.domain.faces == BOX_FACES and case.d0 == 0.25
    assert case.domain.count(case) == (125.0, 0.25, (5, 5, 5))
    x = make_particles(case).x
    assert x.min(axis=0).tolist() == [1.0, 2.0, 3.0] and x.max(axis=0).tolist() == [2.0, 3.0, 4.0]
    with pytest.raises(CaseError, match='domain.upper: only for shape = "box"; a cube takes lower'):
        parse_domain({"shape": "cube", "upper": [1, 1, 1]}, "<dict>")


def test_a_layout_nobody_registered_is_named(monkeypatch):
    monkeypatch.setattr(Cube, "generator", "nowhere")
    case = load_case("dirichlet-constant", n=5)
    case = case.replace(domain=Cube((0.0, 0.0, 0.0), (1.0, 1.0, 1.0)))
    with pytest.raises(LookupError, match="no particle layout 'nowhere'"):
        case.domain.particles(case)
