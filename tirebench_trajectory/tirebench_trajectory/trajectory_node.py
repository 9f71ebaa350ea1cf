"""The trajectory generator as a ROS node: ``ros2 run tirebench_trajectory trajectory_node``.

Publishes ``Reference`` on ``reference`` (namespace ``/tirebench``): one sample
per control period on the plant's step grid, step k at bench time
t_k = k·T, computed by the library (:meth:`ReferenceTrajectory.sample_steps`,
the same call the offline closed loop makes).  The maneuver (a preset of the
parameter set's maneuver set) and the controller's friction map come from ROS
parameters; the feasibility check runs when the node starts, and an
infeasible maneuver is refused at the ``start`` service with the report.

The ``start`` service (StartManeuver) names the plant step of the maneuver's
t = 0 (``first_step``); sample j of the maneuver is published as step
``first_step + j``, and the last one carries ``done``; every sample carries
the request's ``run_id`` (the run identity, README *Run identity*).  While a
maneuver runs (until the bench clock has passed its last step), a start from
anyone is refused with the reason and counted as a notice of the run
(:mod:`tirebench_node.run_notices`); a node started by a launcher starts that
launcher's run only.

Lookahead: the node keeps ``lookahead_steps`` samples ahead of the bench so a
controller never waits for its reference.  It follows the bench clock,
``/clock``, which the plant publishes with each step: when the clock shows
step c it has published every sample up to c + lookahead (default 20 steps
in lockstep, 50 in real time).  In lockstep the bench clock is simulated time;
in real time the plant advances it one period per wall-clock tick, so
following it is following wall time — and when the plant falls behind wall
time (deadline misses), the references do not run away from it.

Parameters (besides the bench set, see :mod:`tirebench_node.node_parameters`):
    mode (str): lockstep | realtime.
    maneuver (str): preset name (default ``ramp``).
    maneuver_set (str): a set name or YAML file; default: the parameter set's.
    control_period (float, s): 1e-3.
    lookahead_steps (int): see above; 0 = the mode's default.
    friction_map.preset / friction_map.model / friction_map.<key>: the
        controller's friction map μ̂ used to invert (default: the bench's).
"""

from __future__ import annotations

import sys
import time

from rclpy.node import Node
from rosgraph_msgs.msg import Clock

from tirebench_model.parameters import friction_parameters_from_mapping
from tirebench_msgs.msg import Reference
from tirebench_msgs.srv import StartManeuver
from tirebench_node import diagnostics, node_runtime, realtime, topics
from tirebench_node.diagnostics import DiagnosticsPublisher, diagnostic_status
from tirebench_node.node_parameters import (
    check_overrides_used,
    declare_mode_and_period,
    declare_parameter,
    overrides,
)
from tirebench_node.node_runtime import ManualTakeGroup, MessageWaiter
from tirebench_node.run_notices import MANEUVER_STALE, RunNotices
from tirebench_node.stamps import stamp_from_seconds
from tirebench_plant.bench_parameters import bench_parameters, declare_friction_map
from tirebench_trajectory.feasibility import check_feasibility
from tirebench_trajectory.maneuver_presets import load_maneuver
from tirebench_trajectory.reference_samples import ReferenceSamples
from tirebench_trajectory.trajectory_parameter_table import (
    DEFAULT_LOOKAHEAD,
    FRICTION_MAP,
    LOOKAHEAD_STEPS,
    MANEUVER,
    MANEUVER_SET,
    OWN_PARAMETERS,
)

REFERENCE_FIELDS = tuple(
    name
    for name in Reference.get_fields_and_field_types()
    if name not in ("header", "step", "run_id", "feasible", "tightest_margin", "done")
)


class TrajectoryNode(Node):
    def __init__(self) -> None:
        super().__init__(
            "trajectory",
            namespace=topics.NAMESPACE,
            automatically_declare_parameters_from_overrides=False,
        )
        self.mode, self.period = declare_mode_and_period(self)
        lookahead = int(declare_parameter(self, LOOKAHEAD_STEPS))
        self.lookahead = lookahead if lookahead > 0 else DEFAULT_LOOKAHEAD[self.mode]
        maneuver_name = declare_parameter(self, MANEUVER)
        maneuver_set = declare_parameter(self, MANEUVER_SET)
        given = overrides(self)
        map_names = [name for name in given if name.startswith(FRICTION_MAP)]
        self.params = bench_parameters(
            self, list(OWN_PARAMETERS) + map_names, families=(FRICTION_MAP,)
        )
        map_keys = {name[len(FRICTION_MAP) :]: given[name] for name in map_names}
        friction_map = friction_parameters_from_mapping(map_keys) if map_keys else None
        declare_friction_map(self, FRICTION_MAP, friction_map or self.params.friction)
        check_overrides_used(self)
        # Nothing here can change mid-maneuver: every parameter is read-only.

        self.maneuver = load_maneuver(maneuver_name, self.params, maneuver_set or None)
        self.trajectory = self.maneuver.trajectory(self.params, friction_map)
        self.report = check_feasibility(self.trajectory, self.period)
        self.step_count = self.trajectory.step_count(self.period)
        if self.report.feasible:
            self.get_logger().info(
                f"maneuver {maneuver_name!r} feasible ({self.step_count} steps, tightest margin "
                f"{self.report.tightest_margin:.3g})"
            )
        else:
            self.get_logger().error(
                f"maneuver {maneuver_name!r} is infeasible; start will be "
                f"refused:\n{self.report.format()}"
            )

        self.publisher = self.create_publisher(Reference, topics.REFERENCE, topics.BENCH_QOS)
        self.diagnostics = DiagnosticsPublisher(self)
        self.create_service(StartManeuver, topics.START_SERVICE, self._on_start)
        self.clock_subscription = self.create_subscription(
            Clock, topics.CLOCK, self._on_clock, topics.CLOCK_QOS, callback_group=ManualTakeGroup()
        )
        self.create_timer(1.0, self._publish_diagnostics)
        # A demotion (realtime.py) is published at once, not with the next 1 Hz status, so one
        # in a run's last second still reaches its verdict.
        realtime.on_demoted(lambda _message: self._publish_diagnostics())

        self.samples: ReferenceSamples | None = None
        self.first_step = 0
        self.run_id = 0
        self.published = 0  # samples of the maneuver published so far
        self.following = False  # the bench clock has reached this maneuver's steps
        # The started maneuver's last step, and the newest bench clock (step, wall time): until
        # the clock has passed that step a maneuver runs, and a start is refused.
        self.run_end: int | None = None
        self.clock_seen: tuple[int, float] = (-1, time.monotonic())
        self.notices = RunNotices()

    # -- service ---------------------------------------------------------------
    def maneuver_runs(self) -> bool:
        """A started maneuver runs until the bench clock has passed its last step (or the bench
        has been silent for :data:`MANEUVER_STALE` s: its plant is gone)."""
        if self.run_end is None:
            return False
        step, seen = self.clock_seen
        return step <= self.run_end and time.monotonic() - seen < MANEUVER_STALE

    def _on_start(
        self, request: StartManeuver.Request, response: StartManeuver.Response
    ) -> StartManeuver.Response:
        own_run = node_runtime.lifeline_run()
        refusal = None
        if own_run is not None and request.run_id != own_run:
            refusal = (
                f"start refused: this trajectory belongs to run {own_run:016x} (its launcher's "
                f"lifeline), not {request.run_id:016x}"
            )
        if self.maneuver_runs():
            refusal = self.notices.refuse(
                self.clock_seen[0],
                f"StartManeuver(maneuver={request.maneuver!r}, first_step={request.first_step}, "
                f"run_id={request.run_id:016x}) on "
                f"{self.get_fully_qualified_name()}/{topics.START_SERVICE}",
                f"maneuver {self.maneuver.name!r} of run {self.run_id:016x} runs to step "
                f"{self.run_end}; a start mid-run is refused",
            )
            self._publish_diagnostics()
        if refusal is not None:
            response.success, response.message = False, refusal
            self.get_logger().warn(refusal)
            return response
        if request.maneuver and request.maneuver != self.maneuver.name:
            response.success = False
            response.message = (
                f"this node runs maneuver {self.maneuver.name!r}; restart it with "
                f"-p maneuver:={request.maneuver} to run another"
            )
            return response
        if not self.report.feasible:
            response.success = False
            response.message = self.report.format()
            return response
        self.samples = self.trajectory.sample_steps(self.period)
        self.first_step = int(request.first_step)
        self.run_id = int(request.run_id)
        self.published = 0
        self.following = False
        self.publish_through(self.first_step + self.lookahead)
        response.success = True
        response.duration = float(self.trajectory.duration)
        response.last_step = self.first_step + self.step_count - 1
        self.run_end = response.last_step
        self.clock_seen = (-1, time.monotonic())
        self.notices.clear()
        response.message = (
            f"maneuver {self.maneuver.name!r}: steps {self.first_step}..{response.last_step}"
        )
        self.get_logger().info(response.message)
        return response

    # -- pacing ----------------------------------------------------------------
    def take_clock(self) -> None:
        """Follow the newest bench clock that has arrived."""
        latest = None
        while (message := MessageWaiter.take(self.clock_subscription)) is not None:
            if not self.following:  # look at each until the maneuver's first steps show
                self._on_clock(message)
            latest = message
        if latest is not None:
            self._on_clock(latest)

    def _on_clock(self, message: Clock) -> None:
        if self.samples is None:
            if self.run_end is not None:  # after the last sample: the run still goes on
                t = message.clock.sec + message.clock.nanosec * 1e-9
                self.clock_seen = (round(t / self.period), time.monotonic())
            return
        t = message.clock.sec + message.clock.nanosec * 1e-9
        step = round(t / self.period)
        self.clock_seen = (step, time.monotonic())
        if not self.following:
            # The bench may still run on from before this maneuver (and be reset to
            # first_step right after start): follow it once it shows the maneuver's steps.
            if not self.first_step <= step <= self.first_step + self.lookahead:
                return
            self.following = True
        self.publish_through(step + self.lookahead)

    def publish_through(self, step: int) -> None:
        """Publish every not yet published sample up to plant step ``step``."""
        assert self.samples is not None
        last_index = min(step - self.first_step, self.step_count - 1)
        columns = [getattr(self.samples, name) for name in REFERENCE_FIELDS]
        feasible, margin = self.report.feasible, float(self.report.tightest_margin)
        while self.published <= last_index:
            j = self.published
            plant_step = self.first_step + j
            message = Reference(
                step=plant_step,
                run_id=self.run_id,
                feasible=feasible,
                tightest_margin=margin,
                done=j == self.step_count - 1,
            )
            for name, column in zip(REFERENCE_FIELDS, columns, strict=True):
                setattr(message, name, float(column[j]))
            message.header.stamp = stamp_from_seconds(plant_step * self.period)
            self.publisher.publish(message)
            self.published += 1
        if self.published == self.step_count and self.samples is not None:
            self.get_logger().info(
                f"maneuver {self.maneuver.name!r} published to its last step "
                f"{self.first_step + self.step_count - 1}"
            )
            self.samples = None

    def _publish_diagnostics(self) -> None:
        status = diagnostic_status(
            level=diagnostics.OK if self.report.feasible else diagnostics.ERROR,
            name="tirebench: trajectory",
            message=("publishing" if self.samples is not None else "idle")
            if self.report.feasible
            else "maneuver infeasible: "
            + "; ".join(limit.format() for limit in self.report.limits if not limit.holds),
            hardware_id="trajectory",
            values={
                "maneuver": self.maneuver.name,
                "mode": self.mode,
                "steps": self.step_count,
                "published": self.published,
                "tightest_margin": self.report.tightest_margin,
                "lookahead_steps": self.lookahead,
                "run_id": f"{self.run_id:016x}",
                **node_runtime.lifeline_values(),
                **node_runtime.realtime_values(),
                **self.notices.values(),
            },
        )
        self.diagnostics.publish(status)


def run(node: TrajectoryNode, waiter: MessageWaiter) -> None:
    while node_runtime.running():
        node.take_clock()
        waiter.wait(0.1)


def main(argv: list[str] | None = None) -> int:
    return node_runtime.run_node(
        "trajectory_node", argv, TrajectoryNode, lambda node: [node.clock_subscription], run
    )


if __name__ == "__main__":
    sys.exit(main())
