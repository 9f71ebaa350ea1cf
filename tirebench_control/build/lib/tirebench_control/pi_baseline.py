"""Cascaded PI baseline: slip loop around an inner current loop (docs/model.md §5, last paragraph).

Both loops carry the feedforward of docs/model.md §4 (i_ad for the slip loop, V_ed
for the current loop), so the PI terms only correct deviations from the
reference.

Slip loop (outer).  Near the reference, §5 gives ds̃/dt ≈ −c3·δμ − c7·δi: to
first order the current acts on the slip as an integrator of gain c7
(c7 = R1·K_m/I1).  With

    i_ref = i_ad + K_p,s·s̃ + K_i,s·∫s̃ dt,   K_p,s = ω_s/c7,  K_i,s = r·ω_s·K_p,s

the loop gain is ω_s·(1 + r·ω_s/p)/p, which crosses over at ≈ ω_s (the slip
bandwidth, default f); r = 1/4 puts a double closed-loop pole at −ω_s/2 on
the ideal integrator (≈ 76° phase margin).

Current loop (inner).  The armature L·di/dt = V − R·i − K_f·ω1 is a first-order
lag R/L; the PI zero cancels it:

    V = V_ed + K_f·(ω1 − ω1d) + K_p,i·(i_ref − i) + K_i,i·∫(i_ref − i) dt,
    K_p,i = L·ω_i,  K_i,i = R·ω_i

so i follows i_ref with the closed loop ω_i/(p + ω_i) (ω_i = current
bandwidth, default β).  The back-EMF at the *measured* tire speed is
compensated; on `bench` K_f is tiny (its motor note,
:meth:`~tirebench_model.parameters.BenchParameters.motor_note`), on
`bench_physical_motor` it is not.

Anti-windup: conditional integration.  When the voltage saturates, an
integrator whose next increment would push the voltage further into the
limit is frozen; the slip integrator too, since a larger |i_ref| can only ask
for more voltage in the same direction (V rises with i_ref).

The integrators advance by the fixed control period of the gains (the node
calls the controller once per period, zero-order hold).
"""

from __future__ import annotations

from tirebench_control.controller import Controller, check_start_mode, describe_gains
from tirebench_control.friction_observer import ObserverSettings
from tirebench_control.gains import GainError, GainsRecord, PIGains
from tirebench_control.map_access import scalar_map_value
from tirebench_control.signals import ControlOutput, Measurement, ReferencePoint, reference_point
from tirebench_control.slip_dynamics import SlipDynamics
from tirebench_model.friction.base import FrictionModel
from tirebench_model.kinematics import slip_velocity
from tirebench_model.parameters import BenchParameters


class CascadedPIController:
    """The PI baseline; its two integrators are its only state (see :meth:`reset`).

    Args:
        params: the bench.
        gains: loop bandwidths, integral ratio, control period, voltage limit.
        friction_map: optional; only used to report μ̂ at the measured state
            (the PI law itself does not use a friction model).
    """

    kind = "pi"

    def __init__(
        self,
        params: BenchParameters,
        gains: PIGains | None = None,
        friction_map: FrictionModel | None = None,
    ) -> None:
        self.params = params
        self.gains = gains if gains is not None else PIGains()
        self.friction_map = friction_map
        self._map = scalar_map_value(friction_map) if friction_map is not None else None
        self.dynamics = SlipDynamics(params)
        self.voltage_limit = (
            float(params.supply_voltage)
            if self.gains.voltage_limit is None
            else float(self.gains.voltage_limit)
        )
        self.control_period = float(self.gains.control_period)
        c7 = self.dynamics.current_gain
        ws = float(self.gains.slip_bandwidth)
        wi = float(self.gains.current_bandwidth)
        self.slip_proportional = ws / c7
        self.slip_integral = float(self.gains.slip_integral_ratio) * ws * self.slip_proportional
        self.current_proportional = self.dynamics.armature_inductance * wi
        self.current_integral = self.dynamics.armature_resistance * wi
        self._gamma2 = float(self.gains.lyapunov_weight)
        self.slip_integrator = 0.0
        self.current_integrator = 0.0

    @classmethod
    def from_parameters(
        cls,
        params: BenchParameters,
        *,
        slip_bandwidth: float = 50.0,
        current_bandwidth: float = 500.0,
        slip_integral_ratio: float = 0.25,
        control_period: float = 1e-3,
        lyapunov_weight: float = 1.0,
        voltage_limit: float | None = None,
        friction_map: FrictionModel | None = None,
    ) -> CascadedPIController:
        """Build with validated gains (raises :class:`~tirebench_control.gains.GainError`)."""
        gains = PIGains(
            slip_bandwidth=slip_bandwidth,
            current_bandwidth=current_bandwidth,
            slip_integral_ratio=slip_integral_ratio,
            control_period=control_period,
            lyapunov_weight=lyapunov_weight,
            voltage_limit=voltage_limit,
        )
        return cls(params, gains, friction_map)

    def reset(self, start_mode: str = "steady") -> None:
        """Zero both integrators (start of a run, steady or cold alike)."""
        check_start_mode(start_mode)
        self.slip_integrator = 0.0
        self.current_integrator = 0.0

    def take_over(self, running: Controller) -> None:
        """A change of gains mid-run: the integrators' values carry over (not their gains), so
        the loop goes on from where it was."""
        if isinstance(running, CascadedPIController):
            self.slip_integrator = running.slip_integrator
            self.current_integrator = running.current_integrator

    def describe(self) -> str:
        """``pi (gains...)``."""
        return describe_gains(self.kind, self.gains)

    def compute(self, measurement: Measurement, reference: ReferencePoint) -> ControlOutput:
        """The voltage for this period; then advances the integrators by one period."""
        # Callers outside the typed code (tests, the node) may pass a message or samples.
        reference = reference_point(reference)
        dyn = self.dynamics
        w1 = measurement.tire_speed
        w2 = measurement.roller_speed
        i = measurement.current
        s = slip_velocity(w1, w2, dyn.tire_radius, dyn.roller_radius)
        slip_error = s - reference.slip_velocity

        i_ref = reference.current + self.slip_proportional * slip_error + self.slip_integrator
        current_error = i - i_ref
        feedforward = reference.voltage + dyn.back_emf_constant * (w1 - reference.tire_speed)
        voltage = feedforward - self.current_proportional * current_error + self.current_integrator
        applied, saturated = dyn.saturate(voltage, self.voltage_limit)

        dt = self.control_period
        tracking = -current_error  # i_ref − i: positive asks for more voltage
        pushes_up_current = tracking > 0.0
        pushes_up_slip = slip_error > 0.0
        high = saturated and voltage > 0.0
        low = saturated and voltage < 0.0
        if not ((high and pushes_up_current) or (low and not pushes_up_current)):
            self.current_integrator += self.current_integral * tracking * dt
        if not ((high and pushes_up_slip) or (low and not pushes_up_slip)):
            self.slip_integrator += self.slip_integral * slip_error * dt

        mu_hat = self._map(s, w2) if self._map is not None else float("nan")
        return ControlOutput(
            voltage=applied,
            voltage_unsaturated=voltage,
            saturated=saturated,
            roller_speed_error=w2 - reference.roller_speed,
            slip_velocity_error=slip_error,
            slip_reference=reference.slip_velocity,
            current_reference=i_ref,
            current_error=current_error,
            current_reference_rate=float("nan"),
            lyapunov=0.5 * self._gamma2 * slip_error * slip_error
            + 0.5 * current_error * current_error,
            estimated_friction=mu_hat,
        )


def build_pi(
    params: BenchParameters,
    friction_map: FrictionModel,
    gains: GainsRecord,
    observer: ObserverSettings | None,
    observer_model: FrictionModel | None,
) -> CascadedPIController:
    """The registry's builder of the ``pi`` kind (it takes no observer: the registry says so).

    Raises:
        GainError: ``gains`` is not a :class:`~tirebench_control.gains.PIGains`.
    """
    if not isinstance(gains, PIGains):
        raise GainError([f"the PI baseline takes PIGains, got {gains!r}"])
    return CascadedPIController(params, gains, friction_map)
