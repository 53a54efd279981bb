"""The built-in cases: their names and their TOML text (``cases/*.toml``, package data)."""

from __future__ import annotations

from importlib import resources

from ..errors import CaseError


def builtin_names() -> list[str]:
    """The names of the built-in cases, sorted."""
    return sorted(
        p.name[:-5] for p in resources.files(__package__).joinpath("cases").iterdir() if p.name.endswith(".toml")
    )


def builtin_text(name: str) -> str:
    """The TOML text of the built-in case ``name`` (CaseError naming the built-in cases otherwise)."""
    if name not in builtin_names():
        raise CaseError("case", f"unknown built-in case {name!r}; built-in cases: {', '.join(builtin_names())}")
    return resources.files(__package__).joinpath("cases", f"{name}.toml").read_text()
