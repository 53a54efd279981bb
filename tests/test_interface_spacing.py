"""Material interfaces at any spacing (issue 28 item 2, docs/materials.md): a `where` region's edge between
the lattice planes cuts segments, which the walks cross with the pieces' k in series; a particle's material
never depends on 1e-16 of rounding; parts filled from a surface keep their lattice when creases' samples
lie off it. The slab with a cut interface is exact; the issue's two-box part converges whatever the spacing."""

import functools

import numpy as np
import pytest

from cpsph.discretise.interfaces import interfaces_of
from cpsph.discretise.lattice import lattice_of
from cpsph.discretise.particles import make_particles
from cpsph.problem.case import from_dict
from cpsph.problem.layered import wall_steady
from cpsph.problem.materials import WHERE_TOLERANCE, assign
from cpsph.runner.solver import run
from cpsph.system import make_system

K_CORE, K_INSULATION = 1.0, 0.04


def two_boxes(n=None, method="taylor2", spacing=None):
    """The issue's part: the union of [0,1]^3 and [0,0.35]x[0,1.2]x[0,1], insulation (k 0.04) where x < 0.1
    inside k 1, h 20 to 0 C at x = 0 and h 5 to 20 C at x = 1, steady."""
    particles = {"n": n} if spacing is None else {"spacing": spacing}
    return from_dict(
        {
            "domain": {
                "shape": "union",
                "parts": {
                    "block": {"shape": "box", "lower": [0, 0, 0], "upper": [1, 1, 1]},
                    "tab": {"shape": "box", "lower": [0, 0, 0], "upper": [0.35, 1.2, 1]},
                },
            },
            "particles": particles,
            "material": {"name": "core", "k": str(K_CORE), "insulation": {"where": "x < 0.1", "k": str(K_INSULATION)}},
            "boundary": {
                "cold": {"type": "convection", "where": "nx < -0.5", "h": "20", "T_inf": "0"},
                "warm": {"type": "convection", "where": "nx > 0.5 and x > 0.99", "h": "5", "T_inf": "20"},
                "default": {"type": "neumann"},
            },
            "run": {"method": method, "steady": True},
        }
    )


def flows(result):
    """(flow through the warm face, the insulation's mean temperature, the report's defect)."""
    report = result.reports[-1]
    regions = {r["region"]: r for r in report["regions"]}
    materials = {m["material"]: m for m in report["materials"]}
    return regions["warm"]["flow"], materials["insulation"]["T_mean"], report["balance"]["defect"]


def slab(n, x0, method="taylor2", sigma=0.0):
    """The unit cube, insulation where x < x0 inside k 1, between the fluids of :func:`two_boxes`: 1-D."""
    return from_dict(
        {
            "particles": {"n": n},
            "material": {
                "name": "core",
                "k": str(K_CORE),
                "insulation": {"where": f"x < {x0}", "k": str(K_INSULATION)},
            },
            "boundary": {
                "cold": {"type": "convection", "faces": ["xmin"], "h": "20", "T_inf": "0"},
                "warm": {"type": "convection", "faces": ["xmax"], "h": "5", "T_inf": "20"},
                "default": {"type": "neumann"},
            },
            "run": {"method": method, "sigma": sigma, "steady": True},
        }
    )


@pytest.mark.parametrize("method,sigma", [("taylor2", 0.0), ("cpsph", 0.1)])
@pytest.mark.parametrize("n,x0", [(7, 0.1), (9, 0.1), (16, 0.1), (11, 0.37)])
def test_a_cut_interface_is_exact_on_a_slab(method, sigma, n, x0):
    """The insulation's edge between two lattice planes (0.6, 0.8, 1.5 and 3.7 spacings from the cold face):
    the walks cross the cut segment with k in series, so the piecewise-linear steady field is exact. The
    region reaches WHERE_TOLERANCE d0 past its condition; with that thickness the flow and the particles'
    temperatures are exact to round-off."""
    case = slab(n, x0, method, sigma)
    d0 = 1.0 / (n - 1)
    t = x0 + WHERE_TOLERANCE * d0
    exact = wall_steady([K_INSULATION, K_CORE], [t, 1.0 - t], h_left=20, T_left=0, h_right=5, T_right=20)
    result = run(case)
    warm, mean, defect = flows(result)
    assert warm == pytest.approx(-exact.q, rel=1e-10)
    assert abs(defect) < 1e-10 * abs(exact.q)
    x = result.x[:, 0]
    assert np.abs(result.fields[-1] - exact.T(x)).max() < 1e-9
    # the insulation's mean: each cell [x - d0/2, x + d0/2] (clipped to the slab) split at the cut, each part
    # at its particle's temperature (a one-point rule per part, first order: 6.36 C at n = 16, exactly 7.12)
    planes = np.linspace(0.0, 1.0, n)
    lo, hi = np.maximum(planes - d0 / 2, 0.0), np.minimum(planes + d0 / 2, 1.0)
    part = np.clip(np.minimum(hi, t) - lo, 0.0, None)
    assert mean == pytest.approx(np.sum(part * exact.T(planes)) / np.sum(part), rel=1e-9)


@pytest.mark.parametrize("method,sigma", [("taylor2", 0.0), ("taylor4", 0.0), ("cpsph", 0.0), ("cpsph", 0.2)])
@pytest.mark.parametrize("axis,x0", [(0, 0.3), (2, 0.43)])
def test_the_interface_patch_test_between_planes(method, sigma, axis, x0):
    """A field linear on each side of a plane between lattice planes, the flux continuous (1:10), Dirichlet
    faces from the field and a flux face parallel to the interface: a steady state to round-off."""
    v = "xyz"[axis]
    t = [a for a in "xyz" if a != v]
    ratio = 10.0
    side = f"{v} <= {x0}"
    T = f"where({side}, 1 + ({v} - {x0}) + 0.3*{t[0]} - 0.2*{t[1]}, 1 + 0.1*({v} - {x0}) + 0.3*{t[0]} - 0.2*{t[1]})"
    face = f"{v}min"
    case = from_dict(
        {
            "particles": {"n": 9},
            "material": {"name": "high", "k": str(ratio), "low": {"where": f"{v} < {x0}", "k": "1"}},
            "boundary": {face: {"type": "flux", "q": "-1"}, "default": {"type": "dirichlet", "T": T}},
            "exact": {"T": T},
            "run": {"method": method, "sigma": sigma, "path": "general"},
        }
    )
    p = make_particles(case)
    system = make_system(case, p)
    field = case.exact.fn(p.x[:, 0], p.x[:, 1], p.x[:, 2], 0.0)
    out = np.zeros(system.N)
    system.rhs(field, 0.0, out)
    assert np.abs(out).max() / (ratio * np.abs(field).max() / p.d0**2) < 1e-10
    itf = system.interfaces
    assert itf.cuts == 81 and itf.unextended == 0 and itf.off_plane == 0


def test_the_two_box_part_converges_at_n16_against_n25():
    """The issue's part: at n = 16 the interface x = 0.1 lies 1.25 spacings from the cold face (cut), at
    n = 25 on a plane. The flow agrees to 5 % (it was 60 % above), and the insulation's mean to 8 % (it
    was 0.64 C against 6.73 C at n = 20; a per-particle mean over a layer 1.25 spacings thick is first order)."""
    coarse, fine = run(two_boxes(16)), run(two_boxes(25))
    (q16, T16, _), (q25, T25, _) = flows(coarse), flows(fine)
    assert q16 == pytest.approx(q25, rel=0.05)
    assert T16 == pytest.approx(T25, rel=0.08)
    assert 5.5 < q25 < 6.2 and 6.0 < T25 < 7.5


def test_the_part_keeps_its_lattice_beside_creases_off_it():
    """At n = 16 the creases' samples (every 1/12 along an edge of 1, the spacing 0.08) lie off the lattice:
    their planes hold a few particles, and the lattice is kept without the sparsest of them (before, it was
    dropped whole, and every interface pair was taken as it is). Every interior particle is on it, and the
    cut segments run from the insulation to the core, cut where x = 0.1 (and the region's tolerance)."""
    case = two_boxes(16)
    p = make_particles(case)
    itf = interfaces_of(case, p)
    interior = np.ones(p.N, dtype=bool)
    for mask in p.faces.values():
        interior &= ~mask
    assert np.all(itf.ijk[interior, 0] >= 0)
    assert np.count_nonzero(itf.ijk[:, 0] >= 0) > 0.98 * p.N
    cut = np.flatnonzero(itf.seg_mat[:, 0] == -2)
    assert len(cut) == itf.cuts > 0
    start, end = p.x[cut, 0], p.x[itf.step[cut, 0, 1], 0]
    assert np.allclose(start + itf.theta[cut, 0] * (end - start), 0.1 + WHERE_TOLERANCE * p.d0, rtol=0, atol=1e-15)
    assert np.all(itf.ids[cut] == 1) and np.all(itf.ids[itf.step[cut, 0, 1]] == 0)
    ijk, _ = lattice_of(p.x + 1e-12, p.d0)
    assert np.array_equal(ijk, itf.ijk)  # planes are the coordinates to 1e-6 d0


def test_an_interface_off_the_lattice_is_counted():
    """Jittered particles form no lattice: the interface is not sharp there, and the pairs taken as they are
    are counted for the run's warning (before, rows off the lattice were skipped without a count)."""
    case = slab(9, 0.5).replace(jitter=0.1)
    p = make_particles(case)
    system = make_system(case, p)
    interior = ~np.any(np.array(list(p.faces.values())), axis=0)
    assert np.all(system.interfaces.ijk[interior] == -1)
    assert system.interfaces.unextended > 0


def test_membership_does_not_depend_on_rounding():
    """A `where` region holds the points within WHERE_TOLERANCE d0 of its condition (along an axis): points
    1e-16 either side of the edge x = 0.1 go to the region, as the edge itself does; 1e-8 d0 outside does not."""
    case = two_boxes(25)
    d0 = case.d0
    x = np.array([[0.1, 0.5, 0.5], [np.nextafter(0.1, 1.0), 0.5, 0.5], [np.nextafter(0.1, 0.0), 0.5, 0.5]])
    assert np.all(assign(case, x) == 1)
    assert np.all(assign(case, x + [[1e-8 * d0, 0, 0]]) == 0)
    assert np.all(assign(case, x - [[1e-8 * d0, 0, 0]]) == 1)


def test_two_spacings_one_bit_apart_give_the_same_materials():
    """The issue's part at spacing 0.05 (n = 25: x = 0.1 is two spacings) and one bit above: the surface's
    particles sit about 1e-16 off the planes the interior's lie on, and by rounding 14,899 of 127,479
    particles changed material (at n = 49). Now every count is the same."""
    d0 = 1.2 / 24
    counts = []
    for spacing in (d0, np.nextafter(d0, 1.0)):
        case = two_boxes(spacing=spacing)
        p = make_particles(case)
        itf = interfaces_of(case, p)
        counts.append((p.N, np.bincount(itf.ids, minlength=2).tolist(), itf.cuts, int(itf.plane.sum())))
    assert counts[0] == counts[1]
    assert counts[0][2] == 0 and counts[0][3] > 0  # on a plane: no cut segment


SWEEP = list(range(16, 51))


@functools.lru_cache(maxsize=1)
def sweep() -> np.ndarray:
    """The warm face's flow of the two-box part at every n of :data:`SWEEP` (taylor2)."""
    return np.array([flows(run(two_boxes(n)))[0] for n in SWEEP])


@pytest.mark.slow
def test_the_two_box_part_has_no_jump():
    """At every n from 16 to 50 the interface counts: consecutive spacings' flows differ by less than 2 % of
    the finest level's (before, 60 % at n = 16, 20, 24, 30, 36, 42; with k 1 everywhere taylor2 itself
    moves by up to 0.9 % between consecutive n on this fill), and the coarse half's largest distance from
    the finest level exceeds the fine half's."""
    q = sweep()
    assert np.abs(np.diff(q)).max() < 0.02 * q[-1], dict(zip(SWEEP, q))
    distance = np.abs(q - q[-1]) / q[-1]
    half = len(SWEEP) // 2
    assert distance[:half].max() > distance[half:].max(), dict(zip(SWEEP, q))


@pytest.mark.slow
@pytest.mark.xfail(
    strict=True,
    reason="taylor2 on this fill: 5.1 % from n = 50's flow at n = 19, and the distance does not shrink "
    "monotonically (nor with one material): docs/materials.md, interfaces between planes",
)
def test_the_two_box_part_converges_monotonically_at_every_spacing():
    """The issue's interface convergence test, for taylor2: the flow at every n from 16 to 50 within 5 % of
    the finest level's, its distance from it shrinking as n grows."""
    q = sweep()
    distance = np.abs(q - q[-1]) / q[-1]
    assert distance.max() < 0.05, dict(zip(SWEEP, q))
    assert np.all(np.diff(distance[:-1]) < 0), dict(zip(SWEEP, q))
