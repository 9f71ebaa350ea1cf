"""The bench state a run starts from (docs/model.md §4, "The run starts from steady rolling").

``steady`` (default): on the reference's initial state — ω2 = ω2d(0),
    ω1 = ω1d(0), i = i_ad(0) — with the friction state at its steady state
    for (s_d(0), ω1d(0)).  The friction state is left ``None``, which
    :meth:`tirebench_model.simulator.BenchSimulator.reset`,
    :func:`tirebench_model.simulation.simulate` and the plant's reset service
    (``friction_at_steady_state``) read as "the plant's own friction model at
    steady state for the initial (s, ω1)": the plant's model, not the
    controller's map, defines it.
``cold``: i = 0 and z = 0 (the friction state zero), speeds as in steady.
    The first instant then carries the impulsive friction transient
    μ(0) = (σ1 + σ2)·s_d(0) (z = 0 so μ = σ1·dz/dt + σ2·s with dz/dt = s) —
    ≈ −1.2 at 8 m/s on ``bench``, beyond μ_s — which dominates every
    peak-error metric of the run.

``speed_offset`` [m/s] shifts the initial roller surface speed away from
v_d(0): ω2 = (v_d(0) + Δv)/R2.  By default the tire is shifted with it
(ω1 = ω1d(0) + Δv/R1), so the initial slip is still s_d(0) and only the
roller-speed error ω̃2(0) = Δv/R2 is imposed — the error the controller does
not feed back (§5).  With ``tire_follows_offset=False`` the tire starts on
ω1d(0) and the offset also appears as a slip error s̃(0) = Δv.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Protocol

import numpy as np
from numpy.typing import NDArray

from tirebench_model.friction import make_friction_model
from tirebench_model.kinematics import slip_velocity
from tirebench_model.parameters import BenchParameters
from tirebench_model.simulation import InitialState

from .reference_samples import ReferenceSamples
from .reference_trajectory import ReferenceTrajectory

FloatArray = NDArray[np.float64]

START_MODES = ("steady", "cold")


class BindsToBench(Protocol):
    """A maneuver definition (:class:`~.maneuver_presets.Maneuver`): bound to a bench, a
    trajectory."""

    def trajectory(self, params: BenchParameters) -> ReferenceTrajectory: ...


@dataclass(frozen=True)
class StartCondition:
    """How a run starts relative to the reference (module docstring).

    Attributes:
        mode: ``"steady"`` or ``"cold"``.
        speed_offset: Δv, initial roller surface speed minus v_d(0) [m/s].
        tire_follows_offset: shift the tire by Δv too (keeps s(0) = s_d(0)).
    """

    mode: str = "steady"
    speed_offset: float = 0.0
    tire_follows_offset: bool = True

    def __post_init__(self) -> None:
        if self.mode not in START_MODES:
            raise ValueError(
                f"start mode must be one of {', '.join(START_MODES)}, got {self.mode!r}"
            )
        if not math.isfinite(self.speed_offset):
            raise ValueError(
                f"speed_offset must be a finite number of m/s, got {self.speed_offset!r}"
            )


@dataclass(frozen=True)
class BenchStart:
    """The plant's initial state; duck-types :class:`tirebench_model.simulation.InitialState`.

    Attributes:
        current: i(0) [A].
        tire_speed: ω1(0) [rad/s].
        roller_speed: ω2(0) [rad/s].
        friction_state: None = the plant model's steady state for the initial
            (s, ω1); zeros for a cold start.
        slip_velocity: s(0) = R2·ω2(0) − R1·ω1(0) [m/s].
        mode: the start mode it was made for.
    """

    current: float
    tire_speed: float
    roller_speed: float
    friction_state: FloatArray | None
    slip_velocity: float
    mode: str

    @property
    def friction_at_steady_state(self) -> bool:
        """True when the plant should put its friction state at steady state (the reset service's
        flag)."""
        return self.friction_state is None

    def as_initial_state(self) -> InitialState:
        """The plant library's own record, for :func:`tirebench_model.simulation.simulate`."""
        return InitialState(self.current, self.tire_speed, self.roller_speed, self.friction_state)


def initial_bench_state(
    source: ReferenceTrajectory | ReferenceSamples | BindsToBench,
    params: BenchParameters,
    start: StartCondition | None = None,
    *,
    cold: bool = False,
    speed_offset: float = 0.0,
    friction_state_size: int | None = None,
) -> BenchStart:
    """The plant's initial state for a run on a reference (module docstring).

    Args:
        source: a trajectory (sampled at t = 0), reference samples (sample 0),
            or a maneuver definition (:class:`~.maneuver_presets.Maneuver`,
            bound to ``params`` with the plant's own map).
        params: the bench.
        start: the start condition; if None, built from ``cold`` and ``speed_offset``.
        cold: shorthand for ``StartCondition(mode="cold")``.
        speed_offset: shorthand for ``StartCondition(speed_offset=...)`` [m/s].
        friction_state_size: length of the plant's friction state for a cold
            start (default: that of the plant's model of ``params``; give
            ``BenchSimulator.dynamics.state_size`` for another plant, e.g. 0
            for a stateless one).
    """
    if start is None:
        start = StartCondition(mode="cold" if cold else "steady", speed_offset=speed_offset)
    if isinstance(source, ReferenceSamples):
        reference = source
    else:
        trajectory = (
            source if isinstance(source, ReferenceTrajectory) else source.trajectory(params)
        )
        reference = trajectory.sample([0.0])
    if len(reference) == 0:
        raise ValueError("initial_bench_state: the reference has no samples")
    first = reference.row(0)
    offset = start.speed_offset
    roller_speed = first["roller_speed"] + offset / params.roller_radius
    tire_speed = first["tire_speed"] + (
        offset / params.tire_radius if start.tire_follows_offset else 0.0
    )
    slip = slip_velocity(tire_speed, roller_speed, params.tire_radius, params.roller_radius)
    if start.mode == "steady":
        return BenchStart(first["current"], tire_speed, roller_speed, None, slip, "steady")
    size = (
        make_friction_model(params).state_size
        if friction_state_size is None
        else int(friction_state_size)
    )
    if size < 0:
        raise ValueError(f"friction_state_size must be ≥ 0, got {friction_state_size!r}")
    return BenchStart(0.0, tire_speed, roller_speed, np.zeros(size), slip, "cold")
