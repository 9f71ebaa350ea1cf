"""The reference the generator hands to the controller, one entry per sample.

Field names are those of the ROS message ``Reference`` (agreed across the
team), so a node fills a message with ``setattr(msg, name, value)`` for
every name in :data:`REFERENCE_FIELDS`.  Symbols of docs/model.md §4 and units:

=============================  =======  ===========
field                          symbol   unit
=============================  =======  ===========
time                           t        s
roller_surface_speed           v_d      m/s
roller_surface_acceleration    v̇_d      m/s²
roller_surface_jerk            v̈_d      m/s³
roller_surface_snap            v⃛_d      m/s⁴
roller_speed                   ω2d      rad/s
roller_acceleration            ω̇2d      rad/s²
friction_coefficient           μ_d      –
friction_coefficient_rate      μ̇_d      1/s
slip_velocity                  s_d      m/s
slip_velocity_rate             ṡ_d      m/s²
slip_velocity_acceleration     s̈_d      m/s³
tire_speed                     ω1d      rad/s
tire_acceleration              ω̇1d      rad/s²
current                        i_ad     A
current_rate                   di_ad/dt A/s
voltage                        V_ed     V
=============================  =======  ===========
"""

from __future__ import annotations

import dataclasses
from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np
from numpy.typing import NDArray

FloatArray = NDArray[np.float64]


@dataclass(frozen=True)
class ReferenceSamples:
    """Reference values at a sequence of times (1-D arrays of one length)."""

    time: FloatArray
    roller_surface_speed: FloatArray
    roller_surface_acceleration: FloatArray
    roller_surface_jerk: FloatArray
    roller_surface_snap: FloatArray
    roller_speed: FloatArray
    roller_acceleration: FloatArray
    friction_coefficient: FloatArray
    friction_coefficient_rate: FloatArray
    slip_velocity: FloatArray
    slip_velocity_rate: FloatArray
    slip_velocity_acceleration: FloatArray
    tire_speed: FloatArray
    tire_acceleration: FloatArray
    current: FloatArray
    current_rate: FloatArray
    voltage: FloatArray

    def __post_init__(self) -> None:
        length = None
        for field in dataclasses.fields(self):
            value = np.asarray(getattr(self, field.name), dtype=float)
            if value.ndim != 1:
                raise ValueError(
                    f"ReferenceSamples.{field.name} must be 1-D, got shape {value.shape}"
                )
            if length is None:
                length = value.size
            elif value.size != length:
                raise ValueError(
                    f"ReferenceSamples.{field.name} has {value.size} samples, 'time' has {length}"
                )
            object.__setattr__(self, field.name, value)

    def __len__(self) -> int:
        return int(self.time.size)

    def row(self, index: int) -> dict[str, float]:
        """Sample ``index`` as {field name: float}, e.g. to fill one message."""
        return {name: float(getattr(self, name)[index]) for name in REFERENCE_FIELDS}

    def take(self, indices: slice | Sequence[int] | NDArray[np.integer]) -> ReferenceSamples:
        """The samples at ``indices`` (a slice or index array)."""
        return ReferenceSamples(
            **{name: np.atleast_1d(getattr(self, name)[indices]) for name in REFERENCE_FIELDS}
        )

    def as_dict(self) -> dict[str, FloatArray]:
        """{field name: array}, in message field order."""
        return {name: getattr(self, name) for name in REFERENCE_FIELDS}

    @classmethod
    def concatenate(cls, parts: Sequence[ReferenceSamples]) -> ReferenceSamples:
        """Join consecutive blocks of samples."""
        if not parts:
            raise ValueError("ReferenceSamples.concatenate needs at least one block")
        return cls(
            **{name: np.concatenate([getattr(p, name) for p in parts]) for name in REFERENCE_FIELDS}
        )


#: Field names in message order.
REFERENCE_FIELDS: tuple[str, ...] = tuple(f.name for f in dataclasses.fields(ReferenceSamples))
