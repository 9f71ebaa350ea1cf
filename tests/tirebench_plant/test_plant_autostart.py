"""`autostart:=true` (issue 12): the plant starts once a controller is matched, and every step is
answered."""

from __future__ import annotations

import numpy as np
import pytest

from tirebench_bag import load_bag
from tirebench_bringup.node_process import find_executable
from tirebench_msgs.msg import PlantState
from tirebench_msgs.srv import SetEmergencyStop, StartManeuver
from tirebench_node import topics

pytestmark = pytest.mark.ros

NS = "/tirebench/"


def _start_controller_and_trajectory(node_launcher, graph) -> None:
    """Nodes started by hand: the controller, and the trajectory started at step 0 (it follows
    the plant's /clock), so the controller has a reference for every state."""
    # reference_wait 1 ms (its smallest sensible value; 0 is out of range): a state whose
    # reference was lost to discovery (nodes started by hand match in any order) is answered
    # at once with 0 V and an input fault, not after 0.4 s.
    node_launcher.run_node(
        "tirebench_control",
        "controller_node",
        "-p",
        "mode:=lockstep",
        "-p",
        "reference_wait:=0.001",
    )
    node_launcher.run_node(
        "tirebench_trajectory",
        "trajectory_node",
        "-p",
        "mode:=lockstep",
        "-p",
        "maneuver:=constant",
    )
    assert graph.wait_for_nodes(["/tirebench/controller", "/tirebench/trajectory"], timeout=30)
    assert graph.wait_for_endpoints(NS + "reference", publishers=1, subscribers=1, timeout=30)
    response = graph.call_service(
        StartManeuver,
        NS + "start",
        StartManeuver.Request(maneuver="constant", first_step=0),
        timeout=30,
    )
    assert response.success, response.message


def test_an_autostarted_plant_runs_with_a_controller_already_running(
    node_launcher, graph, tmp_path
):
    """…and `tirebench record` alone (no launcher) judges the run from what it recorded: an e-stop
    latched through the service at step 500 or later makes it invalid from the first latched
    state."""
    _start_controller_and_trajectory(node_launcher, graph)
    bag = tmp_path / "bag"
    recorder = node_launcher.run_command(
        "record", [str(find_executable("tirebench_bringup", "tirebench")), "record", "-o", str(bag)]
    )
    assert graph.wait_for_endpoints(NS + "plant_state", subscribers=2, timeout=30), (
        recorder.log_text()
    )
    states: dict[int, PlantState] = {}
    subscription = graph.node.create_subscription(
        PlantState,
        NS + topics.PLANT_STATE,
        lambda m: states.__setitem__(m.step, m),
        topics.BENCH_QOS,
    )
    plant = node_launcher.run_node(
        "tirebench_plant",
        "plant_node",
        "-p",
        "mode:=lockstep",
        "-p",
        "autostart:=true",
        "-p",
        "command_timeout:=2.0",
    )

    # By the newest step seen, not "step 500 seen": the plant starts when the controller is
    # matched, and this process's subscription may match it only after step 500 on a loaded
    # machine (it did once in CI: the wait then ran out while the plant was at step 27 000).
    def reached(step: int) -> bool:
        return max(states, default=-1) >= step or not plant.is_running()

    assert graph.wait_for(lambda: reached(500), timeout=60), plant.log_text()
    graph.call_service(
        SetEmergencyStop, NS + "emergency_stop", SetEmergencyStop.Request(engage=True)
    )
    assert graph.wait_for(lambda: reached(1000), timeout=60), plant.log_text()
    graph.node.destroy_subscription(subscription)
    assert "autostart: a controller is matched, starting" in plant.log_text()
    recorder.stop()  # SIGINT: the recorder closes the bag with its own verdict
    loaded = load_bag(bag)
    verdict = loaded.verdict
    recorded = loaded.topics[NS + "plant_state"]  # decoded in full by the bag loader
    # Every step from the recorder's first (state 0 may come twice: republished until answered).
    steps = [int(k) for k in np.unique(recorded["step"])]
    assert steps[: 1001 - steps[0]] == list(range(steps[0], 1001))
    # No step up to 1000 ran at 0 V for want of an answer (the counter is cumulative, so the
    # state of step 1000 speaks for the steps before the recorder matched the plant too).
    upto = recorded["step"] <= 1000
    assert not recorded["command_timeout"][upto].astype(bool).any()
    assert int(recorded["timed_out_steps"][recorded["step"] == 1000][0]) == 0
    latched = int(recorded["step"][recorded["emergency_stop_latched"].astype(bool)].min())
    assert latched >= 500
    assert verdict is not None and not verdict.valid and "recorder only" in verdict.source
    events = {e.cause: e for e in verdict.events}
    assert (
        "emergency_stop" in verdict.invalidating and events["emergency_stop"].first_step == latched
    )
    controller = loaded.topics[NS + "controller_state"]
    faults = controller["step"][controller["input_fault"].astype(bool)]
    assert verdict.first_invalid_step == min([latched, *[int(k) for k in faults]])
