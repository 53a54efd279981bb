"""The class-stencil path against the general per-pair path: same numbers to round-off on every box case."""

import json
import subprocess
import sys
import tomllib

import numpy as np
import pytest

import cpsph
from cpsph.discretise.particles import make_particles
from cpsph.errors import CaseError
from cpsph.problem.case import from_dict
from cpsph.problem.expr import parse
from cpsph.solve.explicit import predictor_corrector
from cpsph.system import make_system
from cpsph.system.general import System, build_system
from cpsph.system.stencil import StencilSystem, build_stencil_system
from cpsph.tools.bench import KEYS

RTOL = 1e-12
BOX_CASES = ["dirichlet-constant", "dirichlet-variable", "neumann-cube", "fgm"]
METHODS = {
    "sph": dict(method="sph"),
    "fo-ssph": dict(method="fo-ssph"),
    "cpsph-consistent": dict(method="cpsph", upwind="consistent"),
    "cpsph-literal": dict(method="cpsph", upwind="literal"),
    "taylor2": dict(method="taylor2"),
    "taylor4": dict(method="taylor4"),
}

# mixed signs of grad k on every axis, Dirichlet and Neumann faces, an anisotropic box with one short axis
# (9 particles along y: one class per particle there, no interior rows)
MIXED = """
name = "mixed"
[domain]
shape = "box"
lower = [0.0, 0.0, 0.0]
upper = [1.0, 0.5, 0.875]
[particles]
spacing = 0.0625
[material]
rho = "1.5"
c = "2 + sin(z)"
k = "2 + x - y + 0.5*z - 0.8*x*z"
[source]
f = "1 + x*y*t"
[initial]
T = "1 + sin(3*x)*cos(2*y) + z*z"
[boundary.default]
type = "dirichlet"
T = "1 + sin(3*x)*cos(2*y) + z*z + t"
[boundary.xmin]
type = "neumann"
[boundary.ymax]
type = "neumann"
[boundary.zmin]
type = "neumann"
[run]
dt = 1e-4
t_end = 1e-3
"""


def _pair(case):
    particles = make_particles(case)
    return particles, build_system(case, particles), build_stencil_system(case, particles)


def _rel(a, b):
    return np.max(np.abs(a - b)) / np.max(np.abs(a))


def _steps(system, T, dt, k):
    T = system.apply_dirichlet(T.copy(), 0.0)
    advance = predictor_corrector(system)
    for m in range(k):
        advance(T, m * dt, dt)
    return T


def _check(case, steps=4, dt=1e-4):
    particles, general, stencil = _pair(case)
    x = particles.x
    assert stencil.neighbours.mean == pytest.approx(general.neighbours.mean, rel=1e-15)
    np.testing.assert_array_equal(stencil.free, general.free)
    rng = np.random.default_rng(1)
    T0 = case.T0.fn(x[:, 0], x[:, 1], x[:, 2])
    for T in (T0, rng.standard_normal(len(x)), 1.0 + np.sin(7 * x[:, 0]) * x[:, 1] - x[:, 2] ** 2):
        for t in (0.0, 0.37):
            a = general.rhs(T, t, np.empty(len(x)))
            b = stencil.rhs(T, t, np.empty(len(x)))
            if np.max(np.abs(a)) > 0:
                assert _rel(a, b) < RTOL
            else:
                assert np.max(np.abs(b)) == 0.0
    start = T0 + 0.1 * np.cos(3 * x[:, 0] + x[:, 1]) * np.sin(2 * x[:, 2])
    a, b = _steps(general, start, dt, steps), _steps(stencil, start, dt, steps)
    assert _rel(a, b) < RTOL
    # the operator without source and with Dirichlet particles held at zero (spectra, dt = "auto")
    v = rng.standard_normal(len(x))
    assert _rel(general.homogeneous(v, np.empty(len(x))), stencil.homogeneous(v, np.empty(len(x)))) < RTOL


@pytest.mark.parametrize("method", list(METHODS))
@pytest.mark.parametrize("name", BOX_CASES)
def test_stencil_equals_general_on_box_cases(name, method):
    _check(cpsph.load_case(name, n=15, **METHODS[method]))


@pytest.mark.parametrize("name", ["neumann-cube", "fgm", "dirichlet-variable"])
def test_stencil_equals_general_at_17(name):
    _check(cpsph.load_case(name, n=17))


@pytest.mark.parametrize("method", list(METHODS))
def test_stencil_equals_general_mixed_signs_faces_and_short_axis(method):
    case = from_dict(tomllib.loads(MIXED)).replace(**METHODS[method])
    assert make_particles(case).lattice_shape == (17, 9, 15)
    _check(case)


@pytest.mark.parametrize("method", ["fo-ssph", "cpsph-consistent", "cpsph-literal", "taylor4"])
def test_stencil_equals_general_all_axes_long(method):
    """Every axis longer than 4R + 1 = 13, all three different: x-frame blocks, the transposed frame's
    blocks and y-ends, and the z frame of the x-y edges (:func:`cpsph.system.stencil.layout._edge_frame`) all run."""
    case = from_dict(tomllib.loads(MIXED.replace("upper = [1.0, 0.5, 0.875]", "upper = [1.0, 1.125, 0.875]")))
    case = case.replace(**METHODS[method])
    assert make_particles(case).lattice_shape == (17, 19, 15)
    system = build_stencil_system(case, make_particles(case))
    if method != "taylor4":
        assert system.geo["frame_z"] is not None and len(system.geo["blocks_z"]) == 144
    _check(case)


def test_convection_columns_fold_when_grad_k_keeps_one_direction():
    """k linear (grad k constant) with a varying rho c: a = grad k / (rho c) keeps one direction, and the three
    upwind columns fold into one (:func:`cpsph.system.stencil.tables._fold_columns`); with mixed signs they stay
    apart."""
    case = cpsph.load_case("dirichlet-variable", n=17).replace(c=parse("2 + sin(z)"))
    particles, _, stencil = _pair(case)
    assert stencil.tables["Wc"].shape[3] == 1 and stencil.coef.shape == (1, stencil.N)
    np.testing.assert_allclose(stencil.coef[0], 1.0 / (2 + np.sin(particles.x[:, 2])), rtol=1e-15)
    _check(case)
    mixed = build_stencil_system(from_dict(tomllib.loads(MIXED)), make_particles(from_dict(tomllib.loads(MIXED))))
    assert mixed.tables["Wc"].shape[3] == 4  # a_x > 0, a_y < 0 and a_z of both signs: not one direction


def _unfold(entries, ncomp):
    """{offset: weights} from (P, M, weights, signs) pair lists and (d, None, weights, None) plane lists."""
    out = {}
    for P, M, w, signs in entries:
        for i in range(len(P)):
            for d, sign in ((P[i], 1.0), (M[i], -1.0)) if M is not None else ((P[i], 1.0),):
                v = out.setdefault(int(d), np.zeros(ncomp))
                v += w[i] if signs is None or M is None else w[i] * np.where(signs, sign, 1.0)
    return out


@pytest.mark.parametrize("method", ["fo-ssph", "cpsph-consistent"])
def test_blocks_sum_mirror_pairs_on_every_boundary_class(method):
    """Every block sweeps along an axis on which its class is interior, so its weights pair with their mirror
    image across that axis (:func:`cpsph.system.stencil.tables._mirror`): every class a block of the three
    frames uses passes the symmetry check (none falls back to the lists), and the gradient's pairs and plane
    offsets, and the divergence's per-component lists, give back the class's weight on every offset (odd along
    the axis, even across it)."""
    case = cpsph.load_case("dirichlet-variable", n=17, **METHODS[method])
    _, _, stencil = _pair(case)
    g, tb = stencil.geo, stencil.tables
    interior = int(g["interior"])
    for key, bg, tab in (("blocks", "bgeo", "tab"), ("blocks_t", "bgeo_t", "tab_t"), ("blocks_z", "bgeo_z", "tab_z")):
        t, dv, geom = tb[tab].gradient, tb[tab].divergence, g[bg][0]
        axis, o1, o2 = int(geom["axis"]), int(geom["side0"]), int(geom["side1"])
        used = {(int(cb), int(ca)) for _, _, ca, cb, *_ in g[key].astype(np.int64) if not ca == cb == interior}
        assert used and all(t.mirror_ok[cb, ca] == 1 for cb, ca in used)
        assert dv.mirror_ok is t.mirror_ok
        for cb, ca in used:
            n = int(t.grad_n[cb, ca])
            listed = {int(d): w for d, w in zip(t.grad_d[cb, ca][:n], t.grad_w[cb, ca][:n], strict=True)}
            order = [axis, o1, o2]  # the mirror tables' columns
            odd = np.array([True, False, False])
            np_, ns = int(t.mirror_n[cb, ca]), int(t.plane_n[cb, ca])
            pairs = (t.mirror_p[cb, ca][:np_], t.mirror_m[cb, ca][:np_], t.mirror_w[cb, ca][:np_], odd)
            plane = (t.plane_d[cb, ca][:ns], None, np.column_stack([np.zeros(ns), t.plane_w[cb, ca][:ns]]), None)
            got = _unfold([pairs, plane], 3)
            na, div = int(dv.axis_n[cb, ca]), {}
            axis_pairs = (dv.axis_p[cb, ca][:na], dv.axis_m[cb, ca][:na], dv.axis_w[cb, ca][:na, None], odd[:1])
            div[axis] = _unfold([axis_pairs], 1)
            for k, c in enumerate((o1, o2)):
                ny_, nz_ = int(dv.side_n[cb, ca, k]), int(dv.side_plane_n[cb, ca, k])
                sym = (
                    dv.side_p[cb, ca, k][:ny_],
                    dv.side_m[cb, ca, k][:ny_],
                    dv.side_w[cb, ca, k][:ny_, None],
                    odd[1:2],
                )
                side_plane = (dv.side_plane_d[cb, ca, k][:nz_], None, dv.side_plane_w[cb, ca, k][:nz_, None], None)
                div[c] = _unfold([sym, side_plane], 1)
            scale = np.abs(t.grad_w[cb, ca][:n]).max(axis=0)
            centre = int(geom["cen"])
            for d in set(listed) | set(got):
                want = listed.get(d, np.zeros(3))
                if d == centre:
                    continue  # padding entries
                have = got.get(d, np.zeros(3))[np.argsort(order)]
                np.testing.assert_allclose(have, want, rtol=0, atol=1e-12 * scale.max())
                for c in range(3):
                    assert abs(div[c].get(d, np.zeros(1))[0] - want[c]) <= 1e-12 * scale[c]
    _check(case)


@pytest.mark.parametrize("method", ["cpsph-consistent", "sph"])
def test_dirichlet_rows_are_zero_and_skipped(method):
    """F is 0 on the Dirichlet rows on both paths; the stencil path skips the blocks that hold only
    Dirichlet particles (and never one that holds a free particle)."""
    case = from_dict(tomllib.loads(MIXED.replace("upper = [1.0, 0.5, 0.875]", "upper = [1.0, 1.125, 0.875]")))
    particles, general, stencil = _pair(case.replace(**METHODS[method]))
    T = 1.0 + np.sin(3 * particles.x[:, 0]) * particles.x[:, 1]
    for system in (general, stencil):
        F = system.rhs(T, 0.2, np.full(system.N, np.nan))
        assert np.all(F[~system.free] == 0.0) and np.all(np.isfinite(F[system.free]))
        assert np.any(F[system.free] != 0.0)
    g = stencil.geo
    skipped = 0
    for key, bg in (("blocks", "bgeo"), ("blocks_t", "bgeo_t"), ("blocks_z", "bgeo_z")):
        m_r, lrs, lis = (int(g[bg][0][name]) for name in ("row_len", "out_row", "out_step"))
        for _, nr, *_, lb, dead in g[key].astype(np.int64):
            idx = lb + np.arange(nr)[:, None] * lrs + np.arange(m_r)[None, :] * lis
            assert dead == (not stencil.free[idx].any())
            skipped += dead
    assert skipped > 0
    lat, live = g["corners"].lat, g["corners"].live
    np.testing.assert_array_equal(lat[live], lat[stencil.free[lat]])


def test_lattice_volume_option():
    _check(cpsph.load_case("dirichlet-variable", n=15).replace(volume="lattice"))


def test_auto_takes_the_stencil_path_on_lattices_only():
    big = cpsph.load_case("neumann-cube", n=13)
    assert isinstance(make_system(big, make_particles(big)), StencilSystem)
    small = cpsph.load_case("neumann-cube", n=11)
    assert isinstance(make_system(small, make_particles(small)), System)
    jittered = cpsph.load_case("neumann-cube", n=15, jitter=0.1)
    assert isinstance(make_system(jittered, make_particles(jittered)), System)
    general = cpsph.load_case("neumann-cube", n=15, path="general")
    assert isinstance(make_system(general, make_particles(general)), System)
    with pytest.raises(CaseError, match="run.path"):
        case = cpsph.load_case("neumann-cube", n=15, jitter=0.1, path="stencil")
        make_system(case, make_particles(case))


def test_run_by_both_paths_agrees():
    a = cpsph.run(cpsph.load_case("fgm", n=15, path="general", dt=1e-4, t_end=1e-3, outputs=(1e-3,)))
    b = cpsph.run(cpsph.load_case("fgm", n=15, path="stencil", dt=1e-4, t_end=1e-3, outputs=(1e-3,)))
    assert a.steps == b.steps == 10
    assert _rel(a.fields[-1], b.fields[-1]) < RTOL
    assert a.neighbours_mean == pytest.approx(b.neighbours_mean)


def test_bench_smoke_json():
    proc = subprocess.run(
        [
            sys.executable,
            "-m",
            "cpsph",
            "bench",
            "--n",
            "15",
            "--steps",
            "2",
            "--json",
            "--triad-elements",
            "1000000",
        ],
        capture_output=True,
        text=True,
        timeout=300,
    )
    assert proc.returncode == 0, proc.stderr
    rows = [json.loads(line) for line in proc.stdout.strip().splitlines()]
    assert {r["path"] for r in rows} == {"stencil", "general"}
    for r in rows:
        assert set(KEYS) <= set(r)
        assert r["n"] == 15 and r["particles"] == 15**3 and r["finite"]
        assert r["bytes_per_step"] > 0 and r["triad_gbs"] > 0


@pytest.mark.parametrize("nrows", [1, 3, 4, 6])
@pytest.mark.parametrize("n", [29, 274, 594, 1000])
def test_accumulator_rows_are_whole_lines_with_slack_and_apart(n, nrows):
    """The sweeps' per-thread accumulator rows (:func:`cpsph.system.stencil.layout._scratch`): each starts on a
    cache line, is whole lines with at least one line of slack beyond the n entries a sweep uses (so two threads never
    share a line), and the starts of a thread's rows lie >= min(1 KiB, 4 KiB / nrows rounded to lines) apart
    modulo 4 KiB (no 4K aliasing between the rows one sweep stores to)."""
    from cpsph.system.stencil import _scratch

    a = _scratch(2, nrows, n)
    m = a.shape[2]
    assert a.shape[:2] == (2, nrows) and a.flags.c_contiguous and not a.any()
    assert a.ctypes.data % 64 == 0 and (m * 8) % 64 == 0 and m >= n + 8
    apart = min(1024, 4096 // nrows // 64 * 64)
    for c in range(1, nrows):
        d = (c * m * 8) % 4096
        assert min(d, 4096 - d) >= apart
