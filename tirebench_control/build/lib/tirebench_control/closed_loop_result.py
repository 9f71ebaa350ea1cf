"""What a closed-loop run records: its per-sample series, their units, the §6 figures.

The series of :func:`tirebench_control.closed_loop.run_closed_loop` (docs/model.md §6:
states, references, μ, λ, commanded and applied voltage, i*, z̃, s̃, ω̃2, W) and the
per-run metrics from them (:func:`compute_metrics`, also what the analysis of a
recorded run computes).  The plant's own series and units are the open loop's
(:data:`tirebench_model.simulation.SERIES_UNITS`); the controller adds its own.
"""

from __future__ import annotations

from collections.abc import Mapping
from dataclasses import dataclass, field

import numpy as np
from numpy.typing import NDArray

from tirebench_control.metrics import RunMetrics, energy_balance, error_metrics, peak_magnitude
from tirebench_model.dynamics import EnergyLedger
from tirebench_model.parameters import BenchParameters
from tirebench_model.simulation import SERIES_UNITS as OPEN_LOOP_UNITS

FloatArray = NDArray[np.float64]

#: Units of the series the controller adds to the plant's (:data:`OPEN_LOOP_UNITS`).
_CLOSED_LOOP_UNITS = {
    "load_torque": "N*m",
    "voltage_unsaturated": "V",
    "saturated": "-",
    "roller_speed_error": "rad/s",
    "slip_velocity_error": "m/s",
    "slip_reference": "m/s",
    "current_reference": "A",
    "current_error": "A",
    "current_reference_rate": "A/s",
    "lyapunov": "A^2",
    "estimated_friction": "-",
    "friction_state_estimate": "m",
    "friction_innovation": "-",
}
#: The controller's series, as :class:`~tirebench_control.signals.ControlOutput` names them.
_CONTROL_SERIES = (
    "roller_speed_error",
    "slip_velocity_error",
    "slip_reference",
    "current_reference",
    "current_error",
    "current_reference_rate",
    "lyapunov",
    "estimated_friction",
    "friction_state_estimate",
    "friction_innovation",
)
#: Per-sample series of a closed-loop run, with units (reference fields are
#: stored separately, under their own names, in ``ClosedLoopResult.reference``).
SERIES_UNITS: dict[str, str] = {
    name: {**OPEN_LOOP_UNITS, **_CLOSED_LOOP_UNITS}[name]
    for name in (
        "time",
        "current",
        "tire_speed",
        "roller_speed",
        "roller_surface_speed",
        "slip_velocity",
        "slip_ratio",
        "friction_coefficient",
        "load_torque",
        "brake_torque",
        "voltage_command",
        "voltage_unsaturated",
        "voltage_applied",
        "saturated",
        *_CONTROL_SERIES,
    )
}

#: Extra series of a run with a safety supervisor (``run_closed_loop(supervisor=...)``), as the
#: plant node's ``PlantState`` k carries them: the trip flags after checking sample k, the flags
#: of the period that ended at t_k and the cumulative counters (counts).
SAFETY_SERIES: tuple[str, ...] = (
    "over_current_tripped",
    "over_speed_tripped",
    "voltage_clipped",
    "command_rejected",
    "command_timeout",
    "clipped_commands",
    "rejected_commands",
    "timed_out_steps",
)


@dataclass
class ClosedLoopResult:
    """One closed-loop run.

    Attributes:
        parameters: the plant's bench parameters.
        controller_kind: the law's family, ``controller.kind`` (``"backstepping"``, ``"pi"``).
        controller_description: gains and options, one line.
        plant_friction: the plant's friction model name (+ "(stateless)").
        controller_friction: the controller's map name ("" if none).
        control_period: T [s].
        series: per-sample arrays, see :data:`SERIES_UNITS`.
        reference: the reference samples on the same grid (ReferenceSamples
            field names).
        metrics: docs/model.md §6 figures.
        voltage_clip_count / non_finite_command_count: the plant's counters.
        notes: remarks every report must carry (non-conservative motor, ...).
        plant_energy: the plant integrator's own energy ledger (``track_energy``).
    """

    parameters: BenchParameters
    controller_kind: str
    controller_description: str
    plant_friction: str
    controller_friction: str
    control_period: float
    series: dict[str, FloatArray]
    reference: dict[str, FloatArray]
    metrics: RunMetrics
    voltage_clip_count: int
    non_finite_command_count: int
    notes: list[str] = field(default_factory=list)
    plant_energy: EnergyLedger | None = None

    def __getattr__(self, name: str) -> FloatArray:
        series: dict[str, FloatArray] = self.__dict__.get("series", {})
        if name in series:
            return series[name]
        raise AttributeError(name)

    def summary(self) -> str:
        """The §6 figures in a few lines, with the notes."""
        m = self.metrics
        lines = [
            f"{self.controller_description}; plant {self.plant_friction}, controller map "
            f"{self.controller_friction or '-'}, T = {self.control_period * 1e3:g} ms, parameter "
            "set "
            f"'{self.parameters.name}'",
            f"roller speed error: RMS {m.roller_speed_error.rms:.4g} rad/s, peak "
            f"{m.roller_speed_error.peak:.4g} "
            f"rad/s, settling {m.roller_speed_error.settling_time:.4g} s",
            f"slip error: RMS {m.slip_velocity_error.rms:.4g} m/s, peak "
            f"{m.slip_velocity_error.peak:.4g} m/s, "
            f"settling {m.slip_velocity_error.settling_time:.4g} s",
            f"current error: RMS {m.current_error.rms:.4g} A, peak {m.current_error.peak:.4g} A",
            f"peak current {m.peak_current:.4g} A, peak voltage commanded "
            f"{m.peak_commanded_voltage:.4g} V, "
            f"applied {m.peak_applied_voltage:.4g} V, time saturated {m.time_saturated:.4g} s",
            f"electrical energy {m.electrical_energy:.5g} J; motor-model source "
            f"{m.energy.motor_model_source:.5g} J; "
            f"contact dissipation {m.energy.contact_dissipation:.5g} J; balance residual "
            f"{m.energy.residual:.3g} J",
        ]
        lines.extend(self.notes)
        return "\n".join(lines)


def compute_metrics(
    params: BenchParameters, series: Mapping[str, FloatArray], control_period: float
) -> RunMetrics:
    """docs/model.md §6 per-run figures from a run's series."""
    t = series["time"]
    applied = series["voltage_applied"]
    return RunMetrics(
        roller_speed_error=error_metrics(t, series["roller_speed_error"]),
        slip_velocity_error=error_metrics(t, series["slip_velocity_error"]),
        current_error=error_metrics(t, series["current_error"]),
        peak_current=peak_magnitude(series["current"]),
        peak_commanded_voltage=peak_magnitude(series["voltage_unsaturated"]),
        peak_applied_voltage=peak_magnitude(applied[:-1]),
        time_saturated=float(np.sum(series["saturated"][:-1])) * control_period,
        electrical_energy=float(
            np.sum(
                applied[:-1] * 0.5 * (series["current"][:-1] + series["current"][1:]) * np.diff(t)
            )
        ),
        energy=energy_balance(
            t,
            series["current"],
            series["tire_speed"],
            series["roller_speed"],
            applied,
            series["friction_coefficient"],
            series["load_torque"],
            brake_torque=series["brake_torque"],
            armature_resistance=params.armature_resistance,
            armature_inductance=params.armature_inductance,
            torque_constant=params.tire_axis_torque_constant,
            back_emf_constant=params.tire_axis_back_emf_constant,
            tire_viscous_friction=params.tire_viscous_friction,
            tire_axis_inertia=params.tire_axis_inertia,
            roller_inertia=params.roller_inertia,
            normal_load=params.normal_load,
            tire_radius=params.tire_radius,
            roller_radius=params.roller_radius,
        ),
        motor_conservative=params.is_motor_conservative,
    )
