"""The documents agree with the code: the case schema, the environment table, links, the README's commands.

Fast (no solver runs): Markdown is parsed with regular expressions, the code is read through its tables.
"""

import dataclasses
import re
import tomllib
from pathlib import Path

import pytest

from cpsph.config import ENVIRONMENT
from cpsph.problem import case as case_module
from cpsph.problem.domain import SHAPES

ROOT = Path(__file__).resolve().parent.parent
README = ROOT / "README.md"
DOCS = ROOT / "docs"
PAGES = [README, *sorted(DOCS.glob("*.md"))]

# docs/cases.md: "### Top level" and "### `[table]`" headings under "## Keys", one Markdown table each,
# the key in backticks in the first column; `[boundary.<face>]` documents KNOWN["boundary"]
TABLE_HEADING = re.compile(r"^### (?:Top level|`\[(?P<table>[a-z_]+)(?:\.<(?:face|name)>)?\]`)\s*$")
KEY_ROW = re.compile(r"^\|\s*`(?P<key>[A-Za-z_][A-Za-z0-9_]*)`\s*\|(?P<rest>.*)\|\s*$")
LINK = re.compile(r"!?\[[^\]]*\]\(([^)\s]+)(?:\s+\"[^\"]*\")?\)")


def text(path: Path) -> str:
    return path.read_text(encoding="utf-8")


def without_code(markdown: str) -> str:
    """The text outside fenced code blocks and inline code spans (where links are not links)."""
    markdown = re.sub(r"^```.*?^```", "", markdown, flags=re.S | re.M)
    return re.sub(r"`[^`\n]*`", "", markdown)


def sections(markdown: str, level: int = 2) -> dict:
    """Heading text -> the lines under it, for the headings of ``level`` (outside code blocks)."""
    out, current, fenced = {}, None, False
    for line in markdown.splitlines():
        if line.startswith("```"):
            fenced = not fenced
        if not fenced and re.match(rf"^#{{{level}}} ", line):
            current = line[level + 1 :].strip()
            out[current] = []
        elif current is not None:
            out[current].append(line)
    return out


def documented_keys() -> dict:
    """{table: {key: [type, default, meaning]}} from the key tables of docs/cases.md."""
    keys_section = sections(text(DOCS / "cases.md"))["Keys"]
    tables, current = {}, None
    for line in keys_section:
        m = TABLE_HEADING.match(line)
        if m:
            current = m.group("table") or ""
            assert current not in tables, f"docs/cases.md documents [{current}] twice"
            tables[current] = {}
        elif line.startswith("### "):
            current = None
        elif current is not None:
            row = KEY_ROW.match(line)
            if row:
                key = row.group("key")
                assert key not in tables[current], f"docs/cases.md: [{current}] lists {key} twice"
                tables[current][key] = [cell.strip() for cell in row.group("rest").split("|")]
    return tables


# ------------------------------------------------------------------------------------------ (a) schema


def test_every_known_key_is_documented_and_nothing_else():
    docs = documented_keys()
    known = {table: set(keys) for table, keys in case_module.KNOWN.items()}
    assert set(docs) == set(known), "docs/cases.md: one key table per table of KNOWN"
    for table, keys in known.items():
        where = f"[{table}]" if table else "the top level"
        assert set(docs[table]) - keys == set(), f"docs/cases.md documents keys of {where} that KNOWN lacks"
        assert keys - set(docs[table]) == set(), f"docs/cases.md misses keys of {where}"


def test_every_key_row_has_type_default_and_meaning():
    for table, keys in documented_keys().items():
        for key, cells in keys.items():
            assert len(cells) == 3 and all(cells), f"docs/cases.md [{table}] {key}: type | default | meaning"


def _toml_value(cell: str):
    """The default cell as a TOML value (`"cpsph"`, `0.5`, `[0.0, 1.0]`), or None when it is prose."""
    m = re.fullmatch(r"`([^`]+)`", cell)
    if not m:
        return None
    try:
        return tomllib.loads(f"v = {m.group(1)}")["v"]
    except tomllib.TOMLDecodeError:
        return None


@pytest.mark.parametrize(
    "table, record",
    [("particles", (case_module.Case,)), ("run", (case_module.Case,)), ("domain", tuple(SHAPES.values()))],
)
def test_documented_defaults_are_the_dataclass_defaults(table, record):
    fields = [f for r in record for f in dataclasses.fields(r)]  # the domain: every shape's fields
    defaults = {f.name: f.default for f in fields if f.default is not dataclasses.MISSING}
    checked = 0
    for key, (_type, default, _meaning) in documented_keys()[table].items():
        value = _toml_value(default)
        if value is None or key not in defaults:
            continue
        expected = defaults[key]
        value = tuple(value) if isinstance(value, list) else value
        assert value == expected, f"docs/cases.md [{table}] {key}: default {default}, the code's {expected!r}"
        checked += 1
    assert checked >= 4


def test_toml_examples_load():
    """Every ```toml block of the README and docs/cases.md that is a whole case is accepted as written."""
    blocks = []
    for path in (README, DOCS / "cases.md"):
        blocks += [(path.name, b) for b in re.findall(r"^```toml\n(.*?)^```", text(path), flags=re.S | re.M)]
    whole = [(name, b) for name, b in blocks if "[run]" in b]
    assert len(whole) >= 2
    for name, block in whole:
        case = case_module.from_dict(tomllib.loads(block), source=name)
        assert case.outputs[-1] == case.t_end


# ---------------------------------------------------------------------------------- (b) environment


def test_environment_table_lists_exactly_the_variables_of_config():
    lines = sections(text(DOCS / "architecture.md"))["Environment variables"]
    names = [m.group(1) for line in lines if (m := re.match(r"^\|\s*`([A-Z][A-Z0-9_]*)`\s*\|", line))]
    assert len(names) == len(set(names)), "docs/architecture.md lists a variable twice"
    assert set(names) == set(ENVIRONMENT)


def test_environment_defaults_match_config():
    lines = sections(text(DOCS / "architecture.md"))["Environment variables"]
    for line in lines:
        m = re.match(r"^\|\s*`([A-Z][A-Z0-9_]*)`\s*\|\s*([^|]*?)\s*\|", line)
        if m:
            default = ENVIRONMENT[m.group(1)][0]
            assert m.group(2) == (f"`{default}`" if default else "unset"), m.group(1)


# ---------------------------------------------------------------------------------------- (c) links


def slug(heading: str) -> str:
    """GitHub's anchor of a heading: lower case, punctuation dropped, spaces as hyphens."""
    heading = heading.strip().lower().replace("`", "")
    heading = re.sub(r"[^\w\- ]", "", heading)
    return heading.replace(" ", "-")


def anchors(path: Path) -> set:
    out, fenced = set(), False
    for line in text(path).splitlines():
        if line.startswith("```"):
            fenced = not fenced
        m = None if fenced else re.match(r"^#{1,6} (.+)$", line)
        if m:
            out.add(slug(m.group(1)))
    return out


@pytest.mark.parametrize("page", PAGES, ids=lambda p: str(p.relative_to(ROOT)))
def test_relative_links_resolve(page):
    for target in LINK.findall(without_code(text(page))):
        if re.match(r"^[a-z]+:", target):  # https:, mailto:
            continue
        path, _, anchor = target.partition("#")
        resolved = (page.parent / path).resolve() if path else page
        assert resolved.is_relative_to(ROOT), f"{page.name}: {target} leaves the repository"
        assert resolved.is_file(), f"{page.name}: {target} is not a file of the repository"
        if anchor:
            assert resolved.suffix == ".md" and anchor in anchors(resolved), f"{page.name}: no heading for {target}"


def test_docs_pages_the_code_cites_exist():
    cited = set()
    for folder in ("cpsph", "tests", "notebooks"):
        for source in (ROOT / folder).rglob("*.py"):
            cited |= set(re.findall(r"docs/([a-z0-9_-]+\.md)", text(source)))
    missing = sorted(name for name in cited if not (DOCS / name).is_file())
    assert not missing


def test_method_sections_the_code_cites_exist():
    cited = set()
    for folder in ("cpsph", "tests", "notebooks"):
        for source in (ROOT / folder).rglob("*.py"):
            cited |= {int(n) for n in re.findall(r"docs/method\.md,? sections? (\d+)", text(source))}
    numbers = {int(m.group(1)) for h in sections(text(DOCS / "method.md")) if (m := re.match(r"(\d+)\. ", h))}
    assert cited <= numbers, f"docs/method.md lacks sections {sorted(cited - numbers)}"
    assert numbers == set(range(1, max(numbers) + 1)), "docs/method.md: sections numbered 1, 2, 3, ..."


# ------------------------------------------------------------------------------------------ (d) README


def test_readme_shows_the_two_commands():
    fenced = re.findall(r"^```[a-z]*\n(.*?)^```", text(README), flags=re.S | re.M)
    lines = [line.strip() for block in fenced for line in block.splitlines()]
    for command in ("make test", "make gallery"):
        assert any(re.match(rf"^{command}(\s|$)", line) for line in lines), command


def test_performance_page_keeps_the_place_of_its_table():
    current = sections(text(DOCS / "performance.md"))["Current numbers"]
    assert "<!-- table: filled from one cpsph bench run -->" in "\n".join(current)
