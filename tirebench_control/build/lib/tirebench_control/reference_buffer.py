"""The references the controller node has received, by step, and the one a state is answered with.

The trajectory publishes ahead of the plant, so the node keeps what has come
(at most :data:`CAPACITY` steps) and, for each plant state, picks its reference:

``lockstep``
    the reference of the state's own step, if it has come;
``realtime``
    reference k is stamped k·T, so the samples around the state's time t are those
    of steps ⌊t/T⌋ and ⌊t/T⌋ + 1, interpolated at t; without both, the newest sample
    at or before ⌊t/T⌋ (the input guard then judges its age).

Each reference's run (``run_id``) is kept beside it, so a state is never answered
with another run's reference.  No ROS here: the node hands in what it took.
"""

from __future__ import annotations

import math
from collections import OrderedDict

from tirebench_control.signals import ReferencePoint, interpolate_reference

#: The most references kept (the oldest go first).
CAPACITY = 4096


class ReferenceBuffer:
    """References by step, in the order they came, each with its run."""

    def __init__(self) -> None:
        self.points: OrderedDict[int, ReferencePoint] = OrderedDict()
        self.runs: dict[int, int] = {}  # step -> run_id of its reference

    def __contains__(self, step: int) -> bool:
        return step in self.points

    def __len__(self) -> int:
        return len(self.points)

    def add(self, step: int, point: ReferencePoint, run_id: int) -> None:
        """Keep the reference of ``step`` (of run ``run_id``); forget the oldest beyond
        :data:`CAPACITY`."""
        self.points[step] = point
        self.runs[step] = run_id
        while len(self.points) > CAPACITY:
            self.runs.pop(self.points.popitem(last=False)[0], None)

    def forget_before(self, step: int) -> None:
        """Forget the references of the steps before ``step`` that came first."""
        while self.points and next(iter(self.points)) < step:
            self.runs.pop(self.points.popitem(last=False)[0], None)

    def clear(self) -> None:
        self.points.clear()
        self.runs.clear()

    def run_of(self, step: int, default: int) -> int:
        """The run of the reference of ``step`` (``default`` when none is kept)."""
        return self.runs.get(step, default)

    def lockstep(self, step: int) -> tuple[ReferencePoint | None, int | None]:
        """The reference of ``step`` and that step, or (None, None) if it has not come."""
        return self.points.get(step), (step if step in self.points else None)

    def realtime(self, time: float, period: float) -> ReferencePoint | None:
        """The reference at ``time`` [s] on the grid k·``period`` (module docstring)."""
        index = math.floor(time / period + 1e-9)
        before, after = self.points.get(index), self.points.get(index + 1)
        if before is not None and after is not None:
            return interpolate_reference(before, after, min(max(time, before.time), after.time))
        if before is None and self.points:  # the newest sample before t, if any (stale check)
            earlier = [step for step in self.points if step <= index]
            before = self.points[earlier[-1]] if earlier else None
        return before
