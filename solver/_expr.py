"""Whitelisted formula parser for user-supplied functions of ``u``.

Formulas such as ``"1.6*cos(5*pi*u)"`` describe an initial-curvature angle
``eta(u)`` or a taper law ``I(u)/I(0)``.  They are parsed with :mod:`ast` and
only a fixed set of node types, names and functions is accepted; nothing is
ever passed to ``eval`` or ``exec``.  Every accepted function is analytic, so
derivatives are exact to rounding through complex-step differentiation.
"""

from __future__ import annotations

import ast
from collections.abc import Callable
from dataclasses import dataclass

import numpy as np

__all__ = ["ExprError", "Formula", "parse_formula"]

MAX_FORMULA_LENGTH = 400
MAX_DEPTH = 40
MAX_FORMULA_VALUE = 1e12  # |f| and |f'| on 0 <= u <= 1 at most (angles, tapers and loads of a mechanism)
COMPLEX_STEP = 1e-30

_FUNCTIONS: dict[str, Callable[..., np.ndarray]] = {
    "sin": np.sin,
    "cos": np.cos,
    "tan": np.tan,
    "exp": np.exp,
    "log": np.log,
    "sqrt": np.sqrt,
    "sinh": np.sinh,
    "cosh": np.cosh,
    "tanh": np.tanh,
    "arcsin": np.arcsin,
    "arccos": np.arccos,
    "arctan": np.arctan,
    "asin": np.arcsin,
    "acos": np.arccos,
    "atan": np.arctan,
}
_CONSTANTS = {"pi": np.pi, "e": np.e}
_BINOPS: dict[type, Callable[[np.ndarray, np.ndarray], np.ndarray]] = {
    ast.Add: np.add,
    ast.Sub: np.subtract,
    ast.Mult: np.multiply,
    ast.Div: np.divide,
    ast.Pow: np.power,
}

Node = Callable[[np.ndarray], np.ndarray]
_PAIR_FUNCTIONS: dict[str, Callable[[np.ndarray, np.ndarray], np.ndarray]] = {
    # choose by the real parts, so that complex-step derivatives hold on either side of a switch
    "min": lambda a, b: np.where(np.real(a) <= np.real(b), a, b),
    "max": lambda a, b: np.where(np.real(a) >= np.real(b), a, b),
}


class ExprError(ValueError):
    """A formula uses something outside the whitelist or is malformed."""


def _compile(node: ast.AST, depth: int, var: str = "u") -> Node:
    if depth > MAX_DEPTH:
        raise ExprError(f"formula is nested deeper than {MAX_DEPTH} levels")
    if isinstance(node, ast.Expression):
        return _compile(node.body, depth + 1, var)
    if isinstance(node, ast.Constant):
        if isinstance(node.value, bool) or not isinstance(node.value, int | float):
            raise ExprError(f"only numbers are allowed as constants, got {node.value!r}")
        try:
            value = float(node.value)
        except OverflowError:
            raise ExprError(f"the number {str(node.value)[:20]}... is too large for a formula") from None
        return lambda u: np.full_like(u, value)
    if isinstance(node, ast.Name):
        if node.id == var:
            return lambda u: u
        if node.id in _CONSTANTS:
            const = _CONSTANTS[node.id]
            return lambda u: np.full_like(u, const)
        raise ExprError(
            f"unknown name {node.id!r}; use the variable {_VARIABLES.get(var, repr(var))}, "
            f"the constants {sorted(_CONSTANTS)} or the functions {sorted(_FUNCTIONS) + sorted(_PAIR_FUNCTIONS)}"
        )
    if isinstance(node, ast.UnaryOp) and isinstance(node.op, ast.USub | ast.UAdd):
        inner = _compile(node.operand, depth + 1, var)
        if isinstance(node.op, ast.USub):
            return lambda u: -inner(u)
        return inner
    if isinstance(node, ast.BinOp) and type(node.op) in _BINOPS:
        op = _BINOPS[type(node.op)]
        left = _compile(node.left, depth + 1, var)
        right = _compile(node.right, depth + 1, var)
        return lambda u: op(left(u), right(u))
    if isinstance(node, ast.Call):
        allowed = sorted(_FUNCTIONS) + sorted(_PAIR_FUNCTIONS)
        if not isinstance(node.func, ast.Name) or node.func.id not in allowed:
            name = node.func.id if isinstance(node.func, ast.Name) else "?"
            raise ExprError(f"function {name!r} is not allowed; allowed: {allowed}")
        if node.func.id in _PAIR_FUNCTIONS:
            if node.keywords or len(node.args) != 2:
                raise ExprError(f"{node.func.id}() takes exactly two arguments")
            pair = _PAIR_FUNCTIONS[node.func.id]
            a = _compile(node.args[0], depth + 1, var)
            b = _compile(node.args[1], depth + 1, var)
            return lambda u: pair(a(u), b(u))
        if node.keywords or len(node.args) != 1:
            raise ExprError(f"{node.func.id}() takes exactly one argument")
        fn = _FUNCTIONS[node.func.id]
        arg = _compile(node.args[0], depth + 1, var)
        return lambda u: fn(arg(u))
    raise ExprError(f"'{ast.unparse(node)}' is not allowed in a formula")


@dataclass(frozen=True)
class Formula:
    """A parsed formula ``f(u)``, vectorized over ``u``.

    Parameters
    ----------
    text : str
        The source text.
    """

    text: str
    _fn: Node

    def __call__(self, u: np.ndarray) -> np.ndarray:
        """Evaluate ``f`` at ``u`` (any shape); returns real floats of the same shape."""
        uu = np.asarray(u, dtype=float)
        with np.errstate(all="ignore"):
            val = self._fn(uu.astype(complex)) * np.ones_like(uu)
            real = np.real(val)
            # evaluated in complex arithmetic (for exact derivatives): a result off the
            # real axis means the formula left its real domain there (log, sqrt of < 0)
            return np.where(np.abs(np.imag(val)) <= 1e-12 * (1.0 + np.abs(real)), real, np.nan)

    def derivative(self, u: np.ndarray) -> np.ndarray:
        """``df/du`` at ``u`` by complex-step differentiation (exact to rounding)."""
        uu = np.asarray(u, dtype=float)
        with np.errstate(all="ignore"):
            val = self._fn(uu + 1j * COMPLEX_STEP)
        return np.imag(val) / COMPLEX_STEP * np.ones_like(uu)


_VARIABLES = {"u": "'u' (0..1 along the link)", "t": "'t' (time in s)"}


def parse_formula(text: str, variable: str = "u", domain: tuple[float, float] = (0.0, 1.0)) -> Formula:
    """Parse a whitelisted formula in ``u`` (or another ``variable``, such as the time ``t``).

    Parameters
    ----------
    text : str
        E.g. ``"1.6*cos(5*pi*u)"``.  ``^`` is accepted as a power operator; ``min(a, b)`` and
        ``max(a, b)`` make piecewise laws (``min(t, 2)``: a ramp that stops at 2 s).
    variable : str, optional
        The name of the free variable.
    domain : (float, float), optional
        Where the formula must be finite and real, with value and slope of moderate size.

    Returns
    -------
    Formula

    Raises
    ------
    ExprError
        With a message saying what is not allowed and what is.
    """
    if len(text) > MAX_FORMULA_LENGTH:
        raise ExprError(f"formula is longer than {MAX_FORMULA_LENGTH} characters")
    source = text.replace("^", "**").strip()
    if not source:
        raise ExprError(f"formula is empty; write a function of {variable} such as '0.5*sin(2*pi*{variable})'")
    try:
        tree = ast.parse(source, mode="eval")
    except SyntaxError as exc:
        raise ExprError(f"formula is not valid syntax near column {exc.offset}: {text!r}") from None
    fn = _compile(tree, 0, variable)
    formula = Formula(text, fn)
    lo, hi = domain
    where = f"{lo:g} <= {variable} <= {hi:g}"
    grid = np.linspace(lo, hi, 65)
    probe = formula(grid)
    if not np.all(np.isfinite(probe)):
        raise ExprError(f"formula {text!r} is not finite and real everywhere on {where}")
    slope = formula.derivative(grid)
    if not np.all(np.isfinite(slope)) or float(np.max(np.abs(probe))) > MAX_FORMULA_VALUE or float(
            np.max(np.abs(slope))) > MAX_FORMULA_VALUE:
        raise ExprError(f"formula {text!r} or its derivative is beyond +-{MAX_FORMULA_VALUE:g} (or not finite) "
                        f"somewhere on {where}; write a smooth function of moderate size")
    return formula
