"""The writer's fast message path writes the very bytes the mcap library writes."""

from __future__ import annotations

import re
from io import BytesIO
from pathlib import Path

import pytest

from tirebench_bag import BagWriter, load_bag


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
                    ids[topic] = writer.add_topic(
                        topic,
                        {"/clock": "rosgraph_msgs/msg/Clock"}.get(
                            topic,
                            "tirebench_msgs/msg/"
                            + {
                                "/tirebench/plant_state": "PlantState",
                                "/tirebench/reference": "Reference",
                                "/tirebench/motor_command": "MotorCommand",
                                "/tirebench/controller_state": "ControllerState",
                            }.get(topic, ""),
                        ),
                    )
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
    assert not mcap_writer.FastMessageWriter(BytesIO(), fast=False).fast
    monkeypatch.setattr(mcap_writer, "mcap_version", lambda: "1.7.0")
    assert not mcap_writer.FastMessageWriter(BytesIO()).fast
