"""The LuGre friction models of docs/model.md §3 items 1–3.

All three share the Stribeck curve (thesis (3.11))

    g(s) = μ_c + (μ_s − μ_c)·exp(−|s/v_s|^α)

and a steady-state map of the form μ_ss = sgn(s)·G(|s|, r) + σ2·s, where
r = R1|ω1| is the tire surface speed [m/s] and G is the "patch function" of
each model:

===================  ==========================================  ==========================
module               model                                       G(a, r)
===================  ==========================================  ==========================
:mod:`.lumped`       ``lugre_lumped``, thesis (3.9)–(3.11)       g(a)
:mod:`.rolling`      ``lugre_lumped_rolling``, the rolling term  a/(a/g + (κ/σ0)·r)
:mod:`.distributed`  ``lugre_distributed``, patch transport      g·(1 − E(L_c/Z))
===================  ==========================================  ==========================

:mod:`.parameters` holds the family's record and g, :mod:`.steady_map` what the
three share (the map and its partials from G, the bristle state
:class:`LuGreModel`), :mod:`.registration` the family's entry in the friction
registry.
"""

from __future__ import annotations

from ..contact_patch import PatchCells
from .distributed import LuGreDistributed
from .lumped import LuGreLumped
from .parameters import LOAD_DISTRIBUTIONS, LuGreParameters, stribeck_curve
from .registration import STATIC_EXCESS
from .rolling import LuGreLumpedRolling
from .steady_map import LuGreModel, PatchPartials

__all__ = [
    "LOAD_DISTRIBUTIONS",
    "STATIC_EXCESS",
    "LuGreDistributed",
    "LuGreLumped",
    "LuGreLumpedRolling",
    "LuGreModel",
    "LuGreParameters",
    "PatchCells",
    "PatchPartials",
    "stribeck_curve",
]
