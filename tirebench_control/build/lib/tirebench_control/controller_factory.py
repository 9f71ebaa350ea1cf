"""Build a controller by name from a bench, a friction map and gain values.

One place for the node and the offline closed loop, so that both run the
same law with the same gains.  The names (``backstepping``, ``thesis_form``,
``pi``) and what each builds are those of :mod:`tirebench_control.controller_registry`.
"""

from __future__ import annotations

import dataclasses
from collections.abc import Mapping

from tirebench_control.controller import Controller
from tirebench_control.controller_registry import controller_kind, controller_kinds, gains_for
from tirebench_control.friction_observer import ObserverSettings
from tirebench_control.gains import GainError
from tirebench_model.friction import make_friction_model
from tirebench_model.friction.base import FrictionModel
from tirebench_model.parameters import (
    BenchParameters,
    FrictionParameters,
    LuGreParameters,
    friction_parameters_from_mapping,
)

#: The kinds registered with this package (a plugin's, registered later, is in
#: :func:`~tirebench_control.controller_registry.controller_kinds` only).
CONTROLLER_KINDS = controller_kinds()


def friction_model_variant(
    params: BenchParameters, base: FrictionParameters, overrides: Mapping[str, object]
) -> FrictionModel:
    """``base`` with friction keys overridden, bound to the bench (the observer's model, a
    mismatched plant).

    ``overrides`` may change the model (``model: lugre_lumped_rolling``), any value
    (``cell_count: 20``, ``bristle_stiffness: 48``) or name another ``preset``, whose
    values then replace base's (the model and, for the distributed model, N stay).

    Raises:
        ParameterError: an unknown key or an invalid value (one line each).
    """
    changes = dict(overrides)
    if not changes:
        return make_friction_model(params, base)
    mapping: dict[str, object] = {"model": base.model}
    if "preset" in changes:
        mapping["preset"] = changes.pop("preset")
        if base.model == "lugre_distributed" and isinstance(base.values, LuGreParameters):
            mapping["cell_count"] = base.values.cell_count
    else:
        mapping.update(
            {f.name: getattr(base.values, f.name) for f in dataclasses.fields(base.values)}
        )
    mapping.update(changes)
    return make_friction_model(params, friction_parameters_from_mapping(mapping))


def build_controller(
    kind: str,
    params: BenchParameters,
    friction_map: FrictionModel,
    gains: Mapping[str, object] | None = None,
    observer: ObserverSettings | None = None,
    observer_model: FrictionModel | None = None,
) -> Controller:
    """The controller ``kind`` with ``gains`` (names of :mod:`tirebench_control.gains`).

    ``observer`` / ``observer_model``: the friction-state observer of docs/model.md
    §5.1 and its friction model (default: ``friction_map``); backstepping only.

    Raises:
        GainError: unknown kind, unknown gain or invalid value; an observer
            with the PI baseline or with a static friction model.
    """
    registered = controller_kind(kind)
    parsed = gains_for(kind, gains)
    if not registered.takes_observer and observer is not None and observer.enabled:
        raise GainError(
            [
                f"the friction-state observer ({observer.kind!r}) needs the backstepping law; "
                f"controller {kind!r} takes observer = none"
            ]
        )
    return registered.build(params, friction_map, parsed, observer, observer_model)


def retune(old: Controller, new: Controller) -> None:
    """Hand the running state of ``old`` to ``new`` (same kind, new gains) for a change mid-run.

    What carries over is the law's own rule (its ``take_over``,
    :class:`~tirebench_control.controller.Controller`): the PI integrators' values (not their
    gains: the loop goes on from where it was), the backstepping law's friction-state observer
    ẑ (docs/model.md §5.1) when both laws have one.  The node and
    :func:`tirebench_control.closed_loop.run_closed_loop` (its controller schedule) both
    retune through here, so a change mid-run is the same online and offline.
    """
    new.take_over(old)
