"""Fuzzed input (hypothesis, fixed seed, bounded examples): the TOML loader and the expression language
either accept or give the one-line CaseError / ExprError; never another exception, never a hang, never code run."""

import subprocess
import sys
import tomllib
import warnings

import pytest

hypothesis = pytest.importorskip("hypothesis")
from hypothesis import HealthCheck, example, given, settings  # noqa: E402
from hypothesis import strategies as st  # noqa: E402
from test_case import SCHEMA_EXAMPLE  # noqa: E402

from cpsph.errors import CaseError  # noqa: E402
from cpsph.problem.case import KNOWN, from_dict, load_case  # noqa: E402
from cpsph.problem.expr import ExprError, parse  # noqa: E402

FUZZ = settings(
    derandomize=True,  # a fixed seed: the same examples on every run
    max_examples=120,
    deadline=3000,  # ms per example: a hang fails the test
    database=None,
    suppress_health_check=[HealthCheck.too_slow, HealthCheck.function_scoped_fixture],
)

CANARY = "cpsph_fuzz_canary"
HOSTILE = [
    f"__import__('os').system('touch {CANARY}')",
    f"open('{CANARY}', 'w')",
    "().__class__.__bases__[0].__subclasses__()",
    "exec('1')",
    "eval('1')",
    "lambda: 1",
    "x.__class__",
    "[x for x in (1,)]",
    "x if y else z",
    "x; y",
    "9**9**9",
    "sin(" * 200 + "x" + ")" * 200,
    "-" * 5000 + "x",
    "sin(x, y)",
    "x @ y",
    "x == y",
    "f'{x}'",
    "\x00",
]
TOKENS = [
    *"xyzt",
    "pi",
    "e",
    "1",
    "0",
    "2.5",
    "1e300",
    "nan",
    "inf",
    "+",
    "-",
    "*",
    "/",
    "**",
    "(",
    ")",
    ",",
    ".",
    "sin",
    "exp",
    "log",
    "sqrt",
    "abs",
    "tanh",
    "__import__",
    "os",
    "'",
    '"',
    "[",
    "]",
    "lambda",
    ":",
    "=",
    " ",
]


def _accepts_or_one_line(fn):
    try:
        with warnings.catch_warnings():
            warnings.simplefilter("ignore", SyntaxWarning)  # ast.parse on "1x" and the like
            fn()
    except (CaseError, ExprError) as exc:
        message = str(exc)
        assert "\n" not in message and message, message
        return False
    return True


@FUZZ
@given(st.lists(st.sampled_from(TOKENS), max_size=25).map("".join) | st.text(max_size=60) | st.sampled_from(HOSTILE))
def test_expressions_parse_or_give_one_line(text):
    def go():
        e = parse(text)
        e.fn(0.5, 0.25, 0.75, 0.1)  # an accepted expression evaluates (possibly to inf/nan), never raises

    _accepts_or_one_line(go)


def test_hostile_expressions_run_no_code(tmp_path, monkeypatch):
    monkeypatch.chdir(tmp_path)
    for text in HOSTILE:
        assert not _accepts_or_one_line(lambda t=text: parse(t)), text
    assert not (tmp_path / CANARY).exists()


BASE = tomllib.loads(SCHEMA_EXAMPLE)
scalars = st.one_of(
    st.integers(-(10**6), 10**6),
    st.floats(allow_nan=True, allow_infinity=True),
    st.booleans(),
    st.text(max_size=12),
    st.sampled_from([*HOSTILE[:4], "box", "cylinder", "dirichlet", "neumann", "auto", "pc", "rkc", "cn", "1 + x"]),
)
values = st.recursive(
    scalars,
    lambda inner: st.lists(inner, max_size=4) | st.dictionaries(st.text(max_size=6), inner, max_size=3),
    max_leaves=8,
)
tables = st.sampled_from([t for t in KNOWN if t])
keys = st.sampled_from(sorted({k for ks in KNOWN.values() for k in ks} | {"default", "xmin", "side", "bogus"}))


@st.composite
def mutated(draw):
    """The README's schema example with a few keys replaced, added or deleted."""
    import copy

    doc = copy.deepcopy(BASE)
    for _ in range(draw(st.integers(1, 4))):
        table = draw(tables)
        target = doc.setdefault(table, {}) if isinstance(doc.get(table, {}), dict) else doc
        action = draw(st.sampled_from(["set", "delete", "replace-table"]))
        if action == "set":
            target[draw(keys)] = draw(values)
        elif action == "delete" and target:
            target.pop(draw(st.sampled_from(sorted(target))))
        else:
            doc[table] = draw(values)
    return doc


@FUZZ
@given(mutated())
def test_case_documents_load_or_give_one_line(doc):
    def go():
        case = from_dict(doc)
        from cpsph.problem.case import validate

        validate(case)

    _accepts_or_one_line(go)


@FUZZ
@given(st.integers(0, len(SCHEMA_EXAMPLE)), st.text(max_size=8), st.integers(0, 6))
def test_case_files_with_broken_text_load_or_give_one_line(tmp_path_factory, at, insert, cut):
    text = SCHEMA_EXAMPLE[:at] + insert + SCHEMA_EXAMPLE[at + cut :]
    path = tmp_path_factory.mktemp("fuzz") / "case.toml"
    path.write_bytes(text.encode("utf-8", "surrogatepass"))
    _accepts_or_one_line(lambda: load_case(path))


def test_hostile_case_files_through_the_command_line(tmp_path, monkeypatch, capsys):
    """The command line: exit 2, one line on stderr, no traceback, nothing executed."""
    from cpsph.tools.cli import main

    monkeypatch.chdir(tmp_path)
    doc = SCHEMA_EXAMPLE.replace('k = "1 + 0.5*x + 0.25*y*z"', f"k = \"__import__('os').system('touch {CANARY}')\"")
    bad = [doc, SCHEMA_EXAMPLE.replace("n = 21", "n = 1e999"), SCHEMA_EXAMPLE + "\n[[[", "\x00\udcff garbage"]
    for k, text in enumerate(bad):
        path = tmp_path / f"bad{k}.toml"
        path.write_bytes(text.encode("utf-8", "surrogateescape"))
        capsys.readouterr()
        assert main(["run", str(path), "--n", "5"]) == 2
        out, err = capsys.readouterr()
        lines = err.strip().splitlines()
        assert len(lines) == 1 and lines[0].startswith("cpsph: error:") and "Traceback" not in err, lines
        assert out == ""
    proc = subprocess.run(  # and once as a user meets it
        [sys.executable, "-m", "cpsph", "run", str(tmp_path / "bad0.toml")],
        capture_output=True,
        text=True,
        timeout=60,
    )
    assert (
        proc.returncode == 2 and proc.stderr.startswith("cpsph: error: material.k:") and "Traceback" not in proc.stderr
    )
    assert not (tmp_path / CANARY).exists()


# --- names: a case's name becomes file names, so it is a safe file stem or refused -------------------

NAMES = st.one_of(
    st.from_regex(r"[A-Za-z0-9_-][A-Za-z0-9._-]{0,10}", fullmatch=True),  # the accepted words
    st.text(max_size=12),
    st.text(st.sampled_from("ab.-_/\\ \x00\n~:*?<>|é"), max_size=12),
    st.sampled_from(
        ["../../../cpsph_escape", "..", ".", "/tmp/cpsph_escape", "a/../../../../cpsph_escape", "C:\\x", "x" * 101]
    ),
)


def _one_line_case_error(fn):
    try:
        return fn()
    except CaseError as exc:
        assert str(exc) and "\n" not in str(exc), str(exc)
        return None


@FUZZ
@given(NAMES)
def test_names_are_safe_file_stems_or_refused(name):
    import copy
    from pathlib import Path

    from cpsph.runner.files import safe_stem

    doc = copy.deepcopy(BASE)
    doc["name"] = name
    case = _one_line_case_error(lambda: from_dict(doc))
    if case is not None:
        assert case.name == name == safe_stem(name) == Path(name).name and not name.startswith(".")


_TINY = """
[particles]
n = 5
[boundary.default]
T = "x"
[run]
t_end = 1e-4
"""


@settings(FUZZ, max_examples=12, deadline=None)
@given(NAMES)
@example("fuzz-ok.1")
@example("../../../cpsph_escape")
def test_run_writes_nothing_outside_its_out_dir(tmp_path, capsys, name):
    """``cpsph run CASE --out DIR`` (in-process) with any name: files appear under DIR only (or nowhere)."""
    import json

    from cpsph.tools.cli import main

    def files():
        return {p for p in tmp_path.parent.rglob("*") if p.is_file()}

    work = tmp_path / f"ex{len(list(tmp_path.iterdir()))}"
    out = work / "a" / "b" / "out"  # "../../../x" from out lands beside tmp_path: inside what is compared
    out.parent.mkdir(parents=True)
    case = work / "case.toml"
    case.write_text(f"name = {json.dumps(name)}\n" + _TINY)  # JSON escapes are TOML escapes
    before = files()
    code = main(["run", str(case), "--out", str(out), "--quiet"])
    _, err = capsys.readouterr()
    new = files() - before
    assert all(out in p.parents for p in new), sorted(new)
    if code == 0:
        assert (out / f"{name}.xdmf").is_file() and (out / "summary.json").is_file()
    else:
        assert code == 2 and len(err.strip().splitlines()) == 1 and err.startswith("cpsph: error:"), err
        assert not new, sorted(new)


# --- deep nesting and outsized input through the command line: exit 2, one line, no traceback -------

DEEP = {
    "array": "x = " + "[" * 10000 + "]" * 10000 + "\n",
    "inline-table": "x = " + "{a = " * 10000 + "1" + "}" * 10000 + "\n",
    "dotted-table": "[" + ".".join(["a"] * 10000) + "]\n",
    "boundary-table": _TINY + "[boundary.default" + ".a" * 5000 + "]\n",
    "expr-parens": _TINY.replace('T = "x"', 'T = "' + "(" * 10000 + "x" + ")" * 10000 + '"'),
    "expr-parens-900": _TINY.replace('T = "x"', 'T = "' + "(" * 900 + "x" + ")" * 900 + '"'),
    "expr-minus": _TINY.replace('T = "x"', 'T = "' + "-" * 100000 + 'x"'),
    "expr-bigint": _TINY.replace('T = "x"', 'T = "((10**1000)**1000)**1000"'),
    "expr-10MB": _TINY.replace('T = "x"', 'T = "' + "x+" * 5_000_000 + 'x"'),
    "name-escapes": 'name = "../../escaped"\n' + _TINY,
}


@pytest.mark.parametrize("label", list(DEEP))
def test_deep_and_huge_input_is_one_line(tmp_path, capsys, label):
    from cpsph.tools.cli import main

    path = tmp_path / "in" / "deep.toml"
    path.parent.mkdir()
    path.write_text(DEEP[label])
    out = tmp_path / "in" / "out"
    capsys.readouterr()
    assert main(["run", str(path), "--out", str(out)]) == 2
    stdout, err = capsys.readouterr()
    lines = err.strip().splitlines()
    assert len(lines) == 1 and lines[0].startswith("cpsph: error:") and "Traceback" not in err, lines
    assert len(lines[0]) < 400 and stdout == ""
    assert sorted(p.name for p in tmp_path.rglob("*")) == ["deep.toml", "in"]  # nothing written anywhere
    field = {"array": str(path), "expr-10MB": "case", "name-escapes": "name"}.get(label)
    if field is not None:
        assert lines[0].startswith(f"cpsph: error: {field}: "), lines


def test_deep_array_as_a_user_meets_it(tmp_path):
    path = tmp_path / "deep.toml"
    path.write_text(DEEP["array"])
    proc = subprocess.run([sys.executable, "-m", "cpsph", "run", str(path)], capture_output=True, text=True, timeout=60)
    assert proc.returncode == 2 and "Traceback" not in proc.stderr
    assert proc.stderr == f"cpsph: error: {path}: malformed TOML: tables and arrays nested deeper than 10 levels\n"
