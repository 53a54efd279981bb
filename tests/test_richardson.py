"""The Richardson/GCI formulas (cpsph.runner.richardson) on sequences whose answer is known exactly."""

import math

import pytest

from cpsph.runner import richardson as R


@pytest.mark.parametrize("p", [0.85, 2.0, 4.0])
@pytest.mark.parametrize("h", [[0.1, 0.15, 0.225], [0.05, 0.0769, 0.111]])
def test_pure_power_gives_its_order_and_limit(p, h):
    """phi = 3 + 5 h^p: the observed order is p and the extrapolation 3, for equal and unequal ratios."""
    values = [3.0 + 5.0 * s**p for s in h]
    out = R.study(values, h, formal_order=p)
    assert out["status"] == "converging" and out["asymptotic"]
    assert out["order"] == pytest.approx(p, abs=1e-8)
    assert out["extrapolated"] == pytest.approx(3.0, abs=1e-10)
    # the band is Fs = 1.25 times the true error of the finest level, exactly here
    assert out["safety_factor"] == 1.25
    assert out["error_estimate"] / (5.0 * h[0] ** p) == pytest.approx(1.25, rel=1e-8)
    assert R.effectivity(out["error_estimate"], abs(values[0] - 3.0)) == pytest.approx(1.25, rel=1e-8)


def test_higher_order_terms_leave_the_asymptotic_range_visible():
    """phi = h^2 + 40 h^3 at coarse spacings: the observed order is far from 2, the levels are called
    pre-asymptotic, and the band (Fs = 3, p capped at 2) still covers the true error."""
    h = [0.1, 0.15, 0.225]
    values = [s**2 + 40 * s**3 for s in h]
    out = R.study(values, h, formal_order=2.0)
    assert out["status"] == "converging"
    assert not out["asymptotic"] and out["order"] > 2.4
    assert out["safety_factor"] == 3.0 and out["order_used"] == 2.0
    assert out["error_estimate"] > values[0]  # the true error of the finest level is values[0] itself


def test_oscillating_and_diverging_are_results():
    h = [0.1, 0.15, 0.225]
    osc = R.study([1.0, 1.2, 0.7], h, 2.0)
    assert osc["status"] == "oscillating" and osc["order"] is None and osc["extrapolated"] is None
    assert osc["error_estimate"] == pytest.approx(0.25)  # half the range (Stern et al.)
    div = R.study([1.0, 1.1, 1.15], h, 2.0)  # the change grows as the spacing shrinks
    assert div["status"] == "diverging" and div["error_estimate"] is None
    unstable = R.study([math.nan, 1.1, 1.15], h, 2.0)
    assert unstable["status"] == "diverging" and "not finite" in unstable["note"]
    same = R.study([2.0, 2.0, 2.0], h, 2.0)
    assert same["status"] == "exact" and same["error_estimate"] == 0.0


def test_two_levels_take_the_formal_order_and_fs_3():
    out = R.study([1.0 + 0.01, 1.0 + 0.04], [0.1, 0.2], 2.0)
    assert out["safety_factor"] == 3.0
    assert out["extrapolated"] == pytest.approx(1.0)
    assert out["error_estimate"] == pytest.approx(0.03)


def test_norm_study_of_field_differences():
    """|F1 - F2| and |F2 - F3| of errors C h^2: order 2, and the band bounds |F1 - F| with Fs = 1.25."""
    h = [0.04, 0.06, 0.09]
    e = [7.0 * s**2 for s in h]
    out = R.norm_study([e[1] - e[0], e[2] - e[1]], h, 2.0)
    assert out["order"] == pytest.approx(2.0, abs=1e-9)
    assert out["error_estimate"] / e[0] == pytest.approx(1.25, rel=1e-9)


def test_prediction_inverts_the_power_law():
    assert R.predict_spacing(4e-3, 0.1, 2.0, 1e-3) == pytest.approx(0.05)


def test_a_large_last_step_still_converges():
    """Levels n = 51, 15, 11 (ratios 3.57 and 1.4): the change over the large step exceeds the change over the
    small one, yet the values converge (measured on the Dirichlet cube: 1.83349, 1.85701, 1.87997)."""
    h = [1 / 50, 1 / 14, 1 / 10]
    values = [1.83349, 1.85701, 1.87997]
    out = R.study(values, h, 2.0)
    assert out["status"] == "converging" and 1.8 < out["order"] < 2.0
    pure = R.study([1 + 3 * s**2 for s in h], h, 2.0)
    assert pure["order"] == pytest.approx(2.0, abs=1e-9) and pure["extrapolated"] == pytest.approx(1.0)


def test_no_extrapolation_far_from_the_asymptotic_range():
    """Observed order 0.08 against 2 (the cylinder's T_min at n = 13, 9, 6): a band, no extrapolated value."""
    out = R.study([88.0839, 85.2504, 81.8439], [1 / 6, 1 / 4, 1 / 2.5], 2.0)
    assert out["status"] == "converging" and out["order"] < 0.25 * 2.0
    assert out["extrapolated"] is None and out["error_estimate"] > 3 and "extrapolate" in out["note"]
