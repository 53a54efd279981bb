"""The quantities of interest (docs/cases.md, "[report]"): the table read and refused in one line, kept out of
the fingerprint, the interpolation at points exact for polynomials of its degree and converging at one order
more, and the quantities of runs against exact solutions (point values at the scheme's order, flows equal to
the boundary report's, a curved part)."""

import json
import math
import subprocess
import sys

import numpy as np
import pytest
from test_geometry import BRACKET

from cpsph.discretise.interpolate import at_points, exponents, reach_ok
from cpsph.errors import CaseError
from cpsph.problem.case import dump_summary, fingerprint, from_dict, load_case
from cpsph.problem.quantities import Report
from cpsph.runner.quantities import default_report, evaluate
from cpsph.runner.solver import run

CPSPH = [sys.executable, "-m", "cpsph"]
CUBE = {
    "domain": {"shape": "box", "lower": [0, 0, 0], "upper": [1, 1, 1]},
    "particles": {"n": 11},
    "material": {"k": "0.1"},
    "initial": {"T": "sin(pi*x) + sin(pi*y) + sin(pi*z)"},
    "boundary": {"default": {"type": "dirichlet", "T": "(sin(pi*x) + sin(pi*y) + sin(pi*z)) * exp(-0.1*pi**2*t)"}},
    "exact": {"T": "(sin(pi*x) + sin(pi*y) + sin(pi*z)) * exp(-0.1*pi**2*t)"},
    "run": {"t_end": 0.1, "outputs": [0.05, 0.1]},
}


def with_report(report, doc=CUBE):
    return from_dict({**doc, "report": report})


# ------------------------------------------------------------------------------------- the table


def test_the_report_is_parsed_in_the_files_order():
    case = with_report(
        {
            "points": {"centre": [0.5, 0.5, 0.5], "hot": [0.1, 0.2, 0.3]},
            "lines": {"diagonal": {"from": [0, 0, 0], "to": [1, 1, 1], "points": 21}},
            "flows": ["default"],
            "extremes": ["field", "default"],
            "averages": ["default"],
            "time": 0.05,
        }
    )
    r = case.report
    assert r.points == (("centre", (0.5, 0.5, 0.5)), ("hot", (0.1, 0.2, 0.3)))
    assert r.lines == (("diagonal", (0.0, 0.0, 0.0), (1.0, 1.0, 1.0), 21),)
    assert (r.flows, r.extremes, r.averages, r.time) == (("default",), ("field", "default"), ("default",), 0.05)
    assert dump_summary(case)["report"]["points"]["hot"] == [0.1, 0.2, 0.3]
    assert "report" not in dump_summary(from_dict(CUBE))


def test_the_report_does_not_change_the_fingerprint():
    plain = from_dict(CUBE)
    reported = with_report({"points": {"c": [0.5, 0.5, 0.5]}, "flows": ["default"], "time": 0.1})
    assert fingerprint(plain) == fingerprint(reported)
    assert load_case("dirichlet-constant").report is not None  # a built-in with a [report]: its fingerprint is
    assert fingerprint(load_case("dirichlet-constant")) == "9055d1b298d0bcfbdd7d02a1"  # the one before [report]


@pytest.mark.parametrize(
    "report,field,says",
    [
        ({"points": {"hot": [0.1, 0.2, 1.3]}}, "report.points.hot", "inside the domain's bounding box"),
        ({"points": {"hot": [0.1, 0.2]}}, "report.points.hot", "3 numbers"),
        ({"points": {"hot": [0.1, "a", 0.3]}}, "report.points.hot", "3 numbers"),
        ({"points": {".hidden": [0.1, 0.2, 0.3]}}, "report.points", "a name must be"),
        ({"points": [0.1, 0.2, 0.3]}, "report.points", "table of named points"),
        ({"points": {f"p{i}": [0.5, 0.5, 0.5] for i in range(1001)}}, "report.points", "at most 1000"),
        ({"lines": {"d": {"from": [0, 0, 0], "to": [1, 1, 1], "points": 1}}}, "report.lines.d.points", "from 2"),
        ({"lines": {"d": {"from": [0, 0, 0], "points": 5}}}, "report.lines.d.to", "a line needs"),
        ({"lines": {"d": {"from": [0, 0, 0], "to": [0, 0, 0], "points": 5}}}, "report.lines.d.to", "must differ"),
        ({"lines": {"d": {"from": [0, 0, 0], "to": [1, 1, 1], "points": 5, "by": 1}}}, "report.lines.d.by", "unknown"),
        (
            {"lines": {f"l{i}": {"from": [0, 0, 0], "to": [1, 1, 1], "points": 3000} for i in range(4)}},
            "report.lines.l3.points",
            "at most 10000",
        ),
        ({"flows": ["xmin"]}, "report.flows", "accepted (boundary regions): default"),
        ({"flows": "default", "extremes": ["fields"]}, "report.extremes", "default, field"),
        ({"averages": ["steel"]}, "report.averages", "accepted (materials, regions): default"),
        ({"time": 0.07}, "report.time", "not an output time; run.outputs: 0.05, 0.1"),
        ({"time": -1}, "report.time", "must be > 0"),
        ({"bogus": 1}, "report.bogus", "unknown key; known keys of [report]"),
    ],
)
def test_bad_reports_are_one_line_naming_the_field(report, field, says):
    with pytest.raises(CaseError) as info:
        with_report(report)
    message = str(info.value)
    assert message.startswith(field + ":") and says in message and "\n" not in message, message


def test_a_changed_t_end_keeps_a_report_time_only_among_the_outputs():
    case = with_report({"time": 0.05})
    assert case.replace(t_end=0.2, outputs=(0.05, 0.2)).report.time == 0.05
    with pytest.raises(CaseError, match="report.time"):
        case.replace(outputs=(0.1,))


@pytest.mark.parametrize(
    "text,field",
    [
        ("[report]\npoints = { hot = [0.1, 0.2, 7.0] }\n", "report.points.hot"),
        ('[report]\nflows = ["hole"]\n', "report.flows"),
        ("[report]\ntime = 0.3\n", "report.time"),
    ],
)
def test_bad_reports_on_the_command_line_exit_2_with_one_line(tmp_path, text, field):
    path = tmp_path / "case.toml"
    path.write_text('name = "cube"\n[boundary.default]\ntype = "neumann"\n[run]\nt_end = 0.1\n' + text)
    proc = subprocess.run([*CPSPH, "run", str(path)], capture_output=True, text=True, timeout=120)
    assert proc.returncode == 2, proc.stderr
    lines = proc.stderr.strip().splitlines()
    assert len(lines) == 1 and lines[0].startswith(f"cpsph: error: {field}:"), proc.stderr
    assert "Traceback" not in proc.stderr


# ------------------------------------------------------------------------------------- interpolation


def lattice(n, jitter=0.0, seed=0):
    g = np.linspace(0.0, 1.0, n)
    x = np.stack(np.meshgrid(g, g, g, indexing="ij"), axis=-1).reshape(-1, 3)
    d0 = g[1] - g[0]
    if jitter:
        x = x + np.random.default_rng(seed).uniform(-jitter, jitter, x.shape) * d0
    return x, d0


def polynomial(x, degree, seed=1):
    """A polynomial of total degree ``degree`` with every monomial present."""
    e = exponents(degree)
    c = np.random.default_rng(seed).uniform(-1, 1, len(e))
    return np.prod(x[:, None, :] ** e[None], axis=2) @ c


@pytest.mark.parametrize("degree", [3, 4])
@pytest.mark.parametrize("jitter", [0.0, 0.3])
def test_at_points_reproduces_polynomials_of_its_degree(degree, jitter):
    """Exact (to round-off) for a polynomial of the degree at random points of the box, the faces' and corners'
    neighbourhoods included (there the fit takes more neighbours: a face leaves three layers in 2.5 per
    monomial), on a lattice and on a jittered set."""
    x, d0 = lattice(11, jitter)
    points = np.random.default_rng(2).uniform(0, 1, (400, 3))
    points[:8] = [
        [0, 0, 0],
        [1, 1, 1],
        [1, 0, 0],
        [0, 1, 0.5],
        [0.5, 0.5, 0],
        [1e-3, 0.999, 0.5],
        [0.5] * 3,
        [0.05] * 3,
    ]
    error = np.abs(at_points(x, polynomial(x, degree), points, d0, degree=degree) - polynomial(points, degree))
    assert error.max() < 1e-10


def test_at_points_at_a_particle_takes_its_value_and_takes_several_fields():
    x, d0 = lattice(9, 0.2)
    values = np.random.default_rng(0).uniform(size=len(x))  # no polynomial: only the coincident rule gives it back
    assert np.array_equal(at_points(x, values, x[:30], d0), values[:30])
    two = np.stack([polynomial(x, 3), polynomial(x, 2, seed=5)], axis=1)
    points = np.random.default_rng(3).uniform(0, 1, (50, 3))
    both = at_points(x, two, points, d0)
    assert both.shape == (50, 2)
    assert np.abs(both[:, 1] - polynomial(points, 2, seed=5)).max() < 1e-10


@pytest.mark.parametrize("degree", [3, 4])
def test_at_points_converges_at_one_order_above_its_degree(degree):
    f = lambda p: np.sin(p[:, 0] + 2 * p[:, 1]) * np.exp(p[:, 2])  # noqa: E731
    points = np.random.default_rng(4).uniform(0, 1, (300, 3))
    errors, spacings = [], []
    for n in (9, 17):
        x, d0 = lattice(n)
        errors.append(np.abs(at_points(x, f(x), points, d0, degree=degree) - f(points)).max())
        spacings.append(d0)
    order = math.log(errors[0] / errors[1]) / math.log(spacings[0] / spacings[1])
    assert order > degree + 1 - 0.3, (errors, order)


def test_reach_ok_refuses_points_away_from_the_particles():
    x, d0 = lattice(11)
    assert reach_ok(x, [[0.5, 0.5, 0.5], [1.0 + 1.4 * d0, 0.5, 0.5], [1.0 + 1.6 * d0, 0.5, 0.5]], d0).tolist() == [
        True,
        True,
        False,
    ]


# ------------------------------------------------------------------------------------- evaluation


@pytest.fixture(scope="module")
def cube_runs():
    report = {
        "points": {"centre": [0.5, 0.5, 0.5], "off": [0.23, 0.61, 0.77]},
        "lines": {"diagonal": {"from": [0, 0, 0], "to": [1, 1, 1], "points": 11}},
        "flows": ["default"],
        "extremes": ["default", "field"],
        "averages": ["default"],
    }
    case = with_report(report)
    return {n: run(case.replace(n=n)) for n in (11, 21)}


def test_point_values_converge_at_the_schemes_order(cube_runs):
    errors = {}
    for n, r in cube_runs.items():
        q = {q["name"]: q for q in evaluate(r)}
        assert q["T(centre)"]["t"] == 0.1 and q["T(centre)"]["unit"] == "K"
        errors[n] = [abs(q[name]["value"] - q[name]["exact"]) for name in ("T(centre)", "T(off)")]
        line = q["profile(diagonal)"]
        assert len(line["value"]) == len(line["exact"]) == len(line["s"]) == 11
        assert line["s"][-1] == pytest.approx(math.sqrt(3)) and line["x"][5] == pytest.approx([0.5] * 3)
        assert line["value"][5] == pytest.approx(q["T(centre)"]["value"], abs=1e-12)
    (centre_11, off_11), (centre_21, off_21) = errors[11], errors[21]
    assert abs(math.log(centre_11 / centre_21) / math.log(2.0) - 2.0) < 0.3, errors  # cpsph: second order
    # off the centre the scheme's own error is pre-asymptotic at n = 11 (at the particles beside (0.23, 0.61,
    # 0.77) its order is 1.70 from n = 11 to 21, 1.93 from 21 to 31): the point's error shrinks, by less
    assert off_11 < 1e-2 and off_11 / off_21 > 2.5, errors


def test_flows_extremes_and_means_are_the_boundary_reports(cube_runs):
    r = cube_runs[11]
    q = {q["name"]: q for q in evaluate(r)}
    last = r.reports[-1]
    (region,) = last["regions"]
    (material,) = last["materials"]
    assert q["flow(default)"]["value"] == region["flow"] and q["flow(default)"]["unit"] == "W"
    assert q["T_min(default)"]["value"] == region["T_min"] and q["T_max(default)"]["value"] == region["T_max"]
    assert q["T_mean(default)"]["value"] == material["T_mean"]  # the material, not the region of the same name
    assert q["T_max(field)"]["value"] == r.fields[-1].max() and q["T_max(field)"]["exact"] == r.exact[-1].max()
    at_first = {q["name"]: q for q in evaluate(r, Report(flows=("default",), time=0.05))}
    assert at_first["flow(default)"]["value"] == r.reports[0]["regions"][0]["flow"]
    assert json.loads(json.dumps(evaluate(r))) == evaluate(r)  # JSON-ready


def test_the_default_set_without_a_report(cube_runs):
    r = cube_runs[11]
    assert default_report(r) == Report(flows=("default",), extremes=("default", "field"), averages=("default",))
    plain = run(from_dict(CUBE))
    names = [q["name"] for q in evaluate(plain)]
    assert names == ["flow(default)", "T_min(default)", "T_max(default)", "T_min(field)", "T_max(field)",
                     "T_mean(default)"]  # fmt: skip


LINEAR = "1 + 2*x - y + 3*z"


def test_a_curved_part_a_point_a_region_extreme_and_a_point_outside():
    """The bracket (a union with a bolt hole) with a linear field, a steady state of every scheme: the point
    value is exact, the hole's extreme is the largest of the held values there."""
    boundary = {"hole": {"faces": ["hole"], "type": "dirichlet", "T": LINEAR}, "default": {"type": "dirichlet",
                "T": LINEAR}}  # fmt: skip
    doc = {"domain": BRACKET, "particles": {"n": 11}, "boundary": boundary, "initial": {"T": LINEAR},
           "exact": {"T": LINEAR}, "run": {"method": "taylor2", "t_end": 0.002, "dt": 0.001},
           "report": {"points": {"foot": [0.85, 0.3, 0.1], "web": [0.1, 0.3, 0.7]}, "extremes": ["hole"]}}  # fmt: skip
    r = run(from_dict(doc))
    q = {q["name"]: q for q in evaluate(r)}
    for name, (x, y, z) in (("foot", (0.85, 0.3, 0.1)), ("web", (0.1, 0.3, 0.7))):
        assert q[f"T({name})"]["value"] == pytest.approx(1 + 2 * x - y + 3 * z, abs=1e-9)
        assert q[f"T({name})"]["exact"] == pytest.approx(1 + 2 * x - y + 3 * z, abs=1e-12)
    on_hole = np.abs(np.hypot(r.x[:, 0] - 0.6, r.x[:, 1] - 0.3) - 0.15) < 1e-3  # a polygon; its edges included
    held = r.exact[-1][on_hole]
    assert q["T_max(hole)"]["value"] == pytest.approx(held.max(), abs=1e-9)
    assert q["T_max(hole)"]["value"] <= 2.5 + 0.15 * math.sqrt(5) + 1e-9  # the field's largest on the hole
    doc["report"] = {"points": {"above": [0.8, 0.3, 0.8]}}  # in the bounding box, above the foot
    with pytest.raises(CaseError, match=r"^report.points.above: \(0.8, 0.3, 0.8\) lies outside the body"):
        evaluate(run(from_dict(doc)))


def test_cpsph_run_reports_the_quantities(tmp_path):
    """steady-block's [report]: its flows are exact (-16/11 W held, 5/11 W cooled), its centre value 53/88."""
    out = tmp_path / "out"
    proc = subprocess.run([*CPSPH, "run", "steady-block", "--n", "11", "--json", "--quiet", "--out", str(out)],
                          capture_output=True, text=True, timeout=300)  # fmt: skip
    assert proc.returncode == 0, proc.stderr
    summary = json.loads(proc.stdout.strip().splitlines()[-1])
    q = {q["name"]: q for q in summary["quantities"]}
    assert list(q) == ["T(centre)", "flow(held)", "flow(cooled)", "T_min(cooled)", "T_max(cooled)"]
    assert q["flow(held)"]["value"] == pytest.approx(-16 / 11, abs=1e-8)
    assert q["flow(cooled)"]["value"] == pytest.approx(5 / 11, abs=1e-8)
    assert q["T(centre)"]["value"] == pytest.approx(53 / 88, abs=1e-8) and q["T(centre)"]["exact"] == pytest.approx(
        53 / 88
    )
    assert json.loads((out / "summary.json").read_text())["quantities"] == summary["quantities"]
    table = subprocess.run([*CPSPH, "run", "steady-block", "--n", "11", "--quiet"], capture_output=True, text=True,
                           timeout=300).stdout  # fmt: skip
    assert "quantities at t = 1:" in table and "flow(held)" in table and "T(centre)" in table


def test_a_layered_wall_and_a_cached_result():
    """three-layer-wall's [report]: the insulation's middle temperature exact (each point from its own
    material's particles: the profile kinks at the interfaces), the flows the exact heat loss through the
    strip, and the same quantities from the result as the run cache stores it."""
    from cpsph.runner.result import decode, encode

    case = load_case("three-layer-wall")
    r = run(case)
    q = {q["name"]: q for q in evaluate(r)}
    R = 0.05 + 0.10 / 1.0 + 0.05 / 0.04 + 0.15 / 0.7 + 1 / 5
    assert q["T(insulation-middle)"]["value"] == pytest.approx(20 * (0.15 + 0.025 / 0.04) / R, abs=1e-9)
    assert q["flow(inside)"]["value"] == pytest.approx(0.0025 * 20 / R, rel=1e-9)
    assert q["flow(outside)"]["value"] == pytest.approx(-0.0025 * 20 / R, rel=1e-9)
    assert evaluate(decode(case, encode(r))) == evaluate(r)
