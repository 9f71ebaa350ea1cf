"""What the controller node runs, from its parameters: the law, its map, its observer (no ROS).

The node (:mod:`tirebench_control.controller_node`) reads its parameter overrides
and hands them here: ``friction_map.<key>`` gives the controller's friction map μ̂
(default: the bench's model), ``observer_friction.<key>`` the observer's model
relative to that map (docs/model.md §5.1), ``gains.<name>`` the gains.  A
:class:`LawSetup` then builds the law for given gains — at start and for each
change of a gain mid-run — through the registry
(:mod:`tirebench_control.controller_registry`), as the offline loop does.
"""

from __future__ import annotations

import dataclasses
from collections.abc import Mapping
from dataclasses import dataclass

from tirebench_control.controller import Controller
from tirebench_control.controller_factory import build_controller, friction_model_variant
from tirebench_control.controller_registry import controller_kind
from tirebench_control.friction_observer import ObserverSettings
from tirebench_model.friction import make_friction_model
from tirebench_model.friction.base import FrictionModel
from tirebench_model.parameters import (
    BenchParameters,
    FrictionParameters,
    friction_parameters_from_mapping,
)

#: Prefixes of the node's parameters that carry a key each: gains, the map, the observer's model.
GAINS, FRICTION_MAP, OBSERVER_FRICTION = "gains.", "friction_map.", "observer_friction."


def prefixed(given: Mapping[str, object], prefix: str) -> dict[str, object]:
    """The entries of ``given`` under ``prefix``, by the key after it."""
    return {name[len(prefix) :]: value for name, value in given.items() if name.startswith(prefix)}


@dataclass(frozen=True)
class LawSetup:
    """Everything the node's law is made of but its gains.

    Attributes:
        kind: the registered controller kind.
        params: the bench the law is designed for.
        map_parameters: the friction parameters of μ̂.
        friction_map: μ̂, the controller's friction map.
        observer: the friction-state observer's settings (docs/model.md §5.1).
        observer_keys: the observer model's friction keys that differ from the map's.
        observer_model: the observer's friction model, when it is not the map's.
    """

    kind: str
    params: BenchParameters
    map_parameters: FrictionParameters
    friction_map: FrictionModel
    observer: ObserverSettings
    observer_keys: Mapping[str, object]
    observer_model: FrictionModel | None

    @classmethod
    def from_parameters(
        cls,
        kind: str,
        params: BenchParameters,
        given: Mapping[str, object],
        observer: tuple[str, float, float],
    ) -> LawSetup:
        """From the node's overrides ``given`` and its observer parameters (kind, L_o, τ_ν).

        Raises:
            ParameterError: an invalid friction key of the map or the observer's model.
            GainError: invalid observer settings.
        """
        map_keys = prefixed(given, FRICTION_MAP)
        map_parameters = friction_parameters_from_mapping(map_keys) if map_keys else params.friction
        friction_map = make_friction_model(params, map_parameters)
        settings = ObserverSettings(*observer)
        observer_keys = prefixed(given, OBSERVER_FRICTION)
        return cls(
            kind,
            params,
            map_parameters,
            friction_map,
            settings,
            observer_keys,
            friction_model_variant(params, map_parameters, observer_keys)
            if settings.enabled and observer_keys
            else None,
        )

    def start_gains(self, given: Mapping[str, object], period: float) -> dict[str, object]:
        """The gains the node starts with: its ``gains.<name>`` overrides, and the control
        period ``period`` [s] for a law whose integrators step once a period (unless given)."""
        gains = prefixed(given, GAINS)
        if controller_kind(self.kind).steps_per_period:
            gains.setdefault("control_period", period)
        return gains

    def build(self, gains: Mapping[str, object]) -> Controller:
        """The law with ``gains`` (names of its gains record).

        Raises:
            GainError: an unknown gain or an invalid value.
        """
        return build_controller(
            self.kind, self.params, self.friction_map, gains, self.observer, self.observer_model
        )

    def observer_label(self) -> str:
        """`` (model name)`` of an enabled observer, for the node's start-up line; else ``""``."""
        if not self.observer.enabled:
            return ""
        model = self.observer_model if self.observer_model is not None else self.friction_map
        return f" ({model.name})"


def effective_gains(law: Controller) -> dict[str, object]:
    """Every gain the law uses, its voltage limit with the V_s default made explicit."""
    values: dict[str, object] = dataclasses.asdict(law.gains)
    if "voltage_limit" in values:
        values["voltage_limit"] = float(law.voltage_limit)
    return values
