"""Scalar access to a friction model's steady-state map and partials.

The controller evaluates μ̂_ss and its partials at one point per control
period.  ``FrictionModel.steady_map_partials`` is vectorised (numpy arrays in
and out), which on a single point costs hundreds of µs of numpy call overhead.
A model may offer a plain-float path, ``steady_map_partials_scalar(s, ω2)``
returning a :class:`~tirebench_model.friction.base.MapPartials` of floats (or
a 6-tuple in the same order); it is then used, otherwise the vectorised
method is called and its 0-d results converted.
"""

from __future__ import annotations

from collections.abc import Callable

from tirebench_model.friction.base import FrictionModel, MapPartials

#: (μ, ∂μ/∂s, ∂μ/∂ω2, ∂²μ/∂s², ∂²μ/∂s∂ω2, ∂²μ/∂ω2²) as floats.
PartialsTuple = tuple[float, float, float, float, float, float]


def scalar_map_partials(friction_map: FrictionModel) -> Callable[[float, float], PartialsTuple]:
    """A function (s [m/s], ω2 [rad/s]) → the map and its partials as floats."""
    fast = getattr(friction_map, "steady_map_partials_scalar", None)
    vectorised = friction_map.steady_map_partials

    def convert(p: MapPartials | tuple[float, ...]) -> PartialsTuple:
        if isinstance(p, tuple):
            mu, d_s, d_w, d_ss, d_sw, d_ww = p
            return float(mu), float(d_s), float(d_w), float(d_ss), float(d_sw), float(d_ww)
        return (
            float(p.mu),
            float(p.d_slip),
            float(p.d_roller_speed),
            float(p.d_slip_slip),
            float(p.d_slip_roller_speed),
            float(p.d_roller_speed_roller_speed),
        )

    if callable(fast):
        return lambda s, w2: convert(fast(s, w2))
    return lambda s, w2: convert(vectorised(s, w2))


def scalar_map_value(friction_map: FrictionModel) -> Callable[[float, float], float]:
    """A function (s [m/s], ω2 [rad/s]) → μ_ss as a float (``steady_map_scalar`` when offered)."""
    fast = getattr(friction_map, "steady_map_scalar", None)
    if callable(fast):
        return lambda s, w2: float(fast(s, w2))
    vectorised = friction_map.steady_map
    return lambda s, w2: float(vectorised(s, w2))
