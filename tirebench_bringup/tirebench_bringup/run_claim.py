"""One run per namespace: the claim a launch makes before it starts anything, and who wins.

A launch claims the namespace its nodes run in (``/tirebench`` on its ROS
domain) before it heartbeats or starts a node.  The rule: **the launch that
claimed first runs; every later one exits 2 naming the run that holds the
namespace; a running launch ignores every claim younger than its own**, so
a second launch never disturbs it.  A claim is (``claimed_at``, ``run_id``):
the wall-clock time the claim was taken, then the run id as the tie-break,
so two launchers comparing the same two claims always agree on the order.

Two ways of hearing a claim, one rule:

- the host lock (:mod:`tirebench_bringup.host_lock`): an exclusive
  ``fcntl.flock`` per (network namespace, domain, namespace) holding the
  claim.  The kernel decides at once which of two launches on one host came
  first — no discovery, no wait, whatever the delay between them.
- the graph claim (:class:`tirebench_bringup.run_guard.RunScout`): the same
  claim on a latched topic (reliable, transient-local) in the namespace, for
  launches the lock cannot see: on other hosts of a bench spread over a
  network (``--discovery-range subnet``), or of another user.  A newcomer
  listens a bounded discovery window (longer while the graph lists a
  launcher whose claim it has not heard) before it heartbeats or starts
  anything, and judges what it heard again before it resets anything
  (:class:`ClaimLedger`).

Why both: the lock is exact and instant but sees one host only; the graph
claim sees every host but only once DDS discovery delivers it (a second or
more on a loaded machine).  For two launches on one host — the common
race — the lock decides, with no wait; the graph claim never contradicts
it (the lock's holder claimed first, and its claim says so).

The claim time is the wall clock: on different hosts a skewed clock can
misjudge which came first, never make the two disagree (both order the
same two claims).

ROS-free: the claims, their order, what was heard of other runs and what it
means (:class:`ClaimLedger`).
"""

from __future__ import annotations

import datetime as _dt
import os
import socket
import time
from collections.abc import Mapping
from dataclasses import dataclass, field

#: The keys of a claim as text (the lock file's line, the claim message's key/values).
CLAIM_KEYS = ("run_id", "claimed_at_ns", "host", "pid")


@dataclass(frozen=True)
class Claim:
    """One launch's claim of a namespace."""

    run_id: int
    claimed_at_ns: int  # time.time_ns() when the claim was taken (the host lock acquired)
    host: str
    pid: int

    @classmethod
    def now(cls, run_id: int) -> Claim:
        return cls(run_id, time.time_ns(), socket.gethostname(), os.getpid())

    @property
    def run_hex(self) -> str:
        return f"{self.run_id:016x}"

    @property
    def order(self) -> tuple[int, int]:
        """Earlier claims first; the run id breaks a tie (both sides compute the same order)."""
        return (self.claimed_at_ns, self.run_id)

    def precedes(self, other: Claim) -> bool:
        return self.order < other.order

    def describe(self) -> str:
        when = _dt.datetime.fromtimestamp(self.claimed_at_ns / 1e9).isoformat(
            sep=" ", timespec="milliseconds"
        )
        return f"run {self.run_hex} (launcher pid {self.pid} on host {self.host}, claimed {when})"

    def to_values(self) -> dict[str, str]:
        return {
            "run_id": self.run_hex,
            "claimed_at_ns": str(self.claimed_at_ns),
            "host": self.host,
            "pid": str(self.pid),
        }

    @classmethod
    def from_values(cls, values: Mapping[str, str]) -> Claim | None:
        """The claim ``values`` carry; None if they are not a claim (a foreign or damaged one)."""
        try:
            return cls(
                int(values["run_id"], 16),
                int(values["claimed_at_ns"]),
                values["host"],
                int(values["pid"]),
            )
        except (KeyError, ValueError):
            return None

    def to_line(self) -> str:
        return " ".join(f"{key}={value}" for key, value in self.to_values().items()) + "\n"

    @classmethod
    def from_line(cls, line: str) -> Claim | None:
        values = {}
        for part in line.split():
            key, _, value = part.partition("=")
            values[key] = value
        return cls.from_values(values)




@dataclass
class Refusal:
    """Why a launch must not run: another run holds its namespace (empty: nothing does)."""

    holder: Claim | None = None  # the oldest claim older than this launch's
    runs: set[str] = field(default_factory=set)  # runs heard running whose claim was not heard
    nodes: dict[str, str] = field(default_factory=dict)  # "/tirebench/plant" -> "lifeline of ..."

    def __bool__(self) -> bool:
        return bool(self.holder or self.runs or self.nodes)

    def describe(self) -> str:
        if self.holder is not None:
            return f"{self.holder.describe()} holds the namespace"
        parts = [f"run {run} (its launcher's heartbeat or nodes)" for run in sorted(self.runs)]
        parts += [f"node {name} ({what})" for name, what in sorted(self.nodes.items())]
        return "; ".join(parts)


@dataclass
class _Heard:
    first: float  # monotonic time first heard
    last: float  # and last


class ClaimLedger:
    """What one launch has heard of other runs on its graph, judged by the claim rule.

    Fed by :class:`tirebench_bringup.run_guard.RunScout` (claims, launchers' heartbeats,
    nodes' ``/diagnostics``), asked with monotonic times ``now``:

    - a claim older than this launch's: that run holds the namespace (refuse);
    - a younger claim: ignored — that launch refuses when it hears this one's; its nodes
      (if it started some before hearing it) are :meth:`yielding` until they are gone;
    - a run heard running (heartbeat, or nodes watching its lifeline) whose claim has
      not arrived ``claim_grace`` seconds after it was first heard: refuse (a launcher
      killed with SIGKILL leaves nodes for up to 2 s, and no claim);
    - nodes started by hand (no lifeline): refuse, unless the launch attaches to them.

    Args:
        own: this launch's claim.
        claim_grace: [s] how long a run may be heard running before its claim.
        recent: [s] a run's nodes count as present this long after their last report
            (they report once a second).
    """

    def __init__(self, own: Claim, claim_grace: float = 1.0, recent: float = 1.5) -> None:
        self.own = own
        self.claim_grace = claim_grace
        self.recent = recent
        self.claims: dict[str, Claim] = {}
        self.running: dict[str, _Heard] = {}  # run hex -> heard running
        self.nodes: dict[tuple[str, str], tuple[str, float]] = {}  # (name, lifeline) -> run, last

    def hear_claim(self, claim: Claim) -> None:
        if claim.run_id != self.own.run_id:
            self.claims[claim.run_hex] = claim

    def hear_heartbeat(self, run_hex: str, now: float) -> None:
        if run_hex != self.own.run_hex:
            self._heard_running(run_hex, now)

    def hear_node(self, name: str, lifeline: str, run_id: str, now: float) -> None:
        """A tirebench node's report: its name, the lifeline it watches ('' = started by
        hand) and the run it runs."""
        if lifeline == self.own.run_hex:
            return
        self.nodes[(name, lifeline)] = (run_id, now)
        if lifeline:
            self._heard_running(lifeline, now)

    def _heard_running(self, run_hex: str, now: float) -> None:
        heard = self.running.setdefault(run_hex, _Heard(now, now))
        heard.last = now

    def knows(self, run_hex: str) -> bool:
        """Whether the claim of ``run_hex`` was heard."""
        return run_hex in self.claims

    def holder(self) -> Claim | None:
        """The oldest claim older than this launch's, if one was heard."""
        older = [c for c in self.claims.values() if c.precedes(self.own)]
        return min(older, key=lambda c: c.order) if older else None

    def unclaimed(self) -> dict[str, float]:
        """Runs heard running without their claim: run hex -> when first heard."""
        return {run: h.first for run, h in self.running.items() if run not in self.claims}

    def yielding(self, now: float) -> set[str]:
        """Younger claimed runs whose nodes or heartbeat were heard within ``recent`` s."""
        return {
            run
            for run, heard in self.running.items()
            if run in self.claims and now - heard.last < self.recent
        }

    def refusal(self, now: float, attach: bool = False) -> Refusal:
        """Why this launch must not run, as far as heard by ``now`` (empty: nothing yet)."""
        holder = self.holder()
        if holder is not None:
            return Refusal(holder=holder)
        runs = {run for run, first in self.unclaimed().items() if now - first >= self.claim_grace}
        nodes = {}
        for (name, lifeline), (run_id, _last) in self.nodes.items():
            if lifeline and lifeline not in runs:
                continue
            if not lifeline and attach:
                continue  # --attach: nodes started by hand are what it runs on
            who = f"lifeline of run {lifeline}" if lifeline else "started by hand, no lifeline"
            if run_id and set(run_id) != {"0"}:
                who += f", running run {run_id}"
            nodes[f"/tirebench/{name}"] = who
        return Refusal(runs=runs, nodes=nodes)

    def settled_by(self) -> float:
        """The monotonic time by which every run heard so far without its claim is judged."""
        return max(self.unclaimed().values(), default=-float("inf")) + self.claim_grace
