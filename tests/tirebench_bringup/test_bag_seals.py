"""Sealed metadata records: a checksum over the whole record encoding that no single flip removes.

A tirebench metadata record ends with ``record_crc32``, the CRC-32 of every byte of the record
before it, lengths included; in a file whose writer seals its records, a record of ours without
its seal is damage.  Files of older writers (entry-wise checksum, or none) still read, with a
note.  Each test writes its bags with the writer under test and damages them byte by byte; the
older files are written with the ``mcap`` library directly, as the older writer wrote them.
"""

from __future__ import annotations

import random
import shutil
import struct
import warnings
import zlib
from io import BytesIO
from pathlib import Path

import pytest
from bag_corpus_support import corpus_module
from mcap.data_stream import ReadDataStream
from mcap.records import Metadata
from mcap.writer import CompressionType, Writer

from tirebench_bag import (
    BagWriter,
    DamagedBagError,
    ReceptionCounts,
    full_definition_text,
    load_bag,
)
from tirebench_bag.mcap_format import legacy_record_checksum
from tirebench_bag.reader import scan_mcap
from tirebench_bag.run_metadata import COUNTS_RECORD, RUN_RECORD, RunMetadata
from tirebench_bringup import analysis, dataframes, info, recover

RUN = RunMetadata(parameter_set="bench", controller="pi", run_id="00000000000000aa")


def counts_record(steps: int) -> dict[str, str]:
    counts = ReceptionCounts()
    for step in range(steps):
        counts.topic("/clock").add(step)
    return counts.to_record()


def small_bag(path: Path) -> Path:
    """A chunk of /clock between the run and counts records (what a recorder leaves)."""
    with BagWriter(path) as writer:
        writer.add_file_metadata(RUN_RECORD, RUN.to_record())
        topic = writer.add_topic("/clock", "rosgraph_msgs/msg/Clock")
        for k in range(300):
            writer.write(topic, b"\x00\x01\x00\x00" + k.to_bytes(4, "little") + bytes(4), 1000 + k)
        writer.add_file_metadata(COUNTS_RECORD, counts_record(300))
    return next(path.glob("*.mcap"))


def record_span(data: bytes, name: str) -> tuple[int, int]:
    """Start and end of the metadata record ``name`` (opcode 0x0c) in an intact file."""
    key = struct.pack("<I", len(name)) + name.encode()
    at = data.index(key) - 9
    assert data[at] == 0x0C
    (length,) = struct.unpack_from("<Q", data, at + 1)
    return at, at + 9 + length


def value_length_at(data: bytes, start: int, key: str) -> int:
    """Where the length prefix of ``key``'s value sits in the metadata record at ``start``."""
    encoded = struct.pack("<I", len(key)) + key.encode()
    return data.index(encoded, start) + len(encoded)


def length_prefixes(data: bytes, start: int, end: int) -> list[int]:
    """Byte offsets of the record length and of every u32 length prefix inside the record."""
    offsets = list(range(start + 1, start + 9))  # the record's own length
    body = start + 9
    (name_length,) = struct.unpack_from("<I", data, body)
    position, prefixes = body + 4 + name_length + 4, [body, body + 4 + name_length]
    while position < end:
        prefixes.append(position)
        (length,) = struct.unpack_from("<I", data, position)
        position += 4 + length
    return offsets + [p + i for p in prefixes for i in range(4)]


def swallowing_flip(data: bytes, start: int, end: int) -> bytes:
    """``data`` with the first bit of the ``counts`` value's length prefix whose flip leaves a
    map that parses (the ``mcap`` library's reader) without its ``record_crc32`` entry: the value
    has swallowed it."""
    at = value_length_at(data, start, "counts")
    for bit in range(32):
        flipped = bytearray(data)
        flipped[at + bit // 8] ^= 1 << (bit % 8)
        try:
            entries = Metadata.read(ReadDataStream(BytesIO(bytes(flipped[start + 9 : end]))))
        except Exception:  # noqa: BLE001, S112 - any failure: not the flip looked for
            continue
        if "record_crc32" not in entries.metadata and "counts" in entries.metadata:
            return bytes(flipped)
    raise AssertionError("no flip of the length prefix swallows the seal")


def test_no_single_bit_flip_in_a_sealed_record_goes_unnoticed(tmp_path):
    """Every byte of the counts record flipped (one bit each), and every bit of every length in
    it: the record is never taken as good, and the scan names damage."""
    source = small_bag(tmp_path / "bag")
    data = source.read_bytes()
    start, end = record_span(data, COUNTS_RECORD)
    intact = scan_mcap(source)
    assert intact.sealed_records == 2 and not intact.damage and not intact.notes
    flips = {(position, position % 8) for position in range(start, end)}
    flips |= {(position, bit) for position in length_prefixes(data, start, end) for bit in range(8)}
    assert len(flips) > 400
    target = tmp_path / "flipped.mcap"
    missed = []
    for position, bit in sorted(flips):
        damaged = bytearray(data)
        damaged[position] ^= 1 << bit
        target.write_bytes(damaged)
        scan = scan_mcap(target)
        kept = [r for n, r in scan.metadata if n == COUNTS_RECORD]
        if kept or not scan.content_damage:
            missed.append((position - start, bit, kept))
    assert not missed, f"{len(missed)} flips not caught, first {missed[:3]}"


def test_a_flipped_value_length_cannot_hide_the_seal(
    tmp_path, bagkit, offline_run, short_maneuver_file, capsys
):
    """The issue's case: the ``counts`` value's length prefix made larger swallows the
    ``record_crc32`` entry; the record is damage, and every tool handles the bag."""
    bag = bagkit.write_closed_loop_bag(
        offline_run("pi", short_maneuver_file), tmp_path / "bag", "pi", counts=True
    )
    path = next(bag.glob("*.mcap"))
    data = path.read_bytes()
    start, end = record_span(data, COUNTS_RECORD)
    damaged = tmp_path / "damaged"
    shutil.copytree(bag, damaged)
    next(damaged.glob("*.mcap")).write_bytes(swallowing_flip(data, start, end))

    with pytest.raises(DamagedBagError, match="tirebench_counts.*record_crc32"):
        load_bag(damaged)
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        skipped = load_bag(damaged, damaged="skip")
    assert skipped.counts is None and skipped.message_count == load_bag(bag).message_count
    report = tmp_path / "report"
    assert (
        analysis.main([str(damaged), "--out", str(report), "--no-figures", "--skip-damaged"]) == 0
    )
    assert "tirebench_counts" in (report / "report.md").read_text()
    out = tmp_path / "recovered"
    assert recover.main([str(damaged), "-o", str(out)]) == 0
    copy = tmp_path / "in_place"
    shutil.copytree(damaged, copy)
    assert recover.main([str(copy), "--in-place"]) == 0
    capsys.readouterr()
    for recovered in (out, copy):
        assert info.main([str(recovered)]) == 0
        shown = capsys.readouterr().out
        assert "recorder counts:" in shown  # recomputed from the recovered messages
        exported = tmp_path / f"{recovered.name}_export"
        assert dataframes.main([str(recovered), "--format", "csv", "--out", str(exported)]) == 0
    assert copy.with_name("in_place.original").is_dir()


@pytest.fixture(scope="module")
def counted_bag(tmp_path_factory, bagkit, offline_run, short_maneuver_file) -> Path:
    return bagkit.write_closed_loop_bag(
        offline_run("pi", short_maneuver_file),
        tmp_path_factory.mktemp("seals") / "bag",
        "pi",
        counts=True,
    )


@pytest.mark.parametrize("seed", range(8))
def test_twenty_random_flips_in_the_metadata_records_are_damage_every_tool_handles(
    tmp_path, counted_bag, seed
):
    """The issue's other case: 20 flips spread over the run and counts records (on the writer
    before seals, 2 seeds of 60 made the loader with skipped damage raise a YAML error).  The
    bag is refused, and the loader with skipped damage, info and recover (its bag read back)
    each give the intact bag's values or one line (the fault corpus's own checks)."""
    bag = counted_bag
    data = next(bag.glob("*.mcap")).read_bytes()
    spans = [record_span(data, name) for name in (RUN_RECORD, COUNTS_RECORD)]
    corpus = corpus_module()
    flipped = corpus.flip_bits(data, 20, random.Random(seed), ranges=spans)
    path = corpus._copy_bag(bag, tmp_path / "flipped", flipped)
    with pytest.raises(DamagedBagError, match="record_crc32"):
        load_bag(path)
    case = corpus.Case("flipped", "metadata flips", str(path), f"seed {seed}")
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        intact = load_bag(bag)
    outcomes = [
        *corpus._run.check_loader(case, intact),
        *corpus._run.check_info(case),
        *corpus._run.check_recover(case, intact, tmp_path / "work"),
    ]
    assert [o for o in outcomes if o.result == "FAIL"] == []
    assert {o.tool: o.result for o in outcomes}["recover"] in ("ok", "warned")


def write_older_file(path: Path, library: str, checksum: bool) -> None:
    """A file as the writer before seals wrote it: entry-wise ``record_crc32`` (or none)."""
    path.parent.mkdir(parents=True)
    with open(path, "wb") as stream:
        writer = Writer(stream, compression=CompressionType.NONE, enable_data_crcs=True)
        writer.start(profile="ros2", library=library)
        for name, record in ((RUN_RECORD, RUN.to_record()), (COUNTS_RECORD, counts_record(50))):
            if checksum:
                record = {**record, "record_crc32": legacy_record_checksum(name, record)}
            writer.add_metadata(name, record)
        clock = "rosgraph_msgs/msg/Clock"
        schema = writer.register_schema(clock, "ros2msg", full_definition_text(clock).encode())
        channel = writer.register_channel("/clock", "cdr", schema, {})
        for k in range(50):
            payload = b"\x00\x01\x00\x00" + k.to_bytes(4, "little") + bytes(4)
            writer.add_message(channel, 1000 + k, payload, 1000 + k)
        writer.finish()


@pytest.mark.parametrize("checksum", [True, False])
def test_bags_of_older_writers_read_with_a_note(tmp_path, checksum):
    path = tmp_path / "old" / "old_0.mcap"
    write_older_file(path, "tirebench_bag writer (mcap-python)", checksum)
    with pytest.warns(UserWarning, match="before tirebench records were sealed whole") as caught:
        bag = load_bag(path.parent)
    assert not any("damaged" in str(w.message) for w in caught)
    assert bag.counts is not None and bag.counts.topics["/clock"].received == 50
    assert bag.run is not None and bag.run.run_id == "00000000000000aa"
    note = next(w for w in bag.warnings if "sealed whole" in w)
    assert ("checked entry by entry" in note) == checksum
    assert ("without any checksum" in note) == (not checksum)
    # Its entry-wise checksum is still checked: a changed value is damage.
    data = bytearray(path.read_bytes())
    at = data.index(b"controller")
    data[data.index(b"pi", at)] = ord("P")
    path.write_bytes(bytes(data))
    if checksum:
        with pytest.raises(DamagedBagError, match="tirebench_run.*record_crc32"):
            load_bag(path.parent)


def test_a_record_without_its_seal_in_a_sealing_file_is_damage(tmp_path):
    """A file whose header names the sealing writer: a tirebench record without the seal (as a
    value swallowing it leaves it) is dropped as damage, not read as an older record."""
    path = tmp_path / "new" / "new_0.mcap"
    write_older_file(path, "tirebench_bag writer 2 (mcap-python)", checksum=False)
    with pytest.raises(DamagedBagError, match="'tirebench_run' has no record_crc32"):
        load_bag(path.parent)
    scan = scan_mcap(path)
    assert [name for name, _ in scan.metadata] == []
    assert len([d for d in scan.damage if d.what == "metadata"]) == 2


def test_the_seal_is_the_crc_of_the_record_bytes_before_it(tmp_path):
    """Independently of the reader: the last 8 bytes of each tirebench record are the CRC-32 (hex)
    of every byte of the record before them."""
    data = small_bag(tmp_path / "bag").read_bytes()
    for name in (RUN_RECORD, COUNTS_RECORD):
        start, end = record_span(data, name)
        assert data[end - 28 : end - 8] == struct.pack("<I", 12) + b"record_crc32" + struct.pack(
            "<I", 8
        )
        assert int(data[end - 8 : end], 16) == zlib.crc32(data[start : end - 8])
