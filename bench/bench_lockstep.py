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
  late commands and of timed-out steps;
- ``options``: lockstep and real time again under each set of real-time
  options (``RT_VARIANTS``: scheduling policy, CPU layout, memory lock, gc
  mode — issue 18), next to the same run's ``none`` and ping-pong by hand,
  with what the plant reported as applied.

With ``--hosts`` (issue 23; root, network namespaces): the same figures across
a link.  Three hosts of the benchmark's own (``tests/netns_support.py``:
network namespaces on one veth switch, 198.18.23.0/24, DDS over UDPv4 only,
unicast discovery): the plant on ``plant``, the controller on ``ctl``, the
launcher and trajectory on ``rec``.  In one run: the by-hand ping-pong between
``plant`` and ``ctl`` and on loopback, lockstep steps/s across the link and on
loopback, and the real-time run across the link (late share, round trip).
No added delay: this kernel has no netem, and no userspace forwarder was
written (README, "Across machines").

Usage:  python bench/bench_lockstep.py [--maneuver constant] [--pingpong-seconds 3]
                                       [--identity-pairs 2]
        python bench/bench_lockstep.py --only-variants [--variants none,fifo,all]
        python bench/bench_lockstep.py --hosts [--maneuver constant] [--realtime-period 5e-3]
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
from collections.abc import Sequence
from pathlib import Path

from tirebench_bringup.node_process import find_executable
from tirebench_bringup.ros_environment import claim_domain_id, ros_environment


def ping_pong_role(role: str, seconds: float, by_hand: bool) -> None:
    """One side of the ping-pong (run in its own process)."""
    import rclpy
    from rclpy.executors import SingleThreadedExecutor
    from rclpy.node import Node

    from tirebench_msgs.msg import MotorCommand, PlantState
    from tirebench_node.node_runtime import ManualTakeGroup, MessageWaiter
    from tirebench_node.topics import BENCH_QOS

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


def _fifo() -> None:
    """In the child before exec: SCHED_FIFO 10, the priority the bench variants use."""
    os.sched_setscheduler(0, os.SCHED_FIFO, os.sched_param(10))


def ping_pong(
    env: dict[str, str],
    seconds: float,
    by_hand: bool,
    fifo: bool = False,
    ping_prefix: tuple[str, ...] = (),
    pong_prefix: tuple[str, ...] = (),
) -> float:
    """Round trips per second; ``fifo``: both sides under SCHED_FIFO 10 (the fair baseline
    of the fifo variants); each side through its prefix (``ip netns exec``: another host)."""
    args = [sys.executable, __file__, "--role"]
    flag = ["--by-hand"] if by_hand else []
    before_exec = _fifo if fifo else None
    pong = subprocess.Popen(
        [*pong_prefix, *args, "pong", "--pingpong-seconds", str(seconds), *flag],
        env=env,
        stdout=subprocess.DEVNULL,
        stderr=subprocess.DEVNULL,
        preexec_fn=before_exec,
    )
    try:
        ping = subprocess.run(
            [*ping_prefix, *args, "ping", "--pingpong-seconds", str(seconds), *flag],
            env=env,
            capture_output=True,
            text=True,
            timeout=120,
            preexec_fn=before_exec,
        )
    finally:
        pong.kill()
        pong.wait()
    return json.loads(ping.stdout.strip().splitlines()[-1])["round_trips_per_second"]


def launch(env: dict[str, str], run_dir: Path, *args: str, prefix: tuple[str, ...] = ()) -> dict:
    tirebench = find_executable("tirebench_bringup", "tirebench", env)
    result = subprocess.run(
        [*prefix, str(tirebench), "launch", *args, "--run-dir", str(run_dir)],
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
    from tirebench_model.command_admission import CommandAdmission

    figures = {}
    for check in (True, False):
        admission = CommandAdmission(check_identity=check)
        admission.reset(0x1234)
        start = time.process_time()
        for k in range(steps):
            token = admission.published(k)
            admission.take_conflict()
            admission.admit(0x1234, k, token, 0.0, 0, k, True)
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


# The real-time option sets measured side by side (tirebench_node.realtime; `tirebench
# launch --help`).  "none" is the same run's baseline.  On 2 cores the layout puts the plant
# alone on core 0 and trajectory + controller on core 1 (the recorder, when on, with the plant).
RT_VARIANTS: dict[str, list[str]] = {
    "none": [],
    "fifo": ["--rt-policy", "fifo"],
    "cpu": ["--cpu", "plant=0,trajectory=1,controller=1,recorder=0,launcher=0"],
    "fifo_cpu": [
        "--rt-policy",
        "fifo",
        "--cpu",
        "plant=0,trajectory=1,controller=1,recorder=0,launcher=0",
    ],
    "all": [
        "--rt-policy",
        "fifo",
        "--cpu",
        "plant=0,trajectory=1,controller=1,recorder=0,launcher=0",
        "--mlock",
        "--gc",
        "manual",
    ],
}
APPLIED_KEYS = ("rt_policy", "rt_priority", "rt_cpus", "rt_mlock", "rt_gc", "rt_problems")


def realtime(
    env: dict[str, str],
    run_dir: Path,
    maneuver: str,
    extra: Sequence[str] = (),
    period: float = 1e-3,
) -> dict:
    """A real-time run; the plant's timing figures from its last /diagnostics."""
    from diagnostic_msgs.msg import DiagnosticArray

    from tirebench_bringup.graph import GraphObserver

    os.environ.update(
        {
            k: env[k]
            for k in ("ROS_DOMAIN_ID", "ROS_AUTOMATIC_DISCOVERY_RANGE", "ROS_STATIC_PEERS")
            if k in env
        }
    )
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
                "--period",
                repr(period),
                *extra,
            ],
            env=env,
            stdout=subprocess.PIPE,
            stderr=subprocess.STDOUT,
            text=True,
        )
        while process.poll() is None:
            graph.spin(0.1)
        output = process.stdout.read()
    # Exit 4 is a run that finished and was judged invalid (late commands, deadline misses,
    # timed-out steps): its timing figures are the measurement.
    if process.returncode not in (0, 4) or not plant_values:
        return {"error": f"launch exited {process.returncode}", "output": output[-1500:]}
    steps = max(int(plant_values.get("steps_run", "0")), 1)

    def figure(key: str) -> float | str:
        # The hardware driver has no tick of its own (the device's) and no round-trip ring.
        return float(plant_values[key]) if key in plant_values else "n/a (not reported)"

    return {
        "rate_hz": round(1.0 / period),
        "exit_status": process.returncode,
        "launcher_summary": [
            line for line in output.splitlines() if "run finished" in line or "INVALID" in line
        ],
        "tick_lateness_p50_us": figure("tick_lateness_p50_us"),
        "tick_lateness_p99_us": figure("tick_lateness_p99_us"),
        "round_trip_p50_us": figure("round_trip_p50_us"),
        "round_trip_p99_us": figure("round_trip_p99_us"),
        "deadline_misses": int(plant_values["deadline_misses"]),
        "timed_out_steps": int(plant_values["timed_out_steps"]),
        "late_commands": int(plant_values["late_commands"]),
        "steps_run": steps,
        "late_command_share": int(plant_values["late_commands"]) / steps,
        "timed_out_step_share": int(plant_values["timed_out_steps"]) / steps,
        "note": "from the plant's last /diagnostics (1 Hz), so the final second may be missing",
        "plant_applied": {k: plant_values.get(k, "n/a") for k in APPLIED_KEYS},
        "verdict": next(
            (
                line.split("[launch] ", 1)[1]
                for line in output.splitlines()
                if "run VALID" in line or "run INVALID" in line
            ),
            "n/a (no verdict line)",
        ),  # fmt: skip
    }


def hardware_path(
    env: dict[str, str], tmp: str, maneuver: str, name: str, device: list[str], extra: list[str]
) -> dict:
    """``tirebench device-sim`` (default realtime pacing) + ``launch --plant driver`` at 1 kHz."""
    tirebench = find_executable("tirebench_bringup", "tirebench", env)
    link = Path(tmp, f"device-{name}")
    simulator = subprocess.Popen(
        [str(tirebench), "device-sim", "--link", str(link), "--duration", "300", *device],
        env=env,
        stdout=subprocess.PIPE,
        stderr=subprocess.STDOUT,
        text=True,
    )
    try:
        deadline = time.monotonic() + 30
        while not link.exists() and time.monotonic() < deadline and simulator.poll() is None:
            time.sleep(0.1)
        result = realtime(
            env,
            Path(tmp, f"hardware-{name}"),
            maneuver,
            ["--plant", "driver", "--device", str(link), *extra],
        )
    finally:
        simulator.terminate()
        try:
            out, _ = simulator.communicate(timeout=10)
        except subprocess.TimeoutExpired:
            simulator.kill()
            out, _ = simulator.communicate()
    result["device_sim"] = [line for line in out.splitlines() if line.startswith("device-sim")]
    result["device_arguments"] = " ".join(device)
    return result


def across_hosts(maneuver: str, seconds: float, realtime_period: float = 1e-3) -> dict:
    """Ping-pong, lockstep and real time across a link of three hosts of our own, next to the
    same on loopback, in one run (module docstring)."""
    sys.path.insert(0, str(Path(__file__).resolve().parent.parent / "tests"))
    import netns_support

    reason = netns_support.unavailable_reason()
    if reason is not None:
        return {"error": f"n/a: no hosts of our own here ({reason})"}
    claim = claim_domain_id()
    loopback = ros_environment(claim.domain_id)
    results: dict = {
        "benchmark": "the bench across a link (three network namespaces, one veth switch)",
        "maneuver": maneuver,
        "parameter_set": "bench (K_f != K_m: motor model not energy-conserving)",
        "cpu_count": os.cpu_count(),
        "load_average_at_start": os.getloadavg(),
        "link": "veth pairs to a bridge, UDPv4 only (Fast DDS shared memory off), no added delay",
    }
    with (
        tempfile.TemporaryDirectory() as tmp,
        netns_support.test_hosts(["plant", "ctl", "rec"], Path(tmp)) as hosts,
    ):
        env = dict(loopback)
        env.update(hosts.ros_settings(claim.domain_id))
        by_name = hosts.hosts
        placement = (
            "--discovery-range",
            "subnet",
            "--static-peers",
            hosts.static_peers(),
            "--host",
            "plant=plant",
            "--host",
            "controller=ctl",
            "--host-prefix",
            "plant=" + " ".join(by_name["plant"].prefix),
            "--host-prefix",
            "ctl=" + " ".join(by_name["ctl"].prefix),
        )
        rec = tuple(by_name["rec"].prefix)
        results["ping_pong_by_hand_across_link_round_trips_per_second"] = ping_pong(
            env,
            seconds,
            True,
            ping_prefix=tuple(by_name["plant"].prefix),
            pong_prefix=tuple(by_name["ctl"].prefix),
        )
        results["ping_pong_by_hand_loopback_round_trips_per_second"] = ping_pong(
            loopback, seconds, True
        )
        before = hosts.counters("ctl")
        results["lockstep_across_link"] = launch(
            env, Path(tmp, "hosts"), "--maneuver", maneuver, *placement, prefix=rec
        )
        after = hosts.counters("ctl")
        results["lockstep_across_link"]["controller_link_packets"] = {
            k: after[k] - before[k] for k in ("rx_packets", "tx_packets")
        }
        results["lockstep_loopback"] = launch(
            loopback, Path(tmp, "loopback"), "--maneuver", maneuver
        )
        probe = subprocess.run(
            [*rec, sys.executable, __file__, "--role", "realtime", "--maneuver", maneuver,
             "--run-dir", str(Path(tmp, "realtime")), f"--realtime-period={realtime_period!r}",
             *(f"--launch-arg={a}" for a in placement)],
            env=env, capture_output=True, text=True, timeout=900,
        )  # fmt: skip
        results["realtime_loopback"] = realtime(
            loopback, Path(tmp, "realtime-loopback"), maneuver, period=realtime_period
        )
        try:
            results["realtime_across_link"] = json.loads(probe.stdout.strip().splitlines()[-1])
        except (IndexError, json.JSONDecodeError):
            results["realtime_across_link"] = {
                "error": f"n/a: the real-time probe exited {probe.returncode}",
                "output": (probe.stdout + probe.stderr)[-1500:],
            }
    across = results["lockstep_across_link"].get("steps_per_second")
    local = results["lockstep_loopback"].get("steps_per_second")
    if across and local:
        results["lockstep_across_over_loopback"] = across / local
        results["lockstep_across_over_ping_pong_across"] = (
            across / results["ping_pong_by_hand_across_link_round_trips_per_second"]
        )
        results["ping_pong_across_over_loopback"] = (
            results["ping_pong_by_hand_across_link_round_trips_per_second"]
            / results["ping_pong_by_hand_loopback_round_trips_per_second"]
        )
    results["load_average_at_end"] = os.getloadavg()
    claim.release()
    return results


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--maneuver", default="constant")
    parser.add_argument("--pingpong-seconds", type=float, default=3.0)
    parser.add_argument("--role", choices=("ping", "pong", "realtime"), help=argparse.SUPPRESS)
    parser.add_argument("--run-dir", help=argparse.SUPPRESS)
    parser.add_argument("--launch-arg", action="append", default=[], help=argparse.SUPPRESS)
    parser.add_argument(
        "--hosts",
        action="store_true",
        help="across a link of three hosts of our own (network namespaces; root)",
    )
    parser.add_argument("--by-hand", action="store_true", help=argparse.SUPPRESS)
    parser.add_argument("--skip-realtime", action="store_true")
    parser.add_argument(
        "--variants",
        default="none,fifo,cpu,fifo_cpu,all",
        help=f"real-time option sets to compare (of {', '.join(RT_VARIANTS)}); "
        "each runs lockstep and real time",
    )
    parser.add_argument(
        "--hardware",
        action="store_true",
        help="also the driver + device simulator path in real time, without and with options",
    )
    parser.add_argument(
        "--only-variants",
        action="store_true",
        help="only ping-pong by hand and the option variants (no identity A/B, no recording)",
    )
    parser.add_argument(
        "--realtime-period",
        type=float,
        default=1e-3,
        help="with --hosts: the real-time runs' control period [s] (default 1e-3: 1 kHz)",
    )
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
    if args.role == "realtime":  # inside a host of --hosts: the launcher's graph is there
        print(json.dumps(realtime(dict(os.environ), Path(args.run_dir), args.maneuver,
                                  tuple(args.launch_arg), args.realtime_period)))  # fmt: skip
        return 0
    if args.role:
        ping_pong_role(args.role, args.pingpong_seconds, args.by_hand)
        return 0
    if args.hosts:
        print(
            json.dumps(
                across_hosts(args.maneuver, args.pingpong_seconds, args.realtime_period), indent=2
            )
        )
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
            results["ping_pong_by_hand_fifo_round_trips_per_second"] = ping_pong(
                env, args.pingpong_seconds, True, fifo=True
            )
        except (OSError, subprocess.SubprocessError, ValueError) as error:
            results["ping_pong_by_hand_fifo_round_trips_per_second"] = f"n/a: {error}"
        variants = [v.strip() for v in args.variants.split(",") if v.strip()]
        if unknown := [v for v in variants if v not in RT_VARIANTS]:
            parser.error(f"--variants {unknown}: allowed are {', '.join(RT_VARIANTS)}")
        results["options"] = {}
        for name in variants:
            lock = launch(
                env, Path(tmp, f"lockstep-{name}"), "--maneuver", args.maneuver, *RT_VARIANTS[name]
            )
            if "steps_per_second" in lock:
                lock["over_ping_pong_by_hand"] = (
                    lock["steps_per_second"] / results["ping_pong_by_hand_round_trips_per_second"]
                )
                fifo_rate = results["ping_pong_by_hand_fifo_round_trips_per_second"]
                if isinstance(fifo_rate, float) and "fifo" in RT_VARIANTS[name]:
                    lock["over_ping_pong_by_hand_fifo"] = lock["steps_per_second"] / fifo_rate
            results["options"][name] = {
                "arguments": " ".join(RT_VARIANTS[name]),
                "lockstep": lock,
                "realtime": (
                    {"skipped": "--skip-realtime"}
                    if args.skip_realtime
                    else realtime(
                        env, Path(tmp, f"realtime-{name}"), args.maneuver, RT_VARIANTS[name]
                    )
                ),
            }
        if args.hardware:
            fifo = RT_VARIANTS["fifo_cpu"]
            results["hardware_path"] = {
                "none": hardware_path(env, tmp, args.maneuver, "none", [], []),
                "fifo_cpu": hardware_path(
                    env,
                    tmp,
                    args.maneuver,
                    "fifo_cpu",
                    ["--rt-policy", "fifo", "--cpu", "0"],
                    list(fifo),
                ),
            }
        if args.only_variants:
            results["load_average_at_end"] = os.getloadavg()
            claim.release()
            print(json.dumps(results, indent=2))
            return 0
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
