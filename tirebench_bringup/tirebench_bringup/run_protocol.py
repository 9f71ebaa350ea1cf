"""One run on the bench's nodes: its start, and following it to its last step.

The start (:meth:`RunProtocol.start`): the run's initial state from the
trajectory library (docs/model.md §4 start: steady rolling on the reference,
or cold), computed from the trajectory node's effective parameters; then the
controller is reset, the trajectory started and the plant reset to that state,
in that order, each request carrying the run id.

Following it (:meth:`RunProtocol.follow`): a progress line a second; every
step's flags go to the verdict (:class:`tirebench_bringup.run_monitor.RunMonitor`);
the run ends when the plant has answered the reference sample that carries
``done``, or early, within 2 s, when a node dies or falls silent or the device
link is lost (:class:`tirebench_bringup.launch_errors.RunAborted`).
"""

from __future__ import annotations

import time
from collections.abc import Callable

from tirebench_bringup.effective_parameters import bench_parameters_of_node, effective_parameters
from tirebench_bringup.launch_config import (
    CONTROLLER,
    LIVE_VIEW,
    PLANT,
    TRAJECTORY,
    LaunchConfig,
)
from tirebench_bringup.launch_errors import (
    EXIT_NODE_FAILED,
    EXIT_TIMEOUT,
    EXIT_USAGE,
    LaunchError,
    RunAborted,
)
from tirebench_bringup.launch_graph import LaunchGraph
from tirebench_bringup.message_protocols import ServiceAnswer, StartManeuverAnswer
from tirebench_bringup.node_supervisor import NodeSupervisor
from tirebench_bringup.run_guard import run_hex
from tirebench_bringup.run_monitor import PlantStateFields, RunMonitor
from tirebench_msgs.srv import ResetBench, ResetController, StartManeuver
from tirebench_node import topics
from tirebench_trajectory.initial_state import BenchStart, initial_bench_state
from tirebench_trajectory.maneuver_presets import ManeuverError, load_maneuver


class RunProtocol:
    """Starts one run and follows it (module docstring).

    Args:
        config: the launch.
        run_id: the run's id (in every request; states of another run are not this run's).
        graph: the launcher's graph (service calls, spinning, the command publishers).
        nodes: the launch's node processes (checked while following the run).
        monitor: what the launcher reads of the run, for its verdict.
        say: the launcher's output.
    """

    POLL_PERIOD = 0.05  # s between looks at the processes and the plant's newest state

    def __init__(
        self,
        config: LaunchConfig,
        run_id: int,
        graph: LaunchGraph,
        nodes: NodeSupervisor,
        monitor: RunMonitor,
        say: Callable[[str], None],
    ) -> None:
        self.config = config
        self.run_id = run_id
        self.graph = graph
        self.nodes = nodes
        self.monitor = monitor
        self.say = say
        self.last_step: int | None = None
        self.final_state: PlantStateFields | None = None  # the newest PlantState of the run

    # -- the start -------------------------------------------------------------
    def start_state(self) -> BenchStart:
        """The run's initial state from the effective parameters: the reference is the
        trajectory node's (its bench parameters after --set), so steady rolling on it is
        ω1d(0), i_ad(0) of those (docs/model.md §4)."""
        trajectory = effective_parameters(self.config, TRAJECTORY.name)
        params = bench_parameters_of_node(trajectory)
        maneuver_set = trajectory.get("maneuver_set")
        try:
            maneuver = load_maneuver(
                self.config.maneuver,
                params,
                str(maneuver_set) if maneuver_set else self.config.maneuver_set,
            )
            return initial_bench_state(maneuver, params, cold=self.config.cold_start)
        except ManeuverError as error:
            raise LaunchError(f"--maneuver {self.config.maneuver!r}: {error}", EXIT_USAGE) from None

    def start(self) -> None:
        initial = self.start_state()
        ns = "/" + topics.NAMESPACE + "/"
        # Order: the controller forgets any earlier run, the trajectory publishes its
        # first samples, and only then does the plant publish step 0 — so the
        # controller already has the reference of every state it is asked about.
        # The run's start tells the controller's friction-state observer where to start
        # (docs/model.md §5.1).
        response: ServiceAnswer = self.graph.call(
            ResetController,
            ns + topics.CONTROLLER_RESET_RUN_SERVICE,
            ResetController.Request(friction_at_steady_state=initial.friction_at_steady_state),
            # The same reset twice is one reset.  A call went unanswered for 10 s once with 1 %
            # packet loss on the controller's link (tests/tirebench_bringup/test_across_hosts.py).
            resend_after=3.0,
        )
        if not response.success:
            raise LaunchError(f"controller refused the reset: {response.message}", EXIT_NODE_FAILED)
        started: StartManeuverAnswer = self.graph.call(
            StartManeuver,
            ns + topics.START_SERVICE,
            StartManeuver.Request(maneuver=self.config.maneuver, first_step=0, run_id=self.run_id),
        )
        if not started.success:
            raise LaunchError(f"trajectory refused to start: {started.message}", EXIT_USAGE)
        self.last_step = started.last_step
        self.say(
            f"maneuver {self.config.maneuver!r} started: {started.duration:g} s, "
            f"{started.last_step + 1} steps"
        )
        self.monitor.discard()
        response = self.graph.call(
            ResetBench,
            ns + topics.RESET_SERVICE,
            ResetBench.Request(
                tire_speed=initial.tire_speed,
                roller_speed=initial.roller_speed,
                current=initial.current,
                friction_at_steady_state=initial.friction_at_steady_state,
                step=0,
                time=0.0,
                run_id=self.run_id,
                # Until the plant has passed it, a reset from anyone is refused.
                last_step=started.last_step,
            ),
        )
        if not response.success:
            raise LaunchError(f"plant refused the reset: {response.message}", EXIT_NODE_FAILED)
        self.say(response.message)

    # -- following it ----------------------------------------------------------
    def follow(self) -> None:
        """Follow the run to its last step; every step's flags go to the verdict (RunMonitor).

        Ends early, within 2 s, when a node dies or stops publishing or the device link is lost
        (:class:`RunAborted`)."""
        monitor = self.monitor
        last_step = self.last_step
        if last_step is None:
            raise RuntimeError("the run has no last step: start() first")
        # States of another run are not this run's; changes mid-run are allowed with --allow-retune.
        monitor.begin(last_step, self.run_id, self.config.allow_retune)
        started = time.monotonic()
        self.final_state = ended = self.until_last_step(last_step, started)
        monitor.wait_for_final_diagnostics(self.graph.spin)
        elapsed = time.monotonic() - started
        # A second source's answer to the last steps can come after them: the newest counters.
        final = self.final_state = monitor.newest if monitor.newest is not None else ended
        self.report_finished(final, last_step + 1, elapsed)

    def until_last_step(self, last_step: int, started: float) -> PlantStateFields:
        """Poll the run until the plant's state after ``last_step``; that state."""
        monitor = self.monitor
        last_report = started
        while True:
            self.graph.spin(self.POLL_PERIOD)
            monitor.poll()
            try:
                self.nodes.check_processes()
            except LaunchError as error:
                if error.node == LIVE_VIEW.name:
                    # A viewer is no part of the measurement: the run goes on without it.
                    self.say(
                        "warning: the live view stopped, the run goes on: "
                        f"{str(error).splitlines()[0]}"
                    )
                    self.nodes.processes.pop(LIVE_VIEW.name)
                    continue
                raise self.node_ended(error) from None
            reason = monitor.stop_reason()
            if reason is not None and reason.cause == "node_died":
                reason = self.nodes.silence_on_host(reason)
            if reason is not None:
                raise RunAborted(
                    f"run stopped at step {reason.first_step}: {reason.detail}", reason
                )
            now = time.monotonic()
            state = monitor.newest
            if state is not None and state.step > last_step:
                return state
            if now - started > self.config.timeout:
                step = state.step if state is not None else "none"
                raise LaunchError(
                    f"run timed out after {self.config.timeout} s at step {step} of {last_step}",
                    EXIT_TIMEOUT,
                )
            if now - last_report >= 1.0 and state is not None:
                last_report = now
                self.say(self.progress_line(state, now - started))

    def node_ended(self, error: LaunchError) -> RunAborted:
        """The abort of a run whose node ended (``error`` names it)."""
        self.monitor.poll()
        if error.node in (CONTROLLER.name, TRAJECTORY.name) and PLANT.name in self.nodes.processes:
            self.observe_fail_safe()  # the plant should go to 0 V by its timeout
        newest = self.monitor.newest
        step = newest.step if newest is not None else None
        return RunAborted(str(error), self.nodes.node_end_event(error, step), node=error.node)

    def progress_line(self, state: PlantStateFields, elapsed: float) -> str:
        stamp = state.header.stamp.sec + state.header.stamp.nanosec * 1e-9
        return (
            f"t = {stamp:7.3f} s  step {state.step}/{self.last_step}  "
            f"({state.step / elapsed:,.0f} steps/s)  v = "
            f"{state.roller_surface_speed:.3f} m/s  s = {state.slip_velocity:+.4f} "
            f"m/s  i = {state.current:.3f} A  timeouts {state.timed_out_steps}"
            + self.realtime_health(state.step)
        )

    def realtime_health(self, step: int) -> str:
        """In real time, for the progress line: late share and deadline misses so far (from
        the plant's newest /diagnostics, 1 Hz; n/a before the first)."""
        if self.config.mode != "realtime":
            return ""
        values = self.monitor.plant_values
        if "late_commands" not in values:
            return "  late n/a  misses n/a"
        late = int(values["late_commands"])
        return f"  late {late / max(step, 1):.1%}  misses {values.get('deadline_misses', 'n/a')}"

    def report_finished(self, final: PlantStateFields, steps: int, elapsed: float) -> None:
        self.say(
            f"run finished: {steps} steps in {elapsed:.2f} s "
            f"({steps / elapsed:,.0f} steps/s); timeouts "
            f"{final.timed_out_steps}, clipped {final.clipped_commands}, "
            f"rejected {final.rejected_commands}, foreign {final.foreign_commands}, "
            f"unauthenticated {final.unauthenticated_commands}, "
            f"duplicate {final.duplicate_commands}"
        )
        self.report_command_sources(final)

    def report_command_sources(self, final: PlantStateFields) -> None:
        """Name the command publishers when the plant rejected commands of another run, without
        the run's key, or second answers for a step (the verdict's foreign_command /
        unauthenticated_command / duplicate_command: exit 4), and whose commands it applied."""
        unauthenticated = final.unauthenticated_commands
        if not (final.foreign_commands or final.duplicate_commands or unauthenticated):
            return
        publishers = sorted(
            {
                f"{p.node_namespace.rstrip('/')}/{p.node_name}"
                for p in self.graph.observed.publishers(
                    f"/{topics.NAMESPACE}/{topics.MOTOR_COMMAND}"
                )
            }
        )
        keyed = self.monitor.plant_values.get("command_authentication", "none") != "none"
        applied = (
            "every step ran at the run's controller's command (the only holder of the run's "
            "command key) or timed out"
            if keyed
            else "the plant checked no command key: each step ran at its first answer, "
            "whichever node sent it"
        )
        self.say(
            f"run {run_hex(self.run_id)} is invalid: a second command source — the plant rejected "
            f"{unauthenticated} commands echoing this run without its key, "
            f"{final.duplicate_commands} second answers for a step and "
            f"{final.foreign_commands} commands of another run (none applied); {applied}. "
            f"Publishers of motor_command: {', '.join(publishers) or 'none seen'}"
        )

    def observe_fail_safe(self, wait: float = 1.8) -> None:
        """After a node died mid-run: report whether the plant went to 0 V (its timeout).

        ``wait`` covers the plant's lockstep command timeout (0.5 s) after a stall of the
        plant's own loop in its publish to the dead peer (1.05 s measured here at load 3–5), and
        keeps the run's end within 2 s of the death; it ends as soon as the plant reports."""
        deadline = time.monotonic() + wait
        while True:
            # Looked at once more after the deadline: this process may have been stalled past
            # it (a publish to a peer killed with SIGKILL blocked ~1 s here, holding the GIL).
            last_look = time.monotonic() >= deadline
            self.monitor.poll()
            state = self.monitor.newest
            if state is not None and state.command_timeout and state.applied_voltage == 0.0:
                self.say(
                    f"plant fail-safe: no command within its timeout, 0 V applied from step "
                    f"{state.step} ({state.timed_out_steps} steps timed out so far)"
                )
                return
            if last_look:
                break
            self.graph.spin(self.POLL_PERIOD)
        self.say(f"plant did not report a command timeout within {wait} s")
