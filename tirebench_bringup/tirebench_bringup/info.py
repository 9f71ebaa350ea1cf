"""``tirebench info BAG``: what a bag says about its run — metadata, recorder counts and verdict.

Reads only the bag's metadata (``metadata.yaml``, the MCAP metadata records and
summaries), no messages, so it is quick on any bag; a bag cut short is read up
to its last complete chunk, with a warning.  The verdict is the one the
recorder wrote when the bag closed (the launcher's events with the recorder's
own counts, :mod:`tirebench_bringup.verdict`), else the last one recorded.

Exit status: 0 printed; 1 the bag cannot be read; 2 bad arguments.
"""

from __future__ import annotations

import argparse
import sys
import warnings
from pathlib import Path

from tirebench_bag import Bag, BagError, load_bag


def readable_lines(bag: Bag) -> list[str]:
    """What a bag that was not closed cleanly holds: the messages of its complete chunks, every
    topic, counted from the files (its metadata.yaml, if any, counts what was written)."""
    by_topic: dict[str, int] = {}
    for report in bag.files:
        for topic, count in report.topic_messages.items():
            by_topic[topic] = by_topic.get(topic, 0) + count
    lines = [
        f"readable: {sum(r.messages_intact for r in bag.files)} messages in the complete chunks "
        f"of {', '.join(r.name for r in bag.files)}"
    ]
    lines += [
        f"  {topic} [{bag.available_topics.get(topic, '?')}]: {count}"
        for topic, count in sorted(by_topic.items())
    ]
    return lines


def info_lines(path: Path) -> list[str]:
    """The lines ``tirebench info`` prints for one bag.

    Raises:
        BagError: no bag at ``path`` or unreadable.
    """
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        bag = load_bag(path, topics=[])
    lines = [
        f"bag: {bag.path}",
        "state: " + ("complete" if bag.complete else "cut short (see the warning)"),
    ]
    lines += [f"warning: {w.message}" for w in caught]
    if bag.info is not None:
        lines.append(
            f"messages: {bag.info.message_count} in {bag.info.duration_ns / 1e9:.3f} s, "
            f"storage {bag.info.storage_identifier}, files "
            f"{', '.join(bag.info.relative_file_paths)}"
        )
        for topic in bag.info.topics:
            lines.append(f"  {topic.name} [{topic.type}]: {topic.message_count}")
    if not bag.complete:
        lines += readable_lines(bag)
    run = bag.run
    if run is None:
        lines.append("run metadata: none in the bag")
    else:
        lines += [
            "run:",
            f"  recorded: {run.start_time_iso if run.start_time_ns else '?'}",
            f"  parameter set: {run.parameter_set or '?'}",
            f"  controller: {run.controller or '?'}",
            "  gains: "
            + (", ".join(f"{k} = {v}" for k, v in run.gains.items()) or "(not recorded)"),
            f"  maneuver: {run.maneuver or '?'}",
            "  notes: " + ("; ".join(f"{k}: {v}" for k, v in run.notes.items()) or "-"),
            f"  software: {run.software_version or '?'}",
        ]
        configuration = run.effective_configuration
        if configuration:
            plant = configuration.get("plant", {})
            lines.append(
                f"  mode: {configuration.get('mode', '?')}, period "
                f"{configuration.get('control_period', '?')} s, "
                f"plant {plant.get('kind', '?')}"
                + (f" on {plant['device']}" if plant.get("device") else "")
            )
            for node, values in (configuration.get("nodes") or {}).items():
                lines.append(
                    f"  {node} parameters: " + ", ".join(f"{k} = {v}" for k, v in values.items())
                )
            maneuver = configuration.get("maneuver") or {}
            lines.append(
                f"  maneuver definition ({maneuver.get('set', '?')}): {maneuver.get('definition')}"
                + (f"; CSV files {', '.join(maneuver['csv'])}" if maneuver.get("csv") else "")
            )
        else:
            lines.append("  effective configuration: not recorded")
    if bag.counts is not None:
        lines.append(
            f"recorder counts: {bag.counts.received} received, {bag.counts.missed} missed by step"
        )
        for name, counts in sorted(bag.counts.topics.items()):
            lines.append(
                f"  {name}: {counts.received} received, {counts.missed} missed, "
                f"{counts.out_of_order} out of order, steps {counts.first_step}..{counts.last_step}"
            )
    if bag.info is not None:
        lines.append(f"recording ended by: {bag.info.custom_data.get('tirebench.closed_by', '?')}")
    verdict = bag.verdict
    if verdict is None:
        lines.append("verdict: none in the bag (recorded before verdicts, or by another tool)")
    else:
        lines.append(
            f"verdict ({verdict.source or 'unknown source'}, {verdict.steps} steps, "
            f"share limit {verdict.max_share:g}):"
        )
        lines += ["  " + line for line in verdict.summary_lines()]
    return lines


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(
        prog="tirebench info", description="Run metadata, recorder counts and verdict of bags."
    )
    parser.add_argument("bags", nargs="+", type=Path, help="bag directories (or .mcap files)")
    args = parser.parse_args(argv)
    status = 0
    for index, path in enumerate(args.bags):
        try:
            lines = info_lines(path)
        except (BagError, OSError) as error:
            print(f"tirebench info: {error}", file=sys.stderr)
            status = 1
            continue
        if index:
            print()
        print("\n".join(lines))
    return status


if __name__ == "__main__":
    sys.exit(main())
