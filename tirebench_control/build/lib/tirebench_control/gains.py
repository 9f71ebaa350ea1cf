"""Controller gains, validated, and built from ROS-style parameter mappings.

Each gains record is a frozen dataclass whose fields carry their :class:`Gain`:
symbol, unit, allowed range, what the gain is and whether a run may change it.
That table is the only statement of them: the records check their values with
it, the controller node declares its ``gains.<name>`` parameters from it
(:func:`gain_table`).  A value that is not a finite number in its allowed range
raises :class:`GainError` naming the gain, its symbol, the value and the range
(the same rule the bench parameters follow).

Defaults are those of docs/model.md §5: f = 50 1/s, β = 500 1/s, γ2 = 1
A²·s²/m², control period 1 ms, k_ω = 0 (the thesis controller).

Records are registered by their ``type`` (:func:`gains_record`): a control law
outside this module registers its own record the same way
(:mod:`tirebench_control.controller_registry`).
"""

from __future__ import annotations

import math
from collections.abc import Callable, Mapping
from dataclasses import Field, dataclass, field, fields
from typing import ClassVar, Protocol, TypeVar

from tirebench_params.ranges import Range

#: Key of a field's :class:`Gain` in its dataclass metadata.
GAIN = "tirebench_gain"


class GainError(ValueError):
    """Controller gains are invalid; ``problems`` lists one message per gain."""

    def __init__(self, problems: list[str]) -> None:
        self.problems = list(problems)
        super().__init__("invalid controller gains:\n  " + "\n  ".join(self.problems))


@dataclass(frozen=True)
class Gain:
    """What one gain is.

    Attributes:
        meaning: what it does, in words (``"slip error decay rate"``).
        allowed: its symbol, unit and allowed interval; ``None`` for a flag (true or false).
        note: said after the unit in the node's parameter description.
        fixed: set when the law is made (by the controller kind or the control period), so a
            running node shows it read-only.
    """

    meaning: str
    allowed: Range | None = None
    note: str = ""
    fixed: bool = False

    def description(self) -> str:
        """One line: symbol, meaning, [unit] and the note (the node's parameter description)."""
        if self.allowed is None:
            return f"{self.meaning}{self.note}"
        return f"{self.allowed.symbol}, {self.meaning} [{self.allowed.unit or '-'}]{self.note}"

    def problem(self, name: str, value: object) -> str | None:
        """Why ``value`` is not allowed for the gain ``name``; ``None`` if it is."""
        if self.allowed is None:
            if isinstance(value, bool):
                return None
            return f"'{name}' must be true or false, got {value!r}"
        allowed = self.allowed
        left = "(" if allowed.low_open or allowed.low == -math.inf else "["
        right = ")" if allowed.high_open or allowed.high == math.inf else "]"
        unit = f" {allowed.unit}" if allowed.unit else ""
        rule = f"a finite number in {left}{allowed.low:g}, {allowed.high:g}{right}{unit}"
        if isinstance(value, bool) or not isinstance(value, (int, float)):
            return (
                f"'{name}' ({allowed.symbol}) must be {rule}, got {type(value).__name__} {value!r}"
            )
        if not allowed.contains(float(value)):
            return f"'{name}' ({allowed.symbol}) = {value!r} is outside its allowed range: {rule}"
        return None


_T = TypeVar("_T")


def gain(default: _T, spec: Gain) -> _T:
    """A gains record's field: its default and its :class:`Gain`."""
    return field(default=default, metadata={GAIN: spec})


class GainsRecord(Protocol):
    """A controller's gains: a frozen dataclass whose fields are :func:`gain` fields."""

    __dataclass_fields__: ClassVar[dict[str, Field[object]]]


def gain_table(record: type[GainsRecord] | GainsRecord) -> dict[str, Gain]:
    """Every gain of a record (or record type), by name, in field order.

    Raises:
        TypeError: a field is not a :func:`gain` field.
    """
    table: dict[str, Gain] = {}
    for f in fields(record):
        spec = f.metadata.get(GAIN)
        if not isinstance(spec, Gain):
            raise TypeError(f"gains field '{f.name}' has no Gain: declare it with gain()")
        table[f.name] = spec
    return table


class ValidatedGains:
    """Base of a gains record: checks every field against its :class:`Gain` when made.

    Numbers first, then flags, each in field order; ``None`` is the "use the bench's value"
    of an optional gain (``voltage_limit``) and is not checked.

    Raises:
        GainError: one problem per invalid gain.
    """

    __dataclass_fields__: ClassVar[dict[str, Field[object]]]

    def __post_init__(self) -> None:
        table = gain_table(self)
        # From YAML or ROS parameters: every value is checked, not trusted by its annotation.
        given = [
            (f.name, table[f.name], getattr(self, f.name))
            for f in fields(self)
            if not (f.default is None and getattr(self, f.name) is None)
        ]
        ordered = [g for g in given if g[1].allowed is not None] + [
            g for g in given if g[1].allowed is None
        ]
        problems = [
            problem
            for name, spec, value in ordered
            if (problem := spec.problem(name, value)) is not None
        ]
        if problems:
            raise GainError(problems)


_RECORDS: dict[str, type[GainsRecord]] = {}
_R = TypeVar("_R", bound=type[GainsRecord])


def gains_record(type_name: str) -> Callable[[_R], _R]:
    """Class decorator: register a gains record under ``type_name`` (the mapping's ``type``).

    Raises:
        ValueError: the name is taken by another record.
    """

    def register(record: _R) -> _R:
        if _RECORDS.get(type_name, record) is not record:
            raise ValueError(f"gains type {type_name!r} is registered twice")
        _RECORDS[type_name] = record
        return record

    return register


def forget_gains_record(type_name: str) -> None:
    """Remove a registered gains type (a plugin unloaded); unknown names are ignored."""
    _RECORDS.pop(type_name, None)


def gains_types() -> tuple[str, ...]:
    """The registered gains types, in registration order."""
    return tuple(_RECORDS)


def gains_record_type(type_name: str) -> type[GainsRecord]:
    """The gains record registered as ``type_name``.

    Raises:
        GainError: no such type (the registered ones named).
    """
    record = _RECORDS.get(type_name)
    if record is None:
        raise _unknown_type(type_name)
    return record


def _unknown_type(type_name: object) -> GainError:
    return GainError([f"'type' = {type_name!r} is not one of {gains_types()}"])


def _positive(symbol: str, unit: str) -> Range:
    return Range(symbol, unit, low=0.0, low_open=True)


#: Gains two laws share, stated once.
LYAPUNOV_WEIGHT = Gain("weight of s̃² in W", _positive("γ2", "A²·s²/m²"))
VOLTAGE_LIMIT = Gain(
    "saturation of the commanded voltage", _positive("V_lim", "V"), " (default V_s)"
)


@gains_record("backstepping")
@dataclass(frozen=True)
class BacksteppingGains(ValidatedGains):
    """Gains of the backstepping law, docs/model.md §5 (each field's :class:`Gain` says more).

    Attributes:
        slip_gain: f, slip error decay rate [1/s] (> 0).
        current_gain: β, current error decay rate [1/s] (> 0).
        lyapunov_weight: γ2, weight of s̃² in W [A²·s²/m²] (> 0).
        roller_speed_gain: k_ω, roller-speed feedback through the modified
            slip reference [1/s] (≥ 0; 0 is the thesis controller).
        thesis_form: drop the cross term γ2·c7·s̃ from the voltage law
            (thesis (4.53) with its signs corrected).
        voltage_limit: saturation of the commanded voltage [V] (> 0);
            ``None`` means the bench's supply voltage V_s.
    """

    slip_gain: float = gain(50.0, Gain("slip error decay rate", _positive("f", "1/s")))
    current_gain: float = gain(500.0, Gain("current error decay rate", _positive("β", "1/s")))
    lyapunov_weight: float = gain(1.0, LYAPUNOV_WEIGHT)
    roller_speed_gain: float = gain(
        0.0,
        Gain(
            "roller-speed feedback through the slip reference",
            Range("k_ω", "1/s", low=0.0),
            " (0 = thesis)",
        ),
    )
    thesis_form: bool = gain(
        False,
        Gain(
            "drop the cross term γ2·c7·s̃ (thesis (4.53))",
            note="; set by the controller kind",
            fixed=True,
        ),
    )
    voltage_limit: float | None = gain(None, VOLTAGE_LIMIT)


@gains_record("pi")
@dataclass(frozen=True)
class PIGains(ValidatedGains):
    """Gains of the cascaded PI baseline, docs/model.md §5 last paragraph.

    The loops are specified by their bandwidths; the PI coefficients follow
    from the plant (see :mod:`tirebench_control.pi_baseline`).

    Attributes:
        slip_bandwidth: ω_s, crossover of the slip loop [rad/s] (> 0), default f.
        current_bandwidth: ω_i, closed-loop bandwidth of the current loop [rad/s]
            (> 0), default β.
        slip_integral_ratio: ω_I/ω_s, integral corner of the slip PI as a fraction of
            its bandwidth (> 0); 0.25 gives a double closed-loop pole at
            f/2 on the ideal slip integrator and ≈ 76° phase margin.
        control_period: T, the integrators' time step [s] (> 0).
        lyapunov_weight: γ2, only to report W on the same scale as the
            backstepping law [A²·s²/m²] (> 0).
        voltage_limit: saturation and anti-windup limit [V] (> 0);
            ``None`` means V_s.
    """

    slip_bandwidth: float = gain(
        50.0, Gain("crossover of the slip loop", _positive("ω_s", "rad/s"))
    )
    current_bandwidth: float = gain(
        500.0, Gain("bandwidth of the current loop", _positive("ω_i", "rad/s"))
    )
    slip_integral_ratio: float = gain(
        0.25,
        Gain("integral corner of the slip PI over its bandwidth", _positive("ω_I/ω_s", "")),
    )
    control_period: float = gain(
        1e-3,
        Gain(
            "the PI integrators' step",
            _positive("T", "s"),
            " (the node's control_period)",
            fixed=True,
        ),
    )
    lyapunov_weight: float = gain(1.0, LYAPUNOV_WEIGHT)
    voltage_limit: float | None = gain(None, VOLTAGE_LIMIT)


def gains_from_mapping(mapping: Mapping[str, object]) -> tuple[str, GainsRecord]:
    """Gains type and record from a mapping (ROS parameters of the node).

    Accepts ``{"type": "pi", "slip_bandwidth": 40.0, ...}`` or the same under
    a ``controller.`` prefix (flattened ROS names).  ``type`` (a registered
    gains type, :func:`gains_types`) defaults to ``"backstepping"``; keys not
    given keep their defaults.  A ROS parameter cannot hold ``None``, so
    ``voltage_limit <= 0`` is not accepted: leave it out for V_s.

    Raises:
        GainError: unknown type, unknown key (with the allowed keys), or an
            invalid value.
    """
    flat = {
        (k[len("controller.") :] if k.startswith("controller.") else k): v
        for k, v in mapping.items()
    }
    kind = flat.pop("type", "backstepping")
    if not isinstance(kind, str):
        raise _unknown_type(kind)
    record = gains_record_type(kind)
    allowed = tuple(gain_table(record))
    unknown = [k for k in flat if k not in allowed]
    if unknown:
        raise GainError(
            [
                f"unknown gain '{k}' for controller type {kind!r} (allowed: {', '.join(allowed)})"
                for k in unknown
            ]
        )
    return kind, record(**flat)
