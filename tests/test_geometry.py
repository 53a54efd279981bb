"""Domains from closed surface files and constructive shapes (docs/geometry.md): the particle sets'
volumes, areas and normals, patch tests and manufactured solutions on curved parts read from files,
MPI and checkpoints on a surface layout, ``cpsph particles``, and bad input."""

import json
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

from cpsph.discretise.particles import make_particles
from cpsph.problem.case import from_dict
from cpsph.problem.domain import surface_of
from cpsph.problem.surface import Surface
from cpsph.problem.surface_files import write_surface
from cpsph.runner.preview import preview
from cpsph.runner.solver import run
from cpsph.system import make_system

HERE = Path(__file__).resolve().parent

BRACKET = {  # an L-bracket with a bolt hole through its foot: a few lines of TOML
    "shape": "union",
    "parts": {
        "foot": {"shape": "box", "lower": [0, 0, 0], "upper": [1.0, 0.6, 0.2]},
        "web": {"shape": "box", "lower": [0, 0, 0], "upper": [0.2, 0.6, 1.0]},
        "hole": {"shape": "cylinder", "start": [0.6, 0.3, -0.1], "end": [0.6, 0.3, 0.3], "radius": 0.15,
                 "operation": "subtract"},
    },
}  # fmt: skip
BRACKET_VOLUME = 1.0 * 0.6 * 0.2 + 0.2 * 0.6 * 0.8 - np.pi * 0.15**2 * 0.2


def shape_surface(part: dict, segments=128) -> Surface:
    """The closed surface of one constructive part (a sphere, a cylinder, a torus)."""
    return surface_of(from_dict({"domain": {"shape": "union", "segments": segments, "parts": {"solid": part}},
                                 "boundary": {"default": {"type": "neumann"}}}).domain)  # fmt: skip


def surface_case(tmp_path, surface: Surface, doc: dict, name="part.stl") -> dict:
    """Write ``surface`` to tmp_path/name and return ``doc`` with a surface domain reading it."""
    write_surface(surface, tmp_path / name)
    return {**doc, "domain": {"shape": "surface", "file": name}}


def load(tmp_path, doc: dict):
    return from_dict(doc, source=str(tmp_path / "case.toml"))


SPHERE = {"shape": "sphere", "centre": [0.0, 0.0, 0.0], "radius": 1.0}


# ------------------------------------------------------------------------------------- the particle sets


def test_bracket_volume_area_and_faces():
    case = from_dict({"domain": BRACKET, "particles": {"n": 21}, "boundary": {"default": {"type": "neumann"}}})
    assert case.domain.faces == ("foot", "web", "hole")
    found = preview(case)
    s = found.summary()
    assert s["surface_volume"] == pytest.approx(BRACKET_VOLUME, rel=2e-3)  # the hole is a 128-gon
    assert s["volume"] == pytest.approx(s["surface_volume"], rel=1e-2)
    assert s["area"] == pytest.approx(s["surface_area"], rel=1e-12)  # the patches share the triangles' area
    hole = s["faces"]["hole"]
    assert hole == pytest.approx(2 * np.pi * 0.15 * 0.2, rel=2e-3)
    # the flat faces' normals are the axes: every patch of foot and web has one component +-1
    pt = found.patches
    flat = pt["face"] != 2
    assert np.abs(np.abs(pt["normal"][flat]).max(axis=1) - 1).max() < 1e-9


def test_a_surface_file_gives_the_constructive_shapes_particles(tmp_path):
    """The union's surface written as a multi-solid STL and read back: the same faces, the same particles."""
    union = from_dict({"domain": BRACKET, "particles": {"n": 21}, "boundary": {"default": {"type": "neumann"}}})
    doc = surface_case(tmp_path, surface_of(union.domain), {"particles": {"n": 21}, "boundary": {"default": {"type": "neumann"}}})
    case = load(tmp_path, doc)
    assert case.domain.faces == union.domain.faces
    a, b = make_particles(union), make_particles(case)
    assert a.N == b.N
    np.testing.assert_allclose(np.sort(b.x, axis=0), np.sort(a.x, axis=0), atol=1e-6 * a.d0)


@pytest.mark.parametrize(
    "part, volume, area",
    [
        (SPHERE, 4 / 3 * np.pi, 4 * np.pi),
        ({"shape": "torus", "centre": [0, 0, 0], "axis": "z", "major": 1.0, "minor": 0.4},
         2 * np.pi**2 * 1.0 * 0.4**2, 4 * np.pi**2 * 1.0 * 0.4),
    ],
)  # fmt: skip
def test_volume_area_and_normals_from_surface_files(tmp_path, part, volume, area):
    """20 particles across: the particles' volumes and areas within 1% of the exact solid's, every
    boundary normal within 2 degrees of the exact one."""
    surface = shape_surface(part, segments=256)
    across = 2.0 if part["shape"] == "sphere" else 0.8
    doc = surface_case(tmp_path, surface, {"particles": {"spacing": across / 19}, "boundary": {"default": {"type": "neumann"}}})
    found = preview(load(tmp_path, doc))
    assert found.volume.sum() == pytest.approx(volume, rel=1e-2)
    assert found.patches["area"].sum() == pytest.approx(area, rel=1e-2)
    x, n = found.x[found.boundary], found.normal[found.boundary]
    if part["shape"] == "sphere":
        exact = x / np.linalg.norm(x, axis=1)[:, None]
    else:
        rim = x.copy()
        rim[:, 2] = 0
        rim = rim / np.linalg.norm(rim, axis=1)[:, None]
        exact = x - rim
        exact /= np.linalg.norm(exact, axis=1)[:, None]
    angle = np.degrees(np.arccos(np.clip(np.einsum("ij,ij->i", n, exact), -1, 1)))
    assert angle.max() < 2.0


def test_rotating_the_part_keeps_its_particle_count_and_volume(tmp_path):
    surface = surface_of(from_dict({"domain": BRACKET, "boundary": {"default": {"type": "neumann"}}}).domain)
    q, _ = np.linalg.qr(np.random.default_rng(3).normal(size=(3, 3)))
    q *= np.sign(np.linalg.det(q))
    rotated = Surface(surface.vertices @ q.T, surface.triangles, surface.groups, surface.names)
    counts, volumes = [], []
    for s, name in ((surface, "a.stl"), (rotated, "b.stl")):
        doc = surface_case(tmp_path, s, {"particles": {"spacing": 0.05}, "boundary": {"default": {"type": "neumann"}}}, name)
        found = preview(load(tmp_path, doc))
        counts.append(found.N)
        volumes.append(found.volume.sum())
    assert counts[1] == pytest.approx(counts[0], rel=0.03)
    assert volumes[1] == pytest.approx(volumes[0], rel=1e-2)
    assert volumes[0] == pytest.approx(BRACKET_VOLUME, rel=1e-2)


# ------------------------------------------------------------------------------------- patch tests


def residual(case):
    """max |F| of the exact field on the case's particles over k max|T| / d0^2."""
    p = make_particles(case)
    system = make_system(case, p)
    T = case.exact.fn(p.x[:, 0], p.x[:, 1], p.x[:, 2], 0.0)
    out = np.zeros(system.N)
    system.rhs(T, 0.0, out)
    return np.abs(out).max() / (float(case.k.sym) * np.abs(T).max() / p.d0**2)


LINEAR = "1 + 2*x - y + 3*z"


@pytest.mark.parametrize("method,sigma", [("taylor2", 0.0), ("taylor4", 0.0), ("cpsph", 0.0), ("cpsph", 0.2), ("fo-ssph", 0.0)])
def test_patch_test_on_the_bracket(method, sigma):
    """A linear field is a steady state to round-off on the bracket's particles, with the hole held at the
    field, heat put in through the web's outer face, convection on the foot's top and zero flux where the
    field's gradient is tangential."""
    h = 5.0
    # grad T = (2, -1, 3): the inward flux is k grad T . n_out
    boundary = {
        "hole": {"faces": ["hole"], "type": "dirichlet", "T": LINEAR},
        "back": {"faces": ["web"], "where": "nx < -0.9", "type": "flux", "q": "-2"},
        "top": {"faces": ["foot"], "where": "nz > 0.9", "type": "convection", "h": str(h), "T_inf": f"{LINEAR} + 3/{h}"},
        "default": {"type": "dirichlet", "T": LINEAR},
    }
    case = from_dict({"domain": BRACKET, "particles": {"n": 11}, "boundary": boundary, "exact": {"T": LINEAR},
                      "run": {"method": method, "sigma": sigma}})  # fmt: skip
    assert residual(case) < 1e-10


@pytest.mark.parametrize("method,sigma", [("taylor2", 0.0), ("cpsph", 0.0), ("cpsph", 0.2)])
def test_patch_test_on_a_sphere_file(tmp_path, method, sigma):
    doc = surface_case(tmp_path, shape_surface(SPHERE), {
        "particles": {"n": 11}, "boundary": {"default": {"type": "dirichlet", "T": LINEAR}},
        "exact": {"T": LINEAR}, "run": {"method": method, "sigma": sigma}})  # fmt: skip
    assert residual(load(tmp_path, doc)) < 1e-10


# ------------------------------------------------------------------------------ manufactured solutions

WAVE = "sin(x + 2*y)*exp(z)"  # Lap T = -4 T: the source 4 T makes it steady
WAVE_N = "(x*cos(x + 2*y)*exp(z) + 2*y*cos(x + 2*y)*exp(z) + z*sin(x + 2*y)*exp(z))/sqrt(x**2 + y**2 + z**2)"


def sphere_errors(tmp_path, method, sigma, bc, ns):
    """Max errors of the steady wave on the unit sphere (a 256-segment STL) held at it (``dirichlet``) or
    cooled by h = 4 towards T + (dT/dn) / 4 (``convection``: the normals and areas of the patches)."""
    surface = shape_surface(SPHERE, segments=256)
    if bc == "dirichlet":
        boundary = {"default": {"type": "dirichlet", "T": WAVE}}
    else:
        boundary = {"default": {"type": "convection", "h": "4", "T_inf": f"{WAVE} + ({WAVE_N})/4"}}
    errors = []
    for n in ns:
        doc = surface_case(tmp_path, surface, {
            "particles": {"n": n}, "source": {"f": f"4*{WAVE}"}, "boundary": boundary, "exact": {"T": WAVE},
            "run": {"method": method, "sigma": sigma, "steady": True}})  # fmt: skip
        errors.append(run(load(tmp_path, doc)).errors[-1]["max_abs_error"])
    return np.array(errors)


def order(errors, ns):
    return float(np.log(errors[0] / errors[-1]) / np.log((ns[-1] - 1) / (ns[0] - 1)))


@pytest.mark.parametrize("bc", ["dirichlet", "convection"])
@pytest.mark.parametrize("method,sigma,at_least", [("taylor2", 0.0, 1.8), ("cpsph", 0.2, 1.7)])
def test_sphere_from_a_file_converges_at_second_order(tmp_path, method, sigma, at_least, bc):
    """Measured (max error, n = 9, 13, 17): taylor2 2.3e-2, 7.3e-3, 3.3e-3 held, 4.5e-2, 2.1e-2, 1.2e-2
    cooled; cpsph + 0.2 1.8e-1, 7.4e-2, 4.3e-2 held (orders 2.2, 1.9). n = 25: taylor2 1.4e-3 / 5.2e-3."""
    ns = [9, 13, 17]
    errors = sphere_errors(tmp_path, method, sigma, bc, ns)
    assert np.all(np.diff(errors) < 0)
    assert order(errors, ns) > at_least


def test_a_radiating_sphere_from_a_file_converges(tmp_path):
    """T = 300 + 10 sin(x + 2y) exp(z) kelvin, emissivity 0.8 to surroundings at the temperature that makes
    it steady: taylor2's max errors 0.447, 0.217, 0.126 K at n = 9, 13, 17 (order 1.8, Newton's steady solve)."""
    surface = shape_surface(SPHERE, segments=256)
    T = f"300 + 10*{WAVE}"
    T_amb = f"(({T})**4 + 10*({WAVE_N})/(0.8*5.670374419e-8))**0.25"
    errors = []
    for n in (9, 13, 17):
        doc = surface_case(tmp_path, surface, {
            "particles": {"n": n}, "source": {"f": f"40*{WAVE}"}, "exact": {"T": T},
            "boundary": {"default": {"type": "radiation", "emissivity": "0.8", "T_amb": T_amb}},
            "run": {"method": "taylor2", "steady": True}})  # fmt: skip
        errors.append(run(load(tmp_path, doc)).errors[-1]["max_abs_error"])
    assert np.all(np.diff(errors) < 0) and order(np.array(errors), [9, 13, 17]) > 1.7


def test_two_pass_schemes_without_the_blend_do_not_converge_on_a_sphere(tmp_path):
    """A finding kept: cpsph (and fo-ssph, the same operator here) with sigma = 0 held on a curved surface has
    a steady solution swamped by the two-pass Laplacian's checkerboard modes, which the clipped lattice's
    boundary rows no longer keep apart (max error 13, 2.8, 6.3 at n = 9, 13, 17); the blend cures it."""
    errors = sphere_errors(tmp_path, "cpsph", 0.0, "dirichlet", [9, 13, 17])
    assert errors.min() > 1.0


CYLINDER = {"shape": "cylinder", "start": [0, 0, 0], "end": [0, 0, 1], "radius": 0.5}
HARMONIC = "exp(-t)*(cos(x) + sin(y))*exp(z)"  # Lap T = 0: the source is T_t = -T
HARMONIC_N = "exp(-t)*exp(z)*(-x*sin(x) + y*cos(y))/sqrt(x**2 + y**2)"


def cylinder_errors(tmp_path, method, sigma, ns, dt=0.002):
    """Max errors at t = 0.1 of a decaying harmonic field in a cylinder read from an STL: held at the caps,
    cooled by h = 2 on the side (towards the field's own T + (dT/dn) / 2)."""
    surface = shape_surface(CYLINDER, segments=256)
    boundary = {
        "caps": {"where": "abs(nz) > 0.5", "type": "dirichlet", "T": HARMONIC},
        "side": {"where": "abs(nz) <= 0.5", "type": "convection", "h": "2", "T_inf": f"{HARMONIC} + ({HARMONIC_N})/2"},
    }
    errors = []
    for n in ns:
        doc = surface_case(tmp_path, surface, {
            "particles": {"n": n}, "source": {"f": f"-({HARMONIC})"}, "initial": {"T": "(cos(x) + sin(y))*exp(z)"},
            "boundary": boundary, "exact": {"T": HARMONIC},
            "run": {"method": method, "sigma": sigma, "t_end": 0.1, "dt": dt, "integrator": "rkc"}})  # fmt: skip
        errors.append(run(load(tmp_path, doc)).errors[-1]["max_abs_error"])
    return np.array(errors)


@pytest.mark.parametrize("method,sigma,at_least", [("taylor2", 0.0, 1.8), ("cpsph", 0.1, 1.6)])
def test_cylinder_from_a_file_converges(tmp_path, method, sigma, at_least):
    """Measured (max error at t = 0.1, dt = 0.002, n = 9, 13, 17, 25): taylor2 7.2e-4, 2.7e-4, 1.4e-4,
    6.2e-5 (orders 2.4, 2.4, 2.0; taylor4 the same to 1%: it is quadratic near a curved face); cpsph + 0.1
    1.4e-2, 6.6e-3, 3.9e-3 (1.8, 1.8); without the blend 2.2e-2, 1.5e-2, 9.7e-3 (1.0, 1.5)."""
    ns = [9, 13, 17]
    errors = cylinder_errors(tmp_path, method, sigma, ns)
    assert np.all(np.diff(errors) < 0)
    assert order(errors, ns) > at_least


# ------------------------------------------------------------------------------ MPI, checkpoints, CLI


def bracket_text(tmp_path, n=11) -> str:
    """The bracket as a surface case file (its STL beside it) with every kind of face."""
    write_surface(surface_of(from_dict({"domain": BRACKET, "boundary": {"default": {"type": "neumann"}}}).domain),
                  tmp_path / "bracket.stl")  # fmt: skip
    return f"""
name = "bracket"
[domain]
shape = "surface"
file = "bracket.stl"
[particles]
n = {n}
[material]
k = "1 + 0.5*x"
[initial]
T = "0"
[boundary.hole]
faces = ["hole"]
type = "dirichlet"
T = "1"
[boundary.top]
faces = ["foot"]
where = "nz > 0.9"
type = "convection"
h = "10"
T_inf = "-1"
[boundary.back]
faces = ["web"]
where = "nx < -0.9"
type = "flux"
q = "2"
[boundary.default]
type = "neumann"
[run]
t_end = 0.02
dt = 0.001
"""


@pytest.mark.mpi
@pytest.mark.parametrize("method,flux", [("cpsph", True), ("taylor2", False)])
def test_mpi_on_a_surface_layout_equals_serial(tmp_path, method, flux):
    """Two ranks give the serial field and flows. Not yet for taylor2 with flux faces whose normal varies
    along a face: a row takes the flux of the nearest flux patch of each face, and across the partition
    that patch may be another rank's (measured: 31 of 398 values differ, by up to 7e-7 of max |T|)."""
    from test_mpi import assert_equal_serial, needs_mpi

    if needs_mpi.mark.args[0]:
        pytest.skip(needs_mpi.mark.kwargs.get("reason", "no mpiexec"))
    text = bracket_text(tmp_path)
    if not flux:
        text = text.replace('type = "convection"\nh = "10"\nT_inf = "-1"', 'type = "neumann"')
        text = text.replace('type = "flux"\nq = "2"', 'type = "neumann"')
        assert "convection" not in text and "flux" not in text.replace("faces", "")
    assert_equal_serial(tmp_path, "bracket", text, method)


@pytest.mark.slow  # four processes, 45 s on a loaded 2-core machine; restarts are checked by default in test_checkpoint.py
def test_checkpoint_and_restart_on_a_surface_layout(tmp_path):
    """Interrupted by SIGTERM after step 7 of 20 and restarted: the uninterrupted run's field (bit for bit
    here; to 1e-13 asserted, as the three processes may find a kernel compiled or cached, which rounds
    differently under fastmath); a changed surface file makes the checkpoint another case's."""
    case = tmp_path / "bracket.toml"
    case.write_text(bracket_text(tmp_path))
    cmd = [sys.executable, "-m", "cpsph", "run", str(case), "--json", "--quiet"]
    whole = subprocess.run([*cmd, "--out", str(tmp_path / "a")], capture_output=True, text=True, timeout=300)
    assert whole.returncode == 0, whole.stderr
    driver = [sys.executable, str(HERE / "fault_driver.py"), "--signal-at", "7", "--"]
    cut = subprocess.run([*driver, "run", str(case), "--out", str(tmp_path / "b"), "--json", "--quiet"],
                         capture_output=True, text=True, timeout=300)  # fmt: skip
    assert cut.returncode == 143, cut.stderr
    again = subprocess.run([*cmd[:3], "run", "--restart", str(tmp_path / "b"), "--json", "--quiet"],
                           capture_output=True, text=True, timeout=300)  # fmt: skip
    assert again.returncode == 0, again.stderr
    from cpsph.runner.io import read_run

    a, b = read_run(tmp_path / "a" / "bracket.xdmf"), read_run(tmp_path / "b" / "bracket.xdmf")
    np.testing.assert_allclose(b["point_data"][-1]["T"], a["point_data"][-1]["T"], rtol=1e-13, atol=1e-13)
    # the same file name with other contents: another case
    surface = surface_of(from_dict({"domain": BRACKET, "boundary": {"default": {"type": "neumann"}}}).domain)
    write_surface(Surface(surface.vertices * 1.01, surface.triangles, surface.groups, surface.names), tmp_path / "bracket.stl")
    other = subprocess.run([*cmd[:3], "run", str(case), "--restart", str(tmp_path / "b"), "--quiet"],
                           capture_output=True, text=True, timeout=300)  # fmt: skip
    assert other.returncode == 2 and "another case" in other.stderr, other.stderr


def test_cpsph_particles_writes_what_paraview_opens(tmp_path):
    import meshio

    case = tmp_path / "bracket.toml"
    case.write_text(bracket_text(tmp_path))
    out = tmp_path / "look"
    proc = subprocess.run([sys.executable, "-m", "cpsph", "particles", str(case), "--out", str(out), "--json"],
                          capture_output=True, text=True, timeout=300)  # fmt: skip
    assert proc.returncode == 0, proc.stderr
    summary = json.loads(proc.stdout.splitlines()[-1])
    assert summary["face_names"] == ["foot", "web", "hole"]
    assert summary["region_names"] == ["hole", "top", "back", "default"]
    assert summary["volume"] == pytest.approx(BRACKET_VOLUME, rel=1e-2)
    mesh = meshio.read(out / "bracket-particles.vtu")
    assert len(mesh.points) == summary["particles"]
    assert {"boundary", "normal", "area", "volume", "region", "face", "material"} <= set(mesh.point_data)
    assert mesh.point_data["area"].sum() == pytest.approx(summary["area"], rel=1e-9)
    patches = meshio.read(out / "bracket-patches.vtu")
    assert len(patches.points) == summary["patches"]
    # the hole's patches: normals point into the hole, towards its axis (x, y) = (0.6, 0.3)
    hole = patches.point_data["face"] == 2
    radial = patches.points[hole, :2] - [0.6, 0.3]
    assert np.all(np.einsum("ij,ij->i", patches.point_data["normal"][hole, :2], radial) < 0)


# ------------------------------------------------------------------------------------- bad input


def refused(tmp_path, surface_or_text, *args) -> str:
    """Run ``cpsph particles`` on a surface case; the one line it refuses with (exit code 2)."""
    case = tmp_path / "case.toml"
    if isinstance(surface_or_text, Surface):
        write_surface(surface_or_text, tmp_path / "part.stl")
        surface_or_text = '[domain]\nshape = "surface"\nfile = "part.stl"\n[boundary.default]\ntype = "neumann"\n'
    case.write_text(surface_or_text)
    proc = subprocess.run([sys.executable, "-m", "cpsph", "particles", str(case), *args],
                          capture_output=True, text=True, timeout=300)  # fmt: skip
    lines = [ln for ln in proc.stderr.splitlines() if ln.strip()]
    assert proc.returncode == 2 and len(lines) == 1 and "Traceback" not in proc.stderr, proc.stderr
    return lines[0]


def sphere() -> Surface:
    return shape_surface(SPHERE, segments=32)


def test_an_open_surface_is_refused_with_the_count_and_the_place(tmp_path):
    s = sphere()
    keep = np.ones(len(s.triangles), dtype=bool)
    keep[5] = False
    line = refused(tmp_path, Surface(s.vertices, s.triangles[keep], s.groups[keep], s.names))
    assert line.startswith("cpsph: error: domain.file: ") and "3 open edges" in line and "pymeshfix" in line


def test_inverted_and_inconsistent_normals_are_refused(tmp_path):
    s = sphere()
    line = refused(tmp_path, Surface(s.vertices, s.triangles[:, ::-1], s.groups, s.names))
    assert "domain.file" in line and "inwards" in line
    flipped = s.triangles.copy()
    flipped[3] = flipped[3, ::-1]
    line = refused(tmp_path, Surface(s.vertices, flipped, s.groups, s.names))
    assert "domain.file" in line and "orient" in line


def test_a_self_intersecting_surface_is_refused(tmp_path):
    s = sphere()
    twice = Surface(np.vstack([s.vertices, s.vertices + [0.5, 0, 0]]),
                    np.vstack([s.triangles, s.triangles + len(s.vertices)]),
                    np.concatenate([s.groups, s.groups]), s.names)  # fmt: skip
    line = refused(tmp_path, twice)
    assert "domain.file" in line and "cross" in line


def test_a_region_naming_a_face_the_file_lacks_is_refused_with_the_names(tmp_path):
    text = bracket_text(tmp_path).replace('faces = ["hole"]', 'faces = ["bolt"]')
    line = refused(tmp_path, text)
    assert "boundary.hole.faces" in line and "bolt" in line and "foot, web, hole" in line


@pytest.mark.parametrize(
    "domain, field",
    [
        ('shape = "surface"\nfile = "../part.stl"', "domain.file"),
        ('shape = "surface"\nfile = "/etc/passwd"', "domain.file"),
        ('shape = "surface"\nfile = "missing.stl"', "domain.file"),
        ('shape = "surface"\nfile = "part.stl"\nclearance = 0.9', "domain.clearance"),
        ('shape = "surface"\nfile = "part.stl"\nlower = [0, 0, 0]', "domain.lower"),
        ('shape = "union"\n[domain.parts.a]\nshape = "box"\nlower = [0, 0, 0]\nupper = [1, 1, 1]\n'
         '[domain.parts.b]\nshape = "sphere"\ncentre = [5, 5, 5]\nradius = 0.5\noperation = "subtract"', "domain.parts.b"),
        ('shape = "union"\n[domain.parts.a]\nshape = "cone"', "domain.parts.a.shape"),
    ],
)  # fmt: skip
def test_bad_domains_are_one_line(tmp_path, domain, field):
    write_surface(sphere(), tmp_path / "part.stl")
    line = refused(tmp_path, f"[domain]\n{domain}\n[boundary.default]\ntype = \"neumann\"\n")
    assert line.startswith(f"cpsph: error: {field}"), line
