"""Refinement studies (cpsph verify) and runs to a tolerance (cpsph run --tol) against exact solutions.

The estimates are judged where the exact error is known: a steady manufactured solution (no time error),
the zero-flux cube (transient), the Dirichlet cube. Every run goes through one run cache for the module, so
a level shared by two tests runs once.
"""

import json
import math
import subprocess
import sys

import pytest

from cpsph.problem.case import from_dict, load_case
from cpsph.runner.tolerance import run_to_tolerance
from cpsph.runner.verify import level_counts, run_level, verify

# steady sin(x+2y) exp(z) with its source: held on five faces, cooled on the top one (T_inf gives the exact flux)
MANUFACTURED = {
    "name": "manufactured",
    "domain": {"shape": "box", "lower": [0, 0, 0], "upper": [1, 1, 1]},
    "particles": {"n": 21},
    "material": {"k": "1"},
    "source": {"f": "4*sin(x+2*y)*exp(z)"},
    "boundary": {
        "default": {"type": "dirichlet", "T": "sin(x+2*y)*exp(z)"},
        "zmax": {"type": "convection", "h": "5", "T_inf": "sin(x+2*y)*exp(1)*(1 + 1/5)"},
    },
    "exact": {"T": "sin(x+2*y)*exp(z)"},
    "run": {"method": "taylor2", "steady": True},
    "report": {"points": {"a": [0.5, 0.5, 0.5], "b": [0.25, 0.75, 0.6]}, "flows": ["zmax"]},
}


@pytest.fixture(scope="module")
def cache(tmp_path_factory):
    return tmp_path_factory.mktemp("verify-cache")


def by_name(study):
    return {q["name"]: q for q in study["quantities"]}


def test_level_counts_keep_the_ratio():
    assert level_counts(21, 1.5) == [21, 14, 10]
    for n in (13, 17, 25, 41):
        ns = level_counts(n, 1.3)
        assert all((a - 1) / (b - 1) >= 1.3 for a, b in zip(ns, ns[1:]))


def test_level_counts_take_what_the_box_takes():
    """The three-layer wall's edges (0.3 and 0.05 m) must be whole numbers of spacings: n - 1 a multiple of 6."""
    from cpsph.runner.verify import accepts

    ns = level_counts(25, 1.5, accept=accepts(load_case("three-layer-wall")))
    assert ns == [25, 19, 13] and all((n - 1) % 6 == 0 for n in ns)


@pytest.mark.parametrize(
    "source, method, n, names",
    [
        (MANUFACTURED, "taylor2", 21, ["T(a)", "T(b)"]),  # measured 1.91, 1.95
        ("neumann-cube", "taylor4", 25, ["T_min(field)", "T_max(field)"]),  # measured 3.80
        ("neumann-cube", "taylor2", 21, ["T_min(field)", "T_max(field)"]),  # measured 2.02
    ],
    ids=["manufactured-taylor2", "neumann-taylor4", "neumann-taylor2"],
)
def test_observed_order_and_effectivity_on_manufactured_solutions(cache, source, method, n, names):
    """The observed order of point values is the scheme's within 0.2, and every estimate in the asymptotic
    range (the field's E2 between levels too) lies within 0.5-3 of the true error."""
    case = from_dict(source) if isinstance(source, dict) else load_case(source)
    study = verify(case.replace(method=method), n=n, time_levels=0, directory=cache)
    qs = by_name(study)
    for name in names:
        q = qs[name]
        assert q["status"] == "converging" and q["asymptotic"], q
        assert abs(q["order"] - study["formal_order"]) < 0.2, (name, q["order"])
    rated = [q for q in study["quantities"] if q["asymptotic"] and q.get("effectivity") is not None]
    assert len(rated) >= len(names)
    for q in rated:
        assert 0.5 <= q["effectivity"] <= 3.0, (q["name"], q["effectivity"])
    # the extrapolated value is nearer the exact one than the finest level (the estimate points the right way)
    for name in names:
        q = qs[name]
        assert abs(q["extrapolated"] - q["exact"]) < abs(q["values"][0] - q["exact"])


def test_a_quadratic_solution_is_exact_at_every_level(cache):
    """taylor2 reproduces the steady block's quadratic: the levels agree to round-off, said as such."""
    study = verify(load_case("steady-block"), n=13, time_levels=0, directory=cache)
    qs = by_name(study)
    assert qs["T(centre)"]["status"] == "exact" and qs["T(centre)"]["error_estimate"] == 0.0
    assert qs["T(centre)"]["values"][0] == pytest.approx(53 / 88, abs=1e-10)
    assert qs["flow(held)"]["values"][0] == pytest.approx(-16 / 11, rel=1e-8)


def test_time_step_study_gives_the_integrators_order(cache):
    """At one spacing, dt, dt/2, dt/4 of the predictor-corrector: the time error's order is 2."""
    study = verify(load_case("neumann-cube", method="taylor2"), n=13, time_levels=3, directory=cache)
    time = study["time"]
    assert [lv["dt"] for lv in time["levels"]] == pytest.approx([study["levels"][0]["dt"] / 4 * 2**i for i in range(3)])
    q = {q["name"]: q for q in time["quantities"]}["T_max(field)"]
    assert q["status"] == "converging" and abs(q["order"] - 2.0) < 0.2, q


def test_an_unstable_level_is_a_result(cache):
    """A fixed dt stable at the coarse levels and not at the finest: no estimate, and the note says why."""
    case = load_case("dirichlet-constant", dt=0.12, t_end=2.4, outputs=(2.4,))  # limits 0.35, 0.17, 0.071
    study = verify(case, n=21, time_levels=0, directory=cache)
    assert study["levels"][0]["status"] == "unstable"
    for q in study["quantities"]:
        if q["status"] != "exact":  # T_min(field) is held at 0 on the faces
            assert q["status"] == "failed" and q["error_estimate"] is None
            assert "n = 21" in q["note"] and "unstable" in q["note"]


@pytest.mark.slow  # 35 s on a loaded 2-core machine; --tol runs by default in test_cli_run_to_tolerance_prints_the_estimate
def test_tolerance_is_met_against_the_exact_solution_near_the_cheapest_cost(cache):
    """--tol on T(a): the run stops with the estimate below the tolerance, its true error is below it too, and
    its cost (particles: one steady solve per level, every level counted) is at most twice that of the
    coarsest level of a sweep whose true error meets it."""
    case = from_dict(MANUFACTURED)
    tol = 3e-4
    out = run_to_tolerance(case, tol=tol, quantity="T(a)", directory=cache)
    assert out["status"] == "met", out["reason"]
    q = out["quantities"][0]
    assert q["error_estimate"] <= tol and q["true_error"] <= tol
    assert q["values"][0] == pytest.approx(q["exact"], abs=tol)
    cheapest = None
    for n in range(15, out["n"] + 1, 2):
        r = run_level(case, n, directory=cache)
        from cpsph.runner.quantities import evaluate

        a = next(x for x in evaluate(r) if x["name"] == "T(a)")
        if abs(a["value"] - a["exact"]) <= tol:
            cheapest = len(r.x)
            break
    assert cheapest is not None
    ratio = out["particle_steps"] / cheapest
    assert ratio <= 2.0, (ratio, out["n"], [lv["n"] for lv in out["levels"]])


def test_tolerance_refuses_what_does_not_fit(cache, memory_available):
    memory_available(2e9)
    out = run_to_tolerance(from_dict(MANUFACTURED), tol=1e-9, quantity="T(a)", directory=cache)
    assert out["status"] == "refused" and "does not fit" in out["reason"]


def cli(*args, timeout=300):
    proc = subprocess.run([sys.executable, "-m", "cpsph", *args], capture_output=True, text=True, timeout=timeout)
    return proc.returncode, proc.stdout, proc.stderr


@pytest.mark.parametrize(
    "args, field",
    [
        (["verify", "steady-block", "--ratio", "1.1"], "--ratio"),
        (["verify", "steady-block", "--n", "6"], "--n"),
        (["verify", "steady-block", "--figure", "../x.pdf"], "--figure"),
        (["run", "steady-block", "--tol", "1e-3", "--quantity", "T(nowhere)"], "--quantity"),
        (["run", "steady-block", "--tol", "-1"], "--tol"),
        (["run", "steady-block", "--quantity", "T(centre)"], "--quantity"),
        (["run", "steady-block", "--tol", "1e-3", "--n", "21"], "--n"),
    ],
)
def test_bad_input_is_one_line(args, field, tmp_path):
    code, out, err = cli(*args)
    assert code == 2, (out, err)
    lines = err.strip().splitlines()
    assert len(lines) == 1 and field in lines[0], err


def test_cli_verify_json_and_figure(tmp_path):
    figure = tmp_path / "study.png"
    code, out, err = cli("verify", "steady-block", "--n", "13", "--time-levels", "0", "--json", "--figure", str(figure))
    assert code == 0, err
    study = json.loads(out.strip().splitlines()[-1])
    assert [lv["n"] for lv in study["levels"]] == [13, 9, 6]
    assert {q["name"] for q in study["quantities"]} >= {"T(centre)", "flow(held)", "flow(cooled)", "E2(field)"}
    assert figure.stat().st_size > 10_000
    code, out, err = cli("verify", "steady-block", "--n", "13", "--time-levels", "0")
    assert code == 0 and "T(centre)" in out and "exact" in out


def test_cli_run_to_tolerance_prints_the_estimate():
    code, out, err = cli("run", "steady-block", "--tol", "1e-6", "--quantity", "T(centre)", "--n-start", "11", "--json")
    assert code == 0, err
    s = json.loads(out.strip().splitlines()[-1])
    assert (
        s["status"] == "met" and s["n"] == 11 and math.isclose(s["quantities"][0]["values"][0], 53 / 88, abs_tol=1e-9)
    )


def test_method_auto_chooses_the_cheapest_scheme(cache):
    """Every scheme runs the same start levels; the predicted cost picks the scheme (taylor4 on the zero-flux
    cube: met at its start levels), and the true error is within the tolerance."""
    case = load_case("neumann-cube")
    out = run_to_tolerance(case, tol=0.01, quantity="T_max(field)", method="auto", directory=cache)
    table = {c["method"]: c for c in out["candidates"]}
    assert set(table) >= {"cpsph", "taylor2", "taylor4"}
    assert out["status"] == "met" and out["method"] == min(table, key=lambda m: table[m]["predicted_particle_steps"])
    assert out["method"] == "taylor4"
    q = out["quantities"][0]
    assert q["true_error"] <= 0.01 and q["error_estimate"] <= 0.01


def test_a_case_given_by_spacing_is_studied_from_the_count_it_gives():
    from cpsph.runner.verify import count_of

    assert count_of(load_case("steady-block", n=None, spacing=0.1)) == 11
    cylinder = load_case("cylinder-mixed")
    assert count_of(cylinder.replace(n=None, spacing=2 * cylinder.domain.radius / 20)) == 21
