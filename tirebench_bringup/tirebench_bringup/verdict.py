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

======================= ============ =============================================================
cause                   rule         what
======================= ============ =============================================================
over_current_trip       invalidates  |i| above the over-current limit: 0 V, latched
over_speed_trip         invalidates  |ω1| or |ω2| above its limit: 0 V, latched
emergency_stop          invalidates  the e-stop latched: 0 V
command_timeout         invalidates  a step ran at 0 V for want of a fresh command
rejected_command        invalidates  a non-finite command: 0 V
input_fault             invalidates  the controller answered with 0 V (bad/stale input)
device_fault            invalidates  the device raised a fault (watchdog, over-current…)
link_lost               invalidates  the driver lost the device
node_died               invalidates  a bench node exited or stopped answering mid-run
network_link_lost       invalidates  a node on another host lost the launcher's lifeline
missed_message          invalidates  a gap in the step numbers the recorder received
run_incomplete          invalidates  the run did not reach its last step (timeout, Ctrl-C)
foreign_command         invalidates  a command of another run or no published sample (not applied)
unauthenticated_command invalidates  one echoing a sample without the run's key (not applied)
duplicate_command       invalidates  a second answer for one step (the first was applied)
parameter_change        invalidates  a parameter changed mid-run, launched without --allow-retune
clipped_command         share        a command beyond ±V_s, clipped
late_command            share        (real time) a command answered an older step
deadline_miss           share        (real time) a tick more than one period late
out_of_order            counted      a repeated or late step number in the recording
retune                  counted      a parameter changed mid-run with --allow-retune (listed)
refused_request         counted      a start, reset or loosening change refused mid-run (a notice)
unauthenticated_run     counted      the plant checked no command key (started without one)
======================= ============ =============================================================

Which source's command was applied, when a step had more than one answer: with the run's
command key, always the controller's (the only holder of the key) — the events say so; without
one (``unauthenticated_run``), the first answer, whichever node sent it
(:meth:`EventCollector.set_command_authentication`).

New causes are one row of :data:`POLICY`.

The verdict a bag carries — :class:`Verdict`, :class:`RunEvent`, the table :data:`POLICY` they
name their causes from, the record :data:`VERDICT_RECORD` and its custom_data form — is the bag
library's record format (:mod:`tirebench_bag.verdict_record`), so that a bag is read with its
verdict without this package; they are importable from here as well.  This module judges: it
merges the events of several sources (:func:`merge_events`), applies the rules to a run's steps
(:func:`judge`, :func:`rejudge`) and finds the events in the bench's messages
(:class:`EventCollector`, :data:`PLANT_STATE_FIELDS`).  It is ROS-free: the launcher, the recorder
and the analysis share it.
"""

from __future__ import annotations

import math
from collections.abc import Iterable
from dataclasses import dataclass, field, replace
from typing import Protocol, SupportsFloat, SupportsInt

from tirebench_bag.verdict_record import (
    COUNTED,
    DEFAULT_MAX_SHARE,
    INVALIDATES,
    POLICY,
    SHARE,
    VERDICT_CUSTOM_PREFIX,
    VERDICT_RECORD,
    Rule,
    RunEvent,
    Verdict,
)

__all__ = [
    "COUNTED",
    "DEFAULT_MAX_SHARE",
    "INVALIDATES",
    "PLANT_STATE_FIELDS",
    "POLICY",
    "SHARE",
    "VERDICT_CUSTOM_PREFIX",
    "VERDICT_RECORD",
    "ControllerStateReading",
    "EventCollector",
    "PlantStateReading",
    "Rule",
    "RunEvent",
    "Verdict",
    "judge",
    "merge_events",
    "rejudge",
]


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
    "unauthenticated_commands",
    "duplicate_commands",
    "speed_estimate_reinitialising",
    "sample_rate_implausible",
)


class PlantStateReading(Protocol):
    """What :meth:`EventCollector.plant_state` reads of a ``PlantState`` (the message, or its
    :data:`PLANT_STATE_FIELDS` read by layout).  The counters, the e-stop flag and the driver's
    plausibility flags are read when present: a sample without them (an offline sweep's) has
    none of those events."""

    @property
    def step(self) -> SupportsInt: ...
    @property
    def current(self) -> SupportsFloat: ...
    @property
    def tire_speed(self) -> SupportsFloat: ...
    @property
    def roller_speed(self) -> SupportsFloat: ...
    @property
    def over_current_tripped(self) -> object: ...
    @property
    def over_speed_tripped(self) -> object: ...
    @property
    def command_timeout(self) -> object: ...
    @property
    def voltage_clipped(self) -> object: ...
    @property
    def command_rejected(self) -> object: ...


class ControllerStateReading(Protocol):
    """What :meth:`EventCollector.controller_state` reads of a ``ControllerState``."""

    @property
    def step(self) -> SupportsInt: ...
    @property
    def input_fault(self) -> object: ...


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
    #: The plant's ``command_authentication`` (its diagnostics): a scheme, ``none``, or None
    #: (not known: no plant diagnostics, e.g. an offline sweep).
    command_authentication: str | None = None

    def _note(self, cause: str, step: int, count: int | None = None) -> None:
        self._first.setdefault(cause, step)
        if count is None:
            self._count[cause] = self._count.get(cause, 0) + 1
        else:
            self._count[cause] = max(self._count.get(cause, 0), count)

    def set_limits(self, **limits: float) -> None:
        self.limits.update({k: float(v) for k, v in limits.items() if v is not None})

    def set_command_authentication(self, scheme: str | None) -> None:
        """What the plant checks commands with (``blake2b-64``; ``none``: no key)."""
        if scheme:
            self.command_authentication = scheme

    def plant_state(self, state: PlantStateReading) -> None:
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
            (None, "unauthenticated_commands", "unauthenticated_command"),
            (None, "duplicate_commands", "duplicate_command"),
        )
        for counter_flag, counter, cause in counted:
            total = int(getattr(state, counter, 0))
            flagged = bool(getattr(state, counter_flag)) if counter_flag is not None else False
            if flagged or total:
                # The counter is cumulative; the flag may be missed between samples seen.
                self._first.setdefault(cause, step)
                self._count[cause] = max(self._count.get(cause, 0), total, 1 if flagged else 0)

    def controller_state(self, state: ControllerStateReading) -> None:
        step = int(state.step)
        if step <= self.last_step and state.input_fault:
            self._note("input_fault", step)

    def add(self, event: RunEvent) -> None:
        """An event known otherwise (diagnostics, processes, recorder)."""
        self._extra.append(event)

    def _command_source_details(self) -> dict[str, str]:
        """Whose command was applied on the steps that had more than one answer."""
        scheme = self.command_authentication
        if scheme is None:
            return {}
        if scheme == "none":
            return {
                "duplicate_command": "no command key: each step's first answer was applied, "
                "whichever node sent it",
            }
        keyed = f"applied: only the run's controller's commands (command key, {scheme})"
        return {
            "unauthenticated_command": keyed,
            "duplicate_command": "both answers carried the run's command key: the controller's "
            "command repeated, applied once",
        }

    def events(self) -> list[RunEvent]:
        out = list(self._extra)
        if self.command_authentication == "none":
            out.append(
                RunEvent("unauthenticated_run", detail="the plant's command_authentication: none")
            )
        self._detail.update(
            (cause, detail)
            for cause, detail in self._command_source_details().items()
            if cause in self._first
        )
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
