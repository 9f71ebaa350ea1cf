"""What a machine check measured on one PC, and what it concludes (ROS-free).

``tirebench doctor realtime`` (:mod:`tirebench_bringup.realtime_doctor`) fills a
:class:`MachineCheck` from a measurement source: the platform's facts (kernel, cores,
permissions), the timer wake-up latency under each scheduling policy available, and the bare
paced ping-pong of PlantState/MotorCommand at a few rates under each policy.  From those
records alone, without measuring anything, this module derives

- whether a ping-pong run *held* its rate (:attr:`PingPongRun.holds`): fewer than
  ``LATE_LIMIT`` (1 %) of its answers after the next tick, no timed-out tick and no sample
  left unanswered;
- the largest rate held (:func:`held_rate`): the largest *measured* rate at which a run under
  some policy held — nothing is interpolated or extrapolated;
- the options this PC lacks for real time (:func:`missing_options`), one line each.

The records go to JSON and back (:meth:`MachineCheck.to_json`, :meth:`MachineCheck.from_json`)
for the per-machine cache (:mod:`tirebench_bringup.realtime_doctor_cache`).
"""

from __future__ import annotations

import math
from collections.abc import Mapping, Sequence
from dataclasses import asdict, dataclass

NORMAL, FIFO = "normal", "fifo"
POLICIES = (NORMAL, FIFO)
LATE_LIMIT = 0.01  # a run holds its rate with fewer than 1 % of its answers late
TIMEOUT_PERIODS = 5  # the plant's real-time command_timeout: 5 periods
FIFO_PRIORITY = 10  # the bench's default --rt-priority: what a launch asks for, what is measured


def percentile(ordered: Sequence[float], q: float) -> float:
    """The ``q``-th percentile (0–100) of ascending ``ordered``, interpolated linearly between
    the closest ranks (numpy's default rule); NaN when empty."""
    if not ordered:
        return math.nan
    position = (len(ordered) - 1) * q / 100.0
    low = math.floor(position)
    high = min(low + 1, len(ordered) - 1)
    return ordered[low] + (ordered[high] - ordered[low]) * (position - low)


@dataclass(frozen=True)
class Latency:
    """A distribution of durations [µs]: its count, min, median, 99th percentile and max."""

    count: int = 0
    min_us: float = math.nan
    p50_us: float = math.nan
    p99_us: float = math.nan
    max_us: float = math.nan

    @classmethod
    def of(cls, seconds: Sequence[float]) -> Latency:
        ordered = sorted(s * 1e6 for s in seconds)
        if not ordered:
            return cls()
        return cls(
            len(ordered), ordered[0], percentile(ordered, 50), percentile(ordered, 99), ordered[-1]
        )


@dataclass(frozen=True)
class TimerLatency:
    """Wake-up lateness of a thread sleeping to absolute deadlines (as cyclictest measures).

    Attributes:
        policy: normal | fifo.
        rate_hz: deadlines per second.
        lateness: wake-up time minus deadline.
        problem: why the measurement is missing or not at the policy asked ('' = none).
    """

    policy: str
    rate_hz: float
    lateness: Latency
    problem: str = ""

    @classmethod
    def from_json(cls, data: object) -> TimerLatency:
        """The record as ``dataclasses.asdict`` gives it (ValueError: a key missing or wrong)."""
        return _timer(_Fields(data, "timer latency"))


@dataclass(frozen=True)
class PingPongRun:
    """The bare paced ping-pong at one rate under one policy.

    The ping process publishes a PlantState on each tick of its wall-clock period; the pong
    process answers each with a MotorCommand; both take their messages by hand, as the nodes.

    Attributes:
        samples: ticks published.
        late: answers taken after the next tick was published (the plant's late command).
        timed_out: ticks at which the newest answer taken was older than
            ``TIMEOUT_PERIODS`` periods (the plant's command_timeout: 0 V on the bench).
        unanswered: samples whose answer never came (after a drain of 5 periods, ≥ 20 ms).
        round_trip: sample published → its answer taken.
        problem: why the run is missing or not at the policy asked ('' = none).
    """

    policy: str
    rate_hz: float
    samples: int
    late: int
    timed_out: int
    unanswered: int
    round_trip: Latency
    problem: str = ""

    @classmethod
    def from_json(cls, data: object) -> PingPongRun:
        """The record as ``dataclasses.asdict`` gives it (ValueError: a key missing or wrong)."""
        return _ping_pong(_Fields(data, "ping-pong run"))

    @property
    def late_share(self) -> float:
        return self.late / self.samples if self.samples else math.nan

    @property
    def holds(self) -> bool:
        """< 1 % late, no timed-out tick, nothing unanswered, measured as asked."""
        return (
            not self.problem
            and self.samples > 0
            and self.late_share < LATE_LIMIT
            and self.timed_out == 0
            and self.unanswered == 0
        )


@dataclass(frozen=True)
class PlatformFacts:
    """What the kernel and the process limits say, read once.

    Attributes:
        preemption: the kernel's preemption model as found (``uname -v``, the kernel command
            line's ``preempt=``, debugfs when readable).
        isolated_cpus, nohz_full_cpus: the kernel's lists ('' = none).
        fifo_permitted, fifo_detail: whether a thread could switch to SCHED_FIFO, and why.
        mlock_permitted, mlock_detail: whether a child could lock all its memory without a
            limit a node would hit, and why.
        rt_runtime_us, rt_period_us: RT throttling (/proc/sys/kernel/sched_rt_*; runtime -1:
            off; period 0: not readable).
        niceness: this process's nice value, which the measurement's processes inherit (the
            normal policy runs at it).
    """

    hostname: str
    kernel_release: str
    kernel_version: str
    preempt_rt: bool
    preemption: str
    cpu_count: int
    isolated_cpus: str
    nohz_full_cpus: str
    fifo_permitted: bool
    fifo_detail: str
    mlock_permitted: bool
    mlock_detail: str
    rt_runtime_us: int
    rt_period_us: int
    niceness: int

    @property
    def rt_throttling(self) -> str:
        if self.rt_period_us <= 0:
            return "unknown (/proc/sys/kernel/sched_rt_period_us not readable)"
        if self.rt_runtime_us < 0 or self.rt_runtime_us >= self.rt_period_us:
            return (
                f"off (sched_rt_runtime_us {self.rt_runtime_us} of {self.rt_period_us}): "
                "only RLIMIT_RTTIME bounds a runaway real-time loop"
            )
        share = self.rt_runtime_us / self.rt_period_us
        return f"on (real-time tasks get at most {share:.0%} of each core)"


@dataclass(frozen=True)
class HeldRate:
    """The largest measured rate a run held, and under which policy (None: none held)."""

    rate_hz: float | None
    policy: str
    measured_rates: tuple[float, ...]


@dataclass(frozen=True)
class MachineCheck:
    """One machine check: where, when, what was measured (module docstring)."""

    hostname: str
    machine_id: str
    kernel_release: str
    date: str  # ISO 8601, UTC, of the check's end
    load_average: tuple[float, float, float]  # at the check's start
    duration_s: float
    seconds_per_run: float
    platform: PlatformFacts
    timer: tuple[TimerLatency, ...]
    ping_pong: tuple[PingPongRun, ...]

    @property
    def held(self) -> HeldRate:
        return held_rate(self.ping_pong)

    @property
    def missing(self) -> list[str]:
        return missing_options(self.platform)

    def to_json(self) -> dict[str, object]:
        return asdict(self)

    @classmethod
    def from_json(cls, data: object) -> MachineCheck:
        """The check :meth:`to_json` wrote.

        Raises:
            ValueError: a key is missing or of the wrong type (named).
        """
        top = _Fields(data, "machine check")
        return cls(
            hostname=top.text("hostname"),
            machine_id=top.text("machine_id"),
            kernel_release=top.text("kernel_release"),
            date=top.text("date"),
            load_average=_three(top.numbers("load_average")),
            duration_s=top.number("duration_s"),
            seconds_per_run=top.number("seconds_per_run"),
            platform=_platform(top.mapping("platform")),
            timer=tuple(_timer(item) for item in top.mappings("timer")),
            ping_pong=tuple(_ping_pong(item) for item in top.mappings("ping_pong")),
        )


def held_rate(runs: Sequence[PingPongRun]) -> HeldRate:
    """The largest measured rate at which a run held (:attr:`PingPongRun.holds`); between
    policies holding the same rate, normal (it needs nothing of the machine)."""
    rates = tuple(sorted({run.rate_hz for run in runs}, reverse=True))
    held = [run for run in runs if run.holds]
    if not held:
        return HeldRate(None, "", rates)
    best = max(held, key=lambda run: (run.rate_hz, run.policy == NORMAL))
    return HeldRate(best.rate_hz, best.policy, rates)


def missing_options(facts: PlatformFacts) -> list[str]:
    """What this PC lacks for real time, one line each (README, "Running in real time")."""
    missing = []
    if not facts.preempt_rt:
        missing.append(
            f"no PREEMPT_RT kernel (this one: {facts.preemption}): install one "
            "(Ubuntu's linux-realtime, or a PREEMPT_RT build)"
        )
    if not facts.isolated_cpus:
        missing.append(
            "no isolated cores (/sys/devices/system/cpu/isolated is empty): "
            "isolcpus=2,3 rcu_nocbs=2,3 on the kernel command line, then --cpu plant=2,…"
        )
    if not facts.nohz_full_cpus:
        missing.append(
            "no nohz_full cores (no tick-free cores for the control path): "
            "nohz_full=2,3 on the kernel command line"
        )
    if not facts.fifo_permitted:
        missing.append(
            f"SCHED_FIFO not permitted ({facts.fifo_detail}): run as root or set RLIMIT_RTPRIO "
            "(rtprio 95 for the user's group in /etc/security/limits.d/)"
        )
    if not facts.mlock_permitted:
        missing.append(
            f"memory lock not available ({facts.mlock_detail}): memlock unlimited in "
            "/etc/security/limits.d/ (or root)"
        )
    return missing


class _Fields:
    """A JSON object read key by key with the type each key must have."""

    def __init__(self, data: object, where: str) -> None:
        if not isinstance(data, Mapping):
            raise ValueError(f"{where}: expected an object, got {type(data).__name__}")
        self.data: Mapping[object, object] = data
        self.where = where

    def _get(self, key: str) -> object:
        if key not in self.data:
            raise ValueError(f"{self.where}: no {key!r}")
        return self.data[key]

    def _wrong(self, key: str, expected: str) -> ValueError:
        return ValueError(f"{self.where}: {key!r} = {self.data[key]!r} is not {expected}")

    def text(self, key: str) -> str:
        value = self._get(key)
        if not isinstance(value, str):
            raise self._wrong(key, "a string")
        return value

    def number(self, key: str) -> float:
        value = self._get(key)
        if value is None:  # NaN is written as null by strict JSON writers
            return math.nan
        if isinstance(value, bool) or not isinstance(value, int | float):
            raise self._wrong(key, "a number")
        return float(value)

    def integer(self, key: str) -> int:
        value = self._get(key)
        if isinstance(value, bool) or not isinstance(value, int):
            raise self._wrong(key, "an integer")
        return value

    def flag(self, key: str) -> bool:
        value = self._get(key)
        if not isinstance(value, bool):
            raise self._wrong(key, "true or false")
        return value

    def _list(self, key: str) -> list[object]:
        value = self._get(key)
        if not isinstance(value, list):
            raise self._wrong(key, "a list")
        return value

    def numbers(self, key: str) -> list[float]:
        values = self._list(key)
        if not all(isinstance(v, int | float) and not isinstance(v, bool) for v in values):
            raise self._wrong(key, "a list of numbers")
        return [float(v) for v in values if isinstance(v, int | float)]

    def mapping(self, key: str) -> _Fields:
        return _Fields(self._get(key), f"{self.where}.{key}")

    def mappings(self, key: str) -> list[_Fields]:
        return [_Fields(v, f"{self.where}.{key}[{i}]") for i, v in enumerate(self._list(key))]


def _three(values: list[float]) -> tuple[float, float, float]:
    if len(values) != 3:
        raise ValueError(f"machine check: load_average {values!r} is not three numbers")
    return values[0], values[1], values[2]


def _latency(fields: _Fields) -> Latency:
    return Latency(
        count=fields.integer("count"),
        min_us=fields.number("min_us"),
        p50_us=fields.number("p50_us"),
        p99_us=fields.number("p99_us"),
        max_us=fields.number("max_us"),
    )


def _timer(fields: _Fields) -> TimerLatency:
    return TimerLatency(
        policy=fields.text("policy"),
        rate_hz=fields.number("rate_hz"),
        lateness=_latency(fields.mapping("lateness")),
        problem=fields.text("problem"),
    )


def _ping_pong(fields: _Fields) -> PingPongRun:
    return PingPongRun(
        policy=fields.text("policy"),
        rate_hz=fields.number("rate_hz"),
        samples=fields.integer("samples"),
        late=fields.integer("late"),
        timed_out=fields.integer("timed_out"),
        unanswered=fields.integer("unanswered"),
        round_trip=_latency(fields.mapping("round_trip")),
        problem=fields.text("problem"),
    )


def _platform(fields: _Fields) -> PlatformFacts:
    return PlatformFacts(
        hostname=fields.text("hostname"),
        kernel_release=fields.text("kernel_release"),
        kernel_version=fields.text("kernel_version"),
        preempt_rt=fields.flag("preempt_rt"),
        preemption=fields.text("preemption"),
        cpu_count=fields.integer("cpu_count"),
        isolated_cpus=fields.text("isolated_cpus"),
        nohz_full_cpus=fields.text("nohz_full_cpus"),
        fifo_permitted=fields.flag("fifo_permitted"),
        fifo_detail=fields.text("fifo_detail"),
        mlock_permitted=fields.flag("mlock_permitted"),
        mlock_detail=fields.text("mlock_detail"),
        rt_runtime_us=fields.integer("rt_runtime_us"),
        rt_period_us=fields.integer("rt_period_us"),
        niceness=fields.integer("niceness"),
    )
