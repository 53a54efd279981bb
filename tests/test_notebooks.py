"""Every case notebook executes (nbclient, a python3 kernel) at its smallest size and asserts its numbers;
the paired .ipynb files match their # %% scripts."""

import json
import sys
from pathlib import Path

import pytest

pytestmark = pytest.mark.notebook  # the module executes the notebooks (the pairing checks ride along: same files)

NOTEBOOKS = sorted((Path(__file__).parent.parent / "notebooks").glob("[0-9][0-9]_*.py"))
# figure -> (the number recorded, its bound at the tiny size)
BOUNDS = {
    "01_dirichlet_constant": ("fig03", lambda n: n["e2_finest"][-1] < 0.05 and min(n["orders"].values()) > 0.8),
    "02_dirichlet_variable": ("fig06", lambda n: n["e2_finest"][-1] < 0.01),
    "03_neumann_cube": ("fig09", lambda n: n["e2_finest"][0] < 0.05 and n["orders"]["0.1"] > 1.0),
    "04_cylinder_mixed": ("fig11", lambda n: n["e2"][-1] < 0.05 and n["ring_errors"][-1] < 10.0),
    "05_fgm": ("fig13", lambda n: n["e2"][-1] < 0.05),
    "06_stability": ("stability", lambda n: n["blended_max_real_over_rho"] <= 1e-8 and min(n["growing"].values()) > 0),
    # the most accurate particle run on the Dirichlet cube is a corrected scheme, not the paper's, and it is
    # accurate: a Taylor scheme, or the conservative cells (measured at tiny, n <= 9: conservative/cn, E2
    # 8.8e-4; at quick taylor4/cn n = 31, 1.6e-5); the FEM comparison ran (make test installs the compare extra)
    "07_speed_vs_accuracy": (
        "speed_accuracy",
        lambda n: (
            n["best_particle"]["dirichlet-constant"]["run"].split("/")[0] in ("taylor2", "taylor4", "conservative")
            and n["best_particle"]["dirichlet-constant"]["e2"] < 5e-3
            and n["fem"]
        ),
    ),
    # the bracket wall: cpsph's reported steady flows balance (its defect is spread over the convective regions);
    # FEM Q1 and Q2 agree; cpsph's inside surface flux and coldest inside point near FEM Q2's (measured at tiny:
    # +7.9% and 0.48 K; cpsph's defect there is 0.69 W, 37% of the inside flow); the cold bridge is there
    "08_bracket_wall": (
        "fig16",
        lambda n: (
            n["fem"]
            and n["balance_rel"] < 1e-6
            and abs(n["flows"]["fem_q1"]["inside"] / n["flows"]["fem_q2"]["inside"] - 1) < 0.05
            and abs(n["flows"]["cpsph_surface_flux"]["inside"] / n["flows"]["fem_q2"]["inside"] - 1) < 0.15
            and abs(n["T_min_inside"]["cpsph"] - n["T_min_inside"]["fem_q2"]) < 1.0
            and n["T_min_inside"]["clear_wall"] - n["T_min_inside"]["cpsph"] > 4.0
            # the conservative scheme: no defect, within the fluids' range, its inside flow near FEM Q2's
            # (measured at tiny, 0.02 m: -3.8%, the bar two spacings wide)
            and abs(n["conservative"]["defect_rel"]) < 1e-10
            and -5.0 <= n["conservative"]["T_range"][0] <= n["conservative"]["T_range"][1] <= 20.0
            and abs(n["flows"]["conservative"]["inside"] / n["flows"]["fem_q2"]["inside"] - 1) < 0.05
            # the cells (run.weights = "cells"): no defect, in range, converging from above to FEM Q2's inside
            # flow (measured 1.9681, 1.8912, 1.8649 W at 0.02, 0.01, 0.005 m; Q2 1.8584 at 0.02, 1.8511 at 0.005)
            and all(abs(c["defect_rel"]) < 1e-10 and -5.0 <= c["T_range"][0] <= c["T_range"][1] <= 20.0
                    for c in n["cells"])  # fmt: skip
            and all(a["flows"]["inside"] > b["flows"]["inside"] > 1.85 for a, b in zip(n["cells"], n["cells"][1:]))
            and abs(n["cells"][-1]["flows"]["inside"] / n["flows"]["fem_q2"]["inside"] - 1) < 0.03
        ),
    ),
    # the heat sink read from its STL file: cpsph's reported steady flows balance; FEM P1 and P2 agree and their
    # convective mean is the exact T_inf + P / (h A); cpsph's reported flows split the 10 W between the fins and the
    # plate as FEM P2 does (measured at tiny: 0.07%); its surface fluxes and hottest point near FEM P2's (measured at
    # tiny: the convective surface fluxes 8.6% short of FEM's, the hottest point 3.57 K colder; its defect -0.86 W)
    "09_heat_sink": (
        "fig19",
        lambda n: (
            n["fem"]
            and n["balance_rel"] < 1e-6
            and abs(n["T_max"]["fem_p1"] - n["T_max"]["fem_p2"]) < 0.1
            and abs(n["T_conv_mean"]["fem_p2"] - n["T_conv_mean"]["exact"]) < 1e-6
            and abs(n["flows"]["cpsph_reported"]["fins"] / n["flows"]["fem_p2"]["fins"] - 1) < 0.02
            and abs(
                sum(n["flows"]["cpsph_surface_flux"][r] for r in ("fins", "base"))
                / sum(n["flows"]["fem_p2"][r] for r in ("fins", "base"))
                - 1
            )
            < 0.12
            and abs(n["T_max"]["cpsph"] - n["T_max"]["fem_p2"]) < 5.0
            # the conservative scheme: the exact convective mean, FEM P2's hottest point (measured at 2.5 mm: 5e-10 K,
            # 0.015 K) and its fins' flow (0.007 %)
            and all(abs(e["T_conv_mean"] - n["T_exact_mean"]) < 0.05 for e in n["conservative"].values())
            and all(abs(e["T_max"] - e["fem_p2_T_max"]) < 0.3 for e in n["conservative"].values())
            and all(abs(e["fins_flow"] / e["fem_p2_fins_flow"] - 1) < 0.005 for e in n["conservative"].values())
        ),
    ),
    # refinement studies: where the fgm study (its 1-D reference set aside) gives a band, the band covers the
    # reference error; on the built-in cases with an exact solution, every effectivity (band / true error) of a
    # quantity in the asymptotic range lies in 0.5-3 (measured at tiny: 13 of them, 0.76-1.97); the run to a
    # tolerance meets it against the exact solution
    "10_verification": (
        "fig23",
        lambda n: (
            n["fgm_covered"]
            and all(n["fgm_covered"].values())
            and len(n["asymptotic_effectivities"]) >= 5
            and all(0.5 <= e <= 3.0 for e in n["asymptotic_effectivities"])
            and n["tolerance"]["status"] == "met"
            and n["tolerance"]["true_error"] <= n["tolerance"]["tol"]
        ),
    ),
}


def test_ten_notebooks():
    assert [p.stem for p in NOTEBOOKS] == sorted(BOUNDS)


@pytest.fixture(scope="module")
def python3_kernel():
    pytest.importorskip("nbclient")
    pytest.importorskip("jupytext")
    from jupyter_client.kernelspec import KernelSpecManager

    spec = KernelSpecManager().get_kernel_spec("python3")
    if Path(spec.argv[0]).resolve() != Path(sys.executable).resolve() and spec.argv[0] not in ("python", "python3"):
        pytest.skip(f"the python3 kernel runs {spec.argv[0]}, not this interpreter (make test installs it)")


def run_script(path, env, timeout=600):
    """The notebook's # %% script as a plain program (the same cells, in order), in the notebooks folder."""
    import os
    import subprocess

    full = {**os.environ, "CPSPH_SIZE": "tiny", "MPLBACKEND": "Agg", "CPSPH_HEADLESS": "1", **env}
    proc = subprocess.run(
        [sys.executable, path.name], cwd=path.parent, env=full, capture_output=True, text=True, timeout=timeout
    )
    assert proc.returncode == 0, proc.stderr[-3000:]
    return proc.stdout


# make test runs notebook 01 as a script here (twice: the second from the cache) and 04 through nbclient below,
# each with its own checks; the others (50-140 s each at tiny on a loaded 2-core machine) run in `make test-all`
# and, at the quick size, in `make gallery`
QUICK_NOTEBOOKS = ("01_dirichlet_constant",)
KNOWN_FAILING: dict = {}  # notebook -> the reason its run fails, kept as a strict xfail (none now)
EXECUTED = [
    p
    if p.stem in QUICK_NOTEBOOKS
    else pytest.param(
        p,
        marks=[pytest.mark.slow]
        + ([pytest.mark.xfail(strict=True, reason=KNOWN_FAILING[p.stem])] if p.stem in KNOWN_FAILING else []),
    )
    for p in NOTEBOOKS
]


@pytest.mark.parametrize("path", EXECUTED, ids=[p.stem for p in NOTEBOOKS])
def test_notebook_runs_and_meets_its_bounds(path, tmp_path):
    # every cell and every assertion of the notebook, run as its script: what nbclient would run, without
    # the kernel's messaging (tested once below)
    gallery = tmp_path / "gallery"
    env = {"CPSPH_GALLERY": str(gallery), "CPSPH_CACHE": str(tmp_path / "cache")}
    run_script(path, env)
    fig, bound = BOUNDS[path.stem]
    entry = json.loads((gallery / f"{fig}.json").read_text())
    assert entry["size"] == "tiny" and bound(entry["numbers"]), entry["numbers"]
    for record in [*gallery.glob("fig*.json"), *gallery.glob("stability.json"), *gallery.glob("speed_accuracy.json")]:
        assert (gallery / (record.stem + ".png")).stat().st_size > 1000
    # the second run reads every result from the cache
    text = run_script(path, env)
    assert "cached: True" in text and "cached: False" not in text


def test_nbclient_executes_a_notebook(python3_kernel, tmp_path):
    """One notebook through nbclient and the python3 kernel, as `make gallery` and Jupyter run them."""
    from nbclient.exceptions import CellTimeoutError

    from cpsph.viz.notebook import execute

    path = next(p for p in NOTEBOOKS if p.stem.startswith("04"))
    env = {"CPSPH_GALLERY": str(tmp_path / "gallery"), "CPSPH_CACHE": str(tmp_path / "cache")}
    for attempt in range(2):  # a lost kernel reply (jupyter/nbclient#312) gets one retry, as in make gallery
        try:
            nb = execute(path, size="tiny", timeout=180, env=env)
            break
        except CellTimeoutError:
            if attempt:
                raise
    text = "".join(o.get("text", "") for c in nb.cells if c.cell_type == "code" for o in c.get("outputs", []))
    assert "checks passed" in text


@pytest.mark.parametrize("path", NOTEBOOKS, ids=[p.stem for p in NOTEBOOKS])
def test_paired_ipynb_matches_script(path):
    jupytext = pytest.importorskip("jupytext")
    ipynb = path.with_suffix(".ipynb")
    assert ipynb.exists(), f"{ipynb.name} missing: run `make notebooks`"
    a, b = jupytext.read(str(path)), jupytext.read(str(ipynb))
    assert [(c.cell_type, c.source) for c in a.cells] == [(c.cell_type, c.source) for c in b.cells], (
        f"{ipynb.name} is out of date with {path.name}: run `make notebooks`"
    )
    assert all(not c.get("outputs") for c in b.cells if c.cell_type == "code"), "outputs must be stripped"


def test_widget_cells_execute_under_nbclient(python3_kernel, tmp_path):
    """The interactive cells themselves (explore, profiles), executed as jupyter nbconvert --execute would.

    They once left nbclient waiting forever (Output widgets with clear_output); they now draw into Image widgets.
    """
    from cpsph.viz.notebook import execute

    path = next(p for p in NOTEBOOKS if p.stem.startswith("03"))
    env = {"CPSPH_GALLERY": str(tmp_path / "gallery"), "CPSPH_CACHE": str(tmp_path / "cache")}
    nb = execute(path, size="tiny", timeout=120, env=env, headless=False)
    kinds = {k for c in nb.cells if c.cell_type == "code" for o in c.get("outputs", []) for k in o.get("data", {})}
    assert "application/vnd.jupyter.widget-view+json" in kinds
