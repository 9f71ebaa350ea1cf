"""Build a controller by name from a bench, a friction map and gain values.

One place for the node and the offline closed loop, so that both run the
same law with the same gains.  Names:

- ``backstepping``: MODEL.md §5 corrected law (with the cross term γ2·c7·s̃);
- ``thesis_form``: the same without the cross term (thesis (4.53), signs fixed);
- ``pi``: the cascaded PI baseline.
"""

from __future__ import annotations

from collections.abc import Mapping
from typing import Any

from tirebench_plant.friction.base import FrictionModel
from tirebench_plant.parameters import BenchParameters

from tirebench_control.backstepping import BacksteppingController
from tirebench_control.gains import BacksteppingGains, GainError, PIGains, gains_from_mapping
from tirebench_control.pi_baseline import CascadedPIController

CONTROLLER_KINDS = ("backstepping", "thesis_form", "pi")


def build_controller(kind: str, params: BenchParameters, friction_map: FrictionModel,
                     gains: Mapping[str, Any] | None = None
                     ) -> BacksteppingController | CascadedPIController:
    """The controller ``kind`` with ``gains`` (names of :mod:`tirebench_control.gains`).

    Raises:
        GainError: unknown kind, unknown gain or invalid value.
    """
    values = dict(gains or {})
    if kind not in CONTROLLER_KINDS:
        raise GainError([f"controller {kind!r} is not one of {CONTROLLER_KINDS}"])
    if kind == "thesis_form":
        if values.get("thesis_form", True) is not True:
            raise GainError(["controller 'thesis_form' cannot take thesis_form = false"])
        values["thesis_form"] = True
    _, parsed = gains_from_mapping({"type": "pi" if kind == "pi" else "backstepping", **values})
    if isinstance(parsed, PIGains):
        return CascadedPIController(params, parsed, friction_map)
    assert isinstance(parsed, BacksteppingGains)
    return BacksteppingController(params, friction_map, parsed)


def retune(old: BacksteppingController | CascadedPIController,
           new: BacksteppingController | CascadedPIController) -> None:
    """Hand the running state of ``old`` to ``new`` (same kind, new gains) for a change mid-run.

    The PI integrators carry over (their values, not their gains: the loop goes
    on from where it was); the backstepping law keeps only a root finder's warm
    start, which changes no result beyond its tolerance, so ``new`` starts fresh.
    The node and :func:`tirebench_control.closed_loop.run_closed_loop` (its
    controller schedule) both retune through here, so a change mid-run is the
    same online and offline.
    """
    if isinstance(old, CascadedPIController) and isinstance(new, CascadedPIController):
        new.slip_integrator = old.slip_integrator
        new.current_integrator = old.current_integrator
