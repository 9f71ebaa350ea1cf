"""When a node counts its launcher as gone (ROS-free): the heartbeat's silence, and the
launcher's process when it runs on the node's host.

A node started by ``tirebench launch`` looks at both every ``LOOK_PERIOD`` (from its loop,
:class:`tirebench_node.node_runtime.Lifeline`) and stops once either says the launcher is
gone:

- :class:`HeartbeatSilence`: the launcher's run id on ``/tirebench/lifeline`` every 0.1 s.
  The silence is counted in the time the node was awake to hear it: each look adds the time
  since the previous look, but at most ``credit`` (``MAX_CREDITED_GAP``, 0.25 s, or a third
  of the timeout when that is less).  A look that comes late — the node not scheduled on a
  busy machine, stopped (SIGSTOP), or blocked in a call that held the GIL — adds only that
  much, because meanwhile the node's own DDS threads did not run either and the heartbeats
  that came are still to be delivered: the silence it saw was its own.  A launcher that is
  really gone is still declared lost after ``timeout`` of looks on time, and after
  ``timeout / credit`` looks however late they come (3 at the default 0.75 s).
- :class:`LauncherProcess`: a node on the launcher's host is given the launcher's pid
  (``lifeline_pid``) and counts it alive while that pid is an ancestor of its own process
  (its parent, or the parent of a ``ros2 run``-style wrapper).  The kernel re-parents a
  process's children as the process exits — however it ends, SIGKILL too — so the answer
  needs no message and no scheduling of the launcher: a busy machine cannot delay it, and
  a look costs one ``getppid()`` (≈ 2 µs measured here) plus a ``/proc/<pid>/stat`` read
  per wrapper level (20–60 µs).  A pid cannot be reused while it is an ancestor of a living
  process, so a pid found among the ancestors is the launcher's.  With this signal the
  heartbeat's silence is judged with ``WATCHED_TIMEOUT`` (5 s): the heartbeat is then only
  for a launcher that is alive but hung, and a loaded machine (or the ≈ 1 s stall of a
  publish to a SIGKILLed peer in Fast DDS's shared-memory port check, GIL held) does not
  end a run: a launcher stopped for 1.5 s was lived through (``bench/bench_lifeline.py
  --freeze launcher``).

Why the ancestry rather than the other parent-death signals:
``prctl(PR_SET_PDEATHSIG)`` fires when the parent *thread* ends (a launcher that starts a
node from a worker thread would kill it when that thread ends), reaches only the direct
parent (a ``ros2 run`` wrapper, not the launcher) and arrives as a signal indistinguishable
from a stop request; a pipe whose EOF means the launcher died needs a file descriptor that
``ros2 run`` closes (Python's ``subprocess`` closes every descriptor but 0–2 by default, and a
closed descriptor reads as EOF: "the launcher died"), and standard input already carries
the run's command key, closed after it.  Nodes on another host (``--host``) get no pid:
their lifeline is the heartbeat alone, judged with ``lifeline_timeout``.
"""

from __future__ import annotations

import os
from collections.abc import Callable

#: [s] between two looks at the lifeline from a node's loop.
LOOK_PERIOD = 0.05
#: [s] the most one look adds to the silence, however late it came (module docstring; a
#: third of the timeout when that is less).
MAX_CREDITED_GAP = 0.25
#: [s] of heartbeat silence a node that watches its launcher's process accepts (module
#: docstring): for a launcher alive but hung.
WATCHED_TIMEOUT = 5.0
#: [s] for the first heartbeat after the node starts (discovery on a loaded machine).
STARTUP_GRACE = 10.0
#: The deepest chain of wrappers between a node and its launcher that is followed.
MAX_ANCESTRY = 16


class HeartbeatSilence:
    """The heartbeat's silence in the time the node was awake (module docstring).

    Args:
        timeout: [s] of silence after which the launcher counts as gone.
        now: the monotonic time the watch starts (the first look's reference).
        startup_grace: [s] allowed before the first heartbeat (at least ``timeout``).
    """

    def __init__(self, timeout: float, now: float, startup_grace: float = STARTUP_GRACE) -> None:
        self.timeout = timeout
        self.startup_grace = max(startup_grace, timeout)
        self.credit = min(MAX_CREDITED_GAP, timeout / 3)  # [s] the most one look adds
        self.silence = 0.0  # [s] credited since the last heartbeat
        self.heartbeats = 0
        self.late_looks = 0  # looks that came more than ``credit`` after the one before
        self.longest_gap = 0.0  # [s] the longest time between two looks
        self.longest_silence = 0.0  # [s] the longest credited silence after the first heartbeat
        self._last_look = now

    def look(self, now: float, heard: int) -> None:
        """A look at ``now`` that found ``heard`` heartbeats of the run since the last one."""
        gap = max(now - self._last_look, 0.0)
        self._last_look = now
        self.longest_gap = max(self.longest_gap, gap)
        if gap > self.credit:
            self.late_looks += 1
        if heard:
            self.heartbeats += heard
            self.silence = 0.0
        else:
            self.silence += min(gap, self.credit)
            if self.heartbeats:
                self.longest_silence = max(self.longest_silence, self.silence)

    def summary(self) -> str:
        """One line on how the watch went (a node's log, when it stops with its launcher alive)."""
        return (
            f"{self.heartbeats} heartbeats, the longest silence {self.longest_silence:.2f} s "
            f"of {self.allowed:g} s allowed, {self.late_looks} late looks"
            + (f" (the longest {self.longest_gap:.2f} s)" if self.late_looks else "")
        )

    @property
    def allowed(self) -> float:
        """[s] of silence allowed now: the start-up grace until the first heartbeat."""
        return self.timeout if self.heartbeats else self.startup_grace

    def lost(self) -> bool:
        return self.silence >= self.allowed


def _parent_of(pid: int) -> int:
    """The parent pid of ``pid`` from ``/proc`` (0: the process is gone).  Read with ``os``
    calls: 20–60 µs here, against 100–200 µs through ``Path.read_text``."""
    try:
        descriptor = os.open(f"/proc/{pid}/stat", os.O_RDONLY)
    except OSError:
        return 0
    try:
        data = os.read(descriptor, 4096)
    except OSError:
        return 0
    finally:
        os.close(descriptor)
    # "pid (comm) state ppid ...": comm may hold spaces and parentheses; the last ")" ends it.
    return int(data.rsplit(b")", 1)[1].split()[1])


class LauncherProcess:
    """The launcher's process on this host, alive while it is an ancestor of this one.

    Args:
        pid: the launcher's pid (``lifeline_pid``).
        own_parent: this process's parent pid (``os.getppid``; a test replaces it).
        parent_of: the parent pid of any pid (``/proc``; a test replaces it).
    """

    def __init__(
        self,
        pid: int,
        own_parent: Callable[[], int] = os.getppid,
        parent_of: Callable[[int], int] = _parent_of,
    ) -> None:
        if pid < 1:
            raise ValueError(f"'lifeline_pid' = {pid}: a launcher's pid is 1 or more (0 = none)")
        self.pid = pid
        self._own_parent = own_parent
        self._parent_of = parent_of
        self._gone = False

    def alive(self) -> bool:
        """Whether the launcher is still an ancestor of this process (once gone, always)."""
        if self._gone:
            return False
        ancestor = self._own_parent()
        for _ in range(MAX_ANCESTRY):
            # pid 1 is every orphan's ancestor: a launcher that is pid 1 (a container's init)
            # takes every process of its namespace with it when it ends.
            if ancestor == self.pid:
                return True
            if ancestor <= 1:
                break
            ancestor = self._parent_of(ancestor)
        self._gone = True
        return False
