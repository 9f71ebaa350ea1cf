"""The interface of a smooth scalar time profile (docs/model.md §4).

A profile is a function of time x(t), at least C³, with analytic first,
second and third derivatives.  The same profiles serve two uses:

* the desired roller surface speed v_d(t) [m/s] of a speed-commanded
  maneuver — the controller needs v_d up to its third derivative (§4, §5);
* the commanded slip ratio λ_d(t) [-] or slip velocity s_d(t) [m/s] of a
  slip-commanded maneuver (§4, last paragraph), which needs up to the second.

Profiles carry no unit and no lower bound themselves; the maneuver using
one checks its range (e.g. v_d ≥ v_min).
"""

from __future__ import annotations

import abc
from dataclasses import dataclass

import numpy as np
from numpy.typing import ArrayLike, NDArray

FloatArray = NDArray[np.float64]


@dataclass(frozen=True)
class ProfileDerivatives:
    """A profile and its first three time derivatives at an array of times.

    Attributes:
        value: x(t).
        first: ẋ(t) [unit/s].
        second: ẍ(t) [unit/s²].
        third: x⃛(t) [unit/s³].
    """

    value: FloatArray
    first: FloatArray
    second: FloatArray
    third: FloatArray


class SmoothProfile(abc.ABC):
    """A C³ (or smoother) scalar function of time with analytic derivatives."""

    #: Name used in maneuver files (``type:`` key).
    kind: str

    @abc.abstractmethod
    def evaluate(self, time: ArrayLike) -> ProfileDerivatives:
        """x, ẋ, ẍ, x⃛ at ``time`` [s] (any shape; outputs have that shape)."""

    def time_domain(self) -> tuple[float, float]:
        """Interval [t_start, t_end] of times where the profile is defined.

        Analytic profiles are defined for every time; a profile fitted to
        samples only between its first and last sample.
        """
        return (-np.inf, np.inf)

    @abc.abstractmethod
    def describe(self) -> str:
        """One line for reports, with the defining numbers and their units."""


def as_time_array(time: ArrayLike) -> FloatArray:
    """Time as a float array, rejecting non-finite entries by position."""
    t = np.asarray(time, dtype=float)
    bad = ~np.isfinite(t)
    if np.any(bad):
        first = int(np.flatnonzero(bad.ravel())[0])
        raise ValueError(f"time must be finite; entry {first} is {t.ravel()[first]!r}")
    return t
