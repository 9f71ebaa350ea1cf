"""Validated parameter values: the allowed interval of a number, the errors that name it.

Shared by the bench record (:mod:`tirebench_model.parameters`) and the friction
families' records (each in its model's module, :mod:`tirebench_model.friction`),
so a family can declare its ranges and units without importing the loader.
"""

from __future__ import annotations

import math
from collections.abc import Mapping
from dataclasses import dataclass


class ParameterError(ValueError):
    """A parameter set is invalid.  ``problems`` lists one message per key."""

    def __init__(self, problems: list[str], source: str = "") -> None:
        self.problems = list(problems)
        self.source = source
        super().__init__(self.one_line())

    def one_line(self) -> str:
        """The error as one line — where, then every problem — so that a CLI's or a node's
        last line of stderr names the file and the key."""
        where = f" in {self.source}" if self.source else ""
        return f"invalid parameters{where}: " + "; ".join(self.problems)


class ParameterWarning(UserWarning):
    """A parameter is physically questionable but kept (e.g. σ2 < 0)."""


@dataclass(frozen=True)
class Range:
    """Allowed interval of a numeric parameter, with its symbol and unit for messages."""

    symbol: str
    unit: str
    low: float = -math.inf
    high: float = math.inf
    low_open: bool = False
    high_open: bool = False
    integer: bool = False

    def contains(self, value: float) -> bool:
        if not math.isfinite(value):
            return False
        above = value > self.low if self.low_open else value >= self.low
        below = value < self.high if self.high_open else value <= self.high
        return above and below

    def describe(self) -> str:
        left = "(" if self.low_open or self.low == -math.inf else "["
        right = ")" if self.high_open or self.high == math.inf else "]"
        kind = "an integer" if self.integer else "a number"
        unit = f" {self.unit}" if self.unit else ""
        return f"{kind} in {left}{self.low:g}, {self.high:g}{right}{unit}"


def positive(symbol: str, unit: str) -> Range:
    return Range(symbol, unit, low=0.0, low_open=True)


def non_negative(symbol: str, unit: str) -> Range:
    return Range(symbol, unit, low=0.0)


def check_values(
    values: Mapping[str, object], ranges: Mapping[str, Range], prefix: str
) -> list[str]:
    """Type and range problems of the numeric ``values`` that ``ranges`` knows."""
    problems = []
    for key, value in values.items():
        allowed = ranges.get(key)
        if allowed is None:
            continue
        if isinstance(value, bool) or not isinstance(value, (int, float)):
            problems.append(
                f"'{prefix}{key}' ({allowed.symbol}) must be {allowed.describe()}, "
                f"got {type(value).__name__} {value!r}"
            )
        elif allowed.integer and not float(value).is_integer():
            problems.append(
                f"'{prefix}{key}' ({allowed.symbol}) = {value!r} must be {allowed.describe()}"
            )
        elif not allowed.contains(float(value)):
            problems.append(
                f"'{prefix}{key}' ({allowed.symbol}) = {value!r} is outside its allowed range: "
                f"{allowed.describe()}"
            )
    return problems


def check_fields(record: object, ranges: Mapping[str, Range], prefix: str) -> list[str]:
    return check_values({key: getattr(record, key) for key in ranges}, ranges, prefix)


def raise_if(problems: list[str], source: str = "") -> None:
    if problems:
        raise ParameterError(problems, source)
