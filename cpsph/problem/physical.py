"""Checks that a case's data are physical beyond each field's own range: a heat capacity and a diffusivity
that floating point can hold, and absolute temperatures where a region radiates. Each refusal is a
:class:`cpsph.errors.CaseError` naming the field (exit code 2)."""

from __future__ import annotations

import math

from ..errors import CaseError
from .fields import key


def check_capacities(case):
    """Per material with constant coefficients: the heat capacity ``rho c`` and the diffusivity ``k / (rho c)``
    finite and > 0 (``rho = c = 1e300`` overflows their product; the particles' values are checked again
    where the coefficients vary)."""
    for m in (case.default_material, *case.materials):
        if not (m.rho.is_constant and m.c.is_constant and m.k.is_constant):
            continue
        try:
            rho, c, k = float(m.rho.sym), float(m.c.sym), float(m.k.sym)
        except (TypeError, ValueError):
            continue
        where = "material" if m.name == case.material_name else f"material.{key(m.name)}"
        if not all(math.isfinite(v) and v > 0 for v in (rho, c, k)):
            continue  # refused, naming the coefficient, where the particles' values are checked
        capacity = rho * c
        if not math.isfinite(capacity) or not math.isfinite(k / capacity) or k / capacity == 0:
            raise CaseError(
                f"{where}.rho",
                f"rho c = {rho:g} x {c:g} and the diffusivity k / (rho c) must be finite and > 0 in floating point, "
                f"got rho c = {capacity:g}, k / (rho c) = {k / capacity:g}: give the coefficients in units nearer 1",
            )


def check_absolute(case):
    """A case with a radiating region takes absolute temperatures (kelvin): a constant initial T, Dirichlet T
    or convection T_inf below 0 is refused, as T_amb < 0 is (:mod:`.regions`)."""
    radiating = [name for name, b in case.boundary.items() if b.type == "radiation"]
    if not radiating:
        return
    named = [("initial.T", case.T0)]
    for name, b in case.boundary.items():
        if b.T is not None:
            named.append((f"boundary.{key(name)}.T", b.T))
        if b.T_inf is not None:
            named.append((f"boundary.{key(name)}.T_inf", b.T_inf))
    for where, e in named:
        if not e.is_constant:
            continue
        try:
            value = float(e.sym)
        except (TypeError, ValueError):
            continue
        if value < 0:
            raise CaseError(
                where,
                f"must be >= 0: the radiating region boundary.{key(radiating[0])} needs absolute temperatures "
                f"(kelvin), got {value:g}",
            )
