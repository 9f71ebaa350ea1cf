"""Named closed-loop experiments: one picklable spec per run, run in parallel.

A :class:`RunSpec` names everything a run needs by value (parameter set,
maneuver, controller type and gains, the controller's map, the plant's
friction, start, kicks), so the same experiment can be rebuilt in a worker
process and in a report.  :func:`execute` builds and runs one through
:func:`tirebench_control.closed_loop.run_closed_loop`; :func:`execute_all`
spreads a list over processes.  The thesis-comparison write-up and the
closed-loop tests use the same specs.

Controller maps (``controller_map``):

``plant``
    μ̂ is the steady-state map of the plant's own friction model.
``burckhardt_fit`` / ``magic_formula_fit``
    μ̂ is fitted by least squares to the plant's steady-state map over
    |λ| ≤ 0.3, 2–10 m/s (:mod:`tirebench_control.map_fitting`).

The trajectory is always generated with the controller's map (docs/model.md §4:
the generator inverts μ̂), and the plant (``plant_friction``) is either the
parameter set's friction model with its internal state (``dynamic``) or that
model's steady-state map used as μ (``stateless``).
"""

from __future__ import annotations

import functools
import os
from collections.abc import Sequence
from concurrent.futures import ProcessPoolExecutor
from dataclasses import dataclass, field

from tirebench_control.closed_loop import (
    ClosedLoopResult,
    StateKick,
    initial_state_with_errors,
    run_closed_loop,
)
from tirebench_control.controller import Controller
from tirebench_control.controller_factory import build_controller, friction_model_variant
from tirebench_control.controller_registry import controller_kind
from tirebench_control.friction_observer import ObserverSettings
from tirebench_control.map_fitting import FIT_FAMILIES, fit_steady_map
from tirebench_control.sensed_measurement import SensedController, SensorSuite
from tirebench_model.friction import make_friction_model
from tirebench_model.friction.base import FrictionModel
from tirebench_model.parameters import BenchParameters, load_parameter_set
from tirebench_model.simulation import InitialState
from tirebench_trajectory.initial_state import BenchStart, StartCondition, initial_bench_state
from tirebench_trajectory.maneuver_presets import load_maneuver
from tirebench_trajectory.reference_samples import ReferenceSamples

#: The controller's map μ̂: the plant's own, or a family of the friction registry fitted to it.
CONTROLLER_MAPS = ("plant", *(f"{family}_fit" for family in FIT_FAMILIES))
PLANT_FRICTION = ("dynamic", "stateless")


@dataclass(frozen=True)
class RunSpec:
    """One closed-loop experiment, by value.

    Attributes:
        maneuver: maneuver name in ``maneuver_set``.
        controller: a kind of :mod:`tirebench_control.controller_registry`
            (``"backstepping"``, ``"thesis_form"``, ``"pi"``, ...).
        gains: gain overrides as (name, value) pairs (see :mod:`~tirebench_control.gains`).
        controller_map: one of :data:`CONTROLLER_MAPS`.
        plant_friction: one of :data:`PLANT_FRICTION`.
        parameter_set: bench parameter set name.
        maneuver_set: maneuver set name ("" = the parameter set's default set).
        control_period: T [s].
        duration: run only the first ``duration`` s (None: the whole maneuver).
        speed_offset: initial roller surface speed offset Δv [m/s] (tire follows: s̃(0) = 0).
        start_mode: ``"steady"`` (on the reference, friction state steady) or
            ``"cold"`` (i = 0, friction state zero), docs/model.md §4.
        slip_error: initial s̃(0) [m/s] (relative to s_d).
        current_error: initial z̃(0) [A].
        slip_kicks: (time [s], Δs [m/s]) kicks of the slip through the tire speed.
        observer: ``none`` | ``model`` | ``injection`` (docs/model.md §5.1).
        observer_gain: L_o [1/s] (injection).
        observer_filter: τ_ν [s], low-pass on the innovation (injection).
        observer_friction: overrides of the observer's friction model relative to
            the controller map's model, as (key, value) pairs of friction keys
            (e.g. ``(("model", "lugre_lumped_rolling"),)`` or ``(("cell_count", 20),)``);
            ``preset`` may name another preset.
        plant_overrides: the same for the plant's friction model (model mismatch),
            e.g. ``(("bristle_stiffness", 48.0),)``.
        sensors: the controller reads the bench through the device simulator's
            sensor models (:mod:`tirebench_control.sensed_measurement`), seeded
            with ``sensor_seed``.
        label: a short name for tables.
    """

    maneuver: str
    controller: str = "backstepping"
    gains: tuple[tuple[str, object], ...] = ()
    controller_map: str = "plant"
    plant_friction: str = "dynamic"
    parameter_set: str = "bench"
    maneuver_set: str = ""
    control_period: float = 1e-3
    duration: float | None = None
    speed_offset: float = 0.0
    start_mode: str = "steady"
    slip_error: float = 0.0
    current_error: float = 0.0
    slip_kicks: tuple[tuple[float, float], ...] = ()
    observer: str = "none"
    observer_gain: float = 10.0
    observer_filter: float = 0.0
    observer_friction: tuple[tuple[str, object], ...] = ()
    plant_overrides: tuple[tuple[str, object], ...] = ()
    sensors: bool = False
    sensor_seed: int = 0
    label: str = field(default="", compare=False)

    def __post_init__(self) -> None:
        if self.controller_map not in CONTROLLER_MAPS:
            raise ValueError(
                f"controller_map must be one of {CONTROLLER_MAPS}, got {self.controller_map!r}"
            )
        if self.plant_friction not in PLANT_FRICTION:
            raise ValueError(
                f"plant_friction must be one of {PLANT_FRICTION}, got {self.plant_friction!r}"
            )

    def describe(self) -> str:
        gains = ", ".join(f"{k}={v}" for k, v in self.gains)
        observer = ""
        if self.observer != "none":
            extra = ", ".join(f"{k}={v}" for k, v in self.observer_friction)
            observer = f", observer {self.observer}" + (
                f" (L_o={self.observer_gain:g})" if self.observer == "injection" else ""
            )
            observer += f" [{extra}]" if extra else ""
        plant = ", ".join(f"{k}={v}" for k, v in self.plant_overrides)
        return (
            f"{self.maneuver}: {self.controller}{' (' + gains + ')' if gains else ''}, map "
            f"{self.controller_map}, "
            f"plant {self.plant_friction}{' [' + plant + ']' if plant else ''}, set "
            f"{self.parameter_set}{observer}"
            + (f", device-simulator sensors (seed {self.sensor_seed})" if self.sensors else "")
        )


@functools.lru_cache(maxsize=8)
def parameter_set(name: str) -> BenchParameters:
    return load_parameter_set(name)


@functools.lru_cache(maxsize=8)
def controller_map(parameter_set_name: str, kind: str) -> FrictionModel:
    """The controller's map μ̂ of a parameter set (``plant`` or a fitted family), memoised."""
    params = parameter_set(parameter_set_name)
    if kind == "plant":
        return make_friction_model(params)
    return fit_steady_map(params, kind.removesuffix("_fit")).model


@functools.lru_cache(maxsize=64)
def reference_samples(
    parameter_set_name: str, maneuver_set: str, maneuver: str, kind: str, period: float
) -> ReferenceSamples:
    """The maneuver's reference on the step grid, generated with the controller's map."""
    params = parameter_set(parameter_set_name)
    chosen = maneuver_set or None  # "" = the parameter set's own maneuvers (else `bench`)
    trajectory = load_maneuver(maneuver, params, maneuver_set=chosen).trajectory(
        params, controller_map(parameter_set_name, kind)
    )
    return trajectory.sample_steps(period)


@functools.lru_cache(maxsize=32)
def friction_variant(
    parameter_set_name: str, overrides: tuple[tuple[str, object], ...]
) -> FrictionModel:
    """The parameter set's friction model with friction keys overridden (``preset`` resolves a
    preset first)."""
    params = parameter_set(parameter_set_name)
    return friction_model_variant(params, params.friction, dict(overrides))


def execute(spec: RunSpec) -> ClosedLoopResult:
    """Build and run one experiment."""
    params = parameter_set(spec.parameter_set)
    mu_hat = controller_map(spec.parameter_set, spec.controller_map)
    reference = reference_samples(
        spec.parameter_set,
        spec.maneuver_set,
        spec.maneuver,
        spec.controller_map,
        spec.control_period,
    )
    gains = dict(spec.gains)
    if controller_kind(spec.controller).steps_per_period:  # its integrators step once a period
        gains.setdefault("control_period", spec.control_period)
    observer = ObserverSettings(spec.observer, spec.observer_gain, spec.observer_filter)
    observer_model = None
    if observer.enabled:
        observer_model = (
            friction_variant(spec.parameter_set, spec.observer_friction)
            if spec.observer_friction or spec.controller_map != "plant"
            else mu_hat
        )
    controller: Controller = build_controller(
        spec.controller, params, mu_hat, gains, observer, observer_model
    )
    plant = friction_variant(spec.parameter_set, spec.plant_overrides)
    if spec.sensors:
        controller = SensedController(
            controller, SensorSuite(seed=spec.sensor_seed), spec.control_period
        )
    if spec.slip_error or spec.current_error:
        if spec.speed_offset:
            raise ValueError(
                "a run starts either with s̃(0)/z̃(0) errors or with a speed offset, not both"
            )
        initial: InitialState | BenchStart = initial_state_with_errors(
            reference,
            params,
            controller,
            slip_error=spec.slip_error,
            current_error=spec.current_error,
        )
    else:
        initial = initial_bench_state(
            reference,
            params,
            StartCondition(mode=spec.start_mode, speed_offset=spec.speed_offset),
            friction_state_size=plant.state_size,
        )
    steps = None if spec.duration is None else max(1, round(spec.duration / spec.control_period))
    kicks = [
        StateKick.slip(round(t / spec.control_period), ds, params) for t, ds in spec.slip_kicks
    ]
    result = run_closed_loop(
        params,
        reference,
        controller,
        control_period=spec.control_period,
        initial=initial,
        plant_friction=plant,
        stateless_friction=spec.plant_friction == "stateless",
        kicks=kicks,
        steps=steps,
    )
    result.notes.insert(0, f"run: {spec.describe()}")
    return result


def execute_all(specs: Sequence[RunSpec], workers: int | None = None) -> list[ClosedLoopResult]:
    """Run ``specs`` (in order of the results) on ``workers`` processes (default: CPU count, ≤
    len)."""
    if not specs:
        return []
    count = min(len(specs), workers or os.cpu_count() or 1)
    if count <= 1:
        return [execute(spec) for spec in specs]
    with ProcessPoolExecutor(max_workers=count) as pool:
        return list(pool.map(execute, specs))
