"""Property tests of the parameter-file reader and ``--set`` parsing (Hypothesis, fixed seed).

Whatever bytes a parameter file holds and whatever text a ``--set`` gives, the reader ends in a
result or in one :class:`ParameterFileError` line naming the source; the bench loader in a
result or one :class:`ParameterError` line: never another exception, never a traceback.  The
inputs are mutations of the shipped ``bench`` set (so most of them are nearly valid, where the
reader has the most to decide) and YAML built from the constructs that broke it before
(aliases, duplicate keys, nesting, numbers at the ends of their range).
"""

from __future__ import annotations

from pathlib import Path

import pytest
from hypothesis import given
from hypothesis import strategies as st
from property_settings import byte_edits, property_settings

from tirebench_model.parameters import ParameterError, load_parameter_set, parameter_set_path
from tirebench_params.parameter_file import (
    ParameterFileError,
    parse_assignment,
    read_parameter_data,
)

BENCH = parameter_set_path("bench").read_bytes()
#: The same examples every run (CI); tools/property_soak.py runs more with random seeds.
FIXED = property_settings(150)

SCALARS = st.sampled_from(
    [
        "1e308", "-1e308", "1e-300", "1e999", ".nan", "-.inf", "0x7fffffffffffffff",
        "0x8000000000000000", "true", "~", "''", '"x"', "[]", "[1, a]", "[1, 2.0]", "{a: 1}",
        "&a [*a]", "*undefined", "!!binary aGk=", "!custom x", "0", "-0.0", "12_000",
    ]
)  # fmt: skip
KEYS = st.sampled_from(
    ["roller_inertia", "armature_inductance", "supply_voltage", "name", "friction.model", "x"]
)


@st.composite
def built_file(draw: st.DrawFn) -> bytes:
    """A parameter file from keys and awkward values, nested and repeated at random."""
    lines = ["/**:", "  ros__parameters:"]
    for _ in range(draw(st.integers(0, 8))):
        indent = "    " * draw(st.integers(1, 3))
        lines.append(f"{indent}{draw(KEYS)}: {draw(SCALARS)}")
    return ("\n".join(lines) + "\n").encode()


def _one_line(error: Exception) -> str:
    text = str(error)
    assert text and "\n" not in text, repr(text)
    return text


@FIXED
@given(st.one_of(byte_edits(BENCH), built_file(), st.binary(max_size=200)))
def test_any_file_is_read_or_refused_in_one_line(data):
    try:
        read_parameter_data(data, "fuzz.yaml")
    except ParameterFileError as error:
        assert "fuzz.yaml" in _one_line(error)


@FIXED
@given(st.one_of(byte_edits(BENCH), built_file()))
def test_the_bench_loader_gives_a_set_or_one_line(tmp_path: Path, data):
    path = tmp_path / "fuzz.yaml"
    path.write_bytes(data)
    try:
        load_parameter_set(path)
    except ParameterError as error:
        assert str(path) in _one_line(error)


@FIXED
@given(st.one_of(st.text(max_size=60), st.builds(lambda k, v: f"{k}:={v}", KEYS, SCALARS)))
def test_any_set_assignment_is_parsed_or_refused_in_one_line(text):
    try:
        name, _value = parse_assignment(text)
    except ParameterFileError as error:
        _one_line(error)
    else:
        assert name and text.startswith(name + ":=")


@pytest.mark.parametrize("text", ["a:=&x [*x]", "a:=*nothing", "a:={b: 1}", "a:="])
def test_the_set_cases_that_once_broke_are_refused(text):
    with pytest.raises(ParameterFileError):
        parse_assignment(text)
