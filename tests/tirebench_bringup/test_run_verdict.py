"""Runs that go wrong are judged invalid, over DDS (issue 12): exit 4, cause and first step in the
summary, the verdict in the bag (read back by `tirebench info` and by rosbags), and a report that
computes no metric past the event.

One short recorded lockstep run per cause (the 0.6 s `short_ramp`); the first step of each cause
is found independently, from the plant states this test process receives.
"""

from __future__ import annotations

import os
import re
import signal
import subprocess
import time
from pathlib import Path

import pytest

from tirebench_bringup.node_process import find_executable

pytestmark = pytest.mark.ros

NS = "/tirebench/"


class Watched:
    """``tirebench launch`` as a process, every PlantState this process receives, and an action
    done once the plant has passed a step."""

    def __init__(self, graph, node_launcher, run_dir: Path, args: list[str]) -> None:
        from tirebench_msgs.msg import PlantState
        from tirebench_node import topics

        self.graph = graph
        self.states: dict[int, PlantState] = {}
        self.subscription = graph.node.create_subscription(
            PlantState,
            NS + topics.PLANT_STATE,
            lambda m: self.states.__setitem__(m.step, m),
            topics.BENCH_QOS,
        )
        tirebench = find_executable("tirebench_bringup", "tirebench")
        self.process = node_launcher.run_command(
            "launch",
            [str(tirebench), "launch", *args, "--run-dir", str(run_dir), "--timeout", "120"],
        )

    def run(
        self,
        at_step: int | None = None,
        action=None,
        timeout: float = 150.0,
        marker: str = "[launch] error:",
    ) -> tuple[int, str]:
        """Run to the end; ``acted_at``/``ended_at``: when the action was done, when ``marker``
        first appeared in the launcher's output (the run declared over)."""
        deadline = time.monotonic() + timeout
        done = action is None
        acted_at = ended_at = None
        while self.process.is_running() and time.monotonic() < deadline:
            self.graph.spin(0.02)
            if not done and self.states and max(self.states) >= at_step:
                action()
                done, acted_at = True, time.monotonic()
            if acted_at is not None and ended_at is None and marker in self.process.log_text():
                ended_at = time.monotonic()
        self.graph.spin(0.3)
        self.graph.node.destroy_subscription(self.subscription)
        self.acted_at, self.ended_at = acted_at, ended_at
        code = self.process.wait(timeout=5.0)
        return code, self.process.log_text()

    def first(self, flag: str) -> int:
        return min(k for k, s in self.states.items() if getattr(s, flag))


def tirebench(*args: str, env=None) -> subprocess.CompletedProcess:
    return subprocess.run(
        [str(find_executable("tirebench_bringup", "tirebench")), *args],
        capture_output=True,
        text=True,
        timeout=120,
        env=env,
    )


def check_bag_and_report(
    bag: Path,
    cause: str,
    first_step: int,
    tmp_path: Path,
    env,
    exact_end: bool = True,
    first_invalid: int | None = None,
) -> str | None:
    """The verdict is in the bag for tirebench info, rosbags and mcap; the report stops before it.
    Returns the report, or None when no metric could be computed (invalid from its first steps)."""
    first_invalid = first_step if first_invalid is None else first_invalid
    from mcap.reader import make_reader
    from rosbags.rosbag2 import Reader
    from rosbags.typesys import Stores, get_typestore

    info = tirebench("info", str(bag), env=env)
    assert info.returncode == 0, info.stderr
    assert "run INVALID" in info.stdout and f"{cause} at step {first_step}" in info.stdout, (
        info.stdout
    )

    with Reader(bag) as reader:  # metadata.yaml, as rosbag2 would read it
        custom = (
            reader.storage.metadata.custom or {}
        )  # metadata.yaml custom_data as rosbags parsed it
        assert custom["tirebench.verdict"] == "false"
        assert cause in custom["tirebench.verdict.invalidating"].split(",")
        assert custom["tirebench.verdict.first_invalid_step"] == str(first_invalid)
        typestore = get_typestore(Stores.ROS2_JAZZY)
        connections = [c for c in reader.connections if c.topic == NS + "run_verdict"]
        (message,) = [
            typestore.deserialize_cdr(raw, c.msgtype) for c, _t, raw in reader.messages(connections)
        ]
        values = {kv.key: kv.value for kv in message.values}
        assert values["valid"] == "false" and cause in values["invalidating"]
    with open(next(bag.glob("*.mcap")), "rb") as stream:  # the MCAP metadata record
        records = [r for r in make_reader(stream).iter_metadata() if r.name == "tirebench_verdict"]
    assert records and records[-1].metadata["valid"] == "false"
    assert records[-1].metadata["first_invalid_step"] == str(first_invalid)

    report_dir = tmp_path / "report"
    analysis = tirebench(
        "analyze", str(bag), "--out", str(report_dir), "--no-figures", "--no-csv", env=env
    )
    assert analysis.returncode == 0, analysis.stderr
    report = (report_dir / "report.md").read_text()
    verdict_section = report.split("## Run")[0]
    assert "run INVALID" in verdict_section and f"{cause} at step {first_step}" in verdict_section
    assert "Against the thesis" not in report
    covered = re.search(r"\| steps the metrics cover \| (\d+)\.\.(\d+) \|", report)
    if first_invalid < 2:
        assert covered is None and "No metric is computed" in report, report
        assert "| peak current [A] | n/a (" in report
        return None
    assert covered, report
    # Nothing measured past the event; up to it, every step that has a state and an answer.
    assert (
        int(covered.group(2)) == first_invalid - 1
        if exact_end
        else int(covered.group(2)) < first_invalid
    )
    return report


def first_invalid_step(output: str, cause: str, first: int, also: tuple[str, ...] = ()) -> int:
    """The run's first invalid step from the summary, which must name ``cause`` at ``first``.

    Any other cause can only be the known start race: the controller's first states answered
    with an input fault (0 V) when a loaded machine let DDS match the trajectory's first
    references late; the verdict then rightly makes the run invalid from there."""
    headline = re.search(r"run INVALID: (.*)", output).group(1)
    assert f"{cause} at step {first}" in headline, output
    others = [(c, int(k)) for c, k in re.findall(r"(\w+) at step (\d+)", headline) if c != cause]
    assert all(c in ("input_fault", *also) for c, _k in others), output
    return min([first, *[k for _c, k in others]])


def peak_current(watched: Watched, last: int) -> float:
    return max(abs(s.current) for k, s in watched.states.items() if k <= last)


@pytest.mark.parametrize(
    "cause", ["over_speed_trip", "over_current_trip", "emergency_stop", "node_died"]
)
def test_an_invalid_run_says_so_everywhere(
    cause, graph, node_launcher, short_maneuver_file, tmp_path, ros_env
):
    bag = tmp_path / "bag"
    args = [
        "--maneuver",
        "short_ramp",
        "--maneuver-set",
        str(short_maneuver_file),
        "--record",
        str(bag),
    ]
    # Limits between the run's start and its peak (ω2 16.67 -> 17.22 rad/s, i up to 0.886 A).
    if cause == "over_speed_trip":
        args += ["--set", "plant.roller_speed_limit:=17.0"]
    if cause == "over_current_trip":
        args += ["--set", "plant.over_current_limit:=0.8"]
    watched = Watched(graph, node_launcher, tmp_path / "run", args)
    action = None
    if cause == "emergency_stop":
        from tirebench_msgs.srv import SetEmergencyStop

        def action():
            graph.call_service(
                SetEmergencyStop, NS + "emergency_stop", SetEmergencyStop.Request(engage=True)
            )

    if cause == "node_died":

        def action():
            pid = int(
                re.search(
                    r"started controller: .* \(pid (\d+)\)", watched.process.log_text()
                ).group(1)
            )
            os.kill(pid, signal.SIGKILL)

    code, output = watched.run(at_step=250, action=action)
    assert code == 4, output
    flag = {
        "over_speed_trip": "over_speed_tripped",
        "over_current_trip": "over_current_tripped",
        "emergency_stop": "emergency_stop_latched",
        "node_died": "command_timeout",
    }[cause]
    first = watched.first(flag)
    first_invalid = first
    if cause == "node_died":
        # The launcher ends the run within 2 s of the kill, naming the controller; the plant's
        # fail-safe (0 V from the first unanswered step) is in the verdict with its first step.
        assert watched.ended_at is not None and watched.ended_at - watched.acted_at < 2.0, output
        assert "node 'controller' exited with status -9" in output
        assert f"command_timeout at step {first}" in output
        died = int(re.search(r"node_died at step (\d+)", output).group(1))
        assert died <= first
        first = died
        first_invalid = first_invalid_step(output, cause, died, also=("command_timeout",))
    else:
        first_invalid = first_invalid_step(output, cause, first)
    if cause == "over_current_trip":
        assert "value 0.8" in output and "> limit 0.8" in output
        plant_log = (tmp_path / "run" / "logs" / "plant.log").read_text()
        assert f"trip at step {first}: over-current" in plant_log and "> 0.8 A" in plant_log
    if cause == "over_speed_trip":
        assert "> limit 17 (roller speed |omega2|)" in output
        assert (
            f"trip at step {first}: over-speed"
            in (tmp_path / "run" / "logs" / "plant.log").read_text()
        )
    # A killed controller leaves its last steps unanswered: the report ends at its last answer.
    report = check_bag_and_report(
        bag,
        cause,
        first,
        tmp_path,
        ros_env,
        exact_end=cause != "node_died",
        first_invalid=first_invalid,
    )
    if report is None:
        return  # the run was invalid from its first steps: no metric at all (checked above)
    # The report's peak current is that of the valid part (steps before the event), measured here.
    shown = float(re.search(r"\| peak current \[A\] \| ([0-9.e+-]+) \|", report).group(1))
    last = int(re.search(r"\| steps the metrics cover \| \d+\.\.(\d+) \|", report).group(1))
    assert shown == pytest.approx(peak_current(watched, last), rel=1e-3)
    if cause == "over_current_trip":
        assert (
            shown <= 0.8 < peak_current(watched, first)
        )  # the trip's own step is past the valid part


def test_a_device_that_stops_answering_ends_the_run_within_two_seconds(
    graph, node_launcher, short_maneuver_file, tmp_path, ros_env
):
    """The driver against `tirebench device-sim` (host-paced); the simulator is frozen (SIGSTOP)
    mid-run."""
    link = tmp_path / "device"
    tirebench_exe = str(find_executable("tirebench_bringup", "tirebench"))
    simulator = node_launcher.run_command(
        "device-sim", [tirebench_exe, "device-sim", "--link", str(link), "--pacing", "host"]
    )
    deadline = time.monotonic() + 30
    while not link.exists() and time.monotonic() < deadline:
        time.sleep(0.1)
    assert link.exists(), simulator.log_text()
    bag = tmp_path / "bag"
    watched = Watched(
        graph,
        node_launcher,
        tmp_path / "run",
        [
            "--plant",
            "driver",
            "--device",
            str(link),
            "--maneuver",
            "short_ramp",
            "--maneuver-set",
            str(short_maneuver_file),
            "--record",
            str(bag),
        ],
    )
    stopped_at: list[int] = []

    def freeze():
        stopped_at.append(max(watched.states))
        os.kill(simulator.process.pid, signal.SIGSTOP)

    try:
        code, output = watched.run(at_step=200, action=freeze)
    finally:
        os.kill(simulator.process.pid, signal.SIGCONT)
    assert code == 4, output
    assert watched.ended_at is not None and watched.ended_at - watched.acted_at < 2.0, output
    step = int(re.search(r"run INVALID: .*link_lost at step (\d+)", output).group(1))
    assert stopped_at[0] <= step <= max(watched.states), (stopped_at, step)
    assert "device link" in output
    check_bag_and_report(
        bag,
        "link_lost",
        step,
        tmp_path,
        ros_env,
        exact_end=False,
        first_invalid=first_invalid_step(output, "link_lost", step),
    )
