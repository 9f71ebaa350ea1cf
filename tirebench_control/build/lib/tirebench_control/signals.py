"""What a controller reads and what it returns, one control period at a time.

A controller sees only what the bench measures (docs/model.md §5: tire speed ω1,
roller speed ω2, armature current i) and one sample of the reference of
docs/model.md §4.  The reference fields carry the names of the ROS message
``Reference`` and of ``tirebench_trajectory.inverse_model.ReferenceSamples``,
so a message, a row of ``ReferenceSamples`` or a :class:`ReferencePoint` can be
passed interchangeably (:func:`reference_point`).
"""

from __future__ import annotations

import math
import operator
from dataclasses import dataclass, fields


@dataclass(frozen=True)
class Measurement:
    """The measured bench state at one control instant.

    Attributes:
        tire_speed: ω1, tire angular speed [rad/s].
        roller_speed: ω2, roller angular speed [rad/s].
        current: i, armature current [A].
        time: sample time [s] (used for diagnostics only).
    """

    tire_speed: float
    roller_speed: float
    current: float
    time: float = 0.0

    def is_finite(self) -> bool:
        """True when every field is a finite number."""
        return all(
            math.isfinite(v) for v in (self.tire_speed, self.roller_speed, self.current, self.time)
        )


@dataclass(frozen=True)
class ReferencePoint:
    """One sample of the reference trajectory (docs/model.md §4), scalar fields.

    Field names are those of the ROS message ``Reference`` and of
    ``ReferenceSamples``; symbols and units:

    time [s]; roller_surface_speed v_d [m/s]; roller_surface_acceleration v̇_d
    [m/s²]; roller_surface_jerk v̈_d [m/s³]; roller_surface_snap v⃛_d [m/s⁴];
    roller_speed ω2d [rad/s]; roller_acceleration ω̇2d [rad/s²];
    friction_coefficient μ_d [-]; friction_coefficient_rate μ̇_d [1/s];
    slip_velocity s_d [m/s]; slip_velocity_rate ṡ_d [m/s²];
    slip_velocity_acceleration s̈_d [m/s³]; tire_speed ω1d [rad/s];
    tire_acceleration ω̇1d [rad/s²]; current i_ad [A]; current_rate
    di_ad/dt [A/s]; voltage V_ed [V].
    """

    time: float
    roller_surface_speed: float
    roller_surface_acceleration: float
    roller_surface_jerk: float
    roller_surface_snap: float
    roller_speed: float
    roller_acceleration: float
    friction_coefficient: float
    friction_coefficient_rate: float
    slip_velocity: float
    slip_velocity_rate: float
    slip_velocity_acceleration: float
    tire_speed: float
    tire_acceleration: float
    current: float
    current_rate: float
    voltage: float

    def is_finite(self) -> bool:
        """True when every field is a finite number."""
        # Once per control step: the field values in one C call, not fields() each time.
        return all(map(math.isfinite, _reference_values(self)))


REFERENCE_FIELDS: tuple[str, ...] = tuple(f.name for f in fields(ReferencePoint))
_reference_values = operator.attrgetter(*REFERENCE_FIELDS)


def reference_point(
    source: object, index: int | None = None, time: float | None = None
) -> ReferencePoint:
    """A :class:`ReferencePoint` from anything carrying the reference field names.

    Args:
        source: a ROS ``Reference`` message, a ``ReferenceSamples`` (arrays),
            a mapping, or a :class:`ReferencePoint` (returned as is).
        index: the sample to take when the fields are arrays; ``None`` for
            scalar fields (or length-1 arrays).
        time: the sample's time [s], for sources without a ``time`` field
            (the ROS message carries it in its header stamp); overrides it.

    Raises:
        ValueError: a field is missing or not a single number.
    """
    if isinstance(source, ReferencePoint) and index is None:
        return source
    values: dict[str, float] = {}
    for name in REFERENCE_FIELDS:
        if name == "time" and time is not None:
            values[name] = float(time)
            continue
        if isinstance(source, dict):
            if name not in source:
                raise ValueError(f"reference is missing field '{name}'")
            raw = source[name]
        else:
            if not hasattr(source, name):
                raise ValueError(f"reference is missing field '{name}'")
            raw = getattr(source, name)
        if index is not None:
            raw = raw[index]
        try:
            values[name] = float(raw)
        except (TypeError, ValueError) as exc:
            raise ValueError(
                f"reference field '{name}' must be one number (pass index= for arrays), got {raw!r}"
            ) from exc
    return ReferencePoint(**values)


@dataclass(frozen=True)
class ControlOutput:
    """What a controller returns for one control period.

    Attributes:
        voltage: commanded voltage after saturation at ±voltage_limit [V].
        voltage_unsaturated: the control law's voltage before saturation [V].
        saturated: True when the law's voltage exceeded the limit.
        roller_speed_error: ω̃2 = ω2 − ω2d [rad/s].
        slip_velocity_error: s̃ = s − s_ref [m/s] (s_ref = s_d unless k_ω > 0).
        slip_reference: s_ref, the slip the law tracks [m/s].
        current_reference: i*, virtual control / current command [A].
        current_error: z̃ = i − i* [A].
        current_reference_rate: di*/dt as the law computed it [A/s] (NaN when
            the law does not use it, e.g. the PI baseline).
        lyapunov: W = ½·γ2·s̃² + ½·z̃² [A²].
        estimated_friction: μ̂ at the measured state [-].
        friction_state_estimate: the observer's patch-weighted ẑ [m] (NaN without
            an observer, docs/model.md §5.1).
        friction_innovation: the observer's innovation μ_m − μ̂ [-] (NaN without
            an observer).
    """

    voltage: float
    voltage_unsaturated: float
    saturated: bool
    roller_speed_error: float
    slip_velocity_error: float
    slip_reference: float
    current_reference: float
    current_error: float
    current_reference_rate: float
    lyapunov: float
    estimated_friction: float
    friction_state_estimate: float = math.nan
    friction_innovation: float = math.nan


def interpolate_reference(
    before: ReferencePoint, after: ReferencePoint, time: float
) -> ReferencePoint:
    """Linear interpolation between two reference samples at ``time`` (real-time mode).

    ``time`` must lie in [before.time, after.time]; every field is
    interpolated with the same weight (the reference is smooth, docs/model.md §4,
    so the error is second order in the sample spacing).

    Raises:
        ValueError: the samples are out of order or ``time`` is outside them.
    """
    t0, t1 = before.time, after.time
    if not t1 > t0:
        raise ValueError(f"reference samples out of order: t = {t0!r} s then {t1!r} s")
    if not t0 <= time <= t1:
        raise ValueError(f"time {time!r} s is outside the reference samples [{t0!r}, {t1!r}] s")
    w = (time - t0) / (t1 - t0)
    values = {
        name: (1.0 - w) * getattr(before, name) + w * getattr(after, name)
        for name in REFERENCE_FIELDS
    }
    values["time"] = float(time)
    return ReferencePoint(**values)
