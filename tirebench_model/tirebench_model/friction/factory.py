"""A friction model bound to a bench: :func:`make_friction_model`.

The factory takes of a parameter set only the geometry and the friction choice
(:class:`BenchGeometry`), which :class:`tirebench_model.parameters.BenchParameters`
provides; the friction package needs nothing else of the loader.
"""

from __future__ import annotations

from typing import Protocol

from . import registry
from .base import FrictionModel, FrictionRecord


class FrictionChoice(Protocol):
    """A friction model by its registered name and the record of its family's values."""

    @property
    def model(self) -> str: ...
    @property
    def values(self) -> FrictionRecord: ...


class BenchGeometry(Protocol):
    """What a friction model takes of the bench (docs/model.md §1, §4).

    R1, R2 [m], the traction search bound λ_max [-] of the peak, and the bench's own
    friction choice (the default of :func:`make_friction_model`).
    """

    @property
    def tire_radius(self) -> float: ...
    @property
    def roller_radius(self) -> float: ...
    @property
    def slip_ratio_limit(self) -> float: ...
    @property
    def friction(self) -> FrictionChoice: ...


def make_friction_model(
    params: BenchGeometry, friction: FrictionChoice | None = None
) -> FrictionModel:
    """The friction model ``friction`` (default: ``params.friction``) bound to the bench geometry.

    The geometry (R1, R2) and the traction search bound λ_max of the peak come
    from ``params``; the model and its values from ``friction``.
    """
    chosen = params.friction if friction is None else friction
    cls = registry.model_class(chosen.model)
    return cls(chosen.values, params.tire_radius, params.roller_radius, params.slip_ratio_limit)
