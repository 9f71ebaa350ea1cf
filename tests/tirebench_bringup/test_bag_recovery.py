"""Bags cut short (recorder killed): read up to the last complete chunk, then recovered."""

from __future__ import annotations

import shutil
import warnings
from pathlib import Path

import pytest
import yaml
from mcap.reader import NonSeekingReader, make_reader
from mcap.records import Chunk, Message
from mcap.stream_reader import StreamReader, breakup_chunk

from tirebench_bag import TruncatedBagWarning, load_bag
from tirebench_bag.run_metadata import RUN_RECORD, RunMetadata
from tirebench_bringup import recover


def chunk_ends(path: Path) -> list[tuple[int, int]]:
    """(byte offset where each chunk record ends, messages in it), read with the mcap library."""
    ends = []
    with open(path, "rb") as stream:
        reader = StreamReader(stream, emit_chunks=True)
        for record in reader.records:
            if isinstance(record, Chunk):
                count = sum(isinstance(r, Message) for r in breakup_chunk(record))
                ends.append((reader._stream.count, count))  # noqa: SLF001
    return ends


def killed_copy(bag: Path, destination: Path, cut: int) -> Path:
    """What a SIGKILLed recorder leaves: the file cut at ``cut`` bytes, no metadata.yaml."""
    destination.mkdir()
    source = bag / f"{bag.name}_0.mcap"
    with open(source, "rb") as stream:
        (destination / f"{destination.name}_0.mcap").write_bytes(stream.read(cut))
    return destination


@pytest.fixture
def long_bag(synthetic_bag):
    run = RunMetadata(
        parameter_set="bench",
        controller="backstepping",
        gains={"slip_gain": 50.0},
        maneuver="constant_8",
        start_time_ns=1_700_000_000_000_000_000,
        notes={"tire": "slick", "operator": "ana"},
    )
    return synthetic_bag("full", steps=1200, chunk_size=24_000, run=run)


def test_truncated_bag_keeps_exactly_the_complete_chunks(long_bag, tmp_path):
    ends = chunk_ends(long_bag / "full_0.mcap")
    assert len(ends) > 8
    size = (long_bag / "full_0.mcap").stat().st_size
    for number, cut in enumerate(
        [ends[2][0] + 5, ends[5][0], (ends[6][0] + ends[7][0]) // 2, size - 40]
    ):
        bag = killed_copy(long_bag, tmp_path / f"killed{number}", cut)
        complete = sum(n for end, n in ends if end <= cut)
        with pytest.warns(TruncatedBagWarning, match=rf"tirebench recover .*killed{number}"):
            loaded = load_bag(bag)
        got = sum(len(t) for t in loaded.topics.values())
        assert got == complete, f"cut at {cut}"
        # mcap's non-seeking reader, on its own, finds the same messages before it fails.
        with open(bag / f"{bag.name}_0.mcap", "rb") as stream:
            independent = []
            try:
                for _, _channel, message in NonSeekingReader(stream).iter_messages(
                    log_time_order=False
                ):
                    independent.append(bytes(message.data))
            except Exception:  # noqa: BLE001 (it raises at the cut, by design)
                pass
        assert len(independent) == complete
        plant = loaded.topic("/tirebench/plant_state")
        # The recovered plant states are the first ones published, in order, with their values.
        steps = plant["step"].tolist()
        assert steps == list(range(len(steps)))
        assert plant["tire_speed"].tolist() == [e for e in (66.0 + 1e-3 * k for k in steps)]
        assert loaded.run is not None and loaded.run.notes == {"tire": "slick", "operator": "ana"}
        assert loaded.counts is None and not loaded.complete
        assert f"{complete} messages are readable in its complete chunks" in loaded.warnings[0]


def test_recover_command_writes_a_complete_bag(long_bag, synthetic_bag, tmp_path, capsys):
    from rosbags.highlevel import AnyReader

    ends = chunk_ends(long_bag / "full_0.mcap")
    killed = killed_copy(long_bag, tmp_path / "killed", ends[4][0] + 100)
    assert recover.main([str(killed)]) == 0
    assert "recovered" in capsys.readouterr().out
    repaired = tmp_path / "killed_recovered"
    info = yaml.safe_load((repaired / "metadata.yaml").read_text())["rosbag2_bagfile_information"]
    recovered = sum(n for end, n in ends[:5])
    assert info["message_count"] == recovered
    assert info["custom_data"]["tirebench.recovered_from"] == str(killed)
    assert "recomputed" in info["custom_data"]["tirebench.counts_source"]
    counts = yaml.safe_load(info["custom_data"]["tirebench.counts"])
    assert counts["/tirebench/plant_state"]["missed"] == 0
    expected = [data for *_, data in synthetic_bag.written[long_bag]][:recovered]
    with AnyReader([repaired]) as reader:
        assert [bytes(raw) for _, _, raw in reader.messages()] == expected
    with open(repaired / "killed_recovered_0.mcap", "rb") as stream:
        assert make_reader(stream).get_summary().statistics.message_count == recovered
    with open(repaired / "killed_recovered_0.mcap", "rb") as stream:
        assert RUN_RECORD in {m.name for m in make_reader(stream).iter_metadata()}
    with warnings.catch_warnings():
        warnings.simplefilter("error")  # a recovered bag is complete: no warning
        loaded = load_bag(repaired)
    assert (
        loaded.complete
        and loaded.run.gains == {"slip_gain": 50.0}
        and loaded.run.maneuver == "constant_8"
    )


def test_recover_in_place_and_refusals(long_bag, tmp_path, capsys):
    ends = chunk_ends(long_bag / "full_0.mcap")
    killed = killed_copy(long_bag, tmp_path / "inplace", ends[3][0])
    before = (killed / "inplace_0.mcap").read_bytes()
    assert recover.main([str(killed), "--in-place"]) == 0
    assert sorted(p.name for p in killed.iterdir()) == ["inplace_0.mcap", "metadata.yaml"]
    assert load_bag(killed).complete
    kept = tmp_path / "inplace.original"
    assert f"kept in {kept}" in capsys.readouterr().out
    assert [p.name for p in kept.iterdir()] == ["inplace_0.mcap"]
    assert (kept / "inplace_0.mcap").read_bytes() == before
    assert recover.main([str(tmp_path / "nothing")]) == 2
    assert "no bag at" in capsys.readouterr().err
    shutil.copytree(long_bag, tmp_path / "copy")
    (tmp_path / "copy_recovered").mkdir()
    (tmp_path / "copy_recovered" / "x").write_text("")
    assert recover.main([str(tmp_path / "copy")]) == 2
    assert "already exists" in capsys.readouterr().err
