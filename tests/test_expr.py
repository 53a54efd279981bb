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
