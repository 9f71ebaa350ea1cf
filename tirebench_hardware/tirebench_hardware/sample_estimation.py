"""The driver's estimation: encoder counts → speeds, the plausibility of each sample, μ and F_n.

:class:`SampleEstimation` turns the raw readings of each STATE into the
bench quantities a :class:`~.plant_sample.PlantSample` carries: ω1, ω2 from
the encoder counts through the velocity estimators, the current i and the
sensors' F_n and shaft torque through their calibrations, and μ measured or
estimated (:mod:`.friction_estimate`).  Two slower Kalman filters, one per
shaft, give the accelerations the μ estimate needs.

Plausibility (:mod:`.sample_plausibility`).  The encoder counts of each
STATE must be ones the bench could have produced: a count implying a speed
change beyond what its inertias and largest torques allow in the sample
interval (docs/model.md §2), or a speed beyond :data:`PLAUSIBLE_SPEED_FACTOR`
× the over-speed limits, is rejected, logged (once per episode) and counted
(``implausible_samples``).  A persistent jump of an encoder's reference is
re-referenced (``encoder_rereferences``); a gap of more than
``STALL_PERIODS`` periods restarts the estimators (``estimator_restarts``).
Either way the published samples carry ``speed_estimate_reinitialising``
until the estimators have settled (:attr:`SampleEstimation.warmup_samples`),
instead of a transient.  A real-time device whose counter runs far faster
than its declared period sets ``sample_rate_implausible`` and is counted
(``sample_rate_faults``).
"""

from __future__ import annotations

import math
from collections.abc import Callable
from typing import NamedTuple

from tirebench_model.parameters import BenchParameters
from tirebench_model.velocity_estimator import VelocityEstimator, make_velocity_estimator

from .driver_counters import DriverCounters
from .driver_settings import DriverSettings
from .friction_estimate import FrictionSource, friction_from_roller, friction_from_shaft_torque
from .protocol import InfoPacket, StatePacket, Status
from .sample_plausibility import (
    Judgement,
    Outcome,
    SamplePlausibility,
    SampleRateMonitor,
    ShaftLimits,
    acceleration_bounds,
)

#: Counts implying more than this multiple of the over-speed limit are a corrupt sample.
PLAUSIBLE_SPEED_FACTOR = 4.0


class Measurements(NamedTuple):
    """What a STATE's analogue readings mean, in SI units.

    Attributes:
        current: i [A], calibrated.
        normal_load: F_n [N], the load cell's when it is valid, else the set's.
        friction_coefficient: μ [-], from the shaft torque or the roller's deceleration.
        friction_source: how μ was obtained.
    """

    current: float
    normal_load: float
    friction_coefficient: float
    friction_source: FrictionSource


class SampleEstimation:
    """See the module docstring.

    Args:
        params: the bench set (inertias, radii, load model: the bounds and the μ estimate).
        settings: the driver's estimator, calibration and limit settings.
        counters: the driver's counters (implausible samples, re-references, restarts, rate
            faults are counted here).
        on_event: ``on_event(kind, message)``: kind ``implausible`` or ``implausible_cleared``.
    """

    def __init__(
        self,
        params: BenchParameters,
        settings: DriverSettings,
        counters: DriverCounters,
        on_event: Callable[[str, str], None],
    ) -> None:
        self.params = params
        self.settings = settings
        self.counters = counters
        self._on_event = on_event
        self.period = 1e-3
        self.estimators: dict[str, VelocityEstimator] = {}
        self.plausibility: SamplePlausibility | None = None
        self.rate_monitor = SampleRateMonitor(self.period)
        self.rejecting = False  # inside a run of rejected samples (logged once)
        self.settling_remaining = 0  # samples flagged speed_estimate_reinitialising still
        self.warmup_remaining = 0  # samples not published while the estimators settle

    @property
    def warmup_samples(self) -> int:
        """Samples the speed estimators need to settle from a cold start.

        The start speed is one count difference (within a count per period of
        the truth); the Kalman filter then needs ≈ 10/ω_b to forget it, the
        difference its window.
        """
        s = self.settings
        if s.velocity_estimator == "kalman":
            return math.ceil(10.0 / (s.velocity_bandwidth * self.period))
        return s.difference_window + 1

    @property
    def speeds(self) -> tuple[float, float]:
        """ω1, ω2 [rad/s]: the latest estimates."""
        return self.estimators["tire"].speed, self.estimators["roller"].speed

    # -- a new device -----------------------------------------------------------------
    def configure(self, info: InfoPacket, period: float) -> None:
        """Estimators and plausibility limits for this device (its encoders, period T [s])."""
        self.period = period
        self._make_estimators(info)
        self._make_plausibility(info)

    def _make_estimators(self, info: InfoPacket) -> None:
        s, period = self.settings, self.period
        tire, roller = info.tire_counts_per_revolution, info.roller_counts_per_revolution
        bandwidth, window = s.velocity_bandwidth, s.difference_window
        self.estimators = {
            "tire": make_velocity_estimator(
                s.velocity_estimator, tire, period, bandwidth=bandwidth, window=window
            ),
            "roller": make_velocity_estimator(
                s.velocity_estimator, roller, period, bandwidth=bandwidth, window=window
            ),
            "tire_slow": make_velocity_estimator(
                "kalman", tire, period, bandwidth=s.acceleration_bandwidth
            ),
            "roller_slow": make_velocity_estimator(
                "kalman", roller, period, bandwidth=s.acceleration_bandwidth
            ),
        }

    def _make_plausibility(self, info: InfoPacket) -> None:
        s, period = self.settings, self.period
        tire_cap = PLAUSIBLE_SPEED_FACTOR * s.tire_speed_limit
        roller_cap = PLAUSIBLE_SPEED_FACTOR * s.roller_speed_limit
        bounds = acceleration_bounds(self.params, tire_cap, roller_cap)
        self.plausibility = SamplePlausibility(
            ShaftLimits(
                info.tire_counts_per_revolution,
                period,
                bounds.tire,
                tire_cap,
                s.encoder_angle_noise,
            ),
            ShaftLimits(
                info.roller_counts_per_revolution,
                period,
                bounds.roller,
                roller_cap,
                s.encoder_angle_noise,
            ),
        )
        self.rate_monitor = SampleRateMonitor(period)
        self.rejecting = False
        self.settling_remaining = 0

    def restart_run(self) -> None:
        """A reset took effect: a new rate window, nothing flagged as settling."""
        self.rate_monitor.restart()
        self.settling_remaining = 0

    # -- each sample -------------------------------------------------------------------
    def judge(
        self, packet: StatePacket, samples: int, restart: bool, now: float, host_paced: bool
    ) -> Judgement:
        """The plausibility check of this sample's counts, logging and counting what it found.

        Args:
            packet: the STATE.
            samples: periods since the last accepted sample (1 = the next one).
            restart: no rate to compare with (first sample, or the state was set).
            now: host wall clock [s] (the sample-rate check of a real-time device).
            host_paced: the device's pacing (a host-paced device has no rate to check).
        """
        plausibility = self.plausibility
        assert plausibility is not None  # made at connect, before any sample
        if not host_paced and self.rate_monitor.observe(packet.sample, now):
            self._report_rate()
        if restart:
            plausibility.restart()
        judgement = plausibility.check(packet.tire_count, packet.roller_count, samples)
        outcome = judgement.outcome
        if outcome is Outcome.REJECT:
            self.counters.implausible_samples += 1
            if not self.rejecting:
                self.rejecting = True
                self._on_event(
                    "implausible",
                    f"implausible sample {packet.sample} rejected: {judgement.reason}",
                )
            return judgement
        self.rejecting = False
        if outcome is Outcome.REREFERENCE or outcome is Outcome.RESTART:
            if outcome is Outcome.REREFERENCE:
                self.counters.encoder_rereferences += 1
            else:
                self.counters.estimator_restarts += 1
            self.settling_remaining = self.warmup_samples
            self._on_event(
                "implausible",
                f"sample {packet.sample}: {judgement.reason}; published speeds flagged "
                f"speed_estimate_reinitialising for {self.settling_remaining} samples",
            )
        return judgement

    def _report_rate(self) -> None:
        """A rate window ended with another verdict than the last one."""
        monitor = self.rate_monitor
        if monitor.implausible:
            self.counters.sample_rate_faults += 1
            self._on_event(
                "implausible",
                f"device sample rate implausible: its counter advanced {monitor.last_ratio:.3g}"
                f" x faster than its declared period {self.period * 1e3:g} ms over "
                f"{monitor.window:g} s; speeds flagged sample_rate_implausible",
            )
        else:
            self._on_event(
                "implausible_cleared",
                f"device sample rate plausible again ({monitor.last_ratio:.3g} x declared)",
            )

    def update(self, judgement: Judgement, samples: int, first: bool) -> None:
        """Feed an accepted sample's counts to the estimators.

        Args:
            judgement: its plausibility check (the counts, re-referenced; restart or not).
            samples: periods since the last accepted sample.
            first: the first sample of a connection (the estimators start at its counts).
        """
        tire_count, roller_count = judgement.counts
        restart = judgement.outcome is Outcome.RESTART
        tire_rate, roller_rate = judgement.start_rates
        for name, count, rate in (
            ("tire", tire_count, tire_rate),
            ("roller", roller_count, roller_rate),
            ("tire_slow", tire_count, tire_rate),
            ("roller_slow", roller_count, roller_rate),
        ):
            estimator = self.estimators[name]
            if first or not estimator.initialised:
                estimator.reset(count)
            elif restart:
                # The gap's mean speed to start from (counts/period → rad/s); None: unknown.
                estimator.reset(
                    count,
                    None
                    if rate is None
                    else rate * 2.0 * math.pi / (estimator.counts_per_revolution * self.period),
                )
            else:
                estimator.update(count, samples)

    def warm_start(self, counts: tuple[int, int], speeds: tuple[float, float]) -> None:
        """The device jumped to ``speeds`` (ω1, ω2 [rad/s], SET_STATE): the filters start there."""
        for name, raw, speed in (
            ("tire", counts[0], speeds[0]),
            ("roller", counts[1], speeds[1]),
            ("tire_slow", counts[0], speeds[0]),
            ("roller_slow", counts[1], speeds[1]),
        ):
            self.estimators[name].reset(raw, speed)
        self.warmup_remaining = 0

    def settle(self) -> bool:
        """One more sample since the estimators restarted: True while it is still flagged."""
        settling = self.settling_remaining > 0
        if settling:
            self.settling_remaining -= 1
        return settling

    def warming_up(self) -> bool:
        """One more sample since a cold start: True while it is still not to be published."""
        if self.warmup_remaining > 0:
            self.warmup_remaining -= 1
            return True
        return False

    def measure(self, packet: StatePacket, roller_speed: float) -> Measurements:
        """i, F_n and μ of this STATE (ω2 = ``roller_speed`` [rad/s], the estimate)."""
        s, p = self.settings, self.params
        estimators = self.estimators
        current = float(s.current_calibration.to_value(packet.current_raw))
        load_valid = bool(packet.status & Status.LOAD_VALID)
        torque_valid = bool(packet.status & Status.TORQUE_VALID)
        normal_load = (
            float(s.load_calibration.to_value(packet.normal_load_raw))
            if load_valid
            else p.normal_load
        )
        if not (math.isfinite(normal_load) and normal_load > 0.0):
            normal_load, load_valid = p.normal_load, False
        if torque_valid:
            torque = float(s.torque_calibration.to_value(packet.torque_raw))
            mu = friction_from_shaft_torque(
                p, estimators["tire_slow"].acceleration, torque, normal_load
            )
            source = FrictionSource.MEASURED if load_valid else FrictionSource.ESTIMATED
        else:
            mu = friction_from_roller(
                p, roller_speed, estimators["roller_slow"].acceleration, normal_load
            )
            source = FrictionSource.ESTIMATED
        return Measurements(current, normal_load, mu, source)
