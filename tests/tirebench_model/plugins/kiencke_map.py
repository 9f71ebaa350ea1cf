"""A sixth friction model, a static map, as a plugin: Kiencke's rational μ(λ).

    μ = sgn(s)·2·μ_p·λ_p·|λ|/(λ_p² + λ²)

rises from 0 with slope 2μ_p/λ_p, peaks at |λ| = λ_p with μ = μ_p and falls
beyond.  One file and its registration, touching no product file: the map
defines only its curve f(l) and derivatives (``SlipRatioMap`` does the slip
ratio, the partials in (s, ω2), the peak and the empty state), and registers
its family — record, model, fit setup and the keys a perturbed bench scales —
when imported.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import ClassVar

from tirebench_model.friction import registry
from tirebench_model.friction.ops import Ops, Value
from tirebench_model.friction.static_maps import SlipRatioMap
from tirebench_params.ranges import Range, check_fields, positive, raise_if

MODEL = "kiencke"
#: What parameter_perturbation scales of a Kiencke record (both of its values).
PERTURBED = ("peak_friction", "peak_slip_ratio")


@dataclass(frozen=True)
class KienckeParameters:
    """Kiencke's map: peak friction μ_p [-] at the peak slip ratio λ_p [-]."""

    peak_friction: float
    peak_slip_ratio: float

    RANGES: ClassVar[dict[str, Range]] = {
        "peak_friction": positive("μ_p", ""),
        "peak_slip_ratio": Range("λ_p", "", low=0.0, high=1.0, low_open=True),
    }

    def __post_init__(self) -> None:
        raise_if(check_fields(self, self.RANGES, "friction."))


class Kiencke(SlipRatioMap[KienckeParameters]):
    """``kiencke``: μ = sgn(s)·2μ_p·λ_p·|λ|/(λ_p² + λ²)."""

    name = MODEL

    def curve(self, ratio: Value, ops: Ops) -> tuple[Value, Value, Value]:
        # f = A·l/(c + l²), A = 2μ_p·λ_p, c = λ_p²: f' = A(c − l²)/(c + l²)²,
        # f'' = 2A·l(l² − 3c)/(c + l²)³.
        scale = 2.0 * self.parameters.peak_friction * self.parameters.peak_slip_ratio
        c = self.parameters.peak_slip_ratio**2
        q = c + ratio * ratio
        return (
            scale * ratio / q,
            scale * (c - ratio * ratio) / (q * q),
            2.0 * scale * ratio * (ratio * ratio - 3.0 * c) / (q * q * q),
        )


registry.register(
    registry.FrictionFamily(
        name=MODEL,
        record=KienckeParameters,
        models={Kiencke.name: Kiencke},
        dynamic=False,
        fit=registry.FitSetup(
            quantities={
                "peak_friction": registry.FitQuantity("μ_p", "", 1e-3, 5.0),
                "peak_slip_ratio": registry.FitQuantity("λ_p", "", 1e-3, 1.0),
            },
            default_free={(MODEL, "static"): PERTURBED},
            start_preset="",  # no preset shipped: a fit starts from the bench's own values
        ),
        perturbation=registry.Perturbation(keys=PERTURBED),
    )
)
