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
motor is not energy-conserving carry its statement,
:meth:`~tirebench_model.parameters.BenchParameters.motor_note`.
"""

from __future__ import annotations

import math
from collections.abc import Callable, Mapping, Sequence
from dataclasses import dataclass

import numpy as np

from tirebench_control.closed_loop_result import (
    SAFETY_SERIES,
    SERIES_UNITS,
    ClosedLoopResult,
    FloatArray,
    compute_metrics,
)
from tirebench_control.controller import Controller
from tirebench_control.signals import REFERENCE_FIELDS, ControlOutput, Measurement, ReferencePoint
from tirebench_model.dynamics import BenchState
from tirebench_model.friction.base import FrictionModel
from tirebench_model.parameters import BenchParameters
from tirebench_model.roller_load import roller_load_torque
from tirebench_model.safety import SafetyStatus, SafetySupervisor
from tirebench_model.simulation import InitialState
from tirebench_model.simulator import BenchSimulator, Integrator
from tirebench_trajectory.initial_state import BenchStart

__all__ = [
    "SAFETY_SERIES",
    "SERIES_UNITS",
    "ClosedLoopResult",
    "StateKick",
    "compute_metrics",
    "initial_state_with_errors",
    "run_closed_loop",
]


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
        controller: the law (:class:`~tirebench_control.controller.Controller`); reset at the
            start.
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
    ref = _reference_grid(reference, control_period)
    _check_own_period(controller, control_period)
    count = ref["time"].size
    periods = count - 1 if steps is None else int(steps)
    if not 1 <= periods <= count - 1:
        raise ValueError(f"steps must be in [1, {count - 1}], got {steps!r}")
    kick_at = _kicks_by_step(kicks, periods)
    brake = (
        brake_torque if callable(brake_torque) else (lambda _t, value=float(brake_torque): value)
    )
    switch_at = _schedule_by_step(controller_schedule, controller, periods)

    sim = _plant(params, initial, plant_friction, stateless_friction, integrator, track_energy)
    controller.reset(_start_mode(initial, start_mode))

    loop = _Loop(sim, ref, control_period, periods, brake, supervisor)
    last = loop.run(controller, kick_at, switch_at)
    out = loop.out
    out["load_torque"][:] = roller_load_torque(params, out["roller_speed"])
    friction_map = last.friction_map
    return ClosedLoopResult(
        parameters=params,
        controller_kind=last.kind,
        controller_description=last.describe(),
        plant_friction=sim.friction_model.name + (" (stateless)" if stateless_friction else ""),
        controller_friction="" if friction_map is None else friction_map.name,
        control_period=float(control_period),
        series=out,
        reference={name: ref[name][: periods + 1].copy() for name in REFERENCE_FIELDS},
        metrics=compute_metrics(params, out, control_period),
        voltage_clip_count=sim.voltage_clip_count,
        non_finite_command_count=sim.non_finite_command_count,
        notes=_notes(params, kicks, switch_at),
        plant_energy=sim.energy_ledger() if track_energy else None,
    )


def _plant(
    params: BenchParameters,
    initial: InitialState | BenchStart,
    friction: FrictionModel | None,
    stateless_friction: bool,
    integrator: Integrator,
    track_energy: bool,
) -> BenchSimulator:
    """The plant of the loop, at its start."""
    sim = BenchSimulator(
        params,
        friction,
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
    return sim


def _start_mode(initial: InitialState | BenchStart, start_mode: str | None) -> str:
    """``start_mode``, else ``cold`` for an all-zero initial friction state, else ``steady``."""
    if start_mode is not None:
        return start_mode
    state0 = initial.friction_state
    return "cold" if state0 is not None and not np.any(np.asarray(state0)) else "steady"


def _reference_grid(
    reference: Mapping[str, Sequence[float]] | object, control_period: float
) -> dict[str, FloatArray]:
    """The reference fields as arrays, checked to lie on the step grid t_k = k·T."""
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
    return ref


def _check_own_period(controller: Controller, control_period: float) -> None:
    own_period = controller.control_period
    if own_period is not None and not math.isclose(own_period, control_period, rel_tol=1e-12):
        raise ValueError(
            f"the {controller.kind} controller integrates with control_period {own_period:g} s but "
            "the loop "
            f"runs at {control_period:g} s; build it with the loop's period"
        )


def _kicks_by_step(kicks: Sequence[StateKick], periods: int) -> dict[int, list[StateKick]]:
    kick_at: dict[int, list[StateKick]] = {}
    for kick in kicks:
        if not 0 <= kick.step <= periods:
            raise ValueError(f"kick at step {kick.step} is outside the run's steps 0…{periods}")
        kick_at.setdefault(kick.step, []).append(kick)
    return kick_at


def _schedule_by_step(
    schedule: Sequence[tuple[int, Controller]], controller: Controller, periods: int
) -> dict[int, Controller]:
    switch_at: dict[int, Controller] = {}
    for step, scheduled in schedule:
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
    return switch_at


class _Loop:
    """The sampled loop of :func:`run_closed_loop`: the plant, its series, the supervisor."""

    def __init__(
        self,
        sim: BenchSimulator,
        ref: Mapping[str, FloatArray],
        control_period: float,
        periods: int,
        brake: Callable[[float], float],
        supervisor: SafetySupervisor | None,
    ) -> None:
        samples = periods + 1
        self.sim = sim
        self.control_period = control_period
        self.periods = periods
        self.brake = brake
        self.columns = {name: ref[name][:samples].tolist() for name in REFERENCE_FIELDS}
        self.out = {name: np.empty(samples) for name in SERIES_UNITS}
        self.supervisor = supervisor
        self.last_status: SafetyStatus | None = None
        if supervisor is not None:
            supervisor.reset()
            self.out.update({name: np.zeros(samples) for name in SAFETY_SERIES})

    def run(
        self,
        controller: Controller,
        kick_at: Mapping[int, Sequence[StateKick]],
        switch_at: Mapping[int, Controller],
    ) -> Controller:
        """Every step k: switch, kick, measure, command, hold for a period; the last law run."""
        sim, out = self.sim, self.out
        for k in range(self.periods + 1):
            if k in switch_at:
                switch_at[k].take_over(controller)
                controller = switch_at[k]
            for kick in kick_at.get(k, ()):
                sim.current += kick.current
                sim.tire_speed += kick.tire_speed
                sim.roller_speed += kick.roller_speed
            t = k * self.control_period
            state = sim.state
            if self.supervisor is not None:
                self._check(k, state, self.supervisor)
            measurement = Measurement(state.tire_speed, state.roller_speed, state.current, t)
            point = ReferencePoint(*(self.columns[name][k] for name in REFERENCE_FIELDS))
            command = controller.compute(measurement, point)
            self._record(k, t, state, command)
            out["brake_torque"][k] = float(self.brake(t))
            if k < self.periods:
                sim.brake_torque = out["brake_torque"][k]
                voltage = command.voltage
                if self.supervisor is not None:
                    voltage = self._decide(voltage, t, self.supervisor)
                out["voltage_applied"][k] = sim.step(voltage, self.control_period)
            else:
                out["voltage_applied"][k] = sim.applied_voltage_for(command.voltage)
        return controller

    def _record(self, k: int, t: float, state: BenchState, command: ControlOutput) -> None:
        out = self.out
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

    def _check(self, k: int, state: BenchState, supervisor: SafetySupervisor) -> None:
        """Sample k checked as the plant node checks it; the flags and counters recorded."""
        out = self.out
        supervisor.check_measurements(state.current, state.tire_speed, state.roller_speed)
        out["over_current_tripped"][k] = supervisor.over_current_tripped
        out["over_speed_tripped"][k] = supervisor.over_speed_tripped
        if self.last_status is not None:
            out["voltage_clipped"][k] = self.last_status.voltage_clipped
            out["command_rejected"][k] = self.last_status.command_rejected
            out["command_timeout"][k] = self.last_status.command_timeout
        out["clipped_commands"][k] = supervisor.counters.clipped_commands
        out["rejected_commands"][k] = supervisor.counters.rejected_commands
        out["timed_out_steps"][k] = supervisor.counters.timed_out_steps

    def _decide(self, voltage: float, t: float, supervisor: SafetySupervisor) -> float:
        """The command received and decided at t_k: the voltage the supervisor applies."""
        supervisor.receive_command(voltage, t)
        self.last_status = supervisor.decide(t)
        if self.last_status.command_timeout:
            supervisor.count_timeout()
        return self.last_status.applied_voltage


def _notes(
    params: BenchParameters, kicks: Sequence[StateKick], switch_at: Mapping[int, Controller]
) -> list[str]:
    """The remarks the result carries: the motor note, kicks, retuning."""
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
    return notes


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
