"""Guards between the controller and its inputs: zero volts on a bad input.

Issue 5: a state or reference that is stale, non-finite or out of order yields
zero volts and a diagnostic, never a wild command.  The rules live here,
ROS-free, so the controller node and the tests share them:

- non-finite: any field of the measurement or of the reference is NaN/inf;
- out of order: the state's step is not after the last accepted step (a
  repeated or older sample), or its time goes backwards;
- stale (lockstep): the reference belongs to another step than the state;
- stale (real time): the state, or the reference, is older than
  ``max_age`` at the time ``now`` the command is computed.

A rejected input never reaches the controller, so a PI controller's
integrators do not move on it.  The zero-volt output carries NaN for every
signal the controller did not compute.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

from tirebench_control.controller import Controller
from tirebench_control.signals import ControlOutput, Measurement, ReferencePoint

#: The output sent when an input is rejected: 0 V, nothing else known.
ZERO_VOLT_OUTPUT = ControlOutput(
    voltage=0.0,
    voltage_unsaturated=0.0,
    saturated=False,
    roller_speed_error=math.nan,
    slip_velocity_error=math.nan,
    slip_reference=math.nan,
    current_reference=math.nan,
    current_error=math.nan,
    current_reference_rate=math.nan,
    lyapunov=math.nan,
    estimated_friction=math.nan,
)


@dataclass(frozen=True)
class GuardedOutput:
    """The controller's output, or zero volts and why.

    Attributes:
        output: what to publish (``ZERO_VOLT_OUTPUT`` on a fault).
        fault: ``None`` when the input was accepted, else one line saying
            what was wrong with which input.
    """

    output: ControlOutput
    fault: str | None

    @property
    def input_fault(self) -> bool:
        return self.fault is not None


class GuardedController:
    """Wraps a controller with the input rules of this module.

    Args:
        controller: the control law.
        lockstep: True when each state is answered with the reference of its
            own step; False for real time (references interpolated by time).
        max_age: real time only: largest accepted age of the state and the
            reference at ``now`` [s] (> 0).
    """

    def __init__(
        self, controller: Controller, *, lockstep: bool = True, max_age: float = 0.01
    ) -> None:
        if not (math.isfinite(max_age) and max_age > 0.0):
            raise ValueError(f"max_age must be a positive finite time in s, got {max_age!r}")
        self.controller = controller
        self.lockstep = lockstep
        self.max_age = float(max_age)
        self.last_step: int | None = None
        self.last_time: float | None = None
        self.faults = 0

    def reset(self, start_mode: str = "steady") -> None:
        """Forget the last accepted step and reset the controller (for a ``steady`` or ``cold``
        start)."""
        self.last_step = None
        self.last_time = None
        self.faults = 0
        self.controller.reset(start_mode)

    def compute(
        self,
        measurement: Measurement,
        state_step: int,
        reference: ReferencePoint | None,
        reference_step: int | None = None,
        now: float | None = None,
    ) -> GuardedOutput:
        """Check the inputs; run the controller only if they pass.

        Args:
            measurement: the measured state (its ``time`` is the state's time).
            state_step: the plant step of the measurement.
            reference: the reference to use (``None``: none received yet).
            reference_step: its step (lockstep mode).
            now: the current time on the state's clock (real-time mode).
        """
        fault = self._fault(measurement, state_step, reference, reference_step, now)
        if fault is not None:
            self.faults += 1
            return GuardedOutput(ZERO_VOLT_OUTPUT, fault)
        self.last_step = state_step
        self.last_time = measurement.time
        assert reference is not None
        return GuardedOutput(self.controller.compute(measurement, reference), None)

    def _fault(
        self,
        measurement: Measurement,
        state_step: int,
        reference: ReferencePoint | None,
        reference_step: int | None,
        now: float | None,
    ) -> str | None:
        if not measurement.is_finite():
            return (
                "non-finite state: "
                f"tire_speed={measurement.tire_speed!r}, "
                f"roller_speed={measurement.roller_speed!r}, "
                f"current={measurement.current!r}, time={measurement.time!r}"
            )
        if self.last_step is not None and state_step <= self.last_step:
            return f"out-of-order state: step {state_step} after step {self.last_step}"
        if self.last_time is not None and measurement.time < self.last_time:
            return f"out-of-order state: time {measurement.time!r} s after {self.last_time!r} s"
        if reference is None:
            return f"no reference received for state step {state_step}"
        if not reference.is_finite():
            bad = [
                name
                for name in ReferencePoint.__dataclass_fields__
                if not math.isfinite(getattr(reference, name))
            ]
            return f"non-finite reference: {', '.join(bad)}"
        if self.lockstep:
            if reference_step is None or reference_step != state_step:
                return (
                    f"stale reference: reference step {reference_step} for state step {state_step}"
                )
        else:
            if now is None or not math.isfinite(now):
                return f"real-time check needs the current time, got now={now!r}"
            state_age = now - measurement.time
            reference_age = now - reference.time
            if state_age > self.max_age:
                return f"stale state: {state_age:.6g} s old (max {self.max_age:g} s)"
            if reference_age > self.max_age:
                return f"stale reference: {reference_age:.6g} s old (max {self.max_age:g} s)"
        return None
