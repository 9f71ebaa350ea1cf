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
from collections.abc import Callable, Sequence
from dataclasses import dataclass
from typing import Protocol, SupportsFloat, TypeAlias

import numpy as np
from numpy.typing import ArrayLike, NDArray

#: What a formula computes with: a Python float (:data:`FLOAT`) or a numpy array (:data:`ARRAY`).
Value: TypeAlias = float | NDArray[np.float64]
#: A condition of ``where``: a bool for floats, a boolean array for arrays.
Condition: TypeAlias = bool | NDArray[np.bool_]


class Ops(Protocol):
    """The elementary functions a friction formula uses, for floats or for arrays.

    Read-only members, so a frozen dataclass of functions (:data:`ARRAY`, :data:`FLOAT`)
    satisfies it; the functions are looked up once per call like any attribute.
    """

    @property
    def where(self) -> Callable[[Condition, Value, Value], Value]: ...
    @property
    def absolute(self) -> Callable[[Value], Value]: ...
    @property
    def exp(self) -> Callable[[Value], Value]: ...
    @property
    def expm1(self) -> Callable[[Value], Value]: ...
    @property
    def minimum(self) -> Callable[[Value, Value], Value]: ...
    @property
    def sign(self) -> Callable[[Value], Value]: ...
    @property
    def poly(self) -> Callable[[Sequence[float], Value], Value]: ...
    @property
    def atan(self) -> Callable[[Value], Value]: ...
    @property
    def sin(self) -> Callable[[Value], Value]: ...
    @property
    def cos(self) -> Callable[[Value], Value]: ...


@dataclass(frozen=True)
class ElementaryOps:
    """One implementation of :class:`Ops` (a table of functions)."""

    where: Callable[[Condition, Value, Value], Value]
    absolute: Callable[[Value], Value]
    exp: Callable[[Value], Value]
    expm1: Callable[[Value], Value]
    minimum: Callable[[Value, Value], Value]
    sign: Callable[[Value], Value]
    poly: Callable[[Sequence[float], Value], Value]
    atan: Callable[[Value], Value]
    sin: Callable[[Value], Value]
    cos: Callable[[Value], Value]


# The float implementations are typed on Value so that one table type serves both; FLOAT is
# only ever called with floats (the models pick it for a scalar pair, scalar_pair).
def _horner(coefficients: Sequence[float], x: Value) -> Value:
    value: Value = 0.0
    for coefficient in coefficients:
        value = value * x + coefficient
    return value


def _sign(x: Value) -> Value:
    return 1.0 if x > 0.0 else (-1.0 if x < 0.0 else 0.0)


def _pick(condition: Condition, if_true: Value, if_false: Value) -> Value:
    return if_true if condition else if_false


def _smaller(first: Value, second: Value) -> Value:
    return min(first, second)  # floats only (see above)


def _float_function(function: Callable[[float], float]) -> Callable[[Value], Value]:
    # math's functions (and abs) take floats; FLOAT passes them floats only (see above).
    return function  # type: ignore[return-value]


#: numpy ufuncs, for arrays (and 0-d arrays).
ARRAY: Ops = ElementaryOps(
    where=np.where,
    absolute=np.absolute,
    exp=np.exp,
    expm1=np.expm1,
    minimum=np.minimum,
    sign=np.sign,
    poly=np.polyval,  # type: ignore[arg-type]  # numpy's overloads: coefficients as an array
    atan=np.arctan,
    sin=np.sin,
    cos=np.cos,
)
#: the math module, for Python floats.
FLOAT: Ops = ElementaryOps(
    where=_pick,
    absolute=_float_function(abs),
    exp=_float_function(math.exp),
    expm1=_float_function(math.expm1),
    minimum=_smaller,
    sign=_sign,
    poly=_horner,
    atan=_float_function(math.atan),
    sin=_float_function(math.sin),
    cos=_float_function(math.cos),
)


def _floats(first: object, second: object) -> tuple[float, float] | None:
    """Both as Python floats when both are floats (the per-sample callers' case)."""
    if isinstance(first, float) and isinstance(second, float):
        return float(first), float(second)
    return None


def scalar_pair(first: ArrayLike, second: ArrayLike) -> tuple[float, float] | None:
    """Both arguments as floats when both are single numbers; None when either is an array.

    A model evaluates a single (s, ω2) with :data:`FLOAT` and anything else with :data:`ARRAY`.
    """
    pair = _floats(first, second)
    if (
        pair is not None
        or isinstance(first, np.ndarray)
        or isinstance(second, np.ndarray)
        or np.ndim(first) != 0
        or np.ndim(second) != 0
    ):
        return pair
    if isinstance(first, SupportsFloat) and isinstance(second, SupportsFloat):
        return float(first), float(second)
    return None
