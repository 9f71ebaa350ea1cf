"""The real-time options (tirebench_node.realtime): parsing, applying, refusing, timing.

What the kernel grants is checked in a child process (the test process keeps
its own scheduling); refusals with a simulated EPERM; the tick timer against a
clock of the test's own whose every reading is known.
"""

from __future__ import annotations

import errno
import gc
import json
import os
import subprocess
import sys
import textwrap
import time
import weakref

import pytest

from tirebench_node import realtime
from tirebench_node.realtime import (
    OsCalls,
    RealtimeOptionError,
    RealtimeOptions,
    TickTimer,
    parse_cpu_layout,
    parse_cpus,
)
from tirebench_plant.device_simulator import main


class StepClock:
    """A clock advancing ``tick`` s per reading; ``sleep`` advances it by its argument + latency."""

    def __init__(self, tick: float, wake_latency: float) -> None:
        self.now = 0.0
        self.tick = tick
        self.wake_latency = wake_latency
        self.readings = 0
        self.blocks: list[float] = []

    def __call__(self) -> float:
        self.now += self.tick
        self.readings += 1
        return self.now

    def block(self, timeout: float) -> None:
        self.blocks.append(timeout)
        self.now += timeout + self.wake_latency


def test_tick_timer_blocks_to_just_before_the_deadline_then_spins():
    # 1 µs per reading, a blocking wait that wakes 50 µs late; busy wait 100 µs.
    clock = StepClock(tick=1e-6, wake_latency=50e-6)
    timer = TickTimer(busy_wait=100e-6, clock=clock)
    lateness = timer.wait_until(1e-3, clock.block, lambda: False)
    # First reading at 1 µs → one block of 1000 - 1 - 100 µs; it wakes at 950 µs (50 µs
    # into the 100 µs margin), then spins in 1 µs readings up to the first one >= 1 ms.
    assert len(clock.blocks) == 1
    assert clock.blocks[0] == pytest.approx(899e-6, abs=1e-12)
    assert 0.0 <= lateness <= 2e-6  # the spin's last reading, then one more for the stats
    assert timer.ticks == 1
    assert timer.max_spin == pytest.approx(1e-3 - 951e-6, abs=3e-6)
    assert timer.max_spin <= 100e-6


def test_tick_timer_late_wakeup_is_measured_and_never_spins():
    # The wait wakes 300 µs late: past the deadline, so no spin; lateness ≈ 200 µs.
    clock = StepClock(tick=1e-6, wake_latency=300e-6)
    timer = TickTimer(busy_wait=100e-6, clock=clock)
    lateness = timer.wait_until(1e-3, clock.block, lambda: False)
    expected = (1e-6 + 899e-6 + 300e-6) - 1e-3  # when the wait returned
    assert lateness == pytest.approx(expected, abs=5e-6)
    assert timer.max_lateness == pytest.approx(lateness)
    assert timer.max_spin <= 3e-6
    for deadline in (2e-3, 3e-3):
        timer.wait_until(deadline, clock.block, lambda: False)
    assert timer.ticks == 3
    assert timer.mean_lateness() == pytest.approx(timer.total_lateness / 3)


def test_tick_timer_between_stops_the_wait():
    clock = StepClock(tick=1e-6, wake_latency=0.0)
    timer = TickTimer(clock=clock)
    calls = []

    def between() -> bool:
        calls.append(clock.now)
        return len(calls) == 3

    lateness = timer.wait_until(1.0, lambda _t: clock.block(1e-3), between)
    assert len(calls) == 3 and lateness < 0  # stopped before the deadline, no tick counted
    assert timer.ticks == 0


def test_tick_timer_real_clock_is_never_early():
    timer = TickTimer(busy_wait=100e-6)
    for _ in range(20):
        deadline = time.monotonic() + 1e-3
        assert timer.wait_until(deadline, time.sleep, lambda: False) >= 0.0
    assert timer.ticks == 20


def test_busy_wait_over_200_us_is_refused():
    with pytest.raises(RealtimeOptionError, match="200"):
        TickTimer(busy_wait=300e-6)
    with pytest.raises(RealtimeOptionError, match="busy wait"):
        RealtimeOptions(busy_wait=-1e-6)


def test_options_are_checked_with_what_is_allowed():
    with pytest.raises(RealtimeOptionError, match="allowed are other, fifo, rr"):
        RealtimeOptions(policy="deadline")
    with pytest.raises(RealtimeOptionError, match="outside 1–99"):
        RealtimeOptions(policy="fifo", priority=0)
    with pytest.raises(RealtimeOptionError, match="needs policy fifo or rr"):
        RealtimeOptions(policy="other", priority=5)
    with pytest.raises(RealtimeOptionError, match="default, manual"):
        RealtimeOptions(gc_mode="off")


def test_cpu_lists_and_layouts():
    assert parse_cpus("") == ()
    assert parse_cpus("1") == (1,)
    assert parse_cpus("0+2") == (0, 2)
    assert parse_cpus("2-4+0") == (0, 2, 3, 4)
    with pytest.raises(RealtimeOptionError, match="not a core number"):
        parse_cpus("one")
    with pytest.raises(RealtimeOptionError, match="not a range"):
        parse_cpus("3-1")
    assert parse_cpu_layout("plant=0, controller=1,trajectory=1") == {
        "plant": (0,),
        "controller": (1,),
        "trajectory": (1,),
    }
    with pytest.raises(RealtimeOptionError, match="ROLE one of plant"):
        parse_cpu_layout("planet=0")
    with pytest.raises(RealtimeOptionError, match="no core"):
        parse_cpu_layout("plant=")


def _refuse(number: int):
    def call(*_args: object) -> None:
        raise OSError(number, os.strerror(number))

    return call


def test_refused_policy_keeps_the_process_as_it_was_and_says_why():
    before = os.sched_getscheduler(0), os.sched_getparam(0).sched_priority
    calls = OsCalls(
        setscheduler=_refuse(errno.EPERM),
        setaffinity=_refuse(errno.EINVAL),
        mlockall=_refuse(errno.EPERM),
    )
    applied = realtime.apply(
        RealtimeOptions(policy="fifo", priority=20, cpus=(0,), mlock=True), calls
    )
    values = applied.values()
    assert (os.sched_getscheduler(0), os.sched_getparam(0).sched_priority) == before
    assert values["rt_policy"] == realtime.POLICY_NAMES[before[0]]
    assert values["rt_priority"] == str(before[1])
    assert values["rt_cpus"] == "+".join(map(str, sorted(os.sched_getaffinity(0))))
    assert values["rt_mlock"] == "false"
    assert len(applied.problems) == 3
    assert "memory lock refused (EPERM" in applied.problems[0]
    assert "policy fifo priority 20 refused (EPERM: not permitted" in applied.problems[1]
    assert "CPU affinity 0 refused (EINVAL" in applied.problems[2]


def test_memory_is_locked_before_the_policy_so_faulting_it_in_is_not_real_time_cpu():
    """mlockall faults in every mapped page without blocking: done under fifo it would count
    against RLIMIT_RTTIME and could demote a node at start-up."""
    order: list[str] = []

    def refuse_rttime(*_args: object) -> None:
        order.append("rttime")  # refused: no demoter thread or SIGXCPU handler in this process
        raise OSError(errno.EPERM, os.strerror(errno.EPERM))

    calls = OsCalls(
        setscheduler=lambda *_args: order.append("policy"),
        setrlimit=refuse_rttime,
        setaffinity=lambda *_args: order.append("cpus"),
        mlockall=lambda _flags: order.append("mlock"),
    )
    realtime.apply(RealtimeOptions(policy="fifo", priority=20, cpus=(0,), mlock=True), calls)
    assert order.index("mlock") < order.index("policy") < order.index("rttime")


CHILD = textwrap.dedent(
    """
    import json, os, resource, sys
    from tirebench_node import realtime
    cpu = min(os.sched_getaffinity(0))
    applied = realtime.apply(realtime.RealtimeOptions(
        policy="fifo", priority=3, cpus=(cpu,), mlock=True))
    soft, hard = resource.getrlimit(resource.RLIMIT_RTTIME)
    print(json.dumps({"values": applied.values(), "cpu": cpu, "rttime": [soft, hard],
                      "status": open("/proc/self/status").read()}))
    """
)


def test_apply_in_a_child_process_gets_what_the_kernel_grants():
    result = subprocess.run(
        [sys.executable, "-c", CHILD], capture_output=True, text=True, timeout=60, check=True
    )
    report = json.loads(result.stdout)
    values = report["values"]
    if values["rt_problems"]:  # not root / no capability: the refusal is the behaviour
        assert "refused" in values["rt_problems"]
        return
    assert values["rt_policy"] == "fifo" and values["rt_priority"] == "3"
    assert values["rt_cpus"] == str(report["cpu"])
    assert values["rt_mlock"] == "true"
    # The kernel's own view: locked memory and the real-time CPU budget.
    locked_kb = next(
        int(line.split()[1]) for line in report["status"].splitlines() if line.startswith("VmLck")
    )
    assert locked_kb > 0
    assert report["rttime"] == [
        int(realtime.RTTIME_SOFT * 1e6),
        int(realtime.RTTIME_HARD * 1e6),
    ]


OVERRUN = textwrap.dedent(
    """
    import os, resource, time
    from tirebench_node import realtime
    applied = realtime.apply(realtime.RealtimeOptions(policy="fifo", priority=1))
    assert not applied.problems, applied.problems
    # A 20 ms budget instead of the node's 0.5 s: the test stays short.
    resource.setrlimit(resource.RLIMIT_RTTIME, (20_000, 1_000_000))
    end = time.monotonic() + 0.5
    while not realtime.demoted and time.monotonic() < end:
        pass  # never blocks: the budget runs out
    print(realtime.demoted, realtime.POLICY_NAMES[os.sched_getscheduler(0)])
    """
)


@pytest.mark.skipif(os.geteuid() != 0, reason="SCHED_FIFO needs root here")
def test_a_loop_that_never_blocks_is_dropped_back_to_normal_scheduling():
    result = subprocess.run(
        [sys.executable, "-c", OVERRUN], capture_output=True, text=True, timeout=60, check=True
    )
    assert result.stdout.split() == ["True", "other"]


STARVED_MAIN = textwrap.dedent(
    """
    import json, os, threading, time
    from tirebench_node import realtime
    # A 50 ms budget, killed at 0.4 s: bounded even if the demotion failed.
    realtime.RTTIME_SOFT, realtime.RTTIME_HARD = 0.05, 0.4
    messages = []
    realtime.on_demoted(messages.append)
    cpu = min(os.sched_getaffinity(0))
    options = realtime.RealtimeOptions(policy="fifo", priority=2, cpus=(cpu,))
    applied = realtime.apply(options)
    assert not applied.problems, applied.problems
    result = {}

    def spin():  # the overrunning thread is not the main one (the driver's link thread)
        start, cpu_start = time.monotonic(), time.thread_time()
        while time.monotonic() < start + 0.8 and os.sched_getscheduler(0) != os.SCHED_OTHER:
            pass
        # This thread's CPU time, the quantity RLIMIT_RTTIME limits (not the wall clock).
        result["spun_cpu"] = time.thread_time() - cpu_start
        result["policy"] = realtime.POLICY_NAMES[os.sched_getscheduler(0)]

    thread = threading.Thread(target=spin)
    thread.start()
    thread.join()  # the main thread blocks: it cannot run a Python SIGXCPU handler
    print(json.dumps({**result, "demotions": realtime.demotions, "messages": messages}))
    """
)


@pytest.mark.skipif(os.geteuid() != 0, reason="SCHED_FIFO needs root here")
def test_an_overrun_off_the_main_thread_is_demoted_not_killed_at_the_hard_limit():
    """One core, SCHED_FIFO, a worker thread that never blocks while the main thread waits: the
    demoter thread drops the process to SCHED_OTHER at the soft limit; it is not SIGKILLed."""
    result = subprocess.run(
        [sys.executable, "-c", STARVED_MAIN], capture_output=True, text=True, timeout=60
    )
    assert result.returncode == 0, (result.returncode, result.stderr[-2000:])
    report = json.loads(result.stdout)
    assert report["policy"] == "other" and report["demotions"] == 1
    # Demoted once its real-time CPU reached the soft limit (+ one GIL switch), before the hard one.
    assert 0.05 <= report["spun_cpu"] < 0.4
    (message,) = report["messages"]
    assert "RLIMIT_RTTIME soft limit" in message and "SCHED_OTHER" in message


def test_manual_gc_freezes_start_up_and_collects_only_when_asked():
    class Cycle:
        def __init__(self) -> None:
            self.me = self

    now = [0.0]
    collector = realtime.GarbageCollection("manual", clock=lambda: now[0])
    was_enabled = gc.isenabled()
    try:
        collector.start()
        assert not gc.isenabled() and gc.get_freeze_count() > 0
        garbage = Cycle()
        alive = weakref.ref(garbage)
        del garbage
        collector.collect_if_due()  # not due yet (interval from start)
        assert alive() is not None and collector.collections == 0
        now[0] = realtime.GC_INTERVAL
        collector.collect_if_due()
        assert alive() is None and collector.collections == 1 and collector.collected >= 1
    finally:
        collector.stop()
        if not was_enabled:
            gc.disable()
    assert gc.isenabled() == was_enabled and gc.get_freeze_count() == 0


@pytest.mark.parametrize(
    ("argv", "message"),
    [
        (["--rt-policy", "fifo", "--rt-priority", "0"], "outside 1–99"),
        (["--busy-wait", "0.001"], "outside 0–200 µs"),
        (["--cpu", "x"], "not a core number"),
    ],
)
def test_device_simulator_refuses_bad_real_time_options(capsys, argv, message):
    assert main([*argv, "--duration", "0.1"]) == 2  # before any pty is made
    assert message in capsys.readouterr().err
