"""The slip the backstepping law tracks: s_d, or the ω2-feedback reference s_ref.

docs/model.md §5 (extension, not in the thesis): roller-speed error is fed back by
moving the slip reference.  s_ref is the root, on the stable branch, of

    μ̂_ss(s_ref, ω2d) = μ_ref,   μ_ref = μ_d + κ·ω̃2,   κ = k_ω·I2/(F_n·R2)

evaluated at ω2d so that k_ω = 0 gives s_ref = s_d exactly (and the
reference's own s_d, ṡ_d, s̈_d are then passed through untouched: the thesis
controller).  Its derivatives follow from the implicit function theorem,
with dω̃2/dt and d²ω̃2/dt² predicted by the model at the measured state and
μ̂ (never from differenced measurements):

    μ̇_ref = μ̇_d + κ·(dω2/dt − ω̇2d)
    μ̈_ref = μ̈_d + κ·(d²ω2/dt² − ω̈2d)
    μ̈_d   = −(I2·ω⃛2d + T''·ω̇2d² + T'·ω̈2d)/(F_n·R2)      (d²/dt² of (4.17))
    d²ω2/dt² = −(F_n·R2/I2)·(∂μ̂/∂s·ds/dt + ∂μ̂/∂ω2·dω2/dt) − ℓ'(ω2)·dω2/dt
    ṡ_ref = (μ̇_ref − ∂μ̂/∂ω2·ω̇2d) / ∂μ̂/∂s
    s̈_ref = (μ̈_ref − ∂²μ̂/∂s²·ṡ_ref² − 2·∂²μ̂/∂s∂ω2·ṡ_ref·ω̇2d
             − ∂²μ̂/∂ω2²·ω̇2d² − ∂μ̂/∂ω2·ω̈2d) / ∂μ̂/∂s

all partials at (s_ref, ω2d).  Because these are exact total derivatives of
s_ref along the model's flow, the Lyapunov identity of §5 still holds with
s̃ = s − s_ref when the plant's μ equals μ̂.  Linearised about the reference,
ω̃2 then decays at ≈ k_ω + ℓ'(ω2) + (F_n·R2/I2)·∂μ̂/∂ω2 (docs/model.md §5).

When μ_ref lies beyond the peak of μ̂_ss at ω2d there is no root: s_ref is
held at the peak slip with zero derivatives and the sample is flagged
(``at_peak``); the Lyapunov identity does not hold on such samples.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

from tirebench_control.map_access import PartialsTuple, scalar_map_partials
from tirebench_control.signals import ReferencePoint
from tirebench_control.slip_dynamics import SlipDynamics
from tirebench_model.friction.base import FrictionModel
from tirebench_model.friction.inversion import stable_branch_slip

#: Newton steps of the fast path; a warm start from s_d converges in 2–4.
_FAST_NEWTON_ITERATIONS = 8
#: Roller-speed grid of the memoised peaks bounding the fast path [rad/s].
_PEAK_GRID = 0.1
#: Fraction of the neighbouring peaks' smaller slip the fast path may reach.
_PEAK_MARGIN = 0.9
#: Root accepted when |μ̂_ss(s) − μ_ref| is below this.
_FRICTION_TOLERANCE = 1e-13


@dataclass(frozen=True)
class SlipReference:
    """The slip reference and its first two time derivatives.

    Attributes:
        slip_velocity: s_ref [m/s].
        slip_velocity_rate: ṡ_ref [m/s²].
        slip_velocity_acceleration: s̈_ref [m/s³].
        friction_coefficient: μ_ref, the friction it asks for [-].
        at_peak: μ_ref was beyond the map's peak; s_ref held at the peak.
    """

    slip_velocity: float
    slip_velocity_rate: float
    slip_velocity_acceleration: float
    friction_coefficient: float
    at_peak: bool = False


class ModifiedSlipReference:
    """s_ref of docs/model.md §5 for a given k_ω, on the controller's map μ̂."""

    def __init__(
        self, dynamics: SlipDynamics, friction_map: FrictionModel, roller_speed_gain: float
    ) -> None:
        if not (math.isfinite(roller_speed_gain) and roller_speed_gain >= 0.0):
            raise ValueError(
                "roller_speed_gain (k_ω) must be a finite number >= 0 1/s, got "
                f"{roller_speed_gain!r}"
            )
        self.dynamics = dynamics
        self.friction_map = friction_map
        self._map = scalar_map_partials(friction_map)
        self._peak_nodes: dict[tuple[int, int], float] = {}
        self._previous_root: float | None = None
        self.roller_speed_gain = float(roller_speed_gain)
        self.friction_per_roller_speed = (
            self.roller_speed_gain
            * dynamics.roller_inertia
            / (dynamics.normal_load * dynamics.roller_radius)
        )

    def reset(self) -> None:
        """Forget the warm start (the previous root); call at the start of a run."""
        self._previous_root = None

    def evaluate(
        self,
        reference: ReferencePoint,
        roller_speed: float,
        roller_acceleration: float,
        roller_jerk: float,
    ) -> SlipReference:
        """s_ref, ṡ_ref, s̈_ref for the measured ω2 and the model's dω2/dt, d²ω2/dt².

        Args:
            reference: the reference sample (s_d, μ_d, ω2d and derivatives).
            roller_speed: measured ω2 [rad/s].
            roller_acceleration: model dω2/dt at the measured state and μ̂ [rad/s²].
            roller_jerk: model d²ω2/dt² at the measured state and μ̂ [rad/s³].
        """
        if self.roller_speed_gain == 0.0:
            return SlipReference(
                reference.slip_velocity,
                reference.slip_velocity_rate,
                reference.slip_velocity_acceleration,
                reference.friction_coefficient,
            )
        dyn = self.dynamics
        kappa = self.friction_per_roller_speed
        w2d = reference.roller_speed
        w2d_dot = reference.roller_acceleration
        w2d_ddot = reference.roller_surface_jerk / dyn.roller_radius
        w2d_dddot = reference.roller_surface_snap / dyn.roller_radius

        _, d_load, d2_load = dyn.load_per_inertia(w2d)
        # μ̈_d from (4.17) differentiated twice; ℓ' = T'/I2, so I2·ℓ' = T'.
        mu_d_ddot = (
            -dyn.roller_inertia
            * (w2d_dddot + d2_load * w2d_dot * w2d_dot + d_load * w2d_ddot)
            / (dyn.normal_load * dyn.roller_radius)
        )
        mu_ref = reference.friction_coefficient + kappa * (roller_speed - w2d)
        mu_ref_dot = reference.friction_coefficient_rate + kappa * (roller_acceleration - w2d_dot)
        mu_ref_ddot = mu_d_ddot + kappa * (roller_jerk - w2d_ddot)

        guess = reference.slip_velocity if self._previous_root is None else self._previous_root
        slip, at_peak, partials = self._solve(mu_ref, w2d, guess)
        self._previous_root = None if at_peak else slip
        if at_peak:
            return SlipReference(slip, 0.0, 0.0, mu_ref, at_peak=True)
        _, d_s, d_w, d_ss, d_sw, d_ww = partials
        slip_rate = (mu_ref_dot - d_w * w2d_dot) / d_s
        slip_acc = (
            mu_ref_ddot
            - d_ss * slip_rate * slip_rate
            - 2.0 * d_sw * slip_rate * w2d_dot
            - d_ww * w2d_dot * w2d_dot
            - d_w * w2d_ddot
        ) / d_s
        return SlipReference(slip, slip_rate, slip_acc, mu_ref)

    def _solve(
        self, mu_target: float, roller_speed: float, guess: float
    ) -> tuple[float, bool, PartialsTuple]:
        """Root of μ̂_ss(s, ω2) = μ_target on the stable branch: (s, beyond_peak, partials at s).

        Fast path: Newton from the warm start (the previous call's root, else
        s_d).  The warm start only changes where Newton begins, not the root it
        converges to (within the 1e-13 tolerance on μ).  Its root is accepted only
        if every iterate had a positive slope (the stable branch is where
        μ̂_ss rises with s, in both directions) and stayed inside a
        conservative bound of the stable branch: 90 % of the smaller peak
        slip of the two neighbouring nodes of a 0.1 rad/s grid of exact,
        memoised peaks.  (Far beyond the peak the σ2·s term makes the map
        rise again; Newton could converge there.)  Otherwise the bracketed
        root finder on [0, s_peak] of the friction package
        (:func:`tirebench_model.friction.inversion.stable_branch_slip`, the
        same stable-branch rule as the trajectory's inversion) decides,
        including whether μ_target is beyond the peak.
        """
        evaluate = self._map
        if mu_target == 0.0:
            return 0.0, False, evaluate(0.0, roller_speed)
        direction = 1 if mu_target > 0.0 else -1
        bound = self._stable_bound(roller_speed, direction)
        s = guess
        for _ in range(_FAST_NEWTON_ITERATIONS):
            if not abs(s) <= bound:
                break
            partials = evaluate(s, roller_speed)
            mu, slope = partials[0], partials[1]
            if not (slope > 0.0 and math.isfinite(mu)):
                break
            residual = mu - mu_target
            if abs(residual) <= _FRICTION_TOLERANCE:
                return s, False, partials
            s = s - residual / slope
        inversion = stable_branch_slip(self.friction_map, mu_target, roller_speed)
        if not inversion.feasible:
            s_peak = float(inversion.peak.slip_velocity)
            return s_peak, True, evaluate(s_peak, roller_speed)
        s = float(inversion.slip_velocity)
        return s, False, evaluate(s, roller_speed)

    def _stable_bound(self, roller_speed: float, direction: int) -> float:
        """Conservative |s| bound of the stable branch at ω2 (see :meth:`_solve`)."""
        node = math.floor(roller_speed / _PEAK_GRID)
        return _PEAK_MARGIN * min(
            self._peak_node(node, direction), self._peak_node(node + 1, direction)
        )

    def _peak_node(self, node: int, direction: int) -> float:
        key = (node, direction)
        bound = self._peak_nodes.get(key)
        if bound is None:
            bound = abs(float(self.friction_map.peak(node * _PEAK_GRID, direction).slip_velocity))
            self._peak_nodes[key] = bound
        return bound
