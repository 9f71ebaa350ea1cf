"""Every tirebench message and service crosses DDS between two processes intact."""

from __future__ import annotations

import json
import sys
from pathlib import Path

import pytest

pytest.importorskip("rclpy")

from interface_echo_support import QOS, filled_message  # noqa: E402

from tirebench_msgs import msg, srv  # noqa: E402

ECHO_SCRIPT = Path(__file__).with_name("interface_echo.py")
pytestmark = pytest.mark.ros


@pytest.fixture
def echo_process(node_launcher, graph):
    process = node_launcher.run_command("interface_echo", [sys.executable, str(ECHO_SCRIPT)])
    assert graph.wait_for_nodes(["/interface_echo"], timeout=20), process.log_text()
    return process


@pytest.mark.parametrize(
    "message_type",
    [msg.PlantState, msg.Reference, msg.MotorCommand, msg.ControllerState],
    ids=lambda t: t.__name__,
)
def test_message_round_trip(echo_process, graph, message_type):
    name = message_type.__name__
    sent = filled_message(message_type, seed=len(name))
    publisher = graph.node.create_publisher(message_type, f"/roundtrip/{name}", QOS)
    assert graph.wait_for_endpoints(f"/roundtrip/{name}", subscribers=1, timeout=10)
    assert graph.wait_for_endpoints(f"/roundtrip/{name}/echo", publishers=1, timeout=10)
    publisher.publish(sent)
    received = graph.collect(f"/roundtrip/{name}/echo", message_type, 1, timeout=10, qos=QOS)
    assert received, f"no echo of {name} came back"
    assert received[0] == sent
    # The comparison above is the generated __eq__; check it is not vacuous.
    assert received[0] != message_type()


@pytest.mark.parametrize(
    "service_type",
    [srv.ResetBench, srv.SetEmergencyStop, srv.StartManeuver, srv.ResetController],
    ids=lambda t: t.__name__,
)
def test_service_round_trip(echo_process, graph, service_type):
    client = graph.node.create_client(service_type, f"/roundtrip/{service_type.__name__}")
    assert graph.wait_for(lambda: client.service_is_ready(), timeout=10)
    request = filled_message(service_type.Request, seed=7)
    future = client.call_async(request)
    assert graph.wait_for(future.done, timeout=10)
    response = future.result()
    assert response.success is True
    echoed = json.loads(response.message)
    for field in request.get_fields_and_field_types():
        assert echoed[field] == getattr(request, field), field
    if service_type is srv.SetEmergencyStop:
        assert response.latched == (not request.engage)
    if service_type is srv.StartManeuver:
        assert response.duration == pytest.approx(0.5 * request.first_step)
        assert response.last_step == request.first_step + 1
