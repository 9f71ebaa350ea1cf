"""Friction models of MODEL.md §3 and the factory that builds them from parameters.

==========================  ===========================================  =========
name                        model                                        state
==========================  ===========================================  =========
``lugre_lumped``            thesis (3.9)–(3.11)                          z (1)
``lugre_lumped_rolling``    lumped LuGre with the rolling term κR1|ω1|z  z (1)
``lugre_distributed``       LuGre bristles transported along the patch   z_j (N)
``burckhardt``              Burckhardt μ(λ, v), thesis (1.1)             none
``magic_formula``           Pacejka Magic Formula μ(λ)                   none
==========================  ===========================================  =========
"""

from __future__ import annotations

from ..parameters import BenchParameters, FrictionParameters
from .base import FrictionModel, FrictionPeak, MapPartials
from .lugre import LuGreDistributed, LuGreLumped, LuGreLumpedRolling, stribeck_curve
from .static_maps import Burckhardt, MagicFormula

_MODEL_CLASSES: dict[str, type[FrictionModel]] = {
    cls.name: cls
    for cls in (LuGreLumped, LuGreLumpedRolling, LuGreDistributed, Burckhardt, MagicFormula)
}


def make_friction_model(
    params: BenchParameters, friction: FrictionParameters | None = None
) -> FrictionModel:
    """The friction model ``friction`` (default: ``params.friction``) bound to the bench geometry.

    The geometry (R1, R2) and the traction search bound λ_max of the peak come
    from ``params``; the model and its values from ``friction``.
    """
    chosen = params.friction if friction is None else friction
    cls = _MODEL_CLASSES[chosen.model]
    return cls(chosen.values, params.tire_radius, params.roller_radius, params.slip_ratio_limit)


__all__ = [
    "Burckhardt",
    "FrictionModel",
    "FrictionPeak",
    "LuGreDistributed",
    "LuGreLumped",
    "LuGreLumpedRolling",
    "MagicFormula",
    "MapPartials",
    "make_friction_model",
    "stribeck_curve",
]
