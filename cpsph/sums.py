"""Exactly rounded sums: one answer whatever the order, the thread count, the rank count or the machine.

A summary's norms, flows and stored heat are sums over particles. ``np.sum`` and ``np.dot`` add in an
order that depends on the SIMD width, BLAS's threads and, under MPI, on how the particles are split; two
runs of the same field then differ in the last bit (one ulp of ``e2`` between one process and two ranks
was seen on one machine and not on another). Here every sum is the exact sum rounded once,

.. math:: \\operatorname{total}(v) = \\operatorname{fl}\\Big(\\sum_i v_i\\Big),

which is unique: each rank reduces its values to Shewchuk's non-overlapping partials (an exact
representation of their sum, a few dozen numbers at most), the partials of all ranks are gathered, and
``math.fsum`` rounds their exact sum once. See Shewchuk, "Adaptive precision floating-point arithmetic and
fast robust geometric predicates", Discrete Comput. Geom. 18 (1997) 305; it is the algorithm of Python's
``math.fsum``. Products are formed elementwise first (``a * b``: one IEEE rounding each, the same
everywhere), never by a BLAS dot.
"""

from __future__ import annotations

import math

import numpy as np

from .config import exact_njit

_MAX_PARTIALS = 128  # non-overlapping doubles span the exponent range in at most about 40


@exact_njit
def _partials(values):
    """(partials, special): non-overlapping doubles whose exact sum is the sum of the finite ``values``, and
    the plain sum of the others (inf, nan; 0.0 when there are none). Compiled without fastmath: the
    error-free transformation ``lo = y - (hi - x)`` must not be reassociated."""
    p = np.zeros(_MAX_PARTIALS)
    m = 0
    special = 0.0
    for k in range(values.shape[0]):
        x = values[k]
        if not np.isfinite(x):
            special += x
            continue
        i = 0
        for j in range(m):
            y = p[j]
            if abs(x) < abs(y):
                x, y = y, x
            hi = x + y
            lo = y - (hi - x)
            if lo != 0.0:
                p[i] = lo
                i += 1
            x = hi
        if not np.isfinite(x):  # finite values whose sum overflows
            special += x
            m = i
            continue
        p[i] = x
        m = i + 1
    return p[:m].copy(), special


def partials(values) -> tuple[list, float]:
    """The exact representation of ``sum(values)`` (see :func:`_partials`) as a list and the special part."""
    v = np.ascontiguousarray(values, dtype=np.float64).ravel()
    p, special = _partials(v)
    return p.tolist(), float(special)


def combine(parts) -> float:
    """The correctly rounded total of several :func:`partials` results (any order gives the same number)."""
    special = sum(s for _, s in parts)
    if special != 0.0 or math.isnan(special):
        return float(special)
    return math.fsum(x for p, _ in parts for x in p)


def total(values) -> float:
    """``fl(sum(values))``: the exact sum of the values, rounded once."""
    return combine([partials(values)])


def dot(a, b) -> float:
    """``fl(sum(a_i b_i))`` over the elementwise rounded products."""
    return total(np.multiply(a, b))
