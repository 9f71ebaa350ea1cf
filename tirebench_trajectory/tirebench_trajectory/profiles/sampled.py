"""Profiles through user samples (time, value) from a CSV file (docs/model.md §4).

By default (:class:`SampledHermiteProfile`) the samples are **honoured**: the
profile interpolates them with a shape-preserving piecewise degree-7 Hermite
curve — on each interval the septic with the samples' values, a slope m_k at
each sample and zero second and third derivatives there.  That is PCHIP's
idea (Fritsch–Carlson/Butland slopes: m_k = 0 where the data turn or stay
flat, a weighted harmonic mean of the neighbouring secants elsewhere) raised
from C¹ to C³, which docs/model.md §4 needs (the controller uses v⃛_d; scipy's
PCHIP is only C¹).  The slopes are limited to 35/19 of each neighbouring
secant, the bound below which a septic Hermite interval with zero second and
third derivatives at both ends is monotone (computed over the corners of the
slope box, where p' is smallest, since p' is linear in both slopes), so on
every interval the curve stays between its two samples: it passes through
every sample exactly, never overshoots a neighbouring sample, holds a plateau
exactly (both slopes 0: the interval is constant) and reproduces a straight
run exactly.  It starts and ends with zero slope (a steady start).  The price
of x'' = 0 at every sample: on densely sampled curved data the acceleration
is pulled to 0 at each sample; smooth such data with the spline.

On request (``fit: smoothing_spline``) the samples are fitted by a quintic
(degree-5) smoothing spline — FITPACK through
:func:`scipy.interpolate.make_splrep` — which is C⁴ with simple knots.  The
smoothing condition is Σ (g(t_i) − x_i)² ≤ m·ρ², ρ being the RMS residual the
fit may leave (``smoothing_rms``; 0 interpolates).  A spline does not keep
plateaus (it rings and dips on them); when it leaves a sample by more than
``point_tolerance`` it warns (:class:`SampledProfileWarning`), naming the worst
sample.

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
import warnings
from collections.abc import Sequence
from pathlib import Path
from typing import NoReturn

import numpy as np
from numpy.typing import ArrayLike
from scipy.interpolate import BSpline, make_splrep

from .base import ProfileDerivatives, SmoothProfile, as_time_array

SPLINE_DEGREE = 5
#: Default distance the profile may keep from each sample, in the value's unit (1 mm/s).
DEFAULT_POINT_TOLERANCE = 1e-3
#: Largest slope, in units of a neighbouring secant, that keeps a septic Hermite interval with
#: zero second and third derivatives at its ends monotone (module docstring).
MONOTONE_SLOPE_LIMIT = 35.0 / 19.0
#: The septic Hermite basis on u ∈ [0, 1]: row j holds the coefficients of u^j in terms of the
#: end conditions (columns: p(0), p'(0), p''(0), p'''(0), p(1), p'(1), p''(1), p'''(1)).
_HERMITE7 = np.array(
    [
        [1, 0, 0, 0, 0, 0, 0, 0],
        [0, 1, 0, 0, 0, 0, 0, 0],
        [0, 0, 0.5, 0, 0, 0, 0, 0],
        [0, 0, 0, 1 / 6, 0, 0, 0, 0],
        [-35, -20, -5, -2 / 3, 35, -15, 2.5, -1 / 6],
        [84, 45, 10, 1, -84, 39, -7, 0.5],
        [-70, -36, -7.5, -2 / 3, 70, -34, 6.5, -0.5],
        [20, 10, 2, 1 / 6, -20, 10, -2, 1 / 6],
    ]
)
#: How a CSV profile is built from its samples (module docstring).
FITS = ("points", "smoothing_spline")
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


#: The most samples a profile file may hold: 1 000 s at 1 kHz.  Larger files are refused before
#: they are parsed (10⁷ rows took 48 s to read).
MAX_SAMPLES = 1_000_000
#: The largest |time| [s] or |value| a sample may have: far beyond any bench, and far enough
#: below float overflow that the spline through the samples stays finite.
MAX_MAGNITUDE = 1e6


def read_samples_csv(
    path: str | Path,
    value_name: str = "speed",
    minimum_value: float | None = None,
    max_time_step: float | None = None,
    value_unit: str = "m/s",
    minimum_samples: int | None = None,
) -> tuple[np.ndarray, np.ndarray]:
    """Read and validate (time, value) samples; returns (times, values).

    ``minimum_samples``: how many the file must hold (default: the quintic spline's 6).

    Raises:
        SampleFileError: naming the file, the line and what is wrong.
    """
    path = Path(path)
    rows: list[tuple[int, list[str]]] = []
    for line_number, row in enumerate(csv.reader(_text_lines(path)), start=1):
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
        if abs(time) > MAX_MAGNITUDE or abs(value) > MAX_MAGNITUDE:
            raise SampleFileError(
                f"{where}: time {time:g} s, {value_name} {value:g} {value_unit}: each must be "
                f"within ±{MAX_MAGNITUDE:g} (no bench runs that long or that fast)"
            )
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
    needed = SPLINE_DEGREE + 1 if minimum_samples is None else minimum_samples
    if len(times) < needed:
        raise SampleFileError(
            f"{path}: {len(times)} samples; "
            + (
                f"a quintic spline needs at least {needed}"
                if minimum_samples is None
                else f"the profile needs at least {needed}"
            )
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


def _text_lines(path: Path) -> list[str]:
    """The file's lines; a file that cannot be read, is not text or holds more lines than a
    profile may is refused before any is parsed (counted on the bytes: decoding and splitting
    10⁷ lines would take ~0.8 GB)."""
    try:
        data = path.read_bytes()
    except OSError as error:
        raise SampleFileError(f"{path}: cannot read the profile file ({error.strerror})") from error
    newlines = data.count(b"\n")
    if newlines > MAX_SAMPLES + 1:  # + its header
        _refuse_length(path, newlines + (not data.endswith(b"\n")))
    try:
        text = data.decode("utf-8")
    except UnicodeDecodeError as error:
        raise SampleFileError(
            f"{path}: not a text (UTF-8) CSV file ({error.reason} at byte {error.start})"
        ) from None
    lines = text.splitlines()  # also splits on \r and the other line ends
    if len(lines) > MAX_SAMPLES + 1:
        _refuse_length(path, len(lines))
    return lines


def _refuse_length(path: Path, lines: int) -> NoReturn:
    raise SampleFileError(
        f"{path}: {lines} lines; a profile holds at most {MAX_SAMPLES} samples "
        "(resample it: the spline needs no more than the control period's grid)"
    )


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


class SampledProfileWarning(UserWarning):
    """A CSV profile leaves its samples by more than the tolerance."""


def monotone_slopes(times: np.ndarray, values: np.ndarray) -> np.ndarray:
    """m_k at each sample (module docstring): 0 at the ends, where the secants change sign or
    one is 0; else the Fritsch–Butland weighted harmonic mean of the two secants, limited to
    :data:`MONOTONE_SLOPE_LIMIT` times the smaller one."""
    h = np.diff(times)
    secant = np.diff(values) / h
    slopes = np.zeros_like(values)
    left, right = secant[:-1], secant[1:]
    h1, h2 = h[:-1], h[1:]
    same = left * right > 0.0
    with np.errstate(divide="ignore", invalid="ignore"):
        mean = 3.0 * (h1 + h2) / ((2.0 * h2 + h1) / left + (h2 + 2.0 * h1) / right)
    limit = MONOTONE_SLOPE_LIMIT * np.minimum(np.abs(left), np.abs(right))
    slopes[1:-1] = np.where(same, np.sign(left) * np.minimum(np.abs(mean), limit), 0.0)
    return slopes


#: d^n/du^n of Σ c_j u^j = Σ c_j · j!/(j−n)! · u^(j−n): the factors, (order, j).
_FALLING = np.array([[math.perm(j, n) for j in range(8)] for n in range(4)], dtype=float)


class SampledHermiteProfile(SmoothProfile):
    """The shape-preserving C³ interpolant of the samples (module docstring).

    Args:
        times: strictly increasing sample times [s] (≥ 2 samples).
        values: sample values.
        minimum_value: if given, no sample may be below it (the curve never goes below
            the smaller of two neighbouring samples).
        source: where the samples came from (for messages).
    """

    kind = "csv"

    def __init__(
        self,
        times: Sequence[float] | np.ndarray,
        values: Sequence[float] | np.ndarray,
        minimum_value: float | None = None,
        source: str = "samples",
        value_unit: str = "m/s",
    ) -> None:
        t = np.asarray(times, dtype=float)
        x = np.asarray(values, dtype=float)
        if t.ndim != 1 or t.shape != x.shape:
            raise ValueError(f"{source}: times and values must be 1-D of equal length")
        if t.size < 2:
            raise ValueError(f"{source}: the profile needs at least 2 samples, got {t.size}")
        if not (np.all(np.isfinite(t)) and np.all(np.isfinite(x))):
            raise ValueError(f"{source}: times and values must be finite")
        if np.any(np.diff(t) <= 0.0):
            raise ValueError(f"{source}: times must increase strictly")
        if minimum_value is not None and float(x.min()) < minimum_value:
            k = int(np.argmin(x))
            raise ValueError(
                f"{source}: sample {k} ({x[k]:g} {value_unit} at t = {t[k]:g} s) is below the "
                f"minimum {minimum_value:g} {value_unit}"
            )
        self.source = source
        self.value_unit = value_unit
        self.sample_times = t
        self.sample_values = x
        #: m_k, the slope at each sample [value unit/s].
        self.slopes = monotone_slopes(t, x)
        h = np.diff(t)
        zeros = np.zeros_like(h)
        # Each interval's end conditions in u = (t − t_k)/h_k (a slope in u is m·h).
        conditions = np.stack(
            [x[:-1], self.slopes[:-1] * h, zeros, zeros, x[1:], self.slopes[1:] * h, zeros, zeros],
            axis=-1,
        )
        #: Coefficients of u⁰ … u⁷ on each interval, shape (intervals, 8).
        self.coefficients = conditions @ _HERMITE7.T

    def evaluate(self, time: ArrayLike) -> ProfileDerivatives:
        t = as_time_array(time)
        start, end = self.time_domain()
        if t.size and (t.min() < start - DOMAIN_TOLERANCE or t.max() > end + DOMAIN_TOLERANCE):
            raise ValueError(
                f"{self.source}: the profile is defined for t in [{start:g}, {end:g}] s, "
                f"asked for t in [{t.min():g}, {t.max():g}] s"
            )
        t = np.clip(t, start, end)
        last = self.coefficients.shape[0] - 1
        k = np.clip(np.searchsorted(self.sample_times, t, side="right") - 1, 0, last)
        h = self.sample_times[k + 1] - self.sample_times[k]
        u = (t - self.sample_times[k]) / h
        c = self.coefficients[k]
        powers = u[..., np.newaxis] ** np.arange(8)
        derivatives = []
        for order in range(4):
            # Σ_j c_j · j!/(j−n)! · u^(j−n), divided by h^n for d/dt.
            weighted = (c * _FALLING[order])[..., order:]
            derivatives.append(np.sum(weighted * powers[..., : 8 - order], axis=-1) / h**order)
        return ProfileDerivatives(*derivatives)

    def time_domain(self) -> tuple[float, float]:
        return float(self.sample_times[0]), float(self.sample_times[-1])

    def describe(self) -> str:
        start, end = self.time_domain()
        return (
            f"shape-preserving C³ interpolant (piecewise septic Hermite) through the "
            f"{self.sample_times.size} samples of {self.source} (t = {start:g}…{end:g} s)"
        )


class SmoothingSplineProfile(SmoothProfile):
    """Quintic smoothing spline through samples (times, values).

    Args:
        times: strictly increasing sample times [s] (≥ 6 samples).
        values: sample values.
        smoothing_rms: RMS residual ρ allowed to the fit (≥ 0, 0 interpolates).
        minimum_value: if given, the fitted curve must not dip below it
            anywhere between the first and last sample.
        source: where the samples came from (for messages).
        point_tolerance: a fit that leaves a sample by more than this warns
            (:class:`SampledProfileWarning`).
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
        point_tolerance: float = DEFAULT_POINT_TOLERANCE,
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
        errors = np.abs(spline(t) - x)
        worst = int(np.argmax(errors))
        if errors[worst] > point_tolerance:
            warnings.warn(
                f"{source}: the smoothing spline leaves sample {worst} (t = {t[worst]:g} s, "
                f"{x[worst]:g} {value_unit}) by {errors[worst]:.3g} {value_unit}, more than the "
                f"tolerance {point_tolerance:g} {value_unit}; the default fit (fit: points) "
                "interpolates the samples",
                SampledProfileWarning,
                stacklevel=2,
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
