"""A profile fitted to user samples (time, value) from a CSV file (MODEL.md §4).

The samples are fitted by a quintic (degree-5) smoothing spline — FITPACK
through :func:`scipy.interpolate.make_splrep` — which is C⁴ with simple
knots, so the analytic derivatives to third order are continuous.  The
smoothing condition is Σ (g(t_i) − x_i)² ≤ m·ρ², ρ being the RMS residual
the fit may leave (``smoothing_rms``; 0 interpolates).

The file is validated row by row before fitting; every error names the line
of the file (1-based, as an editor shows it):

* two columns, time then value, optionally a header naming them
  (``time,speed``; any names starting with ``time`` and the value name);
  blank lines and lines starting with ``#`` are skipped;
* every entry a finite number (no NaN, no empty cell);
* times strictly increasing, without gaps: no step longer than
  ``max_time_step`` (default: 5 × the median step);
* values not below ``minimum_value`` (for speeds: v_min = 0.5 m/s).

The fitted spline is then checked between the samples as well, because a
spline can undershoot: it must stay above ``minimum_value`` too.

Times are kept as written; the profile is defined only between the first and
the last sample (a small tolerance at the ends absorbs step-grid rounding).
"""

from __future__ import annotations

import csv
import math
from collections.abc import Sequence
from pathlib import Path

import numpy as np
from numpy.typing import ArrayLike
from scipy.interpolate import BSpline, make_splrep

from .base import ProfileDerivatives, SmoothProfile, as_time_array

SPLINE_DEGREE = 5
#: RMS residual the smoothing spline may leave, in the value's unit.  0.01
#: m/s is an encoder-level speed noise: enough to damp the ringing a quintic
#: interpolant shows on hand-written samples, small against any maneuver.
DEFAULT_SMOOTHING_RMS = 0.01
#: A step longer than this many median steps is a gap in the data.
DEFAULT_GAP_FACTOR = 5.0
#: Evaluation this far outside the sample range [s] is clamped, not refused.
DOMAIN_TOLERANCE = 1e-9


class SampleFileError(ValueError):
    """A CSV profile file that cannot be used; the message names the line."""


def read_samples_csv(
    path: str | Path,
    value_name: str = "speed",
    minimum_value: float | None = None,
    max_time_step: float | None = None,
    value_unit: str = "m/s",
) -> tuple[np.ndarray, np.ndarray]:
    """Read and validate (time, value) samples; returns (times, values).

    Raises:
        SampleFileError: naming the file, the line and what is wrong.
    """
    path = Path(path)
    try:
        text = path.read_text(encoding="utf-8")
    except OSError as error:
        raise SampleFileError(f"{path}: cannot read the profile file ({error.strerror})") from error
    rows: list[tuple[int, list[str]]] = []
    for line_number, row in enumerate(csv.reader(text.splitlines()), start=1):
        cells = [cell.strip() for cell in row]
        if not any(cells) or cells[0].startswith("#"):
            continue
        rows.append((line_number, cells))
    if rows and not _is_number(rows[0][1][0]):
        line_number, header = rows.pop(0)
        names = [name.lower() for name in header]
        if (
            len(names) != 2
            or not names[0].startswith("time")
            or not names[1].startswith(value_name)
        ):
            raise SampleFileError(
                f"{path}, line {line_number}: header {header!r} must name two columns, "
                f"'time' then '{value_name}'"
            )
    times: list[float] = []
    values: list[float] = []
    lines: list[int] = []
    for line_number, cells in rows:
        where = f"{path}, line {line_number}"
        if len(cells) != 2:
            raise SampleFileError(
                f"{where}: expected 2 columns (time, {value_name}), found {len(cells)}: {cells!r}"
            )
        time = _finite_number(cells[0], f"{where}: time")
        value = _finite_number(cells[1], f"{where}: {value_name}")
        if times and not time > times[-1]:
            raise SampleFileError(
                f"{where}: time {time:g} s is not after the previous sample's {times[-1]:g} s "
                f"(line {lines[-1]}); times must increase strictly"
            )
        if minimum_value is not None and value < minimum_value:
            raise SampleFileError(
                f"{where}: {value_name} {value:g} {value_unit} is below the minimum "
                f"{minimum_value:g} {value_unit}"
            )
        times.append(time)
        values.append(value)
        lines.append(line_number)
    needed = SPLINE_DEGREE + 1
    if len(times) < needed:
        raise SampleFileError(
            f"{path}: {len(times)} samples; a quintic spline needs at least {needed}"
        )
    t = np.asarray(times)
    steps = np.diff(t)
    limit = DEFAULT_GAP_FACTOR * float(np.median(steps)) if max_time_step is None else max_time_step
    if not (math.isfinite(limit) and limit > 0.0):
        raise SampleFileError(f"{path}: max_time_step must be > 0 s, got {limit!r}")
    gaps = np.flatnonzero(steps > limit * (1.0 + 1e-12))
    if gaps.size:
        k = int(gaps[0])
        origin = (
            "given" if max_time_step is not None else f"{DEFAULT_GAP_FACTOR:g} × the median step"
        )
        raise SampleFileError(
            f"{path}, line {lines[k + 1]}: gap of {steps[k]:g} s after line {lines[k]} "
            f"(t = {t[k]:g} s) exceeds the largest allowed step {limit:g} s ({origin})"
        )
    return t, np.asarray(values)


def _is_number(cell: str) -> bool:
    try:
        float(cell)
    except ValueError:
        return False
    return True


def _finite_number(cell: str, what: str) -> float:
    if cell == "":
        raise SampleFileError(f"{what} is missing (empty cell)")
    try:
        number = float(cell)
    except ValueError:
        raise SampleFileError(f"{what} {cell!r} is not a number") from None
    if not math.isfinite(number):
        raise SampleFileError(f"{what} is {cell!r}; it must be a finite number")
    return number


class SmoothingSplineProfile(SmoothProfile):
    """Quintic smoothing spline through samples (times, values).

    Args:
        times: strictly increasing sample times [s] (≥ 6 samples).
        values: sample values.
        smoothing_rms: RMS residual ρ allowed to the fit (≥ 0, 0 interpolates).
        minimum_value: if given, the fitted curve must not dip below it
            anywhere between the first and last sample.
        source: where the samples came from (for messages).
    """

    kind = "csv"

    def __init__(
        self,
        times: Sequence[float] | np.ndarray,
        values: Sequence[float] | np.ndarray,
        smoothing_rms: float = DEFAULT_SMOOTHING_RMS,
        minimum_value: float | None = None,
        source: str = "samples",
        value_unit: str = "m/s",
    ) -> None:
        t = np.asarray(times, dtype=float)
        x = np.asarray(values, dtype=float)
        if t.ndim != 1 or t.shape != x.shape:
            raise ValueError(f"{source}: times and values must be 1-D of equal length")
        if t.size < SPLINE_DEGREE + 1:
            raise ValueError(f"{source}: a quintic spline needs at least 6 samples, got {t.size}")
        if not (np.all(np.isfinite(t)) and np.all(np.isfinite(x))):
            raise ValueError(f"{source}: times and values must be finite")
        if np.any(np.diff(t) <= 0.0):
            raise ValueError(f"{source}: times must increase strictly")
        if not (math.isfinite(smoothing_rms) and smoothing_rms >= 0.0):
            raise ValueError(f"{source}: smoothing_rms must be ≥ 0, got {smoothing_rms!r}")
        self.source = source
        self.smoothing_rms = float(smoothing_rms)
        self.sample_times = t
        self.sample_values = x
        spline = make_splrep(t, x, k=SPLINE_DEGREE, s=t.size * smoothing_rms**2)
        self._derivatives: tuple[BSpline, ...] = (
            spline,
            spline.derivative(1),
            spline.derivative(2),
            spline.derivative(3),
        )
        if minimum_value is not None:
            # 20 probes per sample interval resolve an undershoot of the
            # quintic between samples (its wiggles span a few intervals).
            probe = np.linspace(t[0], t[-1], 20 * (t.size - 1) + 1)
            fitted = spline(probe)
            low = int(np.argmin(fitted))
            if fitted[low] < minimum_value:
                raise ValueError(
                    f"{source}: the fitted spline dips to {fitted[low]:.4g} {value_unit} at "
                    f"t = {probe[low]:.4g} s, below the minimum {minimum_value:g} {value_unit}; "
                    "add samples there or increase smoothing_rms"
                )

    @classmethod
    def from_csv(
        cls,
        path: str | Path,
        value_name: str = "speed",
        smoothing_rms: float = DEFAULT_SMOOTHING_RMS,
        minimum_value: float | None = None,
        max_time_step: float | None = None,
        value_unit: str = "m/s",
    ) -> SmoothingSplineProfile:
        """Read ``path`` (validated as described in the module) and fit it."""
        times, values = read_samples_csv(path, value_name, minimum_value, max_time_step, value_unit)
        return cls(
            times, values, smoothing_rms, minimum_value, source=str(path), value_unit=value_unit
        )

    def time_domain(self) -> tuple[float, float]:
        return float(self.sample_times[0]), float(self.sample_times[-1])

    def evaluate(self, time: ArrayLike) -> ProfileDerivatives:
        t = as_time_array(time)
        start, end = self.time_domain()
        if t.size and (t.min() < start - DOMAIN_TOLERANCE or t.max() > end + DOMAIN_TOLERANCE):
            raise ValueError(
                f"{self.source}: the fitted profile is defined for t in [{start:g}, {end:g}] s, "
                f"asked for t in [{t.min():g}, {t.max():g}] s"
            )
        t = np.clip(t, start, end)
        value, first, second, third = (spline(t) for spline in self._derivatives)
        return ProfileDerivatives(value, first, second, third)

    def describe(self) -> str:
        start, end = self.time_domain()
        return (
            f"quintic smoothing spline through {self.sample_times.size} samples of "
            f"{self.source} (t = {start:g}…{end:g} s, RMS residual ≤ {self.smoothing_rms:g})"
        )
