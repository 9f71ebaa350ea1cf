"""Benchmark of bag analysis (issue 7): prints one JSON document.

A 60 s run at 1 kHz with every tirebench topic (PlantState, Reference,
MotorCommand, ControllerState, /clock: 300 000 messages) is written as a bag
with the project's writer, then analysed as ``tirebench analyze`` does:
load (read + bulk CDR decoding), join by step, docs/model.md §6 metrics (the
controller library's ``compute_metrics``), the Chapter 5 figure set, and —
outside the goal — CSV and the Markdown report.  Goal: load + metrics +
figures under 5 s.  Each stage is the best of ``--repeat`` runs.

Run: P=tirebench_bag:tirebench_bringup:tirebench_plant:tirebench_trajectory:tirebench_control
     PYTHONPATH=$P python bench/bench_analysis.py [--seconds 60] [--repeat 2]
"""

from __future__ import annotations

import argparse
import json
import math
import os
import platform
import tempfile
import time
from pathlib import Path

PERIOD = 1e-3


def write_bag(path: Path, steps: int) -> int:
    """A bench-like run: smooth signals on the 1 ms grid, every field set."""
    from builtin_interfaces.msg import Time
    from rclpy.serialization import serialize_message
    from rosgraph_msgs.msg import Clock

    from tirebench_bag import BagWriter
    from tirebench_bag.run_metadata import RUN_RECORD, RunMetadata, to_custom_data
    from tirebench_model.parameters import parameter_set_path
    from tirebench_msgs.msg import ControllerState, MotorCommand, PlantState, Reference
    from tirebench_node.topics import BENCH_QOS, CLOCK_QOS

    run = RunMetadata(
        parameter_set="bench",
        parameter_set_yaml=Path(parameter_set_path("bench")).read_text(),
        controller="backstepping",
        maneuver="sinusoid",
        start_time_ns=time.time_ns(),
    )
    count = 0
    with BagWriter(path, custom_data=to_custom_data(run.to_record())) as writer:
        writer.add_file_metadata(RUN_RECORD, run.to_record())
        ids = {
            "clock": writer.add_topic(
                "/clock", "rosgraph_msgs/msg/Clock", offered_qos_profiles=[CLOCK_QOS]
            ),
            "plant": writer.add_topic(
                "/tirebench/plant_state",
                "tirebench_msgs/msg/PlantState",
                offered_qos_profiles=[BENCH_QOS],
            ),
            "reference": writer.add_topic(
                "/tirebench/reference",
                "tirebench_msgs/msg/Reference",
                offered_qos_profiles=[BENCH_QOS],
            ),
            "command": writer.add_topic(
                "/tirebench/motor_command",
                "tirebench_msgs/msg/MotorCommand",
                offered_qos_profiles=[BENCH_QOS],
            ),
            "controller": writer.add_topic(
                "/tirebench/controller_state",
                "tirebench_msgs/msg/ControllerState",
                offered_qos_profiles=[BENCH_QOS],
            ),
        }
        log = time.time_ns()
        for k in range(steps):
            t = k * PERIOD
            ns = round(t * 1e9)
            stamp = Time(sec=ns // 1_000_000_000, nanosec=ns % 1_000_000_000)
            v = 6.0 + 2.0 * math.sin(2 * math.pi * 0.2 * t)
            w2 = v / 0.36
            s = -0.2 - 0.05 * math.sin(2 * math.pi * 0.2 * t)
            w1 = (v - s) / 0.12
            i = 0.6 + 0.2 * math.sin(2 * math.pi * 0.2 * t)
            plant = PlantState(
                step=k,
                tire_speed=w1,
                roller_speed=w2,
                current=i,
                commanded_voltage=7.0,
                applied_voltage=7.0,
                roller_surface_speed=v,
                slip_velocity=s,
                slip_ratio=s / max(v, 0.12 * w1),
                friction_coefficient=-0.1 + 0.01 * math.sin(t),
                normal_load=42.92,
            )
            reference = Reference(
                step=k,
                roller_surface_speed=v,
                roller_surface_acceleration=0.8 * math.cos(t),
                roller_speed=w2,
                friction_coefficient=-0.1,
                slip_velocity=s,
                tire_speed=w1,
                current=i,
                voltage=7.0,
                feasible=True,
                done=k == steps - 1,
            )
            command = MotorCommand(step=k, voltage=7.0 + 0.1 * math.sin(t))
            controller = ControllerState(
                step=k,
                roller_speed_error=1e-3 * math.exp(-t),
                slip_velocity_error=1e-4,
                virtual_current=i,
                current_error=1e-6,
                lyapunov=1e-8,
                estimated_friction_coefficient=-0.1,
                unsaturated_voltage=7.0,
                voltage=7.0,
            )
            for message in (plant, reference, command, controller):
                message.header.stamp = stamp
            for key, message in (
                ("clock", Clock(clock=stamp)),
                ("plant", plant),
                ("reference", reference),
                ("command", command),
                ("controller", controller),
            ):
                log += 200_000
                writer.write(ids[key], serialize_message(message), log, ns)
                count += 1
    return count


def best(repeat: int, work):
    times, result = [], None
    for _ in range(repeat):
        start = time.perf_counter()
        result = work()
        times.append(time.perf_counter() - start)
    return min(times), result


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--seconds", type=float, default=60.0, help="run length [s] at 1 kHz")
    parser.add_argument("--repeat", type=int, default=2)
    args = parser.parse_args()
    import warnings

    from tirebench_bag import load_bag
    from tirebench_bringup.analysis import bench_parameters_of, closed_loop_series, run_signals
    from tirebench_bringup.figures import draw_figure_set
    from tirebench_bringup.report import write_report, write_signals_csv
    from tirebench_control.closed_loop import compute_metrics

    steps = int(round(args.seconds / PERIOD)) + 1
    with tempfile.TemporaryDirectory(prefix="bench_analysis_") as scratch:
        bag = Path(scratch) / "bag"
        start = time.perf_counter()
        messages = write_bag(bag, steps)
        write_seconds = time.perf_counter() - start
        size = sum(f.stat().st_size for f in bag.iterdir())

        with warnings.catch_warnings():
            warnings.simplefilter("ignore")
            load_s, loaded = best(args.repeat, lambda: load_bag(bag))
        join_s, signals = best(args.repeat, lambda: run_signals(loaded))
        params = bench_parameters_of(loaded)
        metrics_s, _ = best(
            args.repeat,
            lambda: compute_metrics(
                params, closed_loop_series(signals, params), signals.control_period
            ),
        )
        from tirebench_bringup.analysis import analyze_bag

        analysis = analyze_bag(bag)
        figures_s, _ = best(
            args.repeat, lambda: draw_figure_set([analysis], Path(scratch) / "figures")
        )
        csv_s, _ = best(1, lambda: write_signals_csv(analysis, Path(scratch) / "signals.csv"))
        full_s, _ = best(1, lambda: write_report([analyze_bag(bag)], Path(scratch) / "report"))
    core = load_s + join_s + metrics_s + figures_s
    print(
        json.dumps(
            {
                "benchmark": "analysis of a recorded run",
                "machine": {"python": platform.python_version(), "cpus": os.cpu_count()},
                "run": {
                    "seconds": args.seconds,
                    "steps": steps,
                    "messages": messages,
                    "bag_bytes": size,
                    "bag_write_seconds": round(write_seconds, 2),
                },
                "seconds": {
                    "load": round(load_s, 3),
                    "join_by_step": round(join_s, 3),
                    "metrics": round(metrics_s, 3),
                    "figures": round(figures_s, 3),
                    "csv": round(csv_s, 3),
                    "whole_report_including_csv": round(full_s, 3),
                },
                "load_metrics_figures_seconds": round(core, 3),
                "goal_seconds": 5.0,
                "goal_met": core < 5.0,
            },
            indent=2,
        )
    )
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
