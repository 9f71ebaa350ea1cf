"""The run verdict a bag carries: its causes, events, the verdict and their record form.

A tirebench bag may hold the judgement of its run: the MCAP metadata record
:data:`VERDICT_RECORD` (the recorder writes it as the run ends) and the same entries in
``metadata.yaml`` custom_data under :data:`VERDICT_CUSTOM_PREFIX`.  This module is that record's
format, so that the bag library decodes it on its own (:attr:`.loader.Bag.verdict`):

- :data:`POLICY` — every cause a verdict may name, with its rule (``invalidates``, ``share``,
  ``counted``) and what it means; a record naming another cause does not decode.  The table is
  here, with the record, because a decoded verdict describes itself by it
  (:meth:`RunEvent.describe`, :meth:`Verdict.summary_lines`);
- :class:`RunEvent` — one cause seen in a run: first plant step k, count, measured value and limit;
- :class:`Verdict` — valid or not, which causes invalidated it, the steps and the share limit it
  was judged with; :meth:`Verdict.to_record` / :meth:`Verdict.from_record` and the custom_data
  form.

Judging a run — merging the events of several sources and applying the rules to a run's steps —
and finding the events in the bench's messages belong to the launcher
(``tirebench_bringup.verdict``), which builds these records.  The table of causes and rules is in
that module's docstring.
"""

from __future__ import annotations

from collections.abc import Mapping
from dataclasses import dataclass

import yaml

from .scalars import integer, real

VERDICT_RECORD = "tirebench_verdict"
VERDICT_CUSTOM_PREFIX = "tirebench.verdict"
#: The share of a run's steps above which ``share`` causes invalidate (``tirebench launch
#: --max-share``), and what a record without ``max_share`` was judged with.
DEFAULT_MAX_SHARE = 0.01

INVALIDATES, SHARE, COUNTED = "invalidates", "share", "counted"


@dataclass(frozen=True)
class Rule:
    """How one cause is judged (``kind``: :data:`INVALIDATES`, :data:`SHARE`, :data:`COUNTED`)."""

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
    "unauthenticated_command": Rule(
        INVALIDATES,
        "commands echoing this run's samples without its command key: a second command source "
        "(rejected, never applied; each step ran at the run's controller's command or timed out)",
    ),
    "duplicate_command": Rule(
        INVALIDATES,
        "second answers for one step (rejected; the step's first answer was applied)",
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
    "parameter_change": Rule(
        INVALIDATES,
        "parameters changed during the run (launched without --allow-retune): "
        "step, node, old -> new",
    ),
    "out_of_order": Rule(COUNTED, "repeated or late step numbers in the recording"),
    "retune": Rule(
        COUNTED,
        "parameters changed during the run, allowed by --allow-retune: step, node, old -> new",
    ),
    "refused_request": Rule(
        COUNTED,
        "requests refused while the maneuver ran (a start, reset or loosening change, from "
        "anyone): notices",
    ),
    "unauthenticated_run": Rule(
        COUNTED,
        "the plant checked no command key (nodes started without one): a command echoing this "
        "run's samples would have been applied, whichever node sent it",
    ),
}

#: One event as its record stores it (a YAML mapping in the record's ``events`` list).
EventEntry = dict[str, str | int | float | None]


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

    def to_dict(self) -> EventEntry:
        out: EventEntry = {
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
    def from_dict(cls, data: Mapping[str, object]) -> RunEvent:
        value, limit = data.get("value"), data.get("limit")
        first = data.get("first_step")
        return cls(
            cause=str(data["cause"]),
            first_step=None if first is None else integer(first),
            count=integer(data.get("count", 1)),
            detail=str(data.get("detail", "") or ""),
            value=None if value is None else real(value),
            limit=None if limit is None else real(limit),
        )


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
