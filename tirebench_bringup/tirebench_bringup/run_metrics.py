"""A recorded run's docs/model.md §6 metrics, computed as the offline closed loop computes them.

The joined signals (:class:`RunSignals`) become the per-sample series of
:func:`tirebench_control.closed_loop.run_closed_loop` (:func:`closed_loop_series`),
and the metrics are those of the controller library's own function,
:func:`tirebench_control.closed_loop.compute_metrics`, so a lockstep recording
and the offline run of the same maneuver give the same numbers.  An invalid
run is measured over its valid part only: the steps before its first
invalidating event (:func:`measured_part`).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from tirebench_bringup.run_analysis import RunSignals
from tirebench_bringup.run_signals import valid_part
from tirebench_bringup.verdict import Verdict
from tirebench_control.closed_loop import SERIES_UNITS, compute_metrics
from tirebench_control.metrics import RunMetrics
from tirebench_model.parameters import BenchParameters
from tirebench_model.roller_load import roller_load_torque


def closed_loop_series(signals: RunSignals, params: BenchParameters) -> dict[str, np.ndarray]:
    """The series of :func:`tirebench_control.closed_loop.run_closed_loop` (``SERIES_UNITS`` names).

    The voltage held over the last period is the last command clipped to ±V_s, as the
    offline loop computes it.  ``brake_torque`` is zero: ``PlantState`` carries no brake
    torque, and the plant node applies none.  Series the messages do not carry (e.g.
    di*/dt) are NaN; the §6 metrics do not use them.
    """
    p, c = signals.plant, signals.controller
    command = c["voltage"]
    last = command[-1]
    last_applied = (
        float(np.clip(last, -params.supply_voltage, params.supply_voltage))
        if math.isfinite(last)
        else 0.0
    )
    applied = np.concatenate([signals.applied_next[:-1], [last_applied]])
    series: dict[str, np.ndarray] = {
        "time": signals.time,
        "current": p["current"],
        "tire_speed": p["tire_speed"],
        "roller_speed": p["roller_speed"],
        "roller_surface_speed": p["roller_surface_speed"],
        "slip_velocity": p["slip_velocity"],
        "slip_ratio": p["slip_ratio"],
        "friction_coefficient": p["friction_coefficient"],
        "load_torque": roller_load_torque(params, p["roller_speed"]),
        "voltage_command": command,
        "voltage_unsaturated": c["unsaturated_voltage"],
        "voltage_applied": applied,
        "saturated": c["saturated"].astype(np.float64),
        "roller_speed_error": c["roller_speed_error"],
        "slip_velocity_error": c["slip_velocity_error"],
        # s̃ = s − s_ref, so s_ref is recovered exactly (= s_d unless k_ω > 0).
        "slip_reference": p["slip_velocity"] - c["slip_velocity_error"],
        "current_reference": c["virtual_current"],
        "current_error": c["current_error"],
        "lyapunov": c["lyapunov"],
        "estimated_friction": c["estimated_friction_coefficient"],
        # bags recorded before the observer fields existed carry neither: NaN (setdefault below)
        **{
            name: c[name]
            for name in ("friction_state_estimate", "friction_innovation")
            if name in c
        },
        "brake_torque": np.zeros(len(signals)),
    }
    for name in SERIES_UNITS:
        series.setdefault(name, np.full(len(signals), np.nan))
    return series


def run_metrics(signals: RunSignals, params: BenchParameters) -> RunMetrics:
    """docs/model.md §6 metrics, computed by the controller library (the offline loop's
    function).
    """
    return compute_metrics(params, closed_loop_series(signals, params), signals.control_period)


@dataclass(frozen=True)
class MeasuredPart:
    """The part of a run its metrics cover.

    Attributes:
        signals: the signals of the valid part; None when no metric can be computed.
        unavailable: why not, when ``signals`` is None.
    """

    signals: RunSignals | None
    unavailable: str = ""

    @property
    def steps(self) -> tuple[int, int] | None:
        """First and last plant step the metrics cover."""
        if self.signals is None:
            return None
        return int(self.signals.step[0]), int(self.signals.step[-1])


def measured_part(signals: RunSignals, verdict: Verdict | None) -> MeasuredPart:
    """The whole run when it is valid (or has no verdict), else the steps before its first
    invalidating event."""
    if verdict is None or verdict.valid:
        return MeasuredPart(signals)
    end = verdict.first_invalid_step
    if end is None:
        return MeasuredPart(
            None,
            "the run is invalid ("
            + ", ".join(verdict.invalidating)
            + ") and its verdict does not say from which step",
        )
    part = valid_part(signals, end)
    if part is None:
        return MeasuredPart(
            None,
            f"fewer than two steps of the maneuver come before the first invalidating "
            f"event (step {end})",
        )
    return MeasuredPart(part)
