"""The controller as a ROS node: ``ros2 run tirebench_control controller_node``.

Subscribes to ``PlantState`` and ``Reference``, publishes ``MotorCommand``
and ``ControllerState`` for every plant step.  The control law, its input
checks and its construction from parameters are the library's
(:mod:`tirebench_control.controller_factory`, :mod:`tirebench_control.input_guard`),
the same code the offline closed loop runs.

Modes (parameter ``mode``):

``lockstep``
    Each ``PlantState`` k is answered with the reference of step k.  The
    trajectory publishes ahead of the plant, so that reference is normally
    already here; if not, the state waits up to ``reference_wait`` seconds
    (wall clock) for it, then is answered with 0 V and a diagnostic.
``realtime``
    The reference is interpolated in time between the two samples that
    bracket the state's stamp; a reference older than ``max_input_age`` is
    stale: 0 V.

Any state or reference that is non-finite, stale or out of order gives a
0 V command with ``input_fault`` set in ``ControllerState``, a warning
(throttled) and a count on ``/diagnostics`` — never a wild command.

Run identity: every ``MotorCommand`` and ``ControllerState`` carries the
``run_id`` (and the command the ``sample_token``) of the ``PlantState`` it
answers, so the plant can tell this run's answers from any other's; a
``Reference`` of another run than the state's is not used (the state is
answered with 0 V and an input fault, as for a missing reference).  A
controller started by a launcher (``lifeline``) answers only states of that
launcher's run: it never answers another bench's plant on the domain.

Service ``controller/reset`` (std_srvs/Trigger): forget the previous run
(its last step, references, PI integrators); the launcher calls it before
each run.

Parameters (besides the bench set, see :mod:`tirebench_plant.node_parameters`):
    mode (str): lockstep | realtime.
    controller (str): backstepping | thesis_form | pi.
    gains.<name>: gains of the chosen controller (see
        :mod:`tirebench_control.gains`), e.g. ``gains.slip_gain`` (f),
        ``gains.current_gain`` (β), ``gains.roller_speed_gain`` (k_ω).
    friction_map.preset / friction_map.model: the controller's friction map
        μ̂ (default: the bench set's friction model); any friction key may
        follow ``friction_map.``.
    control_period (float, s): 1e-3 (the PI integrators' step; the grid of
        reference stamps in real time).
    reference_wait (float, s): lockstep only, 0.4 — below the plant's 0.5 s command
        timeout, so a state whose reference never comes is answered (0 V, flagged)
        before the plant gives up on it; long enough for a loaded machine.
    max_input_age (float, s): realtime only, 0.005.
"""

from __future__ import annotations

import math
import sys
import time
from collections import OrderedDict

from diagnostic_msgs.msg import DiagnosticArray, DiagnosticStatus, KeyValue
from rclpy.node import Node
from std_srvs.srv import Trigger

from tirebench_control.controller_factory import CONTROLLER_KINDS, build_controller
from tirebench_control.input_guard import GuardedController
from tirebench_control.signals import Measurement, ReferencePoint, interpolate_reference, reference_point
from tirebench_msgs.msg import ControllerState, MotorCommand, PlantState, Reference
from tirebench_plant import node_runtime, topics
from tirebench_plant.node_runtime import ManualTakeGroup, MessageWaiter
from tirebench_plant.friction import make_friction_model
from tirebench_plant.node_parameters import bench_parameters, declare, declare_mode_and_period
from tirebench_plant.parameters import friction_parameters_from_mapping

OWN_PREFIXES = ("gains.", "friction_map.")
OWN_PARAMETERS = ("mode", "controller", "reference_wait", "max_input_age",
                  "control_period") + node_runtime.LIFELINE_PARAMETERS


def seconds(stamp) -> float:
    return stamp.sec + stamp.nanosec * 1e-9


class ControllerNode(Node):
    def __init__(self) -> None:
        super().__init__("controller", namespace=topics.NAMESPACE,
                         automatically_declare_parameters_from_overrides=True)
        self.mode, self.period = declare_mode_and_period(self)
        kind = declare(self, "controller", "backstepping", " | ".join(CONTROLLER_KINDS))
        self.reference_wait = float(declare(self, "reference_wait", 0.4,
                                            "lockstep: wait this long for a state's reference [s]"))
        max_age = float(declare(self, "max_input_age", 0.005, "realtime: oldest usable reference [s]"))
        own_names = [name for name in self._parameters
                     if name.startswith(OWN_PREFIXES)] + list(OWN_PARAMETERS)
        self.params = bench_parameters(self, own_names)
        gains = {name[len("gains."):]: self.get_parameter(name).value
                 for name in self._parameters if name.startswith("gains.")}
        map_keys = {name[len("friction_map."):]: self.get_parameter(name).value
                    for name in self._parameters if name.startswith("friction_map.")}
        friction_map = make_friction_model(
            self.params, friction_parameters_from_mapping(map_keys) if map_keys else None)
        if kind == "pi":
            gains.setdefault("control_period", self.period)  # its integrators step once a period
        self.law = build_controller(kind, self.params, friction_map, gains)
        self.guard = GuardedController(self.law, lockstep=self.mode == "lockstep", max_age=max_age)
        self.kind = kind

        self.command_publisher = self.create_publisher(MotorCommand, topics.MOTOR_COMMAND,
                                                       topics.BENCH_QOS)
        self.state_publisher = self.create_publisher(ControllerState, topics.CONTROLLER_STATE,
                                                     topics.BENCH_QOS)
        self.diagnostics_publisher = self.create_publisher(DiagnosticArray, topics.DIAGNOSTICS,
                                                           topics.DIAGNOSTICS_QOS)
        hand_taken = ManualTakeGroup()
        self.state_subscription = self.create_subscription(
            PlantState, topics.PLANT_STATE, self._on_state, topics.BENCH_QOS,
            callback_group=hand_taken)
        self.reference_subscription = self.create_subscription(
            Reference, topics.REFERENCE, self._on_reference, topics.BENCH_QOS,
            callback_group=hand_taken)
        self.create_timer(1.0, self._publish_diagnostics)
        self.create_service(Trigger, topics.CONTROLLER_RESET_SERVICE, self._on_reset)

        self.references: OrderedDict[int, ReferencePoint] = OrderedDict()
        self.reference_runs: dict[int, int] = {}  # step -> run_id of its reference
        self.foreign_references = 0  # states answered without a reference: it was of another run
        self.foreign_states = 0  # states of another run than this node's launcher's, not answered
        self.pending: tuple[PlantState, float] | None = None  # (state, wall time received)
        self.answered = 0
        self.last_fault = ""
        self.get_logger().info(
            f"controller ready: {kind}, mode {self.mode}, map {friction_map.name}, parameter set "
            f"{self.params.name!r}")

    def _on_reset(self, _request: Trigger.Request, response: Trigger.Response):
        """Start of a run: forget steps, references and the law's state (PI integrators)."""
        self.guard.reset()
        self.references.clear()
        self.reference_runs.clear()
        self.pending = None
        response.success = True
        response.message = f"{self.kind} controller reset"
        return response

    # -- inputs --------------------------------------------------------------
    def take_inputs(self) -> None:
        """Handle what has arrived: references first, so a state finds its own."""
        while (reference := MessageWaiter.take(self.reference_subscription)) is not None:
            self._on_reference(reference)
        while (state := MessageWaiter.take(self.state_subscription)) is not None:
            self._on_state(state)
            while (reference := MessageWaiter.take(self.reference_subscription)) is not None:
                self._on_reference(reference)
        self._answer_overdue_state()

    def _on_reference(self, message: Reference) -> None:
        self.references[message.step] = reference_point(message, time=seconds(message.header.stamp))
        self.reference_runs[message.step] = message.run_id
        while len(self.references) > 4096:
            self.reference_runs.pop(self.references.popitem(last=False)[0], None)
        if self.pending is not None and self.pending[0].step == message.step:
            self._answer(self.pending[0])

    def _on_state(self, message: PlantState) -> None:
        own_run = node_runtime.lifeline_run()
        if own_run is not None and message.run_id != own_run:
            self.foreign_states += 1  # another run's plant: not this launcher's to answer
            return
        if self.pending is not None:  # superseded before its reference came
            self._answer(self.pending[0], give_up=True)
        if self.mode == "lockstep" and message.step not in self.references:
            self.pending = (message, time.monotonic())
            return
        self._answer(message)

    def _answer_overdue_state(self) -> None:
        if self.pending is not None and time.monotonic() - self.pending[1] > self.reference_wait:
            self._answer(self.pending[0], give_up=True)

    # -- the law ---------------------------------------------------------------
    def _reference_for(self, state: PlantState) -> tuple[ReferencePoint | None, int | None]:
        if self.mode == "lockstep":
            return self.references.get(state.step), (state.step if state.step in self.references
                                                     else None)
        # Reference k is stamped k·T: the samples around t are those of steps ⌊t/T⌋ and ⌊t/T⌋ + 1.
        t = seconds(state.header.stamp)
        index = math.floor(t / self.period + 1e-9)
        before, after = self.references.get(index), self.references.get(index + 1)
        if before is not None and after is not None:
            return interpolate_reference(before, after, min(max(t, before.time), after.time)), \
                state.step
        if before is None and self.references:  # the newest sample before t, if any (stale check)
            earlier = [step for step in self.references if step <= index]
            before = self.references[earlier[-1]] if earlier else None
        return before, state.step

    def _answer(self, state: PlantState, give_up: bool = False) -> None:
        self.pending = None
        reference, reference_step = (None, None) if give_up and state.step not in self.references \
            else self._reference_for(state)
        if reference is not None and self.reference_runs.get(
                state.step if reference_step is None else reference_step, state.run_id) != state.run_id:
            reference, reference_step = None, None  # a reference of another run
            self.foreign_references += 1
        measurement = Measurement(tire_speed=state.tire_speed, roller_speed=state.roller_speed,
                                  current=state.current, time=seconds(state.header.stamp))
        guarded = self.guard.compute(measurement, state.step, reference, reference_step,
                                     now=measurement.time)
        out = guarded.output
        if guarded.fault is not None:
            self.last_fault = guarded.fault
            self.get_logger().warn(f"0 V: {guarded.fault}", throttle_duration_sec=1.0)
        command = MotorCommand(step=state.step, run_id=state.run_id, voltage=out.voltage,
                               sample_token=state.sample_token)
        command.header.stamp = state.header.stamp
        self.command_publisher.publish(command)
        report = ControllerState(
            step=state.step, run_id=state.run_id, roller_speed_error=out.roller_speed_error,
            slip_velocity_error=out.slip_velocity_error, virtual_current=out.current_reference,
            current_error=out.current_error, lyapunov=out.lyapunov,
            estimated_friction_coefficient=out.estimated_friction,
            unsaturated_voltage=out.voltage_unsaturated, voltage=out.voltage,
            saturated=out.saturated, input_fault=guarded.input_fault)
        report.header.stamp = state.header.stamp
        self.state_publisher.publish(report)
        self.answered += 1
        while self.references and next(iter(self.references)) < state.step - 2:
            self.reference_runs.pop(self.references.popitem(last=False)[0], None)

    def _publish_diagnostics(self) -> None:
        faults = self.guard.faults
        status = DiagnosticStatus(
            level=DiagnosticStatus.WARN if faults else DiagnosticStatus.OK,
            name="tirebench: controller",
            message=f"{faults} input faults (0 V sent); last: {self.last_fault}" if faults
            else "running",
            hardware_id="controller",
            values=[KeyValue(key=k, value=str(v)) for k, v in {
                "controller": self.kind, "mode": self.mode, "answered": self.answered,
                "input_faults": faults, "foreign_references": self.foreign_references,
                "foreign_states": self.foreign_states,
                **node_runtime.lifeline_values()}.items()])
        array = DiagnosticArray(status=[status])
        array.header.stamp = self.get_clock().now().to_msg()
        self.diagnostics_publisher.publish(array)


def run(node: ControllerNode, waiter: MessageWaiter) -> None:
    while node_runtime.running():
        node.take_inputs()
        waiter.wait(node.reference_wait / 4 if node.pending is not None else 0.1)


def main(argv: list[str] | None = None) -> int:
    return node_runtime.run_node(
        "controller_node", argv, ControllerNode,
        lambda node: [node.state_subscription, node.reference_subscription], run)


if __name__ == "__main__":
    sys.exit(main())
