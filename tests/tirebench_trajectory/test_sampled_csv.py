"""CSV speed samples: row-naming validation and the fitted profile (docs/model.md §4)."""

from __future__ import annotations

import tracemalloc
from pathlib import Path

import numpy as np
import pytest

from tirebench_trajectory.profiles import SampleFileError, SmoothingSplineProfile, read_samples_csv

V_MIN = 0.5


def write(tmp_path: Path, text: str) -> Path:
    path = tmp_path / "speed.csv"
    path.write_text(text, encoding="utf-8")
    return path


def rows(times, speeds) -> str:
    return "".join(f"{t},{v}\n" for t, v in zip(times, speeds, strict=True))


GOOD_TIMES = np.arange(0.0, 2.01, 0.1)
GOOD_SPEEDS = 4.0 + GOOD_TIMES


def test_good_file_with_header_comments_and_blank_lines(tmp_path: Path) -> None:
    path = write(tmp_path, "# a ramp\ntime,speed\n\n" + rows(GOOD_TIMES, GOOD_SPEEDS))
    times, speeds = read_samples_csv(path, minimum_value=V_MIN)
    np.testing.assert_allclose(times, GOOD_TIMES)
    np.testing.assert_allclose(speeds, GOOD_SPEEDS)
    profile = SmoothingSplineProfile.from_csv(path, minimum_value=V_MIN, smoothing_rms=0.0)
    # A straight line is reproduced exactly by the quintic, slope and all.
    d = profile.evaluate(np.array([0.55, 1.37]))
    np.testing.assert_allclose(d.value, [4.55, 5.37], atol=1e-10)
    np.testing.assert_allclose(d.first, 1.0, atol=1e-8)
    assert profile.time_domain() == (0.0, pytest.approx(2.0))


@pytest.mark.parametrize(
    "body, line, message",
    [
        # Lines: 1 header, 2.. data.
        (
            "time,speed\n0,4\n0.1,4\n0.1,4\n0.3,4\n0.4,4\n0.5,4\n",
            4,
            "not after the previous sample's 0.1 s",
        ),
        (
            "time,speed\n0,4\n0.1,4\n0.05,4\n0.3,4\n0.4,4\n0.5,4\n",
            4,
            "times must increase strictly",
        ),
        ("time,speed\n0,4\n0.1,nan\n0.2,4\n0.3,4\n0.4,4\n0.5,4\n", 3, "speed is 'nan'"),
        ("time,speed\n0,4\n0.1,4\ninf,4\n0.3,4\n0.4,4\n0.5,4\n", 4, "time is 'inf'"),
        ("time,speed\n0,4\n0.1,\n0.2,4\n0.3,4\n0.4,4\n0.5,4\n", 3, "speed is missing"),
        ("time,speed\n0,4\n0.1,fast\n0.2,4\n0.3,4\n0.4,4\n0.5,4\n", 3, "'fast' is not a number"),
        (
            "time,speed\n0,4\n0.1,4\n0.2,0.3\n0.3,4\n0.4,4\n0.5,4\n",
            4,
            "speed 0.3 m/s is below the minimum 0.5",
        ),
        ("time,speed\n0,4\n0.1,4\n0.2,4,1\n0.3,4\n0.4,4\n0.5,4\n", 4, "expected 2 columns"),
        ("time,speed\n0,4\n0.1,4\n0.2,4\n2.0,4\n2.1,4\n2.2,4\n", 5, "gap of 1.8 s after line 4"),
        ("speed,time\n0,4\n0.1,4\n0.2,4\n0.3,4\n0.4,4\n0.5,4\n", 1, "header"),
        # A speed of 1e300 overflowed the spline ("Maximum allowed size exceeded").
        ("time,speed\n0,4\n0.1,4\n0.2,1e300\n0.3,4\n0.4,4\n0.5,4\n", 4, "within ±1e+06"),
    ],
)
def test_bad_rows_are_named(tmp_path: Path, body: str, line: int, message: str) -> None:
    path = write(tmp_path, body)
    with pytest.raises(SampleFileError) as caught:
        read_samples_csv(path, minimum_value=V_MIN)
    text = str(caught.value)
    assert f"line {line}" in text and message in text, text
    assert str(path) in text


def test_explicit_gap_limit(tmp_path: Path) -> None:
    path = write(tmp_path, rows([0, 0.1, 0.2, 0.5, 0.6, 0.7], [4] * 6))
    read_samples_csv(path, max_time_step=0.5)
    with pytest.raises(
        SampleFileError, match=r"line 4: gap of 0.3 s after line 3 .* step 0.2 s \(given\)"
    ):
        read_samples_csv(path, max_time_step=0.2)


def test_too_few_samples(tmp_path: Path) -> None:
    path = write(tmp_path, rows([0, 1, 2, 3, 4], [4] * 5))
    with pytest.raises(SampleFileError, match="5 samples; a quintic spline needs at least 6"):
        read_samples_csv(path)


def test_missing_file_is_named(tmp_path: Path) -> None:
    with pytest.raises(SampleFileError, match="cannot read the profile file"):
        read_samples_csv(tmp_path / "absent.csv")


def test_spline_undershoot_below_minimum_is_refused(tmp_path: Path) -> None:
    # A sharp drop to just above v_min: the interpolating quintic overshoots
    # below it between samples, which the row checks alone cannot see.
    times = np.arange(0.0, 1.51, 0.1)
    speeds = np.where(times < 0.75, 4.0, 0.55)
    path = write(tmp_path, rows(times, speeds))
    read_samples_csv(path, minimum_value=V_MIN)
    with pytest.raises(ValueError, match=r"fitted spline dips to .* below the minimum 0.5 m/s"):
        SmoothingSplineProfile.from_csv(path, minimum_value=V_MIN, smoothing_rms=0.0)


def test_a_file_of_more_samples_than_a_profile_holds_is_refused_before_parsing(
    tmp_path: Path, monkeypatch: pytest.MonkeyPatch
) -> None:
    from tirebench_trajectory.profiles import sampled

    monkeypatch.setattr(sampled, "MAX_SAMPLES", 50)
    path = write(tmp_path, "time,speed\n" + "".join(f"{k * 0.01},4\n" for k in range(51)))
    with pytest.raises(SampleFileError, match="52 lines; a profile holds at most 50 samples"):
        read_samples_csv(path)
    path = write(tmp_path, "time,speed\n" + "".join(f"{k * 0.01},4\n" for k in range(50)))
    assert read_samples_csv(path)[0].size == 50


def test_a_file_of_ten_million_rows_is_refused_by_its_line_count_in_little_memory(
    tmp_path: Path,
) -> None:
    """10⁷ rows (40 MB): refused for its length, not for an interval found after parsing them
    all (48 s), and counted on the bytes: decoding and splitting them first peaked at ~0.8 GB."""
    path = tmp_path / "long.csv"
    path.write_bytes(b"time,speed\n" + b"0,4\n" * 10_000_000)
    tracemalloc.start()
    try:
        with pytest.raises(
            SampleFileError, match="10000001 lines; a profile holds at most 1000000"
        ):
            read_samples_csv(path)
        _, peak = tracemalloc.get_traced_memory()
    finally:
        tracemalloc.stop()
    assert peak < 2 * path.stat().st_size, peak  # the bytes once, no line list


def test_a_binary_file_is_named_not_a_traceback(tmp_path: Path) -> None:
    path = tmp_path / "profile.csv"
    path.write_bytes(b"\x89PNG\r\n\x1a\n\x00\xff\xfe")
    with pytest.raises(SampleFileError, match="not a text \\(UTF-8\\) CSV file"):
        read_samples_csv(path)
