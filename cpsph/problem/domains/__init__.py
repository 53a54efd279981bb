"""The domain shapes, one module each behind the :class:`cpsph.problem.domain.Domain` protocol, each
registered by its case-file name: :mod:`.box`, :mod:`.cylinder` and :mod:`.surface` (a surface file and
a constructive shape). :func:`parse_domain` reads a ``[domain]`` table into the shape it names."""

from __future__ import annotations

from ...errors import CaseError
from ..domain import DOMAIN_KEYS, SHAPES, Domain
from ..fields import choice, show
from . import box, cylinder, surface  # noqa: F401 (each registers its shapes)


def parse_domain(dom, source: str) -> Domain:
    """The ``[domain]`` table as the :class:`Domain` its ``shape`` names (default ``"box"``): its keys are
    known and the shape's own, then the shape reads them (a surface is read and checked, a constructive shape
    built)."""
    if not isinstance(dom, dict):
        raise CaseError("domain", "must be a table")
    for k in dom:
        if k not in DOMAIN_KEYS:
            raise CaseError(f"domain.{show(k)}", f"unknown key; known keys of [domain]: {', '.join(DOMAIN_KEYS)}")
    cls = SHAPES[choice(dom.get("shape", "box"), "domain.shape", tuple(SHAPES))]
    extra = sorted(set(dom) - {"shape", *cls.keys})
    if extra:
        owner = next(s for s, other in SHAPES.items() if extra[0] in other.keys)
        raise CaseError(f"domain.{extra[0]}", f'only for shape = "{owner}"; a {cls.shape} takes {", ".join(cls.keys)}')
    return cls.parse(dom, source)
