"""The controller registry: every control law the node and the offline loop can run.

A *kind* is what a run names under ``controller`` (the node's parameter, the
launcher's ``--controller``, :class:`tirebench_control.comparison.RunSpec`, a
sweep's axis).  Everything a caller needs to know about a kind it asks here —
its gains record (:mod:`tirebench_control.gains`, by its ``type``), the gains
the kind fixes, whether its integrators step once per control period, whether
the friction-state observer can run with it, its builder and its label — and
never compares a kind's name.

Kinds of docs/model.md §5 (and the baseline), registered below:

- ``backstepping``: the corrected law (with the cross term γ2·c7·s̃);
- ``thesis_form``: the same without the cross term (thesis (4.53), signs fixed);
- ``pi``: the cascaded PI baseline.

A law from elsewhere (a plugin) is a :class:`~tirebench_control.controller.Controller`
with a gains record registered by :func:`~tirebench_control.gains.gains_record`;
one :func:`register` call makes it a kind of the node and the offline loop.
"""

from __future__ import annotations

from collections.abc import Callable, Mapping
from dataclasses import dataclass, field
from typing import TypeAlias

from tirebench_control.backstepping import build_backstepping
from tirebench_control.controller import Controller
from tirebench_control.friction_observer import ObserverSettings
from tirebench_control.gains import (
    GainError,
    GainsRecord,
    gains_from_mapping,
    gains_record_type,
    gains_types,
)
from tirebench_control.pi_baseline import build_pi
from tirebench_model.friction.base import FrictionModel
from tirebench_model.parameters import BenchParameters

#: builder(params, friction map μ̂, gains record, observer, observer's model) → the law.
Builder: TypeAlias = Callable[
    [BenchParameters, FrictionModel, GainsRecord, ObserverSettings | None, FrictionModel | None],
    Controller,
]


@dataclass(frozen=True)
class ControllerKind:
    """One control law a run can name.

    Attributes:
        name: the kind, e.g. ``"pi"``.
        label: how reports name it (``"PI baseline"``).
        gains_type: the ``type`` of its gains record (:func:`~tirebench_control.gains.gains_types`).
        build: makes the law from the bench, μ̂, the gains record and the observer.
        fixed_gains: gains the kind sets itself (``thesis_form = True``); a run may
            repeat them but not change them.
        takes_observer: whether the friction-state observer of docs/model.md §5.1 can run with it.
        steps_per_period: its integrators step once a control period: the gains get
            ``control_period`` from the run's period unless given.
    """

    name: str
    label: str
    gains_type: str
    build: Builder
    fixed_gains: Mapping[str, object] = field(default_factory=dict)
    takes_observer: bool = True
    steps_per_period: bool = False

    @property
    def gains_record(self) -> type[GainsRecord]:
        """The class of its gains record."""
        return gains_record_type(self.gains_type)


_KINDS: dict[str, ControllerKind] = {}


def register(kind: ControllerKind) -> ControllerKind:
    """Add ``kind``.

    Raises:
        ValueError: the name is taken, or its gains type is not registered.
    """
    if kind.name in _KINDS:
        raise ValueError(f"controller kind {kind.name!r} is registered twice")
    if kind.gains_type not in gains_types():
        raise ValueError(
            f"controller kind {kind.name!r}: gains type {kind.gains_type!r} is not registered "
            f"(registered: {', '.join(gains_types())})"
        )
    _KINDS[kind.name] = kind
    return kind


def unregister(name: str) -> None:
    """Remove the kind ``name`` (a plugin unloaded); unknown names are ignored."""
    _KINDS.pop(name, None)


def controller_kinds() -> tuple[str, ...]:
    """Every kind's name, in registration order."""
    return tuple(_KINDS)


def controller_kind(name: str) -> ControllerKind:
    """The registered kind ``name``.

    Raises:
        GainError: no such kind (the allowed kinds named).
    """
    try:
        return _KINDS[name]
    except KeyError:
        raise GainError([f"controller {name!r} is not one of {controller_kinds()}"]) from None


def labels() -> tuple[tuple[str, str], ...]:
    """(kind, label) of every kind, for reports."""
    return tuple((kind.name, kind.label) for kind in _KINDS.values())


def gains_for(name: str, values: Mapping[str, object] | None = None) -> GainsRecord:
    """The gains record of kind ``name`` with ``values`` (names of :mod:`tirebench_control.gains`).

    Raises:
        GainError: unknown kind, unknown gain, an invalid value, or a change of a
            gain the kind fixes.
    """
    kind = controller_kind(name)
    given = dict(values or {})
    for gain, value in kind.fixed_gains.items():
        taken = given.get(gain, value)
        if taken is not value and (isinstance(value, bool) or taken != value):
            raise GainError([f"controller {name!r} cannot take {gain} = {str(taken).lower()}"])
        given[gain] = value
    return gains_from_mapping({"type": kind.gains_type, **given})[1]


register(ControllerKind("backstepping", "corrected law", "backstepping", build_backstepping))
register(
    ControllerKind(
        "thesis_form", "thesis_form", "backstepping", build_backstepping, {"thesis_form": True}
    )
)
register(
    ControllerKind("pi", "PI baseline", "pi", build_pi, takes_observer=False, steps_per_period=True)
)
