"""Write a run into a bag the way the recorder would: PlantState on /tirebench/plant_state + run
metadata.

For simulated runs (tests, examples, the documentation's numbers) that did not
go through the ROS graph.  The bag is written with the recording package's own
:class:`tirebench_bag.BagWriter` (rosbag2 layout, MCAP, the schema
text and type hash of the installed ``tirebench_msgs``), with the
``tirebench_run`` metadata record and ``metadata.yaml`` custom_data the
recorder writes, so :func:`.run_data.load_run` cannot tell the difference —
and neither can ``ros2 bag info`` or any MCAP reader.

Messages are encoded in bulk: one PlantState is serialised with ``rosbags``
(no rclpy), its byte layout read back with the recording package's CDR prober
(:func:`tirebench_bag.probe_layout`), and every sample's fields
are written into copies of that template at their offsets.  The layout is
fixed because ``header.frame_id`` is the same (empty) string in every sample.

Sample k carries the state at t_k and, as ``applied_voltage``, the voltage
held over [t_{k−1}, t_k] (0 V for k = 0), as the plant node publishes it.
"""

from __future__ import annotations

import time as _time
from pathlib import Path
from typing import TYPE_CHECKING

import numpy as np
from rosbags.interfaces import Nodetype

from tirebench_bag import (
    RUN_RECORD,
    BagWriter,
    RunMetadata,
    full_definition_text,
    message_typestore,
    parse_schema,
    probe_layout,
    software_version,
    to_custom_data,
)

from .parameter_set_writer import parameter_file_text
from .run_data import FRICTION_SOURCES, PLANT_STATE_TOPIC, RunRecord

if TYPE_CHECKING:
    from rosbags.typesys.store import Msgarg  # a message field's value, as rosbags types it

PLANT_STATE_TYPE = "tirebench_msgs/msg/PlantState"
#: The bench QoS of tirebench_node.topics (RELIABLE, KEEP_ALL, VOLATILE), written out without rclpy.
BENCH_QOS = {
    "history": "keep_all",
    "depth": 0,
    "reliability": "reliable",
    "durability": "volatile",
    "deadline": {"sec": 0, "nsec": 0},
    "lifespan": {"sec": 0, "nsec": 0},
    "liveliness": "automatic",
    "liveliness_lease_duration": {"sec": 0, "nsec": 0},
    "avoid_ros_namespace_conventions": False,
}
_SOURCE_CODES = {name: code for code, name in FRICTION_SOURCES.items()}


class _PlantStateEncoder:
    """Bulk CDR encoder for PlantState with an empty frame_id (module docstring)."""

    def __init__(self) -> None:
        self.definition = full_definition_text(PLANT_STATE_TYPE)
        store = message_typestore(PLANT_STATE_TYPE, self.definition)
        cls = store.types[PLANT_STATE_TYPE]
        header = store.types["std_msgs/msg/Header"](
            stamp=store.types["builtin_interfaces/msg/Time"](sec=0, nanosec=0), frame_id=""
        )
        values: dict[str, Msgarg] = {}
        # Every field from the message definition itself: a float is 0.0, a bool False, an
        # integer 0 — no list to keep in step with PlantState.msg.
        for name, (nodetype, description) in store.fielddefs[PLANT_STATE_TYPE][1]:
            if name == "header":
                values[name] = header
            elif nodetype == Nodetype.BASE:
                type_name = description[0]
                # A base field's description is (type name, string bound); rosbags' type is the
                # union over every node type.
                assert isinstance(type_name, str)
                values[name] = _zero(type_name)
            else:
                raise ValueError(f"{PLANT_STATE_TYPE}.{name}: only scalar fields can be exported")
        template = bytes(store.serialize_cdr(cls(**values), PLANT_STATE_TYPE))
        self.template = np.frombuffer(template, dtype=np.uint8)
        self.layout = probe_layout(
            parse_schema(PLANT_STATE_TYPE, self.definition), PLANT_STATE_TYPE, template
        )

    def encode(self, fields: dict[str, np.ndarray]) -> list[bytes]:
        count = len(next(iter(fields.values())))
        rows = np.tile(self.template, (count, 1))
        for path, offset, fmt in self.layout.numeric:
            if path not in fields:
                continue
            dtype = np.dtype(fmt)
            column = (
                np.ascontiguousarray(np.asarray(fields[path]).astype(dtype))
                .view(np.uint8)
                .reshape(count, dtype.itemsize)
            )
            rows[:, offset : offset + dtype.itemsize] = column
        return [row.tobytes() for row in rows]


def _zero(base_type: str) -> float | bool | int:
    """The zero of a ``.msg`` primitive type, of the Python type rosbags serializes it from."""
    if base_type in ("float32", "float64"):
        return 0.0
    if base_type == "bool":
        return False
    return 0


def write_run_bag(
    run: RunRecord,
    path: str | Path,
    *,
    controller: str | None = None,
    start_time_ns: int | None = None,
) -> Path:
    """Write ``run`` as a bag directory at ``path`` (must not exist or be empty); returns the path.

    The run metadata records ``run.parameters`` (its parameter-file text),
    ``run.procedure`` as the maneuver and ``run.notes``.
    """
    encoder = _PlantStateEncoder()
    n = len(run)
    t0 = (
        1.0  # bench time of the first sample [s], as a plant node started at t = 1 s would stamp it
    )
    stamp_ns = np.round((t0 + run.time) * 1e9).astype(np.int64)
    applied = np.r_[0.0, run.interval_voltage[:-1]]
    r2 = run.parameters.roller_radius if run.parameters is not None else 0.0
    fields = {
        "header.stamp.sec": stamp_ns // 1_000_000_000,
        "header.stamp.nanosec": stamp_ns % 1_000_000_000,
        "step": np.arange(n, dtype=np.uint64),
        "tire_speed": run.tire_speed,
        "roller_speed": run.roller_speed,
        "current": run.current,
        "commanded_voltage": applied,
        "applied_voltage": applied,
        "roller_surface_speed": r2 * run.roller_speed,
        "slip_velocity": run.slip_velocity,
        "slip_ratio": run.slip_ratio,
        "friction_coefficient": run.friction_coefficient,
        "friction_source": np.full(n, _SOURCE_CODES[run.friction_source], dtype=np.uint8),
        "normal_load": run.normal_load,
    }
    messages = encoder.encode(fields)
    start = int(_time.time() * 1e9) if start_time_ns is None else int(start_time_ns)
    params = run.parameters
    metadata = RunMetadata(
        parameter_set=params.name if params is not None else "",
        parameter_set_yaml=parameter_file_text(params) if params is not None else "",
        controller=controller or run.notes.get("controller", ""),
        maneuver=run.procedure,
        software_version=software_version(),
        start_time_ns=start,
        notes={k: v for k, v in run.notes.items() if k != "controller"},
    )
    target = Path(path)
    with BagWriter(target) as writer:
        writer.add_file_metadata(RUN_RECORD, metadata.to_record())
        writer.custom_data.update(to_custom_data(metadata.to_record()))
        topic = writer.add_topic(
            PLANT_STATE_TOPIC,
            PLANT_STATE_TYPE,
            offered_qos_profiles=[BENCH_QOS],
            definition=encoder.definition,
        )
        for k, data in enumerate(messages):
            writer.write(topic, data, start + int(stamp_ns[k] - stamp_ns[0]), int(stamp_ns[k]))
    return target
