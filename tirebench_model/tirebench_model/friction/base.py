"""The interface every friction model of docs/model.md §3 implements.

A friction model maps the motion of the contact (slip velocity ``s`` and tire
speed ``omega1``) to the friction coefficient ``mu``.  Dynamic models (LuGre
family) carry an internal state (bristle deflection ``z``, one value or one
per contact-patch cell) that the plant integrates; static maps (Burckhardt,
Magic Formula) have an empty state.

Every model also exposes its *steady-state map* ``mu_ss(s, omega2)``: the
friction coefficient once the internal state has settled, written in the
trajectory generator's and controller's coordinates, with the tire speed
eliminated through ``omega1 = (R2*omega2 - s)/R1`` (docs/model.md §3, last
paragraph).  Its analytic first partials feed the controller's di*/dt
(§5) and its second partials the trajectory's second slip derivative (§4).

Sign convention (docs/model.md §1–§2): ``s = R2*omega2 - R1*omega1``; ``s < 0`` in
traction, where ``mu < 0``.
"""

from __future__ import annotations

import abc
import dataclasses
from dataclasses import dataclass
from typing import TYPE_CHECKING, ClassVar, NamedTuple, Protocol, TypeAlias, cast

import numpy as np
from numpy.typing import ArrayLike, NDArray

from tirebench_params.ranges import Range

from .ops import Value

FloatArray = NDArray[np.float64]
#: A friction state on the plant's hot path: a plain float for one-value states (and the
#: 0.0 placeholder of static maps), an array otherwise (:meth:`FrictionModel.rates`).
FrictionState: TypeAlias = float | FloatArray


class FrictionRecord(Protocol):
    """A family's parameter record: a frozen dataclass with ``RANGES`` (validated when made)."""

    # The dataclass protocol of typeshed, with fields of any value type (object).
    __dataclass_fields__: ClassVar[dict[str, dataclasses.Field[object]]]
    #: field name → allowed interval with symbol and unit (docs/model.md §3, §7).
    RANGES: ClassVar[dict[str, Range]]


class StateStiffness(NamedTuple):
    """How fast a friction state moves at one (s, ω1): what a fixed integration step must resolve.

    Attributes:
        slip_damping: ∂μ/∂s at a fixed state [s/m], the instantaneous coupling of μ to
            the slip (σ1 + σ2 for the LuGre models of docs/model.md §3).
        relaxation: fastest decay rate of the state [1/s] (LuGre: σ0|s|/g(s), plus
            κ·R1|ω1| with the rolling term).
        transport: transit rate of the state through the contact-patch cells [1/s]
            (R1|ω1|/Δζ for ``lugre_distributed``, 0 for a lumped state).
    """

    slip_damping: float
    relaxation: float
    transport: float


@dataclass(frozen=True)
class MapPartials:
    """The steady-state map and its analytic partials at (s, omega2).

    Each field is a float for a single (s, ω2) (the shipped models' scalar path,
    :func:`.ops.scalar_pair`) and an array of the inputs' broadcast shape otherwise.

    Attributes:
        mu: μ_ss, friction coefficient [-].
        d_slip: ∂μ_ss/∂s [s/m].
        d_roller_speed: ∂μ_ss/∂ω2 [s/rad].
        d_slip_slip: ∂²μ_ss/∂s² [s²/m²].
        d_slip_roller_speed: ∂²μ_ss/∂s∂ω2 [s²/(m·rad)].
        d_roller_speed_roller_speed: ∂²μ_ss/∂ω2² [s²/rad²].
    """

    mu: Value
    d_slip: Value
    d_roller_speed: Value
    d_slip_slip: Value
    d_slip_roller_speed: Value
    d_roller_speed_roller_speed: Value


@dataclass(frozen=True)
class FrictionPeak:
    """The peak of |μ_ss| at one roller speed, in one slip direction (docs/model.md §4).

    Attributes:
        slip_velocity: s at the peak [m/s] (sign = direction searched).
        friction_coefficient: μ_ss at that slip [-] (signed).
        is_local_maximum: False when no local maximum lies inside the search
            range and the values are those at the search bound.
    """

    slip_velocity: float
    friction_coefficient: float
    is_local_maximum: bool


class FrictionModel(abc.ABC):
    """A friction model of docs/model.md §3 bound to the bench geometry (R1, R2)."""

    #: Registry name, e.g. ``"lugre_distributed"`` (:mod:`.registry`).
    name: str
    #: False when the steady-state map jumps at s = 0 (``lugre_lumped``): such a map
    #: cannot serve the slip inversion of docs/model.md §4 or a stateless plant.
    continuous_map: ClassVar[bool] = True
    #: R1, R2 [m] and the traction search bound λ_max [-] (docs/model.md §4), set by each model.
    tire_radius: float
    roller_radius: float
    slip_ratio_limit: float

    if TYPE_CHECKING:
        # The constructor every registered model has (friction.make_friction_model calls it
        # through the registry); declared for the type checker only, each model defines its own.
        def __init__(
            self,
            values: FrictionRecord,
            tire_radius: float,
            roller_radius: float,
            slip_ratio_limit: float = 0.95,
        ) -> None: ...

    @property
    @abc.abstractmethod
    def state_size(self) -> int:
        """Length of the internal state vector (0 for static maps)."""

    @abc.abstractmethod
    def steady_state(self, slip_velocity: float, tire_speed: float) -> FloatArray:
        """Internal state at equilibrium for constant (s [m/s], ω1 [rad/s])."""

    @abc.abstractmethod
    def state_derivative(
        self, state: FloatArray, slip_velocity: float, tire_speed: float
    ) -> FloatArray:
        """d(state)/dt for the current motion (empty array for static maps)."""

    def state_stiffness(self, slip_velocity: float, tire_speed: float) -> StateStiffness | None:
        """The rates of the internal state at (s [m/s], ω1 [rad/s]); None: the model tells none.

        The plant's fixed-step integrator sizes its sub-steps from them
        (:meth:`tirebench_model.dynamics.BenchDynamics.stiffness_rates`); a dynamic
        model that returns None is integrated at the rates of the rest of the bench.
        """
        return None

    @abc.abstractmethod
    def friction_coefficient(
        self, state: FloatArray, slip_velocity: float, tire_speed: float
    ) -> float:
        """μ for the given internal state and motion."""

    def rates(
        self, state: FrictionState, slip_velocity: float, tire_speed: float
    ) -> tuple[FrictionState, float]:
        """(d(state)/dt, μ) in one evaluation: the plant's hot path.

        The default composes :meth:`state_derivative` and
        :meth:`friction_coefficient`; the shipped models override it with one
        fused evaluation (one-value states may then be plain floats).
        """
        # A model that keeps this default gets its state as the plant's hot path carries it
        # (BenchDynamics.internal_friction_state), unchanged: the cast only tells mypy so.
        state = cast(FloatArray, state)
        return (
            self.state_derivative(state, slip_velocity, tire_speed),
            self.friction_coefficient(state, slip_velocity, tire_speed),
        )

    @abc.abstractmethod
    def steady_map(self, slip_velocity: ArrayLike, roller_speed: ArrayLike) -> FrictionState:
        """μ_ss(s [m/s], ω2 [rad/s]), vectorised (a float for a single (s, ω2) in the shipped
        models)."""

    @abc.abstractmethod
    def steady_map_partials(self, slip_velocity: ArrayLike, roller_speed: ArrayLike) -> MapPartials:
        """μ_ss and its analytic first and second partials, vectorised."""

    @abc.abstractmethod
    def peak(self, roller_speed: float, direction: int) -> FrictionPeak:
        """First local maximum of |μ_ss| from s = 0 in ``direction`` (±1).

        Searched up to the locked wheel (s = R2·ω2) in braking (direction +1)
        and up to |λ| = λ_max in traction (direction −1); docs/model.md §4.
        """
