"""Shared fixtures of the recording/replay/analysis tests.

``stream`` is the synthetic bench stream of ``bench_stream_publisher.py``
(its value functions, to check recordings value by value), and
``synthetic_bag`` writes such a stream straight into a bag (no ROS graph).
"""

from __future__ import annotations

import importlib.util
from collections.abc import Callable
from pathlib import Path
from types import ModuleType, SimpleNamespace

import pytest

HERE = Path(__file__).resolve().parent
PUBLISHER_SCRIPT = HERE / "bench_stream_publisher.py"

TOPIC_TYPES = {
    "/tirebench/plant_state": "tirebench_msgs/msg/PlantState",
    "/tirebench/reference": "tirebench_msgs/msg/Reference",
    "/tirebench/motor_command": "tirebench_msgs/msg/MotorCommand",
    "/tirebench/controller_state": "tirebench_msgs/msg/ControllerState",
    "/clock": "rosgraph_msgs/msg/Clock",
}


def _load_stream_module() -> ModuleType:
    spec = importlib.util.spec_from_file_location("bench_stream_publisher", PUBLISHER_SCRIPT)
    assert spec is not None and spec.loader is not None
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    return module


@pytest.fixture(scope="session")
def stream() -> ModuleType:
    """The value functions of the synthetic stream (plant_values(k), ...)."""
    return _load_stream_module()


def stream_messages(
    stream: ModuleType, steps: int, first: int = 0, frame_id: str = "", skip: tuple[int, ...] = ()
) -> list[tuple[str, int, int, bytes]]:
    """(topic, step, stamp ns, CDR bytes) of the stream, in publishing order."""
    from builtin_interfaces.msg import Time
    from rclpy.serialization import serialize_message
    from rosgraph_msgs.msg import Clock

    from tirebench_msgs.msg import ControllerState, MotorCommand, PlantState, Reference

    out = []
    last = first + steps - 1
    for k in range(first, first + steps):
        if k in skip:
            continue
        ns = stream.stamp_ns(k)
        stamp = Time(sec=ns // 1_000_000_000, nanosec=ns % 1_000_000_000)
        out.append(("/clock", k, ns, serialize_message(Clock(clock=stamp))))
        for topic, message, values in (
            ("/tirebench/plant_state", PlantState(), stream.plant_values(k)),
            ("/tirebench/reference", Reference(), stream.reference_values(k, last)),
            ("/tirebench/motor_command", MotorCommand(), stream.command_values(k)),
            ("/tirebench/controller_state", ControllerState(), stream.controller_values(k)),
        ):
            message.header.stamp = stamp
            message.header.frame_id = frame_id
            message.step = k
            for name, value in values.items():
                setattr(message, name, value)
            out.append((topic, k, ns, serialize_message(message)))
    return out


@pytest.fixture(name="stream_messages")
def stream_messages_fixture(stream: ModuleType) -> Callable[..., list[tuple[str, int, int, bytes]]]:
    """:func:`stream_messages` bound to the stream module."""
    return lambda *args, **kwargs: stream_messages(stream, *args, **kwargs)


class SyntheticBags:
    """Writes the synthetic stream into bags with BagWriter (no ROS graph).

    ``written[path]`` keeps the (topic, step, stamp, bytes) actually written:
    compare recordings with those bytes, not with a new serialization (CDR
    padding bytes are not guaranteed to be zero).
    """

    def __init__(self, directory: Path, stream: ModuleType) -> None:
        self.directory = directory
        self.stream = stream
        self.written: dict[Path, list[tuple[str, int, int, bytes]]] = {}

    def __call__(
        self,
        name: str = "bag",
        steps: int = 500,
        log_start: int = 1_700_000_000_000_000_000,
        log_period: int = 1_000_000,
        run=None,
        **writer_options,
    ) -> Path:
        from tirebench_bag import BagWriter
        from tirebench_bag.run_metadata import RUN_RECORD, to_custom_data
        from tirebench_node.topics import BENCH_QOS, CLOCK_QOS

        path = self.directory / name
        messages = stream_messages(self.stream, steps)
        with BagWriter(path, **writer_options) as writer:
            if run is not None:  # as the recorder does: first thing in the file, and custom_data
                writer.add_file_metadata(RUN_RECORD, run.to_record())
                writer.custom_data.update(to_custom_data(run.to_record()))
            ids = {
                topic: writer.add_topic(
                    topic,
                    type_name,
                    offered_qos_profiles=[CLOCK_QOS if topic == "/clock" else BENCH_QOS],
                )
                for topic, type_name in TOPIC_TYPES.items()
            }
            for index, (topic, _step, stamp, data) in enumerate(messages):
                writer.write(ids[topic], data, log_start + index * log_period // 5, stamp)
        self.written[path] = messages
        return path


@pytest.fixture
def synthetic_bag(tmp_path: Path, stream: ModuleType) -> SyntheticBags:
    """Call it to write the synthetic stream into a bag; returns the bag directory."""
    return SyntheticBags(tmp_path, stream)


SHORT_MANEUVERS = """
maneuvers:
  short_ramp:
    description: "test: 6 -> 6.2 m/s at 1 m/s^2 from t = 0.1 s"
    duration: 0.6
    speed: {type: ramp, start: 6.0, end: 6.2, acceleration: 1.0, start_time: 0.1, blend_time: 0.1}
"""


@pytest.fixture(scope="session")
def short_maneuver_file(tmp_path_factory) -> Path:
    """A maneuver set with one 0.6 s ramp, ``short_ramp`` (a test-sized run)."""
    path = tmp_path_factory.mktemp("maneuvers") / "short.yaml"
    path.write_text(SHORT_MANEUVERS)
    return path


def _offline_run(
    kind: str, maneuver_file: Path, maneuver: str = "short_ramp", period: float = 1e-3
):
    """The offline closed loop of a maneuver, built the way the nodes build it."""
    from tirebench_control.closed_loop import run_closed_loop
    from tirebench_control.controller_factory import build_controller
    from tirebench_model.friction import make_friction_model
    from tirebench_model.parameters import load_parameter_set
    from tirebench_trajectory.initial_state import initial_bench_state
    from tirebench_trajectory.maneuver_presets import load_maneuver

    params = load_parameter_set("bench")
    trajectory = load_maneuver(maneuver, params, maneuver_file).trajectory(params)
    start = initial_bench_state(trajectory, params)
    controller = build_controller(kind, params, make_friction_model(params))
    return run_closed_loop(
        params,
        trajectory.sample_steps(period),
        controller,
        control_period=period,
        initial=start.as_initial_state(),
    )


@pytest.fixture(scope="session")
def offline_run() -> Callable[..., object]:
    """``offline_run(kind, maneuver_file)``: the offline closed-loop result."""
    return _offline_run


BENCH_YAML = (
    HERE.parents[1] / "tirebench_model" / "tirebench_model" / "parameter_sets" / "bench.yaml"
)


def messages_of(result, period: float = 1e-3) -> list[tuple[str, str, int, dict]]:
    """(topic, type, stamp ns, field values) of a closed-loop run, as the nodes publish them:
    ``PlantState`` k is the state at t_k with the voltage applied over the period that ended at
    t_k; the controller's messages with step k answer it."""
    from tirebench_bringup.analysis import REFERENCE_FIELDS

    s, ref = result.series, result.reference
    out = []
    count = len(s["time"])
    for k in range(count):
        ns = round(k * period * 1e9)
        out.append(("/clock", "rosgraph_msgs/msg/Clock", ns, {}))
        out.append(
            (
                "/tirebench/plant_state",
                "tirebench_msgs/msg/PlantState",
                ns,
                {
                    "step": k,
                    "tire_speed": s["tire_speed"][k],
                    "roller_speed": s["roller_speed"][k],
                    "current": s["current"][k],
                    "commanded_voltage": s["voltage_command"][k - 1] if k else 0.0,
                    "applied_voltage": s["voltage_applied"][k - 1] if k else 0.0,
                    "roller_surface_speed": s["roller_surface_speed"][k],
                    "slip_velocity": s["slip_velocity"][k],
                    "slip_ratio": s["slip_ratio"][k],
                    "friction_coefficient": s["friction_coefficient"][k],
                    "normal_load": result.parameters.normal_load,
                },
            )
        )
        out.append(
            (
                "/tirebench/reference",
                "tirebench_msgs/msg/Reference",
                ns,
                {
                    "step": k,
                    "feasible": True,
                    "tightest_margin": 0.5,
                    "done": k == count - 1,
                    **{name: float(ref[name][k]) for name in REFERENCE_FIELDS},
                },
            )
        )
        out.append(
            (
                "/tirebench/controller_state",
                "tirebench_msgs/msg/ControllerState",
                ns,
                {
                    "step": k,
                    "roller_speed_error": s["roller_speed_error"][k],
                    "slip_velocity_error": s["slip_velocity_error"][k],
                    "virtual_current": s["current_reference"][k],
                    "current_error": s["current_error"][k],
                    "lyapunov": s["lyapunov"][k],
                    "estimated_friction_coefficient": s["estimated_friction"][k],
                    "unsaturated_voltage": s["voltage_unsaturated"][k],
                    "voltage": s["voltage_command"][k],
                    "saturated": bool(s["saturated"][k]),
                },
            )
        )
        out.append(
            (
                "/tirebench/motor_command",
                "tirebench_msgs/msg/MotorCommand",
                ns,
                {"step": k, "voltage": s["voltage_command"][k]},
            )
        )
    return out


def run_metadata(kind: str, run_id: str = "0123456789abcdef"):
    from tirebench_bag.run_metadata import RunMetadata

    return RunMetadata(
        parameter_set="bench",
        parameter_set_yaml=BENCH_YAML.read_text(),
        controller=kind,
        gains={"slip_gain": 50.0},
        maneuver="short_ramp",
        software_version="test",
        start_time_ns=1_700_000_000_000_000_000,
        notes={"tire": "slick", "operator": "test"},
        run_id=run_id,
    )


def write_closed_loop_bag(
    result,
    path: Path,
    kind: str,
    skip_topics: tuple[str, ...] = (),
    edit: Callable[[str, dict], dict] | None = None,
    run_id: str = "0123456789abcdef",
    counts: bool = False,
    **writer_options,
) -> Path:
    """The run as a bag; ``edit(topic, values)`` may change a message's values first;
    ``counts``: end it with the reception counts record, as the recorder does; ``writer_options``
    go to BagWriter (e.g. a small ``chunk_size`` for many chunks)."""
    import importlib

    from rclpy.serialization import serialize_message

    from tirebench_bag import BagWriter, ReceptionCounts
    from tirebench_bag.run_metadata import COUNTS_RECORD, RUN_RECORD, to_custom_data

    received = ReceptionCounts()
    run = run_metadata(kind, run_id)
    with BagWriter(path, custom_data=to_custom_data(run.to_record()), **writer_options) as writer:
        writer.add_file_metadata(RUN_RECORD, run.to_record())
        ids: dict[str, int] = {}
        for index, (topic, type_name, ns, values) in enumerate(messages_of(result)):
            if topic in skip_topics:
                continue
            if edit is not None:
                values = edit(topic, dict(values))
            package, _, name = type_name.split("/")
            message = getattr(importlib.import_module(f"{package}.msg"), name)()
            if topic == "/clock":
                message.clock.sec, message.clock.nanosec = divmod(ns, 1_000_000_000)
            else:
                message.header.stamp.sec, message.header.stamp.nanosec = divmod(ns, 1_000_000_000)
                for field, value in values.items():
                    setattr(message, field, type(getattr(message, field))(value))
            if topic not in ids:
                ids[topic] = writer.add_topic(topic, type_name)
            writer.write(
                ids[topic], serialize_message(message), 1_700_000_000_000_000_000 + index * 1000, ns
            )
            received.topic(topic).add(values.get("step"))
        if counts:
            writer.add_file_metadata(COUNTS_RECORD, received.to_record())
    return path


@pytest.fixture(scope="session")
def bagkit() -> SimpleNamespace:
    """Helpers writing offline closed-loop runs as bags: messages_of, run_metadata,
    write_closed_loop_bag."""
    return SimpleNamespace(
        messages_of=messages_of,
        run_metadata=run_metadata,
        write_closed_loop_bag=write_closed_loop_bag,
    )
