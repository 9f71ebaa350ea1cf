"""Shared fixtures of the controller tests: the bench, its map, the four maneuvers."""

from __future__ import annotations

import pytest

from tirebench_model.friction import make_friction_model
from tirebench_model.friction.base import FrictionModel
from tirebench_model.parameters import BenchParameters
from tirebench_trajectory.maneuver_presets import load_maneuver
from tirebench_trajectory.reference_samples import ReferenceSamples
from tirebench_trajectory.reference_trajectory import ReferenceTrajectory

#: The four speed-commanded maneuvers of the `bench` set (docs/model.md §4).
BENCH_MANEUVERS = ("constant", "ramp", "sinusoid", "braking_ramp")
PERIOD = 1e-3


@pytest.fixture(scope="session")
def bench_map(bench: BenchParameters) -> FrictionModel:
    """μ̂: the steady-state map of the plant's own model (lugre_distributed)."""
    return make_friction_model(bench)


@pytest.fixture(scope="session")
def trajectories(
    bench: BenchParameters, bench_map: FrictionModel
) -> dict[str, ReferenceTrajectory]:
    return {name: load_maneuver(name).trajectory(bench, bench_map) for name in BENCH_MANEUVERS}


@pytest.fixture(scope="session")
def references(trajectories: dict[str, ReferenceTrajectory]) -> dict[str, ReferenceSamples]:
    """Each maneuver on the 1 ms step grid."""
    return {name: trajectory.sample_steps(PERIOD) for name, trajectory in trajectories.items()}
