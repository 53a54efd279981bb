"""Long runs: checkpoint and restart bit for bit, SIGTERM, kill -9 during output, the guards, the progress bar."""

import json
import os
import random
import re
import shutil
import signal
import subprocess
import sys
import time
from pathlib import Path

import numpy as np
import pytest

import cpsph

pytest.importorskip("meshio")
pytest.importorskip("h5py")

BIN = Path(sys.executable).parent
HERE = Path(__file__).parent
sys.path.insert(0, str(HERE))
from fault_driver import SignalAt  # noqa: E402 (the tests' own fault injection)

CPSPH = [sys.executable, "-m", "cpsph"]
MPIEXEC = shutil.which("mpiexec", path=str(BIN)) or shutil.which("mpiexec")
CASE = ["dirichlet-constant", "--n", "9", "--t-end", "0.1", "--outputs", "0.02,0.05,0.1", "--dt", "1e-3"]


@pytest.fixture
def cli(capsys, monkeypatch):
    """``cpsph`` in this process (no start-up cost): a CompletedProcess-like result."""
    from cpsph.tools.cli import main

    def call(*args, env=None, mpi=0, signal_at=None, signal_rank=0):
        if mpi:
            return run_cli(*args, env=env, mpi=mpi, signal_at=signal_at, signal_rank=signal_rank)
        observers = [SignalAt(signal_at, signal_rank)] if signal_at is not None else []
        with monkeypatch.context() as m:
            for k, v in (env or {}).items():
                m.setenv(k, v)
            capsys.readouterr()
            code = main([str(a) for a in args], observers=observers)
            out, err = capsys.readouterr()
        return subprocess.CompletedProcess(args, code, out, err)

    return call


def run_cli(*args, env=None, timeout=120, mpi=0, signal_at=None, signal_rank=0):
    """``cpsph`` as a subprocess (under mpiexec with ``mpi`` ranks); a SIGTERM after step ``signal_at``."""
    faults = ["--signal-at", signal_at, "--signal-rank", signal_rank] if signal_at is not None else []
    driver = [sys.executable, str(HERE / "fault_driver.py"), *map(str, faults), "--"]
    cmd = [*([MPIEXEC, "-n", str(mpi)] if mpi else []), *driver, *map(str, args)]
    return subprocess.run(cmd, capture_output=True, text=True, timeout=timeout, env={**os.environ, **(env or {})})


@pytest.fixture(scope="module")
def reference():
    """The uninterrupted run, in this process."""
    case = cpsph.load_case("dirichlet-constant", n=9, t_end=0.1, outputs=(0.02, 0.05, 0.1), dt=1e-3)
    return cpsph.run(case)


def read(out):
    from cpsph.runner.io import read_run

    return read_run(Path(out) / "dirichlet-constant.xdmf")


def assert_same_as(reference, out):
    back = read(out)
    assert back["times"] == reference.times
    for k, pd in enumerate(back["point_data"]):
        np.testing.assert_array_equal(pd["T"], reference.fields[k])  # bit for bit
    summary = json.loads((Path(out) / "summary.json").read_text())
    assert summary["status"] == "ok" and summary["steps"] == reference.steps
    assert summary["outputs"] == json.loads(json.dumps(reference.errors))


def assert_interrupted(proc, out, code=143, mpi=0):
    assert proc.returncode == code, proc.stderr
    assert "Traceback" not in proc.stderr
    prefix = f"mpiexec -n {mpi} " if mpi else ""
    assert f"resume with: {prefix}cpsph run --restart {out}" in proc.stderr
    assert (Path(out) / "checkpoint.npz").is_file()
    assert json.loads(proc.stdout.strip().splitlines()[-1])["status"] == "interrupted"


@pytest.mark.parametrize("at", [37, 70])  # inside the second segment, and just after the second output
def test_restart_is_bit_for_bit(reference, tmp_path, at, cli):
    out = tmp_path / "run"
    proc = cli("run", *CASE, "--out", out, "--json", "--quiet", signal_at=at)
    assert_interrupted(proc, out)
    assert len(read(out)["times"]) == (1 if at < 50 else 2)  # the outputs reached are on disk already
    proc = cli("run", "--restart", out, "--json", "--quiet")  # the case and options come from the checkpoint
    assert proc.returncode == 0, proc.stderr
    assert_same_as(reference, out)


def test_checkpoint_every_then_restart_from_the_last(reference, tmp_path, cli):
    out = tmp_path / "run"
    proc = cli("run", *CASE, "--out", out, "--checkpoint-every", 30, "--quiet", "--json")
    assert proc.returncode == 0, proc.stderr
    from cpsph.runner import checkpoint

    state = checkpoint.load(out)
    assert state["step"] == 90 and state["every"] == 30 and len(state["times"]) == 2
    proc = cli("run", "--restart", out, "--quiet", "--json")
    assert proc.returncode == 0, proc.stderr
    assert_same_as(reference, out)


def test_checkpoint_seconds_then_restart(reference, tmp_path, cli):
    # a wall-clock period shorter than one step: a checkpoint after (almost) every step, the last one kept
    out = tmp_path / "run"
    proc = cli("run", *CASE, "--out", out, "--checkpoint-seconds", 1e-6, "--quiet", "--json")
    assert proc.returncode == 0, proc.stderr
    from cpsph.runner import checkpoint

    state = checkpoint.load(out)
    assert state["step"] == 99  # the last step before the final output
    proc = cli("run", "--restart", out, "--quiet", "--json")
    assert proc.returncode == 0, proc.stderr
    assert_same_as(reference, out)


@pytest.mark.mpi
@pytest.mark.skipif(MPIEXEC is None, reason="no mpiexec")
def test_restart_on_two_ranks_is_bit_for_bit(reference, tmp_path, cli):
    # the signal reaches rank 1 only: the ranks agree (a max reduction per step) and stop after the same step
    out = tmp_path / "run"
    proc = cli("run", *CASE, "--out", out, "--json", "--quiet", mpi=2, signal_at=43, signal_rank=1)
    assert_interrupted(proc, out, mpi=2)
    assert checkpoint_step(out) == 43
    proc = cli("run", "--restart", out, "--json", "--quiet", mpi=2)
    assert proc.returncode == 0, proc.stderr
    assert_same_as(reference, out)  # and the same as one process


def checkpoint_step(out):
    from cpsph.runner import checkpoint

    return checkpoint.load(out)["step"]


def test_sigterm_leaves_a_checkpoint_and_readable_outputs(tmp_path, cli):
    out = tmp_path / "run"
    args = ["dirichlet-constant", "--n", "7", "--t-end", "0.03", "--outputs", "0.01,0.02,0.03", "--dt", "2e-5"]
    proc = subprocess.Popen(
        [*CPSPH, "run", *args, "--out", str(out), "--json"], stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True
    )
    try:
        deadline = time.monotonic() + 60
        while not (out / "dirichlet-constant-0000.h5").exists() and time.monotonic() < deadline:
            time.sleep(0.05)
        os.kill(proc.pid, signal.SIGTERM)
        stdout, stderr = proc.communicate(timeout=60)
    finally:
        if proc.poll() is None:
            proc.kill()
    assert_interrupted(subprocess.CompletedProcess([], proc.returncode, stdout, stderr), out)
    assert read(out)["times"][:1] == [0.01]
    proc = cli("run", "--restart", out, "--quiet", "--json")
    assert proc.returncode == 0, proc.stderr
    reference = cpsph.run(cpsph.load_case("dirichlet-constant", n=7, t_end=0.03, outputs=(0.01, 0.02, 0.03), dt=2e-5))
    back = read(out)
    assert back["times"] == reference.times
    np.testing.assert_array_equal(back["point_data"][-1]["T"], reference.fields[-1])


def test_kill9_during_output_leaves_what_was_reported_readable(tmp_path):
    """kill -9 at random moments of a run that writes an output every few milliseconds, four times."""
    from cpsph.runner.io import read_run

    outputs = [round(0.002 * (k + 1), 6) for k in range(50)]
    args = [
        "dirichlet-constant",
        "--n",
        "7",
        "--t-end",
        "0.1",
        "--dt",
        "1e-4",
        "--outputs",
        ",".join(map(str, outputs)),
    ]
    reference = cpsph.run(cpsph.load_case("dirichlet-constant", n=7, t_end=0.1, outputs=tuple(outputs), dt=1e-4))
    rng = random.Random(8)
    seen = []
    for trial in range(4):
        out = tmp_path / f"run{trial}"
        proc = subprocess.Popen(
            [*CPSPH, "run", *args, "--out", str(out)], stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True
        )
        try:
            deadline = time.monotonic() + 60
            while not (out / "dirichlet-constant-0000.h5").exists() and time.monotonic() < deadline:
                time.sleep(0.01)
            time.sleep(rng.uniform(0.0, 0.4))
            os.kill(proc.pid, signal.SIGKILL)
            _, stderr = proc.communicate(timeout=30)
        finally:
            if proc.poll() is None:
                proc.kill()
        reported = [float(v) for v in re.findall(r"cpsph: t = ([0-9.e+-]+): E2", stderr)]
        back = read_run(out / "dirichlet-constant.xdmf")
        assert len(back["times"]) >= len(reported)
        assert back["times"][: len(reported)] == pytest.approx(reported)
        for k, pd in enumerate(back["point_data"]):
            np.testing.assert_array_equal(pd["T"], reference.fields[k])
        seen.append(len(back["times"]))
    assert any(0 < s < len(outputs) for s in seen), seen  # some kills did land in the middle of the outputs


def test_restart_of_another_case_is_an_error_unless_forced(tmp_path, cli):
    out = tmp_path / "run"
    proc = cli("run", *CASE, "--out", out, "--quiet", signal_at=20)
    assert proc.returncode == 143
    proc = cli("run", "dirichlet-constant", "--n", "9", "--dt", "2e-3", "--restart", out, "--quiet")
    assert proc.returncode == 2 and "cpsph: error: --restart:" in proc.stderr and "--force" in proc.stderr
    assert len(proc.stderr.strip().splitlines()) == 1 and "Traceback" not in proc.stderr
    proc = cli("run", "dirichlet-constant", "--n", "7", "--restart", out, "--quiet", "--force")
    assert proc.returncode == 2 and "particles" in proc.stderr  # another particle count cannot be forced
    proc = cli("run", "dirichlet-constant", "--n", "9", "--dt", "2e-3", "--restart", out, "--quiet", "--force")
    assert proc.returncode == 0, proc.stderr


def test_output_directory_of_another_case_is_refused_unless_forced(tmp_path, cli):
    out = tmp_path / "run"
    assert cli("run", "neumann-cube", "--n", 5, "--t-end", 0.01, "--out", out, "--quiet").returncode == 0
    assert cli("run", "neumann-cube", "--n", 5, "--t-end", 0.01, "--out", out, "--quiet").returncode == 0  # the same
    proc = cli("run", "neumann-cube", "--n", 7, "--t-end", 0.01, "--out", out, "--quiet")
    assert proc.returncode == 2 and proc.stderr.startswith("cpsph: error: --out:"), proc.stderr
    proc = cli("run", "neumann-cube", "--n", 7, "--t-end", 0.01, "--out", out, "--quiet", "--force")
    assert proc.returncode == 0, proc.stderr


def test_checkpoints_need_out(cli):
    proc = cli("run", "neumann-cube", "--n", 5, "--checkpoint-every", 10)
    assert proc.returncode == 2 and proc.stderr.startswith("cpsph: error: --checkpoint-every:"), proc.stderr
    proc = cli("run", "--restart", "/nonexistent/dir")
    assert proc.returncode == 2 and proc.stderr.startswith("cpsph: error: --restart:"), proc.stderr


def test_memory_guard_refuses_with_a_smaller_n(cli, memory_available):
    from cpsph.errors import CaseError
    from cpsph.runner.guards import guard_memory

    with pytest.raises(CaseError, match="particles.n"):  # 8e12 particles: more than any machine here
        guard_memory(cpsph.load_case("dirichlet-constant", n=20001))
    guard_memory(cpsph.load_case("dirichlet-constant", n=21))  # fits
    memory_available(400 * 2**20)
    proc = cli("run", "dirichlet-constant", "--n", 31, "--path", "general", "--t-end", 0.01)
    assert proc.returncode == 2, proc.stderr
    (line,) = proc.stderr.strip().splitlines()
    assert line.startswith("cpsph: error: particles.n:") and "n <=" in line and "MPI ranks" in line


def test_progress_bar_goes_to_stderr_only(cli):
    proc = run_cli("run", "neumann-cube", "--n", 5, "--t-end", 0.02, "--dt", 1e-3, "--json", "--progress")
    assert proc.returncode == 0, proc.stderr
    (line,) = proc.stdout.strip().splitlines()
    assert json.loads(line)["status"] == "ok"
    assert "step/s" in proc.stderr and "20/20" in proc.stderr
    quiet = cli("run", "neumann-cube", "--n", 5, "--t-end", 0.02, "--dt", 1e-3, "--quiet", "--progress")
    assert "step/s" not in quiet.stderr
    plain = cli("run", "neumann-cube", "--n", 5, "--t-end", 0.02, "--dt", 1e-3)  # not a terminal: no bar
    assert "step/s" not in plain.stderr
