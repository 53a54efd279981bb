import textwrap

import pytest

import cpsph
from cpsph.problem.case import CaseError, load_case
from cpsph.discretise.particles import make_particles

SCHEMA_EXAMPLE = """
name = "my-case"
[domain]
shape = "box"
lower = [0.0, 0.0, 0.0]
upper = [1.0, 0.5, 0.75]
[particles]
n = 21
[material]
rho = "1"
c = "2 + sin(z)"
k = "1 + 0.5*x + 0.25*y*z"
[source]
f = "0"
[initial]
T = "exp(-x)"
[boundary.default]
type = "dirichlet"
T = "exp(-x) * exp(-t)"
[boundary.xmin]
type = "neumann"
[exact]
T = "exp(-x - t)"
[run]
method = "cpsph"
dt = 1e-4
t_end = 0.1
outputs = [0.02, 0.1]
"""


def write(tmp_path, text, name="case.toml"):
    path = tmp_path / name
    path.write_text(textwrap.dedent(text))
    return path


def test_builtin_cases_load():
    assert cpsph.builtin_names() == [
        "cylinder-mixed",
        "dirichlet-constant",
        "dirichlet-variable",
        "fgm",
        "neumann-cube",
    ]
    for name in cpsph.builtin_names():
        case = load_case(name)
        assert case.name == name and case.outputs[-1] == case.t_end


def test_schema_example_is_accepted_as_written(tmp_path):
    case = load_case(write(tmp_path, SCHEMA_EXAMPLE))
    assert case.name == "my-case" and case.n == 21 and case.dt == 1e-4 and case.outputs == (0.02, 0.1)
    assert case.boundary["xmin"].type == "neumann" and case.boundary["ymax"].type == "dirichlet"
    p = make_particles(case)
    assert p.N == 21 * 11 * 16 and p.d0 == pytest.approx(0.05)


def test_overrides():
    case = load_case("dirichlet-constant", n=11, t_end=0.1, method="fo-ssph", dt="auto")
    assert (case.n, case.method, case.dt) == (11, "fo-ssph", "auto")
    assert case.outputs == (0.02, 0.1)  # the file's outputs before t_end, and t_end
    assert load_case("dirichlet-constant", spacing=0.1).n is None


@pytest.mark.parametrize(
    "edit, field",
    [
        (("[particles]\nn = 21", "[particles]\nn = 21\nsize = 3"), "particles.size"),
        (('name = "my-case"', 'name = "my-case"\ncolour = "red"'), "colour"),
        (("[boundary.xmin]", "[boundary.front]"), "boundary.front"),
        (('k = "1 + 0.5*x + 0.25*y*z"', 'k = "1 + q"'), "material.k"),
        (('k = "1 + 0.5*x + 0.25*y*z"', 'k = "1 + t"'), "material.k"),
        (('method = "cpsph"', 'method = "fem"'), "run.method"),
        (("t_end = 0.1", "t_end = -1"), "run.t_end"),
        (("n = 21", "n = 3"), "particles.n"),
        (('type = "neumann"', 'type = "robin"'), "boundary.xmin.type"),
        (('shape = "box"', 'shape = "sphere"'), "domain.shape"),
        (("outputs = [0.02, 0.1]", "outputs = [0.02, 0.5]"), "run.outputs"),
        (("dt = 1e-4", 'dt = "fast"'), "run.dt"),
    ],
)
def test_bad_fields_are_named(tmp_path, edit, field):
    text = SCHEMA_EXAMPLE.replace(*edit)
    assert text != SCHEMA_EXAMPLE
    with pytest.raises(CaseError) as err:
        load_case(write(tmp_path, text))
    assert str(err.value).startswith(field), str(err.value)


def test_unknown_key_lists_the_known_ones(tmp_path):
    with pytest.raises(CaseError) as err:
        load_case(write(tmp_path, SCHEMA_EXAMPLE.replace("[particles]\nn = 21", "[particles]\nn = 21\nsize = 3")))
    assert "spacing" in str(err.value) and "h_factor" in str(err.value)


def test_edge_not_whole_number_of_spacings(tmp_path):
    case = load_case(write(tmp_path, SCHEMA_EXAMPLE.replace("upper = [1.0, 0.5, 0.75]", "upper = [1.0, 0.52, 0.75]")))
    with pytest.raises(CaseError, match="edge y"):
        make_particles(case)


def test_nonpositive_k_on_particles(tmp_path):
    case = load_case(write(tmp_path, SCHEMA_EXAMPLE.replace('k = "1 + 0.5*x + 0.25*y*z"', 'k = "0.5 - x"')), n=5)
    with pytest.raises(CaseError, match="material.k"):
        cpsph.run(case)
