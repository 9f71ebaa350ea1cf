"""Friction models replayed along a recorded run: μ(t) from the recorded s(t) and ω1(t).

A dynamic friction model's state is driven by the motion of the contact
only (docs/model.md §3): given the slip velocity s(t) and the tire speed ω1(t)
of a run, its bristle deflections and μ(t) follow without the rest of the
bench.  That is how a dynamic model is fitted to a time series: simulate it
along the recorded s and ω1 and compare its μ with the measured one.

Every LuGre model of §3 is, per state z_j, a scalar linear ODE

    dz_j/dt = u_j(t) − λ(t)·z_j,

    lugre_lumped            λ = β,            u = s
    lugre_lumped_rolling    λ = β + κ·r,      u = s
    lugre_distributed       λ = β + c,        u_j = s + c·z_{j−1}  (z_0 = 0)

with β = σ0·|s|/g(s) [1/s], r = R1·|ω1| [m/s] and, for the distributed
model, c = r/Δζ [1/s] — the nodal first-order upwind discretisation the
plant integrates (docs/model.md §3 "Reference discretisation", the same N and
load weights), so a replay with the plant's parameters reproduces the
plant's μ.  The cells depend on each other only downstream, so they are
solved one after the other, each over the whole run at once
(:mod:`.linear_recurrence`).

Over one sample interval [t_k, t_{k+1}] (length h) the rate is taken as the
trapezoid mean λ̄ = (λ_k + λ_{k+1})/2 and the input as the straight line
between u_k and u_{k+1} (first-order hold); the ODE is then solved exactly:

    z_{k+1} = e^{−x}·z_k + h·[χ(x)·u_k + (ψ(x) − χ(x))·u_{k+1}],   x = λ̄·h,

    ψ(x) = (1 − e^{−x})/x,   χ(x) = (1 − e^{−x}(1 + x))/x² = −ψ'(x),

second order in h for smooth inputs and unconditionally stable (x may be
large: a fast cell simply follows its input).  μ at each sample is the
model's output equation, μ = σ0·Σw_j z_j + σ1·Σw_j·dz_j/dt + σ2·s with
dz_j/dt = u_j − λ·z_j (docs/model.md §3).

The run starts with the friction state at its steady state for the first
sample's (s, ω1) — the model's own ``steady_state`` (for the distributed
model the exact steady state of the discretised patch) — as the bench's runs
do (docs/model.md §4); any error in that start decays within a few relaxation
lengths.

Static maps (Burckhardt, Magic Formula) have no state: μ = μ_ss(s, ω2).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
from numpy.typing import ArrayLike, NDArray

from tirebench_model.friction import FrictionModel
from tirebench_model.friction import registry as friction_registry
from tirebench_model.friction.lugre import LuGreModel, stribeck_curve

from .linear_recurrence import DecayingRecurrence

FloatArray = NDArray[np.float64]


@dataclass(frozen=True)
class ContactMotion:
    """The contact's motion along a run, one value per sample.

    Attributes:
        time: t [s], strictly increasing.
        slip_velocity: s = R2·ω2 − R1·ω1 [m/s].
        tire_speed: ω1 [rad/s].
        roller_speed: ω2 [rad/s].
    """

    time: FloatArray
    slip_velocity: FloatArray
    tire_speed: FloatArray
    roller_speed: FloatArray

    def __post_init__(self) -> None:
        arrays = {}
        for name in ("time", "slip_velocity", "tire_speed", "roller_speed"):
            value = np.asarray(getattr(self, name), dtype=float).reshape(-1)
            if not np.all(np.isfinite(value)):
                raise ValueError(f"contact motion: '{name}' has non-finite samples")
            arrays[name] = value
            object.__setattr__(self, name, value)
        sizes = {name: value.size for name, value in arrays.items()}
        if len(set(sizes.values())) != 1:
            raise ValueError(
                f"contact motion: every signal needs one value per sample, got {sizes}"
            )
        if arrays["time"].size < 2:
            raise ValueError("contact motion: at least 2 samples are needed")
        if np.any(np.diff(arrays["time"]) <= 0.0):
            raise ValueError("contact motion: time must be strictly increasing")

    def __len__(self) -> int:
        return int(self.time.size)

    def select(self, index: slice | NDArray[np.bool_] | NDArray[np.int64]) -> ContactMotion:
        """The samples at ``index`` (a contiguous slice for a replay)."""
        return ContactMotion(
            self.time[index],
            self.slip_velocity[index],
            self.tire_speed[index],
            self.roller_speed[index],
        )


#: Below this exponent the moments are evaluated by their power series (the recurrence cancels).
_SERIES_BELOW = 2.0
_SERIES_TERMS = 24  # 2^24/29! < 1e-23: the series is exact to rounding below x = 2
_MAX_ORDER = 5


def _series_coefficients(order: int) -> FloatArray:
    """J_m(x) = Σ_n (−x)^n·m!/(m + n + 1)!, highest power first (for numpy's polyval)."""
    coefficients = [
        (-1.0) ** n * math.factorial(order) / math.factorial(order + n + 1)
        for n in range(_SERIES_TERMS)
    ]
    return np.array(coefficients[::-1])


_J_SERIES = [_series_coefficients(m) for m in range(_MAX_ORDER + 1)]


def exponential_moments(exponent: FloatArray, max_order: int = _MAX_ORDER) -> list[FloatArray]:
    """J_m(x) = ∫₀¹ e^{−x(1−θ)}·θ^m dθ for m = 0…max_order and x ≥ 0.

    Power series below x = 2, else the recurrence J_0 = (1 − e^{−x})/x,
    J_m = (1 − m·J_{m−1})/x (it multiplies rounding errors by m/x ≤ 2.5 per
    step there, harmless for m ≤ 5).
    """
    if not 0 <= max_order <= _MAX_ORDER:
        raise ValueError(f"max_order must be in [0, {_MAX_ORDER}], got {max_order!r}")
    x = np.asarray(exponent, dtype=float)
    small = x < _SERIES_BELOW
    xs = np.where(small, x, 0.0)
    xl = np.where(small, 1.0, x)
    moments = []
    previous = -np.expm1(-xl) / xl
    for order in range(max_order + 1):
        if order:
            previous = (1.0 - order * previous) / xl
        moments.append(np.where(small, np.polyval(_J_SERIES[order], xs), previous))
    return moments


# Cubic Hermite basis on θ ∈ [0, 1] (coefficients of θ⁰…θ³): value at 0, slope at 0, value at 1,
# slope at 1.
_HERMITE = (
    np.array([1.0, 0.0, -3.0, 2.0]),
    np.array([0.0, 1.0, -2.0, 1.0]),
    np.array([0.0, 0.0, 3.0, -2.0]),
    np.array([0.0, 0.0, -1.0, 1.0]),
)
_HERMITE_RATE_CORRECTION = tuple(
    np.polynomial.polynomial.polymul(basis, [1.0, -2.0, 1.0]) for basis in _HERMITE
)


def _forcing_weights(end_exponent: FloatArray, rate_change: FloatArray) -> tuple[FloatArray, ...]:
    """∫₀¹ e^{−x₁(1−θ)}·(1 + δ·(1−θ)²)·H(θ) dθ for the four Hermite basis functions H.

    x₁ = λ_{k+1}·h and δ = (λ_{k+1} − λ_k)·h/2: the first-order correction for
    a rate that changes linearly over the interval (module docstring).
    """
    moments = exponential_moments(end_exponent)

    def integral(polynomial: FloatArray) -> FloatArray:
        total: FloatArray = sum(c * moments[m] for m, c in enumerate(polynomial) if c)
        return total

    return tuple(
        integral(basis) + rate_change * integral(corrected)
        for basis, corrected in zip(_HERMITE, _HERMITE_RATE_CORRECTION, strict=True)
    )


def _time_derivative(values: FloatArray, time: FloatArray) -> FloatArray:
    """d/dt of a sampled signal: second-order centred differences (one-sided at the ends)."""
    return np.gradient(values, time, edge_order=2)


def replay_friction(
    model: FrictionModel, motion: ContactMotion, initial_state: ArrayLike | None = None
) -> FloatArray:
    """μ at every sample of ``motion`` for ``model`` (module docstring).

    Args:
        model: any friction model of :func:`tirebench_model.friction.make_friction_model`.
        motion: the recorded contact motion.
        initial_state: the friction state at the first sample (default: steady
            state for the first sample's s and ω1); ignored by static maps.
    """
    s = motion.slip_velocity
    bristles = friction_registry.capability(model, LuGreModel)
    if bristles is None:
        if friction_registry.family_of(model.name).dynamic:
            replayable = friction_registry.listing(friction_registry.models_with(LuGreModel))
            raise ValueError(
                f"{model.name} has a friction state but no replay (models with one: {replayable})"
            )
        return np.asarray(model.steady_map(s, motion.roller_speed), dtype=float)
    lugre = bristles.parameters
    cells = bristles.cells
    time = motion.time
    r = model.tire_radius * np.abs(motion.tire_speed)
    g = stribeck_curve(np.abs(s), lugre)[0]
    rate = lugre.bristle_stiffness * np.abs(s) / g
    if bristles.rolling_coefficient:
        rate = rate + bristles.rolling_coefficient * r
    transport = r / cells.length if cells is not None else np.zeros_like(r)
    rate = rate + transport
    step = np.diff(time)
    exponent = 0.5 * (rate[:-1] + rate[1:]) * step
    w00, w10, w01, w11 = (
        step * w for w in _forcing_weights(rate[1:] * step, 0.5 * (rate[1:] - rate[:-1]) * step)
    )
    w10, w11 = w10 * step, w11 * step
    recurrence = DecayingRecurrence(exponent)
    if initial_state is None:
        start = np.asarray(
            model.steady_state(float(s[0]), float(time.size and motion.tire_speed[0])), dtype=float
        ).reshape(-1)
    else:
        start = np.asarray(initial_state, dtype=float).reshape(-1)
        if start.size != model.state_size:
            raise ValueError(f"{model.name} state has {model.state_size} values, got {start.size}")
    slip_rate = _time_derivative(s, time)
    # The forcing of every cell is F_s + A·z_{j−1,k} + B·ż_{j−1,k} + C·z_{j−1,k+1} + D·ż_{j−1,k+1}
    # (u_j = s + c·z_{j−1}, u̇_j = ṡ + ċ·z_{j−1} + c·ż_{j−1}): the parts that do not depend on the
    # cell once.
    slip_forcing = w00 * s[:-1] + w10 * slip_rate[:-1] + w01 * s[1:] + w11 * slip_rate[1:]
    count = bristles.cell_count
    states = np.empty((count, s.size))
    recurrence.solve(slip_forcing, start[0], out=states[0])
    if cells is not None:
        transport_rate = _time_derivative(transport, time)
        a = w00 * transport[:-1] + w10 * transport_rate[:-1]
        b = w10 * transport[:-1]
        c = w01 * transport[1:] + w11 * transport_rate[1:]
        d = w11 * transport[1:]
        forcing = np.empty(s.size - 1)
        upstream_rate = s - rate * states[0]  # ż_1 (z_0 = 0)
        for cell in range(1, count):
            upstream = states[cell - 1]
            np.multiply(a, upstream[:-1], out=forcing)
            forcing += slip_forcing
            forcing += b * upstream_rate[:-1]
            forcing += c * upstream[1:]
            forcing += d * upstream_rate[1:]
            z = recurrence.solve(forcing, start[cell], out=states[cell])
            upstream_rate = s + transport * upstream - rate * z
        weights = cells.weights
        deflection = weights @ states  # Σ w_j z_j
        upstream_sum = weights[1:] @ states[:-1]  # Σ w_j z_{j−1}
        deflection_rate = weights.sum() * s + transport * upstream_sum - rate * deflection
    else:
        deflection = states[0]
        deflection_rate = s - rate * deflection
    friction: FloatArray = (
        lugre.bristle_stiffness * deflection
        + lugre.bristle_damping * deflection_rate
        + lugre.viscous_friction * s
    )
    return friction


def _patch_fill(weights: FloatArray, decay: FloatArray) -> FloatArray:
    """Σ_j w_j·(1 − e^{−j·ℓ}) for every ℓ ≥ 0 (∞ allowed).

    For the uniform load's trapezoid weights (w_j = 1/N, w_N = 1/(2N)) the
    geometric sum has a closed form, Σ_{j<N}(1 − ρ^j) = (N − 1) − ρ(1 − ρ^{N−1})/(1 − ρ);
    other loads are summed cell by cell.
    """
    n = weights.size
    uniform = np.full(n, 1.0 / n)
    uniform[-1] = 0.5 / n
    if n > 1 and np.allclose(weights, uniform, rtol=1e-12, atol=0.0):
        finite = np.isfinite(decay) & (decay > 0.0)
        ell = np.where(finite, decay, 1.0)
        # ρ(1 − ρ^{N−1})/(1 − ρ) = e^{−ℓ}·expm1(−(N−1)ℓ)/expm1(−ℓ); → N − 1 as ℓ → 0, → 0 as ℓ → ∞.
        geometric = np.where(
            finite,
            np.exp(-ell) * np.expm1(-(n - 1) * ell) / np.expm1(-ell),
            np.where(decay > 0.0, 0.0, n - 1.0),
        )
        last = np.where(
            np.isfinite(decay), -np.expm1(-n * np.where(np.isfinite(decay), decay, 0.0)), 1.0
        )
        return ((n - 1) - geometric) / n + 0.5 * last / n
    cells = np.arange(1, n + 1)
    finite = np.isfinite(decay)
    powers = np.where(
        finite[:, None], -np.expm1(-np.outer(np.where(finite, decay, 0.0), cells)), 1.0
    )
    return powers @ weights


def steady_friction(model: FrictionModel, motion: ContactMotion) -> FloatArray:
    """μ at every sample with the friction state at steady state for that sample's (s, ω1).

    The quasi-static μ–λ curve of the model the plant integrates: for the
    distributed model the steady state of the discretised patch,
    μ = σ0·Σ w_j·(s/β)(1 − ρ^j) + σ2·s with ρ = c/(c + β) — which converges
    to the closed form of docs/model.md §3 at first order in 1/N — and for the
    other models their steady-state map.
    """
    bristles = friction_registry.capability(model, LuGreModel)
    cells = None if bristles is None else bristles.cells
    if bristles is None or cells is None:
        return np.asarray(model.steady_map(motion.slip_velocity, motion.roller_speed), dtype=float)
    lugre = bristles.parameters
    s = motion.slip_velocity
    a = np.abs(s)
    g = stribeck_curve(a, lugre)[0]
    c = model.tire_radius * np.abs(motion.tire_speed) / cells.length
    beta = lugre.bristle_stiffness * a / g
    with np.errstate(divide="ignore", invalid="ignore"):
        # ℓ = −log ρ = log(1 + β/c) ≥ 0; ρ^j = e^{−jℓ}.  No transport (c = 0): every cell at s/β.
        decay = np.where(c > 0.0, np.log1p(beta / np.where(c > 0.0, c, 1.0)), np.inf)
        filled = _patch_fill(cells.weights, decay)
        deflection = np.where(a > 0.0, np.sign(s) * g / lugre.bristle_stiffness * filled, 0.0)
    return lugre.bristle_stiffness * deflection + lugre.viscous_friction * s
