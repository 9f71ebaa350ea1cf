"""The LuGre family in the friction registry: fit coordinates, load-time checks, perturbation."""

from __future__ import annotations

import dataclasses
import warnings
from collections.abc import Callable

from tirebench_params.ranges import ParameterWarning

from .. import registry
from ..base import FrictionRecord
from .distributed import LuGreDistributed
from .lumped import LuGreLumped
from .parameters import LuGreParameters
from .rolling import LuGreLumpedRolling

#: The Stribeck level and slope every LuGre model's map determines (μ_c, μ_s − μ_c).
STATIC_EXCESS = "static_excess"
_STRIBECK = ("coulomb_friction", STATIC_EXCESS)
_FIELDS = tuple(f.name for f in dataclasses.fields(LuGreParameters))
# The record's constructor called with keywords: the fit's values are the record's own fields
# (those of _fit_values, floats or not), which the record validates when made.
_make_record: Callable[..., LuGreParameters] = LuGreParameters


def _fit_values(record: FrictionRecord) -> dict[str, float]:
    """The record's fields plus the fit coordinates of the Stribeck curve.

    μ_s ≥ μ_c becomes a box bound by fitting the excess Δμ = μ_s − μ_c ≥ 0
    (identification's ``model_parameters``); slope and curvature of g are
    reported beside it.
    """
    assert isinstance(record, LuGreParameters)
    values: dict[str, float] = dataclasses.asdict(record)
    excess = record.static_friction - record.coulomb_friction
    values[STATIC_EXCESS] = excess
    values["stribeck_slope"] = excess * record.stribeck_velocity**-record.stribeck_exponent
    values["stribeck_curvature"] = excess * record.stribeck_velocity ** (
        -2.0 * record.stribeck_exponent
    )
    return values


def _from_fit_values(values: dict[str, float]) -> LuGreParameters:
    """The record for fit coordinates (μ_s = μ_c + Δμ)."""
    values = {**values, "static_friction": values["coulomb_friction"] + values[STATIC_EXCESS]}
    return _make_record(**{k: v for k, v in values.items() if k in _FIELDS})


def _warn_if_questionable(record: FrictionRecord, prefix: str) -> None:
    assert isinstance(record, LuGreParameters)
    if record.viscous_friction < 0.0:
        warnings.warn(
            f"'{prefix}viscous_friction' (σ2) = {record.viscous_friction} < 0: viscous friction "
            "that falls with slip (the thesis's sign slip, docs/model.md §3); kept as given",
            ParameterWarning,
            stacklevel=4,
        )


def _static_friction_at_least_coulomb(values: dict[str, float]) -> dict[str, float]:
    """Perturbed values with μ_s raised to μ_c where the draw fell below it (μ_c ≤ μ_s)."""
    return {**values, "static_friction": max(values["static_friction"], values["coulomb_friction"])}


_FIT = registry.FitSetup(
    quantities={
        "bristle_stiffness": registry.FitQuantity("σ0", "1/m", 1e-2, 1e5),
        "bristle_damping": registry.FitQuantity("σ1", "s/m", 0.0, 1e3),
        "viscous_friction": registry.FitQuantity("σ2", "s/m", -1.0, 1.0),
        "coulomb_friction": registry.FitQuantity("μ_c", "", 0.0, 5.0),
        STATIC_EXCESS: registry.FitQuantity("μ_s − μ_c", "", 0.0, 5.0),
        "stribeck_velocity": registry.FitQuantity("v_s", "m/s", 1e-3, 1e3),
        "stribeck_exponent": registry.FitQuantity("α", "", 0.05, 2.0),
        "patch_length": registry.FitQuantity("L_c", "m", 1e-3, 10.0),
        "rolling_coefficient": registry.FitQuantity("κ", "1/m", 0.0, 1e4),
    },
    default_free={
        ("lugre_lumped", "static"): _STRIBECK,
        ("lugre_lumped_rolling", "static"): ("bristle_stiffness", *_STRIBECK),
        ("lugre_distributed", "static"): ("bristle_stiffness", *_STRIBECK),
        ("lugre_lumped", "dynamic"): ("bristle_stiffness", "bristle_damping", *_STRIBECK),
        ("lugre_lumped_rolling", "dynamic"): (
            "bristle_stiffness",
            "bristle_damping",
            "rolling_coefficient",
            *_STRIBECK,
        ),
        ("lugre_distributed", "dynamic"): (
            "bristle_stiffness",
            "bristle_damping",
            *_STRIBECK,
        ),
    },
    not_in_steady_state={
        "lugre_lumped": frozenset(
            {"bristle_stiffness", "bristle_damping", "rolling_coefficient", "patch_length"}
        ),
        "lugre_lumped_rolling": frozenset({"bristle_damping", "patch_length"}),
        "lugre_distributed": frozenset({"bristle_damping", "rolling_coefficient"}),
    },
    start_preset="cdw1999",
    to_fit_values=_fit_values,
    from_fit_values=_from_fit_values,
)

registry.register(
    registry.FrictionFamily(
        name="lugre",
        record=LuGreParameters,
        models={cls.name: cls for cls in (LuGreLumped, LuGreLumpedRolling, LuGreDistributed)},
        dynamic=True,
        validate=_warn_if_questionable,
        fit=_FIT,
        # σ0, σ1, μ_c and μ_s: what the calibration and the friction fits estimate.
        perturbation=registry.Perturbation(
            keys=("bristle_stiffness", "bristle_damping", "coulomb_friction", "static_friction"),
            keep_valid=_static_friction_at_least_coulomb,
        ),
    )
)
