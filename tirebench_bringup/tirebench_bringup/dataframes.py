"""Bags as pandas DataFrames, and ``tirebench export``: CSV, Parquet, MATLAB .mat, with units.

The DataFrame API (what the analysis and the sweep tables build on)::

    from tirebench_bringup.dataframes import bag_frames, topic_frame
    frames = bag_frames("runs/ramp/bag")            # {topic: DataFrame}
    plant = frames["/tirebench/plant_state"]
    plant["tire_speed"], plant.attrs["units"]["tire_speed"]   # values, 'rad/s'

One DataFrame per topic, one row per message in log-time order, columns:
``log_time`` and ``publish_time`` [ns], ``time`` (the header stamp in seconds,
bench time, when the message has one) and every field of the message by its
path (``step``, ``tire_speed``, ``header.stamp.sec``, ...), the arrays of
:func:`tirebench_bag.load_bag` unchanged.  ``frame.attrs["units"]``
maps each column to its unit, read from the ``[unit]`` of the field's comment
in the message definition stored in the bag (``tirebench_msgs/msg/*.msg``;
``-`` dimensionless, ``''`` none given: counts, flags, identities).

``tirebench export BAG --format csv|parquet|mat [-o OUT]`` writes them:

- ``csv``: one file per topic (``plant_state.csv``, ...), the unit in each column
  name (``tire_speed [rad/s]``);
- ``parquet`` (pyarrow): one file per topic, each field's unit in its Arrow field
  metadata (``unit``), the topic and message type in the schema metadata;
- ``mat`` (scipy.io, MATLAB 5 format): one file ``<bag>.mat`` with a struct per
  topic (``plant_state.tire_speed``, ...) and a struct ``units`` of the same shape
  holding the unit strings; every name is made a MATLAB identifier (letters,
  digits, ``_``, starting with a letter, at most 63 characters: ``header.stamp.sec``
  becomes ``header_stamp_sec``).
"""

from __future__ import annotations

import argparse
import re
import sys
from collections.abc import Iterable
from pathlib import Path

import numpy as np
import pandas as pd

from tirebench_bag import Bag, BagError, TopicData, load_bag
from tirebench_bringup.message_units import definition_units
from tirebench_bringup.whole_files import written_whole
from tirebench_model.cli_flags import add_out_option

FORMATS = ("csv", "parquet", "mat")
#: Units of fields that no tirebench .msg comment states (ROS built-in types).
BUILTIN_UNITS = {
    "log_time": "ns",
    "publish_time": "ns",
    "time": "s",
    "header.stamp.sec": "s",
    "header.stamp.nanosec": "ns",
    "clock.sec": "s",
    "clock.nanosec": "ns",
}
MATLAB_NAME_LIMIT = 63


def topic_units(topic: TopicData, columns: Iterable[str]) -> dict[str, str]:
    """The unit of each column of :func:`topic_frame` (module docstring)."""
    own = definition_units(topic.definition)
    return {column: BUILTIN_UNITS.get(column, own.get(column, "")) for column in columns}


def topic_frame(topic: TopicData) -> pd.DataFrame:
    """One topic's messages as a DataFrame, units in ``attrs["units"]`` (module docstring)."""
    columns: dict[str, np.ndarray] = {
        "log_time": np.asarray(topic.log_time),
        "publish_time": np.asarray(topic.publish_time),
    }
    try:
        columns["time"] = topic.stamp
    except KeyError:
        pass  # no header: log and publish times only
    for path, values in topic.fields.items():
        columns[path] = np.asarray(values)
    frame = pd.DataFrame(columns)
    frame.attrs["topic"] = topic.name
    frame.attrs["type"] = topic.type_name
    frame.attrs["units"] = topic_units(topic, frame.columns)
    return frame


def bag_frames(
    bag: Bag | str | Path, topics: Iterable[str] | None = None
) -> dict[str, pd.DataFrame]:
    """Every topic of a bag (a loaded :class:`Bag`, or a path for :func:`load_bag`) as a
    DataFrame, by topic name."""
    loaded = bag if isinstance(bag, Bag) else load_bag(bag, topics=topics)
    wanted = None if topics is None else set(topics)
    return {
        name: topic_frame(data)
        for name, data in sorted(loaded.topics.items())
        if wanted is None or name in wanted
    }


def _file_stem(topic: str) -> str:
    """``/tirebench/plant_state`` → ``plant_state``; other namespaces keep their path."""
    stem = topic.strip("/")
    stem = stem.removeprefix("tirebench/")
    return re.sub(r"[^A-Za-z0-9_.-]+", "_", stem) or "topic"


def matlab_name(text: str) -> str:
    """A MATLAB identifier for ``text``: letters, digits and ``_``, starting with a letter."""
    name = re.sub(r"[^A-Za-z0-9_]+", "_", text).strip("_")
    if not name or not name[0].isalpha():
        name = f"x_{name}"
    return name[:MATLAB_NAME_LIMIT]


def _unique(names: list[str]) -> list[str]:
    seen: dict[str, int] = {}
    out = []
    for name in names:
        count = seen.get(name, 0)
        seen[name] = count + 1
        out.append(name if count == 0 else f"{name[: MATLAB_NAME_LIMIT - 4]}_{count}")
    return out


def _labelled(column: str, unit: str) -> str:
    return f"{column} [{unit}]" if unit else column


def write_csv(frames: dict[str, pd.DataFrame], out: Path) -> list[Path]:
    out.mkdir(parents=True, exist_ok=True)
    written = []
    for topic, frame in frames.items():
        units = frame.attrs["units"]
        labelled = frame.rename(columns={c: _labelled(c, units[c]) for c in frame.columns})
        path = out / f"{_file_stem(topic)}.csv"
        with written_whole(path) as partial:
            labelled.to_csv(partial, index=False, float_format="%.17g")
        written.append(path)
    return written


def write_parquet(frames: dict[str, pd.DataFrame], out: Path) -> list[Path]:
    import pyarrow as pa  # noqa: PLC0415 — pyarrow loads only for a Parquet export
    import pyarrow.parquet as pq  # noqa: PLC0415 — pyarrow loads only for a Parquet export

    out.mkdir(parents=True, exist_ok=True)
    written = []
    for topic, frame in frames.items():
        units = frame.attrs["units"]
        table = pa.Table.from_pandas(frame, preserve_index=False)
        schema = pa.schema(
            [field.with_metadata({"unit": units[field.name]}) for field in table.schema],
            metadata={"topic": topic, "type": frame.attrs["type"]},
        )
        path = out / f"{_file_stem(topic)}.parquet"
        with written_whole(path) as partial:
            pq.write_table(table.cast(schema), partial)
        written.append(path)
    return written


def _matlab_value(values: pd.Series) -> np.ndarray:
    array = values.to_numpy()
    if array.dtype.kind in "biuf":
        return array
    return np.array([str(v) for v in array], dtype=object)  # a cell array of strings


def write_mat(frames: dict[str, pd.DataFrame], out: Path, stem: str) -> list[Path]:
    from scipy.io import savemat  # noqa: PLC0415 — scipy loads only for a .mat export

    out.mkdir(parents=True, exist_ok=True)
    variables: dict[str, dict[str, np.ndarray]] = {}
    units: dict[str, dict[str, str]] = {}
    topic_names = _unique([matlab_name(_file_stem(t)) for t in frames])
    for variable, frame in zip(topic_names, frames.values(), strict=True):
        field_names = _unique([matlab_name(c) for c in frame.columns])
        variables[variable] = {
            name: _matlab_value(frame[column])
            for name, column in zip(field_names, frame.columns, strict=True)
        }
        units[variable] = {
            name: frame.attrs["units"][column]
            for name, column in zip(field_names, frame.columns, strict=True)
        }
    if "units" in variables:
        raise ValueError("a topic named 'units' clashes with the .mat file's units struct")
    path = out / f"{matlab_name(stem)}.mat"
    with written_whole(path) as partial:
        # appendmat=False: the temporary name ends in .partial, not .mat.
        savemat(
            partial,
            {**variables, "units": units},
            long_field_names=True,
            oned_as="column",
            appendmat=False,
        )
    return [path]


def export_bag(
    bag: str | Path,
    fmt: str,
    out: str | Path | None = None,
    *,
    topics: Iterable[str] | None = None,
    damaged: str = "refuse",
) -> list[Path]:
    """Write a bag's topics as ``fmt`` (one of :data:`FORMATS`) into ``out``
    (default ``<bag>_export``); returns the files written."""
    if fmt not in FORMATS:
        raise ValueError(f"format {fmt!r} is not one of {', '.join(FORMATS)}")
    source = Path(bag)
    target = Path(out) if out is not None else source.with_name(f"{source.stem}_export")
    frames = bag_frames(load_bag(source, topics=topics, damaged=damaged))
    if not frames:
        raise ValueError(f"{source}: no messages to export")
    if fmt == "csv":
        return write_csv(frames, target)
    if fmt == "parquet":
        return write_parquet(frames, target)
    return write_mat(frames, target, source.stem)


def build_parser() -> argparse.ArgumentParser:
    parser = argparse.ArgumentParser(
        prog="tirebench export",
        description="A bag's topics as CSV, Parquet or MATLAB .mat files, with units.",
    )
    parser.add_argument("bag", type=Path, help="bag directory (or .mcap file)")
    parser.add_argument("--format", required=True, choices=FORMATS, help="file format")
    add_out_option(parser, type=Path, help="output directory (default: <bag>_export)")
    parser.add_argument("--topics", nargs="+", help="only these topics (default: all)")
    parser.add_argument(
        "--skip-damaged",
        action="store_true",
        help="export a damaged bag's intact chunks (default: refuse it)",
    )
    return parser


def main(argv: list[str] | None = None) -> int:
    args = build_parser().parse_args(argv)
    try:
        written = export_bag(
            args.bag,
            args.format,
            args.out,
            topics=args.topics,
            damaged="skip" if args.skip_damaged else "refuse",
        )
    except (BagError, OSError, ValueError) as error:
        print(f"tirebench export: {' '.join(str(error).split())}", file=sys.stderr)
        return 2
    for path in written:
        print(path)
    return 0


if __name__ == "__main__":
    sys.exit(main())
