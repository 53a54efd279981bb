"""How the values of a case file are checked and quoted: one line per refusal, naming the field.

Shared by :mod:`.case` and :mod:`.regions`; every refusal is a :class:`cpsph.errors.CaseError`.
"""

from __future__ import annotations

import math
import re
import reprlib
import sys

from ..errors import CaseError
from . import expr as _expr

BARE_KEY = re.compile(r"[A-Za-z0-9_-]{1,40}")
REPR = reprlib.Repr()
REPR.maxstring = REPR.maxother = REPR.maxlong = 60
REPR.maxlist = REPR.maxtuple = REPR.maxdict = 6
REPR.maxlevel = 3


def one_line(exc) -> str:
    """An exception's message on one line, at most 200 characters."""
    text = " ".join(str(exc).split())
    return text if len(text) <= 200 else text[:200] + "..."


def printable(text: str) -> str:
    """``text`` as a field of a one-line message: as it is, or quoted where it has control characters."""
    return text if text.isprintable() and len(text) <= 200 else REPR.repr(text)


def show(value) -> str:
    """A short repr for messages (strings quoted and cut, deep or long containers elided)."""
    try:
        return REPR.repr(value)
    except Exception:  # noqa: BLE001 (an int of 5000 digits has no repr)
        return f"<{type(value).__name__}>"


def key(key) -> str:
    """A TOML key as a field name: bare where it can be, else quoted (one line, short)."""
    key = str(key)
    return key if BARE_KEY.fullmatch(key) else REPR.repr(key)


def number(value, where, *, positive=False, integer=False):
    if isinstance(value, bool) or not isinstance(value, (int, float)) or (integer and not isinstance(value, int)):
        raise CaseError(where, f"must be {'an integer' if integer else 'a number'}, got {show(value)}")
    if isinstance(value, int) and value.bit_length() > 1000 or not math.isfinite(value):  # 1e400: no float
        raise CaseError(where, f"must be finite, got {show(value)}")
    if positive and value <= 0:
        raise CaseError(where, f"must be > 0, got {show(value)}")
    return value


def vector(value, where, length):
    if not isinstance(value, list) or len(value) != length:
        raise CaseError(where, f"must be a list of {length} numbers, got {show(value)}")
    return tuple(float(number(v, where)) for v in value)


def choice(value, where, allowed):
    if value not in allowed:
        raise CaseError(where, f"must be one of {', '.join(map(repr, allowed))}, got {show(value)}")
    return value


_LONG_INTEGER = re.compile(r"(?<![\w.])\d{19,}")  # an integer literal that may not fit in 64 bits


def expression(value, where, variables):
    if isinstance(value, str):  # integers beyond 64 bits: refused here, in one line, before the parser sees them
        for match in _LONG_INTEGER.finditer(value):
            digits = match.group()
            if len(digits) > 400 or int(digits) > int(sys.float_info.max):
                raise CaseError(
                    where,
                    f"the number {digits[:12]}... ({len(digits)} digits) is beyond floating-point range "
                    "(magnitudes up to 1.8e308)",
                )
            if int(digits) >= 2**63:
                raise CaseError(
                    where,
                    f"the integer {digits[:12]}... ({len(digits)} digits) does not fit in 64 bits: write it as "
                    f"a float ({float(digits):.6g})",
                )
    try:
        return _expr.parse(value, variables)
    except _expr.ExprError as exc:
        raise CaseError(where, str(exc)) from None
    except (TypeError, OverflowError):  # a literal the parser's checks do not take (0x... beyond 64 bits)
        raise CaseError(where, f"has a number that is not a finite float: {show(value)}") from None
