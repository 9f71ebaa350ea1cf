"""Benchmark of ``tirebench sweep`` (issue 22): prints one JSON document.

One sweep (the `bench` ramp, 10 s, backstepping and PI over slip gains / bandwidths)
run three ways in this one process, each into a fresh cache: serially, on a local
Dask cluster of 1 worker and of 2 workers (processes on 127.0.0.1).  Reported: runs
per second of each (the cluster's start-up is timed apart: it is paid once per
sweep, not per run), the speed-up of 2 workers over serial (goal ≥ 1.8× on 2 cores),
and the engine's overhead per run — a sweep of very short runs (0.05 s maneuvers)
through the engine minus the same runs called directly — as a share of one 10 s
maneuver's run time (goal < 5 %).  Every figure is measured here, on a machine
other processes share (``cpu_count`` and ``load_average`` say how busy it was).

Run: source tools/env.sh && python bench/bench_sweep.py [--runs N] [--quick]
"""

from __future__ import annotations

import argparse
import json
import os
import platform
import statistics
import tempfile
import time
from pathlib import Path

from tirebench_bringup.sweep import engine
from tirebench_bringup.sweep.runs import execute
from tirebench_bringup.sweep.spec import spec_from_mapping

SHORT = """
maneuvers:
  blip:
    description: "bench: 0.05 s constant speed (engine overhead)"
    duration: 0.05
    speed: {type: constant, value: 6.0}
"""


def ramp_spec(runs: int, maneuver: str = "ramp", maneuver_set: str = ""):
    half = max(1, runs // 2)
    grid = [
        {"controller": "backstepping", "gains.slip_gain": 20.0 + 60.0 * i / half}
        for i in range(half)
    ]
    grid += [
        {"controller": "pi", "gains.slip_bandwidth": 20.0 + 60.0 * i / (runs - half)}
        for i in range(runs - half)
    ]
    fixed = {"maneuver": maneuver, **({"maneuver_set": maneuver_set} if maneuver_set else {})}
    return spec_from_mapping({"fixed": fixed, "runs": grid})


def timed_sweep(spec, **where) -> dict:
    with tempfile.TemporaryDirectory() as directory:
        started = time.perf_counter()
        outcome = engine.run_sweep(spec, Path(directory), progress=open(os.devnull, "w"), **where)
        elapsed = time.perf_counter() - started
    assert outcome.computed == len(spec.runs) and outcome.failed == 0, outcome.where
    return {"seconds": elapsed, "runs": len(spec.runs), "runs_per_s": len(spec.runs) / elapsed}


def on_cluster(spec, workers: int) -> dict:
    from distributed import Client

    started = time.perf_counter()
    cluster = engine.local_cluster(workers=workers)
    client = Client(cluster)
    client.run(engine.warm_up)  # the workers' imports: start-up, not the runs' rate
    startup = time.perf_counter() - started
    try:
        result = timed_sweep(spec, client=client)
    finally:
        client.close()
        cluster.close()
    return {**result, "cluster_startup_s": startup, "workers": workers}


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--runs", type=int, default=8, help="runs of the 10 s ramp (default 8)")
    parser.add_argument("--quick", action="store_true", help="4 runs, 20 short runs")
    args = parser.parse_args()
    runs = 4 if args.quick else args.runs
    spec = ramp_spec(runs)
    engine.warm_up()  # this process's imports, as the workers' are warmed up
    serial = timed_sweep(spec, serial=True)
    one = on_cluster(spec, 1)
    two = on_cluster(spec, 2)

    # One 10 s run, directly (the denominator of the overhead goal): the median of 3.
    single = [
        execute(spec.runs[0], spec.control_period, spec.max_share)["elapsed_s"] for _ in range(3)
    ]
    with tempfile.TemporaryDirectory() as directory:
        path = Path(directory) / "short.yaml"
        path.write_text(SHORT)
        short = ramp_spec(10 if args.quick else 40, "blip", str(path))
        direct_started = time.perf_counter()
        for run in short.runs:
            execute(run, short.control_period, short.max_share)
        direct = time.perf_counter() - direct_started
        through = timed_sweep(short, serial=True)
        from distributed import Client

        cluster = engine.local_cluster(workers=1)
        client = Client(cluster)
        client.run(engine.warm_up)
        try:
            through_cluster = timed_sweep(short, client=client)
        finally:
            client.close()
            cluster.close()
    run_time = statistics.median(single)
    serial_overhead = (through["seconds"] - direct) / len(short.runs)
    cluster_overhead = (through_cluster["seconds"] - direct) / len(short.runs)
    print(
        json.dumps(
            {
                "benchmark": "sweep",
                "python": platform.python_version(),
                "cpu_count": os.cpu_count(),
                "load_average": os.getloadavg(),
                "maneuver": "bench ramp, 10 s, T = 1 ms (10001 steps)",
                "serial": serial,
                "local_cluster_1_worker": one,
                "local_cluster_2_workers": two,
                "speedup_2_workers_over_serial": two["runs_per_s"] / serial["runs_per_s"],
                "speedup_goal": 1.8,
                "one_10s_run_s": run_time,
                "overhead": {
                    "short_runs": len(short.runs),
                    "short_runs_direct_s": direct,
                    "per_run_serial_engine_s": serial_overhead,
                    "per_run_1_worker_cluster_s": cluster_overhead,
                    "serial_share_of_10s_run": serial_overhead / run_time,
                    "cluster_share_of_10s_run": cluster_overhead / run_time,
                    "goal_share": 0.05,
                },
            },
            indent=1,
        )
    )


if __name__ == "__main__":
    main()
