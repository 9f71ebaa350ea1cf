"""The recorder on a full disk: a 1 MiB tmpfs fills during the recording.

The recorder must name the full disk (log and exit status 5), end the MCAP file
on a record boundary, write metadata.yaml from its reserve, and the bag must read
back — value by value — up to where the disk filled; ``tirebench recover`` then
completes it.
"""

from __future__ import annotations

import sys
import warnings
from pathlib import Path

import pytest
from tmpfs_support import small_tmpfs

from tirebench_bag import load_bag
from tirebench_bringup.info import info_lines

pytestmark = pytest.mark.ros

PUBLISHER_SCRIPT = Path(__file__).resolve().parent / "bench_stream_publisher.py"


@pytest.fixture
def small_disk():
    """A 1 MiB tmpfs in a temporary directory (root only), unmounted afterwards."""
    with small_tmpfs("1m") as directory:
        yield directory


def test_recording_into_a_full_disk_names_it_and_keeps_what_was_written(
    node_launcher, graph, small_disk, stream
):
    from tirebench_bringup import recover

    bag = small_disk / "run"
    recorder = node_launcher.run_node(
        "tirebench_bringup",
        "recorder_node",
        "-p",
        f"output:={bag}",
        "-p",
        "flush_period:=0.1",
        "-p",
        "chunk_size:=32768",
        "-p",
        "parameter_set:=bench",
        name="recorder",
    )
    for topic in (
        "/tirebench/plant_state",
        "/tirebench/reference",
        "/tirebench/motor_command",
        "/tirebench/controller_state",
    ):
        assert graph.wait_for_endpoints(topic, subscribers=1, timeout=20), (
            f"recorder never subscribed {topic}"
        )
    # 20 000 steps x 5 messages is far more than 1 MiB.
    node_launcher.run_command(
        "publisher", [sys.executable, str(PUBLISHER_SCRIPT), "--steps", "20000", "--rate", "4000"]
    )
    code = recorder.wait(60)
    log = recorder.log_text()
    assert code == 5, log
    assert "disk full (ENOSPC)" in log and str(bag) in log, log

    custom = {}
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        loaded = load_bag(bag)
    assert loaded.info is not None, "metadata.yaml not written from the reserve"
    custom = loaded.info.custom_data
    assert custom["tirebench.closed_by"] == "write error"
    assert "disk full (ENOSPC)" in custom["tirebench.write_error"]
    assert any("could not write the whole bag" in w for w in loaded.warnings)
    assert not loaded.damage  # cut on a record boundary: a file cut short, not a damaged one
    shown = "\n".join(info_lines(bag))
    assert f"readable: {loaded.message_count} messages in the complete chunks" in shown
    plant = loaded.topic("/tirebench/plant_state")
    steps = plant["step"].tolist()
    assert len(steps) > 200 and steps == list(range(steps[0], steps[0] + len(steps)))
    expected = [stream.plant_values(k)["tire_speed"] for k in steps]
    assert plant["tire_speed"].tolist() == expected
    # The counts are what the recorder received up to the failed write (at least what the bag
    # holds).
    assert loaded.counts is not None and loaded.counts.topics[
        "/tirebench/plant_state"
    ].received >= len(steps)

    out = small_disk.parent / (small_disk.name + "-recovered")
    try:
        assert recover.main([str(bag), "-o", str(out)]) == 0
        with warnings.catch_warnings(record=True) as caught:
            warnings.simplefilter("always")
            repaired = load_bag(out)
        # Complete and intact; the one warning left is the recording's own end (the full disk).
        assert [
            str(w.message) for w in caught if "could not write the whole bag" not in str(w.message)
        ] == []
        assert (
            repaired.complete and repaired.topic("/tirebench/plant_state")["step"].tolist() == steps
        )
    finally:
        import shutil

        shutil.rmtree(out, ignore_errors=True)


def test_a_launch_whose_recording_fills_the_disk_names_it(node_launcher, small_disk, tmp_path):
    from tirebench_bringup.node_process import find_executable

    bag = small_disk / "ramp"
    tirebench = find_executable("tirebench_bringup", "tirebench")
    # The ramp maneuver (10 s at 1 kHz, five topics) is several MiB of bag: the disk fills mid-run.
    launch = node_launcher.run_command(
        "launch",
        [
            str(tirebench),
            "launch",
            "--maneuver",
            "ramp",
            "--record",
            str(bag),
            "--run-dir",
            str(tmp_path / "run"),
        ],
    )
    assert launch.wait(300) is not None, launch.log_text()
    output = launch.log_text()
    assert launch.returncode == 4, output  # an invalid run (README, the run verdict)
    assert "recorder could not write the bag (" in output and "disk full (ENOSPC)" in output, output
    assert "the run is invalid" in output and f"tirebench recover {bag}" in output, output
    assert "recorder_write_error" in output, output
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        loaded = load_bag(bag)
    assert (
        loaded.info is not None and "disk full" in loaded.info.custom_data["tirebench.write_error"]
    )
    steps = loaded.topic("/tirebench/plant_state")["step"].tolist()
    assert len(steps) > 100 and steps == list(range(steps[0], steps[0] + len(steps)))
