"""Shared pieces of the sweep tests: short maneuvers and spec files."""

from __future__ import annotations

from pathlib import Path

import yaml

MANEUVERS = """
maneuvers:
  short_ramp:
    description: "test: 6 -> 6.2 m/s at 1 m/s^2 from t = 0.1 s"
    duration: 0.6
    speed: {type: ramp, start: 6.0, end: 6.2, acceleration: 1.0, start_time: 0.1, blend_time: 0.1}
  too_fast:
    description: "test: 6 -> 30 m/s at 200 m/s^2: needs more than the motor has"
    duration: 0.6
    speed:
      {type: ramp, start: 6.0, end: 30.0, acceleration: 200.0, start_time: 0.1, blend_time: 0.05}
"""


def write_maneuvers(directory: Path) -> Path:
    path = directory / "maneuvers.yaml"
    path.write_text(MANEUVERS)
    return path


def write_spec(directory: Path, spec: dict, name: str = "sweep.yaml") -> Path:
    path = directory / name
    path.write_text(yaml.safe_dump(spec, sort_keys=False))
    return path


def grid_2x2x2(maneuver: str = "short_ramp", second_friction: str = "cdw2003") -> dict:
    """controller × plant friction × start: 8 runs."""
    return {
        "name": "test 2x2x2",
        "fixed": {"maneuver_set": "maneuvers.yaml", "maneuver": maneuver},
        "grid": {
            "controller": ["backstepping", "pi"],
            "plant_friction": ["cdw1999", second_friction],
            "start": ["steady", "cold"],
        },
    }
