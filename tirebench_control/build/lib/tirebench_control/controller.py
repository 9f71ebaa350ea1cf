"""The control law as the node, the offline loop and the input guard drive it (docs/model.md §5).

Every law of this package — the corrected backstepping law and its thesis form
(:mod:`tirebench_control.backstepping`), the cascaded PI baseline
(:mod:`tirebench_control.pi_baseline`) — and every wrapper that stands in for
one (:class:`~tirebench_control.sensed_measurement.SensedController`) is a
:class:`Controller`.  A law from elsewhere is one too, and names itself to
the node and the offline loop through :mod:`tirebench_control.controller_registry`.
"""

from __future__ import annotations

from typing import Protocol

from tirebench_control.gains import GainsRecord
from tirebench_control.signals import ControlOutput, Measurement, ReferencePoint
from tirebench_model.friction.base import FrictionModel

#: How a run starts (docs/model.md §4): on steady rolling, or cold (i = 0, friction state zero).
START_MODES = ("steady", "cold")


def check_start_mode(start_mode: str) -> None:
    """Raises ValueError unless ``start_mode`` is one of :data:`START_MODES`."""
    if start_mode not in START_MODES:
        raise ValueError(f"start mode must be steady or cold, got {start_mode!r}")


class Controller(Protocol):
    """One control law, called once per control period with the measured state.

    It turns a measurement (ω1, ω2, i) and one reference sample into a voltage command
    (:meth:`compute`).  What it keeps between calls (integrators, an observer's state)
    :meth:`reset` clears at a run's start and :meth:`take_over` carries across a change of
    gains in a run.
    """

    @property
    def kind(self) -> str:
        """The law's family, e.g. ``"backstepping"`` or ``"pi"`` (what results name)."""
        ...

    @property
    def gains(self) -> GainsRecord:
        """Its gains record (:mod:`tirebench_control.gains`)."""
        ...

    @property
    def voltage_limit(self) -> float:
        """V_lim, where the command saturates [V]."""
        ...

    @property
    def control_period(self) -> float | None:
        """T, the step its integrators advance by each call [s]; ``None`` for a law that keeps
        no state per period (it may then run at any period)."""
        ...

    @property
    def friction_map(self) -> FrictionModel | None:
        """μ̂, its friction map, if it has one (reports name it)."""
        ...

    def reset(self, start_mode: str = "steady") -> None:
        """A run's start, ``steady`` or ``cold`` (:data:`START_MODES`): forget the last run."""
        ...

    def compute(self, measurement: Measurement, reference: ReferencePoint) -> ControlOutput:
        """The command for one measurement and one reference sample."""
        ...

    def take_over(self, running: Controller) -> None:
        """Go on from the state of ``running`` (the same law, other gains), mid-run."""
        ...

    def describe(self) -> str:
        """One line naming the law, its gains and options (``ClosedLoopResult``)."""
        ...


def describe_gains(kind: str, gains: GainsRecord, options: str = "") -> str:
    """``kind (name=value, ...)``, with ``options`` after the gains: how a law describes
    itself."""
    values = ", ".join(f"{name}={value}" for name, value in vars(gains).items())
    return f"{kind} ({values}{options})"
