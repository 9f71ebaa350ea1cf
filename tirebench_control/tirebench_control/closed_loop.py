"""The closed loop: plant + reference + controller, sampled with a zero-order hold.

:func:`run_closed_loop` is the one closed-loop function of the project.  Every
control period T, at t_k = k·T (k = 0 … K on the trajectory's step grid):

1. the measurement (ω1, ω2, i) is read from the plant state;
2. the reference sample of step k is taken (the trajectory evaluated at t_k:
   the same function, on the same grid, as the trajectory node);
3. the controller turns the two into a voltage command;
4. ``BenchSimulator.step(command, T)`` holds that command for the period
   (the plant clips it to ±V_s and refuses a non-finite one).

That is what the plant, trajectory and controller nodes do in lockstep over
DDS, so such a run can equal this one sample for sample.  The last command
(at t_K) is computed and recorded but not applied.

The result holds per-sample series (docs/model.md §6: states, references, μ, λ,
commanded and applied voltage, i*, z̃, s̃, ω̃2, W) and the per-run metrics
(:mod:`tirebench_control.metrics`).  Reports made with a parameter set whose
motor constants differ (K_f ≠ K_m, the `bench` set) say so.
"""

from __future__ import annotations

import math
from collections.abc import Callable, Mapping, Sequence
from dataclasses import dataclass, field

import numpy as np
from numpy.typing import NDArray

from tirebench_control.input_guard import Controller
from tirebench_control.metrics import RunMetrics, energy_balance, error_metrics, peak_magnitude
from tirebench_control.signals import REFERENCE_FIELDS, Measurement, ReferencePoint
from tirebench_model.dynamics import EnergyLedger
from tirebench_model.friction.base import FrictionModel
from tirebench_model.parameters import BenchParameters
from tirebench_model.roller_load import roller_load_torque
from tirebench_model.safety import SafetySupervisor
from tirebench_model.simulation import InitialState
from tirebench_model.simulator import BenchSimulator, Integrator
from tirebench_trajectory.initial_state import BenchStart

FloatArray = NDArray[np.float64]

#: Per-sample series of a closed-loop run, with units (reference fields are
#: stored separately, under their own names, in ``ClosedLoopResult.reference``).
SERIES_UNITS: dict[str, str] = {
    "time": "s",
    "current": "A",
    "tire_speed": "rad/s",
    "roller_speed": "rad/s",
    "roller_surface_speed": "m/s",
    "slip_velocity": "m/s",
    "slip_ratio": "-",
    "friction_coefficient": "-",
    "load_torque": "N*m",
    "brake_torque": "N*m",
    "voltage_command": "V",
    "voltage_unsaturated": "V",
    "voltage_applied": "V",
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



@dataclass(frozen=True)
class StateKick:
    """An instantaneous change of the plant state before the command of step ``step``.

    The friction state is left as it is (the bristles do not jump), so a kick
    of the tire speed is a step in slip that the friction model must follow
    dynamically.

    Attributes:
        step: the control step k at whose instant t_k the kick happens.
        tire_speed: Δω1 [rad/s].
        roller_speed: Δω2 [rad/s].
        current: Δi [A].
    """

    step: int
    tire_speed: float = 0.0
    roller_speed: float = 0.0
    current: float = 0.0

    @classmethod
    def slip(cls, step: int, slip_change: float, params: BenchParameters) -> StateKick:
        """A kick of the slip s by ``slip_change`` [m/s] through the tire speed (Δω1 = −Δs/R1)."""
        return cls(step=step, tire_speed=-slip_change / params.tire_radius)


@dataclass
class ClosedLoopResult:
    """One closed-loop run.

    Attributes:
        parameters: the plant's bench parameters.
        controller_kind: ``"backstepping"`` or ``"pi"`` (``controller.kind``).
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


def reset_controller(controller: Controller, start_mode: str = "steady") -> None:
    """Reset for a run starting ``steady`` or ``cold``; controllers without a start-dependent state
    ignore it."""
    if getattr(controller, "observer", None) is not None or hasattr(controller, "controller"):
        controller.reset(start_mode)  # type: ignore[call-arg]
    else:
        controller.reset()


def describe_controller(controller: Controller) -> str:
    """One line naming the controller type and its gains."""
    gains = getattr(controller, "gains", None)
    if gains is None:
        return controller.kind
    fields = ", ".join(f"{k}={v}" for k, v in vars(gains).items())
    settings = getattr(controller, "observer_settings", None)
    if settings is not None and settings.enabled:
        observer = getattr(controller, "observer")  # noqa: B009 (only laws with an observer)
        fields += (
            f"; observer {settings.kind} ({observer.model.name}"
            + (f", N={observer.model.cell_count}" if observer.distributed else "")
            + (
                f", L_o={settings.injection_gain:g}, tau={settings.innovation_time_constant:g} s"
                if settings.kind == "injection"
                else ""
            )
            + ")"
        )
    return f"{controller.kind} ({fields})"


def run_closed_loop(
    params: BenchParameters,
    reference: Mapping[str, Sequence[float]] | object,
    controller: Controller,
    *,
    control_period: float = 1e-3,
    initial: InitialState | BenchStart,
    plant_friction: FrictionModel | None = None,
    stateless_friction: bool = False,
    integrator: Integrator = "fixed_step",
    kicks: Sequence[StateKick] = (),
    brake_torque: Callable[[float], float] | float = 0.0,
    steps: int | None = None,
    track_energy: bool = False,
    controller_schedule: Sequence[tuple[int, Controller]] = (),
    start_mode: str | None = None,
    supervisor: SafetySupervisor | None = None,
) -> ClosedLoopResult:
    """Run the closed loop over the reference's step grid (module docstring).

    Args:
        params: the plant's bench.
        reference: the reference on the step grid t_k = k·T — a
            ``ReferenceSamples`` (e.g. ``trajectory.sample_steps(T)``) or any
            object/mapping with the reference field names as equal-length
            arrays; sample k is used at step k.
        controller: an object with ``compute(measurement, reference)`` and
            ``reset()``; reset at the start.
        control_period: T [s]; must equal the reference's sample spacing and,
            for a controller with its own ``control_period`` (PI), that one.
        initial: the plant's start (``tirebench_trajectory.initial_state``).
        plant_friction: the plant's friction model (default: the one of ``params``).
        stateless_friction: plant μ from its model's steady-state map.
        integrator: the plant's integrator, ``"fixed_step"`` or ``"adaptive"``.
        kicks: instantaneous state changes (tests of the dynamic response).
        brake_torque: roller brake torque [N·m], constant or a function of t,
            held over each period.
        steps: run only the first ``steps`` periods (default: the whole grid).
        track_energy: also integrate the energy terms inside the plant's
            integrator (``ClosedLoopResult.plant_energy``), a second account
            of the balance next to the one from the samples.
        controller_schedule: ``(k, controller)`` pairs: from step k on the loop
            runs that controller (same kind, other gains), which takes over the
            running one's state (:func:`tirebench_control.controller_factory.retune`)
            — what the controller node does when a gain is changed mid-run and
            applied from the announced step k.
        start_mode: ``steady`` | ``cold``, told to the controller at reset (its
            friction-state observer starts from it, docs/model.md §5.1); default:
            ``cold`` when ``initial`` carries an all-zero friction state, else ``steady``.
        supervisor: the plant's safety rules (:mod:`tirebench_model.safety`), applied as the
            plant node applies them in lockstep: sample k checked (a trip latches 0 V), the
            command received and decided at t_k; the applied voltage is the supervisor's.  The
            series then also hold :data:`SAFETY_SERIES`.  Default: none (the plant only clips).

    Raises:
        ValueError: bad period, reference grid or controller period.
    """
    if not (math.isfinite(control_period) and control_period > 0.0):
        raise ValueError(f"control_period must be a finite number > 0 s, got {control_period!r}")
    ref = {name: np.asarray(_field(reference, name), dtype=float) for name in REFERENCE_FIELDS}
    count = ref["time"].size
    for name, values in ref.items():
        if values.ndim != 1 or values.size != count:
            raise ValueError(
                f"reference field '{name}' must be a 1-D array of {count} samples, got "
                f"{values.shape}"
            )
    if count < 2:
        raise ValueError("the reference needs at least 2 samples (one period)")
    expected = np.arange(count) * control_period
    if not np.allclose(ref["time"], expected, rtol=0.0, atol=1e-9 * max(1.0, expected[-1])):
        raise ValueError(
            f"reference times must be the step grid t_k = k*{control_period:g} s starting at 0; "
            "got "
            f"t_0 = {ref['time'][0]:g} s, t_1 = {ref['time'][1]:g} s"
        )
    own_period = getattr(controller, "control_period", None)
    if own_period is not None and not math.isclose(own_period, control_period, rel_tol=1e-12):
        raise ValueError(
            f"the {controller.kind} controller integrates with control_period {own_period:g} s but "
            "the loop "
            f"runs at {control_period:g} s; build it with the loop's period"
        )
    periods = count - 1 if steps is None else int(steps)
    if not 1 <= periods <= count - 1:
        raise ValueError(f"steps must be in [1, {count - 1}], got {steps!r}")
    samples = periods + 1
    kick_at: dict[int, list[StateKick]] = {}
    for kick in kicks:
        if not 0 <= kick.step <= periods:
            raise ValueError(f"kick at step {kick.step} is outside the run's steps 0…{periods}")
        kick_at.setdefault(kick.step, []).append(kick)
    brake = (
        brake_torque if callable(brake_torque) else (lambda _t, value=float(brake_torque): value)
    )
    switch_at: dict[int, Controller] = {}
    for step, scheduled in controller_schedule:
        if not 0 <= step <= periods or step in switch_at:
            raise ValueError(
                f"controller schedule step {step} is outside the run's steps 0…{periods} "
                "or given twice"
            )
        if scheduled.kind != controller.kind:
            raise ValueError(
                f"the schedule switches a {controller.kind} controller to a {scheduled.kind} one"
            )
        switch_at[step] = scheduled

    sim = BenchSimulator(
        params,
        plant_friction,
        stateless_friction=stateless_friction,
        integrator=integrator,
        track_energy=track_energy,
    )
    sim.reset(
        current=initial.current,
        tire_speed=initial.tire_speed,
        roller_speed=initial.roller_speed,
        friction_state=initial.friction_state,
    )
    if start_mode is None:
        state0 = initial.friction_state
        start_mode = "cold" if state0 is not None and not np.any(np.asarray(state0)) else "steady"
    reset_controller(controller, start_mode)

    columns = {name: ref[name][:samples].tolist() for name in REFERENCE_FIELDS}
    out = {name: np.empty(samples) for name in SERIES_UNITS}
    if supervisor is not None:
        supervisor.reset()
        out.update({name: np.zeros(samples) for name in SAFETY_SERIES})
        last_status = None
    for k in range(samples):
        if k in switch_at:
            from tirebench_control.controller_factory import retune

            retune(controller, switch_at[k])
            controller = switch_at[k]
        for kick in kick_at.get(k, ()):
            sim.current += kick.current
            sim.tire_speed += kick.tire_speed
            sim.roller_speed += kick.roller_speed
        t = k * control_period
        state = sim.state
        if supervisor is not None:
            supervisor.check_measurements(state.current, state.tire_speed, state.roller_speed)
            out["over_current_tripped"][k] = supervisor.over_current_tripped
            out["over_speed_tripped"][k] = supervisor.over_speed_tripped
            if last_status is not None:
                out["voltage_clipped"][k] = last_status.voltage_clipped
                out["command_rejected"][k] = last_status.command_rejected
                out["command_timeout"][k] = last_status.command_timeout
            out["clipped_commands"][k] = supervisor.counters.clipped_commands
            out["rejected_commands"][k] = supervisor.counters.rejected_commands
            out["timed_out_steps"][k] = supervisor.counters.timed_out_steps
        measurement = Measurement(state.tire_speed, state.roller_speed, state.current, t)
        point = ReferencePoint(*(columns[name][k] for name in REFERENCE_FIELDS))
        command = controller.compute(measurement, point)
        out["time"][k] = t
        out["current"][k] = state.current
        out["tire_speed"][k] = state.tire_speed
        out["roller_speed"][k] = state.roller_speed
        out["roller_surface_speed"][k] = state.roller_surface_speed
        out["slip_velocity"][k] = state.slip_velocity
        out["slip_ratio"][k] = state.slip_ratio
        out["friction_coefficient"][k] = state.friction_coefficient
        out["voltage_command"][k] = command.voltage
        out["voltage_unsaturated"][k] = command.voltage_unsaturated
        out["saturated"][k] = float(command.saturated)
        out["roller_speed_error"][k] = command.roller_speed_error
        out["slip_velocity_error"][k] = command.slip_velocity_error
        out["slip_reference"][k] = command.slip_reference
        out["current_reference"][k] = command.current_reference
        out["current_error"][k] = command.current_error
        out["current_reference_rate"][k] = command.current_reference_rate
        out["lyapunov"][k] = command.lyapunov
        out["estimated_friction"][k] = command.estimated_friction
        out["friction_state_estimate"][k] = command.friction_state_estimate
        out["friction_innovation"][k] = command.friction_innovation
        out["brake_torque"][k] = float(brake(t))
        if k < periods:
            sim.brake_torque = out["brake_torque"][k]
            voltage = command.voltage
            if supervisor is not None:
                supervisor.receive_command(voltage, t)
                last_status = supervisor.decide(t)
                if last_status.command_timeout:
                    supervisor.count_timeout()
                voltage = last_status.applied_voltage
            out["voltage_applied"][k] = sim.step(voltage, control_period)
        else:
            out["voltage_applied"][k] = sim.applied_voltage_for(command.voltage)
    out["load_torque"][:] = roller_load_torque(params, out["roller_speed"])

    reference_used = {name: ref[name][:samples].copy() for name in REFERENCE_FIELDS}
    motor_note = params.motor_note()
    notes = [] if motor_note is None else [motor_note]
    if kicks:
        notes.append(
            "state kicks at steps "
            + ", ".join(str(k.step) for k in kicks)
            + ": the energy balance residual "
            "includes the kicks' energy"
        )
    if switch_at:
        notes.append(
            "controller retuned at steps "
            + ", ".join(str(k) for k in sorted(switch_at))
            + "; the description gives the last gains"
        )
    friction_map = getattr(controller, "friction_map", None)
    return ClosedLoopResult(
        parameters=params,
        controller_kind=controller.kind,
        controller_description=describe_controller(controller),
        plant_friction=sim.friction_model.name + (" (stateless)" if stateless_friction else ""),
        controller_friction=getattr(friction_map, "name", ""),
        control_period=float(control_period),
        series=out,
        reference=reference_used,
        metrics=compute_metrics(params, out, control_period),
        voltage_clip_count=sim.voltage_clip_count,
        non_finite_command_count=sim.non_finite_command_count,
        notes=notes,
        plant_energy=sim.energy_ledger() if track_energy else None,
    )


def initial_state_with_errors(
    reference: Mapping[str, Sequence[float]] | object,
    params: BenchParameters,
    controller: Controller,
    *,
    slip_error: float = 0.0,
    current_error: float = 0.0,
    roller_speed_error: float = 0.0,
) -> InitialState:
    """A start off the reference by given errors: s̃(0), z̃(0), ω̃2(0) (friction state steady).

    ω2(0) = ω2d(0) + ω̃2(0); ω1(0) from s(0) = s_d(0) + s̃(0); i(0) = i*(0) + z̃(0),
    where i* is the controller's current reference at that state (i* does
    not depend on i).  The controller is reset afterwards.  With k_ω > 0 the
    slip error is relative to s_d, not to the shifted s_ref.
    """

    def first(name: str) -> float:
        return float(np.asarray(_field(reference, name), dtype=float)[0])

    point = ReferencePoint(*(first(name) for name in REFERENCE_FIELDS))
    roller_speed = point.roller_speed + roller_speed_error
    slip = point.slip_velocity + slip_error
    tire_speed = (params.roller_radius * roller_speed - slip) / params.tire_radius
    controller.reset()
    probe = controller.compute(Measurement(tire_speed, roller_speed, point.current, 0.0), point)
    controller.reset()
    return InitialState(
        current=probe.current_reference + current_error,
        tire_speed=tire_speed,
        roller_speed=roller_speed,
    )


def _field(source: Mapping[str, Sequence[float]] | object, name: str) -> Sequence[float]:
    value: Sequence[float]
    if isinstance(source, Mapping):
        if name not in source:
            raise ValueError(f"reference is missing field '{name}'")
        value = source[name]
        return value
    if not hasattr(source, name):
        raise ValueError(f"reference is missing field '{name}'")
    value = getattr(source, name)
    return value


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
