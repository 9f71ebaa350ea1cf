"""Offline runs of the bench: open loop for a voltage profile, or closed loop.

One loop serves both (:func:`simulate`): every control period T it takes the
measurement (ω1, ω2, i), asks the controller for a voltage command at that
instant, and holds it for T (zero-order hold) with
:meth:`BenchSimulator.step` — what the plant node does in real time.  An
open-loop profile is a controller that ignores the measurement
(:func:`voltage_profile_controller`).

Results are numpy arrays sampled at the control instants t_k = k·T,
k = 0…n: the state at t_k and the command issued at t_k (the last command is
computed but not applied).  :meth:`SimulationResult.to_csv` writes them.
"""

from __future__ import annotations

import csv
import math
from collections.abc import Callable
from dataclasses import dataclass, field
from pathlib import Path
from typing import TypedDict, Unpack

import numpy as np

from .dynamics import BenchMeasurement, EnergyLedger, is_finite_number
from .friction import FrictionModel
from .friction.base import FloatArray
from .parameters import BenchParameters
from .simulator import BenchSimulator, Integrator, clip_voltage_command

#: A controller: (time [s], measurement) → voltage command [V].
Controller = Callable[[float, BenchMeasurement], float]
#: A voltage profile: time [s] → voltage command [V].
VoltageProfile = Callable[[float], float]


def voltage_profile_controller(profile: VoltageProfile | float) -> Controller:
    """An open-loop "controller" that commands ``profile(t)`` (or a constant)."""
    if callable(profile):
        return lambda time, _measurement: profile(time)
    if not is_finite_number(profile):
        raise ValueError(f"a constant voltage profile must be a finite number, got {profile!r}")
    constant = float(profile)
    return lambda _time, _measurement: constant


@dataclass(frozen=True)
class InitialState:
    """Start of a run; ``friction_state=None`` = steady state for the initial (s, ω1)."""

    current: float = 0.0
    tire_speed: float = 0.0
    roller_speed: float = 0.0
    friction_state: FloatArray | None = None


#: Per-sample series of a run and their units, in CSV column order.
SERIES_UNITS = {
    "time": "s",
    "current": "A",
    "tire_speed": "rad/s",
    "roller_speed": "rad/s",
    "roller_surface_speed": "m/s",
    "slip_velocity": "m/s",
    "slip_ratio": "-",
    "friction_coefficient": "-",
    "voltage_command": "V",
    "voltage_applied": "V",
    "brake_torque": "N*m",
}


@dataclass
class SimulationResult:
    """Time series of one run (arrays of n + 1 samples) and its counters.

    Each series of :data:`SERIES_UNITS` is ``result.series[name]`` and also
    the attribute ``result.<name>``.
    """

    parameters: BenchParameters
    friction_model: str
    stateless_friction: bool
    integrator: str
    control_period: float
    series: dict[str, FloatArray]
    final_friction_state: FloatArray
    voltage_clip_count: int
    non_finite_command_count: int
    energy: EnergyLedger | None = None
    notes: list[str] = field(default_factory=list)

    def __getattr__(self, name: str) -> FloatArray:
        series: dict[str, FloatArray] = self.__dict__.get("series", {})
        if name in series:
            return series[name]
        raise AttributeError(name)

    def to_csv(self, path: str | Path) -> Path:
        """Write the series as CSV (header ``name [unit]``), one row per sample."""
        target = Path(path)
        names = list(SERIES_UNITS)
        with target.open("w", newline="", encoding="utf-8") as handle:
            writer = csv.writer(handle)
            writer.writerow([f"{name} [{SERIES_UNITS[name]}]" for name in names])
            columns = [self.series[name] for name in names]
            for row in zip(*columns, strict=True):
                writer.writerow([repr(float(value)) for value in row])
        return target

    def summary(self) -> str:
        """A short human-readable account of the run."""
        s = self.series
        p = self.parameters
        lines = [
            f"parameter set {p.name!r}, friction {self.friction_model}"
            + (" (stateless: steady-state map)" if self.stateless_friction else "")
            + f", {self.integrator} integrator, control period {self.control_period * 1e3:g} ms",
            f"duration {s['time'][-1]:.6g} s, {len(s['time'])} samples",
            f"roller surface speed {s['roller_surface_speed'][0]:.4g} -> "
            f"{s['roller_surface_speed'][-1]:.4g} m/s "
            f"(min {s['roller_surface_speed'].min():.4g}, max "
            f"{s['roller_surface_speed'].max():.4g})",
            f"slip velocity min {s['slip_velocity'].min():.4g}, max {s['slip_velocity'].max():.4g} "
            "m/s; "
            f"slip ratio min {s['slip_ratio'].min():.4g}, max {s['slip_ratio'].max():.4g}",
            f"friction coefficient min {s['friction_coefficient'].min():.4g}, max "
            f"{s['friction_coefficient'].max():.4g}",
            f"peak |current| {np.abs(s['current']).max():.4g} A, peak |applied voltage| "
            f"{np.abs(s['voltage_applied']).max():.4g} V",
            f"voltage commands clipped: {self.voltage_clip_count}, non-finite commands (0 V "
            "applied): "
            f"{self.non_finite_command_count}",
        ]
        if self.energy is not None:
            e = self.energy
            lines.append(
                f"energy: electrical in {e.electrical:.6g} J, stored change {e.stored_change:.6g} "
                "J, losses "
                f"{e.losses:.6g} J (resistive {e.resistive:.4g}, friction {e.friction:.4g}, roller "
                "load "
                f"{e.roller_load:.4g}, tire viscous {e.tire_viscous:.4g}, brake {e.brake:.4g})"
            )
            lines.append(
                f"energy created by the motor model (K_m - K_f) i w1: {e.motor_created:.6g} J; "
                f"balance residual {e.residual:.3g} J"
            )
        motor_note = p.motor_note()
        if motor_note is not None:
            lines.append(f"NOTE: {motor_note}")
        lines.extend(self.notes)
        return "\n".join(lines)


def simulate(
    params: BenchParameters,
    controller: Controller,
    duration: float,
    *,
    control_period: float = 1e-3,
    initial: InitialState | None = None,
    friction_model: FrictionModel | None = None,
    stateless_friction: bool = False,
    integrator: Integrator = "fixed_step",
    brake_torque: Callable[[float], float] | float = 0.0,
    track_energy: bool = True,
) -> SimulationResult:
    """Run the bench for ``duration`` [s] under ``controller`` with a zero-order hold.

    Args:
        params: the bench.
        controller: (t, measurement) → voltage command; open loop via
            :func:`voltage_profile_controller`.
        duration: run length [s]; rounded to a whole number of periods.
        control_period: T [s].
        initial: start state (default: at rest, friction state steady).
        friction_model: default ``make_friction_model(params)``.
        stateless_friction: μ from the model's steady-state map.
        integrator: ``"fixed_step"`` (the real-time one) or ``"adaptive"``.
        brake_torque: roller brake/disturbance torque [N·m], constant or a
            function of time held over each period like the voltage.
        track_energy: integrate the energy balance (:class:`EnergyLedger`).
    """
    if not (is_finite_number(duration) and duration > 0.0):
        raise ValueError(f"duration must be a finite number > 0 s, got {duration!r}")
    if not (is_finite_number(control_period) and 0.0 < control_period <= duration):
        raise ValueError(f"control_period must be in (0, duration] s, got {control_period!r}")
    periods = max(1, round(duration / control_period))
    if not math.isclose(periods * control_period, duration, rel_tol=1e-9):
        raise ValueError(
            f"duration {duration} s is not a whole number of control periods of {control_period} s"
        )
    brake = (
        brake_torque if callable(brake_torque) else (lambda _t, value=float(brake_torque): value)
    )
    sim = BenchSimulator(
        params,
        friction_model,
        stateless_friction=stateless_friction,
        integrator=integrator,
        track_energy=track_energy,
    )
    start = initial or InitialState()
    sim.reset(
        current=start.current,
        tire_speed=start.tire_speed,
        roller_speed=start.roller_speed,
        friction_state=start.friction_state,
    )
    samples = periods + 1
    series = {name: np.empty(samples) for name in SERIES_UNITS}
    for k in range(samples):
        t = k * control_period
        state = sim.state
        command = controller(t, state.measurement())
        series["time"][k] = t
        series["current"][k] = state.current
        series["tire_speed"][k] = state.tire_speed
        series["roller_speed"][k] = state.roller_speed
        series["roller_surface_speed"][k] = state.roller_surface_speed
        series["slip_velocity"][k] = state.slip_velocity
        series["slip_ratio"][k] = state.slip_ratio
        series["friction_coefficient"][k] = state.friction_coefficient
        series["voltage_command"][k] = command if is_finite_number(command) else math.nan
        series["brake_torque"][k] = brake(t)
        if k < periods:
            sim.brake_torque = series["brake_torque"][k]
            series["voltage_applied"][k] = sim.step(command, control_period)
        else:
            series["voltage_applied"][k] = clip_voltage_command(command, params.supply_voltage)[0]
    return SimulationResult(
        parameters=params,
        friction_model=sim.friction_model.name,
        stateless_friction=stateless_friction,
        integrator=integrator,
        control_period=float(control_period),
        series=series,
        final_friction_state=sim.friction_state,
        voltage_clip_count=sim.voltage_clip_count,
        non_finite_command_count=sim.non_finite_command_count,
        energy=sim.energy_ledger() if track_energy else None,
    )


class SimulationOptions(TypedDict, total=False):
    """The keyword options of :func:`simulate` (each documented there)."""

    control_period: float
    initial: InitialState | None
    friction_model: FrictionModel | None
    stateless_friction: bool
    integrator: Integrator
    brake_torque: Callable[[float], float] | float
    track_energy: bool


def simulate_open_loop(
    params: BenchParameters,
    voltage: VoltageProfile | float,
    duration: float,
    **options: Unpack[SimulationOptions],
) -> SimulationResult:
    """:func:`simulate` with an open-loop voltage profile (callable of t, or a constant)."""
    return simulate(params, voltage_profile_controller(voltage), duration, **options)
