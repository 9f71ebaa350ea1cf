"""Bags as DataFrames and ``tirebench export``: each format read back by another library.

The reference is the bag loader's own arrays (``load_bag``); the exported files are
read with pandas (CSV), pyarrow (Parquet) and scipy.io (.mat), never with the code
that wrote them, and the units are checked against the .msg comments.
"""

from __future__ import annotations

import os
import re
import select
import shutil
import signal
import subprocess
import sys

import numpy as np
import pandas as pd
import pyarrow.parquet as pq
import pytest
import scipy.io
from tmpfs_support import small_tmpfs

from tirebench_bag import load_bag
from tirebench_bringup import dataframes

PLANT = "/tirebench/plant_state"


@pytest.fixture(scope="module")
def run_result(short_maneuver_file, offline_run):
    return offline_run("backstepping", short_maneuver_file)


@pytest.fixture
def bag(run_result, bagkit, tmp_path):
    return bagkit.write_closed_loop_bag(run_result, tmp_path / "bag", "backstepping")


def test_units_come_from_the_message_definition() -> None:
    text = (
        "std_msgs/Header header  # stamp = bench time\n"
        "uint8 FRICTION_SIMULATED=0  # mu is the simulated truth [-]\n"
        "float64 tire_speed  # omega1, tire angular speed [rad/s]\n"
        "float64 slip_ratio  # lambda = s / max(R2|omega2|, 0.01 m/s) [-]\n"
        "uint64 step  # plant step k\n"
        "================================================================================\n"
        "MSG: std_msgs/Header\nfloat64 other  # [m]\n"
    )
    assert dataframes.definition_units(text) == {
        "header": "",
        "tire_speed": "rad/s",
        "slip_ratio": "-",
        "step": "",
    }


def test_bag_frames_hold_the_loader_arrays_with_units(bag) -> None:
    loaded = load_bag(bag)
    frames = dataframes.bag_frames(bag)
    assert set(frames) == set(loaded.topics)
    plant = frames[PLANT]
    topic = loaded.topics[PLANT]
    for field, values in topic.fields.items():
        np.testing.assert_array_equal(plant[field].to_numpy(), values)
    np.testing.assert_array_equal(plant["time"].to_numpy(), topic.stamp)
    units = plant.attrs["units"]
    assert units["tire_speed"] == "rad/s" and units["current"] == "A"
    assert units["applied_voltage"] == "V" and units["time"] == "s" and units["step"] == ""


def test_csv_parquet_and_mat_read_back_equal_to_the_loader(bag, tmp_path) -> None:
    loaded = load_bag(bag)
    topic = loaded.topics[PLANT]

    # CSV: pandas; the unit in each column name
    assert dataframes.main([str(bag), "--format", "csv", "-o", str(tmp_path / "csv")]) == 0
    table = pd.read_csv(tmp_path / "csv" / "plant_state.csv")
    assert "tire_speed [rad/s]" in table.columns and "step" in table.columns
    np.testing.assert_array_equal(table["tire_speed [rad/s]"].to_numpy(), topic["tire_speed"])
    np.testing.assert_array_equal(table["step"].to_numpy(), topic["step"])

    # Parquet: pyarrow; the unit in the field metadata
    assert dataframes.main([str(bag), "--format", "parquet", "-o", str(tmp_path / "pq")]) == 0
    parquet = pq.read_table(tmp_path / "pq" / "plant_state.parquet")
    assert parquet.schema.field("current").metadata == {b"unit": b"A"}
    assert parquet.schema.metadata[b"topic"] == PLANT.encode()
    for field in ("tire_speed", "current", "step", "voltage_clipped"):
        np.testing.assert_array_equal(parquet.column(field).to_numpy(), topic[field])

    # .mat: scipy.io; a struct per topic, a units struct, MATLAB identifiers only
    assert dataframes.main([str(bag), "--format", "mat", "-o", str(tmp_path / "mat")]) == 0
    (path,) = (tmp_path / "mat").glob("*.mat")
    mat = scipy.io.loadmat(path, squeeze_me=True, struct_as_record=False)
    plant = mat["plant_state"]
    np.testing.assert_array_equal(plant.tire_speed, topic["tire_speed"])
    np.testing.assert_array_equal(plant.header_stamp_sec, topic["header.stamp.sec"])
    assert mat["units"].plant_state.tire_speed == "rad/s"
    assert mat["units"].plant_state.header_stamp_nanosec == "ns"
    identifier = re.compile(r"^[A-Za-z][A-Za-z0-9_]{0,62}$")
    names = [k for k in mat if not k.startswith("__")]
    for name in names:
        assert identifier.match(name), name
        assert all(identifier.match(f) for f in mat[name]._fieldnames), name


def test_export_refuses_an_unknown_format_and_a_missing_bag(tmp_path, capsys) -> None:
    with pytest.raises(SystemExit):
        dataframes.main([str(tmp_path), "--format", "xlsx"])
    assert dataframes.main([str(tmp_path / "nothing"), "--format", "csv"]) == 2
    assert "tirebench export:" in capsys.readouterr().err


def test_matlab_names() -> None:
    assert dataframes.matlab_name("header.stamp.sec") == "header_stamp_sec"
    assert dataframes.matlab_name("2fast") == "x_2fast"
    assert len(dataframes.matlab_name("a" * 100)) == 63


@pytest.mark.parametrize("fmt", ["csv", "mat"])
def test_an_export_onto_a_full_disk_names_the_file_and_leaves_no_truncated_one(
    bag, tmp_path, capsys, fmt
) -> None:
    """A 64 KiB tmpfs fills during the export: the error names the file, and what is left is
    whole (byte for byte the file an export with room writes) or absent: no truncated CSV, no
    0-byte .mat, no temporary file."""
    assert dataframes.main([str(bag), "--format", fmt, "-o", str(tmp_path / "room")]) == 0
    capsys.readouterr()
    with small_tmpfs("64k") as disk:
        out = disk / "export"
        assert dataframes.main([str(bag), "--format", fmt, "-o", str(out)]) == 2
        (line,) = capsys.readouterr().err.strip().splitlines()
        assert line.startswith("tirebench export: ") and "could not be written" in line, line
        assert f"{out}/" in line and "nothing of it is kept" in line, line
        left = sorted(out.iterdir()) if out.exists() else []
        assert not [p for p in left if p.name.endswith(".partial")], left
        for path in left:
            assert path.read_bytes() == (tmp_path / "room" / path.name).read_bytes(), path
        if fmt == "mat":
            assert left == []  # one file: never left half written


#: The tirebench command with SIGINT handled as at a terminal: a suite run as a background job
#: of a non-interactive shell passes it on ignored, and Python then never raises
#: KeyboardInterrupt.
AT_A_TERMINAL = (
    "import signal, sys; signal.signal(signal.SIGINT, signal.default_int_handler); "
    "from tirebench_bringup.cli import main; sys.exit(main())"
)


def test_export_of_a_cut_short_bag_warns_in_one_line_and_sigint_is_exit_130(
    run_result, bagkit, tmp_path
) -> None:
    """``tirebench export`` of a bag cut short (no summary, no metadata.yaml): the warning is one
    line naming the command (not Python's two with a source line); SIGINT while a CSV is being
    written ends it with exit 130, one line, and leaves neither the CSV nor its temporary file.

    The export's temporary file is made a FIFO this test reads from: the first bytes arriving
    say the export is writing (the bag loaded, its warning printed); it then blocks on the full
    pipe until the signal, and what it flushes while it stops is drained."""
    bag = bagkit.write_closed_loop_bag(
        run_result, tmp_path / "bag", "backstepping", chunk_size=8000
    )
    killed = tmp_path / "killed"
    killed.mkdir()
    data = next(bag.glob("*.mcap")).read_bytes()
    (killed / "killed_0.mcap").write_bytes(data[: len(data) * 9 // 10])  # its summary lost
    out = tmp_path / "export"
    out.mkdir()
    fifo = out / ".plant_state.csv.partial"  # written_whole's temporary name (a .mat seeks)
    os.mkfifo(fifo)
    reader = os.open(fifo, os.O_RDONLY | os.O_NONBLOCK)
    command = [sys.executable, "-c", AT_A_TERMINAL, "export", str(killed)]
    process = subprocess.Popen(
        [*command, "--format", "csv", "--topics", PLANT, "-o", str(out)],
        stdout=subprocess.PIPE,
        stderr=subprocess.PIPE,
        text=True,
    )
    try:
        while process.poll() is None and not select.select([reader], [], [], 0.5)[0]:
            pass  # the export loads the bag; it exits at once if it refuses it
        assert process.poll() is None, process.communicate()
        assert os.read(reader, 4096), "the export opened its CSV but wrote nothing"
        process.send_signal(signal.SIGINT)
        while process.poll() is None:  # drain what the export still flushes as it stops
            if select.select([reader], [], [], 0.5)[0] and not os.read(reader, 1 << 16):
                process.wait(timeout=60)  # the writer closed: it is exiting
        _, err = process.communicate(timeout=60)
    finally:
        process.kill()
        os.close(reader)
    assert process.returncode == 130, err
    lines = err.strip().splitlines()
    assert len(lines) == 2 and lines[-1] == "tirebench export: interrupted", err
    assert lines[0].startswith("tirebench export: warning: bag ") and "cut short" in lines[0], err
    assert "messages are readable in its complete chunks" in lines[0], err
    assert list(out.iterdir()) == []  # no CSV, no temporary file
    # Uninterrupted, the same export writes the whole file after the same one warning line.
    shutil.rmtree(out)
    done = subprocess.run(
        [*command, "--format", "csv", "-o", str(out)], capture_output=True, text=True, timeout=120
    )
    assert done.returncode == 0 and done.stderr.splitlines() == lines[:1], done.stderr
