"""``tirebench launch``: run one maneuver on the bench with every node its own process.

    tirebench launch --maneuver ramp --params bench --controller backstepping \\
        [--mode lockstep|realtime] [--record DIR] [--notes "tire A, dry"] [--run-dir DIR] \\
        [--live [HOST:]PORT [--live-rate HZ] [--live-wait S]] \\
        [--discovery-range subnet [--static-peers 'A;B'] \\
         --host NODE=HOST --host-prefix HOST=COMMAND]

What it does, in order:

1. Joins an isolated, loopback-only ROS graph: the ROS_DOMAIN_ID of the
   environment if set (so other shells can watch), else one it claims for
   itself (printed).  Picks the run's id (random, 64 bits, printed as
   ``run <16 hex digits>``), claims the namespace — on this host, then on the
   graph — and listens ``domain_check`` seconds (1.5; up to 3 s more while the
   graph lists a launcher or tirebench nodes it has not heard yet): of two
   launches the one started first runs, unless the other runs already; the
   other refuses (exit 2) naming the run that holds the namespace
   (:mod:`tirebench_bringup.run_claim`).  Only then it starts its heartbeat on
   ``/tirebench/lifeline``.  With ``--attach``, nodes started by hand (no
   lifeline) are what it runs on; nodes of another launcher still make it
   refuse.
2. Starts the plant, trajectory and controller nodes (and the recorder with
   ``--record``, the live view with ``--live``), each as its own process group, with
   ``ros2 run <pkg> <exe> --ros-args --params-file <set> -p ...`` when the
   ros2 CLI is on PATH, otherwise the same installed executables directly.
   Each node's output goes to ``<run-dir>/logs/<node>.log``.  Each gets
   ``-p lifeline:=<run id>``: it stops by itself within 2 s once the
   launcher's heartbeat is gone, however the launcher ended (SIGKILL too); one
   on this host also gets ``-p lifeline_pid:=<pid>`` and stops as soon as this
   process ends (:mod:`tirebench_node.lifeline_watch`).
   With ``--host NODE=HOST --host-prefix HOST=COMMAND`` a node runs on
   another host through that command (``ssh HOST``, ``ip netns exec NS``;
   :mod:`tirebench_bringup.hosts`): still this launcher's process, log and
   lifeline; a node there that stops for want of the lifeline mid-run ends
   the run as ``network_link_lost`` naming the host.
3. Waits until the graph is up: every tirebench topic has its publishers and
   subscribers, every node it started has logged that its readers matched
   their publishers (``<topic>: N publisher(s) matched``; discovery is per
   participant, and a first state sent before its reader matched is lost),
   and the reset and start services answer.
   With ``--live``, says where the live view serves (``ws://HOST:PORT``, for
   the Foxglove app) and, with ``--live-wait S``, waits up to S seconds for a
   viewer to subscribe before the run starts (a lockstep run is over in seconds).
4. Computes the run's initial state from the trajectory library (docs/model.md §4
   start: steady rolling on the reference, or cold), sets it through the
   plant's ``reset`` service after resetting the controller and calling the
   trajectory's ``start``; both requests carry the run id.
5. Shows progress; the run ends when the plant has answered the reference
   sample that carries ``done``.
6. Stops every process — every node but the recorder together, then the
   recorder (SIGINT to each process group, SIGKILL at the deadline: every
   node gone within 2 s) — also on Ctrl-C, SIGTERM, SIGHUP, when a node dies,
   or on ``--timeout`` — and exits non-zero naming the culprit.

7. Judges the run (:mod:`tirebench_bringup.verdict`): every fail-safe event
   with its cause and first step — from each PlantState and ControllerState
   of this run (its ``run_id``), the plant's or driver's diagnostics, the
   processes and the recorder's counts — hands the verdict to the recorder
   (topic ``run_verdict``) and prints it.  A dead or silent node, or a lost
   device, ends the run within 2 s with that cause.

The parts: what a launch is (:mod:`~tirebench_bringup.launch_config`), the
nodes' parameters (:mod:`~tirebench_bringup.node_assignments`,
:mod:`~tirebench_bringup.effective_parameters`), their processes
(:mod:`~tirebench_bringup.node_supervisor`), the graph, domain and heartbeat
(:mod:`~tirebench_bringup.launch_graph`), the run
(:mod:`~tirebench_bringup.run_protocol`, :mod:`~tirebench_bringup.run_monitor`),
its verdict (:mod:`~tirebench_bringup.launch_verdict`), the phases in order
(:mod:`~tirebench_bringup.launch_sequence`); this module is the command line.

Before any of this, the whole effective configuration is checked
(:mod:`~tirebench_bringup.launch_validation`): every node's parameters with the
table it declares from, the launch's own values and paths; a bad value stops
the launch with exit 2 and one line, before anything starts.

Exit status: 0 finished and valid; 1 a node failed before the run started
(named); 2 bad arguments or values, an infeasible maneuver, or another run on the
domain; 3 timed out; 4 the run is invalid (its verdict names the causes: a
trip, a timed-out step, a second command source, ...); 129 SIGHUP; 130
interrupted (SIGINT); 143 SIGTERM.
"""

from __future__ import annotations

import argparse
import sys
from collections.abc import Sequence
from pathlib import Path

from tirebench_bringup.hosts import Placement, PlacementError, parse_placement
from tirebench_bringup.launch_config import CONTROLLERS, LIVE_VIEW, MODES, PLANTS, LaunchConfig
from tirebench_bringup.launch_errors import EXIT_USAGE, LaunchError
from tirebench_bringup.launch_sequence import Launch, run_launch
from tirebench_bringup.live_server import LiveViewError, check_rate, parse_address
from tirebench_bringup.run_guard import run_hex
from tirebench_bringup.verdict import DEFAULT_MAX_SHARE
from tirebench_model.cli_flags import (
    DEPRECATED_MANEUVER_SET,
    add_maneuver_set_option,
    add_params_option,
)
from tirebench_node.realtime import RealtimeOptionError, RealtimeOptions, parse_cpu_layout
from tirebench_params.parameter_file import ParameterFileError, parse_assignment

# The command's own names, and those of the launch that callers reach through this module.
__all__ = [
    "EXIT_USAGE",
    "LIVE_VIEW",
    "Launch",
    "LaunchConfig",
    "LaunchError",
    "build_parser",
    "config_from_args",
    "main",
    "parse_node_parameters",
    "run_hex",
    "run_launch",
]


def parse_node_parameters(values: Sequence[str]) -> dict[str, list[str]]:
    """``plant.command_timeout:=0.2`` → {"plant": ["command_timeout:=0.2"]}.

    Each value is read here as the node will read it
    (:func:`tirebench_params.parameter_file.parse_assignment`, rcl's rules:
    ``1e9`` is a number, ``'1e9'`` a string); one that cannot be a parameter
    value stops the launch (exit 2) before any node starts.
    """
    result: dict[str, list[str]] = {}
    for value in values:
        node, sep, assignment = value.partition(".")
        if (
            not sep
            or ":=" not in assignment
            or node not in ("plant", "trajectory", "controller", "recorder", "live_view")
        ):
            raise LaunchError(
                f"--set {value!r}: expected NODE.NAME:=VALUE with NODE one of "
                "plant, trajectory, controller, recorder, live_view",
                EXIT_USAGE,
            )
        try:
            parse_assignment(assignment, source=f"--set {value}")
        except ParameterFileError as error:
            raise LaunchError(str(error), EXIT_USAGE) from None
        result.setdefault(node, []).append(assignment)
    return result


def _share(text: str) -> float:
    try:
        value = float(text)
    except ValueError:
        value = float("nan")
    if not 0.0 <= value <= 1.0:
        raise argparse.ArgumentTypeError(f"{text!r} is not a share: a number in [0, 1], e.g. 0.01")
    return value


def build_parser() -> argparse.ArgumentParser:
    parser = argparse.ArgumentParser(prog="tirebench launch", description=__doc__.split("\n\n")[0])
    _add_run_options(parser)
    _add_graph_options(parser)
    _add_live_options(parser)
    _add_realtime_options(parser)
    return parser


def _add_run_options(parser: argparse.ArgumentParser) -> None:
    """What runs: maneuver, parameters, controller, mode, plant, recording, limits, ``--set``."""
    parser.add_argument("--maneuver", default="ramp", help="maneuver preset (default ramp)")
    add_maneuver_set_option(
        parser,
        help="maneuver set name or YAML file (default: the parameter set's own, "
        "e.g. the identification procedures' YAML)",
        deprecated=DEPRECATED_MANEUVER_SET,
    )
    add_params_option(parser, deprecated=("--parameters", "--parameter-set"))
    parser.add_argument("--controller", default="backstepping", choices=CONTROLLERS)
    parser.add_argument("--mode", default="lockstep", choices=MODES)
    parser.add_argument(
        "--plant",
        default="simulated",
        choices=PLANTS,
        help="the simulated bench, or the hardware driver (the real bench or "
        "`tirebench device-sim`)",
    )
    parser.add_argument("--device", help="with --plant driver: the serial device")
    parser.add_argument(
        "--period",
        type=float,
        default=1e-3,
        help="control period [s] of plant, trajectory and controller (default 1e-3)",
    )
    parser.add_argument("--record", type=Path, help="record the run to this bag directory")
    parser.add_argument(
        "--notes", default="", help="free-form run notes for the bag (tire, surface, ...)"
    )
    parser.add_argument(
        "--run-dir", type=Path, help="where logs go (default runs/<time>-<maneuver>)"
    )
    parser.add_argument(
        "--cold",
        action="store_true",
        help="cold start: i = 0, friction state 0 (default: steady rolling)",
    )
    parser.add_argument(
        "--timeout", type=float, default=600.0, help="give up after this many seconds"
    )
    parser.add_argument(
        "--set",
        action="append",
        default=[],
        metavar="NODE.NAME:=VALUE",
        help="extra node parameter, e.g. plant.command_timeout:=0.2 (repeatable; every value is "
        "checked with the node's own table before anything starts: exit 2)",
    )
    parser.add_argument(
        "--allow-retune",
        action="store_true",
        help="parameter changes accepted mid-run (ros2 param set) keep the run valid: listed in "
        "the verdict; without it the first one invalidates the run",
    )


def _add_graph_options(parser: argparse.ArgumentParser) -> None:
    """Where it runs: nodes started by hand, extra subscribers, discovery, other hosts."""
    parser.add_argument(
        "--attach",
        action="store_true",
        help="start no nodes: reset, start and follow nodes already running "
        "(started by hand); needs their ROS_DOMAIN_ID in the environment",
    )
    parser.add_argument(
        "--extra-subscribers",
        type=int,
        default=0,
        metavar="N",
        help="before starting, also wait until each bench topic has N more "
        "subscribers (your own monitoring or plotting tools)",
    )
    parser.add_argument(
        "--discovery-range",
        choices=("localhost", "subnet"),
        default="localhost",
        help="DDS discovery: loopback only (default), or the subnet for a bench "
        "whose nodes run on several hosts of its own network",
    )
    parser.add_argument(
        "--static-peers",
        default="",
        metavar="'ADDR;ADDR'",
        help="with --discovery-range subnet: ROS_STATIC_PEERS, the other hosts' addresses "
        "(unicast discovery)",
    )
    parser.add_argument(
        "--host",
        action="append",
        default=[],
        metavar="NODE=HOST",
        help="run NODE (plant, trajectory, controller, recorder, live_view) on HOST "
        "(repeatable; needs --host-prefix HOST=... and --discovery-range subnet); "
        "default: this host",
    )
    parser.add_argument(
        "--host-prefix",
        action="append",
        default=[],
        metavar="HOST=COMMAND",
        help="the command that runs a command on HOST, e.g. lab-pc='ssh lab-pc' or "
        "ns1='ip netns exec ns1' (repeatable)",
    )


def _add_live_options(parser: argparse.ArgumentParser) -> None:
    """The live view (Foxglove WebSocket)."""
    parser.add_argument(
        "--live",
        metavar="[HOST:]PORT",
        help="serve the run live to Foxglove (WebSocket) on PORT, bound to HOST "
        "(default 127.0.0.1, this machine only); PORT 0 = any free port",
    )
    parser.add_argument(
        "--live-rate",
        type=float,
        default=0.0,
        metavar="HZ",
        help="with --live: at most HZ messages per topic per second of bench time "
        "(default 0 = every message)",
    )
    parser.add_argument(
        "--live-wait",
        type=float,
        default=0.0,
        metavar="S",
        help="with --live: wait up to S seconds for a viewer to subscribe before the run starts",
    )


def _add_realtime_options(parser: argparse.ArgumentParser) -> None:
    """The verdict's share, real-time options of the control path, how nodes are started."""
    parser.add_argument(
        "--max-share",
        type=_share,
        default=DEFAULT_MAX_SHARE,
        metavar="FRACTION",
        help="clipped and late commands and deadline misses make the run invalid "
        f"above this share of its steps (default {DEFAULT_MAX_SHARE:g}); every "
        "trip, e-stop, timed-out step, input fault, device fault or missed "
        "message always does",
    )
    parser.add_argument(
        "--rt-policy",
        choices=("other", "fifo", "rr"),
        help="scheduling policy of plant, trajectory and controller (default: as started); "
        "fifo/rr need root or CAP_SYS_NICE, refused ones are reported on /diagnostics",
    )
    parser.add_argument(
        "--rt-priority",
        type=int,
        metavar="1-99",
        help="priority with --rt-policy fifo|rr (default 10)",
    )
    parser.add_argument(
        "--cpu",
        default="",
        metavar="ROLE=CPUS,...",
        help="cores per process, e.g. plant=0,controller=1,trajectory=1,recorder=0 "
        "(roles plant, trajectory, controller, recorder, live_view, launcher)",
    )
    parser.add_argument(
        "--mlock",
        action="store_true",
        help="plant, trajectory and controller lock their memory (mlockall)",
    )
    parser.add_argument(
        "--gc",
        choices=("default", "manual"),
        default="default",
        help="garbage collector of plant, trajectory and controller: manual = start-up "
        "heap frozen, young collections only off the answer's path (default: Python's own)",
    )
    parser.add_argument(
        "--no-ros2-cli",
        action="store_true",
        help="run the installed executables directly even if ros2 is on PATH",
    )


def _live_options(args: argparse.Namespace) -> tuple[tuple[str, int] | None, float]:
    try:
        if args.live is None:
            if args.live_rate or args.live_wait:
                raise LiveViewError("--live-rate and --live-wait need --live [HOST:]PORT")
            return None, 0.0
        if not args.live_wait >= 0:
            raise LiveViewError(f"--live-wait must be >= 0 s, got {args.live_wait}")
        return parse_address(args.live), check_rate(args.live_rate)
    except LiveViewError as error:
        raise LaunchError(str(error), EXIT_USAGE) from None


def _realtime_options(args: argparse.Namespace) -> tuple[str, int, dict[str, tuple[int, ...]]]:
    """(policy, priority, cpu layout) checked as the nodes will check them."""
    policy = args.rt_policy or ""
    priority = args.rt_priority
    if priority is None:
        priority = 10 if policy in ("fifo", "rr") else 0
    try:
        RealtimeOptions(policy=policy, priority=priority)
        return policy, priority, parse_cpu_layout(args.cpu)
    except RealtimeOptionError as error:
        raise LaunchError(str(error), EXIT_USAGE) from None


def _placement(args: argparse.Namespace) -> Placement:
    try:
        placement = parse_placement(args.host, args.host_prefix)
    except PlacementError as error:
        raise LaunchError(str(error), EXIT_USAGE) from None
    if placement.node_hosts and args.discovery_range != "subnet":
        raise LaunchError(
            "--host: nodes on other hosts need --discovery-range subnet "
            "(loopback discovery stays on this host)",
            EXIT_USAGE,
        )
    if args.static_peers and args.discovery_range != "subnet":
        raise LaunchError("--static-peers needs --discovery-range subnet", EXIT_USAGE)
    return placement


def config_from_args(args: argparse.Namespace) -> LaunchConfig:
    live, live_rate = _live_options(args)
    rt_policy, rt_priority, cpu_layout = _realtime_options(args)
    placement = _placement(args)
    return LaunchConfig(
        rt_policy=rt_policy,
        rt_priority=rt_priority,
        cpu_layout=cpu_layout,
        mlock=args.mlock,
        gc_mode=args.gc,
        maneuver=args.maneuver,
        maneuver_set=args.maneuver_set,
        parameter_set=args.params,
        controller=args.controller,
        mode=args.mode,
        control_period=args.period,
        plant=args.plant,
        device=args.device,
        run_dir=args.run_dir,
        record=args.record.resolve() if args.record else None,
        notes=args.notes,
        cold_start=args.cold,
        timeout=args.timeout,
        use_ros2_cli=False if args.no_ros2_cli else None,
        attach=args.attach,
        extra_subscribers=args.extra_subscribers,
        discovery_range=args.discovery_range,
        node_parameters=parse_node_parameters(args.set),
        live=live,
        live_rate=live_rate,
        live_wait=args.live_wait,
        max_share=args.max_share,
        allow_retune=args.allow_retune,
        placement=placement,
        static_peers=args.static_peers,
    )


def main(argv: list[str] | None = None) -> int:
    args = build_parser().parse_args(argv)
    try:
        config = config_from_args(args)
    except LaunchError as error:
        print(f"tirebench launch: {error}", file=sys.stderr)
        return error.exit_code
    return run_launch(config)


if __name__ == "__main__":
    sys.exit(main())
