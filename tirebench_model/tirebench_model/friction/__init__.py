"""Friction models of docs/model.md §3 and the factory that builds them from parameters.

==========================  ===========================================  =========
name                        model                                        state
==========================  ===========================================  =========
``lugre_lumped``            thesis (3.9)–(3.11)                          z (1)
``lugre_lumped_rolling``    lumped LuGre with the rolling term κR1|ω1|z  z (1)
``lugre_distributed``       LuGre bristles transported along the patch   z_j (N)
``burckhardt``              Burckhardt μ(λ, v), thesis (1.1)             none
``magic_formula``           Pacejka Magic Formula μ(λ)                   none
==========================  ===========================================  =========

Each model's module owns its parameter record and registers its family
(:mod:`.registry`); every module of this package is imported here, so a new
model needs only its module (and a preset YAML).
"""

from __future__ import annotations

import importlib
import pkgutil

from .base import FrictionModel, FrictionPeak, MapPartials
from .factory import make_friction_model
from .lugre import LuGreDistributed, LuGreLumped, LuGreLumpedRolling, stribeck_curve
from .static_maps import Burckhardt, MagicFormula

# The shipped families first (their order is that of the table above), then any
# other module of the package: a module that registers a family needs no line here.
for _module in pkgutil.iter_modules(__path__):
    importlib.import_module(f"{__name__}.{_module.name}")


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
