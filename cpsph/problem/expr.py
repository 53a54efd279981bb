"""The safe expression language of case files.

A case gives its coefficients, sources, boundary values and boundary regions as strings such as
``"1 + 0.5*x + 0.25*y*z"`` or ``"z < 1.0 and nx > 0.5"``. They are parsed with :mod:`ast` into a tree
that is checked node by node and translated into a sympy expression; nothing from the file is ever passed
to ``eval``. The language is

- numbers, the variables ``x y z t`` and the constants ``pi e``; on a boundary, where the caller allows
  them, also ``nx ny nz`` (the outward unit normal of the boundary particle);
- ``+ - * / **``, unary ``+ -`` and parentheses;
- the functions ``sin cos tan exp log sqrt abs sinh cosh tanh`` of one argument, and ``min max`` of two
  or more;
- comparisons ``< <= > >= == !=``, chains included (``0 < x < 1`` is ``0 < x and x < 1``), and
  ``and or not`` between conditions;
- the conditional ``where(cond, a, b)``, or Python's ``a if cond else b``: ``a`` where ``cond`` holds,
  ``b`` elsewhere (``a`` and ``b`` both numbers, or both conditions). ``where(x < 0.5, 1, 100)`` is a
  piecewise coefficient, ``max(0, sin(x))`` a clipped one, ``z < 1 and nx > 0.5`` a boundary region.

Numbers and conditions do not mix: a condition where a number is expected (``"x < 1"`` as a
coefficient, ``(x < 1) + 2``) is refused with a hint to write ``where(cond, a, b)``, and a number where a
condition is expected (``"x + 1"`` as a region, ``x and y``) is refused too. :func:`parse` reads a number,
:func:`parse_condition` a condition.

Anything else (other names, attribute access, subscripts, ``lambda``, comprehensions, keyword or starred
arguments, strings, ``True``/``False``) is rejected with the offending token and the list of allowed
names. Bounds keep sympy fast on any input: at most 2000 characters, 60 levels of nesting, exponents of at
most 1000, ``min``/``max`` of at most 6 arguments and 8 in all, and no comparison of a conditional value
inside the condition of another (``where(where(x < 1, x, y) < 0.5, a, b)``: write the cases out with
``and``/``or``). The sympy form gives exact derivatives (the convection coefficients ``grad k``; a ``where``,
``min`` or ``max`` differentiates branch by branch, the jump itself contributes nothing) and numpy
callables for evaluation on particles: :meth:`Expr.fn` ``(x, y, z, t)`` for numbers without normals,
:meth:`Expr.fn_at` ``({"x": ..., "nx": ...})`` for numbers in any variables, :meth:`Expr.test` for
conditions (a boolean array).
"""

from __future__ import annotations

import ast
import math
import warnings
from dataclasses import dataclass

import numpy as np
import sympy
from sympy.core.relational import Relational
from sympy.logic.boolalg import BooleanAtom, BooleanFunction

VARIABLES = ("x", "y", "z", "t")  # the default variables of parse / parse_condition
NORMALS = ("nx", "ny", "nz")  # the outward normal of a boundary particle: only where the caller allows them
ALL_VARIABLES = VARIABLES + NORMALS  # every name a caller may allow; the order of fn_at's lambdified arguments
CONSTANTS = {"pi": sympy.pi, "e": sympy.E}
FUNCTIONS = {
    "sin": sympy.sin,
    "cos": sympy.cos,
    "tan": sympy.tan,
    "exp": sympy.exp,
    "log": sympy.log,
    "sqrt": sympy.sqrt,
    "abs": sympy.Abs,
    "sinh": sympy.sinh,
    "cosh": sympy.cosh,
    "tanh": sympy.tanh,
}
MULTI_FUNCTIONS = {"min": sympy.Min, "max": sympy.Max}  # two or more arguments
CONDITIONAL = "where"  # where(cond, a, b); `if` is a Python keyword, so `if(...)` cannot be parsed
_SYMBOLS = {name: sympy.Symbol(name, real=True) for name in ALL_VARIABLES}
_NORMAL_SYMBOLS = frozenset(_SYMBOLS[n] for n in NORMALS)
_BINARY = {
    ast.Add: lambda a, b: a + b,
    ast.Sub: lambda a, b: a - b,
    ast.Mult: lambda a, b: a * b,
    ast.Div: lambda a, b: a / b,
    ast.Pow: lambda a, b: a**b,
}
_COMPARE = {
    ast.Lt: sympy.Lt,
    ast.LtE: sympy.Le,
    ast.Gt: sympy.Gt,
    ast.GtE: sympy.Ge,
    ast.Eq: sympy.Eq,
    ast.NotEq: sympy.Ne,
}
_OPERATORS = "+ - * / ** < <= > >= == != and or not, a if cond else b"
_MAX_LENGTH = 2000  # longer strings are not expressions anyone writes by hand
_MAX_DEPTH = 60  # nesting bound: keeps sympy and Python's recursion far from their limits
_MAX_LOG10 = 308.25  # log10 of the largest double: beyond it a number is no double (and exact integers grow)
_MIN_LOG10 = -400.0  # below the smallest double: 0 to numpy, and kept from growing too
_BIG_INT = 2**53  # larger integers become floats, so that numpy evaluates them (int64 would overflow)
_SIMPLIFY_NODES = 60  # derivatives larger than this are left unsimplified (sympy.simplify can take minutes)
_PIECEWISE = (sympy.Piecewise, sympy.Heaviside, sympy.Min, sympy.Max)  # derivatives holding these: unsimplified
_MAX_MINMAX_ARGS = 8  # min/max arguments in one expression: sympy compares them pairwise (and again in diff)
_MAX_MINMAX_CALL = 6  # ... and in one call (the derivative of max of n arguments builds n maxima of n - 1)
_SAMPLE = {"x": 0.5, "y": 0.25, "z": 0.75, "t": 0.125, "nx": 0.48, "ny": 0.6, "nz": 0.64}  # parse's trial point


class ExprError(ValueError):
    """An expression that is not in the language; the message names the offending token."""


def allowed_names(variables=VARIABLES) -> str:
    return ", ".join([*variables, *CONSTANTS, *FUNCTIONS, *MULTI_FUNCTIONS, CONDITIONAL])


def _is_condition(sym) -> bool:
    """A relational, And/Or/Not of them, or true/false (a sympy Symbol is a Boolean too, so not isinstance)."""
    return isinstance(sym, (Relational, BooleanFunction, BooleanAtom))


@dataclass(frozen=True)
class Expr:
    """A parsed expression: its text and its sympy form, a number or a condition.

    - :meth:`fn` ``(x, y, z, t)``: a number without normals on arrays (the fast path of the solver);
    - :meth:`fn_at` ``(values)``: a number in any of ``x y z t nx ny nz`` given by name (missing ones 0);
    - :meth:`test` ``(values)``: a condition, as a numpy bool array.
    """

    text: str
    sym: sympy.Basic

    @property
    def variables(self) -> set[str]:
        return {s.name for s in self.sym.free_symbols}

    @property
    def is_constant(self) -> bool:
        return not self.sym.free_symbols

    @property
    def is_condition(self) -> bool:
        """Whether this is a condition (from :func:`parse_condition`) rather than a number."""
        return _is_condition(self.sym)

    @property
    def uses_normal(self) -> bool:
        """Whether the expression holds ``nx``, ``ny`` or ``nz`` (then only :meth:`fn_at` / :meth:`test`)."""
        return bool(self.sym.free_symbols & _NORMAL_SYMBOLS)

    def fn(self, x, y=0.0, z=0.0, t=0.0):
        """Evaluate on arrays, broadcast to the common shape of the arguments.

        An expression in ``nx ny nz`` raises :class:`ExprError` here: evaluate it with :meth:`fn_at`
        (a condition gives 1.0 where it holds, 0.0 elsewhere; :meth:`test` gives booleans).
        """
        x, y, z, t = np.broadcast_arrays(*(np.asarray(v, dtype=float) for v in (x, y, z, t)))
        with np.errstate(all="ignore"):
            value = _lambdify(self.sym)(x, y, z, t)
        return np.broadcast_to(np.asarray(value, dtype=float), x.shape).copy()

    def fn_at(self, values) -> np.ndarray:
        """Evaluate with ``values``, a mapping from names among ``x y z t nx ny nz`` to arrays or numbers.

        Missing names are 0; all values are broadcast to their common shape, which the float result has.
        """
        value, shape = self._evaluate(values, "fn_at")
        return np.broadcast_to(np.asarray(value, dtype=float), shape).copy()

    def test(self, values) -> np.ndarray:
        """Evaluate a condition with ``values`` (as :meth:`fn_at`): a numpy bool array of the common shape.

        NaN inputs fail every comparison but ``!=``. A number (not a condition) raises :class:`ExprError`.
        """
        if not self.is_condition:
            raise ExprError(f"expression {_quote(self.text)} is not a condition; write a comparison such as 'z < 1.0'")
        value, shape = self._evaluate(values, "test")
        return np.broadcast_to(np.asarray(value, dtype=bool), shape).copy()

    def _evaluate(self, values, caller):
        """``(value, shape)``: the lambdified form on the broadcast ``values``, and their common shape."""
        unknown = [k for k in values if k not in _SYMBOLS]
        if unknown:
            raise ExprError(f"{caller}: unknown variable {unknown[0]!r}; known: {', '.join(ALL_VARIABLES)}")
        args = np.broadcast_arrays(*(np.asarray(values.get(v, 0.0), dtype=float) for v in ALL_VARIABLES))
        with np.errstate(all="ignore"):
            return _lambdify_all(self.sym)(*args), args[0].shape

    def diff(self, name: str) -> Expr:
        if self.is_condition:
            raise ExprError(f"condition {_quote(self.text)} has no derivative")
        d = sympy.diff(self.sym, _SYMBOLS[name])  # a Piecewise differentiates branch by branch (no delta)
        # bounded: simplify is exponential on deep nestings, and takes seconds on a Piecewise, Heaviside or Max
        if _nodes(d, _SIMPLIFY_NODES) <= _SIMPLIFY_NODES and not d.has(*_PIECEWISE):
            d = sympy.simplify(d)
        return Expr(f"d({self.text})/d{name}", d)

    def __str__(self) -> str:
        return self.text


def _nodes(sym, limit: int) -> int:
    """Nodes of ``sym``'s tree, counting stops past ``limit``."""
    count = 0
    for _ in sympy.preorder_traversal(sym):
        count += 1
        if count > limit:
            break
    return count


def _quote(source: str, limit: int = 60) -> str:
    """``source`` as it appears in a message: quoted (control characters escaped), long ones shortened."""
    return repr(source) if len(source) <= limit else repr(source[:limit]) + "..."


_LAMBDIFY_CACHE: dict = {}  # sym -> f(x, y, z, t): Expr.fn's
_LAMBDIFY_ALL_CACHE: dict = {}  # sym -> f(x, y, z, t, nx, ny, nz): Expr.fn_at's and Expr.test's


def _lambdify(sym):
    fn = _LAMBDIFY_CACHE.get(sym)
    if fn is None:
        if sym.free_symbols & _NORMAL_SYMBOLS:
            fn = _needs_normals(sym)
        else:
            fn = sympy.lambdify([_SYMBOLS[v] for v in VARIABLES], sym, modules="numpy")
        _LAMBDIFY_CACHE[sym] = fn
    return fn


def _needs_normals(sym):
    names = ", ".join(sorted(s.name for s in sym.free_symbols & _NORMAL_SYMBOLS))

    def refuse(*_):
        raise ExprError(f"expression {_quote(str(sym))} uses the normal ({names}): evaluate it with fn_at")

    return refuse


def _lambdify_all(sym):
    fn = _LAMBDIFY_ALL_CACHE.get(sym)
    if fn is None:
        fn = sympy.lambdify([_SYMBOLS[v] for v in ALL_VARIABLES], sym, modules="numpy")
        _LAMBDIFY_ALL_CACHE[sym] = fn
    return fn


def parse(text, variables=VARIABLES) -> Expr:
    """Parse ``text`` (a string or a number) into a numeric :class:`Expr` using only ``variables``.

    ``variables`` are names among ``x y z t nx ny nz``. Raises :class:`ExprError` naming the offending
    token and the allowed names; a condition (``"x < 1"``) is refused with a hint to write ``where``.
    """
    source, sym = _parse(text, variables)
    if _is_condition(sym):
        raise ExprError(
            f"expression {_quote(source)} is a condition where a number is expected; "
            "write where(cond, a, b) for a value that depends on it"
        )
    return _checked(source, sym)


def parse_condition(text, variables=VARIABLES) -> Expr:
    """Parse ``text`` into a condition :class:`Expr` (comparisons joined by ``and or not``, ``where``).

    Evaluate it with :meth:`Expr.test`. A number where a condition is expected raises :class:`ExprError`.
    """
    source, sym = _parse(text, variables)
    if not _is_condition(sym):
        raise ExprError(f"expression {_quote(source)} is not a condition; write a comparison such as 'z < 1.0'")
    return _checked(source, sym)


def _parse(text, variables):
    """``(source, sym)``: the stripped text and its translation, not yet checked as a whole."""
    variables = tuple(variables)
    for v in variables:
        if v not in _SYMBOLS:
            raise ValueError(f"unknown variable {v!r}; known: {', '.join(ALL_VARIABLES)}")
    if isinstance(text, bool) or not isinstance(text, (str, int, float)):
        raise ExprError(f"expected a string or a number, got {type(text).__name__}")
    if isinstance(text, int) and text.bit_length() > 1024:  # beyond any double; str() of it may refuse
        raise _out_of_range()
    source = str(text).strip()
    if not source:
        raise ExprError("empty expression")
    if len(source) > _MAX_LENGTH:
        raise ExprError(f"expression longer than {_MAX_LENGTH} characters ({len(source)} given)")
    try:
        with warnings.catch_warnings():  # "1if x else 2" warns on stderr before it fails: one line only
            warnings.simplefilter("ignore")
            tree = ast.parse(source, mode="eval")
    except (SyntaxError, ValueError, MemoryError, RecursionError) as exc:
        raise ExprError(f"malformed expression {_quote(source)}: {getattr(exc, 'msg', exc)}") from None
    minmax = sum(  # ast.walk is iterative: no recursion on deep trees
        len(n.args)
        for n in ast.walk(tree)
        if isinstance(n, ast.Call) and isinstance(n.func, ast.Name) and n.func.id in MULTI_FUNCTIONS
    )
    if minmax > _MAX_MINMAX_ARGS:
        raise ExprError(f"too many min/max arguments ({minmax}; at most {_MAX_MINMAX_ARGS} in one expression)")
    try:
        sym = _translate(tree.body, variables, 0)
    except (RecursionError, MemoryError):
        raise ExprError(f"expression nested too deeply: {_quote(source)}") from None
    return source, sym


def _check_value(sym, source):
    """Refuse ``sym`` if it holds an infinity, a nan or a complex constant."""
    if sym.has(sympy.zoo, sympy.nan, sympy.oo, -sympy.oo):
        raise ExprError(f"expression {_quote(source)} is not finite")
    for node in sympy.preorder_traversal(sym):  # (-1)**0.5, log(-2): a complex constant is not a temperature
        if getattr(node, "is_number", False) and node.is_extended_real is False:
            raise ExprError(f"expression {_quote(source)} is not real: it holds {_quote(str(node))}")


def _checked(source, sym) -> Expr:
    _check_value(sym, source)
    big = {a: sympy.Float(a) for a in sym.atoms(sympy.Integer) if abs(a) > _BIG_INT}
    if big:
        sym = sym.xreplace(big)
    e = Expr(source, sym)
    try:  # the numpy form once, at a sample point: whatever cannot be evaluated is refused here, not mid-run
        if e.is_condition:
            e.test({k: np.array([v]) for k, v in _SAMPLE.items()})
        elif e.uses_normal:
            e.fn_at({k: np.array([v]) for k, v in _SAMPLE.items()})
        else:  # fn itself: its lambdify cache is filled for the solver
            e.fn(np.array([_SAMPLE["x"]]), _SAMPLE["y"], _SAMPLE["z"], _SAMPLE["t"])
    except Exception as exc:  # noqa: BLE001 (any failure of sympy's printer or numpy is bad input)
        raise ExprError(f"expression {_quote(source)} cannot be evaluated: {type(exc).__name__}") from None
    return e


def _reject(token, variables) -> ExprError:
    if isinstance(token, str):
        token = _quote(token)
    else:
        token = repr(token) if len(repr(token)) <= 60 else repr(token)[:60] + "..."
    return ExprError(f"offending token {token}; allowed names: {allowed_names(variables)}; operators {_OPERATORS}")


def _log10(number: sympy.Number) -> float:
    """log10 |number| of a nonzero sympy number (exact integers of any size)."""
    if isinstance(number, sympy.Rational):
        return math.log10(abs(int(number.p))) - math.log10(int(number.q))
    return float(sympy.log(abs(number), 10))


def _out_of_range() -> ExprError:
    return ExprError("number beyond floating-point range (magnitudes up to 1.8e308)")


def _check_log10(lg: float):
    if not _MIN_LOG10 <= lg <= _MAX_LOG10:
        raise _out_of_range()


def _check_power(base: sympy.Number, exponent: sympy.Number):
    if base.is_zero or abs(base) == 1:  # is_zero: Float(0.0) != 0 in sympy >= 1.13
        return
    _check_log10(float(exponent) * _log10(base))


def _in_range(value):
    """``value``, unless it is a number beyond any double (exact rationals are refused before they grow)."""
    if isinstance(value, sympy.Number) and not value.is_zero and value.is_finite:  # Float(0.0) != 0 in sympy
        _check_log10(_log10(value))
    return value


def _number(node, variables, depth):
    """The translation of ``node``, which must be a number (not a condition)."""
    sym = _translate(node, variables, depth)
    if _is_condition(sym):
        raise ExprError(f"condition {_quote(ast.unparse(node))} used as a number; write where(cond, a, b)")
    return sym


def _condition(node, variables, depth):
    """The translation of ``node``, which must be a condition (not a number)."""
    sym = _translate(node, variables, depth)
    if not _is_condition(sym):
        raise ExprError(f"{_quote(ast.unparse(node))} is not a condition; write a comparison such as 'z < 1.0'")
    return sym


def _operand(node, variables, depth):
    """A number that is compared or chosen: checked here, before sympy decides a comparison with it."""
    sym = _number(node, variables, depth)
    _check_value(sym, ast.unparse(node))
    return sym


def _translate(node, variables, depth):
    if depth > _MAX_DEPTH:
        raise ExprError(f"expression nested deeper than {_MAX_DEPTH} levels")
    depth += 1
    if isinstance(node, ast.Constant):
        if isinstance(node.value, bool) or not isinstance(node.value, (int, float)):
            raise _reject(node.value, variables)
        if not np.isfinite(node.value):
            raise ExprError(f"number {node.value!r} is not finite")
        return _in_range(sympy.Float(node.value) if isinstance(node.value, float) else sympy.Integer(node.value))
    if isinstance(node, ast.Name):
        if node.id in variables:
            return _SYMBOLS[node.id]
        if node.id in CONSTANTS:
            return CONSTANTS[node.id]
        raise _reject(node.id, variables)
    if isinstance(node, ast.BinOp):
        op = _BINARY.get(type(node.op))
        if op is None:
            raise _reject(_op_symbol(node.op), variables)
        left = _number(node.left, variables, depth)
        right = _number(node.right, variables, depth)
        try:
            if isinstance(node.op, ast.Pow) and right.is_number:
                if bool(abs(right) > 1000):
                    raise ExprError("exponent too large (at most 1000 in magnitude)")
                if isinstance(left, sympy.Number) and isinstance(right, sympy.Number):
                    _check_power(left, right)  # before computing it: (10**1000)**1000 is a million digits
            return _in_range(op(left, right))
        except ExprError:
            raise
        except (ZeroDivisionError, OverflowError, ValueError, TypeError) as exc:
            raise ExprError(f"cannot evaluate: {exc}") from None
    if isinstance(node, ast.UnaryOp) and isinstance(node.op, (ast.UAdd, ast.USub)):
        operand = _number(node.operand, variables, depth)
        return -operand if isinstance(node.op, ast.USub) else operand
    if isinstance(node, ast.UnaryOp) and isinstance(node.op, ast.Not):
        return sympy.Not(_condition(node.operand, variables, depth))
    if isinstance(node, ast.BoolOp):
        parts = [_condition(v, variables, depth) for v in node.values]
        return sympy.And(*parts) if isinstance(node.op, ast.And) else sympy.Or(*parts)
    if isinstance(node, ast.Compare):
        for op in node.ops:
            if type(op) not in _COMPARE:
                raise _reject(_op_symbol(op), variables)
        terms = [_operand(n, variables, depth) for n in (node.left, *node.comparators)]
        try:
            links = [_COMPARE[type(op)](a, b) for op, a, b in zip(node.ops, terms, terms[1:])]
        except TypeError as exc:  # sympy cannot order what is not real
            raise ExprError(f"cannot compare in {_quote(ast.unparse(node))}: {exc}") from None
        return links[0] if len(links) == 1 else sympy.And(*links)
    if isinstance(node, ast.IfExp):
        return _conditional(node, node.test, node.body, node.orelse, variables, depth)
    if isinstance(node, ast.Call):
        name = node.func.id if isinstance(node.func, ast.Name) else ast.unparse(node.func)
        if name not in FUNCTIONS and name not in MULTI_FUNCTIONS and name != CONDITIONAL:
            raise _reject(name, variables)
        if node.keywords:
            raise ExprError(f"function {name!r} takes no keyword arguments")
        if any(isinstance(a, ast.Starred) for a in node.args):
            raise ExprError(f"function {name!r} takes no starred arguments")
        if name == CONDITIONAL:
            if len(node.args) != 3:
                raise ExprError(f"function {name!r} takes exactly three arguments: where(cond, a, b)")
            return _conditional(node, *node.args, variables, depth)
        if name in MULTI_FUNCTIONS:
            if not 2 <= len(node.args) <= _MAX_MINMAX_CALL:
                raise ExprError(f"function {name!r} takes 2 to {_MAX_MINMAX_CALL} arguments ({len(node.args)} given)")
            args = [_operand(a, variables, depth) for a in node.args]
            try:
                return MULTI_FUNCTIONS[name](*args)
            except (ValueError, TypeError) as exc:
                raise ExprError(f"cannot evaluate {name}: {exc}") from None
        if len(node.args) != 1:
            raise ExprError(f"function {name!r} takes exactly one argument")
        return FUNCTIONS[name](_number(node.args[0], variables, depth))
    raise _reject(ast.unparse(node), variables)


def _conditional(node, test, body, orelse, variables, depth):
    """``where(test, body, orelse)``: a Piecewise of two numbers, or the condition of two conditions."""
    cond = _translate(test, variables, depth)
    if not _is_condition(cond):
        raise ExprError(
            f"{_quote(ast.unparse(test))} is not a condition in {_quote(ast.unparse(node))}; "
            "write a comparison such as 'z < 1.0'"
        )
    a = _translate(body, variables, depth)
    b = _translate(orelse, variables, depth)
    if _is_condition(a) != _is_condition(b):
        raise ExprError(f"the two branches of {_quote(ast.unparse(node))} must both be numbers or both conditions")
    if _is_condition(a):
        return sympy.Or(sympy.And(cond, a), sympy.And(sympy.Not(cond), b))
    _check_value(a, ast.unparse(body))
    _check_value(b, ast.unparse(orelse))
    if cond.has(sympy.Piecewise):  # sympy folds it into nested ITEs: seconds to build, minutes when nested
        raise ExprError(
            f"the condition {_quote(ast.unparse(test))} compares a conditional value; "
            "write its cases out with and/or instead"
        )
    return sympy.Piecewise((a, cond), (b, True))


def _op_symbol(op) -> str:
    return {
        ast.BitXor: "^",
        ast.Mod: "%",
        ast.FloorDiv: "//",
        ast.MatMult: "@",
        ast.BitAnd: "&",
        ast.BitOr: "|",
        ast.LShift: "<<",
        ast.RShift: ">>",
        ast.In: "in",
        ast.NotIn: "not in",
        ast.Is: "is",
        ast.IsNot: "is not",
    }.get(type(op), type(op).__name__)
