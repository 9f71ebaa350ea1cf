"""One run per namespace: the claim a launch makes before it starts anything, and who wins.

A launch claims the namespace its nodes run in (``/tirebench`` on its ROS
domain) before it heartbeats or starts a node.  The rule: **of two launches,
the one started first runs, unless the other is running already; the other
exits 2 naming the run that holds the namespace**.  A claim is the launch's
start time (its process's, from ``/proc``), its run id as the tie-break —
two launchers comparing the same two claims always agree — and its state:
``starting`` until its last check before the reset, ``running`` from then
on.  A running launch listens to no claim any more: a second launch never
disturbs it.

Why the process's start time and not the moment of claiming: a launch
claims after its imports (2–3 s of CPU, 10 s on a loaded machine), and of
two launches started 0.1 s apart the second claimed first in 1 of 8 tries
at load 6 (measured with the claim taken then); the start time is when the
user started it, whatever the imports cost.  A launch that started later
and claimed earlier learns of the earlier one while it listens (below) and
gives way before it has started anything.

Two ways of hearing a claim, one rule:

- the host's claims (:mod:`tirebench_bringup.host_claims`): a file per live
  launch under this user's runtime directory, keyed by the network
  namespace, the domain and the ROS namespace, each held with ``fcntl.flock``
  by its launch (the kernel frees it however the launch ends, SIGKILL too).
  Read at once, no discovery: of two launches on one host the later one
  refuses as soon as it has claimed, without joining the graph.
- the graph claim (:class:`tirebench_bringup.run_guard.RunScout`): the same
  claim on a latched topic (reliable, transient-local) in the namespace, for
  launches the files cannot see: on other hosts of a bench spread over a
  network (``--discovery-range subnet``), or of another user.

Either way a newcomer listens a bounded window (``domain_check``, 1.5 s;
longer while the graph lists a launcher whose claim it has not heard) before
it heartbeats or starts anything, and judges what it heard again before it
resets anything (:class:`ClaimLedger`).  The window is what lets a launch
started earlier but slower to claim be heard; it is the one fixed wait, and
the graph needs it anyway (discovery takes a second or more on a loaded
machine).  A claim heard late — the launch may have started its nodes while
it listened — still decides the same way: the loser stops its nodes before
any reset, and the winner waits for them to go (``yield_wait``).

The start time is the wall clock: on different hosts a skewed clock can
misjudge which came first, never make the two disagree (both order the same
two claims).

ROS-free: the claims, their order, what was heard of other runs and what it
means (:class:`ClaimLedger`).
"""

from __future__ import annotations

import datetime as _dt
import os
import socket
import time
from collections.abc import Mapping
from dataclasses import dataclass, field, replace
from pathlib import Path


def process_start_ns() -> int:
    """When this process started, wall clock [ns] (``/proc``: boot time + the process's start
    in clock ticks, 10 ms); the current time where ``/proc`` cannot say."""
    try:
        fields = Path("/proc/self/stat").read_text().rsplit(")", 1)[1].split()
        ticks = int(fields[19])  # field 22, starttime (fields after the name begin at 3)
        boot = next(
            int(line.split()[1])
            for line in Path("/proc/stat").read_text().splitlines()
            if line.startswith("btime ")
        )
    except (OSError, IndexError, ValueError, StopIteration):
        return time.time_ns()
    return boot * 1_000_000_000 + ticks * 1_000_000_000 // os.sysconf("SC_CLK_TCK")


@dataclass(frozen=True)
class Claim:
    """One launch's claim of a namespace."""

    run_id: int
    started_ns: int  # when the launch started (its process; wall clock, ns)
    host: str
    pid: int
    running: bool = False  # past its last check: it resets and runs, nobody displaces it

    @classmethod
    def of_this_process(cls, run_id: int) -> Claim:
        return cls(run_id, process_start_ns(), socket.gethostname(), os.getpid())

    def as_running(self) -> Claim:
        return replace(self, running=True)

    @property
    def run_hex(self) -> str:
        return f"{self.run_id:016x}"

    @property
    def order(self) -> tuple[int, int]:
        """Earlier launches first; the run id breaks a tie (both sides compute one order)."""
        return (self.started_ns, self.run_id)

    def precedes(self, other: Claim) -> bool:
        return self.order < other.order

    def describe(self) -> str:
        when = _dt.datetime.fromtimestamp(self.started_ns / 1e9).isoformat(
            sep=" ", timespec="milliseconds"
        )
        state = "running" if self.running else "starting"
        return (
            f"run {self.run_hex} ({state}; launcher pid {self.pid} on host {self.host}, "
            f"started {when})"
        )

    def to_values(self) -> dict[str, str]:
        return {
            "run_id": self.run_hex,
            "started_ns": str(self.started_ns),
            "host": self.host,
            "pid": str(self.pid),
            "state": "running" if self.running else "starting",
        }

    @classmethod
    def from_values(cls, values: Mapping[str, str]) -> Claim | None:
        """The claim ``values`` carry; None if they are not a claim (a foreign or damaged one)."""
        try:
            state = values["state"]
            if state not in ("starting", "running"):
                return None
            return cls(
                int(values["run_id"], 16),
                int(values["started_ns"]),
                values["host"],
                int(values["pid"]),
                running=state == "running",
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

    holder: Claim | None = None  # the run that holds the namespace (a claim that beats this one)
    runs: set[str] = field(default_factory=set)  # runs heard running whose claim was not heard
    nodes: dict[str, str] = field(default_factory=dict)  # "/tirebench/plant" -> "lifeline of ..."

    def __bool__(self) -> bool:
        return bool(self.holder or self.runs or self.nodes)

    def describe(self) -> str:
        if self.holder is not None:
            return self.holder.describe()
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
        """The run that holds the namespace against this launch, if one was heard: a running
        one (whenever it started: a running launch is never displaced), else the oldest
        launch that started before this one."""
        running = [c for c in self.claims.values() if c.running]
        older = [c for c in self.claims.values() if c.precedes(self.own)]
        beats = running or older
        return min(beats, key=lambda c: c.order) if beats else None

    def unclaimed(self) -> dict[str, float]:
        """Runs heard running without their claim: run hex -> when first heard."""
        return {run: h.first for run, h in self.running.items() if run not in self.claims}

    def yielding(self, now: float) -> set[str]:
        """Runs this one beats whose nodes or heartbeat were heard within ``recent`` s (their
        launcher stops them once it hears this claim)."""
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
