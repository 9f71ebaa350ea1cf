"""The launcher's verdict on a run (:mod:`tirebench_bringup.verdict`): judged, handed on, shown.

Judged from what the launcher saw (its run monitor's events and the launch's
own: an abort, an incomplete run), handed to the recorder on ``run_verdict``
before the nodes stop; after they stopped, the bag's verdict (the recorder adds
its counts when it closes) is the one shown, when the recorder wrote one.
"""

from __future__ import annotations

from collections.abc import Callable
from pathlib import Path

import yaml

from tirebench_bringup.run_monitor import RunMonitor
from tirebench_bringup.verdict import RunEvent, Verdict, judge, rejudge


def judge_run(
    monitor: RunMonitor | None, extra: list[RunEvent], last_step: int | None, max_share: float
) -> Verdict:
    """The launcher's verdict from what it saw (and ``extra`` events: an abort, an incomplete
    run)."""
    events = (monitor.events() if monitor is not None else []) + extra
    steps = (last_step + 1) if last_step is not None else 0
    return judge(events, steps, max_share, source="launcher")


def hand_verdict_to_recorder(
    monitor: RunMonitor | None, verdict: Verdict, recording: bool, say: Callable[[str], None]
) -> None:
    if monitor is None:
        return
    delivered = monitor.publish_verdict(verdict)
    if recording and not delivered:
        say(
            "warning: the recorder did not acknowledge the run verdict; "
            "the bag's verdict has the recorder's counts only"
        )


def bag_verdict(record: Path | None, say: Callable[[str], None]) -> Verdict | None:
    """The verdict the recorder wrote into the bag when it closed (it adds its own counts)."""
    if not record:
        return None
    metadata = Path(record) / "metadata.yaml"
    try:
        document = yaml.safe_load(metadata.read_text())
        custom = document["rosbag2_bagfile_information"].get("custom_data") or {}
        return Verdict.from_custom_data(custom)
    except (OSError, KeyError, TypeError, ValueError, AttributeError, yaml.YAMLError) as error:
        say(f"warning: no verdict in {metadata} ({error})")
        return None


def reconciled_verdict(
    verdict: Verdict, record: Path | None, say: Callable[[str], None]
) -> Verdict:
    """After the nodes stopped: the verdict to show, the bag's when the recorder wrote one."""
    recorded = bag_verdict(record, say)
    if recorded is not None and recorded.source.startswith("launcher"):
        say(f"verdict written to the bag {record}")
        return recorded  # the launcher's events and the recorder's counts, judged together
    if recorded is not None:
        # The recorder never got the launcher's verdict (it judged alone): both together here;
        # the bag keeps the recorder's own.
        verdict = rejudge(
            verdict, recorded.events, source="launcher + the bag's recorder-only verdict"
        )
        say(
            f"warning: the bag {record} holds the recorder's own verdict only "
            f"({recorded.headline()}); the launcher's events were not recorded in it"
        )
    return verdict


def report_verdict(verdict: Verdict, say: Callable[[str], None]) -> None:
    for line in verdict.summary_lines():
        say(line)
