"""What every reference generator offers: samples at any time, on the step grid.

A generator (speed-commanded: :class:`~.inverse_model.InverseModelTrajectory`;
slip-commanded: :class:`~.slip_commanded.SlipCommandedTrajectory`) turns a
maneuver into the references of docs/model.md §4 at any array of times in
[0, duration].  The trajectory node and the offline closed loop call the same
functions, on the same *step grid* t_k = k·period, k = 0 … K, with
K = ⌊duration/period⌋ (so t_K is the last sample, the one the node marks
done).  Each t_k is computed as ``k * period`` — never by accumulating
period — so every caller lands on bit-identical times.

Evaluation is elementwise: a block of steps evaluated at once gives the same
numbers, bit for bit, as the same steps one at a time (the tests check it),
so a node may compute its lookahead in blocks.
"""

from __future__ import annotations

import abc
import math
from dataclasses import dataclass

import numpy as np
from numpy.typing import ArrayLike, NDArray

from tirebench_model.friction import registry as friction_registry
from tirebench_model.friction.base import FrictionModel
from tirebench_model.parameters import BenchParameters

from .errors import DegenerateInversionError, TrajectoryError, UnreachableFrictionError
from .reference_samples import ReferenceSamples

FloatArray = NDArray[np.float64]
BoolArray = NDArray[np.bool_]

#: Times this far outside [0, duration] [s] are rounding, clamped not refused.
TIME_TOLERANCE = 1e-9


@dataclass(frozen=True)
class TrajectoryEvaluation:
    """References plus what the feasibility check needs, without refusing anything.

    Attributes:
        samples: the references; the slip-dependent fields are NaN where the
            inversion has no answer (``reachable`` False).
        peak_friction: signed peak μ̂_ss at each sample's speed, in the
            direction of its friction demand.
        peak_slip_velocity: slip of that peak [m/s].
        reachable: the slip reference exists at this sample.
        degenerate: the map jumps at s = 0 here (no stable branch, §4).
        jump_height: |μ̂_ss(±ε)| at each sample (≈ μ_s where degenerate).
        friction_limit_applies: True for speed-commanded maneuvers, where μ_d
            beyond the peak is infeasible; False for slip-commanded ones, where
            the slip is commanded and the unstable branch is a legitimate target.
    """

    samples: ReferenceSamples
    peak_friction: FloatArray
    peak_slip_velocity: FloatArray
    reachable: BoolArray
    degenerate: BoolArray
    jump_height: FloatArray
    friction_limit_applies: bool


class ReferenceTrajectory(abc.ABC):
    """A maneuver bound to a bench and the controller's friction map."""

    #: "speed" (v_d commanded, model inverted) or "slip" (s_d/λ_d commanded).
    command: str

    def __init__(
        self, name: str, duration: float, params: BenchParameters, friction_map: FrictionModel
    ) -> None:
        if not (math.isfinite(duration) and duration > 0.0):
            raise TrajectoryError(f"maneuver {name!r}: duration must be > 0 s, got {duration!r}")
        self.name = name
        self.duration = float(duration)
        self.params = params
        self.friction_map = friction_map

    # -- to be provided ------------------------------------------------------

    @abc.abstractmethod
    def _evaluate(self, time: FloatArray) -> TrajectoryEvaluation:
        """References at ``time`` (1-D, inside [0, duration])."""

    @abc.abstractmethod
    def describe(self) -> str:
        """One line: what is commanded, with numbers and units."""

    def slip_sign_indicator(self, time: FloatArray) -> FloatArray:
        """A cheap, continuous function of time with the sign of s_d (for locating its zeros).

        Default: s_d itself.  The inverse model overrides it with μ_d, which
        needs no inversion (on the stable branch sgn(s_d) = sgn(μ_d)).
        """
        return self.evaluate(time).samples.slip_velocity

    # -- shared --------------------------------------------------------------

    def _times(self, time: ArrayLike) -> FloatArray:
        t = np.atleast_1d(np.asarray(time, dtype=float)).ravel()
        if not np.all(np.isfinite(t)):
            raise TrajectoryError(f"maneuver {self.name!r}: times must be finite")
        if t.size and (t.min() < -TIME_TOLERANCE or t.max() > self.duration + TIME_TOLERANCE):
            raise TrajectoryError(
                f"maneuver {self.name!r} is defined for t in [0, {self.duration:g}] s; "
                f"asked for t in [{t.min():g}, {t.max():g}] s"
            )
        clipped: FloatArray = np.clip(t, 0.0, self.duration)  # numpy: untyped
        return clipped

    def evaluate(self, time: ArrayLike) -> TrajectoryEvaluation:
        """References and inversion diagnostics at ``time`` [s]; never refuses a
        reachable-or-not sample (the feasibility check's entry point)."""
        return self._evaluate(self._times(time))

    def sample(self, time: ArrayLike) -> ReferenceSamples:
        """References at ``time`` [s] (any 1-D array in [0, duration]).

        Raises:
            DegenerateInversionError: the map has no stable branch (lumped LuGre).
            UnreachableFrictionError: μ_d lies beyond the map's peak somewhere.
        """
        evaluation = self.evaluate(time)
        if np.any(evaluation.degenerate):
            raise DegenerateInversionError(degenerate_explanation(self.friction_map, evaluation))
        if not np.all(evaluation.reachable):
            k = int(np.flatnonzero(~evaluation.reachable)[0])
            s = evaluation.samples
            raise UnreachableFrictionError(
                f"maneuver {self.name!r}: at t = {s.time[k]:.6g} s the friction demand μ_d = "
                f"{s.friction_coefficient[k]:.4g} is beyond the peak "
                f"{evaluation.peak_friction[k]:.4g} of "
                f"the {self.friction_map.name} map at v = {s.roller_surface_speed[k]:.4g} m/s; no "
                "slip "
                "on the stable branch delivers it (run the feasibility check for the full report)"
            )
        return evaluation.samples

    def step_count(self, period: float) -> int:
        """Number of samples on the step grid: K + 1, K = ⌊duration/period⌋."""
        if not (math.isfinite(period) and period > 0.0):
            raise TrajectoryError(f"control period must be > 0 s, got {period!r}")
        # The relative slack makes 10 s / 1 ms give K = 10000, not 9999.
        return int(math.floor(self.duration / period * (1.0 + 1e-12))) + 1

    def step_times(
        self, period: float, first_step: int = 0, count: int | None = None
    ) -> FloatArray:
        """t_k = k·period for k = first_step … first_step + count − 1 (default: to K)."""
        total = self.step_count(period)
        if count is None:
            count = total - first_step
        if first_step < 0 or count < 0 or first_step + count > total:
            raise TrajectoryError(
                f"maneuver {self.name!r} has steps 0…{total - 1} at period {period:g} s; "
                f"asked for {count} steps from {first_step}"
            )
        return np.arange(first_step, first_step + count, dtype=float) * period

    def sample_steps(
        self, period: float, first_step: int = 0, count: int | None = None
    ) -> ReferenceSamples:
        """References on the step grid (a block; equal to one-by-one evaluation)."""
        return self.sample(self.step_times(period, first_step, count))

    def sample_step(self, step: int, period: float) -> ReferenceSamples:
        """The one reference sample of step ``step`` (t = step·period)."""
        return self.sample_steps(period, step, 1)


def degenerate_explanation(friction_map: FrictionModel, evaluation: TrajectoryEvaluation) -> str:
    """The plain-words reason the lumped map cannot be inverted (docs/model.md §4)."""
    k = int(np.flatnonzero(evaluation.degenerate)[0])
    height = float(evaluation.jump_height[k])
    return (
        f"the steady-state map of the '{friction_map.name}' friction model jumps at s = 0 from "
        f"−{height:.4g} to +{height:.4g} (a Coulomb-like step: μ_ss = sgn(s)·g(s) + σ2·s). "
        f"Every friction demand |μ_d| < {height:.4g} is then met by s_d = 0 and larger ones by no "
        "slip at all, so the slip reference s_d (thesis (4.18)) carries no information and the "
        "inversion is degenerate. Use a map that rises continuously from μ = 0 at s = 0 — "
        f"{friction_registry.listing(friction_registry.continuous_map_models())} — as the "
        "controller's friction map."
    )
