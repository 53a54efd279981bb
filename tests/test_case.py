import textwrap

import pytest

import cpsph
from cpsph.discretise.particles import make_particles
from cpsph.errors import CaseError
from cpsph.problem.case import load_case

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
        "steady-block",
        "three-layer-wall",
    ]
    for name in cpsph.builtin_names():
        case = load_case(name)
        assert case.name == name and case.outputs[-1] == case.t_end


def test_schema_example_is_accepted_as_written(tmp_path):
    case = load_case(write(tmp_path, SCHEMA_EXAMPLE))
    assert case.name == "my-case" and case.n == 21 and case.dt == 1e-4 and case.outputs == (0.02, 0.1)
    assert case.face_condition("xmin").type == "neumann" and case.face_condition("ymax").type == "dirichlet"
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


# --- names become file stems; sizes are bounded before anything is allocated ------------------------


@pytest.mark.parametrize(
    "name",
    ["../../escaped", "/tmp/abs", "a/b", "a\\b", "", ".hidden", "..", "a b", "a\nb", "a\x00b", "x" * 101, "café"],
)
def test_bad_names_are_refused(tmp_path, name):
    import json

    text = SCHEMA_EXAMPLE.replace('name = "my-case"', f"name = {json.dumps(name)}")
    with pytest.raises(CaseError) as err:
        load_case(write(tmp_path, text))
    message = str(err.value)
    assert message.startswith("name: must be a word of ASCII letters, digits") and "\n" not in message, message


@pytest.mark.parametrize("name", ["my-case", "fgm-kc0.5", "a", "A_1.2-x", "-x", "x" * 100])
def test_good_names_are_kept(tmp_path, name):
    text = SCHEMA_EXAMPLE.replace('name = "my-case"', f'name = "{name}"')
    assert load_case(write(tmp_path, text)).name == name


def test_name_must_be_a_string_and_override_is_checked(tmp_path):
    with pytest.raises(CaseError, match="^name:"):
        load_case(write(tmp_path, SCHEMA_EXAMPLE.replace('name = "my-case"', "name = 5")))
    with pytest.raises(CaseError, match="^name:"):
        load_case(write(tmp_path, SCHEMA_EXAMPLE), name="../x")
    with pytest.raises(CaseError, match="^name:"):
        load_case("dirichlet-constant").replace(name="a/b")


def test_default_name_is_the_file_stem_as_a_word(tmp_path):
    text = SCHEMA_EXAMPLE.replace('name = "my-case"\n', "")
    assert load_case(write(tmp_path, text, name="my case (2).toml")).name == "my_case__2_"
    assert load_case(write(tmp_path, text, name="..hidden.toml")).name == "hidden"


@pytest.mark.parametrize(
    "edit, field",
    [
        (("n = 21", "n = 10000000000"), "particles.n"),
        (("n = 21", "n = 3000000"), "particles.n"),  # 2.7e19 particles: beyond int64
        (("n = 21", "spacing = 1e-300"), "particles.spacing"),
        (("n = 21", "n = 21\njitter = 0.1\nseed = -1"), "particles.seed"),
        (("n = 21", "n = 21\njitter = 0.1\nseed = 100000000000000000000"), "particles.seed"),
        (("dt = 1e-4", "dt = 1e-300"), "run.dt"),  # 1e299 steps
        (("n = 21", "n = 21\nh_factor = 1" + "0" * 400), "particles.h_factor"),  # an int no float holds
        (("outputs = [0.02, 0.1]", "outputs = [" + ", ".join(["0.05"] * 10001) + "]"), "run.outputs"),
        (("lower = [0.0, 0.0, 0.0]\nupper = [1.0,", "lower = [-1e308, 0.0, 0.0]\nupper = [1e308,"), "domain.upper"),
        (("upper = [1.0, 0.5, 0.75]", "upper = [1e-300, 0.5, 0.75]"), "domain.upper"),
        (('name = "my-case"', 'name = "my-case"\ndescription = [1, 2]'), "description"),
    ],
)
def test_sizes_are_bounded(tmp_path, edit, field):
    text = SCHEMA_EXAMPLE.replace(*edit)
    assert text != SCHEMA_EXAMPLE
    with pytest.raises(CaseError) as err:
        load_case(write(tmp_path, text))
    assert str(err.value).startswith(field + ":") and len(str(err.value)) < 300, str(err.value)


def test_tall_thin_cylinder_is_counted_along_z():
    case = load_case("cylinder-mixed")
    with pytest.raises(CaseError, match="particles.n: gives .* particles along z"):
        case.replace(domain=case.domain.__class__(radius=1e-6, z=(0.0, 1e6)))


def test_many_steps_are_allowed():
    assert load_case("dirichlet-constant", t_end=1e11, dt=1e-4).dt == 1e-4  # 1e15 steps: the user may interrupt


def test_bad_overrides_give_case_errors():
    with pytest.raises(CaseError, match="^run.t_end:"):
        load_case("dirichlet-constant", t_end="soon")
    with pytest.raises(CaseError, match="^run.outputs: at most"):
        load_case("dirichlet-constant", outputs=tuple(range(1, 10**5)))
    with pytest.raises(CaseError, match="^run.outputs:"):
        load_case("dirichlet-constant", outputs=5)


@pytest.mark.parametrize(
    "text",
    [
        "x = " + "[" * 10000 + "]" * 10000,  # tomllib recurses
        "x = " + "[" * 20 + "]" * 20,  # parsed, then refused
        "x = " + "{a = " * 10000 + "1" + "}" * 10000,
        "[" + ".".join(["a"] * 10000) + "]",
        "[boundary.default" + ".a" * 5000 + "]",
        "n = " + "9" * 5000,  # int() refuses 4300 digits
    ],
    ids=["array", "array-20", "inline-table", "dotted-table", "dotted-boundary", "huge-int"],
)
def test_deep_or_huge_toml_is_malformed(tmp_path, text):
    path = write(tmp_path, text + "\n")
    with pytest.raises(CaseError) as err:
        load_case(path)
    assert err.value.field == str(path) and err.value.reason.startswith("malformed TOML"), str(err.value)
    assert "\n" not in str(err.value)


def test_case_file_size_is_limited(tmp_path):
    from cpsph.problem.case import MAX_FILE_BYTES

    path = write(tmp_path, SCHEMA_EXAMPLE + "#" * MAX_FILE_BYTES)
    with pytest.raises(CaseError, match=f"larger than {MAX_FILE_BYTES} bytes"):
        load_case(path)


def test_unreadable_paths_are_case_errors(tmp_path):
    for name in [tmp_path, tmp_path / "missing.toml", "a\x00b.toml", "x" * 5000 + ".toml"]:
        with pytest.raises(CaseError, match="^case: cannot read"):
            load_case(name)


def test_hostile_keys_are_quoted_on_one_line(tmp_path):
    for text in ['"a\\nb" = 1\n' + SCHEMA_EXAMPLE, SCHEMA_EXAMPLE + '[boundary."x\\ny"]\nT = "0"\n']:
        with pytest.raises(CaseError) as err:
            load_case(write(tmp_path, text))
        assert "\n" not in str(err.value) and "\\n" in str(err.value)
