"""ParaView opens what ``cpsph run --out`` writes: every XDMF reader of Debian's pvpython, and the paper's view.

A small run's ``<case>.xdmf`` is read by ParaView's three XDMF readers (``XDMFReader``, the XDMF 2 one that
pyvista also uses; ``Xdmf3ReaderS``, what ParaView picks for ``.xdmf``; ``Xdmf3ReaderT``) inside pvpython:
each must give one grid of all the particles, the point arrays of :func:`cpsph.runner.io.point_data`, the
output times of summary.json and, at each time, the values stored for that time (a reader that shows a stale
copy of the first time, as ParaView's XDMF 2 reader did with meshio's layout, fails here). Then
``cpsph/tools/paraview_view.py`` renders the paper's view off-screen (``build/paraview/``) and saves a state.

Slow (``make test-all`` installs ``paraview`` and ``xvfb``); skipped without pvpython, or without a display
and ``xvfb-run`` (Debian's ParaView renders through X only).
"""

from __future__ import annotations

import io
import json
import os
import shutil
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

ROOT = Path(__file__).resolve().parents[1]
ARTIFACTS = ROOT / "build" / "paraview"
PVPYTHON = shutil.which("pvpython")
SCRIPT = ROOT / "cpsph" / "tools" / "paraview_view.py"

pytestmark = [pytest.mark.slow, pytest.mark.skipif(PVPYTHON is None, reason="pvpython (Debian: paraview) absent")]

READERS = """
import json, sys
from paraview import simple as pv, servermanager as sm
from vtk.numpy_interface import dataset_adapter as dsa
f, out = sys.argv[1], {}
makers = {"XDMFReader": lambda: pv.XDMFReader(FileNames=[f]), "Xdmf3ReaderS": lambda: pv.Xdmf3ReaderS(FileName=[f]),
          "Xdmf3ReaderT": lambda: pv.Xdmf3ReaderT(FileName=[f]), "OpenDataFile": lambda: pv.OpenDataFile(f)}
for name, make in makers.items():
    r = make()
    r.UpdatePipelineInformation()
    row = {"class": r.GetXMLName(), "times": [float(t) for t in r.TimestepValues], "steps": []}
    for t in row["times"]:
        r.UpdatePipeline(t)
        d = sm.Fetch(r)
        w = dsa.WrapDataObject(d)
        row["steps"].append({"type": d.GetClassName(), "points": d.GetNumberOfPoints(),
                             "arrays": sorted(w.PointData.keys()), "T_sum": float(w.PointData["T"].sum())})
    out[name] = row
print("RESULT " + json.dumps(out))
"""


def pvpython(args, timeout=180, display=False):
    """Run pvpython; with ``display``, under ``xvfb-run`` when there is no X display (skip if neither)."""
    cmd = [PVPYTHON, *args]
    if display and not os.environ.get("DISPLAY"):
        xvfb = shutil.which("xvfb-run")
        if xvfb is None:
            pytest.skip("no X display and no xvfb-run (Debian: xvfb): Debian's ParaView renders through X")
        cmd = [xvfb, "-a", "-s", "-screen 0 1600x1200x24", PVPYTHON, "--force-offscreen-rendering", *args]
    p = subprocess.run(cmd, capture_output=True, text=True, timeout=timeout)
    assert p.returncode == 0, f"{' '.join(cmd)}: exit {p.returncode}\n{p.stdout[-2000:]}\n{p.stderr[-3000:]}"
    return p.stdout


def cpsph_run(tmp_path_factory, case, *extra):
    """``cpsph run CASE --n 9 --out DIR``: ``(DIR, summary, [the arrays at each output])``."""
    h5py = pytest.importorskip("h5py")
    out = tmp_path_factory.mktemp("run")
    cmd = [sys.executable, "-m", "cpsph", "run", case, "--n", "9", "--out", str(out), "--quiet", *extra]
    p = subprocess.run(cmd, capture_output=True, text=True, timeout=300, cwd=ROOT)
    assert p.returncode == 0, p.stderr[-3000:]
    summary = json.loads((out / "summary.json").read_text())
    fields = []
    for k in range(len(summary["outputs"])):
        with h5py.File(out / f"{case}-{k:04d}.h5") as f:
            fields.append({name: np.asarray(f[name]) for name in f})
    return out, summary, fields


@pytest.fixture(scope="module")
def run(tmp_path_factory):
    return cpsph_run(tmp_path_factory, "dirichlet-constant")


@pytest.fixture(scope="module")
def rings(tmp_path_factory):
    return cpsph_run(tmp_path_factory, "cylinder-mixed", "--t-end", "0.02")


def coloured(png: Path, shape) -> None:
    """The frame has the shape asked for, is not blank and shows a colour map (8 of 24 hue bins)."""
    from PIL import Image

    a = np.asarray(Image.open(io.BytesIO(png.read_bytes())).convert("RGB"), dtype=np.int16)
    assert a.shape == shape
    assert a.mean(axis=2).std() > 20, "the frame is blank"
    q = a.reshape(-1, 3) / 255.0
    hi, chroma = q.max(axis=1), np.ptp(q, axis=1)
    keep = (chroma > 0.25) & (hi > 0.2)
    (r, g, b), hi, chroma = q[keep].T, hi[keep], chroma[keep]
    hue = np.where(hi == r, ((g - b) / chroma) % 6, np.where(hi == g, (b - r) / chroma + 2, (r - g) / chroma + 4))
    assert (np.bincount((hue * 4).astype(int) % 24, minlength=24) >= 50).sum() >= 8, "no colour map in the frame"


def test_paraview_readers_give_the_arrays_and_times(run):
    out, summary, fields = run
    text = pvpython(["-c", READERS, str(out / "dirichlet-constant.xdmf")])
    readers = json.loads(next(line for line in text.splitlines() if line.startswith("RESULT "))[7:])
    times = [o["t"] for o in summary["outputs"]]
    expected = {"T", "T_exact", "error", "region", "normal", "area", "flux", "material"}
    assert expected <= set(fields[0])  # what the writer stores for this case
    assert readers["OpenDataFile"]["class"] == "Xdmf3ReaderS"  # what ParaView picks for a .xdmf
    for name, row in readers.items():
        assert row["times"] == pytest.approx(times), name
        for k, step in enumerate(row["steps"]):
            assert step["type"] == "vtkUnstructuredGrid", (name, step)  # one grid, no second (stale) block
            assert step["points"] == summary["particles"], (name, step)
            assert set(step["arrays"]) == set(fields[k]), (name, step["arrays"])
            assert step["T_sum"] == pytest.approx(float(fields[k]["T"].sum()), rel=1e-12), (name, k)


def test_paraview_view_script(run):
    """A lattice run: the particles become an image volume, each voxel its own particle's value."""
    out, summary, fields = run
    ARTIFACTS.mkdir(parents=True, exist_ok=True)
    png, state = ARTIFACTS / "dirichlet-constant.png", ARTIFACTS / "dirichlet-constant.pvsm"
    for stale in (png, state):
        stale.unlink(missing_ok=True)
    text = pvpython([str(SCRIPT), str(out), "--screenshot", str(png), "--state", str(state), "--size", "1000x750"],
                    display=True)  # fmt: skip
    report = json.loads(text.strip().splitlines()[-1])
    assert report["reader"] == "Xdmf3ReaderS" and report["time"] == pytest.approx(summary["outputs"][-1]["t"])
    assert report["points"] == summary["particles"] and "T" in report["arrays"]
    assert report["solid"] == "image" and report["lattice"] == [9, 9, 9]
    lo, hi = min(f["T"].min() for f in fields), max(f["T"].max() for f in fields)
    assert report["range"] == pytest.approx([lo, hi], rel=1e-12)  # one colour range over all output times
    coloured(png, (750, 1000, 3))
    loaded = pvpython(["-c", f"""
from paraview import simple as pv, servermanager as sm
from vtk.numpy_interface import dataset_adapter as dsa
pv.LoadState({str(state)!r})
print(sorted(pv.GetSources()))
lattice = pv.FindSource("lattice")
lattice.UpdatePipeline({report["time"]!r})
d = sm.Fetch(lattice)
print("IMAGE", d.GetClassName(), d.GetDimensions(), sorted(dsa.WrapDataObject(d).PointData["T"].tolist()))
"""])  # fmt: skip
    assert "cut-away" in loaded and "lattice" in loaded, loaded[-2000:]  # the GUI gets the whole pipeline
    line = next(x for x in loaded.splitlines() if x.startswith("IMAGE"))
    kind, dims, values = line.split(" ", 3)[1], line.split("(")[1].split(")")[0], line.split(") ", 1)[1]
    assert kind == "vtkImageData" and dims.replace(" ", "") == "9,9,9"
    np.testing.assert_allclose(json.loads(values), np.sort(fields[-1]["T"]), rtol=1e-12)  # nothing smoothed


def test_paraview_view_of_rings_is_point_gaussians(rings, tmp_path):
    """Particles off a lattice (the cylinder's rings): each a sphere of diameter d0, the octant cut away."""
    out, summary, fields = rings
    png, state = tmp_path / "rings.png", tmp_path / "rings.pvsm"
    text = pvpython([str(SCRIPT), str(out), "--screenshot", str(png), "--state", str(state), "--size", "800x600"],
                    display=True)  # fmt: skip
    report = json.loads(text.strip().splitlines()[-1])
    assert report["solid"] == "gaussians" and report["lattice"] is None
    assert report["spacing"] == pytest.approx(summary["spacing"])
    coloured(png, (600, 800, 3))
    loaded = pvpython(["-c", f"""
from paraview import simple as pv
pv.LoadState({str(state)!r})
cut = pv.FindSource("cut-away")
d = pv.GetDisplayProperties(cut, pv.GetActiveViewOrCreate("RenderView"))
print("SHOWN", d.Representation, d.GaussianRadius, d.ShaderPreset)
cut.UpdatePipeline({report["time"]!r})
print("KEPT", cut.GetDataInformation().GetNumberOfPoints())
"""])  # fmt: skip
    kept = int(next(x for x in loaded.splitlines() if x.startswith("KEPT")).split()[1])
    assert 0.8 * summary["particles"] < kept < summary["particles"]  # the octant's particles cut away, whole
    shown = next(x for x in loaded.splitlines() if x.startswith("SHOWN")).split(" ", 1)[1].replace("'", "")
    assert shown.startswith("Point Gaussian ") and shown.endswith(" Sphere"), shown
    assert float(shown.split()[-2]) == pytest.approx(0.5 * summary["spacing"])
    with pytest.raises(AssertionError, match="not a lattice"):  # an image volume is refused off a lattice
        pvpython([str(SCRIPT), str(out), "--solid", "image", "--screenshot", str(png)], display=True)
