"""Errors raised by the trajectory generator (docs/model.md §4).

Every error says what is wrong, where (time, limit, parameter) and what is
allowed, so that a user can act on it without reading the source.  A maneuver
that breaks a limit raises :class:`.feasibility.InfeasibleManeuverError`, which
carries the feasibility report.
"""

from __future__ import annotations


class TrajectoryError(ValueError):
    """A maneuver cannot be turned into references."""


class DegenerateInversionError(TrajectoryError):
    """The controller's steady-state map has no stable branch to invert.

    docs/model.md §4 **[fix]** to (4.18): with the thesis's lumped LuGre model the
    steady-state map jumps at s = 0 from −μ_s to +μ_s, so every demand
    |μ_d| < μ_s is met by s_d = 0 and the slip reference carries no
    information; the generator refuses instead of producing numbers.
    """


class UnreachableFrictionError(TrajectoryError):
    """A friction demand lies beyond the peak of the steady-state map."""
