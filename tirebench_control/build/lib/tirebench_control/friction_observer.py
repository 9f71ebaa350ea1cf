"""Friction-state observer of docs/model.md §5.1 (extension, not in the thesis).

The controller keeps its own copy ẑ of a LuGre friction state (one value for
``lugre_lumped`` / ``lugre_lumped_rolling``, the nodal cells ẑ_j of
``lugre_distributed`` with its own N) driven by the *measured* slip s and tire
speed ω1:

    lumped:       dẑ/dt = F + ℓ·ν,  F = s − a·ẑ,  a = σ0|s|/g(s) + κ·R1|ω1|  (κ = 0: lugre_lumped)
    distributed:  dẑ_j/dt = F_j + ℓ·ν,  F_j = s − β·ẑ_j − c·(ẑ_j − ẑ_{j−1}),  ẑ_0 = 0
                  β = σ0|s|/g(s),  c = R1|ω1|/Δζ  (the upwind scheme of §3)
    μ̂ = σ0·⟨ẑ⟩ + σ1·⟨F⟩ + σ2·s          ⟨x⟩ = Σ_j w_j·x_j (patch weights; lumped: x)

σ1 multiplies only the model part F (§5.1: otherwise μ̂ would appear on both
sides and dμ̂/dt would need ω̈2).

Output injection (``kind = "injection"``): ν = μ_m − μ̂ with the friction
measured from the roller, μ_m = −(I2·ω̇2 + T_load(ω2))/(F_n·R2) (§5.1), and
the gain scaled as §5.1 prescribes,

    ℓ = L_o·(σ0 − σ1·a)/σ0²

so that for the lumped models de/dt = −[a + L_o·(σ0 − σ1·a)²/σ0²]·e with
e = z − ẑ — faster than the model copy for every L_o ≥ 0, whatever the sign of
σ0 − σ1·a (a constant positive ℓ would slow the observer and, where
σ1·a > σ0 as on ``bench``, destabilise it).  ``kind = "model"`` is L_o = 0.

Distributed model — where this follows physics rather than the letter of
§5.1: §5.1 suggests a = β = σ0|s|/g(s), the local slip term.  A uniform
error e of the cells, though, gives ν = [(σ0 − σ1·β)·Σw − σ1·c·w_1]·e: the
σ1 term also sees the leading cell, where undeflected bristles enter at the
transport rate c = R1|ω1|/Δζ (w_1 c = R1|ω1|/L_c for a uniform load, ≈ 30 1/s
on ``bench``, resolution independent).  At small slip σ0 − σ1·β > 0 while the
full sensitivity is < 0, so ℓ from β alone has the wrong sign there and the
observer diverges on the ``bench`` sinusoid for L_o ≳ 30 (measured; also at
T = 0.25 ms, so not a sampling effect).  The observer therefore takes
a = β + R1|ω1|·w_1/(Δζ·Σw), the rate that makes σ0 − σ1·a the exact
sensitivity of ν to a uniform error, as in the lumped case.

Sampling: the injection is held over a period, so the error mode it acts on
decays per period by 1 − r·T·φ with r = L_o·(σ0 − σ1·a)²·Σw/σ0²; ℓ is scaled
by φ(r·T) = (1 − e^{−r·T})/(r·T) — the exact discrete solution of that mode —
so a large L_o removes at most the whole error in one period instead of
overshooting (without it L_o = 100 diverges at T = 1 ms on ``bench``, where
r·T ≈ 2).  dẑ/dt in dμ̂/dt uses the same scaled ℓ (it is the observer's own
equation).

Discrete time (the controller runs once per control period T, docs/model.md §5):

* ω̇2 is estimated by the backward difference of the measured ω2 over the
  last period; it is centred at t_{k−½}, so the innovation compares it with
  the mean of μ̂_{k−1} and μ̂_k and the mean load torque (second-order
  accurate, no lag between the two sides).  An optional first-order low-pass
  (time constant τ_ν, for noisy encoders) filters the innovation as a whole,
  so measurement and estimate keep the same lag.
* ẑ is advanced from t_{k−1} to t_k when the measurement of step k arrives,
  exactly for the linear ODE with its inputs (s, ω1, ℓ·ν) held at the
  period's midpoint values (exponential integrator: unconditionally stable,
  second order).  For the distributed model the transition matrix of the
  upwind scheme is lower-triangular Toeplitz: e^{−AT} = e^{−λT}·Σ_k (cT)^k/k!·S^k,
  λ = β + c, and the forced part Σ_{k<j} h_k with
  h_k = (c/λ)^k/λ·P(k+1, λT) (P the regularised lower incomplete gamma).

dμ̂/dt is analytic from the observer's own equations (§5.1):

    dμ̂/dt = σ0·⟨dẑ/dt⟩ + σ1·⟨dF/dt⟩ + σ2·ds/dt,
    dF/dt = ∂F/∂ẑ·dẑ/dt + ∂F/∂s·ds/dt + ∂F/∂ω1·dω1/dt,

linear in ds/dt and dω1/dt, which the law predicts from the model (§2) with
μ̂ and the measured current: :meth:`FrictionStateObserver.update` returns
dμ̂/dt = D0 + Ds·ds/dt + Dω·dω1/dt as the three coefficients.

The start state follows the run's start (§5.1): ``steady`` puts ẑ at the
observer model's steady state for the first measured (s, ω1); ``cold`` at 0.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
from numpy.typing import NDArray
from scipy.special import gammainc

from tirebench_control.gains import Gain, GainError
from tirebench_model.friction import registry as friction_registry
from tirebench_model.friction.base import FrictionModel
from tirebench_model.friction.lugre import LuGreModel, stribeck_curve
from tirebench_model.friction.ops import FLOAT
from tirebench_model.parameters import BenchParameters
from tirebench_model.roller_load import RollerLoad
from tirebench_params.ranges import Range
from tirebench_trajectory.initial_state import START_MODES

FloatArray = NDArray[np.float64]

#: ``observer`` values: no observer (the map μ̂_ss), model copy, model copy with output injection.
OBSERVER_KINDS = ("none", "model", "injection")
#: L_o and τ_ν of :class:`ObserverSettings` (the controller node's ``observer_*`` parameters).
INJECTION_GAIN = Gain(
    "output-injection gain of the observer",
    Range("L_o", "1/s", low=0.0),
    " (docs/model.md §5.1; injection only)",
)
INNOVATION_FILTER = Gain(
    "low-pass time constant on the innovation μ_m − μ̂", Range("τ_ν", "s", low=0.0), " (0 = none)"
)


@dataclass(frozen=True)
class ObserverSettings:
    """Which observer the backstepping law uses, and its gains (docs/model.md §5.1).

    Attributes:
        kind: one of :data:`OBSERVER_KINDS`; ``"none"`` keeps the map μ̂_ss.
        injection_gain: L_o ≥ 0 [1/s] of ℓ = L_o·(σ0 − σ1·a)/σ0² (``injection`` only).
        innovation_time_constant: τ_ν ≥ 0 [s], first-order low-pass on the
            innovation μ_m − μ̂ (0: none).
    """

    kind: str = "none"
    injection_gain: float = 10.0
    innovation_time_constant: float = 0.0

    def __post_init__(self) -> None:
        problems = []
        if self.kind not in OBSERVER_KINDS:
            problems.append(f"'observer' = {self.kind!r} is not one of {', '.join(OBSERVER_KINDS)}")
        for problem in (
            INJECTION_GAIN.problem("injection_gain", self.injection_gain),
            INNOVATION_FILTER.problem("innovation_time_constant", self.innovation_time_constant),
        ):
            if problem is not None:
                problems.append(problem)
        if problems:
            raise GainError(problems)

    @property
    def enabled(self) -> bool:
        return self.kind != "none"

    @property
    def effective_injection_gain(self) -> float:
        """L_o as used: 0 for the model copy."""
        return self.injection_gain if self.kind == "injection" else 0.0


@dataclass(frozen=True)
class ObserverEstimate:
    """The observer's output at one sample.

    Attributes:
        friction: μ̂ [-].
        rate_constant, rate_slip, rate_tire_speed: dμ̂/dt = D0 + Ds·ds/dt + Dω·dω1/dt
            [1/s, s/m², s/rad].
        state: patch-weighted ẑ, ⟨ẑ⟩ [m] (lumped: ẑ).
        innovation: ν = μ_m − μ̂ as injected (filtered; 0 before two samples) [-].
        measured_friction: μ_m from the roller over the last period (NaN before two samples) [-].
    """

    friction: float
    rate_constant: float
    rate_slip: float
    rate_tire_speed: float
    state: float
    innovation: float
    measured_friction: float


def _sign(x: float) -> float:
    return 1.0 if x > 0.0 else (-1.0 if x < 0.0 else 0.0)


class FrictionStateObserver:
    """The observer of docs/model.md §5.1 for one LuGre model (module docstring).

    Args:
        params: the bench the controller is designed for (R1, R2, I2, F_n, load).
        model: the observer's friction model (``lugre_lumped``,
            ``lugre_lumped_rolling`` or ``lugre_distributed`` with its own N).
        settings: kind and gains.

    Raises:
        GainError: the model is not one of the LuGre models.
    """

    def __init__(
        self, params: BenchParameters, model: FrictionModel, settings: ObserverSettings
    ) -> None:
        observed = friction_registry.capability(model, LuGreModel)
        if observed is None:
            supported = friction_registry.listing(friction_registry.models_with(LuGreModel))
            raise GainError(
                [
                    f"the observer needs a dynamic LuGre friction model ({supported}), "
                    f"got {getattr(model, 'name', type(model).__name__)!r}"
                ]
            )
        self.params = params
        self.model = observed
        self.settings = settings
        lugre = observed.parameters
        self._lugre = lugre
        self._sigma0 = float(lugre.bristle_stiffness)
        self._sigma1 = float(lugre.bristle_damping)
        self._sigma2 = float(lugre.viscous_friction)
        self._r1 = float(params.tire_radius)
        self._r2 = float(params.roller_radius)
        self._i2 = float(params.roller_inertia)
        self._fn = float(params.normal_load)
        # T_load(ω2) of docs/model.md §2, the plant's own; bound once (called twice a step)
        self._load_torque = RollerLoad.from_parameters(params).torque
        self._gain = float(settings.effective_injection_gain)
        self._tau = float(settings.innovation_time_constant)
        cells = observed.cells
        self.distributed = cells is not None
        if cells is not None:
            self._n = int(cells.count)
            self._dzeta = float(cells.length)
            self._w = np.asarray(cells.weights, dtype=float)
            self._k = np.arange(self._n, dtype=float)
            self._log_factorial = np.array([math.lgamma(k + 1.0) for k in range(self._n)])
            self._w_sum = float(self._w.sum())
            # a_eff − β per unit tire surface speed: w_1/(Δζ·Σw) (≈ 1/L_c, uniform load)
            self._edge_rate = float(self._w[0]) / (self._dzeta * self._w_sum)
            self._kappa = 0.0
        else:
            self._n = 1
            self._w_sum = 1.0
            self._kappa = float(observed.rolling_coefficient)
        self.start_mode = "steady"
        self.reset()

    # -- run boundaries ---------------------------------------------------------
    def reset(self, start_mode: str = "steady") -> None:
        """Start of a run: ẑ is set at the first measurement (steady state or 0)."""
        if start_mode not in START_MODES:
            raise ValueError(
                f"start mode must be one of {', '.join(START_MODES)}, got {start_mode!r}"
            )
        self.start_mode = start_mode
        self._z: float | FloatArray | None = None
        self._last: tuple[float, float, float, float, float] | None = None  # (t, s, ω1, ω2, μ̂)
        self._innovation = 0.0
        self._measured = math.nan
        self._dt = 0.0  # the last integration interval (the injection's φ(r·T))

    @property
    def state(self) -> FloatArray:
        """ẑ (a copy; empty before the first measurement)."""
        if self._z is None:
            return np.empty(0)
        return np.atleast_1d(np.array(self._z, dtype=float))

    @property
    def model_label(self) -> str:
        """The observer's model as run descriptions name it: its name, and N when distributed."""
        return self.model.name + (f", N={self._n}" if self.distributed else "")

    def set_state(self, state: FloatArray | float, innovation: float = 0.0) -> None:
        """Put ẑ (and the held innovation ν) to given values (tests of the analysis along the
        flow)."""
        values = np.atleast_1d(np.asarray(state, dtype=float)).copy()
        if values.size != self._n:
            raise ValueError(f"observer state must have {self._n} value(s), got {values.size}")
        self._z = values if self.distributed else float(values[0])
        self._innovation = float(innovation)

    def rate(self, slip_velocity: float, tire_speed: float) -> FloatArray:
        """dẑ/dt = F + ℓ·ν at the current ẑ and held ν, the observer's continuous-time equation."""
        if self._z is None:
            raise ValueError("the observer has no state yet (no measurement since reset)")
        s, w1 = float(slip_velocity), float(tire_speed)
        beta = self._sigma0 * abs(s) / self._stribeck(s)
        inject = self.injection_scale(s, w1) * self._innovation
        z = np.atleast_1d(np.asarray(self._z, dtype=float))
        if self.distributed:
            c = self._r1 * abs(w1) / self._dzeta
            upwind = np.diff(z, prepend=0.0)
            return s - beta * z - c * upwind + inject
        a = beta + self._kappa * self._r1 * abs(w1)
        return s - a * z + inject

    def injection_scale(self, slip_velocity: float, tire_speed: float) -> float:
        """ℓ = L_o·(σ0 − σ1·a)/σ0²·φ(r·T) at (s, ω1) [m] (0 for the model copy).

        r = L_o·(σ0 − σ1·a)²·Σw/σ0² is the rate at which the injection alone
        removes a uniform error of ẑ (ν = (σ0 − σ1·a)·Σw·e for a uniform e);
        φ(x) = (1 − e^{−x})/x makes the held injection remove at most the
        whole error in one period T (1 for r·T → 0: the continuous design).
        """
        if self._gain == 0.0:
            return 0.0
        g = self._stribeck(slip_velocity)
        a = self._sigma0 * abs(slip_velocity) / g
        if self.distributed:
            a += self._r1 * abs(tire_speed) * self._edge_rate
        else:
            a += self._kappa * self._r1 * abs(tire_speed)
        difference = self._sigma0 - self._sigma1 * a
        ell = self._gain * difference / (self._sigma0 * self._sigma0)
        x = ell * difference * self._w_sum * self._dt
        return ell if x < 1e-12 else ell * (-math.expm1(-x) / x)

    # -- one sample -------------------------------------------------------------
    def update(
        self,
        slip_velocity: float,
        tire_speed: float,
        roller_speed: float,
        time: float,
        *,
        advance: bool = True,
    ) -> ObserverEstimate:
        """Advance ẑ to this measurement's time and return μ̂ and dμ̂/dt's coefficients.

        Args:
            slip_velocity, tire_speed, roller_speed: measured s [m/s], ω1, ω2 [rad/s].
            time: the measurement's time [s]; the step from the previous one is
                the integration interval (a repeated time does not advance).
            advance: False evaluates at the current ẑ without integrating or
                touching the innovation (a probe; the state is unchanged).
        """
        s, w1, w2 = float(slip_velocity), float(tire_speed), float(roller_speed)
        fresh = self._z is None
        if fresh:
            self._z = self._start_state(s, w1)
        elif advance and self._last is not None:
            dt = time - self._last[0]
            if dt > 0.0:
                self._dt = dt
                _, s0, w10, _, _ = self._last
                s_mid, w1_mid = 0.5 * (s0 + s), 0.5 * (w10 + w1)
                forcing = s_mid + self.injection_scale(s_mid, w1_mid) * self._innovation
                self._advance(s_mid, w1_mid, forcing, dt)
        terms = self._evaluate(s, w1)
        mu_hat = terms[0]
        if not advance:
            estimate = self._estimate(terms, s, w1, self._innovation, self._innovation)
            if fresh:
                self._z = None
            return estimate
        innovation = self._innovation
        if self._last is not None and time > self._last[0]:
            t0, _, _, w20, mu0 = self._last
            dt = time - t0
            load = 0.5 * (self._load_torque(w2) + self._load_torque(w20))
            measured = -(self._i2 * (w2 - w20) / dt + load) / (self._fn * self._r2)
            raw = measured - 0.5 * (mu_hat + mu0)
            if self._tau > 0.0:
                innovation += -math.expm1(-dt / self._tau) * (raw - innovation)
            else:
                innovation = raw
            self._measured = measured
        # The model copy does not inject (ℓ = 0) but still reports ν.
        self._innovation = innovation
        self._last = (time, s, w1, w2, mu_hat)
        return self._estimate(terms, s, w1, innovation, innovation)

    def _estimate(
        self,
        terms: tuple[float, float, float, float, float, float],
        s: float,
        w1: float,
        injected: float,
        reported: float,
    ) -> ObserverEstimate:
        mu_hat, d0_model, d0_per_injection, ds, dw, state = terms
        inject = self.injection_scale(s, w1) * injected
        return ObserverEstimate(
            friction=mu_hat,
            rate_constant=d0_model + d0_per_injection * inject,
            rate_slip=ds,
            rate_tire_speed=dw,
            state=state,
            innovation=reported,
            measured_friction=self._measured,
        )

    # -- the model ----------------------------------------------------------------
    def _stribeck(self, s: float) -> float:
        return self.model.stribeck(s)

    def _start_state(self, s: float, w1: float) -> float | FloatArray:
        if self.start_mode == "cold":
            return np.zeros(self._n) if self.distributed else 0.0
        steady = np.asarray(self.model.steady_state(s, w1), dtype=float)
        return steady.copy() if self.distributed else float(steady[0])

    def _evaluate(self, s: float, w1: float) -> tuple[float, float, float, float, float, float]:
        """(μ̂, D0 without injection, ∂D0/∂(ℓν), Ds, Dω, ⟨ẑ⟩) at the current ẑ (module docstring).

        With dẑ/dt = F + ℓν·1: D0 = σ0·⟨dẑ/dt⟩ + σ1·⟨∂F/∂ẑ·dẑ/dt⟩, linear in ℓν.
        """
        z = self._z
        sigma0, sigma1, sigma2 = self._sigma0, self._sigma1, self._sigma2
        g, scaled_d1, _ = stribeck_curve(abs(s), self._lugre, FLOAT)
        # FLOAT computes in Python floats; float() returns them as they are (and tells mypy so).
        g, scaled_d1 = float(g), float(scaled_d1)
        beta = sigma0 * abs(s) / g
        # dβ/ds = σ0·sgn(s)·(g − a·g'(a))/g²  (a = |s|; A = a·g' is bounded at a = 0)
        beta_s = sigma0 * _sign(s) * (g - scaled_d1) / (g * g)
        if self.distributed:
            assert isinstance(z, np.ndarray)
            w = self._w
            c = self._r1 * abs(w1) / self._dzeta
            dz_up = np.empty_like(z)
            dz_up[0] = z[0]
            np.subtract(z[1:], z[:-1], out=dz_up[1:])
            f = s - beta * z - c * dz_up
            f_up = np.empty_like(f)
            f_up[0] = f[0]
            np.subtract(f[1:], f[:-1], out=f_up[1:])
            w_sum = self._w_sum
            mean_z = float(w @ z)
            mean_f = float(w @ f)
            mu_hat = sigma0 * mean_z + sigma1 * mean_f + sigma2 * s
            # ∂F/∂ẑ·v = −β·v − c·(v_j − v_{j−1}); for v = 1 the difference is (1, 0, …, 0).
            d0 = sigma0 * mean_f + sigma1 * (-beta * mean_f - c * float(w @ f_up))
            d0_inject = sigma0 * w_sum - sigma1 * (beta * w_sum + c * float(w[0]))
            ds = sigma1 * (w_sum - beta_s * mean_z) + sigma2
            dw = -sigma1 * (self._r1 * _sign(w1) / self._dzeta) * float(w @ dz_up)
            return mu_hat, d0, d0_inject, ds, dw, mean_z
        assert isinstance(z, float)
        rolling = self._kappa * self._r1
        a = beta + rolling * abs(w1)
        f_lumped = s - a * z  # F of the one-value state (the distributed branch's f is per node)
        mu_hat = sigma0 * z + sigma1 * f_lumped + sigma2 * s
        gain = sigma0 - sigma1 * a
        ds = sigma1 * (1.0 - beta_s * z) + sigma2
        dw = -sigma1 * rolling * _sign(w1) * z
        return mu_hat, gain * f_lumped, gain, ds, dw, z

    def _advance(self, s: float, w1: float, forcing: float, dt: float) -> None:
        """ẑ(t + dt) for s, ω1 and the forcing u = s + ℓ·ν held (exact for the linear ODE)."""
        g = self._stribeck(s)
        beta = self._sigma0 * abs(s) / g
        if self.distributed:
            z = self._z
            assert isinstance(z, np.ndarray)
            c = self._r1 * abs(w1) / self._dzeta
            lam = beta + c
            x = lam * dt
            if x < 1e-12:
                self._z = z + forcing * dt * np.ones(self._n)
                return
            k = self._k
            if c > 0.0:
                ct = c * dt
                # Poisson weights p_k = e^{−λT}(cT)^k/k!, in logs (no overflow for large cT)
                p = np.exp(k * math.log(ct) - self._log_factorial - x)
                h = np.exp(k * math.log(c / lam)) / lam * gammainc(k + 1.0, x)
            else:
                p = np.zeros(self._n)
                p[0] = math.exp(-x)
                h = np.zeros(self._n)
                h[0] = -math.expm1(-x) / lam
            self._z = np.convolve(p, z)[: self._n] + forcing * np.cumsum(h)
            return
        z = self._z
        assert isinstance(z, float)
        a = beta + self._kappa * self._r1 * abs(w1)
        x = a * dt
        phi1 = dt if x < 1e-12 else -math.expm1(-x) / a
        self._z = z * math.exp(-x) + forcing * phi1
