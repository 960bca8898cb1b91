"""Property tests of the whitelist parser (collocate.core.expressions), with hypothesis.

Two properties: any text the parser accepts round-trips (parse → expression_text → parse gives the same
expression), and nothing in any text is ever evaluated (random text, and random mixes of injection
fragments, either are rejected with ExpressionError or become a sympy expression of the declared
names only; a canary file that every payload tries to create never appears).
"""

from __future__ import annotations

import os
from pathlib import Path

import pytest
import sympy as sp
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from collocate.core.expressions import FUNCTION_NAMES, ExpressionError, expression_text, parse_expression, symbol

NAMES = {n: symbol(n) for n in ("x", "y", "k")}
WHERE = "prop.yaml: field"
CANARY = "CANARY_collocate"

# Text fragments an attacker would combine: code execution, attribute walks, dunders, lambdas,
# comprehensions, f-strings, walrus, subscripts, keywords and plain expression tokens.
_FRAGMENTS = (
    f"__import__('os').system('touch {CANARY}')", "__import__", "().__class__.__bases__[0].__subclasses__()",
    "__builtins__", "__class__", "eval", "exec", "open", "compile", "globals()", "lambda: 0", "lambda x: x",
    "[a for a in x]", "{a for a in x}", "(a for a in x)", "{a: a for a in x}", f"f'{{open(\"{CANARY}\",\"w\")}}'",
    "(y := 1)", "x[0]", "x.real", "sin.__call__", "x if y else k", "x < y", "x and y", "not x", "*x", "**x",
    "'text'", "b'x'", "1j", "x @ y", "x ^ y", "x % y", "x // y", "x | y", "~x", "await x", "yield x", ",",
    "(", ")", "+", "-", "*", "/", "**", "x", "y", "k", "pi", "E", "1", "2.5", "1e-3", "sin(x)", "log(x, 2)",
    "max(x, y, k)", "sqrt", "ｋ", "ｐｉ", "\u200bx", "\x00", "\n", " ",
)


@pytest.fixture(autouse=True)
def _in_tmp(tmp_path: Path, monkeypatch: pytest.MonkeyPatch) -> None:
    monkeypatch.chdir(tmp_path)


def _assert_safe(text: str) -> None:
    try:
        expr = parse_expression(text, NAMES, WHERE)
    except ExpressionError:
        pass
    else:
        assert isinstance(expr, sp.Basic)
        assert expr.free_symbols <= set(NAMES.values())
    assert not Path(CANARY).exists(), f"{text!r} ran code"


@settings(max_examples=300, deadline=None, derandomize=True, database=None,
          suppress_health_check=[HealthCheck.function_scoped_fixture])
@given(st.lists(st.sampled_from(_FRAGMENTS), min_size=1, max_size=6).map(" ".join))
def test_injection_fragments_are_never_evaluated(text: str) -> None:
    _assert_safe(text)


@settings(max_examples=300, deadline=None, derandomize=True, database=None,
          suppress_health_check=[HealthCheck.function_scoped_fixture])
@given(st.text(max_size=40))
def test_arbitrary_text_is_rejected_cleanly_or_parsed(text: str) -> None:
    _assert_safe(text)


@pytest.mark.parametrize(
    "payload",
    [
        f"__import__('os').system('touch {CANARY}')",
        f"open('{CANARY}', 'w')",
        f"exec(\"open('{CANARY}', 'w')\")",
        f"eval(\"open('{CANARY}', 'w')\")",
        f"(lambda: open('{CANARY}', 'w'))()",
        f"[open('{CANARY}', 'w') for _ in (1,)]",
        f"f'{{open(\"{CANARY}\", \"w\")}}'",
        "().__class__.__bases__[0].__subclasses__()",
        "x.__class__",
        "__builtins__",
        "sin.__globals__",
        f"sin(x) + __import__('os').system('touch {CANARY}')",
        "_x",
    ],
)
def test_payloads_are_rejected_and_nothing_runs(payload: str) -> None:
    with pytest.raises(ExpressionError, match="prop.yaml: field"):
        parse_expression(payload, NAMES, WHERE)
    assert not Path(CANARY).exists()
    assert not os.listdir(".")


# Expression trees built from the whitelist itself: every one must print to text that reads back equal.
_ATOMS = st.one_of(
    st.sampled_from([NAMES["x"], NAMES["y"], NAMES["k"], sp.pi, sp.E]),
    st.integers(-50, 50).map(sp.Integer),
    st.tuples(st.integers(-20, 20), st.integers(1, 20)).map(lambda pq: sp.Rational(*pq)),
)
_UNARY = [getattr(sp, n) for n in ("sin", "cos", "tan", "exp", "sqrt", "atan", "sinh", "tanh", "erf")] + [sp.Abs]


def _extend(children: st.SearchStrategy[sp.Expr]) -> st.SearchStrategy[sp.Expr]:
    return st.one_of(
        st.tuples(children, children).map(lambda ab: ab[0] + ab[1]),
        st.tuples(children, children).map(lambda ab: ab[0] * ab[1]),
        st.tuples(children, children).map(lambda ab: ab[0] - ab[1]),
        st.tuples(children, st.integers(-4, 4)).map(lambda ab: ab[0] ** ab[1] if ab[0] != 0 or ab[1] >= 0 else ab[0]),
        st.tuples(st.sampled_from(_UNARY), children).map(lambda fa: fa[0](fa[1])),
        st.tuples(children, children).map(lambda ab: sp.atan2(ab[0], ab[1]) if ab[1] != 0 else ab[0]),
        st.tuples(children, children).map(lambda ab: sp.Max(ab[0], ab[1])),
    )


_TREES = st.recursive(_ATOMS, _extend, max_leaves=10)


@settings(max_examples=200, deadline=None, derandomize=True, database=None,
          suppress_health_check=[HealthCheck.function_scoped_fixture])
@given(_TREES)
def test_printed_whitelist_expressions_round_trip(expr: sp.Expr) -> None:
    try:
        text = expression_text(expr)
    except ExpressionError:  # e.g. zoo from a division by zero sympy evaluated: not writable, fine
        return
    back = parse_expression(text, NAMES, WHERE)
    assert back == expr, (text, back, expr)
    assert expression_text(back) == text


# Text written the way people write it: operands, operators, parentheses, whitelisted calls, spaces.
_OPERANDS = st.sampled_from(("x", "y", "k", "pi", "E", "0", "1", "2", "2.5", "1e-3", "-x", "(x)"))


def _text_extend(children: st.SearchStrategy[str]) -> st.SearchStrategy[str]:
    return st.one_of(
        st.tuples(children, st.sampled_from(("+", "-", "*", "/", "**", " + ", " * ")), children).map("".join),
        st.tuples(st.sampled_from(FUNCTION_NAMES), children).map(lambda fa: f"{fa[0]}({fa[1]})"),
        children.map(lambda a: f"({a})"),
        children.map(lambda a: f"-{a}"),
    )


@settings(max_examples=300, deadline=None, derandomize=True, database=None,
          suppress_health_check=[HealthCheck.function_scoped_fixture])
@given(st.recursive(_OPERANDS, _text_extend, max_leaves=8))
def test_any_accepted_text_round_trips(text: str) -> None:
    try:
        expr = parse_expression(text, NAMES, WHERE)
    except ExpressionError:  # wrong arity, power caps...
        return
    try:
        printed = expression_text(expr)
    except ExpressionError:  # sympy evaluated to something outside the vocabulary (zoo, nan, I)
        return
    assert parse_expression(printed, NAMES, WHERE) == expr, (text, printed)
    assert not Path(CANARY).exists()
