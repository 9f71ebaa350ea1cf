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
(its last step, references, PI integrators, observer state) for a steady start.
Service ``controller/reset_run`` (tirebench_msgs/ResetController): the same
with the run's start, ``friction_at_steady_state`` true (steady) or false
(cold), which the friction-state observer starts from (docs/model.md §5.1); the
launcher calls it before each run.

Parameters (besides the bench set, see :mod:`tirebench_node.node_parameters`):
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
    observer (str): none | model | injection — the friction-state observer of
        docs/model.md §5.1 (backstepping only; default none: μ̂ from the map).
    observer_injection_gain (float, 1/s): L_o, 10.
    observer_innovation_filter (float, s): τ_ν, low-pass on μ_m − μ̂, 0.
    observer_friction.<key>: the observer's friction model relative to the
        controller's map (``observer_friction.model``, ``observer_friction.cell_count``,
        any friction key or ``observer_friction.preset``).
    reference_wait (float, s): lockstep only, 0.4 — below the plant's 0.5 s command
        timeout, so a state whose reference never comes is answered (0 V, flagged)
        before the plant gives up on it; long enough for a loaded machine.
    max_input_age (float, s): realtime only, 0.005.
"""

from __future__ import annotations

import dataclasses
import math
import sys
import time
from collections import OrderedDict
from typing import Any

from builtin_interfaces.msg import Time
from rclpy.node import Node
from rclpy.parameter import Parameter
from std_srvs.srv import Trigger

from tirebench_control.backstepping import BacksteppingController
from tirebench_control.controller_factory import (
    CONTROLLER_KINDS,
    build_controller,
    friction_model_variant,
    retune,
)
from tirebench_control.controller_registry import controller_kind
from tirebench_control.friction_observer import OBSERVER_KINDS, ObserverSettings
from tirebench_control.gains import GainError
from tirebench_control.input_guard import GuardedController
from tirebench_control.pi_baseline import CascadedPIController
from tirebench_control.signals import (
    Measurement,
    ReferencePoint,
    interpolate_reference,
    reference_point,
)
from tirebench_model.friction import make_friction_model
from tirebench_model.parameters import friction_parameters_from_mapping
from tirebench_msgs.msg import ControllerState, MotorCommand, PlantState, Reference
from tirebench_msgs.srv import ResetController
from tirebench_node import diagnostics, node_runtime, realtime, topics
from tirebench_node.diagnostics import DiagnosticsPublisher, diagnostic_status
from tirebench_node.layout_take import LayoutReader, TakenState
from tirebench_node.node_parameters import (
    ChangeAnnouncer,
    NodeParameter,
    check_overrides_used,
    declare_mode_and_period,
    declare_parameter,
    descriptor,
    install_validator,
    overrides,
)
from tirebench_node.node_runtime import ManualTakeGroup, MessageWaiter
from tirebench_params.ranges import Range
from tirebench_plant.bench_parameters import bench_parameters, declare_friction_map

OWN_PREFIXES = ("gains.", "friction_map.", "observer_friction.")
OWN_PARAMETERS = (
    "mode",
    "controller",
    "reference_wait",
    "max_input_age",
    "control_period",
    "observer",
    "observer_injection_gain",
    "observer_innovation_filter",
) + node_runtime.RUNTIME_PARAMETERS

#: Symbol, unit and allowed range of each gain (the rules of :mod:`tirebench_control.gains`).
GAIN_DESCRIPTIONS: dict[str, tuple[str, Range | None]] = {
    "slip_gain": ("f, slip error decay rate [1/s]", Range("f", "1/s", low=0.0, low_open=True)),
    "current_gain": (
        "β, current error decay rate [1/s]",
        Range("β", "1/s", low=0.0, low_open=True),
    ),
    "lyapunov_weight": (
        "γ2, weight of s̃² in W [A²·s²/m²]",
        Range("γ2", "A²·s²/m²", low=0.0, low_open=True),
    ),
    "roller_speed_gain": (
        "k_ω, roller-speed feedback through the slip reference [1/s] (0 = thesis)",
        Range("k_ω", "1/s", low=0.0),
    ),
    "thesis_form": (
        "drop the cross term γ2·c7·s̃ (thesis (4.53)); set by the controller kind",
        None,
    ),
    "voltage_limit": (
        "V_lim, saturation of the commanded voltage [V] (default V_s)",
        Range("V_lim", "V", low=0.0, low_open=True),
    ),
    "slip_bandwidth": (
        "ω_s, crossover of the slip loop [rad/s]",
        Range("ω_s", "rad/s", low=0.0, low_open=True),
    ),
    "current_bandwidth": (
        "ω_i, bandwidth of the current loop [rad/s]",
        Range("ω_i", "rad/s", low=0.0, low_open=True),
    ),
    "slip_integral_ratio": (
        "ω_I/ω_s, integral corner of the slip PI over its bandwidth [-]",
        Range("ω_I/ω_s", "", low=0.0, low_open=True),
    ),
    "control_period": (
        "T, the PI integrators' step [s] (the node's control_period)",
        Range("T", "s", low=0.0, low_open=True),
    ),
}
#: Gains that cannot change during a run: the kind's form and the integrators' step.
FIXED_GAINS = ("thesis_form", "control_period")


def seconds(stamp: Time) -> float:
    return stamp.sec + stamp.nanosec * 1e-9


def effective_gains(law: BacksteppingController | CascadedPIController) -> dict[str, Any]:
    """Every gain the law uses, voltage limit included (its V_s default made explicit)."""
    values = dataclasses.asdict(law.gains)
    values["voltage_limit"] = float(law.voltage_limit)
    return values


class ControllerNode(Node):
    def __init__(self) -> None:
        super().__init__(
            "controller",
            namespace=topics.NAMESPACE,
            automatically_declare_parameters_from_overrides=False,
        )
        self.mode, self.period = declare_mode_and_period(self)
        kind = declare_parameter(
            self,
            NodeParameter(
                "controller", "backstepping", "control law (docs/model.md §5)", CONTROLLER_KINDS
            ),
        )
        self.specs = {
            spec.name: spec
            for spec in (
                NodeParameter(
                    "reference_wait",
                    0.4,
                    "lockstep: wait this long for a state's reference [s] (wall clock)",
                    Range("t_ref", "s", low=0.0, high=60.0, low_open=True),
                    read_only=False,
                ),
                NodeParameter(
                    "max_input_age",
                    0.005,
                    "realtime: oldest usable state or reference [s]",
                    Range("t_age", "s", low=0.0, high=60.0, low_open=True),
                    read_only=False,
                ),
            )
        }
        self.reference_wait = float(declare_parameter(self, self.specs["reference_wait"]))
        max_age = float(declare_parameter(self, self.specs["max_input_age"]))
        observer_kind = str(
            declare_parameter(
                self,
                NodeParameter(
                    "observer",
                    "none",
                    "friction-state observer of the backstepping law (docs/model.md §5.1)",
                    OBSERVER_KINDS,
                ),
            )
        )
        injection_gain = float(
            declare_parameter(
                self,
                NodeParameter(
                    "observer_injection_gain",
                    10.0,
                    "L_o, output-injection gain of the observer [1/s] "
                    "(docs/model.md §5.1; injection only)",
                    Range("L_o", "1/s", low=0.0),
                ),
            )
        )
        innovation_filter = float(
            declare_parameter(
                self,
                NodeParameter(
                    "observer_innovation_filter",
                    0.0,
                    "τ_ν, low-pass time constant on the innovation μ_m − μ̂ [s] (0 = none)",
                    Range("τ_ν", "s", low=0.0),
                ),
            )
        )
        given = overrides(self)
        own_names = [name for name in given if name.startswith(OWN_PREFIXES)] + list(OWN_PARAMETERS)
        self.params = bench_parameters(self, own_names)
        gains = {
            name[len("gains.") :]: value
            for name, value in given.items()
            if name.startswith("gains.")
        }
        map_keys = {
            name[len("friction_map.") :]: value
            for name, value in given.items()
            if name.startswith("friction_map.")
        }
        map_parameters = (
            friction_parameters_from_mapping(map_keys) if map_keys else self.params.friction
        )
        friction_map = make_friction_model(self.params, map_parameters)
        self.friction_map = friction_map
        if controller_kind(kind).steps_per_period:
            gains.setdefault("control_period", self.period)  # its integrators step once a period
        observer = ObserverSettings(observer_kind, injection_gain, innovation_filter)
        observer_keys = {
            name[len("observer_friction.") :]: value
            for name, value in given.items()
            if name.startswith("observer_friction.")
        }
        for name, value in observer_keys.items():  # shown as given: the observer's model differs
            self.declare_parameter(
                f"observer_friction.{name}",
                value,
                descriptor(
                    f"observer's friction model (docs/model.md §5.1): {name}, overriding the map's",
                    None,
                    read_only=True,
                ),
                ignore_override=True,
            )
        self.observer_settings = observer
        self.observer_model = (
            friction_model_variant(self.params, map_parameters, observer_keys)
            if observer.enabled and observer_keys
            else None
        )
        self.kind = kind
        self.law = self.build_law(gains)
        self.guard = GuardedController(self.law, lockstep=self.mode == "lockstep", max_age=max_age)
        self.gains = effective_gains(self.law)
        for name, value in self.gains.items():
            text, allowed = GAIN_DESCRIPTIONS.get(name, ("", None))
            read_only = name in FIXED_GAINS
            self.declare_parameter(
                f"gains.{name}",
                value,
                descriptor(text, allowed, read_only=read_only),
                ignore_override=True,
            )
        declare_friction_map(self, "friction_map.", map_parameters)
        check_overrides_used(self)
        self.pending_changes: list[Parameter] = []
        self.announcer = ChangeAnnouncer(self)
        install_validator(self, self._check_change, self.pending_changes.extend)

        self.command_publisher = self.create_publisher(
            MotorCommand, topics.MOTOR_COMMAND, topics.BENCH_QOS
        )
        self.state_publisher = self.create_publisher(
            ControllerState, topics.CONTROLLER_STATE, topics.BENCH_QOS
        )
        # One message per publisher, refilled each answer (rclpy serialises at publish; the loop
        # and the executor share this thread).
        self._command_message = MotorCommand()
        self._state_message = ControllerState()
        self.diagnostics = DiagnosticsPublisher(self)
        hand_taken = ManualTakeGroup()
        # Taken raw, its few fields read by layout: the take is on the critical path.
        self.state_reader = LayoutReader(
            PlantState, "tirebench_msgs/msg/PlantState", TakenState, TakenState.FIELDS
        )
        self.state_subscription = self.create_subscription(
            PlantState,
            topics.PLANT_STATE,
            lambda _data: None,
            topics.BENCH_QOS,
            callback_group=hand_taken,
            raw=True,
        )
        self.reference_subscription = self.create_subscription(
            Reference,
            topics.REFERENCE,
            self._on_reference,
            topics.BENCH_QOS,
            callback_group=hand_taken,
        )
        self.create_timer(1.0, self._publish_diagnostics)
        # A demotion (realtime.py) is published at once, not with the next 1 Hz status, so one
        # in a run's last second still reaches its verdict.
        realtime.on_demoted(lambda _message: self._publish_diagnostics())
        self.create_service(Trigger, topics.CONTROLLER_RESET_SERVICE, self._on_reset)
        self.create_service(
            ResetController, topics.CONTROLLER_RESET_RUN_SERVICE, self._on_reset_run
        )

        self.references: OrderedDict[int, ReferencePoint] = OrderedDict()
        self.reference_runs: dict[int, int] = {}  # step -> run_id of its reference
        self.foreign_references = 0  # states answered without a reference: it was of another run
        self.foreign_states = 0  # states of another run than this node's launcher's, not answered
        # (state, wall time received)
        self.pending: tuple[TakenState | PlantState, float] | None = None
        self.last_sample: tuple[int, int, int] | None = (
            None  # (run_id, step, sample_token) last taken
        )
        self.answered = 0
        self.last_fault = ""
        observer_model_name = getattr(getattr(self.law, "observer", None), "model", None)
        self.get_logger().info(
            f"controller ready: {kind}, mode {self.mode}, map {friction_map.name}, observer "
            f"{observer.kind}"
            + (f" ({observer_model_name.name})" if observer_model_name is not None else "")
            + f", parameter set {self.params.name!r}"
        )

    def build_law(self, gains: dict[str, Any]) -> BacksteppingController | CascadedPIController:
        """The node's law (kind, map, observer) with ``gains``: at start and for a change
        mid-run."""
        return build_controller(
            self.kind,
            self.params,
            self.friction_map,
            gains,
            self.observer_settings,
            self.observer_model,
        )

    # -- runtime parameters -------------------------------------------------
    def _check_change(self, parameter: Parameter) -> str | None:
        """The start-up checks: timing by its range, gains by building the law with them."""
        if parameter.name in self.specs:
            return self.specs[parameter.name].problem(parameter.value)
        if not parameter.name.startswith("gains."):
            return f"'{parameter.name}' is read-only: restart the controller to change it"
        name = parameter.name[len("gains.") :]
        if name in FIXED_GAINS:
            return f"'{parameter.name}' is fixed by the controller kind and period: read-only"
        staged = {
            **self.gains,
            **{
                p.name[len("gains.") :]: p.value
                for p in self.pending_changes
                if p.name.startswith("gains.")
            },
            name: parameter.value,
        }
        try:
            self.build_law(staged)
        except GainError as error:
            return "; ".join(error.problems)
        return None

    def apply_pending_changes(self, step: int, bench_time: float) -> None:
        """At a step boundary (before answering ``step``): the accepted changes take effect."""
        if not self.pending_changes:
            return
        changes, self.pending_changes[:] = list(self.pending_changes), []
        for parameter in changes:
            name = parameter.name
            if name == "reference_wait":
                self.reference_wait = float(parameter.value)
            elif name == "max_input_age":
                self.guard.max_age = float(parameter.value)
            elif name.startswith("gains."):
                self.gains[name[len("gains.") :]] = parameter.value
        if any(p.name.startswith("gains.") for p in changes):
            law = self.build_law(self.gains)
            retune(self.law, law)
            self.law = self.guard.controller = law
        self.announcer.announce(changes, step, bench_time)

    def _reset(self, start_mode: str) -> str:
        self.guard.reset(start_mode)
        self.last_sample = None
        self.references.clear()
        self.reference_runs.clear()
        self.pending = None
        return f"{self.kind} controller reset ({start_mode} start)"

    def _on_reset(self, _request: Trigger.Request, response: Trigger.Response) -> Trigger.Response:
        """Start of a run from steady rolling: forget steps, references and the law's state."""
        response.message = self._reset("steady")
        response.success = True
        return response

    def _on_reset_run(
        self, request: ResetController.Request, response: ResetController.Response
    ) -> ResetController.Response:
        """Start of a run, steady or cold (the observer's start state, docs/model.md §5.1)."""
        response.message = self._reset("steady" if request.friction_at_steady_state else "cold")
        response.success = True
        return response

    # -- inputs --------------------------------------------------------------
    def take_inputs(self) -> None:
        """Handle what has arrived: references first, so a state finds its own."""
        while (reference := MessageWaiter.take(self.reference_subscription)) is not None:
            self._on_reference(reference)
        while (data := MessageWaiter.take(self.state_subscription)) is not None:
            self._on_state(self.state_reader.read(data))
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

    def _on_state(self, message: TakenState | PlantState) -> None:
        own_run = node_runtime.lifeline_run()
        if own_run is not None and message.run_id != own_run:
            self.foreign_states += 1  # another run's plant: not this launcher's to answer
            return
        sample = (message.run_id, message.step, message.sample_token)
        if sample == self.last_sample:
            return  # the same sample again (an autostart plant republishes its first state)
        self.last_sample = sample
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
    def _reference_for(
        self, state: TakenState | PlantState
    ) -> tuple[ReferencePoint | None, int | None]:
        if self.mode == "lockstep":
            return self.references.get(state.step), (
                state.step if state.step in self.references else None
            )
        # Reference k is stamped k·T: the samples around t are those of steps ⌊t/T⌋ and ⌊t/T⌋ + 1.
        t = seconds(state.header.stamp)
        index = math.floor(t / self.period + 1e-9)
        before, after = self.references.get(index), self.references.get(index + 1)
        if before is not None and after is not None:
            return interpolate_reference(
                before, after, min(max(t, before.time), after.time)
            ), state.step
        if before is None and self.references:  # the newest sample before t, if any (stale check)
            earlier = [step for step in self.references if step <= index]
            before = self.references[earlier[-1]] if earlier else None
        return before, state.step

    def _answer(self, state: TakenState | PlantState, give_up: bool = False) -> None:
        self.pending = None
        self.apply_pending_changes(state.step, seconds(state.header.stamp))
        reference, reference_step = (
            (None, None)
            if give_up and state.step not in self.references
            else self._reference_for(state)
        )
        if (
            reference is not None
            and self.reference_runs.get(
                state.step if reference_step is None else reference_step, state.run_id
            )
            != state.run_id
        ):
            reference, reference_step = None, None  # a reference of another run
            self.foreign_references += 1
        measurement = Measurement(
            tire_speed=state.tire_speed,
            roller_speed=state.roller_speed,
            current=state.current,
            time=seconds(state.header.stamp),
        )
        guarded = self.guard.compute(
            measurement, state.step, reference, reference_step, now=measurement.time
        )
        out = guarded.output
        if guarded.fault is not None:
            self.last_fault = guarded.fault
            self.get_logger().warn(f"0 V: {guarded.fault}", throttle_duration_sec=1.0)
        # The publishers' pre-allocated messages, refilled (rclpy serialises at publish).
        command = self._command_message
        command.step = state.step
        command.run_id = state.run_id
        command.voltage = out.voltage
        command.sample_token = state.sample_token
        command.header.stamp = state.header.stamp
        self.command_publisher.publish(command)
        report = self._state_message
        report.step = state.step
        report.run_id = state.run_id
        report.roller_speed_error = out.roller_speed_error
        report.slip_velocity_error = out.slip_velocity_error
        report.virtual_current = out.current_reference
        report.current_error = out.current_error
        report.lyapunov = out.lyapunov
        report.estimated_friction_coefficient = out.estimated_friction
        report.unsaturated_voltage = out.voltage_unsaturated
        report.voltage = out.voltage
        report.saturated = out.saturated
        report.input_fault = guarded.input_fault
        report.friction_state_estimate = out.friction_state_estimate
        report.friction_innovation = out.friction_innovation
        report.header.stamp = state.header.stamp
        self.state_publisher.publish(report)
        self.answered += 1
        while self.references and next(iter(self.references)) < state.step - 2:
            self.reference_runs.pop(self.references.popitem(last=False)[0], None)

    def _publish_diagnostics(self) -> None:
        faults = self.guard.faults
        status = diagnostic_status(
            level=diagnostics.WARN if faults else diagnostics.OK,
            name="tirebench: controller",
            message=f"{faults} input faults (0 V sent); last: {self.last_fault}"
            if faults
            else "running",
            hardware_id="controller",
            values={
                "controller": self.kind,
                "mode": self.mode,
                "answered": self.answered,
                "input_faults": faults,
                "foreign_references": self.foreign_references,
                "foreign_states": self.foreign_states,
                **node_runtime.lifeline_values(),
                **node_runtime.realtime_values(),
            },
        )
        self.diagnostics.publish(status)


def run(node: ControllerNode, waiter: MessageWaiter) -> None:
    while node_runtime.running():
        node.take_inputs()
        waiter.wait(node.reference_wait / 4 if node.pending is not None else 0.1)


def main(argv: list[str] | None = None) -> int:
    return node_runtime.run_node(
        "controller_node",
        argv,
        ControllerNode,
        lambda node: [node.state_subscription, node.reference_subscription],
        run,
    )


if __name__ == "__main__":
    sys.exit(main())
