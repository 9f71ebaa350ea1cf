"""The corrected backstepping law of docs/model.md §5 (thesis §4.4, (4.44), (4.53)).

Errors: ω̃2 = ω2 − ω2d, s̃ = s − s_ref, z̃ = i − i*, with s_ref = s_d unless
the roller-speed gain k_ω > 0 (:mod:`tirebench_control.slip_reference`).

Step 1, current as virtual control (docs/model.md §5, thesis (4.44) [fix]):

    i* = [ −c3·μ̂ − R2·ℓ(ω2) + (R1·B/I1)·ω1 − ṡ_ref + f·s̃ ] / c7

so that, with i = i* + z̃ and μ = μ̂, ds̃/dt = −f·s̃ − c7·z̃.

Step 2, voltage (thesis (4.53) [fix]):

    V = L·( di*/dt − β·z̃ + γ2·c7·s̃ ) + R·i + K_f·ω1

which makes dz̃/dt = −β·z̃ + γ2·c7·s̃ and, for W = ½·γ2·s̃² + ½·z̃²,

    dW/dt = −γ2·f·s̃² − β·z̃²     (μ = μ̂, V not clipped).

``thesis_form`` drops the cross term γ2·c7·s̃ (the thesis's omission, with the
signs corrected and R·i kept); dW/dt then carries an extra −γ2·c7·s̃·z̃.

di*/dt is the exact time derivative of i* along the model (chain rule), with
every rate predicted by the model at the *measured* state and μ̂:

    dω2/dt = −(F_n·R2/I2)·μ̂ − ℓ(ω2)
    dω1/dt = (K_m·i − B·ω1 + μ̂·F_n·R1)/I1
    ds/dt  = R2·dω2/dt − R1·dω1/dt
    dμ̂/dt  = ∂μ̂/∂s·ds/dt + ∂μ̂/∂ω2·dω2/dt
    c7·di*/dt = −c3·dμ̂/dt − R2·ℓ'(ω2)·dω2/dt + (R1·B/I1)·dω1/dt
                − s̈_ref + f·(ds/dt − ṡ_ref)

No measurement is ever differenced.  μ̂ is the controller's steady-state
friction map μ̂_ss(s, ω2) at the measured s and ω2; it may differ from the
plant's friction (model mismatch, dynamic friction).

With a friction-state observer (docs/model.md §5.1,
:mod:`tirebench_control.friction_observer`) μ̂ is the observer's
σ0·⟨ẑ⟩ + σ1·⟨F⟩ + σ2·s instead, and dμ̂/dt = D0 + Ds·ds/dt + Dω·dω1/dt comes
from the observer's own equations (with ds/dt, dω1/dt predicted as above);
the map then serves only the trajectory and the k_ω reference.  I1 is the tire-axis
inertia I1 + J_m (see :mod:`tirebench_control.slip_dynamics`).
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import NamedTuple

from tirebench_control.controller import Controller, check_start_mode, describe_gains
from tirebench_control.friction_observer import (
    FrictionStateObserver,
    ObserverEstimate,
    ObserverSettings,
)
from tirebench_control.gains import BacksteppingGains, GainError, GainsRecord
from tirebench_control.map_access import scalar_map_partials
from tirebench_control.signals import ControlOutput, Measurement, ReferencePoint, reference_point
from tirebench_control.slip_dynamics import SlipDynamics
from tirebench_control.slip_reference import ModifiedSlipReference, SlipReference
from tirebench_model.friction.base import FrictionModel
from tirebench_model.kinematics import slip_velocity
from tirebench_model.parameters import BenchParameters


@dataclass(frozen=True)
class BacksteppingTerms:
    """Intermediate quantities of one evaluation of the law (for tests and logs).

    Attributes:
        slip_velocity: measured s [m/s].
        estimated_friction: μ̂ at the measured (s, ω2) [-].
        model_slip_rate: ds/dt predicted at the measured state with μ̂ [m/s²].
        model_roller_acceleration: dω2/dt predicted likewise [rad/s²].
        current_reference_rate: di*/dt [A/s].
        slip_reference: s_ref and its derivatives.
        observer: the observer's estimate (None without an observer).
    """

    slip_velocity: float
    estimated_friction: float
    model_slip_rate: float
    model_roller_acceleration: float
    current_reference_rate: float
    slip_reference: SlipReference
    observer: ObserverEstimate | None = None


class _ModelRates(NamedTuple):
    """The model's rates at the measured state with μ̂ (module docstring), one evaluation."""

    mu_hat: float  # μ̂ [-]
    mu_hat_rate: float  # dμ̂/dt [1/s]
    load: float  # ℓ(ω2) = T_load/I2 [rad/s²]
    load_slope: float  # ℓ'(ω2) [1/s]
    tire_acceleration: float  # dω1/dt [rad/s²]
    roller_acceleration: float  # dω2/dt [rad/s²]
    slip_rate: float  # ds/dt [m/s²]
    roller_jerk: float  # d²ω2/dt² [rad/s³]
    estimate: ObserverEstimate | None


class BacksteppingController:
    """docs/model.md §5 backstepping controller.

    The law is a function of the current measurement and reference only; the
    one thing kept between calls is the warm start of the k_ω root finder
    (which changes no result beyond its 1e-13 tolerance; :meth:`reset` clears it),
    and the friction-state observer's ẑ when it has one.

    Args:
        params: the bench the controller is designed for.
        friction_map: μ̂, the controller's friction model; only its
            steady-state map and partials are used.
        gains: f, β, γ2, k_ω, thesis_form, voltage limit.
        observer: the friction-state observer's settings (docs/model.md §5.1);
            default none (μ̂ from the map).
        observer_model: the observer's friction model (default: ``friction_map``,
            which must then be a LuGre model).
    """

    kind = "backstepping"
    #: A continuous-time law: nothing of it steps with the control period.
    control_period = None

    def __init__(
        self,
        params: BenchParameters,
        friction_map: FrictionModel,
        gains: BacksteppingGains | None = None,
        observer: ObserverSettings | None = None,
        observer_model: FrictionModel | None = None,
    ) -> None:
        self.params = params
        self.friction_map = friction_map
        self.gains = gains if gains is not None else BacksteppingGains()
        self.dynamics = SlipDynamics(params)
        self.voltage_limit = (
            float(params.supply_voltage)
            if self.gains.voltage_limit is None
            else float(self.gains.voltage_limit)
        )
        self._map = scalar_map_partials(friction_map)
        self.slip_reference = ModifiedSlipReference(
            self.dynamics, friction_map, self.gains.roller_speed_gain
        )
        self._f = float(self.gains.slip_gain)
        self._beta = float(self.gains.current_gain)
        self._gamma2 = float(self.gains.lyapunov_weight)
        self._cross = 0.0 if self.gains.thesis_form else 1.0
        self.observer_settings = observer if observer is not None else ObserverSettings()
        self.observer: FrictionStateObserver | None = (
            FrictionStateObserver(
                params,
                observer_model if observer_model is not None else friction_map,
                self.observer_settings,
            )
            if self.observer_settings.enabled
            else None
        )

    @classmethod
    def from_parameters(
        cls,
        params: BenchParameters,
        friction_map: FrictionModel,
        *,
        slip_gain: float = 50.0,
        current_gain: float = 500.0,
        lyapunov_weight: float = 1.0,
        roller_speed_gain: float = 0.0,
        thesis_form: bool = False,
        voltage_limit: float | None = None,
    ) -> BacksteppingController:
        """Build with validated gains (raises :class:`~tirebench_control.gains.GainError`)."""
        gains = BacksteppingGains(
            slip_gain=slip_gain,
            current_gain=current_gain,
            lyapunov_weight=lyapunov_weight,
            roller_speed_gain=roller_speed_gain,
            thesis_form=thesis_form,
            voltage_limit=voltage_limit,
        )
        return cls(params, friction_map, gains)

    def reset(self, start_mode: str = "steady") -> None:
        """Start of a run: clears the k_ω root finder's warm start and the observer.

        ``start_mode`` (``steady`` | ``cold``, docs/model.md §4) sets the observer's
        start state (§5.1): the steady state for the first measurement, or 0.
        """
        self.slip_reference.reset()
        if self.observer is not None:
            self.observer.reset(start_mode)
        else:
            check_start_mode(start_mode)

    def take_over(self, running: Controller) -> None:
        """A change of gains mid-run: only the observer's ẑ, the running estimate, carries over
        (when both laws have an observer); the root finder's warm start changes no result
        beyond its tolerance, so the new law starts it fresh."""
        if (
            isinstance(running, BacksteppingController)
            and running.observer is not None
            and self.observer is not None
        ):
            self.observer = running.observer

    def describe(self) -> str:
        """``backstepping (gains...)``, and the observer's kind, model and gains if it has one."""
        settings = self.observer_settings
        if self.observer is None or not settings.enabled:
            return describe_gains(self.kind, self.gains)
        return describe_gains(
            self.kind,
            self.gains,
            f"; observer {settings.kind} ({self.observer.model_label}"
            + (
                f", L_o={settings.injection_gain:g}, tau={settings.innovation_time_constant:g} s"
                if settings.kind == "injection"
                else ""
            )
            + ")",
        )

    def compute(self, measurement: Measurement, reference: ReferencePoint) -> ControlOutput:
        """The voltage command for one measurement and one reference sample."""
        output, _ = self.evaluate(measurement, reference)
        return output

    def evaluate(
        self, measurement: Measurement, reference: ReferencePoint, *, advance: bool = True
    ) -> tuple[ControlOutput, BacksteppingTerms]:
        """:meth:`compute`, also returning the law's intermediate terms.

        ``advance=False`` evaluates the law at the observer's current state
        without integrating it (a probe: nothing is changed).
        """
        # Callers outside the typed code (tests, the node) may pass a message or samples.
        reference = reference_point(reference)
        dyn = self.dynamics
        w1 = measurement.tire_speed
        w2 = measurement.roller_speed
        i = measurement.current
        f = self._f

        s = slip_velocity(w1, w2, dyn.tire_radius, dyn.roller_radius)
        rates = self._model_rates(s, measurement, advance)
        ref = self.slip_reference.evaluate(
            reference, w2, rates.roller_acceleration, rates.roller_jerk
        )
        slip_error = s - ref.slip_velocity

        c3 = dyn.friction_gain
        c7 = dyn.current_gain
        numerator = (
            -c3 * rates.mu_hat
            - dyn.roller_radius * rates.load
            + dyn.tire_damping_gain * w1
            - ref.slip_velocity_rate
            + f * slip_error
        )
        i_star = numerator / c7
        i_star_dot = (
            -c3 * rates.mu_hat_rate
            - dyn.roller_radius * rates.load_slope * rates.roller_acceleration
            + dyn.tire_damping_gain * rates.tire_acceleration
            - ref.slip_velocity_acceleration
            + f * (rates.slip_rate - ref.slip_velocity_rate)
        ) / c7
        current_error = i - i_star

        voltage = (
            dyn.armature_inductance
            * (
                i_star_dot
                - self._beta * current_error
                + self._cross * self._gamma2 * c7 * slip_error
            )
            + dyn.armature_resistance * i
            + dyn.back_emf_constant * w1
        )
        applied, saturated = dyn.saturate(voltage, self.voltage_limit)
        estimate = rates.estimate
        output = ControlOutput(
            voltage=applied,
            voltage_unsaturated=voltage,
            saturated=saturated,
            roller_speed_error=w2 - reference.roller_speed,
            slip_velocity_error=slip_error,
            slip_reference=ref.slip_velocity,
            current_reference=i_star,
            current_error=current_error,
            current_reference_rate=i_star_dot,
            lyapunov=0.5 * self._gamma2 * slip_error * slip_error
            + 0.5 * current_error * current_error,
            estimated_friction=rates.mu_hat,
            friction_state_estimate=math.nan if estimate is None else estimate.state,
            friction_innovation=math.nan if estimate is None else estimate.innovation,
        )
        terms = BacksteppingTerms(
            slip_velocity=s,
            estimated_friction=rates.mu_hat,
            model_slip_rate=rates.slip_rate,
            model_roller_acceleration=rates.roller_acceleration,
            current_reference_rate=i_star_dot,
            slip_reference=ref,
            observer=estimate,
        )
        return output, terms

    def _model_rates(self, s: float, measurement: Measurement, advance: bool) -> _ModelRates:
        """μ̂ (the observer's, advanced to this measurement unless ``advance`` is False, or the
        map's) and the model's rates at the measured state with it."""
        dyn = self.dynamics
        w1 = measurement.tire_speed
        w2 = measurement.roller_speed
        estimate = None
        if self.observer is not None:
            estimate = self.observer.update(s, w1, w2, measurement.time, advance=advance)
            mu_hat = estimate.friction
        else:
            mu_hat, mu_s, mu_w, _, _, _ = self._map(s, w2)

        load, d_load, _ = dyn.load_per_inertia(w2)
        w2_dot = -dyn.roller_friction_gain * mu_hat - load
        w1_dot = (
            dyn.torque_constant * measurement.current
            - dyn.tire_viscous_friction * w1
            + mu_hat * dyn.normal_load * dyn.tire_radius
        ) / dyn.tire_axis_inertia
        s_dot = dyn.roller_radius * w2_dot - dyn.tire_radius * w1_dot
        if estimate is not None:
            mu_hat_dot = (
                estimate.rate_constant
                + estimate.rate_slip * s_dot
                + estimate.rate_tire_speed * w1_dot
            )
        else:
            mu_hat_dot = mu_s * s_dot + mu_w * w2_dot
        w2_ddot = -dyn.roller_friction_gain * mu_hat_dot - d_load * w2_dot
        return _ModelRates(
            mu_hat, mu_hat_dot, load, d_load, w1_dot, w2_dot, s_dot, w2_ddot, estimate
        )

    def lyapunov_rate(self, slip_error: float, current_error: float) -> float:
        """The design value of dW/dt = −γ2·f·s̃² − β·z̃² (docs/model.md §5) [A²/s]."""
        return (
            -self._gamma2 * self._f * slip_error * slip_error
            - self._beta * current_error * current_error
        )


def build_backstepping(
    params: BenchParameters,
    friction_map: FrictionModel,
    gains: GainsRecord,
    observer: ObserverSettings | None,
    observer_model: FrictionModel | None,
) -> BacksteppingController:
    """The registry's builder of the ``backstepping`` and ``thesis_form`` kinds.

    Raises:
        GainError: ``gains`` is not a :class:`~tirebench_control.gains.BacksteppingGains`.
    """
    if not isinstance(gains, BacksteppingGains):
        raise GainError([f"the backstepping law takes BacksteppingGains, got {gains!r}"])
    return BacksteppingController(params, friction_map, gains, observer, observer_model)
