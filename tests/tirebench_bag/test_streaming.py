"""Reading streams: a bag of many chunks is read with memory of a few chunks, not of the file.

A bag of ≈ 240 chunks (≈ 60 MB, incompressible payloads) is written with the project's writer
and read back through the loader, the raw reader and the reader itself, each keeping one small
topic (or nothing) of it.  The peak of what Python allocates meanwhile (tracemalloc) is the chunk
being read, its records decompressed (lz4 holds them twice while it decompresses), the summary
and what is kept of each chunk; it must stay below :data:`BOUND_CHUNKS` chunks and a small part
of the file (reading the whole file into memory, as a reader may, peaks at ≈ 500 chunks here).
"""

from __future__ import annotations

import struct
import tracemalloc
from collections.abc import Callable
from pathlib import Path
from typing import TypeVar

import numpy as np
import pytest

from tirebench_bag import BagWriter, load_bag, read_raw
from tirebench_bag.reader import scan_mcap

CHUNK_SIZE = 1 << 18  # the writer's chunk size here [bytes, uncompressed]
BULK_BYTES = 2000  # payload of one bulk message [bytes]
MESSAGES = 31_000  # bulk messages: ≈ 240 chunks
SMALL_EVERY = 16  # one /small message per this many bulk messages
CDR_HEADER = b"\x00\x01\x00\x00"  # little-endian CDR encapsulation
SMALL_STEPS = np.arange(0, MESSAGES, SMALL_EVERY)
BOUND_CHUNKS = 8  # peak memory allowed [chunks of CHUNK_SIZE]
BOUND_FILE_SHARE = 1 / 25  # and as a share of the file

T = TypeVar("T")


@pytest.fixture(scope="module")
def large_bag(tmp_path_factory: pytest.TempPathFactory) -> Path:
    path = tmp_path_factory.mktemp("streaming") / "bag"
    rng = np.random.default_rng(7)
    with BagWriter(path, chunk_size=CHUNK_SIZE) as writer:
        bulk = writer.add_topic(
            "/bulk", "demo_msgs/msg/Blob", definition="uint8[] data\n", type_hash=""
        )
        small = writer.add_topic(
            "/small", "demo_msgs/msg/Step", definition="int64 step\n", type_hash=""
        )
        for k in range(MESSAGES):
            stamp = 1_700_000_000_000_000_000 + k * 1_000_000
            data = rng.bytes(BULK_BYTES)  # random: the chunks do not compress
            writer.write(bulk, CDR_HEADER + struct.pack("<I", len(data)) + data, stamp)
            if k % SMALL_EVERY == 0:
                writer.write(small, CDR_HEADER + struct.pack("<q", k), stamp + 1)
    return path


def _peak(read: Callable[[], T]) -> tuple[T, int]:
    """(what ``read`` returned, the peak of Python's allocations while it ran [bytes])."""
    tracemalloc.start()
    try:
        result = read()
        _, peak = tracemalloc.get_traced_memory()
    finally:
        tracemalloc.stop()
    return result, peak


def test_the_bag_is_large_and_of_many_chunks(large_bag: Path) -> None:
    (file,) = large_bag.glob("*.mcap")
    scan = scan_mcap(file, ())
    assert scan.complete and not scan.damage and scan.data_crc == "verified"
    assert scan.chunks >= 200
    assert file.stat().st_size > 200 * CHUNK_SIZE  # tens of MB: far more than a few chunks


def test_loading_one_small_topic_holds_a_few_chunks(large_bag: Path) -> None:
    (file,) = large_bag.glob("*.mcap")
    size = file.stat().st_size
    bag, peak = _peak(lambda: load_bag(large_bag, topics=["/small"]))
    np.testing.assert_array_equal(bag.topic("/small")["step"], SMALL_STEPS)
    assert peak < BOUND_CHUNKS * CHUNK_SIZE, f"peak {peak} bytes for chunks of {CHUNK_SIZE}"
    assert peak < BOUND_FILE_SHARE * size, f"peak {peak} bytes for a file of {size}"


def test_raw_reading_and_verifying_hold_a_few_chunks(large_bag: Path) -> None:
    (file,) = large_bag.glob("*.mcap")
    size = file.stat().st_size
    raw, peak = _peak(lambda: read_raw(large_bag, topics=["/small"]))
    assert [bytes(m.data) for m in raw.messages] == [
        CDR_HEADER + struct.pack("<q", step) for step in SMALL_STEPS
    ]
    assert peak < BOUND_CHUNKS * CHUNK_SIZE and peak < BOUND_FILE_SHARE * size, (peak, size)
    # Every chunk decompressed and checked, nothing kept: the one-run check of a directory's
    # other files, recovery's recount.
    scan, peak = _peak(lambda: scan_mcap(file, ()))
    assert scan.messages_read == MESSAGES + len(SMALL_STEPS) and not len(scan.messages)
    assert peak < BOUND_CHUNKS * CHUNK_SIZE and peak < BOUND_FILE_SHARE * size, (peak, size)
