"""tirebench_bag on its own: importable and usable with rclpy and tirebench_bringup absent;
its .msg parsing (through rosbags.typesys) against definitions written out by hand."""

from __future__ import annotations

import subprocess
import sys
import textwrap

import pytest

from tirebench_bag import MessageDefinition, MessageField, parse_schema

# Run in a fresh interpreter in which importing rclpy or tirebench_bringup fails.
_WITHOUT_ROS = textwrap.dedent(
    """
    import importlib.abc, sys

    class Refuse(importlib.abc.MetaPathFinder):
        def find_spec(self, name, path=None, target=None):
            if name.split(".")[0] in ("rclpy", "tirebench_bringup"):
                raise ImportError(f"{name} is blocked in this test")
            return None

    sys.meta_path.insert(0, Refuse())
    """
)


def test_imports_writes_and_reads_a_bag_without_rclpy_or_bringup(tmp_path):
    script = _WITHOUT_ROS + textwrap.dedent(
        f"""
        import tirebench_bag
        from tirebench_bag import BagWriter, full_definition_text, load_bag, message_typestore

        missing = [n for n in tirebench_bag.__all__ if not hasattr(tirebench_bag, n)]
        assert not missing, missing
        name = "tirebench_msgs/msg/PlantState"
        store = message_typestore(name, full_definition_text(name))
        cls, header, stamp = (
            store.types[t]
            for t in (name, "std_msgs/msg/Header", "builtin_interfaces/msg/Time")
        )
        path = {str(tmp_path / "bag")!r}
        with BagWriter(path) as writer:
            topic = writer.add_topic("/tirebench/plant_state", name)
            for step in range(3):
                fields = {{}}
                for field in cls.__dataclass_fields__:
                    if field == "header":
                        fields[field] = header(stamp=stamp(sec=step, nanosec=0), frame_id="")
                    elif not field.isupper() and field != "__msgtype__":
                        fields[field] = 0
                fields["step"] = step
                fields["current"] = 0.5 * step
                data = bytes(store.serialize_cdr(cls(**fields), name))
                writer.write(topic, data, step * 1000, step * 1000)
        bag = load_bag(path)
        plant = bag.topics["/tirebench/plant_state"]
        print(plant.fields["step"].tolist(), plant.fields["current"].tolist(), bag.verdict)
        print(sorted(m for m in sys.modules if m.split(".")[0] in ("rclpy", "tirebench_bringup")))
        """
    )
    result = subprocess.run(
        [sys.executable, "-c", script], capture_output=True, text=True, timeout=120
    )
    assert result.returncode == 0, result.stderr[-3000:]
    lines = result.stdout.splitlines()
    assert lines[-2] == "[0, 1, 2] [0.0, 0.5, 1.0] None"
    assert lines[-1] == "[]"


def test_a_bag_is_read_with_its_verdict_without_bringup(tmp_path):
    """The verdict record is the bag library's own format: decoded with tirebench_bringup absent,
    from the latest record and, when the bag was closed with one, from metadata.yaml."""
    script = _WITHOUT_ROS + textwrap.dedent(
        f"""
        import sys
        from tirebench_bag import VERDICT_RECORD, BagWriter, RunEvent, Verdict, load_bag

        recorded = Verdict(
            valid=False,
            events=(RunEvent("over_current_trip", 7, 2, value=0.95, limit=0.9),),
            invalidating=("over_current_trip",),
            steps=100,
            max_share=0.01,
            source="recorder",
        )
        final = Verdict(valid=True, events=(), invalidating=(), steps=100, max_share=0.01)
        for name, custom in (("records", {{}}), ("closed", final.to_custom_data())):
            path = {str(tmp_path)!r} + "/" + name
            with BagWriter(path, custom_data=custom) as writer:
                writer.add_file_metadata(VERDICT_RECORD, final.to_record())
                writer.add_file_metadata(VERDICT_RECORD, recorded.to_record())
            bag = load_bag(path)
            print(name, bag.verdict == (recorded if name == "records" else final))
        print(load_bag(path).verdict.summary_lines()[0])
        print(sorted(m for m in sys.modules if m.split(".")[0] in ("rclpy", "tirebench_bringup")))
        """
    )
    result = subprocess.run(
        [sys.executable, "-c", script], capture_output=True, text=True, timeout=120
    )
    assert result.returncode == 0, result.stderr[-3000:]
    assert result.stdout.splitlines()[-4:] == [
        "records True",
        "closed True",
        "run VALID: no fail-safe event",
        "[]",
    ]


SCHEMA = (
    "# A comment line\n"
    "uint8 MODE_A=1  # a constant: not serialized\n"
    "string NAME = 'x'\n"
    "Header header\n"
    "float64[3] triple  # fixed array\n"
    "int32[] counts\n"
    "int32[<=4] few\n"
    "string<=8 label\n"
    "Part part\n"
    "Part[2] pair\n"
    "bool ok\n" + "=" * 80 + "\n"
    "MSG: std_msgs/Header\n"
    "builtin_interfaces/Time stamp\n"
    "string frame_id\n" + "=" * 80 + "\n"
    "MSG: demo_msgs/Part\n"
    "byte[] blob\n"
    "char c\n"
)


def test_parse_schema_gives_the_fields_written_out_by_hand():
    definitions = parse_schema("demo_msgs/Thing", SCHEMA)
    assert definitions["demo_msgs/msg/Thing"] == MessageDefinition(
        "demo_msgs/msg/Thing",
        (
            MessageField("header", "std_msgs/msg/Header"),
            MessageField("triple", "float64", "fixed", 3),
            MessageField("counts", "int32", "sequence", 0),
            MessageField("few", "int32", "sequence", 4),
            MessageField("label", "string"),
            MessageField("part", "demo_msgs/msg/Part"),
            MessageField("pair", "demo_msgs/msg/Part", "fixed", 2),
            MessageField("ok", "bool"),
        ),
    )
    assert definitions["demo_msgs/msg/Part"].fields == (
        MessageField("blob", "byte", "sequence", 0),
        MessageField("c", "char"),
    )
    # Time is left out of the schema: the built-in definition stands in for it.
    assert [f.name for f in definitions["builtin_interfaces/msg/Time"].fields] == ["sec", "nanosec"]


@pytest.mark.parametrize(
    ("text", "wanted"),
    [
        ("float64 x\nNoSuch y\n", "demo_msgs/msg/NoSuch"),  # a type without a section
        ("float64 x\nfloat64\n", "section demo_msgs/msg/Thing is not .msg text"),  # no name
    ],
)
def test_parse_schema_says_what_is_wrong(text, wanted):
    with pytest.raises(ValueError, match=wanted):
        parse_schema("demo_msgs/msg/Thing", text)
