"""A small, safe expression language for the pose of a robot description, parsed into CasADi SX.

The pose p(X), R(X) of a description is written as text in the task coordinates, e.g.
``"-z*tan(alpha)"``. The text is parsed by Python's own parser (``ast``, mode "eval") and then
translated node by node; nothing is ever evaluated by Python. Allowed:

- numbers, the constant ``pi``, and the names given by the caller (the task coordinates and
  earlier definitions);
- ``+ - * /``, unary ``+ -`` and ``**`` (the exponent a number, or any expression);
- calls of the functions of FUNCTIONS (sin, cos, tan, sqrt, atan2) with positional arguments.

Anything else (attributes, subscripts, keywords, comparisons, other functions or names) is an
ExpressionError that names the offending symbol, so a description with a typo in a coordinate
name is refused with that name.
"""

from __future__ import annotations

import ast
import math
from collections.abc import Callable, Mapping
from typing import TypeAlias

import casadi as ca

from .errors import ExpressionError as ExpressionError

#: What a node of an expression stands for: a number while it is constant (folded, so that a
#: constant subexpression costs no operations), else an SX.
_Value: TypeAlias = "ca.SX | float"

#: Functions an expression may call, with their number of arguments.
FUNCTIONS: dict[str, tuple[int, Callable[..., _Value]]] = {
    "sin": (1, ca.sin), "cos": (1, ca.cos), "tan": (1, ca.tan), "sqrt": (1, ca.sqrt),
    "atan2": (2, ca.atan2)}
CONSTANTS = {"pi": math.pi}
MAX_LENGTH = 2000  # characters: a pose expression is a formula, not a program





def _binary(op: ast.operator, a: _Value, b: _Value) -> _Value:
    if isinstance(op, ast.Add):
        return a + b
    if isinstance(op, ast.Sub):
        return a - b
    if isinstance(op, ast.Mult):
        return a * b
    if isinstance(op, ast.Div):
        return a / b
    if isinstance(op, ast.Pow):
        if isinstance(b, float) and b == 2.0:
            return a * a
        return a ** b
    raise ExpressionError(f"operator {type(op).__name__} is not allowed (use + - * / **)")


def names_in(text: str) -> set[str]:
    """The bare names an expression refers to (not the functions it calls).

    Parameters
    ----------
    text : str
        An expression (module docstring).

    Returns
    -------
    set of str

    Raises
    ------
    ExpressionError
        If the text is not an expression.

    Examples
    --------
    >>> from prm_sync.codegen.expressions import names_in
    >>> sorted(names_in("-z*tan(alpha) + r_b"))
    ['alpha', 'r_b', 'z']
    """
    tree = _parse(text)
    called = {id(n.func) for n in ast.walk(tree) if isinstance(n, ast.Call)}
    return {n.id for n in ast.walk(tree) if isinstance(n, ast.Name) and id(n) not in called}


def _parse(text: str) -> ast.Expression:
    if not isinstance(text, str):
        raise ExpressionError(f"expected an expression as a string, got {text!r}")
    if len(text) > MAX_LENGTH:
        raise ExpressionError(f"longer than {MAX_LENGTH} characters")
    if not text.strip():
        raise ExpressionError("empty expression")
    try:
        return ast.parse(text.strip(), mode="eval")
    except SyntaxError as exc:
        raise ExpressionError(f"not an expression: {exc.msg}") from None


def parse(text: str, symbols: Mapping[str, ca.SX]) -> ca.SX:
    """The CasADi expression (SX) of a text.

    Parameters
    ----------
    text : str
        An expression (module docstring).
    symbols : mapping of str to casadi.SX
        Each allowed name and its SX.

    Returns
    -------
    casadi.SX

    Raises
    ------
    ExpressionError
        For a name not in `symbols`, a function or operator not allowed, or text that is not
        an expression.

    Examples
    --------
    >>> import casadi as ca
    >>> from prm_sync.codegen.expressions import parse
    >>> z = ca.SX.sym("z")
    >>> float(ca.Function("f", [z], [parse("2*z + 1", {"z": z})])(3.0))
    7.0
    """
    tree = _parse(text)

    def visit(node: ast.AST) -> _Value:
        if isinstance(node, ast.Expression):
            return visit(node.body)
        if isinstance(node, ast.Constant):
            if isinstance(node.value, bool) or not isinstance(node.value, (int, float)):
                raise ExpressionError(f"constant {node.value!r} is not a number")
            if not math.isfinite(node.value):
                raise ExpressionError(f"constant {node.value!r} is not finite")
            return float(node.value)
        if isinstance(node, ast.Name):
            if node.id in symbols:
                return symbols[node.id]
            if node.id in CONSTANTS:
                return CONSTANTS[node.id]
            known = ", ".join(sorted(symbols)) or "none"
            raise ExpressionError(f"unknown symbol {node.id!r} (known: {known}, pi)")
        if isinstance(node, ast.UnaryOp):
            x = visit(node.operand)
            if isinstance(node.op, ast.USub):
                return -x
            if isinstance(node.op, ast.UAdd):
                return x
            raise ExpressionError(f"operator {type(node.op).__name__} is not allowed")
        if isinstance(node, ast.BinOp):
            return _binary(node.op, visit(node.left), visit(node.right))
        if isinstance(node, ast.Call):
            if not isinstance(node.func, ast.Name):
                raise ExpressionError("only the functions "
                                      f"{', '.join(FUNCTIONS)} may be called")
            name = node.func.id
            if name not in FUNCTIONS:
                raise ExpressionError(f"unknown function {name!r} (allowed: "
                                      f"{', '.join(FUNCTIONS)})")
            n_args, fn = FUNCTIONS[name]
            if node.keywords or len(node.args) != n_args:
                raise ExpressionError(f"{name} takes {n_args} positional argument"
                                      f"{'s' if n_args > 1 else ''}")
            args = [visit(a) for a in node.args]
            if all(isinstance(a, float) for a in args):
                return float(fn(*args))
            return fn(*args)
        what = type(node).__name__
        raise ExpressionError(f"{what} is not allowed in an expression")

    out = visit(tree)
    return ca.SX(out) if isinstance(out, float) else out
