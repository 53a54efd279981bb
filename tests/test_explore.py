"""The 3-D explorer's state and linked plots, the point sampler, the case explorer's model and `cpsph explore`.

Headless: the explorer is built with ``backend="none"`` (controls, state, probe and line, no rendering) or
``"static"``; the browser tests (tests/test_browser.py) drive the live view.
"""

import argparse
import socket
import subprocess
import sys

import numpy as np
import pytest

import cpsph

pytest.importorskip("ipywidgets")
pytest.importorskip("matplotlib")


@pytest.fixture(scope="module")
def box():
    return cpsph.run(cpsph.load_case("dirichlet-constant", n=9, dt="auto", t_end=0.1, outputs=(0.02, 0.05, 0.1)))


@pytest.fixture(scope="module")
def cylinder():
    return cpsph.run(cpsph.load_case("cylinder-mixed", n=9, t_end=0.02, outputs=(0.01, 0.02)))


def test_controls_change_the_state(box):
    from cpsph.viz.explore import Explorer

    view = Explorer(box, backend="none")
    s = view.state()
    assert (s["k"], s["field"], s["clim_mode"], s["cut"], s["axis"]) == (2, "T", "fixed", "clip", "x")
    assert s["position"] == pytest.approx(0.5)
    fixed = view.clim()
    view.times.value = 0
    assert view.state()["t"] == pytest.approx(0.02) and view.clim() == fixed  # fixed over the outputs
    view.clim_mode.value = "per time"
    assert view.clim()[1] == pytest.approx(box.fields[0].max())
    view.times.value = 2
    assert view.clim()[1] == pytest.approx(box.fields[2].max()) and view.clim()[1] < fixed[1]  # T decays
    view.times.value = 0
    view.fields.value = "error"
    lo, hi = view.clim()
    assert lo == -hi and hi == pytest.approx(np.abs(box.fields[0] - box.exact[0]).max())
    view.axis.value = "z"
    assert (view.position.min, view.position.max, view.position.value) == (0.0, 1.0, 0.5)
    view.position.value = 0.25
    mesh, _ = view.meshes()  # the clip keeps z <= 0.25
    assert mesh.bounds[5] == pytest.approx(0.25) and mesh.bounds[4] == pytest.approx(0.0)
    assert "error" in mesh.array_names
    view.cut.value = "slice"
    mesh, _ = view.meshes()
    np.testing.assert_allclose(mesh.points[:, 2], 0.25)
    assert view.state() == {**view.state(), "field": "error", "cut": "slice", "axis": "z", "position": 0.25}


def test_static_backend_redraws(box):
    from cpsph.viz.explore import Explorer

    view = Explorer(box, backend="static", window_size=(200, 160))
    first = view.image.value
    view.times.value = 0
    assert view.image.value[:8] == b"\x89PNG\r\n\x1a\n" and view.image.value != first


def test_probe_at_a_particle_is_the_stored_history(box):
    from cpsph.viz import probe

    i = int(np.argmin(np.linalg.norm(box.x - [0.5, 0.5, 0.5], axis=1)))  # a lattice node
    T = probe.history(box, box.x[i])
    np.testing.assert_allclose(T, [f[i] for f in box.fields], rtol=1e-12, atol=1e-14)
    exact = probe.exact_history(box, box.x[i])  # the exact solution at the point itself
    np.testing.assert_allclose(exact, [e[i] for e in box.exact], rtol=1e-12)
    for k, o in enumerate(box.errors):  # numeric against exact: within the run's own max error
        assert abs(T[k] - exact[k]) <= o["max_abs_error"] * (1 + 1e-9)
    np.testing.assert_allclose(probe.history(box, box.x[i], "error"), T - exact, atol=1e-12)


def test_probe_between_nodes_and_through_the_widgets(box):
    from cpsph.viz.explore import Explorer

    view = Explorer(box, backend="none")
    p = np.array([0.43, 0.51, 0.37])  # inside a cell: trilinear from its 8 nodes
    for c, v in zip(view.probe, p):
        c.value = float(v)
    from cpsph.viz.probe import exact_history

    exact = exact_history(box, p)
    np.testing.assert_allclose(view.probe_exact, exact)
    scale = max(float(np.max(np.abs(f))) for f in box.fields)
    # the method's error (E2 ~ 1e-2 here) plus the trilinear interpolation's, O(h^2) with h = 1/8
    assert np.max(np.abs(view.probe_values - exact)) < 0.03 * scale
    assert view.history_image.value[:4] == b"\x89PNG"


def test_line_profile_matches_the_exact_solution(box):
    from cpsph.viz.explore import Explorer
    from cpsph.viz.probe import profile

    s, T, exact = profile(box, 2, (0.5, 0.5, 0.0), (0.5, 0.5, 1.0))
    assert s[0] == 0.0 and s[-1] == pytest.approx(1.0) and len(s) >= 17
    scale = float(np.max(np.abs(box.fields[2])))
    assert np.max(np.abs(T - exact)) < 0.03 * scale and abs(T[0] - exact[0]) < 1e-9  # the face holds the exact
    nodes = np.isclose(s * 8, np.round(s * 8))  # the samples on lattice nodes carry the stored values
    ids = [int(np.argmin(np.linalg.norm(box.x - [0.5, 0.5, z], axis=1))) for z in s[nodes]]
    np.testing.assert_allclose(T[nodes], box.fields[2][ids], atol=1e-12)
    view = Explorer(box, backend="none")
    view.line_a.value, view.line_b.value = "0.5, 0.5, 0", "0.5, 0.5, 1"
    np.testing.assert_allclose(view.profile_values, T)
    view.times.value = 0  # the profile follows the time shown
    np.testing.assert_allclose(view.profile_values, profile(box, 0, (0.5, 0.5, 0.0), (0.5, 0.5, 1.0))[1])


def test_probe_sampling_off_the_lattice(cylinder):
    """The probe samples as cpsph run's [report] points do (cpsph.discretise.interpolate.at_points): exact for a
    linear field between the cylinder's ring particles, and a particle's own value on it."""
    from cpsph.viz.probe import sample

    x = cylinder.x
    rng = np.random.default_rng(1)
    pts = x[rng.choice(len(x), 5)] * 0.98 + 0.01
    linear = 2.0 + x @ [0.3, -1.1, 0.7]
    np.testing.assert_allclose(sample(cylinder, linear, pts), 2.0 + pts @ [0.3, -1.1, 0.7], rtol=1e-9)
    np.testing.assert_allclose(sample(cylinder, cylinder.fields[1], x[[3, 17]]), cylinder.fields[1][[3, 17]])


def test_cylinder_explorer_points(cylinder):
    from cpsph.viz.explore import Explorer

    view = Explorer(cylinder, backend="none")
    mesh, size = view.meshes()
    assert size > 0 and mesh.n_points < len(cylinder.x)  # the clip keeps the particles behind the plane
    assert mesh.points[:, 0].max() <= view.position.value + 1e-9


def test_case_session_caches_and_charts(tmp_path):
    from cpsph.viz.app import CaseSession

    session = CaseSession(tmp_path)
    seen = []
    first = session.run("dirichlet-constant", n=9, t_end=0.05, progress=seen.append)
    assert not first.from_cache and seen[-1] == 1.0 and seen == sorted(seen)
    second = session.run("dirichlet-constant", n=9, t_end=0.05, progress=seen.append)
    assert second.from_cache
    np.testing.assert_array_equal(second.fields[-1], first.fields[-1])
    pts = session.chart_points("dirichlet-constant")
    assert len(session.runs) == 2 and session.runs[1]["from_cache"]
    assert len(pts["session"]) == 1 and pts["cache"] == []  # one entry, this session's: charted once
    assert pts["session"][0]["e2"] == pytest.approx(first.errors[-1]["e2"])
    own = first.setup_s + first.wall_s - pts["session"][0]["compile_s"]  # the run's own: compiling apart
    assert pts["session"][0]["compile_s"] >= 0 and pts["session"][0]["seconds"] == pytest.approx(own, abs=2e-4)
    (cached,) = CaseSession(tmp_path).chart_points("dirichlet-constant")["cache"]  # another session: from disk
    assert cached["n"] == 9 and cached["compile_s"] == pytest.approx(pts["session"][0]["compile_s"], abs=1e-4)
    assert cached["seconds"] == pytest.approx(own, abs=1e-3)
    assert session.chart("dirichlet-constant")[:4] == b"\x89PNG" and session.error_chart()[:4] == b"\x89PNG"


def test_explorer_reads_no_cache_file():
    """viz/app asks runner/session for its runs and chart points: it imports nothing else of runner/ and opens
    no file itself (the cache's encoding is runner/'s alone)."""
    import ast
    import inspect

    import cpsph.viz.app as app

    tree = ast.parse(inspect.getsource(app))
    runner = {f"{n.module}" for n in ast.walk(tree) if isinstance(n, ast.ImportFrom) and "runner" in (n.module or "")}
    assert runner == {"runner.session"}, runner
    calls = {ast.unparse(n.func) for n in ast.walk(tree) if isinstance(n, ast.Call)}
    assert not {c for c in calls if c.endswith(("np.load", "loads", "read_text", "open", "glob"))}, calls


def test_cache_summaries_and_timing_sidecar(tmp_path):
    """The cache's summaries skip unreadable entries and entries of another case; a broken or missing timing
    sidecar reads as None (not known), a written one as its value rounded to 0.1 ms."""
    import json

    from cpsph.runner.cache import store_compile, stored_compile, summaries

    good = {"case": "a-case", "n": 5}
    np.savez(tmp_path / "a-case-1.npz", result=np.array(json.dumps({"summary": good})))
    np.savez(tmp_path / "a-case-2.npz", result=np.array(json.dumps({"summary": {"case": "a-case-other"}})))
    (tmp_path / "a-case-3.npz").write_bytes(b"not a zip file")
    assert summaries("a-case", tmp_path) == [(tmp_path / "a-case-1.npz", good)]
    assert summaries("a-case", tmp_path / "none") == []
    path = tmp_path / "a-case-1.npz"
    assert stored_compile(path) is None
    assert store_compile(path, 1.234567) and stored_compile(path) == 1.2346
    path.with_suffix(".compile.json").write_text("{broken")
    assert stored_compile(path) is None


def test_explore_port_in_use_is_bad_input():
    from cpsph.errors import CaseError
    from cpsph.tools import explore

    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        s.listen()
        args = argparse.Namespace(case=None, port=s.getsockname()[1], n=None, method=None, sigma=None,
                                  integrator=None)  # fmt: skip
        with pytest.raises(CaseError, match="--port"):
            explore.main(args)


def test_cpsph_explore_bad_case_exits_2_with_one_line():
    proc = subprocess.run([sys.executable, "-m", "cpsph", "explore", "no-such-case"], capture_output=True, text=True,
                          timeout=120)  # fmt: skip
    assert proc.returncode == 2, proc.stderr
    lines = proc.stderr.strip().splitlines()
    assert len(lines) == 1 and lines[0].startswith("cpsph: error: ") and "no-such-case" in lines[0], proc.stderr


@pytest.mark.parametrize("port", ["70000", "0", "http"])
def test_cpsph_explore_bad_port(port, capsys):
    from cpsph.tools.cli import main

    assert main(["explore", "dirichlet-constant", "--port", port]) == 2
    lines = capsys.readouterr().err.strip().splitlines()
    assert len(lines) == 1 and "--port" in lines[0] and "1-65535" in lines[0]


def test_boundary_quantities_replace_the_field(box):
    from cpsph.viz.explore import Explorer

    view = Explorer(box, backend="none", plots=False)
    assert list(view.fields.options) == ["T", "T_exact", "error"] and "flux" in view.boundary.options
    view.boundary.value = "flux"
    view.cut.value = "none"
    mesh, size = view.meshes()  # the boundary particles, coloured by their inward flux
    on = np.isfinite(box.boundary_flux[view.k])
    assert view.field == "flux" and size > 0 and mesh.n_points == on.sum() < len(box.x)
    np.testing.assert_allclose(mesh.point_data["flux"], box.boundary_flux[view.k][on])
    every = np.concatenate(box.boundary_flux)
    every = every[np.isfinite(every)]
    assert view.clim() == (every.min(), every.max())  # fixed: over every output
    view.clim_mode.value = "per time"
    assert view.clim() == (box.boundary_flux[view.k][on].min(), box.boundary_flux[view.k][on].max())
    view.boundary.value = "off"
    assert view.field == "T"


def _display(p, world):
    """The display pixel (VTK's, from the bottom left) of world point ``world`` in plotter ``p``."""
    r = p.renderer
    r.SetWorldPoint(*world, 1.0)
    r.WorldToDisplay()
    return r.GetDisplayPoint()[:2]


@pytest.mark.parametrize("cut", ["clip", "slice", "none"])
def test_right_click_picks_the_part_not_the_widgets(box, cut):
    """Right-clicks over the whole view, through the plane widget, the line and its handles: every probe
    lands in the part, while a picker that sees every prop (as before) hits the widgets outside it."""
    pytest.importorskip("pyvista")
    from vtkmodules.vtkRenderingCore import vtkCellPicker

    from cpsph.viz.explore import Explorer
    from cpsph.viz.probe import in_part

    view = Explorer(box, backend="none", window_size=(320, 240))
    view.cut.value = cut
    p = view.plotter()
    view.add_widgets(p)
    view.plots = False  # the widgets are on: the picks need no history plots
    p.render()
    anything = vtkCellPicker()  # the old right click's: pyvista's cell picker, every prop, its tolerance
    anything.SetTolerance(0.025)
    picked, outside_before = [], 0
    for x in range(6, 320, 22):
        for y in range(6, 240, 22):
            got = view.pick(x, y, p)
            if got is not None:
                picked.append(got)  # where it hit, before any move into the part: none was needed
                assert view.probe_note is None
                np.testing.assert_allclose(view.probe_point, got)
            if anything.Pick(x, y, 0, p.renderer) and anything.GetCellId() >= 0:
                outside_before += not in_part(box, anything.GetPickPosition())[0]
    picked = np.array(picked)
    assert len(picked) > 15 and in_part(box, picked).all()
    assert picked.min() >= -1e-6 and picked.max() <= 1 + 1e-6  # the unit cube
    if cut != "none":
        assert outside_before > 0  # the plane widget reaches past the part: it was hit there
        # through the translucent plane at the centre of the cut: the cut face (clip) or the section (slice)
        got = view.pick(*_display(p, (0.5, 0.5, 0.5)), p)
        np.testing.assert_allclose(got, (0.5, 0.5, 0.5), atol=0.05)
        assert abs(got[0] - 0.5) < 1e-6
    p.close()


def test_probe_and_line_outside_move_to_the_nearest_particle(box, cylinder):
    from cpsph.viz.explore import Explorer

    view = Explorer(box, backend="none")
    for c, v in zip(view.probe, (0.3497, 0.684, 1.125)):  # the probe, above the cube
        c.value = v
    i = int(np.argmin(np.linalg.norm(box.x - [0.3497, 0.684, 1.125], axis=1)))
    np.testing.assert_allclose(view.probe_point, box.x[i])
    assert "outside the part" in view.probe_note
    np.testing.assert_allclose(view.probe_values, [f[i] for f in box.fields], atol=1e-12)  # the particle's own
    view.line_b.value = "1.085, 0.385, 0.131"  # the dragged end
    end = view.line[1]
    assert end.max() <= 1.0 and "outside the part" in view.line_note
    for c, v in zip(view.probe, (0.4, 0.5, 0.6)):  # back inside: no note
        c.value = v
    assert view.probe_note is None
    np.testing.assert_allclose(view.probe_point, (0.4, 0.5, 0.6))
    round_ = Explorer(cylinder, backend="none")  # the cylinder's box corner is outside the part
    for c, v in zip(round_.probe[::-1], (0.5, 0.95, 0.95)):  # z, y, then x: the last leaves the part
        c.value = v
    assert np.hypot(*round_.probe_point[:2]) <= 1 + 1e-9 and round_.probe_note


def test_right_drag_on_the_line_does_not_rescale_it(box):
    pytest.importorskip("pyvista")
    from cpsph.viz.explore import Explorer

    view = Explorer(box, backend="none", window_size=(320, 240))
    view.cut.value = "none"
    p = view.plotter()
    view.add_widgets(p)
    p.render()
    before = [q.copy() for q in view.line]
    rep = view._line_widget.GetRepresentation()
    iren = p.iren.interactor
    x, y = _display(p, 0.5 * (before[0] + before[1]))  # the middle of the line
    iren.SetEventInformation(int(x), int(y))
    iren.InvokeEvent("MouseMoveEvent")  # the pointer comes over the line: the widget's hover state
    assert rep.GetInteractionState() == rep.OnLine
    iren.InvokeEvent("RightButtonPressEvent")
    for dy in range(1, 40, 4):
        iren.SetEventInformation(int(x), int(y) + dy)
        iren.InvokeEvent("MouseMoveEvent")
    iren.InvokeEvent("RightButtonReleaseEvent")
    np.testing.assert_allclose(rep.GetPoint1WorldPosition(), before[0], atol=1e-12)
    np.testing.assert_allclose(rep.GetPoint2WorldPosition(), before[1], atol=1e-12)
    np.testing.assert_allclose(view.line[0], before[0])
    np.testing.assert_allclose(view.line[1], before[1])
    p.close()


def test_right_click_on_particles_picks_a_particle(cylinder):
    """Parts drawn as particles (the cylinder's rings): a pick is a particle of the part, never a point near it."""
    pytest.importorskip("pyvista")
    from cpsph.viz.explore import Explorer

    view = Explorer(cylinder, backend="none", window_size=(320, 240))
    p = view.plotter()
    view.add_widgets(p)
    view.plots = False
    p.render()
    got = [g for x in range(6, 320, 22) for y in range(6, 240, 22) if (g := view.pick(x, y, p)) is not None]
    assert len(got) > 10
    distance = np.min(np.linalg.norm(cylinder.x[None, :, :] - np.array(got)[:, None, :], axis=2), axis=1)
    assert distance.max() < 1e-9 and view.probe_note is None
    p.close()


@pytest.mark.parametrize("which", ["box", "cylinder"])
def test_region_legend_names_the_regions(which, request):
    """The region view's bar: one colour per region, each labelled with its name (the cube has one region:
    one colour, not a 10-colour bar from -0.5 to 0.5)."""
    pytest.importorskip("pyvista")
    from cpsph.viz.explore import Explorer

    result = request.getfixturevalue(which)
    names = list(result.boundary["names"])
    view = Explorer(result, backend="none", plots=False)
    view.boundary.value = "region"
    assert view.clim() == (-0.5, len(names) - 0.5)
    p = view.plotter()
    (bar,) = p.scalar_bars.values()
    lut = bar.GetLookupTable()
    assert lut.GetNumberOfTableValues() == len(names)
    assert [lut.GetAnnotation(i) for i in range(lut.GetNumberOfAnnotatedValues())] == names
    assert not bar.GetDrawTickLabels()  # no numbers beside the names
    p.close()


def test_chart_time_leaves_compiling_apart(box):
    """numba's compile events are summed as the union of their outermost spans and taken off the run's time."""
    from types import SimpleNamespace

    from cpsph.runner.session import compile_seconds, point

    def ev(start):
        return SimpleNamespace(is_start=start, is_end=not start)

    buffer = [(10.0, ev(True)), (11.0, ev(True)), (12.0, ev(False)), (15.0, ev(False)), (20.0, ev(True)),
              (20.5, ev(False))]  # fmt: skip
    assert compile_seconds(buffer) == pytest.approx(5.5)  # 10-15 (a compile nested in it) and 20-20.5
    total = box.setup_s + box.wall_s
    p = point(box, compile_s=0.25 * total)
    assert p["seconds"] == pytest.approx(0.75 * total) and p["compile_s"] == pytest.approx(0.25 * total)
    assert point(box)["seconds"] == pytest.approx(total) and point(box)["compile_s"] is None
