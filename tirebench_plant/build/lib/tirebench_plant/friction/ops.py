"""Elementary operations for plain floats or numpy arrays, so each formula is written once.

The friction maps are evaluated two ways: on arrays (trajectory generation,
peak search grids) and on single values (the controller and the plant, once
per sample or sub-step), where numpy's per-call overhead would dominate.
A map's formulas take an ``ops`` argument, :data:`ARRAY` or :data:`FLOAT`;
both provide the same functions.  ``where`` evaluates both branches, so every
formula feeds the unused branch a harmless placeholder (never a 0 that would
be divided by).
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from types import SimpleNamespace
from typing import Any

import numpy as np


def _horner(coefficients: Sequence[float], x: float) -> float:
    value = 0.0
    for coefficient in coefficients:
        value = value * x + coefficient
    return value


def _sign(x: float) -> float:
    return 1.0 if x > 0.0 else (-1.0 if x < 0.0 else 0.0)


#: numpy ufuncs, for arrays (and 0-d arrays).
ARRAY = SimpleNamespace(
    where=np.where,
    exp=np.exp,
    expm1=np.expm1,
    minimum=np.minimum,
    sign=np.sign,
    poly=np.polyval,
    atan=np.arctan,
    sin=np.sin,
    cos=np.cos,
)
#: the math module, for Python floats.
FLOAT = SimpleNamespace(
    where=lambda condition, if_true, if_false: if_true if condition else if_false,
    exp=math.exp,
    expm1=math.expm1,
    minimum=min,
    sign=_sign,
    poly=_horner,
    atan=math.atan,
    sin=math.sin,
    cos=math.cos,
)


def is_scalar_pair(first: Any, second: Any) -> bool:
    """True when both arguments are single numbers (not arrays of any size)."""
    return (
        np.ndim(first) == 0
        and np.ndim(second) == 0
        and not isinstance(first, np.ndarray)
        and not isinstance(second, np.ndarray)
    )
