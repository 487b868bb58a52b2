"""Angle expressions: a number or a short arithmetic expression of ``pi`` (``"-pi/1.7"``,
``"4*pi/3"``) [rad], as the paper writes them. A leaf module (the standard library only): the
paths' readers (:mod:`apf_mj.paths`) use it as the scenario reader does."""

from __future__ import annotations

import ast
import math
import operator
from collections.abc import Callable
from typing import Any, cast

__all__ = ["MAX_EXPRESSION_DEPTH", "MAX_EXPRESSION_LENGTH", "parse_angle"]

#: Longest angle expression [characters] and deepest nesting of its operators.
MAX_EXPRESSION_LENGTH = 200
MAX_EXPRESSION_DEPTH = 32

_OPS: dict[type, Callable[..., Any]] = {
    ast.Add: operator.add,
    ast.Sub: operator.sub,
    ast.Mult: operator.mul,
    ast.Div: operator.truediv,
    ast.Pow: operator.pow,
    ast.USub: operator.neg,
    ast.UAdd: operator.pos,
}
_ERRORS = (
    SyntaxError,
    ValueError,
    ZeroDivisionError,
    TypeError,
    OverflowError,
    RecursionError,
    MemoryError,
)


def _real(x: Any, shown: str) -> float:
    if not isinstance(x, float) or not math.isfinite(x):  # (-1)**0.5 is complex
        raise ValueError(shown)
    return x


def _evaluate(node: ast.AST, depth: int, shown: str) -> float:
    """The value of one node of the parsed expression (numbers, ``pi``, + - * / **)."""
    if depth > MAX_EXPRESSION_DEPTH:
        raise ValueError(shown)
    if isinstance(node, ast.Expression):
        return _evaluate(node.body, depth, shown)
    if isinstance(node, ast.Constant) and type(node.value) in (int, float):
        return _real(float(cast("int | float", node.value)), shown)
    if isinstance(node, ast.Name) and node.id == "pi":
        return math.pi
    if isinstance(node, ast.BinOp) and type(node.op) in _OPS:
        a = _evaluate(node.left, depth + 1, shown)
        b = _evaluate(node.right, depth + 1, shown)
        return _real(_OPS[type(node.op)](a, b), shown)
    if isinstance(node, ast.UnaryOp) and type(node.op) in _OPS:
        return _real(_OPS[type(node.op)](_evaluate(node.operand, depth + 1, shown)), shown)
    raise ValueError(shown)


def parse_angle(text: str) -> float:
    """Evaluate a number or an arithmetic expression of ``pi`` ("-pi/1.7", "4*pi/3") [rad].

    At most :data:`MAX_EXPRESSION_LENGTH` characters and :data:`MAX_EXPRESSION_DEPTH` nested
    operators; the value (and every intermediate one) must be a finite real number.

    Raises:
        ValueError: anything else, with a one-line message.
    """
    if not isinstance(text, str):
        raise ValueError(f"expected a string, got {type(text).__name__}")
    text = text.strip()
    shown = text if len(text) <= 40 else text[:37] + "..."
    if len(text) > MAX_EXPRESSION_LENGTH:
        raise ValueError(
            f"an expression of at most {MAX_EXPRESSION_LENGTH} characters, got {len(text)}: "
            f"{shown!r}"
        )
    try:
        return _evaluate(ast.parse(text, mode="eval"), 0, shown)
    except _ERRORS:
        raise ValueError(
            f"cannot read {shown!r} as a finite number or an expression of pi (operators "
            f"+ - * / **, at most {MAX_EXPRESSION_DEPTH} deep)"
        ) from None
