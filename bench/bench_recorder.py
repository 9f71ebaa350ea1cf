"""Benchmark of the recorder (issue 7): prints one JSON document.

For each total message rate, one publisher process streams the four
tirebench message types round robin (step-numbered, 1 ms ticks) for a few
seconds to one subscriber process, in two trials of the same run:

* the recorder (``recorder_node``, writing its bag), then
* a plain rclpy spin loop with raw subscriptions that only counts messages
  (the reference: what Python + rclpy can take at all on this machine).

The publisher offers RELIABLE with KEEP_LAST 100, so a subscriber that falls
more than 100 samples behind loses the oldest ones (a KEEP_ALL publisher —
the bench's own QoS — would instead slow down, hiding the limit); it
publishes synchronously (RMW_FASTRTPS_PUBLICATION_MODE=SYNCHRONOUS), so that
its own busy loop cannot starve an asynchronous send thread, which would drop
samples before any subscriber saw them.  Losses are counted by the step
numbers (and by what never arrived).  Reported per rate: what was published,
what each subscriber received and missed, and their CPU use; and the highest
rate at which the recorder lost nothing.  Goal: ≥ 10 000 msg/s (2.5× the
bench's ≈ 4 000 msg/s in lockstep).

Every process runs on loopback only (ROS_AUTOMATIC_DISCOVERY_RANGE=LOCALHOST)
with a ROS_DOMAIN_ID claimed for this run.

Run: PYTHONPATH=tirebench_bag:tirebench_bringup:tirebench_plant \\
     python bench/bench_recorder.py [--quick]
"""

from __future__ import annotations

import argparse
import json
import os
import platform
import signal
import subprocess
import sys
import tempfile
import time
from pathlib import Path

TOPICS = {
    "plant_state": "PlantState",
    "reference": "Reference",
    "motor_command": "MotorCommand",
    "controller_state": "ControllerState",
}
NAMESPACE = "/tirebench"


def _qos():
    from rclpy.qos import DurabilityPolicy, HistoryPolicy, QoSProfile, ReliabilityPolicy

    return QoSProfile(
        history=HistoryPolicy.KEEP_LAST,
        depth=100,
        reliability=ReliabilityPolicy.RELIABLE,
        durability=DurabilityPolicy.VOLATILE,
    )


def publisher(rate: float, duration: float, subscribers: int) -> int:
    """Publish ``rate`` msg/s for ``duration`` s once ``subscribers`` match every topic; print
    JSON."""
    import rclpy
    from rclpy.duration import Duration
    from rclpy.node import Node
    from rclpy.serialization import serialize_message

    import tirebench_msgs.msg as msgs
    from tirebench_bag.cdr import probe_layout
    from tirebench_bag.message_definitions import full_definition_text, parse_schema

    rclpy.init()
    node = Node("bench_recorder_publisher", namespace=NAMESPACE)
    qos = _qos()
    templates, publishers, step_offsets = [], [], []
    for topic, type_name in TOPICS.items():
        cls = getattr(msgs, type_name)
        publishers.append(node.create_publisher(cls, topic, qos))
        raw = serialize_message(cls())
        full = f"tirebench_msgs/msg/{type_name}"
        offset, _ = probe_layout(
            parse_schema(full, full_definition_text(full)), full, raw
        ).offset_of("step")
        templates.append(bytearray(raw))
        step_offsets.append(offset)
    deadline = time.monotonic() + 30
    while any(p.get_subscription_count() < subscribers for p in publishers):
        if time.monotonic() > deadline:
            print(json.dumps({"error": "subscribers did not match"}), flush=True)
            return 3
        time.sleep(0.05)
    time.sleep(0.5)  # let the readers finish matching the writers too
    print("publishing", flush=True)
    per_tick = rate / 1000.0
    total = int(rate * duration)
    sent, step = 0, 0
    start = time.monotonic()
    cpu = time.process_time()
    while sent < total:
        due = min(total, int((time.monotonic() - start) * 1000.0 * per_tick) + 1)
        while sent < due:
            index = sent % len(publishers)
            template = templates[index]
            template[step_offsets[index] : step_offsets[index] + 8] = step.to_bytes(8, "little")
            publishers[index].publish(bytes(template))
            sent += 1
            if index == len(publishers) - 1:
                step += 1
        time.sleep(0.0005)
    elapsed = time.monotonic() - start
    cpu = time.process_time() - cpu
    for p in publishers:
        p.wait_for_all_acked(Duration(seconds=5.0))
    print(
        json.dumps(
            {"published": sent, "seconds": elapsed, "rate": sent / elapsed, "cpu": cpu / elapsed}
        ),
        flush=True,
    )
    node.destroy_node()
    rclpy.shutdown()
    return 0


def plain_subscriber() -> int:
    """A plain rclpy spin loop (raw subscriptions, one long-lived executor) counting by step."""
    import rclpy
    from rclpy.executors import SingleThreadedExecutor
    from rclpy.node import Node
    from rclpy.signals import SignalHandlerOptions

    import tirebench_msgs.msg as msgs

    stop = []
    rclpy.init(signal_handler_options=SignalHandlerOptions.NO)
    signal.signal(signal.SIGINT, lambda *_: stop.append(1))
    node = Node("bench_recorder_plain", namespace=NAMESPACE)
    counts = {topic: {"received": 0, "missed": 0, "last": -1} for topic in TOPICS}
    for topic, type_name in TOPICS.items():
        entry = counts[topic]

        def on_message(data: bytes, entry=entry) -> None:
            # Same CDR offset for all four types (empty frame_id): bytes 20..28.
            step = int.from_bytes(data[20:28], "little")
            entry["received"] += 1
            if entry["last"] >= 0 and step > entry["last"] + 1:
                entry["missed"] += step - entry["last"] - 1
            entry["last"] = max(entry["last"], step)

        node.create_subscription(getattr(msgs, type_name), topic, on_message, _qos(), raw=True)
    executor = SingleThreadedExecutor()
    executor.add_node(node)
    cpu = time.process_time()
    start = time.monotonic()
    while not stop:
        executor.spin_once(timeout_sec=0.05)
    print(
        json.dumps(
            {
                "received": sum(c["received"] for c in counts.values()),
                "missed": sum(c["missed"] for c in counts.values()),
                "cpu": (time.process_time() - cpu) / (time.monotonic() - start),
            }
        ),
        flush=True,
    )
    return 0


def _spawn(argv: list[str], env: dict[str, str], log: Path) -> subprocess.Popen:
    return subprocess.Popen(
        argv, env=env, stdout=open(log, "wb"), stderr=subprocess.STDOUT, start_new_session=True
    )


def _stop(process: subprocess.Popen) -> None:
    if process.poll() is None:
        os.killpg(process.pid, signal.SIGINT)
        try:
            process.wait(timeout=20)
        except subprocess.TimeoutExpired:
            os.killpg(process.pid, signal.SIGKILL)
            process.wait()


def _last_json(log: Path) -> dict:
    for line in reversed(log.read_text(errors="replace").splitlines()):
        if line.startswith("{"):
            return json.loads(line)
    raise RuntimeError(f"no result in {log}:\n{log.read_text(errors='replace')[-2000:]}")


def run_rate(
    rate: float, duration: float, env: dict[str, str], work: Path, subscriber: str
) -> dict:
    """One trial: the publisher at ``rate`` with one subscriber, the recorder or the plain loop."""
    from tirebench_bag import load_bag
    from tirebench_bringup.node_process import node_command

    tag = f"{subscriber}_{int(rate)}"
    bag = work / f"bag_{int(rate)}"
    log = work / f"{tag}.log"
    if subscriber == "recorder":
        argv = node_command(
            "tirebench_bringup",
            "recorder_node",
            ["-p", f"output:={bag}", "-p", "topics:=" + json.dumps(list(TOPICS))],
            env=env,
        )
    else:
        argv = [sys.executable, __file__, "--role", "plain"]
    process = _spawn(argv, env, log)
    pub_log = work / f"publisher_{tag}.log"
    # Synchronous publication: each sample leaves in publish() itself, so the
    # publisher's own busy loop cannot starve an asynchronous send thread
    # (whose KEEP_LAST history would then drop samples before sending them).
    pub_env = dict(env, RMW_FASTRTPS_PUBLICATION_MODE="SYNCHRONOUS")
    pub = _spawn(
        [
            sys.executable,
            __file__,
            "--role",
            "publisher",
            "--rate",
            str(rate),
            "--duration",
            str(duration),
            "--subscribers",
            "1",
        ],
        pub_env,
        pub_log,
    )
    cpu_before = None
    deadline = time.monotonic() + 60
    while cpu_before is None and time.monotonic() < deadline:  # CPU from the first message on
        if pub.poll() is not None:
            break
        if "publishing" in pub_log.read_text(errors="replace"):
            cpu_before = _process_cpu(process.pid)
        time.sleep(0.01)
    pub.wait(timeout=duration + 90)
    time.sleep(0.5)
    cpu = _process_cpu(process.pid) - (cpu_before or 0.0)
    _stop(process)
    published = _last_json(pub_log)
    if subscriber == "recorder":
        loaded = load_bag(bag)
        received, missed = loaded.counts.received, loaded.counts.missed
        if loaded.message_count != received:
            raise RuntimeError(
                f"bag holds {loaded.message_count} messages, recorder counted {received}"
            )
    else:
        result = _last_json(log)
        received, missed = result["received"], result["missed"]
    return {
        "received": received,
        "missed": missed,
        "lost": published["published"] - received,
        "cpu_fraction": round(cpu / published["seconds"], 2),
        "published": published["published"],
        "publish_rate": round(published["rate"]),
    }


def _process_cpu(pid: int) -> float:
    """User+system CPU seconds of a process (and its exec'd image) from /proc."""
    try:
        fields = Path(f"/proc/{pid}/stat").read_text().rsplit(")", 1)[1].split()
        return (int(fields[11]) + int(fields[12])) / os.sysconf("SC_CLK_TCK")
    except (OSError, IndexError, ValueError):
        return float("nan")


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--role", choices=("driver", "publisher", "plain"), default="driver")
    parser.add_argument("--rate", type=float, default=0.0)
    parser.add_argument("--duration", type=float, default=3.0)
    parser.add_argument("--subscribers", type=int, default=2)
    parser.add_argument(
        "--rates", type=float, nargs="+", default=[4000, 6000, 8000, 10000, 12000, 15000, 20000]
    )
    parser.add_argument("--quick", action="store_true", help="two rates, 2 s each")
    args = parser.parse_args()
    if args.role == "publisher":
        return publisher(args.rate, args.duration, args.subscribers)
    if args.role == "plain":
        return plain_subscriber()

    from tirebench_bringup.ros_environment import (
        check_loopback_only,
        claim_domain_id,
        ros_environment,
    )

    claim = claim_domain_id()
    env = ros_environment(claim.domain_id)
    env.setdefault("AMENT_PREFIX_PATH", sys.prefix)
    check_loopback_only(env)
    rates = [4000, 10000] if args.quick else args.rates
    duration = 2.0 if args.quick else args.duration
    results = []
    try:
        with tempfile.TemporaryDirectory(prefix="bench_recorder_") as scratch:
            for rate in rates:
                results.append(
                    {
                        "target_rate": rate,
                        "recorder": run_rate(rate, duration, env, Path(scratch), "recorder"),
                        "plain_rclpy_loop": run_rate(rate, duration, env, Path(scratch), "plain"),
                    }
                )
    finally:
        claim.release()

    def highest(kind: str) -> float:
        ok = [r["target_rate"] for r in results if r[kind]["lost"] == 0 and r[kind]["missed"] == 0]
        return max(ok) if ok else 0

    print(
        json.dumps(
            {
                "benchmark": "recorder sustained message rate",
                "machine": {"python": platform.python_version(), "cpus": os.cpu_count()},
                "duration_per_rate_s": duration,
                "publisher_qos": "RELIABLE, KEEP_LAST 100 (a lagging subscriber loses samples)",
                "method": "per rate: publisher + recorder, then publisher + plain rclpy loop (same "
                "stream)",
                "results": results,
                "recorder_highest_lossless_rate": highest("recorder"),
                "plain_loop_highest_lossless_rate": highest("plain_rclpy_loop"),
                "goal_msgs_per_s": 10000,
            },
            indent=2,
        )
    )
    return 0


if __name__ == "__main__":
    sys.exit(main())
