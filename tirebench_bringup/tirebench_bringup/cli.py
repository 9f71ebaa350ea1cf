"""The ``tirebench`` command: one entry point for the workspace's tools.

Each subcommand lives in the package that owns it and is a function
``main(argv) -> int``; this module only dispatches, importing the owner
lazily so that ``tirebench --help`` stays fast and a broken optional piece
does not take the others down.
"""

from __future__ import annotations

import importlib
import sys
import warnings

# name -> (module whose main(argv) runs it, arguments put before the user's, one-line help)
SUBCOMMANDS: dict[str, tuple[str, tuple[str, ...], str]] = {
    "demo": (
        "tirebench_bringup.demo",
        (),
        "simulated experiment: run a maneuver, record it, analyse it",
    ),
    "launch": (
        "tirebench_bringup.launcher",
        (),
        "start plant, trajectory and controller nodes for a maneuver",
    ),
    "check": (
        "tirebench_trajectory.check_cli",
        (),
        "feasibility report of a maneuver for a parameter set",
    ),
    "simulate": ("tirebench_model.cli", ("simulate",), "offline bench simulation (open loop)"),
    "consistency": (
        "tirebench_model.cli",
        ("consistency",),
        "consistency report of a parameter set (docs/model.md §4, §7)",
    ),
    "parameter-sets": (
        "tirebench_model.cli",
        ("parameter-sets",),
        "list the shipped parameter sets and friction presets",
    ),
    "thesis-comparison": (
        "tirebench_control.thesis_comparison",
        (),
        "offline closed-loop runs of every controller on the thesis maneuvers: "
        "figures and tables (docs/thesis_comparison.md)",
    ),
    "observer-robustness": (
        "tirebench_control.observer_robustness",
        (),
        "the friction-state observer's robustness table (docs/observer_robustness.md)",
    ),
    "sweep": (
        "tirebench_bringup.sweep.cli",
        (),
        "parameter sweep of offline closed-loop runs (local or Dask cluster): table, report",
    ),
    "record": (
        "tirebench_bringup.recorder_node",
        (),
        "record tirebench topics to an MCAP bag (rosbag2 layout)",
    ),
    "replay": ("tirebench_bringup.replay", (), "republish a recorded bag"),
    "info": ("tirebench_bringup.info", (), "run metadata, recorder counts and verdict of a bag"),
    "analyze": ("tirebench_bringup.analysis", (), "metrics, figures and report of recorded bags"),
    "export": (
        "tirebench_bringup.dataframes",
        (),
        "a bag's topics as CSV, Parquet or MATLAB .mat files, with units",
    ),
    "recover": (
        "tirebench_bringup.recover",
        (),
        "rewrite a bag cut short (no summary) as a complete bag",
    ),
    "graph": (
        "tirebench_bringup.introspection",
        (),
        "list nodes and topics, echo a topic, measure its rate",
    ),
    "doctor": (
        "tirebench_bringup.realtime_doctor",
        (),
        "machine check: what this PC holds in real time (doctor realtime [--rate HZ] [--cached])",
    ),
    "device-sim": (
        "tirebench_plant.device_simulator",
        (),
        "the bench model behind a pseudo-terminal, speaking the hardware protocol",
    ),
    "simulate-procedures": (
        "tirebench_identification.simulated_study",
        (),
        "bags of every identification and calibration procedure on a simulated bench with "
        "sensor noise (no bench needed)",
    ),
    "fit": ("tirebench_identification.fit_cli", (), "fit a friction model to recorded bags"),
    "calibrate": (
        "tirebench_identification.calibrate_cli",
        (),
        "bench parameters from coast-down and motor-test bags",
    ),
    "compare": (
        "tirebench_identification.compare_cli",
        (),
        "fit every friction model, validate on held-out bags, verdict table",
    ),
}


def _usage() -> str:
    width = max(map(len, SUBCOMMANDS))
    lines = ["usage: tirebench <command> [args...]", "", "commands:"]
    lines += [f"  {name:<{width}}  {help_}" for name, (_, _, help_) in SUBCOMMANDS.items()]
    lines += ["", "tirebench <command> --help describes each."]
    return "\n".join(lines)


def main(argv: list[str] | None = None) -> int:
    args = list(sys.argv[1:] if argv is None else argv)
    if not args or args[0] in ("-h", "--help"):
        print(_usage())
        return 0 if args else 2
    name, rest = args[0], args[1:]
    if name not in SUBCOMMANDS:
        print(
            f"tirebench: unknown command {name!r}; one of: {', '.join(SUBCOMMANDS)}",
            file=sys.stderr,
        )
        return 2
    module_name, leading, _ = SUBCOMMANDS[name]
    try:
        module = importlib.import_module(module_name)
    except ModuleNotFoundError as error:
        if error.name and module_name.startswith(error.name):
            print(
                f"tirebench {name}: not available in this installation ({module_name} is missing)",
                file=sys.stderr,
            )
            return 2
        raise
    except KeyboardInterrupt:  # Ctrl-C while the command's modules load (numpy, rclpy: seconds)
        print(f"tirebench {name}: interrupted", file=sys.stderr)
        return 130
    # A warning is one line naming the command, not Python's two with a source line.
    warnings.formatwarning = lambda message, category, *_rest, **_kw: (
        f"tirebench {name}: warning: {' '.join(str(message).split())}\n"
    )
    try:
        return int(module.main([*leading, *rest]) or 0)
    except KeyboardInterrupt:  # Ctrl-C before the command installed its own handler: no traceback
        print(f"tirebench {name}: interrupted", file=sys.stderr)
        return 130


if __name__ == "__main__":
    sys.exit(main())
