"""The inverse model: v_d(t) → ω2d, μ_d, s_d, ω1d, i_ad, V_ed (docs/model.md §4, thesis §4.3).

    ω2d = v_d/R2, and its derivatives from the profile's               (4.15)
    μ_d = −(I2·ω̇2d + T_load(ω2d)) / (F_n·R2)                         (4.17) [fix: R2 on the load]
    s_d : μ̂_ss(s_d, ω2d) = μ_d on the stable branch                   (4.18) [fix: implicit]
    ṡ_d = (μ̇_d − ∂μ̂/∂ω2·ω̇2d) / (∂μ̂/∂s)                                 (implicit function theorem)
    s̈_d = (μ̈_d − ∂μ̂/∂ω2·ω̈2d − ∂²μ̂/∂s²·ṡ_d² − 2∂²μ̂/∂s∂ω2·ṡ_d·ω̇2d − ∂²μ̂/∂ω2²·ω̇2d²) / (∂μ̂/∂s)
    ω1d = (R2·ω2d − s_d)/R1,  ω̇1d = (R2·ω̇2d − ṡ_d)/R1                (4.22)
    i_ad = (I1·ω̇1d + B·ω1d − μ_d·F_n·R1) / K_m                         (4.23),(4.24) [fix: sign,
    no /I1]
    V_ed = L·di_ad/dt + R·i_ad + K_f·ω1d                               (4.25)

with I1 the tire-axis inertia I1 + J_m.  s̈_d is the second time derivative of
μ̂_ss(s_d(t), ω2d(t)) = μ_d(t); it needs μ̈_d, i.e. the profile's third
derivative (the reason profiles are C³), and di_ad/dt needs s̈_d.

Where s_d crosses zero (traction ↔ braking) the maps are only C¹, so s̈_d,
di_ad/dt and V_ed jump there (§4); the formulas are evaluated with whatever
one-sided second partials the model returns at s = 0.
"""

from __future__ import annotations

import math

import numpy as np
from numpy.typing import NDArray

from tirebench_model.friction import make_friction_model
from tirebench_model.friction.base import FrictionModel, MapPartials
from tirebench_model.parameters import BenchParameters, FrictionParameters
from tirebench_model.roller_load import roller_load_torque_derivatives

from .errors import TrajectoryError
from .friction_peaks import FrictionPeakTable
from .profiles.base import SmoothProfile
from .reference_samples import REFERENCE_FIELDS, ReferenceSamples
from .reference_trajectory import ReferenceTrajectory, TrajectoryEvaluation
from .stable_branch import invert_steady_map

FloatArray = NDArray[np.float64]

#: v_min [m/s]: below it the maps' slope grows without bound (docs/model.md §4).
MINIMUM_SPEED = 0.5

__all__ = [
    "MINIMUM_SPEED",
    "REFERENCE_FIELDS",
    "InverseModelTrajectory",
    "ReferenceSamples",
    "friction_demand",
    "implicit_slip_rates",
    "tire_and_motor_references",
]


def friction_demand(
    params: BenchParameters,
    roller_speed: FloatArray,
    roller_acceleration: FloatArray,
    roller_jerk: FloatArray,
    roller_snap: FloatArray,
) -> tuple[FloatArray, FloatArray, FloatArray]:
    """μ_d and its first two time derivatives from the roller's motion.

    (4.17) [fix]: μ_d = −(I2·ω̇2 + T(ω2))/(F_n·R2), differentiated with the
    load's derivatives T', T'' in ω2:

        μ̇_d = −(I2·ω̈2 + T'·ω̇2)/(F_n·R2)
        μ̈_d = −(I2·ω⃛2 + T''·ω̇2² + T'·ω̈2)/(F_n·R2)
    """
    load = roller_load_torque_derivatives(params, roller_speed)
    scale = params.normal_load * params.roller_radius
    inertia = params.roller_inertia
    mu = -(inertia * roller_acceleration + load.torque) / scale
    mu_rate = -(inertia * roller_jerk + load.d_roller_speed * roller_acceleration) / scale
    mu_acceleration = (
        -(
            inertia * roller_snap
            + load.d2_roller_speed * roller_acceleration**2
            + load.d_roller_speed * roller_jerk
        )
        / scale
    )
    return mu, mu_rate, mu_acceleration


def implicit_slip_rates(
    partials: MapPartials,
    friction_rate: FloatArray,
    friction_acceleration: FloatArray,
    roller_acceleration: FloatArray,
    roller_jerk: FloatArray,
) -> tuple[FloatArray, FloatArray]:
    """ṡ_d and s̈_d from μ̂_ss(s_d(t), ω2d(t)) = μ_d(t) (docs/model.md §4, implicit function theorem).

    First derivative:  μ_s·ṡ + μ_ω·ω̇ = μ̇_d.  Second:
    μ_ss·ṡ² + 2μ_sω·ṡ·ω̇ + μ_ωω·ω̇² + μ_s·s̈ + μ_ω·ω̈ = μ̈_d.
    """
    slope = partials.d_slip
    rate = (friction_rate - partials.d_roller_speed * roller_acceleration) / slope
    acceleration = (
        friction_acceleration
        - partials.d_roller_speed * roller_jerk
        - partials.d_slip_slip * rate**2
        - 2.0 * partials.d_slip_roller_speed * rate * roller_acceleration
        - partials.d_roller_speed_roller_speed * roller_acceleration**2
    ) / slope
    return rate, acceleration


def tire_and_motor_references(
    params: BenchParameters,
    roller_speed: FloatArray,
    roller_acceleration: FloatArray,
    roller_jerk: FloatArray,
    friction: FloatArray,
    friction_rate: FloatArray,
    slip: FloatArray,
    slip_rate: FloatArray,
    slip_acceleration: FloatArray,
) -> tuple[FloatArray, FloatArray, FloatArray, FloatArray, FloatArray]:
    """(ω1d, ω̇1d, i_ad, di_ad/dt, V_ed): (4.22)–(4.25) with the spec's fixes.

    The tire equation I1·ω̇1 = K_m·i − B·ω1 + μ·F_n·R1 (§2, (2.4)) solved for
    the current gives i_ad; its time derivative uses ω̈1d = (R2·ω̈2d − s̈_d)/R1.
    """
    r1, r2 = params.tire_radius, params.roller_radius
    inertia = params.tire_axis_inertia
    damping = params.tire_viscous_friction
    traction = params.normal_load * r1
    km = params.tire_axis_torque_constant  # n·K_m: the motor torque on the tire axis
    tire_speed = (r2 * roller_speed - slip) / r1
    tire_acceleration = (r2 * roller_acceleration - slip_rate) / r1
    tire_jerk = (r2 * roller_jerk - slip_acceleration) / r1
    current = (inertia * tire_acceleration + damping * tire_speed - friction * traction) / km
    current_rate = (
        inertia * tire_jerk + damping * tire_acceleration - friction_rate * traction
    ) / km
    voltage = (
        params.armature_inductance * current_rate
        + params.armature_resistance * current
        + params.tire_axis_back_emf_constant * tire_speed
    )
    return tire_speed, tire_acceleration, current, current_rate, voltage


def controller_friction_map(
    params: BenchParameters, friction: FrictionModel | FrictionParameters | None
) -> FrictionModel:
    """The controller's map μ̂: a model, a parameter record, or (None) the plant's own."""
    if friction is None or isinstance(friction, FrictionParameters):
        return make_friction_model(params, friction)
    if isinstance(friction, FrictionModel):
        return friction
    raise TypeError(
        "friction map must be a FrictionModel, FrictionParameters or None, got "
        f"{type(friction).__name__}"
    )


class InverseModelTrajectory(ReferenceTrajectory):
    """Speed-commanded maneuver: v_d(t) inverted through the model (module docstring).

    Args:
        speed_profile: v_d(t) [m/s], C³, ≥ v_min over [0, duration].
        duration: length of the maneuver [s].
        params: the bench.
        friction_map: the controller's map μ̂ (default: the plant's friction
            model of ``params``), a model or its parameters.
        name: the maneuver's name, for messages and reports.
        minimum_speed: v_min [m/s].
    """

    command = "speed"

    def __init__(
        self,
        speed_profile: SmoothProfile,
        duration: float,
        params: BenchParameters,
        friction_map: FrictionModel | FrictionParameters | None = None,
        name: str = "speed maneuver",
        minimum_speed: float = MINIMUM_SPEED,
    ) -> None:
        super().__init__(name, duration, params, controller_friction_map(params, friction_map))
        self.speed_profile = speed_profile
        self.minimum_speed = float(minimum_speed)
        start, end = speed_profile.time_domain()
        if start > 0.0 + 1e-9 or end < self.duration - 1e-9:
            raise TrajectoryError(
                f"maneuver {name!r}: the speed profile is defined for t in [{start:g}, {end:g}] s, "
                f"which does not cover the maneuver's [0, {self.duration:g}] s"
            )
        # 1 ms probes: finer than any feature of the shipped profiles (0.2 s blends).
        probe = np.linspace(0.0, self.duration, max(2001, int(math.ceil(self.duration / 1e-3)) + 1))
        speed = speed_profile.evaluate(probe).value
        self._check_minimum_speed(probe, speed)
        low, high = float(speed.min()), float(speed.max())
        # Pad by one table step so that speeds between probes stay on the grid.
        pad = 0.05 if high > low else 0.0
        r2 = params.roller_radius
        self.peaks = FrictionPeakTable(
            self.friction_map, r2, (max(low - pad, self.minimum_speed) / r2, (high + pad) / r2)
        )

    def _check_minimum_speed(self, time: FloatArray, speed: FloatArray) -> None:
        low = np.flatnonzero(speed < self.minimum_speed)
        if low.size:
            k = int(low[0])
            raise TrajectoryError(
                f"maneuver {self.name!r}: v_d = {speed[k]:.4g} m/s at t = {time[k]:.6g} s is below "
                f"v_min = {self.minimum_speed:g} m/s (the friction maps' slope grows without bound "
                "as "
                "the speed goes to zero, docs/model.md §4)"
            )

    def slip_sign_indicator(self, time: FloatArray) -> FloatArray:
        """μ_d(t): zero exactly where s_d is (the maps pass through the origin)."""
        r2 = self.params.roller_radius
        profile = self.speed_profile.evaluate(self._times(time))
        return friction_demand(
            self.params,
            profile.value / r2,
            profile.first / r2,
            profile.second / r2,
            profile.third / r2,
        )[0]

    def _evaluate(self, time: FloatArray) -> TrajectoryEvaluation:
        params = self.params
        r2 = params.roller_radius
        profile = self.speed_profile.evaluate(time)
        self._check_minimum_speed(time, profile.value)
        omega2, omega2_rate = profile.value / r2, profile.first / r2
        omega2_jerk, omega2_snap = profile.second / r2, profile.third / r2
        mu, mu_rate, mu_acceleration = friction_demand(
            params, omega2, omega2_rate, omega2_jerk, omega2_snap
        )
        inversion = invert_steady_map(self.friction_map, omega2, mu, self.peaks)
        slip = inversion.slip_velocity
        partials = self.friction_map.steady_map_partials(
            np.where(inversion.reachable, slip, 0.0), omega2
        )
        slip_rate, slip_acceleration = implicit_slip_rates(
            partials, mu_rate, mu_acceleration, omega2_rate, omega2_jerk
        )
        unreachable = ~inversion.reachable
        slip_rate = np.where(unreachable, np.nan, slip_rate)
        slip_acceleration = np.where(unreachable, np.nan, slip_acceleration)
        tire_speed, tire_acceleration, current, current_rate, voltage = tire_and_motor_references(
            params,
            omega2,
            omega2_rate,
            omega2_jerk,
            mu,
            mu_rate,
            slip,
            slip_rate,
            slip_acceleration,
        )
        samples = ReferenceSamples(
            time=time,
            roller_surface_speed=profile.value,
            roller_surface_acceleration=profile.first,
            roller_surface_jerk=profile.second,
            roller_surface_snap=profile.third,
            roller_speed=omega2,
            roller_acceleration=omega2_rate,
            friction_coefficient=mu,
            friction_coefficient_rate=mu_rate,
            slip_velocity=slip,
            slip_velocity_rate=slip_rate,
            slip_velocity_acceleration=slip_acceleration,
            tire_speed=tire_speed,
            tire_acceleration=tire_acceleration,
            current=current,
            current_rate=current_rate,
            voltage=voltage,
        )
        return TrajectoryEvaluation(
            samples=samples,
            peak_friction=inversion.peak_friction,
            peak_slip_velocity=inversion.peak_slip_velocity,
            reachable=inversion.reachable,
            degenerate=inversion.degenerate,
            jump_height=inversion.jump_height,
            friction_limit_applies=True,
        )

    def describe(self) -> str:
        return (
            f"{self.name}: roller surface speed v_d [m/s] = {self.speed_profile.describe()}, "
            f"for {self.duration:g} s"
        )
