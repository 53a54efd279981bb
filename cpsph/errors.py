"""The errors a user sees as one line: bad input (exit code 2), never a traceback."""

from __future__ import annotations


class CaseError(ValueError):
    """Bad input: the message names the field and says what would be accepted."""

    def __init__(self, field_name: str, message: str):
        super().__init__(f"{field_name}: {message}")
        self.field = field_name
        self.reason = message


class BadInput(Exception):
    """A command-line argument that cannot be parsed (the CLI prints it as one line, exit code 2)."""
