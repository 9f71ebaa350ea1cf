"""The real bench as a ROS node: ``ros2 run tirebench_plant driver_node``.

The hardware half of the plant: it talks to the bench's microcontroller
over a serial line (docs/hardware_protocol.md; the device simulator,
``tirebench device-sim``, stands in for it) and offers exactly the simulated
plant's interface — ``PlantState`` on every device sample, ``MotorCommand``
applied through the same safety rules (:mod:`tirebench_model.safety`), the
``reset`` and ``emergency_stop`` services, ``/clock`` and the
"tirebench: plant" diagnostic — so the trajectory, controller, recorder and
analysis run unchanged on hardware.  The logic is ROS-free
(:mod:`tirebench_hardware.driver_core`,
:mod:`tirebench_hardware.link_supervisor`); this module is its ROS face.

Differences from the simulated plant, all visible in the messages:
- ω1, ω2 are estimates from encoder counts (``velocity_estimator``), i a
  calibrated ADC reading; μ is measured with a torque sensor and load cell
  (``FRICTION_MEASURED``) or estimated from the roller's deceleration and
  the load model (``FRICTION_ESTIMATED``); ``mean_bristle_deflection`` is
  not observable and is 0.
- ``applied_voltage`` is what the device reports it applied; a device
  watchdog trip also sets ``command_timeout``, a device over-current fault
  ``over_current_tripped``.
- Time is the device's: the bench time of step k is t_0 + (k − k_0)·T;
  ``/clock`` carries it (``publish_clock``).
- Samples the bench cannot have produced are rejected, logged and counted;
  after an encoder jump or a stall the speed estimators re-initialise and
  the samples carry ``speed_estimate_reinitialising`` until they settle; a
  device streaming far above its declared rate sets ``sample_rate_implausible``
  (:mod:`tirebench_hardware.sample_plausibility`).
- A second diagnostic, "tirebench: device link", reports the connection
  (ERROR while the device is away), the frames rejected by reason, lost and
  dropped samples and the device's faults.  It is published at once when
  the connection changes.

Services as the plant's: a reset of another run than the launcher's (its lifeline) is
refused, and so is any reset while a maneuver runs (until the samples have passed the
reset's ``last_step``), counted as a notice of the run (:mod:`tirebench_node.run_notices`).

Parameters (besides the bench set, see :mod:`tirebench_node.node_parameters`;
the table: :mod:`tirebench_plant.driver_parameter_table`):
    device (str): serial device or symlink (default: the device simulator's
        default link; on hardware e.g. /dev/serial/by-id/usb-...).
    baudrate (int): 921600 (ignored by USB CDC and ptys).
    command_timeout (float, s): 0 = 5 periods (real-time device) or 0.5 s (host-paced simulator).
    device_watchdog_timeout (float, s): 0 = max(0.05, 2 × command_timeout).
    velocity_estimator (str): kalman | difference.
    velocity_bandwidth (float, rad/s): 150.   difference_window (int): 8.
    acceleration_bandwidth (float, rad/s): 20 (the μ estimate's filters).
    tire_counts_per_revolution, roller_counts_per_revolution (int): 0 = the device's.
    current_sensor.gain (A/count), current_sensor.offset (counts): 10/4096, 2048.
    load_cell.gain (N/count), load_cell.offset; torque_sensor.gain (N·m/count),
    torque_sensor.offset.
    over_current_limit (float, A): 0 = 1.2 × current_limit.
    tire_speed_limit, roller_speed_limit (float, rad/s): 200, 70.
    reset_speed_tolerance (float, rad/s): 0.5.
    encoder_angle_noise (float, rad RMS): 0; the encoders' angle noise the plausibility check
        of the counts allows for (:mod:`tirebench_hardware.sample_plausibility`).
    reconnect_interval (float, s): 0.2.   link_timeout (float, s): 1.0.
    autostart (bool): publish from the first connection without a reset.
    publish_clock (bool): true.

Commands are admitted as by the simulated plant, with the same code
(:mod:`tirebench_plant.command_intake`, :mod:`tirebench_model.command_admission`): this run's
id, a published sample's step and token, the run's command key (``TIREBENCH_COMMAND_KEY_FILE``)
and the first answer only; what passes goes to the driver core, whose forwarding decides
whether it is fresh enough for the device.
"""

from __future__ import annotations

import math
import sys
import time

from diagnostic_msgs.msg import DiagnosticStatus
from rclpy.node import Node
from rosgraph_msgs.msg import Clock

from tirebench_hardware.driver_core import DriverCore, PlantSample
from tirebench_hardware.link import DeviceLink
from tirebench_hardware.link_supervisor import LinkSupervisor
from tirebench_hardware.protocol import Fault
from tirebench_model.command_admission import Admission, CommandAdmission
from tirebench_model.timing import LatencyRing
from tirebench_msgs.msg import MotorCommand, PlantState
from tirebench_msgs.srv import ResetBench, SetEmergencyStop
from tirebench_node import diagnostics, node_runtime, realtime, topics
from tirebench_node.diagnostics import DiagnosticsPublisher, diagnostic_status
from tirebench_node.layout_take import TakenCommand
from tirebench_node.matched_publishers import MatchedPublishersLog
from tirebench_node.node_parameters import check_overrides_used
from tirebench_node.node_runtime import MessageWaiter
from tirebench_node.run_notices import RunNotices
from tirebench_plant.bench_parameters import bench_parameters
from tirebench_plant.command_intake import CommandIntake, authenticator_from_environment
from tirebench_plant.driver_parameters import OWN_PARAMETERS, declare_driver_parameters
from tirebench_plant.plant_report import limit_values, plant_diagnostic_status, plant_state_message

LINK_DIAGNOSTIC_NAME = "tirebench: device link"


class DriverNode(Node):
    """ROS face of the hardware bench; the logic is :class:`DriverCore`'s."""

    def __init__(self) -> None:
        super().__init__(
            "driver",
            namespace=topics.NAMESPACE,
            automatically_declare_parameters_from_overrides=False,
        )
        self.params = bench_parameters(self, OWN_PARAMETERS, families=())
        own = declare_driver_parameters(self, self.params)
        self.publish_clock = own.publish_clock
        check_overrides_used(
            self
        )  # every parameter is declared (read-only): a misspelt -p stops here
        self.run_id = 0  # of the last reset (0 = no run)
        # The run's last step (ResetBench.last_step; None: not given): until the device's samples
        # have passed it a maneuver runs, and a reset is refused.
        self.run_end: int | None = None
        self.notices = RunNotices()
        self._pending_run: int | None = None  # a reset's run id, until the reset takes effect
        # The link thread publishes (tokens), the main thread admits: both under the core's lock.
        self.admission = CommandAdmission(authenticator=authenticator_from_environment())

        self.state_publisher = self.create_publisher(
            PlantState, topics.PLANT_STATE, topics.BENCH_QOS
        )
        self.clock_publisher = self.create_publisher(Clock, topics.CLOCK, topics.CLOCK_QOS)
        # One message per publisher, refilled each sample (rclpy serialises at publish; only the
        # link thread publishes them).
        self._state_message = PlantState()
        self._clock_message = Clock()
        self.diagnostics = DiagnosticsPublisher(self)

        self.first_fault_step: int | None = None
        self.link = DeviceLink(own.device, baudrate=own.baudrate)
        self.core = DriverCore(
            self.params, own.settings, send=self.link.send, on_event=self._on_event
        )
        self.supervisor = LinkSupervisor(
            self.link,
            self.core,
            on_sample=self._publish_sample,
            on_event=self._on_event,
            reconnect_interval=own.reconnect_interval,
            link_timeout=own.link_timeout,
        )
        # Commands are the hot path: the main loop takes them by hand (command_intake), the
        # executor only serves the services and the diagnostics timer.
        self.commands = CommandIntake(self, self.admission, lock=self.core.lock)
        self.command_subscription = self.commands.subscription
        self.create_service(ResetBench, topics.RESET_SERVICE, self._on_reset)
        self.create_service(
            SetEmergencyStop, topics.EMERGENCY_STOP_SERVICE, self._on_emergency_stop
        )
        self.create_timer(1.0, self._publish_diagnostics)
        MatchedPublishersLog(self, [self.command_subscription])  # the launcher waits for it
        # A real-time overrun (RLIMIT_RTTIME soft limit, realtime.py): the driver could not keep
        # up, so the motor gets 0 V at once (0 V until a fresh command) and the diagnostics say so.
        realtime.on_demoted(self._on_realtime_demoted)
        motor_note = self.params.motor_note()
        self.get_logger().info(
            f"driver ready: device {own.device}, parameter set {self.params.name!r}, estimator "
            f"{own.settings.velocity_estimator}"
            + ("" if motor_note is None else f" ({motor_note})")
        )
        self.supervisor.start()

    def _on_realtime_demoted(self, _message: str) -> None:
        self.core.stop_motor()
        self._publish_diagnostics()

    def shutdown(self) -> None:
        """Stop the link thread; the device gets 0 V at once rather than after its watchdog."""
        self.supervisor.stop()

    def take_commands(self, until: float) -> None:
        """Handle the MotorCommands that have arrived, until ``until`` (monotonic [s])."""
        self.commands.take(self._on_command, until)

    # -- link thread -----------------------------------------------------------------
    def _publish_sample(self, sample: PlantSample) -> None:
        message = plant_state_message(sample, self.params, self._state_message)
        # Run identity: the run of the last reset and a token per sample (command_admission).
        admission = self.admission
        with self.core.lock:
            message.run_id = self.run_id
            message.sample_token = admission.published(sample.step)
            message.command_conflict = admission.take_conflict()
            message.foreign_commands = admission.foreign_commands
            message.unauthenticated_commands = admission.unauthenticated_commands
            message.duplicate_commands = admission.duplicate_commands
        self.state_publisher.publish(message)
        # After the state, as the plant does: the controller's answer is on the critical path.
        if self.publish_clock:
            clock = self._clock_message.clock
            clock.sec, clock.nanosec = message.header.stamp.sec, message.header.stamp.nanosec
            self.clock_publisher.publish(self._clock_message)

    def _on_event(self, kind: str, message: str) -> None:
        if kind == "run_started":
            # Under the core's lock, just before the run's first sample is published: that
            # sample and every later one carry the reset's run id and tokens of the new run.
            if self._pending_run is not None:
                self.run_id, self._pending_run = self._pending_run, None
                self.admission.reset(self.run_id)
            return
        logger = self.get_logger()
        if kind == "disconnected":
            logger.error(message)
        elif kind in ("device_fault", "implausible"):
            logger.warn(message)
        else:
            logger.info(message)
        if kind == "device_fault" and self.first_fault_step is None:
            self.first_fault_step = self.core.last_step  # the run verdict's first step of the fault
        if kind in ("connected", "disconnected", "device_fault", "implausible"):
            self._publish_diagnostics()

    # -- main thread -----------------------------------------------------------------
    def _on_command(self, command: TakenCommand | MotorCommand) -> Admission:
        """Admit one command (under the core's lock); what passes goes to the core, which
        forwards it or counts it stale.  A late one goes too: the core counts it."""
        admission = self.admission
        verdict = admission.admit(
            command.run_id,
            command.step,
            command.sample_token,
            command.voltage,
            command.mac,
            admission.newest_published,
            lockstep=False,
        )
        if verdict is Admission.ACCEPTED or verdict is Admission.LATE:
            self.core.on_command(command.step, command.voltage)
        return verdict

    def maneuver_runs(self) -> bool:
        """A run with a known last step goes on: the device's samples have not passed it."""
        step = self.core.last_step
        return (
            self.core.running
            and self.run_end is not None
            and (step is None or step <= self.run_end)
        )

    def _on_reset(
        self, request: ResetBench.Request, response: ResetBench.Response
    ) -> ResetBench.Response:
        own_run = node_runtime.lifeline_run()
        refusal = None
        if own_run is not None and request.run_id != own_run:
            refusal = (
                f"reset refused: this driver belongs to run {own_run:016x} (its launcher's "
                f"lifeline), not {request.run_id:016x}"
            )
        elif self.maneuver_runs():
            refusal = self.notices.refuse(
                self.core.last_step,
                f"ResetBench(run_id={request.run_id:016x}, step={request.step}) on "
                f"{self.get_fully_qualified_name()}/{topics.RESET_SERVICE}",
                f"run {self.run_id:016x} runs to step {self.run_end}; a reset mid-run is refused",
            )
            self._publish_diagnostics()
        if refusal is not None:
            response.success, response.message = False, refusal
            self.get_logger().warn(refusal)
            return response
        with self.core.lock:
            self._pending_run = int(request.run_id)  # from the sample the reset takes effect at
        response.success, response.message = self.core.reset(
            tire_speed=request.tire_speed,
            roller_speed=request.roller_speed,
            current=request.current,
            steady=request.friction_at_steady_state,
            step=int(request.step),
            time_=request.time,
        )
        if response.success:
            self.run_end = int(request.last_step) or None
            self.notices.clear()
        else:
            with self.core.lock:
                self._pending_run = None
        # rclpy wants one severity per call site: two calls, not one with a chosen method.
        if response.success:
            self.first_fault_step = None  # the reset cleared the device's faults: a new run
            self.get_logger().info(response.message)
        else:
            self.get_logger().error(response.message)
        return response

    def _on_emergency_stop(
        self, request: SetEmergencyStop.Request, response: SetEmergencyStop.Response
    ) -> SetEmergencyStop.Response:
        self.core.set_emergency_stop(request.engage)
        response.success = True
        response.latched = self.core.supervisor.emergency_stop_latched
        response.message = (
            "e-stop latched: 0 V until cleared" if request.engage else "e-stop cleared"
        )
        if request.engage:
            self.get_logger().warn(response.message)
        else:
            self.get_logger().info(response.message)
        return response

    # -- diagnostics -------------------------------------------------------------------
    def _publish_diagnostics(self) -> None:
        """The plant's status and the link's, both read under the core's lock."""
        self.commands.log_rejections(self.run_id)
        core = self.core
        with core.lock:
            plant = self._plant_status()
            link_values = self._link_values()
        level = diagnostics.OK
        message = self.supervisor.state_message
        if self.supervisor.state != "connected":
            level = diagnostics.ERROR
        elif core.device_faults:
            level, message = (
                diagnostics.WARN,
                f"device faults latched: {Fault(core.device_faults)!r}",
            )
        link_status = diagnostic_status(
            level=level,
            name=LINK_DIAGNOSTIC_NAME,
            message=message,
            hardware_id=self.link.path,
            values=link_values,
        )
        self.diagnostics.publish(plant, link_status)

    def _plant_status(self) -> DiagnosticStatus:
        """The "tirebench: plant" status every plant publishes (:mod:`.plant_report`)."""
        core = self.core
        supervisor = core.supervisor
        counters = supervisor.counters
        driver = core.counters
        plant_values = {
            "run_id": f"{self.run_id:016x}",
            "foreign_commands": self.admission.foreign_commands,
            "unauthenticated_commands": self.admission.unauthenticated_commands,
            "duplicate_commands": self.admission.duplicate_commands,
            "command_authentication": self.commands.authentication,
            **node_runtime.lifeline_values(),
            **node_runtime.realtime_values(),
            **self.notices.values(),
            "mode": "hardware",
            "step": core.last_step if core.last_step is not None else 0,
            "steps_run": driver.samples_published,
            "clipped_commands": counters.clipped_commands,
            "rejected_commands": counters.rejected_commands,
            "timed_out_steps": counters.timed_out_steps,
            "deadline_misses": driver.lost_samples,
            "late_commands": driver.late_commands,
            "parameter_set": self.params.name,
            "motor_energy_conserving": self.params.is_motor_conservative,
            **limit_values(supervisor.limits),
        }
        return plant_diagnostic_status(
            running=core.running and core.connected,
            emergency_stop_latched=supervisor.emergency_stop_latched,
            tripped=supervisor.tripped,
            trip_reason=supervisor.trip_reason,
            command_timeout=core.last_status.command_timeout
            or bool(core.device_faults & Fault.WATCHDOG),
            awaiting_first_command=core.awaiting_first_command,
            values=plant_values,
            hardware_id=f"hardware bench on {self.link.path}",
        )

    def _link_values(self) -> dict[str, object]:
        """The "tirebench: device link" figures: connection, frames, samples, faults, timing."""
        core, link = self.core, self.link
        driver = core.counters
        info = core.info
        decoder = link.decoder.counters
        return {
            "state": self.supervisor.state,
            "device": link.path,
            "connects": link.counters.connects,
            "disconnects": link.counters.disconnects,
            "reconnects_during_run": driver.reconnects,
            "frames_accepted": decoder.frames_accepted,
            "frames_rejected": decoder.frames_rejected,
            **{f"rejected_{reason}": count for reason, count in decoder.rejected.items()},
            "samples_received": driver.samples_received,
            "samples_published": driver.samples_published,
            "lost_samples": driver.lost_samples,
            "out_of_order_samples": driver.out_of_order_samples,
            "republished_samples": driver.republished_samples,
            "implausible_samples": driver.implausible_samples,
            "encoder_rereferences": driver.encoder_rereferences,
            "estimator_restarts": driver.estimator_restarts,
            "reinitialising_samples": driver.reinitialising_samples,
            "sample_rate_faults": driver.sample_rate_faults,
            "sample_rate_ratio": (
                f"{core.sample_rate_ratio:.3g}"
                if math.isfinite(core.sample_rate_ratio)
                else "n/a (no 0.5 s window measured yet, or a host-paced device)"
            ),
            "commands_forwarded": driver.commands_forwarded,
            "stale_commands": driver.stale_commands,
            "unexpected_commands": driver.unexpected_commands,
            "ignored_commands": driver.ignored_commands,
            "device_faults": repr(Fault(core.device_faults)),
            "device_fault_bits": str(int(core.device_faults)),
            "first_device_fault_step": ""
            if self.first_fault_step is None
            else str(self.first_fault_step),
            "device_rx_errors": core.device_rx_errors,
            "firmware": f"{info.firmware_version >> 8}.{info.firmware_version & 0xFF}"
            if info
            else "",
            "host_paced": core.host_paced,
            "control_period": core.period,
            # Where a sample's time goes on the host (issue 18), µs percentiles.
            **_timing_values("serial_write", link.write_time),
            **_timing_values("frame_decode", link.decode_time),
            **_timing_values("sample_estimate", self.supervisor.estimate_time),
            **_timing_values("state_publish", self.supervisor.publish_time),
        }


def _timing_values(name: str, ring: LatencyRing) -> dict[str, str]:
    p50, p99 = ring.percentiles_us(50, 99)
    return {f"{name}_p50_us": f"{p50:.1f}", f"{name}_p99_us": f"{p99:.1f}"}


#: [s] the longest one take runs: the loop comes back to its lifeline and executor this often.
TAKE_SLICE = 0.05


def run(node: DriverNode, waiter: MessageWaiter) -> None:
    while node_runtime.running():
        node.take_commands(time.monotonic() + TAKE_SLICE)
        node.commands.wait(waiter, 0.05)


def main(argv: list[str] | None = None) -> int:
    return node_runtime.run_node(
        "driver_node",
        argv,
        DriverNode,
        lambda node: [node.command_subscription],
        run,
        on_stop=DriverNode.shutdown,
    )


if __name__ == "__main__":
    sys.exit(main())
