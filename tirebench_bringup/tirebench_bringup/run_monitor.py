"""What the launcher watches during a run, for its verdict (:mod:`tirebench_bringup.verdict`).

:class:`RunMonitor` subscribes, on the launcher's graph node, to

- every ``PlantState`` and ``ControllerState`` (RELIABLE, KEEP_ALL, taken by
  hand once per launcher poll — no wake-up per step): flags and counters of
  each step give the exact first step of every trip, e-stop, timeout,
  rejected or clipped command, and each controller input fault;
- ``/diagnostics``: the plant's (or driver's) status — trip limits, real-time
  deadline misses and late commands with their first step — and the driver's
  device link (state, device faults);

- the nodes' notices in their ``/diagnostics``: the requests they refused while
  the maneuver ran and the parameter changes they applied
  (:mod:`tirebench_node.run_notices`), for the verdict's ``refused_request``,
  ``retune`` and ``parameter_change``;

and notices when the run cannot go on: the plant or the controller silent for
:data:`SILENCE` seconds (a node that died without the launcher owning its
process, e.g. with ``--attach``), or the driver's device link lost.  It
publishes the verdict on ``/tirebench/run_verdict`` (a latched
``diagnostic_msgs/DiagnosticStatus`` whose values are the verdict record) for
the recorder.
"""

from __future__ import annotations

import time
from collections.abc import Callable, Mapping
from dataclasses import dataclass
from typing import TypeVar

from diagnostic_msgs.msg import DiagnosticArray, DiagnosticStatus, KeyValue
from rclpy.duration import Duration
from rclpy.node import Node

from tirebench_bag.cdr import FieldReader
from tirebench_bag.message_definitions import full_definition_text, parse_schema
from tirebench_bringup.message_protocols import DiagnosticArrayMessage, DiagnosticStatusMessage
from tirebench_bringup.verdict import PLANT_STATE_FIELDS, EventCollector, RunEvent, Verdict
from tirebench_msgs.msg import ControllerState, PlantState
from tirebench_node import topics
from tirebench_node.node_runtime import ManualTakeGroup, MessageWaiter
from tirebench_node.run_notices import (
    PARAMETER_CHANGE_LOG,
    PARAMETER_CHANGES,
    REFUSED_REQUEST_LOG,
    REFUSED_REQUESTS,
)

#: A bench node silent this long mid-run is taken for dead [s] (the plant's lockstep
#: command timeout is 0.5 s, so a live plant publishes at least twice in this time).
SILENCE = 1.5
PLANT_DIAGNOSTIC = "tirebench: plant"
LINK_DIAGNOSTIC = "tirebench: device link"
VERDICT_STATUS_NAME = "tirebench: run verdict"


# : The PlantState fields the launcher reads: the verdict's (flags, counters, trip values) and
# those of its progress line and run identity.
PLANT_FIELDS = PLANT_STATE_FIELDS + (
    "run_id",
    "header.stamp.sec",
    "header.stamp.nanosec",
    "roller_surface_speed",
    "slip_velocity",
    "applied_voltage",
)
CONTROLLER_FIELDS = ("step", "run_id", "input_fault")

FieldValues = Mapping[str, float | int]  # field path (``header.stamp.sec``) -> its value


@dataclass(frozen=True)
class Stamp:
    """``builtin_interfaces/Time``: seconds and nanoseconds."""

    sec: int
    nanosec: int


@dataclass(frozen=True)
class Header:
    """``std_msgs/Header``, as far as it is read (the stamp)."""

    stamp: Stamp


class PlantStateFields:
    """The fields of one ``PlantState`` read by layout (:data:`PLANT_FIELDS`), by their names.

    Every field read becomes an attribute (the verdict's collector reads its flags and counters
    by name); those the launcher reads itself are declared here with their types.
    """

    step: int
    run_id: int
    current: float
    tire_speed: float
    roller_speed: float
    roller_surface_speed: float
    over_current_tripped: bool
    over_speed_tripped: bool
    voltage_clipped: bool
    command_rejected: bool
    slip_velocity: float
    applied_voltage: float
    command_timeout: bool
    timed_out_steps: int
    clipped_commands: int
    rejected_commands: int
    foreign_commands: int
    unauthenticated_commands: int
    duplicate_commands: int
    header: Header

    def __init__(self, named: FieldValues) -> None:
        self.__dict__.update({k: v for k, v in named.items() if "." not in k})
        self.header = Header(
            Stamp(int(named["header.stamp.sec"]), int(named["header.stamp.nanosec"]))
        )


class ControllerStateFields:
    """The fields of one ``ControllerState`` read by layout (:data:`CONTROLLER_FIELDS`)."""

    step: int
    run_id: int
    input_fault: bool

    def __init__(self, named: FieldValues) -> None:
        self.__dict__.update(named)


ViewT = TypeVar("ViewT")


def _fields_reader(
    type_name: str, fields: tuple[str, ...], view: Callable[[FieldValues], ViewT]
) -> Callable[[bytes], ViewT | None]:
    """Reads ``fields`` of one serialized ``type_name`` into ``view`` (None: not readable)."""
    reader = FieldReader(
        parse_schema(type_name, full_definition_text(type_name)), type_name, fields
    )

    def read(data: bytes) -> ViewT | None:
        values = reader.read(data)
        if values is None:
            return None
        return view(dict(zip(fields, values, strict=True)))

    return read


def _int(values: dict[str, str], key: str) -> int:
    try:
        return int(values.get(key, "") or 0)
    except ValueError:
        return 0


def _optional_int(values: dict[str, str], key: str) -> int | None:
    text = values.get(key, "")
    try:
        return int(text) if text not in ("", "None") else None
    except ValueError:
        return None


@dataclass(frozen=True)
class NodeNotices:
    """One node's notices of the run, as its /diagnostics carry them."""

    refused_count: int
    refused: tuple[str, ...]
    change_count: int
    changes: tuple[str, ...]

    @classmethod
    def from_values(cls, values: dict[str, str]) -> NodeNotices:
        return cls(
            _int(values, REFUSED_REQUESTS),
            tuple(values.get(REFUSED_REQUEST_LOG, "").splitlines()),
            _int(values, PARAMETER_CHANGES),
            tuple(values.get(PARAMETER_CHANGE_LOG, "").splitlines()),
        )


def _logged_step(line: str) -> int | None:
    """K of a notice ``step K: ...`` (None: ``step ?``)."""
    head = line.partition(":")[0].removeprefix("step ")
    return int(head) if head.isdigit() else None


class RunMonitor:
    """The launcher's view of one run (module docstring)."""

    def __init__(self, node: Node) -> None:
        ns = "/" + topics.NAMESPACE + "/"
        group = ManualTakeGroup()
        self.node = node
        # Raw CDR, a few fields read by layout (bag.cdr.FieldReader, 8 µs a state against 44 µs
        # for a full deserialization in rclpy): the launcher shares the bench's two cores.
        self.plant_subscription = node.create_subscription(
            PlantState,
            ns + topics.PLANT_STATE,
            lambda _m: None,
            topics.BENCH_QOS,
            callback_group=group,
            raw=True,
        )
        self.controller_subscription = node.create_subscription(
            ControllerState,
            ns + topics.CONTROLLER_STATE,
            lambda _m: None,
            topics.BENCH_QOS,
            callback_group=group,
            raw=True,
        )
        self.read_plant = _fields_reader(
            "tirebench_msgs/msg/PlantState", PLANT_FIELDS, PlantStateFields
        )
        self.read_controller = _fields_reader(
            "tirebench_msgs/msg/ControllerState", CONTROLLER_FIELDS, ControllerStateFields
        )
        self.diagnostics_subscription = node.create_subscription(
            DiagnosticArray,
            topics.DIAGNOSTICS,
            lambda _m: None,
            topics.DIAGNOSTICS_QOS,
            callback_group=group,
        )
        self.verdict_publisher = node.create_publisher(
            DiagnosticStatus, ns + topics.RUN_VERDICT, topics.VERDICT_QOS
        )
        self.collector: EventCollector | None = None
        self.newest: PlantStateFields | None = None  # newest PlantState of the run
        self.plant_values: dict[str, str] = {}
        self.link_values: dict[str, str] = {}
        #: Real-time demotions (RLIMIT_RTTIME soft limit) by diagnostic name, of every node.
        self.realtime_demotions: dict[str, int] = {}
        #: Each node's notices of this run, by diagnostic name (tirebench_node.run_notices).
        self.notices: dict[str, NodeNotices] = {}
        self.allow_retune = False
        self.link_level = 0
        self.link_message = ""
        self.last_plant_arrival = 0.0
        self.last_controller_arrival = 0.0
        self.controller_seen = False
        self.run_started = False
        self.run_id: int | None = (
            None  # the run's identity: states of any other run are not this run's
        )

    def unmatched(self) -> list[str]:
        """The topics whose publisher this monitor's readers have not matched yet."""
        return [
            subscription.topic_name
            for subscription in (self.plant_subscription, self.controller_subscription)
            if subscription.get_publisher_count() < 1
        ]

    def close(self) -> None:
        for subscription in (
            self.plant_subscription,
            self.controller_subscription,
            self.diagnostics_subscription,
        ):
            self.node.destroy_subscription(subscription)

    # -- the run -----------------------------------------------------------
    def discard(self) -> None:
        """Drop what arrived before the run (an earlier run of attached nodes, autostart)."""
        for subscription in (self.plant_subscription, self.controller_subscription):
            while MessageWaiter.take(subscription) is not None:
                pass

    def begin(self, last_step: int, run_id: int | None = None, allow_retune: bool = False) -> None:
        self.run_id = run_id
        self.allow_retune = allow_retune
        self.collector = EventCollector(last_step=last_step)
        self._apply_limits()
        now = time.monotonic()
        self.last_plant_arrival = self.last_controller_arrival = now
        self.run_started = True

    def poll(self) -> None:
        """Take everything that has arrived."""
        now = time.monotonic()
        while (message := MessageWaiter.take(self.diagnostics_subscription)) is not None:
            self._on_diagnostics(message)
        while (data := MessageWaiter.take(self.plant_subscription)) is not None:
            state = self.read_plant(data)
            if state is None or (self.run_id is not None and state.run_id != self.run_id):
                continue
            self.last_plant_arrival = now
            if self.collector is not None:
                self.collector.plant_state(state)
                if state.step <= self.collector.last_step + 1 and (
                    self.newest is None or state.step >= self.newest.step
                ):
                    self.newest = state
        while (data := MessageWaiter.take(self.controller_subscription)) is not None:
            controller = self.read_controller(data)
            self.last_controller_arrival = now
            self.controller_seen = True
            if (
                self.collector is not None
                and controller is not None
                and (self.run_id is None or controller.run_id == self.run_id)
            ):
                self.collector.controller_state(controller)

    def _on_diagnostics(self, array: DiagnosticArrayMessage) -> None:
        for status in array.status:
            values = {kv.key: kv.value for kv in status.values}
            if _int(values, "rt_demotions"):
                self.realtime_demotions[status.name] = _int(values, "rt_demotions")
            run = values.get("run_id")
            if REFUSED_REQUESTS in values and (
                self.run_id is None or run is None or run == f"{self.run_id:016x}"
            ):
                self.notices[status.name] = NodeNotices.from_values(values)
            if status.name == PLANT_DIAGNOSTIC:
                self.plant_values = values
                self._apply_limits()
            elif status.name == LINK_DIAGNOSTIC:
                self.link_values = values
                self.link_level = (
                    int.from_bytes(status.level, "little")
                    if isinstance(status.level, bytes)
                    else int(status.level)
                )
                self.link_message = status.message

    def _apply_limits(self) -> None:
        if self.collector is None:
            return
        # Whose commands a step with several answers ran at (verdict.py): the plant's key.
        self.collector.set_command_authentication(self.plant_values.get("command_authentication"))
        limits = {}
        for key in ("over_current_limit", "tire_speed_limit", "roller_speed_limit"):
            try:
                limits[key] = float(self.plant_values[key])
            except (KeyError, ValueError):
                pass
        self.collector.set_limits(**limits)

    def stop_reason(self) -> RunEvent | None:
        """Why the run cannot go on (a node silent, the device lost), or None."""
        if not self.run_started:
            return None
        now = time.monotonic()
        step = self.newest.step if self.newest is not None else None
        if now - self.last_plant_arrival > SILENCE:
            return RunEvent(
                "node_died", step, detail=f"the plant published no state for {SILENCE} s"
            )
        if self.controller_seen and now - self.last_controller_arrival > SILENCE:
            return RunEvent(
                "node_died", step, detail=f"the controller published no state for {SILENCE} s"
            )
        if self.link_values and self.link_values.get("state", "connected") != "connected":
            return RunEvent(
                "link_lost",
                step,
                detail=f"device link {self.link_values.get('state')}: {self.link_message}",
            )
        return None

    def wait_for_final_diagnostics(
        self, spin: Callable[[float], object], limit: float = 1.5
    ) -> None:
        """In real time and on hardware the counts that PlantState does not carry (late commands,
        deadline misses) come with the 1 Hz diagnostics: wait for one from after the run's end."""
        if self.collector is None or self.plant_values.get("mode", "lockstep") == "lockstep":
            return
        deadline = time.monotonic() + limit
        while (
            time.monotonic() < deadline
            and _int(self.plant_values, "step") <= self.collector.last_step
        ):
            spin(0.05)
            self.poll()

    # -- the verdict -------------------------------------------------------
    def diagnostic_events(self) -> list[RunEvent]:
        """Events only the diagnostics report: deadline misses, late commands, device faults,
        link."""
        if self.collector is None:
            return []
        last = self.collector.last_step
        events = []
        values = self.plant_values
        for key, first_key, cause in (
            ("deadline_misses", "first_deadline_miss_step", "deadline_miss"),
            ("late_commands", "first_late_command_step", "late_command"),
        ):
            count = _int(values, key)
            first = _optional_int(values, first_key)
            if count and (first is None or first <= last):
                events.append(RunEvent(cause, first, count, detail="from the plant's diagnostics"))
        for name, count in sorted(self.realtime_demotions.items()):
            events.append(
                RunEvent("realtime_demoted", None, count, detail=f"{name} (from its diagnostics)")
            )
        link = self.link_values
        if link:
            bits = _int(link, "device_fault_bits")
            first = _optional_int(link, "first_device_fault_step")
            if bits and (first is None or first <= last):
                events.append(
                    RunEvent("device_fault", first, 1, detail=link.get("device_faults", ""))
                )
            reconnects = _int(link, "reconnects_during_run")
            if reconnects:
                events.append(
                    RunEvent(
                        "link_lost", None, reconnects, detail="device reconnected during the run"
                    )
                )
        return events

    def notice_events(self) -> list[RunEvent]:
        """The nodes' notices (:mod:`tirebench_node.run_notices`): every request refused mid-run
        (counted), every accepted parameter change (``retune`` with --allow-retune, else
        ``parameter_change``: invalid from the first)."""
        if self.collector is None:
            return []
        refused = [line for n in self.notices.values() for line in n.refused]
        changes = [line for n in self.notices.values() for line in n.changes]
        events = []
        for cause, count, lines in (
            ("refused_request", sum(n.refused_count for n in self.notices.values()), refused),
            (
                "retune" if self.allow_retune else "parameter_change",
                sum(n.change_count for n in self.notices.values()),
                changes,
            ),
        ):
            if count:
                ordered = sorted(lines, key=lambda line: _logged_step(line) or 0)
                first = _logged_step(ordered[0]) if ordered else None
                events.append(RunEvent(cause, first, count, detail="; ".join(ordered)))
        return events

    def events(self) -> list[RunEvent]:
        return (
            (self.collector.events() if self.collector is not None else [])
            + self.diagnostic_events()
            + self.notice_events()
        )

    def publish_verdict(self, verdict: Verdict, timeout: float = 2.0) -> bool:
        """Send the verdict to the recorder; True once every matched subscriber has it."""
        status = DiagnosticStatus(
            level=DiagnosticStatus.OK if verdict.valid else DiagnosticStatus.ERROR,
            name=VERDICT_STATUS_NAME,
            message=verdict.headline(),
            values=[KeyValue(key=k, value=v) for k, v in verdict.to_record().items()],
        )
        self.verdict_publisher.publish(status)
        if self.verdict_publisher.get_subscription_count() == 0:
            return False
        return bool(self.verdict_publisher.wait_for_all_acked(Duration(seconds=timeout)))


def verdict_from_status(status: DiagnosticStatusMessage) -> Verdict:
    """The verdict a ``run_verdict`` message carries."""
    return Verdict.from_record({kv.key: kv.value for kv in status.values})
