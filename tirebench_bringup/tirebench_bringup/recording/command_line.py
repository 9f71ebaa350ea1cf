"""``tirebench record``'s command line: its options, and the ROS parameters they become.

The options are the recorder's parameters with dashes
(:mod:`tirebench_bringup.recording.settings`); the ones given become parameter
overrides of the node.  ROS arguments may follow ``--ros-args``; their
``-p name:=value`` rules are made parseable for rcl (:func:`quote_parameters`).
"""

from __future__ import annotations

import argparse

import yaml

from tirebench_bag import COMPRESSIONS
from tirebench_model.cli_flags import DEPRECATED_OUT, add_out_option, add_params_option

#: A value of a ROS parameter the command line sets (the types of the recorder's parameters).
OverrideValue = str | bool | int | float | list[str]


def parameter_overrides(args: argparse.Namespace) -> list[tuple[str, OverrideValue]]:
    """(node parameter, value) for every option given on the command line."""
    pairs: list[tuple[str, OverrideValue]] = []
    # node parameter <- command-line destination (the flags' names: tirebench_model.cli_flags)
    for name, dest in (
        ("output", "out"),
        ("compression", "compression"),
        ("parameter_set", "params"),
        ("controller", "controller"),
        ("gains", "gains"),
        ("maneuver", "maneuver"),
    ):
        if getattr(args, dest) is not None:
            pairs.append((name, getattr(args, dest)))
    for name in ("topics", "exclude_topics"):
        if getattr(args, name):
            pairs.append((name, list(getattr(args, name))))
    if args.note:
        pairs.append(("notes", list(args.note)))
    if args.all_topics:
        pairs.append(("all_topics", True))
    if args.stop_on_done:
        pairs.append(("stop_on_done", True))
    for name in ("chunk_size", "max_bag_size", "history_depth"):
        if getattr(args, name) is not None:
            pairs.append((name, int(getattr(args, name))))
    for name in ("flush_period", "max_bag_duration", "done_grace"):
        if getattr(args, name) is not None:
            pairs.append((name, float(getattr(args, name))))
    return pairs


def build_parser() -> argparse.ArgumentParser:
    parser = argparse.ArgumentParser(
        prog="tirebench record",
        description="Record tirebench topics into a rosbag2-layout MCAP bag (see recorder_node's "
        "docs). "
        "ROS arguments may follow --ros-args.",
    )
    add_out_option(parser, help="bag directory to create", deprecated=DEPRECATED_OUT)
    parser.add_argument(
        "--topics",
        nargs="+",
        help="topics to record (default: the tirebench topics, /clock, /diagnostics)",
    )
    parser.add_argument("-a", "--all-topics", action="store_true", help="record every topic")
    parser.add_argument(
        "--exclude-topics", nargs="+", help="with --all-topics: topics to leave out"
    )
    parser.add_argument("--compression", choices=COMPRESSIONS)
    parser.add_argument("--chunk-size", type=int, help="uncompressed bytes per chunk")
    parser.add_argument("--flush-period", type=float, help="close a chunk at least this often [s]")
    parser.add_argument("--max-bag-duration", type=float, help="split files after this long [s]")
    parser.add_argument("--max-bag-size", type=int, help="split files at this size [bytes]")
    parser.add_argument("--history-depth", type=int, help="0 = KEEP_ALL (default), N = KEEP_LAST N")
    parser.add_argument(
        "--stop-on-done", action="store_true", help="exit after the maneuver's last sample"
    )
    parser.add_argument(
        "--done-grace", type=float, help="with --stop-on-done: wait at most this long [s]"
    )
    add_params_option(
        parser,
        default=None,
        help="bench parameter set (name or file)",
        deprecated=("--parameter-set",),
    )
    parser.add_argument("--controller", help="controller type, for the run metadata")
    parser.add_argument("--gains", help="controller gains as a YAML mapping")
    parser.add_argument("--maneuver", help="maneuver, for the run metadata")
    parser.add_argument(
        "--note",
        action="append",
        metavar="KEY=VALUE",
        help="free-form note (tire=..., surface=..., operator=...); repeatable",
    )
    return parser


def split_ros_arguments(argv: list[str]) -> tuple[list[str], list[str]]:
    """(this command's arguments, the ROS arguments from ``--ros-args`` on)."""
    if "--ros-args" not in argv:
        return argv, []
    index = argv.index("--ros-args")
    return argv[:index], argv[index:]


def quote_parameters(ros_args: list[str]) -> list[str]:
    """Make ``-p name:=value`` rules rcl can parse: rcl reads the value as YAML and refuses an
    empty one or one that reads as a mapping (``notes:=tirebench demo: simulated bench``); such a
    value is passed on as a quoted YAML string instead, which is what its writer meant."""
    out = list(ros_args)
    for index in range(1, len(out)):
        if out[index - 1] not in ("-p", "--param") or ":=" not in out[index]:
            continue
        name, _, value = out[index].partition(":=")
        try:
            parsed = yaml.safe_load(value) if value else None
            ok = bool(value) and not isinstance(parsed, dict)
        except yaml.YAMLError:
            ok = False
        if not ok:
            out[index] = name + ":=" + "'" + value.replace("'", "''") + "'"
    return out
