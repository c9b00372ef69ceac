"""A third math backend that writes code: the core's arithmetic traced into straight-line source.

The field, the models and the error norm are written once, on components that are floats (one
robot) or arrays (a fleet) (dgvf.core.backend). Called with :data:`TRACE` as ``xp`` and with
:class:`Sym` components, the same functions record every operation they perform on one robot as
a line of Python, ``v12 = (v3 * v7)``, which dgvf.core.kernel compiles with numba. So the compiled
simulator is not a second copy of the math: it is the math, specialised to a scenario's curves,
gains and model, with the Python-level branches on parameters (``if v_max < inf``) taken once
at trace time.

What cannot be traced is refused with :class:`Untraceable` (a branch on a state value, an array
the size of a fleet that is not a per-robot constant), and the caller falls back to numpy.
Per-robot constants (a formation's points, dgvf.core.curves.Points) enter as arrays of the
group's size; the tracer turns each into a column of a parameter table read as ``P[k, i]``.
"""

from __future__ import annotations

import math
import re
from types import SimpleNamespace

import numpy as np

_NAME = re.compile(r"\bv\d+\b")


class Untraceable(TypeError):
    """The function branches on a value or uses an operation the tracer cannot write."""


class Tape:
    """The lines of one traced function, and the per-robot constants it reads."""

    def __init__(self, group_size: int):
        self.lines: list[str] = []
        self.params: list[np.ndarray] = []   # each (group_size,)
        self.group_size = group_size
        self._seen: dict[str, Sym] = {}      # expression -> its value: each is computed once

    def new(self, expr: str) -> Sym:
        # Values are single assignments, so the same expression of the same operands is the same
        # value, bit for bit: written once (the curves' jets repeat sin and cos of one argument).
        if expr in self._seen:
            return self._seen[expr]
        name = f"v{len(self._seen)}"
        self.lines.append(f"{name} = {expr}")
        sym = self._seen[expr] = Sym(self, name)
        return sym

    def needed(self, outputs: list[str]) -> list[str]:
        """The lines that the outputs' expressions depend on, in order (the rest is dead)."""
        live = set()
        for o in outputs:
            live.update(_NAME.findall(o))
        kept = []
        for line in reversed(self.lines):
            name, expr = line.split(" = ", 1)
            if name in live:
                kept.append(line)
                live.update(_NAME.findall(expr))
        return kept[::-1]

    def operand(self, value) -> str:
        """The source text of an operand: a Sym's name, a literal, or a per-robot constant."""
        if isinstance(value, Sym):
            if value.tape is not self:
                raise Untraceable("a value from another trace")
            return value.name
        if isinstance(value, np.ndarray):
            if value.ndim == 0:
                return literal(float(value))
            if value.shape != (self.group_size,):
                raise Untraceable(f"an array of shape {value.shape} in a group of {self.group_size}")
            k = len(self.params)
            self.params.append(np.asarray(value, dtype=float))
            return self.new(f"P[{k}, i]").name
        if isinstance(value, bool | np.bool_):
            return "True" if value else "False"
        if isinstance(value, int | float | np.floating | np.integer):
            return literal(float(value))
        raise Untraceable(f"an operand of type {type(value).__name__}")


def literal(x: float) -> str:
    """A float as source text that reads back as the same bits."""
    if math.isnan(x):
        return "NAN"
    if math.isinf(x):
        return "INF" if x > 0 else "(-INF)"
    return repr(x)


def _operator(op: str, reflected: bool = False):
    """A binary operator of Sym: ``a op b`` (or ``b op a`` for the reflected form) as a line."""
    def method(self, other):
        return self._bin(op, other, reflected)
    return method


class Sym:
    """A traced value: arithmetic on it appends a line to its tape."""

    __slots__ = ("name", "tape")
    __array_ufunc__ = None  # numpy defers to our reflected operators: array * Sym -> Sym

    def __init__(self, tape: Tape, name: str):
        self.tape, self.name = tape, name

    def _bin(self, op: str, other, reflected: bool = False) -> Sym:
        a, b = self.name, self.tape.operand(other)
        return self.tape.new(f"({b} {op} {a})" if reflected else f"({a} {op} {b})")

    __add__, __radd__ = _operator("+"), _operator("+", reflected=True)
    __sub__, __rsub__ = _operator("-"), _operator("-", reflected=True)
    __mul__, __rmul__ = _operator("*"), _operator("*", reflected=True)
    __truediv__, __rtruediv__ = _operator("/"), _operator("/", reflected=True)
    __pow__, __rpow__ = _operator("**"), _operator("**", reflected=True)
    __lt__, __le__ = _operator("<"), _operator("<=")
    __gt__, __ge__ = _operator(">"), _operator(">=")

    def __neg__(self):
        return self.tape.new(f"(-{self.name})")

    def __pos__(self):
        return self

    def __abs__(self):
        return self.tape.new(f"abs({self.name})")

    def __bool__(self):
        raise Untraceable("a branch on a traced value (use xp.where, xp.minimum, ...)")

    __hash__ = None  # a Sym is not a dictionary key: its value is unknown


def _tape_of(*args) -> Tape | None:
    for a in args:
        if isinstance(a, Sym):
            return a.tape
    return None


def _call(fname: str, python_fn):
    """A function of the backend: a line on the tape for traced arguments, else plain Python."""
    def fn(*args):
        tape = _tape_of(*args)
        if tape is None:
            if any(isinstance(a, np.ndarray) and a.ndim for a in args):
                raise Untraceable(f"{fname} of a per-robot constant")
            return python_fn(*args)
        return tape.new(f"{fname}({', '.join(tape.operand(a) for a in args)})")
    return fn


def _where(cond, a, b):
    tape = _tape_of(cond, a, b)
    if tape is None:
        return a if cond else b
    c, x, y = (tape.operand(v) for v in (cond, a, b))
    return tape.new(f"({x} if {c} else {y})")


def _clip(v, lo, hi):
    return TRACE.minimum(TRACE.maximum(v, lo), hi)


_MATH = ("sin", "cos", "tan", "asin", "acos", "atan", "atan2", "sinh", "cosh", "tanh",
         "asinh", "acosh", "atanh", "exp", "log", "sqrt")

#: The tracing backend: the names of dgvf.core.backend.SCALAR, writing ``math.<name>(...)`` lines.
TRACE = SimpleNamespace(
    name="trace",
    **{f: _call(f"math.{f}", getattr(math, f)) for f in _MATH},
    # min and max as numpy's: NaN wins (Python's min would drop it)
    minimum=_call("fmin_nan", lambda a, b: a if a < b or a != a else b),
    maximum=_call("fmax_nan", lambda a, b: a if a > b or a != a else b),
    clip=_clip, where=_where,
    pi=math.pi, e=math.e, inf=math.inf,
)

#: Helpers the traced lines call, as source for the compiled module (numba compiles them too).
PRELUDE = '''
INF = math.inf
NAN = math.nan


@njit(inline="always")
def fmin_nan(a, b):
    return a if (a < b or a != a) else b


@njit(inline="always")
def fmax_nan(a, b):
    return a if (a > b or a != a) else b
'''


def symbols(tape: Tape, prefix: str, count: int) -> tuple[Sym, ...]:
    """``count`` inputs named prefix0, prefix1, ... (the generated code assigns them)."""
    return tuple(Sym(tape, f"{prefix}{j}") for j in range(count))


def output(tape: Tape, value) -> str:
    """The source text of one output component (a Sym, a float, or a per-robot constant)."""
    return tape.operand(value)
