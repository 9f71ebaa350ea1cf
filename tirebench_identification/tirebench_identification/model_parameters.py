"""Which friction parameters a fit adjusts, their bounds, and the vector ↔ parameter-record map.

A fit works on a vector x of free parameters; everything else comes from a
base :class:`~tirebench_model.parameters.FrictionParameters` (the run's
bench, a preset, or a previous fit).

The LuGre family's μ_s ≥ μ_c constraint (the parameter validator's)
becomes a box bound by fitting the excess Δμ = μ_s − μ_c ≥ 0 instead of
μ_s; μ_s and its standard error (delta method) are reported as derived.

What the data can determine (so what is free by default):

- quasi-static points (steady-state map, docs/model.md §3): the level and slope
  of the Stribeck curve g (μ_c, Δμ) of every LuGre model; the bristle stiffness σ0 only
  through the map's rise from s = 0 — in the distributed model through
  σ0·L_c (L_c stays fixed), in the lumped-rolling model through κ/σ0 (κ
  stays fixed) and not at all in the lumped model, whose map jumps at s = 0;
  never the damping σ1, which acts only while the bristles move;
- time series (dynamic fit): additionally σ1 (and κ of the rolling model);
- the Stribeck velocity v_s, the exponent α and the viscous term σ2 are
  held at their start values by default: over the slips a bench of this
  size reaches (|s| ≲ 2 m/s, against v_s = 12.5 m/s for cdw1999) g is
  μ_s − Δμ·(|s|/v_s)^α + …, so v_s and α trade off against Δμ (fits with
  all three free show correlations above 0.99 and do not converge in
  reasonable time), and σ2·s ≤ 0.004 hides in the curvature of g.  Each of
  them can be freed (``free``) when the runs reach slips near v_s.
- Burckhardt C1…C4 and the Magic Formula's B, C, D, E are all free.
"""

from __future__ import annotations

import dataclasses
from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np
from numpy.typing import NDArray

from tirebench_model.friction import registry
from tirebench_model.friction.lugre import STATIC_EXCESS as STATIC_EXCESS
from tirebench_model.friction.registry import FitQuantity
from tirebench_model.parameters import (
    FrictionParameters,
    LuGreParameters,
    ParameterError,
    load_friction_preset,
)

FloatArray = NDArray[np.float64]

FIT_KINDS = ("static", "dynamic")

#: A fittable quantity: its symbol, unit and allowed interval in a fit (each
#: family declares its own in :mod:`tirebench_model.friction.registry`).
QuantityInfo = FitQuantity

QUANTITIES: dict[str, QuantityInfo] = {
    name: quantity
    for family in registry.families()
    for name, quantity in family.fit.quantities.items()
}
DEFAULT_FREE: dict[tuple[str, str], tuple[str, ...]] = {
    key: free for family in registry.families() for key, free in family.fit.default_free.items()
}
#: Quantities that do not enter the steady-state map of a model (cannot be fitted to quasi-static
#: points).
_NOT_IN_STEADY_STATE: dict[str, frozenset[str]] = {
    model: hidden
    for family in registry.families()
    for model, hidden in family.fit.not_in_steady_state.items()
}


class FitSetupError(ValueError):
    """A fit was asked for something the model or the data cannot give."""


def _family_values(friction: FrictionParameters) -> dict[str, float]:
    """The record's values in its family's fit coordinates (LuGre: with μ_s − μ_c)."""
    to_fit = registry.family_of(friction.model).fit.to_fit_values
    if to_fit is not None:
        return to_fit(friction.values)
    return dict(dataclasses.asdict(friction.values))


def _stribeck_from_coordinates(
    static: float, slope: float, curvature: float, exponent: float
) -> tuple[float, float, float]:
    """(μ_c, Δμ, v_s) from (μ_s, a, b) (module docstring)."""
    excess = slope * slope / curvature
    return static - excess, excess, (slope / curvature) ** (1.0 / exponent)


def default_kind(model: str) -> str:
    """``dynamic`` for the models with a state (the LuGre family), ``static`` for the maps."""
    return "dynamic" if registry.family_of(model).dynamic else "static"


@dataclass(frozen=True)
class Parameterization:
    """The free parameters of one fit and the base values of the others.

    Args:
        base: the model and the values the fit starts from / keeps fixed.
        kind: ``static`` (quasi-static points) or ``dynamic`` (time series).
        free: names of the free quantities (:data:`QUANTITIES`); default
            :data:`DEFAULT_FREE` for the model and kind.
    """

    base: FrictionParameters
    kind: str
    free: tuple[str, ...]

    @classmethod
    def create(
        cls, base: FrictionParameters, kind: str | None = None, free: Sequence[str] | None = None
    ) -> Parameterization:
        model = base.model
        chosen_kind = default_kind(model) if kind is None else kind
        if chosen_kind not in FIT_KINDS:
            raise FitSetupError(f"fit kind must be one of {FIT_KINDS}, got {chosen_kind!r}")
        if (model, chosen_kind) not in DEFAULT_FREE:
            raise FitSetupError(
                f"model {model!r} has no internal state: it is fitted as a static map "
                "(quasi-static points), not as a dynamic model"
            )
        names = tuple(DEFAULT_FREE[(model, chosen_kind)] if free is None else free)
        allowed = set(_family_values(base)) & set(QUANTITIES)
        unknown = [name for name in names if name not in allowed]
        if unknown:
            raise FitSetupError(
                f"cannot fit {', '.join(unknown)} for model {model!r}; fittable: "
                f"{', '.join(sorted(allowed))}"
            )
        if len(set(names)) != len(names) or not names:
            raise FitSetupError(
                f"free parameters must be distinct and at least one, got {list(names)}"
            )
        if "static_friction" in names:
            raise FitSetupError("fit μ_s as 'static_excess' (μ_s − μ_c ≥ 0), not 'static_friction'")
        if chosen_kind == "static":
            hidden = sorted(set(names) & _NOT_IN_STEADY_STATE.get(model, set()))
            if hidden:
                raise FitSetupError(
                    f"{', '.join(hidden)} do(es) not enter the steady state of {model!r}: "
                    "it cannot be fitted to quasi-static points (use a dynamic fit)"
                )
        return cls(base, chosen_kind, names)

    @property
    def model(self) -> str:
        return self.base.model

    def symbols(self) -> list[str]:
        return [QUANTITIES[name].symbol for name in self.free]

    def start(self) -> FloatArray:
        """The base values of the free quantities, moved inside the fit bounds."""
        values = _family_values(self.base)
        lower, upper = self.bounds()
        x = np.array([float(values[name]) for name in self.free])
        span = upper - lower
        inside: FloatArray = np.clip(x, lower + 1e-6 * span, upper - 1e-6 * span)
        return inside

    def bounds(self) -> tuple[FloatArray, FloatArray]:
        return (
            np.array([QUANTITIES[n].lower for n in self.free]),
            np.array([QUANTITIES[n].upper for n in self.free]),
        )

    def friction(self, x: Sequence[float] | FloatArray) -> FrictionParameters:
        """The full friction parameters for the vector ``x`` (validated by the plant library).

        Raises:
            ParameterError: the values are outside the physical ranges.
        """
        values = _family_values(self.base)
        for name, value in zip(self.free, x, strict=True):
            values[name] = float(value)
        family = registry.family_of(self.model)
        if family.fit.from_fit_values is not None:
            record = family.fit.from_fit_values(values)
        else:
            record = family.record(**values)
        return FrictionParameters(model=self.model, preset="", values=record)

    def derived(self, x: FloatArray, covariance: FloatArray) -> list[tuple[str, str, float, float]]:
        """Derived quantities (name, symbol, value, standard error): μ_s from μ_c and μ_s − μ_c."""
        if not isinstance(self.base.values, LuGreParameters) or STATIC_EXCESS not in self.free:
            return []
        values = _family_values(self.base)
        for name, value in zip(self.free, x, strict=True):
            values[name] = float(value)
        gradient = np.zeros(len(self.free))
        gradient[self.free.index(STATIC_EXCESS)] = 1.0
        if "coulomb_friction" in self.free:
            gradient[self.free.index("coulomb_friction")] = 1.0
        variance = float(gradient @ covariance @ gradient)
        return [
            (
                "static_friction",
                "μ_s",
                values["coulomb_friction"] + values[STATIC_EXCESS],
                float(np.sqrt(variance)) if variance >= 0.0 else float("nan"),
            )
        ]


def true_vector(parameterization: Parameterization, friction: FrictionParameters) -> FloatArray:
    """The free quantities' values in another parameter record of the same model (e.g. the
    truth)."""
    if friction.model != parameterization.model:
        raise FitSetupError(
            f"model {friction.model!r} is not the fitted model {parameterization.model!r}"
        )
    values = _family_values(friction)
    return np.array([float(values[name]) for name in parameterization.free])


def check_model(model: str) -> None:
    # Asked of the registry at call time: a model registered after import (a plugin) is known.
    models = registry.model_names()
    if model not in models:
        raise ParameterError([f"friction model {model!r} is not one of {models}"])


#: Presets a fit starts from when the bench's own friction is another family (docs/model.md §7).
START_PRESETS = {family.name: family.fit.start_preset for family in registry.families()}


def default_start(model: str, bench_friction: FrictionParameters) -> FrictionParameters:
    """Start values for fitting ``model``: the bench's own values when they are of the model's
    family
    (a LuGre bench's values start every LuGre model), else the family's preset of
    :data:`START_PRESETS`."""
    check_model(model)
    if bench_friction.model == model:
        return bench_friction
    family = registry.family_of(model)
    if registry.family_of(bench_friction.model) is family:
        return FrictionParameters(model=model, preset="", values=bench_friction.values)
    return load_friction_preset(family.fit.start_preset, model=model)
