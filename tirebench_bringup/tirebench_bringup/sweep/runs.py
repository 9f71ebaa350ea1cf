"""One run of a sweep: the offline closed loop with the plant's safety rules, judged.

A run is built the way ``tirebench launch`` builds it (docs/model.md §4–§6):

1. the bench: the parameter set (``params.*`` overriding its values), the plant's
   friction preset if one is named;
2. the maneuver bound to that bench (the trajectory node's design), its feasibility
   check (:func:`tirebench_trajectory.feasibility.check_feasibility`): an infeasible
   maneuver is refused, as the trajectory node refuses it — a row with the reason;
3. the controller of its kind and gains on its map (``controller_friction``, default
   the plant's), behind the controller node's input guard (0 V on a non-finite input);
4. :func:`tirebench_control.closed_loop.run_closed_loop` with the plant node's
   :class:`~tirebench_model.safety.SafetySupervisor` (its default trips, or the run's
   ``plant.*``), so a run that would trip on the bench trips here;
5. the verdict: the supervisor's per-step flags fed to the launcher's
   :class:`~tirebench_bringup.verdict.EventCollector`, judged by its policy.

The §6 metrics of an invalid run cover its valid part (the steps before the first
invalidating event, as ``tirebench analyze`` does); ``metrics_steps`` says how many.
"""

from __future__ import annotations

import math
import time
import traceback
from collections.abc import Mapping
from pathlib import Path
from types import SimpleNamespace
from typing import TypedDict

import numpy as np
from numpy.typing import NDArray

from tirebench_bringup.sweep import names
from tirebench_bringup.sweep.bench import bench_parameters
from tirebench_bringup.sweep.rows import Row, flatten_metrics, metric_columns
from tirebench_bringup.sweep.spec import RunSpec
from tirebench_bringup.verdict import EventCollector, Verdict
from tirebench_control.closed_loop import (
    SAFETY_SERIES,
    ClosedLoopResult,
    compute_metrics,
    run_closed_loop,
)
from tirebench_control.controller import Controller
from tirebench_control.controller_factory import build_controller
from tirebench_control.controller_registry import controller_kind
from tirebench_control.gains import GainsRecord
from tirebench_control.input_guard import GuardedController
from tirebench_control.signals import ControlOutput, Measurement, ReferencePoint
from tirebench_model.friction import make_friction_model
from tirebench_model.friction.base import FrictionModel
from tirebench_model.parameters import BenchParameters, load_friction_preset
from tirebench_model.safety import SafetyLimits, SafetySupervisor
from tirebench_trajectory.feasibility import FeasibilityReport, check_feasibility
from tirebench_trajectory.initial_state import BenchStart, initial_bench_state
from tirebench_trajectory.maneuver_presets import load_maneuver
from tirebench_trajectory.reference_trajectory import ReferenceTrajectory

#: The lockstep plant's command timeout (plant_node: 0.5 s of wall clock in lockstep).
LOCKSTEP_COMMAND_TIMEOUT = 0.5
#: Row statuses: the run ran (``ok``, whatever its verdict), the maneuver was refused
#: (``infeasible``), or building or running it raised (``failed``).
STATUSES = ("ok", "infeasible", "failed")


class RunParts(TypedDict):
    """A run built (steps 1–3 of the module docstring)."""

    params: BenchParameters
    trajectory: ReferenceTrajectory
    feasibility: FeasibilityReport
    start: BenchStart
    controller: Controller


class SimulatedRun(RunParts):
    """A run built and run (steps 1–4): ``result`` is None when the maneuver is infeasible.

    Attributes:
        result: the closed loop's series and notes.
        fault_steps: the steps the input guard answered with 0 V.
        limits: the plant's trips (:func:`plant_limits`).
        supervisor: the plant's safety supervisor, after the run.
    """

    result: ClosedLoopResult | None
    fault_steps: list[int]
    limits: dict[str, float]
    supervisor: SafetySupervisor | None


class _InputGuard:
    """The controller node's input guard in the offline loop (lockstep: step k answers step k)."""

    def __init__(self, controller: Controller) -> None:
        self.controller = controller
        self.kind = controller.kind
        self.voltage_limit = controller.voltage_limit
        self.guard = GuardedController(controller, lockstep=True)
        self.step = 0
        self.fault_steps: list[int] = []

    # The guarded run is described as the law is: its gains, period, map and description.
    @property
    def gains(self) -> GainsRecord:
        return self.controller.gains

    @property
    def control_period(self) -> float | None:
        return self.controller.control_period

    @property
    def friction_map(self) -> FrictionModel | None:
        return self.controller.friction_map

    def take_over(self, running: Controller) -> None:
        self.controller.take_over(running)

    def describe(self) -> str:
        return self.controller.describe()

    def reset(self, start_mode: str = "steady") -> None:
        self.guard.reset(start_mode)
        self.step = 0
        self.fault_steps = []

    def compute(self, measurement: Measurement, reference: ReferencePoint) -> ControlOutput:
        guarded = self.guard.compute(measurement, self.step, reference, self.step)
        if guarded.input_fault:
            self.fault_steps.append(self.step)
        self.step += 1
        return guarded.output


def plant_limits(run: RunSpec, params: BenchParameters) -> dict[str, float]:
    """The plant node's trips for this run: its defaults, the run's ``plant.*`` over them."""
    limits = names.plant_limit_defaults(params.current_limit)
    limits.update(run.limits)
    return limits


def build(run: RunSpec, control_period: float) -> RunParts:
    """Bench, trajectory, feasibility, start and controller of a run (steps 1–3)."""
    v = run.values
    params = bench_parameters(v["parameter_set"], run.params)
    if v["plant_friction"]:
        params = params.with_friction(load_friction_preset(v["plant_friction"]))
    map_parameters = (
        load_friction_preset(v["controller_friction"])
        if v["controller_friction"]
        else params.friction
    )
    friction_map = make_friction_model(params, map_parameters)
    maneuver = load_maneuver(v["maneuver"], params, v["maneuver_set"] or None)
    trajectory = maneuver.trajectory(params)
    # The consistency findings of the parameter set do not change `feasible` (and cost more
    # than the maneuver's own check): left to `tirebench consistency`.
    report = check_feasibility(trajectory, control_period, include_consistency=False)
    gains: dict[str, object] = dict(run.gains)
    if controller_kind(v["controller"]).steps_per_period:
        gains["control_period"] = control_period
    controller = build_controller(v["controller"], params, friction_map, gains)
    return {
        "params": params,
        "trajectory": trajectory,
        "feasibility": report,
        "start": initial_bench_state(trajectory, params, cold=v["start"] == "cold"),
        "controller": controller,
    }


def verdict_of(
    series: Mapping[str, NDArray[np.float64]],
    fault_steps: list[int],
    limits: dict[str, float],
    max_share: float,
) -> Verdict:
    """The launcher's verdict of a supervised run from its series (module docstring, step 5).

    Only the steps where a flag is set or a counter is non-zero are fed: the collector
    ignores the others, so the verdict is the one of every step.
    """
    count = len(series["time"])
    collector = EventCollector(last_step=count - 1)
    collector.set_limits(**limits)
    flags = np.zeros(count, dtype=bool)
    for name in SAFETY_SERIES:
        flags |= np.asarray(series[name]) != 0
    for k in np.flatnonzero(flags):
        collector.plant_state(
            SimpleNamespace(
                step=int(k),
                current=float(series["current"][k]),
                tire_speed=float(series["tire_speed"][k]),
                roller_speed=float(series["roller_speed"][k]),
                emergency_stop_latched=False,
                foreign_commands=0,
                duplicate_commands=0,
                **{name: bool(series[name][k]) for name in SAFETY_SERIES[:5]},
                **{name: int(series[name][k]) for name in SAFETY_SERIES[5:]},
            )
        )
    for fault_step in fault_steps:
        collector.controller_state(SimpleNamespace(step=fault_step, input_fault=True))
    return collector.verdict(max_share, source="sweep (offline closed loop + safety rules)")


def execute(
    run: RunSpec, control_period: float, max_share: float, keep_series: bool = False
) -> Row:
    """Run one sweep run; never raises: a failure is a row with its reason.

    Returns the run's row (:mod:`.rows`; picklable, for a Dask worker): ``status``, ``reason``,
    feasibility, verdict, every metric column, ``notes``, ``elapsed_s`` and, with
    ``keep_series``, ``series`` (per-sample arrays, closed-loop names).
    """
    started = time.perf_counter()
    row: Row = {
        "status": "failed",
        "reason": "",
        "feasible": None,
        "tightest_margin": math.nan,
    }
    try:
        row.update(_execute(run, control_period, max_share, keep_series))
    except Exception as error:  # a run that cannot be built or run is a row with its reason
        last = traceback.extract_tb(error.__traceback__)[-1]
        row["status"] = "failed"
        row["reason"] = (
            f"{type(error).__name__}: {str(error).splitlines()[0] if str(error) else ''} "
            f"({Path(last.filename).name}:{last.lineno})"
        )
    row["elapsed_s"] = time.perf_counter() - started
    return row


def simulate(run: RunSpec, control_period: float) -> SimulatedRun:
    """Build and run one run (steps 1–4); ``result`` is None when the maneuver is infeasible.

    Returns the build's parts plus ``result`` (the ClosedLoopResult), ``fault_steps``
    (input faults), ``limits`` (the plant's trips) and ``supervisor``.
    """
    parts = build(run, control_period)
    if not parts["feasibility"].feasible:
        return SimulatedRun(**parts, result=None, fault_steps=[], limits={}, supervisor=None)
    params = parts["params"]
    limits = plant_limits(run, params)
    supervisor = SafetySupervisor(
        SafetyLimits(
            supply_voltage=params.supply_voltage,
            current_limit=limits["over_current_limit"],
            tire_speed_limit=limits["tire_speed_limit"],
            roller_speed_limit=limits["roller_speed_limit"],
            command_timeout=LOCKSTEP_COMMAND_TIMEOUT,
        )
    )
    guard = _InputGuard(parts["controller"])
    result = run_closed_loop(
        params,
        parts["trajectory"].sample_steps(control_period),
        guard,
        control_period=control_period,
        initial=parts["start"].as_initial_state(),
        start_mode="cold" if run.values["start"] == "cold" else "steady",
        supervisor=supervisor,
    )
    return SimulatedRun(
        **parts,
        result=result,
        fault_steps=guard.fault_steps,
        limits=limits,
        supervisor=supervisor,
    )


def _execute(run: RunSpec, control_period: float, max_share: float, keep_series: bool) -> Row:
    parts = simulate(run, control_period)
    report = parts["feasibility"]
    out: Row = {
        "feasible": bool(report.feasible),
        "tightest_margin": float(report.tightest_margin),
    }
    if parts["result"] is None:
        failing = [c.format() for c in report.limits if c.enforced and not c.holds]
        reason = failing[0] if failing else "the slip inversion is degenerate"
        out.update(status="infeasible", reason=f"maneuver infeasible: {' '.join(reason.split())}")
        return out
    params, result, supervisor = parts["params"], parts["result"], parts["supervisor"]
    assert supervisor is not None  # a run that ran had its supervisor
    verdict = verdict_of(result.series, parts["fault_steps"], parts["limits"], max_share)
    first = verdict.first_invalid_step
    steps = len(result.series["time"])
    metrics_steps = steps if first is None else first
    if metrics_steps >= 2:
        part = {k: np.asarray(v)[:metrics_steps] for k, v in result.series.items()}
        out.update(flatten_metrics(compute_metrics(params, part, control_period)))
    else:
        out.update({name: math.nan for name in metric_columns()})
    out.update(
        status="ok",
        reason="" if verdict.valid else verdict.headline(),
        steps=steps,
        metrics_steps=metrics_steps if metrics_steps >= 2 else 0,
        verdict_valid=bool(verdict.valid),
        verdict=verdict.headline(),
        invalidating=",".join(verdict.invalidating),
        first_invalid_step=-1 if first is None else int(first),
        verdict_record=verdict.to_record(),
        trip_reason=supervisor.trip_reason,
        voltage_clip_count=int(result.voltage_clip_count),
        notes=" | ".join(result.notes),
        controller_description=result.controller_description,
    )
    if keep_series:
        out["series"] = {k: np.asarray(v, dtype=float) for k, v in result.series.items()}
    return out
