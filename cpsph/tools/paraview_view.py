"""The paper's view of a run in ParaView: ``pvpython cpsph/tools/paraview_view.py DIR [options]``.

A plain ParaView script (pvpython brings its own Python: nothing of cpsph is imported). It opens the run
that ``cpsph run CASE --out DIR`` wrote (``DIR/<case>.xdmf``, or the .xdmf named) and shows the particles as
the solid they stand for, not as points:

- **a lattice** (a box run: the particles are the nodes of a regular grid) as an image volume: the grid
  itself (Point Volume Interpolator onto the lattice's own nodes with the Voronoi kernel, so each voxel is
  its particle's value, nothing smoothed), cut like a solid;
- **any other layout** (a cylinder's rings, parts from surfaces) as point Gaussians: each particle a
  shaded sphere of diameter d0 (the spacing, from the run's ``summary.json``), so neighbours touch and the
  part reads as a body.

One octant is cut away (the octant towards the camera, by planes through the centre), the view is
isometric, coloured by the field (``T`` by default) with the Turbo colour map over the range of all output
times (a series compares), with a colour bar, the case's name and the time.

    pvpython cpsph/tools/paraview_view.py DIR --screenshot view.png     # one frame, off-screen
    pvpython cpsph/tools/paraview_view.py DIR --state view.pvsm         # then: paraview --state=view.pvsm

``--time`` picks the output time (default the last), ``--field`` the array (T, T_exact, error, flux, ...),
``--octant`` the corner cut away (``+++`` the one towards the camera, ``none`` for the whole part),
``--solid`` the representation (``auto``: image on a lattice, else gaussians; ``image``; ``gaussians``).
Prints one JSON line: the reader, its point arrays, the times, the field's range, the solid, the files
written.
"""

import argparse
import glob
import json
import os
import sys


def parse(argv):
    p = argparse.ArgumentParser(prog="pvpython cpsph/tools/paraview_view.py", description=__doc__.splitlines()[0])
    p.add_argument("run", help="the folder of `cpsph run --out`, or its .xdmf")
    p.add_argument("--field", default="T")
    p.add_argument("--time", type=float, help="output time shown (default: the last)")
    p.add_argument("--octant", default="+++", help="the corner cut away: three signs (+++ faces the camera) or none")
    p.add_argument("--screenshot", metavar="PNG", help="save the frame (off-screen) to PNG")
    p.add_argument("--state", metavar="PVSM", help="save a ParaView state file (File > Load State)")
    p.add_argument("--size", default="1200x900", help="the frame in pixels, WxH")
    p.add_argument("--solid", default="auto", choices=("auto", "image", "gaussians"),
                   help="the particles as an image volume (a lattice) or as point Gaussians of diameter d0")
    return p.parse_args(argv)


def run_file(path):
    """The .xdmf of the run folder ``path`` (or ``path`` itself when it is a file)."""
    if os.path.isfile(path):
        return os.path.abspath(path)
    found = sorted(glob.glob(os.path.join(path, "*.xdmf")))
    if len(found) != 1:
        sys.exit(f"paraview_view.py: run: {path} holds {len(found)} .xdmf files; name one")
    return os.path.abspath(found[0])


def spacing(folder, bounds, points):
    """The particle spacing: summary.json's, else the edge of the cube of the box's volume per particle."""
    try:
        with open(os.path.join(folder, "summary.json")) as f:
            s = json.load(f).get("spacing")
        if s:
            return float(s)
    except (OSError, ValueError):
        pass
    volume = max((bounds[1] - bounds[0]) * (bounds[3] - bounds[2]) * (bounds[5] - bounds[4]), 1e-300)
    return (volume / max(points, 1)) ** (1.0 / 3.0)


def lattice_shape(reader, h):
    """``(nx, ny, nz)`` when the particles are exactly the nodes of a regular grid, else None."""
    from paraview import servermanager

    data = servermanager.Fetch(reader)
    if data.IsA("vtkMultiBlockDataSet") or data.IsA("vtkPartitionedDataSet"):
        data = data.GetBlock(0)
    points = data.GetPoints()
    n = points.GetNumberOfPoints()
    axes = [set() for _ in range(3)]
    for i in range(n):
        p = points.GetPoint(i)
        for a in range(3):
            axes[a].add(round(p[a] / (1e-6 * h)))
    counts = [len(a) for a in axes]
    if counts[0] * counts[1] * counts[2] != n:
        return None
    for a in axes:  # evenly spaced along each axis
        v = sorted(a)
        steps = {v[i + 1] - v[i] for i in range(len(v) - 1)}
        if steps and max(steps) - min(steps) > 2:
            return None
    return counts


def build(args):
    from paraview import simple as pv

    xdmf = run_file(args.run)
    reader = pv.Xdmf3ReaderS(registrationName=os.path.basename(xdmf), FileName=[xdmf])
    reader.UpdatePipelineInformation()
    times = [float(t) for t in reader.TimestepValues] or [0.0]
    t = times[-1] if args.time is None else min(times, key=lambda v: abs(v - args.time))
    reader.UpdatePipeline(t)
    info = reader.GetDataInformation()
    arrays = list(reader.PointData.keys())
    if args.field not in arrays:
        sys.exit(f"paraview_view.py: field: {args.field!r} not in the run; choose from: {', '.join(arrays)}")
    b = info.GetBounds()
    h = spacing(os.path.dirname(xdmf), b, info.GetNumberOfPoints())
    grid = lattice_shape(reader, h) if args.solid != "gaussians" else None
    if args.solid == "image" and grid is None:
        sys.exit("paraview_view.py: solid: the particles are not a lattice; use --solid gaussians (or auto)")
    solid = "image" if grid is not None else "gaussians"
    if solid == "image":  # the lattice as image data: each voxel its own particle's value
        volume = pv.PointVolumeInterpolator(registrationName="lattice", Input=reader, Source="Bounded Volume")
        volume.Kernel = "VoronoiKernel"
        volume.NullPointsStrategy = "Closest Point"
        volume.Source.Origin = [b[0], b[2], b[4]]
        volume.Source.Scale = [b[1] - b[0], b[3] - b[2], b[5] - b[4]]
        volume.Source.Resolution = [c - 1 for c in grid]  # cells between the lattice's nodes
        part = volume
    else:
        part = reader
    shown = part
    if args.octant != "none":  # keep the rest as three pieces cut by planes: exact faces, no rounded corner
        signs = [1 if c == "+" else -1 for c in args.octant]
        centre = [0.5 * (b[2 * i] + b[2 * i + 1]) for i in range(3)]

        def half(source, axis, keep_front):
            normal = [0.0, 0.0, 0.0]
            normal[axis] = float(signs[axis])
            clip = pv.Clip(Input=source, ClipType="Plane", Scalars=["POINTS", args.field])
            clip.ClipType.Origin, clip.ClipType.Normal = centre, normal
            clip.Invert = 0 if keep_front else 1  # Invert keeps the side behind the normal
            if solid == "gaussians":
                clip.Crinkleclip = 1  # whole particles, none cut in two
            return clip

        pieces, front = [], part
        for axis in range(3):
            pieces.append(half(front, axis, keep_front=False))
            front = half(front, axis, keep_front=True)
        shown = pv.AppendDatasets(registrationName="cut-away", Input=pieces)

    width, height = (int(v) for v in args.size.lower().split("x"))
    view = pv.CreateView("RenderView")
    view.ViewSize = [width, height]
    view.OrientationAxesVisibility = 1
    view.Background = [1, 1, 1]
    if hasattr(view, "UseColorPaletteForBackground"):
        view.UseColorPaletteForBackground = 0
    display = pv.Show(shown, view)
    if solid == "gaussians":  # each particle a shaded sphere of diameter d0: neighbours touch
        display.SetRepresentationType("Point Gaussian")
        display.GaussianRadius = 0.5 * h
        display.ShaderPreset = "Sphere"
        display.ScaleByArray = 0
    pv.ColorBy(display, ("POINTS", args.field))
    display.Ambient, display.Diffuse = 0.3, 0.8  # the faces away from the default lights stay readable
    lut = pv.GetColorTransferFunction(args.field)
    if not lut.ApplyPreset("Turbo", True):
        lut.ApplyPreset("Jet", True)
    ranges = []
    for tk in times:  # the range over all outputs (of the particles, not of the voxels)
        reader.UpdatePipeline(tk)
        ranges.append(reader.PointData[args.field].GetRange())
    lo, hi = min(r[0] for r in ranges), max(r[1] for r in ranges)
    lut.RescaleTransferFunction(lo, hi if hi > lo else lo + 1)
    lut.AutomaticRescaleRangeMode = "Never"
    display.SetScalarBarVisibility(view, True)
    bar = pv.GetScalarBar(lut, view)
    bar.Title, bar.ComponentTitle = args.field, ""
    bar.TitleColor = bar.LabelColor = [0, 0, 0]
    bar.RangeLabelFormat = "%-#.3g"
    outline = pv.Show(pv.Outline(Input=reader), view)
    outline.DiffuseColor = outline.AmbientColor = [0, 0, 0]

    stamp = pv.AnnotateTimeFilter(Input=reader)
    stamp.Format = os.path.splitext(os.path.basename(xdmf))[0] + ": " + args.field + ", t = {time:g}"
    label = pv.Show(stamp, view)
    label.Color = [0, 0, 0]
    label.WindowLocation = "Upper Left Corner"

    scene = pv.GetAnimationScene()
    scene.UpdateAnimationUsingDataTimeSteps()
    scene.AnimationTime = t
    view.ViewTime = t
    pv.SetActiveView(view)
    pv.SetActiveSource(reader)
    # isometric, z up (the paper's figures)
    centre = [0.5 * (b[2 * i] + b[2 * i + 1]) for i in range(3)]
    view.CameraFocalPoint = centre
    view.CameraPosition = [c + 1.0 for c in centre]
    view.CameraViewUp = [0, 0, 1]
    view.ResetCamera(False)
    pv.Render(view)
    return pv, view, {"reader": reader.GetXMLName(), "file": xdmf, "arrays": arrays, "times": times, "time": t,
                      "range": [lo, hi], "points": info.GetNumberOfPoints(), "solid": solid, "spacing": h,
                      "lattice": grid}  # fmt: skip


def main(argv=None):
    args = parse(sys.argv[1:] if argv is None else argv)
    pv, view, out = build(args)
    if args.screenshot:
        pv.SaveScreenshot(os.path.abspath(args.screenshot), view, ImageResolution=list(view.ViewSize))
        out["screenshot"] = os.path.abspath(args.screenshot)
    if args.state:
        pv.SaveState(os.path.abspath(args.state))
        out["state"] = os.path.abspath(args.state)
    print(json.dumps(out))


if __name__ == "__main__":
    main()
