"""Boundary regions: the conditions of a case's ``[boundary.<name>]`` tables (docs/boundaries.md).

A region is a condition (``dirichlet``, ``neumann`` = zero flux, ``flux``, ``convection``,
``radiation``) on the boundary patches it selects: by face names (``faces``), by a condition on position
and outward normal (``where``, the expression language of :mod:`.expr` with ``x y z nx ny nz``), or, for
``default``, whatever no other region takes. Which patches a region takes is decided on the particles
(:mod:`cpsph.discretise.patches`); here the tables are read and checked.
"""

from __future__ import annotations

from dataclasses import dataclass

from ..errors import CaseError
from . import conditions
from . import expr as _expr
from .fields import BARE_KEY, choice, key, show


def boundary_keys() -> tuple:
    """The keys a ``[boundary.<name>]`` table may hold: its selection, T, and every registered flux part's
    (q, h, R_s, T_inf, emissivity, T_amb for the built-in types)."""
    return ("type", "faces", "where", "T", *conditions.part_keys())


BOUNDARY_KEYS = boundary_keys()  # the built-in types' keys (the case file's table of known keys)


@dataclass(frozen=True, init=False)
class Boundary:
    """One boundary region: the condition on the boundary patches it selects (docs/boundaries.md).

    A flux-type region (``flux``, ``convection``, ``radiation``) prescribes the inward heat flux
    ``q + h (T_inf - T) + emissivity sigma (T_amb^4 - T^4)``; each term is present when its coefficients are.
    The coefficients are kept by key (``data``, in the flux parts' order, :mod:`cpsph.problem.conditions`) and
    read as attributes: ``b.h`` is the expression of h, or None.
    """

    type: str  # a registered condition type (cpsph.problem.conditions)
    T: _expr.Expr | None = None  # dirichlet: prescribed value, x, y, z, t
    faces: tuple = ()  # the faces it may select; () = every face
    where: _expr.Expr | None = None  # condition in x, y, z, nx, ny, nz; None = all of those faces
    name: str = ""
    data: tuple = ()  # ((key, Expr), ...): the flux coefficients that are given (q, h, T_inf, emissivity, T_amb)

    def __init__(self, type, T=None, faces=(), where=None, name="", data=(), **coefficients):
        keys = conditions.coefficient_keys()
        unknown = [k for k in coefficients if k not in keys]
        if unknown:
            raise TypeError(f"Boundary: unknown flux coefficient {unknown[0]!r}; registered: {', '.join(keys)}")
        given = dict(data) | {k: e for k, e in coefficients.items() if e is not None}
        for name_, value in (("type", type), ("T", T), ("faces", tuple(faces)), ("where", where), ("name", name)):
            object.__setattr__(self, name_, value)
        object.__setattr__(self, "data", tuple((k, given[k]) for k in keys if k in given))

    def __getattr__(self, key):
        """A flux coefficient by its key (None where the region does not give it)."""
        if key in conditions.coefficient_keys():
            return dict(object.__getattribute__(self, "data")).get(key)
        raise AttributeError(key)

    @property
    def condition(self):
        """The record of the region's type (:mod:`cpsph.problem.conditions`)."""
        return conditions.condition(self.type)

    @property
    def is_flux(self) -> bool:
        return self.condition.prescribes_flux

    @property
    def held(self) -> bool:
        """True for a region that holds the temperature (a Dirichlet region)."""
        return self.condition.held

    @property
    def whole_faces(self) -> bool:
        """True when the region takes whole faces (no ``where``)."""
        return self.where is None

    def coefficients(self) -> dict:
        """The flux terms' expressions that are given: a subset of q, h, T_inf, emissivity, T_amb."""
        return dict(self.data)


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
    """The region of ``table``: its type's record parses and checks the data (:mod:`cpsph.problem.conditions`)."""
    kind = choice(table.get("type", "dirichlet"), f"{where}.type", conditions.types())
    data = conditions.condition(kind).parse(table, where)
    return Boundary(kind, faces=faces, where=condition, name=name, **data)


def check_flux_values(key: str, values, where: str, x=None):
    """A flux coefficient's values (one, or one per patch at the points ``x``): finite and within the bound its
    flux part gives (h >= 0, emissivity in [0, 1], T_amb >= 0 in kelvin); names the first bad point."""
    conditions.part_of(key).check(key, values, where, x)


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
        known = boundary_keys()
        if k not in known:
            raise CaseError(f"{where}.{key(k)}", f"unknown key; known keys of [boundary.<name>]: {', '.join(known)}")
