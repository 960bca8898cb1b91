"""Whitelisted expressions of the abscissa X from configs, parsed by an AST walk (never eval/sympify).

Allowed: numbers, the names ``X`` (abscissa, m), ``L`` (total rest length, m), ``pi``, ``e``, the operators
``+ - * / **`` (and unary ±), and the functions ``sin cos tan exp log sqrt sinh cosh tanh arcsin arccos
arctan abs``. The walk builds a sympy tree node by node from these pieces only, so derivatives (needed for
d'(X) of user routings) come from ``sympy.diff``; anything else raises `ModelError` with the offending piece.
"""

from __future__ import annotations

import ast
from typing import Callable

import numpy as np
import sympy as sp

from collocate.system import ModelError

X_SYM = sp.Symbol("X", real=True)
L_SYM = sp.Symbol("L", positive=True)

_FUNCS: dict[str, Callable[[sp.Expr], sp.Expr]] = {
    "sin": sp.sin,
    "cos": sp.cos,
    "tan": sp.tan,
    "exp": sp.exp,
    "log": sp.log,
    "sqrt": sp.sqrt,
    "sinh": sp.sinh,
    "cosh": sp.cosh,
    "tanh": sp.tanh,
    "arcsin": sp.asin,
    "arccos": sp.acos,
    "arctan": sp.atan,
    "abs": sp.Abs,
}
_NAMES = {"X": X_SYM, "L": L_SYM, "pi": sp.pi, "e": sp.E}
_BINOPS = {
    ast.Add: lambda a, b: a + b,
    ast.Sub: lambda a, b: a - b,
    ast.Mult: lambda a, b: a * b,
    ast.Div: lambda a, b: a / b,
    ast.Pow: lambda a, b: a**b,
}


def parse_expression(text: str | float | int) -> sp.Expr:
    """Parse a config expression of X (and L) into a sympy expression, allowing only the whitelist.

    Raises
    ------
    ModelError
        Syntax error or a construct outside the whitelist (attribute access, calls of other names...).
    """
    if isinstance(text, (int, float)) and not isinstance(text, bool):
        return sp.Float(text) if isinstance(text, float) else sp.Integer(text)
    if not isinstance(text, str):
        raise ModelError(f"expression must be a string or a number, got {type(text).__name__}")
    try:
        tree = ast.parse(text, mode="eval")
    except SyntaxError as exc:
        raise ModelError(f"cannot parse expression {text!r}: {exc.msg}") from None

    def walk(node: ast.AST) -> sp.Expr:
        if isinstance(node, ast.Expression):
            return walk(node.body)
        if isinstance(node, ast.Constant) and isinstance(node.value, (int, float)) and not isinstance(
            node.value, bool
        ):
            return sp.nsimplify(node.value) if isinstance(node.value, int) else sp.Float(node.value)
        if isinstance(node, ast.Name):
            if node.id in _NAMES:
                return _NAMES[node.id]
            raise ModelError(f"expression {text!r}: unknown name {node.id!r} (allowed: X, L, pi, e)")
        if isinstance(node, ast.BinOp) and type(node.op) in _BINOPS:
            return _BINOPS[type(node.op)](walk(node.left), walk(node.right))
        if isinstance(node, ast.UnaryOp) and isinstance(node.op, (ast.USub, ast.UAdd)):
            val = walk(node.operand)
            return -val if isinstance(node.op, ast.USub) else val
        if (
            isinstance(node, ast.Call)
            and isinstance(node.func, ast.Name)
            and node.func.id in _FUNCS
            and len(node.args) == 1
            and not node.keywords
        ):
            return _FUNCS[node.func.id](walk(node.args[0]))
        raise ModelError(f"expression {text!r}: {type(node).__name__} is not allowed")

    return walk(tree)


def compile_expression(expr: sp.Expr, total_length: float) -> Callable[[np.ndarray], np.ndarray]:
    """numpy callable X (p,) -> (p,) of an expression produced by :func:`parse_expression`."""
    f = sp.lambdify(X_SYM, expr.subs(L_SYM, total_length), modules="numpy")

    def call(X: np.ndarray) -> np.ndarray:
        X = np.asarray(X, dtype=float)
        return np.broadcast_to(np.asarray(f(X), dtype=float), X.shape).copy()

    return call


def expression_function(text: str | float, total_length: float) -> tuple[Callable, Callable]:
    """Value and first derivative (both numpy callables of X) of a whitelisted expression."""
    expr = parse_expression(text)
    return compile_expression(expr, total_length), compile_expression(sp.diff(expr, X_SYM), total_length)
