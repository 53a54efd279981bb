"""Boundary regions: the conditions of a case's ``[boundary.<name>]`` tables (docs/boundaries.md).

A region is a condition (``dirichlet``, ``neumann`` = zero flux, ``flux``, ``convection``,
``radiation``) on the boundary patches it selects: by face names (``faces``), by a condition on position
and outward normal (``where``, the expression language of :mod:`.expr` with ``x y z nx ny nz``), or, for
``default``, whatever no other region takes. Which patches a region takes is decided on the particles
(:mod:`cpsph.discretise.patches`); here the tables are read and checked.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

from ..errors import CaseError
from . import expr as _expr
from .fields import BARE_KEY, choice, expression, key, show

BC_TYPES = ("dirichlet", "neumann", "flux", "convection", "radiation")
FLUX_TYPES = ("flux", "convection", "radiation")  # the regions whose inward flux q + h (T_inf - T) + ... is given
STEFAN_BOLTZMANN = 5.670374419e-8  # W m^-2 K^-4 (CODATA 2018, exact in the 2019 SI)
FLUX_TERMS = ("q", "h", "R_s", "T_inf", "emissivity", "T_amb")  # the keys of a flux-type region

BOUNDARY_KEYS = (
    "type",  # dirichlet | neumann (zero flux) | flux | convection | radiation
    "faces",  # the faces the region may select (default: every face)
    "where",  # a condition in x, y, z, nx, ny, nz selecting the region's patches on those faces
    "T",  # dirichlet: the prescribed temperature
    "q",  # prescribed inward heat flux, W/m^2
    "h",  # convection: heat-transfer coefficient, W/(m^2 K) (or R_s = 1/h)
    "R_s",  # convection: surface resistance m^2 K/W (building physics), instead of h
    "T_inf",  # convection: the fluid temperature
    "emissivity",  # radiation: in [0, 1]
    "T_amb",  # radiation: the surroundings' temperature (absolute: kelvin)
)


@dataclass(frozen=True)
class Boundary:
    """One boundary region: the condition on the boundary patches it selects (docs/boundaries.md).

    A flux-type region (``flux``, ``convection``, ``radiation``) prescribes the inward heat flux
    ``q + h (T_inf - T) + emissivity sigma (T_amb^4 - T^4)``; each term is present when its coefficients are.
    """

    type: str  # one of BC_TYPES
    T: _expr.Expr | None = None  # dirichlet: prescribed value, x, y, z, t
    q: _expr.Expr | None = None  # prescribed inward flux (W/m^2)
    h: _expr.Expr | None = None  # heat-transfer coefficient (given as h or as 1 / R_s)
    T_inf: _expr.Expr | None = None
    emissivity: _expr.Expr | None = None
    T_amb: _expr.Expr | None = None
    faces: tuple = ()  # the faces it may select; () = every face
    where: _expr.Expr | None = None  # condition in x, y, z, nx, ny, nz; None = all of those faces
    name: str = ""

    @property
    def is_flux(self) -> bool:
        return self.type in FLUX_TYPES

    @property
    def whole_faces(self) -> bool:
        """True when the region takes whole faces (no ``where``)."""
        return self.where is None

    def coefficients(self) -> dict:
        """The flux terms' expressions that are given: a subset of q, h, T_inf, emissivity, T_amb."""
        return {k: getattr(self, k) for k in ("q", "h", "T_inf", "emissivity", "T_amb") if getattr(self, k) is not None}


def parse_regions(boundary_doc, faces, shape) -> dict:
    """The ``[boundary.<name>]`` tables as regions. A table named after a face with no ``faces`` and no
    ``where`` is that face's region (the paper's cases); ``default`` takes every patch no other region takes."""
    if not isinstance(boundary_doc, dict):
        raise CaseError("boundary", "must be a table of regions ([boundary.<name>])")
    if not boundary_doc:
        raise CaseError("boundary", "no boundary regions; give [boundary.default] or one table per face")
    regions = {}
    for name, table in boundary_doc.items():
        where = f"boundary.{key(name)}"
        if not BARE_KEY.fullmatch(str(name)):
            raise CaseError(where, "a region name is letters, digits, '-' and '_' (at most 40)")
        _check_keys(table, f"boundary.{key(name)}")
        if "faces" in table:
            given = table["faces"]
            if isinstance(given, str):
                given = [given]
            if not isinstance(given, list) or not given or not all(isinstance(f, str) for f in given):
                raise CaseError(f"{where}.faces", f"must be a list of face names, got {show(table['faces'])}")
            for f in given:
                if f not in faces:
                    raise CaseError(f"{where}.faces", f"unknown face {show(f)}; faces of a {shape}: {', '.join(faces)}")
            region_faces = tuple(dict.fromkeys(given))
        elif name in faces:
            region_faces = (name,)
        elif name == "default" or "where" in table:
            region_faces = ()
        else:
            raise CaseError(
                where,
                f"unknown face; a region named otherwise needs faces = [...] or where = ...; "
                f"faces of a {shape}: default, {', '.join(faces)}",
            )
        if name == "default" and ("faces" in table or "where" in table):
            raise CaseError(where, "the default region takes what no other region takes: it has no faces or where")
        condition = None
        if "where" in table:
            try:
                condition = _expr.parse_condition(table["where"], ("x", "y", "z", "nx", "ny", "nz"))
            except _expr.ExprError as exc:
                raise CaseError(f"{where}.where", str(exc)) from None
        regions[name] = _condition(table, where, region_faces, condition, str(name))
    if "default" in regions:
        regions["default"] = regions.pop("default")
    else:
        covered = {f for b in regions.values() for f in (b.faces or faces)}
        missing = [f for f in faces if f not in covered]
        if missing:
            raise CaseError(
                "boundary", f"face {missing[0]!r} has no condition; give [boundary.{missing[0]}] or [boundary.default]"
            )
    return regions


def _condition(table, where, faces, condition, name) -> Boundary:
    space_time = ("x", "y", "z", "t")
    kind = choice(table.get("type", "dirichlet"), f"{where}.type", BC_TYPES)
    given = [k for k in ("T", *FLUX_TERMS) if k in table]
    if kind == "dirichlet":
        if "T" not in table:
            raise CaseError(f"{where}.T", "a dirichlet region needs T (an expression in x, y, z, t)")
        extra = [k for k in given if k != "T"]
        if extra:
            raise CaseError(f"{where}.{extra[0]}", "a dirichlet region takes only T")
        return Boundary(
            "dirichlet", T=expression(table["T"], f"{where}.T", space_time), faces=faces, where=condition, name=name
        )
    if kind == "neumann":
        if given:
            raise CaseError(f"{where}.{given[0]}", "a neumann region (zero normal flux) takes no T, q, h or emissivity")
        return Boundary("neumann", faces=faces, where=condition, name=name)
    if "T" in table:
        raise CaseError(f"{where}.T", f'a {kind} region prescribes a flux, not T; use type = "dirichlet" for T')
    terms = {k: expression(table[k], f"{where}.{k}", space_time) for k in FLUX_TERMS if k in table}
    if "h" in terms and "R_s" in terms:
        raise CaseError(f"{where}.R_s", "give h or R_s = 1/h, not both")
    if "R_s" in terms:
        r = terms.pop("R_s")
        if r.is_constant and float(r.sym) <= 0:
            raise CaseError(f"{where}.R_s", f"must be > 0 (a surface resistance, m^2 K/W), got {r.text}")
        terms["h"] = _expr.Expr(f"1/({r.text})", 1 / r.sym)
    needs = {"flux": ("q",), "convection": ("h", "T_inf"), "radiation": ("emissivity", "T_amb")}[kind]
    for k in needs:
        if k not in terms:
            key = "h (or R_s)" if k == "h" else k
            raise CaseError(f"{where}.{k}", f"a {kind} region needs {key}")
    for a, b in (("h", "T_inf"), ("emissivity", "T_amb")):
        if (a in terms) != (b in terms):
            missing = b if a in terms else a
            raise CaseError(f"{where}.{missing}", f"{a} and {b} go together")
    for k, e in terms.items():  # constant coefficients are checked here; the others on the particles
        if e.is_constant:
            _check_flux_value(k, float(e.sym), f"{where}.{k}")
    return Boundary(kind, faces=faces, where=condition, name=name, **terms)


def _check_flux_value(key: str, value: float, where: str):
    """A flux coefficient's value: finite; h >= 0; emissivity in [0, 1]; T_amb >= 0 (kelvin)."""
    if not math.isfinite(value):
        raise CaseError(where, f"must be finite, got {value:g}")
    if key == "h" and value < 0:
        raise CaseError(where, f"must be >= 0 (a heat-transfer coefficient, W/(m^2 K)), got {value:g}")
    if key == "emissivity" and not 0.0 <= value <= 1.0:
        raise CaseError(where, f"must be in [0, 1], got {value:g}")
    if key == "T_amb" and value < 0:
        raise CaseError(where, f"must be >= 0: radiation needs absolute temperatures (kelvin), got {value:g}")


def check_flux_values(key: str, values, where: str, x):
    """:func:`_check_flux_value` on every patch of a region (coefficients that vary); names the first bad one."""
    import numpy as np

    values = np.asarray(values, dtype=float)
    ok = np.isfinite(values)
    if key == "h":
        ok &= values >= 0
    elif key == "emissivity":
        ok &= (values >= 0) & (values <= 1)
    elif key == "T_amb":
        ok &= values >= 0
    if not ok.all():
        i = int(np.argmin(ok))
        try:
            _check_flux_value(key, float(values[i]), where)
        except CaseError as exc:
            raise CaseError(where, f"{exc.reason} at ({x[i, 0]:g}, {x[i, 1]:g}, {x[i, 2]:g})") from None


def dump_region(b: Boundary):
    """A region as plain data; a face's region of the paper's kind keeps its old two-item form."""
    if b.where is None and len(b.faces) <= 1 and not b.is_flux:
        return [b.type, str(b.T) if b.T is not None else None]
    out = {"type": b.type, "faces": list(b.faces), "where": str(b.where) if b.where is not None else None}
    out.update({k: str(e) for k, e in b.coefficients().items()})
    if b.T is not None:
        out["T"] = str(b.T)
    return out


def _check_keys(table, where):
    if not isinstance(table, dict):
        raise CaseError(where, "must be a table")
    for k in table:
        if k not in BOUNDARY_KEYS:
            raise CaseError(
                f"{where}.{key(k)}", f"unknown key; known keys of [boundary.<name>]: {', '.join(BOUNDARY_KEYS)}"
            )
