"""The controller as a ROS node: ``ros2 run tirebench_control controller_node``.

Subscribes to ``PlantState`` and ``Reference``, publishes ``MotorCommand``
and ``ControllerState`` for every plant step.  The control law, its input
checks, its construction from parameters and the choice of a state's reference
are the library's (:mod:`tirebench_control.law_setup`,
:mod:`tirebench_control.input_guard`, :mod:`tirebench_control.reference_buffer`),
the same code the offline closed loop runs; this module is their ROS side.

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

A state or reference that is non-finite, stale or out of order gives a
0 V command with ``input_fault`` set in ``ControllerState``, a warning
(throttled) and a count on ``/diagnostics`` — never a wild command.

Run identity: every ``MotorCommand`` and ``ControllerState`` carries the
``run_id`` (and the command the ``sample_token``) of the ``PlantState`` it
answers, so the plant can tell this run's answers from any other's; a
``Reference`` of another run than the state's is not used (the state is
answered with 0 V and an input fault, as for a missing reference).  A
controller started by a launcher (``lifeline``) answers only states of that
launcher's run: it never answers another bench's plant on the domain.  With the run's
command key (``TIREBENCH_COMMAND_KEY_FILE``, the launcher hands it over off the graph:
:mod:`tirebench_model.command_authentication`) every command carries its ``mac``, and the
plant applies no command without it; with no key, ``mac`` is 0 (nodes started by hand).

Service ``controller/reset`` (std_srvs/Trigger): forget the previous run
(its last step, references, PI integrators, observer state) for a steady start.
Service ``controller/reset_run`` (tirebench_msgs/ResetController): the same
with the run's start, ``friction_at_steady_state`` true (steady) or false
(cold), which the friction-state observer starts from (docs/model.md §5.1); the
launcher calls it before each run.

Parameters (besides the bench set, see :mod:`tirebench_node.node_parameters`):
    mode (str): lockstep | realtime.
    controller (str): a kind of :mod:`tirebench_control.controller_registry`
        (backstepping | thesis_form | pi, and any registered since).
    gains.<name>: gains of the chosen controller, e.g. ``gains.slip_gain`` (f),
        ``gains.current_gain`` (β), ``gains.roller_speed_gain`` (k_ω); symbols, units
        and ranges are its gains record's (:mod:`tirebench_control.gains`).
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

import sys
import time

from builtin_interfaces.msg import Time
from rclpy.impl.implementation_singleton import rclpy_implementation as _rclpy
from rclpy.node import Node
from rclpy.parameter import Parameter
from std_srvs.srv import Trigger

from tirebench_control.controller_factory import retune
from tirebench_control.controller_registry import controller_kinds
from tirebench_control.friction_observer import (
    INJECTION_GAIN,
    INNOVATION_FILTER,
    OBSERVER_KINDS,
    ObserverSettings,
)
from tirebench_control.gains import GainError, gain_table
from tirebench_control.input_guard import GuardedController, GuardedOutput
from tirebench_control.law_setup import (
    FRICTION_MAP,
    GAINS,
    OBSERVER_FRICTION,
    LawSetup,
    effective_gains,
    prefixed,
)
from tirebench_control.reference_buffer import ReferenceBuffer
from tirebench_control.signals import Measurement, ReferencePoint, reference_point
from tirebench_model.command_authentication import (
    SCHEME,
    UNAUTHENTICATED,
    CommandAuthenticator,
    key_from_environment,
)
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

OWN_PREFIXES = (GAINS, FRICTION_MAP, OBSERVER_FRICTION)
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

#: The timing parameters a run may change (applied from the next step).
TIMING_PARAMETERS = (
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
_OBSERVER_DEFAULTS = ObserverSettings()
#: The observer's parameters; L_o and τ_ν as the observer states them.
OBSERVER_PARAMETERS = (
    NodeParameter(
        "observer",
        _OBSERVER_DEFAULTS.kind,
        "friction-state observer of the backstepping law (docs/model.md §5.1)",
        OBSERVER_KINDS,
    ),
    NodeParameter(
        "observer_injection_gain",
        _OBSERVER_DEFAULTS.injection_gain,
        INJECTION_GAIN.description(),
        INJECTION_GAIN.allowed,
    ),
    NodeParameter(
        "observer_innovation_filter",
        _OBSERVER_DEFAULTS.innovation_time_constant,
        INNOVATION_FILTER.description(),
        INNOVATION_FILTER.allowed,
    ),
)


def seconds(stamp: Time) -> float:
    return stamp.sec + stamp.nanosec * 1e-9


class ControllerNode(Node):
    def __init__(self) -> None:
        super().__init__(
            "controller",
            namespace=topics.NAMESPACE,
            automatically_declare_parameters_from_overrides=False,
        )
        self.mode, self.period = declare_mode_and_period(self)
        self.kind = str(
            declare_parameter(
                self,
                NodeParameter(
                    "controller",
                    "backstepping",
                    "control law (docs/model.md §5)",
                    controller_kinds(),
                ),
            )
        )
        self.specs = {spec.name: spec for spec in TIMING_PARAMETERS}
        self.reference_wait = float(declare_parameter(self, self.specs["reference_wait"]))
        max_age = float(declare_parameter(self, self.specs["max_input_age"]))
        observer_kind, observer_gain, observer_filter = OBSERVER_PARAMETERS
        kind = declare_parameter(self, observer_kind)
        injection_gain = declare_parameter(self, observer_gain)
        innovation_filter = declare_parameter(self, observer_filter)
        given = overrides(self)
        own_names = [name for name in given if name.startswith(OWN_PREFIXES)] + list(OWN_PARAMETERS)
        self.params = bench_parameters(self, own_names)
        self.setup = LawSetup.from_parameters(
            self.kind,
            self.params,
            given,
            (str(kind), float(injection_gain), float(innovation_filter)),
        )
        self._declare_observer_friction()
        self.law = self.setup.build(self.setup.start_gains(given, self.period))
        self.guard = GuardedController(self.law, lockstep=self.mode == "lockstep", max_age=max_age)
        self.gains = effective_gains(self.law)
        self._declare_gains()
        declare_friction_map(self, FRICTION_MAP, self.setup.map_parameters)
        check_overrides_used(self)
        self.pending_changes: list[Parameter] = []
        self.announcer = ChangeAnnouncer(self)
        install_validator(self, self._check_change, self.pending_changes.extend)
        key = key_from_environment()
        self.authenticator = None if key is None else CommandAuthenticator(key)
        self._create_interfaces()

        self.references = ReferenceBuffer()
        self.foreign_references = 0  # states answered without a reference: it was of another run
        self.foreign_states = 0  # states of another run than this node's launcher's, not answered
        # (state, wall time received)
        self.pending: tuple[TakenState | PlantState, float] | None = None
        self.last_sample: tuple[int, int, int] | None = (
            None  # (run_id, step, sample_token) last taken
        )
        self.answered = 0
        self.command_publish_failures = 0
        self._next_warning: dict[str, float] = {}  # kind -> monotonic time it may log again
        self.last_fault = ""
        self.get_logger().info(
            f"controller ready: {self.kind}, mode {self.mode}, map {self.setup.friction_map.name}, "
            f"observer {self.setup.observer.kind}{self.setup.observer_label()}, parameter set "
            f"{self.params.name!r}"
        )

    def _declare_observer_friction(self) -> None:
        """``observer_friction.<key>``, shown as given: the observer's model differs there."""
        for name, value in self.setup.observer_keys.items():
            self.declare_parameter(
                f"{OBSERVER_FRICTION}{name}",
                value,
                descriptor(
                    f"observer's friction model (docs/model.md §5.1): {name}, overriding the map's",
                    None,
                    read_only=True,
                ),
                ignore_override=True,
            )

    def _declare_gains(self) -> None:
        """``gains.<name>`` for every gain the law uses, described by its gains record."""
        table = gain_table(self.law.gains)
        for name, value in self.gains.items():
            spec = table[name]
            self.declare_parameter(
                f"{GAINS}{name}",
                value,
                descriptor(spec.description(), spec.allowed, read_only=spec.fixed),
                ignore_override=True,
            )

    def _create_interfaces(self) -> None:
        """Publishers, the two subscriptions (taken by hand), the timer and the services."""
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

    # -- runtime parameters -------------------------------------------------
    def _check_change(self, parameter: Parameter) -> str | None:
        """The start-up checks: timing by its range, gains by building the law with them."""
        if parameter.name in self.specs:
            return self.specs[parameter.name].problem(parameter.value)
        if not parameter.name.startswith(GAINS):
            return f"'{parameter.name}' is read-only: restart the controller to change it"
        name = parameter.name[len(GAINS) :]
        spec = gain_table(self.law.gains).get(name)
        if spec is not None and spec.fixed:
            return f"'{parameter.name}' is fixed by the controller kind and period: read-only"
        staged = {
            **self.gains,
            **prefixed({p.name: p.value for p in self.pending_changes}, GAINS),
            name: parameter.value,
        }
        try:
            self.setup.build(staged)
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
            elif name.startswith(GAINS):
                self.gains[name[len(GAINS) :]] = parameter.value
        if any(p.name.startswith(GAINS) for p in changes):
            law = self.setup.build(self.gains)
            retune(self.law, law)
            self.law = self.guard.controller = law
        self.announcer.announce(changes, step, bench_time)

    def _reset(self, start_mode: str) -> str:
        self.guard.reset(start_mode)
        self.last_sample = None
        self.references.clear()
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
            state = self.state_reader.read(data)
            if state is None:  # bytes that are no PlantState: nobody's state to answer
                self.foreign_states += 1
                continue
            self._on_state(state)
            while (reference := MessageWaiter.take(self.reference_subscription)) is not None:
                self._on_reference(reference)
        self._answer_overdue_state()

    def _on_reference(self, message: Reference) -> None:
        self.references.add(
            message.step,
            reference_point(message, time=seconds(message.header.stamp)),
            message.run_id,
        )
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
            return self.references.lockstep(state.step)
        return self.references.realtime(seconds(state.header.stamp), self.period), state.step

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
            and self.references.run_of(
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
        if guarded.fault is not None:
            self.last_fault = guarded.fault
            if self._warning_due("fault"):
                self.get_logger().warn(f"0 V: {guarded.fault}")
        self._publish(state, guarded)
        self.answered += 1
        self.references.forget_before(state.step - 2)

    def _publish(self, state: TakenState | PlantState, guarded: GuardedOutput) -> None:
        """The command and the controller's state for ``state``, on the pre-allocated messages
        (rclpy serialises at publish)."""
        out = guarded.output
        command = self._command_message
        command.step = state.step
        command.run_id = state.run_id
        command.voltage = out.voltage
        command.sample_token = state.sample_token
        authenticator = self.authenticator
        if authenticator is not None:  # over the voltage as sent (the message's float64)
            command.mac = authenticator.mac(
                state.run_id, state.step, state.sample_token, command.voltage
            )
        command.header.stamp = state.header.stamp
        try:
            self.command_publisher.publish(command)
        except _rclpy.RCLError as error:
            # The writer's history is full: a reliable reader of motor_command stopped
            # acknowledging (a plant drowned in a flood).  No command for this step: the plant
            # times out to 0 V and counts it; the controller goes on with the next state.
            self.command_publish_failures += 1
            if self._warning_due("publish"):
                self.get_logger().error(f"command for step {state.step} not sent: {error}")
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

    def _warning_due(self, kind: str) -> bool:
        """At most one warning of ``kind`` a second.  By hand: rclpy's own throttle inspects the
        caller's frame and resolves its file's path on every call, logged or not — milliseconds
        on a loaded machine, which inputs that fault on every step would add to each answer."""
        now = time.monotonic()
        if now < self._next_warning.get(kind, 0.0):
            return False
        self._next_warning[kind] = now + 1.0
        return True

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
                "command_publish_failures": self.command_publish_failures,
                "command_authentication": SCHEME
                if self.authenticator is not None
                else UNAUTHENTICATED,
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
