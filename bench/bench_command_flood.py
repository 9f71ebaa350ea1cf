"""The bench's step rate under a flood of foreign MotorCommands (issue 29), as one JSON document.

Three lockstep launches of one maneuver, on a domain of the benchmark's own (loopback only):

- ``quiet``: nothing else on the graph;
- ``flood``: ``--flooders`` processes (``tests/tirebench_bringup/rogue_commander.py flood``)
  publish ``--rate`` foreign commands a second between them (the newest state's step and
  token, another run id) from before the launch until it ends; each one's CPU share (its
  CPU seconds over its wall seconds, from ``/proc``) is measured;
- ``busy``: as many CPU-only processes, each burning that measured share (a duty cycle of
  busy loop and sleep, 10 ms periods), instead of the flood — the same load on the machine
  without a single message, so that ``flood`` against ``busy`` is what the messages
  themselves cost the bench, and ``busy`` against ``quiet`` what their CPU costs.

Each run: steps, seconds, steps/s, timed-out steps, the commands the plant counted as foreign
(``foreign_per_second``: the flood as the plant received it) and the launcher's exit status
(4 under the flood: the run is invalid, as it must be).  The load average is written beside
each run; on a machine busy with other work the three are not comparable — run it quiet.

Usage:  python bench/bench_command_flood.py [--maneuver constant] [--period 0.02]
                                            [--rate 5000] [--flooders 2]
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
from collections.abc import Callable, Sequence
from pathlib import Path

from tirebench_bringup.node_process import find_executable
from tirebench_bringup.ros_environment import claim_domain_id, ros_environment

ROGUE = Path(__file__).resolve().parents[1] / "tests" / "tirebench_bringup" / "rogue_commander.py"
FINISHED = re.compile(
    r"run finished: (\d+) steps in ([\d.]+) s \(([\d,]+) steps/s\); timeouts (\d+).*?"
    r"foreign (\d+), unauthenticated (\d+), duplicate (\d+)"
)
CLOCK_TICKS = os.sysconf("SC_CLK_TCK")


def cpu_seconds(pid: int) -> float:
    """User + system CPU time of process ``pid`` so far [s] (``/proc/<pid>/stat``)."""
    fields = Path(f"/proc/{pid}/stat").read_text().rsplit(")", 1)[1].split()
    return (int(fields[11]) + int(fields[12])) / CLOCK_TICKS


def burn(share: float) -> None:
    """A CPU-only load: busy for ``share`` of every 10 ms, asleep the rest (until killed)."""
    period = 0.01
    while True:
        start = time.monotonic()
        while time.monotonic() - start < share * period:
            pass
        time.sleep(max(period - (time.monotonic() - start), 0.0))


def launch(env: dict[str, str], run_dir: Path, args: Sequence[str]) -> dict:
    """One ``tirebench launch``: its figures from the launcher's summary line."""
    tirebench = find_executable("tirebench_bringup", "tirebench", env)
    load = os.getloadavg()
    result = subprocess.run(
        [str(tirebench), "launch", *args, "--run-dir", str(run_dir)],
        env=env,
        capture_output=True,
        text=True,
        timeout=900,
    )
    match = FINISHED.search(result.stdout)
    if match is None:
        return {"error": f"launch exited {result.returncode}", "output": result.stdout[-1500:]}
    steps, seconds = int(match.group(1)), float(match.group(2))
    return {
        "exit_status": result.returncode,
        "steps": steps,
        "seconds": seconds,
        "steps_per_second": round(steps / seconds, 1),
        "timed_out_steps": int(match.group(4)),
        "foreign_commands": int(match.group(5)),
        "foreign_per_second": round(int(match.group(5)) / seconds, 1),
        "unauthenticated_commands": int(match.group(6)),
        "duplicate_commands": int(match.group(7)),
        "load_average_before": [round(x, 2) for x in load],
        "load_average_after": [round(x, 2) for x in os.getloadavg()],
    }


def with_processes(
    env: dict[str, str], commands: list[list[str]], run: Callable[[], dict]
) -> tuple[dict, list[float]]:
    """``run()`` while ``commands`` run beside it; its result and each one's CPU share."""
    processes = [
        subprocess.Popen(c, env=env, stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
        for c in commands
    ]
    try:
        time.sleep(3.0)  # discovery: the flood is on before the launch starts
        started = time.monotonic()
        cpu_before = [cpu_seconds(p.pid) for p in processes]
        result = run()
        elapsed = time.monotonic() - started
        shares = [
            (cpu_seconds(p.pid) - before) / elapsed
            for p, before in zip(processes, cpu_before, strict=True)
        ]
    finally:
        for process in processes:
            process.kill()
            process.wait()
    return result, shares


class Runner:
    """One launch of the benchmark's maneuver per call, each in a run directory of its own."""

    def __init__(self, env: dict[str, str], tmp: Path, args: Sequence[str]) -> None:
        self.env, self.tmp, self.args, self.count = env, tmp, list(args), 0

    def __call__(self) -> dict:
        self.count += 1
        return launch(self.env, self.tmp / f"run{self.count}", self.args)


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--maneuver", default="constant")
    parser.add_argument("--period", type=float, default=0.02, help="control period [s]")
    parser.add_argument("--rate", type=float, default=5000.0, help="foreign commands a second")
    parser.add_argument("--flooders", type=int, default=2, help="processes sharing the rate")
    parser.add_argument("--burn", type=float, help=argparse.SUPPRESS)  # the busy child
    args = parser.parse_args(argv)
    if args.burn is not None:
        burn(args.burn)
        return 0
    claim = claim_domain_id()
    env = ros_environment(claim.domain_id)
    launch_args = ["--maneuver", args.maneuver, "--period", repr(args.period)]
    results: dict = {
        "benchmark": "lockstep step rate under a flood of foreign MotorCommands (issue 29)",
        "maneuver": args.maneuver,
        "control_period": args.period,
        "flood_rate": args.rate,
        "flooders": args.flooders,
        "cpu_count": os.cpu_count(),
    }
    with tempfile.TemporaryDirectory(prefix="bench_flood_") as tmp:
        runner = Runner(env, Path(tmp), launch_args)
        results["quiet"] = runner()
        flood = [
            [sys.executable, str(ROGUE), "flood", "--rate", repr(args.rate / args.flooders)]
        ] * args.flooders
        results["flood"], shares = with_processes(env, flood, runner)
        results["flood"]["flooder_cpu_shares"] = [round(s, 3) for s in shares]
        busy = [[sys.executable, __file__, "--burn", repr(s)] for s in shares]
        results["busy"], busy_shares = with_processes(env, busy, runner)
        results["busy"]["busy_cpu_shares"] = [round(s, 3) for s in busy_shares]
    flood_rate, busy_rate = (results[k].get("steps_per_second") for k in ("flood", "busy"))
    if flood_rate and busy_rate:
        results["flood_over_busy"] = round(flood_rate / busy_rate, 3)
    claim.release()
    print(json.dumps(results, indent=2))
    return 0


if __name__ == "__main__":
    sys.exit(main())
