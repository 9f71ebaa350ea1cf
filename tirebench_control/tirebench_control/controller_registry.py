"""The controller registry: every control law the node and the offline loop can run.

A *kind* is what a run names under ``controller`` (the node's parameter, the
launcher's ``--controller``, :class:`tirebench_control.comparison.RunSpec`):
its gains record (:mod:`tirebench_control.gains`, by its ``type``), the gains
the kind fixes, its builder, and the label reports print.  The node
(:mod:`tirebench_control.controller_node`), the factory
(:mod:`tirebench_control.controller_factory`), the launcher, the recorder's
run metadata and the thesis comparison read it from here, so a new law is its
module, its gains record and one :func:`register` call below.

Kinds of docs/model.md §5 (and the baseline):

- ``backstepping``: the corrected law (with the cross term γ2·c7·s̃);
- ``thesis_form``: the same without the cross term (thesis (4.53), signs fixed);
- ``pi``: the cascaded PI baseline.
"""

from __future__ import annotations

from collections.abc import Callable, Mapping
from dataclasses import dataclass, field
from typing import TYPE_CHECKING, TypeAlias

from tirebench_control.gains import (
    BacksteppingGains,
    GainError,
    GainsRecord,
    PIGains,
    gains_from_mapping,
)

if TYPE_CHECKING:
    # The laws are imported by their builders only: the launcher reads the kinds'
    # names from here and stays free of numpy/scipy at start-up.
    from tirebench_control.backstepping import BacksteppingController
    from tirebench_control.friction_observer import ObserverSettings
    from tirebench_control.pi_baseline import CascadedPIController
    from tirebench_model.friction.base import FrictionModel
    from tirebench_model.parameters import BenchParameters

#: A control law as the node and the closed loop drive it.
Controller: TypeAlias = "BacksteppingController | CascadedPIController"
#: builder(params, friction map μ̂, gains record, observer, observer's model) → the law.
Builder: TypeAlias = Callable[
    [
        "BenchParameters",
        "FrictionModel",
        GainsRecord,
        "ObserverSettings | None",
        "FrictionModel | None",
    ],
    "Controller",
]


@dataclass(frozen=True)
class ControllerKind:
    """One control law a run can name.

    Attributes:
        name: the kind, e.g. ``"pi"``.
        label: how reports name it (``"PI baseline"``).
        gains_type: the ``type`` of its gains record in :mod:`tirebench_control.gains`.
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


_KINDS: dict[str, ControllerKind] = {}


def register(kind: ControllerKind) -> ControllerKind:
    """Add ``kind``.

    Raises:
        ValueError: the name is taken.
    """
    if kind.name in _KINDS:
        raise ValueError(f"controller kind {kind.name!r} is registered twice")
    _KINDS[kind.name] = kind
    return kind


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


def _backstepping(
    params: BenchParameters,
    friction_map: FrictionModel,
    gains: GainsRecord,
    observer: ObserverSettings | None,
    observer_model: FrictionModel | None,
) -> Controller:
    from tirebench_control.backstepping import BacksteppingController

    assert isinstance(gains, BacksteppingGains)
    return BacksteppingController(params, friction_map, gains, observer, observer_model)


def _pi(
    params: BenchParameters,
    friction_map: FrictionModel,
    gains: GainsRecord,
    observer: ObserverSettings | None,
    observer_model: FrictionModel | None,
) -> Controller:
    from tirebench_control.pi_baseline import CascadedPIController

    assert isinstance(gains, PIGains)
    return CascadedPIController(params, gains, friction_map)


register(ControllerKind("backstepping", "corrected law", "backstepping", _backstepping))
register(
    ControllerKind(
        "thesis_form", "thesis_form", "backstepping", _backstepping, {"thesis_form": True}
    )
)
register(
    ControllerKind("pi", "PI baseline", "pi", _pi, takes_observer=False, steps_per_period=True)
)
