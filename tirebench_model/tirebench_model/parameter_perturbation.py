"""A simulated bench that is not exactly its parameter set: seeded parameter perturbation.

A real bench never has exactly the values of its parameter set, so identification
on a simulated plant that runs the nominal values reads them back and proves
nothing about the uncertainty.  :func:`perturb` draws the bench the simulated
plant node runs (``parameter_perturbation`` σ_p > 0, ``perturbation_seed``):
every physical parameter that the calibration and friction fits estimate is
multiplied by exp(σ_p·n), n standard normal (log-normal: a positive value stays
positive, a zero stays zero; its relative spread is ≈ σ_p for small σ_p), independently, from a
generator seeded with the seed — the same seed gives the same bench.

Perturbed (docs/model.md §1, §3 symbols): R, L, K_m, K_f, B, I2, C_ax, B2 and the
friction record's values that its family declares perturbable
(:attr:`tirebench_model.friction.registry.FrictionFamily.perturbation`; LuGre:
σ0, σ1, μ_c, μ_s with μ_s kept ≥ μ_c; Burckhardt: C1, C2, C3; Magic Formula:
B, C, D, E).  Not perturbed: geometry (R1, R2), the normal load F_n, the
inertia on the tire axis, the limits, ratings and sensors — what a bench's
drawings and data sheets fix, and what the nodes' safety rules use.  The nodes
other than the plant keep the nominal set: the controller and the trajectory
are built for the set, as on a real bench.
"""

from __future__ import annotations

import dataclasses
import math

import numpy as np

from .friction import registry as friction_registry
from .parameters import BenchParameters, FrictionParameters

BENCH_KEYS = (
    "armature_resistance",
    "armature_inductance",
    "torque_constant",
    "back_emf_constant",
    "tire_viscous_friction",
    "roller_inertia",
    "load_coefficient",
    "roller_viscous_friction",
)


def perturb(params: BenchParameters, relative: float, seed: int) -> BenchParameters:
    """``params`` with :data:`BENCH_KEYS` and the friction's perturbable keys scaled by exp(σ_p·n).

    Args:
        relative: σ_p ≥ 0 (0 returns ``params`` itself).
        seed: of the generator (module docstring).

    Raises:
        ValueError: σ_p negative or not finite.
    """
    if not (math.isfinite(relative) and relative >= 0.0):
        raise ValueError(f"parameter_perturbation must be a finite number >= 0, got {relative!r}")
    if relative == 0.0:
        return params
    rng = np.random.default_rng(seed)

    def factor() -> float:
        return float(math.exp(relative * rng.standard_normal()))

    bench = {key: getattr(params, key) * factor() for key in BENCH_KEYS}
    nominal = params.friction
    perturbation = friction_registry.family_of(nominal.model).perturbation
    values = {key: getattr(nominal.values, key) * factor() for key in perturbation.keys}
    if perturbation.keep_valid is not None:
        values = perturbation.keep_valid(values)
    # The set's record replaced whole (FrictionParameters(model, preset, values): a
    # perturbed bench is no preset any more).
    friction = FrictionParameters(nominal.model, "", dataclasses.replace(nominal.values, **values))
    perturbed = dataclasses.replace(
        params, name=f"{params.name}_perturbed", friction=friction, **bench
    )
    assert isinstance(perturbed.friction, FrictionParameters)
    return perturbed


def describe_difference(nominal: BenchParameters, actual: BenchParameters) -> str:
    """One line: each perturbed value next to its nominal one (for the plant's log)."""
    parts = [
        f"{key} {getattr(actual, key):.6g} (nominal {getattr(nominal, key):.6g})"
        for key in BENCH_KEYS
    ]
    record, base = actual.friction.values, nominal.friction.values
    if isinstance(record, type(base)):
        parts += [
            f"friction.{key} {getattr(record, key):.6g} (nominal {getattr(base, key):.6g})"
            for key in friction_registry.family_of(actual.friction.model).perturbation.keys
        ]
    return ", ".join(parts)
