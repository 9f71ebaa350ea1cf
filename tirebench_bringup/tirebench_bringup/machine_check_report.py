"""A machine check as the text ``tirebench doctor realtime`` prints (ROS-free, pure)."""

from __future__ import annotations

import math

from tirebench_bringup.machine_check import (
    FIFO_PRIORITY,
    LATE_LIMIT,
    TIMEOUT_PERIODS,
    HeldRate,
    MachineCheck,
    PingPongRun,
    PlatformFacts,
    TimerLatency,
)


def _us(value: float) -> str:
    return "-" if math.isnan(value) else f"{value:.0f}"


def _hz(rate: float) -> str:
    return f"{rate:g} Hz"


def held_rate_line(held: HeldRate) -> str:
    """The figure and how it is derived from the measured runs."""
    rates = ", ".join(f"{rate:g}" for rate in held.measured_rates) + " Hz"
    rule = (
        f"the largest of the measured rates ({rates}) at which the ping-pong under one policy "
        f"had < {LATE_LIMIT * 100:g} % of its answers after the next tick, no tick at which the "
        f"newest answer was older than {TIMEOUT_PERIODS} periods and no sample unanswered; "
        "no rate between or above them was measured"
    )
    if held.rate_hz is None:
        lowest = _hz(min(held.measured_rates)) if held.measured_rates else "any rate"
        return f"largest rate held: none measured (below {lowest})\n  = {rule}"
    return f"largest rate held: {_hz(held.rate_hz)} under {held.policy}\n  = {rule}"


def _platform_lines(facts: PlatformFacts) -> list[str]:
    kernel = facts.preemption + ("" if facts.preempt_rt else ", not PREEMPT_RT")
    fifo = "permitted" if facts.fifo_permitted else "not permitted"
    mlock = "permitted" if facts.mlock_permitted else "not available"
    return [
        "platform",
        f"  kernel          {kernel}",
        f"  isolated cores  {facts.isolated_cpus or 'none'}",
        f"  nohz_full       {facts.nohz_full_cpus or 'none'}",
        f"  SCHED_FIFO      {fifo} ({facts.fifo_detail})",
        f"  memory lock     {mlock} ({facts.mlock_detail})",
        f"  RT throttling   {facts.rt_throttling}",
        f"  niceness        {facts.niceness} (this process's: what a launch from here gets)",
    ]


def _timer_lines(timers: tuple[TimerLatency, ...]) -> list[str]:
    rates = sorted({t.rate_hz for t in timers})
    lines = [
        "timer wake-up latency: one thread sleeping to absolute deadlines (clock_nanosleep) "
        f"at {', '.join(_hz(r) for r in rates)}, µs late; normal = SCHED_OTHER as started, "
        f"fifo = SCHED_FIFO {FIFO_PRIORITY}",
        f"  {'policy':<8}{'wake-ups':>9}{'min':>8}{'p50':>8}{'p99':>8}{'max':>9}",
    ]
    for timer in timers:
        late = timer.lateness
        lines.append(
            f"  {timer.policy:<8}{late.count:>9}{_us(late.min_us):>8}{_us(late.p50_us):>8}"
            f"{_us(late.p99_us):>8}{_us(late.max_us):>9}"
            + (f"   {timer.problem}" if timer.problem else "")
        )
    return lines


def _ping_pong_lines(runs: tuple[PingPongRun, ...], seconds: float) -> list[str]:
    lines = [
        "paced ping-pong PlantState -> MotorCommand: two processes over DDS on loopback, taking "
        f"by hand, {seconds:g} s a run",
        f"  {'policy':<8}{'rate Hz':>8}{'samples':>9}{'late':>7}{'late %':>8}{'timed out':>11}"
        f"{'unanswered':>12}{'rtt p50 µs':>12}{'rtt p99 µs':>12}{'held':>6}",
    ]
    problems = []
    for run in runs:
        share = "-" if math.isnan(run.late_share) else f"{run.late_share * 100:.2f}"
        lines.append(
            f"  {run.policy:<8}{run.rate_hz:>8g}{run.samples:>9}{run.late:>7}{share:>8}"
            f"{run.timed_out:>11}{run.unanswered:>12}{_us(run.round_trip.p50_us):>12}"
            f"{_us(run.round_trip.p99_us):>12}{'yes' if run.holds else 'no':>6}"
        )
        if run.problem:
            problems.append(f"  {run.policy} at {_hz(run.rate_hz)}: {run.problem}")
    return lines + problems


def format_report(check: MachineCheck, cached: bool = False) -> str:
    """The whole report: platform, timer latency, ping-pong, the figure, what is missing."""
    facts = check.platform
    load = " ".join(f"{value:.2f}" for value in check.load_average)
    head = (
        f"tirebench doctor realtime{' (cached)' if cached else ''}: {check.hostname} "
        f"(kernel {check.kernel_release}, {facts.cpu_count} cores), {check.date}, "
        f"{check.duration_s:.1f} s, load average {load} at the start"
    )
    missing = check.missing
    lines = [
        head,
        "",
        *_platform_lines(facts),
        "",
        *_timer_lines(check.timer),
        "",
        *_ping_pong_lines(check.ping_pong, check.seconds_per_run),
        "",
        held_rate_line(check.held),
        "",
        "missing for real time:" + ("" if missing else " nothing"),
        *(f"  - {line}" for line in missing),
    ]
    return "\n".join(lines)
