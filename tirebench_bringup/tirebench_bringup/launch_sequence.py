"""One launch from start to end: its phases in order, every node stopped whatever happens.

:class:`Launch` holds one launch's parts — its node processes
(:mod:`~tirebench_bringup.node_supervisor`), its place on the graph
(:mod:`~tirebench_bringup.launch_graph`), the run
(:mod:`~tirebench_bringup.run_protocol`) and what it sees of it
(:mod:`~tirebench_bringup.run_monitor`) — and :func:`run_launch` runs its
phases (the order of :mod:`tirebench_bringup.launcher`'s docstring), judges
the run (:mod:`~tirebench_bringup.launch_verdict`) and returns the exit status.
"""

from __future__ import annotations

import datetime as _dt
import signal
import sys
import time
from collections.abc import Callable
from pathlib import Path
from types import FrameType
from typing import TextIO

from tirebench_bringup.launch_config import LIVE_VIEW, LaunchConfig, NodeSpec
from tirebench_bringup.launch_errors import (
    EXIT_INTERRUPTED,
    EXIT_INVALID,
    EXIT_NODE_FAILED,
    EXIT_OK,
    LaunchError,
    RunAborted,
)
from tirebench_bringup.launch_graph import YIELD_WAIT, LaunchGraph
from tirebench_bringup.launch_live_view import announce_live_view, live_view_summary
from tirebench_bringup.launch_validation import validate_launch
from tirebench_bringup.launch_verdict import (
    hand_verdict_to_recorder,
    judge_run,
    reconciled_verdict,
    report_verdict,
)
from tirebench_bringup.node_process import NodeProcess
from tirebench_bringup.node_supervisor import SIGNAL_STOP, NodeSupervisor
from tirebench_bringup.run_guard import new_run_id, run_hex
from tirebench_bringup.run_monitor import RunMonitor
from tirebench_bringup.run_protocol import RunProtocol
from tirebench_bringup.verdict import RunEvent, Verdict

#: A handler as ``signal.signal`` returns it and takes it back.
SignalHandler = Callable[[int, FrameType | None], object] | int | None


class Launch:
    """One running launch: its node processes, its graph, the run and what it sees of it."""

    def __init__(self, config: LaunchConfig, out: TextIO = sys.stdout) -> None:
        self.config = config
        self.out = out
        stamp = _dt.datetime.now().strftime("%Y%m%d-%H%M%S")
        self.run_dir = (config.run_dir or Path("runs") / f"{stamp}-{config.maneuver}").resolve()
        self.run_id = new_run_id()
        self.nodes = NodeSupervisor(config, self.run_id, self.run_dir, self.say)
        self.graph = LaunchGraph(config, self.run_id, self.nodes.check_processes)
        self.monitor: RunMonitor | None = None  # once the graph is up
        self.run: RunProtocol | None = None  # once the graph is up
        self.started_run = False  # the plant took this run's reset: its steps may be recorded

    @property
    def processes(self) -> dict[str, NodeProcess]:
        """The started nodes' processes, by node name."""
        return self.nodes.processes

    def node_arguments(self, spec: NodeSpec, params_file: Path) -> list[str]:
        """The ``--ros-args`` of ``spec`` (:meth:`NodeSupervisor.node_arguments`)."""
        return self.nodes.node_arguments(spec, params_file)

    def silence_on_host(self, reason: RunEvent, grace: float = 1.0) -> RunEvent:
        """A silent node's event, its host named (:meth:`NodeSupervisor.silence_on_host`)."""
        return self.nodes.silence_on_host(reason, grace)

    def say(self, message: str) -> None:
        print(f"[launch] {message}", file=self.out, flush=True)

    def _run_protocol(self) -> RunProtocol:
        """The run (made by :meth:`wait_for_graph`, which every later phase follows)."""
        if self.run is None:
            raise RuntimeError("the launcher has no run: wait_for_graph() first")
        return self.run

    # -- the phases, in order ------------------------------------------------------
    def prepare_environment(self) -> None:
        domain_id = self.graph.prepare_environment()
        where = "loopback only" if self.config.discovery_range == "localhost" else "the subnet"
        self.say(f"ROS_DOMAIN_ID={domain_id}, discovery on {where}; run directory {self.run_dir}")
        self.say(f"run {run_hex(self.run_id)}")

    def claim_domain(self) -> None:
        """Start the heartbeat; refuse (exit 2) if another run is heard on the domain."""
        self.graph.claim_domain()
        if self.graph.heartbeat is not None and self.graph.heartbeat.notice:
            self.say(self.graph.heartbeat.notice)

    def start_nodes(self) -> None:
        self.nodes.start_nodes(self.graph.env)

    def wait_for_graph(self) -> None:
        expected = self.graph.wait_for_endpoints()
        self.nodes.wait_for_inputs(
            {topic: publishers for topic, (publishers, _) in expected.items()},
            self.config.graph_timeout,
            self.graph.spin,
        )
        # The launcher's own subscriptions (every state, for the verdict) after the counts
        # above, which must not include them; their reader side is waited for, the
        # publishers' side of the match during the pause below.
        self.monitor = RunMonitor(self.graph.observed.node)
        self.run = RunProtocol(
            self.config, self.run_id, self.graph, self.nodes, self.monitor, self.say
        )
        self._wait_for_own_readers(self.monitor)
        # DDS discovery is per participant: that a reader has matched its publisher does
        # not mean the publisher has matched the reader yet, and a VOLATILE sample published
        # before that is not delivered to it (measured: ~0.3 s of a run lost by a
        # monitoring subscriber without this pause, none with it).
        # Another run that came up while this one started (or was heard only now) is refused
        # before this launch resets anything.
        # A younger run's nodes (started before their launcher heard this claim) are given
        # YIELD_WAIT to be gone: a reset must reach this run's plant only.
        self.graph.refuse_other_runs(self.config.discovery_settle, yield_wait=YIELD_WAIT)
        self.graph.mark_running()
        self.say(
            "graph is up: "
            + ", ".join(f"{t} ({p} pub / {s} sub)" for t, (p, s) in expected.items())
        )

    def _wait_for_own_readers(self, monitor: RunMonitor) -> None:
        """Until the monitor's readers (the verdict's source) have matched the plant's and the
        controller's publishers; a node that exits meanwhile ends the launch."""
        timeout = self.config.graph_timeout
        self.nodes.wait_until_none(
            monitor.unmatched,
            timeout,
            self.graph.spin,
            lambda unmatched: (
                f"the launcher's readers matched no publisher of "
                f"{', '.join(unmatched)} within {timeout:g} s"
            ),
        )

    def announce_live_view(self, timeout: float = 15.0) -> None:
        """Say where the live view serves; with --live-wait, wait for a viewer to subscribe."""
        process = self.nodes.processes.get(LIVE_VIEW.name)
        if process is None:
            return
        observer = self.graph.observer
        announce_live_view(
            process,
            self.config.live_wait,
            self.nodes.check_processes,
            observer.spin if observer is not None else time.sleep,
            self.say,
            timeout,
        )

    def start_run(self) -> None:
        self._run_protocol().start()
        self.started_run = True

    def follow_run(self) -> None:
        """Follow the run to its last step (:meth:`RunProtocol.follow`)."""
        self._run_protocol().follow()

    def newest_step(self) -> int | None:
        """The step of the run's newest PlantState (None before the first)."""
        monitor = self.monitor
        return monitor.newest.step if monitor is not None and monitor.newest is not None else None

    # -- the verdict -------------------------------------------------------------
    def judge(self, extra: list[RunEvent]) -> Verdict:
        """The launcher's verdict from what it saw (and ``extra`` events: an abort, an incomplete
        run)."""
        last_step = self.run.last_step if self.run is not None else None
        return judge_run(self.monitor, extra, last_step, self.config.max_share)

    def hand_verdict_to_recorder(self, verdict: Verdict) -> None:
        hand_verdict_to_recorder(self.monitor, verdict, bool(self.config.record), self.say)

    def reconciled_verdict(self, verdict: Verdict) -> Verdict:
        """After the nodes stopped: the verdict to show (the bag's, when it has the launcher's)."""
        return reconciled_verdict(verdict, self.config.record, self.say)

    def report_verdict(self, verdict: Verdict) -> None:
        report_verdict(verdict, self.say)

    # -- tear-down -----------------------------------------------------------------
    def stop_bench(self) -> None:
        """On a signal, first, before the verdict: every node but the recorder, and the whole
        stop within :data:`~tirebench_bringup.node_supervisor.SIGNAL_STOP` (README: every node
        gone within 2 s of the signal)."""
        self.nodes.stop_bench(SIGNAL_STOP)

    def stop(self) -> dict[str, int]:
        """Stop every process; the recorder last, so it sees every message."""
        if self.monitor is not None:
            self.monitor.close()
            self.monitor = None
        codes = self.nodes.stop_all()
        # The heartbeat only now: a node still stopping must not see its lifeline lost.
        self.graph.stop_heartbeat()
        self.graph.close_observer()
        live_view = self.nodes.processes.get(LIVE_VIEW.name)
        if live_view is not None:
            self.say("live view: " + live_view_summary(live_view))
        self.graph.release_domain()
        return codes


def run_launch(config: LaunchConfig, out: TextIO = sys.stdout) -> int:
    """Run one launch to the end; the exit status of ``tirebench launch``.

    First the whole launch is validated (:func:`validate_launch`): a bad value is one line on
    stderr and exit 2, before anything starts.  Once the run has started, whatever ends it, the
    launcher judges it (:mod:`.verdict`), hands the verdict to the recorder, prints it and exits
    4 if it is invalid (a timeout, Ctrl-C, SIGTERM and SIGHUP keep their own statuses 3, 130,
    143, 129).  A launch that ends before its first step leaves no bag behind (only what it
    made)."""
    try:
        checks = validate_launch(config)
    except LaunchError as error:
        print(f"tirebench launch: {error}", file=sys.stderr, flush=True)
        return error.exit_code
    launch = Launch(config, out)
    for warning in checks.warnings:
        launch.say(f"warning: {warning}")
    interrupted: list[int] = []
    stopping = False

    def on_signal(signum: int, _frame: FrameType | None) -> None:
        interrupted.append(signum)
        # The first one stops the launch; one more (a second Ctrl-C, the terminal's SIGHUP
        # after it), or one while every node is being stopped, must not cut that stop short.
        if len(interrupted) == 1 and not stopping:
            raise KeyboardInterrupt

    # SIGINT too: a process started with SIGINT ignored (a background job of a
    # non-interactive shell inherits SIG_IGN) must stop on it all the same.
    previous = {
        s: signal.signal(s, on_signal) for s in (signal.SIGINT, signal.SIGTERM, signal.SIGHUP)
    }
    try:  # whatever happens inside, every node is stopped (finally)
        code, verdict = _run_and_judge(launch, interrupted)
    finally:
        stopping = True
        # Before the stop (which closes the monitor): did any step of this run happen?
        stepped = launch.started_run or launch.newest_step() is not None
        _stop(launch, previous)
        if checks.record is not None and not stepped and checks.record.remove_unfinished():
            launch.say(f"no step was run: removed the unfinished bag {checks.record.path}")
    if verdict is not None:
        verdict = launch.reconciled_verdict(verdict)
        launch.report_verdict(verdict)
        if code == EXIT_OK and not verdict.valid:
            code = EXIT_INVALID
    return code


def _run_and_judge(launch: Launch, interrupted: list[int]) -> tuple[int, Verdict | None]:
    """The launch's phases, then (once the run has started) its verdict handed to the recorder;
    the exit status so far and the verdict."""
    code = EXIT_OK
    extra: list[RunEvent] = []
    run_started = False
    verdict = None
    try:
        launch.prepare_environment()
        launch.claim_domain()
        launch.start_nodes()
        launch.wait_for_graph()
        launch.announce_live_view()
        launch.start_run()
        run_started = True
        launch.follow_run()
    except RunAborted as error:
        launch.say(f"error: {error}")
        extra.append(error.event)
        code = EXIT_INVALID
    except LaunchError as error:
        launch.say(f"error: {error}")
        code = error.exit_code
        if run_started:
            extra.append(
                RunEvent("run_incomplete", launch.newest_step(), detail=str(error).splitlines()[0])
            )
    except KeyboardInterrupt:
        code = 128 + interrupted[0] if interrupted else EXIT_INTERRUPTED
        name = signal.Signals(code - 128).name
        launch.say(
            ("terminated" if code != EXIT_INTERRUPTED else "interrupted")
            + f" ({name}): stopping every node"
        )
        # The bench first, at once: 0 V now, and the verdict then sees its last states; the
        # recorder after the verdict (README: every node gone within 2 s of the signal).
        launch.stop_bench()
        if run_started:
            extra.append(RunEvent("run_incomplete", launch.newest_step(), detail=name))
    if run_started:
        try:
            verdict = launch.judge(extra)
            launch.hand_verdict_to_recorder(verdict)
        except Exception as error:  # noqa: BLE001 (the nodes must be stopped whatever happens)
            launch.say(f"error: judging the run failed: {error!r}")
            code = code or EXIT_NODE_FAILED
    return code, verdict


def _stop(launch: Launch, previous: dict[signal.Signals, SignalHandler]) -> None:
    """Stop every node, put the signal handlers back and say how each node ended."""
    codes = launch.stop()
    for signum, handler in previous.items():
        signal.signal(signum, handler)
    if codes:
        launch.say(
            "stopped: "
            + ", ".join(f"{n} ({c})" for n, c in codes.items())
            + f"; logs in {launch.run_dir / 'logs'}"
        )
