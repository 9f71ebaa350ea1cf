"""The measured μ of a run, and the same measurement applied to a model's μ.

A fit compares a model's friction coefficient with the measured one.  The
comparison is only fair if the model's μ(t) goes through the very operation
that made the measurement, so an :class:`FrictionObservation` carries both
the observed values and :meth:`FrictionObservation.observe`, which maps a
model's μ at the run's samples to numbers of the same kind.

Two ways to observe μ:

``recorded``
    The bag's μ: the simulated truth (``friction_source`` simulated) or a
    torque-sensor measurement (measured), taken as unbiased and without lag.
    A measured μ is smoothed like the roller estimate below (interval means,
    Hann window), and so is the model's: a dynamic LuGre model passes the
    noise of the recorded slip straight to its μ through σ1·dz/dt (σ1 = 4.9
    s/m times σ_s ≈ 12 mm/s of encoder noise is ≈ 0.06 in μ), which a fit
    would otherwise "remove" by shrinking σ1 — the errors-in-variables bias.
    The simulated truth is compared sample by sample (no noise, no window).

``roller``
    μ from the roller's momentum balance (docs/model.md §2, no brake torque),
    over each sample interval [t_k, t_{k+1}] of length h_k:

        μ_{k+½} = −[I2·(ω2_{k+1} − ω2_k)/h_k + ½(T_load(ω2_k) + T_load(ω2_{k+1}))] / (F_n·R2),

    which is exactly the interval mean of μ (up to the trapezoid rule on
    T_load), smoothed with a normalised Hann window of ``smoothing_samples``
    intervals (differentiating quantised encoder speeds needs it).  The
    model's μ is observed the same way: interval means ½(μ_k + μ_{k+1}),
    smoothed with the same window — so the smoothing distorts data and model
    alike and biases nothing; only frequencies above ≈ 1/(window) are lost.
    This is what the driver publishes as ``estimated`` μ, computed offline
    and without lag (the window is centred).  It needs the roller's
    calibration (I2, C_ax, B2): a wrong C_ax shows up as a bias ∝ v².

Observed values are kept every ``decimation`` samples (default: one window
apart for ``roller``, so that the smoothed noise of the kept values is
nearly independent; 10 ms for ``recorded``): the fits' residual vectors.

Each kept value also says whether it lies in a *transient*: within
``transient_hold`` [s] of a sample where the (smoothed) slip ratio changes
faster than ``transient_slip_ratio_rate`` [1/s] — slip steps and reversals, where a
dynamic model and a static map differ most — and whether it is
*quasi-static*: outside transients and with the slip ratio moving slower
than :data:`DEFAULT_MAX_SLIP_RATIO_RATE`.  Everything else is *dynamic*.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from numpy.typing import NDArray

from tirebench_model.parameters import BenchParameters
from tirebench_model.roller_load import roller_load_torque

from .run_data import RunRecord

FloatArray = NDArray[np.float64]

OBSERVATION_METHODS = ("auto", "recorded", "roller")
# : Default Hann window of the roller estimate [s]; 101 samples at 1 ms (docs/identification.md:
# noise vs bandwidth).
DEFAULT_SMOOTHING_TIME = 0.101
# : |dλ/dt| [1/s] above which the slip ratio is stepping (a sweep runs at ≈ 0.02 1/s, a 0.1 s step
# of 0.03 at 0.3).
DEFAULT_TRANSIENT_SLIP_RATIO_RATE = 0.1
DEFAULT_TRANSIENT_HOLD = 0.15
DEFAULT_RATE_SMOOTHING_TIME = 0.05
# : Above this slip-ratio rate [1/s] a sample is not quasi-static (the friction's lag shows:
# docs/model.md §3 models
#: relax over a few patch lengths, ≈ 30 ms at 8 m/s).
DEFAULT_MAX_SLIP_RATIO_RATE = 0.03


class ObservationError(ValueError):
    """μ cannot be observed as asked (no roller calibration, too short a run, ...)."""


def hann_kernel(samples: int) -> FloatArray:
    """A Hann window of odd length ``samples`` normalised to sum 1 (without its zero end points)."""
    if samples < 1 or samples % 2 == 0:
        raise ObservationError(
            f"smoothing window must be an odd number of samples >= 1, got {samples}"
        )
    if samples == 1:
        return np.ones(1)
    window = np.hanning(samples + 2)[1:-1]
    normalized: FloatArray = window / window.sum()
    return normalized


@dataclass(frozen=True)
class FrictionObservation:
    """The observed μ of one run (module docstring).

    The full observed series (one value per sample for ``recorded``, per
    window position for ``roller``) is kept in the ``series_*`` attributes;
    the fits' points are those at ``keep``.

    Attributes:
        run: the run observed.
        method: ``recorded`` or ``roller``.
        kernel: the smoothing window (``roller``) or None.
        series_values: observed μ.
        series_times: their times [s] (interval midpoints for ``roller``).
        series_slip_velocity, series_roller_speed, series_slip_ratio: the
            motion observed like μ (window-smoothed interval means for ``roller``).
        series_slip_rate: d/dt of the observed slip velocity [m/s²].
        series_slip_ratio_rate: d/dt of the observed slip ratio [1/s].
        series_transient: True within a transient (module docstring).
        keep: indices of the fit points in the series.
    """

    run: RunRecord
    method: str
    kernel: FloatArray | None
    series_values: FloatArray
    series_times: FloatArray
    series_slip_velocity: FloatArray
    series_roller_speed: FloatArray
    series_slip_ratio: FloatArray
    series_slip_rate: FloatArray
    series_slip_ratio_rate: FloatArray
    series_transient: NDArray[np.bool_]
    keep: NDArray[np.int64]

    def __len__(self) -> int:
        return int(self.keep.size)

    @property
    def values(self) -> FloatArray:
        return self.series_values[self.keep]

    @property
    def times(self) -> FloatArray:
        return self.series_times[self.keep]

    @property
    def slip_velocity(self) -> FloatArray:
        return self.series_slip_velocity[self.keep]

    @property
    def roller_speed(self) -> FloatArray:
        return self.series_roller_speed[self.keep]

    @property
    def slip_ratio(self) -> FloatArray:
        return self.series_slip_ratio[self.keep]

    @property
    def transient(self) -> NDArray[np.bool_]:
        return self.series_transient[self.keep]

    @property
    def series_quasi_static(self) -> NDArray[np.bool_]:
        """Outside transients and |dλ/dt| ≤ :data:`DEFAULT_MAX_SLIP_RATIO_RATE` (module
        docstring)."""
        return ~self.series_transient & (
            np.abs(self.series_slip_ratio_rate) <= DEFAULT_MAX_SLIP_RATIO_RATE
        )

    @property
    def quasi_static(self) -> NDArray[np.bool_]:
        return self.series_quasi_static[self.keep]

    def observe_series(self, samples: FloatArray) -> FloatArray:
        """The observation's linear operation on any per-sample signal of the run (full series)."""
        x = np.asarray(samples, dtype=float)
        if x.size != len(self.run):
            raise ValueError(f"signal has {x.size} samples, the run {len(self.run)}")
        return _operate(self.kernel, x)

    def observe(self, model_friction: FloatArray) -> FloatArray:
        """A model's μ at the run's samples, observed like the data, at the fit points."""
        return self.observe_series(model_friction)[self.keep]


def _operate(kernel: FloatArray | None, samples: FloatArray) -> FloatArray:
    if kernel is None:
        return np.asarray(samples, dtype=float)
    x = np.asarray(samples, dtype=float)
    return np.convolve(0.5 * (x[1:] + x[:-1]), kernel, mode="valid")


def _roller_interval_friction(run: RunRecord, params: BenchParameters) -> FloatArray:
    w2 = run.roller_speed
    load = roller_load_torque(params, w2)
    h = np.diff(run.time)
    normal = 0.5 * (run.normal_load[1:] + run.normal_load[:-1])
    if np.any(~(normal > 0.0)):
        raise ObservationError(
            f"run {run.name!r}: the normal load must be > 0 N at every sample to "
            "estimate μ from the roller"
        )
    return -(params.roller_inertia * np.diff(w2) / h + 0.5 * (load[1:] + load[:-1])) / (
        normal * params.roller_radius
    )


def _smoothed_rate(time: FloatArray, values: FloatArray, smoothing_time: float) -> FloatArray:
    """d/dt of ``values`` after a centred Hann window of ``smoothing_time`` (ends mirrored)."""
    period = float(np.median(np.diff(time)))
    width = int(round(smoothing_time / period))
    width = max(1, width + 1 - width % 2)
    if width > 1 and values.size > width:
        half = width // 2
        padded = np.concatenate(
            (
                2 * values[0] - values[half:0:-1],
                values,
                2 * values[-1] - values[-2 : -half - 2 : -1],
            )
        )
        values = np.convolve(padded, hann_kernel(width), mode="valid")
    return np.gradient(values, time)


def _transient_mask(
    time: FloatArray, rate: FloatArray, threshold: float, hold: float
) -> NDArray[np.bool_]:
    fast = np.abs(rate) > threshold
    if not np.any(fast):
        return fast
    # Mark every point within `hold` after a fast one (the friction's relaxation follows the slip's
    # change).
    last_fast = np.maximum.accumulate(np.where(fast, time, -np.inf))
    return (time - last_fast) <= hold


def observe_friction(
    run: RunRecord,
    method: str = "auto",
    *,
    roller: BenchParameters | None = None,
    smoothing_time: float | None = None,
    decimation: int | None = None,
    transient_slip_ratio_rate: float = DEFAULT_TRANSIENT_SLIP_RATIO_RATE,
    transient_hold: float = DEFAULT_TRANSIENT_HOLD,
    rate_smoothing_time: float = DEFAULT_RATE_SMOOTHING_TIME,
) -> FrictionObservation:
    """Observe μ of ``run`` (module docstring).

    Args:
        run: the run.
        method: ``recorded``, ``roller`` or ``auto`` (roller for an
            ``estimated`` friction source, else recorded).
        roller: the bench whose roller (I2, C_ax, B2, R2) converts ω2 to μ;
            default: the run's own parameter set.
        smoothing_time: the Hann window's length [s]; default
            :data:`DEFAULT_SMOOTHING_TIME`, none (0) for a simulated μ.
        decimation: keep every n-th observed value (default: module docstring).
        transient_slip_ratio_rate: |dλ/dt| [1/s] above which the slip ratio is changing fast.
        transient_hold: [s] after such a change that still counts as transient.
        rate_smoothing_time: Hann window [s] applied to the slip before it is
            differentiated for ``series_slip_rate`` (encoder noise would swamp
            a raw difference).

    Raises:
        ObservationError: unknown method, no roller calibration, or too short a run.
    """
    if method not in OBSERVATION_METHODS:
        raise ObservationError(
            f"observation method must be one of {OBSERVATION_METHODS}, got {method!r}"
        )
    if method == "auto":
        method = "roller" if run.friction_source == "estimated" else "recorded"
    if smoothing_time is None:
        smoothing_time = (
            0.0
            if (method == "recorded" and run.friction_source == "simulated")
            else DEFAULT_SMOOTHING_TIME
        )
    if not (np.isfinite(smoothing_time) and smoothing_time >= 0.0):
        raise ObservationError(
            f"smoothing_time must be a finite number >= 0 s, got {smoothing_time!r}"
        )
    kernel = None
    if smoothing_time > 0.0:
        width = int(round(smoothing_time / run.sample_period))
        width += 1 - width % 2
        kernel = hann_kernel(max(1, width))
        if len(run) < kernel.size + 3:
            raise ObservationError(
                f"run {run.name!r} is shorter than the smoothing window ({kernel.size} samples)"
            )
    if method == "roller":
        params = roller or run.parameters
        if params is None:
            raise ObservationError(
                f"run {run.name!r}: μ from the roller needs the roller's calibration "
                "(I2, C_ax, B2): give a parameter file (e.g. from 'tirebench calibrate')"
            )
        if kernel is None:
            kernel = hann_kernel(1)
        values = np.convolve(_roller_interval_friction(run, params), kernel, mode="valid")
    else:
        values = _operate(kernel, run.friction_coefficient)
    default_step = (
        kernel.size
        if kernel is not None and kernel.size > 1
        else max(1, int(round(0.01 / run.sample_period)))
    )
    step = default_step if decimation is None else int(decimation)
    if step < 1:
        raise ObservationError(f"decimation must be >= 1, got {decimation!r}")
    if not np.all(np.isfinite(values)):
        raise ObservationError(f"run {run.name!r}: the observed μ has non-finite values")
    times = _operate(kernel, run.time)
    slip = _operate(kernel, run.slip_velocity)
    slip_rate = _smoothed_rate(times, slip, rate_smoothing_time)
    ratio = _operate(kernel, run.slip_ratio)
    ratio_rate = _smoothed_rate(times, ratio, rate_smoothing_time)
    return FrictionObservation(
        run=run,
        method=method,
        kernel=kernel,
        series_values=values,
        series_times=times,
        series_slip_velocity=slip,
        series_roller_speed=_operate(kernel, run.roller_speed),
        series_slip_ratio=ratio,
        series_slip_rate=slip_rate,
        series_slip_ratio_rate=ratio_rate,
        series_transient=_transient_mask(
            times, ratio_rate, transient_slip_ratio_rate, transient_hold
        ),
        keep=np.arange(0, values.size, step),
    )


def noise_level(observation: FrictionObservation, chunk_time: float = 0.05) -> float:
    """σ of the observed μ outside transients: scatter about a parabola over consecutive chunks.

    The chunks last ``chunk_time`` or three smoothing windows, whichever is
    longer (the smoothed noise is correlated over a window; within a shorter
    chunk it would pass for signal).  A model-free estimate (the friction
    curve is smooth on that scale) used to put runs with different noise on
    one footing in a fit; the fit's own residual variance then sets the
    absolute scale (:mod:`.least_squares`).
    """
    times = observation.series_times
    values = observation.series_values
    quiet = ~observation.series_transient
    if observation.kernel is not None:
        chunk_time = max(chunk_time, 3.0 * observation.kernel.size * observation.run.sample_period)
    chunk = np.floor((times - times[0]) / chunk_time).astype(np.int64)
    squares, dof = 0.0, 0
    for label in np.unique(chunk[quiet]):
        members = np.flatnonzero(quiet & (chunk == label))
        if members.size < 6 or np.any(np.diff(members) != 1):
            continue
        t = times[members] - times[members].mean()
        residual = values[members] - np.polyval(np.polyfit(t, values[members], 2), t)
        squares += float(residual @ residual)
        dof += members.size - 3
    if dof <= 0:
        raise ObservationError(
            f"run {observation.run.name!r}: no quiet stretch of {chunk_time:g} s to estimate "
            "the measurement noise from"
        )
    return float(np.sqrt(squares / dof))
