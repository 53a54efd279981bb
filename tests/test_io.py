"""Export round trip: the XDMF/HDF5 time series of `cpsph run --out` read back by meshio and pyvista."""

import json

import numpy as np
import pytest

import cpsph

meshio = pytest.importorskip("meshio")
pytest.importorskip("h5py")


@pytest.fixture(scope="module")
def exported(tmp_path_factory):
    from cpsph.runner.io import write_run

    result = cpsph.run(cpsph.load_case("dirichlet-constant", n=7, dt="auto", t_end=0.1, outputs=(0.02, 0.05, 0.1)))
    out = tmp_path_factory.mktemp("export")
    paths = write_run(result, out)
    return result, paths


def test_files_and_summary(exported):
    result, paths = exported
    assert paths["xdmf"].name == "dirichlet-constant.xdmf" and paths["h5"].exists()
    written = json.loads(paths["summary"].read_text())
    from cpsph.runner.quantities import evaluate

    assert written.pop("quantities") == json.loads(json.dumps(evaluate(result)))
    assert written == json.loads(json.dumps(result.summary()))


def test_meshio_time_series_round_trip(exported):
    # meshio.read rejects temporal collections ("Only supports one grid"): its TimeSeriesReader is the API
    result, paths = exported
    with meshio.xdmf.TimeSeriesReader(paths["xdmf"]) as reader:
        points, cells = reader.read_points_cells()
        assert len(points) == len(result.x) and cells[0].type == "vertex" and len(cells[0].data) == len(result.x)
        np.testing.assert_allclose(points, result.x)
        assert reader.num_steps == len(result.times)
        for k in range(reader.num_steps):
            t, pd, _ = reader.read_data(k)
            assert t == pytest.approx(result.times[k])
            np.testing.assert_array_equal(pd["T"], result.fields[k])
            np.testing.assert_array_equal(pd["T_exact"], result.exact[k])
            np.testing.assert_allclose(pd["error"], result.fields[k] - result.exact[k])


def test_read_run_from_another_directory(exported, monkeypatch, tmp_path):
    from cpsph.runner.io import read_run

    result, paths = exported
    monkeypatch.chdir(tmp_path)  # the .h5 is named relative to the .xdmf, not to the working directory
    back = read_run(paths["xdmf"])
    assert back["times"] == pytest.approx(result.times)
    np.testing.assert_array_equal(back["point_data"][-1]["T"], result.fields[-1])


def test_pyvista_reads_times_and_values(exported):
    from cpsph.viz.offscreen import pyvista

    pv = pyvista()
    result, paths = exported
    reader = pv.get_reader(str(paths["xdmf"]))
    assert reader.time_values == pytest.approx(result.times)
    for k, t in enumerate(result.times):
        reader.set_active_time_value(t)
        grid = reader.read()  # one grid, not a MultiBlock with a stale copy of the particles
        assert grid.n_points == len(result.x)
        np.testing.assert_array_equal(grid.point_data["T"], result.fields[k])
    first = pv.read(str(paths["xdmf"]))  # pyvista.read: the first output time
    np.testing.assert_array_equal(first.point_data["T"], result.fields[0])


def test_cli_out(tmp_path):
    from cpsph.tools.cli import main

    assert main(["run", "neumann-cube", "--n", "5", "--t-end", "0.05", "--quiet", "--out", str(tmp_path)]) == 0
    assert (tmp_path / "neumann-cube.xdmf").exists() and (tmp_path / "neumann-cube.h5").exists()
    assert json.loads((tmp_path / "summary.json").read_text())["case"] == "neumann-cube"


def test_cylinder_export_has_reference(tmp_path):
    from cpsph.runner.io import read_run, write_run

    result = cpsph.run(cpsph.load_case("cylinder-mixed", n=7, t_end=0.01))
    back = read_run(write_run(result, tmp_path)["xdmf"])
    assert set(back["point_data"][0]) == {"T", "T_exact", "error", "region", "normal", "area", "flux", "material"}
    np.testing.assert_allclose(back["x"], result.x)
