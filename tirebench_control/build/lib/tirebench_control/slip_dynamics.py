"""The controller's model of the bench in slip coordinates (docs/model.md §5).

Rewriting the bench equations of docs/model.md §2 in terms of the slip velocity
s = R2·ω2 − R1·ω1 gives the two equations the backstepping law is built on:

    dω2/dt = −(F_n·R2/I2)·μ − ℓ(ω2),                 ℓ(ω2) = T_load(ω2)/I2
    ds/dt  = −c3·μ − R2·ℓ(ω2) + (R1·B/I1)·ω1 − c7·i
    c3 = F_n·(R2²/I2 + R1²/I1),   c7 = R1·K_m/I1

Here I1 is the inertia of the whole tire axis, tire plus motor rotor
(``BenchParameters.tire_axis_inertia`` = I1 + J_m): the spec's §5 writes
"I1" for the inertia that multiplies dω1/dt in §2, and with the rotor on the
tire axis that is I1 + J_m (docs/model.md §1).

:class:`SlipDynamics` holds these coefficients, ℓ(ω2) with its derivatives,
and the voltage saturation.  The controller evaluates the right-hand sides
with the *measured* state and its *estimate* μ̂ (inline, as plain float
arithmetic, for speed), which is how di*/dt is obtained from the model instead
of from differentiated measurements (docs/model.md §5).
"""

from __future__ import annotations

import math

from tirebench_model.parameters import BenchParameters
from tirebench_model.roller_load import RollerLoad


class SlipDynamics:
    """docs/model.md §2 in the slip coordinates of §5, for scalar evaluation.

    Attributes (plain floats, SI):
        tire_radius R1 [m], roller_radius R2 [m], tire_axis_inertia I1 + n²·J_m
        [kg·m²], roller_inertia I2 [kg·m²], normal_load F_n [N],
        tire_viscous_friction B [N·m·s/rad], torque_constant n·K_m [N·m/A],
        armature_resistance R [Ω], armature_inductance L [H],
        back_emf_constant n·K_f [V·s/rad], supply_voltage V_s [V],
        friction_gain c3 = F_n·(R2²/I2 + R1²/I1) [m/s²],
        current_gain c7 = R1·K_m/I1 [m/(A·s²)],
        roller_friction_gain F_n·R2/I2 [rad/s²],
        tire_damping_gain R1·B/I1 [m/(rad·s)].
    The motor constants are the tire-axis ones (gear ratio n, ``BenchParameters``).
    """

    def __init__(self, params: BenchParameters) -> None:
        self.params = params
        self.tire_radius = float(params.tire_radius)
        self.roller_radius = float(params.roller_radius)
        self.tire_axis_inertia = float(params.tire_axis_inertia)
        self.roller_inertia = float(params.roller_inertia)
        self.normal_load = float(params.normal_load)
        self.tire_viscous_friction = float(params.tire_viscous_friction)
        self.torque_constant = float(params.tire_axis_torque_constant)
        self.armature_resistance = float(params.armature_resistance)
        self.armature_inductance = float(params.armature_inductance)
        self.back_emf_constant = float(params.tire_axis_back_emf_constant)
        self.supply_voltage = float(params.supply_voltage)
        # T_load = C_ax·R2³·ω2·|ω2| + B2·ω2, the plant's own (tirebench_model.roller_load);
        # floats in, floats out: the controller evaluates it every period.
        self._roller_load = RollerLoad.from_parameters(params)

        r1, r2 = self.tire_radius, self.roller_radius
        i1, i2 = self.tire_axis_inertia, self.roller_inertia
        self.friction_gain = self.normal_load * (r2 * r2 / i2 + r1 * r1 / i1)
        self.current_gain = r1 * self.torque_constant / i1
        self.roller_friction_gain = self.normal_load * r2 / i2
        self.tire_damping_gain = r1 * self.tire_viscous_friction / i1

    def load_per_inertia(self, roller_speed: float) -> tuple[float, float, float]:
        """ℓ(ω2) = T_load/I2 and its first two derivatives in ω2 [1/s², 1/s, 1/rad].

        T_load of docs/model.md §2 as in
        :func:`tirebench_model.roller_load.roller_load_torque_derivatives`
        (T'' jumps at ω2 = 0; references keep v ≥ v_min > 0).
        """
        inv_i2 = 1.0 / self.roller_inertia
        torque, d_torque, d2_torque = self._roller_load.scalar_torque_derivatives(roller_speed)
        return torque * inv_i2, d_torque * inv_i2, d2_torque * inv_i2

    def saturate(self, voltage: float, limit: float) -> tuple[float, bool]:
        """Clip a voltage to ±limit; a non-finite voltage becomes 0 V (never applied)."""
        if not math.isfinite(voltage):
            return 0.0, True
        if voltage > limit:
            return limit, True
        if voltage < -limit:
            return -limit, True
        return voltage, False
