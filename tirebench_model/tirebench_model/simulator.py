"""The bench simulator: applied-voltage handling and the two integrators.

:class:`BenchSimulator` holds the plant state and advances it by one control
period at a time with a constant (zero-order-hold) voltage — exactly what the
plant node does every period.

The applied voltage is the command clipped to [−V_s, V_s] (each clipped
command is counted); a non-finite command is never applied: the bench applies
0 V instead and counts it (docs/model.md §2).

Integrators:

``fixed_step`` (real time)
    Classical 4th-order Runge–Kutta with n equal sub-steps per call, n chosen
    at the start of each call from the current state so that
    h·λ_fast ≤ θ (θ = 0.25) and, for ``lugre_distributed``, the Courant number
    R1|ω1|·h/Δζ ≤ ν (ν = 1).  λ_fast is the fastest decay rate of the lumped
    dynamics (:meth:`BenchDynamics.stiffness_rates`): the electrical rate
    R/L ≈ 476 1/s, the slip damping c3·(σ1 + σ2) ≈ 492 1/s on ``bench``, the
    bristle relaxation σ0|s|/g.  RK4's local error on a mode of rate λ is
    ≈ (λh)⁵/120 ≈ 8·10⁻⁶ at θ = 0.25, and the upwind transport with RK4 is
    stable up to ν ≈ 1.4.  The method-of-lines semi-discretisation is
    integrated as is, so the fixed-step plant has the same steady state as
    the discretised model (and converges to the closed form of docs/model.md §3 at
    first order in 1/N).  On ``bench`` at 8 m/s this is 2 sub-steps per 1 ms.
    A semi-implicit upwind step (one ``lfilter`` call) would lift the Courant
    limit but is first order in time, while the electrical and slip-damping
    modes (≈ 500 1/s, coupled to the bristles through σ1·∂z/∂t) need sub-steps
    of this size anyway: on ``bench`` with N = 50 the Courant limit asks for no
    more than θ's 2 sub-steps per 1 ms up to a tire surface speed of 10 m/s
    (3 at 15 m/s, 5 at 25 m/s), and the cost stays within budget
    (``bench/bench_model.py``).  Accuracy: on a 10 s open-loop run through
    traction and braking it stays within 1e-5 of each signal's range of the
    adaptive reference (measured ≤ 2e-6); ``lugre_lumped``, whose right-hand
    side is not smooth at s = 0, within 1e-3 (``tests/tirebench_model/test_integrators.py``).

``adaptive`` (offline reference)
    ``scipy.integrate.solve_ivp`` (DOP853, rtol 1e-10 by default) over each
    call's interval, restarted at every call because the voltage jumps there.
"""

from __future__ import annotations

import math
from typing import Literal

import numpy as np
from scipy.integrate import solve_ivp

from .dynamics import (
    ENERGY_TERMS,
    BenchDynamics,
    BenchMeasurement,
    BenchState,
    EnergyLedger,
    is_finite_number,
    power_terms,
    stored_energy,
)
from .friction import FrictionModel
from .friction.base import FloatArray, FrictionState
from .parameters import BenchParameters

#: θ: largest (fastest decay rate)·(sub-step) of the fixed-step integrator.
RATE_STEP_LIMIT = 0.25
#: ν: largest Courant number R1|ω1|·h/Δζ of the distributed model's transport.
COURANT_LIMIT = 1.0
#: Sub-step count above which a fixed step is refused (a runaway state).
MAX_SUBSTEPS = 100_000

Integrator = Literal["fixed_step", "adaptive"]


def clip_voltage_command(voltage_command: float, supply_voltage: float) -> tuple[float, bool, bool]:
    """(applied voltage, clipped?, non-finite?) for a command (docs/model.md §2).

    The command is clipped to [−V_s, V_s]; a non-finite command is never
    applied: 0 V instead.
    """
    if not is_finite_number(voltage_command):
        return 0.0, False, True
    if abs(voltage_command) > supply_voltage:
        return math.copysign(supply_voltage, voltage_command), True, False
    return float(voltage_command), False, False


class BenchSimulator:
    """The tire–roller bench plant (docs/model.md §2), stepped with a held voltage.

    Args:
        params: the bench parameter set.
        friction_model: default ``make_friction_model(params)``.
        stateless_friction: μ from the model's steady-state map (no friction state).
        integrator: ``"fixed_step"`` (real time) or ``"adaptive"`` (offline reference).
        rate_step_limit: θ of the fixed-step sub-step rule.
        courant_limit: ν of the fixed-step sub-step rule.
        relative_tolerance: rtol of the adaptive integrator (atol is rtol times
            1 A, 1 rad/s, 1 rad/s and 1 mm for i, ω1, ω2, z; 1 J for energies).
        track_energy: integrate the energy terms of the balance alongside the
            state (same integrator, same accuracy); see :meth:`energy_ledger`.
    """

    def __init__(
        self,
        params: BenchParameters,
        friction_model: FrictionModel | None = None,
        *,
        stateless_friction: bool = False,
        integrator: Integrator = "fixed_step",
        rate_step_limit: float = RATE_STEP_LIMIT,
        courant_limit: float = COURANT_LIMIT,
        relative_tolerance: float = 1e-10,
        track_energy: bool = False,
    ) -> None:
        if integrator not in ("fixed_step", "adaptive"):
            raise ValueError(f"integrator must be 'fixed_step' or 'adaptive', got {integrator!r}")
        # RK4 is stable for real decay up to λh ≈ 2.78 and for upwind transport up to ν ≈ 1.39.
        for name, value, limit in (
            ("rate_step_limit", rate_step_limit, 2.5),
            ("courant_limit", courant_limit, 1.35),
        ):
            if not (is_finite_number(value) and 0.0 < value <= limit):
                raise ValueError(f"{name} must be in (0, {limit}] (RK4 stability), got {value!r}")
        if not (is_finite_number(relative_tolerance) and 1e-14 <= relative_tolerance <= 1e-2):
            raise ValueError(
                f"relative_tolerance must be in [1e-14, 1e-2], got {relative_tolerance!r}"
            )
        self.params = params
        self.dynamics = BenchDynamics(params, friction_model, stateless_friction=stateless_friction)
        self.friction_model = self.dynamics.friction_model
        self.integrator = integrator
        self.rate_step_limit = float(rate_step_limit)
        self.courant_limit = float(courant_limit)
        self.relative_tolerance = float(relative_tolerance)
        self.track_energy = bool(track_energy)
        #: Brake/disturbance torque on the roller [N·m], held like the voltage.
        self.brake_torque = 0.0
        self.reset()

    # -- state --------------------------------------------------------------------------
    def reset(
        self,
        *,
        current: float = 0.0,
        tire_speed: float = 0.0,
        roller_speed: float = 0.0,
        friction_state: FloatArray | None = None,
        time: float = 0.0,
    ) -> None:
        """Set the plant state and clear the counters.

        ``friction_state=None`` starts the friction model at its steady state
        for the initial (s, ω1) — steady rolling, the usual start of a run.
        """
        for name, value in (
            ("current", current),
            ("tire_speed", tire_speed),
            ("roller_speed", roller_speed),
            ("time", time),
        ):
            if not is_finite_number(value):
                raise ValueError(f"reset: {name} must be a finite number, got {value!r}")
        self.time = float(time)
        self.current = float(current)
        self.tire_speed = float(tire_speed)
        self.roller_speed = float(roller_speed)
        if friction_state is None:
            s = (
                self.params.roller_radius * self.roller_speed
                - self.params.tire_radius * self.tire_speed
            )
            friction_state = self.dynamics.steady_friction_state(s, self.tire_speed)
        elif not np.all(np.isfinite(np.asarray(friction_state, dtype=float))):
            raise ValueError("reset: friction_state must be finite")
        self._friction_state: FrictionState = self.dynamics.internal_friction_state(friction_state)
        self.voltage_clip_count = 0
        self.non_finite_command_count = 0
        self.applied_voltage = 0.0
        self.last_substep_count = 0
        self._energy = [0.0] * len(ENERGY_TERMS)
        self._initial_stored_energy = float(
            stored_energy(self.params, self.current, self.tire_speed, self.roller_speed)
        )

    @property
    def friction_state(self) -> FloatArray:
        return self.dynamics.external_friction_state(self._friction_state)

    @property
    def state(self) -> BenchState:
        return self.dynamics.state(
            self.time, self.current, self.tire_speed, self.roller_speed, self._friction_state
        )

    @property
    def friction_coefficient(self) -> float:
        """μ [-] at the current state: ``state.friction_coefficient`` without building the rest
        of :class:`BenchState` (the plant node publishes it every step)."""
        return self.dynamics.friction_coefficient(
            self.tire_speed, self.roller_speed, self._friction_state
        )

    @property
    def mean_friction_state(self) -> float:
        """Mean of the friction state (the mean bristle deflection z [m]); 0 without a state.

        Equal to ``numpy.mean(state.friction_state)``: the same pairwise sum divided by the
        count, without the copy and numpy's generic mean."""
        z = self._friction_state
        size = self.dynamics.state_size
        if size == 0:
            return 0.0
        if size == 1:
            return float(z)
        return float(np.add.reduce(z)) / size

    def energy_ledger(self) -> EnergyLedger:
        """Energy terms since :meth:`reset` (requires ``track_energy=True``)."""
        if not self.track_energy:
            raise RuntimeError(
                "energy is tracked only by a BenchSimulator made with track_energy=True"
            )
        stored = float(stored_energy(self.params, self.current, self.tire_speed, self.roller_speed))
        return EnergyLedger(
            **dict(zip(ENERGY_TERMS, self._energy, strict=True)),
            stored_change=stored - self._initial_stored_energy,
        )

    def measurement(self) -> BenchMeasurement:
        """What the bench's sensors read now: ω1, ω2, i."""
        return BenchMeasurement(self.tire_speed, self.roller_speed, self.current)

    # -- voltage --------------------------------------------------------------------
    def applied_voltage_for(self, voltage_command: float) -> float:
        """The voltage the bench applies for a command, counting clips and non-finite commands."""
        voltage, clipped, non_finite = clip_voltage_command(
            voltage_command, self.params.supply_voltage
        )
        self.voltage_clip_count += clipped
        self.non_finite_command_count += non_finite
        return voltage

    # -- stepping -----------------------------------------------------------------------
    def step(self, voltage_command: float, duration: float) -> float:
        """Advance by ``duration`` [s] holding the applied voltage; returns that voltage [V]."""
        if not (is_finite_number(duration) and duration > 0.0):
            raise ValueError(f"step duration must be a finite number > 0 s, got {duration!r}")
        voltage = self.applied_voltage_for(voltage_command)
        self.applied_voltage = voltage
        if self.integrator == "fixed_step":
            self._advance_fixed_step(voltage, float(duration))
        else:
            self._advance_adaptive(voltage, float(duration))
        self.time += duration
        return voltage

    def substep_count(self, duration: float) -> int:
        """Sub-steps the fixed-step integrator uses for ``duration`` from the current state."""
        fastest, transport = self.dynamics.stiffness_rates(self.tire_speed, self.roller_speed)
        count = duration * max(fastest / self.rate_step_limit, transport / self.courant_limit)
        if not math.isfinite(count) or count > MAX_SUBSTEPS:
            raise FloatingPointError(
                f"fixed-step integrator would need {count:.3g} sub-steps for {duration} s at "
                f"ω1 = {self.tire_speed:.6g} rad/s, ω2 = {self.roller_speed:.6g} rad/s: the state "
                "has run away"
            )
        return max(1, math.ceil(count - 1e-9))

    def _advance_fixed_step(self, voltage: float, duration: float) -> None:
        n = self.substep_count(duration)
        self.last_substep_count = n
        h = duration / n
        half, sixth = 0.5 * h, h / 6.0
        f = self.dynamics.derivatives
        brake = self.brake_torque
        track = self.track_energy
        params, load = self.params, self.dynamics.roller_load
        i, w1, w2, z = self.current, self.tire_speed, self.roller_speed, self._friction_state
        for _ in range(n):
            a_i, a_w1, a_w2, a_z, a_mu = f(i, w1, w2, z, voltage, brake)
            i_b, w1_b, w2_b = i + half * a_i, w1 + half * a_w1, w2 + half * a_w2
            b_i, b_w1, b_w2, b_z, b_mu = f(i_b, w1_b, w2_b, z + half * a_z, voltage, brake)
            i_c, w1_c, w2_c = i + half * b_i, w1 + half * b_w1, w2 + half * b_w2
            c_i, c_w1, c_w2, c_z, c_mu = f(i_c, w1_c, w2_c, z + half * b_z, voltage, brake)
            i_d, w1_d, w2_d = i + h * c_i, w1 + h * c_w1, w2 + h * c_w2
            d_i, d_w1, d_w2, d_z, d_mu = f(i_d, w1_d, w2_d, z + h * c_z, voltage, brake)
            if track:
                # The energy integrals are quadrature states of the same RK4 step.
                stages = (
                    power_terms(params, i, w1, w2, a_mu, voltage, brake, roller_load=load),
                    power_terms(params, i_b, w1_b, w2_b, b_mu, voltage, brake, roller_load=load),
                    power_terms(params, i_c, w1_c, w2_c, c_mu, voltage, brake, roller_load=load),
                    power_terms(params, i_d, w1_d, w2_d, d_mu, voltage, brake, roller_load=load),
                )
                for k, (pa, pb, pc, pd) in enumerate(zip(*stages, strict=True)):
                    self._energy[k] += sixth * (pa + 2.0 * (pb + pc) + pd)
            i += sixth * (a_i + 2.0 * (b_i + c_i) + d_i)
            w1 += sixth * (a_w1 + 2.0 * (b_w1 + c_w1) + d_w1)
            w2 += sixth * (a_w2 + 2.0 * (b_w2 + c_w2) + d_w2)
            z = z + sixth * (a_z + 2.0 * (b_z + c_z) + d_z)
        self.current, self.tire_speed, self.roller_speed, self._friction_state = i, w1, w2, z

    def _advance_adaptive(self, voltage: float, duration: float) -> None:
        dynamics = self.dynamics
        size = dynamics.state_size
        brake = self.brake_torque
        energies = len(ENERGY_TERMS) if self.track_energy else 0
        params = self.params

        def rhs(_t: float, y: FloatArray) -> FloatArray:
            z = y[3] if size == 1 else (y[3 : 3 + size] if size > 1 else 0.0)
            di, dw1, dw2, dz, mu = dynamics.derivatives(y[0], y[1], y[2], z, voltage, brake)
            out = np.empty(3 + size + energies)
            out[0], out[1], out[2] = di, dw1, dw2
            if size:
                out[3 : 3 + size] = dz
            if energies:
                out[3 + size :] = power_terms(
                    params, y[0], y[1], y[2], mu, voltage, brake, roller_load=dynamics.roller_load
                )
            return out

        y0 = np.concatenate(
            (
                [self.current, self.tire_speed, self.roller_speed],
                self.friction_state,
                np.zeros(energies),
            )
        )
        scale = np.concatenate(([1.0, 1.0, 1.0], np.full(size, 1e-3), np.ones(energies)))
        solution = solve_ivp(
            rhs,
            (0.0, duration),
            y0,
            method="DOP853",
            rtol=self.relative_tolerance,
            atol=self.relative_tolerance * scale,
        )
        if not solution.success:
            raise FloatingPointError(
                f"adaptive integrator failed at t = {self.time:.6g} s: {solution.message}"
            )
        y = solution.y[:, -1]
        self.current, self.tire_speed, self.roller_speed = float(y[0]), float(y[1]), float(y[2])
        self._friction_state = dynamics.internal_friction_state(y[3 : 3 + size])
        for k in range(energies):
            self._energy[k] += float(y[3 + size + k])
