"""Where the sweep looks up the names it accepts (one place, so a registry can replace it).

Controller kinds and their gains come from the controller registry
(:mod:`tirebench_control.controller_registry`), friction models from the friction-family
registry (:mod:`tirebench_model.friction.registry`), presets and parameter sets from the
parameter library; plant safety limits from the plant node's defaults.
"""

from __future__ import annotations

import dataclasses

from tirebench_control import controller_registry
from tirebench_model import safety
from tirebench_model.friction import registry as friction_registry
from tirebench_model.parameters import available_friction_presets, available_parameter_sets

#: The plant node's safety limits a sweep may set (tirebench_plant.plant_node.SAFETY_LIMITS)
#: and the command timeout; their defaults are the plant node's (see :func:`plant_limit_defaults`).
PLANT_LIMITS = ("over_current_limit", "tire_speed_limit", "roller_speed_limit")

#: Start modes of a run (``tirebench launch --cold``): steady rolling or cold.
START_MODES = ("steady", "cold")


def controller_kinds() -> tuple[str, ...]:
    """Controller kinds the offline loop and the controller node build."""
    return controller_registry.controller_kinds()


def friction_presets() -> list[str]:
    """Names of the shipped friction presets (docs/model.md §7)."""
    return list(available_friction_presets())


def friction_models() -> tuple[str, ...]:
    """Friction model names (``friction.model``)."""
    return friction_registry.model_names()


def parameter_sets() -> list[str]:
    """Names of the shipped bench parameter sets."""
    return list(available_parameter_sets())


def gain_names(kind: str) -> tuple[str, ...]:
    """Gain keys the controller ``kind`` takes (``gains.<name>`` of the controller node)."""
    record = type(controller_registry.gains_for(kind))
    return tuple(f.name for f in dataclasses.fields(record) if f.name != "control_period")


def plant_limit_defaults(current_limit: float) -> dict[str, float]:
    """The plant node's default trips (:mod:`tirebench_model.safety`'s defaults)."""
    return {
        "over_current_limit": safety.default_over_current_limit(current_limit),
        "tire_speed_limit": safety.DEFAULT_TIRE_SPEED_LIMIT,
        "roller_speed_limit": safety.DEFAULT_ROLLER_SPEED_LIMIT,
    }
