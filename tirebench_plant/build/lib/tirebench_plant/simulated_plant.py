"""The simulated plant's step logic, without ROS: what the plant node runs each control period.

:class:`SimulatedPlant` joins the bench model
(:class:`tirebench_model.simulator.BenchSimulator`), the safety rules
(:class:`tirebench_model.safety.SafetySupervisor`), the run identity of
commands (:class:`tirebench_model.command_admission.CommandAdmission`) and
the published sensors (:class:`tirebench_model.published_sensors.PublishedSensors`)
to the run's step clock: step k at bench time t_k = t_0 + (k − k_0)·T from
the reset's step k_0 and time t_0.  Sample k carries the state at t_k and the
voltage that was applied over the period that ended at t_k (:meth:`sample`);
:meth:`advance` applies the supervisor's decision for the next period and
integrates it.

A command is admitted (:meth:`receive`) when it is this run's first answer to
a published sample; in lockstep it is timed on the bench clock, in realtime on
the wall clock (a command answering an older step than the one just published
is late, and counted).
"""

from __future__ import annotations

import time

import numpy as np

from tirebench_model.bench_sample import BenchSample
from tirebench_model.command_admission import Admission, CommandAdmission
from tirebench_model.command_authentication import CommandAuthenticator
from tirebench_model.parameters import BenchParameters
from tirebench_model.published_sensors import PublishedSensors, SensorNoise
from tirebench_model.safety import SafetyLimits, SafetyStatus, SafetySupervisor
from tirebench_model.simulator import BenchSimulator
from tirebench_model.timing import LatencyRing


class SimulatedPlant:
    """See the module docstring.

    Args:
        params: the bench set (what is published and declared: sensors, F_n).
        physics: the bench the simulator integrates (the set, or a perturbed copy).
        period: T, the control period [s].
        lockstep: commands are timed on the bench clock (else the wall clock).
        limits: the safety limits at start.
        stateless_friction: the friction model's steady-state map, no friction state.
        check_identity: apply only this run's first answer to each published sample.
        authenticator: the run's command key (None: commands are not authenticated).
        friction_source: the ``friction_source`` code the samples carry (simulated).

    Attributes:
        step: k, the step to be published next (or just published).
        running: reset at least once.
        awaiting_first_command: after a reset, until the first command is admitted.
        answered_step: step of the latest admitted command (None: none since the reset).
        last_status: the decision applied over the period that ended at t_k.
        deadline_misses, late_commands: realtime counts since the reset.
        first_deadline_miss_step, first_late_command_step: their first steps (None: none).
        steps_run: periods integrated since the start.
        tick_lateness: realtime: tick time minus its schedule [s].
        round_trip: sample k published → its command taken [s].
        published_at: (step, monotonic time [s]) of the last publication.
    """

    def __init__(
        self,
        params: BenchParameters,
        physics: BenchParameters,
        period: float,
        *,
        lockstep: bool,
        limits: SafetyLimits,
        stateless_friction: bool,
        check_identity: bool,
        friction_source: int,
        authenticator: CommandAuthenticator | None = None,
    ) -> None:
        self.params = params
        self.physics = physics
        self.period = period
        self.lockstep = lockstep
        self.friction_source = friction_source
        self.supervisor = SafetySupervisor(limits)
        self.simulator = BenchSimulator(physics, stateless_friction=stateless_friction)
        self.sensors = PublishedSensors(SensorNoise.from_parameters(params), period)
        self.admission = CommandAdmission(
            check_identity=check_identity, authenticator=authenticator
        )
        self.run_id = 0
        self.step = 0
        self.start_time = 0.0
        self.start_step = 0
        self.running = False
        self.awaiting_first_command = False
        self.last_status = SafetyStatus()
        self.answered_step: int | None = None
        self.deadline_misses = 0
        self.late_commands = 0
        self.first_deadline_miss_step: int | None = None
        self.first_late_command_step: int | None = None
        self.steps_run = 0
        self.tick_lateness = LatencyRing()
        self.round_trip = LatencyRing()
        self.published_at: tuple[int, float] = (-1, 0.0)

    def bench_time(self, step: int) -> float:
        """t_k [s] of step ``step`` in this run."""
        return self.start_time + (step - self.start_step) * self.period

    def reset(
        self,
        tire_speed: float,
        roller_speed: float,
        current: float,
        *,
        steady: bool,
        step: int,
        time_: float,
        run_id: int = 0,
    ) -> None:
        """Start run ``run_id`` at step ``step``, t = ``time_`` [s] from ω1, ω2 [rad/s], i [A].

        ``steady``: the friction state at its steady state for the slip (else zero).
        """
        cold = None if steady else np.zeros(self.simulator.dynamics.state_size)
        self.simulator.reset(
            tire_speed=tire_speed,
            roller_speed=roller_speed,
            current=current,
            friction_state=cold,
            time=time_,
        )
        self.supervisor.reset()
        self.sensors.reset()
        self.run_id = int(run_id)
        self.admission.reset(self.run_id)
        self.tick_lateness.clear()
        self.round_trip.clear()
        self.deadline_misses = self.late_commands = 0
        self.first_deadline_miss_step = self.first_late_command_step = None
        self.step = step
        self.start_step = step
        self.start_time = time_
        self.last_status = SafetyStatus(
            emergency_stop_latched=self.supervisor.emergency_stop_latched
        )
        self.answered_step = None
        self.running = True
        self.awaiting_first_command = True

    def sample(self) -> tuple[BenchSample, bool]:
        """Sample k (module docstring), after the trips' check of its state.

        Returns:
            The sample, and whether a trip fired on it (the caller reports it once).
        """
        # The simulator's own values, not its BenchState: this is on the critical path.
        simulator = self.simulator
        current, tire_speed, roller_speed = (
            simulator.current,
            simulator.tire_speed,
            simulator.roller_speed,
        )
        supervisor = self.supervisor
        was_tripped = (supervisor.over_current_tripped, supervisor.over_speed_tripped)
        supervisor.check_measurements(current, tire_speed, roller_speed)
        tripped = (supervisor.over_current_tripped, supervisor.over_speed_tripped) != was_tripped
        status = self.last_status
        # What is published, not the physics: exact unless the set gives sensors.
        measured = self.sensors.measure(
            self.step, tire_speed, roller_speed, current, simulator.friction_coefficient
        )
        sample = BenchSample(
            step=self.step,
            time=self.bench_time(self.step),
            tire_speed=measured.tire_speed,
            roller_speed=measured.roller_speed,
            current=measured.current,
            applied_voltage=status.applied_voltage,
            status=status,
            emergency_stop_latched=supervisor.emergency_stop_latched,
            over_current_tripped=supervisor.over_current_tripped,
            over_speed_tripped=supervisor.over_speed_tripped,
            counters=supervisor.counters,
            friction_coefficient=measured.friction_coefficient,
            friction_source=self.friction_source,
            normal_load=self.params.normal_load,
            mean_bristle_deflection=simulator.mean_friction_state,
        )
        return sample, tripped

    def receive(
        self, run_id: int, step: int, sample_token: int, voltage: float, mac: int
    ) -> Admission:
        """A command answering ``step`` with V = ``voltage`` [V] and code ``mac``: admitted, or
        why not."""
        lockstep = self.lockstep
        admission = self.admission.admit(
            run_id, step, sample_token, voltage, mac, self.step, lockstep
        )
        if admission is not Admission.ACCEPTED:
            return admission
        if step == self.published_at[0]:
            self.round_trip.add(time.monotonic() - self.published_at[1])
        if lockstep:
            self.supervisor.receive_command(voltage, self.bench_time(self.step))
        else:
            if step < self.step:
                self.late_commands += 1
                if self.first_late_command_step is None:
                    self.first_late_command_step = self.step
            self.supervisor.receive_command(voltage, time.monotonic())
        self.answered_step = step
        self.awaiting_first_command = False
        return admission

    def advance(self, now: float) -> None:
        """Apply the supervisor's decision for the next period and integrate it."""
        status = self.supervisor.decide(now)
        if status.command_timeout:
            self.supervisor.count_timeout()
        self.simulator.step(status.applied_voltage, self.period)
        self.last_status = status
        self.step += 1
        self.steps_run += 1

    def tick(self, now: float, scheduled: float) -> None:
        """Realtime: the tick scheduled at ``scheduled`` came at ``now`` (monotonic [s])."""
        self.tick_lateness.add(now - scheduled)
        if now - scheduled > self.period:
            self.deadline_misses += 1
            if self.first_deadline_miss_step is None:
                self.first_deadline_miss_step = self.step
