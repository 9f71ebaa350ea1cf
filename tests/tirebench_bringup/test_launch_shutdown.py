"""Shutdown within 2 s (issue 29): SIGINT, SIGTERM or SIGHUP to a recording launcher mid-run,
with other launches and a busy loop beside it; every node process gone, the bag closed and
complete.  (SIGKILL, the launcher's lifeline: tests/tirebench_bringup/test_run_identity.py.)"""

from __future__ import annotations

import os
import re
import signal
import sys
from pathlib import Path

import pytest
from mcap.reader import make_reader

from tirebench_bringup.node_process import find_executable, wait_until
from tirebench_bringup.ros_environment import claim_domain_id, ros_environment

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))
from launch_support import busy_loop, descendants, gone_after, started_pids  # noqa: E402

pytestmark = pytest.mark.ros

SIGNALS = (signal.SIGINT, signal.SIGTERM, signal.SIGHUP)
NODES = {"plant", "trajectory", "controller", "recorder"}
HOLD = """
maneuvers:
  hold:
    description: "test: 8 m/s held for 60 s (the test ends it with a signal)"
    duration: 60.0
    speed: {type: constant, value: 8.0}
"""


@pytest.fixture
def domains(ros_env):
    """The session's domain and two more: three launches side by side, one per domain."""
    claims = [claim_domain_id() for _ in range(len(SIGNALS) - 1)]
    try:
        yield [ros_env] + [ros_environment(c.domain_id, base=ros_env) for c in claims]
    finally:
        for claim in claims:
            claim.release()


def test_every_node_is_gone_within_2_s_of_a_signal_to_its_launcher(
    node_launcher, tmp_path, domains
):
    """Three launches run side by side, each recording; their launchers get SIGINT, SIGTERM and
    SIGHUP in turn, each while the launches not yet stopped and a busy loop run beside it.

    Within 2 s of its signal every process the launcher started is gone (by pid, /proc), the
    launcher exits 128 + the signal, and the bag is complete: closed (its MCAP summary read by
    the mcap library), nothing missed, every plant state the launcher saw is in it, and the
    launcher's verdict in it says the run was cut short by that signal."""
    maneuvers = tmp_path / "hold.yaml"
    maneuvers.write_text(HOLD)
    tirebench = str(find_executable("tirebench_bringup", "tirebench"))
    launches = {}
    for signum, env in zip(SIGNALS, domains, strict=True):
        name = signal.Signals(signum).name
        command = [
            tirebench,
            "launch",
            *("--maneuver", "hold", "--maneuver-set", str(maneuvers)),
            *("--record", str(tmp_path / f"bag_{name}"), "--run-dir", str(tmp_path / name)),
            *("--timeout", "240"),
        ]
        launches[signum] = node_launcher.run_command(name, command, env=env)

    def in_progress(launch) -> bool:  # a progress line: plant states are flowing
        return re.search(r"\] t = .* step \d+/", launch.log_text()) is not None

    assert wait_until(
        lambda: all(in_progress(p) or not p.is_running() for p in launches.values()),
        timeout=180,
    )
    took = {}
    with busy_loop():
        for signum, launch in launches.items():
            assert launch.is_running(), launch.log_text()
            pids = started_pids(launch.log_text())
            assert set(pids) == NODES, launch.log_text()
            trees = {node: descendants(pid) for node, pid in pids.items()}
            os.kill(launch.process.pid, signum)
            gone = gone_after(trees, timeout=2.0)
            took[signal.Signals(signum).name] = gone
            assert set(gone) == NODES, (signum, gone, launch.log_text()[-3000:])
            assert launch.wait(30) == 128 + signum, launch.log_text()[-3000:]
    for name, gone in took.items():
        print(f"{name}: gone after " + ", ".join(f"{n} {t:.2f} s" for n, t in gone.items()))

    from tirebench_bag import load_bag
    from tirebench_bag.verdict_record import Verdict

    for signum, launch in launches.items():
        name = signal.Signals(signum).name
        how = "interrupted" if signum == signal.SIGINT else "terminated"
        assert f"{how} ({name}): stopping every node" in launch.log_text(), launch.log_text()
        bag_dir = tmp_path / f"bag_{name}"
        bag = load_bag(bag_dir)
        assert bag.complete, name
        assert bag.info.custom_data["tirebench.closed_by"].startswith("run cut short"), name
        # The launcher's verdict, handed to the recorder before it closed: cut short by the signal.
        verdict = Verdict.from_custom_data(bag.info.custom_data)
        assert verdict is not None and verdict.source.startswith("launcher"), verdict
        (cut,) = [e for e in verdict.events if e.cause == "run_incomplete"]
        assert not verdict.valid and cut.detail == name, verdict
        # Every plant state the launcher saw, and nothing missed by step number.
        plant = bag.counts.topics["/tirebench/plant_state"]
        assert plant.missed == 0 and plant.last_step >= cut.first_step, (plant, cut)
        (mcap_file,) = bag_dir.glob("*.mcap")
        with mcap_file.open("rb") as stream:
            summary = make_reader(stream).get_summary()
        assert summary is not None and summary.statistics is not None  # closed with its summary
        channel = next(c for c in summary.channels.values() if c.topic == "/tirebench/plant_state")
        assert summary.statistics.channel_message_counts[channel.id] == plant.received
