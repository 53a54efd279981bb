"""Pixel checks of a rendered view, judged on the part's own pixels (shared by the browser tests and
tests/test_view_checks.py, which shows each check failing on a deliberately broken view).

The part's pixels are a mask taken from the view drawn with the explorer's *part only* (no colour bar,
text, outline, marks or widgets) on its white background: every pixel that is not background. A view is
*drawn* when the part covers a real share of it and shows a colour map there (saturated pixels of the part
in at least MIN_HUES of 24 hue bins: a flat part has one, turbo over a field 8-20); two views *differ*
when the mean absolute difference over the part's pixels (the union of both masks) passes MIN_CHANGE.
"""

from __future__ import annotations

import io

import numpy as np

MIN_AREA = 0.005  # the part's share of the view (boundary particles alone: 1-2%)
MIN_HUES = 6  # of the 24 hue bins (15 degrees), among the part's saturated pixels
MIN_CHANGE = 1.0  # mean |difference| (0-255) over the part's pixels
BACKGROUND_TOL = 24  # a pixel this close (max over RGB) to the white background is background


def image(png: bytes) -> np.ndarray:
    from PIL import Image

    return np.asarray(Image.open(io.BytesIO(png)).convert("RGB"), dtype=np.int16)


def part_mask(a: np.ndarray) -> np.ndarray:
    """The part's pixels of a part-only view: those not within BACKGROUND_TOL of white."""
    return (255 - a).max(axis=2) > BACKGROUND_TOL


def hue_bins(pixels: np.ndarray, min_pixels: int = 20) -> int:
    """How many of the 24 hue bins (15 degrees) hold at least ``min_pixels`` of the saturated ``pixels``
    (an ``(m, 3)`` array, 0-255)."""
    q = pixels.reshape(-1, 3) / 255.0
    hi, chroma = q.max(axis=1), np.ptp(q, axis=1)
    keep = (chroma > 0.25) & (hi > 0.2)
    (r, g, b), hi, chroma = q[keep].T, hi[keep], chroma[keep]
    hue = np.where(hi == r, ((g - b) / chroma) % 6, np.where(hi == g, (b - r) / chroma + 2, (r - g) / chroma + 4))
    return int((np.bincount((hue * 4).astype(int) % 24, minlength=24) >= min_pixels).sum())


def part_drawn(a: np.ndarray, colours: bool = True) -> bool:
    """The part covers MIN_AREA of the part-only view ``a`` and (``colours``) shows a colour map on it.
    ``colours=False`` for a view that is one colour by right (the regions of a one-region part)."""
    mask = part_mask(a)
    return mask.mean() >= MIN_AREA and (not colours or hue_bins(a[mask]) >= MIN_HUES)


def part_difference(a: np.ndarray, b: np.ndarray) -> float:
    """The mean absolute difference (0-255) of two part-only views over the part's pixels in either."""
    if a.shape != b.shape:
        return float("inf")
    mask = part_mask(a) | part_mask(b)
    return float(np.abs(a - b)[mask].mean()) if mask.any() else 0.0


def part_changed(a: np.ndarray, b: np.ndarray) -> bool:
    return part_difference(a, b) > MIN_CHANGE
