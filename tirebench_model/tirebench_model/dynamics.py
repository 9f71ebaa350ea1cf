"""Bench dynamics, docs/model.md §2 (thesis (2.4), (2.8), (2.11), (2.12), (4.12)).

    L·di/dt          = V − R·i − K_f·ω1
    (I1 + J_m)·dω1/dt = K_m·i − B·ω1 + μ·F_n·R1
    I2·dω2/dt        = −μ·F_n·R2 − T_load(ω2) − T_brake

With a gearbox of ratio n (``BenchParameters.gear_ratio``, ω_m = n·ω1) K_m, K_f
and J_m above stand for the tire-axis n·K_m, n·K_f and n²·J_m
(``BenchParameters.tire_axis_*``); n = 1, the direct drive of docs/model.md §1, by default.

The friction force on the tire is F_x = −μ·F_n; the roller receives the
opposite force (Newton's third law).  **[fix]** chapter 4 writes +μ in the
roller equation (4.14), (4.26), which would make tire and roller both
accelerate from the same friction; this follows chapter 2.  Check: in
traction s < 0 → μ < 0, so the tire is braked (μF_nR1 < 0) and the roller
driven (−μF_nR2 > 0).

T_brake is an optional brake/disturbance torque on the roller [N·m]
(positive decelerates a forward-spinning roller).  The friction coefficient μ
comes from the friction model's internal state, or — with the stateless
option — straight from its steady-state map μ_ss(s, ω2).

Energy (per unit time), exact for these equations:

    V·i = d/dt(½L·i² + ½(I1+J_m)·ω1² + ½I2·ω2²)
          + R·i² + B·ω1² + T_load·ω2 + T_brake·ω2 + μ·F_n·s
          − (K_m − K_f)·i·ω1

The last term is power the motor model *creates* when K_f ≠ K_m (the `bench`
set keeps the thesis's K_f, docs/model.md §7); it is zero for an SI-consistent
motor (`bench_physical_motor`).
"""

from __future__ import annotations

import math
from collections.abc import Callable
from dataclasses import dataclass

import numpy as np
from numpy.typing import ArrayLike

from .friction import FrictionModel, make_friction_model
from .friction import registry as friction_registry
from .friction.base import FloatArray, FrictionState
from .kinematics import SLIP_RATIO_SPEED_FLOOR, Speed, slip_ratio_of_floats, slip_velocity
from .parameters import BenchParameters
from .roller_load import RollerLoad


@dataclass(frozen=True)
class BenchMeasurement:
    """What the bench measures: tire speed ω1 [rad/s], roller speed ω2 [rad/s], current i [A]."""

    tire_speed: float
    roller_speed: float
    current: float


@dataclass(frozen=True)
class BenchState:
    """Full plant state at one instant, with the derived contact quantities.

    Attributes:
        time: t [s].
        current: i [A].
        tire_speed: ω1 [rad/s].
        roller_speed: ω2 [rad/s].
        friction_state: the friction model's internal state (z [m], or z_j).
        slip_velocity: s = R2ω2 − R1ω1 [m/s].
        slip_ratio: λ [-] (docs/model.md §1).
        friction_coefficient: μ [-] at this state.
        roller_surface_speed: v = R2ω2 [m/s].
    """

    time: float
    current: float
    tire_speed: float
    roller_speed: float
    friction_state: FloatArray
    slip_velocity: float
    slip_ratio: float
    friction_coefficient: float
    roller_surface_speed: float

    def measurement(self) -> BenchMeasurement:
        return BenchMeasurement(self.tire_speed, self.roller_speed, self.current)


class BenchDynamics:
    """Right-hand side of the bench equations for one parameter set and friction model.

    Args:
        params: the bench.
        friction_model: defaults to ``make_friction_model(params)``.
        stateless_friction: use the model's steady-state map μ_ss(s, ω2) as μ
            (no friction state).  Not available for ``lugre_lumped``, whose
            map jumps at s = 0 (an integrator would chatter on it).
    """

    def __init__(
        self,
        params: BenchParameters,
        friction_model: FrictionModel | None = None,
        *,
        stateless_friction: bool = False,
    ) -> None:
        self.params = params
        self.friction_model = (
            make_friction_model(params) if friction_model is None else friction_model
        )
        self.stateless_friction = bool(stateless_friction)
        if self.stateless_friction and not self.friction_model.continuous_map:
            continuous = friction_registry.listing(friction_registry.continuous_map_models())
            raise ValueError(
                "stateless friction needs a continuous steady-state map; "
                f"{self.friction_model.name}'s map jumps at s = 0 (use {continuous})"
            )
        p = params
        self.tire_radius = p.tire_radius
        self.roller_radius = p.roller_radius
        self._tire_inertia = p.tire_axis_inertia
        # n·K_m and n·K_f: the motor constants seen on the tire axis (gear ratio n).
        self._torque_constant = p.tire_axis_torque_constant
        self._back_emf_constant = p.tire_axis_back_emf_constant
        self.roller_load = RollerLoad.from_parameters(p)
        model = self.friction_model
        self.state_size = 0 if self.stateless_friction else model.state_size
        # (friction state, s, ω1) -> (d(state)/dt, μ): FrictionModel.rates, or the steady map.
        self._friction: Callable[[FrictionState, float, float], tuple[FrictionState, float]]
        if self.stateless_friction:
            steady = getattr(model, "steady_map_scalar", None) or (
                lambda s, w2: float(model.steady_map(s, w2))
            )
            r1, r2 = p.tire_radius, p.roller_radius
            self._friction = lambda z, s, w1: (0.0, steady(s, (s + r1 * w1) / r2))
        else:
            self._friction = model.rates
        # What stiffness_rates needs that does not change with the state (it runs every step).
        self._c3 = p.normal_load * (
            p.roller_radius**2 / p.roller_inertia + p.tire_radius**2 / self._tire_inertia
        )
        self._electrical_rate = p.armature_resistance / p.armature_inductance

    # -- state conversion: one-value friction states travel as floats ---------------
    def internal_friction_state(self, friction_state: FloatArray) -> FrictionState:
        """The friction state as the hot path carries it (float for sizes 0 and 1)."""
        z = np.asarray(friction_state, dtype=float).reshape(-1)
        if z.size != self.state_size:
            raise ValueError(
                f"friction state must have {self.state_size} values for "
                f"{self.friction_model.name}{' (stateless)' if self.stateless_friction else ''}, "
                f"got {z.size}"
            )
        if self.state_size == 0:
            return 0.0
        if self.state_size == 1:
            return float(z[0])
        return z.copy()

    def external_friction_state(self, internal: FrictionState) -> FloatArray:
        if self.state_size == 0:
            return np.zeros(0)
        return np.array(internal, dtype=float).reshape(-1).copy()

    def steady_friction_state(self, slip_velocity: float, tire_speed: float) -> FloatArray:
        if self.state_size == 0:
            return np.zeros(0)
        return self.friction_model.steady_state(slip_velocity, tire_speed)

    # -- the equations ---------------------------------------------------------------
    def derivatives(
        self,
        current: float,
        tire_speed: float,
        roller_speed: float,
        friction_state: FrictionState,
        voltage: float,
        brake_torque: float,
    ) -> tuple[float, float, float, FrictionState, float]:
        """(di/dt, dω1/dt, dω2/dt, d(friction state)/dt, μ) — docs/model.md §2."""
        p = self.params
        s = slip_velocity(tire_speed, roller_speed, self.tire_radius, self.roller_radius)
        dz, mu = self._friction(friction_state, s, tire_speed)
        normal_friction = mu * p.normal_load
        di = (
            voltage - p.armature_resistance * current - self._back_emf_constant * tire_speed
        ) / p.armature_inductance
        dw1 = (
            self._torque_constant * current
            - p.tire_viscous_friction * tire_speed
            + normal_friction * self.tire_radius
        ) / self._tire_inertia
        dw2 = (
            -normal_friction * self.roller_radius
            - self.roller_load.torque(roller_speed)
            - brake_torque
        ) / p.roller_inertia
        return di, dw1, dw2, dz, mu

    def friction_coefficient(
        self, tire_speed: float, roller_speed: float, friction_state: FrictionState
    ) -> float:
        s = slip_velocity(tire_speed, roller_speed, self.tire_radius, self.roller_radius)
        return float(self._friction(friction_state, s, tire_speed)[1])

    def stiffness_rates(self, tire_speed: float, roller_speed: float) -> tuple[float, float]:
        """Fastest decay rate [1/s] of the lumped dynamics, and the transport rate [1/s].

        The first is the largest of the electrical rate R/L, the slip-damping
        rate c3·∂μ/∂s (the instantaneous dependence of μ on s: σ1 + σ2 for the
        LuGre models, the map's slope at s = 0 when stateless) and the state's
        relaxation rate (LuGre: σ0|s|/g(s), + κ·R1|ω1| for the rolling model).
        The second, R1|ω1|/Δζ, is the cell transit rate of the distributed model
        (0 for the others).  c3 = F_n·(R2²/I2 + R1²/(I1 + J_m)).  A dynamic
        model's rates are its own (:meth:`FrictionModel.state_stiffness`); one
        that tells none contributes nothing.
        """
        c3 = self._c3
        s = slip_velocity(tire_speed, roller_speed, self.tire_radius, self.roller_radius)
        transport = 0.0
        fastest = 0.0
        if self.state_size == 0:
            # Slope of the map at s = 0 (its steepest point) at the current roller speed.
            v = self.roller_radius * roller_speed
            delta = 1e-7 * max(abs(v), SLIP_RATIO_SPEED_FLOOR)
            mu_plus = self._friction(0.0, delta, (v - delta) / self.tire_radius)[1]
            mu_minus = self._friction(0.0, -delta, (v + delta) / self.tire_radius)[1]
            fastest = c3 * abs(mu_plus - mu_minus) / (2.0 * delta)
        elif (stiffness := self.friction_model.state_stiffness(s, tire_speed)) is not None:
            fastest = max(c3 * abs(stiffness.slip_damping), stiffness.relaxation)
            transport = stiffness.transport
        return max(self._electrical_rate, fastest), transport

    def state(
        self,
        time: float,
        current: float,
        tire_speed: float,
        roller_speed: float,
        friction_state: FrictionState,
    ) -> BenchState:
        s = slip_velocity(tire_speed, roller_speed, self.tire_radius, self.roller_radius)
        return BenchState(
            time=float(time),
            current=float(current),
            tire_speed=float(tire_speed),
            roller_speed=float(roller_speed),
            friction_state=self.external_friction_state(friction_state),
            slip_velocity=float(s),
            slip_ratio=slip_ratio_of_floats(
                float(tire_speed), float(roller_speed), self.tire_radius, self.roller_radius
            ),
            friction_coefficient=self.friction_coefficient(
                tire_speed, roller_speed, friction_state
            ),
            roller_surface_speed=float(self.roller_radius * roller_speed),
        )


#: Energy terms of the balance, in the order :func:`power_terms` returns them.
ENERGY_TERMS = (
    "electrical",
    "resistive",
    "tire_viscous",
    "roller_load",
    "brake",
    "friction",
    "motor_created",
)


def power_terms(
    params: BenchParameters,
    current: Speed,
    tire_speed: Speed,
    roller_speed: Speed,
    friction_coefficient: Speed,
    voltage: float | Speed,
    brake_torque: float | Speed = 0.0,
    *,
    roller_load: RollerLoad | None = None,
) -> tuple[Speed, ...]:
    """The power terms of the energy balance above [W], for floats or arrays.

    In :data:`ENERGY_TERMS` order: electrical input V·i, resistive R·i²,
    tire viscous B·ω1², roller load T_load·ω2, brake T_brake·ω2, friction
    μ·F_n·s, and the power the motor model creates, (K_m − K_f)·i·ω1.
    ``roller_load`` may pass the bench's :class:`RollerLoad` (saves building it).
    """
    p = params
    s = slip_velocity(tire_speed, roller_speed, p.tire_radius, p.roller_radius)
    load = (roller_load or RollerLoad.from_parameters(p)).torque(roller_speed)
    return (
        voltage * current,
        p.armature_resistance * current * current,
        p.tire_viscous_friction * tire_speed * tire_speed,
        load * roller_speed,
        brake_torque * roller_speed,
        friction_coefficient * p.normal_load * s,
        (p.tire_axis_torque_constant - p.tire_axis_back_emf_constant) * current * tire_speed,
    )


@dataclass(frozen=True)
class EnergyLedger:
    """Energy [J] over a run, by term of the balance (docs/model.md §2 energy, §6).

    Attributes:
        electrical: ∫V·i dt, electrical energy in.
        resistive, tire_viscous, roller_load, brake, friction: losses ∫P dt.
        motor_created: ∫n·(K_m − K_f)·i·ω1 dt, created by a non-conservative motor model.
        stored_change: change of ½L·i² + ½(I1 + n²·J_m)·ω1² + ½I2·ω2² (gear ratio n).
    """

    electrical: float
    resistive: float
    tire_viscous: float
    roller_load: float
    brake: float
    friction: float
    motor_created: float
    stored_change: float

    @property
    def losses(self) -> float:
        return self.resistive + self.tire_viscous + self.roller_load + self.brake + self.friction

    @property
    def imbalance(self) -> float:
        """(Δstored + losses) − electrical: what the motor model created, if anything."""
        return self.stored_change + self.losses - self.electrical

    @property
    def residual(self) -> float:
        """imbalance − motor_created: zero up to integration error."""
        return self.imbalance - self.motor_created


def stored_energy(
    params: BenchParameters, current: ArrayLike, tire_speed: ArrayLike, roller_speed: ArrayLike
) -> FloatArray:
    """½L·i² + ½(I1+J_m)·ω1² + ½I2·ω2² [J] (magnetic + kinetic)."""
    i = np.asarray(current, dtype=float)
    w1 = np.asarray(tire_speed, dtype=float)
    w2 = np.asarray(roller_speed, dtype=float)
    energy: FloatArray = 0.5 * (
        params.armature_inductance * i * i
        + params.tire_axis_inertia * w1 * w1
        + params.roller_inertia * w2 * w2
    )
    return energy


def is_finite_number(value: object) -> bool:
    """True for a real, finite number (bools excluded)."""
    return (
        isinstance(value, (int, float, np.floating, np.integer))
        and not isinstance(value, bool)
        and math.isfinite(value)
    )
