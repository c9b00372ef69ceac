"""Math backends: the same field code runs on one robot (Python floats) or a fleet (numpy arrays).

Every function of the core that does arithmetic takes ``xp``, one of the two namespaces below, and
writes vectors as tuples of components. A component is a float for one robot (the agent process,
which never imports numpy) or an array of shape (N,) for N robots (the vectorized simulator).
Constant components may stay plain floats in either case; they broadcast.
"""

from __future__ import annotations

import math
from functools import cache
from types import SimpleNamespace


def _clip(v, lo, hi):
    return lo if v < lo else hi if v > hi else v


def _where(cond, a, b):
    return a if cond else b


#: One robot: Python floats and the math module (fast for scalars, no numpy import).
SCALAR = SimpleNamespace(
    name="scalar",
    sin=math.sin, cos=math.cos, tan=math.tan,
    asin=math.asin, acos=math.acos, atan=math.atan, atan2=math.atan2,
    sinh=math.sinh, cosh=math.cosh, tanh=math.tanh,
    asinh=math.asinh, acosh=math.acosh, atanh=math.atanh,
    exp=math.exp, log=math.log, sqrt=math.sqrt,
    minimum=min, maximum=max, clip=_clip, where=_where,
    pi=math.pi, e=math.e, inf=math.inf,
)


@cache
def array_backend() -> SimpleNamespace:
    """Fleets: numpy ufuncs with the same names as :data:`SCALAR`."""
    import numpy as np

    return SimpleNamespace(
        name="array",
        sin=np.sin, cos=np.cos, tan=np.tan,
        asin=np.arcsin, acos=np.arccos, atan=np.arctan, atan2=np.arctan2,
        sinh=np.sinh, cosh=np.cosh, tanh=np.tanh,
        asinh=np.arcsinh, acosh=np.arccosh, atanh=np.arctanh,
        exp=np.exp, log=np.log, sqrt=np.sqrt,
        minimum=np.minimum, maximum=np.maximum, clip=np.clip, where=np.where,
        pi=math.pi, e=math.e, inf=math.inf,
    )


def dot(a, b):
    """Sum of products of two component tuples."""
    total = 0.0
    for ai, bi in zip(a, b, strict=True):
        total = total + ai * bi
    return total


def norm(a, xp):
    return xp.sqrt(dot(a, a))


def wrap_angle(a, xp):
    """Angle wrapped to (-pi, pi] as atan2(sin a, cos a)."""
    return xp.atan2(xp.sin(a), xp.cos(a))
