"""μ on the real bench: measured from the shaft torque, or estimated from the roller.

Both are docs/model.md §2 solved for μ with measured signals:

From a shaft torque sensor between rotor and tire (the tire alone, inertia
I1 without the rotor's J_m, carries the sensor torque T_s and the contact):

    I1·dω1/dt = T_s + μ·F_n·R1   →   μ = (I1·dω1/dt − T_s) / (F_n·R1)

From the roller, which only the contact and its load act on
(I2·dω2/dt = −μ·F_n·R2 − T_load(ω2), no brake):

    μ = −(I2·dω2/dt + T_load(ω2)) / (F_n·R2)

The first is a measurement (with a load cell for F_n); the second an
estimate through the load model T_load = C_ax·R2³·ω2|ω2| + B2·ω2, whose
coefficients come from the parameter set (an error in C_ax shows up as a
bias in μ ∝ v²).  The accelerations come from the encoders
(:mod:`.velocity_estimator`, a slower filter than the controller's, because
differentiation amplifies quantisation noise: see docs/hardware_protocol.md).
"""

from __future__ import annotations

import enum
import math

from tirebench_model.parameters import BenchParameters
from tirebench_model.roller_load import roller_load_torque


class FrictionSource(enum.IntEnum):
    """PlantState.friction_source values (tirebench_msgs/msg/PlantState FRICTION_*)."""

    SIMULATED = 0
    ESTIMATED = 1
    MEASURED = 2


def _check_load(normal_load: float) -> None:
    if not (math.isfinite(normal_load) and normal_load > 0.0):
        raise ValueError(f"normal load F_n must be a finite number > 0 N, got {normal_load!r}")


def friction_from_shaft_torque(
    params: BenchParameters, tire_acceleration: float, shaft_torque: float, normal_load: float
) -> float:
    """μ = (I1·dω1/dt − T_s)/(F_n·R1) (module docstring); dω1/dt [rad/s²], T_s [N·m], F_n [N]."""
    _check_load(normal_load)
    return (params.tire_inertia * tire_acceleration - shaft_torque) / (
        normal_load * params.tire_radius
    )


def friction_from_roller(
    params: BenchParameters, roller_speed: float, roller_acceleration: float, normal_load: float
) -> float:
    """μ = −(I2·dω2/dt + T_load(ω2))/(F_n·R2) (module docstring); ω2 [rad/s], dω2/dt [rad/s²], F_n
    [N]."""
    _check_load(normal_load)
    load = float(roller_load_torque(params, roller_speed))
    return -(params.roller_inertia * roller_acceleration + load) / (
        normal_load * params.roller_radius
    )
