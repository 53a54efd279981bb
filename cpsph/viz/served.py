"""The cases an explorer serves, and the one way from a name its page sends to a file (:func:`resolve_case`).

Held by the server (:mod:`.app`) and read by its page (:mod:`.app_page`): the page can only choose among
the names of this table, never give a path.
"""

from __future__ import annotations

from pathlib import Path


def allowed_cases(specs=()) -> dict[str, str]:
    """The cases an explorer serves: ``{name shown: what load_case reads}``.

    ``specs``: built-in names, ``.toml`` files and folders (each folder's ``*.toml``), as given on the command
    line; the built-ins are always there, after them. This table, held by the server, is the only way from a
    name the page sends to a file: see :func:`resolve_case`. A spec that is none of those is a
    :class:`cpsph.errors.CaseError`.
    """
    from ..errors import CaseError
    from ..problem.case import builtin_names

    names = builtin_names()
    out: dict[str, str] = {}
    for spec in specs or ():
        spec = str(spec)
        path = Path(spec).expanduser()
        if spec in names:
            out[spec] = spec
        elif path.is_dir():
            files = sorted(path.glob("*.toml"))
            if not files:
                raise CaseError("case", f"{spec}: a folder with no .toml case files")
            for f in files:
                out[str(f)] = str(f.resolve())
        elif path.is_file():
            out[spec] = str(path.resolve())
        else:
            raise CaseError("case", f"{spec}: not a built-in case (see `cpsph cases`), a .toml file or a folder")
    for name in names:
        out.setdefault(name, name)
    return out


def resolve_case(choice, allowed: dict[str, str]) -> str:
    """What :func:`cpsph.load_case` reads for the page's ``choice``, if it is one of ``allowed``'s names.

    Anything else (another path, a name not served, a value that is not a string) is a
    :class:`cpsph.errors.CaseError` raised before any file is looked at; its words are the same whether or not
    the path exists.
    """
    from ..errors import CaseError

    if isinstance(choice, str) and choice in allowed:
        return allowed[choice]
    shown = repr(choice) if isinstance(choice, str) and len(choice) <= 80 else "that name"
    raise CaseError("case", f"{shown} is not one of the cases this explorer was started with")
