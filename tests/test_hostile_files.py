"""Hostile surface files, checkpoints and geometry inputs (issue 29): each is refused in one line on stderr,
exit code 2, or read; never a traceback, an abort (VTK's ``std::bad_alloc``) or a hang."""

import json
import os
import shutil
import subprocess
import sys
import time
import zipfile
from pathlib import Path

import numpy as np
import pytest

from cpsph.errors import CaseError

pytest.importorskip("manifold3d")

CPSPH = [sys.executable, "-m", "cpsph"]
CASE = ["dirichlet-constant", "--n", "5", "--t-end", "0.01", "--outputs", "0.004,0.01", "--dt", "1e-3", "--quiet"]


@pytest.fixture
def cli(capsys):
    """``cpsph`` in this process: ``(exit code, stdout, stderr)``."""
    from cpsph.tools.cli import main

    def call(*args):
        capsys.readouterr()
        code = main([str(a) for a in args])
        out, err = capsys.readouterr()
        return code, out, err

    return call


def refused(result, *words):
    """Exit code 2, one line on stderr naming ``words``, no traceback."""
    code, _, err = result if isinstance(result, tuple) else (result.returncode, result.stdout, result.stderr)
    assert code == 2, err
    assert "Traceback" not in err
    lines = err.strip().splitlines()
    assert len(lines) == 1 and lines[0].startswith("cpsph: error: "), err
    for word in words:
        assert word in lines[0], lines[0]
    return lines[0]


def surface_case(folder: Path, file: str, *, name="case.toml", extra="") -> Path:
    path = folder / name
    path.write_text(
        f'name = "part"\n[domain]\nshape = "surface"\nfile = "{file}"\n{extra}\n[particles]\nn = 5\n'
        '[run]\nt_end = 0.004\ndt = 0.001\n[boundary.default]\ntype = "dirichlet"\nT = "0"\n[initial]\nT = "1"\n'
    )
    return path


@pytest.fixture(scope="module")
def block():
    """A closed unit cube (12 triangles)."""
    from cpsph.problem.shapes import build, parse_parts

    return build(parse_parts({"block": {"shape": "box", "lower": [0, 0, 0], "upper": [1, 1, 1]}}))


# ---------------------------------------------------------------------------------------------------------------
# surface files: declared counts, quadratic lookups, VTK's messages
# ---------------------------------------------------------------------------------------------------------------

PLY_HEADER = (
    "ply\nformat {fmt} 1.0\nelement vertex {nv}\nproperty float x\nproperty float y\nproperty float z\n"
    "element face {nf}\nproperty list uchar int vertex_indices\nend_header\n"
)
HOSTILE_HEADERS = {  # a file under 300 bytes declaring a billion items, and what the refusal names
    "big.ply": (PLY_HEADER.format(fmt="ascii", nv=10**9, nf=1) + "0 0 0\n", "1000000000 vertex"),
    "bin.ply": (PLY_HEADER.format(fmt="binary_little_endian", nv=3, nf=10**9) + "\0" * 40, "1000000000 face"),
    "big.vtk": (
        "# vtk DataFile Version 3.0\nx\nASCII\nDATASET POLYDATA\nPOINTS 1000000000 float\n0 0 0\n"
        "POLYGONS 1 4\n3 0 0 0\n",
        "POINTS 1000000000",
    ),
    "cells.vtk": (
        "# vtk DataFile Version 3.0\nx\nASCII\nDATASET POLYDATA\nPOINTS 3 float\n0 0 0 1 0 0 0 1 0\n"
        "POLYGONS 1 2000000000\n3 0 1 2\n",
        "POLYGONS 1 2000000000",
    ),
    "image.vtk": (
        "# vtk DataFile Version 3.0\nx\nASCII\nDATASET STRUCTURED_POINTS\nDIMENSIONS 100000 100000 100000\n",
        "DIMENSIONS",
    ),
    "big.vtp": (
        "<VTKFile type='PolyData'><PolyData><Piece NumberOfPoints='1000000000' NumberOfPolys='1'></Piece>"
        "</PolyData></VTKFile>",
        "NumberOfPoints",
    ),
    "big.vtu": (
        '<VTKFile type="UnstructuredGrid"><UnstructuredGrid><Piece NumberOfPoints="3" NumberOfCells="1">'
        '<PointData><DataArray type="Float32" NumberOfComponents="1000000000" format="ascii">0</DataArray>'
        "</PointData></Piece></UnstructuredGrid></VTKFile>",
        "NumberOfComponents",
    ),
    "big.msh": ("$MeshFormat\n2.2 0 8\n$EndMeshFormat\n$Nodes\n1000000000\n1 0 0 0\n$EndNodes\n", "$Nodes"),
}


@pytest.mark.parametrize("name", sorted(HOSTILE_HEADERS))
def test_declared_counts_beyond_the_file_size_are_refused_before_reading(tmp_path, name):
    from cpsph.problem.file_limits import check_declared
    from cpsph.problem.surface_files import read_surface

    text, named = HOSTILE_HEADERS[name]
    path = tmp_path / name
    path.write_bytes(text.encode())
    with pytest.raises(CaseError) as info:
        check_declared(path)  # the header alone: no reader has run
    assert named in str(info.value) and "\n" not in str(info.value)
    with pytest.raises(CaseError, match="damaged or truncated") as info:
        read_surface(path)
    assert info.value.field == "domain.file"


def test_a_ply_declaring_a_billion_vertices_does_not_abort(tmp_path):
    # VTK's PLY reader throws std::bad_alloc out of C++ on this header (SIGABRT): the subprocess shows the exit
    text, _ = HOSTILE_HEADERS["big.ply"]
    (tmp_path / "big.ply").write_text(text)
    case = surface_case(tmp_path, "big.ply")
    proc = subprocess.run([*CPSPH, "particles", case], capture_output=True, text=True, timeout=120)
    refused(proc, "domain.file", "big.ply", "1000000000 vertex")


@pytest.mark.parametrize("suffix", [".ply", ".vtk", ".vtp", ".vtu", ".msh", ".obj", ".stl"])
def test_real_files_pass_the_size_check_and_read_back(tmp_path, block, suffix):
    from cpsph.problem.file_limits import check_declared
    from cpsph.problem.surface_files import read_surface, write_surface

    path = tmp_path / f"block{suffix}"
    write_surface(block, path)
    check_declared(path)
    back = read_surface(path)
    assert len(back.triangles) == 12 and back.volume == pytest.approx(1.0)


def test_a_compressed_vtp_is_not_refused_for_its_counts(tmp_path):
    pyvista = pytest.importorskip("pyvista")
    from cpsph.problem.file_limits import check_declared
    from cpsph.problem.surface_files import read_surface

    sphere = pyvista.Sphere(theta_resolution=60, phi_resolution=60).triangulate()
    path = tmp_path / "sphere.vtp"
    sphere.save(path, compression="zlib")
    assert b"compressor" in path.read_bytes()[:2000]
    check_declared(path)
    assert len(read_surface(path).triangles) == sphere.n_cells


def test_an_stl_of_100k_empty_solids_is_quick(tmp_path):
    from cpsph.problem.surface_files import read_surface

    path = tmp_path / "empty.stl"
    path.write_bytes(b"".join(b"solid s%d\nendsolid s%d\n" % (i, i) for i in range(100_000)))
    assert path.stat().st_size > 2_800_000
    start = time.perf_counter()
    with pytest.raises(CaseError, match="no triangles"):
        read_surface(path)
    assert time.perf_counter() - start < 10


def test_an_stl_of_many_named_solids_keeps_them_in_order(tmp_path):
    from cpsph.problem.surface_files import _read_stl

    facet = b"facet normal 0 0 1\nouter loop\nvertex 0 0 0\nvertex 1 0 0\nvertex 0 1 0\nendloop\nendfacet\n"
    blocks = [b"solid s%d\n%sendsolid\n" % (i % 700, facet) for i in range(2000)]
    path = tmp_path / "many.stl"
    path.write_bytes(b"solid empty\nendsolid\n" + b"".join(blocks))
    _, t, groups, names = _read_stl(path, "domain.file")
    assert names == tuple(f"s{i}" for i in range(700))  # the empty solid names no group
    assert len(t) == 2000 and groups.tolist() == [i % 700 for i in range(2000)]


JUNK = {
    "junk.vtp": b"\x89\xfe\x01garbage" * 30,
    "junk.ply": b"ply\nformat ascii 1.0\nelement vertex 3\nproperty float x\nend_header\n" + b"\xff\x00" * 100,
    "junk.vtk": b"\xee\xdd" * 150,
    "empty.vtp": b"<VTKFile type='PolyData'><PolyData><Piece NumberOfPoints='3' NumberOfPolys='1'></Piece>"
    b"</PolyData></VTKFile>",
}


@pytest.mark.parametrize("name", sorted(JUNK))
def test_vtk_messages_are_reduced_to_one_line(tmp_path, capfd, name):
    from cpsph.tools.cli import main

    (tmp_path / name).write_bytes(JUNK[name])
    case = surface_case(tmp_path, name)
    capfd.readouterr()
    code = main(["particles", str(case)])
    _, err = capfd.readouterr()  # the file descriptors: VTK's C++ writes there, not to sys.stderr
    refused((code, "", err), "domain.file", name)


def test_the_vtk_capture_restores_what_it_changed(tmp_path):
    pytest.importorskip("pyvista")
    import logging

    from vtkmodules.vtkCommonCore import vtkLogger, vtkOutputWindow

    from cpsph.problem.surface_files import read_surface

    window, verbosity = vtkOutputWindow.GetInstance(), vtkLogger.GetCurrentVerbosityCutoff()
    handlers, filters = list(logging.getLogger().handlers), list(logging.getLogger().filters)
    (tmp_path / "junk.vtp").write_bytes(JUNK["junk.vtp"])
    with pytest.raises(CaseError, match="cannot read junk.vtp"):
        read_surface(tmp_path / "junk.vtp")
    assert vtkOutputWindow.GetInstance() is window and vtkLogger.GetCurrentVerbosityCutoff() == verbosity
    assert logging.getLogger().handlers == handlers and logging.getLogger().filters == filters


# ---------------------------------------------------------------------------------------------------------------
# paths, scale
# ---------------------------------------------------------------------------------------------------------------


def test_a_symlink_loop_is_refused(tmp_path, cli):
    (tmp_path / "a.stl").symlink_to(tmp_path / "b.stl")
    (tmp_path / "b.stl").symlink_to(tmp_path / "a.stl")
    refused(cli("particles", surface_case(tmp_path, "a.stl")), "domain.file", "symbolic link loop")


@pytest.mark.parametrize("scale, words", [(1e200, "coordinates must be within"), (1e-200, "across")])
def test_a_scale_beyond_floating_point_is_refused(tmp_path, block, cli, scale, words):
    from cpsph.problem.surface_files import write_surface

    write_surface(block, tmp_path / "block.stl")
    refused(cli("particles", surface_case(tmp_path, "block.stl", extra=f"scale = {scale}")), "domain.file", words)


def test_a_vertex_far_away_is_named_as_the_reason(tmp_path, cli):
    (tmp_path / "far.obj").write_text("v 0 0 0\nv 1 0 0\nv 0 1 0\nv 0 0 1e31\nf 1 3 2\nf 1 2 4\nf 2 3 4\nf 3 1 4\n")
    line = refused(cli("particles", surface_case(tmp_path, "far.obj")), "domain.file", "1e+31")
    assert "degenerate" not in line
    (tmp_path / "far.obj").write_text(
        "v 0 0 0\nv 1 0 0\nv 0 1 0\nv 0 0 1\nv 1e30 0 0\nf 1 3 2\nf 1 2 4\nf 2 3 4\nf 3 1 4\nf 5 1 2\n"
    )
    refused(cli("particles", surface_case(tmp_path, "far.obj")), "domain.file", "1e+30 across", "vertex far")


def test_a_case_file_of_any_suffix_names_files_beside_itself(tmp_path, block, cli, monkeypatch):
    from cpsph.problem.surface_files import write_surface

    sub = tmp_path / "cases"
    sub.mkdir()
    write_surface(block, sub / "block.stl")
    (tmp_path / "etc").mkdir()
    (tmp_path / "etc" / "passwd").write_text("root:x:0:0\n")
    hostile = surface_case(sub, "etc/passwd", name="case.txt")
    monkeypatch.chdir(tmp_path)  # the working folder holds etc/passwd: it must not be read
    refused(cli("particles", hostile), "domain.file", "no file 'etc/passwd'", str(sub))
    monkeypatch.chdir("/")
    refused(cli("particles", hostile), "domain.file", "no file 'etc/passwd'")
    fine = surface_case(sub, "block.stl", name="block.case")
    code, out, err = cli("particles", fine)
    assert code == 0, err


# ---------------------------------------------------------------------------------------------------------------
# checkpoints
# ---------------------------------------------------------------------------------------------------------------


@pytest.fixture(scope="module")
def checkpointed(tmp_path_factory):
    """A run directory whose checkpoint stopped after step 8 of 10."""
    from cpsph.tools.cli import main

    out = tmp_path_factory.mktemp("ck") / "run"
    assert main(["run", *CASE, "--out", str(out), "--checkpoint-every", "8"]) == 0
    return out


def members(path):
    with np.load(path, allow_pickle=False) as z:
        return {k: np.array(z[k]) for k in z.files}


def write(directory, arrays):
    directory.mkdir(parents=True, exist_ok=True)
    with open(directory / "checkpoint.npz", "wb") as fh:
        np.savez(fh, **arrays)


def state_of(arrays):
    return json.loads(str(arrays["state"]))


def test_the_checkpoint_fixture_restarts(checkpointed, tmp_path, cli):
    copy = tmp_path / "run"
    shutil.copytree(checkpointed, copy)
    code, _, err = cli("run", "--restart", copy, "--quiet")
    assert code == 0, err


@pytest.mark.parametrize("damage", ["empty", "truncated", "crc", "not-a-zip", "a-directory"])
def test_a_damaged_checkpoint_is_refused(checkpointed, tmp_path, cli, damage):
    run = tmp_path / "run"
    shutil.copytree(checkpointed, run)
    path = run / "checkpoint.npz"
    data = path.read_bytes()
    if damage == "empty":
        path.write_bytes(b"")
    elif damage == "truncated":
        path.write_bytes(data[: len(data) // 2])
    elif damage == "crc":  # flip bytes inside T's data (the zip's structure intact)
        with zipfile.ZipFile(path) as z:
            info = z.getinfo("T.npy")
        at = info.header_offset + 30 + len(info.filename) + len(info.extra) + 200
        path.write_bytes(data[:at] + bytes(b ^ 0x5A for b in data[at : at + 16]) + data[at + 16 :])
    elif damage == "not-a-zip":
        path.write_bytes(b"PK\x03\x04" + os.urandom(500))
    else:
        path.unlink()
        path.mkdir()
    line = refused(cli("run", "--restart", run), "--restart")
    assert damage != "crc" or "CRC" in line


CRAFTED = {  # what is changed in a good checkpoint, and what the refusal names
    "state-a-list": (lambda a: a.update(state=np.array(json.dumps([1, 2]))), "'state' is a JSON list"),
    "step-a-string": (lambda a: _state(a, step="90"), "state.step"),
    "step-negative": (lambda a: _state(a, step=-1), "state.step"),
    "run-args-null": (lambda a: _state(a, run_args=None), "state.run_args"),
    "overrides-a-list": (lambda a: _state(a, run_args={"case": "x", "overrides": [1]}), "overrides"),
    "override-unknown": (lambda a: _state(a, run_args={"case": "x", "overrides": {"rm": 1}}), "overrides.rm"),
    "dt-zero": (lambda a: _state(a, dt=0), "state.dt"),
    "N-wrong": (lambda a: _state(a, N=7), "'T' has shape"),
    "no-format": (lambda a: _state(a, format=None), "checkpoint format"),
    "result-garbage": (lambda a: a.update(result=np.array("{not json")), "'result' is not JSON"),
    "result-a-number": (lambda a: a.update(result=np.array("3")), "'result' is a JSON int"),
    "result-no-times": (lambda a: _result(a, times=None), "result.times"),
    "result-more-times": (lambda a: _result(a, times=[0.004, 0.01, 0.02]), "one per output time"),
    "summary-status": (lambda a: _summary(a, status=[1]), "result.summary.status"),
    "summary-outputs": (lambda a: _summary(a, outputs="x"), "result.summary.outputs"),
    "T-ints": (lambda a: a.update(T=a["T"].astype(np.int64)), "'T' holds int64"),
    "T-float32": (lambda a: a.update(T=a["T"].astype(np.float32)), "64-bit floats"),
    "T-complex": (lambda a: a.update(T=a["T"].astype(complex)), "'T' holds complex128"),
    "T-2d": (lambda a: a.update(T=a["T"].reshape(1, -1)), "'T' has shape"),
    "T-string": (lambda a: a.update(T=np.array("hello")), "'T' holds <U5"),
    "x-wrong": (lambda a: a.update(x=a["x"][:, :2].copy()), "'x' has shape"),
    "has-exact-floats": (lambda a: a.update(has_exact=a["has_exact"].astype(float)), "'has_exact' holds float64"),
    "no-fields": (lambda a: a.pop("fields"), "no member 'fields'"),
    "structured": (lambda a: a.update(T=np.zeros(len(a["T"]), dtype=[("a", "f8")])), "'T' holds"),
}


def _state(arrays, **changes):
    s = state_of(arrays)
    s.update(changes)
    arrays["state"] = np.array(json.dumps(s))


def _result(arrays, **changes):
    r = json.loads(str(arrays["result"]))
    r.update(changes)
    arrays["result"] = np.array(json.dumps(r))


def _summary(arrays, **changes):
    r = json.loads(str(arrays["result"]))
    r["summary"].update(changes)
    arrays["result"] = np.array(json.dumps(r))


@pytest.mark.parametrize("craft", sorted(CRAFTED))
def test_a_crafted_checkpoint_is_refused_naming_the_member(checkpointed, tmp_path, cli, craft):
    change, named = CRAFTED[craft]
    arrays = members(checkpointed / "checkpoint.npz")
    change(arrays)
    write(tmp_path / "run", arrays)
    refused(cli("run", "--restart", tmp_path / "run"), "--restart", named)


def test_a_pickled_member_is_refused_not_run(checkpointed, tmp_path, cli):
    arrays = members(checkpointed / "checkpoint.npz")
    arrays["T"] = np.array([{"a": 1}], dtype=object)
    run = tmp_path / "run"
    run.mkdir()
    with open(run / "checkpoint.npz", "wb") as fh:
        np.savez(fh, allow_pickle=True, **arrays)
    refused(cli("run", "--restart", run), "--restart", "'T' holds object")


def test_a_header_declaring_more_data_than_the_member_holds_is_refused(checkpointed, tmp_path, cli):
    arrays = members(checkpointed / "checkpoint.npz")
    N = len(arrays["T"])
    _state(arrays, N=10**12)
    arrays["T"] = np.lib.stride_tricks.as_strided(np.zeros(1), shape=(N,), strides=(0,)).copy()
    write(tmp_path / "run", arrays)
    refused(cli("run", "--restart", tmp_path / "run"), "--restart", "'T' has shape")


def test_output_times_not_the_cases_are_refused(checkpointed, tmp_path, cli):
    run = tmp_path / "run"
    shutil.copytree(checkpointed, run)
    refused(
        cli("run", "dirichlet-constant", "--n", "5", "--t-end", "0.01", "--dt", "1e-3", "--restart", run, "--force"),
        "--restart",
        "reached",
    )


def test_a_restart_from_another_working_folder_finds_the_case_file(tmp_path, cli, monkeypatch):
    from cpsph.problem.case import builtin_text
    from cpsph.runner import checkpoint

    home = tmp_path / "home"
    home.mkdir()
    (home / "mine.toml").write_text(builtin_text("dirichlet-constant").replace("dirichlet-constant", "mine", 1))
    monkeypatch.chdir(home)
    args = ["--n", "5", "--t-end", "0.01", "--dt", "1e-3", "--quiet"]
    code, _, err = cli("run", "mine.toml", *args, "--out", "run", "--checkpoint-every", "8")
    assert code == 0, err
    state = checkpoint.load(home / "run")
    assert state["run_args"]["case"] == str(home / "mine.toml")  # stored resolved
    monkeypatch.chdir(tmp_path)
    code, _, err = cli("run", "--restart", home / "run", "--quiet")
    assert code == 0, err


def test_a_changed_surface_file_is_named(tmp_path, block, cli, monkeypatch):
    from cpsph.problem.surface_files import write_stl, write_surface

    write_surface(block, tmp_path / "block.stl")
    case = surface_case(tmp_path, "block.stl")
    monkeypatch.chdir(tmp_path)
    code, _, err = cli("run", case, "--out", "run", "--checkpoint-every", "2", "--quiet")
    assert code == 0, err
    write_stl(block, tmp_path / "block.stl", ascii=False)  # the same part, other bytes: another SHA-256
    line = refused(cli("run", "--restart", "run"), "--restart", "surface file", "block.stl", "changed")
    assert "--force" in line


# ---------------------------------------------------------------------------------------------------------------
# geometry work, thin parts, coefficients, temperatures
# ---------------------------------------------------------------------------------------------------------------


def test_many_parts_build_quickly_and_keep_their_order():
    from cpsph.problem.shapes import build, parse_parts

    parts = {
        f"s{i}": {"shape": "sphere", "centre": [i % 10 * 0.1, i // 10 * 0.1, 0], "radius": 0.04} for i in range(200)
    }
    parts["cut"] = {"shape": "box", "lower": [-1, -1, -1], "upper": [2, 2, -0.01], "operation": "subtract"}
    start = time.perf_counter()
    surface = build(parse_parts(parts, 32), 32)
    assert time.perf_counter() - start < 20
    assert surface.names == (*(f"s{i}" for i in range(200)), "cut")  # the parts' order
    one = build(parse_parts({"s0": parts["s0"], "cut": parts["cut"]}, 32), 32)
    assert surface.volume == pytest.approx(200 * one.volume, rel=1e-9)


@pytest.mark.parametrize(
    "parts, segments",
    [
        ({f"s{i}": {"shape": "sphere", "centre": [i, 0, 0], "radius": 0.4} for i in range(1000)}, 96),
        ({"ring": {"shape": "torus", "centre": [0, 0, 0], "axis": "z", "major": 1, "minor": 0.3}}, 2048),
    ],
)
def test_shapes_beyond_the_triangle_budget_are_refused_at_once(parts, segments):
    from cpsph.problem.shapes import MAX_TRIANGLES, parse_parts

    start = time.perf_counter()
    with pytest.raises(CaseError, match=f"more than {MAX_TRIANGLES:,}") as info:
        parse_parts(parts, segments)
    assert info.value.field == "domain.segments" and time.perf_counter() - start < 5


def test_gradients_of_a_flat_neighbourhood_are_fitted_not_an_error():
    from cpsph.runner.report import _fit_gradients

    g = np.arange(5) * 0.125
    x = np.array([(a, b, 0.0) for a in g for b in g])  # one layer: no neighbour off the plane
    T = 2 * x[:, 0] - x[:, 1]
    grad = _fit_gradients(x, T, np.array([12]), 0.3)
    np.testing.assert_allclose(grad, [[2.0, -1.0, 0.0]], atol=1e-9)  # in the plane exact, across it none
    x3 = np.array([(a, b, c) for a in g for b in g for c in g])
    full = _fit_gradients(x3, 2 * x3[:, 0] - x3[:, 1] + 3 * x3[:, 2], np.array([62]), 0.3)
    np.testing.assert_allclose(full, [[2.0, -1.0, 3.0]], atol=1e-9)


@pytest.mark.slow
def test_a_plate_thinner_than_the_spacing_runs_to_its_report(tmp_path, cli):
    (tmp_path / "plate.toml").write_text(
        'name = "plate"\n[domain]\nshape = "union"\n[domain.parts.plate]\nshape = "box"\nlower = [0, 0, 0]\n'
        "upper = [1, 1, 0.12]\n[particles]\nspacing = 0.125\n[run]\nt_end = 0.001\n[boundary.default]\n"
        'type = "dirichlet"\nT = "1"\n'
    )
    code, out, err = cli("run", tmp_path / "plate.toml", "--quiet", "--json")
    assert code == 0 and "Traceback" not in err, err
    assert json.loads(out.strip().splitlines()[-1])["status"] == "ok"


BASE = '[particles]\nn = 5\n[run]\nt_end = 0.01\n[boundary.default]\ntype = "dirichlet"\nT = "300"\n'
RADIATING = '[boundary.zmax]\ntype = "radiation"\nemissivity = 0.5\nT_amb = 300\n'


@pytest.mark.parametrize(
    "text, field, words",
    [
        (f"[material]\nk = {'9' * 401}\n" + BASE, "material.k", "floating-point range"),
        (f'[material]\nk = "{"9" * 401}"\n' + BASE, "material.k", "401 digits"),
        ('[material]\nk = "99999999999999999999 * x"\n' + BASE, "material.k", "64 bits"),
        ("[material]\nrho = 1e300\nc = 1e300\n" + BASE, "material.rho", "rho c"),
        ("[material]\nk = 1e-300\nrho = 1e100\nc = 1e100\n" + BASE, "material.rho", "diffusivity"),
        (RADIATING + BASE.replace('T = "300"', 'T = "-1000"'), "boundary.default.T", "kelvin"),
        (RADIATING + '[initial]\nT = "-500"\n' + BASE, "initial.T", "kelvin"),
        (
            RADIATING + '[boundary.zmin]\ntype = "convection"\nh = 10\nT_inf = -20\n' + BASE,
            "boundary.zmin.T_inf",
            "kelvin",
        ),
    ],
)
def test_coefficients_and_temperatures_are_refused_in_one_line(tmp_path, cli, text, field, words):
    (tmp_path / "case.toml").write_text(text)
    refused(cli("run", tmp_path / "case.toml", "--quiet"), f"{field}:", words)


def test_negative_temperatures_without_radiation_are_still_taken():
    import tomllib

    from cpsph.problem.case import from_dict

    case = from_dict(tomllib.loads('[initial]\nT = "-500"\n' + BASE.replace('"300"', '"-1000"')))
    assert float(case.T0.sym) == -500
