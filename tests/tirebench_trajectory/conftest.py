"""Shared, session-cached parameter sets and trajectories for the trajectory tests.

Trajectories are immutable after construction (their peak tables only
memoise exact values), so sharing them between tests is safe and keeps the
directory well inside its time budget.
"""

from __future__ import annotations

import pytest

from tirebench_model.parameters import BenchParameters
from tirebench_trajectory.maneuver_presets import Maneuver, load_maneuver_set
from tirebench_trajectory.reference_trajectory import ReferenceTrajectory

PERIOD = 1e-3


@pytest.fixture(scope="session")
def bench_maneuvers() -> dict[str, Maneuver]:
    return load_maneuver_set("bench")


@pytest.fixture(scope="session")
def physical_motor_maneuvers() -> dict[str, Maneuver]:
    return load_maneuver_set("bench_physical_motor")


@pytest.fixture(scope="session")
def bench_trajectories(
    bench: BenchParameters, bench_maneuvers: dict[str, Maneuver]
) -> dict[str, ReferenceTrajectory]:
    return {name: maneuver.trajectory(bench) for name, maneuver in bench_maneuvers.items()}
