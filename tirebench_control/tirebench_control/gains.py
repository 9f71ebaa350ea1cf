"""Controller gains, validated, and built from ROS-style parameter mappings.

Every gain is checked when it is made: a value that is not a finite number
in its allowed range raises :class:`GainError` naming the gain, its symbol,
the value and the range (the same rule the bench parameters follow).
Defaults are those of docs/model.md §5: f = 50 1/s, β = 500 1/s, γ2 = 1
A²·s²/m², control period 1 ms, k_ω = 0 (the thesis controller).
"""

from __future__ import annotations

import math
from collections.abc import Mapping
from dataclasses import dataclass, fields
from typing import TypeAlias

#: Controller types a mapping may name under ``type``.
CONTROLLER_TYPES = ("backstepping", "pi")


class GainError(ValueError):
    """Controller gains are invalid; ``problems`` lists one message per gain."""

    def __init__(self, problems: list[str]) -> None:
        self.problems = list(problems)
        super().__init__("invalid controller gains:\n  " + "\n  ".join(self.problems))


def _number_problem(
    name: str, symbol: str, value: object, low: float, low_open: bool, unit: str
) -> str | None:
    bound = f"{'(' if low_open else '['}{low:g}, inf)"
    allowed = f"a finite number in {bound}{(' ' + unit) if unit else ''}"
    if isinstance(value, bool) or not isinstance(value, (int, float)):
        return f"'{name}' ({symbol}) must be {allowed}, got {type(value).__name__} {value!r}"
    v = float(value)
    if not math.isfinite(v) or v < low or (low_open and v == low):
        return f"'{name}' ({symbol}) = {value!r} is outside its allowed range: {allowed}"
    return None


@dataclass(frozen=True)
class BacksteppingGains:
    """Gains of the backstepping law, docs/model.md §5.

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

    slip_gain: float = 50.0
    current_gain: float = 500.0
    lyapunov_weight: float = 1.0
    roller_speed_gain: float = 0.0
    thesis_form: bool = False
    voltage_limit: float | None = None

    def __post_init__(self) -> None:
        problems = [
            p
            for p in (
                _number_problem("slip_gain", "f", self.slip_gain, 0.0, True, "1/s"),
                _number_problem("current_gain", "β", self.current_gain, 0.0, True, "1/s"),
                _number_problem(
                    "lyapunov_weight", "γ2", self.lyapunov_weight, 0.0, True, "A²·s²/m²"
                ),
                _number_problem(
                    "roller_speed_gain", "k_ω", self.roller_speed_gain, 0.0, False, "1/s"
                ),
                None
                if self.voltage_limit is None
                else _number_problem("voltage_limit", "V_lim", self.voltage_limit, 0.0, True, "V"),
            )
            if p is not None
        ]
        thesis_form: object = self.thesis_form  # from YAML: checked, not trusted
        if not isinstance(thesis_form, bool):
            problems.append(f"'thesis_form' must be true or false, got {thesis_form!r}")
        if problems:
            raise GainError(problems)


@dataclass(frozen=True)
class PIGains:
    """Gains of the cascaded PI baseline, docs/model.md §5 last paragraph.

    The loops are specified by their bandwidths; the PI coefficients follow
    from the plant (see :mod:`tirebench_control.pi_baseline`).

    Attributes:
        slip_bandwidth: crossover of the slip loop [rad/s] (> 0), default f.
        current_bandwidth: closed-loop bandwidth of the current loop [rad/s]
            (> 0), default β.
        slip_integral_ratio: integral corner of the slip PI as a fraction of
            its bandwidth (> 0); 0.25 gives a double closed-loop pole at
            f/2 on the ideal slip integrator and ≈ 76° phase margin.
        control_period: the integrators' time step [s] (> 0).
        lyapunov_weight: γ2, only to report W on the same scale as the
            backstepping law [A²·s²/m²] (> 0).
        voltage_limit: saturation and anti-windup limit [V] (> 0);
            ``None`` means V_s.
    """

    slip_bandwidth: float = 50.0
    current_bandwidth: float = 500.0
    slip_integral_ratio: float = 0.25
    control_period: float = 1e-3
    lyapunov_weight: float = 1.0
    voltage_limit: float | None = None

    def __post_init__(self) -> None:
        problems = [
            p
            for p in (
                _number_problem("slip_bandwidth", "ω_s", self.slip_bandwidth, 0.0, True, "rad/s"),
                _number_problem(
                    "current_bandwidth", "ω_i", self.current_bandwidth, 0.0, True, "rad/s"
                ),
                _number_problem(
                    "slip_integral_ratio", "ω_I/ω_s", self.slip_integral_ratio, 0.0, True, ""
                ),
                _number_problem("control_period", "T", self.control_period, 0.0, True, "s"),
                _number_problem(
                    "lyapunov_weight", "γ2", self.lyapunov_weight, 0.0, True, "A²·s²/m²"
                ),
                None
                if self.voltage_limit is None
                else _number_problem("voltage_limit", "V_lim", self.voltage_limit, 0.0, True, "V"),
            )
            if p is not None
        ]
        if problems:
            raise GainError(problems)


#: A controller's gains record: what :func:`gains_from_mapping` gives.
GainsRecord: TypeAlias = BacksteppingGains | PIGains

_GAIN_CLASSES: dict[str, type] = {"backstepping": BacksteppingGains, "pi": PIGains}


def gains_from_mapping(mapping: Mapping[str, object]) -> tuple[str, GainsRecord]:
    """Controller type and gains from a mapping (ROS parameters of the node).

    Accepts ``{"type": "pi", "slip_bandwidth": 40.0, ...}`` or the same under
    a ``controller.`` prefix (flattened ROS names).  ``type`` defaults to
    ``"backstepping"``; keys not given keep their defaults.  A ROS parameter
    cannot hold ``None``, so ``voltage_limit <= 0`` is not accepted: leave it
    out for V_s.

    Raises:
        GainError: unknown type, unknown key (with the allowed keys), or an
            invalid value.
    """
    flat = {
        (k[len("controller.") :] if k.startswith("controller.") else k): v
        for k, v in mapping.items()
    }
    kind = flat.pop("type", "backstepping")
    if kind not in _GAIN_CLASSES:
        raise GainError([f"'type' = {kind!r} is not one of {CONTROLLER_TYPES}"])
    cls = _GAIN_CLASSES[kind]
    allowed = tuple(f.name for f in fields(cls))
    unknown = [k for k in flat if k not in allowed]
    if unknown:
        raise GainError(
            [
                f"unknown gain '{k}' for controller type {kind!r} (allowed: {', '.join(allowed)})"
                for k in unknown
            ]
        )
    return kind, cls(**flat)
