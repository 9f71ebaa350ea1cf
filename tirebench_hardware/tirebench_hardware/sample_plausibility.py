"""Which encoder samples the bench could have produced: bounds, jumps, stalls, the sample rate.

The driver (:mod:`.sample_estimation`) passes every STATE's two encoder counts
through :class:`SamplePlausibility` before they reach the speed estimators.

Acceleration bound (docs/model.md §2).  From the tire-axis and roller equations

    (I1 + n²J_m)·dω1/dt = n·K_m·i − B·ω1 + μ·F_n·R1
    I2·dω2/dt           = −μ·F_n·R2 − R2·C_ax·v·|v| − B2·ω2,   v = R2·ω2

with |V| ≤ V_s, |ω1| ≤ ω1_cap, |ω2| ≤ ω2_cap (the speeds the driver accepts
at all: :data:`~.sample_estimation.PLAUSIBLE_SPEED_FACTOR` × the over-speed
limits) and |μ| ≤ μ_bound:

    i_bound = (V_s + n·K_f·ω1_cap)/R
    α1_max  = (n·K_m·i_bound + B·ω1_cap + μ_bound·F_n·R1)/(I1 + n²J_m)
    α2_max  = (μ_bound·F_n·R2 + R2·C_ax·(R2·ω2_cap)² + B2·ω2_cap)/I2

i_bound holds because L·di/dt = V − R·i − n·K_f·ω1 < 0 whenever
i > (V_s + n·K_f·|ω1|)/R (and symmetrically below): a current starting
inside the bound stays inside.  μ_bound = :data:`FRICTION_BOUND` = 2 is
above every shipped friction map's peak (μ_s ≤ 1.55 in `cdw2003`; the
Burckhardt and Magic Formula peaks ≤ 1.2) with a margin for the LuGre
σ1·ż transient.  An external brake torque is not in the parameter set and
not in the bound; at 1 kHz the quantisation term below dominates anyway
(`bench`: α1_max·T² ≈ 1.1 count, 1 count of quantisation per difference).

Sample check.  With c the count, N counts/rev, q = 2π/N and the mean rate
r = Δc/m [counts/period] over an interval of m periods, the true mean speeds
of two intervals whose midpoints are d periods apart differ by at most
α_max·d·T, and each measured r is off the true mean by less than 1/m
(⌊·⌋ quantisation: a difference of two counts is within one count of the
angle difference), plus the encoders' angle noise σ_n (6σ).  So two rates
are consistent when

    |r_a − r_b| ≤ α_max·T²·d/q + 1/m_a + 1/m_b + 6·(σ_n/q)·√(1/m_a² + (1/m_a + 1/m_b)² + 1/m_b²)

(:meth:`ShaftLimits.rate_tolerance`).  Each new count is checked against
the last accepted rate; while there is none (start, restart) only the
absolute cap ω_cap applies.

Outcomes (:class:`Outcome`):

``accept``        consistent: the counts go to the estimators.
``reject``        not consistent: dropped and counted (a corrupt frame that
                  passed the CRC, or the first samples after a jump).
``rereference``   :data:`JUMP_CONFIRM_SAMPLES` rejected samples in a row
                  that are consistent *with each other*: the bench cannot
                  have moved that far, so the encoder's reference moved (an
                  index reset, a lost edge burst).  The shaft's offset is
                  re-referenced so the jump's first sample continues where
                  the last rate predicts (within ±2 counts: one count of
                  quantisation in that rate, one in the sample); the
                  estimator runs on.
``restart``       a gap of more than :data:`STALL_PERIODS` periods since the
                  last accepted sample (the device or link stalled):
                  extrapolating the estimators that far rests on no
                  measurement, so they restart at the new counts with the
                  gap's mean speed.

After ``rereference`` and ``restart`` the driver flags the published states
as re-initialising until the estimators have settled.

Sample rate (:class:`SampleRateMonitor`).  A device paced in real time
advances its sample counter once per declared period T; over each window of
:data:`RATE_WINDOW` s of host time the counter's advance × T is compared
with the window.  More than :data:`RATE_FACTOR` × faster is implausible: the
speeds (counts per declared period) are wrong by that factor.  A backlog of
frames after a host stall reads fast too, but only by (W + stall)/W: a
stall shorter than 2·W = 1 s (the link's default timeout) stays below 3.
"""

from __future__ import annotations

import enum
import math
from dataclasses import dataclass

from tirebench_model.parameters import BenchParameters

from .protocol import UINT32_MODULUS, counter_delta

#: μ_bound: |μ| the contact can transmit at most [-] (module docstring).
FRICTION_BOUND = 2.0
#: Rejected samples, consistent with each other, that make a jump of the encoder's reference.
JUMP_CONFIRM_SAMPLES = 3
#: A gap of more than this many periods since the last accepted sample restarts the estimators.
STALL_PERIODS = 10
#: Host time over which the device's sample rate is measured [s].
RATE_WINDOW = 0.5
#: A device whose counter advances this many times faster than declared is implausible [-].
RATE_FACTOR = 3.0
#: Confidence multiple of the encoders' angle noise in the tolerance [-].
NOISE_SIGMAS = 6.0


@dataclass(frozen=True)
class AccelerationBounds:
    """α1_max, α2_max [rad/s²]: the largest |dω/dt| the bench can produce (module docstring)."""

    tire: float
    roller: float


def acceleration_bounds(
    params: BenchParameters,
    tire_speed_cap: float,
    roller_speed_cap: float,
    friction_bound: float = FRICTION_BOUND,
) -> AccelerationBounds:
    """α1_max, α2_max from the set's inertias, motor and load (module docstring, docs/model.md §2).

    Args:
        tire_speed_cap, roller_speed_cap: ω1_cap, ω2_cap, the largest speeds accepted [rad/s].
        friction_bound: μ_bound [-].
    """
    for name, value in (
        ("tire_speed_cap", tire_speed_cap),
        ("roller_speed_cap", roller_speed_cap),
        ("friction_bound", friction_bound),
    ):
        if not (math.isfinite(value) and value > 0.0):
            raise ValueError(f"{name} must be a finite number > 0, got {value!r}")
    p = params
    current_bound = (
        p.supply_voltage + p.tire_axis_back_emf_constant * tire_speed_cap
    ) / p.armature_resistance
    tire_torque = (
        p.tire_axis_torque_constant * current_bound
        + p.tire_viscous_friction * tire_speed_cap
        + friction_bound * p.normal_load * p.tire_radius
    )
    surface_speed = p.roller_radius * roller_speed_cap
    roller_torque = (
        friction_bound * p.normal_load * p.roller_radius
        + p.roller_radius * p.load_coefficient * surface_speed * surface_speed
        + p.roller_viscous_friction * roller_speed_cap
    )
    return AccelerationBounds(tire_torque / p.tire_axis_inertia, roller_torque / p.roller_inertia)


@dataclass(frozen=True)
class ShaftLimits:
    """What one encoder's counts may do (module docstring).

    Attributes:
        counts_per_revolution: N.
        period: T [s].
        acceleration: α_max [rad/s²].
        speed_cap: ω_cap [rad/s].
        angle_noise: σ_n, the encoder's angle noise [rad RMS] (0: quantisation only).
    """

    counts_per_revolution: int
    period: float
    acceleration: float
    speed_cap: float
    angle_noise: float = 0.0

    @property
    def counts_per_radian(self) -> float:
        return self.counts_per_revolution / (2.0 * math.pi)

    @property
    def rate_cap(self) -> float:
        """ω_cap in counts per period."""
        return self.speed_cap * self.period * self.counts_per_radian

    def rate_tolerance(self, distance: float, span_a: int, span_b: int) -> float:
        """Largest |r_a − r_b| [counts/period] of two consistent mean rates (module docstring).

        Args:
            distance: d, periods between the two intervals' midpoints.
            span_a, span_b: m_a, m_b, the intervals' lengths [periods].
        """
        a, b = 1.0 / span_a, 1.0 / span_b
        physics = self.acceleration * self.period**2 * distance * self.counts_per_radian
        noise = (
            NOISE_SIGMAS
            * self.angle_noise
            * self.counts_per_radian
            * math.sqrt(a * a + (a + b) ** 2 + b * b)
        )
        return physics + a + b + noise


class Outcome(enum.Enum):
    ACCEPT = "accept"
    REJECT = "reject"
    REREFERENCE = "rereference"
    RESTART = "restart"


@dataclass(frozen=True)
class Judgement:
    """What to do with one sample's counts.

    Attributes:
        outcome: see :class:`Outcome`.
        counts: the corrected (re-referenced) counts, tire and roller, mod 2³².
        start_rates: RESTART: the gap's mean rates [counts/period] (None: not plausible).
        reason: a sentence for the log (REJECT, REREFERENCE, RESTART).
    """

    outcome: Outcome
    counts: tuple[int, int]
    start_rates: tuple[float | None, float | None] = (None, None)
    reason: str = ""


class _Shaft:
    """One encoder's references: the last accepted count, its rate, the offset, the candidate."""

    def __init__(self, name: str, limits: ShaftLimits) -> None:
        self.name = name
        self.limits = limits
        self.offset = 0
        self.restart(None)

    def restart(self, count: int | None) -> None:
        self.last: int | None = count  # corrected count of the last accepted sample
        self.rate: float | None = None  # its mean rate [counts/period]
        self.span = 1  # the periods that rate spans
        self.candidate: tuple[int, int] | None = None  # (corrected count, periods since last)
        self.chain_start: tuple[int, int] | None = None  # the first candidate of the run
        self.confirmations = 0

    def corrected(self, raw: int) -> int:
        return (raw - self.offset) % UINT32_MODULUS

    def consistent(self, count: int, samples: int) -> tuple[bool, str]:
        """The count ``samples`` periods after the last accepted one agrees with it."""
        assert self.last is not None
        rate = counter_delta(count, self.last) / samples
        limits = self.limits
        if self.rate is None:
            if abs(rate) <= limits.rate_cap:
                return True, ""
            return False, (
                f"{self.name} count implies {rate / (limits.counts_per_radian * limits.period):.4g}"
                f" rad/s, beyond the {limits.speed_cap:g} rad/s accepted"
            )
        tolerance = limits.rate_tolerance((samples + self.span) / 2.0, samples, self.span)
        if abs(rate - self.rate) <= tolerance:
            return True, ""
        scale = limits.counts_per_radian * limits.period
        return False, (
            f"{self.name} count implies a speed change of {(rate - self.rate) / scale:.4g} rad/s "
            f"in {samples} period(s); the bench can change it by at most {tolerance / scale:.4g} "
            f"rad/s (α_max = {limits.acceleration:.4g} rad/s² with quantisation)"
        )

    def continues_candidate(self, count: int, samples: int) -> bool:
        """The count agrees with the previous rejected one (a jump holding), at the last rate."""
        if self.candidate is None or self.rate is None:
            return False
        previous, previous_samples = self.candidate
        span = samples - previous_samples
        if span < 1:
            return False
        rate = counter_delta(count, previous) / span
        distance = (previous_samples + samples) / 2.0 + self.span / 2.0
        return abs(rate - self.rate) <= self.limits.rate_tolerance(distance, span, self.span)

    def accept(self, count: int, samples: int) -> None:
        assert self.last is not None
        self.rate = counter_delta(count, self.last) / samples
        self.span = samples
        self.last = count
        self.candidate = self.chain_start = None
        self.confirmations = 0

    def rereference(self, count: int) -> int:
        """Move the offset so the jump's first sample continues at the last rate (within the
        quantisation: ±2 counts); this count corrected by it."""
        assert self.last is not None and self.rate is not None and self.chain_start is not None
        first, first_samples = self.chain_start
        predicted = (self.last + round(self.rate * first_samples)) % UINT32_MODULUS
        jump = counter_delta(first, predicted)
        self.offset = (self.offset + jump) % UINT32_MODULUS
        return (count - jump) % UINT32_MODULUS


class SamplePlausibility:
    """The two encoders' sample check (module docstring).

    Args:
        tire, roller: each encoder's limits.
    """

    def __init__(self, tire: ShaftLimits, roller: ShaftLimits) -> None:
        self._shafts = (_Shaft("tire", tire), _Shaft("roller", roller))
        self._started = False

    @property
    def offsets(self) -> tuple[int, int]:
        """The re-referenced offsets [counts] (raw − corrected, mod 2³²)."""
        return self._shafts[0].offset, self._shafts[1].offset

    def restart(self) -> None:
        """Forget the references (a reconnect, a reset that set the state): the next sample starts
        them."""
        self._started = False

    def check(self, tire_raw: int, roller_raw: int, samples: int) -> Judgement:
        """Judge one sample, ``samples`` periods after the last accepted one (ignored at start)."""
        shafts = self._shafts
        counts = (shafts[0].corrected(tire_raw), shafts[1].corrected(roller_raw))
        if not self._started:
            self._started = True
            for shaft, count in zip(shafts, counts, strict=True):
                shaft.restart(count)
            return Judgement(Outcome.ACCEPT, counts)
        if samples > STALL_PERIODS:
            rates: list[float | None] = []
            for shaft, count in zip(shafts, counts, strict=True):
                assert shaft.last is not None
                rate = counter_delta(count, shaft.last) / samples
                rates.append(rate if abs(rate) <= shaft.limits.rate_cap else None)
                shaft.restart(count)
                shaft.rate, shaft.span = rates[-1], samples
            return Judgement(
                Outcome.RESTART,
                counts,
                (rates[0], rates[1]),
                f"{samples} periods since the last accepted sample (more than {STALL_PERIODS}): "
                "the speed estimators restart",
            )
        verdicts = [
            shaft.consistent(count, samples) for shaft, count in zip(shafts, counts, strict=True)
        ]
        if all(ok for ok, _ in verdicts):
            for shaft, count in zip(shafts, counts, strict=True):
                shaft.accept(count, samples)
            return Judgement(Outcome.ACCEPT, counts)
        # Some shaft disagrees: a glitch, or the first samples after a jump of its reference.
        confirmed = True
        reasons = []
        for shaft, count, (ok, reason) in zip(shafts, counts, verdicts, strict=True):
            if ok:
                continue
            reasons.append(reason)
            if shaft.continues_candidate(count, samples):
                shaft.confirmations += 1
            else:
                shaft.confirmations = 1
                shaft.chain_start = (count, samples)
            shaft.candidate = (count, samples)
            confirmed = confirmed and shaft.confirmations >= JUMP_CONFIRM_SAMPLES
        if not confirmed:
            return Judgement(Outcome.REJECT, counts, reason="; ".join(reasons))
        corrected = list(counts)
        moved = []
        for index, (shaft, (ok, _)) in enumerate(zip(shafts, verdicts, strict=True)):
            if not ok:
                before = shaft.offset
                corrected[index] = shaft.rereference(counts[index])
                moved.append(f"{shaft.name} by {counter_delta(shaft.offset, before):+d} counts")
            shaft.accept(corrected[index], samples)
        return Judgement(
            Outcome.REREFERENCE,
            (corrected[0], corrected[1]),
            reason=f"encoder reference jumped ({', '.join(moved)}; {JUMP_CONFIRM_SAMPLES} samples "
            "consistent with each other, not with the motion before): re-referenced",
        )


class SampleRateMonitor:
    """Is a real-time device's sample counter advancing far faster than declared (module
    docstring)?

    Args:
        period: T, the declared period [s].
        window: W [s].
        factor: the implausible ratio [-].
    """

    def __init__(
        self, period: float, window: float = RATE_WINDOW, factor: float = RATE_FACTOR
    ) -> None:
        self.period, self.window, self.factor = period, window, factor
        self.implausible = False
        self.last_ratio = math.nan
        self.restart()

    def restart(self) -> None:
        self._start: tuple[float, int] | None = None

    def observe(self, sample: int, now: float) -> bool:
        """Take a received sample at host time ``now`` [s]; True when the verdict changed."""
        if self._start is None:
            self._start = (now, sample)
            return False
        began, first = self._start
        elapsed = now - began
        if elapsed < self.window:
            return False
        self.last_ratio = counter_delta(sample, first) * self.period / elapsed
        self._start = (now, sample)
        implausible = self.last_ratio > self.factor
        changed = implausible != self.implausible
        self.implausible = implausible
        return changed
