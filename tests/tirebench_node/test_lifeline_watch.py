"""When a node counts its launcher as gone (tirebench_node.lifeline_watch), without ROS.

The heartbeat's silence against looks at times the test chooses (the expected look of the
loss is counted by hand); the launcher's process against a made-up ancestry and against the
kernel's own re-parenting of a SIGKILLed parent.
"""

from __future__ import annotations

import os
import signal
import subprocess
import sys
import textwrap

import pytest

from tirebench_node.lifeline_watch import (
    LOOK_PERIOD,
    MAX_CREDITED_GAP,
    STARTUP_GRACE,
    HeartbeatSilence,
    LauncherProcess,
)

TIMEOUT = 0.75


def looks_until_lost(silence: HeartbeatSilence, start: float, step: float, limit: int) -> int:
    """Look every ``step`` s from ``start`` without a heartbeat; the look that found it lost."""
    for look in range(1, limit + 1):
        silence.look(start + look * step, heard=0)
        if silence.lost():
            return look
    raise AssertionError(f"not lost after {limit} looks of {step} s")


def test_a_silence_seen_by_looks_on_time_is_lost_after_the_timeout():
    silence = HeartbeatSilence(TIMEOUT, now=0.0)
    silence.look(0.05, heard=1)
    # 0.75 s / 0.05 s = 15 looks of silence; the 15th reaches the timeout.
    assert looks_until_lost(silence, 0.05, LOOK_PERIOD, 100) == 15
    assert silence.heartbeats == 1 and silence.late_looks == 0


def test_a_heartbeat_ends_the_silence():
    silence = HeartbeatSilence(TIMEOUT, now=0.0)
    silence.look(0.05, heard=2)
    for look in range(1, 14):  # 0.65 s of silence: not lost yet
        silence.look(0.05 + look * LOOK_PERIOD, heard=0)
    assert not silence.lost()
    silence.look(0.75, heard=1)
    assert silence.silence == 0.0 and silence.heartbeats == 3
    assert silence.longest_silence == pytest.approx(0.65)
    assert silence.summary() == (
        "3 heartbeats, the longest silence 0.65 s of 0.75 s allowed, 0 late looks"
    )
    assert looks_until_lost(silence, 0.75, LOOK_PERIOD, 100) == 15


def test_a_look_late_by_its_own_stop_counts_only_the_credit():
    """The node stopped (SIGSTOP) for 1.5 s: that look adds MAX_CREDITED_GAP, not 1.5 s."""
    silence = HeartbeatSilence(TIMEOUT, now=0.0)
    silence.look(0.1, heard=1)
    silence.look(1.6, heard=0)
    assert not silence.lost()
    assert silence.silence == pytest.approx(MAX_CREDITED_GAP)
    assert silence.late_looks == 1 and silence.longest_gap == pytest.approx(1.5)
    # The heartbeats that came meanwhile are delivered soon after: the watch goes on.
    silence.look(1.65, heard=4)
    assert silence.silence == 0.0 and not silence.lost()
    # Had the launcher gone during the stop: lost after the rest of the timeout on time,
    # (0.75 - 0.25) / 0.05 = 10 looks.
    stopped = HeartbeatSilence(TIMEOUT, now=0.0)
    stopped.look(0.1, heard=1)
    stopped.look(1.6, heard=0)
    assert looks_until_lost(stopped, 1.6, LOOK_PERIOD, 100) == 10


def test_a_node_whose_looks_are_always_late_still_loses_a_silent_launcher():
    """A bound on the loss: looks every 0.3 s add 0.25 s each, lost at the third (0.9 s)."""
    silence = HeartbeatSilence(TIMEOUT, now=0.0)
    silence.look(0.05, heard=1)
    assert looks_until_lost(silence, 0.05, 0.3, 100) == 3


def test_a_short_timeout_still_takes_three_late_looks():
    silence = HeartbeatSilence(0.3, now=0.0)
    silence.look(0.05, heard=1)
    assert silence.credit == pytest.approx(0.1)
    assert looks_until_lost(silence, 0.05, 1.0, 100) == 3


def test_the_first_heartbeat_has_the_start_up_grace():
    silence = HeartbeatSilence(TIMEOUT, now=0.0)
    assert silence.allowed == STARTUP_GRACE
    assert looks_until_lost(silence, 0.0, LOOK_PERIOD, 1000) == round(STARTUP_GRACE / LOOK_PERIOD)
    assert HeartbeatSilence(12.0, now=0.0, startup_grace=1.0).allowed == 12.0


def ancestry(parents: dict[int, int], own: int) -> LauncherProcess:
    return LauncherProcess(700, own_parent=lambda: own, parent_of=lambda pid: parents.get(pid, 0))


def test_the_launcher_lives_while_it_is_an_ancestor():
    assert ancestry({}, own=700).alive()  # the launcher's child
    wrapper = {800: 700, 700: 1}
    assert ancestry(wrapper, own=800).alive()  # through a `ros2 run` wrapper
    assert not ancestry({800: 1}, own=800).alive()  # the wrapper was re-parented: gone
    assert not ancestry({}, own=1).alive()  # this process was re-parented to init
    assert not ancestry({900: 950, 950: 1}, own=900).alive()  # ... or to a subreaper
    assert LauncherProcess(1, own_parent=lambda: 1).alive()  # a container's init
    with pytest.raises(ValueError, match="'lifeline_pid' = -3"):
        LauncherProcess(-3)


def test_a_launcher_once_gone_stays_gone():
    parents = {800: 1}
    launcher = ancestry(parents, own=800)
    assert not launcher.alive()
    parents[800] = 700  # a pid reused by a process that is not this one's ancestor
    assert not launcher.alive()


WATCHER = textwrap.dedent(
    """
    import os, sys, time
    from tirebench_node.lifeline_watch import LauncherProcess
    launcher = LauncherProcess(int(sys.argv[1]))
    print("alive" if launcher.alive() else "gone", flush=True)
    deadline = time.monotonic() + 10.0
    while launcher.alive() and time.monotonic() < deadline:
        time.sleep(0.01)
    print("gone" if not launcher.alive() else "still alive", flush=True)
    """
)


def test_a_child_sees_its_sigkilled_launcher_gone():
    """A real parent (``sh``) SIGKILLed: its child sees it gone at its next look."""
    launcher = subprocess.Popen(
        ["sh", "-c", '"$@" "$$"; :', "sh", sys.executable, "-c", WATCHER],
        stdout=subprocess.PIPE,
        text=True,
    )
    assert launcher.stdout is not None
    try:
        assert launcher.stdout.readline().strip() == "alive"
        os.kill(launcher.pid, signal.SIGKILL)
        assert launcher.stdout.readline().strip() == "gone"
    finally:
        launcher.kill()
        launcher.wait()
