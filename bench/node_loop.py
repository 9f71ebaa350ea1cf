"""A real PlantNode and ControllerNode closed by hand in one process (bench helper).

Shared by ``node_step_fingerprint.py`` and ``profile_step.py``: the ``ramp`` references of
the ``bench`` set at 1 ms, both nodes reset to its steady start, and the takes the nodes make
themselves (the raw bytes read by layout where the tree has ``tirebench_node.layout_take``,
else rclpy's full deserialisation), so a tree before and after a change of them compares.
Call after ``node_runtime.init`` (or ``rclpy.init``).
"""

from __future__ import annotations

from typing import Any


class NodeLoop:
    """The two nodes, the ramp's reference columns and the nodes' own readers of a sample."""

    def __init__(self, run_id: int) -> None:
        from tirebench_control.comparison import reference_samples
        from tirebench_control.controller_node import ControllerNode
        from tirebench_control.signals import REFERENCE_FIELDS
        from tirebench_msgs.msg import Reference
        from tirebench_plant.plant_node import PlantNode

        self.run_id = run_id
        self.plant, self.controller = PlantNode(), ControllerNode()
        # The nodes' own way of reading a taken sample where they have one, else the full one.
        self._read_state = getattr(self.controller, "state_reader", None)
        self._read_command = getattr(self.plant, "command_reader", None)
        reference = reference_samples("bench", "", "ramp", "plant", 1e-3)
        self._fields = [f for f in REFERENCE_FIELDS if f in Reference.get_fields_and_field_types()]
        self._columns = {f: getattr(reference, f).tolist() for f in self._fields}
        self.times: list[float] = reference.time.tolist()

    @property
    def layout_take(self) -> bool:
        return self._read_state is not None

    def reset(self) -> None:
        """Both nodes at the ramp's steady start, step 0, this loop's run."""
        first = {f: self._columns[f][0] for f in ("tire_speed", "roller_speed", "current")}
        self.plant._reset_to(
            first["tire_speed"], first["roller_speed"], first["current"],
            steady=True, step=0, time_=0.0, run_id=self.run_id,
        )  # fmt: skip
        self.controller._reset("steady")

    def reference(self, k: int) -> Any:
        """Reference k of the ramp, as the trajectory node publishes it."""
        from tirebench_msgs.msg import Reference
        from tirebench_node.stamps import stamp_from_seconds

        message = Reference(
            step=k, run_id=self.run_id, **{f: self._columns[f][k] for f in self._fields}
        )
        message.header.stamp = stamp_from_seconds(self.times[k])
        return message

    def read_state(self, raw: bytes, message_type: Any) -> Any:
        """A serialised PlantState as the controller reads it."""
        return self._read(raw, message_type, self._read_state)

    def read_command(self, raw: bytes, message_type: Any) -> Any:
        """A serialised MotorCommand as the plant reads it."""
        return self._read(raw, message_type, self._read_command)

    @staticmethod
    def _read(raw: bytes, message_type: Any, reader: Any) -> Any:
        from rclpy.serialization import deserialize_message

        return reader.read(raw) if reader else deserialize_message(raw, message_type)

    def destroy(self) -> None:
        self.plant.destroy_node()
        self.controller.destroy_node()
