"""``tirebench replay BAG``: republish a recorded bag.

Two clocks to pace by:

``--clock log`` (default)
    Messages go out in receive order, spaced as they were received
    (``log_time``), sped up or slowed down by ``--rate``.
``--clock sim``
    Messages go out in the order of their own stamps (``publish_time``: the
    bench time of the tirebench messages, the ``/clock`` time of Clock
    messages), paced by that simulated time at ``--rate``; the bag's
    ``/clock`` goes out with them, so nodes with ``use_sim_time`` follow the
    recorded bench time.  A bag without ``/clock`` gets one synthesised from
    the stamps (``--no-clock`` to leave it out).  Topics whose stamps are not
    bench time (``/diagnostics`` is stamped with the wall clock) are placed by
    their receive time: each goes out with the bench-time message received
    closest to it (``--foreign-stamps drop`` leaves them out, with a note).

The bytes published are the recorded CDR bytes, unchanged.  Each topic is
published with the QoS its recorded publishers offered (reliability and
durability; KEEP_ALL history unless they recorded KEEP_LAST), so a
recorded ``PlantState`` stream reaches a controller node exactly as the plant
sent it — e.g. to drive a different controller with a recorded plant
(``--topics /tirebench/plant_state /tirebench/reference``).  ``--remap
FROM:=TO`` renames topics; ``--wait-subscribers N`` holds the first message
until every publisher but ``/clock``'s has N subscribers (nothing is lost to
discovery);
``--loop`` repeats until interrupted.

A bag cut short is replayed with a warning; a damaged bag (a chunk failing
its CRC) is refused unless ``--skip-damaged`` (then its intact chunks go out,
with a warning).  SIGINT and SIGTERM stop a replay within a fraction of a
second in every state (waiting for subscribers, between messages, however
far apart): no sleep is longer than 50 ms.

``--live [HOST:]PORT`` also serves what is replayed to Foxglove through the live
view's WebSocket server (:mod:`tirebench_bringup.live_server`), with the bag's
own ``ros2msg`` schemas and CDR bytes; ``--live-rate HZ`` decimates it,
``--live-wait S`` waits up to S seconds for a viewer before the first message.

The plan (what goes out, in which order, when) is
:mod:`tirebench_bringup.replay_plan`; publishing it,
:mod:`tirebench_bringup.replay_publisher`.  Node name ``/tirebench/replay``.
Exit status: 0 done; 1 the bag cannot be read; 2 bad arguments or a bad bag
(damaged, files of several runs); 3 subscribers never came; 130 / 143 stopped
by SIGINT / SIGTERM.
"""

from __future__ import annotations

import argparse
import signal
import sys
import warnings
from collections.abc import Callable, Mapping
from pathlib import Path

from tirebench_bag import (
    BagError,
    DamagedBagError,
    MixedRunsError,
    RawBag,
    read_raw,
)
from tirebench_bringup.live_options import LiveViewError
from tirebench_bringup.replay_plan import CLOCK_TOPIC, ReplayPlan, plan_replay

__all__ = ["main", "plan_replay"]


def _remaps(items: list[str]) -> dict[str, str]:
    out = {}
    for item in items:
        source, sep, target = item.partition(":=")
        if not sep or not source or not target:
            raise ValueError(
                f"remap {item!r} must be FROM:=TO (e.g. /tirebench/plant_state:=/other/plant_state)"
            )
        out[source] = target
    return out


def build_parser() -> argparse.ArgumentParser:
    parser = argparse.ArgumentParser(prog="tirebench replay", description=__doc__.split("\n\n")[0])
    parser.add_argument("bag", type=Path, help="bag directory (or .mcap file)")
    parser.add_argument("--rate", type=float, default=1.0, help="speed factor (2 = twice as fast)")
    parser.add_argument(
        "--clock",
        choices=("log", "sim"),
        default="log",
        help="pace by receive time (log) or by the messages' bench time with /clock (sim)",
    )
    parser.add_argument("--topics", nargs="+", help="topics to replay (default: all)")
    parser.add_argument("--remap", action="append", default=[], metavar="FROM:=TO")
    parser.add_argument("--loop", action="store_true", help="repeat until interrupted")
    parser.add_argument(
        "--no-clock", action="store_true", help="with --clock sim: publish no /clock"
    )
    parser.add_argument(
        "--wait-subscribers",
        type=int,
        default=0,
        metavar="N",
        help="start once every topic has N subscribers",
    )
    parser.add_argument("--wait-timeout", type=float, default=30.0)
    parser.add_argument(
        "--wait-settle",
        type=float,
        default=0.0,
        metavar="S",
        help="with --wait-subscribers: wait S more seconds before the first message, for the "
        "subscribers' side of discovery (a sample that reaches a reader before it has matched "
        "the writer is lost)",
    )
    parser.add_argument(
        "--live",
        metavar="[HOST:]PORT",
        help="also serve the replay to Foxglove (WebSocket) on PORT, bound to HOST "
        "(default 127.0.0.1); PORT 0 = any free port",
    )
    parser.add_argument(
        "--live-rate",
        type=float,
        default=0.0,
        metavar="HZ",
        help="with --live: at most HZ messages per topic per second of bench time (0 = all)",
    )
    parser.add_argument(
        "--live-wait",
        type=float,
        default=0.0,
        metavar="S",
        help="with --live: wait up to S seconds for a viewer before the first message",
    )
    parser.add_argument(
        "--skip-damaged",
        action="store_true",
        help="replay a damaged bag's intact chunks (default: refuse a damaged bag)",
    )
    parser.add_argument(
        "--foreign-stamps",
        choices=("log", "drop"),
        default="log",
        help="--clock sim: topics not stamped in bench time (/diagnostics) are placed by receive "
        "time (log) or left out (drop)",
    )
    return parser


def main(argv: list[str] | None = None) -> int:
    parser = build_parser()
    args = parser.parse_args(argv)
    if not args.rate > 0 or args.rate != args.rate or args.rate == float("inf"):
        parser.error(f"--rate must be a finite number > 0, got {args.rate}")
    if not 0 <= args.wait_settle <= 60:  # NaN fails both comparisons
        parser.error(f"--wait-settle must be between 0 and 60 s, got {args.wait_settle}")
    if args.live is None and (args.live_rate or args.live_wait):
        parser.error("--live-rate and --live-wait need --live [HOST:]PORT")
    stop: list[int] = []
    previous = {
        s: signal.signal(s, lambda signum, _f: stop.append(signum))
        for s in (signal.SIGINT, signal.SIGTERM)
    }
    try:
        return _run(args, stop)
    finally:
        for signum, handler in previous.items():
            signal.signal(signum, handler)


def _plan(args: argparse.Namespace) -> tuple[RawBag, ReplayPlan, dict[str, str]] | int:
    """The bag, its plan and the remapping; or the exit status when either cannot be had."""
    try:
        remap = _remaps(args.remap)
        wanted = (
            None
            if not args.topics
            else list(args.topics)
            + ([CLOCK_TOPIC] if args.clock == "sim" and not args.no_clock else [])
        )
        with warnings.catch_warnings():
            warnings.simplefilter("ignore")  # printed below, one line each
            bag = read_raw(args.bag, wanted, damaged="skip" if args.skip_damaged else "refuse")
        plan = plan_replay(
            bag,
            clock=args.clock,
            topics=args.topics,
            remap=remap,
            synthesize_clock=not args.no_clock,
            foreign_stamps=args.foreign_stamps,
        )
    except (ValueError, DamagedBagError, MixedRunsError) as error:
        print(f"tirebench replay: {' '.join(str(error).split())}", file=sys.stderr)
        return 2
    except (BagError, OSError) as error:
        print(f"tirebench replay: {' '.join(str(error).split())}", file=sys.stderr)
        return 1
    return bag, plan, remap


def _run(args: argparse.Namespace, stop: list[int]) -> int:
    planned = _plan(args)
    if isinstance(planned, int):
        return planned
    bag, plan, remap = planned
    for note in [*bag.warnings, *plan.notes]:
        print(f"tirebench replay: warning: {' '.join(note.split())}", file=sys.stderr, flush=True)
    if stop:
        return 128 + int(stop[0])
    if args.live is None:
        return _publish(args, plan, stop)
    from tirebench_bringup.replay_live import LiveReplay  # noqa: PLC0415 — Foxglove SDK: --live only

    try:
        live = LiveReplay(args.live, args.live_rate, bag, plan, remap)
    except LiveViewError as error:
        print(f"tirebench replay: {error}", file=sys.stderr)
        return 2
    print(
        f"tirebench replay: live view on {live.url} (Foxglove: Open connection -> "
        f"Foxglove WebSocket -> {live.url})",
        flush=True,
    )
    live.wait_for_viewer(args.live_wait, stop)
    return _publish(args, plan, stop, live.offers(), live.close)


def _publish(
    args: argparse.Namespace,
    plan: ReplayPlan,
    stop: list[int],
    live: Mapping[str, Callable[[bytes], object]] | None = None,
    close_live: Callable[[], None] | None = None,
) -> int:
    """Start rclpy, publish the plan (each message to ``live`` too), shut down; the exit
    status."""
    # rclpy loads only now: reading and planning a bag (and its errors) need no ROS, and a
    # signal while it loads is already the stop list's (exit 130/143, no traceback).
    import rclpy  # noqa: PLC0415 — ROS only once there is a plan to publish (see above)
    from rclpy.signals import SignalHandlerOptions  # noqa: PLC0415 — as rclpy above

    from tirebench_bringup.replay_publisher import replay  # noqa: PLC0415 — imports rclpy

    # Explicit arguments: this command's own options (--remap A:=B) are not ROS arguments.
    rclpy.init(args=["tirebench_replay"], signal_handler_options=SignalHandlerOptions.NO)
    try:
        return replay(
            plan,
            rate=args.rate,
            loop=args.loop,
            wait_subscribers=args.wait_subscribers,
            wait_timeout=args.wait_timeout,
            wait_settle=args.wait_settle,
            stop=stop,
            log=lambda text: print(text, flush=True),
            live=live,
        )
    finally:
        if close_live is not None:
            close_live()
        rclpy.try_shutdown()


if __name__ == "__main__":
    sys.exit(main())
