"""Issue 29: a solve says whether it solved, the guards run before any work, and bad input ends in one line.

Every command runs as a user meets it (a subprocess, its exit code and stderr); the helpers the guards use
are also checked directly where a subprocess cannot set the condition (the cgroup, a tight residual).
"""

import json
import os
import resource
import subprocess
import sys
import textwrap
import time

import numpy as np
import pytest
from test_cli import assert_bad_input

from cpsph.errors import CaseError
from cpsph.problem.case import load_case

CPSPH = [sys.executable, "-m", "cpsph"]

BLOCK = """
name = "{name}"
[domain]
shape = "box"
lower = [0.0, 0.0, 0.0]
upper = {upper}
[particles]
n = {n}
[material]
rho = "1"
c = "1"
k = "1"
[source]
f = "{f}"
[initial]
T = "{T0}"
{boundary}
[run]
method = "taylor2"
steady = {steady}
t_end = 1.0
{report}"""
REPORT = """[report]
points = { centre = [0.5, 0.25, 0.25] }
"""

HELD = """
[boundary.held]
faces = ["xmin"]
type = "dirichlet"
T = "0"
[boundary.cooled]
faces = ["xmax"]
type = "convection"
h = "10"
T_inf = "1"
[boundary.default]
type = "neumann"
"""
ZERO_FLUX = """
[boundary.default]
type = "neumann"
"""
FLUX_ONLY = """
[boundary.default]
type = "flux"
q = "-1"
"""
NO_CONVECTION = """
[boundary.default]
type = "convection"
h = "0"
T_inf = "1"
"""
VANISHING_H = """
[boundary.default]
type = "convection"
h = "max(x - 2, 0)"
T_inf = "1"
"""
# a radiating block with a heat sink: T^4 = T_amb^4 + f V / (eps sigma A) < 0 has no real root, so Newton fails
SINK = """
[boundary.default]
type = "radiation"
emissivity = "1"
T_amb = "300"
"""


def case_file(tmp_path, boundary, *, upper="[1.0, 1.0, 1.0]", n=7, f="1", T0="0", steady="true", report=True):
    path = tmp_path / "block.toml"
    text = BLOCK.format(name="block", upper=upper, n=n, f=f, T0=T0, boundary=boundary, steady=steady,
                        report=REPORT if report else "")  # fmt: skip
    path.write_text(textwrap.dedent(text))
    return path


def cpsph(*args, timeout=120, env=None, **kwargs):
    environ = {**os.environ, **(env or {})}
    return subprocess.run(
        [*CPSPH, *map(str, args)], capture_output=True, text=True, timeout=timeout, env=environ, **kwargs
    )


def last_json(proc):
    return json.loads(proc.stdout.strip().splitlines()[-1])


# ---------------------------------------------------------------------------- a singular steady operator


@pytest.mark.parametrize("boundary", [ZERO_FLUX, FLUX_ONLY, NO_CONVECTION], ids=["zero-flux", "flux", "h=0"])
def test_a_steady_case_with_no_unique_steady_state_is_refused_before_any_work(tmp_path, boundary):
    path = case_file(tmp_path, boundary)
    with pytest.raises(CaseError) as err:
        load_case(path)
    assert err.value.field == "run.steady" and "not unique" in err.value.reason
    t = time.perf_counter()
    proc = cpsph("run", path, "--json")
    assert_bad_input(proc, "run.steady")
    assert proc.stdout == ""  # no summary: nothing ran
    assert time.perf_counter() - t < 30


def test_the_transient_of_that_case_still_runs(tmp_path):
    proc = cpsph("run", case_file(tmp_path, ZERO_FLUX, steady="false"), "--t-end", 0.01, "--quiet", "--json")
    assert proc.returncode == 0, proc.stderr
    assert last_json(proc)["status"] == "ok"


def test_a_heat_transfer_coefficient_zero_on_every_particle_is_refused(tmp_path):
    """h = max(x - 2, 0) is no constant, so the case loads; on the unit box it is zero on every patch."""
    path = case_file(tmp_path, VANISHING_H)
    assert load_case(path).steady
    assert_bad_input(cpsph("run", path, "--json"), "run.steady")


def test_cli_steady_flag_on_a_zero_flux_case_is_refused(tmp_path):
    assert_bad_input(cpsph("run", case_file(tmp_path, ZERO_FLUX, steady="false"), "--steady"), "run.steady")


# ------------------------------------------------------------------------------- unconverged solves: exit 5


def test_an_unconverged_newton_solve_exits_5_with_its_residual(tmp_path):
    proc = cpsph("run", case_file(tmp_path, SINK, f="-1e5", T0="300"), "--json")
    assert proc.returncode == 5, proc.stderr
    s = last_json(proc)
    assert s["status"] == "unconverged" and s["outputs"] == []
    steady = s["steady"]
    assert "Newton did not converge" in steady["error"] and steady["newton_steps"] == 30
    assert steady["residual"] > 1.0  # far from a steady state, and said so
    assert "Traceback" not in proc.stderr
    table = cpsph("run", case_file(tmp_path, SINK, f="-1e5", T0="300"), "--quiet")
    assert table.returncode == 5 and "status unconverged" in table.stdout
    assert "steady solve: Newton did not converge in 30 steps" in table.stdout


def test_a_final_residual_above_the_tolerance_is_not_a_steady_state():
    """steady-block at n = 13 goes through GMRES (rtol 1e-9): asked for 1e-12, the solve says it missed."""
    from cpsph.runner.parallel import context
    from cpsph.runner.setup import prepare
    from cpsph.solve.steady import RESIDUAL_TOL, SteadyError, solve

    case = load_case("steady-block", n=13)
    s = prepare(case, context(None))
    T = s.T.copy()
    info = solve(case, s.system, s.particles, T)
    assert info["solver"].startswith("gmres") and 0 < info["residual"] <= RESIDUAL_TOL
    with pytest.raises(SteadyError) as err:
        solve(case, s.system, s.particles, s.T.copy(), residual_tol=1e-12)
    assert err.value.info["residual"] == pytest.approx(info["residual"], rel=1e-6)
    assert "residual" in str(err.value)


# ---------------------------------------------------------------------- --tol and verify on failed levels


def test_tol_on_unconverged_levels_is_refused_with_exit_4(tmp_path):
    path = case_file(tmp_path, SINK, f="-1e5", T0="300")
    proc = cpsph("run", path, "--tol", 0.1, "--n-start", 9, "--json", env={"CPSPH_CACHE": str(tmp_path / "c")})
    assert proc.returncode == 4, proc.stderr
    out = last_json(proc)
    assert out["status"] == "refused" and "unconverged" in out["reason"]
    assert [lv["status"] for lv in out["levels"]] == ["unconverged"] * 3


def test_verify_with_unconverged_levels_marks_the_study_failed(tmp_path):
    path = case_file(tmp_path, SINK, f="-1e5", T0="300")
    proc = cpsph("verify", path, "--n", 9, "--ratio", 1.3, "--json", env={"CPSPH_CACHE": str(tmp_path / "c")})
    assert proc.returncode == 4, proc.stderr
    study = last_json(proc)
    assert study["status"] == "failed" and "unconverged" in study["reason"]
    assert "the study failed" in proc.stderr


def test_verify_of_a_converging_case_is_ok(tmp_path):
    proc = cpsph("verify", "steady-block", "--n", 11, "--json", env={"CPSPH_CACHE": str(tmp_path / "c")})
    assert proc.returncode == 0, proc.stderr
    study = last_json(proc)
    assert study["status"] == "ok" and study["reason"] is None


# ----------------------------------------------------------------- counts the box takes, no quadratic loop


def test_level_counts_move_the_finest_to_a_count_the_box_takes():
    from cpsph.runner.verify import accepts, level_counts

    case = load_case("steady-block")
    assert level_counts(15, 1.4, accept=lambda m: (m - 1) % 4 == 0) == [13, 9, 5]
    assert level_counts(21, 1.5, accept=accepts(case)) == [21, 14, 10]


def test_level_counts_do_not_loop_over_every_count_up_to_n():
    from cpsph.runner.verify import level_counts

    calls = []

    def accept(m):
        calls.append(m)
        return m % 7 == 1

    ns = level_counts(100_000, 1.5, accept=accept)
    assert ns[0] == 100_003  # the nearest count taken (99_996 is one further)
    assert len(calls) < 60 and all(m % 7 == 1 for m in ns)


def test_tol_with_the_default_n_start_on_a_box_that_does_not_take_it(tmp_path):
    """1 x 0.5 x 0.75: n - 1 must be a multiple of 4, so the default --n-start 15 runs as 13, 9, 5."""
    path = case_file(tmp_path, HELD, upper="[1.0, 0.5, 0.75]", n=13)
    proc = cpsph("run", path, "--tol", 100, "--quantity", "T(centre)", env={"CPSPH_CACHE": str(tmp_path / "c")})
    assert proc.returncode == 0, proc.stderr
    assert "n = 15 is not a count this case takes" in proc.stderr
    assert "start levels n = 13, 9, 5" in proc.stderr
    assert "tolerance 100 met at n = 13" in proc.stdout


@pytest.mark.parametrize(
    "args",
    [("run", "steady-block", "--tol", 0.01, "--n-start", 100_000), ("verify", "steady-block", "--n", 100_000)],
    ids=["tol", "verify"],
)
def test_a_huge_finest_level_is_refused_within_seconds(tmp_path, args):
    t = time.perf_counter()
    proc = cpsph(*args, timeout=60, env={"CPSPH_CACHE": str(tmp_path / "c")})
    assert_bad_input(proc, "particles.n")
    assert time.perf_counter() - t < 20


# --------------------------------------------------------------------------------------- the step guard


def test_more_steps_than_the_limit_are_refused_before_the_run(tmp_path):
    """A 1 um cube at n = 7: dt = 1e-14 by the spectral radius, 1e14 steps to t_end = 1."""
    path = case_file(tmp_path, ZERO_FLUX, upper="[1e-6, 1e-6, 1e-6]", steady="false", report=False)
    proc = cpsph("run", path, "--dt", "auto")
    assert_bad_input(proc, "run.dt")
    assert "more than the limit 1e+08" in proc.stderr and "CPSPH_MAX_STEPS" in proc.stderr
    assert_bad_input(cpsph("run", "dirichlet-constant", "--n", 7, "--dt", "1e-9"), "run.dt")


def test_a_hot_radiating_part_is_refused_by_the_step_guard(tmp_path):
    path = case_file(tmp_path, SINK.replace('"300"', '"1e6"'), f="0", T0="1e6", steady="false")
    proc = cpsph("run", path, "--dt", "auto")
    assert_bad_input(proc, "run.dt")


def test_the_step_limit_is_raised_by_its_variable_and_checked(tmp_path, monkeypatch):
    from cpsph.runner import guards

    monkeypatch.setenv("CPSPH_MAX_STEPS", "1e10")
    guards.guard_steps(1.0, 1e-9)  # 1e9 steps: under the raised limit
    monkeypatch.delenv("CPSPH_MAX_STEPS")
    with pytest.raises(CaseError) as err:
        guards.guard_steps(1.0, 1e-9)
    assert err.value.field == "run.dt"
    for bad in ("abc", "0", "nan", "1e30"):
        monkeypatch.setenv("CPSPH_MAX_STEPS", bad)
        with pytest.raises(CaseError) as err:
            guards.max_steps()
        assert err.value.field == "CPSPH_MAX_STEPS"
    assert_bad_input(cpsph("run", "dirichlet-constant", "--n", 7, env={"CPSPH_MAX_STEPS": "many"}), "CPSPH_MAX_STEPS")


# -------------------------------------------------------------------------------------- the memory guard


def test_available_memory_is_the_least_of_meminfo_cgroup_and_address_space(monkeypatch):
    from cpsph.runner import guards

    monkeypatch.setattr(guards, "_meminfo_available", lambda: 10 * 2**30)
    monkeypatch.setattr(guards, "cgroup_available", lambda: 6 * 2**30)
    monkeypatch.setattr(guards, "address_space_available", lambda: 2 * 2**30)
    assert guards.available_memory() == 2 * 2**30
    assert guards.available_memory(4) == 6 * 2**30  # four ranks, each with its own address space
    monkeypatch.setattr(guards, "address_space_available", lambda: None)
    monkeypatch.setattr(guards, "cgroup_available", lambda: None)
    assert guards.available_memory() == 10 * 2**30


def test_cgroup_limits_are_read_less_their_usage(tmp_path, monkeypatch):
    from cpsph.runner import guards

    files = {"memory.max": "4294967296\n", "memory.current": "1073741824\n"}
    real = guards._read_int
    monkeypatch.setattr(guards, "_read_int", lambda p: real(tmp_path / os.path.basename(p)))
    for name, text in files.items():
        (tmp_path / name).write_text(text)
    assert guards.cgroup_available() == 3 * 2**30
    (tmp_path / "memory.max").write_text("max\n")  # v2 without a limit; v1's files absent
    assert guards.cgroup_available() is None


def test_the_memory_guard_reads_the_machine_once_per_run(tmp_path, monkeypatch, capsys):
    """`cpsph run` guards before it makes the output directory and the set-up does not guard again; a
    library run guards in its set-up; a restart and `cpsph particles` guard once too."""
    import cpsph
    from cpsph.runner import guards
    from cpsph.tools.cli import main

    calls = []
    monkeypatch.setattr(guards, "available_memory", lambda ranks_here=1: calls.append(ranks_here) or 2**40)
    out = tmp_path / "out"
    run = ["run", "dirichlet-constant", "--n", "5", "--t-end", "0.01", "--dt", "1e-3", "--quiet", "--json"]
    assert main([*run, "--out", str(out), "--checkpoint-every", "5"]) == 0
    assert calls == [1]
    assert main(["run", "--restart", str(out), "--quiet", "--json"]) == 0
    assert calls == [1, 1]
    assert main(["particles", "dirichlet-constant", "--n", "5", "--json"]) == 0
    assert calls == [1, 1, 1]
    cpsph.run(load_case("dirichlet-constant", n=5, t_end=0.01, dt=1e-3))
    assert calls == [1, 1, 1, 1]
    capsys.readouterr()


def test_a_plan_made_for_other_ranks_is_not_taken(memory_available):
    """The set-up takes its caller's plan only for the rank count it runs on."""
    from cpsph.runner.guards import checked_plan
    from cpsph.runner.parallel import context
    from cpsph.runner.setup import prepare

    memory_available(2**40)
    case = load_case("dirichlet-constant", n=5, t_end=0.01, dt=1e-3)
    assert checked_plan(case, 2).ranks == 2
    with pytest.raises(ValueError, match="the plan is for 2 ranks, the run has 1"):
        prepare(case, context(None), planned=checked_plan(case, 2))
    memory_available(1)  # one byte: the plan's memory guard refuses, before any particle
    with pytest.raises(CaseError, match="^particles.n: "):
        checked_plan(case)
    assert checked_plan(case, memory=False).particles == 125


def test_n_and_spacing_together_are_refused_in_one_place(tmp_path, capsys):
    """The case layer decides "n or spacing": case files, load_case's overrides (the CLI's --n and
    --spacing), Case.replace; one line naming particles."""
    from cpsph.problem.case import one_count
    from cpsph.tools.cli import main

    why = "particles: give either n or spacing, not both"
    for call in (
        lambda: load_case("dirichlet-constant", n=9, spacing=0.1),
        lambda: load_case("dirichlet-constant").replace(n=9, spacing=0.1),
        lambda: one_count({"n": 9, "spacing": 0.1}),
    ):
        with pytest.raises(CaseError) as err:
            call()
        assert str(err.value) == why
    from cpsph.problem.case import builtin_text

    path = tmp_path / "both.toml"
    path.write_text(builtin_text("dirichlet-constant").replace("[particles]\n", "[particles]\nspacing = 0.1\n"))
    with pytest.raises(CaseError, match="^particles: give either n or spacing, not both$"):
        load_case(path)
    for command in ("run", "particles"):
        capsys.readouterr()
        assert main([command, "dirichlet-constant", "--n", "9", "--spacing", "0.1"]) == 2
        assert capsys.readouterr().err.strip().splitlines() == [f"cpsph: error: {why}"]
    # one replaces the other
    by_spacing = load_case("dirichlet-constant", spacing=0.25)
    assert (by_spacing.n, by_spacing.spacing) == (None, 0.25)
    assert (by_spacing.replace(n=9).n, by_spacing.replace(n=9).spacing) == (9, None)
    assert load_case("dirichlet-constant", n=9).replace(spacing=0.25).n is None


def test_ulimit_v_refuses_a_run_that_does_not_fit_in_one_line():
    def limit():
        resource.setrlimit(resource.RLIMIT_AS, (3_000_000 * 1024, resource.RLIM_INFINITY))

    proc = cpsph("run", "dirichlet-constant", "--n", 241, preexec_fn=limit)
    assert_bad_input(proc, "particles.n")
    assert "GiB available" in proc.stderr


# ---------------------------------------------------------------------------------- one-line refusals


def test_scaling_refuses_more_ranks_than_cores():
    proc = cpsph("scaling", "--ranks", 1000, "--n", 9)
    assert_bad_input(proc, "--ranks")
    assert "--oversubscribe" in proc.stderr and f"{len(os.sched_getaffinity(0))} cores" in proc.stderr
    assert_bad_input(cpsph("scaling", "--steps", 0), "--steps")
    assert_bad_input(cpsph("scaling", "--case", "no-such-case", "--ranks", 1), "case")


@pytest.mark.parametrize(
    "args, field",
    [
        (("run", "steady-block", "--tol", "inf"), "--tol"),
        (("run", "steady-block", "--rtol", "nan"), "--rtol"),
        (("verify", "steady-block", "--ratio", "inf"), "--ratio"),
        (("verify", "steady-block", "--time-ratio", "inf"), "--time-ratio"),
        (("spectrum", "steady-block", "--n", 7, "--k", 0), "--k"),
        (("bench-fill", "--particles", "nan"), "--particles"),
        (("bench-fill", "--triangles", 0), "--triangles"),
        (("run", "dirichlet-constant", "--n", 7, "--out", ""), "--out"),
        (("run", "--restart", ""), "--restart"),
    ],
    ids=lambda v: " ".join(map(str, v)) if isinstance(v, tuple) else None,
)
def test_bad_arguments_are_refused_in_one_line(args, field):
    assert_bad_input(cpsph(*args), field)


def test_a_cache_that_is_a_file_is_refused(tmp_path):
    blocker = tmp_path / "file"
    blocker.write_text("not a folder")
    for cache in (blocker, blocker / "sub"):
        proc = cpsph("verify", "steady-block", "--n", 11, env={"CPSPH_CACHE": str(cache)})
        assert_bad_input(proc, "CPSPH_CACHE")


def test_output_directories_that_cannot_be_created_are_refused(tmp_path):
    """A path through a regular file fails for root too (NotADirectoryError), as no permission would."""
    blocker = tmp_path / "file"
    blocker.write_text("")
    where = blocker / "sub"
    assert_bad_input(cpsph("run", "dirichlet-constant", "--n", 7, "--t-end", 0.01, "--out", where), "--out")
    assert_bad_input(cpsph("particles", "dirichlet-constant", "--n", 7, "--out", where), "--out")
    assert_bad_input(cpsph("run", "--restart", where), "--restart")
    assert_bad_input(cpsph("run", "dirichlet-constant", "--n", 7, "--out", blocker), "--out")


@pytest.mark.parametrize("flag", [("--n", 13), ("--steady",), ("--t-end", 1.0)], ids=lambda f: f[0])
def test_a_restart_refuses_options_it_would_drop(tmp_path, flag):
    proc = cpsph("run", "--restart", tmp_path, *flag)
    assert_bad_input(proc, flag[0])
    assert "a restart continues the checkpointed run as it was" in proc.stderr


def test_an_interrupted_run_still_restarts_with_no_options(tmp_path):
    """The refusal above is of options only: a checkpoint written by --checkpoint-every restarts."""
    out = tmp_path / "out"
    proc = cpsph("run", "dirichlet-constant", "--n", 7, "--t-end", 0.02, "--dt", 1e-3, "--out", out,
                 "--checkpoint-every", 5, "--quiet")  # fmt: skip
    assert proc.returncode == 0 and (out / "checkpoint.npz").is_file(), proc.stderr
    proc = cpsph("run", "--restart", out, "--quiet", "--json")
    assert proc.returncode == 0, proc.stderr
    assert np.isclose(last_json(proc)["outputs"][-1]["t"], 0.02)


def test_an_implicit_step_that_does_not_solve_ends_unconverged_with_exit_5(monkeypatch, capsys):
    """Crank-Nicolson's GMRES failing (forced here) ends the run "unconverged" (exit code 5) with the outputs
    reached before it, never a traceback or a field that is not the step's solution."""
    import scipy.sparse.linalg

    from cpsph.tools.cli import main

    real = scipy.sparse.linalg.gmres
    calls = {"n": 0}

    def failing_after_a_while(*args, **kwargs):
        calls["n"] += 1
        x, info = real(*args, **kwargs)
        return (x, 1) if calls["n"] > 12 else (x, info)  # the steps to the first output solve, then not

    monkeypatch.setattr(scipy.sparse.linalg, "gmres", failing_after_a_while)
    args = ["run", "dirichlet-constant", "--n", "7", "--integrator", "cn", "--dt", "1e-3", "--t-end", "0.03",
            "--outputs", "0.01,0.03", "--json", "--quiet"]  # fmt: skip
    code = main(args)
    out, err = capsys.readouterr()
    summary = json.loads(out.strip().splitlines()[-1])
    assert code == 5 and summary["status"] == "unconverged", (code, err)
    assert [o["t"] for o in summary["outputs"]] == [0.01]  # the output reached before the failing step
    assert "Traceback" not in err and "GMRES did not reach" in err
