"""``tirebench doctor realtime``: what this PC can hold in real time, measured (ROS-free here).

    tirebench doctor realtime [--rate HZ] [--seconds S]
    tirebench doctor realtime --cached

The check asks a measurement source (:class:`MeasurementSource`; the real one is
:class:`tirebench_bringup.live_measurements.LiveMeasurements`) for the platform's facts, the
timer wake-up latency under each policy available (normal, and fifo where permitted) at the
highest rate, and the bare paced ping-pong at each rate (1000, 500 and 200 Hz, or the one
``--rate``) under each policy; it prints them, the largest rate held and what the PC lacks
(:mod:`tirebench_bringup.machine_check`, :mod:`tirebench_bringup.machine_check_report`), and
keeps the result as this machine's entry of the cache
(:mod:`tirebench_bringup.realtime_doctor_cache`).  ``--cached`` prints that entry instead.

Exit status: 0 when every measurement ran, 1 when one could not (its line says why) or
``--cached`` finds no entry, 2 for bad input.
"""

from __future__ import annotations

import argparse
import datetime as dt
import os
import sys
import time
from collections.abc import Callable, Sequence
from typing import Protocol

from tirebench_bringup.live_measurements import LiveMeasurements
from tirebench_bringup.machine_check import (
    FIFO,
    NORMAL,
    MachineCheck,
    PingPongRun,
    PlatformFacts,
    TimerLatency,
)
from tirebench_bringup.machine_check_report import format_report
from tirebench_bringup.realtime_doctor_cache import (
    CacheError,
    MachineKey,
    cache_dir,
    machine_key,
    read_machine_check,
    write_machine_check,
)

PROGRAM = "tirebench doctor realtime"
DEFAULT_RATES = (1000.0, 500.0, 200.0)
DEFAULT_SECONDS = 2.0  # per ping-pong run; at 1 kHz 2 000 samples: 1 % is 20 of them
TIMER_SECONDS = 1.0  # the timer latency's run (at most the ping-pong's)
RATE_RANGE = (1.0, 10_000.0)
SECONDS_RANGE = (0.2, 10.0)


class MeasurementSource(Protocol):
    """Where a machine check's figures come from (the PC's processes, or a test's fake)."""

    def platform(self) -> PlatformFacts: ...

    def timer_latency(self, policy: str, rate_hz: float, seconds: float) -> TimerLatency: ...

    def ping_pong(
        self, policies: Sequence[str], rates: Sequence[float], seconds: float
    ) -> list[PingPongRun]: ...


def run_machine_check(
    source: MeasurementSource,
    rates: Sequence[float],
    seconds: float,
    key: MachineKey,
    *,
    clock: Callable[[], float] = time.monotonic,
    load_average: Callable[[], tuple[float, float, float]] = os.getloadavg,
    now: Callable[[], dt.datetime] = lambda: dt.datetime.now(dt.UTC),
) -> MachineCheck:
    """Measure with ``source``: the facts, then the timer, then the ping-pong (fifo only where
    the facts permit it)."""
    start, load = clock(), load_average()
    facts = source.platform()
    policies = (NORMAL, FIFO) if facts.fifo_permitted else (NORMAL,)
    timer_seconds = min(seconds, TIMER_SECONDS)
    timer = tuple(source.timer_latency(p, max(rates), timer_seconds) for p in policies)
    runs = tuple(source.ping_pong(policies, rates, seconds))
    return MachineCheck(
        hostname=key.hostname,
        machine_id=key.machine_id,
        kernel_release=key.kernel_release,
        date=now().isoformat(timespec="seconds"),
        load_average=load,
        duration_s=clock() - start,
        seconds_per_run=seconds,
        platform=facts,
        timer=timer,
        ping_pong=runs,
    )


def build_parser() -> argparse.ArgumentParser:
    parser = argparse.ArgumentParser(prog="tirebench doctor", description=__doc__.split("\n\n")[0])
    checks = parser.add_subparsers(dest="check", required=True, metavar="CHECK")
    check = checks.add_parser(
        "realtime",
        help="timer latency, paced ping-pong, kernel and permissions: the largest rate held",
        description=__doc__.split("\n\n")[0],
    )
    check.add_argument(
        "--rate",
        type=float,
        help="measure this rate only [Hz] (default: 1000, 500 and 200)",
    )
    check.add_argument(
        "--seconds",
        type=float,
        default=DEFAULT_SECONDS,
        help=f"length of each ping-pong run [s] (default {DEFAULT_SECONDS:g})",
    )
    check.add_argument(
        "--cached", action="store_true", help="print this machine's last check, measure nothing"
    )
    return parser


def _bad_input(rate: float | None, seconds: float) -> str | None:
    low, high = RATE_RANGE
    if rate is not None and not low <= rate <= high:
        return f"--rate {rate:g}: allowed are {low:g}–{high:g} Hz"
    low, high = SECONDS_RANGE
    if not low <= seconds <= high:
        return f"--seconds {seconds:g}: allowed are {low:g}–{high:g} s"
    return None


def print_cached() -> int:
    key = machine_key()
    try:
        check = read_machine_check(key)
    except CacheError as error:
        print(f"{PROGRAM}: {error}", file=sys.stderr)
        return 1
    if check is None:
        print(
            f"{PROGRAM}: no check cached for {key.hostname} (kernel {key.kernel_release}) in "
            f"{cache_dir()}: run {PROGRAM}",
            file=sys.stderr,
        )
        return 1
    print(format_report(check, cached=True))
    return 0


def main(argv: list[str] | None = None, source: MeasurementSource | None = None) -> int:
    """The command; ``source`` stands in for the PC's measurements (tests)."""
    args = build_parser().parse_args(argv)
    if args.cached:
        return print_cached()
    if (problem := _bad_input(args.rate, args.seconds)) is not None:
        print(f"{PROGRAM}: {problem}", file=sys.stderr)
        return 2
    source = source or LiveMeasurements()
    rates = (args.rate,) if args.rate is not None else DEFAULT_RATES
    print(f"{PROGRAM}: measuring (about {_estimate(rates, args.seconds):.0f} s) ...", flush=True)
    check = run_machine_check(source, rates, args.seconds, machine_key())
    print(format_report(check))
    path = write_machine_check(check)
    print(f"\ncached for this machine in {path} (tirebench doctor realtime --cached)")
    failed = [r for r in check.timer if r.problem] + [r for r in check.ping_pong if r.problem]
    return 1 if failed else 0


def _estimate(rates: Sequence[float], seconds: float) -> float:
    """Seconds the check takes at most policies: start-up, timer, runs."""
    return 4.0 + 2 * min(seconds, TIMER_SECONDS) + 2 * len(rates) * seconds


if __name__ == "__main__":
    sys.exit(main())
