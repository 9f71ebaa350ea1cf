"""Replay of real-world bags: wall-stamped /diagnostics under --clock sim, SIGINT in every state,
bags cut short."""

from __future__ import annotations

import re
import signal
import sys
import time
from pathlib import Path

import pytest

from tirebench_bag.loader import read_raw
from tirebench_bringup.replay import plan_replay

WALL_START = (
    1_797_000_000_000_000_000  # a wall-clock stamp [ns], ≈ 1.8·10⁹ s as the recorder writes it
)


def diagnostics_bytes(stamp_ns: int) -> bytes:
    from diagnostic_msgs.msg import DiagnosticArray, DiagnosticStatus
    from rclpy.serialization import serialize_message

    message = DiagnosticArray()
    message.header.stamp.sec, message.header.stamp.nanosec = divmod(stamp_ns, 1_000_000_000)
    message.status = [DiagnosticStatus(name="plant", message="ok")]
    return serialize_message(message)


def bag_with_diagnostics(
    path: Path, messages, *, gap_after: int | None = None, gap_s: float = 0.0
) -> Path:
    """The synthetic stream (bench time from 1 s, 1 ms a step) with /diagnostics every 250 steps,
    stamped with the wall clock (as nodes stamp it); ``gap_after``: a pause of ``gap_s`` bench
    seconds after that step."""
    from tirebench_bag import BagWriter, RunMetadata
    from tirebench_bag.run_metadata import RUN_RECORD

    types = {
        "/clock": "rosgraph_msgs/msg/Clock",
        "/tirebench/plant_state": "tirebench_msgs/msg/PlantState",
        "/tirebench/reference": "tirebench_msgs/msg/Reference",
        "/tirebench/motor_command": "tirebench_msgs/msg/MotorCommand",
        "/tirebench/controller_state": "tirebench_msgs/msg/ControllerState",
        "/diagnostics": "diagnostic_msgs/msg/DiagnosticArray",
    }
    gap = int(gap_s * 1e9)
    with BagWriter(path) as writer:
        writer.add_file_metadata(
            RUN_RECORD, RunMetadata(parameter_set="bench", run_id="1111222233334444").to_record()
        )
        ids = {t: writer.add_topic(t, ty) for t, ty in types.items()}
        for topic, step, stamp, data in messages:
            shift = gap if gap_after is not None and step > gap_after else 0
            if (
                topic == "/clock"
            ):  # a Clock message carries its own stamp: rewrite it with the shift
                sec, nanosec = divmod(stamp + shift, 1_000_000_000)
                data = (
                    b"\x00\x01\x00\x00" + sec.to_bytes(4, "little") + nanosec.to_bytes(4, "little")
                )
            log = WALL_START + (stamp - 1_000_000_000) + shift
            writer.write(ids[topic], data, log, stamp + shift)
            if topic == "/clock" and step % 250 == 0:
                writer.write(ids["/diagnostics"], diagnostics_bytes(log), log, log)
    return path


def test_sim_clock_places_wall_stamped_diagnostics_by_receive_time(tmp_path, stream_messages):
    bag = bag_with_diagnostics(tmp_path / "diag", stream_messages(1000))
    raw = read_raw(bag)
    plan = plan_replay(raw, clock="sim")
    # The bench run lasts 0.999 s; the wall-stamped diagnostics no longer push the end to decades
    # away.
    assert plan.duration == pytest.approx(0.999, abs=1e-9)
    assert any("/diagnostics" in note and "receive time" in note for note in plan.notes)
    diagnostics = [offset for offset, topic, _ in plan.messages if topic == "/diagnostics"]
    assert diagnostics == pytest.approx(
        [0.0, 0.25, 0.5, 0.75], abs=1e-9
    )  # with the step they came with
    dropped = plan_replay(raw, clock="sim", foreign_stamps="drop")
    assert "/diagnostics" not in dropped.topics and not any(
        t == "/diagnostics" for _, t, _ in dropped.messages
    )
    assert any("left out" in note for note in dropped.notes)
    # Bench-time topics keep their order and pacing.
    states = [offset for offset, topic, _ in plan.messages if topic == "/tirebench/plant_state"]
    assert states == pytest.approx([k * 1e-3 for k in range(1000)], abs=1e-9)


def start_replay(node_launcher, bag, *args: str):
    return node_launcher.run_command(
        "replay", [sys.executable, "-m", "tirebench_bringup.cli", "replay", str(bag), *args]
    )


@pytest.mark.ros
def test_sim_replay_with_diagnostics_completes_and_warns_on_a_cut_short_bag(
    node_launcher, tmp_path, stream_messages
):
    bag = bag_with_diagnostics(tmp_path / "diag", stream_messages(2000))
    process = start_replay(node_launcher, bag, "--clock", "sim", "--rate", "2")
    # 2 s of bench time at rate 2: about 1 s; the margin covers process start-up on a loaded
    # machine.
    assert process.wait(60) == 0, process.log_text()
    published = float(
        re.search(r"published \d+ messages in ([0-9.]+) s", process.log_text()).group(1)
    )
    assert published < 2.0 / 2 + 10.0, process.log_text()
    assert "/diagnostics" in process.log_text() and "receive time" in process.log_text()

    cut = tmp_path / "cut"
    cut.mkdir()
    data = (bag / "diag_0.mcap").read_bytes()
    (cut / "cut_0.mcap").write_bytes(data[: len(data) // 2])
    process = node_launcher.run_command(
        "replay_cut",
        [sys.executable, "-m", "tirebench_bringup.cli", "replay", str(cut), "--rate", "20"],
    )
    assert process.wait(60) == 0, process.log_text()
    assert "warning: bag" in process.log_text() and "was cut short" in process.log_text()


@pytest.mark.ros
@pytest.mark.parametrize("moment", ["start", "pacing", "long pause"])
def test_sigint_ends_a_replay_within_two_seconds(node_launcher, tmp_path, stream_messages, moment):
    # A 1000 s pause in bench time after step 300: the replay sleeps there unless interrupted.
    bag = bag_with_diagnostics(
        tmp_path / "pause", stream_messages(600), gap_after=300, gap_s=1000.0
    )
    process = start_replay(node_launcher, bag, "--clock", "sim", "--rate", "0.5")
    if moment == "start":
        time.sleep(0.3)  # importing, reading the bag, starting rclpy
    else:
        # The plan's note is printed just before publishing starts.  "pacing": the first 0.3 s of
        # bench time take 0.6 s at rate 0.5; "long pause": well after them, in the 1000 s pause.
        deadline = time.monotonic() + 60
        while "warning: /diagnostics" not in process.log_text():
            assert time.monotonic() < deadline and process.returncode is None, process.log_text()
            time.sleep(0.05)
        time.sleep(0.2 if moment == "pacing" else 2.5)
        assert process.returncode is None, process.log_text()
    sent = time.monotonic()
    process.signal_group(signal.SIGINT)
    code = process.wait(10)
    elapsed = time.monotonic() - sent
    assert code is not None, f"still running 10 s after SIGINT ({moment})"
    assert code in (130, -signal.SIGINT), process.log_text()
    assert elapsed < 2.0, f"{elapsed:.2f} s to stop after SIGINT ({moment}): {process.log_text()}"
