"""The run verdict the recorder keeps in its bag (the policy: :mod:`tirebench_bringup.verdict`).

Two sources: the launcher's verdict, sent on ``run_verdict`` when the run ends
(written into the bag at once, so a recorder killed later still keeps it), and
what the recorder sees itself — the flags and counters of every ``PlantState``
and ``ControllerState`` it records (read by layout into an
:class:`~tirebench_bringup.verdict.EventCollector`) and its reception counts
(messages missed by step number, steps out of order, a failed write).  When the
bag closes, :meth:`RunJudgement.final` gives the verdict it keeps: the launcher's
judged again with the recorder's events, or — without a launcher (``tirebench
record``) — the recorder's events alone, and it says so.
"""

from __future__ import annotations

from collections.abc import Callable
from types import SimpleNamespace

from diagnostic_msgs.msg import DiagnosticStatus
from rclpy.serialization import deserialize_message

from tirebench_bag import (
    BagWriteError,
    FieldReader,
    ReceptionCounts,
    normalize_type_name,
    parse_schema,
)
from tirebench_bringup.verdict import (
    PLANT_STATE_FIELDS,
    EventCollector,
    RunEvent,
    Verdict,
    judge,
    rejudge,
)
from tirebench_node import topic_names

PLANT_TYPE = topic_names.TOPIC_TYPES[topic_names.PLANT_STATE]
CONTROLLER_TYPE = topic_names.TOPIC_TYPES[topic_names.CONTROLLER_STATE]
#: The ControllerState fields :meth:`EventCollector.controller_state` reads.
CONTROLLER_STATE_FIELDS = ("step", "input_fault")
#: The collector's last step until the run's end is known: every step counts.
UNKNOWN_LAST_STEP = 2**63 - 2


def verdict_from_message(data: bytes) -> Verdict:
    """A serialized ``run_verdict`` message (a DiagnosticStatus whose values are the verdict
    record) as a Verdict.

    Raises:
        ValueError, KeyError, TypeError: the message is not a verdict.
    """
    status = deserialize_message(bytes(data), DiagnosticStatus)
    return Verdict.from_record({kv.key: kv.value for kv in status.values})


def reception_events(
    counts: ReceptionCounts, write_failure: BagWriteError | None
) -> list[RunEvent]:
    """The recorder's own events: messages missed by step number, steps out of order."""
    events = []
    for name, topic in sorted(counts.topics.items()):
        if topic.missed:
            events.append(RunEvent("missed_message", topic.first_missed, topic.missed, detail=name))
        if topic.out_of_order:
            events.append(RunEvent("out_of_order", None, topic.out_of_order, detail=name))
    if write_failure is not None:
        events.append(RunEvent("recorder_write_error", None, 1, detail=str(write_failure)))
    return events


class RunJudgement:
    """The launcher's verdict (once it came) and the recorder's own event collection."""

    def __init__(self) -> None:
        self.launcher_verdict: Verdict | None = None
        # Without a launcher's verdict the recorder judges from what it recorded (same policy).
        self.collector = EventCollector(last_step=UNKNOWN_LAST_STEP)

    def event_reader(self, type_name: str, definition: str) -> Callable[[bytes], None] | None:
        """For PlantState and ControllerState: read the verdict's flags and counters of each message
        (a few fields by layout, not a full deserialization) into the recorder's EventCollector."""
        fields = {PLANT_TYPE: PLANT_STATE_FIELDS, CONTROLLER_TYPE: CONTROLLER_STATE_FIELDS}.get(
            normalize_type_name(type_name)
        )
        if fields is None:
            return None
        reader = FieldReader(parse_schema(type_name, definition), type_name, fields)
        feed = (
            self.collector.plant_state
            if fields is PLANT_STATE_FIELDS
            else self.collector.controller_state
        )

        def read(data: bytes) -> None:
            values = reader.read(data)
            if values is not None:
                feed(SimpleNamespace(**dict(zip(fields, values, strict=True))))

        return read

    def end_at(self, done_step: int) -> None:
        """The maneuver's last step is known: the run ends there."""
        self.collector.last_step = done_step

    def stop_reason(self, signal_name: str) -> str:
        """What ``closed_by`` says for a stop by signal: the launcher ends every normal run by
        SIGINT to the recorder after handing it the verdict, so a signal after a verdict of a
        complete run is the run's normal end, not an interruption."""
        verdict = self.launcher_verdict
        if verdict is None:
            return signal_name
        if any(event.cause == "run_incomplete" for event in verdict.events):
            return f"run cut short (stopped by the launcher with {signal_name} after its verdict)"
        return f"run finished (stopped by the launcher with {signal_name} after its verdict)"

    def final(
        self,
        counts: ReceptionCounts,
        plant_topic: str,
        closed_by: str,
        done_step: int | None,
        write_failure: BagWriteError | None,
    ) -> Verdict:
        """The verdict the bag keeps: the launcher's with the recorder's counts, judged by the same
        policy;
        without a launcher (``tirebench record``), the recorder's counts alone, and it says so."""
        events = reception_events(counts, write_failure)
        plant = counts.topics.get(plant_topic)
        if closed_by == "lifeline lost":
            # The launcher is gone before it could judge: the run was cut short.
            events.append(
                RunEvent(
                    "run_incomplete",
                    plant.last_step if plant is not None else None,
                    detail="the launcher's lifeline was lost",
                )
            )
        if self.launcher_verdict is not None:
            return rejudge(self.launcher_verdict, events, source="launcher + recorder counts")
        last = (
            done_step if done_step is not None else (plant.last_step if plant is not None else None)
        )
        steps = (
            (last - plant.first_step + 1)
            if plant is not None and plant.first_step is not None and last is not None
            else 0
        )
        return judge(
            events + self.collector.events(),
            steps,
            source="recorder only (no launcher verdict): the recorded states and reception counts",
        )
