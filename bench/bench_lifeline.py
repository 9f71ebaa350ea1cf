"""Lifeline losses of lockstep launches on a busy machine (issue 28), as one JSON document.

``--runs`` lockstep launches of a short maneuver, one after the other, on a domain of the
benchmark's own (loopback only), while ``--busy`` processes burn a core each at normal
priority (a plain busy loop, started before the first launch and killed after the last).
Each run: the launcher's exit status and verdict headline, its wall time, whether any node
stopped on its lifeline (a ``lifeline of launcher run … lost`` line in a node's log, with
its reason), each node's longest heartbeat silence and late looks (the line a node logs when
it stops with its launcher alive) and the load average before and after it.  ``--freeze``
stops one process of each launch (SIGSTOP) for ``--freeze-seconds`` once the graph is up: a
process that got no CPU for that long.

Variants (``--variants``, interleaved run by run so the machine's load drifts over both
alike):

- ``watched``: the launch as it is — every node on the launcher's host watches the
  launcher's process (``lifeline_pid``) and judges the heartbeat's silence with 5 s
  (:mod:`tirebench_node.lifeline_watch`);
- ``heartbeat``: ``--set NODE.lifeline_pid:=0`` for every node, so the heartbeat alone
  (``lifeline_timeout`` 0.75 s, counted in the time the node was awake) is the lifeline, as
  for a node on another host.

The goal (issue 28): 0 lifeline losses, every run valid, for ``watched``.

``--sender-seconds S`` instead measures the launcher's heartbeat alone: ``--runs`` rounds of
a sender process (:class:`tirebench_bringup.run_guard.Heartbeat`, its main thread computing
in Python as the launcher's does) at SCHED_FIFO ``HEARTBEAT_PRIORITY`` and one at normal
priority, interleaved, each heard for S seconds by a listener at normal priority beside the
busy loops: the longest gap and the 99th percentile between two heartbeats.

Usage:  python bench/bench_lifeline.py [--runs 20] [--busy 2] [--variants watched,heartbeat]
                                       [--maneuver constant] [--period 0.01] [--record]
                                       [--freeze launcher|plant|trajectory|controller]
                                       [--freeze-seconds 1.5]
        python bench/bench_lifeline.py --sender-seconds 30 --runs 2 --busy 6
"""

from __future__ import annotations

import argparse
import json
import os
import re
import signal
import subprocess
import sys
import tempfile
import time
from collections.abc import Sequence
from dataclasses import asdict, dataclass
from pathlib import Path

from tirebench_bringup.node_process import find_executable
from tirebench_bringup.ros_environment import claim_domain_id, ros_environment

LOST = re.compile(r"^(\w+): lifeline of launcher run [0-9a-f]{16} lost \((.*)\): stopping$", re.M)
WATCH = re.compile(
    r"^(\w+): lifeline of launcher run [0-9a-f]{16}: (\d+) heartbeats, the longest silence "
    r"([\d.]+) s of [\d.]+ s allowed, (\d+) late looks",
    re.M,
)
HEADLINE = re.compile(r"\[launch\] (run (?:VALID|INVALID).*)$", re.M)
VARIANTS = ("watched", "heartbeat")
REPOSITORY = Path(__file__).resolve().parents[1]
NODES = ("plant", "trajectory", "controller")


def uptime() -> str:
    return subprocess.run(["uptime"], capture_output=True, text=True).stdout.strip()


@dataclass(frozen=True)
class Freeze:
    """Stop one process of a launch (SIGSTOP) for ``seconds``, then let it go on (SIGCONT):
    a process that got no CPU for that long, as on a machine far busier than the busy loops
    make it."""

    target: str  # launcher | plant | trajectory | controller
    seconds: float

    def apply(self, launcher_pid: int, output: str) -> None:
        pids = {"launcher": launcher_pid} | {
            name: int(pid) for name, pid in re.findall(r"started (\w+)\b.* \(pid (\d+)\)", output)
        }
        pid = pids[self.target]
        os.kill(pid, signal.SIGSTOP)
        time.sleep(self.seconds)
        os.kill(pid, signal.SIGCONT)


@dataclass
class LaunchResult:
    """One launch: what the launcher said and what its nodes' logs say of the lifeline."""

    exit_status: int
    verdict: str
    valid: bool
    lifeline_losses: list[dict[str, str]]
    longest_silence: dict[str, float]  # node -> [s], from its log's last lifeline line
    late_looks: dict[str, int]  # node -> looks that came > 0.25 s after the one before
    node_died: bool
    wall_seconds: float
    load_average_before: list[float]
    load_average_after: list[float]
    output_tail: str = ""


def launch(
    env: dict[str, str], run_dir: Path, args: Sequence[str], freeze: Freeze | None
) -> LaunchResult:
    """One ``tirebench launch``: exit status, verdict headline, lifeline losses, wall time;
    with ``freeze``, that process stopped (SIGSTOP) for a while once the graph is up."""
    tirebench = find_executable("tirebench_bringup", "tirebench", env)
    load = os.getloadavg()
    run_dir.mkdir(parents=True)
    output_path = run_dir / "launch.out"
    pending = freeze
    started = time.monotonic()
    with output_path.open("w") as output:
        process = subprocess.Popen(
            [str(tirebench), "launch", *args, "--run-dir", str(run_dir)],
            env=env,
            stdout=output,
            stderr=subprocess.STDOUT,
            text=True,
        )
        while process.poll() is None:
            if pending is not None and "graph is up" in output_path.read_text():
                pending.apply(process.pid, output_path.read_text())
                pending = None
            time.sleep(0.05)
    wall = time.monotonic() - started
    stdout = output_path.read_text()
    logs = [log.read_text(errors="replace") for log in sorted((run_dir / "logs").glob("*.log"))]
    losses = [{"node": node, "reason": why} for text in logs for node, why in LOST.findall(text)]
    watches = [match for text in logs for match in WATCH.findall(text)]
    headline = HEADLINE.findall(stdout)
    verdict = headline[-1] if headline else ""
    code = process.returncode
    return LaunchResult(
        exit_status=code,
        verdict=verdict,
        valid=code == 0 and verdict.startswith("run VALID"),
        lifeline_losses=losses,
        longest_silence={node: float(silence) for node, _n, silence, _late in watches},
        late_looks={node: int(late) for node, _n, _silence, late in watches},
        node_died="node_died" in stdout,
        wall_seconds=round(wall, 2),
        load_average_before=[round(x, 2) for x in load],
        load_average_after=[round(x, 2) for x in os.getloadavg()],
        output_tail="" if code == 0 else without_local_paths(stdout[-1500:], run_dir.parent),
    )


def without_local_paths(text: str, tmp: Path) -> str:
    """``text`` with this machine's temporary directory and checkout named, not spelled out."""
    return text.replace(str(tmp), "<tmp>").replace(str(REPOSITORY), "<repository>")


def variant_arguments(variant: str, record: bool) -> list[str]:
    if variant == "watched":
        return []
    nodes = NODES + (("recorder",) if record else ())
    return [word for node in nodes for word in ("--set", f"{node}.lifeline_pid:=0")]


def summary(runs: list[LaunchResult]) -> dict[str, object]:
    loads = [run.load_average_before[0] for run in runs]
    return {
        "runs": len(runs),
        "runs_with_lifeline_loss": sum(bool(run.lifeline_losses) for run in runs),
        "invalid_runs": sum(not run.valid for run in runs),
        "longest_silence_max": max(
            (s for run in runs for s in run.longest_silence.values()), default=None
        ),
        "late_looks_total": sum(n for run in runs for n in run.late_looks.values()),
        "load_1min_min_max": [min(loads), max(loads)] if loads else [],
        "wall_seconds_median": sorted(run.wall_seconds for run in runs)[len(runs) // 2]
        if runs
        else None,
    }


def heartbeat_sender(priority: int, seconds: float) -> None:
    """The launcher's heartbeat (:class:`Heartbeat`) at ``priority`` (0: normal) for ``seconds``
    while the main thread computes in Python, as the launcher's does (the GIL is contended)."""
    import rclpy  # noqa: PLC0415 — a role of this script, run in a process of its own

    from tirebench_bringup.run_guard import Heartbeat  # noqa: PLC0415 — the same

    rclpy.init()
    heartbeat = Heartbeat(rclpy.create_node("bench_lifeline_sender"), 0x28, priority=priority)
    print(json.dumps({"notice": heartbeat.notice}), flush=True)
    end = time.monotonic() + seconds
    while time.monotonic() < end:
        pass
    heartbeat.stop()


def heartbeat_listener(seconds: float) -> None:
    """Hear the lifeline topic for ``seconds`` (normal priority); the gaps between heartbeats."""
    import rclpy  # noqa: PLC0415 — a role of this script, run in a process of its own
    from rclpy.qos import QoSProfile, ReliabilityPolicy  # noqa: PLC0415 — the same
    from std_msgs.msg import UInt64  # noqa: PLC0415 — the same

    rclpy.init()
    node = rclpy.create_node("bench_lifeline_listener")
    heard: list[float] = []
    qos = QoSProfile(depth=5, reliability=ReliabilityPolicy.BEST_EFFORT)
    node.create_subscription(
        UInt64, "/tirebench/lifeline", lambda _m: heard.append(time.monotonic()), qos
    )
    end = time.monotonic() + seconds
    while time.monotonic() < end:
        rclpy.spin_once(node, timeout_sec=0.05)
    gaps = sorted(b - a for a, b in zip(heard[1:-1], heard[2:], strict=False))  # not the first
    print(
        json.dumps(
            {
                "heartbeats": len(heard),
                "gap_max": round(gaps[-1], 3) if gaps else None,
                "gap_p99": round(gaps[int(0.99 * len(gaps))], 3) if gaps else None,
            }
        )
    )


def sender_gaps(env: dict[str, str], seconds: float, rounds: int) -> list[dict[str, object]]:
    """The heartbeat at SCHED_FIFO and at normal priority, interleaved, each heard by a listener
    (in processes of their own, beside the busy loops); one entry per sender."""
    from tirebench_bringup.run_guard import HEARTBEAT_PRIORITY  # noqa: PLC0415 — rclpy-heavy

    results: list[dict[str, object]] = []
    for priority in [HEARTBEAT_PRIORITY, 0] * rounds:
        role = [sys.executable, __file__, "--role"]
        listener = subprocess.Popen(
            [*role, f"listener:{seconds + 2}"], env=env, stdout=subprocess.PIPE, text=True
        )
        time.sleep(1.0)  # the listener joins the graph first
        sender = subprocess.run(
            [*role, f"sender:{priority}:{seconds}"], env=env, capture_output=True, text=True
        )
        heard, _ = listener.communicate(timeout=60)
        results.append(
            {
                "priority": priority,
                **json.loads(sender.stdout.splitlines()[0]),
                **json.loads(heard),
                "load_average": [round(x, 2) for x in os.getloadavg()],
            }
        )
        print(f"sender at priority {priority}: {results[-1]}", file=sys.stderr)
    return results


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--runs", type=int, default=20, help="launches per variant")
    parser.add_argument("--busy", type=int, default=2, help="busy-loop processes beside them")
    parser.add_argument("--variants", default="watched", help="comma-separated: watched,heartbeat")
    parser.add_argument("--maneuver", default="constant")
    parser.add_argument("--period", type=float, default=0.01, help="control period [s]")
    parser.add_argument("--record", action="store_true", help="record each run (the recorder)")
    parser.add_argument(
        "--freeze",
        choices=("launcher", "plant", "trajectory", "controller"),
        help="in each run, stop this process (SIGSTOP) for --freeze-seconds once the graph is up",
    )
    parser.add_argument("--freeze-seconds", type=float, default=1.5)
    parser.add_argument(
        "--sender-seconds",
        type=float,
        help="instead of launches: the heartbeat alone at SCHED_FIFO and at normal priority, "
        "--runs rounds of this many seconds each, the gaps a listener hears",
    )
    parser.add_argument("--role", help=argparse.SUPPRESS)  # sender:PRIORITY:S | listener:S
    args = parser.parse_args(argv)
    if args.role:
        kind, *values = args.role.split(":")
        if kind == "sender":
            heartbeat_sender(int(values[0]), float(values[1]))
        else:
            heartbeat_listener(float(values[0]))
        return 0
    variants = [v for v in args.variants.split(",") if v]
    if unknown := [v for v in variants if v not in VARIANTS]:
        print(f"bench_lifeline: --variants {unknown}: allowed are {', '.join(VARIANTS)}")
        return 2
    freeze = Freeze(args.freeze, args.freeze_seconds) if args.freeze else None
    claim = claim_domain_id()
    env = ros_environment(claim.domain_id)
    base = ["--maneuver", args.maneuver, "--period", repr(args.period)]
    results: dict[str, object] = {
        "benchmark": "lifeline losses of lockstep launches beside busy loops (issue 28)",
        "maneuver": args.maneuver,
        "control_period": args.period,
        "record": args.record,
        "freeze": None if freeze is None else asdict(freeze),
        "busy_processes": args.busy,
        "cpu_count": os.cpu_count(),
        "uptime_at_start": uptime(),
    }
    runs: dict[str, list[LaunchResult]] = {v: [] for v in variants}
    busy = [subprocess.Popen([sys.executable, "-c", "while True: pass"]) for _ in range(args.busy)]
    try:
        if args.sender_seconds:
            results["senders"] = sender_gaps(env, args.sender_seconds, args.runs)
            variants = []
            runs = {}
        with tempfile.TemporaryDirectory(prefix="bench_lifeline_") as tmp:
            for index in range(args.runs if variants else 0):
                for variant in variants:
                    run_dir = Path(tmp) / f"{variant}{index}"
                    record = ["--record", str(run_dir / "bag")] if args.record else []
                    launch_args = base + record + variant_arguments(variant, args.record)
                    runs[variant].append(launch(env, run_dir, launch_args, freeze))
                    print(f"{variant} {index}: {runs[variant][-1].verdict}", file=sys.stderr)
    finally:
        for process in busy:
            process.kill()
            process.wait()
        claim.release()
    results["uptime_at_end"] = uptime()
    results["summary"] = {v: summary(r) for v, r in runs.items()}
    results["runs"] = {v: [asdict(run) for run in r] for v, r in runs.items()}
    print(json.dumps(results, indent=2))
    return 0


if __name__ == "__main__":
    sys.exit(main())
