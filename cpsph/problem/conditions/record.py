"""A boundary condition type as a record, and a term of the inward flux as a record (docs/boundaries.md).

A region of a case (``[boundary.<name>]``, :mod:`cpsph.problem.regions`) names its type; the type's record
(:class:`Condition`, one module per type in this package, registered by name) parses and validates the
region's table. A flux-type region prescribes the inward heat flux as a sum of parts,

.. math::

    q_{in} = \\underbrace{q}_{\\text{flux}} + \\underbrace{h (T_\\infty - T)}_{\\text{convection}}
           + \\underbrace{\\varepsilon \\sigma (T_{amb}^4 - T^4)}_{\\text{radiation}},

each part (:class:`FluxPart`) present when its coefficients are given. A part holds what every discretisation
needs of it: its keys, the checks of its values, its inflow and its slope ``d q_in / dT`` (the linearisation of
Newton, implicit steps and spectra) and its linearisation point. The particle operator
(:class:`cpsph.system.flux.FluxTerms`) and the finite-element yardsticks (:mod:`cpsph.fem.case`) both sum the
same parts, so a new kind of flux term is one module here plus its tests.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from ...errors import CaseError
from .. import expr as _expr
from ..fields import expression

SPACE_TIME = ("x", "y", "z", "t")
CONDITIONS: dict = {}  # name -> Condition, in registration order
PARTS: list = []  # the flux parts, in the order q_in adds them


def register(record):
    """Register a condition type by its name (the case file's ``type``)."""
    CONDITIONS[record.name] = record
    return record


def register_part(part):
    """Register a term of the inward flux (added to q_in in registration order)."""
    PARTS.append(part)
    return part


@dataclass(frozen=True)
class FluxPart:
    """One term of ``q_in``: its coefficient keys (``keys[0]`` present means the part is), the aliases a case
    file may give instead (``{"R_s": "h"}``), and per key the bound its values must keep (``(low, high, why)``)."""

    name: str
    keys: tuple
    aliases: tuple = ()  # keys accepted in the table besides ``keys``
    limits: tuple = ()  # ((key, low, high, "must be ..."), ...)
    radiates: bool = False

    def present(self, coefficients) -> bool:
        return self.keys[0] in coefficients

    def inflow(self, c: dict, T):
        """This part of q_in (W/m^2, inward positive) from the coefficients' values ``c`` and the field T."""
        raise NotImplementedError

    def slope(self, c: dict, T):
        """``d (this part) / dT`` at T; None where it does not depend on T."""
        return None

    def ambient(self, c: dict):
        """The temperature a linearisation of this part is taken about by default; None: any."""
        return None

    def prepare(self, terms: dict, where: str) -> dict:
        """The parsed expressions with the aliases resolved (``R_s`` -> ``h = 1 / R_s``)."""
        return terms

    def check(self, key: str, values, where: str, x=None):
        """Raise CaseError naming ``where`` (and the first bad point of ``x``) unless every value is finite and
        within the key's bounds."""
        values = np.asarray(values, dtype=float)
        ok = np.isfinite(values)
        bound = next((b for b in self.limits if b[0] == key), None)
        if bound is not None:
            ok &= (values >= bound[1]) & (values <= bound[2])
        if ok.all():
            return
        i = int(np.argmin(ok.ravel()))
        value = float(values.ravel()[i])
        reason = "must be finite" if not math.isfinite(value) or bound is None else bound[3]
        at = "" if x is None or np.ndim(values) == 0 else f" at ({x[i, 0]:g}, {x[i, 1]:g}, {x[i, 2]:g})"
        raise CaseError(where, f"{reason}, got {value:g}{at}")


def part_keys() -> tuple:
    """Every key a flux-type region may give, aliases after their key's part keys (the case file's order)."""
    out = []
    for part in PARTS:
        out.extend((part.keys[0], *part.aliases, *part.keys[1:]))
    return tuple(out)


def coefficient_keys() -> tuple:
    """The flux coefficients a region holds once parsed (no aliases)."""
    return tuple(k for part in PARTS for k in part.keys)


def part_of(key: str):
    """The flux part that holds ``key`` (or accepts it as an alias)."""
    for part in PARTS:
        if key in part.keys or key in part.aliases:
            return part
    raise KeyError(key)


def inflow(c: dict, T):
    """q_in = the sum of the present parts, in registration order."""
    out = np.zeros(np.shape(T))
    for part in PARTS:
        if part.present(c):
            out += part.inflow(c, T)
    return out


def slope(c: dict, T):
    """d q_in / dT = the sum of the present parts' slopes."""
    out = np.zeros(np.shape(T))
    for part in PARTS:
        if part.present(c):
            s = part.slope(c, T)
            if s is not None:
                out += s
    return out


class Condition:
    """A boundary condition type: its name, whether it holds the temperature (``held``) or prescribes an
    inward flux (``prescribes_flux``), and :meth:`parse` of a region's table into the region's data."""

    name: str = ""
    held: bool = False
    prescribes_flux: bool = False

    def parse(self, table: dict, where: str) -> dict:
        """The region's expressions (``T``; the flux coefficients) from its table, validated; CaseError names
        the key."""
        raise NotImplementedError


class FluxCondition(Condition):
    """A type that prescribes ``q_in``: any flux part's coefficients, with ``needs`` required."""

    prescribes_flux = True
    needs: tuple = ()

    def parse(self, table, where):
        if "T" in table:
            raise CaseError(
                f"{where}.T", f'a {self.name} region prescribes a flux, not T; use type = "dirichlet" for T'
            )
        keys = part_keys()
        terms = {k: expression(table[k], f"{where}.{k}", SPACE_TIME) for k in keys if k in table}
        for part in PARTS:
            terms = part.prepare(terms, where)
        for k in self.needs:
            if k not in terms:
                shown = k + "".join(f" (or {a})" for a in part_of(k).aliases if part_of(k).keys[0] == k)
                raise CaseError(f"{where}.{k}", f"a {self.name} region needs {shown}")
        for part in PARTS:
            given = [k for k in part.keys if k in terms]
            if given and len(given) != len(part.keys):
                a, b = part.keys[0], part.keys[1]
                missing = b if a in terms else a
                raise CaseError(f"{where}.{missing}", f"{a} and {b} go together")
        for k, e in terms.items():  # constant coefficients are checked here; the others on the particles
            if e.is_constant:
                part_of(k).check(k, float(e.sym), f"{where}.{k}")
        return terms


def reciprocal(expr, text: str):
    """``1 / expr`` as an expression (the surface resistance's h)."""
    return _expr.Expr(f"1/({text})", 1 / expr.sym)
