"""Damaged bags: checksums verified on every read, recovery that keeps every intact chunk, one run
per bag.

The bags are offline closed-loop runs written with the recorder's own writer
(``bagkit.write_closed_loop_bag``, small chunks so a file has ~60 of them);
the fault corpus is ``tools/bag_fault_corpus.py`` (seeded), run through the
loader, analyze, recover, replay's reader and planner, and fit's reader.
"""

from __future__ import annotations

import shutil
import struct
import warnings
from pathlib import Path
from types import ModuleType

import pytest
from bag_corpus_support import corpus_module
from mcap.reader import make_reader
from mcap.records import Message
from mcap.stream_reader import breakup_chunk

from tirebench_bag import DamagedBagError, DamagedBagWarning, MixedRunsError, load_bag
from tirebench_bag.recovery import recover_bag
from tirebench_bringup import analysis, recover

CHUNK = 8000  # bytes per chunk before compression: ~60 chunks per bag


@pytest.fixture(scope="session")
def corpus() -> ModuleType:
    return corpus_module()


@pytest.fixture(scope="session")
def fault_bags(tmp_path_factory, short_maneuver_file, offline_run, bagkit):
    """Two intact bags of two runs (backstepping and PI, different run identities), with the
    recorder's run and counts records; and the first run again with uncompressed chunks."""
    root = tmp_path_factory.mktemp("fault_bags")
    backstepping = offline_run("backstepping", short_maneuver_file)
    first = bagkit.write_closed_loop_bag(
        backstepping,
        root / "first",
        "backstepping",
        run_id="0123456789abcdef",
        counts=True,
        chunk_size=CHUNK,
    )
    second = bagkit.write_closed_loop_bag(
        offline_run("pi", short_maneuver_file),
        root / "second",
        "pi",
        run_id="fedcba9876543210",
        counts=True,
        chunk_size=CHUNK,
    )
    uncompressed = bagkit.write_closed_loop_bag(
        backstepping,
        root / "uncompressed",
        "backstepping",
        run_id="0123456789abcdef",
        counts=True,
        chunk_size=CHUNK,
        compression="none",
    )
    return first, second, uncompressed


@pytest.fixture(scope="session")
def fault_corpus(tmp_path_factory, fault_bags, corpus):
    first, second, _ = fault_bags
    return corpus.generate(first, tmp_path_factory.mktemp("corpus") / "cases", other=second)


def mcap_of(bag: Path) -> Path:
    return next(bag.glob("*.mcap"))


def test_fault_corpus_every_case_is_correct_warned_or_refused(
    fault_bags, fault_corpus, corpus, tmp_path
):
    kinds = {c.kind for c in fault_corpus}
    assert kinds == {"truncated", "flip", "index_flip", "metadata", "mixed", "empty"}
    assert sum(c.kind == "truncated" for c in fault_corpus) >= 50
    assert any(
        c.kind == "truncated" and int(c.name.split("_")[1]) < 8 for c in fault_corpus
    )  # in the magic
    assert sum(c.kind == "flip" for c in fault_corpus) == 30
    # recover --in-place runs on the aimed sample below (and on the whole corpus in bench/).
    tools = ("loader", "analyze", "info", "recover", "replay", "fit")
    outcomes = corpus.run_corpus(fault_corpus, fault_bags[0], tmp_path / "work", tools)
    failures = [f"{o.case} / {o.tool}: {o.detail}" for o in outcomes if o.result == "FAIL"]
    assert not failures, "\n".join(failures[:20])
    by = {(o.case, o.tool): o for o in outcomes}
    for case in fault_corpus:
        strict = by[(case.name, "load_bag[refuse]")]
        if case.kind == "mixed":
            assert strict.result == "refused" and ("run" in strict.detail), strict
        if case.kind == "metadata":
            # An unusable metadata.yaml is a warning: the MCAP files carry everything, checksummed.
            assert strict.result == "warned" and by[(case.name, "analyze")].result == "warned", case
            assert (
                by[(case.name, "fit")].result == "ok"
                and by[(case.name, "recover")].result != "refused"
            )
        if case.kind == "empty":
            assert strict.result == "refused" and by[(case.name, "recover")].result == "refused", (
                case
            )
    # Bit flips are caught: with 20 or 200 flips every bag is damaged, and refused unless asked.
    for case in fault_corpus:
        if case.kind == "flip" and not case.name.startswith("flip1_"):
            assert by[(case.name, "load_bag[refuse]")].result == "refused", case.name
            assert by[(case.name, "analyze")].result == "refused", case.name
            assert by[(case.name, "load_bag[skip]")].result in ("warned", "refused"), case.name


def chunk_messages(data: bytes, start: int, end: int) -> list[tuple[int, int, bytes]]:
    """(channel, log time, data) of the messages of the chunk record at data[start:end], per the
    mcap library."""
    from io import BytesIO

    from mcap.stream_reader import StreamReader

    chunk = next(
        iter(StreamReader(BytesIO(data[start:end]), skip_magic=True, emit_chunks=True).records)
    )
    return [
        (m.channel_id, m.log_time, bytes(m.data))
        for m in breakup_chunk(chunk)
        if isinstance(m, Message)
    ]


def intact_chunks(original: Path, damaged: Path) -> tuple[list[list[tuple[int, int, bytes]]], int]:
    """The original's chunks whose bytes the damaged copy still has unchanged: their messages as
    (channel, log time, data); and the number of chunks in the original."""
    data = damaged.read_bytes()
    source = original.read_bytes()
    with open(original, "rb") as stream:
        summary = make_reader(stream).get_summary()
    assert summary is not None
    out = []
    for index in summary.chunk_indexes:
        start, end = index.chunk_start_offset, index.chunk_start_offset + index.chunk_length
        if data[start:end] == source[start:end]:
            out.append(chunk_messages(source, start, end))
    return out, len(summary.chunk_indexes)


def recovered_messages(bag: Path) -> set[tuple[str, int, bytes]]:
    with open(mcap_of(bag), "rb") as stream:
        reader = make_reader(stream)
        return {
            (channel.topic, message.log_time, bytes(message.data))
            for _, channel, message in reader.iter_messages(log_time_order=False)
        }


def test_recover_keeps_every_message_of_the_intact_chunks_of_a_20_flip_bag(
    fault_bags, fault_corpus, tmp_path
):
    original = mcap_of(fault_bags[0])
    with open(original, "rb") as stream:
        channels = {c.id: c.topic for c in make_reader(stream).get_summary().channels.values()}
    # Every chunk holds the definitions of its messages: whichever chunks are damaged (the first
    # one included), the others decode.
    cases = [c for c in fault_corpus if c.name.startswith("flip20_")]
    chosen = None
    for case in cases:  # the one with the most damaged chunks that still has intact ones
        kept, total = intact_chunks(original, mcap_of(Path(case.path)))
        if kept and (chosen is None or len(kept) < len(chosen[1])):
            chosen = (case, kept, total)
    assert chosen is not None
    case, kept, total = chosen
    assert total - len(kept) >= 5, "the 20-flip cases should damage several chunks"
    bag = Path(case.path)
    with pytest.raises(DamagedBagError, match=r"chunk \d+ .*log time .*messages lost"):
        load_bag(bag)
    out = tmp_path / "recovered"
    assert recover.main([str(bag), "-o", str(out)]) == 0
    got = recovered_messages(out)
    for number, messages in enumerate(kept):
        missing = [m for m in messages if (channels[m[0]], m[1], m[2]) not in got]
        assert not missing, (
            f"intact chunk {number}: {len(missing)} of its {len(messages)} messages lost"
        )
    everything = {
        (channels[c], t, d) for chunk in intact_chunks(original, original)[0] for c, t, d in chunk
    }
    assert got <= everything  # nothing that was not in the original
    with pytest.warns(DamagedBagWarning, match="recovered from the damaged bag"):  # it says so ...
        loaded = load_bag(out, damaged="refuse")
    assert loaded.complete and not loaded.damage  # ... and is intact itself

    # In place: the original is kept beside the result, byte for byte.
    copy = tmp_path / bag.name
    shutil.copytree(bag, copy)
    before = {p.name: p.read_bytes() for p in copy.iterdir()}
    result = recover_bag(copy, in_place=True)
    assert result.kept_original == copy.with_name(copy.name + ".original")
    assert {p.name: p.read_bytes() for p in result.kept_original.iterdir()} == before
    assert recovered_messages(copy) == got


def test_recover_says_identical_only_for_a_verified_bag(fault_bags, fault_corpus, tmp_path, capsys):
    assert recover.main([str(fault_bags[0]), "-o", str(tmp_path / "same")]) == 0
    assert "every checksum verified; the copy is identical in content" in capsys.readouterr().out
    flipped = next(c for c in fault_corpus if c.name == "index_flip_seed0")
    assert recover.main([flipped.path, "-o", str(tmp_path / "index")]) == 0
    assert "identical in content" not in capsys.readouterr().out
    empty = next(c for c in fault_corpus if c.name == "empty_file")
    assert recover.main([empty.path, "-o", str(tmp_path / "empty")]) == 2
    error = capsys.readouterr().err.strip()
    assert error.count("\n") == 0 and "0 bytes" in error


def test_in_place_recovery_refuses_a_result_with_fewer_messages(fault_bags, tmp_path, monkeypatch):
    from tirebench_bag import recovery
    from tirebench_bag.errors import BagError

    bag = tmp_path / "bag"
    shutil.copytree(fault_bags[0], bag)
    before = {p.name: p.read_bytes() for p in bag.iterdir()}
    real = recovery.read_raw

    def losing(*args, **kwargs):  # a reader that drops messages (the bug the check guards against)
        raw = real(*args, **kwargs)
        raw.messages = raw.messages[:-100]
        return raw

    monkeypatch.setattr(recovery, "read_raw", losing)
    with pytest.raises(
        BagError, match="refused: the new bag would hold .* fewer than the .* intact chunks"
    ):
        recover_bag(bag, in_place=True)
    assert {p.name: p.read_bytes() for p in bag.iterdir()} == before


def one_flip_in_chunk(bag: Path, target: Path, number: int) -> tuple[int, int, int, int]:
    """Copy ``bag`` with one bit flipped in the compressed data of chunk ``number``;
    returns (messages in that chunk, its first and last log time, chunk count)."""
    source = mcap_of(bag)
    data = bytearray(source.read_bytes())
    with open(source, "rb") as stream:
        reader = make_reader(stream)
        index = reader.get_summary().chunk_indexes[number]
        count = len(reader.get_summary().chunk_indexes)
    position = index.chunk_start_offset + index.chunk_length - 50  # inside the compressed records
    data[position] ^= 0x10
    shutil.copytree(bag, target)
    mcap_of(target).write_bytes(bytes(data))
    messages = chunk_messages(
        source.read_bytes(), index.chunk_start_offset, index.chunk_start_offset + index.chunk_length
    )
    return len(messages), index.message_start_time, index.message_end_time, count


def test_a_damaged_chunk_is_named_and_analysis_refuses_or_skips_it(fault_bags, tmp_path, capsys):
    from tirebench_bag.damage import _time

    bag = tmp_path / "damaged"
    lost, start, end, chunks = one_flip_in_chunk(fault_bags[0], bag, 20)
    with pytest.raises(DamagedBagError) as caught:
        load_bag(bag)
    message = str(caught.value)
    assert f"{mcap_of(bag).name} chunk 20 " in message and f"{lost} messages lost" in message
    assert f"log time {_time(start)}-{_time(end)} UTC" in message and "CRC mismatch" in message
    assert "\n" not in message
    assert analysis.main([str(bag), "--out", str(tmp_path / "r1"), "--no-figures", "--no-csv"]) == 2
    error = capsys.readouterr().err.strip()
    assert error.count("\n") == 0 and "chunk 20" in error and "--skip-damaged" in error

    assert (
        analysis.main(
            [str(bag), "--out", str(tmp_path / "r2"), "--no-figures", "--no-csv", "--skip-damaged"]
        )
        == 0
    )
    report = (tmp_path / "r2" / "report.md").read_text()
    assert "damaged" in report and "chunk 20" in report
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        skipped = analysis.analyze_bag(bag, damaged="skip")
        intact = analysis.analyze_bag(fault_bags[0])
    missing = sorted(set(intact.signals.step.tolist()) - set(skipped.signals.step.tolist()))
    assert missing, "the damaged chunk held steps of the maneuver"
    note = next(w for w in skipped.warnings if "damaged chunks" in w)
    assert f"steps {missing[0]}-{missing[-1]}" in note or f"steps {missing[0]}" in note
    # Values of the steps that are left are the intact bag's.
    import numpy as np

    rows = np.searchsorted(intact.signals.step, skipped.signals.step)
    assert np.array_equal(
        skipped.signals.plant["tire_speed"], intact.signals.plant["tire_speed"][rows]
    )


def test_a_damaged_run_record_is_not_used(fault_bags, tmp_path):
    bag = tmp_path / "record"
    shutil.copytree(fault_bags[0], bag)
    path = mcap_of(bag)
    data = bytearray(path.read_bytes())
    at = data.find(b"slip_gain: 50.0")  # inside the first tirebench_run record (outside any chunk)
    assert at > 0
    data[at + 11] = ord("9")  # slip_gain: 90.0 — a plausible value, caught only by the record's CRC
    path.write_bytes(bytes(data))
    with pytest.raises(DamagedBagError, match="tirebench_run.*record_crc32"):
        load_bag(bag)


def test_one_run_per_bag(fault_bags, fault_corpus, synthetic_bag, capsys, tmp_path):
    mixed = next(c for c in fault_corpus if c.name == "mixed_runs_metadata")
    with pytest.raises(MixedRunsError) as caught:
        load_bag(mixed.path)
    text = str(caught.value)
    assert "0123456789abcdef" in text and "fedcba9876543210" in text
    assert "mixed_runs_metadata_0.mcap" in text and "mixed_runs_metadata_1.mcap" in text
    from tirebench_identification import fit_cli

    assert fit_cli.main([mixed.path, "--model", "burckhardt"]) == 2
    assert "mixes files of 2 runs" in capsys.readouterr().err
    # A file without an identity (another tool's bag) is read on its own, refused beside another.
    lone = synthetic_bag("lone", steps=100)
    assert len(load_bag(lone).topic("/tirebench/plant_state")) == 100
    shutil.copy(mcap_of(fault_bags[0]), lone / "other_1.mcap")
    with pytest.raises(MixedRunsError, match="lone_0.mcap carries no run identity"):
        load_bag(lone)


def test_recovered_bag_keeps_the_latest_run_metadata(tmp_path):
    from tirebench_bag import BagWriter, RunMetadata
    from tirebench_bag.run_metadata import RUN_RECORD

    bag = tmp_path / "two_records"
    first = RunMetadata(parameter_set="bench", controller="backstepping", run_id="00000000000000aa")
    later = RunMetadata(
        parameter_set="bench",
        controller="backstepping",
        gains={"slip_gain": 42.0},
        run_id="00000000000000aa",
    )
    writer = BagWriter(bag, chunk_size=4000)
    writer.add_file_metadata(RUN_RECORD, first.to_record())
    topic = writer.add_topic("/clock", "rosgraph_msgs/msg/Clock")
    for k in range(2000):
        writer.write(topic, b"\x00\x01\x00\x00" + k.to_bytes(4, "little") + b"\x00" * 4, 1_000 + k)
        if k == 100:
            writer.add_file_metadata(RUN_RECORD, later.to_record())  # the gains arrive later
    writer.flush()
    path = mcap_of(bag)
    cut = tmp_path / "cut"
    cut.mkdir()
    (cut / "cut_0.mcap").write_bytes(
        path.read_bytes()[: path.stat().st_size // 2]
    )  # killed: no summary
    assert recover.main([str(cut)]) == 0
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        recovered = load_bag(tmp_path / "cut_recovered")
    assert recovered.run.gains == {"slip_gain": 42.0} and recovered.run.run_id == "00000000000000aa"
    writer.close()


def test_report_does_not_show_the_recorder_count_as_read(fault_bags, tmp_path):
    from tirebench_bag.run_metadata import ReceptionCounts
    from tirebench_bringup.report import metadata_rows

    counts = ReceptionCounts()
    for _ in range(50_090):
        counts.topic("/tirebench/plant_state").add(None)
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        run = analysis.analyze_bag(fault_bags[0])
    run.bag.counts = counts
    rows = dict(metadata_rows(run))
    assert rows["messages read from the bag"] == str(run.bag.message_count)
    assert "fewer than the recorder received" in rows["received / missed by the recorder (by step)"]


@pytest.mark.parametrize("bit", [0, 1, 2, 3, 4])
def test_a_chunk_with_a_damaged_opcode_is_reported_not_skipped_silently(fault_bags, tmp_path, bit):
    # 0x06 (chunk) becomes 0x07 (message index), 0x04 (channel), 0x02 (footer), 0x0e, 0x16: the
    # chunk
    # must be reported as lost, whatever the record now claims to be.
    source = mcap_of(fault_bags[0])
    with open(source, "rb") as stream:
        index = make_reader(stream).get_summary().chunk_indexes[30]
    data = bytearray(source.read_bytes())
    assert data[index.chunk_start_offset] == 0x06
    data[index.chunk_start_offset] ^= 1 << bit
    bag = tmp_path / "opcode"
    shutil.copytree(fault_bags[0], bag)
    mcap_of(bag).write_bytes(bytes(data))
    with pytest.raises(DamagedBagError, match="chunk 30"):
        load_bag(bag)
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        skipped = load_bag(bag, damaged="skip")
        intact = load_bag(fault_bags[0])
    lost = len(
        chunk_messages(
            source.read_bytes(),
            index.chunk_start_offset,
            index.chunk_start_offset + index.chunk_length,
        )
    )
    assert intact.message_count - skipped.message_count == lost
    assert corpus_module().compare_with_intact(skipped, intact) is None


def test_recovery_keeps_every_intact_chunk_when_the_summary_and_the_first_chunk_are_damaged(
    fault_bags, tmp_path
):
    """The chunk that first defined every schema and channel, and the summary that repeats them,
    both damaged: every message of every other chunk is recovered (each chunk holds the
    definitions of its messages), compared chunk by chunk with the mcap library."""
    original = mcap_of(fault_bags[0])
    with open(original, "rb") as stream:
        summary = make_reader(stream).get_summary()
    channels = {c.id: c.topic for c in summary.channels.values()}
    first = min(summary.chunk_indexes, key=lambda i: i.chunk_start_offset)
    data = bytearray(original.read_bytes())
    data[first.chunk_start_offset + first.chunk_length - 40] ^= 0x04  # its compressed records
    (summary_start,) = struct.unpack_from("<Q", data, len(data) - 8 - 29 + 9)  # from the footer
    assert data[summary_start] == 0x03  # the summary's first schema record
    data[data.index(b"tirebench_msgs/msg/", summary_start) + 3] ^= 0x01  # the summary CRC fails
    bag = tmp_path / "damaged"
    shutil.copytree(fault_bags[0], bag)
    mcap_of(bag).write_bytes(bytes(data))
    kept, total = intact_chunks(original, mcap_of(bag))
    assert len(kept) == total - 1
    out = tmp_path / "recovered"
    assert recover.main([str(bag), "-o", str(out)]) == 0
    expected = {(channels[c], t, d) for chunk in kept for c, t, d in chunk}
    assert recovered_messages(out) == expected
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        skipped = load_bag(bag, damaged="skip")
    assert skipped.message_count == len(expected)
    assert not [d for d in skipped.damage if d.what == "channels"]  # nothing undecodable


AIMED_KINDS = {
    "chunk_data", "chunk_header", "message_index", "metadata", "metadata_lengths",
    "metadata_other", "data_end",
    "header", "summary_schema", "summary_channel", "statistics", "chunk_index",
    "metadata_index", "summary_offset", "footer", "chunk_schema", "chunk_channel",
    "metadata_yaml",
}  # fmt: skip


def test_one_flip_aimed_at_each_record_kind_is_correct_warned_or_refused(
    fault_bags, corpus, tmp_path
):
    """A sample of the bench's aimed corpus: one bit flipped in each kind of record (chunk data
    and headers, message index, tirebench's metadata records and their lengths, the rosbag2
    record, Data End, header, every kind of summary record, footer, in-chunk schema and
    channel, metadata.yaml), through the loader, info and recover --in-place
    (bench/bench_bag_integrity.py runs every tool over a dozen seeds per kind)."""
    first, _, uncompressed = fault_bags
    cases = corpus.generate_aimed(first, tmp_path / "aimed", 1, uncompressed=uncompressed)
    kinds = {c.name.split("_seed")[0].removeprefix("aimed_").removeprefix("raw_") for c in cases}
    assert kinds == AIMED_KINDS
    tools = ("loader", "info", "in_place")  # in place: recovered, read back, the original kept
    outcomes = corpus.run_corpus(cases, first, tmp_path / "work", tools)
    failures = [f"{o.case} / {o.tool}: {o.detail}" for o in outcomes if o.result == "FAIL"]
    assert not failures, "\n".join(failures[:20])
    by = {(o.case, o.tool): o.result for o in outcomes}
    for case in cases:
        if "_metadata_seed" in case.name or "_metadata_lengths_" in case.name:
            # A flip in a tirebench record, or a length in it: caught, never read as good.
            assert by[(case.name, "load_bag[refuse]")] == "refused", case
        assert by[(case.name, "recover --in-place")] in ("ok", "warned"), case
