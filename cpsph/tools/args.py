"""Argument types shared by the commands: each refuses bad text with what it accepts (one line, exit 2)."""

from __future__ import annotations

import argparse

from ..errors import BadInput


class Parser(argparse.ArgumentParser):
    def error(self, message):  # one line, never the usage block
        raise BadInput(message)


def metavar_error(message: str) -> str:
    """argparse says 'argument --n: ...'; name the field the way case errors do."""
    return message.replace("argument ", "", 1)


def positive_int(text):
    try:
        value = int(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"must be an integer >= 1, got {text!r}") from None
    if value < 1:
        raise argparse.ArgumentTypeError(f"must be an integer >= 1, got {text!r}")
    return value


def time_step(text):
    if text == "auto":
        return text
    try:
        return float(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"must be a number > 0 or 'auto', got {text!r}") from None


def number(text):
    try:
        return float(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"must be a number, got {text!r}") from None


def ranged(low, high, *, integer: bool = False):
    """An argument type: a finite number (an integer with ``integer``) from ``low`` to ``high``; refuses
    NaN, the infinities and anything outside, saying what it accepts."""
    what = f"{'an integer' if integer else 'a number'} from {low:g} to {high:g}"

    def parse(text):
        try:
            value = int(text) if integer else float(text)
        except ValueError:
            raise argparse.ArgumentTypeError(f"must be {what}, got {text!r}") from None
        if not low <= value <= high:  # also NaN
            raise argparse.ArgumentTypeError(f"must be {what}, got {text!r}")
        return value

    return parse


MAX_TIMES = 10_000  # as many output times as a case file may give


def times(text):
    if text.count(",") > MAX_TIMES:
        raise argparse.ArgumentTypeError(f"at most {MAX_TIMES} comma-separated times, got {text.count(',') + 1}")
    try:
        return tuple(float(v) for v in text.split(",") if v.strip())
    except ValueError:
        raise argparse.ArgumentTypeError(f"must be comma-separated numbers, got {text!r}") from None


def integers(text, name):
    """Comma-separated integers >= 1 (BadInput naming ``name`` otherwise)."""
    try:
        values = [int(v) for v in text.split(",") if v.strip()]
    except ValueError:
        raise BadInput(f"{name}: must be comma-separated integers, got {text!r}") from None
    if not values or min(values) < 1:
        raise BadInput(f"{name}: must be integers >= 1, got {text!r}")
    return values
