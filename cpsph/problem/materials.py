"""Materials by region: the ``[material]`` table and its ``[material.<name>]`` regions (docs/materials.md).

``[material]`` is the default material (``rho``, ``c``, ``k`` and an optional ``name``): what no region
takes. Each ``[material.<name>]`` table is a region, selected by a closed ``box = [[x0, y0, z0], [x1, y1,
z1]]``, a condition ``where`` in x, y, z (the expression language of :mod:`.expr`), or both (both must
hold); the first region in the file that holds a point takes it. A region's ``rho``, ``c`` or ``k`` left out
is the default material's. Jumps between regions are sharp interfaces (:mod:`cpsph.discretise.interfaces`);
here the tables are read and checked, and :func:`assign` says which material holds a point.

``k`` is an expression (isotropic), or a conductivity tensor ``K`` in ``rho c T_t = div(K grad T) + f``:
a list of 3 expressions ``[kxx, kyy, kzz]`` (diagonal) or 3 lists of 3 (full, symmetric:
``k[i][j]`` and ``k[j][i]`` the same expression). A tensor is kept as :attr:`Material.k_tensor`, 6
expressions in the order :data:`TENSOR_COMPONENTS`, and :attr:`Material.k` is then its isotropic part
``tr K / 3`` (what the code that asks for a scalar k reads: flux scales, preconditioners). A tensor is
taken on a single material for now (no regions beside it).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import sympy

from ..errors import CaseError
from . import expr as _expr
from .fields import expression, key, show, vector

COEFFICIENTS = ("rho", "c", "k")
MATERIAL_KEYS = ("name", *COEFFICIENTS)  # the keys of [material] besides its region tables
REGION_KEYS = ("box", "where", *COEFFICIENTS)  # the keys of [material.<name>]
DEFAULT_NAME = "default"
BOX_TOLERANCE = 1e-9  # a box is closed: points within this fraction of its size outside its faces are in it
WHERE_TOLERANCE = 1e-9  # a where region holds the points this fraction of d0 (along an axis) from where it holds
TENSOR_COMPONENTS = ("xx", "yy", "zz", "xy", "xz", "yz")  # the order of Material.k_tensor (and Case.k_tensor)
TENSOR_INDEX = ((0, 3, 4), (3, 1, 5), (4, 5, 2))  # K[i][j] is component TENSOR_INDEX[i][j]
_SAME_NODES = 200  # symmetry: expressions up to this size are also compared by expanding their difference
_TENSOR_SHAPE = (
    "must be an expression, a list of 3 expressions [kxx, kyy, kzz] (a diagonal tensor) or 3 lists of 3 "
    "expressions [[kxx, kxy, kxz], [kxy, kyy, kyz], [kxz, kyz, kzz]] (a symmetric tensor)"
)


@dataclass(frozen=True)
class Material:
    """One material: its coefficients (expressions in x, y, z) and, for a region, what selects it."""

    name: str
    rho: _expr.Expr
    c: _expr.Expr
    k: _expr.Expr
    box: tuple | None = None  # ((x0, y0, z0), (x1, y1, z1)), closed; None: no box
    where: _expr.Expr | None = None  # condition in x, y, z; None: no condition
    k_tensor: tuple | None = None  # a tensor k: 6 Exprs (TENSOR_COMPONENTS), k its trace / 3; None: isotropic

    def contains(self, x, tol=0.0) -> np.ndarray:
        """Whether the region holds each point of ``x`` (n, 3): inside the closed box and where the condition
        holds at the point or at one of the six points ``tol`` from it along the axes (the default
        material, with neither, holds every point). With ``tol`` a small fraction of d0 a point on the
        region's edge is held whichever way its coordinates were rounded: a particle 1e-16 off a plane
        ``x < 0.1`` is held as one on it is (:func:`assign` passes :data:`WHERE_TOLERANCE` d0)."""
        inside = np.ones(len(x), dtype=bool)
        if self.box is not None:
            lo, hi = np.asarray(self.box[0]), np.asarray(self.box[1])
            box_tol = BOX_TOLERANCE * max(float(np.max(hi - lo)), 1e-300)
            inside &= np.all((x >= lo - box_tol) & (x <= hi + box_tol), axis=1)
        if self.where is not None and inside.any():
            sel = np.flatnonzero(inside)
            held = self._test(x[sel])
            shifts = [(a, sign * tol) for a in range(3) for sign in (-1.0, 1.0)] if tol > 0 else []
            for a, shift in shifts:
                rest = sel[~held]
                if not len(rest):
                    break
                p = x[rest].copy()
                p[:, a] += shift
                held[~held] = self._test(p)
            inside[sel] = held
        return inside

    def _test(self, x) -> np.ndarray:
        """The condition ``where`` at the points ``x`` (n, 3), as a writable (n,) bool array."""
        held = self.where.test({"x": x[:, 0], "y": x[:, 1], "z": x[:, 2]})
        return np.broadcast_to(np.asarray(held, dtype=bool), (len(x),)).copy()


def parse_materials(doc, defaults: dict) -> tuple:
    """``(default Material, regions tuple)`` from the ``[material]`` table. ``defaults``: the coefficients'
    default expression strings (a key the table leaves out). A tensor k (:func:`conductivity`) is refused
    beside regions, and in a region."""
    if not isinstance(doc, dict):
        raise CaseError("material", "must be a table")
    space = ("x", "y", "z")
    for name, value in doc.items():
        if not isinstance(value, dict) and name not in MATERIAL_KEYS:
            raise CaseError(
                f"material.{key(name)}",
                f"unknown key; known keys of [material]: {', '.join(MATERIAL_KEYS)}, or a region table "
                f"[material.<name>] with {', '.join(REGION_KEYS)}",
            )
    name = doc.get("name", DEFAULT_NAME)
    if not isinstance(name, str) or not name or not name.isprintable() or len(name) > 100 or "." in name:
        raise CaseError("material.name", f"must be a short printable name without '.', got {show(name)}")
    base = {c: expression(doc.get(c, defaults[c]), f"material.{c}", space) for c in ("rho", "c")}
    base["k"], k_tensor = conductivity(doc.get("k", defaults["k"]), "material.k", space)
    if k_tensor is not None and any(isinstance(v, dict) for v in doc.values()):
        raise CaseError(
            "material.k",
            "a tensor k is taken on a single material for now; give an isotropic k or drop the "
            "[material.<name>] regions",
        )
    default = Material(name, **base, k_tensor=k_tensor)
    regions = []
    seen = {name}
    for region, table in doc.items():
        if not isinstance(table, dict):
            continue
        field = f"material.{key(region)}"
        if region in seen:
            raise CaseError(field, f"a material is named {region!r} already; give each material its own name")
        seen.add(region)
        for k in table:
            if k not in REGION_KEYS:
                raise CaseError(
                    f"{field}.{key(k)}", f"unknown key; known keys of a material region: {', '.join(REGION_KEYS)}"
                )
        if "box" not in table and "where" not in table:
            raise CaseError(field, 'selects nothing; give box = [[x0, y0, z0], [x1, y1, z1]] or where = "..."')
        box = _box(table["box"], f"{field}.box") if "box" in table else None
        where = _condition(table["where"], f"{field}.where") if "where" in table else None
        if isinstance(table.get("k"), list):
            raise CaseError(f"{field}.k", "a tensor k is taken on a single material for now; give an expression")
        coefficients = {c: expression(table[c], f"{field}.{c}", space) if c in table else base[c] for c in COEFFICIENTS}
        regions.append(Material(region, box=box, where=where, **coefficients))
    return default, tuple(regions)


def conductivity(value, field, space=("x", "y", "z")) -> tuple:
    """``(k, k_tensor)`` of a ``k`` value: an expression gives ``(k, None)``; a list of 3 (diagonal) or a
    3x3 nested list (symmetric) gives the tensor's 6 components (:data:`TENSOR_COMPONENTS`) and
    ``k = (kxx + kyy + kzz) / 3``. Refuses another shape, or ``k[i][j]`` and ``k[j][i]`` that differ."""
    if not isinstance(value, list):
        return expression(value, field, space), None
    if len(value) != 3:
        raise CaseError(field, f"{_TENSOR_SHAPE}, got {show(value)}")
    nested = [isinstance(v, list) for v in value]
    if all(nested):
        if any(len(row) != 3 or any(isinstance(e, list) for e in row) for row in value):
            raise CaseError(field, f"{_TENSOR_SHAPE}, got {show(value)}")
        K = [[_entry(value[i][j], field, f"[{i}][{j}]", space) for j in range(3)] for i in range(3)]
        for i, j in ((0, 1), (0, 2), (1, 2)):
            if not _same(K[i][j], K[j][i]):
                raise CaseError(
                    field,
                    f"must be symmetric: k[{i}][{j}] = {show(K[i][j].text)} differs from k[{j}][{i}] = "
                    f"{show(K[j][i].text)}",
                )
        components = (K[0][0], K[1][1], K[2][2], K[0][1], K[0][2], K[1][2])
    elif not any(nested):
        diagonal = [_entry(v, field, f"[{i}]", space) for i, v in enumerate(value)]
        zero = _expr.parse("0", space)
        components = (*diagonal, zero, zero, zero)
    else:
        raise CaseError(field, f"{_TENSOR_SHAPE}, got {show(value)}")
    xx, yy, zz = components[:3]
    trace = _expr.Expr(f"(({xx.text}) + ({yy.text}) + ({zz.text})) / 3", (xx.sym + yy.sym + zz.sym) / 3)
    return trace, components


def _entry(value, field, where, space):
    """One entry of a tensor k: an expression in x, y, z (the message says which entry)."""
    try:
        return _expr.parse(value, space)
    except _expr.ExprError as exc:
        raise CaseError(field, f"entry {where}: {exc}") from None


def _same(a: _expr.Expr, b: _expr.Expr) -> bool:
    """Whether two entries are the same expression: equal sympy forms, or (small ones) a difference that
    expands to 0 (``x*y`` and ``y*x`` are equal forms already; ``2*(x + 1)`` and ``2*x + 2`` expand)."""
    if a.sym == b.sym:
        return True
    return _small(a.sym) and _small(b.sym) and sympy.expand(a.sym - b.sym) == 0


def _small(sym) -> bool:
    """At most :data:`_SAME_NODES` nodes in ``sym``'s tree (counting stops past it)."""
    for count, _ in enumerate(sympy.preorder_traversal(sym), start=1):
        if count > _SAME_NODES:
            return False
    return True


def tensor_text(components) -> list:
    """A tensor k as plain data: the 3x3 nested list of its expressions' texts."""
    return [[str(components[TENSOR_INDEX[i][j]]) for j in range(3)] for i in range(3)]


def _box(value, field):
    if not isinstance(value, list) or len(value) != 2:
        raise CaseError(field, f"must be [[x0, y0, z0], [x1, y1, z1]], got {show(value)}")
    lo, hi = vector(value[0], field, 3), vector(value[1], field, 3)
    for axis, a, b in zip("xyz", lo, hi):
        if not b > a:
            raise CaseError(field, f"its upper corner must exceed its lower one along {axis}, got {a} .. {b}")
    return lo, hi


def _condition(value, field):
    if not isinstance(value, str):
        raise CaseError(field, f'must be a condition in x, y, z such as "x < 0.5", got {show(value)}')
    try:
        return _expr.parse_condition(value, ("x", "y", "z"))
    except _expr.ExprError as exc:
        raise CaseError(field, str(exc)) from None


def all_materials(case) -> tuple:
    """Every material of ``case``: the default first, then its regions in the file's order."""
    return (case.default_material, *case.materials)


def tolerance(case) -> float:
    """How far (along an axis) a where region reaches past its condition: :data:`WHERE_TOLERANCE` d0."""
    return WHERE_TOLERANCE * float(case.d0)


def assign(case, x) -> np.ndarray:
    """The index into :func:`all_materials` of the material holding each point of ``x`` (n, 3): the first
    region that holds it (a where region within :data:`WHERE_TOLERANCE` d0 of its condition,
    :meth:`Material.contains`), else 0 (the default material)."""
    x = np.asarray(x, dtype=float)
    tol = tolerance(case) if case.materials else 0.0
    ids = np.zeros(len(x), dtype=np.int64)
    free = np.ones(len(x), dtype=bool)
    for m, region in enumerate(case.materials, start=1):
        if not free.any():
            break
        take = np.zeros(len(x), dtype=bool)
        take[free] = region.contains(x[free], tol)
        ids[take] = m
        free &= ~take
    return ids


def values(case, name: str, x, ids=None) -> np.ndarray:
    """Coefficient ``name`` (rho, c or k) at the points ``x`` (n, 3), each from the material holding it
    (``ids`` from :func:`assign`, computed when not given)."""
    x = np.asarray(x, dtype=float)
    ids = assign(case, x) if ids is None else ids
    out = np.empty(len(x))
    for m, mat in enumerate(all_materials(case)):
        on = ids == m
        if on.any():
            out[on] = getattr(mat, name).fn(x[on, 0], x[on, 1], x[on, 2])
    return out


def dump_material(m: Material) -> dict:
    """A material as plain data (summaries, cache keys)."""
    out = {c: str(getattr(m, c)) for c in COEFFICIENTS}
    if m.k_tensor is not None:
        out["k_tensor"] = tensor_text(m.k_tensor)
    if m.box is not None:
        out["box"] = [list(m.box[0]), list(m.box[1])]
    if m.where is not None:
        out["where"] = str(m.where)
    return out
