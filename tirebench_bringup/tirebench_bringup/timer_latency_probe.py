"""Timer wake-up latency, as cyclictest measures it; a child process of the machine check.

``python -m tirebench_bringup.timer_latency_probe --policy fifo --rate 1000 --seconds 1``
sleeps to absolute deadlines one period apart (``clock_nanosleep(CLOCK_MONOTONIC,
TIMER_ABSTIME)`` through libc; ``time.sleep`` to the deadline where libc has none) and
measures how late each wake-up is; it prints one JSON line (:class:`TimerLatency`'s fields).

Bounded: the loop sleeps the whole of each period; it runs ``--seconds`` (at most 10 s);
under fifo it runs with the nodes' real-time bounds (:func:`tirebench_node.realtime.apply`:
RLIMIT_RTTIME, the SIGXCPU demoter); the parent kills it if it overstays.
"""

from __future__ import annotations

import argparse
import ctypes
import ctypes.util
import json
import sys
import time
from collections.abc import Callable
from dataclasses import asdict

from tirebench_bringup.machine_check import FIFO, FIFO_PRIORITY, NORMAL, Latency, TimerLatency
from tirebench_node import realtime

MAX_SECONDS = 10.0
CLOCK_MONOTONIC, TIMER_ABSTIME = 1, 1  # <time.h>


class _Timespec(ctypes.Structure):
    _fields_ = [("tv_sec", ctypes.c_long), ("tv_nsec", ctypes.c_long)]


def absolute_sleeper() -> Callable[[int], None]:
    """A function sleeping until a CLOCK_MONOTONIC time [ns] (what ``time.monotonic_ns`` reads)."""
    libc = ctypes.CDLL(ctypes.util.find_library("c") or None, use_errno=True)
    nanosleep = getattr(libc, "clock_nanosleep", None)
    if nanosleep is None:
        return lambda deadline_ns: time.sleep(max(deadline_ns - time.monotonic_ns(), 0) / 1e9)
    request = _Timespec()

    def sleep_until(deadline_ns: int) -> None:
        request.tv_sec, request.tv_nsec = divmod(deadline_ns, 1_000_000_000)
        # EINTR (a signal) returns early: the lateness is then negative, kept as measured.
        nanosleep(CLOCK_MONOTONIC, TIMER_ABSTIME, ctypes.byref(request), None)

    return sleep_until


def measure(rate_hz: float, seconds: float) -> list[float]:
    """Lateness [s] of each wake-up, ``rate_hz`` deadlines a second for ``seconds``."""
    period_ns = round(1e9 / rate_hz)
    sleep_until = absolute_sleeper()
    count = max(round(rate_hz * seconds), 1)
    late = [0.0] * count
    deadline = time.monotonic_ns() + period_ns
    for index in range(count):
        sleep_until(deadline)
        late[index] = (time.monotonic_ns() - deadline) / 1e9
        deadline += period_ns
    return late


def run(policy: str, rate_hz: float, seconds: float) -> TimerLatency:
    problem = ""
    if policy == FIFO:
        applied = realtime.apply(realtime.RealtimeOptions(policy="fifo", priority=FIFO_PRIORITY))
        if applied.policy != "fifo":
            problem = "; ".join(applied.problems) or f"ran under {applied.policy}"
    lateness = Latency.of(measure(rate_hz, seconds))
    if realtime.demoted:
        problem = "demoted to SCHED_OTHER during the measurement (RLIMIT_RTTIME)"
    return TimerLatency(policy, rate_hz, lateness, problem)


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--policy", choices=(NORMAL, FIFO), required=True)
    parser.add_argument("--rate", type=float, required=True)
    parser.add_argument("--seconds", type=float, required=True)
    args = parser.parse_args(argv)
    if not (0 < args.rate <= 100_000 and 0 < args.seconds <= MAX_SECONDS):
        parser.error(f"--rate in (0, 100000] Hz, --seconds in (0, {MAX_SECONDS:g}]")
    print(json.dumps(asdict(run(args.policy, args.rate, args.seconds))), flush=True)
    return 0


if __name__ == "__main__":
    sys.exit(main())
