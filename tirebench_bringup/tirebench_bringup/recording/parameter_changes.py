"""The runtime parameter changes of a run, as the bag lists them: ``step K: NODE NAME = VALUE``.

The nodes announce every accepted change on ``parameter_changes``
(``rcl_interfaces/ParameterEvent``, stamped in bench time); the recorder keeps
those messages and the bench's step grid — (step, bench time) of the first and
the newest ``PlantState`` — and, when it closes the bag, places each change on
the step its stamp stands for (:meth:`ParameterChangeLog.lines`).
"""

from __future__ import annotations

from rcl_interfaces.msg import ParameterEvent
from rclpy.parameter import parameter_value_to_python
from rclpy.serialization import deserialize_message

#: MCAP metadata record listing the accepted runtime parameter changes (``changes``: a YAML list).
PARAMETER_CHANGES_RECORD = "tirebench_parameter_changes"

#: (step, bench time [ns]) of one PlantState; the step is None for a state without one.
GridPoint = tuple[int | None, int]


class ParameterChangeLog:
    """The announced changes (serialized ParameterEvents) and the bench's step grid."""

    def __init__(self) -> None:
        self.changes: list[bytes] = []
        self.first: GridPoint | None = None
        self.newest: GridPoint | None = None

    def add(self, data: bytes) -> None:
        """One serialized ParameterEvent of ``parameter_changes``."""
        self.changes.append(data)

    def note_state(self, point: GridPoint) -> None:
        """One PlantState's (step, bench time): the grid's first and newest point."""
        if self.first is None:
            self.first = point
        self.newest = point

    def lines(self) -> list[str]:
        """``step K: NODE NAME = VALUE`` for every change announced on parameter_changes."""
        first, last = self.first, self.newest
        lines = []
        for data in self.changes:
            event = deserialize_message(bytes(data), ParameterEvent)
            stamp = event.stamp.sec * 1_000_000_000 + event.stamp.nanosec
            # A state without a step field reads as step None: no grid to place the change on.
            first_step = None if first is None else first[0]
            last_step = None if last is None else last[0]
            if (
                first is not None
                and last is not None
                and first_step is not None
                and last_step is not None
                and last_step != first_step
            ):
                period = (last[1] - first[1]) / (last_step - first_step)
                where = f"step {first_step + round((stamp - first[1]) / period)}"
            else:
                where = f"t = {stamp * 1e-9:.9g} s"
            for parameter in event.changed_parameters:
                value = parameter_value_to_python(parameter.value)
                lines.append(f"{where}: {event.node} {parameter.name} = {value!r}")
        return lines
