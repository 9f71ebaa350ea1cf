"""The bag of one recording: opened with the run record, written to, finished.

:class:`BagSession` owns the :class:`~tirebench_bag.BagWriter`.  The run record
(``tirebench_run``) goes in first and again whenever the recorder learns more
(the run identity, the controller's gains, the nodes' configuration; the loader
takes the last one).  The launcher's verdict goes in as it comes.  At the end
(:meth:`BagSession.finish`): the parameter changes, the verdict the bag keeps,
the reception counts (``tirebench_counts``) and how the recording ended
(``tirebench.closed_by``), as MCAP metadata records and in ``metadata.yaml``.

A write that fails (disk full, I/O error) leaves the records before it intact;
what cannot go into the MCAP file any more still goes into ``metadata.yaml``,
for which the writer keeps a reserve of :data:`WRITE_RESERVE` bytes.
"""

from __future__ import annotations

from collections.abc import Sequence
from pathlib import Path
from typing import Protocol

import yaml

from tirebench_bag import RUN_RECORD, BagWriteError, BagWriter, ReceptionCounts, to_custom_data
from tirebench_bag.message_definitions import type_description_hash
from tirebench_bag.run_metadata import COUNTS_RECORD
from tirebench_bringup.recording.parameter_changes import PARAMETER_CHANGES_RECORD
from tirebench_bringup.recording.settings import RecorderSettings
from tirebench_bringup.verdict import VERDICT_RECORD, Verdict

WRITE_RESERVE = 64 * 1024  # [bytes] given back on a failed write, for metadata.yaml


class Logger(Protocol):
    """Where the session reports (the node's logger)."""

    def info(self, message: str) -> object: ...

    def error(self, message: str) -> object: ...


class Publisher(Protocol):
    """What the bag keeps of a topic's publisher (rclpy's TopicEndpointInfo)."""

    @property
    def qos_profile(self) -> object: ...

    @property
    def topic_type_hash(self) -> object: ...


class BagSession:
    """The recording's bag (module docstring); ``writer`` is open from construction on.

    Raises:
        BagError: the output exists and is not empty.
        BagWriteError: the bag cannot be created.
    """

    def __init__(self, settings: RecorderSettings) -> None:
        self.settings = settings
        self.writer = BagWriter(
            settings.output,
            compression=settings.compression,
            chunk_size=settings.chunk_size,
            max_file_duration=settings.max_bag_duration or None,
            max_file_size=settings.max_bag_size or None,
            custom_data=to_custom_data(settings.run.to_record()),
            reserve=WRITE_RESERVE,
        )
        self.writer.add_file_metadata(RUN_RECORD, settings.run.to_record())

    def write_run(self) -> None:
        """The run record again, as it is now (the loader takes the last one)."""
        record = self.settings.run.to_record()
        self.writer.add_file_metadata(RUN_RECORD, record)  # the loader takes the last one
        for key, value in to_custom_data(record).items():
            self.writer.set_custom_data(key, value)

    def add_topic(
        self, name: str, type_name: str, definition: str, publishers: Sequence[Publisher]
    ) -> int:
        """Register a topic in the bag with the QoS and type hash its publishers offer; its id."""
        hashes = {str(p.topic_type_hash) for p in publishers} - {"INVALID"}
        type_hash = hashes.pop() if len(hashes) == 1 else type_description_hash(type_name)
        return self.writer.add_topic(
            name,
            type_name,
            offered_qos_profiles=[p.qos_profile for p in publishers],
            type_hash=type_hash,
            definition=definition,
        )

    def write_verdict(self, verdict: Verdict) -> None:
        self.writer.add_file_metadata(
            VERDICT_RECORD, verdict.to_record()
        )  # the loader takes the last one
        for key, value in verdict.to_custom_data().items():
            self.writer.set_custom_data(key, value)

    def finish(
        self,
        verdict: Verdict,
        changes: list[str],
        counts: ReceptionCounts,
        closed_by: str,
        log: Logger,
    ) -> str:
        """Write the last records and close the bag; returns ``closed_by`` as the bag says it
        (``write error`` when the last records could not be written)."""
        writer = self.writer
        if writer.failure is None:
            try:
                self.write_verdict(verdict)
            except BagWriteError as error:
                log.error(f"recorder: {error}")
                closed_by = "write error"
        if writer.failure is not None:  # at least metadata.yaml keeps it (the writer's reserve)
            for key, value in verdict.to_custom_data().items():
                writer.set_custom_data(key, value)
        record = counts.to_record()
        if writer.failure is None:
            try:
                writer.add_file_metadata(
                    PARAMETER_CHANGES_RECORD, {"changes": yaml.safe_dump(changes)}
                )
                writer.add_file_metadata(COUNTS_RECORD, record)
            except BagWriteError as error:
                log.error(f"recorder: {error}")
                closed_by = "write error"
        for key, value in to_custom_data(record).items():
            writer.set_custom_data(key, value)
        writer.set_custom_data("tirebench.closed_by", closed_by)
        info = writer.close()
        output = self.settings.output
        if writer.failure is not None:
            written = (Path(output) / "metadata.yaml").exists()
            log.error(
                f"recorder: the bag {output} is incomplete ({writer.failure}); "
                f"{counts.received} messages were received, "
                + (
                    "metadata.yaml written with tirebench.write_error"
                    if written
                    else "metadata.yaml could not be written either"
                )
            )
            return closed_by
        log.info(
            f"closed bag {output}: {info.message_count} messages, "
            f"{counts.missed} missed by step number ({closed_by})"
        )
        return closed_by
