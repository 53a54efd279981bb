"""Richardson extrapolation and the grid convergence index of three (or two) refinement levels.

The estimate of a quantity's discretisation error when no exact solution exists (Roache 1994; Celik et al.,
J. Fluids Eng. 130, 078001, 2008; ASME V&V 20), for levels 1 (finest), 2, 3 with spacings
``h1 < h2 < h3``, ratios ``r21 = h2/h1``, ``r32 = h3/h2`` (not necessarily equal) and values ``phi``:

.. math::

    \\varepsilon_{21} = \\phi_2 - \\phi_1, \\quad \\varepsilon_{32} = \\phi_3 - \\phi_2, \\quad
    R = \\varepsilon_{21} / \\varepsilon_{32}

- ``R > 0`` and ``|e32 / e21| > ln r32 / ln r21``: monotone convergence (with equal ratios: ``0 < R < 1``; with
  unequal ones the change over a large refinement may exceed the change over a small one and still converge).
  The observed order ``p`` solves ``|eps32 / eps21| = r21^p (r32^p - 1) / (r21^p - 1)`` (Celik's fixed point,
  solved here by bisection; its left side rises from ``ln r32 / ln r21`` at ``p -> 0``), the extrapolated value
  is ``phi_ext = phi1 + (phi1 - phi2) / (r21^p - 1)``, the error band of the finest level
  ``U = Fs |eps21| / (r21^p - 1)`` and the GCI ``U / |phi1|``.
- ``R < 0``: oscillating. No order and no extrapolation; the band is half the range of the three values
  (Stern et al., J. Fluids Eng. 123, 793, 2001), stated as such.
- ``R > 0`` and ``|e32 / e21| <= ln r32 / ln r21``: diverging (or stalled): no positive order fits, no estimate.
- both differences below ``ROUNDOFF`` (1e-8) of the values: the levels agree to round-off and the steady solver's
  tolerance (a prescribed value, a conserved one, a solution the scheme reproduces).

An observed order below a quarter of the formal one gives no extrapolated value: ``1 / (r21^p - 1)`` grows without
bound as ``p -> 0`` and the value would be an artefact (a temperature above the largest one held). The band
(with ``p`` as observed) still says how uncertain the finest level is.

The safety factor ``Fs`` is Roache's 1.25 when the observed order lies within ``ASYMPTOTIC`` of the scheme's
formal order (the levels are in the asymptotic range), else 3 with ``p`` capped at the formal order: far from
the asymptotic range the observed order says little, and a larger order would shrink the band. The three-level
check ``GCI32 / (r21^p GCI21) = 1`` is an identity for the ``p`` computed from the same three levels, so it is
not used; the observed order against the formal one is the test that can fail. docs/verification.md has the
procedure and what was measured with it.

Two levels (a time-step study with two steps) take the formal order and ``Fs = 3``.

Vector quantities (a profile, the whole field) use norms of the differences between levels instead of
``eps21``, ``eps32`` (:func:`norm_study`): the same order equation, and the band bounds the norm of the finest
level's error.
"""

from __future__ import annotations

import math

import numpy as np

FS_ASYMPTOTIC = 1.25  # Roache's factor of safety, three levels in the asymptotic range
FS_CAUTIOUS = 3.0  # two levels, or an observed order far from the formal one
ASYMPTOTIC = 0.2  # |p / p_formal - 1| at most this: the levels are in the asymptotic range
ROUNDOFF = 1e-8  # differences below this times the values' scale: round-off and the steady solver's tolerance
P_MAX = 20.0
EXTRAPOLATES = 0.25  # an observed order below this fraction of the formal one gives no extrapolated value


def observed_order(ratio_e: float, r21: float, r32: float) -> float:
    """The ``p`` with ``r21^p (r32^p - 1) / (r21^p - 1) = ratio_e`` (``ratio_e = |eps32 / eps21| > 0``).

    The left side rises from ``ln r32 / ln r21`` at ``p -> 0``; below that no positive order fits and 0 is
    returned. Above ``P_MAX`` the order is reported as ``P_MAX``.
    """

    def g(p):
        return p * math.log(r21) + math.log(math.expm1(p * math.log(r32)) / math.expm1(p * math.log(r21)))

    target = math.log(ratio_e)
    lo, hi = 1e-9, P_MAX
    if g(lo) >= target:
        return 0.0
    if g(hi) <= target:
        return P_MAX
    for _ in range(200):  # bisection: g is increasing, and 200 halvings reach double precision
        mid = 0.5 * (lo + hi)
        if g(mid) < target:
            lo = mid
        else:
            hi = mid
        if hi - lo < 1e-13:
            break
    return 0.5 * (lo + hi)


def _least_ratio(r21: float, r32: float) -> float:
    """``|e32 / e21|`` at which the observed order falls to 0: below it the changes do not converge."""
    return math.log(r32) / math.log(r21)


def _stalled(change32, change21, ratios) -> str:
    if change21 >= change32:
        return f"the change grows under refinement: {change32:.3g} then {change21:.3g}"
    return (f"the changes {change32:.3g} then {change21:.3g} shrink more slowly than the spacings do (ratios "
            f"{ratios[1]:.3g} then {ratios[0]:.3g}): no positive order fits, stalled")  # fmt: skip


def _scale(values) -> float:
    return max((abs(v) for v in values), default=0.0)


def study(values, spacings, formal_order: float) -> dict:
    """The estimate from levels ``values`` at ``spacings`` (finest first; two or three levels).

    Returns a dict: ``status`` ("converging" | "oscillating" | "diverging" | "exact"), ``order`` (observed,
    or None), ``formal_order``, ``asymptotic`` (bool), ``safety_factor``, ``extrapolated`` (or None),
    ``error_estimate`` (the band U of the finest level, in the quantity's units, or None), ``gci`` (U over
    |phi1|, or None), ``ratios``, and ``note``: one plain sentence saying what the levels show.
    """
    phi = [float(v) for v in values]
    h = [float(s) for s in spacings]
    if len(phi) not in (2, 3) or len(h) != len(phi):
        raise ValueError("two or three levels, finest first")
    if any(not math.isfinite(v) for v in phi):
        return _result("diverging", formal_order, note="a level is not finite (an unstable run)")
    ratios = [h[i + 1] / h[i] for i in range(len(h) - 1)]
    if any(r <= 1 for r in ratios):
        raise ValueError(f"spacings must grow from the finest level: {h}")
    scale = max(_scale(phi), 1e-300)
    eps = [phi[i + 1] - phi[i] for i in range(len(phi) - 1)]  # eps21, eps32
    tiny = ROUNDOFF * scale
    if all(abs(e) <= tiny for e in eps):
        return _result("exact", formal_order, extrapolated=phi[0], error=0.0, phi1=phi[0], ratios=ratios,
                       note="the levels agree to 1e-8 (round-off, solver tolerance)")  # fmt: skip
    if len(phi) == 2:
        p = formal_order
        U = FS_CAUTIOUS * abs(eps[0]) / (ratios[0] ** p - 1)
        out = _result("converging", formal_order, order=None, fs=FS_CAUTIOUS, phi1=phi[0], ratios=ratios,
                      extrapolated=phi[0] + (phi[0] - phi[1]) / (ratios[0] ** p - 1), error=U,
                      note="two levels: the formal order assumed, Fs = 3")  # fmt: skip
        out["order_used"] = p
        return out
    e21, e32 = eps
    if abs(e32) <= tiny or (e21 / e32 > 0 and abs(e32 / e21) <= _least_ratio(*ratios)):
        return _result("diverging", formal_order, phi1=phi[0], ratios=ratios,
                       note=_stalled(abs(e32), abs(e21), ratios))  # fmt: skip
    if e21 / e32 < 0:
        U = 0.5 * (max(phi) - min(phi))
        return _result("oscillating", formal_order, phi1=phi[0], ratios=ratios, error=U,
                       note=f"the values oscillate; half their range is {U:.3g} (no order, no extrapolation)")  # fmt: skip
    return _converging(abs(e32 / e21), abs(e21), phi[0], phi[0] - phi[1], ratios, formal_order)


def _converging(ratio_e, change, phi1, signed_change, ratios, formal_order):
    r21, r32 = ratios
    p = observed_order(ratio_e, r21, r32)
    if p <= 0:
        return _result("diverging", formal_order, phi1=phi1, ratios=ratios,
                       note="the changes shrink too slowly for a positive order")  # fmt: skip
    asymptotic = abs(p / formal_order - 1) <= ASYMPTOTIC
    fs, p_used = (FS_ASYMPTOTIC, p) if asymptotic else (FS_CAUTIOUS, min(p, formal_order))
    extrapolated = phi1 + signed_change / (r21**p - 1) if phi1 is not None else None
    note = (
        f"asymptotic: observed order {p:.2f} against the scheme's {formal_order:g}"
        if asymptotic
        else f"not yet asymptotic: observed order {p:.2f} against the scheme's {formal_order:g} (Fs = 3)"
    )
    if p < EXTRAPOLATES * formal_order:  # far below the scheme's order, 1/(r^p - 1) blows the change up
        extrapolated = None
        note += "; too far from the asymptotic range to extrapolate"
    out = _result("converging", formal_order, order=p, asymptotic=asymptotic, fs=fs, phi1=phi1, ratios=ratios,
                  extrapolated=extrapolated, error=fs * change / (r21**p_used - 1), note=note)  # fmt: skip
    out["order_used"] = p_used  # the order of the band (and of a prediction from it)
    return out


def _result(status, formal_order, *, order=None, asymptotic=False, fs=None, extrapolated=None, error=None,
            phi1=None, ratios=(), note=""):  # fmt: skip
    gci = error / abs(phi1) if error is not None and phi1 not in (None, 0.0) else None
    return {
        "status": status,
        "order": order,
        "formal_order": formal_order,
        "asymptotic": bool(asymptotic),
        "safety_factor": fs,
        "extrapolated": extrapolated,
        "error_estimate": error,
        "gci": gci,
        "ratios": list(ratios),
        "note": note,
    }


def norm_study(differences, spacings, formal_order: float, reference_norm: float = 1.0) -> dict:
    """The estimate from the norms of the differences between levels (a profile or a whole field).

    ``differences`` = ``[|F1 - F2|, |F2 - F3|]`` (finest pair first) at ``spacings`` ``[h1, h2, h3]``;
    divided by ``reference_norm`` (``|F1|``) they are relative. The error band bounds ``|F1 - F_exact|``
    (relative when ``reference_norm`` is ``|F1|``).
    """
    d21, d32 = (float(d) / reference_norm for d in differences)
    h = [float(s) for s in spacings]
    ratios = [h[1] / h[0], h[2] / h[1]]
    if not (math.isfinite(d21) and math.isfinite(d32)):
        return _result("diverging", formal_order, note="a level is not finite (an unstable run)")
    if d21 <= ROUNDOFF and d32 <= ROUNDOFF:
        return _result(
            "exact",
            formal_order,
            error=0.0,
            ratios=ratios,
            note="the levels agree to 1e-8 (round-off, solver tolerance)",
        )
    if d32 <= ROUNDOFF or d32 / d21 <= _least_ratio(*ratios):
        return _result("diverging", formal_order, ratios=ratios,
                       note=_stalled(d32, d21, ratios))  # fmt: skip
    return _converging(d32 / d21, d21, None, None, ratios, formal_order)


def effectivity(estimate, true_error):
    """The estimate over the true error (1 is a perfect estimate; above 1 is on the safe side), or None."""
    if estimate is None or true_error is None or not np.isfinite(true_error) or true_error == 0:
        return None
    return float(estimate) / float(true_error)


def predict_spacing(error: float, spacing: float, order: float, target: float) -> float:
    """The spacing at which an error ``error`` at ``spacing``, falling as ``h^order``, reaches ``target``."""
    return spacing * (target / error) ** (1.0 / order)
