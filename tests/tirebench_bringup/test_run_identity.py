"""One bench per domain (issue 13): run identity, a second command source, nodes that die with
their launcher."""

from __future__ import annotations

import os
import re
import signal
import sys
import time
from pathlib import Path

import pytest

from tirebench_bringup.node_process import find_executable, wait_until

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))
from launch_support import alive, descendants, launch_and_collect  # noqa: E402

pytestmark = pytest.mark.ros

ROGUE = Path(__file__).resolve().parent / "rogue_commander.py"
SHORT_RUN = ("--maneuver", "constant", "--period", "0.01")  # 1 000 steps
FAKE_ROS2 = '''#!{python}
"""`ros2 run PKG EXE ARGS` as the ros2 CLI does it: the executable as a child, waited for."""
import subprocess, sys
from tirebench_bringup.node_process import find_executable
assert sys.argv[1] == "run", sys.argv
child = subprocess.Popen([str(find_executable(sys.argv[2], sys.argv[3])), *sys.argv[4:]])
sys.exit(child.wait())
'''


def started_pids(log: str) -> dict[str, int]:
    return {name: int(pid) for name, pid in re.findall(r"started (\w+): .* \(pid (\d+)\)", log)}


def launch_process(node_launcher, tmp_path: Path, name: str, *args: str, env=None):
    tirebench = find_executable("tirebench_bringup", "tirebench")
    command = [str(tirebench), "launch", *args, "--run-dir", str(tmp_path / name)]
    return node_launcher.run_command(name, command, env=env)


def kill_launcher_and_check_nodes(graph, launch, nodes: set[str], children: bool = False) -> None:
    """SIGKILL the launcher mid-run; within 2 s every process it started (and their children) is
    gone."""
    from tirebench_msgs.msg import PlantState
    from tirebench_node import topics

    states: list = []
    subscription = graph.node.create_subscription(
        PlantState, "/tirebench/" + topics.PLANT_STATE, states.append, topics.BENCH_QOS
    )
    assert graph.wait_for(lambda: len(states) > 200 or not launch.is_running(), timeout=120), (
        launch.log_text()
    )
    assert launch.is_running(), launch.log_text()
    pids = started_pids(launch.log_text())
    assert set(pids) == nodes, launch.log_text()
    tree = set().union(*(descendants(pid) for pid in pids.values()))
    assert all(alive(pid) for pid in tree)
    assert len(tree) == len(nodes) * (2 if children else 1), (
        tree
    )  # `ros2 run`: the node is its child
    os.kill(launch.process.pid, signal.SIGKILL)
    killed = time.monotonic()
    gone = wait_until(lambda: not any(alive(pid) for pid in tree), timeout=2.0, interval=0.05)
    took = time.monotonic() - killed
    graph.node.destroy_subscription(subscription)
    assert gone, f"alive 2 s after the launcher's SIGKILL: {[p for p in tree if alive(p)]}"
    print(f"every node gone {took:.2f} s after the launcher's SIGKILL")


def test_second_launch_refuses_and_nodes_die_with_a_killed_launcher(node_launcher, graph, tmp_path):
    first = launch_process(
        node_launcher, tmp_path, "first", "--maneuver", "ramp", "--record", str(tmp_path / "bag")
    )
    assert wait_until(lambda: "graph is up" in first.log_text() or not first.is_running(), 120), (
        first.log_text()
    )
    run_id = re.search(r"\[launch\] run ([0-9a-f]{16})", first.log_text()).group(1)

    second = launch_process(node_launcher, tmp_path, "second", "--maneuver", "constant")
    assert second.wait(timeout=60) == 2, second.log_text()
    refusal = second.log_text()
    assert f"another tirebench run is on ROS_DOMAIN_ID={os.environ['ROS_DOMAIN_ID']}" in refusal
    assert f"run {run_id}" in refusal, refusal
    if "started plant" in refusal:
        # Heard only after it had started its own nodes (the first run's heartbeat can take longer
        # than the 1.5 s pre-check to reach a new participant on a busy machine): it refused at its
        # second check, before any reset, and stopped every node it had started.
        assert "bench reset for run" not in refusal and "' started:" not in refusal, refusal
        assert re.search(
            r"stopped: plant \(-?\d+\), trajectory \(-?\d+\), controller \(-?\d+\)", refusal
        ), refusal
    # Its nodes are named as they are heard (each reports once a second; a busy plant's
    # diagnostics can come later than the others'): at least one of them.
    assert re.search(rf"node /tirebench/\w+ \(lifeline of run {run_id}", refusal), refusal

    kill_launcher_and_check_nodes(graph, first, {"plant", "trajectory", "controller", "recorder"})
    logs = (tmp_path / "first" / "logs" / "plant.log").read_text()
    assert f"lifeline of launcher run {run_id} lost" in logs
    # The recorder closed its bag on the way out, with the run's identity in it.
    from tirebench_bag import load_bag

    bag = load_bag(tmp_path / "bag")
    assert bag.complete and bag.info.custom_data["tirebench.closed_by"] == "lifeline lost"
    assert bag.info.custom_data["tirebench.run_id"] == run_id
    assert bag.counts.topics["/tirebench/plant_state"].missed == 0


def test_nodes_started_through_ros2_run_die_with_a_killed_launcher(node_launcher, graph, tmp_path):
    bin_dir = tmp_path / "bin"
    bin_dir.mkdir()
    (bin_dir / "ros2").write_text(FAKE_ROS2.format(python=sys.executable))
    (bin_dir / "ros2").chmod(0o755)
    env = dict(node_launcher.env, PATH=f"{bin_dir}:{os.environ['PATH']}")
    launch = launch_process(node_launcher, tmp_path, "launch", "--maneuver", "ramp", env=env)
    kill_launcher_and_check_nodes(
        graph, launch, {"plant", "trajectory", "controller"}, children=True
    )
    assert f"started plant: {bin_dir / 'ros2'} run tirebench_plant" in launch.log_text()


def test_second_command_sources_change_nothing_and_make_the_run_invalid(
    node_launcher, graph, tmp_path
):
    """Two rogues answer every state with ±1e9 V: one under another run's identity (−1e9 V),
    one echoing this run's (+1e9 V).  The foreign one never reaches the armature; the echoing
    one wins some steps but never a second command for one step; the run is invalid (exit 4)."""
    rogues = [
        node_launcher.run_command(f"rogue_{mode}", [sys.executable, str(ROGUE), mode])
        for mode in ("foreign", "echo")
    ]
    assert graph.wait_for_endpoints("/tirebench/motor_command", publishers=2, timeout=30)
    run = launch_and_collect(graph, node_launcher, tmp_path / "run", *SHORT_RUN, timeout=300)
    assert all(rogue.is_running() for rogue in rogues)
    final = run.plant_states[max(run.plant_states)]
    assert final.foreign_commands > 500 and final.duplicate_commands > 250, final
    assert any(s.command_conflict for s in run.plant_states.values())
    assert run.exit_code == 4, run.output
    assert "is invalid: a second command source" in run.output
    assert "/rogue_commander" in run.output
    assert len(run.controller_states) >= 1000
    # One command per step: each step ran at exactly one of this run's answers, the
    # controller's or the echoing rogue's (+1e9 V clipped to +24 V); never the foreign −24 V.
    rogue_won = 0
    for k, report in run.controller_states.items():
        state = run.plant_states.get(k + 1)
        if state is None or state.command_timeout:
            continue
        assert state.applied_voltage in (report.voltage, 24.0), (k, state.applied_voltage)
        rogue_won += state.applied_voltage == 24.0 != report.voltage
    print(
        f"the echoing rogue's answer was applied on {rogue_won} of {len(run.controller_states)} "
        "steps"
    )
