"""Cases are data: the :class:`Case` dataclass, TOML loading and validation.

A case file is TOML; the built-in cases live beside this module in ``cases/*.toml``. Every table's keys
are checked against the known ones, every expression is parsed by :mod:`cpsph.problem.expr`, and every problem is
reported as a :class:`CaseError` whose message starts with the offending field, e.g.
``particles.n: must be an integer >= 5, got 3``.
"""

from __future__ import annotations

import dataclasses
import re
import tomllib
from dataclasses import dataclass
from pathlib import Path

from ..errors import CaseError
from ..schemes import METHODS, SCHEMES
from ..solve.registry import NAMES, SOLVERS
from . import expr as _expr
from .builtins import builtin_names, builtin_text
from .domain import DOMAIN_KEYS, Domain
from .domains import parse_domain
from .fields import choice as _choice
from .fields import expression as _expression
from .fields import key as _key
from .fields import number as _number
from .fields import one_line as _one_line
from .fields import printable as _printable
from .fields import show as _show
from .materials import MATERIAL_KEYS, Material, dump_material, parse_materials, tensor_text
from .physical import check_absolute, check_capacities
from .quantities import REPORT_KEYS, Report, check_time, dump_report, parse_report
from .recommend import recommended, recommended_weights
from .regions import BOUNDARY_KEYS, dump_region, parse_regions

UPWIND = ("consistent", "literal")
REFERENCES = ("cylinder-series", "fgm-1d", "layered-1d")
VOLUMES = ("density", "lattice")
WEIGHTS = ("auto", "cells", "least-norm")  # the conservative scheme's pair weights (cpsph.system.conservative)
INTEGRATORS = NAMES  # the time integrators (cpsph.solve.registry): pc (the paper's), rkc, cn
PATHS = ("auto", "stencil", "general")  # operator storage: one stencil per lattice class, or weights per pair

# Bounds on what a case file may ask for (a case file is untrusted input: it is refused early, in one line).
MAX_FILE_BYTES = 1_000_000  # a case file is a page of TOML
MAX_NESTING = 10  # tables and arrays within one another (a case has 3: [boundary.xmin] T = ...)
MAX_PER_AXIS = 100_000  # particles along one axis (10^15 in all: the memory guard refuses far fewer)
MAX_OUTPUTS = 10_000  # output times (each keeps a whole field)
MAX_STEPS = 1e18  # t_end / dt (an int64 step counter; nobody waits for 10^18 steps)
MAX_SEED = 2**63 - 1
LENGTHS = (1e-30, 1e30)  # domain edges and coordinates (beyond them h**5 or r**2 leave floating point)
NAME_CHARS = "ASCII letters, digits, '-', '_' and '.'"
_TOO_DEEP = f"tables and arrays nested deeper than {MAX_NESTING} levels"
_NAME = re.compile(r"[A-Za-z0-9_-][A-Za-z0-9._-]{0,99}")  # a file stem: cpsph.runner.files.safe_stem keeps it

# Known keys per table, each with what it means (the comment is the documentation of the schema).
RUN_KEYS = ("method", "upwind", "dt", "t_end", "outputs", "safety", "path", "sigma", "integrator", "steady",
            "time_tol", "weights")  # fmt: skip
KNOWN = {
    "": (
        "name",
        "description",
        "domain",
        "particles",
        "material",
        "source",
        "initial",
        "boundary",
        "exact",
        "run",
        "report",
    ),
    "domain": DOMAIN_KEYS,  # and [domain.parts.<name>] (cpsph.problem.shapes), docs/geometry.md
    "particles": (
        "n",  # box: particles along the longest edge; cylinder: across the diameter
        "spacing",  # instead of n: the lattice spacing d0
        "h_factor",  # smoothing length h = h_factor * d0 (default 1.1, the paper's)
        "volume",  # "density": V_j = 1/pd_j (default, the paper's); "lattice": V_j = d0^3
        "jitter",  # random displacement of the particles (boundary ones along their flat face), a fraction of d0
        "seed",  # seed of the jitter (default 0)
    ),
    "material": MATERIAL_KEYS,  # and [material.<name>] regions: box, where, rho, c, k (docs/materials.md);
    # k: an expression, or a tensor (3 expressions: diagonal; 3 lists of 3: symmetric), one material only
    "source": ("f",),
    "initial": ("T",),
    "boundary": BOUNDARY_KEYS,
    "exact": ("T",),
    "run": RUN_KEYS,  # time_tol: an implicit integrator's dt = "auto" from the time error allowed at t_end (K)
    "report": REPORT_KEYS,  # the quantities of interest (cpsph.problem.quantities): not in the fingerprint
}


@dataclass(frozen=True)
class Case:
    name: str
    domain: Domain
    rho: _expr.Expr
    c: _expr.Expr
    k: _expr.Expr  # the isotropic conductivity; with a tensor k (k_tensor), its trace / 3
    f: _expr.Expr
    T0: _expr.Expr
    boundary: dict  # region name -> Boundary, in the file's order, "default" (if given) last
    exact: _expr.Expr | str | None = None  # an expression, a reference name, or None
    n: int | None = 21
    spacing: float | None = None
    h_factor: float = 1.1
    volume: str = "density"
    jitter: float = 0.0
    seed: int = 0
    method: str = "cpsph"
    upwind: str = "consistent"
    dt: float | str = "auto"
    t_end: float = 0.1
    outputs: tuple = ()
    safety: float = 0.5  # fraction of the explicit stability limit used by dt = "auto"
    path: str = "auto"  # "stencil" (box lattices), "general" (any layout), "auto": stencil where it applies
    sigma: float = 0.0  # stabilising blend: (1 - sigma) L_twopass + sigma L_compact (cpsph.discretise.compact)
    integrator: str = "pc"
    steady: bool = False  # solve the steady problem F(T) = 0 directly (cpsph.solve.steady) instead of marching
    time_tol: float | None = None  # cn, bdf2 with dt = "auto": the step from this error at t_end (cpsph.solve.accuracy)
    weights: str = "auto"  # conservative: "cells" (box lattices' two-point fluxes), "least-norm", "auto" (on_cells)
    description: str = ""
    materials: tuple = ()  # Material regions ([material.<name>]), first match wins; rho, c, k: the default's
    material_name: str = "default"  # the default material's name (what no region takes)
    k_tensor: tuple | None = None  # a tensor k: 6 Exprs xx, yy, zz, xy, xz, yz (cpsph.problem.materials); None: k
    source: str = ""  # where the case came from (file path or built-in name)
    report: Report | None = None  # the quantities of interest ([report]); does not change the run

    @property
    def default_material(self) -> Material:
        """The default material ([material]): what no region of :attr:`materials` takes."""
        return Material(self.material_name, self.rho, self.c, self.k, k_tensor=self.k_tensor)

    @property
    def d0(self) -> float:
        """The particle spacing: ``spacing``, or the one ``n`` gives (:meth:`cpsph.problem.domain.Domain.spacing`)."""
        return self.spacing if self.spacing is not None else self.domain.spacing(self.n)

    @property
    def layered(self) -> bool:
        """True when the case has material regions (then interfaces are treated sharply)."""
        return bool(self.materials)

    def face_types(self) -> dict:
        """Per face, the types of the regions that may take patches of it (known before any particle exists)."""
        out = {}
        for face in self.domain.faces:
            types, whole = set(), False
            for name, b in self.boundary.items():
                if name == "default" or (b.faces and face not in b.faces):
                    continue
                types.add(b.type)
                whole |= b.where is None
            if not whole and "default" in self.boundary:
                types.add(self.boundary["default"].type)
            out[face] = types
        return out

    def face_condition(self, face: str):
        """The one region that takes the whole of ``face`` (a :class:`Boundary`), or None when regions split it."""
        takers = [b for name, b in self.boundary.items() if name != "default" and (not b.faces or face in b.faces)]
        if not takers:
            return self.boundary.get("default")
        if len(takers) == 1 and takers[0].where is None:
            return takers[0]
        return None

    def replace(self, **changes) -> Case:
        """A copy with ``changes`` (Case fields), checked; a count ``n`` or a ``spacing`` replaces the other
        (:func:`one_count`)."""
        return validate(dataclasses.replace(self, **one_count(changes)))


def one_count(changes: dict) -> dict:
    """``changes`` with the particle count decided once: ``n`` (along the longest edge) and ``spacing``
    (d0) are two ways to say the one lattice spacing, so giving both (neither None) is refused, one line
    on ``particles``, and giving one drops the other. Case files, :func:`load_case`'s overrides (the CLI's
    ``--n`` and ``--spacing`` among them) and :meth:`Case.replace` all pass through here."""
    n, spacing = changes.get("n"), changes.get("spacing")
    if n is not None and spacing is not None:
        raise CaseError("particles", "give either n or spacing, not both")
    if n is not None:
        return {**changes, "spacing": None}
    if spacing is not None:
        return {**changes, "n": None}
    return changes


# every default once: a key a case file leaves out takes the dataclass field's default
_DEFAULT = {f.name: f.default for f in dataclasses.fields(Case) if f.default is not dataclasses.MISSING}
EXPRESSION_DEFAULTS = {"rho": "1", "c": "1", "k": "1", "f": "0", "T0": "0"}  # material, source, initial


def load_case(name_or_path, **overrides) -> Case:
    """Load a built-in case by name or a TOML file by path, then apply ``overrides``.

    Overrides are Case fields (``n, spacing, method, upwind, dt, t_end, outputs, ...``); ``None`` means
    "keep the file's value". Raises :class:`CaseError` on bad input.
    """
    text, source = _read(name_or_path)
    where = _printable(source)
    try:
        doc = tomllib.loads(text)
    except (RecursionError, MemoryError):  # tomllib recurses once per [ or {
        raise CaseError(where, f"malformed TOML: {_TOO_DEEP}") from None
    except tomllib.TOMLDecodeError as exc:
        raise CaseError(where, f"malformed TOML: {_one_line(exc)}") from None
    except ValueError:  # int() refuses more than 4300 digits
        raise CaseError(
            where, "malformed TOML: an integer of thousands of digits; integers must fit in 64 bits"
        ) from None
    if _depth(doc) > MAX_NESTING:
        raise CaseError(where, f"malformed TOML: {_TOO_DEEP}")
    case = from_dict(doc, source=source)
    overrides = one_count({k: v for k, v in overrides.items() if v is not None})
    unknown = set(overrides) - {f.name for f in dataclasses.fields(Case)}
    if unknown:
        raise CaseError(
            sorted(unknown)[0], f"unknown override; known: {', '.join(f.name for f in dataclasses.fields(Case))}"
        )
    if "outputs" not in overrides and "t_end" in overrides:
        # a shorter run keeps the file's outputs that it reaches, and always reports its end
        _number(overrides["t_end"], "run.t_end", positive=True)
        kept = tuple(t for t in case.outputs if t < overrides["t_end"])
        overrides["outputs"] = (*kept, overrides["t_end"])
    return validate(dataclasses.replace(case, **overrides))


def _read(name_or_path):
    name = str(name_or_path)
    if name in builtin_names():
        return builtin_text(name), name
    path = Path(name)
    try:
        exists = path.suffix == ".toml" or path.exists()
    except (OSError, ValueError):  # a NUL byte, a name too long for the file system
        exists = True  # and reading it says why
    if exists:
        try:
            with open(path, "rb") as fh:
                data = fh.read(MAX_FILE_BYTES + 1)  # bounded: /dev/zero is a "file" too
            text = data.decode("utf-8")
        except (OSError, ValueError) as exc:  # ValueError: UnicodeDecodeError, an embedded NUL
            reason = exc.strerror if isinstance(exc, OSError) and exc.strerror else _one_line(exc)
            raise CaseError("case", f"cannot read {_show(name)}: {reason}") from None
        if len(data) > MAX_FILE_BYTES:
            raise CaseError("case", f"{_show(name)} is larger than {MAX_FILE_BYTES} bytes, the limit for a case file")
        return text, str(path)
    raise CaseError(
        "case",
        f"unknown case {_show(name)}; built-in cases: {', '.join(builtin_names())}, or a path to a .toml file",
    )


def _depth(doc) -> int:
    """How deeply tables and arrays nest in ``doc`` (iteratively: the document may be deep)."""
    deepest, stack = 0, [(doc, 0)]
    while stack:
        value, depth = stack.pop()
        if isinstance(value, dict):
            value = list(value.values())
        elif not isinstance(value, list):
            continue
        depth += 1
        deepest = max(deepest, depth)
        if deepest > MAX_NESTING:
            break
        stack.extend((v, depth) for v in value)
    return deepest


def default_name(source: str) -> str:
    """The name of a case whose file gives none: its file stem, as a word (see :func:`check_name`)."""
    stem = re.sub(r"[^A-Za-z0-9._-]", "_", Path(str(source)).stem).lstrip(".")[:100]
    return stem or "case"


def check_name(name) -> str:
    """``name`` when it is a word that names files safely (:data:`NAME_CHARS`, not starting with '.',
    at most 100 characters), else CaseError."""
    if not isinstance(name, str) or not _NAME.fullmatch(name):
        raise CaseError(
            "name",
            f"must be a word of {NAME_CHARS}, not starting with '.', 1 to 100 characters "
            f"(it names the output files), got {_show(name)}",
        )
    return name


def _check_keys(table, where):
    if not isinstance(table, dict):
        raise CaseError(where or "case", "must be a table")
    known = KNOWN[where.split(".")[0] if where else ""]
    for key in table:
        if key not in known:
            field_name = f"{where}.{_key(key)}" if where else _key(key)
            raise CaseError(field_name, f"unknown key; known keys of [{where or 'top level'}]: {', '.join(known)}")


def from_dict(doc: dict, source: str = "<dict>") -> Case:
    """Build a :class:`Case` from a parsed TOML document (the schema: docs/cases.md)."""
    _check_keys(doc, "")
    for table in ("particles", "source", "initial", "exact", "run"):
        _check_keys(doc.get(table, {}), table)
    space, space_time = ("x", "y", "z"), ("x", "y", "z", "t")

    name = check_name(doc["name"]) if "name" in doc else default_name(source)
    description = doc.get("description", "")
    if not isinstance(description, str):
        raise CaseError("description", f"must be a string, got {_show(description)}")

    domain = parse_domain(doc.get("domain", {}), source)
    shape = domain.shape

    part = doc.get("particles", {})
    one_count({"n": part.get("n"), "spacing": part.get("spacing")})  # not both
    mat, src, ini, ex, run = (doc.get(t, {}) for t in ("material", "source", "initial", "exact", "run"))

    boundary = parse_regions(doc.get("boundary", {}), domain.faces, shape)
    default_material, materials = parse_materials(mat, EXPRESSION_DEFAULTS)

    exact = ex.get("T")
    if exact is not None:
        exact = exact if exact in REFERENCES else _expression(exact, "exact.T", space_time)

    report = None
    if "report" in doc:
        names = (default_material.name, *(m.name for m in materials))
        report = parse_report(doc["report"], bounds=domain.bounds, regions=tuple(boundary), materials=names)
    outputs = run.get("outputs")
    if outputs is not None and not isinstance(outputs, list):
        raise CaseError("run.outputs", f"must be a list of times, got {_show(outputs)}")
    case = Case(
        name=name,
        description=description,
        domain=domain,
        rho=default_material.rho,
        c=default_material.c,
        k=default_material.k,
        k_tensor=default_material.k_tensor,
        materials=materials,
        material_name=default_material.name,
        f=_expression(src.get("f", EXPRESSION_DEFAULTS["f"]), "source.f", space_time),
        T0=_expression(ini.get("T", EXPRESSION_DEFAULTS["T0"]), "initial.T", space),
        boundary=boundary,
        exact=exact,
        n=part.get("n", None if "spacing" in part else _DEFAULT["n"]),
        spacing=part.get("spacing", _DEFAULT["spacing"]),
        h_factor=part.get("h_factor", _DEFAULT["h_factor"]),
        volume=part.get("volume", _DEFAULT["volume"]),
        jitter=part.get("jitter", _DEFAULT["jitter"]),
        seed=part.get("seed", _DEFAULT["seed"]),
        method=run.get("method", _DEFAULT["method"]),
        upwind=run.get("upwind", _DEFAULT["upwind"]),
        dt=run.get("dt", _DEFAULT["dt"]),
        t_end=run.get("t_end", _DEFAULT["t_end"]),
        outputs=tuple(outputs) if outputs is not None else (),
        safety=run.get("safety", _DEFAULT["safety"]),
        path=run.get("path", _DEFAULT["path"]),
        sigma=run.get("sigma", _DEFAULT["sigma"]),
        integrator=run.get("integrator", _DEFAULT["integrator"]),
        steady=run.get("steady", _DEFAULT["steady"]),
        time_tol=run.get("time_tol", _DEFAULT["time_tol"]),
        weights=run.get("weights", _DEFAULT["weights"]),
        source=source,
        report=report,
    )
    return validate(case)


def validate(case: Case) -> Case:
    """Check the scalar fields of ``case`` and normalise them; returns the checked case."""
    changes = {}
    check_name(case.name)
    if case.spacing is None:
        if isinstance(case.n, bool) or not isinstance(case.n, int) or not 5 <= case.n <= MAX_PER_AXIS:
            raise CaseError("particles.n", f"must be an integer from 5 to {MAX_PER_AXIS}, got {_show(case.n)}")
    else:
        changes["spacing"] = float(_number(case.spacing, "particles.spacing", positive=True))
    changes["h_factor"] = float(_number(case.h_factor, "particles.h_factor", positive=True))
    if not 0.5 <= changes["h_factor"] <= 3.0:
        raise CaseError("particles.h_factor", f"must be between 0.5 and 3, got {_show(case.h_factor)}")
    _choice(case.volume, "particles.volume", VOLUMES)
    jitter = float(_number(case.jitter, "particles.jitter"))
    if not 0.0 <= jitter < 0.5:
        raise CaseError(
            "particles.jitter", f"must be in [0, 0.5) (a fraction of the spacing), got {_show(case.jitter)}"
        )
    changes["jitter"] = jitter
    _number(case.seed, "particles.seed", integer=True)
    if not 0 <= case.seed <= MAX_SEED:
        raise CaseError("particles.seed", f"must be an integer from 0 to 2**63 - 1, got {_show(case.seed)}")
    if case.method == "auto":  # the scheme measured best on such parts (cpsph.problem.recommend)
        case = dataclasses.replace(case, method=recommended(case), weights=recommended_weights(case))
    _choice(case.method, "run.method", (*METHODS, "auto"))
    _choice(case.upwind, "run.upwind", UPWIND)
    _choice(case.path, "run.path", PATHS)
    _choice(case.integrator, "run.integrator", INTEGRATORS)
    _choice(case.weights, "run.weights", WEIGHTS)
    if case.weights != "auto" and case.method != "conservative":
        raise CaseError("run.weights", f'chooses the conservative scheme\'s weights; method is "{case.method}"')
    if not isinstance(case.steady, bool):
        raise CaseError("run.steady", f"must be true or false, got {_show(case.steady)}")
    if case.steady:
        check_steady(case)
    sigma = float(_number(case.sigma, "run.sigma"))
    if not 0.0 <= sigma <= 1.0:
        raise CaseError(
            "run.sigma", f"must be in [0, 1] (the fraction of the compact Laplacian), got {_show(case.sigma)}"
        )
    if sigma > 0 and not SCHEMES[case.method].blend:
        takes = ", ".join(name for name, s in SCHEMES.items() if s.blend)
        raise CaseError("run.sigma", f"the blend is for the schemes {takes}, not {case.method}")
    changes["sigma"] = sigma
    if case.k_tensor is not None:
        _check_tensor(case, sigma)
    if case.dt != "auto":
        if isinstance(case.dt, str):
            try:
                dt = float(case.dt)
            except ValueError:
                raise CaseError("run.dt", f'must be a number > 0 or "auto", got {_show(case.dt)}') from None
        else:
            dt = case.dt
        changes["dt"] = float(_number(dt, "run.dt", positive=True))
    t_end = float(_number(case.t_end, "run.t_end", positive=True))
    changes["t_end"] = t_end
    safety = float(_number(case.safety, "run.safety", positive=True))
    if safety > 1.0:
        raise CaseError(
            "run.safety", f"must be in (0, 1] (a fraction of the explicit stability limit), got {_show(case.safety)}"
        )
    changes["safety"] = safety
    if case.time_tol is not None:
        implicit = tuple(name for name, r in SOLVERS.items() if r.marches and not r.explicit)
        if case.steady or case.integrator not in implicit or case.dt != "auto":
            raise CaseError(
                "run.time_tol",
                f'sets dt = "auto" of an implicit integrator ({", ".join(implicit)}); this run has integrator '
                f"{case.integrator!r}, dt {_show(case.dt)}" + (", steady" if case.steady else ""),
            )
        changes["time_tol"] = float(_number(case.time_tol, "run.time_tol", positive=True))
    if "dt" in changes and t_end / changes["dt"] > MAX_STEPS:
        raise CaseError("run.dt", f"t_end / dt = {t_end / changes['dt']:.3g} steps; at most {MAX_STEPS:.0e}")
    if not isinstance(case.outputs, (list, tuple)):
        raise CaseError("run.outputs", f"must be a list of times, got {_show(case.outputs)}")
    if len(case.outputs) > MAX_OUTPUTS:
        raise CaseError("run.outputs", f"at most {MAX_OUTPUTS} output times, got {len(case.outputs)}")
    outputs = []
    for value in case.outputs or (t_end,):
        t = float(_number(value, "run.outputs", positive=True))
        if t > t_end * (1 + 1e-12):
            raise CaseError("run.outputs", f"output time {t} is past t_end = {t_end}; give times in (0, t_end]")
        outputs.append(t)
    outputs = sorted(set(outputs))
    if abs(outputs[-1] - t_end) > 1e-12 * t_end:
        outputs.append(t_end)
    changes["outputs"] = tuple(outputs)
    check_time(case.report, changes["outputs"])
    d = case.domain
    d.check(_check_lengths)
    _check_counts(case, changes.get("spacing"))
    _check_material_boxes(case)
    check_capacities(case)
    check_absolute(case)
    if case.exact == "cylinder-series" and d.shape != "cylinder":
        raise CaseError("exact.T", 'the reference "cylinder-series" needs domain.shape = "cylinder"')
    if case.exact in ("fgm-1d", "layered-1d") and d.shape != "box":
        raise CaseError("exact.T", f'the reference "{case.exact}" needs domain.shape = "box"')
    return dataclasses.replace(case, **changes)


def _check_tensor(case: Case, sigma: float):
    """Where a tensor k applies: the flux form ``div(K grad T)`` of the two-pass schemes (the corrected
    weights: ``q = G T``, ``F = K q``, ``div F``) and the conservative scheme (second moments ``V K``)
    without the blend, on one material, without the 1-D
    and series references (they assume an isotropic k)."""
    takes = ", ".join(name for name, s in SCHEMES.items() if s.weights in ("corrected", "conservative"))
    if SCHEMES[case.method].weights not in ("corrected", "conservative"):
        raise CaseError(
            "material.k", f"a tensor k is taken by the two-pass schemes {takes} (run.sigma = 0), not {case.method}"
        )
    if sigma > 0:
        raise CaseError(
            "run.sigma", f"the blend does not take a tensor k (material.k); {takes} take it with run.sigma = 0"
        )
    if case.materials:
        raise CaseError("material.k", "a tensor k is taken on a single material for now; drop the material regions")
    if case.exact in REFERENCES:
        raise CaseError("exact.T", f'the reference "{case.exact}" assumes an isotropic k; material.k is a tensor')


def _check_material_boxes(case: Case):
    """A material box must overlap the domain (its bounding box for the cylinder)."""
    lo, hi = case.domain.bounds
    for m in case.materials:
        if m.box is None:
            continue
        for axis, a0, a1, b0, b1 in zip("xyz", m.box[0], m.box[1], lo, hi):
            if a1 < b0 or a0 > b1:
                raise CaseError(
                    f"material.{_key(m.name)}.box",
                    f"lies outside the domain along {axis}: {a0:g} .. {a1:g} against the domain's {b0:g} .. {b1:g}",
                )


def check_steady(case: Case):
    """A steady state needs data that do not change in time (the source, every region's coefficients)."""
    named = [("source.f", case.f)]
    for name, b in case.boundary.items():
        named += [(f"boundary.{name}.{k}", e) for k, e in b.coefficients().items()]
        if b.T is not None:
            named.append((f"boundary.{name}.T", b.T))
    for where, e in named:
        if "t" in e.variables:
            raise CaseError(where, "depends on t; a steady state (run.steady = true) needs data constant in time")
    if not any(_fixes_level(b) for b in case.boundary.values()):
        raise CaseError(
            "run.steady",
            "no boundary region fixes the temperature (dirichlet, convection with h > 0 or radiation with "
            "emissivity > 0): with zero-flux and prescribed-flux regions only the steady state is not unique; "
            "add such a region or run the transient (run.steady = false)",
        )


def _fixes_level(b) -> bool:
    """Whether a region can fix the steady state's level: dirichlet, or a coefficient of T (h, emissivity)
    that is not the constant zero (a varying one is checked on the particles, :mod:`cpsph.runner.setup`)."""
    if b.type == "dirichlet":
        return True
    return any(e is not None and not (e.is_constant and float(e.sym) == 0.0) for e in (b.h, b.emissivity))


def _check_lengths(field: str, coordinates, lengths):
    small, large = LENGTHS
    if not all(small <= length <= large for length in lengths) or not all(abs(c) <= large for c in coordinates):
        raise CaseError(
            field,
            f"edges (and the radius) must be {small:g} to {large:g} long and coordinates within +-{large:g}; "
            f"got edges {', '.join(f'{length:.3g}' for length in lengths)}",
        )


def _check_counts(case: Case, spacing):
    """At most :data:`MAX_PER_AXIS` particles along each axis, before anything counts or allocates them."""
    d = case.domain
    lengths = d.edges()
    if spacing is None:  # n along the longest edge (box, surface) or across the diameter (cylinder)
        field = "particles.n"
        d0 = d.spacing(case.n)
    else:
        field, d0 = "particles.spacing", spacing
    for axis, length in lengths.items():
        count = length / d0 + 1
        if not count <= MAX_PER_AXIS:  # also NaN
            raise CaseError(
                field, f"gives {count:.3g} particles along {axis}; at most {MAX_PER_AXIS} per axis (spacing {d0:.3g})"
            )


def dump_summary(case: Case) -> dict:
    """The case's own description as plain data (for summaries and cache keys)."""
    out = {}
    for f in dataclasses.fields(case):
        value = getattr(case, f.name)
        if f.name == "boundary":
            value = {name: dump_region(b) for name, b in value.items()}
        elif f.name == "materials":
            if not value:  # one material: the description (and fingerprint) of the cases before regions
                continue
            value = {m.name: dump_material(m) for m in value}
        elif f.name == "material_name" and value == "default":
            continue
        elif f.name == "report":
            if value is None:  # no [report]: the description of the cases before it
                continue
            value = dump_report(value)
        elif f.name == "k_tensor":
            if value is None:  # an isotropic k: the description (and fingerprint) of the cases before tensors
                continue
            value = tensor_text(value)
        elif f.name == "time_tol" or f.name == "weights":
            if value in (None, "auto"):  # the description (and fingerprint) of the cases before the key
                continue
        elif isinstance(value, _expr.Expr):
            value = str(value)
        elif isinstance(value, Domain):
            value = value.dump()
        out[f.name] = value
    return out


def fingerprint(case: Case) -> str:
    """The case's one fingerprint: SHA-256 (24 hex digits) of its description without where it was read from.

    The run cache and the checkpoints key on it (with the code version beside it), so the same case read
    from its built-in name or from a copy of its file is the same case.
    """
    import hashlib
    import json

    description = dump_summary(case)
    description.pop("source", None)
    description.pop("report", None)  # what a case reports does not change its run: cached runs are reused
    text = json.dumps(description, sort_keys=True, default=str)
    return hashlib.sha256(text.encode()).hexdigest()[:24]
