"""Benchmark of the running bench over DDS (issue 6); prints one JSON document.

Measured in one run, so the figures can be compared as ratios on a shared,
noisy machine:

- ``ping_pong``: a plain two-process rclpy exchange of a PlantState and a
  MotorCommand with the bench QoS, (a) with a long-lived
  SingleThreadedExecutor (``spin_once``) and (b) taking messages by hand with
  one reused wait set, as the bench nodes do — round trips per second;
- ``lockstep``: ``tirebench launch`` of a maneuver with the `bench` plant
  (lugre_distributed, N = 50) — control steps per second — and the same with
  the recorder on (``--record``) when the recorder is installed;
- ``identity_check``: the cost of the run-identity check (issue 13): pairs
  of lockstep launches, one with the plant's check on (the default) and one
  with ``--set plant.identity_check:=false`` (the step-only rule; the
  messages still carry run_id and the token field), interleaved on/off/on/off
  so the machine's load drifts over both alike; the figure is 1 − (steps/s
  with the check) / (steps/s without), over the summed steps and seconds;
  next to it the check's own CPU time per step, measured in this process
  (``CommandAdmission``: token, admission, flag — with and without the
  check), which a loaded machine's run-to-run noise cannot hide;
- ``realtime``: the same maneuver in real-time mode at 1 kHz — tick lateness
  and command round trip (p50/p99, from the plant's /diagnostics), share of
  late commands and of timed-out steps.

Usage:  python bench/bench_lockstep.py [--maneuver constant] [--pingpong-seconds 3]
[--identity-pairs 2]
"""

from __future__ import annotations

import argparse
import json
import os
import re
import subprocess
import sys
import tempfile
import time
from pathlib import Path

from tirebench_bringup.node_process import find_executable
from tirebench_bringup.ros_environment import claim_domain_id, ros_environment


def ping_pong_role(role: str, seconds: float, by_hand: bool) -> None:
    """One side of the ping-pong (run in its own process)."""
    import rclpy
    from rclpy.executors import SingleThreadedExecutor
    from rclpy.node import Node

    from tirebench_msgs.msg import MotorCommand, PlantState
    from tirebench_plant.node_runtime import ManualTakeGroup, MessageWaiter
    from tirebench_plant.topics import BENCH_QOS

    rclpy.init()
    node = Node(f"pingpong_{role}")
    executor = SingleThreadedExecutor()
    executor.add_node(node)
    group = ManualTakeGroup() if by_hand else None
    inbox: list = []
    if role == "pong":
        publisher = node.create_publisher(MotorCommand, "/bench_pingpong/command", BENCH_QOS)
        subscription = node.create_subscription(
            PlantState,
            "/bench_pingpong/state",
            lambda m: (
                publisher.publish(
                    MotorCommand(
                        step=m.step, run_id=m.run_id, voltage=1.0, sample_token=m.sample_token
                    )
                )
                if not by_hand
                else None
            ),
            BENCH_QOS,
            callback_group=group,
        )
    else:
        publisher = node.create_publisher(PlantState, "/bench_pingpong/state", BENCH_QOS)
        subscription = node.create_subscription(
            MotorCommand, "/bench_pingpong/command", inbox.append, BENCH_QOS, callback_group=group
        )
    waiter = MessageWaiter(node, [subscription], executor if by_hand else None)
    deadline = time.monotonic() + 30
    while (
        publisher.get_subscription_count() < 1 or subscription.handle is None
    ) and time.monotonic() < deadline:
        executor.spin_once(timeout_sec=0.05)
    time.sleep(1.0)  # let both sides match
    if role == "pong":
        end = time.monotonic() + seconds + 5
        while time.monotonic() < end:
            if by_hand:
                while (message := waiter.take(subscription)) is not None:
                    publisher.publish(
                        MotorCommand(
                            step=message.step,
                            run_id=message.run_id,
                            voltage=1.0,
                            sample_token=message.sample_token,
                        )
                    )
                waiter.wait(0.05)
            else:
                executor.spin_once(timeout_sec=0.05)
    else:
        trips, start = 0, time.monotonic()
        while time.monotonic() - start < seconds:
            publisher.publish(PlantState(step=trips))
            while True:
                if by_hand:
                    message = waiter.take(subscription)
                    if message is not None and message.step == trips:
                        break
                    waiter.wait(0.5)
                else:
                    executor.spin_once(timeout_sec=0.5)
                    if inbox and inbox[-1].step == trips:
                        break
            trips += 1
        print(json.dumps({"round_trips_per_second": trips / (time.monotonic() - start)}))
    node.destroy_node()
    rclpy.try_shutdown()


def ping_pong(env: dict[str, str], seconds: float, by_hand: bool) -> float:
    args = [sys.executable, __file__, "--role"]
    flag = ["--by-hand"] if by_hand else []
    pong = subprocess.Popen(
        args + ["pong", "--pingpong-seconds", str(seconds), *flag],
        env=env,
        stdout=subprocess.DEVNULL,
        stderr=subprocess.DEVNULL,
    )
    try:
        ping = subprocess.run(
            args + ["ping", "--pingpong-seconds", str(seconds), *flag],
            env=env,
            capture_output=True,
            text=True,
            timeout=120,
        )
    finally:
        pong.kill()
        pong.wait()
    return json.loads(ping.stdout.strip().splitlines()[-1])["round_trips_per_second"]


def launch(env: dict[str, str], run_dir: Path, *args: str) -> dict:
    tirebench = find_executable("tirebench_bringup", "tirebench", env)
    result = subprocess.run(
        [str(tirebench), "launch", *args, "--run-dir", str(run_dir)],
        env=env,
        capture_output=True,
        text=True,
        timeout=900,
    )
    match = re.search(
        r"run finished: (\d+) steps in ([\d.]+) s \(([\d,]+) steps/s\); timeouts (\d+)",
        result.stdout,
    )
    if result.returncode != 0 or match is None:
        return {"error": f"launch exited {result.returncode}", "output": result.stdout[-1500:]}
    return {
        "steps": int(match.group(1)),
        "seconds": float(match.group(2)),
        "steps_per_second": int(match.group(1)) / float(match.group(2)),
        "timed_out_steps": int(match.group(4)),
    }


def admission_cpu_per_step(steps: int = 200_000) -> dict:
    """CPU time per lockstep step of the plant's admission work, with and without the check."""
    from tirebench_plant.command_admission import CommandAdmission

    figures = {}
    for check in (True, False):
        admission = CommandAdmission(check_identity=check)
        admission.reset(0x1234)
        start = time.process_time()
        for k in range(steps):
            token = admission.published(k)
            admission.take_conflict()
            admission.admit(0x1234, k, token, k, True)
        figures[f"admission_cpu_us_per_step_{'with' if check else 'without'}_check"] = (
            (time.process_time() - start) / steps * 1e6
        )
    return figures


def identity_check_cost(env: dict[str, str], tmp: str, maneuver: str, pairs: int) -> dict:
    """Lockstep with the plant's identity check on and off, interleaved (module docstring)."""
    runs: dict[str, list[dict]] = {"on": [], "off": []}
    for index in range(pairs):
        for side in ("on", "off") if index % 2 == 0 else ("off", "on"):
            extra = [] if side == "on" else ["--set", "plant.identity_check:=false"]
            runs[side].append(
                launch(env, Path(tmp, f"identity-{side}-{index}"), "--maneuver", maneuver, *extra)
            )
    result: dict = {"pairs": pairs, "runs": runs, **admission_cpu_per_step()}
    if any("error" in r for side in runs.values() for r in side):
        result["cost"] = "n/a: a run failed (see runs)"
        return result
    rate = {
        side: sum(r["steps"] for r in side_runs) / sum(r["seconds"] for r in side_runs)
        for side, side_runs in runs.items()
    }
    result.update(
        {
            "steps_per_second_with_check": rate["on"],
            "steps_per_second_without_check": rate["off"],
            "with_over_without": rate["on"] / rate["off"],
            "cost": 1.0 - rate["on"] / rate["off"],
            "goal": "< 0.05",
        }
    )
    return result


def realtime(env: dict[str, str], run_dir: Path, maneuver: str) -> dict:
    """A real-time run; the plant's timing figures from its last /diagnostics."""
    from diagnostic_msgs.msg import DiagnosticArray

    from tirebench_bringup.graph import GraphObserver

    os.environ.update({k: env[k] for k in ("ROS_DOMAIN_ID", "ROS_AUTOMATIC_DISCOVERY_RANGE")})
    tirebench = find_executable("tirebench_bringup", "tirebench", env)
    plant_values: dict[str, str] = {}
    with GraphObserver("bench_lockstep_observer") as graph:
        graph.node.create_subscription(
            DiagnosticArray,
            "/diagnostics",
            lambda a: [
                plant_values.update({kv.key: kv.value for kv in s.values})
                for s in a.status
                if s.name == "tirebench: plant"
            ],
            10,
        )
        process = subprocess.Popen(
            [
                str(tirebench),
                "launch",
                "--mode",
                "realtime",
                "--maneuver",
                maneuver,
                "--run-dir",
                str(run_dir),
            ],
            env=env,
            stdout=subprocess.PIPE,
            stderr=subprocess.STDOUT,
            text=True,
        )
        while process.poll() is None:
            graph.spin(0.1)
        output = process.stdout.read()
    if process.returncode != 0 or not plant_values:
        return {"error": f"launch exited {process.returncode}", "output": output[-1500:]}
    steps = max(int(plant_values.get("steps_run", "0")), 1)
    return {
        "rate_hz": 1000,
        "tick_lateness_p50_us": float(plant_values["tick_lateness_p50_us"]),
        "tick_lateness_p99_us": float(plant_values["tick_lateness_p99_us"]),
        "round_trip_p50_us": float(plant_values["round_trip_p50_us"]),
        "round_trip_p99_us": float(plant_values["round_trip_p99_us"]),
        "deadline_misses": int(plant_values["deadline_misses"]),
        "late_command_share": int(plant_values["late_commands"]) / steps,
        "timed_out_step_share": int(plant_values["timed_out_steps"]) / steps,
        "note": "from the plant's last /diagnostics (1 Hz), so the final second may be missing",
    }


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--maneuver", default="constant")
    parser.add_argument("--pingpong-seconds", type=float, default=3.0)
    parser.add_argument("--role", choices=("ping", "pong"), help=argparse.SUPPRESS)
    parser.add_argument("--by-hand", action="store_true", help=argparse.SUPPRESS)
    parser.add_argument("--skip-realtime", action="store_true")
    parser.add_argument(
        "--identity-pairs",
        type=int,
        default=2,
        help="on/off pairs of the identity-check A/B (0 = skip it)",
    )
    parser.add_argument(
        "--identity-only",
        action="store_true",
        help="only the identity-check A/B (no ping-pong, plain, recording, real time)",
    )
    args = parser.parse_args()
    if args.role:
        ping_pong_role(args.role, args.pingpong_seconds, args.by_hand)
        return 0

    claim = claim_domain_id()
    env = ros_environment(claim.domain_id)
    results: dict = {
        "benchmark": "lockstep and real-time bench over DDS",
        "maneuver": args.maneuver,
        "parameter_set": "bench (K_f != K_m: motor model not energy-conserving)",
        "cpu_count": os.cpu_count(),
        "load_average_at_start": os.getloadavg(),
    }
    with tempfile.TemporaryDirectory() as tmp:
        if args.identity_only:
            results["identity_check"] = identity_check_cost(
                env, tmp, args.maneuver, max(args.identity_pairs, 1)
            )
            results["load_average_at_end"] = os.getloadavg()
            claim.release()
            print(json.dumps(results, indent=2))
            return 0
        results["ping_pong_executor_round_trips_per_second"] = ping_pong(
            env, args.pingpong_seconds, False
        )
        results["ping_pong_by_hand_round_trips_per_second"] = ping_pong(
            env, args.pingpong_seconds, True
        )
        results["lockstep"] = launch(env, Path(tmp, "lockstep"), "--maneuver", args.maneuver)
        try:
            find_executable("tirebench_bringup", "recorder_node", env)
            results["lockstep_recording"] = launch(
                env,
                Path(tmp, "recording"),
                "--maneuver",
                args.maneuver,
                "--record",
                str(Path(tmp, "bag")),
            )
        except Exception as error:  # noqa: BLE001 (reported, not hidden)
            results["lockstep_recording"] = {"error": str(error)}
        if args.identity_pairs > 0:
            results["identity_check"] = identity_check_cost(
                env, tmp, args.maneuver, args.identity_pairs
            )
        if not args.skip_realtime:
            results["realtime"] = realtime(env, Path(tmp, "realtime"), args.maneuver)
    lockstep = results["lockstep"].get("steps_per_second")
    if lockstep:
        results["lockstep_over_ping_pong"] = (
            lockstep / results["ping_pong_executor_round_trips_per_second"]
        )
    results["load_average_at_end"] = os.getloadavg()
    claim.release()
    print(json.dumps(results, indent=2))
    return 0


if __name__ == "__main__":
    sys.exit(main())
