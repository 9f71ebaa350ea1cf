"""The simulated bench as a ROS node: ``ros2 run tirebench_plant plant_node``.

Publishes ``PlantState`` every control period, applies ``MotorCommand``\\ s
through the bench's safety rules (:mod:`tirebench_model.safety`) and
integrates the bench model (:class:`tirebench_model.simulator.BenchSimulator`,
the same code the offline simulations run).

Modes (parameter ``mode``):

``lockstep`` (default)
    The plant owns simulated time.  For step k it publishes ``/clock``
    (t_k) and ``PlantState`` (step k), waits for the ``MotorCommand`` whose
    ``step`` is k, then integrates one period with it.  It runs as fast as
    the exchange allows and is deterministic.  If no answer comes within
    ``command_timeout`` seconds of wall-clock time, step k runs at 0 V, is
    flagged (``command_timeout``) and counted, and simulated time goes on.
    After a reset the plant waits without timeout for the first command, so
    a run starts when the controller is ready.
``realtime``
    A wall-clock timer of period ``control_period``.  A command received
    during a period is applied from the next period boundary (a one-step
    delay, like a microcontroller that samples, then updates its PWM at the
    next tick).  A command older than ``command_timeout`` no longer counts:
    0 V.  Deadline misses (a tick later than one period) and late commands
    (a command that answers a step older than the one just published) are
    counted and reported on ``/diagnostics``.  ``/clock`` is published
    too, one period per tick: the bench clock the trajectory follows.

``PlantState`` k carries the state at t_k and the voltage that was applied
over the period that ended at t_k.

Parameters (besides the bench set, see :mod:`tirebench_node.node_parameters`):
    mode (str): lockstep | realtime.
    control_period (float, s): 1e-3.
    command_timeout (float, s): lockstep 0.5 (wall clock), realtime 0.005.
    over_current_limit (float, A): trip level; 0 = 1.2 × the set's current_limit.
    tire_speed_limit, roller_speed_limit (float, rad/s): over-speed trips.
    stateless_friction (bool): the plant uses the friction model's
        steady-state map directly (no friction state).
    autostart (bool): start at rest (all zero) without waiting for a reset, once a
        subscriber of the state and a publisher of commands are matched (a VOLATILE
        state published before that would be lost); state 0 is published again
        every second until the first command answers it.
    identity_check (bool): true (default) applies only commands of this run
        that answer a published sample, first answer only
        (:mod:`tirebench_model.command_admission`); false is for the
        benchmark's A/B of its cost only.
    lifeline, lifeline_timeout: see :class:`tirebench_node.node_runtime.Lifeline`.

Run identity: the reset's ``run_id`` is stamped on every ``PlantState``
with a fresh random ``sample_token``; a command of another run (or with a
step/token pair this plant never published) counts in ``foreign_commands``,
a second answer for one step in ``duplicate_commands``; either sets
``command_conflict`` on the next sample and is never applied.  A plant
started by a launcher (``lifeline``) accepts a reset of that launcher's run
only.

Every one is declared with its effective value, unit and range
(:func:`plant_parameters`); the bench set's keys are declared read-only.  At run
time ``command_timeout`` and the three trips may change (``ros2 param set``):
the change is checked as at start and applies from the next step (announced on
``parameter_changes`` with that step's bench time).  A trip may be tightened
during a run, never loosened (refused with the reason), and never set above
its rating (``over_current_limit`` ≤ ``driver_current_rating``,
``tire_speed_limit`` ≤ ``tire_speed_rating``, ``roller_speed_limit`` ≤
``roller_speed_rating``, keys of the parameter set): at start a higher value is
warned about and held at the rating, at run time it is refused.

Services: ``reset`` (ResetBench), ``emergency_stop`` (SetEmergencyStop).
"""

from __future__ import annotations

import dataclasses
import math
import sys
import time

import numpy as np
from rclpy.node import Node
from rclpy.parameter import Parameter
from rosgraph_msgs.msg import Clock

from tirebench_model.bench_sample import BenchSample
from tirebench_model.command_admission import Admission, CommandAdmission
from tirebench_model.parameter_perturbation import describe_difference, perturb
from tirebench_model.parameters import BenchParameters
from tirebench_model.published_sensors import PublishedSensors, SensorNoise
from tirebench_model.safety import (
    DEFAULT_ROLLER_SPEED_LIMIT,
    DEFAULT_TIRE_SPEED_LIMIT,
    SafetyLimits,
    SafetyStatus,
    SafetySupervisor,
    default_over_current_limit,
)
from tirebench_model.simulator import BenchSimulator
from tirebench_model.timing import LatencyRing
from tirebench_msgs.msg import MotorCommand, PlantState
from tirebench_msgs.srv import ResetBench, SetEmergencyStop
from tirebench_node import node_runtime, realtime, topics
from tirebench_node.diagnostics import DiagnosticsPublisher
from tirebench_node.layout_take import LayoutReader, TakenCommand
from tirebench_node.node_parameters import (
    ChangeAnnouncer,
    NodeParameter,
    check_overrides_used,
    declare_mode_and_period,
    declare_parameter,
    install_validator,
    overrides,
)
from tirebench_node.node_runtime import ManualTakeGroup, MessageWaiter
from tirebench_params.ranges import Range
from tirebench_plant.bench_parameters import bench_parameters, hold_at_rating
from tirebench_plant.plant_report import limit_values, plant_diagnostic_status, plant_state_message

OWN_PARAMETERS = (
    "mode",
    "control_period",
    "command_timeout",
    "over_current_limit",
    "tire_speed_limit",
    "roller_speed_limit",
    "stateless_friction",
    "autostart",
    "parameter_perturbation",
    "perturbation_seed",
    "identity_check",
) + node_runtime.RUNTIME_PARAMETERS
#: The safety limits a run may tighten (never loosen) and the rating each is bounded by.
SAFETY_LIMITS = {
    "over_current_limit": "driver_current_rating",
    "tire_speed_limit": "tire_speed_rating",
    "roller_speed_limit": "roller_speed_rating",
}


def plant_parameters(params: BenchParameters, mode: str, period: float) -> dict[str, NodeParameter]:
    """The plant's own parameters: defaults, meaning, allowed values (the one validator)."""
    return {
        spec.name: spec
        for spec in (
            NodeParameter(
                "command_timeout",
                0.5 if mode == "lockstep" else 5 * period,
                "a command older than this no longer counts: 0 V [s] (lockstep: wall clock)",
                Range("t_out", "s", low=0.0, high=60.0, low_open=True),
                read_only=False,
            ),
            NodeParameter(
                "over_current_limit",
                default_over_current_limit(params.current_limit),
                "over-current trip |i| [A] "
                "(default 1.2 × current_limit; 0 at start = that default)",
                Range("i_trip", "A", low=0.0, high=params.driver_current_rating, low_open=True),
                read_only=False,
            ),
            NodeParameter(
                "tire_speed_limit",
                DEFAULT_TIRE_SPEED_LIMIT,
                "over-speed trip |ω1| [rad/s]",
                Range("ω1_trip", "rad/s", low=0.0, high=params.tire_speed_rating, low_open=True),
                read_only=False,
            ),
            NodeParameter(
                "roller_speed_limit",
                DEFAULT_ROLLER_SPEED_LIMIT,
                "over-speed trip |ω2| [rad/s]",
                Range("ω2_trip", "rad/s", low=0.0, high=params.roller_speed_rating, low_open=True),
                read_only=False,
            ),
            NodeParameter(
                "stateless_friction",
                False,
                "the plant uses the friction model's steady-state map (no friction state)",
            ),
            NodeParameter(
                "autostart", False, "start at rest (all zero) without waiting for a reset"
            ),
            NodeParameter(
                "parameter_perturbation",
                0.0,
                "σ_p: the simulated bench's physical parameters are the set's times exp(σ_p·n), "
                "n standard normal per parameter (tirebench_model.parameter_perturbation); 0 = "
                "exactly the set [-]",
                Range("σ_p", "", low=0.0, high=0.5),
            ),
            NodeParameter(
                "perturbation_seed",
                0,
                "seed of the parameter perturbation",
                Range("seed", "", low=0.0, high=2.0**31 - 1, integer=True),
            ),
            NodeParameter(
                "identity_check",
                True,
                "apply only this run's first answer to each sample "
                "(false: for the benchmark's A/B of its cost only)",
            ),
        )
    }


def declare_limit(
    node: Node, spec: NodeParameter, rating_key: str, params: BenchParameters
) -> float:
    """A safety limit: declared as given, but never above its rating (warned about, held at it)."""
    if spec.name == "over_current_limit" and overrides(node).get(spec.name) == 0:
        node._parameter_overrides.pop(spec.name)  # the documented "0 = 1.2 × current_limit"
    hold_at_rating(node, spec.name, spec.default, rating_key, params)
    return float(declare_parameter(node, spec))


class PlantNode(Node):
    """ROS face of the simulated bench; the physics is the library's."""

    AUTOSTART_SETTLE = 1.0  # [s] after the first controller match, before an autostart publishes

    def __init__(self) -> None:
        super().__init__(
            "plant",
            namespace=topics.NAMESPACE,
            automatically_declare_parameters_from_overrides=False,
        )
        self.mode, self.period = declare_mode_and_period(self)
        self.params = bench_parameters(self, OWN_PARAMETERS)
        self.specs = plant_parameters(self.params, self.mode, self.period)
        timeout = float(declare_parameter(self, self.specs["command_timeout"]))
        limits = {
            name: declare_limit(self, self.specs[name], rating, self.params)
            for name, rating in SAFETY_LIMITS.items()
        }
        self.supervisor = SafetySupervisor(
            SafetyLimits(
                supply_voltage=self.params.supply_voltage,
                current_limit=limits["over_current_limit"],
                tire_speed_limit=limits["tire_speed_limit"],
                roller_speed_limit=limits["roller_speed_limit"],
                command_timeout=timeout,
            )
        )
        # The physics may run a perturbed bench; everything else (and what the node declares,
        # hence what the recorder stores) keeps the set's values, as on a real bench.
        self.physics = perturb(
            self.params,
            float(declare_parameter(self, self.specs["parameter_perturbation"])),
            int(declare_parameter(self, self.specs["perturbation_seed"])),
        )
        if self.physics is not self.params:
            self.get_logger().info(
                "perturbed bench: " + describe_difference(self.params, self.physics)
            )
        self.simulator = BenchSimulator(
            self.physics,
            stateless_friction=bool(declare_parameter(self, self.specs["stateless_friction"])),
        )
        self.autostart = bool(declare_parameter(self, self.specs["autostart"]))
        self.sensors = PublishedSensors(SensorNoise.from_parameters(self.params), self.period)
        self.admission = CommandAdmission(
            check_identity=bool(declare_parameter(self, self.specs["identity_check"]))
        )
        self.run_id = 0
        check_overrides_used(self)
        # Runtime changes: checked now, applied at the next step boundary (publish_state).
        self.pending_changes: list[Parameter] = []
        self.announcer = ChangeAnnouncer(self)
        install_validator(self, self._check_change, self.pending_changes.extend)

        self.state_publisher = self.create_publisher(
            PlantState, topics.PLANT_STATE, topics.BENCH_QOS
        )
        self.clock_publisher = self.create_publisher(Clock, topics.CLOCK, topics.CLOCK_QOS)
        # One message per publisher, refilled each step (rclpy serialises at publish; the loop
        # and the executor share this thread).
        self._state_message = PlantState()
        self._clock_message = Clock()
        self.diagnostics = DiagnosticsPublisher(self)
        # Taken raw, its four fields read by layout: the take is on the critical path.
        self.command_reader = LayoutReader(
            MotorCommand, "tirebench_msgs/msg/MotorCommand", TakenCommand, TakenCommand.FIELDS
        )
        self.command_subscription = self.create_subscription(
            MotorCommand,
            topics.MOTOR_COMMAND,
            lambda _data: None,
            topics.BENCH_QOS,
            callback_group=ManualTakeGroup(),
            raw=True,
        )
        self.create_service(ResetBench, topics.RESET_SERVICE, self._on_reset)
        self.create_service(
            SetEmergencyStop, topics.EMERGENCY_STOP_SERVICE, self._on_emergency_stop
        )
        self.create_timer(1.0, self._publish_diagnostics)
        # A demotion (realtime.py) is published at once, not with the next 1 Hz status, so one
        # in a run's last second still reaches its verdict.
        realtime.on_demoted(lambda _message: self._publish_diagnostics())

        self.step = 0
        self.start_time = 0.0
        self.start_step = 0
        self.running = False
        self.awaiting_first_command = False
        self.last_status = SafetyStatus()
        self.answered_step: int | None = None  # step of the latest valid command received
        self.deadline_misses = 0
        self.late_commands = 0
        self.first_deadline_miss_step: int | None = (
            None  # plant step of the first miss since the reset
        )
        self.first_late_command_step: int | None = None
        self.steps_run = 0
        self.tick_lateness = LatencyRing()  # realtime: tick time minus its schedule
        self.round_trip = LatencyRing()  # PlantState k published -> MotorCommand k taken
        self.published_at: tuple[int, float] = (-1, 0.0)
        self.reset_pending = False
        self.hold_for_match = False  # autostart: publish nothing until a controller is matched
        if self.autostart:
            self._reset_to(0.0, 0.0, 0.0, steady=False, step=0, time_=0.0)
            self.hold_for_match = True
        self.get_logger().info(
            f"plant ready: mode {self.mode}, period {self.period * 1e3:g} ms, parameter set "
            f"{self.params.name!r}, friction {self.params.friction.model}"
            + (
                ""
                if self.params.is_motor_conservative
                else " (K_f != K_m: the motor model is not energy-conserving)"
            )
        )

    # -- time ------------------------------------------------------------
    def bench_time(self, step: int) -> float:
        return self.start_time + (step - self.start_step) * self.period

    # -- callbacks -------------------------------------------------------
    def take_commands(self) -> None:
        """Handle every command that has arrived (the loops take them, not the executor)."""
        while (data := MessageWaiter.take(self.command_subscription)) is not None:
            self._on_command(self.command_reader.read(data))

    def _on_command(self, command: TakenCommand | MotorCommand) -> None:
        if not self.running:
            return
        lockstep = self.mode == "lockstep"
        admission = self.admission.admit(
            command.run_id, command.step, command.sample_token, self.step, lockstep
        )
        if admission is not Admission.ACCEPTED:
            if admission is not Admission.LATE:
                self.get_logger().warn(
                    f"{admission.value} command rejected (step {command.step}, run "
                    f"{command.run_id:016x}; this run {self.run_id:016x}, step {self.step})",
                    throttle_duration_sec=1.0,
                )
            return
        if command.step == self.published_at[0]:
            self.round_trip.add(time.monotonic() - self.published_at[1])
        if lockstep:
            self.supervisor.receive_command(command.voltage, self.bench_time(self.step))
            self.answered_step = command.step
            self.awaiting_first_command = False
        else:
            if command.step < self.step:
                self.late_commands += 1
                if self.first_late_command_step is None:
                    self.first_late_command_step = self.step
            self.supervisor.receive_command(command.voltage, time.monotonic())
            self.answered_step = command.step
            self.awaiting_first_command = False

    def _on_reset(
        self, request: ResetBench.Request, response: ResetBench.Response
    ) -> ResetBench.Response:
        values = (request.tire_speed, request.roller_speed, request.current, request.time)
        if not all(math.isfinite(v) for v in values):
            response.success = False
            response.message = f"reset refused: non-finite value in {values}"
            return response
        own_run = node_runtime.lifeline_run()
        if own_run is not None and request.run_id != own_run:
            response.success = False
            response.message = (
                f"reset refused: this plant belongs to run {own_run:016x} (its "
                f"launcher's lifeline), not {request.run_id:016x}"
            )
            return response
        self._reset_to(
            request.tire_speed,
            request.roller_speed,
            request.current,
            steady=request.friction_at_steady_state,
            step=request.step,
            time_=request.time,
            run_id=request.run_id,
        )
        self.hold_for_match = False  # a reset starts the run: whoever called it is ready
        response.success = True
        response.message = (
            f"bench reset for run {request.run_id:016x} at step {request.step}, "
            f"t = {request.time} s: "
            f"omega1 = {request.tire_speed} rad/s, omega2 = {request.roller_speed} "
            f"rad/s, i = {request.current} A, friction "
            + ("at steady state" if request.friction_at_steady_state else "zero")
        )
        self.get_logger().info(response.message)
        return response

    def _reset_to(
        self,
        tire_speed: float,
        roller_speed: float,
        current: float,
        *,
        steady: bool,
        step: int,
        time_: float,
        run_id: int = 0,
    ) -> None:
        cold = None if steady else np.zeros(self.simulator.dynamics.state_size)
        self.simulator.reset(
            tire_speed=tire_speed,
            roller_speed=roller_speed,
            current=current,
            friction_state=cold,
            time=time_,
        )
        self.supervisor.reset()
        self.sensors.reset()
        self.run_id = int(run_id)
        self.admission.reset(self.run_id)
        self.tick_lateness.clear()
        self.round_trip.clear()
        self.deadline_misses = self.late_commands = 0
        self.first_deadline_miss_step = self.first_late_command_step = None
        self.step = step
        self.start_step = step
        self.start_time = time_
        self.last_status = SafetyStatus(
            emergency_stop_latched=self.supervisor.emergency_stop_latched
        )
        self.answered_step = None
        self.running = True
        self.awaiting_first_command = True
        self.reset_pending = True

    def _on_emergency_stop(
        self, request: SetEmergencyStop.Request, response: SetEmergencyStop.Response
    ) -> SetEmergencyStop.Response:
        self.supervisor.set_emergency_stop(request.engage)
        response.success = True
        response.latched = self.supervisor.emergency_stop_latched
        response.message = (
            "e-stop latched: 0 V until cleared" if request.engage else "e-stop cleared"
        )
        self.get_logger().warn(response.message) if request.engage else self.get_logger().info(
            response.message
        )
        return response

    # -- runtime parameters -------------------------------------------------
    def _check_change(self, parameter: Parameter) -> str | None:
        """The start-up check, plus: no safety limit loosened while a run goes on."""
        spec = self.specs.get(parameter.name)
        if spec is None or spec.read_only:
            return f"'{parameter.name}' is read-only: restart the plant to change it"
        problem = spec.problem(parameter.value)
        if problem is not None:
            return problem
        if parameter.name in SAFETY_LIMITS and self.running:
            current = self._limit_value(parameter.name)
            if float(parameter.value) > current:
                return (
                    f"'{parameter.name}' = {parameter.value!r} would loosen the limit "
                    f"({current:g}) during a run: refused (tightening is allowed; loosen "
                    "between runs)"
                )
        return None

    def _limit_value(self, name: str) -> float:
        limits = self.supervisor.limits
        return {
            "over_current_limit": limits.current_limit,
            "tire_speed_limit": limits.tire_speed_limit,
            "roller_speed_limit": limits.roller_speed_limit,
            "command_timeout": limits.command_timeout,
        }[name]

    def apply_pending_changes(self) -> None:
        """Apply accepted changes at this step boundary and announce the step they hold from."""
        if not self.pending_changes:
            return
        changes, self.pending_changes[:] = list(self.pending_changes), []
        fields = {
            "over_current_limit": "current_limit",
            "tire_speed_limit": "tire_speed_limit",
            "roller_speed_limit": "roller_speed_limit",
            "command_timeout": "command_timeout",
        }
        values = {fields[p.name]: float(p.value) for p in changes if p.name in fields}
        self.supervisor.limits = dataclasses.replace(self.supervisor.limits, **values)
        self.announcer.announce(changes, self.step, self.bench_time(self.step))

    def wait_for_controller(self, waiter: MessageWaiter) -> None:
        """Autostart: hold the first state until a controller can hear it and answer it."""
        while node_runtime.running() and self.hold_for_match:
            if (
                self.state_publisher.get_subscription_count() > 0
                and self.command_subscription.get_publisher_count() > 0
            ):
                # Matching is per pair of endpoints: give the others discovered with it (a
                # recorder, the controller's own reader) a moment, as the launcher does.
                settle = time.monotonic() + self.AUTOSTART_SETTLE
                while node_runtime.running() and self.hold_for_match and time.monotonic() < settle:
                    waiter.wait(0.1)
                self.get_logger().info("autostart: a controller is matched, starting")
                break
            waiter.wait(0.1)
        self.hold_for_match = False

    # -- one step ----------------------------------------------------------
    def publish_state(self) -> None:
        self.apply_pending_changes()
        t = self.bench_time(self.step)
        # The simulator's own values, not its BenchState: this is on the critical path.
        simulator = self.simulator
        current, tire_speed, roller_speed = (
            simulator.current,
            simulator.tire_speed,
            simulator.roller_speed,
        )
        was_tripped = (self.supervisor.over_current_tripped, self.supervisor.over_speed_tripped)
        self.supervisor.check_measurements(current, tire_speed, roller_speed)
        if (
            self.supervisor.over_current_tripped,
            self.supervisor.over_speed_tripped,
        ) != was_tripped:
            # Each trip once, with its cause, value and limit (the run's verdict names it too).
            self.get_logger().error(
                f"trip at step {self.step}: {self.supervisor.trip_reason}; 0 V until a reset"
            )
        status = self.last_status
        # What is published, not the physics: exact unless the set gives sensors.
        measured = self.sensors.measure(
            self.step, tire_speed, roller_speed, current, simulator.friction_coefficient
        )
        sample = BenchSample(
            step=self.step,
            time=t,
            tire_speed=measured.tire_speed,
            roller_speed=measured.roller_speed,
            current=measured.current,
            applied_voltage=status.applied_voltage,
            status=status,
            emergency_stop_latched=self.supervisor.emergency_stop_latched,
            over_current_tripped=self.supervisor.over_current_tripped,
            over_speed_tripped=self.supervisor.over_speed_tripped,
            counters=self.supervisor.counters,
            friction_coefficient=measured.friction_coefficient,
            friction_source=PlantState.FRICTION_SIMULATED,
            normal_load=self.params.normal_load,
            mean_bristle_deflection=simulator.mean_friction_state,
        )
        message = plant_state_message(sample, self.params, self._state_message)
        admission = self.admission
        message.run_id = self.run_id
        message.sample_token = admission.published(self.step)
        message.command_conflict = admission.take_conflict()
        message.foreign_commands = admission.foreign_commands
        message.duplicate_commands = admission.duplicate_commands
        self.published_at = (self.step, time.monotonic())
        self.state_publisher.publish(message)
        # After the state: the controller's answer is on the critical path, the clock is not.
        clock = self._clock_message.clock
        clock.sec, clock.nanosec = message.header.stamp.sec, message.header.stamp.nanosec
        self.clock_publisher.publish(self._clock_message)

    def advance(self, now: float) -> None:
        """Apply the supervisor's decision for the next period and integrate it."""
        status = self.supervisor.decide(now)
        if status.command_timeout:
            self.supervisor.count_timeout()
        self.simulator.step(status.applied_voltage, self.period)
        self.last_status = status
        self.step += 1
        self.steps_run += 1

    # -- diagnostics -------------------------------------------------------
    def _publish_diagnostics(self) -> None:
        counters = self.supervisor.counters
        values = {
            "mode": self.mode,
            "step": self.step,
            "steps_run": self.steps_run,
            "clipped_commands": counters.clipped_commands,
            "rejected_commands": counters.rejected_commands,
            "timed_out_steps": counters.timed_out_steps,
            "deadline_misses": self.deadline_misses,
            "late_commands": self.late_commands,
            "run_id": f"{self.run_id:016x}",
            "foreign_commands": self.admission.foreign_commands,
            "duplicate_commands": self.admission.duplicate_commands,
            **node_runtime.lifeline_values(),
            **node_runtime.realtime_values(),
            "first_deadline_miss_step": _step_text(self.first_deadline_miss_step),
            "first_late_command_step": _step_text(self.first_late_command_step),
            **limit_values(self.supervisor.limits),
            **timing_values("tick_lateness", self.tick_lateness),
            **timing_values("round_trip", self.round_trip),
            "parameter_set": self.params.name,
            "motor_energy_conserving": self.params.is_motor_conservative,
        }
        self.diagnostics.publish(
            plant_diagnostic_status(
                running=self.running,
                emergency_stop_latched=self.supervisor.emergency_stop_latched,
                tripped=self.supervisor.tripped,
                trip_reason=self.supervisor.trip_reason,
                command_timeout=self.last_status.command_timeout,
                awaiting_first_command=self.awaiting_first_command,
                values=values,
                hardware_id="simulated bench",
            )
        )


def _step_text(step: int | None) -> str:
    return "" if step is None else str(step)


def timing_values(name: str, ring: LatencyRing) -> dict[str, str]:
    p50, p99 = ring.percentiles_us(50, 99)
    return {
        f"{name}_p50_us": f"{p50:.1f}",
        f"{name}_p99_us": f"{p99:.1f}",
        f"{name}_samples": str(len(ring)),
    }


def run_lockstep(node: PlantNode, waiter: MessageWaiter) -> None:
    """The lockstep loop: publish step k, wait for its command (or time out), integrate."""
    while node_runtime.running():
        if not node.running:
            node.take_commands()
            waiter.wait(0.1)
            continue
        node.wait_for_controller(waiter)
        node.reset_pending = False
        node.supervisor.forget_command()  # only an answer to this step counts
        node.publish_state()
        step = node.step
        deadline = time.monotonic() + node.supervisor.limits.command_timeout
        republish = time.monotonic() + 1.0
        while node_runtime.running() and not node.reset_pending:
            node.take_commands()
            if node.answered_step == step:
                break
            if node.awaiting_first_command:
                if node.autostart and time.monotonic() > republish:
                    node.publish_state()  # until answered: a match seen here may not be complete
                    republish = time.monotonic() + 1.0
                waiter.wait(0.1)
                continue
            remaining = deadline - time.monotonic()
            if remaining <= 0:
                break
            waiter.wait(remaining)
        if node.reset_pending:
            continue
        node.advance(node.bench_time(step))


def run_realtime(node: PlantNode, waiter: MessageWaiter) -> None:
    """The real-time loop: one tick per wall-clock period.

    After a reset the plant publishes its state and holds it until the first
    command arrives (so a run starts when the controller is ready); from then
    on it ticks on the wall clock, whatever arrives.
    """
    next_tick = 0.0
    timer = node_runtime.tick_timer()

    def between() -> bool:
        node.take_commands()
        return node.reset_pending or not node_runtime.running()

    while node_runtime.running():
        if not node.running:
            node.take_commands()
            waiter.wait(0.1)
            continue
        if node.reset_pending:
            node.wait_for_controller(waiter)
            node.reset_pending = False
            node.publish_state()
            republish = time.monotonic() + 1.0
            while node_runtime.running() and node.awaiting_first_command and not node.reset_pending:
                node.take_commands()
                if node.autostart and time.monotonic() > republish:
                    node.publish_state()
                    republish = time.monotonic() + 1.0
                waiter.wait(0.1)
            next_tick = time.monotonic() + node.period
            continue
        # Block until just before the tick, then spin the last ≤ 200 µs (tick_timer):
        # the wake-up latency of a blocking wait no longer delays the tick.
        timer.wait_until(next_tick, waiter.wait, between)
        if node.reset_pending or not node_runtime.running():
            continue
        now = time.monotonic()
        node.tick_lateness.add(now - next_tick)
        if now - next_tick > node.period:
            node.deadline_misses += 1
            if node.first_deadline_miss_step is None:
                node.first_deadline_miss_step = node.step
        node.advance(now)
        node.publish_state()
        next_tick += node.period
        if now - next_tick > 10 * node.period:
            next_tick = now  # far behind (e.g. the process was stopped): do not burst


def main(argv: list[str] | None = None) -> int:
    return node_runtime.run_node(
        "plant_node",
        argv,
        PlantNode,
        lambda node: [node.command_subscription],
        lambda node, waiter: (run_lockstep if node.mode == "lockstep" else run_realtime)(
            node, waiter
        ),
    )


if __name__ == "__main__":
    sys.exit(main())
