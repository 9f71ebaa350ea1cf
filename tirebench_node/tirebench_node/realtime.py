"""Real-time execution options of a node process (OS level; ROS-free).

What a control process can ask of a Linux kernel so that its 1 kHz loop
(docs/model.md, the control period Ts = 1 ms) keeps its period:

scheduling policy and priority (``os.sched_setscheduler``)
    ``fifo`` / ``rr`` (SCHED_FIFO / SCHED_RR, priority 1–99) run the process
    before every normal (``other``) task; needs root or CAP_SYS_NICE, or an
    RLIMIT_RTPRIO that allows the priority.  Refused: the process stays as it
    was and the reason is reported.
CPU affinity (``os.sched_setaffinity``)
    pins the process to the given cores (plant and controller on separate
    cores: neither waits for the other to be descheduled).
memory lock (``mlockall(MCL_CURRENT | MCL_FUTURE)`` through ctypes; Python's
``os`` has no binding)
    no page fault on the hot path: the pages the process has and will have
    stay in RAM.
garbage collector (``gc``)
    ``manual``: after start-up every object alive is frozen (``gc.freeze``:
    never scanned again) and automatic collection is off; the loop calls
    :meth:`GarbageCollection.collect_if_due` where it has slack (after its
    publication, never between a take and the answer), which collects the
    young generation at most every ``GC_INTERVAL`` seconds.

Bounded by construction: a real-time process must not starve the machine.
The tick timer (:class:`TickTimer`) blocks in the kernel until just before the
deadline and spins at most ``busy_wait`` (≤ ``MAX_BUSY_WAIT`` = 200 µs) per
period; a process that applied fifo/rr also gets an RLIMIT_RTTIME
(``RTTIME_SOFT``: CPU time without blocking) whose SIGXCPU drops it back to
``other`` (:func:`apply`), and the kernel's own RT throttling
(/proc/sys/kernel/sched_rt_runtime_us) stays in force.

Fail safe at the soft limit, not killed at the hard one.  The kernel sends
SIGXCPU to the thread that overran, whose C-level signal handler only sets a
flag: a Python handler runs in the *main* thread, and when the overrunning
thread is another one (the driver's link thread) on the same core at the
same priority, SCHED_FIFO never lets the main thread run — the hard limit
(``RTTIME_HARD``) then SIGKILLs the process, which sends no 0 V (seen with
the whole stack pinned to one core).  So :func:`apply` also starts a
*demoter* thread one priority above the process's, blocked on the signal
module's wakeup fd (which the C handler writes in whatever thread took the
signal); it preempts the overrunning thread, takes the GIL at that thread's
next switch interval (5 ms), moves every thread to ``other``, counts it
(:data:`demotions`) and calls the :func:`on_demoted` callbacks (the nodes
log it and put it on /diagnostics; the driver commands 0 V).  Only a thread
spinning in C with the GIL held for the remaining
``RTTIME_HARD − RTTIME_SOFT`` is still killed.

Every option is applied or refused with a message; :class:`Applied` says what
is in force (the nodes publish it on /diagnostics).
"""

from __future__ import annotations

import ctypes
import ctypes.util
import errno
import gc
import os
import resource
import signal
import threading
import time
from collections.abc import Callable, Mapping
from dataclasses import dataclass, field

POLICIES: Mapping[str, int] = {
    "other": os.SCHED_OTHER,
    "fifo": os.SCHED_FIFO,
    "rr": os.SCHED_RR,
}
POLICY_NAMES: Mapping[int, str] = {v: k for k, v in POLICIES.items()} | {
    os.SCHED_BATCH: "batch",
    os.SCHED_IDLE: "idle",
}
GC_MODES = ("default", "manual")
MAX_BUSY_WAIT = 200e-6  # s: the most a period may spin (the bound)
DEFAULT_BUSY_WAIT = 100e-6  # s: measured enough here to absorb the wake-up latency's p50
GC_INTERVAL = 0.05  # s between young-generation collections in ``manual`` mode
RTTIME_SOFT = 0.5  # s of real-time CPU without blocking → SIGXCPU → back to ``other``
RTTIME_HARD = 1.0  # s → the kernel kills the process (only if the demoter could not run)
MCL_CURRENT, MCL_FUTURE = 1, 2  # <sys/mman.h>

NODE_ROLES = ("plant", "trajectory", "controller", "recorder", "live_view", "launcher")


class RealtimeOptionError(ValueError):
    """An option that cannot mean anything (bad policy name, priority, CPU list)."""


@dataclass(frozen=True)
class RealtimeOptions:
    """What a process asks for; the defaults ask for nothing (the process stays as started).

    Attributes:
        policy: '' (leave as is) | other | fifo | rr.
        priority: 1–99 for fifo/rr (0 for other).
        cpus: the cores to run on; () = leave as is.
        mlock: lock current and future memory.
        gc_mode: default | manual (module docstring).
        busy_wait: s the tick timer spins before a deadline, 0–200 µs.
    """

    policy: str = ""
    priority: int = 0
    cpus: tuple[int, ...] = ()
    mlock: bool = False
    gc_mode: str = "default"
    busy_wait: float = DEFAULT_BUSY_WAIT

    def __post_init__(self) -> None:
        if self.policy not in ("", *POLICIES):
            raise RealtimeOptionError(
                f"real-time policy {self.policy!r} unknown: allowed are other, fifo, rr "
                "(or '' to leave the process as started)"
            )
        if self.policy in ("fifo", "rr"):
            low, high = (
                os.sched_get_priority_min(POLICIES[self.policy]),
                os.sched_get_priority_max(POLICIES[self.policy]),
            )
            if not low <= self.priority <= high:
                raise RealtimeOptionError(
                    f"real-time priority {self.priority} outside {low}–{high} for {self.policy}"
                )
        elif self.priority != 0:
            raise RealtimeOptionError(
                f"real-time priority {self.priority} needs policy fifo or rr "
                f"(policy is {self.policy or 'unchanged'}): use 0"
            )
        if any(cpu < 0 for cpu in self.cpus):
            raise RealtimeOptionError(f"CPU numbers must be >= 0, got {list(self.cpus)}")
        if self.gc_mode not in GC_MODES:
            raise RealtimeOptionError(
                f"gc mode {self.gc_mode!r} unknown: allowed are {', '.join(GC_MODES)}"
            )
        if not 0.0 <= self.busy_wait <= MAX_BUSY_WAIT:
            raise RealtimeOptionError(
                f"busy wait {self.busy_wait * 1e6:g} µs outside 0–{MAX_BUSY_WAIT * 1e6:g} µs"
            )


def parse_cpus(text: str) -> tuple[int, ...]:
    """``'1'``, ``'0+2'`` or ``'2-3'`` → the cores; ``''`` → () (leave as is)."""
    cpus: list[int] = []
    for part in filter(None, (p.strip() for p in text.replace("+", " ").split())):
        low, dash, high = part.partition("-")
        try:
            first, last = int(low), int(high if dash else low)
        except ValueError:
            raise RealtimeOptionError(
                f"CPU list {text!r}: {part!r} is not a core number or range (e.g. 1, 0+2, 2-3)"
            ) from None
        if first < 0 or last < first:
            raise RealtimeOptionError(f"CPU list {text!r}: {part!r} is not a range low-high")
        cpus.extend(range(first, last + 1))
    return tuple(sorted(set(cpus)))


def parse_cpu_layout(text: str) -> dict[str, tuple[int, ...]]:
    """``'plant=0,controller=1,trajectory=1'`` → cores per role (the launcher's ``--cpu``)."""
    layout: dict[str, tuple[int, ...]] = {}
    for item in filter(None, (i.strip() for i in text.split(","))):
        role, sep, cpus = item.partition("=")
        role = role.strip()
        if not sep or role not in NODE_ROLES:
            raise RealtimeOptionError(
                f"--cpu {item!r}: expected ROLE=CPUS with ROLE one of {', '.join(NODE_ROLES)} "
                "and CPUS like 1, 0+2 or 2-3"
            )
        layout[role] = parse_cpus(cpus)
        if not layout[role]:
            raise RealtimeOptionError(f"--cpu {item!r}: no core given")
    return layout


@dataclass
class Applied:
    """What is in force after :func:`apply`, each with why an ask was refused."""

    policy: str = ""
    priority: int = 0
    cpus: tuple[int, ...] = ()
    mlock: bool = False
    gc_mode: str = "default"
    busy_wait: float = 0.0
    problems: list[str] = field(default_factory=list)

    def values(self) -> dict[str, str]:
        """For /diagnostics: one key per option, and the refusals ('' = none)."""
        return {
            "rt_policy": self.policy,
            "rt_priority": str(self.priority),
            "rt_cpus": "+".join(map(str, self.cpus)),
            "rt_mlock": str(self.mlock).lower(),
            "rt_gc": self.gc_mode,
            "rt_busy_wait_us": f"{self.busy_wait * 1e6:g}",
            "rt_problems": "; ".join(self.problems),
        }


@dataclass
class OsCalls:
    """The calls :func:`apply` makes (a test replaces one by a refusing stand-in)."""

    setscheduler: Callable[[int, int, os.sched_param], None] = os.sched_setscheduler
    getscheduler: Callable[[int], int] = os.sched_getscheduler
    getparam: Callable[[int], os.sched_param] = os.sched_getparam
    setaffinity: Callable[[int, tuple[int, ...]], None] = os.sched_setaffinity
    getaffinity: Callable[[int], set[int]] = os.sched_getaffinity
    mlockall: Callable[[int], None] | None = None  # None: libc's, through ctypes
    setrlimit: Callable[[int, tuple[int, int]], None] = resource.setrlimit
    threads: Callable[[], list[int]] = field(default=lambda: _threads())


def _threads() -> list[int]:
    """This process's threads (Linux: policy and affinity are per thread; the DDS threads
    rclpy started before :func:`apply` must follow the main one)."""
    try:
        return sorted(int(tid) for tid in os.listdir("/proc/self/task"))
    except OSError:
        return [0]


def _libc_mlockall(flags: int) -> None:
    libc = ctypes.CDLL(ctypes.util.find_library("c") or None, use_errno=True)
    if libc.mlockall(ctypes.c_int(flags)) != 0:
        number = ctypes.get_errno()
        raise OSError(number, os.strerror(number))


def _reason(error: OSError) -> str:
    name = errno.errorcode.get(error.errno or 0, "error")
    hint = {
        errno.EPERM: "not permitted (needs root, CAP_SYS_NICE/CAP_IPC_LOCK or a higher rlimit)",
        errno.EINVAL: "invalid here (e.g. a core this machine does not have)",
        errno.ENOMEM: "over RLIMIT_MEMLOCK",
    }.get(error.errno or 0, error.strerror or str(error))
    return f"{name}: {hint}"


def _demote(_signum: int = signal.SIGXCPU, _frame: object = None) -> None:
    """SIGXCPU (RLIMIT_RTTIME soft limit): a loop ran without blocking; back to ``other``.

    Run by the demoter thread (module docstring) or, whichever comes first, by the Python
    handler in the main thread; the second finds nothing left to do.
    """
    global demoted, demotions
    with _demote_lock:
        # Done already (by the other path) only if no thread is real-time again: a process
        # promoted by hand thread by thread may have left this one SCHED_OTHER.
        if demoted and not any(_is_real_time(tid) for tid in _threads()):
            return
        for tid in _threads():
            try:
                os.sched_setscheduler(tid, os.SCHED_OTHER, os.sched_param(0))
            except OSError:
                pass  # ended, or not ours to change: the hard limit still bounds it
        demoted = True
        demotions += 1
        callbacks = list(_demoted_callbacks)
    message = (
        f"real time: {RTTIME_SOFT:g} s of real-time CPU without blocking (RLIMIT_RTTIME soft "
        "limit): every thread moved to SCHED_OTHER (the process stays alive; kill at "
        f"{RTTIME_HARD:g} s avoided)"
    )
    for callback in callbacks:
        try:
            callback(message)
        except Exception:  # a callback's failure must not stop the others (nor the demoter)
            pass


demoted = False  # set when :func:`_demote` ran (the process overran its real-time budget)
demotions = 0  # how many times it ran (a process may be promoted again by hand)
_demote_lock = threading.Lock()
_demoted_callbacks: list[Callable[[str], None]] = []
_demoter: threading.Thread | None = None


def _is_real_time(tid: int) -> bool:
    """Whether thread ``tid`` runs under SCHED_FIFO or SCHED_RR (False once it has ended)."""
    try:
        return os.sched_getscheduler(tid) in (os.SCHED_FIFO, os.SCHED_RR)
    except OSError:
        return False


def on_demoted(callback: Callable[[str], None]) -> None:
    """Call ``callback(message)`` (from the demoter thread) whenever the process is demoted."""
    _demoted_callbacks.append(callback)


def _run_demoter(read_fd: int, priority: int, policy: int) -> None:
    """The demoter thread: one priority above the process, woken by the signal wakeup fd."""
    try:
        os.sched_setscheduler(0, policy, os.sched_param(min(priority + 1, 99)))
    except OSError:
        pass  # at the same priority it still runs whenever the overrunning thread is elsewhere
    while True:
        try:
            data = os.read(read_fd, 64)
        except InterruptedError:
            continue
        except OSError:
            return
        if not data:
            return
        if signal.SIGXCPU in data:  # one byte per signal: its number
            _demote()


def _start_demoter(priority: int, policy: int) -> str:
    """Route signals to the wakeup fd and start the demoter; '' or why it could not be."""
    global _demoter
    if _demoter is not None:
        return ""
    read_fd, write_fd = os.pipe()
    os.set_blocking(write_fd, False)  # the C handler must never block
    try:
        signal.set_wakeup_fd(write_fd, warn_on_full_buffer=False)
    except ValueError as error:  # not the main thread
        os.close(read_fd)
        os.close(write_fd)
        return f"no SIGXCPU demoter ({error}): an overrun off the main thread may be killed"
    _demoter = threading.Thread(
        target=_run_demoter, args=(read_fd, priority, policy), name="rt-demoter", daemon=True
    )
    _demoter.start()
    return ""


def apply(options: RealtimeOptions, calls: OsCalls | None = None) -> Applied:
    """Apply ``options`` to this process; what cannot be applied is reported, never raised.

    The memory lock comes first, then policy and CPU affinity, which go to every
    thread the process has now (Linux sets them per thread; threads started later
    inherit them).  The garbage-collector
    mode is not applied here: the node freezes its start-up
    objects once built (:meth:`GarbageCollection.start`).
    """
    calls = calls or OsCalls()
    applied = Applied(gc_mode=options.gc_mode, busy_wait=options.busy_wait)
    # The lock first, at the process's own policy: mlockall faults in every mapped page
    # (≈ 0.15 s of CPU for an rclpy process, more on a loaded machine), which under fifo/rr would
    # count against RLIMIT_RTTIME as CPU time without blocking and demote the node at start-up.
    if options.mlock:
        try:
            (calls.mlockall or _libc_mlockall)(MCL_CURRENT | MCL_FUTURE)
            applied.mlock = True
        except OSError as error:
            applied.problems.append(f"memory lock refused ({_reason(error)}); pages may fault")
    if options.policy:
        try:
            for tid in calls.threads():
                try:
                    calls.setscheduler(
                        tid, POLICIES[options.policy], os.sched_param(options.priority)
                    )
                except ProcessLookupError:
                    pass  # the thread ended meanwhile
            if options.policy in ("fifo", "rr"):
                rttime = (int(RTTIME_SOFT * 1e6), int(RTTIME_HARD * 1e6))
                try:
                    signal.signal(signal.SIGXCPU, _demote)
                    calls.setrlimit(resource.RLIMIT_RTTIME, rttime)
                except (OSError, ValueError) as error:
                    applied.problems.append(f"RLIMIT_RTTIME not set ({error}): unbounded")
                else:
                    problem = _start_demoter(options.priority, POLICIES[options.policy])
                    if problem:
                        applied.problems.append(problem)
        except OSError as error:
            applied.problems.append(
                f"policy {options.policy} priority {options.priority} refused ({_reason(error)});"
                " kept the policy the process had"
            )
    applied.policy = POLICY_NAMES.get(calls.getscheduler(0), "unknown")
    applied.priority = calls.getparam(0).sched_priority
    if options.cpus:
        try:
            for tid in calls.threads():
                try:
                    calls.setaffinity(tid, options.cpus)
                except ProcessLookupError:
                    pass
        except OSError as error:
            applied.problems.append(
                f"CPU affinity {'+'.join(map(str, options.cpus))} refused ({_reason(error)});"
                " kept all cores the process had"
            )
    applied.cpus = tuple(sorted(calls.getaffinity(0)))
    return applied


def apply_to_thread(native_id: int, policy: str, priority: int) -> str:
    """Move one thread of this process (``threading.Thread.native_id``) to ``policy`` at
    ``priority``, bounded as :func:`apply` bounds a process (RLIMIT_RTTIME, the demoter);
    '' or why it was refused (the thread then stays as it was).  From the main thread only:
    the SIGXCPU handler that keeps the bound fail-safe can be set nowhere else."""
    if threading.current_thread() is not threading.main_thread():
        return f"policy {policy} for one thread refused: not asked from the main thread"
    applied = apply(
        RealtimeOptions(policy=policy, priority=priority), OsCalls(threads=lambda: [native_id])
    )
    return "; ".join(applied.problems)


class GarbageCollection:
    """The collector in ``manual`` mode: frozen start-up heap, young collections off-path."""

    def __init__(self, mode: str, clock: Callable[[], float] = time.monotonic) -> None:
        if mode not in GC_MODES:
            raise RealtimeOptionError(f"gc mode {mode!r} unknown: allowed are {GC_MODES}")
        self.mode = mode
        self.clock = clock
        self.collections = 0
        self.collected = 0  # objects freed by the off-path collections
        self._due = 0.0

    def start(self) -> None:
        """Once the node is built: freeze what lives now and stop automatic collection."""
        if self.mode == "manual":
            gc.collect()
            gc.freeze()
            gc.disable()
            self._due = self.clock() + GC_INTERVAL

    def collect_if_due(self) -> None:
        """Where the loop has slack: the young generation, at most every GC_INTERVAL s."""
        if self.mode == "manual" and (now := self.clock()) >= self._due:
            self._due = now + GC_INTERVAL
            self.collected += gc.collect(0)
            self.collections += 1

    def stop(self) -> None:
        if self.mode == "manual":
            gc.enable()
            gc.unfreeze()


class TickTimer:
    """Waits for a deadline: block until ``busy_wait`` before it, then spin (≤ 200 µs).

    ``block(timeout)`` is the node's blocking wait (it may return early, e.g.
    on a message); ``clock`` its monotonic clock [s].  The timer keeps its own
    statistics against that clock: lateness of each return after the deadline
    and the time spun.
    """

    def __init__(
        self,
        busy_wait: float = DEFAULT_BUSY_WAIT,
        clock: Callable[[], float] = time.monotonic,
    ) -> None:
        if not 0.0 <= busy_wait <= MAX_BUSY_WAIT:
            raise RealtimeOptionError(
                f"busy wait {busy_wait * 1e6:g} µs outside 0–{MAX_BUSY_WAIT * 1e6:g} µs"
            )
        self.busy_wait = busy_wait
        self.clock = clock
        self.ticks = 0
        self.max_lateness = 0.0
        self.total_lateness = 0.0
        self.max_spin = 0.0

    def wait_until(
        self, deadline: float, block: Callable[[float], None], between: Callable[[], bool]
    ) -> float:
        """Wait for ``deadline``; ``between()`` runs after every wake-up (True: stop waiting).

        Returns the lateness [s] (≥ 0 unless ``between`` stopped the wait early).
        """
        while True:
            if between():
                return self.clock() - deadline
            remaining = deadline - self.clock()
            if remaining <= self.busy_wait:
                break
            block(remaining - self.busy_wait)
        spin_from = now = self.clock()
        while now < deadline and now - spin_from < MAX_BUSY_WAIT:  # bounded: ≤ 200 µs
            now = self.clock()
        between()
        now = self.clock()
        lateness = now - deadline
        self.ticks += 1
        self.max_lateness = max(self.max_lateness, lateness)
        self.total_lateness += lateness
        self.max_spin = max(self.max_spin, now - spin_from)
        return lateness

    def mean_lateness(self) -> float:
        return self.total_lateness / self.ticks if self.ticks else float("nan")
