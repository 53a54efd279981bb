"""The browser tests' pixel checks (tests/pixels.py) fail where they should: on a deliberately broken view.

The views are rendered here off-screen, as the live view renders them in the kernel, with the explorer's
*part only* on (the browser tests' mask of the part's pixels). A frozen clip (the plane moves, the cut does
not) and a blank part (one flat colour) must fail the checks that the working view passes; the whole frame
still changes with the widget's move, and the colour bar alone passed the whole-frame check of before.
"""

from __future__ import annotations

import dataclasses

import numpy as np
import pytest

import cpsph

pytest.importorskip("ipywidgets")
pytest.importorskip("pyvista")
from pixels import hue_bins, part_changed, part_drawn, part_mask  # noqa: E402


@pytest.fixture(scope="module")
def box():
    return cpsph.run(cpsph.load_case("dirichlet-constant", n=9, dt="auto", t_end=0.1, outputs=(0.02, 0.05, 0.1)))


def shot(view, p=None) -> np.ndarray:
    own = p is None
    p = p if p is not None else view.plotter()
    view.draw(p)
    p.render()
    a = p.screenshot(return_img=True).astype(np.int16)
    if own:
        p.close()
    return a


def whole_frame_drawn(a) -> bool:
    """The check of before: the whole frame's grey spread and hues (8 of 24), colour bar included."""
    return a.mean(axis=2).std() > 12 and hue_bins(a) >= 8


def explorer(result):
    from cpsph.viz.explore import Explorer

    view = Explorer(result, backend="none", window_size=(480, 320), plots=False)
    return view


def test_working_view_passes(box):
    view = explorer(box)
    view.part_only.value = True
    a = shot(view)
    assert part_drawn(a) and 0.1 < part_mask(a).mean() < 0.9
    view.position.value = 0.26
    b = shot(view)
    assert part_drawn(b) and part_changed(a, b)
    view.times.value = 0
    assert part_changed(b, shot(view))
    view.fields.value = "error"
    assert part_changed(b, shot(view))


def test_frozen_clip_fails_changed(box, monkeypatch):
    """The plane moves (its widget with it) but the cut stays: the part's pixels do not change."""
    from cpsph.viz.explore import Explorer

    view = explorer(box)
    p = view.plotter()
    view.add_widgets(p)
    centre = view._origin()
    monkeypatch.setattr(Explorer, "_origin", lambda self: centre)  # the clip's plane, frozen at x = 0.5
    before = shot(view, p)
    view.position.value = 0.26
    p.widgets.plane_widgets[0].SetOrigin(0.26, 0.5, 0.5)  # the widget follows the slider, as in the live view
    after = shot(view, p)
    assert np.abs(after - before).mean() > 0.3  # the whole frame changed: the widget moved over the part
    view.part_only.value = True
    assert not part_changed(shot(view, p), shot(view, p))  # the part itself: no change, the check fails
    monkeypatch.undo()  # the same steps on the working view pass
    view.position.value = 0.5
    a = shot(view, p)
    view.position.value = 0.26
    assert part_changed(a, shot(view, p))
    p.close()


def test_blank_part_fails_drawn(box):
    """A part in one flat colour: the colour bar alone made the frame look drawn; the part's pixels do not."""
    flat = dataclasses.replace(box, fields=[np.full_like(f, 0.7) for f in box.fields],
                               exact=[np.full_like(f, 0.7) for f in box.fields])  # fmt: skip
    view = explorer(flat)
    assert whole_frame_drawn(shot(view))  # the check of before: the bar's hues pass it
    view.part_only.value = True
    a = shot(view)
    assert part_mask(a).mean() > 0.1 and not part_drawn(a)  # the part is there, and flat: it fails
    working = explorer(box)
    working.part_only.value = True
    assert part_drawn(shot(working))
