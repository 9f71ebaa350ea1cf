"""A dynamic friction model with an internal state, as a plugin: a relaxed Magic Formula.

The friction coefficient lags the Magic Formula map μ_MF(s, ω2) over a
relaxation length L_r [m] of rolled tire surface:

    dμ/dt = (R1|ω1|/L_r)·(μ_MF(s, ω2) − μ),    ω2 = (s + R1·ω1)/R2

State: μ itself (one value).  Its steady state is the map, so the trajectory
and the controller use μ_MF; the plant integrates the lag, at the rate the
model tells it (``state_stiffness``).  It offers no LuGre bristle state, so
the friction-state observer and the exact replay refuse it by that, not by
name.  One file and its registration, touching no product file.
"""

from __future__ import annotations

import dataclasses
from dataclasses import dataclass
from typing import ClassVar

import numpy as np
from numpy.typing import ArrayLike

from tirebench_model.friction import registry
from tirebench_model.friction.base import (
    FloatArray,
    FrictionModel,
    FrictionPeak,
    FrictionState,
    MapPartials,
    StateStiffness,
)
from tirebench_model.friction.static_maps import MagicFormula, MagicFormulaParameters
from tirebench_params.ranges import Range, check_fields, positive, raise_if

MODEL = "relaxed_magic_formula"
#: What parameter_perturbation scales: the map's peak and the relaxation length.
PERTURBED = ("peak_factor", "relaxation_length")


@dataclass(frozen=True)
class RelaxedMagicFormulaParameters:
    """Magic Formula B, C, D, E [-] (docs/model.md §3 item 5) and the relaxation length L_r [m]."""

    stiffness_factor: float
    shape_factor: float
    peak_factor: float
    curvature_factor: float
    relaxation_length: float

    RANGES: ClassVar[dict[str, Range]] = {
        **MagicFormulaParameters.RANGES,
        "relaxation_length": positive("L_r", "m"),
    }

    def __post_init__(self) -> None:
        raise_if(check_fields(self, self.RANGES, "friction."))

    def magic_formula(self) -> MagicFormulaParameters:
        return MagicFormulaParameters(
            self.stiffness_factor, self.shape_factor, self.peak_factor, self.curvature_factor
        )


class RelaxedMagicFormula(FrictionModel):
    """``relaxed_magic_formula``: μ relaxes to the Magic Formula map over L_r (module docstring)."""

    name = MODEL

    def __init__(
        self,
        values: RelaxedMagicFormulaParameters,
        tire_radius: float,
        roller_radius: float,
        slip_ratio_limit: float = 0.95,
    ) -> None:
        self.parameters = values
        self.tire_radius = float(tire_radius)
        self.roller_radius = float(roller_radius)
        self.slip_ratio_limit = float(slip_ratio_limit)
        self.map = MagicFormula(
            values.magic_formula(), tire_radius, roller_radius, slip_ratio_limit
        )

    @property
    def state_size(self) -> int:
        return 1

    def _target(self, slip_velocity: float, tire_speed: float) -> float:
        roller_speed = (slip_velocity + self.tire_radius * tire_speed) / self.roller_radius
        return self.map.steady_map_scalar(slip_velocity, roller_speed)

    def _relaxation(self, tire_speed: float) -> float:
        return self.tire_radius * abs(tire_speed) / self.parameters.relaxation_length

    def steady_state(self, slip_velocity: float, tire_speed: float) -> FloatArray:
        return np.array([self._target(slip_velocity, tire_speed)])

    def state_stiffness(self, slip_velocity: float, tire_speed: float) -> StateStiffness:
        """No instantaneous slip coupling; the state relaxes at R1|ω1|/L_r; no transport."""
        return StateStiffness(0.0, self._relaxation(tire_speed), 0.0)

    def rates(
        self, state: FrictionState, slip_velocity: float, tire_speed: float
    ) -> tuple[FrictionState, float]:
        mu = float(np.asarray(state, dtype=float).reshape(-1)[0])
        target = self._target(slip_velocity, tire_speed)
        return self._relaxation(tire_speed) * (target - mu), mu

    def state_derivative(
        self, state: FloatArray, slip_velocity: float, tire_speed: float
    ) -> FloatArray:
        return np.atleast_1d(np.asarray(self.rates(state, slip_velocity, tire_speed)[0]))

    def friction_coefficient(
        self, state: FloatArray, slip_velocity: float, tire_speed: float
    ) -> float:
        return self.rates(state, slip_velocity, tire_speed)[1]

    def steady_map(self, slip_velocity: ArrayLike, roller_speed: ArrayLike) -> FrictionState:
        return self.map.steady_map(slip_velocity, roller_speed)

    def steady_map_partials(self, slip_velocity: ArrayLike, roller_speed: ArrayLike) -> MapPartials:
        return self.map.steady_map_partials(slip_velocity, roller_speed)

    def peak(self, roller_speed: float, direction: int) -> FrictionPeak:
        return self.map.peak(roller_speed, direction)


registry.register(
    registry.FrictionFamily(
        name=MODEL,
        record=RelaxedMagicFormulaParameters,
        models={RelaxedMagicFormula.name: RelaxedMagicFormula},
        dynamic=True,
        fit=registry.FitSetup(
            quantities={
                name: registry.FitQuantity(r.symbol, r.unit, 1e-6, 1e3)
                for name, r in RelaxedMagicFormulaParameters.RANGES.items()
            },
            default_free={(MODEL, "dynamic"): PERTURBED},
            start_preset="",  # no preset shipped: a fit starts from the bench's own values
        ),
        perturbation=registry.Perturbation(keys=PERTURBED),
    )
)

#: The record's fields, for the runner's report.
FIELDS = tuple(f.name for f in dataclasses.fields(RelaxedMagicFormulaParameters))
