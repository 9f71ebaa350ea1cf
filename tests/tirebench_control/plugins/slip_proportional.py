"""A control law from outside the package: proportional slip-velocity control (a plugin).

Importing this module registers the kind ``slip_p`` with the controller registry
(:mod:`tirebench_control.controller_registry`) and its gains record with
:mod:`tirebench_control.gains`; nothing of the product names it.  The law is the
cascade of the PI baseline without its integrators (docs/model.md §5, last
paragraph):

    i_ref = i_ad + (ω_s/c7)·s̃,    V = V_ed + K_f·(ω1 − ω1d) − L·ω_i·(i − i_ref)

so the slip error decays at ≈ ω_s while the friction map holds, with a steady
error where it does not (no integral action).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

from tirebench_control.controller import Controller, describe_gains
from tirebench_control.controller_registry import ControllerKind, register
from tirebench_control.friction_observer import ObserverSettings
from tirebench_control.gains import (
    VOLTAGE_LIMIT,
    Gain,
    GainError,
    GainsRecord,
    ValidatedGains,
    gain,
    gains_record,
)
from tirebench_control.signals import ControlOutput, Measurement, ReferencePoint
from tirebench_control.slip_dynamics import SlipDynamics
from tirebench_model.friction.base import FrictionModel
from tirebench_model.kinematics import slip_velocity
from tirebench_model.parameters import BenchParameters
from tirebench_params.ranges import Range

KIND = "slip_p"


@gains_record(KIND)
@dataclass(frozen=True)
class SlipProportionalGains(ValidatedGains):
    """ω_s and ω_i of the two proportional loops, and the voltage limit."""

    slip_bandwidth: float = gain(
        30.0, Gain("bandwidth of the slip loop", Range("ω_s", "rad/s", low=0.0, low_open=True))
    )
    current_bandwidth: float = gain(
        500.0,
        Gain("bandwidth of the current loop", Range("ω_i", "rad/s", low=0.0, low_open=True)),
    )
    voltage_limit: float | None = gain(None, VOLTAGE_LIMIT)


class SlipProportionalController:
    """The law of the module docstring; it keeps nothing between calls."""

    kind = KIND
    control_period = None

    def __init__(
        self,
        params: BenchParameters,
        gains: SlipProportionalGains,
        friction_map: FrictionModel | None = None,
    ) -> None:
        self.gains = gains
        self.friction_map = friction_map
        self.dynamics = SlipDynamics(params)
        self.voltage_limit = (
            float(params.supply_voltage) if gains.voltage_limit is None else gains.voltage_limit
        )
        self._slip_gain = gains.slip_bandwidth / self.dynamics.current_gain
        self._current_gain = self.dynamics.armature_inductance * gains.current_bandwidth

    def reset(self, start_mode: str = "steady") -> None:
        """Nothing to forget."""

    def take_over(self, running: Controller) -> None:
        """Nothing carries over: the law has no state."""

    def describe(self) -> str:
        return describe_gains(self.kind, self.gains)

    def compute(self, measurement: Measurement, reference: ReferencePoint) -> ControlOutput:
        dyn = self.dynamics
        w1, w2, i = measurement.tire_speed, measurement.roller_speed, measurement.current
        slip_error = (
            slip_velocity(w1, w2, dyn.tire_radius, dyn.roller_radius) - reference.slip_velocity
        )
        i_ref = reference.current + self._slip_gain * slip_error
        current_error = i - i_ref
        voltage = (
            reference.voltage
            + dyn.back_emf_constant * (w1 - reference.tire_speed)
            - self._current_gain * current_error
        )
        applied, saturated = dyn.saturate(voltage, self.voltage_limit)
        return ControlOutput(
            voltage=applied,
            voltage_unsaturated=voltage,
            saturated=saturated,
            roller_speed_error=w2 - reference.roller_speed,
            slip_velocity_error=slip_error,
            slip_reference=reference.slip_velocity,
            current_reference=i_ref,
            current_error=current_error,
            current_reference_rate=math.nan,
            lyapunov=0.5 * slip_error * slip_error + 0.5 * current_error * current_error,
            estimated_friction=math.nan,
        )


def build(
    params: BenchParameters,
    friction_map: FrictionModel,
    gains: GainsRecord,
    observer: ObserverSettings | None,
    observer_model: FrictionModel | None,
) -> SlipProportionalController:
    if not isinstance(gains, SlipProportionalGains):
        raise GainError([f"{KIND} takes SlipProportionalGains, got {gains!r}"])
    return SlipProportionalController(params, gains, friction_map)


register(
    ControllerKind(KIND, "proportional slip control (plugin)", KIND, build, takes_observer=False)
)
