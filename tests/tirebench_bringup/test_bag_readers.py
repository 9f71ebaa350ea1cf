"""Readers that name what is missing: topics lost to damage, what a bag not closed cleanly really
holds, the files a split bag lacks and the steps they held."""

from __future__ import annotations

import errno
import os
import re
import shutil
import warnings
from pathlib import Path

import pytest
from mcap.reader import make_reader

from tirebench_bag import BagError, BagWriteError, BagWriter, DamagedBagError, load_bag
from tirebench_bag import mcap_writer as writer_module
from tirebench_bringup import analysis, dataframes, info


@pytest.fixture(scope="module")
def closed_loop_bag(tmp_path_factory, bagkit, offline_run, short_maneuver_file):
    return bagkit.write_closed_loop_bag(
        offline_run("pi", short_maneuver_file),
        tmp_path_factory.mktemp("readers") / "bag",
        "pi",
        chunk_size=8000,
    )


def quiet_load(path: Path, **options):
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        return load_bag(path, **options)


def test_topics_lost_to_damaged_chunk_headers_are_named_in_one_line(
    closed_loop_bag, tmp_path, capsys
):
    """Every chunk's header hit (its CRC field): no message of any topic is left; analyze names
    the lost topics in one line, the loader in a note, export writes empty tables."""
    source = next(closed_loop_bag.glob("*.mcap"))
    data = bytearray(source.read_bytes())
    with open(source, "rb") as stream:
        chunks = make_reader(stream).get_summary().chunk_indexes
    for chunk in chunks:
        data[chunk.chunk_start_offset + 9 + 24] ^= 0x01  # the uncompressed CRC
    bag = tmp_path / "headers"
    shutil.copytree(closed_loop_bag, bag)
    next(bag.glob("*.mcap")).write_bytes(bytes(data))
    skipped = quiet_load(bag, damaged="skip")
    assert skipped.message_count == 0 and len(skipped.damage) == len(chunks)
    assert len(skipped.topic("/tirebench/reference")["step"]) == 0  # its fields, empty
    note = next(w for w in skipped.warnings if "is left in the intact chunks" in w)
    assert "/tirebench/reference" in note and "/tirebench/plant_state" in note
    report = tmp_path / "report"
    code = analysis.main([str(bag), "--out", str(report), "--no-figures", "--skip-damaged"])
    error = capsys.readouterr().err.strip().splitlines()[-1]
    assert code == 1 and "Traceback" not in error  # nothing to analyse
    assert "no message of /tirebench/plant_state, /tirebench/reference," in error
    assert "every chunk that held them is damaged" in error
    exported = tmp_path / "export"
    assert (
        dataframes.main([str(bag), "--format", "csv", "--out", str(exported), "--skip-damaged"])
        == 0
    )


def test_info_counts_what_a_cut_short_bag_holds(closed_loop_bag, tmp_path):
    source = next(closed_loop_bag.glob("*.mcap"))
    bag = tmp_path / "killed"
    bag.mkdir()
    data = source.read_bytes()
    (bag / "killed_0.mcap").write_bytes(data[: len(data) // 2])
    loaded = quiet_load(bag)
    lines = info.info_lines(bag)
    text = "\n".join(lines)
    assert f"readable: {loaded.message_count} messages in the complete chunks of killed_0.mcap" in (
        text
    )
    assert loaded.message_count > 1000
    for name, topic in loaded.topics.items():
        assert f"  {name} [{topic.type_name}]: {len(topic)}" in lines
    warning = next(line for line in lines if line.startswith("warning: "))
    assert f"{loaded.message_count} messages are readable in its complete chunks" in warning
    assert "its file killed_0.mcap ends without a summary" in warning and " it file " not in text


def test_info_counts_what_a_bag_written_to_a_full_disk_holds(
    closed_loop_bag, tmp_path, monkeypatch
):
    """The disk fills while a chunk is written: metadata.yaml (from the reserve) counts what was
    written, info also what the file holds — the complete chunks before the failed write."""
    intact = quiet_load(closed_loop_bag)
    bag = tmp_path / "full"
    budget = {"bytes": 200_000}
    real_write = os.write

    def filling(fd, data):  # the bag's own files only
        if os.readlink(f"/proc/self/fd/{fd}").startswith(str(bag)):
            if len(data) > budget["bytes"]:
                raise OSError(errno.ENOSPC, "No space left on device")
            budget["bytes"] -= len(data)
        return real_write(fd, data)

    writer = BagWriter(bag, chunk_size=8000)
    topics = {}
    monkeypatch.setattr(writer_module.os, "write", filling)
    written = 0
    with pytest.raises(BagWriteError, match="disk full"):
        for name, topic in intact.topics.items():
            topics[name] = writer.add_topic(name, topic.type_name, definition=topic.definition)
        for name, payload, log_time in raw_messages(closed_loop_bag):
            writer.write(topics[name], payload, log_time)
            written += 1
    monkeypatch.setattr(writer_module.os, "write", real_write)
    writer.close()
    loaded = quiet_load(bag)
    # The complete chunks before the failed write; the failed message's own chunk as well when
    # the chunk fitted and only what follows it (its message index) did not.
    assert 0 < loaded.message_count <= written + 1 < intact.message_count
    text = "\n".join(info.info_lines(bag))
    assert f"messages: {written} in" in text  # metadata.yaml: what the recorder wrote
    assert f"readable: {loaded.message_count} messages in the complete chunks" in text


def raw_messages(bag: Path):
    with open(next(bag.glob("*.mcap")), "rb") as stream:
        for _, channel, message in make_reader(stream).iter_messages(log_time_order=False):
            yield channel.topic, message.data, message.log_time


def split_bag(bagkit, offline_run, short_maneuver_file, path: Path) -> Path:
    bag = bagkit.write_closed_loop_bag(
        offline_run("pi", short_maneuver_file), path, "pi", chunk_size=8000, max_file_size=120_000
    )
    assert len(list(bag.glob("*.mcap"))) >= 3
    return bag


def test_a_split_bag_without_its_first_file_says_which_steps_are_absent(
    bagkit, offline_run, short_maneuver_file, tmp_path, capsys
):
    bag = split_bag(bagkit, offline_run, short_maneuver_file, tmp_path / "split")
    whole = analysis.analyze_bag(bag)
    (bag / "split_0.mcap").unlink()
    with pytest.raises(BagError, match="metadata.yaml lists files that are missing: .*split_0"):
        load_bag(bag)
    (bag / "metadata.yaml").unlink()  # as a killed recorder leaves it
    with pytest.raises(DamagedBagError, match=r"split_0\.mcap: missing from the directory"):
        load_bag(bag)
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        result = analysis.analyze_bag(bag, damaged="skip")
    first = int(result.signals.step[0])
    assert first > int(whole.signals.step[0])
    note = next(w for w in result.warnings if "split_0.mcap are missing" in w)
    lowest = int(re.search(r"steps before (\d+) are absent", note)[1])
    assert int(whole.signals.step[0]) < lowest <= first  # what is left begins at or before it
    assert f"the analysis starts at step {first}," in note
    assert analysis.main([str(bag), "--out", str(tmp_path / "r"), "--no-figures"]) == 2
    assert "split_0.mcap: missing" in capsys.readouterr().err


def test_a_split_bag_without_a_middle_file_names_its_steps(
    bagkit, offline_run, short_maneuver_file, tmp_path
):
    bag = split_bag(bagkit, offline_run, short_maneuver_file, tmp_path / "split")
    (bag / "split_1.mcap").unlink()
    (bag / "metadata.yaml").unlink()
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        result = analysis.analyze_bag(bag, damaged="skip")
    assert any("split_1.mcap are missing" in w for w in result.warnings)
    lacking = next(w for w in result.warnings if "lack a plant or controller state" in w)
    assert "damaged chunks or missing files" in lacking
    assert "(steps " in lacking
