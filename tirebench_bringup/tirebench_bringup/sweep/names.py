"""Where the sweep looks up the names it accepts (one place, so a registry can replace it).

Controller kinds, friction presets, parameter sets, gain names and plant safety limits
come from the packages that define them today; when the controller and friction
registries land, only this module changes.
"""

from __future__ import annotations

import dataclasses

#: The plant node's safety limits a sweep may set (tirebench_plant.plant_node.SAFETY_LIMITS)
#: and the command timeout; their defaults are the plant node's (see :func:`plant_limit_defaults`).
PLANT_LIMITS = ("over_current_limit", "tire_speed_limit", "roller_speed_limit")

#: Start modes of a run (``tirebench launch --cold``): steady rolling or cold.
START_MODES = ("steady", "cold")


def controller_kinds() -> tuple[str, ...]:
    """Controller kinds the offline loop and the controller node build."""
    from tirebench_control.controller_factory import CONTROLLER_KINDS

    return tuple(CONTROLLER_KINDS)


def friction_presets() -> list[str]:
    """Names of the shipped friction presets (MODEL.md §7)."""
    from tirebench_plant.parameters import available_friction_presets

    return list(available_friction_presets())


def friction_models() -> tuple[str, ...]:
    """Friction model names (``friction.model``)."""
    from tirebench_plant.parameters import FRICTION_MODELS

    return tuple(FRICTION_MODELS)


def parameter_sets() -> list[str]:
    """Names of the shipped bench parameter sets."""
    from tirebench_plant.parameters import available_parameter_sets

    return list(available_parameter_sets())


def gain_names(kind: str) -> tuple[str, ...]:
    """Gain keys the controller ``kind`` takes (``gains.<name>`` of the controller node)."""
    from tirebench_control.gains import BacksteppingGains, PIGains

    record = PIGains if kind == "pi" else BacksteppingGains
    return tuple(f.name for f in dataclasses.fields(record) if f.name != "control_period")


def plant_limit_defaults(current_limit: float) -> dict[str, float]:
    """The plant node's default trips (tirebench_plant.plant_node.plant_parameters)."""
    return {
        "over_current_limit": 1.2 * current_limit,
        "tire_speed_limit": 200.0,
        "roller_speed_limit": 70.0,
    }
