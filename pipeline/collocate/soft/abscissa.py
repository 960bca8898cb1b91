"""Expressions of the abscissa X from configs (user routings, strain-basis columns, chamber areas).

Parsed by the project's one whitelist parser (:func:`collocate.core.expressions.parse_expression`, an AST walk;
never eval/sympify) with the names ``X`` (abscissa, m) and ``L`` (total rest length, m); derivatives
(d'(X) of user routings) come from ``sympy.diff``.
"""

from __future__ import annotations

from typing import Callable

import numpy as np

from collocate.core.deferred import deferred
from collocate.core.expressions import ExpressionError
from collocate.core.expressions import parse_expression as _parse
from collocate.core.system import ModelError

sp = deferred("sympy")  # imported on first use: a soft (GVS) model never needs it (start-up)



def abscissa_symbols() -> tuple[sp.Symbol, sp.Symbol]:
    """The symbols X (abscissa, real) and L (total rest length, positive); sympy returns the same objects
    on every call (its symbols are cached by name and assumptions)."""
    return sp.Symbol("X", real=True), sp.Symbol("L", positive=True)


def parse_expression(text: str | float | int, where: str = "expression") -> sp.Expr:
    """Parse a config expression of X (and L); anything outside the whitelist raises `ModelError`."""
    X, L = abscissa_symbols()
    try:
        return _parse(text, {"X": X, "L": L}, where)
    except ExpressionError as exc:
        raise ModelError(str(exc)) from None


def compile_expression(expr: sp.Expr, total_length: float) -> Callable[[np.ndarray], np.ndarray]:
    """numpy callable X (p,) -> (p,) of an expression produced by :func:`parse_expression`."""
    X_sym, L_sym = abscissa_symbols()
    f = sp.lambdify(X_sym, expr.subs(L_sym, total_length), modules="numpy")

    def call(X: np.ndarray) -> np.ndarray:
        X = np.asarray(X, dtype=float)
        return np.broadcast_to(np.asarray(f(X), dtype=float), X.shape).copy()

    return call


def expression_function(text: str | float, total_length: float) -> tuple[Callable, Callable]:
    """Value and first derivative (both numpy callables of X) of a whitelisted expression."""
    expr = parse_expression(text)
    return compile_expression(expr, total_length), compile_expression(sp.diff(expr, abscissa_symbols()[0]), total_length)
