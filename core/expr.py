"""Safe arithmetic expressions of one variable, for wind and keyframe fields given as text.

Only numbers, the variable, + - * / ** and a few numpy functions are allowed; anything else
(attribute access, names, calls of other functions) is rejected when the expression is compiled.

    >>> f = compile_expression("-0.2 - 0.2*cos(t)", "t")
    >>> round(float(f(0.0)), 6)
    -0.4
    >>> compile_expression("__import__('os')", "t")
    Traceback (most recent call last):
    ...
    zenswarm.core.errors.ZenswarmError: expression "__import__('os')": call of '__import__' is not allowed (allowed: abs, arctan, cos, cosh, exp, log, sin, sinh, sqrt, tan, tanh)
"""

from __future__ import annotations

import ast
from collections.abc import Callable

import numpy as np

from zenswarm.core.errors import ZenswarmError

_FUNCTIONS = {
    name: getattr(np, name)
    for name in ("sin", "cos", "tan", "exp", "log", "sqrt", "tanh", "sinh", "cosh", "arctan", "abs")
}
_CONSTANTS = {"pi": np.pi, "e": np.e}
_NODES = (
    ast.Expression, ast.BinOp, ast.UnaryOp, ast.Constant, ast.Name, ast.Load, ast.Call,
    ast.Add, ast.Sub, ast.Mult, ast.Div, ast.Pow, ast.USub, ast.UAdd,
)


def compile_expression(text: str, variable: str = "t") -> Callable[[float], float]:
    """Compile ``text`` into ``f(variable)``; raise ``ZenswarmError`` naming what is not allowed."""
    try:
        tree = ast.parse(text.strip(), mode="eval")
    except SyntaxError as exc:
        raise ZenswarmError(f"expression {text!r}: syntax error ({exc.msg})") from None
    for node in ast.walk(tree):
        if not isinstance(node, _NODES):
            raise ZenswarmError(f"expression {text!r}: {type(node).__name__} is not allowed")
        if isinstance(node, ast.Call):
            name = getattr(node.func, "id", None)
            if name not in _FUNCTIONS or node.keywords:
                shown = name or ast.unparse(node.func)
                raise ZenswarmError(
                    f"expression {text!r}: call of {shown!r} is not allowed "
                    f"(allowed: {', '.join(sorted(_FUNCTIONS))})"
                )
        if isinstance(node, ast.Name) and node.id not in _FUNCTIONS | _CONSTANTS | {variable: None}:
            raise ZenswarmError(f"expression {text!r}: unknown name {node.id!r} (the variable is {variable!r})")
        if isinstance(node, ast.Constant) and not isinstance(node.value, int | float):
            raise ZenswarmError(f"expression {text!r}: only numbers are allowed as constants")
    code = compile(tree, "<expression>", "eval")
    namespace = {**_FUNCTIONS, **_CONSTANTS}

    def evaluate(value):
        return eval(code, {"__builtins__": {}}, {**namespace, variable: value})  # noqa: S307 (checked AST)

    return evaluate
