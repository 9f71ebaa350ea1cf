"""The procedures run on the simulated bench: closed-loop maneuvers and open-loop calibration
profiles.

Two benches are involved, as on the real one:

- the *true* bench — the plant: what the simulation integrates (a real
  bench's physics, which the identification is to find);
- the *nominal* bench — the parameter set the nodes are started with: the
  trajectory generator's and the controller's model, and what the bag's run
  metadata records.  Default: the true bench.

A slip-commanded maneuver runs exactly as on the nodes: the trajectory from
the nominal bench and its friction map, the controller built by
:func:`tirebench_control.controller_factory.build_controller` on the nominal
bench, the plant the true bench, one command per control period
(:func:`tirebench_control.closed_loop.run_closed_loop`), starting from steady
rolling on the reference (docs/model.md §4).

A calibration procedure holds its voltage profile open loop
(:func:`tirebench_model.simulation.simulate_open_loop`) on the true bench in
the procedure's configuration (:meth:`.procedures.CalibrationProcedure.configured_bench`),
from rest.

Both give a :class:`~.run_data.RunRecord` of exact states with the true μ
(friction source ``simulated``); :func:`.sensors.measure_run` turns it into
what the real sensors would have recorded, :func:`.bag_export.write_run_bag`
into a bag.
"""

from __future__ import annotations

import math

import numpy as np

from tirebench_control.closed_loop import run_closed_loop
from tirebench_control.controller_factory import build_controller
from tirebench_control.controller_registry import controller_kind
from tirebench_model.friction import make_friction_model
from tirebench_model.parameters import BenchParameters, FrictionParameters
from tirebench_model.safety import (
    DEFAULT_ROLLER_SPEED_LIMIT,
    DEFAULT_TIRE_SPEED_LIMIT,
    SafetyLimits,
    SafetySupervisor,
    default_over_current_limit,
)
from tirebench_model.simulation import InitialState, simulate_open_loop
from tirebench_trajectory.initial_state import initial_bench_state
from tirebench_trajectory.maneuver_presets import Maneuver

from .procedures import CalibrationProcedure
from .run_data import RunRecord


def simulate_maneuver(
    true_bench: BenchParameters,
    maneuver: Maneuver,
    *,
    nominal: BenchParameters | None = None,
    controller_map: FrictionParameters | None = None,
    controller: str = "backstepping",
    control_period: float = 1e-3,
    name: str | None = None,
    supervisor: SafetySupervisor | None = None,
) -> RunRecord:
    """Run a (slip-commanded or speed-commanded) maneuver in closed loop (module docstring).

    Args:
        true_bench: the plant.
        maneuver: the maneuver.
        nominal: the bench the trajectory and controller are built for (default: ``true_bench``).
        controller_map: the controller's friction map (default: the nominal bench's model).
        controller: ``backstepping``, ``thesis_form`` or ``pi``.
        control_period: T [s].
        name: the run's label (default: the maneuver's name).
        supervisor: the plant's safety rules, applied as the plant node applies them (e.g.
            :func:`bench_supervisor`); afterwards its ``tripped`` says whether the run would have
            tripped on the bench.  Default: none (the plant only clips the voltage).
    """
    nominal = nominal or true_bench
    friction_map = make_friction_model(nominal, controller_map)
    trajectory = maneuver.trajectory(nominal, friction_map)
    reference = trajectory.sample_steps(control_period)
    start = initial_bench_state(
        trajectory, nominal, friction_state_size=make_friction_model(true_bench).state_size
    )
    law = build_controller(
        controller,
        nominal,
        friction_map,
        {"control_period": control_period}
        if controller_kind(controller).steps_per_period
        else None,
    )
    result = run_closed_loop(
        true_bench,
        reference,
        law,
        control_period=control_period,
        initial=start.as_initial_state(),
        supervisor=supervisor,
    )
    return _simulated_run(
        result.series,
        name=name or maneuver.name,
        normal_load=true_bench.normal_load,
        procedure=maneuver.name,
        parameters=nominal,
        notes={"controller": controller, "controller_map": friction_map.name},
    )


def bench_supervisor(bench: BenchParameters, command_timeout: float = 0.5) -> SafetySupervisor:
    """The plant node's default trips for ``bench`` (:mod:`tirebench_model.safety`): |V| ≤ V_s,
    |i| ≤ 1.2·i_max, |ω1| ≤ 200 rad/s, |ω2| ≤ 70 rad/s; ``command_timeout`` [s] (the lockstep
    sweep's 0.5 s: in a simulated closed loop every command is fresh)."""
    return SafetySupervisor(
        SafetyLimits(
            supply_voltage=bench.supply_voltage,
            current_limit=default_over_current_limit(bench.current_limit),
            tire_speed_limit=DEFAULT_TIRE_SPEED_LIMIT,
            roller_speed_limit=DEFAULT_ROLLER_SPEED_LIMIT,
            command_timeout=command_timeout,
        )
    )


def simulate_procedure(
    true_bench: BenchParameters,
    procedure: CalibrationProcedure,
    *,
    nominal: BenchParameters | None = None,
    control_period: float = 1e-3,
    name: str | None = None,
) -> RunRecord:
    """Run a calibration procedure open loop on the simulated bench (module docstring)."""
    bench = procedure.configured_bench(true_bench)
    v0 = procedure.initial_roller_speed
    initial = InitialState(
        current=0.0, tire_speed=v0 / bench.tire_radius, roller_speed=v0 / bench.roller_radius
    )
    duration = control_period * round(procedure.duration / control_period)
    result = simulate_open_loop(
        bench,
        procedure.voltage,
        duration,
        control_period=control_period,
        initial=initial,
        track_energy=False,
    )
    return _simulated_run(
        result.series,
        name=name or procedure.name,
        normal_load=bench.normal_load,
        procedure=procedure.name,
        parameters=nominal or true_bench,
        notes={"configuration": procedure.configuration, "controller": "open_loop"},
    )


def _simulated_run(
    series: dict[str, np.ndarray],
    *,
    name: str,
    normal_load: float,
    procedure: str,
    parameters: BenchParameters,
    notes: dict[str, str],
) -> RunRecord:
    """The RunRecord of a simulated run's series: exact states, the true μ (source
    ``simulated``)."""
    s = series
    return RunRecord(
        name=name,
        time=s["time"],
        tire_speed=s["tire_speed"],
        roller_speed=s["roller_speed"],
        current=s["current"],
        interval_voltage=np.r_[s["voltage_applied"][:-1], math.nan],
        slip_velocity=s["slip_velocity"],
        slip_ratio=s["slip_ratio"],
        friction_coefficient=s["friction_coefficient"],
        friction_source="simulated",
        normal_load=np.full(s["time"].size, normal_load),
        procedure=procedure,
        parameters=parameters,
        notes={"bench": "simulated", **notes},
        source="simulation",
    )
