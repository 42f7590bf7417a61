import numpy as np
import pytest

from solver import ExprError, parse_formula

U = np.linspace(0.0, 1.0, 11)


def test_values_and_exact_derivative():
    f = parse_formula("1.6*cos(5*pi*u)")
    np.testing.assert_allclose(f(U), 1.6 * np.cos(5 * np.pi * U), rtol=0, atol=1e-15)
    np.testing.assert_allclose(f.derivative(U), -8 * np.pi * np.sin(5 * np.pi * U), rtol=1e-14, atol=1e-13)


def test_power_and_caret():
    f = parse_formula("2*u^3 - exp(-u) + sqrt(1+u)")
    np.testing.assert_allclose(f(U), 2 * U**3 - np.exp(-U) + np.sqrt(1 + U), atol=1e-15)
    np.testing.assert_allclose(f.derivative(U), 6 * U**2 + np.exp(-U) + 0.5 / np.sqrt(1 + U), atol=1e-13)


@pytest.mark.parametrize(
    "text, needle",
    [
        ("__import__('os').system('ls')", "not allowed"),
        ("u.real", "not allowed"),
        ("(lambda: 1)()", "not allowed"),
        ("abs(u)", "not allowed"),
        ("x + 1", "unknown name"),
        ("sin(u, 2)", "exactly one"),
        ("1 +", "syntax"),
        ("", "empty"),
        ("log(u - 2)", "not finite"),
        ("'a'", "only numbers"),
        ("u" + "+u" * 300, "longer"),
    ],
)
def test_rejects_with_reason(text, needle):
    with pytest.raises(ExprError, match=needle):
        parse_formula(text)


def test_time_formulas_with_min_and_max():
    # the thesis' Eq. 4.1 in one piece: tau = min(t, Ts) spins up, then the rate is constant
    from solver._expr import parse_formula

    f = parse_formula("min(t, 2)**2 + 3*max(t - 2, 0)", "t", (0.0, 5.0))
    t = np.array([0.0, 1.0, 2.0, 4.0])
    assert np.allclose(f(t), [0.0, 1.0, 4.0, 10.0])
    assert np.allclose(f.derivative(np.array([1.0, 3.0])), [2.0, 3.0])  # complex step through the switch
    with pytest.raises(ExprError, match="'t' \\(time in s\\)"):
        parse_formula("u + t", "t")
    with pytest.raises(ExprError, match="two arguments"):
        parse_formula("min(t)", "t")
