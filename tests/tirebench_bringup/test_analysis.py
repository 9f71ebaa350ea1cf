"""Analysis of bags: metrics equal the offline closed loop's, report, figures, CSV, comparisons,
failures.

The bags here are written without a ROS graph, from an offline closed-loop
run, message by message as the nodes publish them (``PlantState`` k: state
at t_k and the voltage applied over the period that ended at t_k; the
controller's messages with step k answer it).  The bag → series mapping of
the analysis is thereby checked against the loop's own series and metrics;
``test_analysis_lockstep.py`` does the same with a recording of the real nodes.
"""

from __future__ import annotations

import dataclasses
import math
from pathlib import Path

import numpy as np
import pytest
from tmpfs_support import small_tmpfs

from tirebench_bag import BagWriter
from tirebench_bag.run_metadata import RUN_RECORD, to_custom_data
from tirebench_bringup import analysis


@pytest.fixture(scope="module")
def runs(short_maneuver_file, offline_run):
    return {
        kind: offline_run(kind, short_maneuver_file) for kind in ("backstepping", "thesis_form")
    }


def write_with_rosbags(result, path: Path, bagkit, storage: str = "MCAP") -> Path:
    from rosbags.rosbag2 import StoragePlugin, Writer
    from rosbags.typesys import Stores, get_types_from_msg, get_typestore

    from tirebench_bag.message_definitions import full_definition_text

    store = get_typestore(Stores.ROS2_JAZZY)
    for name in ("PlantState", "Reference", "ControllerState", "MotorCommand"):
        full = f"tirebench_msgs/msg/{name}"
        # The tirebench types registered from their .msg text (with the Header/Time sections).
        store.register(get_types_from_msg(full_definition_text(full), full))
    run = bagkit.run_metadata("backstepping")
    with Writer(path, version=9, storage_plugin=getattr(StoragePlugin, storage)) as writer:
        for key, value in to_custom_data(run.to_record()).items():
            writer.set_custom_data(key, value)
        connections = {}
        time_type = store.types["builtin_interfaces/msg/Time"]
        header_type = store.types["std_msgs/msg/Header"]
        for index, (topic, type_name, ns, values) in enumerate(bagkit.messages_of(result)):
            if topic == "/clock":
                continue
            cls = store.types[type_name]
            fields = {}
            for field in cls.__dataclass_fields__:
                if field == "header":
                    sec, nanosec = divmod(ns, 1_000_000_000)
                    fields[field] = header_type(
                        stamp=time_type(sec=sec, nanosec=nanosec), frame_id=""
                    )
                elif field in values:
                    fields[field] = values[field]
                elif field == "friction_source":
                    fields[field] = 0
                else:
                    fields[field] = (
                        False
                        if field.endswith(
                            (
                                "tripped",
                                "latched",
                                "clipped",
                                "rejected",
                                "timeout",
                                "fault",
                                "conflict",
                            )
                        )
                        else 0.0
                    )
            for counter in (
                "clipped_commands",
                "rejected_commands",
                "timed_out_steps",
                "foreign_commands",
                "duplicate_commands",
                "unauthenticated_commands",
                "run_id",
                "sample_token",
                "mac",
            ):
                if counter in fields:
                    fields[counter] = 0
            if "step" in fields:
                fields["step"] = int(fields["step"])
            if topic not in connections:
                connections[topic] = writer.add_connection(topic, type_name, typestore=store)
            writer.write(
                connections[topic],
                1_700_000_000_000_000_000 + index * 1000,
                store.serialize_cdr(cls(**fields), type_name),
            )
    return path


def assert_metrics_equal(got, expected) -> None:
    def flat(metrics) -> dict[str, float]:
        return {k: v for k, v in _flatten(dataclasses.asdict(metrics)).items()}

    a, b = flat(got), flat(expected)
    assert a.keys() == b.keys()
    for key in a:
        x, y = a[key], b[key]
        if isinstance(y, bool) or (isinstance(y, float) and math.isinf(y)):
            assert x == y, key
        else:
            assert x == pytest.approx(y, rel=1e-12, abs=1e-15), key


def _flatten(mapping: dict, prefix: str = "") -> dict:
    out = {}
    for key, value in mapping.items():
        if isinstance(value, dict):
            out.update(_flatten(value, f"{prefix}{key}."))
        else:
            out[f"{prefix}{key}"] = value
    return out


def test_metrics_of_a_bag_equal_the_offline_closed_loop(runs, bagkit, tmp_path):
    result = runs["backstepping"]
    bag = bagkit.write_closed_loop_bag(result, tmp_path / "bag", "backstepping")
    run = analysis.analyze_bag(bag)
    assert run.signals.step.tolist() == list(range(len(result.series["time"])))
    # The voltage held over each period comes from the next plant state; the last from the command.
    np.testing.assert_array_equal(run.series["voltage_applied"], result.series["voltage_applied"])
    np.testing.assert_array_equal(run.series["time"], result.series["time"])
    for name in ("current", "slip_velocity", "slip_reference", "current_error", "load_torque"):
        np.testing.assert_allclose(
            run.series[name], result.series[name], rtol=1e-13, atol=1e-16, err_msg=name
        )
    assert_metrics_equal(run.metrics, result.metrics)
    assert run.signals.warnings == [] and run.bag.complete
    assert run.notes == result.notes  # bench: the non-conservative motor statement


@pytest.mark.parametrize("storage", ["MCAP", "SQLITE3"])
def test_a_bag_written_by_rosbags_is_analysed(runs, bagkit, tmp_path, storage):
    result = runs["backstepping"]
    bag = write_with_rosbags(result, tmp_path / "rosbags_bag", bagkit, storage)
    run = analysis.analyze_bag(bag)
    assert run.bag.run.parameter_set == "bench" and run.bag.run.notes["tire"] == "slick"
    assert_metrics_equal(run.metrics, result.metrics)


def test_report_figures_and_csv(runs, bagkit, tmp_path):
    bag = bagkit.write_closed_loop_bag(runs["backstepping"], tmp_path / "bag", "backstepping")
    out = tmp_path / "report"
    assert analysis.main([str(bag), "--out", str(out)]) == 0
    text = (out / "report.md").read_text()
    assert "motor model not energy-conserving" in text and "K_f = 0.00014589" in text
    assert "| parameter set | bench |" in text and "| controller | backstepping |" in text
    assert "tire: slick; operator: test" in text
    m = runs["backstepping"].metrics
    assert f"| s̃ RMS [m/s] | {m.slip_velocity_error.rms:.4g} |" in text
    assert f"| peak current [A] | {m.peak_current:.4g} |" in text
    figures = sorted(p.name for p in (out / "figures").iterdir())
    assert figures == sorted(
        [
            f"{name}.png"
            for name in (
                "v_d",
                "v_d_dot",
                "omega2",
                "omega2_error",
                "slip",
                "slip_error",
                "mu",
                "mu_lambda",
                "current",
                "current_error",
                "voltage",
                "friction_estimate",
                "bristle_state",
                "overview",
            )
        ]
    )
    from PIL import Image

    with Image.open(out / "figures" / "overview.png") as image:
        assert (
            image.size[0] > 1000 and np.unique(np.asarray(image.convert("L"))).size > 10
        )  # drawn, not blank
    header = (out / "signals.csv").read_text(encoding="utf-8").splitlines()[0].split(",")
    table = np.loadtxt(out / "signals.csv", delimiter=",", skiprows=1)
    assert table.shape == (len(runs["backstepping"].series["time"]), len(header))
    # units from the message definitions in the bag, in the column names
    assert {"time [s]", "plant.tire_speed [rad/s]", "plant.slip_ratio [-]"} <= set(header)
    column = header.index("plant.current [A]")
    np.testing.assert_allclose(table[:, column], runs["backstepping"].series["current"], rtol=1e-9)


def test_several_bags_are_compared_side_by_side(runs, bagkit, tmp_path):
    bags = [
        bagkit.write_closed_loop_bag(runs[kind], tmp_path / kind, kind)
        for kind in ("backstepping", "thesis_form")
    ]
    out = tmp_path / "compare"
    assert (
        analysis.main(
            [str(b) for b in bags]
            + ["--out", str(out), "--label", "corrected", "--label", "thesis form", "--no-csv"]
        )
        == 0
    )
    text = (out / "report.md").read_text()
    assert "tirebench runs compared: corrected vs thesis form" in text
    row = next(line for line in text.splitlines() if line.startswith("| z̃ RMS [A] |"))
    assert row == (
        f"| z̃ RMS [A] | {runs['backstepping'].metrics.current_error.rms:.4g} | "
        f"{runs['thesis_form'].metrics.current_error.rms:.4g} |"
    )
    assert (
        runs["backstepping"].metrics.current_error.rms
        != runs["thesis_form"].metrics.current_error.rms
    )
    assert (out / "figures" / "overview.png").is_file()


def test_a_bag_lacking_a_needed_topic_fails_naming_it(runs, bagkit, tmp_path, capsys):
    bag = bagkit.write_closed_loop_bag(
        runs["backstepping"],
        tmp_path / "bag",
        "backstepping",
        skip_topics=("/tirebench/controller_state",),
    )
    assert analysis.main([str(bag), "--out", str(tmp_path / "r")]) == 1
    error = capsys.readouterr().err
    assert "/tirebench/controller_state" in error and "tirebench_msgs/msg/ControllerState" in error
    assert "/tirebench/plant_state" in error  # what the bag does have


def test_a_truncated_bag_is_analysed_with_a_warning(runs, bagkit, tmp_path):
    result = runs["backstepping"]
    bag = bagkit.write_closed_loop_bag(result, tmp_path / "bag", "backstepping")
    # Rewrite with small chunks, then cut: as a SIGKILLed recorder leaves it.
    from tirebench_bag import read_raw

    raw = read_raw(bag)
    cut_dir = tmp_path / "cut"
    with BagWriter(cut_dir, chunk_size=8_000) as writer:
        writer.add_file_metadata(RUN_RECORD, bagkit.run_metadata("backstepping").to_record())
        ids = {t: writer.add_topic(t, c.schema_name) for t, c in raw.channels.items()}
        for message in raw.messages:
            writer.write(ids[message.topic], message.data, message.log_time, message.publish_time)
    data = (cut_dir / "cut_0.mcap").read_bytes()
    (cut_dir / "metadata.yaml").unlink()
    (cut_dir / "cut_0.mcap").write_bytes(data[: len(data) * 2 // 3])
    run = analysis.analyze_bag(cut_dir)
    assert not run.bag.complete and any("tirebench recover" in w for w in run.warnings)
    assert any("no reference sample carries 'done'" in w for w in run.warnings)
    steps = run.signals.step
    assert 0 < len(steps) < len(result.series["time"]) and steps[0] == 0
    n = len(steps)
    np.testing.assert_array_equal(run.series["current"], result.series["current"][:n])


def test_steps_answered_with_an_input_fault(runs, bagkit, tmp_path):
    """The controller's first answer a fault (the plant's first state before the first reference):
    the analysis starts after it; a fault later is reported and leaves NaN where it poisons."""

    def fault_at(*steps):
        def edit(topic, values):
            if topic == "/tirebench/controller_state" and values["step"] in steps:
                values.update(
                    input_fault=True,
                    voltage=0.0,
                    unsaturated_voltage=0.0,
                    **{
                        name: math.nan
                        for name in (
                            "roller_speed_error",
                            "slip_velocity_error",
                            "virtual_current",
                            "current_error",
                            "lyapunov",
                        )
                    },
                )
            return values

        return edit

    result = runs["backstepping"]
    first = analysis.analyze_bag(
        bagkit.write_closed_loop_bag(result, tmp_path / "a", "backstepping", edit=fault_at(0))
    )
    assert first.signals.step[0] == 1 and len(first.signals) == len(result.series["time"]) - 1
    assert any("first 1 step(s) with an input fault" in w for w in first.warnings)
    assert math.isfinite(first.metrics.slip_velocity_error.rms)
    assert first.metrics.slip_velocity_error.rms == pytest.approx(
        float(np.sqrt(np.mean(result.series["slip_velocity_error"][1:] ** 2))), rel=1e-12
    )
    later = analysis.analyze_bag(
        bagkit.write_closed_loop_bag(
            result, tmp_path / "b", "backstepping", edit=fault_at(100, 101)
        )
    )
    assert any(
        "2 steps (first: 100) were answered with an input fault" in w for w in later.warnings
    )
    assert math.isnan(later.metrics.slip_velocity_error.rms)


def test_figure_legends_cover_no_trace_and_the_supply_limits_are_labelled(runs, bagkit, tmp_path):
    """Every panel's legend box (as rendered) contains no vertex of any drawn line or marker,
    and the voltage panel's ±V_s lines are in its legend with their value."""
    from matplotlib.backends.backend_agg import FigureCanvasAgg
    from matplotlib.figure import Figure

    from tirebench_bringup import figures

    bag = bagkit.write_closed_loop_bag(runs["backstepping"], tmp_path / "bag", "backstepping")
    run = analysis.analyze_bag(bag)
    figure = Figure(figsize=(15.0, 2.75 * -(-len(figures.PANELS) // 3)), dpi=110)
    figure.subplots_adjust(left=0.05, right=0.99, bottom=0.05, top=0.93, wspace=0.28, hspace=0.5)
    axes_list = []
    for index, panel in enumerate(figures.PANELS):
        axes = figure.add_subplot(-(-len(figures.PANELS) // 3), 3, index + 1)
        figures._draw(axes, panel, [run])
        axes_list.append((panel, axes))
    canvas = FigureCanvasAgg(figure)
    canvas.draw()
    renderer = canvas.get_renderer()
    checked = 0
    for panel, axes in axes_list:
        legend = axes.get_legend()
        if legend is None:
            continue
        box = legend.get_window_extent(renderer)
        for line in axes.get_lines():
            points = line.get_transform().transform(np.asarray(line.get_xydata(), dtype=float))
            points = points[np.all(np.isfinite(points), axis=1)]
            inside = (
                (points[:, 0] >= box.x0)
                & (points[:, 0] <= box.x1)
                & (points[:, 1] >= box.y0)
                & (points[:, 1] <= box.y1)
            )
            assert not inside.any(), (panel.name, line.get_label(), int(inside.sum()))
        checked += 1
        if panel.name == "voltage":
            labels = [text.get_text() for text in legend.get_texts()]
            supply = run.params.supply_voltage
            assert f"±V_s = ±{supply:g} V" in labels, labels
    assert checked >= 5


def test_a_report_onto_a_full_disk_names_the_file_and_leaves_no_truncated_one(
    runs, bagkit, tmp_path, capsys
):
    """A 64 KiB tmpfs fills while the report is written: exit 2, one line naming the file;
    every file left is byte for byte the one a report with room holds, none half written."""
    bag = bagkit.write_closed_loop_bag(runs["backstepping"], tmp_path / "bag", "backstepping")
    room = tmp_path / "room"
    assert analysis.main([str(bag), "--out", str(room)]) == 0
    capsys.readouterr()
    with small_tmpfs("64k") as disk:
        out = disk / "report"
        assert analysis.main([str(bag), "--out", str(out)]) == 2
        (line,) = capsys.readouterr().err.strip().splitlines()
        assert line.startswith("tirebench analyze: ") and "could not be written" in line, line
        assert f"{out}/" in line, line
        left = [p for p in out.rglob("*") if p.is_file()]
        assert not [p for p in left if p.name.endswith(".partial")], left
        for path in left:
            assert path.read_bytes() == (room / path.relative_to(out)).read_bytes(), path
