"""Slip-commanded maneuvers: λ_d(t) or s_d(t) given, the roller responds (docs/model.md §4).

A test procedure, not in the thesis: instead of inverting the model from a
speed profile, the slip is commanded and the roller is left to respond.  The
generator runs the roller model forward with the controller's steady map,

    I2·ω̇2d = −μ̂_ss(s_d, ω2d)·F_n·R2 − T_load(ω2d),   ω2d(0) = v_0/R2,

and then gives μ_d = μ̂_ss(s_d, ω2d), ω1d, i_ad and V_ed by the same
(4.22)–(4.25) as the inverse model.  A slow sweep traces the quasi-static
μ–λ curve; steps expose the friction transient.

Slip ratio to slip velocity (docs/model.md §1, λ = s/max(R2|ω2|, R1|ω1|), ω2 > 0):
braking (λ ≥ 0) s = λ·v; traction (λ < 0) the tire is the faster surface,
λ = s/(v − s), so s = λ·v/(1 + λ).  Both give ∂s/∂λ = v at λ = 0, so s(λ) is
C¹ there (like the maps themselves).  λ is limited to [−λ_max, 1]: the
traction search bound of the peak and the locked wheel.

The derivatives follow by the chain rule, in this order (each uses only the
ones before it):

    ω̇2 = −(F_n·R2·μ + T)/I2
    ṡ  = s_λ·λ̇ + s_ω·ω̇2                       (s_d commanded: ṡ from the profile)
    μ̇  = μ_s·ṡ + μ_ω·ω̇2
    ω̈2 = −(F_n·R2·μ̇ + T'·ω̇2)/I2
    s̈  = s_λλ·λ̇² + 2s_λω·λ̇·ω̇2 + s_λ·λ̈ + s_ω·ω̈2   (s_ωω = 0)
    μ̈  = μ_ss·ṡ² + 2μ_sω·ṡ·ω̇2 + μ_ωω·ω̇2² + μ_s·s̈ + μ_ω·ω̈2
    ω⃛2 = −(F_n·R2·μ̈ + T''·ω̇2² + T'·ω̈2)/I2

so v_d up to its third derivative needs only the map's second partials.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import ClassVar

import numpy as np
from numpy.typing import NDArray
from scipy.integrate import OdeSolution, solve_ivp

from tirebench_model.friction import registry as friction_registry
from tirebench_model.friction.base import FrictionModel
from tirebench_model.parameters import BenchParameters, FrictionParameters
from tirebench_model.roller_load import roller_load_torque_derivatives

from .errors import DegenerateInversionError, TrajectoryError
from .friction_peaks import FrictionPeakTable
from .inverse_model import MINIMUM_SPEED, controller_friction_map, tire_and_motor_references
from .profiles.base import SmoothProfile
from .reference_samples import ReferenceSamples
from .reference_trajectory import ReferenceTrajectory, TrajectoryEvaluation
from .stable_branch import JUMP_PROBE_SLIP, JUMP_THRESHOLD

FloatArray = NDArray[np.float64]

SLIP_QUANTITIES = ("slip_ratio", "slip_velocity")
#: DOP853 tolerances: the dense output then carries ω2d to ~1e-11 relative,
#: far below anything a controller or a plot can see.
INTEGRATION_RTOL = 1e-11
INTEGRATION_ATOL = 1e-11


@dataclass(frozen=True)
class _SpeedFloor:
    """The roller integration's terminal event: ω2 down to the floor v_min/R2 [rad/s].

    ``solve_ivp`` reads ``terminal`` (and ``direction``, 0 by default) off the event.
    """

    floor: float
    terminal: ClassVar[bool] = True

    def __call__(self, t: float, y: FloatArray) -> float:
        return float(y[0]) - self.floor


def slip_from_ratio(ratio: FloatArray, roller_surface_speed: FloatArray) -> tuple[FloatArray, ...]:
    """s(λ, v) and its partials (s, s_λ, s_v, s_λλ, s_λv) for v > 0 (module docstring)."""
    traction = ratio < 0.0
    scale = np.where(traction, 1.0 / (1.0 + ratio), 1.0)
    slip = ratio * roller_surface_speed * scale
    d_ratio = roller_surface_speed * scale**2
    d_speed = ratio * scale
    d_ratio_ratio = np.where(traction, -2.0 * roller_surface_speed * scale**3, 0.0)
    d_ratio_speed = scale**2
    return slip, d_ratio, d_speed, d_ratio_ratio, d_ratio_speed


class SlipCommandedTrajectory(ReferenceTrajectory):
    """Commanded slip ratio λ_d(t) or slip velocity s_d(t), roller run forward.

    Args:
        slip_profile: λ_d(t) [-] or s_d(t) [m/s], at least C².
        quantity: ``"slip_ratio"`` or ``"slip_velocity"``.
        initial_speed: v_d(0) [m/s], ≥ v_min.
        duration: [s].
        params: the bench.
        friction_map: the controller's map μ̂ (default: the plant's model).
        name: for messages and reports.
        minimum_speed: v_min [m/s]; the roller must stay above it.
    """

    command = "slip"

    def __init__(
        self,
        slip_profile: SmoothProfile,
        quantity: str,
        initial_speed: float,
        duration: float,
        params: BenchParameters,
        friction_map: FrictionModel | FrictionParameters | None = None,
        name: str = "slip maneuver",
        minimum_speed: float = MINIMUM_SPEED,
    ) -> None:
        super().__init__(name, duration, params, controller_friction_map(params, friction_map))
        if quantity not in SLIP_QUANTITIES:
            raise TrajectoryError(
                f"maneuver {name!r}: slip quantity must be one of {', '.join(SLIP_QUANTITIES)}, "
                f"got {quantity!r}"
            )
        if not (math.isfinite(initial_speed) and initial_speed >= minimum_speed):
            raise TrajectoryError(
                f"maneuver {name!r}: initial speed must be ≥ v_min = {minimum_speed:g} m/s, got "
                f"{initial_speed!r}"
            )
        start, end = slip_profile.time_domain()
        if start > 1e-9 or end < self.duration - 1e-9:
            raise TrajectoryError(
                f"maneuver {name!r}: the slip profile is defined for t in [{start:g}, {end:g}] s, "
                f"which does not cover [0, {self.duration:g}] s"
            )
        self.slip_profile = slip_profile
        self.quantity = quantity
        self.initial_speed = float(initial_speed)
        self.minimum_speed = float(minimum_speed)
        jump = abs(
            float(
                self.friction_map.steady_map(JUMP_PROBE_SLIP, initial_speed / params.roller_radius)
            )
        )
        if jump > JUMP_THRESHOLD:
            raise DegenerateInversionError(
                f"maneuver {name!r}: the '{self.friction_map.name}' map jumps at s = 0 "
                "(μ_ss(0±) = ±μ_s); a slip-commanded maneuver through it has a friction step at "
                "every sign change of the slip and no smooth reference. Use a map continuous at "
                "s = 0 "
                f"({', '.join(friction_registry.continuous_map_models())})."
            )
        self._roller_speed = self._integrate()
        probe = np.linspace(0.0, self.duration, max(2001, int(math.ceil(self.duration / 1e-3)) + 1))
        self._check_range(probe)
        speeds = self._roller_speed(probe)[0]
        r2 = params.roller_radius
        self.peaks = FrictionPeakTable(
            self.friction_map,
            r2,
            (max(speeds.min() - 0.05 / r2, minimum_speed / r2), speeds.max() + 0.05 / r2),
        )

    # -- the forward model -----------------------------------------------------

    def _slip_and_partials(self, time: FloatArray, omega2: FloatArray) -> tuple[FloatArray, ...]:
        """(s_d, ẋ, ẍ, s_λ, s_ω, s_λλ, s_λω) at (t, ω2); x is the commanded profile.

        For a commanded slip velocity x = s_d and the partials are zero.
        """
        command = self.slip_profile.evaluate(time)
        r2 = self.params.roller_radius
        if self.quantity == "slip_velocity":
            zero = np.zeros_like(command.value)
            return command.value, command.first, command.second, zero, zero, zero, zero
        slip, s_l, s_v, s_ll, s_lv = slip_from_ratio(command.value, r2 * omega2)
        # In ω2: s_ω = s_v·R2, s_λω = s_λv·R2.
        return slip, command.first, command.second, s_l, s_v * r2, s_ll, s_lv * r2

    def _roller_acceleration(self, time: FloatArray, omega2: FloatArray) -> FloatArray:
        slip = self._slip_and_partials(time, omega2)[0]
        p = self.params
        mu = np.asarray(self.friction_map.steady_map(slip, omega2), dtype=float)
        load = roller_load_torque_derivatives(p, omega2).torque
        return -(mu * p.normal_load * p.roller_radius + load) / p.roller_inertia

    def _integrate(self) -> OdeSolution:
        """ω2(t) [rad/s] over the maneuver: the integrator's dense output (docs/model.md §4)."""
        p = self.params
        r2 = p.roller_radius
        floor = self.minimum_speed / r2
        # The shipped models offer a plain-float map for the plant's hot path;
        # it equals the vectorised one to rounding and is ~50× cheaper per call.
        scalar_map = getattr(self.friction_map, "steady_map_scalar", None)
        quantity_is_ratio = self.quantity == "slip_ratio"
        profile = self.slip_profile
        scale, inertia = p.normal_load * r2, p.roller_inertia

        def rhs(t: float, y: FloatArray) -> FloatArray:
            if scalar_map is None:
                return self._roller_acceleration(np.array([t]), np.array([y[0]]))
            command = float(profile.evaluate(np.array([t])).value[0])
            omega2 = float(y[0])
            if quantity_is_ratio:
                v = r2 * omega2
                slip = command * v / (1.0 + command) if command < 0.0 else command * v
            else:
                slip = command
            load = float(roller_load_torque_derivatives(p, omega2).torque)
            return np.array([-(scalar_map(slip, omega2) * scale + load) / inertia])

        too_slow = _SpeedFloor(floor)
        solution = solve_ivp(
            rhs,
            (0.0, self.duration),
            [self.initial_speed / r2],
            method="DOP853",
            rtol=INTEGRATION_RTOL,
            atol=INTEGRATION_ATOL,
            dense_output=True,
            events=too_slow,
        )
        if solution.status == 1:
            assert solution.t_events is not None  # events were given: status 1 is one of them
            t_low = float(solution.t_events[0][0])
            raise TrajectoryError(
                f"maneuver {self.name!r}: the roller slows below v_min = {self.minimum_speed:g} "
                "m/s at "
                f"t = {t_low:.4g} s under the commanded slip (the maps are not defined near v = "
                "0); "
                "command less braking or shorten the maneuver"
            )
        if not solution.success:
            raise TrajectoryError(
                f"maneuver {self.name!r}: the roller model could not be integrated: "
                f"{solution.message}"
            )
        assert solution.sol is not None  # dense_output=True: solve_ivp returns the interpolant
        return solution.sol

    def _check_range(self, time: FloatArray) -> None:
        command = self.slip_profile.evaluate(time).value
        v = self.params.roller_radius * self._roller_speed(time)[0]
        limit = self.params.slip_ratio_limit
        if self.quantity == "slip_ratio":
            ratio = command
        else:
            ratio = np.where(command < 0.0, command / (v - command), command / v)
        bad = np.flatnonzero((ratio < -limit) | (ratio > 1.0))
        if bad.size:
            k = int(bad[0])
            raise TrajectoryError(
                f"maneuver {self.name!r}: at t = {time[k]:.4g} s the commanded slip ratio is "
                f"{ratio[k]:.4g}; allowed is −λ_max = {-limit:g} (traction search bound) to 1 "
                "(locked wheel)"
            )

    def slip_sign_indicator(self, time: FloatArray) -> FloatArray:
        """s_d(t) from the profile and the roller's dense solution (no map evaluation)."""
        t = self._times(time)
        return self._slip_and_partials(t, self._roller_speed(t)[0])[0]

    # -- references --------------------------------------------------------------

    def _evaluate(self, time: FloatArray) -> TrajectoryEvaluation:
        p = self.params
        r2, scale, inertia = p.roller_radius, p.normal_load * p.roller_radius, p.roller_inertia
        omega2 = self._roller_speed(time)[0]
        slip, rate_in, accel_in, s_l, s_w, s_ll, s_lw = self._slip_and_partials(time, omega2)
        partials = self.friction_map.steady_map_partials(slip, omega2)
        load = roller_load_torque_derivatives(p, omega2)
        # Arrays in, so the partials are arrays (asarray returns them as they are; tells mypy so).
        mu = np.asarray(partials.mu)
        omega2_rate = -(mu * scale + load.torque) / inertia
        if self.quantity == "slip_velocity":
            slip_rate = rate_in
        else:
            slip_rate = s_l * rate_in + s_w * omega2_rate
        mu_rate = partials.d_slip * slip_rate + partials.d_roller_speed * omega2_rate
        omega2_jerk = -(mu_rate * scale + load.d_roller_speed * omega2_rate) / inertia
        if self.quantity == "slip_velocity":
            slip_acceleration = accel_in
        else:
            slip_acceleration = (
                s_ll * rate_in**2
                + 2.0 * s_lw * rate_in * omega2_rate
                + s_l * accel_in
                + s_w * omega2_jerk
            )
        mu_acceleration = (
            partials.d_slip_slip * slip_rate**2
            + 2.0 * partials.d_slip_roller_speed * slip_rate * omega2_rate
            + partials.d_roller_speed_roller_speed * omega2_rate**2
            + partials.d_slip * slip_acceleration
            + partials.d_roller_speed * omega2_jerk
        )
        omega2_snap = (
            -(
                mu_acceleration * scale
                + load.d2_roller_speed * omega2_rate**2
                + load.d_roller_speed * omega2_jerk
            )
            / inertia
        )
        tire_speed, tire_acceleration, current, current_rate, voltage = tire_and_motor_references(
            p, omega2, omega2_rate, omega2_jerk, mu, mu_rate, slip, slip_rate, slip_acceleration
        )
        samples = ReferenceSamples(
            time=time,
            roller_surface_speed=r2 * omega2,
            roller_surface_acceleration=r2 * omega2_rate,
            roller_surface_jerk=r2 * omega2_jerk,
            roller_surface_snap=r2 * omega2_snap,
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
        direction = np.where(slip < 0.0, -1, 1)
        peak = self.peaks.lookup(omega2, direction)
        ones = np.ones(time.shape, dtype=bool)
        return TrajectoryEvaluation(
            samples=samples,
            peak_friction=peak.friction_coefficient,
            peak_slip_velocity=peak.slip_velocity,
            reachable=ones,
            degenerate=~ones,
            jump_height=np.zeros(time.shape),
            friction_limit_applies=False,
        )

    def describe(self) -> str:
        what = "slip ratio λ_d" if self.quantity == "slip_ratio" else "slip velocity s_d [m/s]"
        return (
            f"{self.name}: {what} = {self.slip_profile.describe()}, roller from "
            f"{self.initial_speed:g} m/s, for {self.duration:g} s"
        )
