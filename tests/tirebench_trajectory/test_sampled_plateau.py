"""A CSV profile with a plateau (issue 20): the default fit honours the samples.

The 13-row profile holds 5 m/s between t = 1.5 s and 3.5 s.  The quintic
smoothing spline dips below the plateau and starts with a non-zero
acceleration; the default fit (``fit: points``) must stay within 1 mm/s of
every sample, never leave the range of two neighbouring samples, and hold the
plateau within 1 mm/s between its samples — checked on a 0.1 ms grid against
the samples themselves, not against the code's own formulas.
"""

from __future__ import annotations

import warnings
from pathlib import Path

import numpy as np
import pytest

from tirebench_trajectory import check_cli
from tirebench_trajectory.maneuver_presets import ManeuverError, load_maneuver_set
from tirebench_trajectory.profiles import (
    SampledHermiteProfile,
    SampledProfileWarning,
    SmoothingSplineProfile,
)

ROWS = [
    (0.0, 4.0),
    (0.5, 4.0),
    (1.0, 4.5),
    (1.5, 5.0),
    (2.0, 5.0),
    (2.5, 5.0),
    (3.0, 5.0),
    (3.5, 5.0),
    (4.0, 5.5),
    (4.5, 6.0),
    (5.0, 6.0),
    (5.5, 6.0),
    (6.0, 6.0),
]
TOLERANCE = 1e-3  # [m/s]


@pytest.fixture
def maneuver_file(tmp_path: Path) -> Path:
    """A maneuver set with ``plateau`` (the default fit) and, in ``spline.yaml`` beside it,
    ``plateau_spline`` (the smoothing spline on request)."""
    (tmp_path / "plateau.csv").write_text(
        "time,speed\n" + "".join(f"{t},{v}\n" for t, v in ROWS), encoding="utf-8"
    )
    (tmp_path / "spline.yaml").write_text(
        "maneuvers:\n"
        "  plateau_spline:\n"
        "    duration: 6.0\n"
        "    speed: {type: csv, file: plateau.csv, fit: smoothing_spline}\n",
        encoding="utf-8",
    )
    path = tmp_path / "maneuvers.yaml"
    path.write_text(
        "maneuvers:\n  plateau:\n    duration: 6.0\n    speed: {type: csv, file: plateau.csv}\n",
        encoding="utf-8",
    )
    return path


def _profile(maneuver_file: Path, name: str):
    if name == "plateau_spline":
        maneuver_file = maneuver_file.with_name("spline.yaml")
    return load_maneuver_set(maneuver_file)[name].profile


def test_default_fit_honours_the_points(maneuver_file: Path) -> None:
    with warnings.catch_warnings():
        warnings.simplefilter("error", SampledProfileWarning)
        profile = _profile(maneuver_file, "plateau")
    assert isinstance(profile, SampledHermiteProfile)
    times = np.array([t for t, _ in ROWS])
    values = np.array([v for _, v in ROWS])
    assert np.max(np.abs(profile.evaluate(times).value - values)) <= TOLERANCE

    # never outside the range of the two samples around each time
    grid = np.linspace(times[0], times[-1], 60001)
    v = profile.evaluate(grid).value
    index = np.clip(np.searchsorted(times, grid, side="right") - 1, 0, len(times) - 2)
    low = np.minimum(values[index], values[index + 1])
    high = np.maximum(values[index], values[index + 1])
    assert np.all(v >= low - 1e-12) and np.all(v <= high + 1e-12)

    # the plateau held between its samples (1.5 s … 3.5 s), and the others
    for first, last, level in ((0.0, 0.5, 4.0), (1.5, 3.5, 5.0), (4.5, 6.0, 6.0)):
        held = (grid >= first) & (grid <= last)
        assert np.max(np.abs(v[held] - level)) <= TOLERANCE
    # it starts at rest on the first plateau: no spurious initial acceleration
    start = profile.evaluate(np.array([0.0]))
    assert abs(start.first[0]) < 1e-12 and abs(start.value[0] - 4.0) <= TOLERANCE
    # and rises monotonically through the straight run 0.5 → 1.5 s at its 1 m/s² slope
    run = profile.evaluate(np.array([1.0]))
    assert run.first[0] == pytest.approx(1.0, abs=1e-9)


def test_default_fit_is_smooth_to_third_order(maneuver_file: Path) -> None:
    """C³ (docs/model.md §4): value and three derivatives continuous at every sample, and the
    derivatives are those of the value (finite differences)."""
    profile = _profile(maneuver_file, "plateau")
    inner = profile.sample_times[1:-1]
    eps = 1e-9
    left = profile.evaluate(inner - eps)
    right = profile.evaluate(inner + eps)
    dense = profile.evaluate(np.linspace(0.0, 6.0, 6001))
    for name in ("value", "first", "second", "third"):
        peak = max(float(np.max(np.abs(getattr(dense, name)))), 1.0)
        jump = np.abs(getattr(left, name) - getattr(right, name))
        assert np.all(jump <= 1e-6 * peak), (name, jump)
    grid = np.linspace(0.2, 5.8, 2001)
    h = 1e-5
    d = profile.evaluate(grid)
    for lower, upper in (("value", "first"), ("first", "second"), ("second", "third")):
        difference = (
            getattr(profile.evaluate(grid + h), lower) - getattr(profile.evaluate(grid - h), lower)
        ) / (2 * h)
        scale = max(float(np.max(np.abs(getattr(d, upper)))), 1.0)
        np.testing.assert_allclose(difference, getattr(d, upper), atol=1e-4 * scale)


def test_monotone_between_samples_for_any_data() -> None:
    """Random data: every interval stays between its two samples (the slope limit)."""
    rng = np.random.default_rng(2)
    for _ in range(50):
        times = np.cumsum(rng.uniform(0.05, 1.0, 12))
        values = rng.uniform(1.0, 9.0, 12)
        values[4:7] = values[4]  # a plateau in the middle
        profile = SampledHermiteProfile(times, values)
        grid = np.linspace(times[0], times[-1], 20001)
        v = profile.evaluate(grid).value
        index = np.clip(np.searchsorted(times, grid, side="right") - 1, 0, times.size - 2)
        low = np.minimum(values[index], values[index + 1])
        high = np.maximum(values[index], values[index + 1])
        assert np.all(v >= low - 1e-9) and np.all(v <= high + 1e-9)
        np.testing.assert_allclose(profile.evaluate(times).value, values, atol=1e-12)


def test_smoothing_spline_on_request_warns_when_it_leaves_the_points(maneuver_file: Path) -> None:
    with pytest.warns(SampledProfileWarning, match="leaves sample .* more than the tolerance"):
        profile = _profile(maneuver_file, "plateau_spline")
    assert isinstance(profile, SmoothingSplineProfile)
    grid = np.linspace(1.5, 3.5, 2001)
    assert np.max(np.abs(profile.evaluate(grid).value - 5.0)) > TOLERANCE  # why it warns


def test_smoothing_rms_without_the_spline_is_refused(tmp_path: Path, maneuver_file: Path) -> None:
    path = tmp_path / "bad.yaml"
    path.write_text(
        "maneuvers:\n  bad:\n    duration: 6.0\n"
        "    speed: {type: csv, file: plateau.csv, fit: points, smoothing_rms: 0.01}\n",
        encoding="utf-8",
    )
    with pytest.raises(ManeuverError, match="smoothing_rms: only with fit: smoothing_spline"):
        load_maneuver_set(path)


def test_check_names_the_spline_leaving_its_samples_in_one_line(
    maneuver_file: Path, capsys
) -> None:
    spline_set = maneuver_file.with_name("spline.yaml")
    assert check_cli.main(["--maneuver-set", str(spline_set), "--list"]) == 0
    err = capsys.readouterr().err.splitlines()
    assert len(err) == 1 and err[0].startswith("warning: ") and "leaves sample 3" in err[0], err
