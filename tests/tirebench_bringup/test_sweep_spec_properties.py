"""Property tests of the sweep-spec reader (Hypothesis, fixed seed; ``tools/property_soak.py``
runs more with random seeds).

Whatever a spec file holds, :func:`load_spec` gives a spec or one :class:`SweepSpecError` line
naming the file: never another exception, never a traceback, never a run of more than the limit
(counted before the expansion).  The inputs are mutations of a valid 8-run spec (so most are
nearly valid, where the reader has the most to decide), specs built from awkward keys and
values, and arbitrary bytes; the cases that once broke it (a binary spec: UnicodeDecodeError; a
grid of 10⁶ combinations: minutes of silence) are explicit examples.
"""

from __future__ import annotations

from pathlib import Path

import yaml
from hypothesis import example, given
from hypothesis import strategies as st
from property_settings import byte_edits, property_settings
from sweep_support import grid_2x2x2, write_maneuvers

from tirebench_bringup.sweep.spec import SweepSpecError, load_spec

FIXED = property_settings(150)
#: Small, so that an example that is valid costs milliseconds; the default is tested on its own.
LIMIT = 16
VALID = yaml.safe_dump(grid_2x2x2(), sort_keys=False).encode()
MILLION = yaml.safe_dump(
    {
        "fixed": {"maneuver_set": "maneuvers.yaml", "maneuver": "short_ramp"},
        "grid": {f"gains.k{axis}": [1.0, 2.0, 3.0, 4.0] for axis in range(10)},
    }
).encode()
KEYS = st.sampled_from(
    [
        "name", "fixed", "grid", "runs", "metrics", "control_period", "max_share", "keep_series",
        "controller", "maneuver", "gains.slip_gain", "plant.over_current_limit",
        "params.roller_inertia", "plant_friction", "start", "x",
    ]
)  # fmt: skip
VALUES = st.sampled_from(
    [
        "1e308", ".nan", "-.inf", "0", "-1", "true", "~", "''", "[]", "{}", "[1, 1]", "[pi, pi]",
        "[backstepping, pi]", "{controller: pi}", "[{controller: pi}]", "&a [*a]", "*undefined",
        "!!binary aGk=", "maneuvers.yaml", "/nonexistent.yaml", "[steady, cold]", "short_ramp",
        "[slip_velocity_error_rms]", "0.001", "[0.62, 5.0]",
    ]
)  # fmt: skip


@st.composite
def built_spec(draw: st.DrawFn) -> bytes:
    """Top-level and nested keys with awkward values, two levels deep."""
    lines = []
    for _ in range(draw(st.integers(0, 6))):
        lines.append(f"{draw(KEYS)}: {draw(VALUES)}")
        for _ in range(draw(st.integers(0, 3))):
            lines.append(f"  {draw(KEYS)}: {draw(VALUES)}")
    return ("\n".join(lines) + "\n").encode()


@FIXED
@given(st.one_of(byte_edits(VALID), built_spec(), st.binary(max_size=200)))
@example(b"\x89PNG\r\n\x1a\n\x00\xff")  # raised UnicodeDecodeError
@example(MILLION)  # said nothing for minutes while it expanded
@example(VALID)
def test_any_spec_is_read_or_refused_in_one_line(tmp_path: Path, data):
    write_maneuvers(tmp_path)
    path = tmp_path / "sweep.yaml"
    path.write_bytes(data)
    counted: list[int] = []
    try:
        spec = load_spec(path, max_runs=LIMIT, announce=counted.append)
    except SweepSpecError as error:
        text = str(error)
        assert text and "\n" not in text, repr(text)
        assert str(path) in text, text
    else:
        assert 1 <= len(spec.runs) + spec.duplicates == counted[0] <= LIMIT, counted
