"""Fuzzed surface files and checkpoints (hypothesis, fixed seed, bounded examples): a mutated or random STL
(ASCII, binary), OBJ, PLY, VTK, VTP or gmsh file is read or refused with the one-line CaseError, and a
mutated checkpoint restarts or is refused; never another exception, never past the deadline. The readers
run in this process (no start-up per example); a few files go through ``cpsph`` as a subprocess, where an
abort would show as its exit status. A wider sweep is marked slow."""

import io
import json
import subprocess
import sys
import warnings
import zipfile

import numpy as np
import pytest

hypothesis = pytest.importorskip("hypothesis")
pytest.importorskip("manifold3d")
from hypothesis import HealthCheck, given, settings  # noqa: E402
from hypothesis import strategies as st  # noqa: E402

from cpsph.errors import CaseError  # noqa: E402

FUZZ = settings(
    derandomize=True,  # a fixed seed: the same examples on every run
    max_examples=25,
    deadline=5000,  # ms per example: a hang fails the test
    database=None,
    suppress_health_check=[HealthCheck.too_slow, HealthCheck.function_scoped_fixture, HealthCheck.data_too_large],
)
SWEEP = settings(FUZZ, max_examples=400)
EXIT_CODES = {0, 2, 3, 4, 5}
SUFFIXES = (".stl", "-binary.stl", ".obj", ".ply", ".vtk", ".vtp", ".vtu", ".msh")


def _seeds():
    """One small closed part written in every format (the bytes the mutations start from)."""
    import tempfile
    from pathlib import Path

    from cpsph.problem.shapes import build, parse_parts
    from cpsph.problem.surface_files import write_stl, write_surface

    part = build(
        parse_parts(
            {
                "block": {"shape": "box", "lower": [0, 0, 0], "upper": [1, 1, 1]},
                "hole": {
                    "shape": "cylinder",
                    "start": [0.5, 0.5, -1],
                    "end": [0.5, 0.5, 2],
                    "radius": 0.2,
                    "operation": "subtract",
                },
            },  # fmt: skip
            16,
        ),
        16,
    )
    out = {}
    with tempfile.TemporaryDirectory() as tmp:
        for suffix in SUFFIXES:
            path = Path(tmp) / f"part{suffix}"
            if suffix == "-binary.stl":
                write_stl(part, path, ascii=False)
            else:
                write_surface(part, path)
            out[suffix] = path.read_bytes()
    return out


SEEDS = _seeds()

# byte-level mutations: flip, overwrite with digits or keywords, cut, repeat, insert
KEYWORDS = [
    b"1000000000",
    b"-1",
    b"4294967295",
    b"nan",
    b"inf",
    b"1e308",
    b"solid",
    b"endsolid",
    b"facet",
    b"vertex",
    b"element vertex",
    b"end_header",
    b"POINTS",
    b"POLYGONS",
    b"NumberOfPoints=",
    b"$Nodes",
    b"$Elements",
    b"f 1 2",
    b"v 1e30 0 0",
    b"\x00",
    b"\xff\xff\xff\xff",
    b"\n",
]


@st.composite
def mutated(draw, suffix=None):
    suffix = suffix or draw(st.sampled_from(SUFFIXES))
    data = bytearray(SEEDS[suffix])
    for _ in range(draw(st.integers(1, 6))):
        kind = draw(st.sampled_from(["flip", "word", "cut", "repeat", "insert", "truncate"]))
        at = draw(st.integers(0, max(len(data) - 1, 0)))
        if kind == "flip" and data:
            data[at] ^= draw(st.integers(1, 255))
        elif kind == "word":
            word = draw(st.sampled_from(KEYWORDS))
            data[at : at + len(word)] = word
        elif kind == "cut":
            del data[at : at + draw(st.integers(1, 200))]
        elif kind == "repeat":
            data[at:at] = data[at : at + draw(st.integers(1, 200))] * draw(st.integers(1, 20))
        elif kind == "insert":
            data[at:at] = draw(st.binary(min_size=1, max_size=40))
        else:
            del data[at:]
    return suffix, bytes(data)


def read_or_refuse(tmp_path, suffix, data):
    """``read_surface`` and ``check_surface`` on ``data``: a surface, or a one-line CaseError."""
    from cpsph.problem.surface import check_surface
    from cpsph.problem.surface_files import read_surface

    path = tmp_path / f"fuzzed{suffix.replace('-binary', '')}"
    path.write_bytes(data)
    try:
        with warnings.catch_warnings():
            warnings.simplefilter("ignore")  # numpy's overflow warnings are not the question here
            surface = read_surface(path)
            check_surface(surface)
    except CaseError as exc:
        assert "\n" not in str(exc) and str(exc).startswith("domain.file: ")
        return None
    return surface


@FUZZ
@given(mutated())
def test_mutated_surface_files_are_read_or_refused(tmp_path, sample):
    read_or_refuse(tmp_path, *sample)


@FUZZ
@given(st.sampled_from(SUFFIXES), st.binary(max_size=400))
def test_random_bytes_are_read_or_refused(tmp_path, suffix, data):
    read_or_refuse(tmp_path, suffix, data)


def test_the_seeds_read_back(tmp_path):
    volume = 1 - 0.5 * 16 * 0.2**2 * np.sin(2 * np.pi / 16)  # the cube less the 16-gon prism through it
    for suffix in SUFFIXES:
        surface = read_or_refuse(tmp_path, suffix, SEEDS[suffix])
        assert surface is not None and surface.volume == pytest.approx(volume, rel=1e-6), suffix


@pytest.mark.parametrize("seed", [1, 2])
def test_mutated_files_through_the_cli_exit_cleanly(tmp_path, seed):
    """A few mutated files through ``cpsph particles`` in a subprocess: an abort shows as its exit status."""
    rng = np.random.default_rng(seed)
    cases = []
    for k, suffix in enumerate((".ply", ".vtp", ".vtk", ".msh") if seed == 1 else (".stl", "-binary.stl", ".obj")):
        data = bytearray(SEEDS[suffix])
        for _ in range(3):
            at = int(rng.integers(0, len(data)))
            word = KEYWORDS[int(rng.integers(0, len(KEYWORDS)))]
            data[at : at + len(word)] = word
        name = f"f{k}{suffix.replace('-binary', '')}"
        (tmp_path / name).write_bytes(bytes(data))
        case = tmp_path / f"case{k}.toml"
        case.write_text(f'[domain]\nshape = "surface"\nfile = "{name}"\n[boundary.default]\ntype = "neumann"\n')
        cases.append(case)
    script = (
        "import subprocess, sys\n"
        "for c in sys.argv[1:]:\n"
        "    p = subprocess.run([sys.executable, '-m', 'cpsph', 'particles', '--n', '5', c], capture_output=True, "
        "text=True, timeout=100)\n"
        "    print(p.returncode, 'Traceback' in p.stderr, len(p.stderr.strip().splitlines()))\n"
    )
    proc = subprocess.run([sys.executable, "-c", script, *map(str, cases)], capture_output=True, text=True, timeout=400)
    assert proc.returncode == 0, proc.stderr
    for line in proc.stdout.split("\n")[: len(cases)]:
        code, traceback, lines = line.split()
        assert int(code) in EXIT_CODES and traceback == "False", proc.stdout
        assert int(code) != 2 or lines == "1", proc.stdout


@pytest.mark.slow
@SWEEP
@given(mutated())
def test_mutated_surface_files_sweep(tmp_path, sample):
    read_or_refuse(tmp_path, *sample)


# ---------------------------------------------------------------------------------------------------------------
# checkpoints
# ---------------------------------------------------------------------------------------------------------------

CASE = ["dirichlet-constant", "--n", "5", "--t-end", "0.01", "--outputs", "0.004,0.01", "--dt", "1e-3"]


@pytest.fixture(scope="module")
def checkpoint_bytes(tmp_path_factory):
    from cpsph.tools.cli import main

    out = tmp_path_factory.mktemp("fuzz-ck") / "run"
    assert main(["run", *CASE, "--quiet", "--out", str(out), "--checkpoint-every", "8"]) == 0
    return (out / "checkpoint.npz").read_bytes()


@pytest.fixture(scope="module")
def case():
    import cpsph

    return cpsph.load_case("dirichlet-constant", n=5, t_end=0.01, outputs=(0.004, 0.01), dt=1e-3)


def restart_or_refuse(directory, case):
    """``load`` and ``check_matches`` (then the outputs decoded): a state, or a one-line CaseError."""
    from cpsph.runner import checkpoint

    try:
        state = checkpoint.load(directory)
        checkpoint.check_matches(state, case, force=True, directory=directory)
        state["outputs"](case)
    except CaseError as exc:
        assert "\n" not in str(exc) and str(exc).startswith("--restart: ")
        return None
    return state


JSON_VALUES = st.recursive(
    st.none() | st.booleans() | st.integers(-(2**70), 2**70) | st.floats() | st.text(max_size=8),
    lambda inner: st.lists(inner, max_size=3) | st.dictionaries(st.text(max_size=6), inner, max_size=3),
    max_leaves=6,
)


def mutate_checkpoint(directory, checkpoint_bytes, data):
    """The good checkpoint's bytes flipped, cut or truncated, written into ``directory``."""
    raw = bytearray(checkpoint_bytes)
    for _ in range(data.draw(st.integers(1, 4))):
        if not raw:
            break
        at = data.draw(st.integers(0, len(raw) - 1))
        kind = data.draw(st.sampled_from(["flip", "cut", "truncate"]))
        if kind == "flip":
            raw[at] ^= data.draw(st.integers(1, 255))
        elif kind == "cut":
            del raw[at : at + data.draw(st.integers(1, 64))]
        else:
            del raw[at:]
    (directory / "checkpoint.npz").write_bytes(bytes(raw))


@FUZZ
@given(st.data())
def test_mutated_checkpoints_restart_or_are_refused(tmp_path_factory, checkpoint_bytes, case, data):
    directory = tmp_path_factory.mktemp("ck")
    mutate_checkpoint(directory, checkpoint_bytes, data)
    restart_or_refuse(directory, case)


@FUZZ
@given(st.data())
def test_crafted_checkpoint_states_restart_or_are_refused(tmp_path_factory, checkpoint_bytes, case, data):
    with np.load(io.BytesIO(checkpoint_bytes), allow_pickle=False) as z:
        arrays = {k: np.array(z[k]) for k in z.files}
    member = data.draw(st.sampled_from(["state", "result"]))
    table = json.loads(str(arrays[member]))
    target = table if member == "state" or data.draw(st.booleans()) else table["summary"]
    key = data.draw(st.sampled_from(sorted(target)))
    target[key] = data.draw(JSON_VALUES)
    arrays[member] = np.array(json.dumps(table))
    if data.draw(st.booleans()):  # and an array of another shape or kind
        name = data.draw(st.sampled_from(["T", "x", "fields", "exact", "has_exact", "boundary_region"]))
        arrays[name] = data.draw(
            st.sampled_from([arrays[name][:1], arrays[name].astype(np.float32), np.zeros((2, 2)), np.array("x")])
        )
    directory = tmp_path_factory.mktemp("ck")
    buffer = io.BytesIO()
    np.savez(buffer, **arrays)
    (directory / "checkpoint.npz").write_bytes(buffer.getvalue())
    restart_or_refuse(directory, case)


def test_a_mutated_checkpoint_through_the_cli_exits_cleanly(tmp_path, checkpoint_bytes):
    raw = bytearray(checkpoint_bytes)
    with zipfile.ZipFile(io.BytesIO(checkpoint_bytes)) as z:
        info = z.getinfo("state.npy")
    raw[info.header_offset + 100 : info.header_offset + 110] = b"\x00" * 10  # inside the state's header
    (tmp_path / "run").mkdir()
    (tmp_path / "run" / "checkpoint.npz").write_bytes(bytes(raw))
    proc = subprocess.run(
        [sys.executable, "-m", "cpsph", "run", "--restart", tmp_path / "run", "--quiet"],
        capture_output=True,
        text=True,
        timeout=120,
    )
    assert proc.returncode in EXIT_CODES and "Traceback" not in proc.stderr, proc.stderr
    assert proc.returncode != 2 or len(proc.stderr.strip().splitlines()) == 1, proc.stderr


@pytest.mark.slow
@SWEEP
@given(st.data())
def test_mutated_checkpoints_sweep(tmp_path_factory, checkpoint_bytes, case, data):
    directory = tmp_path_factory.mktemp("ck")
    mutate_checkpoint(directory, checkpoint_bytes, data)
    restart_or_refuse(directory, case)
