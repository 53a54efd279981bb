"""The convergence order of the ``conservative`` scheme (docs/method.md section 8a) on steady manufactured
solutions, in the field and in the reported heat flows of the boundary regions, on the box, the cylinder
(rings), a sphere read from an STL (two hemispheres as two named solids) and the README's bracket, with
held (dirichlet), flux, convection and radiation faces.

The solution: T = 300 + sin(x) cos(y/2) + exp(3z/10), k = 1 + x/10, the source f = -div(k grad T) and every
face's data from T (flux: q = k dT/dn; convection, h = 5: T_inf = T + q/h; radiation, emissivity 0.8:
T_amb = (T^4 + q/(0.8 sigma))^(1/4); n the exact outward normal at the particle). Steady runs
(``run.steady``, sparse LU). The field error is max |T_i - T(x_i)| over every particle; a region's flow
error is |r.reports[-1]["regions"][i]["flow"] - the integral of k dT/dn over its face|, the integral by
Gauss-Legendre (and a 4096-point periodic rule round curves). Slopes: np.polyfit of log error against
log d0. Which moments the weights met is read off ``conservative_weights`` (``Weights.order``), wrapped.

On the box the least-norm weights are asked for (``run.weights``): a box lattice's default, the cells'
two-point fluxes, is second order in the field and in every flow there (tests/test_cell_fluxes.py).

The issue asks slopes of at least 1.8. Measured (the numbers per level, the seconds on the shared 2-core
machine at a load of 4 to 5, are in each test's docstring):

- every face held: the field at 2.08 to 2.27 on all four parts (asserted > 1.9);
- one flux, convective or radiating region beside held ones, meeting no other non-held region (box zmax,
  cylinder top or side, bracket xmin or back): the second moments met, the field at 1.85 to 2.18, the
  non-held region's flow at 1.86 to 2.61 (asserted > 1.8); the cylinder's held caps with a convective side
  over n = 9, 13, 17 (slow): field 1.94, flows 2.10 to 2.22;
- the held regions' flows where two held regions meet at an edge: FIRST order, 0.70 to 1.35 (a held edge
  particle's reaction, the pair fluxes into it, is shared among its Dirichlet patches by area, and the pair
  fluxes of a free particle into the held particles of two faces are split by no consistency condition):
  asserted what is reached, the 1.8 asked an xfail; held regions that meet only non-held ones: 2.1 to 2.2;
- a flux region's flow is its datum's quadrature over the patches (2.0 on the box, 2.2 on the sphere, or
  exact), whatever the field;
- the sphere from an STL with a held and a free hemisphere: 1.74 to 1.78 (n = 9, 13), under 1.8;
- the bracket's convective bolt hole: the max error at 1.64 (rms 1.90), the hole's flow not converging
  (about 1e-5 of 9.3e-3 W);
- no held particle: the box all convective, second moments on the rows without flux patches
  (``UNHELD_ORDER``), max error 1.43, rms 2.12, every flow 1.89 to 2.12 (with the first moments everywhere,
  before: 1.06, 1.09, flows 0.29 to 1.65); the sphere from a surface takes the first moments (1.42, rms 1.97);
- where two non-held regions meet at an edge (and on the sphere's free hemisphere from n = 17) the second
  moments' CG stalls at MAXITER and the weights take the second moments off the flux rows
  (FLUX_ROWS_FALLBACK; before, the first moments everywhere): the box with every type 1.93 (rms 2.07; was
  1.73, 1.07); the cylinder with a flux top and a convective side still no order over n = 9, 13, 17 (its
  error 2.2 times higher at 13 than at 9, then falling at 1.9; was 3.6 times); the bracket with every type
  1.47, rms 2.12 (was 0.26, 0.44); the sphere with a convective south 1.7e-3 at n = 17 against 1.03e-3 at
  13 (was 1.22e-2). Slow tests that assert what is reached.

Measured on the working tree of 2026-12-25 (cpsph/discretise/conservative.py and cpsph/system/
conservative.py were being edited beside): ``python tests/test_conservative_orders.py [slow]`` prints the
tables anew.
"""

from __future__ import annotations

import atexit
import functools
import math
import shutil
import tempfile
import time
from pathlib import Path

import numpy as np
import pytest
import sympy as sp
from test_geometry import BRACKET, SPHERE, shape_surface

import cpsph
from cpsph.problem.case import from_dict
from cpsph.problem.surface import Surface
from cpsph.problem.surface_files import write_surface
from cpsph.system import conservative as scheme_module

X, Y, Z = sp.symbols("x y z")
T_EXACT = 300 + sp.sin(X) * sp.cos(Y / 2) + sp.exp(3 * Z / 10)
K = 1 + X / 10
H = 5  # convection's h
EPS = 0.8  # radiation's emissivity
SIGMA = 5.670374419e-8

# ------------------------------------------------------------------------------------------ exact integrals

THETA = np.linspace(0.0, 2 * np.pi, 4096, endpoint=False)  # periodic: the trapezoidal rule is spectral
W_THETA = 2 * np.pi / len(THETA)
_GRAD = [sp.lambdify((X, Y, Z), K * sp.diff(T_EXACT, v), "numpy") for v in (X, Y, Z)]


def k_grad(x, y, z):
    return [np.broadcast_to(g(x, y, z), np.shape(x)) for g in _GRAD]


def gauss(a, b, m=40):
    t, w = np.polynomial.legendre.leggauss(m)
    return 0.5 * (b - a) * t + 0.5 * (a + b), 0.5 * (b - a) * w


def plane(normal, at, ranges):
    """The integral of k grad T . normal over the rectangle ``ranges`` (the two other axes, in order) of the
    plane where the axis of ``normal`` is ``at``."""
    axis = int(np.argmax(np.abs(normal)))
    (u, wu), (v, wv) = gauss(*ranges[0]), gauss(*ranges[1])
    U, V = np.meshgrid(u, v, indexing="ij")
    C = np.full_like(U, at)
    xyz = {0: (C, U, V), 1: (U, C, V), 2: (U, V, C)}[axis]
    return float(np.sum(np.outer(wu, wv) * k_grad(*xyz)[axis]) * np.sign(normal[axis]))


def disc(normal_z, cx, cy, R, at):
    """The integral of k dT/dz * normal_z over the disc of radius R round (cx, cy) at z = at."""
    r, wr = gauss(0.0, R)
    RR, TT = np.meshgrid(r, THETA, indexing="ij")
    g = k_grad(cx + RR * np.cos(TT), cy + RR * np.sin(TT), np.full_like(RR, at))[2]
    return float(np.sum(np.outer(wr * r, np.full(len(THETA), W_THETA)) * g) * normal_z)


def wall(cx, cy, R, z0, z1, sign):
    """The integral of k grad T . (sign (x - cx, y - cy, 0) / R) over the cylinder wall."""
    z, wz = gauss(z0, z1)
    TT, ZZ = np.meshgrid(THETA, z, indexing="ij")
    gx, gy, _ = k_grad(cx + R * np.cos(TT), cy + R * np.sin(TT), ZZ)
    f = sign * (gx * np.cos(TT) + gy * np.sin(TT))
    return float(np.sum(np.outer(np.full(len(THETA), W_THETA * R), wz) * f))


def hemisphere(north):
    t, w = gauss(*((0.0, np.pi / 2) if north else (np.pi / 2, np.pi)), 60)
    TT, PP = np.meshgrid(t, THETA, indexing="ij")
    x, y, z = np.sin(TT) * np.cos(PP), np.sin(TT) * np.sin(PP), np.cos(TT)
    g = k_grad(x, y, z)
    return float(np.sum(np.outer(w * np.sin(t), np.full(len(THETA), W_THETA)) * (g[0] * x + g[1] * y + g[2] * z)))


# ------------------------------------------------------------------------------------------ the parts


R_SPHERE = sp.sqrt(X**2 + Y**2 + Z**2)
HOLE = (0.6, 0.3, 0.15)  # the bracket's bolt hole: centre (x, y), radius; through the foot, z in [0, 0.2]


def _box_face(name):
    axis, side = "xyz".index(name[0]), (1 if name[1:] == "max" else -1)
    n = [0, 0, 0]
    n[axis] = side
    return {"faces": [name]}, tuple(n)


def parts():
    """name -> (domain (of the STL's folder), {region: (selection, outward normal: 3 sympy expressions or a
    q-string maker)}, exact flows () -> {region: W})."""
    cx, cy, R = HOLE
    box = {f: _box_face(f) for f in ("xmin", "xmax", "ymin", "ymax", "zmin", "zmax")}

    def box_flows():
        return {
            f: plane(n, 0.0 if n[int(np.argmax(np.abs(n)))] < 0 else 1.0, [(0, 1), (0, 1)]) for f, (_, n) in box.items()
        }

    cylinder = {"bottom": ({"faces": ["bottom"]}, (0, 0, -1)), "top": ({"faces": ["top"]}, (0, 0, 1)),
                "side": ({"faces": ["side"]}, (X, Y, 0))}  # fmt: skip

    def cylinder_flows():
        return {"bottom": disc(-1, 0, 0, 1.0, 0.0), "top": disc(1, 0, 0, 1.0, 2.0), "side": wall(0, 0, 1.0, 0, 2, 1)}

    radial = (X / R_SPHERE, Y / R_SPHERE, Z / R_SPHERE)
    sphere = {"north": ({"faces": ["north"]}, radial), "south": ({"faces": ["south"]}, radial)}

    def sphere_flows():
        return {"north": hemisphere(True), "south": hemisphere(False)}

    bracket = {
        "hole": ({"faces": ["hole"]}, (-(X - cx) / R, -(Y - cy) / R, 0)),
        "bottom": ({"faces": ["foot", "web"], "where": "nz < -0.5"}, (0, 0, -1)),
        "front": ({"faces": ["foot", "web"], "where": "ny < -0.5"}, (0, -1, 0)),
        "back": ({"faces": ["foot", "web"], "where": "ny > 0.5"}, (0, 1, 0)),
        "xmin": ({"faces": ["foot", "web"], "where": "nx < -0.5"}, (-1, 0, 0)),
        "top": ({"faces": ["foot", "web"], "where": "nz > 0.5"}, (0, 0, 1)),  # z = 0.2 (x > 0.2) and z = 1
        "xplus": ({"faces": ["foot", "web"], "where": "nx > 0.5"}, (1, 0, 0)),  # x = 1 (z < 0.2) and x = 0.2
    }  # each region one normal: a datum k dT/dn evaluated at a particle is right for every patch it takes

    def bracket_flows():
        L = lambda n, at: plane(n, at, [(0, 1), (0, 0.2)]) + plane(n, at, [(0, 0.2), (0.2, 1)])  # noqa: E731
        return {
            "hole": wall(cx, cy, R, 0.0, 0.2, -1),
            "bottom": plane((0, 0, -1), 0.0, [(0, 1), (0, 0.6)]) - disc(-1, cx, cy, R, 0.0),
            "front": L((0, -1, 0), 0.0),
            "back": L((0, 1, 0), 0.6),
            "xmin": plane((-1, 0, 0), 0.0, [(0, 0.6), (0, 1)]),
            "top": plane((0, 0, 1), 0.2, [(0.2, 1), (0, 0.6)])
            - disc(1, cx, cy, R, 0.2)
            + plane((0, 0, 1), 1.0, [(0, 0.2), (0, 0.6)]),
            "xplus": plane((1, 0, 0), 1.0, [(0, 0.6), (0, 0.2)]) + plane((1, 0, 0), 0.2, [(0, 0.6), (0.2, 1)]),
        }

    return {
        "box": (lambda d: {"shape": "box", "lower": [0, 0, 0], "upper": [1, 1, 1]}, box, box_flows),
        "cylinder": (
            lambda d: {"shape": "cylinder", "centre": [0, 0], "radius": 1.0, "z": [0, 2], "layout": "rings"},
            cylinder,
            cylinder_flows,
        ),  # fmt: skip
        "sphere": (lambda d: {"shape": "surface", "file": "sphere.stl"}, sphere, sphere_flows),
        "bracket": (lambda d: {**BRACKET, "segments": 512}, bracket, bracket_flows),  # the hole a 512-gon
    }


@functools.cache
def stl_folder() -> str:
    """A folder holding sphere.stl: the unit sphere (256 segments) as two solids, north (z > 0) and south,
    split along its equator (an edge loop of the geodesic sphere)."""
    folder = Path(tempfile.mkdtemp(prefix="cpsph-orders-"))
    atexit.register(shutil.rmtree, folder, ignore_errors=True)
    s = shape_surface(SPHERE, segments=256)
    south = (s.corners[:, :, 2].mean(axis=1) < 0).astype(np.int64)
    write_surface(Surface(s.vertices, s.triangles, south, ("north", "south")), folder / "sphere.stl")
    return str(folder)


def region(kind, selection, normal, k=K):
    """The region ``selection`` of type ``kind`` with its data from T_EXACT (q = k dT/dn along ``normal``)."""
    T = f"({T_EXACT})"
    q = f"({k * sum(sp.diff(T_EXACT, v) * c for v, c in zip((X, Y, Z), normal))})"
    data = {
        "dirichlet": {"type": "dirichlet", "T": T},
        "flux": {"type": "flux", "q": q},
        "convection": {"type": "convection", "h": str(H), "T_inf": f"{T} + {q}/{H}"},
        "radiation": {"type": "radiation", "emissivity": str(EPS), "T_amb": f"({T}**4 + {q}/({EPS}*{SIGMA}))**(1/4)"},
    }[kind]
    return {**selection, **data}


def case_of(part, kinds, n):
    domain, regions, _ = parts()[part]
    assert len(kinds) == len(regions), (part, kinds)
    folder = stl_folder() if part == "sphere" else None
    source = -sum(sp.diff(K * sp.diff(T_EXACT, v), v) for v in (X, Y, Z))
    doc = {"domain": domain(folder), "particles": {"n": n}, "material": {"k": str(K)}, "source": {"f": str(source)},
           "initial": {"T": "300"}, "boundary": {r: region(kind, *regions[r]) for r, kind in zip(regions, kinds)},
           "exact": {"T": str(T_EXACT)}, "run": {"method": "conservative", "steady": True}}  # fmt: skip
    if part == "box":  # the least-norm weights there too (a box lattice's default is the cells: test_cell_fluxes.py)
        doc["run"]["weights"] = "least-norm"
    return from_dict(doc, source=str(Path(folder) / "case.toml")) if folder else from_dict(doc)


@functools.cache
def exact_flows(part):
    return parts()[part][2]()


@functools.cache
def measured(part, kinds, n):
    """One steady run: d0, the max and rms field errors, |flow - exact| per region, the moments the weights
    met ("first" or "second"), the seconds (set-up and solve)."""
    orders = []
    real = scheme_module.conservative_weights

    def spy(*a, **k):
        w = real(*a, **k)
        orders.append(w.order)
        return w

    scheme_module.conservative_weights = spy
    try:
        t0 = time.perf_counter()
        r = cpsph.run(case_of(part, kinds, n))
        seconds = time.perf_counter() - t0
    finally:
        scheme_module.conservative_weights = real
    assert r.status == "ok", r.status
    x = r.x
    err = np.abs(r.fields[-1] - sp.lambdify((X, Y, Z), T_EXACT, "numpy")(x[:, 0], x[:, 1], x[:, 2]))
    exact = exact_flows(part)
    flows = {g["region"]: abs(g["flow"] - exact[g["region"]]) for g in r.reports[-1]["regions"]}
    return {"d0": r.d0, "max": float(err.max()), "rms": float(np.sqrt(np.mean(err**2))), "flows": flows,
            "order": orders[-1], "s": seconds, "N": len(x), "defect": r.reports[-1]["balance"]["defect"]}  # fmt: skip


def study(part, kinds, ns):
    """The runs at ``ns`` and the fitted slopes: {"field": max-error slope, "rms": ..., region: flow slope}."""
    kinds = tuple(kinds)
    runs = [measured(part, kinds, n) for n in ns]
    d0 = np.log([m["d0"] for m in runs])

    def fit(e):
        e = np.asarray(e, dtype=float)
        return float(np.polyfit(d0, np.log(e), 1)[0]) if (e > 0).all() else math.nan

    slopes = {"field": fit([m["max"] for m in runs]), "rms": fit([m["rms"] for m in runs])}
    for name in runs[0]["flows"]:
        slopes[name] = fit([m["flows"][name] for m in runs])
    return runs, slopes


def table(part, kinds, ns):
    """What a docstring records: per level the errors, the moments and the seconds; the slopes."""
    runs, slopes = study(part, kinds, ns)
    names = list(parts()[part][1])
    lines = [f"{part} {dict(zip(names, kinds))}"]
    for n, m in zip(ns, runs):
        flows = ", ".join(f"{k} {m['flows'][k]:.3g}" for k in names)
        lines.append(
            f"  n = {n} (N {m['N']}, {m['order']}, {m['s']:.1f} s): max {m['max']:.3g}, rms {m['rms']:.3g}; {flows}"
        )
    lines.append("  slopes: " + ", ".join(f"{k} {v:.2f}" for k, v in slopes.items()))
    return "\n".join(lines)


def held(part):
    return ("dirichlet",) * len(parts()[part][1])


LEVELS = {"box": (9, 13, 17), "cylinder": (9, 13, 17), "sphere": (9, 13, 17), "bracket": (16, 21, 26)}


# ------------------------------------------------------------------------------------------ every face held
# Each test's docstring gives what was measured: per level (N particles, the moments met, seconds for the
# set-up and the steady solve) the max and rms field errors and each region's |flow - exact| (W), then the
# fitted slopes. "python tests/test_conservative_orders.py [slow]" prints them anew.


@pytest.mark.parametrize(
    "part",
    [
        pytest.param("box", marks=pytest.mark.slow),
        pytest.param("cylinder", marks=pytest.mark.slow),
        pytest.param("sphere", marks=pytest.mark.slow),
        "bracket",
    ],
)  # box, cylinder and sphere under slow: make test's 12-minute budget (a box's default, the cells, is
# second order in the field and every flow in the fast tests/test_cell_fluxes.py)
def test_the_field_is_second_order_with_every_face_held(part):
    """Every region dirichlet: the weights meet the second moments and the max error falls at 2.1 to 2.3
    (asserted > 1.9).

    Measured:

    box (xmin dirichlet, xmax dirichlet, ymin dirichlet, ymax dirichlet, zmin dirichlet, zmax dirichlet):
    n = 9 (N 729, second, 0.5 s): max 0.000175, rms 5.62e-05; xmin 0.276, xmax 0.172, ymin 0.0208, ymax 0.0149, zmin
        0.0543, zmax 0.152
    n = 13 (N 2197, second, 0.9 s): max 7.13e-05, rms 2.33e-05; xmin 0.19, xmax 0.117, ymin 0.0144, ymax 0.0102, zmin
        0.0369, zmax 0.106
    n = 17 (N 4913, second, 5.4 s): max 3.89e-05, rms 1.29e-05; xmin 0.145, xmax 0.0888, ymin 0.011, ymax 0.0078, zmin
        0.0281, zmax 0.081
    slopes: field 2.17, rms 2.13, xmin 0.93, xmax 0.96, ymin 0.92, ymax 0.93, zmin 0.95, zmax 0.91

    cylinder (bottom dirichlet, top dirichlet, side dirichlet):
    n = 9 (N 576, second, 0.1 s): max 0.00168, rms 0.000576; bottom 0.293, top 0.45, side 0.15
    n = 13 (N 1729, second, 0.8 s): max 0.000711, rms 0.000242; bottom 0.202, top 0.314, side 0.109
    n = 17 (N 3859, second, 6.0 s): max 0.000399, rms 0.000134; bottom 0.155, top 0.242, side 0.0854
    slopes: field 2.08, rms 2.11, bottom 0.92, top 0.90, side 0.81

    sphere (north dirichlet, south dirichlet):
    n = 9 (N 366, second, 1.3 s): max 0.00252, rms 0.000756; north 0.12, south 0.118
    n = 13 (N 1187, second, 0.8 s): max 0.00104, rms 0.000331; north 0.0636, south 0.0594
    n = 17 (N 2531, second, 4.8 s): max 0.00052, rms 0.000177; north 0.048, south 0.047
    slopes: field 2.27, rms 2.09, north 1.34, south 1.35

    bracket (hole dirichlet, bottom dirichlet, front dirichlet, back dirichlet, xmin dirichlet, top dirichlet, xplus
        dirichlet):
    n = 16 (N 1072, second, 1.2 s): max 1.43e-05, rms 4.16e-06; hole 0.00465, bottom 0.0364, front 0.00134, back
        0.00611, xmin 0.0957, top 0.0427, xplus 0.0894
    n = 21 (N 2314, second, 0.9 s): max 7.62e-06, rms 2.56e-06; hole 0.00294, bottom 0.0276, front 0.00116, back
        0.0045, xmin 0.0778, top 0.0333, xplus 0.0726
    n = 26 (N 4216, second, 2.0 s): max 4.86e-06, rms 1.65e-06; hole 0.00184, bottom 0.023, front 0.000932, back
        0.00358, xmin 0.0664, top 0.0281, xplus 0.062
    slopes: field 2.12, rms 1.81, hole 1.80, bottom 0.90, front 0.70, back 1.05, xmin 0.72, top 0.82, xplus 0.72
    """
    runs, slopes = study(part, held(part), LEVELS[part])
    assert all(m["order"] == "second" for m in runs)
    assert slopes["field"] > 1.9, table(part, held(part), LEVELS[part])


# The held regions' flows where two held regions share an edge: first order. A held particle on an edge
# stands for a patch on each face; its reaction (the pair fluxes into it) is shared among its Dirichlet
# patches by area, and the pair fluxes from one free particle into the held particles of two faces are
# split by no consistency condition, so each face's flow misses by O(d0^2) per edge particle: O(d0).
HELD_MEETING_FLOOR = {"box": 0.85, "cylinder": 0.75, "sphere": 1.25, "bracket": 0.65}


@pytest.mark.parametrize("part", [pytest.param("box", marks=pytest.mark.slow), "cylinder", "sphere", "bracket"])
def test_the_flows_of_held_regions_that_meet_are_first_order(part):
    """The issue asks 1.8 for the region flows; where held regions meet it is measured about 1 (the box
    0.91 to 0.96, the cylinder 0.81 to 0.92, the sphere's two hemispheres 1.34 to 1.35, the bracket 0.70 to
    1.05, its hole 1.80: its two rims are short): asserted above HELD_MEETING_FLOOR, 0.05 to 0.1 under
    the lowest measured. The same runs as the field's test (its
    docstring has the numbers). The total is exact: the defect is round-off (the balance closes to 1e-15)."""
    runs, slopes = study(part, held(part), LEVELS[part])
    flows = {k: v for k, v in slopes.items() if k not in ("field", "rms")}
    assert min(flows.values()) > HELD_MEETING_FLOOR[part], table(part, held(part), LEVELS[part])
    assert all(abs(m["defect"]) < 1e-12 for m in runs)


@pytest.mark.xfail(strict=True, reason="the held regions' reactions are first order where two held regions meet")
@pytest.mark.parametrize("part", [pytest.param("box", marks=pytest.mark.slow), "cylinder"])
def test_the_flows_of_held_regions_that_meet_reach_the_order_asked(part):
    """The issue's 1.8 for every region's flow with every face held: not met (see the test above)."""
    _, slopes = study(part, held(part), LEVELS[part])
    assert min(v for k, v in slopes.items() if k not in ("field", "rms")) > 1.8


# ------------------------------------------------------------------------------------------ one type beside held faces

ONE_FREE = {  # (part, kinds, levels): non-held regions that meet no other non-held region
    "box-flux": ("box", ("dirichlet",) * 5 + ("flux",), (9, 13)),
    "box-convection": ("box", ("dirichlet",) * 5 + ("convection",), (9, 13)),
    "box-radiation": ("box", ("dirichlet",) * 5 + ("radiation",), (9, 13)),
    "cylinder-flux": ("cylinder", ("dirichlet", "flux", "dirichlet"), (9, 13)),
    "cylinder-convection": ("cylinder", ("dirichlet", "convection", "dirichlet"), (9, 13)),
    "cylinder-radiation": ("cylinder", ("dirichlet", "dirichlet", "radiation"), (9, 13)),
    "bracket-flux": (
        "bracket",
        ("dirichlet",) * 4 + ("flux", "dirichlet", "dirichlet"),
        (16, 21),
    ),  # xmin (n = 26: 25 s)
    "bracket-radiation": ("bracket", ("dirichlet",) * 3 + ("radiation",) + ("dirichlet",) * 3, (16, 21, 26)),
}


@pytest.mark.parametrize(
    "name",
    [
        pytest.param(k, marks=pytest.mark.slow) if k.startswith("box") or k.endswith("radiation") else k
        for k in ONE_FREE
    ],
)  # the box's (the least-norm weights there; its default, the cells, in tests/test_cell_fluxes.py) and the
# cylinder's and bracket's radiation under slow: make test's 12-minute budget
def test_one_non_held_face_of_each_type_keeps_second_order(name):
    """One flux, convective or radiating region beside held ones (on the box zmax; on the cylinder the top or
    the side; on the bracket xmin or back), n = 9, 13 (the bracket 16, 21 (, 26)): the second moments are
    met and the field converges at 1.85 to 2.18, the non-held region's flow at 1.86 to 2.61 (a flux region's
    flow is its data's quadrature: exact for the box's zmax datum, linear in x, and for the cylinder's top).
    Asserted: the field > 1.8 (the cylinder's side 1.85, the tightest), the non-held region's flow > 1.8
    where it is not exact. The held regions' flows here are first order where they meet (the test above).

    Measured:

    box (xmin dirichlet, xmax dirichlet, ymin dirichlet, ymax dirichlet, zmin dirichlet, zmax flux):
    n = 9 (N 729, second, 0.3 s): max 0.000181, rms 6.73e-05; xmin 0.185, xmax 0.165, ymin 0.0513, ymax 0.0232, zmin
        0.0546, zmax 5.55e-17
    n = 13 (N 2197, second, 3.3 s): max 7.52e-05, rms 2.81e-05; xmin 0.126, xmax 0.112, ymin 0.0353, ymax 0.0161, zmin
        0.0371, zmax 5.55e-17
    slopes: field 2.17, rms 2.15, xmin 0.94, xmax 0.96, ymin 0.92, ymax 0.90, zmin 0.95, zmax 0.00

    box (xmin dirichlet, xmax dirichlet, ymin dirichlet, ymax dirichlet, zmin dirichlet, zmax convection):
    n = 9 (N 729, second, 0.2 s): max 0.000179, rms 6.1e-05; xmin 0.185, xmax 0.165, ymin 0.0513, ymax 0.0232, zmin
        0.0546, zmax 8.7e-06
    n = 13 (N 2197, second, 2.1 s): max 7.4e-05, rms 2.58e-05; xmin 0.126, xmax 0.112, ymin 0.0353, ymax 0.0161, zmin
        0.0371, zmax 3.52e-06
    slopes: field 2.18, rms 2.13, xmin 0.94, xmax 0.96, ymin 0.92, ymax 0.90, zmin 0.95, zmax 2.23

    box (xmin dirichlet, xmax dirichlet, ymin dirichlet, ymax dirichlet, zmin dirichlet, zmax radiation):
    n = 9 (N 729, second, 0.2 s): max 0.000179, rms 6.1e-05; xmin 0.185, xmax 0.165, ymin 0.0513, ymax 0.0232, zmin
        0.0546, zmax 8.94e-06
    n = 13 (N 2197, second, 2.7 s): max 7.4e-05, rms 2.58e-05; xmin 0.126, xmax 0.112, ymin 0.0353, ymax 0.0161, zmin
        0.0371, zmax 3.62e-06
    slopes: field 2.18, rms 2.13, xmin 0.94, xmax 0.96, ymin 0.92, ymax 0.90, zmin 0.95, zmax 2.23

    cylinder (bottom dirichlet, top flux, side dirichlet):
    n = 9 (N 576, second, 0.1 s): max 0.00215, rms 0.000695; bottom 0.295, top 2.22e-16, side 0.301
    n = 13 (N 1729, second, 1.5 s): max 0.000916, rms 0.000295; bottom 0.203, top 2.22e-16, side 0.206
    slopes: field 2.11, rms 2.11, bottom 0.92, top -0.00, side 0.94

    cylinder (bottom dirichlet, top convection, side dirichlet):
    n = 9 (N 576, second, 0.1 s): max 0.00171, rms 0.000596; bottom 0.295, top 0.00191, side 0.303
    n = 13 (N 1729, second, 1.5 s): max 0.000725, rms 0.000256; bottom 0.203, top 0.0009, side 0.207
    slopes: field 2.12, rms 2.09, bottom 0.92, top 1.86, side 0.94

    cylinder (bottom dirichlet, top dirichlet, side radiation):
    n = 9 (N 576, second, 0.3 s): max 0.00166, rms 0.000805; bottom 0.014, top 0.00921, side 0.00145
    n = 13 (N 1729, second, 3.2 s): max 0.000783, rms 0.000379; bottom 0.00596, top 0.00377, side 0.000591
    slopes: field 1.85, rms 1.86, bottom 2.11, top 2.20, side 2.21

    bracket (hole dirichlet, bottom dirichlet, front dirichlet, back dirichlet, xmin flux, top dirichlet, xplus
        dirichlet):
    n = 16 (N 1072, second, 0.5 s): max 0.000177, rms 5.21e-05; hole 0.0047, bottom 0.053, front 0.0382, back 0.0426,
        xmin 1.19e-05, top 0.0142, xplus 0.115
    n = 21 (N 2314, second, 2.3 s): max 9.99e-05, rms 2.95e-05; hole 0.00297, bottom 0.0401, front 0.0285, back
        0.0319, xmin 6.19e-06, top 0.0109, xplus 0.0866
    slopes: field 2.00, rms 1.98, hole 1.60, bottom 0.97, front 1.02, back 1.00, xmin 2.28, top 0.91, xplus 0.98

    bracket (hole dirichlet, bottom dirichlet, front dirichlet, back radiation, xmin dirichlet, top dirichlet, xplus
        dirichlet):
    n = 16 (N 1072, second, 0.3 s): max 1.44e-05, rms 4.39e-06; hole 0.00473, bottom 0.0262, front 0.00134, back
        1.13e-05, xmin 0.0574, top 0.025, xplus 0.0525
    n = 21 (N 2314, second, 1.0 s): max 7.63e-06, rms 2.71e-06; hole 0.00303, bottom 0.0198, front 0.00116, back
        9.02e-06, xmin 0.0483, top 0.0199, xplus 0.0441
    n = 26 (N 4216, second, 2.7 s): max 4.83e-06, rms 1.71e-06; hole 0.00188, bottom 0.0167, front 0.000933, back
        2.85e-06, xmin 0.0424, top 0.0175, xplus 0.0388
    slopes: field 2.14, rms 1.84, hole 1.80, bottom 0.89, front 0.70, back 2.61, xmin 0.59, top 0.71, xplus 0.59
    """
    part, kinds, ns = ONE_FREE[name]
    runs, slopes = study(part, kinds, ns)
    assert all(m["order"] == "second" for m in runs)
    assert slopes["field"] > 1.8, table(part, kinds, ns)
    for region, kind in zip(parts()[part][1], kinds):
        if kind != "dirichlet":
            errors = [m["flows"][region] for m in runs]
            assert max(errors) < 1e-13 or slopes[region] > 1.8, table(part, kinds, ns)


def test_held_caps_that_do_not_meet_report_second_order_flows():
    """The cylinder's held caps meet only the radiating side: their reactions converge at 2.11 and 2.20
    and the side's flow at 2.21 (n = 9, 13: the runs of cylinder-radiation above, whose docstring has the
    numbers; with a convective side, slow test below, 2.10, 2.19, 2.22 over n = 9, 13, 17): where no two
    held regions meet, the held regions' flows reach the order asked."""
    runs, slopes = study("cylinder", ("dirichlet", "dirichlet", "radiation"), (9, 13))
    assert min(slopes["bottom"], slopes["top"], slopes["side"]) > 1.8, slopes


@pytest.mark.parametrize(
    "kind",
    [pytest.param("flux", marks=pytest.mark.slow), pytest.param("convection", marks=pytest.mark.slow), "radiation"],
)  # two of the three under slow: make test's 12-minute budget
def test_a_held_and_a_free_hemisphere_reach_1_7(kind):
    """The sphere from an STL, north held, south flux, convective or radiating, n = 9, 13: the second
    moments are met, the max error falls at 1.74 to 1.78 between them, under the 1.8 asked (asserted
    > 1.7; all held, the same sphere reaches 2.27). Why, not separated: two coarse levels (d0 = 0.25,
    0.167 on a unit radius), and the free hemisphere's patches (flat facets, whose quadrature misses the
    divergence theorem by the weights' inconsistency, 1.3e-4 at n = 9) against data built on the exact
    radial normal. The held north's reaction at 1.16 to 1.19 (it is minus the sources and the south's
    flow; the sources' quadrature on the sphere's volumes errs by 2.1e-3, 4.2e-3, 9.3e-4 at n = 9, 13, 17,
    all held), the south's flow at 2.22 to 2.26. At n = 17 the second moments' CG stalls beside the
    convective south and the weights fall back (the slow test below), so no finer level is measured here.
    Measured (N 366, 1187; 1 to 9 s each): flux max 6.32e-3, 3.07e-3 (rms 1.69e-3, 8.70e-4), north
    1.59e-2, 9.82e-3, south 1.38e-2, 5.61e-3; convection 2.09e-3, 1.03e-3 (6.74e-4, 3.45e-4), north 1.51e-2,
    9.39e-3, south 1.30e-2, 5.19e-3; radiation 2.09e-3, 1.03e-3 (6.76e-4, 3.46e-4), north 1.50e-2, 9.38e-3,
    south 1.30e-2, 5.18e-3."""
    kinds = ("dirichlet", kind)
    runs, slopes = study("sphere", kinds, (9, 13))
    assert all(m["order"] == "second" for m in runs)
    assert slopes["field"] > 1.7, table("sphere", kinds, (9, 13))
    assert slopes["south"] > 1.8, table("sphere", kinds, (9, 13))


def test_a_convective_bolt_hole_converges_unevenly():
    """The bracket's hole convective, every other region held, n = 16, 21, 26: the second moments are met,
    the rms error falls at 1.90 but the max error (by the hole, 3 to 5 spacings across) unevenly, 1.64,
    under the 1.8 asked (asserted > 1.5), and the hole's flow does not converge: |flow - exact| stays about
    1e-5 (0.1% of its 9.3e-3 W): a convective region's flow is h times the area-weighted error of T over
    it plus the patches' quadrature, and T's error by the hole falls unevenly.

    Measured:

    bracket (hole convection, bottom dirichlet, front dirichlet, back dirichlet, xmin dirichlet, top dirichlet, xplus
        dirichlet):
    n = 16 (N 1072, second, 0.2 s): max 4.48e-05, rms 6.93e-06; hole 8.21e-06, bottom 0.0188, front 0.00134, back
        0.00611, xmin 0.0957, top 0.0301, xplus 0.0892
    n = 21 (N 2314, second, 0.8 s): max 3.72e-05, rms 4.36e-06; hole 1.33e-05, bottom 0.0157, front 0.00117, back
        0.00452, xmin 0.0778, top 0.0243, xplus 0.0726
    n = 26 (N 4216, second, 2.0 s): max 1.89e-05, rms 2.61e-06; hole 8.14e-06, bottom 0.0144, front 0.000932, back
        0.00362, xmin 0.0664, top 0.0213, xplus 0.062
    slopes: field 1.64, rms 1.90, hole -0.06, bottom 0.53, front 0.69, back 1.03, xmin 0.72, top 0.68, xplus 0.71
    """
    kinds = ("convection",) + ("dirichlet",) * 6
    runs, slopes = study("bracket", kinds, (16, 21, 26))
    assert all(m["order"] == "second" for m in runs)
    assert slopes["field"] > 1.5 and slopes["rms"] > 1.8, table("bracket", kinds, (16, 21, 26))
    assert max(m["flows"]["hole"] for m in runs) < 2e-5, table("bracket", kinds, (16, 21, 26))


# ------------------------------------------------------------------------------------------ no held particle


@pytest.mark.slow  # 22 s: make test's budget (the neumann-cube's order with no held face is in docs/method.md 8a)
def test_with_no_held_particle_the_box_is_second_order_in_rms_and_flows():
    """Every face convective: no held particle, so the weights take the second moments on the rows without
    flux patches and the first moments on those (UNHELD_ORDER; with the second moments there too the CG
    stalls). The rms error falls at 2.12 and every face's flow at 1.89 to 2.12 (asserted > 1.8); the max
    error at 1.43 (asserted > 1.3), set by the corner rows. Before (the first moments everywhere): max 1.06,
    rms 1.09, flows 0.29 to 1.65.

    Measured:

    box (xmin convection, xmax convection, ymin convection, ymax convection, zmin convection, zmax convection):
    n = 9 (N 729, second, 1.0 s): max 0.000969, rms 0.000309; xmin 0.00258, xmax 0.000111, ymin 0.000174, ymax
        4.99e-05, zmin 0.000918, zmax 0.00085
    n = 13 (N 2197, second, 3.3 s): max 0.000551, rms 0.000131; xmin 0.00114, xmax 4.37e-05, ymin 7.73e-05, ymax
        2.32e-05, zmin 0.000406, zmax 0.000377
    n = 17 (N 4913, second, 13.0 s): max 0.00036, rms 7.09e-05; xmin 0.000636, xmax 2.57e-05, ymin 4.31e-05, ymax
        1.34e-05, zmin 0.000227, zmax 0.00021
    slopes: field 1.43, rms 2.12, xmin 2.02, xmax 2.12, ymin 2.01, ymax 1.89, zmin 2.02, zmax 2.02
    """
    kinds = ("convection",) * 6
    runs, slopes = study("box", kinds, (9, 13, 17))
    assert all(m["order"] == "second" for m in runs)
    assert slopes["field"] > 1.3 and slopes["rms"] > 1.9, table("box", kinds, (9, 13, 17))
    assert min(slopes[f] for f in ("xmin", "xmax", "ymin", "ymax", "zmin", "zmax")) > 1.8, table(
        "box", kinds, (9, 13, 17)
    )


@pytest.mark.slow  # make test's 12-minute budget
def test_with_no_held_particle_the_sphere_is_first_order():
    """A sphere from an STL, its north convective and its south radiating, n = 9, 13, 17: first moments
    only, the max error falls at 1.42 (asserted > 1.3), the rms at 1.97, the flows at 1.87 and 2.18
    (the south's errors not monotone).

    Measured:

    sphere (north convection, south radiation):
    n = 9 (N 366, first, 0.2 s): max 0.0122, rms 0.00304; north 0.0133, south 0.0112
    n = 13 (N 1187, first, 0.9 s): max 0.00846, rms 0.0016; north 0.00645, south 0.00225
    n = 17 (N 2531, first, 3.5 s): max 0.00445, rms 0.000765; north 0.00362, south 0.0027
    slopes: field 1.42, rms 1.97, north 1.87, south 2.18
    """
    kinds = ("convection", "radiation")
    runs, slopes = study("sphere", kinds, (9, 13, 17))
    assert all(m["order"] == "first" for m in runs)
    assert slopes["field"] > NO_HELD_SPHERE_FLOOR, table("sphere", kinds, (9, 13, 17))


NO_HELD_SPHERE_FLOOR = 1.3  # measured 1.42


# ------------------------------------------------------------------------------------------ slow: the fallback


@pytest.mark.slow
def test_every_face_type_on_the_box_is_second_order_off_the_flux_rows():
    """xmin held, xmax and zmin flux, ymin and zmax convective, ymax radiating: the non-held faces meet at
    edges and the second moments' CG stalls there; the weights then take the second moments off the flux
    rows (FLUX_ROWS_FALLBACK) rather than the first moments everywhere. The field's max error falls at 1.93
    and its rms at 2.07, the flows at 2.0 to 2.1 (the radiating ymax's at 0.70, its errors 2e-5 of the
    flows; zmin's flux exact). Asserted: the field > 1.8, rms > 1.9. With the first moments everywhere
    (before): max 2.58e-3, 1.27e-3, 7.75e-4 (1.73), rms 1.07.

    Measured:

    box (xmin dirichlet, xmax flux, ymin convection, ymax radiation, zmin flux, zmax convection):
    n = 9 (N 729, second, 9.5 s): max 0.00215, rms 0.000458; xmin 0.00321, xmax 0.000186, ymin 0.0011, ymax
        2.37e-05, zmin 5.55e-17, zmax 0.00137
    n = 13 (N 2197, second, 27.7 s): max 0.000997, rms 0.000198; xmin 0.00139, xmax 8.24e-05, ymin 0.00047, ymax
        2e-05, zmin 5.55e-17, zmax 0.0006
    n = 17 (N 4913, second, 76.8 s): max 0.000565, rms 0.000109; xmin 0.000767, xmax 4.64e-05, ymin 0.000258, ymax
        1.44e-05, zmin 5.55e-17, zmax 0.000334
    slopes: field 1.93, rms 2.07, xmin 2.06, xmax 2.00, ymin 2.09, ymax 0.70, zmin 0.00, zmax 2.04
    """
    kinds = ("dirichlet", "flux", "convection", "radiation", "flux", "convection")
    runs, slopes = study("box", kinds, (9, 13, 17))
    assert all(m["order"] == "second" for m in runs)
    assert slopes["field"] > 1.8 and slopes["rms"] > 1.9, table("box", kinds, (9, 13, 17))


@pytest.mark.slow
def test_the_cylinder_with_a_flux_top_and_a_convective_side_does_not_converge():
    """Bottom held, top flux, side convective (the non-held top and side meet at the top rim): at n = 13
    and 17 the second moments' CG stalls and the weights take them off the flux rows (FLUX_ROWS_FALLBACK;
    at n = 9 they are met everywhere), and the max error goes UP from n = 9 to 13, 2.2 times, then falls at
    about 1.9 between the two fallback levels: no order over the three (slope -0.44, rms 0.90). With the
    first moments everywhere at 13 and 17 (before): 4.72e-3, 2.89e-3. Asserted: the max error under 3e-3
    at every level and 1.5 between n = 13 and 17; the 1.8 asked is not reached over the three.

    Measured:

    cylinder (bottom dirichlet, top flux, side convection):
    n = 9 (N 576, second, 3.9 s): max 0.00132, rms 0.000633; bottom 0.00648, top 2.22e-16, side 0.00019
    n = 13 (N 1729, second, 22.7 s): max 0.00284, rms 0.000582; bottom 0.00216, top 2.22e-16, side 0.000625
    n = 17 (N 3859, second, 59.7 s): max 0.00166, rms 0.000328; bottom 0.00123, top 2.22e-16, side 0.000338
    slopes: field -0.44, rms 0.90, bottom 2.42, top -0.00, side -0.97
    """
    kinds = ("dirichlet", "flux", "convection")
    runs, slopes = study("cylinder", kinds, (9, 13, 17))
    assert all(m["order"] == "second" for m in runs), table("cylinder", kinds, (9, 13, 17))
    assert max(m["max"] for m in runs) < 3e-3, table("cylinder", kinds, (9, 13, 17))
    _, late = study("cylinder", kinds, (13, 17))
    assert late["field"] > 1.5, table("cylinder", kinds, (13, 17))


@pytest.mark.slow
def test_the_cylinder_with_held_caps_and_a_convective_side_is_second_order():
    """Caps held, side convective, n = 9, 13, 17 (the second moments met; n = 17 near MAXITER): field and
    flows at or above 1.9.

    Measured:

    cylinder (bottom dirichlet, top dirichlet, side convection):
    n = 9 (N 576, second, 0.4 s): max 0.00165, rms 0.000802; bottom 0.0141, top 0.00918, side 0.00139
    n = 13 (N 1729, second, 4.5 s): max 0.00078, rms 0.000378; bottom 0.00598, top 0.00375, side 0.000562
    n = 17 (N 3859, second, 54.5 s): max 0.000427, rms 0.000212; bottom 0.00328, top 0.00201, side 0.0003
    slopes: field 1.94, rms 1.92, bottom 2.10, top 2.19, side 2.22
    """
    kinds = ("dirichlet", "dirichlet", "convection")
    runs, slopes = study("cylinder", kinds, (9, 13, 17))
    assert all(m["order"] == "second" for m in runs)
    assert min(slopes["field"], slopes["bottom"], slopes["top"], slopes["side"]) > 1.85, table(
        "cylinder", kinds, (9, 13, 17)
    )


@pytest.mark.slow
def test_the_sphere_with_a_convective_hemisphere_loses_its_order_at_the_fallback():
    """North held, south convective: the second moments are met at n = 9 and 13 (max error slope 1.74
    between them), not at n = 17, where the weights take the second moments off the flux rows
    (FLUX_ROWS_FALLBACK): the max error 1.7e-3 there, above n = 13's 1.03e-3 (with the first moments
    everywhere, before: 1.22e-2), the flows at 1.90 and 2.14. Asserted: the slope 9 -> 13 above 1.7
    (measured 1.74, under the 1.8 asked), the error at 17 under 2 times that at 13 and the flows above 1.8:
    a finding, not a goal.

    Measured:

    sphere (north dirichlet, south convection):
    n = 9 (N 366, second, 2.4 s): max 0.00209, rms 0.000673; north 0.0151, south 0.013
    n = 13 (N 1187, second, 6.3 s): max 0.00103, rms 0.000345; north 0.00939, south 0.00519
    n = 17 (N 2531, second, 31.8 s): max 0.0017, rms 0.000313; north 0.0039, south 0.00297
    slopes: field 0.39, rms 1.14, north 1.90, south 2.14
    """
    kinds = ("dirichlet", "convection")
    runs, slopes = study("sphere", kinds, (9, 13, 17))
    assert all(m["order"] == "second" for m in runs), table("sphere", kinds, (9, 13, 17))
    _, early = study("sphere", kinds, (9, 13))
    assert early["field"] > 1.7, table("sphere", kinds, (9, 13))
    assert runs[2]["max"] < 2 * runs[1]["max"], table("sphere", kinds, (9, 13, 17))
    assert min(slopes["north"], slopes["south"]) > 1.8, table("sphere", kinds, (9, 13, 17))


@pytest.mark.slow
def test_every_face_type_on_the_bracket_is_second_order_in_rms():
    """The bracket with its hole held, bottom and top convective, front and xplus radiating, back and xmin
    flux, n = 16, 21, 26: the second moments stall where the non-held faces meet and the weights take them
    off the flux rows (FLUX_ROWS_FALLBACK): max error 5.1e-4, 2.7e-4, 2.5e-4 (slope 1.47), rms slope 2.12,
    the flows 1.7 to 3.8 but the hole's reaction at 0.38 and xplus's at 0.83. With the first moments
    everywhere (before): max 8.4e-4, 7.6e-4, 7.4e-4 (0.26), rms 0.44. Asserted: rms > 1.9, the max error
    under 6e-4 and falling (> 1.2); the 1.8 asked is not reached in the max error or the hole's flow.

    Measured:

    bracket (hole dirichlet, bottom convection, front radiation, back flux, xmin flux, top convection, xplus
        radiation):
    n = 16 (N 1072, second, 10.2 s): max 0.000512, rms 0.00011; hole 0.000155, bottom 0.000149, front 0.000109,
        back 7.1e-06, xmin 1.19e-05, top 0.000102, xplus 3.09e-05
    n = 21 (N 2314, second, 27.8 s): max 0.000266, rms 5.64e-05; hole 8.23e-05, bottom 6.05e-05, front 6.68e-05,
        back 6.58e-06, xmin 6.19e-06, top 3.82e-05, xplus 4.27e-05
    n = 26 (N 4216, second, 67.5 s): max 0.000247, rms 3.74e-05; hole 0.000133, bottom 6.57e-05, front 3.44e-05,
        back 1.25e-06, xmin 1.84e-07, top 1.45e-05, xplus 1.92e-05
    slopes: field 1.47, rms 2.12, hole 0.38, bottom 1.68, front 2.24, back 3.26, xmin 7.88, top 3.79, xplus 0.83
    """
    kinds = ("dirichlet", "convection", "radiation", "flux", "flux", "convection", "radiation")
    runs, slopes = study("bracket", kinds, (16, 21, 26))
    assert all(m["order"] == "second" for m in runs)
    assert max(m["max"] for m in runs) < 6e-4, table("bracket", kinds, (16, 21, 26))
    assert slopes["field"] > 1.2 and slopes["rms"] > 1.9, table("bracket", kinds, (16, 21, 26))


# ------------------------------------------------------------------------------------------ the tables


FAST = (
    [(p, held(p), LEVELS[p]) for p in LEVELS]
    + list(ONE_FREE.values())
    + [("sphere", ("dirichlet", kind), (9, 13)) for kind in ("flux", "convection", "radiation")]
    + [
        ("bracket", ("convection",) + ("dirichlet",) * 6, (16, 21, 26)),
        ("box", ("convection",) * 6, (9, 13, 17)),
        ("sphere", ("convection", "radiation"), (9, 13, 17)),
    ]
)
SLOW = [
    ("box", ("dirichlet", "flux", "convection", "radiation", "flux", "convection"), (9, 13, 17)),
    ("cylinder", ("dirichlet", "flux", "convection"), (9, 13, 17)),
    ("cylinder", ("dirichlet", "dirichlet", "convection"), (9, 13, 17)),
    ("sphere", ("dirichlet", "convection"), (9, 13, 17)),
    ("bracket", ("dirichlet", "convection", "radiation", "flux", "flux", "convection", "radiation"), (16, 21, 26)),
]

if __name__ == "__main__":
    import logging
    import sys

    logging.getLogger("cpsph").setLevel(logging.ERROR)
    for config in SLOW if "slow" in sys.argv[1:] else FAST:
        print(table(*config), flush=True)
