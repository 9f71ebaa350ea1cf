"""Controller maps fitted to the plant's steady state (issue 5, model mismatch).

The controller's friction map μ̂ need not be the plant's model.  The mismatch
case of issue 5: the plant is ``lugre_distributed`` and the controller uses a
Burckhardt (thesis (1.1)) or Magic Formula map fitted by least squares to the
plant's steady-state map μ_ss over |λ| ≤ 0.3 and roller surface speeds
2–10 m/s.

The fit grid is uniform in the signed slip ratio λ (docs/model.md §1) and the
surface speed v = R2·ω2.  λ is turned into the slip velocity through its
definition: braking (λ > 0) λ = s/v, so s = λ·v; traction (λ < 0)
λ = s/(R1·ω1) = s/(v − s), so s = λ·v/(1 + λ).  The residual is
μ̂_ss(s, ω2) − μ_ss(s, ω2) at every grid point, minimised with
``scipy.optimize.least_squares`` (trust-region reflective, within the
parameter ranges the friction parameter records accept).
"""

from __future__ import annotations

import dataclasses
from dataclasses import dataclass

import numpy as np
from numpy.typing import NDArray
from scipy.optimize import least_squares

from tirebench_model.friction import make_friction_model
from tirebench_model.friction import registry as friction_registry
from tirebench_model.friction.base import FrictionModel
from tirebench_model.parameters import BenchParameters, FrictionParameters

FloatArray = NDArray[np.float64]

#: Families a map can be fitted with: those whose registration gives a ``map_fit``
#: (start and bounds, :mod:`tirebench_model.friction.registry`); each has one model.
FIT_FAMILIES = friction_registry.map_fit_families()


@dataclass(frozen=True)
class FitGrid:
    """Where the fit compares the maps.

    Attributes:
        slip_ratio_limit: fit over |λ| ≤ this [-].
        speed_range: (v_min, v_max) roller surface speeds [m/s].
        slip_ratio_points: λ samples (both signs, λ = 0 excluded).
        speed_points: speed samples.
    """

    slip_ratio_limit: float = 0.3
    speed_range: tuple[float, float] = (2.0, 10.0)
    slip_ratio_points: int = 61
    speed_points: int = 9

    def points(self, roller_radius: float) -> tuple[FloatArray, FloatArray, FloatArray]:
        """(λ, s [m/s], ω2 [rad/s]) of the grid, flattened."""
        lam = np.linspace(-self.slip_ratio_limit, self.slip_ratio_limit, self.slip_ratio_points)
        lam = lam[lam != 0.0]
        speed = np.linspace(*self.speed_range, self.speed_points)
        lam_grid, v_grid = np.meshgrid(lam, speed)
        lam_flat, v_flat = lam_grid.ravel(), v_grid.ravel()
        slip = np.where(lam_flat > 0.0, lam_flat * v_flat, lam_flat * v_flat / (1.0 + lam_flat))
        return lam_flat, slip, v_flat / roller_radius


@dataclass(frozen=True)
class MapFit:
    """A fitted controller map and how well it matches.

    Attributes:
        family: ``"burckhardt"`` or ``"magic_formula"``.
        friction: the fitted parameters, ready for ``make_friction_model``.
        model: the fitted map bound to the bench.
        rms_error: RMS of μ̂_ss − μ_ss over the grid [-].
        max_error: largest |μ̂_ss − μ_ss| over the grid [-].
        grid: the fit grid.
    """

    family: str
    friction: FrictionParameters
    model: FrictionModel
    rms_error: float
    max_error: float
    grid: FitGrid

    def describe(self) -> str:
        values = ", ".join(
            f"{k} = {v:.5g}" for k, v in dataclasses.asdict(self.friction.values).items()
        )
        return (
            f"{self.family} fitted to the plant's steady state over |λ| ≤ "
            f"{self.grid.slip_ratio_limit:g}, "
            f"v = {self.grid.speed_range[0]:g}–{self.grid.speed_range[1]:g} m/s: {values}; "
            f"RMS error {self.rms_error:.3g}, max {self.max_error:.3g}"
        )


def _friction_parameters(family: str, x: FloatArray) -> FrictionParameters:
    """The family's record with its fields, in declaration order, set from ``x``."""
    registered = next(f for f in friction_registry.families() if f.name == family)
    (model,) = registered.models
    values = dict(zip(registered.field_names, x, strict=True))
    return FrictionParameters(model=model, preset="", values=registered.record(**values))


def _start_and_bounds(family: str) -> tuple[list[float], tuple[list[float], list[float]]]:
    """Initial guess and bounds of the fit (the family's registration; docs/model.md §7 presets)."""
    setup = next(f for f in friction_registry.families() if f.name == family).map_fit
    assert setup is not None
    return list(setup.start), (list(setup.lower), list(setup.upper))


def fit_steady_map(
    params: BenchParameters,
    family: str,
    plant_map: FrictionModel | None = None,
    grid: FitGrid | None = None,
) -> MapFit:
    """Fit a ``family`` map to ``plant_map``'s steady state (default: the plant model of
    ``params``).

    Raises:
        ValueError: unknown family.
        RuntimeError: the optimiser did not converge.
    """
    if family not in FIT_FAMILIES:
        raise ValueError(f"fit family must be one of {FIT_FAMILIES}, got {family!r}")
    grid = grid or FitGrid()
    target_model = plant_map if plant_map is not None else make_friction_model(params)
    _, slip, roller_speed = grid.points(params.roller_radius)
    target = np.asarray(target_model.steady_map(slip, roller_speed), dtype=float)

    def residual(x: FloatArray) -> FloatArray:
        model = make_friction_model(params, _friction_parameters(family, x))
        misfit: FloatArray = np.asarray(model.steady_map(slip, roller_speed), dtype=float) - target
        return misfit

    start_values, (low, high) = _start_and_bounds(family)
    start = np.clip(start_values, low, high)
    result = least_squares(residual, start, bounds=(low, high), x_scale="jac", max_nfev=5000)
    if not result.success:
        raise RuntimeError(f"{family} fit did not converge: {result.message}")
    friction = _friction_parameters(family, result.x)
    error = residual(result.x)
    return MapFit(
        family=family,
        friction=friction,
        model=make_friction_model(params, friction),
        rms_error=float(np.sqrt(np.mean(error * error))),
        max_error=float(np.max(np.abs(error))),
        grid=grid,
    )
