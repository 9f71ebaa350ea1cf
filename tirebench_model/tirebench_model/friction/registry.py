"""The friction-family registry: every friction model of docs/model.md §3 and what it can do.

A *family* is a parameter record (its fields, ranges and units, the record's
own validation) shared by one or more models; the LuGre family has three
models, each static map one.  The module that implements a family's models
owns its :class:`FrictionFamily` and calls :func:`register` at import; the
package :mod:`tirebench_model.friction` imports every module of its own, so
a new model is its module with its registration (and a preset YAML to load it by name).
Whoever needs to know what a model can do asks here, never its name:

- ``record`` and its ``RANGES`` (symbol, unit, allowed interval): loading and
  validating a parameter set, the nodes' parameter descriptions;
- ``models``: model name → :class:`~.base.FrictionModel` class, for
  :func:`tirebench_model.friction.make_friction_model`;
- ``dynamic``: the model has an internal state (fitted to time series and
  quasi-static points) or is a static map μ(λ) (quasi-static points only);
  how many values the state has and how fast it moves (what the plant's
  fixed-step integrator must resolve) the model itself says,
  :attr:`~.base.FrictionModel.state_size` and
  :meth:`~.base.FrictionModel.state_stiffness`;
- ``perturbation``: the record fields a perturbed simulated bench scales
  (:mod:`tirebench_model.parameter_perturbation`);
- ``fit``: what identification fits, within which bounds, from which preset;
- ``map_fit``: start and bounds when the family is fitted as the controller's
  map μ̂ to the plant's steady state (issue 5), ``None`` when it is not offered;
- :func:`capability`: an interface a consumer needs beyond
  :class:`~.base.FrictionModel` — the LuGre bristle state
  (:class:`~.lugre.LuGreModel`) that the friction-state observer of
  docs/model.md §5.1 estimates and identification's exact replay integrates;
  :func:`models_with` names the models that offer it.

Nothing here imports the loader, so the families' modules may import it.
"""

from __future__ import annotations

import dataclasses
from collections.abc import Callable, Mapping
from dataclasses import dataclass, field
from typing import TypeVar

from .base import FrictionModel, FrictionRecord

#: An interface some models offer, the class they derive from (:func:`capability`).
Capability = TypeVar("Capability")


@dataclass(frozen=True)
class FitQuantity:
    """A quantity identification can fit: symbol, unit and allowed interval in a fit."""

    symbol: str
    unit: str
    lower: float
    upper: float


@dataclass(frozen=True)
class FitSetup:
    """How identification fits a family (:mod:`tirebench_identification.model_parameters`).

    Attributes:
        quantities: the fittable quantities (a record field, or a derived
            coordinate that ``to_fit_values`` adds) and their fit bounds.
        default_free: (model, fit kind) → the quantities a fit frees by default;
            a (model, kind) absent here cannot be fitted that way.
        not_in_steady_state: model → quantities that do not enter its
            steady-state map (cannot be fitted to quasi-static points).
        start_preset: the preset a fit starts from when the bench's own
            friction is of another family (docs/model.md §7).
        to_fit_values: record → its values in fit coordinates (default: the fields).
        from_fit_values: fit coordinates → the record (default: ``record(**values)``).
    """

    quantities: Mapping[str, FitQuantity]
    default_free: Mapping[tuple[str, str], tuple[str, ...]]
    start_preset: str
    not_in_steady_state: Mapping[str, frozenset[str]] = field(default_factory=dict)
    to_fit_values: Callable[[FrictionRecord], dict[str, float]] | None = None
    from_fit_values: Callable[[dict[str, float]], FrictionRecord] | None = None


@dataclass(frozen=True)
class MapFitSetup:
    """Start and bounds of a least-squares fit of the family's map to the plant's steady state.

    The vector is the record's fields in declaration order (``control.map_fitting``).
    """

    start: tuple[float, ...]
    lower: tuple[float, ...]
    upper: tuple[float, ...]


@dataclass(frozen=True)
class Perturbation:
    """What a perturbed simulated bench scales of a family's record (docs/model.md §7).

    Attributes:
        keys: the record fields scaled, each by its own draw, in this order (the
            ones the calibration and the friction fits estimate).
        keep_valid: the scaled values → values the record accepts (LuGre: μ_s
            raised to μ_c); None when every draw is valid as it is.
    """

    keys: tuple[str, ...]
    keep_valid: Callable[[dict[str, float]], dict[str, float]] | None = None


@dataclass(frozen=True)
class FrictionFamily:
    """One parameter family of docs/model.md §3 and its models.

    Attributes:
        name: the family's name, also the keyword of its record on
            :class:`~tirebench_model.parameters.FrictionParameters` (``lugre``).
        record: the parameter record class (a frozen dataclass with ``RANGES``).
        models: model name → its :class:`~.base.FrictionModel` class, in table order.
        dynamic: True when the models carry an internal state (LuGre bristles).
        fit: how identification fits it.
        perturbation: which of its values a perturbed simulated bench scales.
        map_fit: how the controller's map μ̂ is fitted with it (None: not offered).
        validate: extra load-time checks that warn rather than reject (σ2 < 0).
    """

    name: str
    record: type[FrictionRecord]
    models: Mapping[str, type[FrictionModel]]
    dynamic: bool
    fit: FitSetup
    perturbation: Perturbation
    map_fit: MapFitSetup | None = None
    validate: Callable[[FrictionRecord, str], None] | None = None

    @property
    def field_names(self) -> tuple[str, ...]:
        """The record's fields, in declaration order (the keys of a preset)."""
        return tuple(f.name for f in dataclasses.fields(self.record))


_FAMILIES: dict[str, FrictionFamily] = {}
_FAMILY_OF_MODEL: dict[str, FrictionFamily] = {}


def register(family: FrictionFamily) -> FrictionFamily:
    """Add ``family`` (called once by the module that defines it).

    Raises:
        ValueError: the family's or one of its models' names is already taken.
    """
    if family.name in _FAMILIES:
        raise ValueError(f"friction family {family.name!r} is registered twice")
    taken = sorted(set(family.models) & set(_FAMILY_OF_MODEL))
    if taken:
        raise ValueError(f"friction model(s) {', '.join(taken)} already registered")
    for model, cls in family.models.items():
        if cls.name != model:
            raise ValueError(
                f"friction model class {cls.__name__} is named {cls.name!r}, not {model!r}"
            )
    _FAMILIES[family.name] = family
    for model in family.models:
        _FAMILY_OF_MODEL[model] = family
    return family


def families() -> tuple[FrictionFamily, ...]:
    """Every registered family, in registration order."""
    return tuple(_FAMILIES.values())


def model_names() -> tuple[str, ...]:
    """Every registered model name, family by family (the order of docs/model.md §3's table)."""
    return tuple(model for family in _FAMILIES.values() for model in family.models)


def family_of(model: str) -> FrictionFamily:
    """The family of ``model``.

    Raises:
        KeyError: ``model`` is not registered.
    """
    return _FAMILY_OF_MODEL[model]


def model_class(model: str) -> type[FrictionModel]:
    """The :class:`~.base.FrictionModel` class of ``model``."""
    return _FAMILY_OF_MODEL[model].models[model]


def continuous_map_models() -> tuple[str, ...]:
    """Models whose steady-state map rises continuously from μ = 0 at s = 0 (docs/model.md §4).

    The others (``lugre_lumped``, whose map jumps at s = 0) cannot serve the
    trajectory's slip inversion or a stateless plant.
    """
    return tuple(model for model in model_names() if model_class(model).continuous_map)


def dynamic_models() -> tuple[str, ...]:
    """Models with an internal friction state."""
    return tuple(m for f in _FAMILIES.values() if f.dynamic for m in f.models)


def static_models() -> tuple[str, ...]:
    """Static maps μ(λ) (no internal state)."""
    return tuple(m for f in _FAMILIES.values() if not f.dynamic for m in f.models)


def capability(model: FrictionModel, kind: type[Capability]) -> Capability | None:
    """``model`` as a ``kind`` when it offers that interface, else None.

    The consumer of an interface asks for it here (the observer and the replay:
    :class:`~.lugre.LuGreModel`), so any registered model that implements it
    serves, and any other is refused by what it lacks, not by its name.
    """
    return model if isinstance(model, kind) else None


def models_with(kind: type[object]) -> tuple[str, ...]:
    """The registered models whose class offers ``kind`` (:func:`capability`), in table order."""
    return tuple(model for model in model_names() if issubclass(model_class(model), kind))


def map_fit_families() -> tuple[str, ...]:
    """Families offered as a fitted controller map μ̂ (``map_fit`` set)."""
    return tuple(f.name for f in _FAMILIES.values() if f.map_fit is not None)


def listing(models: tuple[str, ...]) -> str:
    """``"a, b or c"``: models named in an error message."""
    if len(models) < 2:
        return "".join(models)
    return f"{', '.join(models[:-1])} or {models[-1]}"
