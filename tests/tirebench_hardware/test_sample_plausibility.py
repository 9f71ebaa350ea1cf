"""The encoder sample check on its own: the bound against a derivation, jumps, stalls, the rate.

The bound's numbers are worked out here from the `bench` YAML values by hand
(docs/model.md §2); that it is a bound is checked against the bench model itself.
"""

from __future__ import annotations

import math

import numpy as np
import pytest

from tirebench_hardware.sample_plausibility import (
    FRICTION_BOUND,
    JUMP_CONFIRM_SAMPLES,
    STALL_PERIODS,
    Outcome,
    SamplePlausibility,
    SampleRateMonitor,
    ShaftLimits,
    acceleration_bounds,
)
from tirebench_model.parameters import load_parameter_set
from tirebench_model.simulator import BenchSimulator

N = 4096
T = 1e-3
Q = 2.0 * math.pi / N  # rad per count


@pytest.fixture(scope="module")
def bench():
    return load_parameter_set("bench")


def test_the_acceleration_bound_is_the_models_largest_torque_over_the_inertia(bench) -> None:
    # bench: V_s 24 V, R 9.57 Ω, K_f 1.4589e-4 V·s/rad, K_m 0.92 N·m/A, B 0, F_n 42.92 N,
    # R1 0.12 m, I1 + J_m = 0.0072 + 5.9e-5 kg·m²; R2 0.36 m, C_ax 0.09, B2 0, I2 0.389.
    assert (bench.supply_voltage, bench.armature_resistance) == (24.0, 9.57)
    assert (bench.torque_constant, bench.back_emf_constant) == (0.92, 1.4589e-4)
    assert (bench.normal_load, bench.load_coefficient) == (42.92, 0.09)
    bounds = acceleration_bounds(bench, 800.0, 280.0)
    current = (24.0 + 1.4589e-4 * 800.0) / 9.57  # 2.5201 A
    tire = (0.92 * current + 2.0 * 42.92 * 0.12) / (0.0072 + 5.9e-5)
    roller = (2.0 * 42.92 * 0.36 + 0.36 * 0.09 * (0.36 * 280.0) ** 2) / 0.389
    assert bounds.tire == pytest.approx(tire, rel=1e-12)
    assert bounds.roller == pytest.approx(roller, rel=1e-12)
    assert bounds.tire == pytest.approx(1738.4, abs=0.1) and FRICTION_BOUND == 2.0
    with pytest.raises(ValueError, match="tire_speed_cap"):
        acceleration_bounds(bench, 0.0, 1.0)


@pytest.mark.parametrize("voltage, start", [(24.0, (0.0, 0.0, 0.0)), (-24.0, (150.0, 50.0, 2.0))])
def test_the_bench_model_never_accelerates_beyond_the_bound(bench, voltage, start) -> None:
    """Full voltage from rest, and full reverse voltage at speed: |dω/dt| stays inside."""
    bounds = acceleration_bounds(bench, 800.0, 280.0)
    simulator = BenchSimulator(bench)
    simulator.reset(tire_speed=start[0], roller_speed=start[1], current=start[2])
    speeds = [(simulator.tire_speed, simulator.roller_speed)]
    for _ in range(400):
        simulator.step(voltage, T)
        speeds.append((simulator.tire_speed, simulator.roller_speed))
    rates = np.abs(np.diff(np.array(speeds), axis=0)) / T
    assert rates[:, 0].max() < bounds.tire and rates[:, 1].max() < bounds.roller
    assert rates[:, 0].max() > 0.05 * bounds.tire  # the test did accelerate the bench


def test_the_rate_tolerance_is_acceleration_plus_one_count_per_difference() -> None:
    limits = ShaftLimits(N, T, 1738.4, 800.0)
    physics = 1738.4 * T * T / Q  # counts/period of speed change per period: 1.133
    assert limits.rate_tolerance(1.0, 1, 1) == pytest.approx(physics + 2.0, rel=1e-12)
    assert limits.rate_tolerance(5.0, 4, 2) == pytest.approx(5 * physics + 0.25 + 0.5, rel=1e-12)
    noisy = ShaftLimits(N, T, 1738.4, 800.0, angle_noise=0.1 * Q)
    assert noisy.rate_tolerance(1.0, 1, 1) == pytest.approx(physics + 2.0 + 6 * 0.1 * math.sqrt(6))
    assert limits.rate_cap == pytest.approx(800.0 * T / Q)


def counts(angles: np.ndarray) -> list[int]:
    return [math.floor(a / Q) % 2**32 for a in angles]


def checker(acceleration: float = 1738.4) -> SamplePlausibility:
    return SamplePlausibility(
        ShaftLimits(N, T, acceleration, 800.0), ShaftLimits(N, T, 200.0, 280.0)
    )


def test_true_motion_at_the_largest_acceleration_is_never_rejected() -> None:
    """Quantised counts of a shaft accelerating at ±α_max (the worst case the bound admits)."""
    rng = np.random.default_rng(3)
    k = np.arange(20_000)
    direction = np.where((k // 50) % 2 == 0, 1.0, -1.0)
    speed = 60.0 + np.cumsum(direction) * 1738.4 * T * 0.999
    tire = counts(rng.uniform(0, 2 * math.pi) + np.cumsum(speed) * T)
    roller = counts(np.cumsum(np.full(k.size, 20.0)) * T)
    check = checker()
    outcomes = [check.check(t, r, 1).outcome for t, r in zip(tire, roller, strict=True)]
    assert set(outcomes) == {Outcome.ACCEPT}


def test_a_speed_step_beyond_the_tolerance_is_rejected_one_count_inside_is_accepted() -> None:
    # Rate 40 counts/period; the tolerance at one period each is 1.133 + 2 = 3.133 counts.
    for step, expected in ((3, Outcome.ACCEPT), (4, Outcome.REJECT)):
        check = checker()
        for c in range(0, 400, 40):
            assert check.check(c, 0, 1).outcome is Outcome.ACCEPT
        assert check.check(360 + 40 + step, 0, 1).outcome is expected


def test_a_persistent_offset_is_rejected_then_re_referenced_a_single_glitch_only_rejected() -> None:
    rate = 44  # counts/period, ≈ 67.5 rad/s
    check = checker()
    for k in range(10):
        check.check(k * rate, 7, 1)
    # A single corrupt sample: rejected, the next one fits the motion, no re-reference.
    glitch = check.check(10 * rate + 10**6, 7, 1)
    assert glitch.outcome is Outcome.REJECT and "tire count" in glitch.reason
    assert check.check(11 * rate, 7, 2).outcome is Outcome.ACCEPT and check.offsets == (0, 0)
    # A permanent offset of 10⁶ counts from sample 12 on.
    outcomes = [
        check.check(k * rate + 10**6, 7, k - 11) for k in range(12, 12 + JUMP_CONFIRM_SAMPLES)
    ]
    assert [o.outcome for o in outcomes] == [Outcome.REJECT] * (JUMP_CONFIRM_SAMPLES - 1) + [
        Outcome.REREFERENCE
    ]
    jump = outcomes[-1]
    assert check.offsets == (10**6, 0) and jump.counts == ((11 + JUMP_CONFIRM_SAMPLES) * rate, 7)
    assert "+1000000 counts" in jump.reason
    after = check.check((12 + JUMP_CONFIRM_SAMPLES) * rate + 10**6, 7, 1)
    assert after.outcome is Outcome.ACCEPT and after.counts[0] == (12 + JUMP_CONFIRM_SAMPLES) * rate


def test_a_gap_of_more_than_the_stall_limit_restarts_with_the_gaps_mean_speed() -> None:
    check = checker()
    for k in range(5):
        check.check(k * 44, 0, 1)
    assert check.check(4 * 44 + STALL_PERIODS * 44, 0, STALL_PERIODS).outcome is Outcome.ACCEPT
    gap = STALL_PERIODS + 1
    judgement = check.check(4 * 44 + STALL_PERIODS * 44 + gap * 45, 0, gap)
    assert judgement.outcome is Outcome.RESTART and judgement.start_rates == (45.0, 0.0)
    # A gap with an impossible mean speed gives no start speed.
    judgement = check.check(10**9, 0, gap)
    assert judgement.outcome is Outcome.RESTART and judgement.start_rates[0] is None


def test_the_sample_rate_monitor_flags_a_device_ten_times_too_fast_not_a_backlog() -> None:
    monitor = SampleRateMonitor(T, window=0.5, factor=3.0)
    now, sample, changes = 0.0, 0, []
    for _ in range(2000):  # declared rate: never flagged
        now, sample = now + T, sample + 1
        changes.append(monitor.observe(sample, now))
    assert not any(changes) and not monitor.implausible and monitor.last_ratio == pytest.approx(1)
    # The host stalled 0.9 s: the device's frames wait, then arrive at once.
    now += 0.9
    for _ in range(900):
        sample += 1
        assert not monitor.observe(sample, now)
    for _ in range(1000):
        now, sample = now + T, sample + 1
        assert not monitor.observe(sample, now) and not monitor.implausible
    # Ten times its declared rate: flagged at the end of the window, cleared when it recovers.
    flagged = []
    for _ in range(12_000):
        now, sample = now + T / 10, sample + 1
        if monitor.observe(sample, now):
            flagged.append(now)
    assert len(flagged) == 1 and monitor.implausible and monitor.last_ratio == pytest.approx(10)
    for _ in range(1200):
        now, sample = now + T, sample + 1
        monitor.observe(sample, now)
    assert not monitor.implausible
