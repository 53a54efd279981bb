"""The command line as a user meets it: subprocesses, exit codes, one-line errors, the JSON summary."""

import json
import subprocess
import sys
import textwrap

import pytest
from test_case import SCHEMA_EXAMPLE

CPSPH = [sys.executable, "-m", "cpsph"]
KEYS = {
    "case",
    "method",
    "upwind",
    "n",
    "particles",
    "spacing",
    "neighbours_mean",
    "dt",
    "steps",
    "setup_s",
    "wall_s",
    "status",
    "unstable_at",
    "outputs",
}


def cpsph(*args, timeout=300):
    return subprocess.run([*CPSPH, *map(str, args)], capture_output=True, text=True, timeout=timeout)


def assert_bad_input(proc, field):
    assert proc.returncode == 2, proc.stderr
    lines = proc.stderr.strip().splitlines()
    assert len(lines) == 1, proc.stderr
    assert lines[0].startswith("cpsph: error:") and field in lines[0], lines[0]
    assert "Traceback" not in proc.stderr


def test_cases_lists_the_builtins():
    out = cpsph("cases").stdout
    for name in ("dirichlet-constant", "dirichlet-variable", "neumann-cube", "cylinder-mixed", "fgm"):
        assert name in out


def test_run_json_summary():
    proc = cpsph("run", "dirichlet-constant", "--n", 9, "--t-end", 0.02, "--dt", "auto", "--json")
    assert proc.returncode == 0, proc.stderr
    summary = json.loads(proc.stdout.strip().splitlines()[-1])
    assert KEYS <= set(summary)
    assert summary["status"] == "ok" and summary["particles"] == 729 and summary["unstable_at"] is None
    (out,) = summary["outputs"]
    assert set(out) == {"t", "e2", "max_abs_error", "centre_error"} and out["t"] == 0.02
    assert 0 < out["e2"] < 1e-2


def test_show_round_trips(tmp_path):
    text = cpsph("show", "fgm").stdout
    path = tmp_path / "fgm.toml"
    path.write_text(text)
    proc = cpsph("run", path, "--n", 7, "--t-end", 0.05, "--json", "--quiet")
    assert proc.returncode == 0 and json.loads(proc.stdout.splitlines()[-1])["case"] == "fgm"


def write(tmp_path, text):
    path = tmp_path / "case.toml"
    path.write_text(textwrap.dedent(text))
    return path


BAD_FILES = [
    ("malformed", "[domain\nshape = 'box'", "malformed TOML"),
    ("unknown key", SCHEMA_EXAMPLE.replace("[particles]\nn = 21", "[particles]\nn = 21\nsize = 3"), "particles.size"),
    ("unsafe expression", SCHEMA_EXAMPLE.replace('f = "0"', "f = \"__import__('os').getcwd()\""), "source.f"),
    ("malformed expression", SCHEMA_EXAMPLE.replace('f = "0"', 'f = "1 + * x"'), "source.f"),
    ("k not positive", SCHEMA_EXAMPLE.replace('k = "1 + 0.5*x + 0.25*y*z"', 'k = "x - 0.5"'), "material.k"),
    ("c not positive", SCHEMA_EXAMPLE.replace('c = "2 + sin(z)"', 'c = "-1"'), "material.c"),
    ("edge", SCHEMA_EXAMPLE.replace("upper = [1.0, 0.5, 0.75]", "upper = [1.0, 0.53, 0.75]"), "edge y"),
    ("t_end", SCHEMA_EXAMPLE.replace("t_end = 0.1", "t_end = 0.0"), "run.t_end"),
    ("n", SCHEMA_EXAMPLE.replace("n = 21", "n = 4"), "particles.n"),
    ("face", SCHEMA_EXAMPLE.replace("[boundary.xmin]", "[boundary.west]"), "boundary.west"),
    ("method", SCHEMA_EXAMPLE.replace('method = "cpsph"', 'method = "fem"'), "run.method"),
    ("bc type", SCHEMA_EXAMPLE.replace('type = "neumann"', 'type = "robin"'), "boundary.xmin.type"),
    ("upper", SCHEMA_EXAMPLE.replace("upper = [1.0, 0.5, 0.75]", 'upper = [1.0, "a", 0.75]'), "domain.upper"),
]


@pytest.mark.parametrize("label, text, field", BAD_FILES, ids=[b[0] for b in BAD_FILES])
def test_bad_case_files(tmp_path, label, text, field):
    assert_bad_input(cpsph("run", write(tmp_path, text)), field)


@pytest.mark.parametrize(
    "args, field",
    [
        (["run", "no-such-case"], "unknown case"),
        (["run", "dirichlet-constant", "--method", "fem"], "--method"),
        (["run", "dirichlet-constant", "--n", "3"], "particles.n"),
        (["run", "dirichlet-constant", "--n", "abc"], "--n"),
        (["run", "dirichlet-constant", "--t-end=-1"], "run.t_end"),
        (["run", "dirichlet-constant", "--t-end", "0"], "run.t_end"),
        (["run", "dirichlet-constant", "--dt", "soon"], "--dt"),
        (["run", "dirichlet-constant", "--dt=-1e-3"], "run.dt"),
        (["run", "dirichlet-constant", "--outputs", "0.1,x"], "--outputs"),
        (["run", "dirichlet-constant", "--t-end", "0.1", "--outputs", "0.2"], "run.outputs"),
        (["run", "dirichlet-constant", "--upwind", "sideways"], "--upwind"),
        (["run", "/nonexistent/case.toml"], "case"),
        (["fly"], "command"),
        ([], "command"),
    ],
)
def test_bad_arguments(args, field):
    assert_bad_input(cpsph(*args), field)


def test_unstable_exits_3_and_keeps_outputs():
    # central convection on the FGM case blows up before t = 1 (paper section 5; docs/method.md section 5)
    proc = cpsph(
        "run", "fgm", "--n", 11, "--method", "fo-ssph", "--json", "--quiet", "--outputs", "0.1,1.0", "--t-end", 1.0
    )
    assert proc.returncode == 3, proc.stderr
    summary = json.loads(proc.stdout.splitlines()[-1])
    assert summary["status"] == "unstable" and 0.1 < summary["unstable_at"] < 1.0
    assert [o["t"] for o in summary["outputs"]] == [0.1]  # what was computed before the blow-up is kept
