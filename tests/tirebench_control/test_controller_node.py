"""The controller node answers bad inputs with 0 V and a diagnostic, over DDS."""

from __future__ import annotations

import math

import pytest
from diagnostic_msgs.msg import DiagnosticArray

from tirebench_model.parameters import load_parameter_set
from tirebench_msgs.msg import ControllerState, MotorCommand, PlantState, Reference
from tirebench_node import topics
from tirebench_trajectory.maneuver_presets import load_maneuver

pytestmark = pytest.mark.ros

NS = "/tirebench/"


@pytest.fixture
def controller(node_launcher, graph):

    node_launcher.run_node("tirebench_control", "controller_node", "-p", "reference_wait:=0.05")
    assert graph.wait_for_endpoints(NS + topics.MOTOR_COMMAND, publishers=1, timeout=30)
    return graph


def exchange(graph, states, references=()):
    """Publish references then states; return the commands and controller states received."""

    commands, reports = [], []
    subs = [
        graph.node.create_subscription(
            MotorCommand, NS + topics.MOTOR_COMMAND, commands.append, topics.BENCH_QOS
        ),
        graph.node.create_subscription(
            ControllerState, NS + topics.CONTROLLER_STATE, reports.append, topics.BENCH_QOS
        ),
    ]
    ref_pub = graph.node.create_publisher(Reference, NS + topics.REFERENCE, topics.BENCH_QOS)
    state_pub = graph.node.create_publisher(PlantState, NS + topics.PLANT_STATE, topics.BENCH_QOS)
    assert graph.wait_for_endpoints(NS + topics.PLANT_STATE, subscribers=1, timeout=10)
    assert graph.wait_for_endpoints(NS + topics.REFERENCE, subscribers=1, timeout=10)
    graph.spin(0.5)  # let the controller's publishers match this process's subscriptions
    for reference in references:
        ref_pub.publish(reference)
    graph.spin(0.2)
    for state in states:
        state_pub.publish(state)
        graph.spin(0.05)
    graph.wait_for(lambda: len(commands) >= len(states), timeout=5)
    for sub in subs:
        graph.node.destroy_subscription(sub)
    return commands, reports


def steady_reference(step: int):
    """The `bench` ramp's reference of one step, from the library."""

    params = load_parameter_set("bench")
    sample = load_maneuver("ramp", params).trajectory(params).sample_step(step, 1e-3)
    message = Reference(step=step, feasible=True)
    for name in Reference.get_fields_and_field_types():
        if hasattr(sample, name) and name != "step":
            setattr(message, name, float(getattr(sample, name)[0]))
    message.header.stamp.nanosec = step * 1_000_000
    return message, sample


def plant_state(step: int, tire_speed: float, roller_speed: float, current: float):

    state = PlantState(step=step, tire_speed=tire_speed, roller_speed=roller_speed, current=current)
    state.header.stamp.nanosec = step * 1_000_000
    return state


def test_valid_input_gets_a_command_then_bad_inputs_get_zero_volts(controller):
    references, samples = zip(*(steady_reference(k) for k in range(5)), strict=True)
    good = plant_state(
        0,
        float(samples[0].tire_speed[0]),
        float(samples[0].roller_speed[0]),
        float(samples[0].current[0]) + 0.05,
    )
    nan_state = plant_state(1, math.nan, 10.0, 0.5)
    out_of_order = plant_state(0, good.tire_speed, good.roller_speed, good.current)
    no_reference = plant_state(7, good.tire_speed, good.roller_speed, good.current)
    commands, reports = exchange(
        controller, [good, nan_state, out_of_order, no_reference], references
    )
    by_step = [(c.step, c.voltage) for c in commands]
    assert len(commands) == 4, by_step
    assert (
        commands[0].step == 0 and commands[0].voltage != 0.0 and math.isfinite(commands[0].voltage)
    )
    assert not reports[0].input_fault
    # The controller states need not all have arrived when the commands have (exchange waits for
    # the commands only), so the zip stops at the shorter.
    for command, report in zip(commands[1:], reports[1:], strict=False):
        assert command.voltage == 0.0, by_step
        assert report.input_fault
    assert [c.step for c in commands] == [0, 1, 0, 7]


def test_diagnostics_report_input_faults(controller):

    exchange(controller, [plant_state(3, math.inf, 1.0, 0.0)])
    arrays = controller.collect(
        "/diagnostics",
        DiagnosticArray,
        5,
        timeout=5,
        until=lambda a: any("input faults" in s.message for s in a.status),
    )
    messages = [s.message for a in arrays for s in a.status if s.name == "tirebench: controller"]
    assert any("1 input faults" in m and "non-finite state" in m for m in messages), messages
