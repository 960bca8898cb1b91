"""Whitelist parser of expression text (from config files) into sympy, and its inverse printer.

Config files are data, not code: an expression is read by walking the tree that Python's own
:func:`ast.parse` (``mode="eval"``) builds, and a sympy object is constructed node by node from a fixed
vocabulary — numbers, declared names, ``+ - * / **`` and a whitelist of elementary functions called by
bare name. Nothing is ever evaluated by Python (no ``eval``/``exec``/``sympify``/``parse_expr``), so a
malicious file cannot run code; any other construct is rejected with an :class:`ExpressionError` naming
the file, the field and the offending token.

:func:`expression_text` writes a sympy expression back as text in the same vocabulary, deterministically
(no dependence on hashing), so artifacts can store expressions as strings and
:func:`parse_expression` reads them back to an equal expression.
"""

from __future__ import annotations

import ast
import keyword
import math
from types import MappingProxyType
from typing import Any, Callable, Mapping

from collocate.core.deferred import deferred

# sympy is loaded on first use (a soft model never parses or prints an expression with it: start-up)
sp = deferred("sympy")
_str_printing = deferred("sympy.printing.str")

# Denial-of-service caps. Real model expressions are a few hundred characters; these bounds are far above
# that and far below anything that makes the parser or sympy's automatic evaluation slow.
MAX_LENGTH = 20_000  # characters of one expression
MAX_DEPTH = 60  # nesting depth of the syntax tree
MAX_NODES = 5_000  # nodes of the syntax tree
MAX_EXPONENT = 1_000  # |p| of a numeric exponent p (x**1001 is rejected: no model needs it)
MAX_DIGITS = 2_000  # decimal digits of a number computed from a power of two numbers (9**9**9 is rejected)


class ExpressionError(ValueError):
    """An expression is not in the whitelist or is malformed; the message says where and why."""


def _arity(lo: int, hi: int | None) -> tuple[int, int | None]:
    return (lo, hi)


# name -> (sympy's name of the function, (min args, max args or None for unbounded)). Lower-case, numpy-like
# names. The sympy objects are looked up when an expression is built (:func:`_function`), so that this
# table does not import sympy.
_FUNCTIONS: Mapping[str, tuple[str, tuple[int, int | None]]] = MappingProxyType(
    {
        "sin": ("sin", _arity(1, 1)),
        "cos": ("cos", _arity(1, 1)),
        "tan": ("tan", _arity(1, 1)),
        "cot": ("cot", _arity(1, 1)),
        "sec": ("sec", _arity(1, 1)),
        "csc": ("csc", _arity(1, 1)),
        "asin": ("asin", _arity(1, 1)),
        "acos": ("acos", _arity(1, 1)),
        "atan": ("atan", _arity(1, 1)),
        "acot": ("acot", _arity(1, 1)),
        "atan2": ("atan2", _arity(2, 2)),
        "sinh": ("sinh", _arity(1, 1)),
        "cosh": ("cosh", _arity(1, 1)),
        "tanh": ("tanh", _arity(1, 1)),
        "coth": ("coth", _arity(1, 1)),
        "asinh": ("asinh", _arity(1, 1)),
        "acosh": ("acosh", _arity(1, 1)),
        "atanh": ("atanh", _arity(1, 1)),
        "exp": ("exp", _arity(1, 1)),
        "log": ("log", _arity(1, 2)),  # log(x) natural, log(x, b) base b
        "sqrt": ("sqrt", _arity(1, 1)),
        "abs": ("Abs", _arity(1, 1)),
        "sign": ("sign", _arity(1, 1)),
        "min": ("Min", _arity(1, None)),
        "max": ("Max", _arity(1, None)),
        "floor": ("floor", _arity(1, 1)),
        "ceiling": ("ceiling", _arity(1, 1)),
        "erf": ("erf", _arity(1, 1)),
        "erfc": ("erfc", _arity(1, 1)),
        "heaviside": ("Heaviside", _arity(1, 1)),  # with H(0) = 1/2 (:func:`_function`)
    }
)
#: name -> sympy's name of the constant.
_CONSTANTS: Mapping[str, str] = MappingProxyType({"pi": "pi", "E": "E"})


def _function(ident: str) -> Callable[..., sp.Expr]:
    """The sympy constructor of the whitelisted function ``ident`` (heaviside with H(0) = 1/2)."""
    if ident == "heaviside":
        return lambda x: sp.Heaviside(x, sp.Rational(1, 2))
    return getattr(sp, _FUNCTIONS[ident][0])

# Names that mean something to sympy's printers or to the numpy code ``sympy.lambdify`` generates from a
# model (sympy's singletons I, oo, zoo, nan, S; the module names the generated code refers to), and
# Python's keywords (a coordinate ``lambda`` cannot be written in an expression): declaring one would
# make a model's name silently mean something else downstream.
_SPECIAL_NAMES: frozenset[str] = frozenset(
    {"I", "S", "N", "O", "Q", "oo", "zoo", "nan", "inf", "numpy", "np", "math", "mpmath", "scipy", "sympy",
     "sp", "builtins"}
) | frozenset(keyword.kwlist) | frozenset(keyword.softkwlist)

#: Names no model may declare (functions or constants of the expression language, sympy/numpy names,
#: Python keywords).
RESERVED_NAMES: frozenset[str] = frozenset(_FUNCTIONS) | frozenset(_CONSTANTS) | _SPECIAL_NAMES


def name_problem(ident: object) -> str | None:
    """Why ``ident`` cannot be declared as a name, or None when it can.

    Names are ASCII identifiers: Python's parser folds identifiers with NFKC (``ｋ`` reads as ``k``,
    ``ｐｉ`` as ``pi``), so a non-ASCII name could silently alias another name or a constant. The one
    rule for every factory, and for the parser's own ``names`` argument.
    """
    if not isinstance(ident, str):
        return f"{ident!r} is not a name (expected text)"
    if not ident.isascii():
        return f"{ident!r} has non-ASCII characters (names are ASCII letters, digits and _)"
    if not ident.isidentifier() or ident.startswith("_"):
        return f"{ident!r} is not a valid identifier (ASCII letters, digits and _, not starting with a digit or _)"
    if ident in RESERVED_NAMES:
        return f"{ident!r} is reserved (a function, constant, keyword or sympy/numpy name); rename it"
    return None

#: The whitelisted function names, for documentation and error messages.
FUNCTION_NAMES: tuple[str, ...] = tuple(sorted(_FUNCTIONS))

def _print_names() -> dict[type, str]:
    """sympy function class -> whitelist name, for printing. Function classes not listed cannot be written."""
    return {getattr(sp, attr): name for name, (attr, _) in _FUNCTIONS.items() if name != "sqrt"}


_BINOPS: frozenset[type] = frozenset({ast.Add, ast.Sub, ast.Mult, ast.Div})

# Friendly names of rejected syntax, so the message says what the user wrote.
_REJECTED: Mapping[type, str] = MappingProxyType(
    {
        ast.Attribute: "attribute access is not allowed",
        ast.Subscript: "subscripts are not allowed",
        ast.Lambda: "lambda is not allowed",
        ast.ListComp: "comprehensions are not allowed",
        ast.SetComp: "comprehensions are not allowed",
        ast.DictComp: "comprehensions are not allowed",
        ast.GeneratorExp: "comprehensions are not allowed",
        ast.Compare: "comparisons are not allowed",
        ast.BoolOp: "boolean operators are not allowed",
        ast.IfExp: "conditional expressions are not allowed",
        ast.Starred: "starred arguments are not allowed",
        ast.NamedExpr: "assignment expressions are not allowed",
        ast.JoinedStr: "strings are not allowed",
        ast.List: "lists are not allowed",
        ast.Tuple: "tuples are not allowed",
        ast.Dict: "dicts are not allowed",
        ast.Set: "sets are not allowed",
        ast.Await: "await is not allowed",
        ast.Yield: "yield is not allowed",
        ast.YieldFrom: "yield is not allowed",
    }
)


def _number(value: object, where: str, token: str) -> sp.Expr:
    """Exact sympy number of a Python int/float literal (floats via their shortest decimal text)."""
    if isinstance(value, bool) or not isinstance(value, (int, float)):
        raise ExpressionError(f"{where}: only real numbers are allowed, not {token!r}")
    if isinstance(value, int):
        return sp.Integer(value)
    if not math.isfinite(value):
        raise ExpressionError(f"{where}: number {token!r} is not finite")
    # repr is the shortest text that reads back to the same double: 1e-3 -> 1/1000 exactly, so symbolic
    # checks (eq. (4)) stay exact instead of comparing floats.
    return sp.Rational(repr(value))


def _is_product(node: ast.AST) -> bool:
    """True for a * or / chain, possibly behind unary signs."""
    while isinstance(node, ast.UnaryOp) and isinstance(node.op, (ast.USub, ast.UAdd)):
        node = node.operand
    return isinstance(node, ast.BinOp) and isinstance(node.op, (ast.Mult, ast.Div))


class _Builder:
    """Walks one syntax tree; counts nodes and depth against the caps."""

    def __init__(self, text: str, names: Mapping[str, sp.Basic], where: str) -> None:
        self.text = text
        self.names = names
        self.where = where
        self.nodes = 0

    def token(self, node: ast.AST) -> str:
        segment = ast.get_source_segment(self.text, node)
        return segment if segment is not None else type(node).__name__

    def fail(self, node: ast.AST, reason: str) -> ExpressionError:
        col = getattr(node, "col_offset", None)
        at = f" (column {col + 1})" if col is not None else ""
        return ExpressionError(f"{self.where}: {reason}: {self.token(node)!r}{at}")

    def build(self, node: ast.AST, depth: int = 0) -> sp.Expr:
        self.nodes += 1
        if self.nodes > MAX_NODES:
            raise ExpressionError(f"{self.where}: expression too large (more than {MAX_NODES} syntax nodes)")
        if depth > MAX_DEPTH:
            raise ExpressionError(f"{self.where}: expression nested too deeply (more than {MAX_DEPTH} levels)")
        if isinstance(node, ast.Constant):
            if isinstance(node.value, str):
                raise self.fail(node, "strings are not allowed")
            if isinstance(node.value, complex):
                raise self.fail(node, "complex numbers are not allowed")
            if isinstance(node.value, bool) or not isinstance(node.value, (int, float)):
                raise self.fail(node, "only real numbers are allowed")
            return _number(node.value, self.where, self.token(node))
        if isinstance(node, ast.Name):
            return self.name(node)
        if isinstance(node, ast.UnaryOp):
            operand = self.build(node.operand, depth + 1)
            if isinstance(node.op, ast.USub):
                return -operand
            if isinstance(node.op, ast.UAdd):
                return operand
            raise self.fail(node, "operator not allowed (only + - * / **)")
        if isinstance(node, ast.BinOp):
            if isinstance(node.op, ast.Pow):
                return self.power(node, depth)
            if type(node.op) not in _BINOPS:
                hint = " (use ** for powers)" if isinstance(node.op, ast.BitXor) else " (only + - * / **)"
                raise self.fail(node, "operator not allowed" + hint)
            # A whole chain a*b/c (or a+b-c) becomes one sp.Mul (sp.Add) of all its operands, not nested
            # binary products: sympy distributes a number over a sum only in a two-factor product, so
            # building 5*(pi - y)/(7*pi) pairwise would give (5*pi - 5*y)/(7*pi), not the expression whose
            # text it is (round trip of expression_text).
            if isinstance(node.op, (ast.Mult, ast.Div)):
                return sp.Mul(*self.chain(node, (ast.Mult, ast.Div), depth))
            return sp.Add(*self.chain(node, (ast.Add, ast.Sub), depth))
        if isinstance(node, ast.Call):
            return self.call(node, depth)
        raise self.fail(node, _REJECTED.get(type(node), f"{type(node).__name__} is not allowed"))

    def chain(self, node: ast.AST, ops: tuple[type, ...], depth: int) -> list[sp.Expr]:
        """Operands of a left-nested chain of ``ops``; divisors as x**-1, subtrahends as -x."""
        operands: list[sp.Expr] = []
        while isinstance(node, ast.BinOp) and isinstance(node.op, ops):
            if isinstance(node.op, ast.Div) and _is_product(node.right):
                # a/(7*(y + 1)) is Mul(a, 1/7, 1/(y + 1)): invert the divisor factor by factor, as the
                # printer collected them, instead of building 7*(y + 1) = 7*y + 7 first.
                operands.extend(sp.Pow(f, -1) for f in reversed(self.chain(node.right, ops, depth + 1)))
            else:
                right = self.build(node.right, depth + 1)
                if isinstance(node.op, ast.Div):
                    right = sp.Pow(right, -1)
                elif isinstance(node.op, ast.Sub):
                    right = -right
                operands.append(right)
            node = node.left
            depth += 1
            self.nodes += 1
            if depth > MAX_DEPTH:
                raise ExpressionError(f"{self.where}: expression nested too deeply (more than {MAX_DEPTH} levels)")
        if ast.Mult in ops:
            # -(a)*b is printed for Mul(-1, a, b): keep the sign a separate factor, as for the chain.
            while isinstance(node, ast.UnaryOp) and isinstance(node.op, (ast.USub, ast.UAdd)):
                if isinstance(node.op, ast.USub):
                    operands.append(sp.Integer(-1))
                node = node.operand
                depth += 1
                self.nodes += 1
            if isinstance(node, ast.BinOp) and isinstance(node.op, ops):
                operands.extend(reversed(self.chain(node, ops, depth + 1)))
                return operands[::-1]
        operands.append(self.build(node, depth + 1))
        return operands[::-1]

    def name(self, node: ast.Name) -> sp.Expr:
        ident = node.id
        if ident.startswith("_"):
            raise self.fail(node, "forbidden name")
        if ident in self.names:
            return self.names[ident]
        if ident in _CONSTANTS:
            return getattr(sp, _CONSTANTS[ident])
        if ident in _FUNCTIONS:
            raise self.fail(node, "function used without a call")
        known = sorted(self.names)
        listing = ", ".join(known[:24]) + (", ..." if len(known) > 24 else "")
        raise self.fail(node, f"unknown name (allowed: {listing or 'none'}; constants pi, E)")

    def power(self, node: ast.BinOp, depth: int) -> sp.Expr:
        base = self.build(node.left, depth + 1)
        exponent = self.build(node.right, depth + 1)
        if exponent.is_Number:
            if abs(exponent) > MAX_EXPONENT:
                raise self.fail(node, f"exponent larger than {MAX_EXPONENT} in magnitude")
            if base.is_Rational and base != 0 and exponent.is_Rational:
                # Digits of the exact result before sympy computes it (9**9**9 would never finish).
                big = max(abs(base.p), abs(base.q))
                digits = abs(float(exponent)) * math.log10(big) if big > 1 else 0.0
                if digits > MAX_DIGITS:
                    raise self.fail(node, f"power of numbers with more than {MAX_DIGITS} digits")
        return sp.Pow(base, exponent)

    def call(self, node: ast.Call, depth: int) -> sp.Expr:
        if not isinstance(node.func, ast.Name):
            raise self.fail(node.func, "only whitelisted functions called by bare name are allowed")
        ident = node.func.id
        if ident.startswith("_") or ident not in _FUNCTIONS or ident in self.names:
            raise self.fail(node.func, f"function not allowed (allowed: {', '.join(FUNCTION_NAMES)})")
        if node.keywords:
            raise self.fail(node, "keyword arguments are not allowed")
        for arg in node.args:
            if isinstance(arg, ast.Starred):
                raise self.fail(arg, "starred arguments are not allowed")
        constructor, (lo, hi) = _function(ident), _FUNCTIONS[ident][1]
        count = len(node.args)
        if count < lo or (hi is not None and count > hi):
            expected = f"{lo}" if lo == hi else f"{lo} or more" if hi is None else f"{lo} to {hi}"
            raise self.fail(node, f"{ident} takes {expected} argument(s), got {count}")
        return constructor(*(self.build(arg, depth + 1) for arg in node.args))


def parse_expression(text: str | int | float, names: Mapping[str, sp.Basic], where: str) -> sp.Expr:
    """Parse expression text into a sympy expression using the whitelist (never evaluates text).

    Parameters
    ----------
    text : str, int or float
        Expression text such as ``"m/2*(r_dot**2 + r**2*phi_dot**2)"``; a YAML number is accepted as is.
        Float literals become exact rationals of their shortest decimal form (``1e-3`` -> 1/1000).
    names : mapping of str to sympy object
        The declared names (coordinates, ``<coordinate>_dot`` velocities, parameters, extra names such
        as ``X`` or ``s``) and the symbols they stand for. They must not be reserved words
        (:data:`RESERVED_NAMES`) nor start with ``_``.
    where : str
        Context for error messages, e.g. ``"conf/system/x.yaml: actuation_matrix[1][0]"``.

    Returns
    -------
    sympy.Expr
        Allowed: numbers, declared names, constants ``pi`` and ``E``, unary/binary ``+ - * / **`` and
        calls of :data:`FUNCTION_NAMES` by bare name with positional arguments.

    Raises
    ------
    ExpressionError
        Anything else (attribute access, subscripts, dunder or unknown names, lambda, strings,
        comprehensions, keyword or starred arguments, comparisons, booleans, syntax errors) or an
        expression over the size caps; the message names ``where`` and the offending token.
    """
    for ident in names:
        problem = name_problem(ident)
        if problem is not None:
            raise ExpressionError(f"{where}: {problem}: it cannot be declared as a name")
    if isinstance(text, bool):
        raise ExpressionError(f"{where}: expected an expression, got the boolean {text!r}")
    if isinstance(text, (int, float)):
        return _number(text, where, repr(text))
    if not isinstance(text, str):
        raise ExpressionError(f"{where}: expected an expression as text, got {type(text).__name__}")
    if len(text) > MAX_LENGTH:
        raise ExpressionError(f"{where}: expression longer than {MAX_LENGTH} characters")
    if not text.strip():
        raise ExpressionError(f"{where}: empty expression")
    if not text.isascii():
        # The vocabulary is ASCII; outside strings (not allowed) a non-ASCII character can only be part of
        # a name, which Python's parser would fold with NFKC onto another name (ｋ -> k, ｐｉ -> pi).
        col, char = next((i, c) for i, c in enumerate(text) if not c.isascii())
        raise ExpressionError(
            f"{where}: non-ASCII character {char!r} (U+{ord(char):04X}) at column {col + 1}: names are ASCII"
        )
    try:
        tree = ast.parse(text.strip(), mode="eval")
    except SyntaxError as exc:
        col = f" at column {exc.offset}" if exc.offset else ""
        raise ExpressionError(f"{where}: syntax error{col} in {text!r}: {exc.msg}") from None
    except (ValueError, MemoryError, RecursionError) as exc:  # null bytes, huge literals, deep nesting
        raise ExpressionError(f"{where}: cannot parse {text[:80]!r}: {exc}") from None
    builder = _Builder(text.strip(), names, where)
    try:
        return builder.build(tree.body)
    except RecursionError:
        raise ExpressionError(f"{where}: expression nested too deeply") from None


def symbol(name: str) -> sp.Symbol:
    """The sympy symbol every model uses for ``name`` (real, so simplification knows q, q̇ ∈ ℝ).

    Readers of stored expressions must build their ``names`` mapping with this function: sympy
    symbols with different assumptions are different symbols.
    """
    return sp.Symbol(name, real=True)


def parse_number(text: str | int | float, where: str) -> float:
    """Parse a numeric expression without names (``"pi/2"``, ``1e-3``) to a finite float.

    Raises
    ------
    ExpressionError
        Not a number, not finite, or not real.
    """
    expr = parse_expression(text, {}, where)
    if expr.free_symbols:
        raise ExpressionError(f"{where}: expected a number, got {text!r}")
    value = complex(sp.N(expr, 17))
    if value.imag != 0.0 or not math.isfinite(value.real):
        raise ExpressionError(f"{where}: {text!r} is not a finite real number")
    return float(value.real)


class _WhitelistRules:
    """The rules of the whitelist printer (:func:`_whitelist_printer`): sympy's str printer restricted to the
    whitelist vocabulary and its spellings. A mixin, so that defining it does not import sympy."""

    _names: Mapping[type, str] = MappingProxyType({})  # sympy function class -> whitelist name

    def _print_Function(self, expr: sp.Function) -> str:  # noqa: N802 (sympy's naming)
        name = self._names.get(type(expr))
        if name is None:
            raise ExpressionError(f"cannot write {type(expr).__name__} as text: not in the expression whitelist")
        args = expr.args
        if isinstance(expr, sp.Heaviside):
            if len(args) > 1 and args[1] != sp.Rational(1, 2):
                raise ExpressionError("cannot write Heaviside with H(0) != 1/2 as text")
            args = args[:1]
        return f"{name}({', '.join(self._print(a) for a in args)})"

    # Classes that StrPrinter special-cases; route them through the whitelist spelling.
    _print_Abs = _print_Function
    _print_Min = _print_Function
    _print_Max = _print_Function
    _print_Heaviside = _print_Function
    _print_sign = _print_Function
    _print_exp = _print_Function

    def _print_Float(self, expr: sp.Float) -> str:  # noqa: N802
        # Written as the shortest decimal of the double (read back as that exact rational).
        value = float(expr)
        if not math.isfinite(value):
            raise ExpressionError(f"cannot write the non-finite number {expr} as text")
        text = repr(value)
        return f"({text})" if value < 0 else text

    def _print_Symbol(self, expr: sp.Symbol) -> str:  # noqa: N802
        if name_problem(expr.name) is not None:
            raise ExpressionError(f"cannot write symbol {expr.name!r} as text (not a valid declared name)")
        return expr.name

    def emptyPrinter(self, expr: object) -> str:  # noqa: N802
        raise ExpressionError(f"cannot write {type(expr).__name__} as text: not in the expression whitelist")


def _whitelist_printer(names: Mapping[type, str]) -> Any:
    """A printer of :class:`_WhitelistRules` over sympy's ``StrPrinter`` (the class is made here, not at
    import, since its base is sympy's)."""
    cls = type("_WhitelistPrinter", (_WhitelistRules, _str_printing.StrPrinter), {"_names": MappingProxyType(names)})
    return cls({"order": None})


def _unwritable() -> tuple[tuple[type, ...], frozenset]:
    """The sympy classes and atoms that have no spelling in the whitelist."""
    classes = (
        sp.Integral, sp.Derivative, sp.Piecewise, sp.Subs, sp.Sum, sp.Product, sp.Lambda, sp.Order,
        sp.core.relational.Relational, sp.logic.boolalg.BooleanFunction, sp.logic.boolalg.BooleanAtom,
    )
    return classes, frozenset({sp.I, sp.oo, sp.S.NegativeInfinity, sp.zoo, sp.nan})


def expression_text(expr: sp.Basic) -> str:
    """Deterministic text of ``expr`` that :func:`parse_expression` reads back to an equal expression.

    The text uses only whitelisted tokens (``Abs`` is written ``abs``, ``Min`` ``min``...), sympy's
    canonical (hash-independent) argument order, and exact rationals (``x/3``). A ``Float`` is written
    as the shortest decimal of its double, which reads back as that exact rational: round trips are
    exact for expressions without floats and exact up to this conversion otherwise.

    Raises
    ------
    ExpressionError
        ``expr`` has something the whitelist cannot express (unevaluated integrals, Piecewise,
        relations, complex or infinite numbers, undefined functions, symbols that are not identifiers).
    """
    if isinstance(expr, bool) or not isinstance(expr, (sp.Basic, int, float)):
        raise ExpressionError(f"cannot write {type(expr).__name__} as an expression")
    if isinstance(expr, int):
        expr = sp.Integer(expr)
    elif isinstance(expr, float):
        expr = sp.Float(expr)
    unwritable, unwritable_atoms = _unwritable()
    names = _print_names()
    for node in sp.preorder_traversal(expr):
        if isinstance(node, unwritable) or (node.is_Atom and node in unwritable_atoms):
            raise ExpressionError(f"cannot write {type(node).__name__} ({node}) as text: not in the whitelist")
        if isinstance(node, sp.Function) and type(node) not in names:
            raise ExpressionError(f"cannot write {type(node).__name__} as text: not in the expression whitelist")
    return _whitelist_printer(names).doprint(expr)
