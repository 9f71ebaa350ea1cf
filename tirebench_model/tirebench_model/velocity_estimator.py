"""Encoder counts → angular speed (and acceleration), and the slip resolution that gives.

An encoder reports an integer count c_k = ⌊θ_k·N/(2π)⌋ at each sample k
(N counts per revolution after quadrature decoding, period T).  Speeds
come from differences of counts, so quantisation sets the noise floor.  The
model used here: the quantisation error e_k = θ_k − c_k·2π/N is white
noise, uniform over one count, σ_θ² = (2π/N)²/12 (plus any angle noise of
the sensor).  It holds on average over speeds (where the count per sample
sweeps whole counts) and at every speed with speed ripple or angle noise
of ≥ ⅓ count; at one perfectly steady speed the real error is a periodic
sequence and the true noise is between ≈ 0.5× and ≈ 2.6× the prediction
(docs/hardware_protocol.md §7, measured by the tests).

Two estimators, both linear in the counts, so their speed-noise standard
deviation is σ_ω = G·σ_θ with a noise gain G [1/s] that is computed, not
measured (:attr:`VelocityEstimator.noise_gain`):

``difference``
    ω_k = (c_k − c_{k−n})·2π/(N·n·T): the mean speed over the last n
    periods.  G = √2/(n·T); it lags a ramp by n·T/2.
``kalman`` (default)
    The steady-state Kalman filter of a constant-acceleration model
    (state: angle, speed, acceleration; white jerk of spectral density S;
    measurement noise the quantisation variance R = 1/12 count²).  The
    user gives the filter's bandwidth ω_b [rad/s] instead of S:
    S = ω_b⁶·R·T, the relation for which the continuous-time filter's
    poles are a third-order Butterworth pattern of radius ω_b
    (integrator chain of order 3, q/r = ω_b⁶).  The gain solves the
    discrete algebraic Riccati equation (``scipy.linalg.solve_discrete_are``);
    G follows from the discrete Lyapunov equation of the error dynamics
    e_k = (I − K·H)·F·e_{k−1} + K·v_k (``solve_discrete_lyapunov``).  A
    constant acceleration is tracked without bias.

Slip resolution (docs/hardware_protocol.md): s = R2·ω2 − R1·ω1 with the two
encoders' errors independent, so

    σ_s = √((R1·G1·σ_θ1)² + (R2·G2·σ_θ2)²)                          [m/s]

(:func:`slip_noise`); the single-period difference quantum
Δs = 2π·(R1/N1 + R2/N2)/T (:func:`single_period_slip_quantum`) is the
resolution of the rawest estimate.
"""

from __future__ import annotations

import abc
import math
from collections import deque
from dataclasses import dataclass

import numpy as np
from scipy import linalg

from tirebench_model.parameters import BenchParameters

from .counters import counter_delta

VELOCITY_ESTIMATORS = ("kalman", "difference")
#: Rebase the Kalman filter's position when it exceeds this many counts (float64 precision).
_REBASE_COUNTS = 1 << 30


def quantisation_angle_noise(counts_per_revolution: int, angle_noise: float = 0.0) -> float:
    """σ_θ [rad]: one count's uniform quantisation error, plus independent angle noise [rad RMS]."""
    _check_resolution(counts_per_revolution)
    if not (math.isfinite(angle_noise) and angle_noise >= 0.0):
        raise ValueError(f"angle_noise must be a finite number >= 0 rad, got {angle_noise!r}")
    quantum = 2.0 * math.pi / counts_per_revolution
    return math.sqrt(quantum**2 / 12.0 + angle_noise**2)


def _check_resolution(counts_per_revolution: int) -> None:
    if (
        isinstance(counts_per_revolution, bool)
        or not isinstance(counts_per_revolution, (int, np.integer))
        or not 1 <= counts_per_revolution <= 1 << 31
    ):
        raise ValueError(
            f"counts_per_revolution must be an integer in [1, 2^31], got {counts_per_revolution!r}"
        )


def _check_period(period: float) -> None:
    if not (math.isfinite(period) and 1e-6 <= period <= 1.0):
        raise ValueError(f"period must be in [1e-6, 1] s, got {period!r}")


class VelocityEstimator(abc.ABC):
    """Speed and acceleration of one shaft from its encoder counts.

    Feed the raw (mod 2³²) count of every sample with :meth:`update`; lost
    samples are allowed (``samples`` > 1 bridges them).
    """

    def __init__(self, counts_per_revolution: int, period: float) -> None:
        _check_resolution(counts_per_revolution)
        _check_period(period)
        self.counts_per_revolution = int(counts_per_revolution)
        self.period = float(period)
        self._radians_per_count = 2.0 * math.pi / self.counts_per_revolution
        self._last_raw: int | None = None
        self._total = 0  # unwrapped count

    @property
    def initialised(self) -> bool:
        return self._last_raw is not None

    @property
    def last_count(self) -> int | None:
        """The raw count of the last sample taken (None before the first)."""
        return self._last_raw

    def reset(self, raw_count: int, speed: float | None = None) -> None:
        """Start over at this count, moving at ``speed`` [rad/s] with zero acceleration.

        ``speed=None``: unknown; the next count sets it from the difference
        (within one count per period of the truth) before filtering starts.
        """
        self._last_raw = int(raw_count)
        self._total = 0
        self._speed_known = speed is not None
        self._restart((speed or 0.0) / self._radians_per_count, 0)

    def update(self, raw_count: int, samples: int = 1) -> float:
        """Take the count of the sample ``samples`` periods after the previous one; returns ω
        [rad/s]."""
        if samples < 1:
            raise ValueError(f"samples since the previous count must be >= 1, got {samples!r}")
        if self._last_raw is None:
            self.reset(raw_count)
            return self.speed
        previous = self._total
        self._total += counter_delta(int(raw_count), self._last_raw)
        self._last_raw = int(raw_count)
        if not self._speed_known:
            self._restart((self._total - previous) / (samples * self.period), self._total)
            self._speed_known = True
        else:
            self._advance(self._total, samples)
        return self.speed

    @property
    def speed(self) -> float:
        """ω [rad/s]."""
        return self._speed_counts() * self._radians_per_count

    @property
    def acceleration(self) -> float:
        """dω/dt [rad/s²]."""
        return self._acceleration_counts() * self._radians_per_count

    @property
    @abc.abstractmethod
    def noise_gain(self) -> float:
        """G [1/s]: σ_ω / σ_θ for white angle noise (see module docstring)."""

    @abc.abstractmethod
    def _restart(self, speed_counts: float, total: int) -> None: ...

    @abc.abstractmethod
    def _advance(self, total: int, samples: int) -> None: ...

    @abc.abstractmethod
    def _speed_counts(self) -> float: ...

    @abc.abstractmethod
    def _acceleration_counts(self) -> float: ...


class FiniteDifferenceEstimator(VelocityEstimator):
    """ω_k = (c_k − c_{k−n})·2π/(N·n·T); acceleration from two such differences.

    Args:
        window: n, periods the difference spans (≥ 1).
    """

    def __init__(self, counts_per_revolution: int, period: float, window: int = 8) -> None:
        super().__init__(counts_per_revolution, period)
        if (
            isinstance(window, bool)
            or not isinstance(window, (int, np.integer))
            or not 1 <= window <= 100_000
        ):
            raise ValueError(
                f"difference window must be an integer in [1, 100000] periods, got {window!r}"
            )
        self.window = int(window)
        self._history: deque[tuple[int, float]] = deque()  # (sample index, unwrapped count)
        self._index = 0
        self._speed = 0.0
        self._acceleration = 0.0

    @property
    def noise_gain(self) -> float:
        return math.sqrt(2.0) / (self.window * self.period)

    def _restart(self, speed_counts: float, total: int) -> None:
        # A history consistent with the given speed, so the first outputs are not a transient.
        n = self.window
        self._history = deque(
            ((-j, total - j * speed_counts * self.period) for j in range(2 * n, -1, -1)),
            maxlen=2 * n + 1,
        )
        self._index = 0
        self._speed = speed_counts
        self._acceleration = 0.0

    def _count_at(self, index: int) -> float | None:
        for sample, count in self._history:
            if sample == index:
                return count
        return None

    def _advance(self, total: int, samples: int) -> None:
        self._index += samples
        self._history.append((self._index, float(total)))
        n, k = self.window, self._index
        oldest_index, oldest_count = self._history[0]
        back = self._count_at(k - n)
        if back is None:  # a gap: use the oldest sample kept
            span = k - oldest_index
            self._speed = (total - oldest_count) / (span * self.period) if span else self._speed
            return
        self._speed = (total - back) / (n * self.period)
        back2 = self._count_at(k - 2 * n)
        if back2 is not None:
            self._acceleration = (total - 2.0 * back + back2) / (n * self.period) ** 2

    def _speed_counts(self) -> float:
        return self._speed

    def _acceleration_counts(self) -> float:
        return self._acceleration


@dataclass(frozen=True)
class KalmanGains:
    """The steady-state filter of :class:`KalmanTrackingEstimator` for one (N, T, ω_b).

    Attributes:
        transition: F(T) of the constant-acceleration model.
        gain: K, the steady-state Kalman gain (3,) [counts, counts/s, counts/s² per count].
        jerk_density: S [counts²/s⁵].
        noise_gain: G [1/s]: σ_ω/σ_θ.
        acceleration_noise_gain: G_a [1/s²]: σ_α/σ_θ.
    """

    transition: np.ndarray
    gain: np.ndarray
    jerk_density: float
    noise_gain: float
    acceleration_noise_gain: float


def constant_acceleration_transition(period: float) -> np.ndarray:
    t = period
    return np.array([[1.0, t, 0.5 * t * t], [0.0, 1.0, t], [0.0, 0.0, 1.0]])


def kalman_gains(
    period: float, bandwidth: float, measurement_variance: float = 1.0 / 12.0
) -> KalmanGains:
    """Steady-state gain and noise gain of the constant-acceleration filter (module docstring).

    Args:
        period: T [s].
        bandwidth: ω_b [rad/s], 0 < ω_b·T ≤ 2.
        measurement_variance: R [counts²] (1/12: quantisation alone).
    """
    _check_period(period)
    if not (math.isfinite(bandwidth) and 0.0 < bandwidth * period <= 2.0):
        raise ValueError(
            f"estimator bandwidth must be in (0, {2.0 / period:g}] rad/s "
            f"(ω_b·T ≤ 2 at T = {period} s), got {bandwidth!r}"
        )
    if not (math.isfinite(measurement_variance) and measurement_variance > 0.0):
        raise ValueError(f"measurement_variance must be > 0 counts², got {measurement_variance!r}")
    t = period
    jerk_density = bandwidth**6 * measurement_variance * t
    # Solved in per-sample units (state scaled by diag(1, T, T²)): in counts,
    # counts/s and counts/s² the matrices span 12 decades and the solvers
    # lose their precision.
    scale = np.array([1.0, t, t * t])
    unit_transition = constant_acceleration_transition(1.0)
    unit_process = (
        (bandwidth * t) ** 6
        * measurement_variance
        * np.array([[1 / 20, 1 / 8, 1 / 6], [1 / 8, 1 / 3, 1 / 2], [1 / 6, 1 / 2, 1.0]])
    )
    h = np.array([[1.0, 0.0, 0.0]])
    prior = linalg.solve_discrete_are(
        unit_transition.T, h.T, unit_process, np.array([[measurement_variance]])
    )
    unit_gain = (prior @ h.T / (h @ prior @ h.T + measurement_variance)).ravel()
    error_dynamics = (np.eye(3) - np.outer(unit_gain, h)) @ unit_transition
    # Unit-variance white measurement noise through the filter: the noise gain.
    noise = linalg.solve_discrete_lyapunov(error_dynamics, np.outer(unit_gain, unit_gain))
    return KalmanGains(
        constant_acceleration_transition(t),
        unit_gain / scale,
        float(jerk_density),
        float(math.sqrt(noise[1, 1])) / t,
        float(math.sqrt(noise[2, 2])) / (t * t),
    )


class KalmanTrackingEstimator(VelocityEstimator):
    """Steady-state constant-acceleration Kalman filter on the counts (module docstring).

    Args:
        bandwidth: ω_b [rad/s].
        angle_noise: extra angle noise of the sensor [rad RMS] added to the
            quantisation variance in the filter's R.
    """

    def __init__(
        self,
        counts_per_revolution: int,
        period: float,
        bandwidth: float = 150.0,
        angle_noise: float = 0.0,
    ) -> None:
        super().__init__(counts_per_revolution, period)
        sigma = (
            quantisation_angle_noise(counts_per_revolution, angle_noise) / self._radians_per_count
        )
        self.bandwidth = float(bandwidth)
        self.gains = kalman_gains(period, bandwidth, sigma**2)
        # angle [counts, relative to _base], speed [counts/s], acceleration [counts/s²]; plain
        # floats:
        # a 3-state update in numpy costs more in call overhead than in arithmetic.
        self._angle = self._speed = self._acceleration = 0.0
        self._gain = tuple(float(g) for g in self.gains.gain)
        self._base = 0

    @property
    def noise_gain(self) -> float:
        return self.gains.noise_gain

    @property
    def acceleration_noise_gain(self) -> float:
        """G_a [1/s²]: σ_α / σ_θ for white angle noise."""
        return self.gains.acceleration_noise_gain

    def _restart(self, speed_counts: float, total: int) -> None:
        self._angle, self._speed, self._acceleration = 0.0, float(speed_counts), 0.0
        self._base = total

    def _advance(self, total: int, samples: int) -> None:
        # Predict with F(m·T) across a gap of m samples, then one steady-state update.
        dt = samples * self.period
        angle = self._angle + dt * self._speed + 0.5 * dt * dt * self._acceleration
        speed = self._speed + dt * self._acceleration
        innovation = (total - self._base) - angle
        k0, k1, k2 = self._gain
        self._angle = angle + k0 * innovation
        self._speed = speed + k1 * innovation
        self._acceleration += k2 * innovation
        if abs(self._angle) > _REBASE_COUNTS:
            shift = int(self._angle)
            self._base += shift
            self._angle -= shift

    def _speed_counts(self) -> float:
        return self._speed

    def _acceleration_counts(self) -> float:
        return self._acceleration


def make_velocity_estimator(
    kind: str,
    counts_per_revolution: int,
    period: float,
    *,
    bandwidth: float = 150.0,
    window: int = 8,
    angle_noise: float = 0.0,
) -> VelocityEstimator:
    """An estimator by name: ``kalman`` (bandwidth ω_b [rad/s]) or ``difference`` (window n)."""
    if kind == "kalman":
        return KalmanTrackingEstimator(counts_per_revolution, period, bandwidth, angle_noise)
    if kind == "difference":
        return FiniteDifferenceEstimator(counts_per_revolution, period, window)
    raise ValueError(f"velocity estimator {kind!r} is not one of {VELOCITY_ESTIMATORS}")


@dataclass(frozen=True)
class SlipResolution:
    """Speed and slip noise of a pair of estimators (module docstring).

    Attributes:
        tire_speed_noise: σ_ω1 [rad/s].
        roller_speed_noise: σ_ω2 [rad/s].
        slip_noise: σ_s [m/s].
        slip_ratio_noise: σ_s / v at ``speed`` [-].
        speed: v [m/s] the ratio refers to.
    """

    tire_speed_noise: float
    roller_speed_noise: float
    slip_noise: float
    slip_ratio_noise: float
    speed: float


def slip_noise(
    params: BenchParameters,
    tire: VelocityEstimator,
    roller: VelocityEstimator,
    *,
    speed: float = 8.0,
    tire_angle_noise: float = 0.0,
    roller_angle_noise: float = 0.0,
) -> SlipResolution:
    """σ_s of s = R2·ω2 − R1·ω1 from the two estimators' noise gains (module docstring).

    The white-quantisation prediction (module docstring): exact on average
    over speeds around ``speed`` (8 m/s: ≈ 14.5 and 44.5 counts/ms at 4096
    counts/rev), and at any speed once angle noise of ≥ ⅓ count is included.
    """
    if not (math.isfinite(speed) and speed > 0.0):
        raise ValueError(f"speed must be a finite number > 0 m/s, got {speed!r}")
    tire_noise = tire.noise_gain * quantisation_angle_noise(
        tire.counts_per_revolution, tire_angle_noise
    )
    roller_noise = roller.noise_gain * quantisation_angle_noise(
        roller.counts_per_revolution, roller_angle_noise
    )
    slip = math.hypot(params.tire_radius * tire_noise, params.roller_radius * roller_noise)
    return SlipResolution(tire_noise, roller_noise, slip, slip / speed, speed)


def single_period_slip_quantum(
    params: BenchParameters,
    tire_counts_per_revolution: int,
    roller_counts_per_revolution: int,
    period: float,
) -> float:
    """Δs [m/s]: the slip step of one count on each encoder over one period, 2π(R1/N1 + R2/N2)/T."""
    _check_resolution(tire_counts_per_revolution)
    _check_resolution(roller_counts_per_revolution)
    _check_period(period)
    return (
        2.0
        * math.pi
        * (
            params.tire_radius / tire_counts_per_revolution
            + params.roller_radius / roller_counts_per_revolution
        )
        / period
    )
