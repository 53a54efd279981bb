"""The logical part of the expression language: comparisons, and/or/not, min/max, where / if-else, the
normal nx, ny, nz, parse_condition and Expr.test / Expr.fn_at (fast: no solver)."""

import numpy as np
import pytest

from cpsph.problem.expr import ExprError, allowed_names, parse, parse_condition

BOUNDARY = ("x", "y", "z", "t", "nx", "ny", "nz")
X = np.array([-1.0, 0.2, 0.5, 0.7, 3.0])
Y = np.array([2.0, -0.5, 0.25, 1.0, 0.0])


@pytest.mark.parametrize(
    "text, expected",
    [
        ("where(x < 0.5, 1, 100)", np.where(X < 0.5, 1.0, 100.0)),
        ("1 if x < 0.5 else 100", np.where(X < 0.5, 1.0, 100.0)),
        ("where(x <= 0.5, x, -x)", np.where(X <= 0.5, X, -X)),
        ("where(0 < x < 1, x * y, 7)", np.where((X > 0) & (X < 1), X * Y, 7.0)),
        ("max(0, sin(x))", np.maximum(0.0, np.sin(X))),
        ("min(x, y, 0.4)", np.minimum(np.minimum(X, Y), 0.4)),
        ("max(x, y) + min(x, y)", X + Y),
        ("2 + where(x > 0 and y > 0, 1, 0)", 2.0 + ((X > 0) & (Y > 0))),
        ("where(x > 0 or not y >= 1, 3, 4)", np.where((X > 0) | ~(Y >= 1), 3.0, 4.0)),
        ("where(x == 0.5, 1, 0) + where(x != 0.5, 10, 0)", np.where(X == 0.5, 1.0, 10.0)),
        ("where(x < 0, -1, where(x < 1, 0, 1))", np.select([X < 0, X < 1], [-1.0, 0.0], 1.0)),
        ("where(max(x, y) < 1, x, y)", np.where(np.maximum(X, Y) < 1, X, Y)),
        ("where(1 < 2, x, y)", X),  # a condition that sympy decides: the branch itself
        ("where(x < 1, 5, 5)", np.full(5, 5.0)),
    ],
)
def test_numeric_constructs_evaluate(text, expected):
    e = parse(text)
    got = e.fn(X, Y)
    assert got.shape == X.shape and got.dtype == float
    np.testing.assert_allclose(got, expected, rtol=1e-14)
    np.testing.assert_allclose(e.fn_at({"x": X, "y": Y}), expected, rtol=1e-14)  # the same by name


def test_scalars_and_broadcasting():
    e = parse("where(x < 0.5, 1, 100)")
    assert e.fn(0.25).shape == () and float(e.fn(0.25)) == 1.0
    np.testing.assert_array_equal(e.fn(np.array([[0.0], [1.0]]), np.zeros(3)), [[1.0] * 3, [100.0] * 3])
    assert parse("where(x < 1, 5, 5)").is_constant  # sympy folds equal branches


@pytest.mark.parametrize(
    "text, expected",
    [
        ("z < 1.0", lambda z, nx, ny, nz: z < 1.0),
        ("0 < z < 1 and nx > 0.5", lambda z, nx, ny, nz: (z > 0) & (z < 1) & (nx > 0.5)),
        ("nz >= 0.9 or ny <= -0.9", lambda z, nx, ny, nz: (nz >= 0.9) | (ny <= -0.9)),
        ("not (nx == 1)", lambda z, nx, ny, nz: nx != 1),
        ("where(z < 1, nx > 0, nx < 0)", lambda z, nx, ny, nz: np.where(z < 1, nx > 0, nx < 0)),
        ("abs(nx) > 0.5 and z * nz != 0", lambda z, nx, ny, nz: (np.abs(nx) > 0.5) & (z * nz != 0)),
        ("1 < 2", lambda z, nx, ny, nz: np.ones_like(z, dtype=bool)),
        ("2 < 1", lambda z, nx, ny, nz: np.zeros_like(z, dtype=bool)),
    ],
)
def test_conditions_with_normals(text, expected):
    rng = np.random.default_rng(0)
    z = rng.uniform(-1, 2, 50)
    n = rng.normal(size=(3, 50))
    n[:, :5] = np.array([[1, 0, 0], [0, -1, 0], [0, 0, 1], [-1, 0, 0], [0, 0, -1]]).T  # exact faces: ==, != bite
    n /= np.linalg.norm(n, axis=0)
    c = parse_condition(text, BOUNDARY)
    assert c.is_condition
    got = c.test({"z": z, "nx": n[0], "ny": n[1], "nz": n[2]})
    assert got.dtype == bool and got.shape == (50,)
    np.testing.assert_array_equal(got, expected(z, *n))


def test_condition_missing_values_are_zero_and_broadcast():
    c = parse_condition("nx > 0.5 or x < 0", BOUNDARY)
    np.testing.assert_array_equal(c.test({"nx": np.array([1.0, 0.0])}), [True, False])  # x = 0
    got = c.test({"nx": np.array([[1.0], [0.0]]), "x": np.array([-1.0, 1.0, 2.0])})
    np.testing.assert_array_equal(got, [[True] * 3, [True, False, False]])
    assert c.test({}).shape == () and not c.test({"x": 1.0})
    with pytest.raises(ExprError, match="unknown variable 'w'"):
        c.test({"w": 1.0})


def test_numeric_expression_in_normals():
    e = parse("1 if z < 1 and nx > 0.5 else 0", BOUNDARY)
    assert e.uses_normal and not e.is_condition
    np.testing.assert_array_equal(
        e.fn_at({"z": np.array([0.5, 0.5, 2.0]), "nx": np.array([1.0, 0.0, 1.0])}), [1.0, 0.0, 0.0]
    )
    q = parse("10 * nx + 20 * ny + 30 * nz + t", BOUNDARY)
    np.testing.assert_allclose(q.fn_at({"nx": 1.0, "nz": np.array([0.5, -0.5]), "t": 2.0}), [27.0, -3.0])
    with pytest.raises(ExprError, match="fn_at"):
        q.fn(0.0)  # the four-argument fast path has no normal
    assert not parse("x + 1", BOUNDARY).uses_normal


@pytest.mark.parametrize("name", ["nx", "ny", "nz"])
def test_normals_need_to_be_allowed(name):
    with pytest.raises(ExprError, match=f"offending token '{name}'"):
        parse(f"1 + {name}")
    with pytest.raises(ExprError, match=f"'{name}'"):
        parse_condition(f"{name} > 0", ("x", "y", "z", "t"))
    with pytest.raises(ExprError, match=f"'{name}'"):
        parse_condition(f"z < 1 and {name} > 0", ("x", "y", "z"))
    parse_condition(f"{name} > 0", ("x", "y", "z", name))  # allowed one by one


@pytest.mark.parametrize("text", ["x < 1", "0 < x < 1", "x > 0 and y > 0", "not x > 1", "where(x < 1, y < 0, y > 0)"])
def test_condition_where_a_number_is_expected(text):
    with pytest.raises(ExprError, match=r"is a condition where a number is expected; write where\(cond, a, b\)"):
        parse(text)


@pytest.mark.parametrize("text", ["x + 1", "0.5", 3, "where(x < 1, 1, 0)", "max(x, nx)", "sin(z)"])
def test_number_where_a_condition_is_expected(text):
    with pytest.raises(ExprError, match=r"is not a condition; write a comparison such as 'z < 1.0'"):
        parse_condition(text, BOUNDARY)
    with pytest.raises(ExprError, match="not a condition"):
        parse(str(text), BOUNDARY).test({})


@pytest.mark.parametrize(
    "text, says",
    [
        ("(x < 1) + 2", "condition 'x < 1' used as a number; write where(cond, a, b)"),
        ("sin(x < 1)", "used as a number"),
        ("max(x, y < 1)", "used as a number"),
        ("-(x < 1)", "used as a number"),
        ("(x < 1) < 2", "used as a number"),
        ("x and y < 1", "'x' is not a condition"),
        ("not x", "'x' is not a condition"),
        ("where(x, 1, 2)", "'x' is not a condition in 'where(x, 1, 2)'"),
        ("x if y else z", "'y' is not a condition in 'x if y else z'"),
        ("where(x < 1, 1, y < 1)", "must both be numbers or both conditions"),
        ("where(x < 1, 1)", "takes exactly three arguments"),
        ("where(x < 1, 1, 2, 3)", "takes exactly three arguments"),
        ("min(x)", "takes 2 to 6 arguments"),
        ("max(x, y, x, y, x, y, x)", "takes 2 to 6 arguments"),
        ("max(x, max(y, max(z, max(x, max(y, 1)))))", "too many min/max arguments"),
        ("x in y", "offending token 'in'"),
        ("x is y", "offending token 'is'"),
        ("x < log(0)", "not finite"),
        ("log(-1) == 0", "not real"),
        ("where(1 < 0, 1/0, x)", "not finite"),  # a branch that sympy drops is still checked
        ("max(1, 10**400)", "beyond floating-point range"),
        ("where(where(x < 1, x, y) < 0.5, 1, 0)", "compares a conditional value"),
        ("True", "offending token True"),
        ("where", "offending token 'where'"),
        ("max", "offending token 'max'"),
    ],
)
def test_misuse_gives_one_line(text, says):
    with pytest.raises(ExprError) as err:
        (parse_condition if text in ("x and y < 1", "not x", "x in y", "x is y", "log(-1) == 0") else parse)(text)
    message = str(err.value)
    assert says in message and "\n" not in message and len(message) < 300, message


def test_fuzzed_combinations_parse_or_give_one_line():
    rng = np.random.default_rng(1)
    pieces = ["x", "nx", "0.5", "1", "<", ">=", "==", "and", "or", "not", "where(", "max(", "min(", ",", ")", "(",
              " if ", " else ", "+", "-", "*"]  # fmt: skip
    for _ in range(300):
        text = " ".join(rng.choice(pieces, size=rng.integers(1, 12)))
        for fn in (parse, parse_condition):
            try:
                e = fn(text, ("x", "nx"))
            except ExprError as exc:
                assert "\n" not in str(exc)
                continue
            if e.is_condition:
                assert e.test({"x": X, "nx": Y}).dtype == bool
            else:
                assert e.fn_at({"x": X, "nx": Y}).shape == X.shape


def test_derivatives_of_piecewise_min_max():
    k = parse("where(x < 0.5, x**2, 3*x)")
    dk = k.diff("x")
    np.testing.assert_allclose(dk.fn(X), np.where(X < 0.5, 2 * X, 3.0))
    assert k.diff("y").is_constant and float(k.diff("y").fn(0.0)) == 0.0
    step = parse("where(x < 0.5, 1, 100)")  # a piecewise constant k: no convection term (the jump is not seen)
    assert step.diff("x").is_constant and float(step.diff("x").fn(0.3)) == 0.0
    clip = parse("max(0, sin(x))").diff("x")
    xs = np.array([0.5, 2.0, 4.0, 5.0])  # away from the kinks
    np.testing.assert_allclose(clip.fn(xs), np.where(np.sin(xs) > 0, np.cos(xs), 0.0), atol=1e-15)
    m = parse("min(x * y, 1)").diff("y")
    np.testing.assert_allclose(m.fn(np.array([0.5, 2.0]), np.array([1.0, 1.0])), [0.5, 0.0])
    t = parse("where(0 < z < 1, exp(2*z), 0)").diff("z")
    np.testing.assert_allclose(t.fn(0.0, 0.0, np.array([0.5, 2.0])), [2 * np.exp(1.0), 0.0])
    with pytest.raises(ExprError, match="no derivative"):
        parse_condition("x < 1").diff("x")


def test_new_names_are_listed_in_rejections():
    assert all(n in allowed_names() for n in ("min", "max", "where"))
    assert "nx" in allowed_names(BOUNDARY) and "nx" not in allowed_names()
    with pytest.raises(ExprError) as err:
        parse("foo")
    message = str(err.value)
    for token in ("min", "max", "where", "<=", "!=", "and", "or", "not", "if"):
        assert token in message, token


@pytest.mark.parametrize(
    "text",
    [
        "x.real < 1",
        "().__class__ < 1",
        "x[0] < 1",
        "(lambda: 1)() < 2",
        "[a for a in (1,)] == 1",
        "{a: 1 for a in (1,)}",
        "max(x, y, key=abs)",
        "min(*(x, y))",
        "where(*(x < 1, 1, 2))",
        "where(cond=x < 1, a=1, b=2)",
        "sin(x=1)",
        "max(**{})",
        "__import__('os').system('true') if x < 1 else 0",
        "where(x < 1, open('f'), 0)",
        "x if (y := 1) else z",
        "x < 1 if x else 0",
        "~(x < 1)",
        "(x < 1) & (y < 1)",
        "(x < 1) | (y < 1)",
        "x < 'a'",
        "x < None",
        "x < ...",
        "x < f'{x}'",
        "await x",
        "(yield x)",
    ],
)
def test_no_code_runs(text, tmp_path, monkeypatch):
    monkeypatch.chdir(tmp_path)
    for fn in (parse, parse_condition):
        with pytest.raises(ExprError) as err:
            fn(text)
        assert "\n" not in str(err.value)
    assert not list(tmp_path.iterdir())


def test_unknown_caller_variable_is_a_programming_error():
    with pytest.raises(ValueError, match="unknown variable 'w'"):
        parse("x", ("x", "w"))


def test_fn_fast_path_is_unchanged():
    e = parse("1 + 0.5*x + 0.25*y*z")
    x = np.linspace(0, 1, 7)
    np.testing.assert_allclose(e.fn(x, 0.5, 0.25), 1 + 0.5 * x + 0.25 * 0.5 * 0.25)
    np.testing.assert_allclose(e.fn_at({"x": x, "y": 0.5, "z": 0.25}), e.fn(x, 0.5, 0.25))
    assert not e.is_condition and not e.uses_normal
