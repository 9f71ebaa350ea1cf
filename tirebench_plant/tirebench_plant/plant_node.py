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
        benchmark's A/B of its cost only (no key is checked either).
    lifeline, lifeline_timeout: see :class:`tirebench_node.node_runtime.Lifeline`.

Run identity: the reset's ``run_id`` is stamped on every ``PlantState``
with a fresh random ``sample_token``; a command of another run (or with a
step/token pair this plant never published) counts in ``foreign_commands``,
one without the run's command key (``TIREBENCH_COMMAND_KEY_FILE``,
:mod:`tirebench_model.command_authentication`) in ``unauthenticated_commands``,
a second answer for one step in ``duplicate_commands``; each sets
``command_conflict`` on the next sample and is never applied.  Commands are taken at a
bounded cost each, never past the step's deadline or tick
(:mod:`tirebench_plant.command_intake`).  A plant started by a launcher (``lifeline``)
accepts a reset of that launcher's run only.

The parameters are declared with their effective values, units and ranges; at run
time ``command_timeout`` and the three trips may change, tightened during a run, never
loosened, never above their ratings (:mod:`tirebench_plant.plant_parameters`).  The step
logic itself is ROS-free (:class:`tirebench_plant.simulated_plant.SimulatedPlant`); this
module is its ROS face.

Services: ``reset`` (ResetBench), ``emergency_stop`` (SetEmergencyStop).  A reset
that gives its run's ``last_step`` starts a maneuver: until the plant has passed that
step, every further reset (whoever calls it, whatever run id) is refused with the
reason and counted as a notice of the run (its ``/diagnostics``,
:mod:`tirebench_node.run_notices`); an e-stop is always honoured.
"""

from __future__ import annotations

import math
import sys
import time

from rclpy.node import Node
from rclpy.parameter import Parameter
from rosgraph_msgs.msg import Clock

from tirebench_model.command_admission import Admission
from tirebench_model.parameter_perturbation import describe_difference, perturb
from tirebench_model.safety import SafetyLimits, SafetySupervisor
from tirebench_model.timing import LatencyRing
from tirebench_msgs.msg import MotorCommand, PlantState
from tirebench_msgs.srv import ResetBench, SetEmergencyStop
from tirebench_node import node_runtime, realtime, topics
from tirebench_node.diagnostics import DiagnosticsPublisher
from tirebench_node.layout_take import TakenCommand
from tirebench_node.matched_publishers import MatchedPublishersLog
from tirebench_node.node_parameters import (
    ChangeAnnouncer,
    check_overrides_used,
    declare_mode_and_period,
    declare_parameter,
    install_validator,
)
from tirebench_node.node_runtime import MessageWaiter
from tirebench_node.run_notices import RunNotices
from tirebench_plant.bench_parameters import bench_parameters
from tirebench_plant.command_intake import CommandIntake, authenticator_from_environment
from tirebench_plant.plant_parameters import (
    OWN_PARAMETERS,
    SAFETY_LIMITS,
    change_problem,
    declare_limits,
    limits_with_changes,
    plant_parameters,
)
from tirebench_plant.plant_report import limit_values, plant_diagnostic_status, plant_state_message
from tirebench_plant.simulated_plant import SimulatedPlant

# What the identification tests and the sweep read of the plant's parameters.
__all__ = ["OWN_PARAMETERS", "SAFETY_LIMITS", "PlantNode", "main"]


class PlantNode(Node):
    """ROS face of the simulated bench; the step logic is :class:`SimulatedPlant`'s."""

    AUTOSTART_SETTLE = 1.0  # [s] after the first controller match, before an autostart publishes

    def __init__(self) -> None:
        super().__init__(
            "plant",
            namespace=topics.NAMESPACE,
            automatically_declare_parameters_from_overrides=False,
        )
        self.mode, self.period = declare_mode_and_period(self)
        self.params = bench_parameters(self, OWN_PARAMETERS, families=())
        self.plant = self._declare_plant()
        check_overrides_used(self)
        # The run's last step (ResetBench.last_step; None: not given): until the plant has
        # passed it a maneuver runs, and a reset is refused.
        self.run_end: int | None = None
        self.notices = RunNotices()
        # Runtime changes: checked now, applied at the next step boundary (publish_state).
        self.pending_changes: list[Parameter] = []
        self.announcer = ChangeAnnouncer(
            self,
            self.notices,
            self._publish_diagnostics,
            self.maneuver_runs,
            lambda: self.plant.step,
        )
        install_validator(self, self._check_change, self.pending_changes.extend, self.announcer)

        self.state_publisher = self.create_publisher(
            PlantState, topics.PLANT_STATE, topics.BENCH_QOS
        )
        self.clock_publisher = self.create_publisher(Clock, topics.CLOCK, topics.CLOCK_QOS)
        # One message per publisher, refilled each step (rclpy serialises at publish; the loop
        # and the executor share this thread).
        self._state_message = PlantState()
        self._clock_message = Clock()
        self.diagnostics = DiagnosticsPublisher(self)
        # Taken raw, read by layout, at a bounded cost each (command_intake): the critical path.
        self.commands = CommandIntake(self, self.plant.admission)
        self.command_reader = self.commands.reader
        self.command_subscription = self.commands.subscription
        MatchedPublishersLog(self, [self.command_subscription])  # the launcher waits for it
        self.create_service(ResetBench, topics.RESET_SERVICE, self._on_reset)
        self.create_service(
            SetEmergencyStop, topics.EMERGENCY_STOP_SERVICE, self._on_emergency_stop
        )
        self.create_timer(1.0, self._publish_diagnostics)
        # A demotion (realtime.py) is published at once, not with the next 1 Hz status, so one
        # in a run's last second still reaches its verdict.
        realtime.on_demoted(lambda _message: self._publish_diagnostics())

        self.reset_pending = False
        self.hold_for_match = False  # autostart: publish nothing until a controller is matched
        if self.autostart:
            self._reset_to(0.0, 0.0, 0.0, steady=False, step=0, time_=0.0)
            self.hold_for_match = True
        motor_note = self.params.motor_note()
        self.get_logger().info(
            f"plant ready: mode {self.mode}, period {self.period * 1e3:g} ms, parameter set "
            f"{self.params.name!r}, friction {self.params.friction.model}"
            + ("" if motor_note is None else f" ({motor_note})")
        )

    def _declare_plant(self) -> SimulatedPlant:
        """Declare the plant's own parameters (:mod:`.plant_parameters`); the plant they give."""
        self.specs = plant_parameters(self.params, self.mode, self.period)
        specs = self.specs
        timeout = float(declare_parameter(self, specs.command_timeout))
        limits = declare_limits(self, specs, self.params)
        # The physics may run a perturbed bench; everything else (and what the node declares,
        # hence what the recorder stores) keeps the set's values, as on a real bench.
        physics = perturb(
            self.params,
            float(declare_parameter(self, specs.parameter_perturbation)),
            int(declare_parameter(self, specs.perturbation_seed)),
        )
        if physics is not self.params:
            self.get_logger().info("perturbed bench: " + describe_difference(self.params, physics))
        stateless_friction = bool(declare_parameter(self, specs.stateless_friction))
        self.autostart = bool(declare_parameter(self, specs.autostart))
        check_identity = bool(declare_parameter(self, specs.identity_check))
        authenticator = authenticator_from_environment()
        return SimulatedPlant(
            self.params,
            physics,
            self.period,
            lockstep=self.mode == "lockstep",
            limits=SafetyLimits(
                supply_voltage=self.params.supply_voltage,
                current_limit=limits["over_current_limit"],
                tire_speed_limit=limits["tire_speed_limit"],
                roller_speed_limit=limits["roller_speed_limit"],
                command_timeout=timeout,
            ),
            stateless_friction=stateless_friction,
            check_identity=check_identity,
            friction_source=PlantState.FRICTION_SIMULATED,
            authenticator=authenticator,
        )

    # -- what the loops (and the benchmarks) drive -------------------------------
    @property
    def supervisor(self) -> SafetySupervisor:
        return self.plant.supervisor

    @property
    def answered_step(self) -> int | None:
        return self.plant.answered_step

    def bench_time(self, step: int) -> float:
        return self.plant.bench_time(step)

    def advance(self, now: float) -> None:
        """Apply the supervisor's decision for the next period and integrate it."""
        self.plant.advance(now)

    # -- callbacks -------------------------------------------------------
    def take_commands(self, until: float, stop_at_accepted: bool = False) -> None:
        """Handle the commands that have arrived, until ``until`` (monotonic [s]) at the latest
        (the loops take them, not the executor; :mod:`.command_intake`)."""
        self.commands.take(self._on_command, until, stop_at_accepted)

    def _on_command(self, command: TakenCommand | MotorCommand) -> Admission:
        plant = self.plant
        if not plant.running:
            return Admission.LATE  # no run yet: nothing to answer, nothing to count
        return plant.receive(
            command.run_id, command.step, command.sample_token, command.voltage, command.mac
        )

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
        if self.maneuver_runs():
            return self._refuse_reset(request, response)
        self.run_end = int(request.last_step) or None
        self.notices.clear()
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

    def maneuver_runs(self) -> bool:
        """A run with a known last step goes on: the plant has not passed that step."""
        return self.plant.running and self.run_end is not None and self.plant.step <= self.run_end

    def _refuse_reset(
        self, request: ResetBench.Request, response: ResetBench.Response
    ) -> ResetBench.Response:
        """A reset while a maneuver runs (from anyone): refused, one of the run's notices."""
        plant = self.plant
        response.success = False
        response.message = self.notices.refuse(
            plant.step,
            f"ResetBench(run_id={request.run_id:016x}, step={request.step}) on "
            f"{self.get_fully_qualified_name()}/{topics.RESET_SERVICE}",
            f"run {plant.run_id:016x} runs to step {self.run_end} (now {plant.step}); "
            "a reset mid-run is refused",
        )
        self.get_logger().warn(response.message)
        self._publish_diagnostics()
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
        self.plant.reset(
            tire_speed, roller_speed, current, steady=steady, step=step, time_=time_, run_id=run_id
        )
        self.reset_pending = True

    def _on_emergency_stop(
        self, request: SetEmergencyStop.Request, response: SetEmergencyStop.Response
    ) -> SetEmergencyStop.Response:
        supervisor = self.plant.supervisor
        supervisor.set_emergency_stop(request.engage)
        response.success = True
        response.latched = supervisor.emergency_stop_latched
        response.message = (
            "e-stop latched: 0 V until cleared" if request.engage else "e-stop cleared"
        )
        # rclpy wants one severity per call site: two calls, not one with a chosen method.
        if request.engage:
            self.get_logger().warn(response.message)
        else:
            self.get_logger().info(response.message)
        return response

    # -- runtime parameters -------------------------------------------------
    def _check_change(self, parameter: Parameter) -> str | None:
        """The start-up check, plus: no safety limit loosened while a run goes on."""
        plant = self.plant
        return change_problem(
            self.specs.by_name().get(parameter.name),
            parameter,
            plant.running,
            plant.supervisor.limits,
        )

    def apply_pending_changes(self) -> None:
        """Apply accepted changes at this step boundary and announce the step they hold from."""
        if not self.pending_changes:
            return
        changes, self.pending_changes[:] = list(self.pending_changes), []
        plant = self.plant
        plant.supervisor.limits = limits_with_changes(plant.supervisor.limits, changes)
        self.announcer.announce(changes, plant.step, plant.bench_time(plant.step))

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
        """Publish ``PlantState`` k and ``/clock`` t_k, after this boundary's changes."""
        self.apply_pending_changes()
        plant = self.plant
        sample, tripped = plant.sample()
        if tripped:
            # Each trip once, with its cause, value and limit (the run's verdict names it too).
            self.get_logger().error(
                f"trip at step {plant.step}: {plant.supervisor.trip_reason}; 0 V until a reset"
            )
        message = plant_state_message(sample, self.params, self._state_message)
        admission = plant.admission
        message.run_id = plant.run_id
        message.sample_token = admission.published(plant.step)
        message.command_conflict = admission.take_conflict()
        message.foreign_commands = admission.foreign_commands
        message.duplicate_commands = admission.duplicate_commands
        message.unauthenticated_commands = admission.unauthenticated_commands
        plant.published_at = (plant.step, time.monotonic())
        self.state_publisher.publish(message)
        # After the state: the controller's answer is on the critical path, the clock is not.
        clock = self._clock_message.clock
        clock.sec, clock.nanosec = message.header.stamp.sec, message.header.stamp.nanosec
        self.clock_publisher.publish(self._clock_message)

    # -- diagnostics -------------------------------------------------------
    def _publish_diagnostics(self) -> None:
        plant = self.plant
        self.commands.log_rejections(plant.run_id)
        supervisor = plant.supervisor
        counters = supervisor.counters
        values = {
            "mode": self.mode,
            "step": plant.step,
            "steps_run": plant.steps_run,
            "clipped_commands": counters.clipped_commands,
            "rejected_commands": counters.rejected_commands,
            "timed_out_steps": counters.timed_out_steps,
            "deadline_misses": plant.deadline_misses,
            "late_commands": plant.late_commands,
            "run_id": f"{plant.run_id:016x}",
            "foreign_commands": plant.admission.foreign_commands,
            "unauthenticated_commands": plant.admission.unauthenticated_commands,
            "duplicate_commands": plant.admission.duplicate_commands,
            "command_authentication": self.commands.authentication,
            **node_runtime.lifeline_values(),
            **node_runtime.realtime_values(),
            **self.notices.values(),
            "first_deadline_miss_step": _step_text(plant.first_deadline_miss_step),
            "first_late_command_step": _step_text(plant.first_late_command_step),
            **limit_values(supervisor.limits),
            **timing_values("tick_lateness", plant.tick_lateness),
            **timing_values("round_trip", plant.round_trip),
            "parameter_set": self.params.name,
            "motor_energy_conserving": self.params.is_motor_conservative,
        }
        self.diagnostics.publish(
            plant_diagnostic_status(
                running=plant.running,
                emergency_stop_latched=supervisor.emergency_stop_latched,
                tripped=supervisor.tripped,
                trip_reason=supervisor.trip_reason,
                command_timeout=plant.last_status.command_timeout,
                awaiting_first_command=plant.awaiting_first_command,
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


#: [s] the longest a take runs while nothing is due (no run, the first command awaited): the
#: loop comes back to its lifeline, reset and republish checks at least this often.
IDLE_TAKE = 0.1
#: [s] real time: a take may end this long after the tick (it takes the command that came
#: during the final spin); so much, and no more, can a flood delay a tick.
TICK_TAKE_SLICE = 50e-6


def run_lockstep(node: PlantNode, waiter: MessageWaiter) -> None:
    """The lockstep loop: publish step k, wait for its command (or time out), integrate.

    The take stops at the awaited answer, and at the step's deadline whatever else keeps
    arriving: a flood of other commands cannot hold the step past its timeout (0 V).
    """
    plant = node.plant
    while node_runtime.running():
        if not plant.running:
            node.take_commands(time.monotonic() + IDLE_TAKE)
            node.commands.wait(waiter, 0.1)
            continue
        node.wait_for_controller(waiter)
        node.reset_pending = False
        plant.supervisor.forget_command()  # only an answer to this step counts
        node.publish_state()
        step = plant.step
        deadline = time.monotonic() + plant.supervisor.limits.command_timeout
        republish = time.monotonic() + 1.0
        # While the controller computes its answer; a step whose answer is always ready by the
        # time the plant looks (never a wait) would otherwise never serve the executor.
        waiter.serve_if_due()
        while node_runtime.running() and not node.reset_pending:
            first = plant.awaiting_first_command
            node.take_commands(
                time.monotonic() + IDLE_TAKE if first else deadline, stop_at_accepted=True
            )
            if plant.answered_step == step:
                break
            if plant.awaiting_first_command:
                if node.autostart and time.monotonic() > republish:
                    node.publish_state()  # until answered: a match seen here may not be complete
                    republish = time.monotonic() + 1.0
                node.commands.wait(waiter, 0.1)
                continue
            remaining = deadline - time.monotonic()
            if remaining <= 0:
                break
            node.commands.wait(waiter, remaining)
        if node.reset_pending:
            continue
        plant.advance(plant.bench_time(step))


def run_realtime(node: PlantNode, waiter: MessageWaiter) -> None:
    """The real-time loop: one tick per wall-clock period.

    After a reset the plant publishes its state and holds it until the first
    command arrives (so a run starts when the controller is ready); from then
    on it ticks on the wall clock, whatever arrives.
    """
    plant = node.plant
    next_tick = 0.0
    timer = node_runtime.tick_timer()

    def between() -> bool:
        node.take_commands(next_tick + TICK_TAKE_SLICE)
        return node.reset_pending or not node_runtime.running()

    def block(timeout: float) -> None:
        node.commands.wait(waiter, timeout)

    while node_runtime.running():
        if not plant.running:
            node.take_commands(time.monotonic() + IDLE_TAKE)
            node.commands.wait(waiter, 0.1)
            continue
        if node.reset_pending:
            node.wait_for_controller(waiter)
            node.reset_pending = False
            node.publish_state()
            republish = time.monotonic() + 1.0
            while (
                node_runtime.running() and plant.awaiting_first_command and not node.reset_pending
            ):
                node.take_commands(time.monotonic() + IDLE_TAKE)
                if node.autostart and time.monotonic() > republish:
                    node.publish_state()
                    republish = time.monotonic() + 1.0
                node.commands.wait(waiter, 0.1)
            next_tick = time.monotonic() + plant.period
            continue
        # Block until just before the tick, then spin the last ≤ 200 µs (tick_timer):
        # the wake-up latency of a blocking wait no longer delays the tick.
        timer.wait_until(next_tick, block, between)
        if node.reset_pending or not node_runtime.running():
            continue
        now = time.monotonic()
        plant.tick(now, next_tick)
        plant.advance(now)
        node.publish_state()
        next_tick += plant.period
        if now - next_tick > 10 * plant.period:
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
