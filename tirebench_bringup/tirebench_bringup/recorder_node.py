"""The recorder: tirebench topics into a rosbag2-layout MCAP bag.

Run as a node (the launcher does this)::

    recorder_node --ros-args -p output:=runs/cruise_8 -p parameter_set:=bench \\
        -p controller:=backstepping -p gains:=slip_gain=50,current_gain=500 \\
        -p maneuver:=constant_8 -p notes:="['tire=slick 100 mm', 'surface=steel', 'operator=ana']"

or as ``tirebench record -o DIR [--note key=value ...] [...]`` (the parameters
as options with dashes; ``tirebench record --help``).  Node name
``/tirebench/recorder``.

Parameters (each read-only, described in
:mod:`tirebench_bringup.recording.settings`): output, topics, all_topics,
exclude_topics, compression, chunk_size, flush_period, max_bag_duration,
max_bag_size, history_depth, stop_on_done, done_grace, take_batch, gains_from,
parameter_set, configuration_file, parameter_file, controller, gains,
maneuver, notes, run_id, and the lifeline's (without the launcher's heartbeat
the recorder closes the bag, ``closed_by`` ``lifeline lost``, and exits).

The parts: settings and command line, the bag session, the topics, the run
verdict, the parameter changes and what the nodes' parameter services say
(:mod:`tirebench_bringup.recording`); the logic on a node,
:class:`~tirebench_bringup.recording.recorder.Recorder`; this module runs it.

What it writes: see :mod:`tirebench_bag.writer` and docs/recording.md.
The tirebench topics (and /clock, /diagnostics), whose types are known, are
subscribed at start — before anything is published, so a launcher can wait
for the recorder's subscriptions and lose nothing — with RELIABLE, VOLATILE,
KEEP_ALL, and enter the bag with their first message (with the QoS and type
hash their publishers offer).  Other topics are subscribed once a publisher
appears, with the QoS those publishers offer (RELIABLE if all are,
TRANSIENT_LOCAL if all are, as rosbag2 adapts) and KEEP_ALL history; messages are taken as CDR bytes
(raw subscription) and written unchanged with log_time = receive time and
publish_time = the message's header stamp (or its Clock time; the receive
time for types without a stamp).  The recorder takes them by hand from one
reused wait set (:class:`tirebench_node.node_runtime.MessageWaiter`, as the
bench nodes do) instead of through the executor, whose per-wake-up cost in
Python (rebuilding its wait set from every entity) was most of the
recorder's CPU in a lockstep run, where messages come one at a time.

Counting: every received message is counted per topic; for types with a
``uint64 step`` field, gaps in the step sequence are counted as missed and
repeats/late steps as out of order.  The counts and the run metadata are
written into ``metadata.yaml`` custom_data (``tirebench.*``) and MCAP
metadata records (``tirebench_run`` at the start of every file,
``tirebench_counts`` at the end).

Readiness: the recorder logs ``<topic>: N publisher(s) matched`` whenever
the number of publishers a subscription has matched (reader side) changes;
a launcher that waits for those lines before starting a maneuver knows the
recorder will get its first samples (a subscription merely visible in the
graph may not have matched the writer yet).

SIGINT and SIGTERM close the bag properly (summary, ``metadata.yaml``);
``tirebench.closed_by`` says how the recording ended.

A write that fails (a full disk: ENOSPC; an I/O error) ends the recording:
the MCAP file keeps every record written before (it ends on a record
boundary), a 64 KiB reserve file is given back so that ``metadata.yaml`` can
still be written, with ``tirebench.closed_by: write error`` and
``tirebench.write_error`` naming the cause, the counts of what was received,
and the log line ``recorder: disk full (ENOSPC) ...``; the exit status is
:data:`EXIT_WRITE_FAILED` (5).  ``tirebench recover`` completes the bag.

Exit status: 0 closed normally; 2 bad settings; 5 the bag could not be
written (disk full or I/O error).
"""

from __future__ import annotations

import argparse
import sys
import time

from rclpy.exceptions import ParameterException
from rclpy.node import Node
from rclpy.parameter import Parameter
from rclpy.subscription import Subscription

from tirebench_bag import BagError, BagWriteError
from tirebench_bringup.recording.command_line import (
    build_parser,
    parameter_overrides,
    quote_parameters,
    split_ros_arguments,
)
from tirebench_bringup.recording.recorder import NAMESPACE, Recorder
from tirebench_bringup.recording.settings import RecorderSettings, declare_settings
from tirebench_node import node_runtime
from tirebench_node.node_runtime import MessageWaiter

__all__ = ["EXIT_WRITE_FAILED", "build_parser", "main"]

NODE_NAME = "recorder"
EXIT_WRITE_FAILED = 5  # the bag could not be written (disk full, I/O error)


def main(argv: list[str] | None = None) -> int:
    args_list, ros_args = split_ros_arguments(list(sys.argv[1:] if argv is None else argv))
    ros_args = quote_parameters(ros_args)
    args = build_parser().parse_args(args_list)
    process = _RecorderProcess(args)
    return node_runtime.run_node(
        "recorder_node",
        ["recorder_node", *ros_args],
        process.make_node,
        process.subscriptions,
        process.loop,
        process.close,
        start=process.open,
        startup_errors=process.startup_errors(),
    )


class _RecorderProcess:
    """The recorder on the node runtime (:func:`tirebench_node.node_runtime.run_node`):
    the bag opens once the settings and the lifeline are good, records until the maneuver
    is done, a signal or the lifeline ends it, and is closed on every way out — the bag
    says which (``closed_by``)."""

    def __init__(self, args: argparse.Namespace) -> None:
        self.overrides = [Parameter(name, value=value) for name, value in parameter_overrides(args)]
        self.settings: RecorderSettings | None = None
        self.recorder: Recorder | None = None

    @staticmethod
    def startup_errors() -> list[tuple[type[Exception], int]]:
        # A bag that cannot be written is its own exit status; a bad setting or bag path is 2.
        return [
            (BagWriteError, EXIT_WRITE_FAILED),
            (ValueError, 2),
            (BagError, 2),
            (ParameterException, 2),
        ]

    def make_node(self) -> Node:
        node = Node(
            NODE_NAME,
            namespace=NAMESPACE,
            parameter_overrides=self.overrides,
            automatically_declare_parameters_from_overrides=False,
        )
        self.settings = declare_settings(node)
        problems = self.settings.problems()
        if problems:
            raise ValueError("; ".join(problems))
        return node

    def open(self, node: Node) -> None:
        assert self.settings is not None
        self.recorder = Recorder(node, self.settings)
        node.create_timer(0.1, self.recorder.discover)

    def subscriptions(self, _node: Node) -> list[Subscription]:
        assert self.recorder is not None
        return self.recorder.subscriptions

    def loop(self, node: Node, waiter: MessageWaiter) -> int | None:
        recorder = self.recorder
        assert recorder is not None
        try:
            while node_runtime.running():
                recorder.take_messages()
                waiter.watch(recorder.subscriptions)
                waiter.wait(0.05)
                recorder.tick()
                if recorder.finished():
                    recorder.closed_by = "maneuver done"
                    return None
            if (signal_name := node_runtime.stop_signal()) is not None:
                recorder.closed_by = recorder.stop_reason(signal_name)
                # A launcher stops the recorder after every other node: what they sent is
                # queued already.  Bounded, so that the bag is closed within the launcher's
                # deadline even if something else still streams.
                _drain(waiter, recorder, limit=0.5)
            elif node_runtime.lifeline_lost():
                run = node_runtime.lifeline_run()
                recorder.closed_by = "lifeline lost"
                node.get_logger().error(
                    f"lifeline of launcher run {run or 0:016x} lost: closing the bag"
                )
                _drain(waiter, recorder, limit=0.3)
                return 1
        except BagWriteError as error:
            node.get_logger().error(f"recorder: {error}")
            recorder.closed_by = "write error"
            return EXIT_WRITE_FAILED
        except (ValueError, BagError, ParameterException) as error:
            node.get_logger().error(f"recorder: {error}")
            return 2
        return None

    def close(self, _node: Node) -> None:
        if self.recorder is not None:
            self.recorder.close()


def _drain(waiter: MessageWaiter, recorder: Recorder, *, limit: float, quiet: float = 0.05) -> None:
    """Take what is already queued: a stop signal must not cut off samples DDS has delivered.

    Stops once ``quiet`` seconds pass without a message, or after ``limit``
    seconds if publishers are still streaming (a stop means stop).
    """
    deadline = time.monotonic() + limit
    last_count, last_change = recorder.writer.message_count, time.monotonic()
    while time.monotonic() < deadline:
        recorder.take_messages()
        waiter.wait(quiet / 2)
        now = time.monotonic()
        if recorder.writer.message_count != last_count:
            last_count, last_change = recorder.writer.message_count, now
        elif now - last_change >= quiet:
            return


if __name__ == "__main__":
    sys.exit(main())
