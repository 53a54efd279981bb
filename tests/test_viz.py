"""Pictures off-screen: the right size, not blank, both ends of the colour map present; the widgets
constructed headlessly and the static fallback; the on-disk cache."""

import numpy as np
import pytest

import cpsph

pytest.importorskip("pyvista")
pytest.importorskip("matplotlib")


@pytest.fixture(scope="module")
def box():
    return cpsph.run(cpsph.load_case("dirichlet-constant", n=9, dt="auto", t_end=0.1, outputs=(0.02, 0.1)))


@pytest.fixture(scope="module")
def cylinder():
    return cpsph.run(cpsph.load_case("cylinder-mixed", n=9, t_end=0.02, outputs=(0.01, 0.02)))


def cmap_ends(name="turbo"):
    from matplotlib import colormaps

    cmap = colormaps[name]
    return [np.array(cmap(v)[:3]) * 255 for v in (0.0, 1.0)]


def check_image(img, size, *, ends=True):
    """Right size, not blank, and (with no colour bar in the picture) the hot and cold ends both drawn."""
    assert img.shape == (size[1], size[0], 3), img.shape
    assert img.reshape(-1, 3).astype(float).std(axis=0).max() > 10.0  # pixel variance above a floor
    if ends:
        pixels = img.reshape(-1, 3).astype(float)
        for end in cmap_ends():
            near = np.linalg.norm(pixels - end, axis=1) < 40.0
            assert near.sum() > 20, f"colour {end} missing"


def test_image_data_is_the_lattice(box):
    from cpsph.viz.render import to_image

    grid = to_image(box, 1)
    assert grid.dimensions == (9, 9, 9) and grid.n_points == len(box.x)
    np.testing.assert_allclose(grid.points, box.x, atol=1e-12)
    np.testing.assert_array_equal(grid.point_data["T"], box.fields[1])
    np.testing.assert_allclose(grid.point_data["error"], box.fields[1] - box.exact[1])


def test_section_render(box, tmp_path):
    from cpsph.viz.render import render_box

    img = render_box(
        box, [0.02, 0.1], view="section", scalar_bar=False, window_size=(500, 240), filename=tmp_path / "s.png"
    )
    check_image(img, (500, 240))
    assert (tmp_path / "s.png").stat().st_size > 1000


@pytest.mark.parametrize("view", ["cutaway", "surface"])
def test_3d_render_with_colour_bar(box, view):
    from cpsph.viz.render import render_box

    check_image(render_box(box, 0.1, view=view, window_size=(300, 280)), (300, 280), ends=False)


def test_cylinder_section_and_points(cylinder):
    from cpsph.viz.render import render_cylinder_section, render_points

    img = render_cylinder_section(cylinder, [0.01], z=1.0, particles=False, scalar_bar=False, window_size=(260, 260))
    check_image(img, (260, 260))
    check_image(render_points(cylinder, 0.02, window_size=(240, 200)), (240, 200), ends=False)


def test_curves(box, cylinder, tmp_path):
    from cpsph.viz import curves
    from cpsph.viz.gallery import e2_table

    line = [((0.5, 0.5, 0.0), (0.5, 0.5, 1.0), "centre")]
    fig = curves.profile_plot(box, line, coord="z", filename=tmp_path / "p.png")
    marks = [ln for ln in fig.axes[0].lines if ln.get_linestyle() == "None"]
    assert len(marks) == 2 and len(marks[0].get_xdata()) == 9  # the particles on the line, per time
    small = cpsph.run(cpsph.load_case("dirichlet-constant", n=7, dt="auto", t_end=0.1, outputs=(0.02, 0.1)))
    fig = curves.e2_plot(e2_table([small, box]), filename=tmp_path / "e.png")
    assert any(ln.get_label() == "slope 2" for ln in fig.axes[0].lines)
    curves.radial_plot(cylinder, filename=tmp_path / "r.png")
    for name in ("p", "e", "r"):
        img = _read_png(tmp_path / f"{name}.png")
        assert img.std() > 0.05


def _read_png(path):
    from matplotlib.image import imread

    return imread(path)


def test_explore_widgets_headless(box):
    pytest.importorskip("ipywidgets")
    from cpsph.viz.interactive import Explorer, explore

    view = explore(box, frontend=True)
    assert isinstance(view, Explorer)
    assert [label for label, _ in view.times.options] == ["0.02", "0.1"]
    assert list(view.fields.options) == ["T", "T_exact", "error"]
    view.fields.value = "error"  # redraws through the observer
    view.times.value = 0
    p = view.plotter()
    assert any("error" in m.array_names for m in p.meshes)
    p.close()


def test_explore_static_fallback(box, cylinder, tmp_path):
    from cpsph.viz.interactive import explore

    img = explore(box, field="T", frontend=False, scalar_bar=False, window_size=(300, 300), filename=tmp_path / "x.png")
    check_image(img, (300, 300), ends=False)
    check_image(explore(cylinder, frontend=False, window_size=(200, 200)), (200, 200), ends=False)


def test_profiles_widgets_and_fallback(box):
    pytest.importorskip("ipywidgets")
    from matplotlib.figure import Figure

    from cpsph.viz.interactive import Profiles, profiles

    line = [((0.5, 0.5, 0.0), (0.5, 0.5, 1.0), "centre")]
    view = profiles(box, line, frontend=True)
    assert isinstance(view, Profiles)
    view.fields.value = "error"
    assert view.figure.axes[0].get_ylabel() == "T - T exact"
    assert isinstance(profiles(box, line, frontend=False), Figure)


def test_cache_round_trip(tmp_path):
    from cpsph.runner.cache import cached_run, key

    case = cpsph.load_case("neumann-cube", n=5, t_end=0.05)
    first = cached_run(case, directory=tmp_path)
    second = cached_run(case, directory=tmp_path)
    assert not first.from_cache and second.from_cache
    assert second.summary() == first.summary()
    np.testing.assert_array_equal(second.fields[-1], first.fields[-1])
    np.testing.assert_array_equal(second.exact[-1], first.exact[-1])
    assert key(case) != key(case.replace(n=7)) and key(case) != key(case.replace(method="sph"))
    assert cached_run(case, directory=tmp_path, refresh=True).from_cache is False
