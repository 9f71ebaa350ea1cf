"""How the tirebench nodes run: their own stop signal, hand-taken messages, a quick exit.

Stopping: :func:`init` starts rclpy without its signal handlers and turns
SIGINT and SIGTERM into a stop request (:func:`running` turns false).  rclpy's
own handler would shut the context down at once, in the middle of the loop;
this way the loop ends where it chooses (the plant at 0 V, the recorder with
its bag closed), the node leaves the graph and the process ends at once
(:func:`exit_now`).  It does not wait for its reliable subscribers to
acknowledge its last samples: rmw_fastrtps publishes synchronously (the
sample is with the transport when ``publish`` returns) and a KEEP_ALL
reader's acknowledgement waits for the writer's periodic heartbeat (3 s in
Fast DDS), so such a wait cost each node its whole bound (2 s) while the
recorder — stopped after the others — had every sample already (measured:
the bag's last step of each topic equal to the last one its node published,
0 missed, with and without the wait).

Waiting: an rclpy executor rebuilds its wait set from every entity of its nodes
on each ``spin_once`` — a few hundred microseconds of Python per wake-up
(measured here: ≈ 0.37 ms per ``spin_once`` on a loaded 2-core machine), paid
several times per step by the lockstep exchange.  The nodes' hot loops
instead keep one rcl wait set holding only the subscriptions they wait for
(as :func:`rclpy.wait_for_message.wait_for_message` does for one message,
reused here across waits) and take messages themselves; services, timers and
parameter services stay with an ordinary executor that the loop spins now and
then (``spin_once(timeout_sec=0)``).

The subscriptions a :class:`MessageWaiter` takes from are created in a
:class:`ManualTakeGroup`, so that the executor never takes (and drops) their
messages when it spins.

Dying with the launcher: a node started by ``tirebench launch`` gets the
parameter ``lifeline`` (the run's id, 16 hex digits) and watches the
launcher's heartbeat on ``/tirebench/lifeline`` (:class:`Lifeline`); a node on
the launcher's host also gets ``lifeline_pid``, the launcher's process, and
watches that too (:mod:`tirebench_node.lifeline_watch`: the process's end is
seen at the next look, and the heartbeat's silence is judged leniently, so a
busy machine does not stop a node whose launcher lives).  When the launcher
counts as gone, :func:`running` turns false and the node stops as on SIGTERM
(the plant first goes to 0 V).  The heartbeat is what reaches nodes started
through a remote prefix (``ssh HOST``, ``ip netns exec NS``); their silence is
judged with ``lifeline_timeout``, counted in the time the node was awake to
hear it.  A node started by hand has no ``lifeline`` and no deadline.
"""

from __future__ import annotations

import math
import os
import signal
import sys
import time
from collections.abc import Callable, Sequence
from typing import Any, NoReturn, TypeVar

import rclpy
from rclpy.callback_groups import CallbackGroup
from rclpy.executors import Executor, ExternalShutdownException, SingleThreadedExecutor
from rclpy.impl.implementation_singleton import rclpy_implementation as _rclpy
from rclpy.node import Node
from rclpy.qos import QoSProfile, ReliabilityPolicy
from rclpy.signals import SignalHandlerGuardCondition, SignalHandlerOptions
from rclpy.subscription import Subscription
from rclpy.utilities import get_default_context, timeout_sec_to_nsec
from std_msgs.msg import UInt64

from tirebench_node import node_parameters, realtime
from tirebench_node import runtime_parameters as runtime
from tirebench_node.lifeline_watch import (
    LOOK_PERIOD,
    WATCHED_TIMEOUT,
    HeartbeatSilence,
    LauncherProcess,
)
from tirebench_node.node_parameters import declare_spec
from tirebench_node.runtime_parameters import LIFELINE_PARAMETERS as LIFELINE_PARAMETERS
from tirebench_node.runtime_parameters import REALTIME_PARAMETERS as REALTIME_PARAMETERS
from tirebench_node.runtime_parameters import RUNTIME_PARAMETERS as RUNTIME_PARAMETERS
from tirebench_params.parameter_file import (
    ParameterFileError,
    read_parameter_file,
    ros_args_parameter_files,
)
from tirebench_params.ranges import ParameterError

_stop_requested = False
_stop_signal: str | None = None  # the name of the signal that asked for the stop (SIGINT | SIGTERM)
_lifeline: Lifeline | None = None
_lifeline_poll_at = math.inf  # monotonic time of the next look at the lifeline

LIFELINE_TOPIC = "/tirebench/lifeline"
LIFELINE_PERIOD = 0.1  # s between the launcher's heartbeats


def _request_stop(signum: int, _frame: object) -> None:
    global _stop_requested, _stop_signal
    _stop_requested = True
    if _stop_signal is None:
        _stop_signal = signal.Signals(signum).name


def stop_signal() -> str | None:
    """The signal that asked this process to stop (``"SIGINT"`` | ``"SIGTERM"``; None: none)."""
    return _stop_signal


def init(argv: list[str]) -> None:
    """rclpy.init for a node process whose loops stop on SIGINT/SIGTERM (module docstring)."""
    rclpy.init(args=argv, signal_handler_options=SignalHandlerOptions.NO)
    signal.signal(signal.SIGINT, _request_stop)
    signal.signal(signal.SIGTERM, _request_stop)


def running() -> bool:
    """False once a stop was requested, the launcher's lifeline is lost or the context is shut
    down."""
    return not _stop_requested and not lifeline_lost() and rclpy.ok()


def lifeline_lost() -> bool:
    """Whether the launcher this node lives on counts as gone (looked at every 50 ms)."""
    if _lifeline is None:
        return False
    now = time.monotonic()
    if now >= _lifeline_poll_at:
        _lifeline.poll(now)
    return _lifeline.gone is not None


def lifeline_run() -> int | None:
    """The run id of the launcher this node lives on (None: started by hand).  Such a node
    serves that run only: a second launcher on the domain cannot take it over."""
    return _lifeline.run_id if _lifeline is not None else None


def lifeline_values() -> dict[str, str]:
    """For a node's /diagnostics: whose lifeline it watches ('' = started by hand), what it
    watches (``process+heartbeat`` on the launcher's host, else ``heartbeat``), the heartbeats
    heard and the looks that came late (the node itself not running for a while)."""
    if _lifeline is None:
        return {"lifeline": ""}
    return {
        "lifeline": _lifeline.run_hex,
        "lifeline_watch": "heartbeat" if _lifeline.launcher is None else "process+heartbeat",
        "lifeline_heartbeats": str(_lifeline.silence.heartbeats),
        "lifeline_late_looks": str(_lifeline.silence.late_looks),
    }


_realtime_applied: realtime.Applied | None = None
_gc = realtime.GarbageCollection("default")


def realtime_values() -> dict[str, str]:
    """For a node's /diagnostics: the real-time options in force (:mod:`.realtime`)."""
    applied = _realtime_applied or realtime.Applied()
    values = applied.values()
    values["rt_gc_collections"] = str(_gc.collections)
    values["rt_demoted"] = str(realtime.demoted).lower()
    values["rt_demotions"] = str(realtime.demotions)
    return values


def realtime_options(node: Node) -> realtime.RealtimeOptions:
    """The node's real-time parameters (one per option of :class:`realtime.RealtimeOptions`)."""
    policy = declare_spec(node, runtime.RT_POLICY)
    priority = declare_spec(node, runtime.RT_PRIORITY)
    cpus = declare_spec(node, runtime.RT_CPUS)
    mlock = declare_spec(node, runtime.RT_MLOCK)
    gc_mode = declare_spec(node, runtime.RT_GC)
    busy = declare_spec(node, runtime.RT_BUSY_WAIT)
    return realtime.RealtimeOptions(
        policy=str(policy),
        priority=int(priority),
        cpus=realtime.parse_cpus(str(cpus)),
        mlock=bool(mlock),
        gc_mode=str(gc_mode),
        busy_wait=float(busy),
    )


def apply_realtime(program: str, node: Node) -> realtime.Applied:
    """Apply the node's real-time options (refusals are printed, never fatal)."""
    global _realtime_applied, _gc
    options = realtime_options(node)
    # Before apply: an overrun right after it is logged too.  The demoter thread calls it; the
    # process is SCHED_OTHER by then (rclpy's logger is thread-safe).
    realtime.on_demoted(node.get_logger().error)
    _realtime_applied = realtime.apply(options)
    _gc = realtime.GarbageCollection(options.gc_mode)
    for problem in _realtime_applied.problems:
        print(f"{program}: real time: {problem}", file=sys.stderr, flush=True)
    return _realtime_applied


def tick_timer() -> realtime.TickTimer:
    """A tick timer with the node's ``rt_busy_wait`` (after :func:`apply_realtime`)."""
    applied = _realtime_applied or realtime.Applied(busy_wait=realtime.DEFAULT_BUSY_WAIT)
    return realtime.TickTimer(applied.busy_wait)


def parse_run_id(text: str) -> int:
    """A run id as written by the launcher: 16 hex digits (optionally 0x-prefixed).

    Raises:
        ValueError: not a hexadecimal 64-bit number.
    """
    try:
        value = int(str(text).strip(), 16)
    except ValueError:
        raise ValueError(f"run id {text!r} is not a hexadecimal number (16 hex digits)") from None
    if not 0 <= value < 1 << 64:
        raise ValueError(f"run id {text!r} is outside 64 bits")
    return value


class Lifeline:
    """Watch the launcher (module docstring, :mod:`.lifeline_watch`); made by :func:`run_node`.

    Parameters of the node: ``lifeline`` ('' = none: started by hand, no
    deadline), ``lifeline_timeout`` [s] and ``lifeline_pid`` (0 = none).  The
    first heartbeat may take up to ``STARTUP_GRACE`` s (the node starts before
    it has discovered the launcher); after that each must follow the last
    within the timeout — ``WATCHED_TIMEOUT`` while the launcher's process is
    watched.
    """

    def __init__(self, node: Node, run_id: int, timeout: float, launcher_pid: int = 0) -> None:
        global _lifeline, _lifeline_poll_at
        self.run_id = run_id
        self.run_hex = f"{run_id:016x}"
        self.launcher = LauncherProcess(launcher_pid) if launcher_pid else None
        self.silence = HeartbeatSilence(
            timeout if self.launcher is None else max(timeout, WATCHED_TIMEOUT), time.monotonic()
        )
        self.gone: str | None = None  # why the launcher counts as gone (None: it lives)
        # Taken by hand from :func:`running`, not by the executor: a node whose loop never
        # waits (commands always ready) spins its executor rarely.
        self.subscription = node.create_subscription(
            UInt64,
            LIFELINE_TOPIC,
            lambda _m: None,
            QoSProfile(depth=5, reliability=ReliabilityPolicy.BEST_EFFORT),
            callback_group=ManualTakeGroup(),
        )
        _lifeline = self
        _lifeline_poll_at = time.monotonic()

    def poll(self, now: float) -> None:
        """Take the heartbeats that arrived and look at the launcher's process."""
        global _lifeline_poll_at
        _lifeline_poll_at = now + LOOK_PERIOD
        heard = 0
        while (message := MessageWaiter.take(self.subscription)) is not None:
            heard += message.data == self.run_id
        self.silence.look(now, heard)
        if self.gone is not None:
            return
        if self.launcher is not None and not self.launcher.alive():
            self.gone = f"its process {self.launcher.pid} ended"
        elif self.silence.lost():
            silence = self.silence
            self.gone = (
                f"no heartbeat for {silence.allowed:g} s; {silence.heartbeats} heard before"
                + (", none since the node started" if not silence.heartbeats else "")
                + (
                    f"; {silence.late_looks} late looks, the longest {silence.longest_gap:.2f} s"
                    if silence.late_looks
                    else ""
                )
            )

    @classmethod
    def from_parameters(cls, node: Node) -> Lifeline | None:
        """The node's ``lifeline``, ``lifeline_timeout`` and ``lifeline_pid``; None when it has
        no lifeline."""
        text = str(declare_spec(node, runtime.LIFELINE))
        timeout = float(declare_spec(node, runtime.LIFELINE_TIMEOUT))
        launcher_pid = int(declare_spec(node, runtime.LIFELINE_PID))
        if not text:
            return None
        if not (math.isfinite(timeout) and timeout > 0):
            raise ValueError(
                f"'lifeline_timeout' = {timeout!r} s must be a positive number of seconds"
            )
        return cls(node, parse_run_id(text), timeout, launcher_pid)


class ManualTakeGroup(CallbackGroup):
    """A callback group the executor never executes: its messages are taken by hand."""

    def can_execute(self, entity: object) -> bool:
        return False

    def beginning_execution(self, entity: object) -> bool:
        return False

    def ending_execution(self, entity: object) -> None:
        pass


class MessageWaiter:
    """Waits until any of ``subscriptions`` has a message; takes them one by one.

    Args:
        node: the node owning the subscriptions (created in a ManualTakeGroup).
        subscriptions: what to wait for.
        executor: spun (without blocking) at least every ``service_period``
            seconds while waiting, for the node's services, timers and
            parameter services.
    """

    def __init__(
        self,
        node: Node,
        subscriptions: Sequence[Subscription],
        executor: Executor | None = None,
        service_period: float = 0.02,
    ) -> None:
        self.subscriptions = list(subscriptions)
        self.executor = executor
        self.service_period = service_period
        self._next_service = 0.0
        self._context = node.context
        self._wait_set = _rclpy.WaitSet(
            len(self.subscriptions), 1, 0, 0, 0, 0, self._context.handle
        )
        self._sigint = SignalHandlerGuardCondition(context=self._context)

    def watch(self, subscriptions: Sequence[Subscription]) -> None:
        """Wait on ``subscriptions`` from now on (for a node that subscribes as topics appear)."""
        if list(subscriptions) != self.subscriptions:
            self.subscriptions = list(subscriptions)
            self._wait_set = _rclpy.WaitSet(
                len(self.subscriptions), 1, 0, 0, 0, 0, self._context.handle
            )

    @staticmethod
    def take(subscription: Subscription) -> Any | None:  # a rosidl message (untyped) or bytes
        """The next message of ``subscription``, or None if there is none now (the CDR bytes
        of a ``raw`` subscription)."""
        with subscription.handle:
            taken = subscription.handle.take_message(subscription.msg_type, subscription.raw)
        return None if taken is None else taken[0]

    def serve_if_due(self) -> bool:
        """Spin the executor once without blocking if it is due (True: it was).  For a loop
        that may never wait — its messages always ready, e.g. under a flood of them — so that
        its services, timers and parameter services are still served."""
        if self.executor is None:
            return False
        now = time.monotonic()
        if now < self._next_service:
            return False
        self._next_service = now + self.service_period
        self.executor.spin_once(timeout_sec=0.0)
        _gc.collect_if_due()  # off the answer's path: the executor's turn
        return True

    def wait(self, timeout_sec: float) -> None:
        """Block until a message is ready, ``timeout_sec`` passes, a signal comes, or the
        executor is due (then it is spun once without blocking)."""
        if self.executor is not None:
            if self.serve_if_due():
                return
            timeout_sec = min(timeout_sec, self._next_service - time.monotonic())
        wait_set = self._wait_set
        wait_set.clear_entities()
        for subscription in self.subscriptions:
            wait_set.add_subscription(subscription.handle)
        wait_set.add_guard_condition(self._sigint.handle)
        wait_set.wait(timeout_sec_to_nsec(max(timeout_sec, 0.0)))

    def destroy(self) -> None:
        self._sigint.destroy()


NodeT = TypeVar("NodeT", bound=Node)


def check_parameter_files(argv: list[str]) -> str | None:
    """Read every ``--params-file`` of ``argv`` with the project's reader before rcl does.

    rcl's own parser answers a malformed file with a traceback out of
    ``rclpy.init`` (and an empty file with nothing at all); read first, a bad
    file is one line naming the file and the key.  Returns that line, or None.
    """
    files = ros_args_parameter_files(argv)
    node_parameters.parameter_files[:] = files
    for path in files:
        try:
            read_parameter_file(path)
        except ParameterFileError as error:
            return str(error)
    return None


def one_line(error: ValueError) -> str:
    """A start-up error as one line (the last line of the node's stderr)."""
    if isinstance(error, ParameterError) and hasattr(error, "one_line"):
        return error.one_line()
    return " ".join(str(error).split())


#: A start-up error a node's ``main`` answers with exit status 2 (bad parameter, gain, maneuver).
STARTUP_ERRORS: tuple[tuple[type[Exception], int], ...] = ((ValueError, 2),)


def run_node(
    program: str,
    argv: list[str] | None,
    make_node: Callable[[], NodeT],
    hot_subscriptions: Callable[[NodeT], Sequence[Subscription]],
    loop: Callable[[NodeT, MessageWaiter], int | None],
    on_stop: Callable[[NodeT], None] | None = None,
    *,
    start: Callable[[NodeT], None] | None = None,
    startup_errors: Sequence[tuple[type[Exception], int]] = STARTUP_ERRORS,
) -> int:
    """The whole life of a tirebench node process; its ``main`` returns this.

    Starts rclpy (:func:`init`), builds the node and reads its lifeline, then
    calls ``start`` (what a node does once every parameter is good: the
    recorder opens its bag) — an error of ``startup_errors`` (by default a
    ValueError: bad parameter, gain or maneuver) is printed as one line and
    gives its exit status (2) —, runs ``loop`` with a :class:`MessageWaiter`
    on the node's hot subscriptions (its executor serving the rest), and on
    the way out calls ``on_stop``, leaves the graph and ends the process at
    once (:func:`exit_now`).  The exit status is
    what ``loop`` returned (None: 0), or 1 when the lifeline was lost; only a
    start-up error returns (its status, for ``main`` to exit with).
    """
    argv = list(argv if argv is not None else sys.argv)
    if (problem := check_parameter_files(argv)) is not None:
        print(f"{program}: {problem}", file=sys.stderr)
        return 2
    init(argv)
    try:
        node = make_node()
        Lifeline.from_parameters(node)
        apply_realtime(program, node)
        if start is not None:
            start(node)
    except tuple(kind for kind, _ in startup_errors) as error:
        message = one_line(error) if isinstance(error, ValueError) else " ".join(str(error).split())
        print(f"{program}: {message}", file=sys.stderr)
        rclpy.try_shutdown()
        return next(code for kind, code in startup_errors if isinstance(error, kind))
    executor = SingleThreadedExecutor()
    executor.add_node(node)
    waiter = MessageWaiter(node, hot_subscriptions(node), executor)
    code: int | None = None
    _gc.start()
    try:
        code = loop(node, waiter)
    except (KeyboardInterrupt, ExternalShutdownException):
        pass
    finally:
        lost = lifeline_lost()
        if lost and _lifeline is not None:  # lost implies a lifeline was set up
            print(
                f"{program}: lifeline of launcher run {_lifeline.run_hex} lost "
                f"({_lifeline.gone}): stopping",
                file=sys.stderr,
                flush=True,
            )
        elif _lifeline is not None:
            print(
                f"{program}: lifeline of launcher run {_lifeline.run_hex}: "
                f"{_lifeline.silence.summary()}",
                file=sys.stderr,
                flush=True,
            )
        _gc.stop()
        if on_stop is not None:
            on_stop(node)
        if lost:
            # Orphaned: be gone at once (the launcher's promise is 2 s).  Peers drop this
            # participant when its DDS lease expires.
            exit_now(1)
        waiter.destroy()
        executor.shutdown()
        node.destroy_node()
        leave_graph()
    exit_now(code or 0)  # a crash in ``loop`` is raised above instead, with its traceback


def leave_graph() -> None:
    """Shut rclpy down and destroy its context: the DDS participant says goodbye, so every
    peer drops this node from its graph at once (not when its lease expires, 20 s later)."""
    rclpy.try_shutdown()
    get_default_context().destroy()


def exit_now(code: int) -> NoReturn:
    """End the process once the node is torn down: its files are closed, its participant has
    left the graph.  Python's own finalization after that (module teardown, the middleware's
    static destructors) took 0.5–0.8 s more per node at load 4–5 (measured on the controller
    node: its ``main`` done 45 ms after SIGINT, the process gone 1.0 s after) — the larger part
    of a launch's 2 s to stop every node."""
    sys.stdout.flush()
    sys.stderr.flush()
    os._exit(code)
