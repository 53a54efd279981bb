"""The safe expression language of case files.

A case gives its coefficients, sources and boundary values as strings such as ``"1 + 0.5*x + 0.25*y*z"``.
They are parsed with :mod:`ast` into a tree that is checked node by node and translated into a sympy
expression; nothing from the file is ever passed to ``eval``. The language is

- numbers, the variables ``x y z t`` and the constants ``pi e``;
- ``+ - * / **``, unary ``+ -`` and parentheses;
- the functions ``sin cos tan exp log sqrt abs sinh cosh tanh`` of one argument.

Anything else is rejected with the offending token and the list of allowed names. The sympy form gives
exact derivatives (the convection coefficients ``grad k``) and a numpy callable for evaluation on particles.
"""

from __future__ import annotations

import ast
import math
import warnings
from dataclasses import dataclass

import numpy as np
import sympy

VARIABLES = ("x", "y", "z", "t")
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
_SYMBOLS = {name: sympy.Symbol(name, real=True) for name in VARIABLES}
_BINARY = {
    ast.Add: lambda a, b: a + b,
    ast.Sub: lambda a, b: a - b,
    ast.Mult: lambda a, b: a * b,
    ast.Div: lambda a, b: a / b,
    ast.Pow: lambda a, b: a**b,
}
_MAX_LENGTH = 2000  # longer strings are not expressions anyone writes by hand
_MAX_DEPTH = 60  # nesting bound: keeps sympy and Python's recursion far from their limits
_MAX_LOG10 = 308.25  # log10 of the largest double: beyond it a number is no double (and exact integers grow)
_MIN_LOG10 = -400.0  # below the smallest double: 0 to numpy, and kept from growing too
_BIG_INT = 2**53  # larger integers become floats, so that numpy evaluates them (int64 would overflow)
_SIMPLIFY_NODES = 60  # derivatives larger than this are left unsimplified (sympy.simplify can take minutes)


class ExprError(ValueError):
    """An expression that is not in the language; the message names the offending token."""


def allowed_names(variables=VARIABLES) -> str:
    return ", ".join([*variables, *CONSTANTS, *FUNCTIONS])


@dataclass(frozen=True)
class Expr:
    """A parsed expression: its text, its sympy form and a vectorised numpy callable ``fn(x, y, z, t)``."""

    text: str
    sym: sympy.Expr

    @property
    def variables(self) -> set[str]:
        return {s.name for s in self.sym.free_symbols}

    @property
    def is_constant(self) -> bool:
        return not self.sym.free_symbols

    def fn(self, x, y=0.0, z=0.0, t=0.0):
        """Evaluate on arrays, broadcast to the common shape of the arguments."""
        x, y, z, t = np.broadcast_arrays(*(np.asarray(v, dtype=float) for v in (x, y, z, t)))
        with np.errstate(all="ignore"):
            value = _lambdify(self.sym)(x, y, z, t)
        return np.broadcast_to(np.asarray(value, dtype=float), x.shape).copy()

    def diff(self, name: str) -> Expr:
        d = sympy.diff(self.sym, _SYMBOLS[name])
        if _nodes(d, _SIMPLIFY_NODES) <= _SIMPLIFY_NODES:  # bounded: simplify is exponential on deep nestings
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


_LAMBDIFY_CACHE: dict = {}


def _lambdify(sym):
    fn = _LAMBDIFY_CACHE.get(sym)
    if fn is None:
        fn = sympy.lambdify([_SYMBOLS[v] for v in VARIABLES], sym, modules="numpy")
        _LAMBDIFY_CACHE[sym] = fn
    return fn


def parse(text, variables=VARIABLES) -> Expr:
    """Parse ``text`` (a string or a number) into an :class:`Expr` using only ``variables``.

    Raises :class:`ExprError` naming the offending token and the allowed names.
    """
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
    try:
        sym = _translate(tree.body, tuple(variables), 0)
    except (RecursionError, MemoryError):
        raise ExprError(f"expression nested too deeply: {_quote(source)}") from None
    if sym.has(sympy.zoo, sympy.nan, sympy.oo, -sympy.oo):
        raise ExprError(f"expression {_quote(source)} is not finite")
    for node in sympy.preorder_traversal(sym):  # (-1)**0.5, log(-2): a complex constant is not a temperature
        if node.is_number and node.is_extended_real is False:
            raise ExprError(f"expression {_quote(source)} is not real: it holds {_quote(str(node))}")
    big = {a: sympy.Float(a) for a in sym.atoms(sympy.Integer) if abs(a) > _BIG_INT}
    if big:
        sym = sym.xreplace(big)
    e = Expr(source, sym)
    try:  # the numpy form once, at a sample point: whatever cannot be evaluated is refused here, not mid-run
        e.fn(np.array([0.5]), 0.25, 0.75, 0.125)
    except Exception as exc:  # noqa: BLE001 (any failure of sympy's printer or numpy is bad input)
        raise ExprError(f"expression {_quote(source)} cannot be evaluated: {type(exc).__name__}") from None
    return e


def _reject(token, variables) -> ExprError:
    if isinstance(token, str):
        token = _quote(token)
    else:
        token = repr(token) if len(repr(token)) <= 60 else repr(token)[:60] + "..."
    return ExprError(f"offending token {token}; allowed names: {allowed_names(variables)}; operators + - * / **")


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
    if base == 0 or abs(base) == 1:
        return
    _check_log10(float(exponent) * _log10(base))


def _in_range(value):
    """``value``, unless it is a number beyond any double (exact rationals are refused before they grow)."""
    if isinstance(value, sympy.Number) and value != 0 and value.is_finite:
        _check_log10(_log10(value))
    return value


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
        left = _translate(node.left, variables, depth)
        right = _translate(node.right, variables, depth)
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
        operand = _translate(node.operand, variables, depth)
        return -operand if isinstance(node.op, ast.USub) else operand
    if isinstance(node, ast.Call):
        name = node.func.id if isinstance(node.func, ast.Name) else ast.unparse(node.func)
        if name not in FUNCTIONS:
            raise _reject(name, variables)
        if node.keywords or len(node.args) != 1:
            raise ExprError(f"function {name!r} takes exactly one argument")
        return FUNCTIONS[name](_translate(node.args[0], variables, depth))
    raise _reject(ast.unparse(node), variables)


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
    }.get(type(op), type(op).__name__)
