"""`autostart:=true` (issue 12): the plant starts once a controller is matched, and every step is answered."""

from __future__ import annotations

import pytest

pytestmark = pytest.mark.ros

NS = "/tirebench/"


def test_an_autostarted_plant_runs_with_a_controller_already_running(node_launcher, graph):
    from tirebench_msgs.msg import PlantState
    from tirebench_plant import topics

    from tirebench_msgs.srv import StartManeuver

    # Nodes started by hand: the controller, and the trajectory started at step 0 (it follows
    # the plant's /clock), so the controller has a reference for every state.
    node_launcher.run_node("tirebench_control", "controller_node", "-p", "mode:=lockstep")
    node_launcher.run_node("tirebench_trajectory", "trajectory_node", "-p", "mode:=lockstep",
                           "-p", "maneuver:=constant")
    assert graph.wait_for_nodes(["/tirebench/controller", "/tirebench/trajectory"], timeout=30)
    response = graph.call_service(StartManeuver, NS + "start", StartManeuver.Request(maneuver="constant",
                                                                                   first_step=0), timeout=30)
    assert response.success, response.message
    states: dict[int, PlantState] = {}
    subscription = graph.node.create_subscription(
        PlantState, NS + topics.PLANT_STATE, lambda m: states.__setitem__(m.step, m), topics.BENCH_QOS)
    plant = node_launcher.run_node("tirebench_plant", "plant_node", "-p", "mode:=lockstep",
                                   "-p", "autostart:=true", "-p", "command_timeout:=2.0")
    assert graph.wait_for(lambda: 1000 in states or not plant.is_running(), timeout=60), plant.log_text()
    graph.node.destroy_subscription(subscription)
    assert "autostart: a controller is matched, starting" in plant.log_text()
    # Every step up to 1000 reached this process, and none ran at 0 V for want of an answer.
    assert set(range(1001)) <= set(states)
    assert not any(states[k].command_timeout for k in range(1001))
    assert states[1000].timed_out_steps == 0
