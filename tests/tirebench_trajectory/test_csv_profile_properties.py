"""Property tests of CSV profiles (Hypothesis, fixed seed; ``tools/property_soak.py`` runs more).

Whatever a CSV profile file holds, a maneuver set naming it gives a maneuver whose profile is
finite over its whole time domain, or one line (:class:`ManeuverError` or
:class:`SampleFileError`) naming the file: never another exception, never a numpy warning.  Both
fits are tried (``points``, the shape-preserving interpolant, and the smoothing spline).  The
inputs are mutations of a good file, files built from the values that once broke the reader (a
speed of 1e300 overflowed the spline: "Maximum allowed size exceeded"), and arbitrary bytes.
"""

from __future__ import annotations

import warnings
from pathlib import Path

import numpy as np
from hypothesis import example, given
from hypothesis import strategies as st
from property_settings import byte_edits, property_settings

from tirebench_trajectory.maneuver_presets import ManeuverError, load_maneuver_set
from tirebench_trajectory.profiles import SampleFileError

FIXED = property_settings(120)
GOOD = ("time,speed\n" + "".join(f"{k * 0.1:.1f},{4 + 0.1 * k:.2f}\n" for k in range(21))).encode()
NUMBERS = st.sampled_from(
    [
        "0", "0.1", "4", "4.5", "-1", "1e300", "-1e300", "1e-300", "1e6", "1000000.5", "nan",
        "inf", "-inf", "", "x", "0x10", "1_000", "4,5", '"4"', "1e999",
    ]
)  # fmt: skip
SET = """maneuvers:
  from_csv:
    duration: 1.0
    speed: {{type: csv, file: profile.csv, fit: {fit}}}
"""


@st.composite
def built_rows(draw: st.DrawFn) -> bytes:
    """Rows of increasing times (mostly) with awkward cells among them."""
    lines = ["time,speed"] if draw(st.booleans()) else []
    time = 0.0
    for _ in range(draw(st.integers(0, 30))):
        time += draw(st.sampled_from([0.1, 0.1, 0.1, 1e-9, 0.0, -0.1, 50.0]))
        cell = draw(st.one_of(NUMBERS, st.just(f"{4 + time:.3f}")))
        first = draw(st.one_of(st.just(f"{time:.10g}"), NUMBERS))
        lines.append(f"{first},{cell}")
    return ("\n".join(lines) + "\n").encode()


@FIXED
@given(
    st.one_of(byte_edits(GOOD), built_rows(), st.binary(max_size=200)),
    st.sampled_from(["points", "smoothing_spline"]),
)
@example(GOOD.replace(b"0.2,4.20", b"0.2,1e300"), "smoothing_spline")  # overflowed the spline
@example(GOOD.replace(b"0.2,4.20", b"0.2,1e300"), "points")
@example(b"\x89PNG\r\n\x1a\n\x00\xff", "points")  # a binary file
def test_any_csv_profile_gives_a_finite_profile_or_one_line(tmp_path: Path, data, fit):
    (tmp_path / "profile.csv").write_bytes(data)
    path = tmp_path / "maneuvers.yaml"
    path.write_text(SET.format(fit=fit))
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        try:
            maneuvers = load_maneuver_set(path)
        except (ManeuverError, SampleFileError) as error:
            text = str(error)
            assert text and "\n" not in text, repr(text)
            assert "profile.csv" in text or str(path) in text, text
            maneuvers = {}
        for maneuver in maneuvers.values():
            start, end = maneuver.profile.time_domain()
            values = maneuver.profile.evaluate(np.linspace(start, end, 101))
            for derivative in (values.value, values.first, values.second, values.third):
                assert np.all(np.isfinite(derivative)), (start, end, derivative)
    numeric = [w for w in caught if issubclass(w.category, RuntimeWarning)]
    assert not numeric, [str(w.message) for w in numeric]
