"""The whitelist expression parser: security (nothing executes), error messages, exact semantics and
text round trips."""

from __future__ import annotations

import os
import subprocess
import sys

import numpy as np
import pytest
import sympy as sp

from collocate.core.expressions import (
    FUNCTION_NAMES,
    MAX_DEPTH,
    MAX_LENGTH,
    ExpressionError,
    expression_text,
    parse_expression,
    parse_number,
    symbol,
)

x, y, r, phi = (symbol(n) for n in ("x", "y", "r", "phi"))
r_dot, phi_dot, m = symbol("r_dot"), symbol("phi_dot"), symbol("m")
NAMES = {"x": x, "y": y}
WHERE = "conf/system/x.yaml: actuation_matrix[1][0]"


def test_parses_to_the_exact_expression() -> None:
    names = {"r": r, "phi": phi, "r_dot": r_dot, "phi_dot": phi_dot, "m": m}
    T = parse_expression("m/2*(r_dot**2 + r**2*phi_dot**2)", names, WHERE)
    assert T == m / 2 * (r_dot**2 + r**2 * phi_dot**2)
    assert parse_expression("-2**x", NAMES, WHERE) == -(2**x)  # Python precedence: -(2**x)
    assert parse_expression("sqrt(x)*abs(y) - atan2(y, x) + E**x*pi", NAMES, WHERE) == (
        sp.sqrt(x) * sp.Abs(y) - sp.atan2(y, x) + sp.exp(x) * sp.pi
    )
    assert parse_expression("log(x, 2)", NAMES, WHERE) == sp.log(x) / sp.log(2)
    assert parse_expression("min(x, y, 1) + max(x, 2)", NAMES, WHERE) == sp.Min(x, y, 1) + sp.Max(x, 2)


def test_float_literals_become_exact_rationals() -> None:
    assert parse_expression("1e-3*x + 0.1", NAMES, WHERE) == x / 1000 + sp.Rational(1, 10)
    assert parse_expression(3.986e14, {}, WHERE) == sp.Integer(398600000000000)
    assert parse_expression(0.25, {}, WHERE) == sp.Rational(1, 4)
    assert parse_number("pi/2", WHERE) == np.pi / 2
    assert parse_number("1e-3", WHERE) == 1e-3


MALICIOUS = [
    ("__import__('os').system('touch {canary}')", "__import__"),
    ("().__class__", "().__class__"),
    ("().__class__.__bases__[0].__subclasses__()", "__subclasses__"),
    ("open('{canary}', 'w')", "open"),
    ("lambda: __import__('os')", "lambda"),
    ("x.real", "x.real"),
    ("x[0]", "x[0]"),
    ("'a'*10", "'a'"),
    ("[sin(x) for x in y]", "for"),
    ("sin(x=1)", "sin(x=1)"),
    ("sin(*y)", "*y"),
    ("x < y", "x < y"),
    ("x and y", "x and y"),
    ("True", "True"),
    ("None", "None"),
    ("x if y else 0", "x if y else 0"),
    ("(z := 3)", "z := 3"),
    ("eval('1')", "eval"),
    ("exec('import os')", "exec"),
    ("getattr(x, 'real')", "getattr"),
    ("__builtins__", "__builtins__"),
    ("x ^ 2", "x ^ 2"),
    ("x // y", "x // y"),
    ("x @ y", "x @ y"),
    ("~x", "~x"),
    ("1j*x", "1j"),
    ("z", "z"),
    ("sin", "sin"),
    ("f'{{x}}'", "f'"),
    ("{{1: 2}}", "{"),
    ("(x, y)", "(x, y)"),
]


@pytest.mark.parametrize("text, token", MALICIOUS)
def test_malicious_and_foreign_input_is_rejected_and_runs_nothing(
    text: str, token: str, tmp_path, monkeypatch
) -> None:
    canary = tmp_path / "canary"
    calls: list[str] = []
    monkeypatch.setattr(os, "system", lambda *a: calls.append("system") or 0)
    with pytest.raises(ExpressionError) as info:
        parse_expression(text.format(canary=canary), NAMES, WHERE)
    message = str(info.value)
    assert message.startswith(WHERE + ": ")  # names file and field
    assert token in message  # names the offending token
    assert not canary.exists() and calls == []


def test_huge_powers_are_rejected_without_computing_them() -> None:
    for text in ("9**9**9", "2**100000", "x**(10**6)", "(10**999)**999", "x**-5000"):
        with pytest.raises(ExpressionError, match="exponent|digits"):
            parse_expression(text, NAMES, WHERE)
    # Moderate powers stay exact.
    assert parse_expression("2**100", NAMES, WHERE) == sp.Integer(2) ** 100
    assert parse_expression("x**(3/2)", NAMES, WHERE) == x ** sp.Rational(3, 2)


def test_size_caps() -> None:
    with pytest.raises(ExpressionError, match="longer than"):
        parse_expression("x+" * (MAX_LENGTH // 2) + "x", NAMES, WHERE)
    with pytest.raises(ExpressionError, match="nested too deeply"):
        parse_expression("-" * (MAX_DEPTH + 5) + "x", NAMES, WHERE)
    with pytest.raises(ExpressionError, match="nested|parse|syntax"):
        parse_expression("(" * 400 + "x" + ")" * 400, NAMES, WHERE)


def test_syntax_errors_and_bad_values_are_expression_errors() -> None:
    for text in ("x +", "", "   ", "sin(x", "1e999", "x\x00"):
        with pytest.raises(ExpressionError, match="x.yaml"):
            parse_expression(text, NAMES, WHERE)
    for bad in (True, None, [1, 2], {"a": 1}):
        with pytest.raises(ExpressionError):
            parse_expression(bad, NAMES, WHERE)  # type: ignore[arg-type]
    with pytest.raises(ExpressionError, match="takes 2"):
        parse_expression("atan2(x)", NAMES, WHERE)
    with pytest.raises(ExpressionError, match="unknown name"):
        parse_number("x", WHERE)
    with pytest.raises(ExpressionError, match="finite real"):
        parse_number("sqrt(-1)", WHERE)


def test_declared_names_must_not_shadow_the_language() -> None:
    for bad in ("E", "pi", "sin", "__x", "a b"):
        with pytest.raises(ExpressionError, match="cannot be declared"):
            parse_expression("1", {bad: x}, WHERE)


def _random_expression(rng: np.random.Generator, depth: int) -> sp.Expr:
    """Random expression over the whitelist vocabulary (exact numbers only)."""
    leaves = [x, y, sp.pi, sp.E, sp.Integer(int(rng.integers(-9, 10))), sp.Rational(int(rng.integers(1, 9)), int(rng.integers(2, 11)))]
    if depth == 0 or rng.random() < 0.25:
        return leaves[int(rng.integers(len(leaves)))]
    kind = int(rng.integers(7))
    a = _random_expression(rng, depth - 1)
    if kind == 0:
        return a + _random_expression(rng, depth - 1)
    if kind == 1:
        return a - _random_expression(rng, depth - 1)
    if kind == 2:
        return a * _random_expression(rng, depth - 1)
    if kind == 3:
        b = _random_expression(rng, depth - 1)
        return a / b if b != 0 else a
    if kind == 4:
        return a ** [2, 3, -1, sp.Rational(1, 2), sp.Rational(-3, 2), y][int(rng.integers(6))]
    unary = [sp.sin, sp.cos, sp.tan, sp.exp, sp.log, sp.sqrt, sp.Abs, sp.sign, sp.atan, sp.tanh, sp.asinh, sp.erf, sp.floor]
    if kind == 5:
        return unary[int(rng.integers(len(unary)))](a)
    binary = [sp.atan2, sp.Min, sp.Max]
    try:
        return binary[int(rng.integers(len(binary)))](a, _random_expression(rng, depth - 1))
    except (ValueError, TypeError):  # Min/Max of a non-real constant such as sqrt(-2)
        return a


def _rebuild(expr: sp.Basic) -> sp.Basic:
    """The same tree re-evaluated node by node (undoes sympy-internal ``evaluate=False`` nesting)."""
    return expr.func(*[_rebuild(a) for a in expr.args]) if expr.args else expr


def test_round_trip_on_random_expressions() -> None:
    rng = np.random.default_rng(20240)
    structural = 0
    for _ in range(400):
        expr = _random_expression(rng, 4)
        if expr.has(sp.zoo, sp.oo, sp.nan, sp.I, sp.S.NegativeInfinity):
            continue
        text = expression_text(expr)
        back = parse_expression(text, NAMES, "round trip")
        # Structurally equal; sympy's own arithmetic sometimes leaves a product unflattened
        # (Mul._eval_power uses evaluate=False), whose text reads back to the flattened equal tree.
        assert back == expr or back == _rebuild(expr), (expr, text, back)
        structural += back == expr
        # The text of what was read back is a fixed point: storing it again changes nothing.
        again = expression_text(back)
        assert parse_expression(again, NAMES, "round trip") == back
        assert expression_text(parse_expression(again, NAMES, "round trip")) == again
    assert structural >= 390


def test_text_uses_only_whitelisted_spellings() -> None:
    expr = sp.Abs(x) + sp.Min(x, y) + sp.Max(x, 1) + sp.Heaviside(x) + sp.exp(x)
    assert expression_text(expr) == "exp(x) + abs(x) + heaviside(x) + max(1, x) + min(x, y)"
    assert set(FUNCTION_NAMES) >= {"abs", "min", "max", "heaviside", "exp"}
    # Floats are written as the shortest decimal of the double and read back as that rational.
    assert expression_text(sp.Float(0.1) * x) == "0.1*x"
    assert parse_expression(expression_text(sp.Float(-0.4) * x), NAMES, "t") == -sp.Rational(2, 5) * x


@pytest.mark.parametrize(
    "expr",
    [
        sp.Integral(sp.exp(sp.sin(x)), x),
        sp.Piecewise((x, x > 0), (0, True)),
        sp.I * x,
        sp.oo,
        sp.Function("f")(x),
        sp.Symbol("a b") + x,
        sp.Symbol("E") + x,
        x > y,
        sp.Derivative(sp.Function("f")(x), x),
        sp.besselj(0, x),
    ],
)
def test_unwritable_expressions_are_refused(expr: sp.Basic) -> None:
    with pytest.raises(ExpressionError, match="cannot write"):
        expression_text(expr)


def test_text_does_not_depend_on_the_hash_seed() -> None:
    code = (
        "from collocate.core.expressions import parse_expression, expression_text, symbol;"
        "n = {k: symbol(k) for k in ('q1', 'q2', 'a', 'b', 'c')};"
        "e = parse_expression('c*q2 + b*q1**2 + a*sin(q1 + q2)*cos(q2) + max(a, b, q1) + exp(-q2)/b', n, 't');"
        "print(expression_text(e.diff(n['q1']) + e))"
    )
    outs = set()
    for seed in ("0", "12345"):
        env = dict(os.environ, PYTHONHASHSEED=seed)
        outs.add(subprocess.run([sys.executable, "-c", code], env=env, capture_output=True, text=True, check=True).stdout)
    assert len(outs) == 1
