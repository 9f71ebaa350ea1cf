"""The writer's fast message path writes the very bytes the mcap library writes; every chunk
holds the definitions of its messages."""

from __future__ import annotations

import re
from io import BytesIO
from pathlib import Path

import pytest

from tirebench_bag import BagWriter, load_bag
from tirebench_node import topic_names

# The stream's topics (the stream_messages fixture) with their graph types.
TOPIC_TYPES = {
    f"/{topic_names.NAMESPACE}/{name}": topic_names.TOPIC_TYPES[name]
    for name in (
        topic_names.PLANT_STATE,
        topic_names.REFERENCE,
        topic_names.MOTOR_COMMAND,
        topic_names.CONTROLLER_STATE,
    )
} | {topic_names.CLOCK: topic_names.CLOCK_TYPE}


@pytest.mark.parametrize("compression", ["none", "lz4"])
def test_fast_message_path_is_byte_identical_to_the_library(tmp_path, stream_messages, compression):
    messages = stream_messages(700)
    files = []
    for fast in (True, False):
        path = tmp_path / ("fast" if fast else "library") / "bag"
        with BagWriter(
            path, compression=compression, chunk_size=10_000, fast_messages=fast
        ) as writer:
            writer.add_file_metadata("tirebench_run", {"parameter_set": "bench"})
            ids = {}
            for index, (topic, _step, stamp, data) in enumerate(messages):
                if topic not in ids:
                    ids[topic] = writer.add_topic(topic, TOPIC_TYPES[topic])
                # Out-of-order log times and explicit sequence numbers exercise the statistics.
                writer.write(
                    ids[topic],
                    data,
                    10_000 + index * 1000 - (index % 7) * 300,
                    stamp,
                    sequence=index,
                )
                if index % 500 == 499:
                    writer.flush()
        files.append(((path / "bag_0.mcap").read_bytes(), (path / "metadata.yaml").read_text()))
    assert files[0][0] == files[1][0]
    assert files[0][1] == files[1][1]
    loaded = load_bag(tmp_path / "fast" / "bag")
    assert loaded.message_count == len(messages)


def test_fast_path_is_guarded_by_the_pinned_mcap_version(monkeypatch):
    """The fast path reads mcap's private Writer state, checked against one release: that release
    is the lock file's pin, the path is on with it (else the test above compares the library with
    itself), and any other release falls back to the library's add_message."""
    from tirebench_bag import mcap_writer

    lock = (Path(__file__).resolve().parents[2] / "requirements" / "venv.lock").read_text()
    pinned = re.search(r"^mcap==(\S+)$", lock, re.MULTILINE)
    assert pinned, "mcap is pinned in requirements/venv.lock"
    assert mcap_writer.FAST_PATH_MCAP_VERSION == pinned.group(1)
    assert mcap_writer.mcap_version() == pinned.group(1)
    assert mcap_writer.FastMessageWriter(BytesIO()).fast
    assert mcap_writer.FastMessageWriter(BytesIO()).self_describing  # the chunk builder is there
    assert not mcap_writer.FastMessageWriter(BytesIO(), fast=False).fast
    monkeypatch.setattr(mcap_writer, "mcap_version", lambda: "1.7.0")
    assert not mcap_writer.FastMessageWriter(BytesIO()).fast


def test_every_chunk_reads_alone(tmp_path, stream_messages):
    """Each chunk, read alone by the mcap library, holds the Schema and Channel records of its
    messages — a topic added mid-file (its type's schema defined chunks before), chunks closed
    by flush and by size, a second file after a split included — equal to the summary's."""
    from mcap.reader import make_reader
    from mcap.records import Channel, Chunk, Message, Schema
    from mcap.stream_reader import StreamReader, breakup_chunk

    messages = stream_messages(400)
    path = tmp_path / "bag"
    with BagWriter(path, chunk_size=3000, max_file_size=250_000) as writer:
        writer.add_file_metadata("tirebench_run", {"run_id": "00000000000000aa"})  # one run
        ids = {}
        for index, (topic, _step, stamp, data) in enumerate(messages):
            if topic not in ids:
                ids[topic] = writer.add_topic(topic, TOPIC_TYPES[topic])
            if index == 900:  # a second topic of PlantState's type, its schema chunks back
                ids["/copy"] = writer.add_topic("/copy", TOPIC_TYPES["/tirebench/plant_state"])
            if index >= 900 and topic == "/tirebench/plant_state":
                writer.write(ids["/copy"], data, 10_000 + index * 1000, stamp)
            writer.write(ids[topic], data, 10_000 + index * 1000, stamp)
            if index % 333 == 0:
                writer.flush()
    files = sorted(path.glob("*.mcap"))
    assert len(files) >= 2
    chunks = 0
    for file in files:
        with open(file, "rb") as stream:
            summary = make_reader(stream).get_summary()
        with open(file, "rb") as stream:
            for record in StreamReader(stream, emit_chunks=True).records:
                if not isinstance(record, Chunk):
                    continue
                chunks += 1
                inner = list(breakup_chunk(record))
                schemas = {r.id: r for r in inner if isinstance(r, Schema)}
                channels = {r.id: r for r in inner if isinstance(r, Channel)}
                for message in (r for r in inner if isinstance(r, Message)):
                    channel = channels[message.channel_id]
                    assert channel == summary.channels[channel.id]
                    assert schemas[channel.schema_id] == summary.schemas[channel.schema_id]
                # Each definition once per chunk, before the messages that need it.
                kinds = [type(r).__name__ for r in inner if not isinstance(r, Message)]
                assert len(kinds) == len(schemas) + len(channels)
    assert chunks > 50
    loaded = load_bag(path)
    assert len(loaded.topic("/copy")) == sum(
        1 for i, (t, *_) in enumerate(messages) if i >= 900 and t == "/tirebench/plant_state"
    )
