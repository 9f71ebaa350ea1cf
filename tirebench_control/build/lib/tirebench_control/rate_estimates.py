"""Closed-form decay-rate estimates of docs/model.md §5, to compare runs against.

Both are linearisations about a steady operating point (s, ω2) on the
controller's map μ̂; tests and the write-up compare them with rates fitted to
simulated errors.
"""

from __future__ import annotations

import math

from tirebench_control.slip_dynamics import SlipDynamics
from tirebench_model.friction.base import FrictionModel
from tirebench_model.parameters import BenchParameters


def roller_speed_error_decay_rate(
    params: BenchParameters,
    friction_map: FrictionModel,
    slip_velocity: float,
    roller_speed: float,
    roller_speed_gain: float = 0.0,
) -> float:
    """Decay rate of ω̃2 when s tracks its reference [1/s] (docs/model.md §5).

        k_ω + ℓ'(ω2) + (F_n·R2/I2)·∂μ̂/∂ω2

    with ℓ' = T_load'(ω2)/I2 and ∂μ̂/∂ω2 at constant s.  k_ω = 0 is the
    thesis controller, whose (4.58)–(4.59) keep only ℓ'.
    """
    dyn = SlipDynamics(params)
    _, d_load, _ = dyn.load_per_inertia(roller_speed)
    d_roller = float(friction_map.steady_map_partials(slip_velocity, roller_speed).d_roller_speed)
    return roller_speed_gain + d_load + dyn.roller_friction_gain * d_roller


def slip_error_decay_rate_quasi_static(
    params: BenchParameters,
    friction_map: FrictionModel,
    slip_gain: float,
    slip_velocity: float,
    roller_speed: float,
    bristle_stiffness: float,
    bristle_damping: float,
) -> float:
    """Decay rate of s̃ with a dynamic-friction plant, quasi-statically [1/s].

    docs/model.md §5: μ − μ̂ ≈ (σ1/σ0)·(∂μ_ss/∂s)·ds/dt, so the law's
    ds̃/dt = −f·s̃ becomes ds̃/dt ≈ −f·s̃ − c3·(σ1/σ0)·(∂μ̂/∂s)·ds̃/dt, i.e.

        f / (1 + c3·σ1·(∂μ̂/∂s)/σ0)

    Valid while f is well below the friction state's relaxation rate.

    Args:
        slip_gain: f [1/s].
        slip_velocity, roller_speed: the operating point (s [m/s], ω2 [rad/s]).
        bristle_stiffness: σ0 [1/m].  bristle_damping: σ1 [s/m].
    """
    dyn = SlipDynamics(params)
    d_slip = float(friction_map.steady_map_partials(slip_velocity, roller_speed).d_slip)
    if not math.isfinite(d_slip):
        raise ValueError(
            f"∂μ̂/∂s is not finite at s = {slip_velocity!r} m/s, ω2 = {roller_speed!r} rad/s; "
            "choose an operating point away from the map's non-smooth points"
        )
    return slip_gain / (1.0 + dyn.friction_gain * bristle_damping * d_slip / bristle_stiffness)
