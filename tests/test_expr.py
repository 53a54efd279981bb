import numpy as np
import pytest

from cpsph.problem.expr import ExprError, parse


@pytest.mark.parametrize(
    "text, value",
    [
        ("1 + 0.5*x + 0.25*y*z", 1 + 0.5 * 0.3 + 0.25 * 0.5 * 0.7),
        ("2 + sin(z)", 2 + np.sin(0.7)),
        ("exp(-x) * cosh(y) / sqrt(z)", np.exp(-0.3) * np.cosh(0.5) / np.sqrt(0.7)),
        ("pi * e - abs(-x) ** 2 + log(z) - tan(y) + tanh(x) + sinh(z) - cos(t)", None),
        ("-(x)", -0.3),
        (3, 3.0),
        ("1e-3", 1e-3),
    ],
)
def test_evaluates(text, value):
    e = parse(text)
    got = e.fn(np.array([0.3]), 0.5, 0.7, 0.2)
    if value is None:
        value = np.pi * np.e - 0.09 + np.log(0.7) - np.tan(0.5) + np.tanh(0.3) + np.sinh(0.7) - np.cos(0.2)
    np.testing.assert_allclose(got, value, rtol=1e-14)


@pytest.mark.parametrize(
    "text, token",
    [
        ("__import__('os').system('true')", "__import__"),
        ("x.real", "x.real"),
        ("foo + 1", "foo"),
        ("x ^ 2", "^"),
        ("x % 2", "%"),
        ("[1, 2]", "[1, 2]"),
        ("'a'", "a"),
        ("x if y else z", "x if y else z"),
        ("lambda: 1", "lambda"),
        ("gamma(x)", "gamma"),
    ],
)
def test_rejects_with_offending_token(text, token):
    with pytest.raises(ExprError) as err:
        parse(text)
    assert token in str(err.value)
    if "allowed names" in str(err.value):
        assert "sin" in str(err.value) and "x" in str(err.value)


@pytest.mark.parametrize(
    "text",
    ["", "1 +", "sin(x, y)", "1/0", "log(0)", "x ** 10000", "-" * 500 + "x", "sin(" * 100 + "x" + ")" * 100, True],
)
def test_rejects_malformed(text):
    with pytest.raises(ExprError):
        parse(text)


def test_variables_are_restricted():
    with pytest.raises(ExprError, match="'t'"):
        parse("x + t", variables=("x", "y", "z"))


def test_exact_derivative_and_constants():
    k = parse("5*exp(3*z)")
    assert not k.is_constant and k.variables == {"z"}
    np.testing.assert_allclose(k.diff("z").fn(0.0, 0.0, 0.4), 15 * np.exp(1.2))
    assert k.diff("x").is_constant
    assert parse("0.1").is_constant
    assert parse("x").fn(np.arange(3.0)).shape == (3,)
    assert parse("2").fn(np.zeros(4)).shape == (4,)


def test_redundant_parentheses_are_fine():
    assert parse("(" * 200 + "x" + ")" * 200).variables == {"x"}


@pytest.mark.parametrize(
    "text, says",
    [
        ("(" * 10000 + "x" + ")" * 10000, "longer than 2000 characters"),
        ("-" * 100000 + "x", "longer than 2000 characters"),
        ("x+" * 5_000_000 + "x", "longer than 2000 characters"),  # 10 MB
        ("(" * 900 + "x" + ")" * 900, "too many nested parentheses"),  # ast.parse's own limit
        ("-" * 1999 + "x", "nested deeper than 60 levels"),
        ("x." + "a." * 600 + "a", "nested too deeply"),  # ast.unparse of the token recurses
        ("((10**1000)**1000)**1000", "beyond floating-point range"),  # would compute a billion digits
        ("(999**999)*(999**999)", "beyond floating-point range"),
        ("1e308*10", "beyond floating-point range"),
        (10**400, "beyond floating-point range"),
        ("log(-1)", "is not real"),
        ("x*(-8)**(1/3)", "is not real"),
        ("x\x00", "null bytes"),
    ],
    ids=lambda v: None if len(str(v)) < 30 else str(v)[:12],
)
def test_hostile_expressions_give_one_short_line(text, says):
    with pytest.raises(ExprError) as err:
        parse(text)
    message = str(err.value)
    assert says in message and "\n" not in message and len(message) < 300, message


def test_syntax_warnings_stay_off_stderr(capfd):
    with pytest.raises(ExprError):
        parse("1if x else 2")  # ast.parse warns "invalid decimal literal" before it refuses
    assert capfd.readouterr().err == ""


def test_big_numbers_evaluate_with_numpy():
    assert np.isfinite(parse("sin(10**30) + x").fn(np.array([0.5]))).all()  # no int64 overflow, no object array
    np.testing.assert_allclose(parse("10**30 * x").fn(np.array([0.5])), 5e29)
    assert np.isinf(parse("exp(10**300)").fn(0.0))
    assert parse("(1/3)**600").fn(0.0) == pytest.approx(3.0**-600)


def test_deep_derivative_is_not_simplified_forever():
    import time

    t0 = time.perf_counter()
    k = parse("2 + " + "sin(" * 20 + "x" + ")" * 20)
    d = k.diff("x")
    assert time.perf_counter() - t0 < 20  # sympy.simplify took minutes on this
    assert np.isfinite(d.fn(0.3))
    assert parse("5*exp(3*z)").diff("z").text == "d(5*exp(3*z))/dz"
