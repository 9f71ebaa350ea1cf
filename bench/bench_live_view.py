"""Benchmark: what a live viewer costs a lockstep run (issue 21); prints one JSON document.

Pairs of ``tirebench launch`` runs of one maneuver with the `bench` plant, in
one process and interleaved (A B, B A, ...) so that the figures compare as
ratios on a shared, noisy machine:

- ``plain``: the bench alone;
- ``live``: the same with ``--live 127.0.0.1:0`` and one viewer — a Foxglove
  WebSocket client in this process (the `websockets` package) subscribed to every
  channel and reading every message, as the Foxglove app would;
- ``live_idle`` (with ``--idle``): the live view running with no viewer (what
  the live view itself costs: its DDS reader and its takes, without serving).

Goal (issue 21): the live run's rate within 10 % of the plain run's.

Usage:  python bench/bench_live_view.py [--maneuver constant] [--pairs 3] [--live-rate 0] [--idle]
"""

from __future__ import annotations

import argparse
import asyncio
import json
import os
import re
import statistics
import subprocess
import sys
import tempfile
import threading
import time
from pathlib import Path

from tirebench_bringup.node_process import find_executable
from tirebench_bringup.ros_environment import claim_domain_id, ros_environment

FINISHED = re.compile(
    r"run finished: (\d+) steps in ([\d.]+) s \(([\d,]+) steps/s\); timeouts (\d+)"
)


class Viewer:
    """A Foxglove WebSocket client subscribed to every channel, counting what it reads."""

    def __init__(self, url: str) -> None:
        self.url = url
        self.frames = 0
        self.subscribed = threading.Event()
        self.stop = threading.Event()
        self.thread = threading.Thread(target=self._run, daemon=True)
        self.thread.start()

    def _run(self) -> None:
        import websockets

        try:
            asyncio.run(self._main())
        except websockets.exceptions.ConnectionClosed:
            pass  # the live view stopped with the run

    async def _main(self) -> None:
        import websockets

        deadline = time.monotonic() + 30
        while True:
            try:
                ws = await websockets.connect(
                    self.url,
                    subprotocols=["foxglove.sdk.v1"],
                    max_size=None,
                    compression=None,
                    close_timeout=1,
                )
                break
            except OSError:
                if time.monotonic() > deadline:
                    raise
                await asyncio.sleep(0.1)
        async with ws:
            channels = []
            while not channels:
                message = json.loads(await ws.recv())
                if message.get("op") == "advertise":
                    channels = message["channels"]
            await ws.send(
                json.dumps(
                    {
                        "op": "subscribe",
                        "subscriptions": [
                            {"id": index, "channelId": c["id"]} for index, c in enumerate(channels)
                        ],
                    }
                )
            )
            self.subscribed.set()
            while not self.stop.is_set():
                try:
                    frame = await asyncio.wait_for(ws.recv(), 0.2)
                except TimeoutError:
                    continue
                if isinstance(frame, bytes) and frame[:1] == b"\x01":
                    self.frames += 1


def run(env: dict[str, str], run_dir: Path, maneuver: str, config: str, live_rate: float) -> dict:
    tirebench = find_executable("tirebench_bringup", "tirebench", env)
    command = [str(tirebench), "launch", "--maneuver", maneuver, "--run-dir", str(run_dir)]
    live = config != "plain"
    if live:
        command += ["--live", "127.0.0.1:0", "--live-rate", str(live_rate)]
    if config == "live":
        command += ["--live-wait", "30"]
    process = subprocess.Popen(
        command, env=env, stdout=subprocess.PIPE, stderr=subprocess.STDOUT, text=True
    )
    lines: list[str] = []
    viewer = None
    assert process.stdout is not None
    for line in process.stdout:
        lines.append(line)
        found = re.search(r"live view: (ws://[\d.]+:\d+)", line)
        if found and viewer is None and config == "live":
            viewer = Viewer(found.group(1))
    process.wait()
    if viewer is not None:
        viewer.stop.set()
        viewer.thread.join(timeout=5)
    output = "".join(lines)
    match = FINISHED.search(output)
    if process.returncode != 0 or match is None:
        return {"error": f"launch exited {process.returncode}", "output": output[-1500:]}
    result = {
        "steps": int(match.group(1)),
        "seconds": float(match.group(2)),
        "steps_per_second": int(match.group(1)) / float(match.group(2)),
        "timed_out_steps": int(match.group(4)),
    }
    if live:
        summary = re.search(r"\[launch\] live view: (served .*)", output)
        result["live_view"] = (
            summary.group(1) if summary else "n/a (no summary in the launch output)"
        )
        result["viewer_frames_read"] = viewer.frames if viewer is not None else 0
        cpu = re.search(r"live view process CPU ([\d.]+) s", output)
        result["live_view_cpu_seconds"] = float(cpu.group(1)) if cpu else "n/a"
        if cpu:
            result["live_view_cpu_share_of_a_core"] = float(cpu.group(1)) / result["seconds"]
    return result


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--maneuver", default="constant")
    parser.add_argument("--pairs", type=int, default=3)
    parser.add_argument(
        "--live-rate", type=float, default=0.0, help="the live view's decimation (0 = full rate)"
    )
    parser.add_argument("--idle", action="store_true", help="also run the live view with no viewer")
    args = parser.parse_args()
    claim = claim_domain_id()
    env = ros_environment(claim.domain_id)
    results: dict = {
        "benchmark": "lockstep rate with one live viewer (Foxglove WebSocket) next to without",
        "maneuver": args.maneuver,
        "live_rate_hz": args.live_rate or "full",
        "parameter_set": "bench (K_f != K_m: motor model not energy-conserving)",
        "cpu_count": os.cpu_count(),
        "load_average_at_start": os.getloadavg(),
        "runs": [],
    }
    try:
        with tempfile.TemporaryDirectory() as tmp:
            configs = ["plain", "live"] + (["live_idle"] if args.idle else [])
            for pair in range(args.pairs):
                for config in configs if pair % 2 == 0 else configs[::-1]:
                    outcome = run(
                        env, Path(tmp, f"{pair}-{config}"), args.maneuver, config, args.live_rate
                    )
                    results["runs"].append({"pair": pair, "config": config, **outcome})
    finally:
        claim.release()
    rates = {
        config: [
            r["steps_per_second"]
            for r in results["runs"]
            if r["config"] == config and "steps_per_second" in r
        ]
        for config in ("plain", "live", "live_idle")
    }
    if rates["plain"] and rates["live"]:
        results["plain_steps_per_second_median"] = statistics.median(rates["plain"])
        results["live_steps_per_second_median"] = statistics.median(rates["live"])
        results["live_over_plain_median"] = (
            results["live_steps_per_second_median"] / results["plain_steps_per_second_median"]
        )
        pairs = {}
        for r in results["runs"]:
            if "steps_per_second" in r:
                pairs.setdefault(r["pair"], {})[r["config"]] = r["steps_per_second"]
        results["live_over_plain_per_pair"] = [
            p["live"] / p["plain"] for p in pairs.values() if "live" in p and "plain" in p
        ]
        if rates["live_idle"]:
            results["live_idle_steps_per_second_median"] = statistics.median(rates["live_idle"])
            results["live_idle_over_plain_median"] = (
                results["live_idle_steps_per_second_median"]
                / results["plain_steps_per_second_median"]
            )
        results["goal"] = "live_over_plain >= 0.90"
    else:
        results["live_over_plain_median"] = "n/a (a run failed; see runs)"
    results["load_average_at_end"] = os.getloadavg()
    print(json.dumps(results, indent=2))
    return 0


if __name__ == "__main__":
    sys.exit(main())
