"""MPI: mpiexec as a subprocess with a timeout; the same fields as one process; decomposition invariants."""

import json
import os
import shutil
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

import cpsph
from cpsph.discretise import operators as op
from cpsph.discretise.kernels import SUPPORT
from cpsph.discretise.particles import make_particles
from cpsph.runner.parallel import local_layout, rcb

pytestmark = pytest.mark.mpi
HERE = Path(__file__).parent
MPIEXEC = shutil.which("mpiexec", path=str(Path(sys.executable).parent)) or shutil.which("mpiexec")
needs_mpi = pytest.mark.skipif(MPIEXEC is None, reason="no mpiexec (make test installs mpi4py and mpich)")
CASES = [
    ("dirichlet-constant", 11),
    ("dirichlet-variable", 11),
    ("neumann-cube", 11),
    ("cylinder-mixed", 11),
    ("fgm", 11),
]


def mpiexec(ranks, *args, timeout=180, env=None):
    return subprocess.run(
        [MPIEXEC, "-n", str(ranks), *map(str, args)],
        capture_output=True,
        text=True,
        timeout=timeout,
        env={**os.environ, **(env or {})},
    )


@pytest.mark.parametrize("parts", [2, 3, 5])
@pytest.mark.parametrize("name", ["dirichlet-constant", "cylinder-mixed"])
def test_decomposition_owns_once_and_halo_is_exactly_the_off_rank_neighbours(name, parts):
    p = make_particles(cpsph.load_case(name, n=11))
    radius = SUPPORT * 1.1 * p.d0
    part = rcb(p.x, parts)
    counts = np.bincount(part, minlength=parts)
    assert counts.sum() == p.N and counts.max() - counts.min() <= 1  # balanced by count
    nb = op.find_neighbours(p.x, radius)
    owned_total = np.zeros(p.N, dtype=int)
    for rank in range(parts):
        lay = local_layout(p.x, part, rank, radius)
        owned_total[lay.owned] += 1
        rows = lay.owned
        expected = set()
        for i in rows:
            js = nb.indices[nb.indptr[i] : nb.indptr[i + 1]]
            expected.update(js[part[js] != rank].tolist())
            # the local rows hold the same neighbours, in the same (global) order
            local_js = lay.local[
                lay.neighbours.indices[
                    lay.neighbours.indptr[np.searchsorted(rows, i)] : lay.neighbours.indptr[
                        np.searchsorted(rows, i) + 1
                    ]
                ]
            ]
            np.testing.assert_array_equal(local_js, js)
        assert set(lay.halo.tolist()) == expected
    np.testing.assert_array_equal(owned_total, 1)


CURVED_FLUX_CASE = """
name = "curved-flux"
[domain]
shape = "union"
[domain.parts.ball]
shape = "sphere"
centre = [0.0, 0.0, 0.0]
radius = 1.0
[particles]
n = 7
[material]
k = "1 + 0.2*z"
[initial]
T = "300 + 10*x"
[boundary.band]
where = "z > 0.2"
type = "convection"
h = "20"
T_inf = "290"
[boundary.default]
type = "neumann"
"""


def curved_flux_case(tmp_path, method, run=""):
    case = tmp_path / "curved-flux.toml"
    case.write_text(CURVED_FLUX_CASE + run)
    return cpsph.load_case(str(case), method=method)


def rank_systems(case, parts):
    """One process's system and each of ``parts`` ranks' (their layouts, built here without MPI: the halo's
    volumes, all a rank's build exchanges, copied from one process's)."""
    from cpsph.system import make_system

    p = make_particles(case)
    serial = make_system(case, p)
    radius = SUPPORT * case.h_factor * p.d0
    V = 1.0 / op.number_density(serial.indptr, serial.indices.astype(np.int64), p.x, case.h_factor * p.d0)
    part = rcb(p.x, parts)
    ranks = []
    for rank in range(parts):
        lay = local_layout(p.x, part, rank, radius)

        def exchange(a, lay=lay):
            a[lay.n_rows :] = V[lay.halo]

        ranks.append((lay, make_system(case, p, lay, exchange)))
    return serial, ranks


def map_entries(system, local):
    """The flux map as {(global row, patch number): value}."""
    Z = system.flux_matrix.tocoo()
    return dict(zip(zip(local[Z.row].tolist(), system.flux.sel[Z.col].tolist()), Z.data.tolist()))


@pytest.mark.parametrize("method, parts", [("taylor2", 2), ("taylor2", 3), ("taylor4", 5)])
def test_each_rank_builds_the_rows_of_the_one_process_flux_map(tmp_path, method, parts):
    """The one-pass flux map on a curved flux face (a convective band on a sphere): row i takes the band's
    patch nearest to it, ties to the lowest patch number. Every rank, holding its halo's flux patches after
    its own, gives its rows the one process's entries, bit for bit, and the ranks together all of them."""
    serial, ranks = rank_systems(curved_flux_case(tmp_path, method), parts)
    want = map_entries(serial, np.arange(serial.N))
    assert sum(1 for r, c in want if serial.flux.rows[np.searchsorted(serial.flux.sel, c)] != r) > 20
    got = {}
    for lay, system in ranks:
        mine = map_entries(system, lay.local)
        assert all(lay.part[r] == lay.rank for r, _ in mine)
        got.update(mine)
    assert got == want


# by default one variable-k box on 2 ranks and the cylinder's rings on 3 (20 s each on a loaded 2-core machine);
# every case on 2 and 3 ranks under `slow` (make test-all)
DEFAULT_MPI = {("dirichlet-variable", 2), ("cylinder-mixed", 3)}


@needs_mpi
@pytest.mark.parametrize(
    "name, n, ranks",
    [
        (name, n, ranks) if (name, ranks) in DEFAULT_MPI else pytest.param(name, n, ranks, marks=pytest.mark.slow)
        for name, n in CASES
        for ranks in (2, 3)
    ],
)
def test_fields_equal_serial(tmp_path, name, n, ranks):
    serial, parallel = tmp_path / "serial.npz", tmp_path / "parallel.npz"
    subprocess.run([sys.executable, *map(str, [HERE / "mpi_driver.py", serial, name, n, 30])], check=True, timeout=180)
    proc = mpiexec(ranks, sys.executable, HERE / "mpi_driver.py", parallel, name, n, 30)
    assert proc.returncode == 0, proc.stderr
    a, b = np.load(serial), np.load(parallel)
    np.testing.assert_array_equal(a["x"], b["x"])
    np.testing.assert_allclose(b["T"], a["T"], rtol=1e-12, atol=1e-12 * np.abs(a["T"]).max())
    np.testing.assert_allclose(b["e2"], a["e2"], rtol=1e-12)


@needs_mpi
@pytest.mark.parametrize(
    "method", ["taylor2", *(pytest.param(m, marks=pytest.mark.slow) for m in ("sph", "fo-ssph", "taylor4"))]
)
def test_one_pass_and_fo_ssph_equal_serial(tmp_path, method):
    serial, parallel = tmp_path / f"s-{method}.npz", tmp_path / f"p-{method}.npz"
    subprocess.run(
        [sys.executable, *map(str, [HERE / "mpi_driver.py", serial, "fgm", 11, 20, method])],
        check=True,
        timeout=180,
    )
    proc = mpiexec(2, sys.executable, HERE / "mpi_driver.py", parallel, "fgm", 11, 20, method)
    assert proc.returncode == 0, proc.stderr
    np.testing.assert_allclose(np.load(parallel)["T"], np.load(serial)["T"], rtol=1e-12, atol=1e-12)


FLUX_CASE = """
name = "flux-regions"
[domain]
shape = "box"
[particles]
n = 11
[material]
k = "1 + 0.5*z"
[initial]
T = "300 + 10*x"
[boundary.hot]
faces = ["xmin"]
type = "dirichlet"
T = "320"
[boundary.band]
where = "nx > 0.5 and z < 0.5"
type = "convection"
h = "20"
T_inf = "290"
emissivity = "0.8"
T_amb = "280"
[boundary.lid]
faces = ["zmax"]
type = "flux"
q = "50*y"
[boundary.default]
type = "neumann"
"""


@needs_mpi
@pytest.mark.parametrize("method", ["cpsph", "taylor2"])
def test_flux_regions_equal_serial(tmp_path, method):
    """Flux, convective and radiating regions (a where on position and normal) under 2 ranks: the same
    field and the same heat flows as one process."""
    assert_equal_serial(tmp_path, "flux-regions", FLUX_CASE, method)


BLEND = "[run]\nsigma = 0.3\n"


@needs_mpi
@pytest.mark.parametrize(
    "method, ranks, run",
    [
        ("taylor2", 2, ""),
        ("taylor2", 3, ""),
        *(
            pytest.param(*p, marks=pytest.mark.slow)
            for p in [("taylor4", 3, ""), ("cpsph", 3, BLEND), ("cpsph", 2, "")]
        ),
    ],
)
def test_curved_flux_face_equals_serial(tmp_path, method, ranks, run):
    """A convective band on a sphere (its normal varies along the face), the rest insulated. The one-pass
    flux maps (taylor2, taylor4, the blend's compact Laplacian) give each row near the band the band's
    nearest patch, for the rows beside the band another particle's, and near a rank's boundary one in the
    halo (docs/parallel.md). The same field and flows as one process, to 1e-12 (before the halo's flux
    patches went to the rank: 3 of 179 values off by up to 7e-6, the flows by up to 12 W of 1,130)."""
    text = CURVED_FLUX_CASE + run
    assert_equal_serial(tmp_path, "curved-flux", text, method, n=7, ranks=ranks, flows_rtol=1e-12)


def assert_equal_serial(
    tmp_path, name: str, text: str, method: str, n: int = 11, steps: int = 20, ranks: int = 2, flows_rtol=1e-9
):
    """Case file ``text`` run in one process and on ``ranks`` ranks: the same field (1e-12) and heat flows
    (``flows_rtol``, of the largest flow)."""
    case = tmp_path / f"{name}.toml"
    case.write_text(text)
    serial, parallel = tmp_path / "s.npz", tmp_path / "p.npz"
    subprocess.run(
        [sys.executable, *map(str, [HERE / "mpi_driver.py", serial, case, n, steps, method])], check=True, timeout=180
    )
    proc = mpiexec(ranks, sys.executable, HERE / "mpi_driver.py", parallel, case, n, steps, method)
    assert proc.returncode == 0, proc.stderr
    a, b = np.load(serial), np.load(parallel)
    np.testing.assert_allclose(b["T"], a["T"], rtol=1e-12, atol=1e-12 * np.abs(a["T"]).max())
    scale = np.abs(a["flows"]).max()
    np.testing.assert_allclose(b["flows"], a["flows"], rtol=flows_rtol, atol=flows_rtol * scale)


@needs_mpi
def test_cli_summary_matches_serial():
    args = ["run", "dirichlet-variable", "--n", 11, "--t-end", 0.05, "--json", "--quiet"]
    serial = subprocess.run(
        [sys.executable, "-m", "cpsph", *map(str, args)], capture_output=True, text=True, timeout=120
    )
    proc = mpiexec(2, sys.executable, "-m", "cpsph", *args)
    assert proc.returncode == 0, proc.stderr
    lines = [ln for ln in proc.stdout.splitlines() if ln.startswith("{")]
    assert len(lines) == 1  # rank 0 prints, once
    a, b = json.loads(serial.stdout.splitlines()[-1]), json.loads(lines[0])
    assert a["particles"] == b["particles"] and a["steps"] == b["steps"]
    for oa, ob in zip(a["outputs"], b["outputs"]):
        for key in ("e2", "max_abs_error", "centre_error"):
            assert ob[key] == pytest.approx(oa[key], rel=1e-12)


@needs_mpi
def test_bad_input_under_mpi_is_one_line_and_exit_2():
    proc = mpiexec(2, sys.executable, "-m", "cpsph", "run", "dirichlet-constant", "--n", 3, timeout=60)
    assert proc.returncode == 2
    lines = [ln for ln in proc.stderr.splitlines() if ln.strip()]
    assert lines == [lines[0]] and lines[0].startswith("cpsph: error: particles.n")


@needs_mpi
def test_failing_rank_ends_the_job():
    # rank 1 raises during the decomposition (injected by the tests' driver): every rank ends, no hang
    args = ["run", "dirichlet-constant", "--n", 11, "--t-end", 0.01]
    proc = mpiexec(2, sys.executable, HERE / "fault_driver.py", "--fail-rank", 1, "--", *args, timeout=60)
    assert proc.returncode != 0
    assert "injected failure" in proc.stderr and "Traceback" not in proc.stderr.split("injected failure")[0]


@needs_mpi
def test_memory_guard_refuses_an_mpi_run_at_once():
    # 301^3 on 2 ranks takes the general path (about 6 kB a particle): far more than any machine here
    proc = mpiexec(2, sys.executable, "-m", "cpsph", "run", "dirichlet-constant", "--n", 301, timeout=120)
    assert proc.returncode == 2, proc.stderr
    lines = [ln for ln in proc.stderr.splitlines() if ln.strip()]
    assert len(lines) == 1 and lines[0].startswith("cpsph: error: particles.n:"), proc.stderr
    assert "general path" in lines[0] and "n <=" in lines[0] and "MPI ranks" in lines[0]


CONSERVATIVE_CASE = CURVED_FLUX_CASE.replace(
    "[boundary.default]", '[boundary.cap]\nwhere = "z < -0.5"\ntype = "dirichlet"\nT = "310 + 5*x"\n[boundary.default]'
)


@needs_mpi
@pytest.mark.parametrize("ranks", [2, pytest.param(3, marks=pytest.mark.slow)])  # 3: make test's budget (20 s)
def test_conservative_scheme_equals_serial_on_a_curved_part(tmp_path, ranks):
    """The conservative scheme on a sphere with a convective band and a held cap: each rank keeps its rows of
    the whole set's weights, so the field and the flows (the cap's reaction among them) are one process's to
    1e-12."""
    assert_equal_serial(tmp_path, "conservative", CONSERVATIVE_CASE, "conservative", n=9, ranks=ranks, flows_rtol=1e-12)


CONSERVATIVE_MATERIALS_CASE = CONSERVATIVE_CASE.replace(
    '[material]\nk = "1 + 0.2*z"', '[material]\nk = "1 + 0.2*z"\n[material.core]\nwhere = "x > 0.15"\nk = "20"\nc = "3"'
)


@needs_mpi
@pytest.mark.slow  # 13 s: make test's budget (the conservative scheme's MPI stays fast on the curved part and the box)
def test_conservative_scheme_with_materials_equals_serial(tmp_path):
    """The same sphere with a second material (k 20 where x > 0.15, between the lattice planes): the pairs
    across the interface (cpsph.discretise.crossings) are the whole set's on every rank, the field and the
    flows one process's to 1e-12."""
    assert "[material.core]" in CONSERVATIVE_MATERIALS_CASE
    assert_equal_serial(
        tmp_path, "conservative-materials", CONSERVATIVE_MATERIALS_CASE, "conservative", n=9, ranks=2, flows_rtol=1e-12
    )


BOX_CELLS_CASE = """
name = "box-cells"
[domain]
shape = "box"
lower = [0.0, 0.0, 0.0]
upper = [1.0, 1.0, 1.0]
[particles]
n = 9
[material]
k = "2"
[initial]
T = "300 + 10*x*y"
[boundary.held]
faces = ["xmin", "ymin"]
type = "dirichlet"
T = "310 + 5*z"
[boundary.cooled]
faces = ["xmax"]
type = "convection"
h = "20"
T_inf = "290"
[boundary.default]
type = "neumann"
"""


@needs_mpi
def test_conservative_cells_on_a_box_equal_serial(tmp_path):
    """The conservative scheme's two-point fluxes on a box (cpsph.discretise.cell_fluxes) with two held faces
    meeting at an edge: each rank's rows keep the axis pairs of the whole lattice, and the field and the
    flows (the held faces' reactions, split at the edge by the inner faces' fluxes) are one process's to
    1e-12."""
    assert_equal_serial(tmp_path, "box-cells", BOX_CELLS_CASE, "conservative", n=9, ranks=2, flows_rtol=1e-12)
