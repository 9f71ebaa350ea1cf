"""The bench's safety rules: which voltage reaches the armature, and why.

One supervisor serves the simulated plant and the hardware driver, so both
apply the same rules (docs/model.md §2 and the plant-node requirements):

- A command that is not finite is refused: 0 V, counted.
- A command beyond the supply is clipped to ±V_s, counted.
- No valid command within the timeout: 0 V, flagged, counted per step.
- The emergency stop latches 0 V until it is cleared explicitly.
- Over-current (|i| > i_max) and over-speed (|ω1| or |ω2| above its limit)
  trip to 0 V and stay latched until the bench is reset.

"Zero volts" means the driver holds the armature terminals at the same
potential (an H-bridge commanding 0 V), so the armature is short-circuited
through its resistance: the back-EMF drives a braking current,
L·di/dt = −R·i − K_f·ω1 (docs/model.md §2 with V = 0).  It is a dynamic brake,
not a coast (an open circuit would force i = 0 instantly).  With the
printed K_f of `bench` the braking current is tiny; with K_f = K_m
(`bench_physical_motor`) it is the motor's natural dynamic brake.

The supervisor is ROS-free; time is whatever monotonic clock the caller
uses (simulated time in lockstep, wall time in real time).
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

#: The bench's default trips, shared by the plant node, the hardware driver and the offline
#: sweeps (a run that would trip on the bench trips there too): |ω1| [rad/s], |ω2| [rad/s], and
#: the over-current trip as a multiple of the set's current_limit [-].
DEFAULT_TIRE_SPEED_LIMIT = 200.0
DEFAULT_ROLLER_SPEED_LIMIT = 70.0
DEFAULT_OVER_CURRENT_FACTOR = 1.2


def default_over_current_limit(current_limit: float) -> float:
    """The over-current trip a run gets unless it sets one: 1.2 × current_limit [A]."""
    return DEFAULT_OVER_CURRENT_FACTOR * current_limit


@dataclass(frozen=True)
class SafetyLimits:
    """Limits the supervisor enforces.

    Attributes:
        supply_voltage: V_s, |V| ≤ V_s [V].
        current_limit: trip when |i| exceeds it [A].
        tire_speed_limit: trip when |ω1| exceeds it [rad/s].
        roller_speed_limit: trip when |ω2| exceeds it [rad/s].
        command_timeout: a command older than this no longer counts [s].
    """

    supply_voltage: float
    current_limit: float
    tire_speed_limit: float
    roller_speed_limit: float
    command_timeout: float

    def __post_init__(self) -> None:
        for name in (
            "supply_voltage",
            "current_limit",
            "tire_speed_limit",
            "roller_speed_limit",
            "command_timeout",
        ):
            value = getattr(self, name)
            if not (math.isfinite(value) and value > 0):
                raise ValueError(
                    f"safety limit {name} must be a positive finite number, got {value!r}"
                )


@dataclass
class SafetyStatus:
    """What the supervisor decided for the current step (PlantState's flags)."""

    commanded_voltage: float = 0.0
    applied_voltage: float = 0.0
    command_timeout: bool = False
    emergency_stop_latched: bool = False
    voltage_clipped: bool = False
    command_rejected: bool = False
    over_current_tripped: bool = False
    over_speed_tripped: bool = False


@dataclass
class SafetyCounters:
    clipped_commands: int = 0
    rejected_commands: int = 0
    timed_out_steps: int = 0
    late_commands: int = 0


@dataclass
class SafetySupervisor:
    """Turns commands and measurements into the voltage applied each step."""

    limits: SafetyLimits
    counters: SafetyCounters = field(default_factory=SafetyCounters)
    _command: float | None = None
    _command_time: float = -math.inf
    _command_clipped: bool = False
    _command_rejected: bool = False
    _estop: bool = False
    _over_current: bool = False
    _over_speed: bool = False
    _trip_reason: str = ""

    # -- inputs ----------------------------------------------------------
    def receive_command(self, voltage: float, now: float) -> None:
        """A command arrived at time ``now``.  Non-finite: refused (0 V) and counted."""
        if not math.isfinite(voltage):
            self.counters.rejected_commands += 1
            self._command = 0.0
            self._command_rejected = True
            self._command_clipped = False
        else:
            limit = self.limits.supply_voltage
            clipped = min(max(voltage, -limit), limit)
            self._command_clipped = clipped != voltage
            if self._command_clipped:
                self.counters.clipped_commands += 1
            self._command_rejected = False
            self._command = clipped
        self._command_time = now

    def set_emergency_stop(self, engage: bool) -> None:
        self._estop = engage

    @property
    def emergency_stop_latched(self) -> bool:
        return self._estop

    def check_measurements(self, current: float, tire_speed: float, roller_speed: float) -> None:
        """Trip (latched) on over-current or over-speed, or on non-finite measurements."""
        if not (abs(current) <= self.limits.current_limit):
            if not self._over_current:
                self._trip_reason = (
                    f"over-current: |i| = {abs(current):.3f} A > {self.limits.current_limit} A"
                )
            self._over_current = True
        if not (
            abs(tire_speed) <= self.limits.tire_speed_limit
            and abs(roller_speed) <= self.limits.roller_speed_limit
        ):
            if not self._over_speed:
                self._trip_reason = (
                    f"over-speed: |omega1| = {abs(tire_speed):.2f} rad/s "
                    f"(limit {self.limits.tire_speed_limit}), |omega2| = {abs(roller_speed):.2f} "
                    f"rad/s (limit {self.limits.roller_speed_limit})"
                )
            self._over_speed = True

    @property
    def trip_reason(self) -> str:
        return self._trip_reason

    @property
    def over_current_tripped(self) -> bool:
        return self._over_current

    @property
    def over_speed_tripped(self) -> bool:
        return self._over_speed

    @property
    def tripped(self) -> bool:
        return self._over_current or self._over_speed

    def reset(self) -> None:
        """Clear trips, the held command and the counters (not the e-stop)."""
        self.counters = SafetyCounters()
        self._command = None
        self._command_time = -math.inf
        self._command_clipped = self._command_rejected = False
        self._over_current = self._over_speed = False
        self._trip_reason = ""

    def forget_command(self) -> None:
        """Drop the held command (e.g. the device reconnected): 0 V until commanded afresh."""
        self._command = None
        self._command_time = -math.inf

    # -- decision --------------------------------------------------------
    def decide(self, now: float) -> SafetyStatus:
        """The voltage to apply from ``now`` on, with the flags explaining it."""
        fresh = (
            self._command is not None and now - self._command_time <= self.limits.command_timeout
        )
        commanded = self._command if self._command is not None else 0.0
        status = SafetyStatus(
            commanded_voltage=commanded,
            command_timeout=not fresh,
            emergency_stop_latched=self._estop,
            voltage_clipped=fresh and self._command_clipped,
            command_rejected=fresh and self._command_rejected,
            over_current_tripped=self._over_current,
            over_speed_tripped=self._over_speed,
        )
        blocked = (not fresh) or self._estop or self.tripped
        status.applied_voltage = 0.0 if blocked else commanded
        return status

    def count_timeout(self) -> None:
        self.counters.timed_out_steps += 1
