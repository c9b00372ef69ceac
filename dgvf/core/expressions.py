"""User expressions such as ``"20*(cos(s) + 0.1*sin(3*s))"``: checked, never executed as code.

An expression is parsed with :mod:`ast` and accepted only if every node is a number, a known
variable or parameter, ``pi`` / ``e``, ``+ - * / **``, unary ``-``, or a call of one of
:data:`FUNCTIONS` with one argument. Only such a tree is compiled, so a scenario file cannot reach
attributes, builtins, imports or anything else. Numbers become floats (``9**9**9`` overflows instead
of computing a huge integer).

Exact first and second derivatives come from sympy. Importing sympy costs about 0.35 s and 37 MB,
which matters when every robot is a process, so derivatives are cached on disk as expression text
(checked again like user input when read back); robot processes started after ``dgvf check``,
``dgvf sim`` or ``dgvf run`` has loaded the scenario do not import sympy at all.
"""

from __future__ import annotations

import ast
import json
import math
import os
from collections.abc import Callable, Mapping
from dataclasses import dataclass, field
from functools import cached_property, lru_cache
from pathlib import Path

#: Functions an expression may call (all smooth on their domains; abs, floor, min... are not C2).
FUNCTIONS = (
    "sin", "cos", "tan", "asin", "acos", "atan", "sinh", "cosh", "tanh",
    "asinh", "acosh", "atanh", "exp", "log", "sqrt",
)
CONSTANTS = {"pi": math.pi, "e": math.e, "E": math.e}
MAX_LENGTH = 2000
_OPERATORS = {ast.Add: "+", ast.Sub: "-", ast.Mult: "*", ast.Div: "/", ast.Pow: "**"}
_CACHE_VERSION = "1"


class ExpressionError(ValueError):
    """An expression that is not allowed or not valid; the message names the offending part."""


def check(text: str, variables: tuple[str, ...], parameters: Mapping[str, float] = ()) -> ast.Expression:
    """Parse ``text`` and return its tree if it uses only allowed parts, else raise ExpressionError."""
    if not isinstance(text, str):
        raise ExpressionError(f"expected an expression string, got {type(text).__name__}")
    if len(text) > MAX_LENGTH:
        raise ExpressionError(f"expression longer than {MAX_LENGTH} characters")
    if not text.strip():
        raise ExpressionError("empty expression")
    try:
        tree = ast.parse(text.strip(), mode="eval")
    except SyntaxError as e:
        raise ExpressionError(f"invalid syntax in {text!r} at column {e.offset}: {e.msg}") from None
    names = set(variables) | set(parameters) | set(CONSTANTS)
    source = text.strip()

    def part(node: ast.AST) -> str:
        return ast.get_source_segment(source, node) or ast.dump(node)

    def visit(node: ast.AST, depth: int = 0) -> None:
        if depth > 200:
            raise ExpressionError("expression nested too deeply")
        if isinstance(node, ast.Expression):
            visit(node.body, depth + 1)
        elif isinstance(node, ast.BinOp):
            if type(node.op) not in _OPERATORS:
                raise ExpressionError(f"operator not allowed in {part(node)!r}; use + - * / **")
            visit(node.left, depth + 1)
            visit(node.right, depth + 1)
        elif isinstance(node, ast.UnaryOp):
            if not isinstance(node.op, ast.USub | ast.UAdd):
                raise ExpressionError(f"operator not allowed in {part(node)!r}")
            visit(node.operand, depth + 1)
        elif isinstance(node, ast.Call):
            if not isinstance(node.func, ast.Name) or node.func.id not in FUNCTIONS:
                raise ExpressionError(
                    f"{part(node.func)!r} is not an allowed function; allowed: {', '.join(FUNCTIONS)}")
            if len(node.args) != 1 or node.keywords:
                raise ExpressionError(f"{part(node)!r}: {node.func.id}() takes exactly one argument")
            visit(node.args[0], depth + 1)
        elif isinstance(node, ast.Name):
            if node.id not in names:
                known = ", ".join(sorted(set(variables) | set(parameters))) or "none"
                raise ExpressionError(
                    f"unknown name {node.id!r}; variables and parameters here: {known}; constants: pi, e")
        elif isinstance(node, ast.Constant):
            if isinstance(node.value, bool) or not isinstance(node.value, int | float):
                raise ExpressionError(f"{part(node)!r} is not a number")
            node.value = float(node.value)
        else:
            raise ExpressionError(f"{part(node)!r} is not allowed in an expression")

    visit(tree)
    return tree


def compile_function(text: str, variables: tuple[str, ...], xp,
                     parameters: Mapping[str, float] = ()) -> Callable:
    """A function of ``variables`` evaluating the checked expression with backend ``xp``."""
    tree = check(text, variables, parameters)
    lam = ast.Expression(body=ast.Lambda(
        args=ast.arguments(posonlyargs=[], args=[ast.arg(arg=v) for v in variables],
                           kwonlyargs=[], kw_defaults=[], defaults=[]),
        body=tree.body))
    ast.fix_missing_locations(lam)
    env = {"__builtins__": {}, **CONSTANTS, **dict(parameters)}
    env.update({name: getattr(xp, name) for name in FUNCTIONS})
    return eval(compile(lam, "<expression>", "eval"), env)  # the tree holds only checked nodes


def evaluate(text: str, values: Mapping[str, float], parameters: Mapping[str, float] = ()) -> float:
    """Evaluate once with floats, e.g. an offset ``"2*pi*i/10"`` for robot ``i``."""
    fn = _scalar_function(text, tuple(values), tuple(dict(parameters).items()))
    try:
        value = float(fn(*values.values()))
    except (ValueError, ZeroDivisionError, OverflowError) as e:
        raise ExpressionError(f"{text!r} cannot be evaluated at {dict(values)}: {e}") from None
    if not math.isfinite(value):
        raise ExpressionError(f"{text!r} is not finite at {dict(values)}")
    return value


@lru_cache(maxsize=256)
def _scalar_function(text: str, names: tuple[str, ...], parameters: tuple) -> Callable:
    """compile_function with floats, compiled once per expression (a group's offset expression is
    evaluated once per robot)."""
    from dgvf.core.backend import SCALAR

    return compile_function(text, names, SCALAR, dict(parameters))


# --- exact derivatives --------------------------------------------------------------------------

def _cache_dir() -> Path:
    root = os.environ.get("DGVF_CACHE_DIR") or os.path.join(
        os.environ.get("XDG_CACHE_HOME") or os.path.expanduser("~/.cache"), "dgvf")
    return Path(root) / "expressions"


def _to_sympy(node: ast.AST, sp, symbols: dict):
    if isinstance(node, ast.Expression):
        return _to_sympy(node.body, sp, symbols)
    if isinstance(node, ast.BinOp):
        a, b = _to_sympy(node.left, sp, symbols), _to_sympy(node.right, sp, symbols)
        op = type(node.op)
        if op is ast.Add:
            return a + b
        if op is ast.Sub:
            return a - b
        if op is ast.Mult:
            return a * b
        if op is ast.Div:
            return a / b
        return a**b
    if isinstance(node, ast.UnaryOp):
        v = _to_sympy(node.operand, sp, symbols)
        return -v if isinstance(node.op, ast.USub) else v
    if isinstance(node, ast.Call):
        return getattr(sp, node.func.id)(_to_sympy(node.args[0], sp, symbols))
    if isinstance(node, ast.Name):
        if node.id == "pi":
            return sp.pi
        if node.id in ("e", "E"):
            return sp.E
        return symbols.setdefault(node.id, sp.Symbol(node.id, real=True))
    if isinstance(node, ast.Constant):
        value = node.value
        return sp.Integer(int(value)) if float(value).is_integer() else sp.Float(repr(value))
    raise ExpressionError(f"cannot differentiate {ast.dump(node)}")  # unreachable after check()


def derivative_texts(text: str, variable: str, parameters: Mapping[str, float] = ()) -> tuple[str, str]:
    """First and second derivatives of ``text`` with respect to ``variable``, as expression text."""
    tree = check(text, (variable,), parameters)
    import hashlib  # here: hashlib loads OpenSSL, which robot processes without expressions skip

    key = hashlib.sha256(f"{_CACHE_VERSION}\0{variable}\0{sorted(parameters)}\0{text.strip()}"
                         .encode()).hexdigest()
    path = _cache_dir() / f"{key}.json"
    try:
        cached = json.loads(path.read_text())
        if cached.get("text") == text.strip():
            return cached["d1"], cached["d2"]
    except (OSError, ValueError, KeyError, AttributeError):
        pass
    import sympy as sp  # only here: see the module docstring

    symbols: dict = {}
    expr = _to_sympy(tree, sp, symbols)
    s = symbols.setdefault(variable, sp.Symbol(variable, real=True))
    d1 = sp.diff(expr, s)
    d2 = sp.diff(d1, s)
    texts = (sp.sstr(d1), sp.sstr(d2))
    try:
        path.parent.mkdir(parents=True, exist_ok=True)
        tmp = path.with_suffix(f".{os.getpid()}.tmp")
        tmp.write_text(json.dumps({"text": text.strip(), "d1": texts[0], "d2": texts[1]}))
        os.replace(tmp, path)
    except OSError:
        pass  # a read-only cache only costs time
    return texts


@dataclass(frozen=True)
class Expression1D:
    """A scalar function of one variable with exact first and second derivatives."""

    text: str
    variable: str = "s"
    parameters: tuple[tuple[str, float], ...] = ()
    _compiled: dict = field(default_factory=dict, compare=False, repr=False)

    def __post_init__(self):
        check(self.text, (self.variable,), dict(self.parameters))

    @cached_property
    def derivatives(self) -> tuple[str, str]:
        return derivative_texts(self.text, self.variable, dict(self.parameters))

    def jet(self, xp) -> Callable:
        """``fn(s) -> (value, first, second)`` for backend ``xp``."""
        fn = self._compiled.get(xp.name)
        if fn is None:
            params = dict(self.parameters)
            fs = [compile_function(t, (self.variable,), xp, params)
                  for t in (self.text, *self.derivatives)]
            zero = 0.0

            def fn(s, fs=fs):
                # A constant derivative evaluates to a float; add 0*s so shapes follow s.
                return tuple(f(s) + zero * s for f in fs)

            self._compiled[xp.name] = fn
        return fn
