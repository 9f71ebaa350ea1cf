"""A second process for the interface round-trip test (started by the test).

Echoes every tirebench message it receives on /roundtrip/<Type> back on
/roundtrip/<Type>/echo, and serves every tirebench service on
/roundtrip/<service>, answering with values derived from the request (its
fields as JSON in `message`, and the rules in `answer`) so the test can tell
that each request field crossed DDS intact.
"""

from __future__ import annotations

import json
import sys
from pathlib import Path

import rclpy
from rclpy.executors import ExternalShutdownException
from rclpy.node import Node

from tirebench_msgs import msg, srv

sys.path.insert(0, str(Path(__file__).resolve().parent.parent))
from interface_echo_support import QOS  # noqa: E402

MESSAGE_TYPES = (msg.PlantState, msg.Reference, msg.MotorCommand, msg.ControllerState)
SERVICE_TYPES = (srv.ResetBench, srv.SetEmergencyStop, srv.StartManeuver, srv.ResetController)


def fields_as_json(message) -> str:
    values = {}
    for name in message.get_fields_and_field_types():
        value = getattr(message, name)
        values[name] = value if isinstance(value, (bool, int, float, str)) else repr(value)
    return json.dumps(values, sort_keys=True)


def answer(service_type, request):
    response = service_type.Response()
    response.success = True
    response.message = fields_as_json(request)
    if service_type is srv.SetEmergencyStop:
        response.latched = not request.engage  # deliberately not a copy
    elif service_type is srv.StartManeuver:
        response.duration = 0.5 * request.first_step
        response.last_step = request.first_step + 1
    return response


class InterfaceEcho(Node):
    def __init__(self) -> None:
        super().__init__("interface_echo")
        self._keep = []
        for message_type in MESSAGE_TYPES:
            name = message_type.__name__
            publisher = self.create_publisher(message_type, f"/roundtrip/{name}/echo", QOS)
            self._keep.append(
                self.create_subscription(message_type, f"/roundtrip/{name}", publisher.publish, QOS)
            )
        for service_type in SERVICE_TYPES:
            self._keep.append(
                self.create_service(
                    service_type,
                    f"/roundtrip/{service_type.__name__}",
                    lambda request, response, t=service_type: answer(t, request),
                )
            )


def main() -> None:
    rclpy.init()
    node = InterfaceEcho()
    try:
        rclpy.spin(node)
    except (KeyboardInterrupt, ExternalShutdownException):
        pass
    finally:
        node.destroy_node()
        rclpy.try_shutdown()


if __name__ == "__main__":
    main()
