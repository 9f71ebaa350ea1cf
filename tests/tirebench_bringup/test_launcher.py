"""The running bench as separate processes: graph, failure handling, real time by hand (issue 6)."""

from __future__ import annotations

import os
import re
import signal
import subprocess
import warnings

import numpy as np
import pytest

from tirebench_bringup.node_process import find_executable
from tirebench_model.parameters import load_parameter_set
from tirebench_model.simulator import BenchSimulator

pytestmark = pytest.mark.ros

NS = "/tirebench/"
NODES = {"/tirebench/plant", "/tirebench/trajectory", "/tirebench/controller"}
# topic -> (type, publisher nodes, subscriber nodes), as the README documents them
TOPICS = {
    NS + "plant_state": ("tirebench_msgs/msg/PlantState", {"plant"}, {"controller"}),
    NS + "reference": ("tirebench_msgs/msg/Reference", {"trajectory"}, {"controller"}),
    NS + "motor_command": ("tirebench_msgs/msg/MotorCommand", {"controller"}, {"plant"}),
    NS + "controller_state": ("tirebench_msgs/msg/ControllerState", {"controller"}, set()),
    "/clock": ("rosgraph_msgs/msg/Clock", {"plant"}, {"trajectory"}),
    "/diagnostics": (
        "diagnostic_msgs/msg/DiagnosticArray",
        {"plant", "trajectory", "controller"},
        set(),
    ),
}
SERVICES = {
    NS + "reset": "tirebench_msgs/srv/ResetBench",
    NS + "emergency_stop": "tirebench_msgs/srv/SetEmergencyStop",
    NS + "start": "tirebench_msgs/srv/StartManeuver",
    NS + "controller/reset": "std_srvs/srv/Trigger",
}


def start_bench_nodes(node_launcher, mode: str, period: float = 1e-3, extra=None):
    extra = extra or {}
    for package, executable in (
        ("tirebench_plant", "plant_node"),
        ("tirebench_trajectory", "trajectory_node"),
        ("tirebench_control", "controller_node"),
    ):
        node_launcher.run_node(
            package,
            executable,
            "-p",
            f"mode:={mode}",
            "-p",
            f"control_period:={period!r}",
            *(["-p", "maneuver:=constant"] if "trajectory" in executable else []),
            *extra.get(executable, []),
        )


def realtime_options(cpu: int, gc: str) -> list[str]:
    """Every real-time option (tirebench_node.realtime) as node parameters."""
    return [
        *("-p", "rt_policy:=fifo", "-p", "rt_priority:=5", "-p", f"rt_cpus:='{cpu}'"),
        *("-p", "rt_mlock:=true", "-p", f"rt_gc:={gc}"),
    ]


def check_realtime_applied(status: dict[str, str], cpu: int, gc: str) -> None:
    """What a node reports as in force: what was asked, or why it was refused."""
    problems = status.get("rt_problems", "")
    assert status.get("rt_gc") == gc, status
    if "policy fifo priority 5 refused" in problems:  # no root / CAP_SYS_NICE on this machine
        assert status["rt_policy"] == "other"
    else:
        assert (status["rt_policy"], status["rt_priority"]) == ("fifo", "5"), status
    if "CPU affinity" not in problems:
        assert status["rt_cpus"] == str(cpu), status
    assert status["rt_mlock"] == ("false" if "memory lock refused" in problems else "true")


def test_graph_is_as_documented(node_launcher, graph):
    start_bench_nodes(node_launcher, "lockstep")
    assert graph.wait_for_nodes(sorted(NODES), timeout=30), graph.node_names()
    bench = {name.rsplit("/", 1)[1] for name in NODES}

    def ours(infos):
        # Endpoints of the bench's nodes only: a process of an earlier test that was
        # killed stays in the DDS graph until its lease expires.
        return {
            i.node_name for i in infos if i.node_name in bench and i.node_namespace == "/tirebench"
        }

    for topic, (type_name, publishers, subscribers) in TOPICS.items():
        assert graph.wait_for(
            lambda t=topic, p=publishers, s=subscribers: (
                ours(graph.publishers(t)) == p and ours(graph.subscribers(t)) == s
            ),
            timeout=10,
        ), (topic, ours(graph.publishers(topic)), ours(graph.subscribers(topic)))
        assert graph.topic_types()[topic] == [type_name]
        for info in graph.publishers(topic):
            if topic.startswith(NS) and info.node_name in bench:
                # DDS discovery carries reliability and durability, not the history kind.
                assert info.qos_profile.reliability.name == "RELIABLE"
                assert info.qos_profile.durability.name == "VOLATILE"
    services = dict(graph.node.get_service_names_and_types())
    for name, type_name in SERVICES.items():
        assert services.get(name) == [type_name], name

    # The same, through the introspection command for machines without the ros2 CLI.
    # Each call discovers the graph from nothing (there is no daemon), and discovery
    # is eventually consistent: a participant can answer late, so a listing may be
    # incomplete and a second call complete (seen on a loaded machine). A few tries.
    tirebench = str(find_executable("tirebench_bringup", "tirebench"))
    env = dict(node_launcher.env)

    def graph_cli(*args: str) -> str:
        result = subprocess.run(
            [tirebench, "graph", *args], capture_output=True, text=True, env=env, timeout=60
        )
        assert result.returncode == 0, result.stderr
        return result.stdout

    for _attempt in range(4):
        listing = graph_cli("topics", "-v")
        if f"{NS}plant_state [tirebench_msgs/msg/PlantState]" in listing:
            break
    assert f"{NS}plant_state [tirebench_msgs/msg/PlantState]" in listing, listing
    assert "publisher: /tirebench/plant (reliable, volatile)" in listing
    for _attempt in range(4):
        nodes = set(graph_cli("nodes").split())
        if NODES <= nodes:
            break
    assert NODES <= nodes


def test_killing_the_controller_mid_run(graph, node_launcher, tmp_path):
    from tirebench_msgs.msg import PlantState
    from tirebench_node import topics

    states: list[PlantState] = []
    subscription = graph.node.create_subscription(
        PlantState, NS + topics.PLANT_STATE, states.append, topics.BENCH_QOS
    )
    tirebench = find_executable("tirebench_bringup", "tirebench")
    launch = node_launcher.run_command(
        "launch",
        [str(tirebench), "launch", "--maneuver", "ramp", "--run-dir", str(tmp_path / "run")],
    )
    assert graph.wait_for(lambda: len(states) > 300 or not launch.is_running(), timeout=120), (
        launch.log_text()
    )
    pid = int(re.search(r"started controller: .* \(pid (\d+)\)", launch.log_text()).group(1))
    killed_at = states[-1].step
    os.kill(pid, signal.SIGKILL)
    assert graph.wait_for(lambda: not launch.is_running(), timeout=30)
    graph.spin(0.2)
    graph.node.destroy_subscription(subscription)
    output = launch.log_text()
    assert launch.returncode == 4, output  # a node lost mid-run: the run is invalid
    assert "node 'controller' exited with status -9" in output
    assert "run INVALID:" in output and "node_died at step" in output
    assert "plant fail-safe: no command within its timeout, 0 V applied" in output
    # The first step the dead controller can leave unanswered is the last one seen
    # here; the state after it is the first that can carry the flag.
    after = [s for s in states if s.step > killed_at]
    timed_out = [s for s in after if s.command_timeout]
    assert timed_out, "the plant never reported a command timeout after the kill"
    assert all(s.applied_voltage == 0.0 for s in timed_out)
    assert timed_out[-1].timed_out_steps >= 1


def test_nodes_started_by_hand_in_real_time(node_launcher, graph, tmp_path):
    from diagnostic_msgs.msg import DiagnosticArray

    from tirebench_msgs.msg import PlantState
    from tirebench_node import topics

    # 200 Hz: the three nodes, the launcher and this test share two cores in CI, with
    # whatever else the machine runs; at 500 Hz a doubly loaded CI machine starved the
    # controller often enough to trip the fail-safe on 8 % of the steps.
    # With every real-time option (issue 18): plant and controller on separate cores where
    # there are two, the plant's gc manual, the controller's Python's own.
    period, last_step = 5e-3, 2_000  # the 10 s `constant` maneuver
    cores = sorted(os.sched_getaffinity(0))
    plant_cpu, controller_cpu = cores[0], cores[-1]
    start_bench_nodes(
        node_launcher,
        "realtime",
        period=period,
        extra={
            "plant_node": realtime_options(plant_cpu, "manual"),
            "controller_node": realtime_options(controller_cpu, "default"),
        },
    )
    assert graph.wait_for_nodes(sorted(NODES), timeout=30)
    states: list[PlantState] = []
    plant_status: dict[str, str] = {}
    controller_status: dict[str, str] = {}
    subscriptions = [
        graph.node.create_subscription(
            PlantState, NS + topics.PLANT_STATE, states.append, topics.BENCH_QOS
        ),
        graph.node.create_subscription(
            DiagnosticArray,
            "/diagnostics",
            lambda a: (
                [
                    plant_status.update({kv.key: kv.value for kv in s.values})
                    for s in a.status
                    if s.name == "tirebench: plant"
                ]
                + [
                    controller_status.update({kv.key: kv.value for kv in s.values})
                    for s in a.status
                    if s.name == "tirebench: controller"
                ]
            ),
            10,
        ),
    ]
    tirebench = find_executable("tirebench_bringup", "tirebench")
    launch = node_launcher.run_command(
        "attach",
        [
            str(tirebench),
            "launch",
            "--attach",
            "--mode",
            "realtime",
            "--maneuver",
            "constant",
            "--period",
            repr(period),
            "--run-dir",
            str(tmp_path / "run"),
            "--timeout",
            "120",
        ],
    )
    assert graph.wait_for(lambda: not launch.is_running(), timeout=150)
    for subscription in subscriptions:
        graph.node.destroy_subscription(subscription)
    output = launch.log_text()
    # Valid (exit 0) or invalid by the verdict's policy (exit 4), never a launch failure;
    # which one depends on the machine's load: the verdict must agree with the states below.
    assert launch.returncode in (0, 4), output
    # The plant ran on its wall-clock ticks (it records their lateness only in real time).
    assert plant_status.get("mode") == "realtime", plant_status
    assert int(plant_status["tick_lateness_samples"]) > 1000
    check_realtime_applied(plant_status, plant_cpu, "manual")
    check_realtime_applied(controller_status, controller_cpu, "default")
    assert int(plant_status["rt_gc_collections"]) > 0  # collected off the path, during the run
    assert controller_status["rt_gc_collections"] == "0"
    # A loop that ran 0.5 s of real-time CPU without blocking was moved to SCHED_OTHER (the
    # RLIMIT_RTTIME soft limit).  On a loaded CI machine it happens (a plant behind its ticks
    # does not block between them); the run is then invalid and its verdict names it.
    for status in (plant_status, controller_status):
        if status["rt_demoted"] != "false":
            assert status["rt_demoted"] == "true", status
            assert launch.returncode == 4 and "realtime_demoted at step ?" in output, output
    # The attached nodes go on after the maneuver: the run is steps 0..last_step.
    steps = {s.step: s for s in states if s.step <= last_step}
    assert sorted(steps) == list(range(last_step + 1)), "reliable KEEP_ALL: every state arrives"
    final = steps[last_step]
    # Every step the plant ran at 0 V for want of a fresh command is flagged and counted.
    flagged = [s for s in steps.values() if s.command_timeout]
    assert final.timed_out_steps == len(flagged)
    if flagged:  # any timed-out step makes the run invalid, and the summary says from which step
        assert launch.returncode == 4 and f"command_timeout at step {flagged[0].step}" in output, (
            output
        )
    elif launch.returncode == 4:  # late commands or deadline misses above the share
        assert re.search(
            r"run INVALID: .*(late_command|deadline_miss|command_timeout) at step", output
        ), output
    assert all(s.applied_voltage == 0.0 for s in flagged)
    # Whatever the jitter, the plant integrated exactly one period per tick with the
    # voltage it reports: the library's simulator fed the reported voltages retraces
    # every state.
    simulator = BenchSimulator(load_parameter_set("bench"))
    first = steps[0]
    simulator.reset(
        tire_speed=first.tire_speed, roller_speed=first.roller_speed, current=first.current
    )
    for step in range(1, last_step + 1):
        simulator.step(steps[step].applied_voltage, period)
        replayed = simulator.state
        assert np.allclose(
            [replayed.tire_speed, replayed.roller_speed, replayed.current],
            [steps[step].tire_speed, steps[step].roller_speed, steps[step].current],
            rtol=1e-12,
            atol=1e-12,
        ), step
    # Tracking at 8 m/s despite jitter (the plant holds each command one period).  It
    # is asserted for a run the verdict calls valid; when the controller was starved (a
    # loaded machine: 20 steps at 0 V, 1.0 %, gave a median error of 0.015 m/s here) the
    # roller dips with each 0 V stretch, which is the fail-safe working, asserted above,
    # not a tracking error.
    errors = np.abs([s.roller_surface_speed - 8.0 for s in steps.values()])
    if launch.returncode == 0:
        assert np.median(errors) < 0.01, np.median(errors)
        assert abs(final.current - 0.7512) < 0.05
    else:
        warnings.warn(
            f"real-time tracking not checked: the fail-safe ran {len(flagged)} of "
            f"{len(steps)} steps at 0 V (median error {np.median(errors):.3f} m/s)",
            stacklevel=1,  # the test itself is where the check was skipped
        )
