"""``tirebench demo`` (``./run demo``): the main job, end to end, on the simulated bench.

Runs one maneuver in lockstep with every node its own process (the
launcher), records it to an MCAP bag in rosbag2 layout, and analyses the bag:
metrics of docs/model.md §6, the thesis's Chapter 5 figure set and a one-page
report.  Everything lands in one run directory:

    runs/demo-<time>/
        bag/            metadata.yaml + bag_0.mcap
        logs/           one log per node
        report/         report.md, figures/*.png, signals.csv
"""

from __future__ import annotations

import argparse
import datetime as _dt
import sys
from pathlib import Path

from tirebench_bringup.analysis import main as analyze
from tirebench_bringup.launch_config import CONTROLLERS, LaunchConfig
from tirebench_bringup.launch_errors import EXIT_INVALID
from tirebench_bringup.launch_sequence import run_launch


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(prog="tirebench demo", description=__doc__.split("\n\n")[0])
    parser.add_argument("--maneuver", default="ramp", help="maneuver preset (default ramp)")
    parser.add_argument("--params", default="bench", help="parameter set (default bench)")
    parser.add_argument("--controller", default="backstepping", choices=CONTROLLERS)
    parser.add_argument("--out", type=Path, help="run directory (default runs/demo-<time>)")
    args = parser.parse_args(argv)
    stamp = _dt.datetime.now().strftime("%Y%m%d-%H%M%S")
    run_dir = (args.out or Path("runs") / f"demo-{stamp}").resolve()
    bag = run_dir / "bag"
    code = run_launch(
        LaunchConfig(
            maneuver=args.maneuver,
            parameter_set=args.params,
            controller=args.controller,
            run_dir=run_dir,
            record=bag,
            notes="tirebench demo: simulated bench",
        )
    )
    if code not in (0, EXIT_INVALID):
        print(f"[demo] the run failed (exit {code}); logs in {run_dir / 'logs'}", file=sys.stderr)
        return code
    # An invalid run is still a measurement: its report opens with the verdict.
    analysed = analyze([str(bag), "--out", str(run_dir / "report")])
    if analysed == 0:
        print(f"[demo] report: {run_dir / 'report' / 'report.md'}")
    if code == EXIT_INVALID:
        print(
            f"[demo] the run is invalid (exit {code}): see the verdict in the report",
            file=sys.stderr,
        )
    return code or analysed


if __name__ == "__main__":
    sys.exit(main())
