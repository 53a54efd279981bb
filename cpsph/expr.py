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
        return Expr(f"d({self.text})/d{name}", sympy.simplify(d))

    def __str__(self) -> str:
        return self.text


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
    source = str(text).strip()
    if not source:
        raise ExprError("empty expression")
    if len(source) > _MAX_LENGTH:
        raise ExprError(f"expression longer than {_MAX_LENGTH} characters")
    try:
        tree = ast.parse(source, mode="eval")
    except (SyntaxError, ValueError, MemoryError, RecursionError) as exc:
        raise ExprError(f"malformed expression {source!r}: {getattr(exc, 'msg', exc)}") from None
    try:
        sym = _translate(tree.body, tuple(variables), 0)
    except RecursionError:
        raise ExprError(f"expression nested too deeply: {source!r}") from None
    if sym.has(sympy.zoo, sympy.nan, sympy.oo, -sympy.oo):
        raise ExprError(f"expression {source!r} is not finite")
    return Expr(source, sym)


def _reject(token, variables) -> ExprError:
    return ExprError(f"offending token {token!r}; allowed names: {allowed_names(variables)}; operators + - * / **")


def _translate(node, variables, depth):
    if depth > _MAX_DEPTH:
        raise ExprError(f"expression nested deeper than {_MAX_DEPTH} levels")
    depth += 1
    if isinstance(node, ast.Constant):
        if isinstance(node.value, bool) or not isinstance(node.value, (int, float)):
            raise _reject(node.value, variables)
        if not np.isfinite(node.value):
            raise ExprError(f"number {node.value!r} is not finite")
        return sympy.Float(node.value) if isinstance(node.value, float) else sympy.Integer(node.value)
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
            if isinstance(node.op, ast.Pow) and right.is_number and bool(abs(right) > 1000):
                raise ExprError("exponent too large (at most 1000 in magnitude)")
            return op(left, right)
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
