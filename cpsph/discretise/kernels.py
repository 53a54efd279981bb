"""The quintic spline kernel (Morris 1996; Liu & Liu 2003, eq. 3.11), support radius 3h, in 3-D.

.. math::

    W(q, h) = \\alpha \\begin{cases}
        (3-q)^5 - 6(2-q)^5 + 15(1-q)^5 & 0 \\le q < 1 \\\\
        (3-q)^5 - 6(2-q)^5 & 1 \\le q < 2 \\\\
        (3-q)^5 & 2 \\le q < 3 \\\\
        0 & q \\ge 3
    \\end{cases}, \\qquad q = r/h, \\quad \\alpha = \\frac{1}{120 \\pi h^3}.

The 3-D normalisation: :math:`\\int_0^3 4 \\pi q^2 (\\ldots) \\, dq = 120 \\pi`, so that W integrates to 1 over its
support (``tests/test_kernels.py::test_normalised_exactly``). The 3/(359 pi h^3) often quoted for this kernel
integrates to 360/359 (about 1.0028); 7/(478 pi h^2) is the 2-D constant.

Pure numba functions of a scalar distance; the paper uses h = 1.1 d0 (section 3.1).
"""

from __future__ import annotations

import math

from ..config import njit

SUPPORT = 3.0  # support radius in units of h


@njit(inline="always")
def quintic_w(r, h):
    """W(r, h)."""
    q = r / h
    if q >= 3.0:
        return 0.0
    w = (3.0 - q) ** 5
    if q < 2.0:
        w -= 6.0 * (2.0 - q) ** 5
        if q < 1.0:
            w += 15.0 * (1.0 - q) ** 5
    return w * 1.0 / (120.0 * math.pi * h * h * h)


@njit(inline="always")
def quintic_dwdr(r, h):
    """dW/dr (r, h); the gradient is dW/dr * x_ij / r."""
    q = r / h
    if q >= 3.0:
        return 0.0
    d = -5.0 * (3.0 - q) ** 4
    if q < 2.0:
        d += 30.0 * (2.0 - q) ** 4
        if q < 1.0:
            d -= 75.0 * (1.0 - q) ** 4
    return d * 1.0 / (120.0 * math.pi * h * h * h * h)


def stencil_radius(h_factor: float) -> int:
    """Largest integer offset, in spacings, inside the support ``SUPPORT * h`` of ``h = h_factor d0``."""
    return int(math.floor(SUPPORT * h_factor * (1 - 1e-12)))
