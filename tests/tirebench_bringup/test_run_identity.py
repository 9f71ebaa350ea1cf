"""One bench per domain (issue 13): run identity, a second command source, nodes that die with
their launcher."""

from __future__ import annotations

import json
import os
import re
import signal
import sys
import time
from pathlib import Path

import pytest

from tirebench_bringup.node_process import find_executable, wait_until

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))
from launch_support import (  # noqa: E402
    alive,
    busy_loop,
    descendants,
    launch_and_collect,
    started_pids,
)

pytestmark = pytest.mark.ros

ROGUE = Path(__file__).resolve().parent / "rogue_commander.py"
SHORT_RUN = ("--maneuver", "constant", "--period", "0.01")  # 1 000 steps
FLOOD_RATE = 5000.0  # foreign MotorCommands a second (issue 29) ...
FLOODERS = 2  # ... from this many processes
FLOOD_RUN = ("--maneuver", "constant", "--period", "0.02")  # 501 steps
FAKE_ROS2 = '''#!{python}
"""`ros2 run PKG EXE ARGS` as the ros2 CLI does it: the executable as a child, waited for."""
import subprocess, sys
from tirebench_bringup.node_process import find_executable
assert sys.argv[1] == "run", sys.argv
child = subprocess.Popen([str(find_executable(sys.argv[2], sys.argv[3])), *sys.argv[4:]])
sys.exit(child.wait())
'''


def launch_process(node_launcher, tmp_path: Path, name: str, *args: str, env=None):
    tirebench = find_executable("tirebench_bringup", "tirebench")
    command = [str(tirebench), "launch", *args, "--run-dir", str(tmp_path / name)]
    return node_launcher.run_command(name, command, env=env)


def kill_launcher_and_check_nodes(graph, launch, nodes: set[str], children: bool = False) -> None:
    """SIGKILL the launcher mid-run, a busy loop beside it; within 2 s every process it started
    (and their children) is gone."""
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
    with busy_loop():  # a core taken by something else while the nodes stop
        os.kill(launch.process.pid, signal.SIGKILL)
        killed = time.monotonic()
        gone = wait_until(lambda: not any(alive(pid) for pid in tree), timeout=2.0, interval=0.02)
        took = time.monotonic() - killed
    graph.node.destroy_subscription(subscription)
    assert gone, f"alive 2 s after the launcher's SIGKILL: {[p for p in tree if alive(p)]}"
    print(f"every node gone {took:.2f} s after the launcher's SIGKILL")


def test_second_launch_refuses_and_nodes_die_with_a_killed_launcher(node_launcher, graph, tmp_path):
    """A second launch while the first runs exits 2 naming it and disturbs nothing; the first's
    nodes are gone within 2 s of its launcher's SIGKILL (the recorder with its bag closed)."""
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
    # This host's claims: refused as soon as it claimed, before it joined the graph, naming the
    # run that holds the namespace (past its last check: running).
    assert (
        f"another tirebench run holds /tirebench on ROS_DOMAIN_ID={os.environ['ROS_DOMAIN_ID']}: "
        f"run {run_id} (running; launcher pid {first.process.pid} on host "
    ) in refusal, refusal
    assert "started plant" not in refusal, refusal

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


def rogue_figures(rogue) -> dict:
    """The last ``rogue: {json}`` line a rogue_commander printed (what it sent, how fast)."""
    lines = [line for line in rogue.log_text().splitlines() if line.startswith("rogue: ")]
    assert lines, rogue.log_text()
    return json.loads(lines[-1][len("rogue: ") :])


def test_a_flood_and_a_copycat_change_nothing_and_make_the_run_invalid(
    node_launcher, graph, tmp_path
):
    """Issue 29.  A flood of 5 000 foreign commands a second (the run's step and token, another
    run; two flooders of 2 500/s, so that the machine's load starves neither) and a copycat
    answering every state with +1e9 V, echoing its run and token without the run's key: every
    step runs at the controller's command (none times out, no node is taken for dead), the
    copycat's is applied on no step, and the verdict counts both and says whose commands were
    applied (exit 4)."""
    floods = [
        node_launcher.run_command(
            f"rogue_flood_{n}",
            [sys.executable, str(ROGUE), "flood", "--rate", str(FLOOD_RATE / FLOODERS)],
        )
        for n in range(FLOODERS)
    ]
    copycat = node_launcher.run_command("rogue_echo", [sys.executable, str(ROGUE), "echo"])
    rogues = [*floods, copycat]
    assert graph.wait_for_endpoints("/tirebench/motor_command", publishers=len(rogues), timeout=30)
    run = launch_and_collect(
        graph, node_launcher, tmp_path / "run", *FLOOD_RUN, timeout=300, commands=False
    )
    assert all(rogue.is_running() for rogue in rogues), [r.log_text()[-2000:] for r in rogues]
    for rogue in rogues:
        rogue.stop()
    match = re.search(r"run finished: (\d+) steps in ([\d.]+) s", run.output)
    assert match, run.output
    steps, seconds = int(match.group(1)), float(match.group(2))
    last_step = steps - 1
    assert sorted(run.plant_states)[:steps] == list(range(steps))
    final = run.plant_states[last_step]
    # Every step answered in time by the controller, none by anyone else.
    assert final.timed_out_steps == 0, final
    assert "node_died" not in run.output and "published no state" not in run.output
    for k in range(last_step):
        report, state = run.controller_states[k], run.plant_states[k + 1]
        assert state.applied_voltage == max(-24.0, min(24.0, report.voltage)), k
    # The flood came at its rate all through the run, and the plant took every command of it.
    sent = [rogue_figures(flood) for flood in floods]
    assert sum(s["rate"] for s in sent) > 0.9 * FLOOD_RATE, sent
    assert final.foreign_commands > 0.8 * FLOOD_RATE * seconds, (final, seconds)
    assert final.unauthenticated_commands > steps / 2 and final.duplicate_commands == 0, final
    assert any(s.command_conflict for s in run.plant_states.values())
    # The verdict: invalid, both sources named, and whose commands were applied.
    assert run.exit_code == 4, run.output
    assert "unauthenticated_command" in run.output and "foreign_command" in run.output
    assert "applied: only the run's controller's commands (command key, blake2b-64)" in run.output
    assert "is invalid: a second command source" in run.output
    assert "every step ran at the run's controller's command" in run.output
    assert "/rogue_commander" in run.output
    print(
        f"flood {final.foreign_commands / seconds:.0f}/s over {seconds:.2f} s of run "
        f"({steps / seconds:.0f} steps/s): {final.foreign_commands} foreign and "
        f"{final.unauthenticated_commands} copycat commands rejected, "
        f"{final.timed_out_steps} steps timed out"
    )
