"""What a closed-loop run reports per run (docs/model.md §6).

Per run: RMS and peak of each tracking error, settling time of ω̃2 and s̃,
peak current and voltage, time saturated, electrical energy ∫V·i dt and the
mechanical energy balance.

Settling time (docs/model.md §6): the last exit from a band of 2 % of the error's
peak magnitude, timed from the maneuver's start.  Here that is the time of the
first sample after the last sample outside the band; if the final sample is
still outside, the error has not settled and the settling time is ``inf``.

Energy balance (docs/model.md §2 multiplied by i, ω1, ω2 and summed):

    d/dt(½L·i² + ½I1·ω1² + ½I2·ω2²)
        = V·i − R·i² + (K_m − K_f)·i·ω1 − B·ω1² − T_load·ω2 − T_brake·ω2 − μ·F_n·s

μ·F_n·s is the power dissipated in the contact (μ and s share their sign on
a passive friction model).  (K_m − K_f)·i·ω1 is the power the motor model
creates: zero for a physical motor, large on a set that keeps the thesis's
motor constants (`bench`, docs/model.md §4, §7), whose results carry
:meth:`~tirebench_model.parameters.BenchParameters.motor_note`.  The balance is integrated
with the trapezoid rule on the samples; its residual (stored energy change
minus the integrated power terms) measures the plant integration and the
sampling, and is reported next to the terms.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
from numpy.typing import ArrayLike, NDArray

from tirebench_model.kinematics import slip_velocity

FloatArray = NDArray[np.float64]

#: docs/model.md §6 settling band, as a fraction of the error's peak magnitude.
SETTLING_BAND = 0.02


def _trapezoid(values: FloatArray, time: FloatArray) -> float:
    return float(np.trapezoid(values, time))


def rms(values: ArrayLike) -> float:
    """Root mean square of the samples."""
    v = np.asarray(values, dtype=float)
    return float(np.sqrt(np.mean(v * v))) if v.size else math.nan


def peak_magnitude(values: ArrayLike) -> float:
    """max |x| over the samples."""
    v = np.asarray(values, dtype=float)
    return float(np.max(np.abs(v))) if v.size else math.nan


def settling_time(
    time: ArrayLike, error: ArrayLike, band: float = SETTLING_BAND, start_time: float | None = None
) -> float:
    """docs/model.md §6 settling time of an error signal [s].

    Args:
        time: sample times [s], increasing.
        error: the error samples.
        band: band half-width as a fraction of the error's peak magnitude.
        start_time: the maneuver's start (default: the first sample).

    Returns:
        Time from ``start_time`` to the first sample after the last one with
        |e| > band·max|e|; 0 if no sample is outside (an identically zero
        error); ``inf`` if the last sample is outside the band.
    """
    t = np.asarray(time, dtype=float)
    e = np.abs(np.asarray(error, dtype=float))
    if t.shape != e.shape or t.ndim != 1 or t.size == 0:
        raise ValueError(
            f"time and error must be 1-D arrays of equal non-zero length, got {t.shape} and "
            f"{e.shape}"
        )
    if not 0.0 < band < 1.0:
        raise ValueError(f"band must be a fraction in (0, 1), got {band!r}")
    t0 = float(t[0]) if start_time is None else float(start_time)
    outside = np.flatnonzero(e > band * float(np.max(e)))
    if outside.size == 0:
        return 0.0
    last = int(outside[-1])
    if last == t.size - 1:
        return math.inf
    return float(t[last + 1]) - t0


@dataclass(frozen=True)
class ErrorMetrics:
    """RMS, peak and settling time of one tracking error (units of the error; s)."""

    rms: float
    peak: float
    settling_time: float


@dataclass(frozen=True)
class EnergyBalance:
    """Energy terms over a run [J] (see the module docstring).

    Attributes:
        electrical_input: ∫V·i dt (applied voltage).
        resistive_loss: ∫R·i² dt.
        motor_model_source: ∫(K_m − K_f)·i·ω1 dt — energy the non-conservative
            motor model creates (0 when K_f = K_m).
        tire_viscous_loss: ∫B·ω1² dt.
        roller_load_work: ∫T_load·ω2 dt.
        brake_work: ∫T_brake·ω2 dt (brake torque held over each period).
        contact_dissipation: ∫μ·F_n·s dt.
        stored_change: Δ(½L·i² + ½I1·ω1² + ½I2·ω2²).
        residual: stored_change − (input − losses + source).
        shaft_work: ∫K_m·i·ω1 dt, mechanical work of the motor torque.
    """

    electrical_input: float
    resistive_loss: float
    motor_model_source: float
    tire_viscous_loss: float
    roller_load_work: float
    brake_work: float
    contact_dissipation: float
    stored_change: float
    residual: float
    shaft_work: float


def energy_balance(
    time: FloatArray,
    current: FloatArray,
    tire_speed: FloatArray,
    roller_speed: FloatArray,
    applied_voltage: FloatArray,
    friction_coefficient: FloatArray,
    load_torque: FloatArray,
    *,
    brake_torque: FloatArray | float = 0.0,
    armature_resistance: float,
    armature_inductance: float,
    torque_constant: float,
    back_emf_constant: float,
    tire_viscous_friction: float,
    tire_axis_inertia: float,
    roller_inertia: float,
    normal_load: float,
    tire_radius: float,
    roller_radius: float,
) -> EnergyBalance:
    """The §6 energy balance from per-sample signals.

    ``applied_voltage[k]`` is the voltage held over [t_k, t_k+1); the last
    entry is not used.  Smooth terms use the trapezoid rule.  ``torque_constant``,
    ``back_emf_constant`` and ``tire_axis_inertia`` are the tire-axis n·K_m, n·K_f and
    I1 + n²·J_m (``BenchParameters.tire_axis_*``; gear ratio n).
    """
    t = np.asarray(time, dtype=float)
    i = np.asarray(current, dtype=float)
    w1 = np.asarray(tire_speed, dtype=float)
    w2 = np.asarray(roller_speed, dtype=float)
    v = np.asarray(applied_voltage, dtype=float)
    mu = np.asarray(friction_coefficient, dtype=float)
    tl = np.asarray(load_torque, dtype=float)
    s = slip_velocity(w1, w2, tire_radius, roller_radius)
    # V is held over each period [t_k, t_k+1) (zero-order hold): integrate
    # V_k times the trapezoid of i, not a trapezoid of V·i across the jumps.
    electrical = float(np.sum(v[:-1] * 0.5 * (i[:-1] + i[1:]) * np.diff(t)))
    resistive = _trapezoid(armature_resistance * i * i, t)
    source = _trapezoid((torque_constant - back_emf_constant) * i * w1, t)
    viscous = _trapezoid(tire_viscous_friction * w1 * w1, t)
    load = _trapezoid(tl * w2, t)
    # The brake torque is held over each period like the voltage.
    brake_series = np.broadcast_to(np.asarray(brake_torque, dtype=float), t.shape)
    brake = float(np.sum(brake_series[:-1] * 0.5 * (w2[:-1] + w2[1:]) * np.diff(t)))
    contact = _trapezoid(mu * normal_load * s, t)
    stored = (
        0.5 * armature_inductance * i * i
        + 0.5 * tire_axis_inertia * w1 * w1
        + 0.5 * roller_inertia * w2 * w2
    )
    change = float(stored[-1] - stored[0])
    residual = change - (electrical - resistive + source - viscous - load - brake - contact)
    return EnergyBalance(
        electrical_input=electrical,
        resistive_loss=resistive,
        motor_model_source=source,
        tire_viscous_loss=viscous,
        roller_load_work=load,
        brake_work=brake,
        contact_dissipation=contact,
        stored_change=change,
        residual=residual,
        shaft_work=_trapezoid(torque_constant * i * w1, t),
    )


@dataclass(frozen=True)
class RunMetrics:
    """The per-run figures of docs/model.md §6.

    Attributes:
        roller_speed_error: ω̃2 [rad/s] metrics.
        slip_velocity_error: s̃ [m/s] metrics.
        current_error: z̃ [A] metrics (settling time included for completeness).
        peak_current: max |i| [A].
        peak_commanded_voltage: max |V| commanded by the law, unsaturated [V].
        peak_applied_voltage: max |V| applied [V].
        time_saturated: time the law's command was saturated [s].
        electrical_energy: ∫V·i dt with the applied voltage [J].
        energy: the full balance.
        motor_conservative: K_f = K_m for the plant's parameters; when False the run's
            notes carry the set's ``motor_note()``.
    """

    roller_speed_error: ErrorMetrics
    slip_velocity_error: ErrorMetrics
    current_error: ErrorMetrics
    peak_current: float
    peak_commanded_voltage: float
    peak_applied_voltage: float
    time_saturated: float
    electrical_energy: float
    energy: EnergyBalance
    motor_conservative: bool


def error_metrics(
    time: FloatArray, error: FloatArray, start_time: float | None = None
) -> ErrorMetrics:
    """RMS, peak and §6 settling time of one error signal."""
    return ErrorMetrics(
        rms(error), peak_magnitude(error), settling_time(time, error, start_time=start_time)
    )
