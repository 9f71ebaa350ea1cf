"""The run verdict: which fail-safe events a run had, and whether it is a valid measurement.

A bench run is a measurement.  Whatever made the bench leave the controller's
command (docs/model.md §2 safety rules: 0 V on timeout, trip or e-stop; clipping to
±V_s) or lose data is an *event* with a cause, the first plant step it
happened at, a count and — for the trips — the measured value and the limit.
The launcher collects them (:class:`EventCollector` fed with every
``PlantState`` and ``ControllerState``, the plant's and the driver's
diagnostics, the processes and the recorder's counts); the recorder writes the
verdict into the bag; ``tirebench analyze`` computes its metrics over the
valid part only (the steps before the first invalidating event).

The policy is a table, :data:`POLICY`: each cause has a rule,

``invalidates``
    one occurrence makes the run invalid;
``share``
    counted; the run is invalid when the count exceeds ``max_share`` of the
    run's steps (``tirebench launch --max-share``, default 1 %);
``counted``
    reported, never invalidates.

Defaults (what a researcher expects of a measurement):

==================== ============ ===================================================
cause                rule         what
==================== ============ ===================================================
over_current_trip    invalidates  |i| above the over-current limit: 0 V, latched
over_speed_trip      invalidates  |ω1| or |ω2| above its limit: 0 V, latched
emergency_stop       invalidates  the e-stop latched: 0 V
command_timeout      invalidates  a step ran at 0 V for want of a fresh command
rejected_command     invalidates  a non-finite command: 0 V
input_fault          invalidates  the controller answered with 0 V (bad/stale input)
device_fault         invalidates  the device raised a fault (watchdog, over-current…)
link_lost            invalidates  the driver lost the device
node_died            invalidates  a bench node exited or stopped answering mid-run
network_link_lost    invalidates  a node on another host lost the launcher's lifeline
missed_message       invalidates  a gap in the step numbers the recorder received
run_incomplete       invalidates  the run did not reach its last step (timeout, Ctrl-C)
clipped_command      share        a command beyond ±V_s, clipped
late_command         share        (real time) a command answered an older step
deadline_miss        share        (real time) a tick more than one period late
out_of_order         counted      a repeated or late step number in the recording
==================== ============ ===================================================

New causes (e.g. foreign or duplicate commands) are one row of :data:`POLICY`.
The module is ROS-free: the launcher, the recorder and the analysis share it.
"""

from __future__ import annotations

import math
from collections.abc import Iterable, Mapping
from dataclasses import dataclass, field, replace
from typing import Any

import yaml

VERDICT_RECORD = "tirebench_verdict"
VERDICT_CUSTOM_PREFIX = "tirebench.verdict"
DEFAULT_MAX_SHARE = 0.01

INVALIDATES, SHARE, COUNTED = "invalidates", "share", "counted"


@dataclass(frozen=True)
class Rule:
    """How one cause is judged (see the module's table)."""

    kind: str
    description: str


POLICY: dict[str, Rule] = {
    "over_current_trip": Rule(INVALIDATES, "over-current trip (0 V, latched until a reset)"),
    "over_speed_trip": Rule(INVALIDATES, "over-speed trip (0 V, latched until a reset)"),
    "emergency_stop": Rule(INVALIDATES, "emergency stop latched (0 V)"),
    "command_timeout": Rule(INVALIDATES, "steps at 0 V: no fresh command within the timeout"),
    "rejected_command": Rule(INVALIDATES, "non-finite commands refused (0 V)"),
    "input_fault": Rule(INVALIDATES, "controller input faults (0 V sent)"),
    "device_fault": Rule(INVALIDATES, "device faults"),
    "link_lost": Rule(INVALIDATES, "device link lost"),
    "realtime_demoted": Rule(
        INVALIDATES,
        "a node overran its real-time CPU budget (RLIMIT_RTTIME soft limit) and was moved to "
        "SCHED_OTHER (the driver commanded 0 V)",
    ),
    "node_died": Rule(INVALIDATES, "a bench node died or stopped answering"),
    "network_link_lost": Rule(
        INVALIDATES, "the network link to a node's host was lost (launch --host)"
    ),
    "missed_message": Rule(
        INVALIDATES, "messages missed by the recorder (gaps in the step numbers)"
    ),
    "run_incomplete": Rule(INVALIDATES, "the run did not reach its last step"),
    "foreign_command": Rule(
        INVALIDATES,
        "commands of another run or answering no published sample (rejected, never applied)",
    ),
    "duplicate_command": Rule(
        INVALIDATES,
        "a second answer for one step: a second command source (rejected, never applied)",
    ),
    "recorder_write_error": Rule(
        INVALIDATES,
        "the recorder could not write (disk full or I/O error): the bag ends where it stopped",
    ),
    "sample_rate_implausible": Rule(
        INVALIDATES, "samples from a device streaming far above its declared rate (speeds wrong)"
    ),
    "clipped_command": Rule(SHARE, "commands clipped to the supply voltage"),
    "speed_estimate_reinitialising": Rule(
        SHARE, "samples with re-initialising speed estimates (encoder jump or sample stall)"
    ),
    "late_command": Rule(SHARE, "late commands (answering an older step)"),
    "deadline_miss": Rule(SHARE, "real-time deadline misses"),
    "out_of_order": Rule(COUNTED, "repeated or late step numbers in the recording"),
}


@dataclass(frozen=True)
class RunEvent:
    """One cause seen in a run.

    Attributes:
        cause: a key of :data:`POLICY`.
        first_step: plant step k at which it first happened (None: not known by step).
        count: how many steps/messages/occurrences.
        detail: one line for people (node name, device fault bits, ...).
        value, limit: the measurement and the limit it crossed (trips), else None.
    """

    cause: str
    first_step: int | None = None
    count: int = 1
    detail: str = ""
    value: float | None = None
    limit: float | None = None

    def __post_init__(self) -> None:
        if self.cause not in POLICY:
            raise ValueError(f"unknown run event cause {self.cause!r}; one of {', '.join(POLICY)}")

    def describe(self) -> str:
        text = (
            f"{self.cause}: {POLICY[self.cause].description}; first at step "
            + (str(self.first_step) if self.first_step is not None else "?")
            + f", count {self.count}"
        )
        if self.value is not None and self.limit is not None:
            text += f", value {self.value:.6g} > limit {self.limit:.6g}"
        if self.detail:
            text += f" ({self.detail})"
        return text

    def to_dict(self) -> dict[str, Any]:
        out: dict[str, Any] = {
            "cause": self.cause,
            "first_step": self.first_step,
            "count": self.count,
        }
        if self.detail:
            out["detail"] = self.detail
        if self.value is not None:
            out["value"] = float(self.value)
        if self.limit is not None:
            out["limit"] = float(self.limit)
        return out

    @classmethod
    def from_dict(cls, data: Mapping[str, Any]) -> RunEvent:
        value, limit = data.get("value"), data.get("limit")
        first = data.get("first_step")
        return cls(
            cause=str(data["cause"]),
            first_step=None if first is None else int(first),
            count=int(data.get("count", 1)),
            detail=str(data.get("detail", "") or ""),
            value=None if value is None else float(value),
            limit=None if limit is None else float(limit),
        )


def merge_events(events: Iterable[RunEvent]) -> list[RunEvent]:
    """One event per cause: earliest first step, largest count (two sources may see the same)."""
    merged: dict[str, RunEvent] = {}
    for event in events:
        old = merged.get(event.cause)
        if old is None:
            merged[event.cause] = event
            continue
        firsts = [s for s in (old.first_step, event.first_step) if s is not None]
        earliest = (
            old
            if old.first_step is not None
            and (event.first_step is None or old.first_step <= event.first_step)
            else event
        )
        merged[event.cause] = replace(
            earliest,
            first_step=min(firsts) if firsts else None,
            count=max(old.count, event.count),
            detail=earliest.detail or old.detail or event.detail,
            value=earliest.value if earliest.value is not None else (old.value or event.value),
            limit=earliest.limit if earliest.limit is not None else (old.limit or event.limit),
        )
    return sorted(merged.values(), key=lambda e: (e.first_step is None, e.first_step or 0, e.cause))


@dataclass(frozen=True)
class Verdict:
    """The judgement of one run.

    Attributes:
        valid: no invalidating event (by :data:`POLICY`).
        events: every event, one per cause, by first step.
        invalidating: the causes that made it invalid.
        steps: steps the run had (the share rules' denominator; 0 unknown).
        max_share: the share above which ``share`` causes invalidate.
        source: who judged (``launcher``, ``recorder``, ...).
    """

    valid: bool
    events: tuple[RunEvent, ...]
    invalidating: tuple[str, ...]
    steps: int
    max_share: float
    source: str = ""

    @property
    def first_invalid_step(self) -> int | None:
        """The first step of the earliest invalidating event (None: valid, or not known by step)."""
        steps = [
            e.first_step
            for e in self.events
            if e.cause in self.invalidating and e.first_step is not None
        ]
        return min(steps) if steps else None

    def headline(self) -> str:
        if self.valid:
            counted = ", ".join(f"{e.cause} {e.count}" for e in self.events)
            return "run VALID" + (f" (counted: {counted})" if counted else ": no fail-safe event")
        first = [e for e in self.events if e.cause in self.invalidating]
        return "run INVALID: " + "; ".join(
            f"{e.cause} at step {e.first_step if e.first_step is not None else '?'}" for e in first
        )

    def summary_lines(self) -> list[str]:
        lines = [self.headline()]
        for event in self.events:
            mark = "invalidates" if event.cause in self.invalidating else POLICY[event.cause].kind
            lines.append(f"  [{mark}] {event.describe()}")
        return lines

    def to_record(self) -> dict[str, str]:
        """As the MCAP metadata record ``tirebench_verdict`` (a string map)."""
        first = self.first_invalid_step
        return {
            "valid": "true" if self.valid else "false",
            "headline": self.headline(),
            "first_invalid_step": "" if first is None else str(first),
            "invalidating": ",".join(self.invalidating),
            "events": yaml.safe_dump([e.to_dict() for e in self.events], sort_keys=False),
            "steps": str(self.steps),
            "max_share": repr(self.max_share),
            "source": self.source,
        }

    @classmethod
    def from_record(cls, record: Mapping[str, str]) -> Verdict:
        """From :meth:`to_record` (or custom_data ``tirebench.verdict.*`` without the prefix).

        Raises:
            ValueError: not a verdict record.
        """
        if record.get("valid") not in ("true", "false"):
            raise ValueError(
                f"verdict record has no valid: true|false (got {record.get('valid')!r})"
            )
        events = yaml.safe_load(record.get("events", "") or "[]") or []
        if not isinstance(events, list):
            raise ValueError(
                f"verdict record: events must be a YAML list, got {record.get('events')!r}"
            )
        return cls(
            valid=record["valid"] == "true",
            events=tuple(RunEvent.from_dict(e) for e in events),
            invalidating=tuple(c for c in record.get("invalidating", "").split(",") if c),
            steps=int(record.get("steps", "0") or 0),
            max_share=float(record.get("max_share", repr(DEFAULT_MAX_SHARE))),
            source=record.get("source", ""),
        )

    def to_custom_data(self) -> dict[str, str]:
        """``metadata.yaml`` custom_data entries: ``tirebench.verdict`` (true|false) and
        ``tirebench.verdict.*``."""
        record = self.to_record()
        out = {VERDICT_CUSTOM_PREFIX: record["valid"]}
        out.update({f"{VERDICT_CUSTOM_PREFIX}.{key}": value for key, value in record.items()})
        return out

    @classmethod
    def from_custom_data(cls, custom_data: Mapping[str, str]) -> Verdict | None:
        prefix = VERDICT_CUSTOM_PREFIX + "."
        record = {k[len(prefix) :]: v for k, v in custom_data.items() if k.startswith(prefix)}
        return cls.from_record(record) if record else None


def judge(
    events: Iterable[RunEvent], steps: int, max_share: float = DEFAULT_MAX_SHARE, source: str = ""
) -> Verdict:
    """Apply :data:`POLICY` to the events of a run of ``steps`` steps."""
    if not (math.isfinite(max_share) and 0.0 <= max_share <= 1.0):
        raise ValueError(f"max_share must be in [0, 1], got {max_share!r}")
    merged = merge_events(e for e in events if e.count > 0)
    invalidating = []
    for event in merged:
        rule = POLICY[event.cause]
        if rule.kind == INVALIDATES or (
            rule.kind == SHARE and event.count > max_share * max(steps, 1)
        ):
            invalidating.append(event.cause)
    return Verdict(
        valid=not invalidating,
        events=tuple(merged),
        invalidating=tuple(invalidating),
        steps=steps,
        max_share=max_share,
        source=source,
    )


def rejudge(verdict: Verdict, more: Iterable[RunEvent], source: str | None = None) -> Verdict:
    """The verdict with more events (e.g. the recorder's counts at close), judged again."""
    return judge(
        [*verdict.events, *more],
        verdict.steps,
        verdict.max_share,
        verdict.source if source is None else source,
    )


#: The PlantState fields :meth:`EventCollector.plant_state` reads (its flags, counters and the
#: values a trip reports); the recorder and the launcher's monitor read these by layout.
PLANT_STATE_FIELDS = (
    "step",
    "current",
    "tire_speed",
    "roller_speed",
    "over_current_tripped",
    "over_speed_tripped",
    "emergency_stop_latched",
    "command_timeout",
    "voltage_clipped",
    "command_rejected",
    "timed_out_steps",
    "clipped_commands",
    "rejected_commands",
    "foreign_commands",
    "duplicate_commands",
    "speed_estimate_reinitialising",
    "sample_rate_implausible",
)


@dataclass
class EventCollector:
    """Turns the run's messages into events, step by step (exact first steps).

    Feed every ``PlantState`` (:meth:`plant_state`) and ``ControllerState``
    (:meth:`controller_state`) of steps ``0..last_step``; the plant's flags
    describe the period that ended at that state, its counters are cumulative.
    Trips carry value (the measurement at the first tripped state) and limit
    (from :meth:`set_limits`, e.g. the plant's diagnostics).
    """

    last_step: int
    limits: dict[str, float] = field(default_factory=dict)
    _first: dict[str, int] = field(default_factory=dict)
    _count: dict[str, int] = field(default_factory=dict)
    _value: dict[str, float] = field(default_factory=dict)
    _detail: dict[str, str] = field(default_factory=dict)
    _extra: list[RunEvent] = field(default_factory=list)
    newest_plant_step: int | None = None

    def _note(self, cause: str, step: int, count: int | None = None) -> None:
        self._first.setdefault(cause, step)
        if count is None:
            self._count[cause] = self._count.get(cause, 0) + 1
        else:
            self._count[cause] = max(self._count.get(cause, 0), count)

    def set_limits(self, **limits: float) -> None:
        self.limits.update({k: float(v) for k, v in limits.items() if v is not None})

    def plant_state(self, state: Any) -> None:
        step = int(state.step)
        if step > self.last_step + 1:
            return  # after the run (the state at last_step + 1 still reports the last period)
        self.newest_plant_step = max(step, self.newest_plant_step or step)
        if state.over_current_tripped and "over_current_trip" not in self._first:
            self._value["over_current_trip"] = abs(float(state.current))
        if state.over_speed_tripped and "over_speed_trip" not in self._first:
            w1, w2 = abs(float(state.tire_speed)), abs(float(state.roller_speed))
            l1, l2 = (
                self.limits.get("tire_speed_limit", math.inf),
                self.limits.get("roller_speed_limit", math.inf),
            )
            # The one that crossed its limit (ω2 when both or neither limit is known).
            self._value["over_speed_trip"] = w1 if (w1 > l1 and not w2 > l2) else w2
            self._detail["over_speed_trip"] = (
                "tire speed |omega1|" if (w1 > l1 and not w2 > l2) else "roller speed |omega2|"
            )
        for flag, cause in (
            ("over_current_tripped", "over_current_trip"),
            ("over_speed_tripped", "over_speed_trip"),
            ("emergency_stop_latched", "emergency_stop"),
            # Hardware only (a record without them, e.g. an offline sweep's, has neither).
            ("speed_estimate_reinitialising", "speed_estimate_reinitialising"),
            ("sample_rate_implausible", "sample_rate_implausible"),
        ):
            if getattr(state, flag, False):
                self._note(cause, step)
        counted: tuple[tuple[str | None, str, str], ...] = (
            ("command_timeout", "timed_out_steps", "command_timeout"),
            ("voltage_clipped", "clipped_commands", "clipped_command"),
            ("command_rejected", "rejected_commands", "rejected_command"),
            (None, "foreign_commands", "foreign_command"),
            (None, "duplicate_commands", "duplicate_command"),
        )
        for counter_flag, counter, cause in counted:
            total = int(getattr(state, counter, 0))
            flagged = bool(getattr(state, counter_flag)) if counter_flag is not None else False
            if flagged or total:
                # The counter is cumulative; the flag may be missed between samples seen.
                self._first.setdefault(cause, step)
                self._count[cause] = max(self._count.get(cause, 0), total, 1 if flagged else 0)

    def controller_state(self, state: Any) -> None:
        step = int(state.step)
        if step <= self.last_step and state.input_fault:
            self._note("input_fault", step)

    def add(self, event: RunEvent) -> None:
        """An event known otherwise (diagnostics, processes, recorder)."""
        self._extra.append(event)

    def events(self) -> list[RunEvent]:
        out = list(self._extra)
        limit_of = {"over_current_trip": self.limits.get("over_current_limit")}
        if "over_speed_trip" in self._detail:
            limit_of["over_speed_trip"] = self.limits.get(
                "tire_speed_limit"
                if self._detail["over_speed_trip"].startswith("tire")
                else "roller_speed_limit"
            )
        for cause, first in self._first.items():
            out.append(
                RunEvent(
                    cause,
                    first,
                    self._count.get(cause, 1),
                    detail=self._detail.get(cause, ""),
                    value=self._value.get(cause),
                    limit=limit_of.get(cause),
                )
            )
        return out

    def verdict(self, max_share: float = DEFAULT_MAX_SHARE, source: str = "launcher") -> Verdict:
        return judge(self.events(), self.last_step + 1, max_share, source)
