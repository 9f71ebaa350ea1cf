"""A node on its launcher's host stops when the launcher's process ends, even while a heartbeat
of its run goes on; only a node on another host lives on the heartbeat alone.

The plant is started by a shell that stands for the launcher (it passes its own pid as
``lifeline_pid``, as ``tirebench launch`` does); the heartbeat is the launcher's own
(:class:`tirebench_bringup.run_guard.Heartbeat`), sent from this test process.
"""

from __future__ import annotations

import os
import signal
import sys
import time
from pathlib import Path

import pytest

from tirebench_bringup.node_process import node_command, wait_until
from tirebench_bringup.run_guard import Heartbeat, run_hex

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))
from launch_support import alive, descendants  # noqa: E402

RUN_ID = 0x28_28_28_28_28_28_28_28


def test_the_launcher_gives_its_pid_to_the_nodes_on_its_host_only(tmp_path):
    """Local nodes watch the launcher's process; a node on another host (``--host``) cannot, and
    lives on the heartbeat alone (with its strict ``lifeline_timeout``)."""
    from tirebench_bringup import launcher
    from tirebench_bringup.launch_config import CONTROLLER, PLANT

    args = ["--host", "controller=h", "--host-prefix", "h=ip netns exec h"]
    config = launcher.config_from_args(
        launcher.build_parser().parse_args([*args, "--discovery-range", "subnet"])
    )
    launch = launcher.Launch(config)
    here = launch.node_arguments(PLANT, tmp_path / "unused.yaml")
    there = launch.node_arguments(CONTROLLER, tmp_path / "unused.yaml")
    assert f"lifeline_pid:={os.getpid()}" in here
    assert f"lifeline:='{run_hex(launch.run_id)}'" in there
    assert not [word for word in there if word.startswith("lifeline_pid")]


def plant_status(graph, wanted, timeout: float) -> dict[str, str]:
    """The plant's /diagnostics values, once ``wanted(values)`` holds (or ``timeout`` passes)."""
    from diagnostic_msgs.msg import DiagnosticArray
    from rclpy.qos import QoSProfile, ReliabilityPolicy

    values: dict[str, str] = {}

    def on_array(array) -> None:
        for status in array.status:
            if status.name == "tirebench: plant":
                values.update({kv.key: kv.value for kv in status.values})

    subscription = graph.node.create_subscription(
        DiagnosticArray,
        "/diagnostics",
        on_array,
        QoSProfile(depth=20, reliability=ReliabilityPolicy.BEST_EFFORT),
    )
    try:
        graph.wait_for(lambda: bool(values) and wanted(values), timeout=timeout)
    finally:
        graph.node.destroy_subscription(subscription)
    return values


@pytest.mark.ros
def test_a_local_node_stops_with_its_sigkilled_launcher_while_the_heartbeat_goes_on(
    node_launcher, graph
):
    heartbeat = Heartbeat(graph.node, RUN_ID)
    try:
        plant = node_command(
            "tirebench_plant",
            "plant_node",
            ["-p", f"lifeline:='{run_hex(RUN_ID)}'"],
            env=node_launcher.env,
        )
        launcher = node_launcher.run_command(
            "launcher", ["sh", "-c", '"$@" -p "lifeline_pid:=$$" & wait', "sh", *plant]
        )
        status = plant_status(graph, lambda v: int(v.get("lifeline_heartbeats", 0)) > 0, 60)
        assert status.get("lifeline_watch") == "process+heartbeat", launcher.log_text()
        (node,) = descendants(launcher.process.pid) - {launcher.process.pid}
        os.kill(launcher.process.pid, signal.SIGKILL)
        killed = time.monotonic()
        gone = wait_until(lambda: not alive(node), timeout=2.0, interval=0.01)
        took = time.monotonic() - killed
        assert gone, f"the plant is alive 2 s after its launcher's SIGKILL:\n{launcher.log_text()}"
        print(f"plant gone {took:.2f} s after its launcher's SIGKILL, heartbeat going on")
        assert (
            f"lifeline of launcher run {run_hex(RUN_ID)} lost (its process "
            f"{launcher.process.pid} ended): stopping"
        ) in launcher.log_text()
    finally:
        heartbeat.stop()
