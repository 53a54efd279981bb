"""Exactly rounded sums (cpsph.sums): one answer whatever the order or the split into ranks."""

import math

import numpy as np
import pytest

from cpsph import sums


@pytest.mark.parametrize("n", [0, 1, 7, 1000, 20_000])
def test_total_is_fsum_and_independent_of_order_and_split(n):
    rng = np.random.default_rng(n)
    v = rng.standard_normal(n) * 10.0 ** rng.uniform(-12, 12, n)
    exact = math.fsum(v.tolist())
    assert sums.total(v) == exact
    assert sums.total(v[::-1]) == exact
    parts = [sums.partials(v[k::3]) for k in range(3)]  # three "ranks" holding interleaved particles
    assert sums.combine(parts) == exact and sums.combine(parts[::-1]) == exact


def test_cancellation_that_plain_sums_get_wrong():
    v = np.array([1e16, 1.0, -1e16, 1.0])
    assert sums.total(v) == 2.0
    assert sums.dot([1e8, 1.0, -1e8], [1e8, 1.0, 1e8]) == 1.0


def test_non_finite_values_propagate():
    assert math.isnan(sums.total([1.0, np.nan]))
    assert sums.total([np.inf, 1.0]) == np.inf
    assert sums.total([1e308, 1e308]) == np.inf
