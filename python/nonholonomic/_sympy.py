"""SymPy expressions → the model-file expression language (converted once;
Rust evaluates them with its automatic-differentiation scalars)."""

from __future__ import annotations

import math
from typing import Any, Iterable, Mapping, Sequence

__all__ = ["to_expression", "symbol_name", "model_toml", "toml_string"]

#: SymPy function name → model-file function name.
_FUNCTIONS = {
    "sin": "sin", "cos": "cos", "tan": "tan", "exp": "exp", "log": "ln",
    "sqrt": "sqrt", "Abs": "abs", "sinh": "sinh", "cosh": "cosh", "tanh": "tanh",
    "asin": "asin", "acos": "acos", "atan": "atan",
}
#: Reciprocal functions written through the ones above.
_RECIPROCAL = {"sec": "cos", "csc": "sin", "cot": "tan"}

_KNOWN = ", ".join(sorted(set(_FUNCTIONS) | set(_RECIPROCAL)))


def symbol_name(s: Any) -> str:
    """The name of a SymPy symbol, or a string used as a name."""
    name = getattr(s, "name", s)
    if not isinstance(name, str):
        raise TypeError(f"expected a SymPy Symbol or a name, got {s!r}")
    if not name.isidentifier() or not name.isascii():
        raise ValueError(
            f"name '{name}' cannot be used in a model: names are ASCII letters, digits and _ "
            "(not starting with a digit)"
        )
    return name


def _number(x: float) -> str:
    if not math.isfinite(x):
        raise ValueError(f"the number {x} is not finite; a model needs finite numbers")
    return repr(float(x))


def to_expression(e: Any) -> str:
    """Translate one SymPy expression (or a number) into the model-file
    expression language; raise ``ValueError`` naming what it cannot translate."""
    import sympy as sp  # type: ignore[import-untyped, unused-ignore]

    e = sp.sympify(e)
    return _tr(e, sp)


def _tr(e: Any, sp: Any) -> str:
    if e.is_Symbol:
        return symbol_name(e)
    if e is sp.pi:
        return "pi"
    if e is sp.E:
        return "exp(1)"
    if e.is_Integer:
        return str(int(e)) if int(e) >= 0 else f"(-{-int(e)})"
    if e.is_Rational:
        p, q = int(e.p), int(e.q)
        return f"({p}/{q})" if p >= 0 else f"(-({-p}/{q}))"
    if e.is_Float or e.is_Number:
        if e.is_real is False or e.is_finite is False:
            raise ValueError(f"cannot translate {e}: a model needs finite real numbers")
        v = float(e)
        return _number(v) if v >= 0 else f"(-{_number(-v)})"
    if e.is_Add:
        return "(" + " + ".join(_tr(a, sp) for a in e.args) + ")"
    if e.is_Mul:
        return "(" + "*".join(_tr(a, sp) for a in e.args) + ")"
    if e.is_Pow:
        base, ex = e.args
        if ex == sp.Rational(1, 2):
            return f"sqrt({_tr(base, sp)})"
        if ex == sp.Rational(-1, 2):
            return f"(1/sqrt({_tr(base, sp)}))"
        if ex.is_Integer:
            n = int(ex)
            if n < 0:
                return f"(1/({_tr(base, sp)})^{-n})"
            return f"(({_tr(base, sp)})^{n})"
        if ex.is_number:
            return f"(({_tr(base, sp)})^({_tr(ex, sp)}))"
        if base is sp.E:
            return f"exp({_tr(ex, sp)})"
        # A state-dependent exponent: a^b = exp(b ln a), so that derivatives propagate.
        return f"exp({_tr(ex, sp)}*ln({_tr(base, sp)}))"
    if e.is_Function:
        name = type(e).__name__
        if name in _FUNCTIONS and len(e.args) == 1:
            return f"{_FUNCTIONS[name]}({_tr(e.args[0], sp)})"
        if name in _RECIPROCAL and len(e.args) == 1:
            return f"(1/{_RECIPROCAL[name]}({_tr(e.args[0], sp)}))"
        raise ValueError(
            f"cannot translate {e} (function '{name}') into a model: the model-file language "
            f"has + - * / ^, pi and the functions {_KNOWN}; rewrite it with those"
        )
    raise ValueError(
        f"cannot translate {e} ({type(e).__name__}) into a model: the model-file language "
        f"has numbers, symbols, + - * / ^, pi and the functions {_KNOWN}"
    )


def toml_string(s: str) -> str:
    """A TOML basic string."""
    return '"' + s.replace("\\", "\\\\").replace('"', '\\"') + '"'


def _rows(matrix: Any) -> list[list[Any]]:
    if hasattr(matrix, "tolist") and hasattr(matrix, "shape"):
        rows = matrix.tolist()
    else:
        rows = [list(r) if isinstance(r, (list, tuple)) else [r] for r in matrix]
    return [list(r) if isinstance(r, (list, tuple)) else [r] for r in rows]


def model_toml(
    name: str,
    states: Sequence[str],
    inputs: Sequence[str],
    params: Mapping[str, float],
    angles: Iterable[str],
    *,
    description: str = "",
    fields: tuple[list[str] | None, list[list[str]]] | None = None,
    constraints: tuple[list[list[str]], list[str], list[str]] | None = None,
    task: Mapping[str, Any] | None = None,
) -> str:
    """The text of a model file."""
    angle_set = set(angles)
    unknown = angle_set - set(states)
    if unknown:
        raise ValueError(
            f"angles names {', '.join(sorted(unknown))}, which are not states; the states are {', '.join(states)}"
        )
    out = [f"name = {toml_string(name)}"]
    if description:
        out.append(f"description = {toml_string(description)}")
    for s in states:
        out.append("\n[[state]]")
        out.append(f"name = {toml_string(s)}")
        if s in angle_set:
            out.append("angle = true")
    for u in inputs:
        out.append("\n[[input]]")
        out.append(f"name = {toml_string(u)}")
    if params:
        out.append("\n[params]")
        for k, v in params.items():
            out.append(f"{k} = {_number(float(v))}")
    if fields is not None:
        f, g = fields
        out.append("\n[fields]")
        if f is not None:
            out.append("f = [" + ", ".join(toml_string(x) for x in f) + "]")
        out.append("g = [")
        for row in g:
            out.append("    [" + ", ".join(toml_string(x) for x in row) + "],")
        out.append("]")
    if constraints is not None:
        a, b, controls = constraints
        out.append("\n[constraints]")
        out.append("a = [" + ", ".join("[" + ", ".join(toml_string(x) for x in r) + "]" for r in a) + "]")
        out.append("b = [" + ", ".join(toml_string(x) for x in b) + "]")
        out.append("controls = [" + ", ".join(toml_string(x) for x in controls) + "]")
    if task is not None:
        out.append("\n[task]")
        if task.get("name"):
            out.append(f"name = {toml_string(str(task['name']))}")
        out.append("start = [" + ", ".join(_number(float(x)) for x in task["start"]) + "]")
        out.append("goal = [" + ", ".join(_number(float(x)) for x in task["goal"]) + "]")
        if task.get("horizon") is not None:
            out.append(f"horizon = {_number(float(task['horizon']))}")
    return "\n".join(out) + "\n"
