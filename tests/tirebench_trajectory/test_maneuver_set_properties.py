"""Property tests of the maneuver-set reader (Hypothesis, fixed seed).

Whatever a maneuver-set file holds, :func:`load_maneuver_set` gives the set or one
:class:`ManeuverError` line naming the file (a profile file's own error, :class:`SampleFileError`,
names that file): never another exception, never a traceback.  The inputs are mutations of the
shipped ``bench`` set and sets built from awkward values.
"""

from __future__ import annotations

from pathlib import Path

from hypothesis import given
from hypothesis import strategies as st
from property_settings import byte_edits, property_settings

from tirebench_trajectory.maneuver_presets import (
    ManeuverError,
    load_maneuver_set,
    maneuver_set_path,
)
from tirebench_trajectory.profiles import SampleFileError

BENCH = maneuver_set_path("bench").read_bytes()
FIXED = property_settings(120)
VALUES = st.sampled_from(
    [
        "1e308", "-1e308", "1e-300", ".nan", ".inf", "0", "-1", "10", "ramp", "csv", "[]",
        "{}", "~", "'x'", "&a [*a]", "{type: csv, file: /nonexistent.csv}",
        "{type: ramp, start: 4, end: 8, acceleration: 0}", "{type: constant, value: 1e300}",
    ]
)  # fmt: skip
KEYS = st.sampled_from(
    ["duration", "speed", "slip", "type", "value", "start_time", "description", "mode", "x"]
)


@st.composite
def built_set(draw: st.DrawFn) -> bytes:
    lines = ["maneuvers:", "  m:"]
    for _ in range(draw(st.integers(0, 6))):
        lines.append(f"    {draw(KEYS)}: {draw(VALUES)}")
    return ("\n".join(lines) + "\n").encode()


@FIXED
@given(st.one_of(byte_edits(BENCH), built_set(), st.binary(max_size=100)))
def test_any_maneuver_set_is_read_or_refused_in_one_line(tmp_path: Path, data):
    path = tmp_path / "maneuvers.yaml"
    path.write_bytes(data)
    try:
        load_maneuver_set(path)
    except (ManeuverError, SampleFileError) as error:
        text = str(error)
        assert text and "\n" not in text, repr(text)
        assert str(path) in text or ".csv" in text, text
