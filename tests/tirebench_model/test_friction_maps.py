"""Steady-state friction maps μ_ss(s, ω2): values, analytic partials, peaks (docs/model.md §3,
§4).
"""

from __future__ import annotations

import dataclasses
import math

import numpy as np
import pytest
from scipy.integrate import quad

from tirebench_model.friction import make_friction_model
from tirebench_model.friction.base import FrictionModel
from tirebench_model.kinematics import slip_ratio
from tirebench_model.parameters import BenchParameters, load_friction_preset

R1, R2 = 0.12, 0.36

MODEL_CASES = [
    ("cdw1999", {"model": "lugre_lumped"}),
    ("cdw1999", {"model": "lugre_lumped_rolling"}),
    ("cdw2003", {"model": "lugre_lumped_rolling"}),
    ("cdw1999", {"model": "lugre_distributed"}),
    ("cdw2003", {"model": "lugre_distributed"}),
    ("cdw1999", {"model": "lugre_distributed", "load_distribution": "trapezoidal"}),
    (
        "cdw2003",
        {
            "model": "lugre_distributed",
            "load_distribution": "trapezoidal",
            "trapezoid_ramp_fraction": 0.5,
        },
    ),
    ("burckhardt_dry_asphalt", {}),
    ("burckhardt_snow", {}),
    ("burckhardt_dry_cobblestone", {}),
    ("magic_formula_dry", {}),
    ("magic_formula_wet", {}),
]
# : Slips as fractions of the roller surface speed: traction (< 0), small, braking (> 0, up to near
# lock).
SLIP_FRACTIONS = [-3.0, -0.5, -0.05, -1e-3, -1e-5, 1e-5, 1e-3, 0.05, 0.4, 0.95]


def _model(bench: BenchParameters, preset: str, overrides: dict) -> FrictionModel:
    return make_friction_model(bench, load_friction_preset(preset, **overrides))


def _derivative(f, x: float, h: float) -> float:  # noqa: ANN001 - scalar function
    """Central difference with one Richardson step (error O(h⁴))."""
    coarse = (f(x + h) - f(x - h)) / (2.0 * h)
    fine = (f(x + h / 2) - f(x - h / 2)) / h
    return (4.0 * fine - coarse) / 3.0


@pytest.mark.parametrize(("preset", "overrides"), MODEL_CASES)
@pytest.mark.parametrize("speed", [8.0, 2.0])
def test_partials_match_finite_differences(
    bench: BenchParameters, preset: str, overrides: dict, speed: float
) -> None:
    model = _model(bench, preset, overrides)
    w2 = speed / R2
    fractions = [f for f in SLIP_FRACTIONS if not (model.name == "lugre_lumped" and abs(f) < 1e-2)]
    for fraction in fractions:
        s = fraction * speed
        partials = model.steady_map_partials(s, w2)
        hs = 1e-3 * abs(s)  # stays on one side of s = 0 and of the max() kinks
        hw = 1e-4 * w2

        def check(analytic: float, numeric: float, what: str) -> None:
            assert analytic == pytest.approx(numeric, rel=2e-6, abs=2e-7 * (1.0 + abs(numeric))), (
                f"{model.name} {what} at s = {s:g}, ω2 = {w2:g}: analytic {analytic!r}, finite "  # noqa: B023 (called in this iteration)
                f"difference {numeric!r}"
            )

        check(float(partials.mu), float(model.steady_map(s, w2)), "μ")
        check(
            float(partials.d_slip),
            _derivative(lambda x: float(model.steady_map(x, w2)), s, hs),
            "∂μ/∂s",
        )
        check(
            float(partials.d_roller_speed),
            _derivative(lambda x: float(model.steady_map(s, x)), w2, hw),  # noqa: B023 (called in this iteration)
            "∂μ/∂ω2",
        )
        check(
            float(partials.d_slip_slip),
            _derivative(lambda x: float(model.steady_map_partials(x, w2).d_slip), s, hs),
            "∂²μ/∂s²",
        )
        check(
            float(partials.d_slip_roller_speed),
            _derivative(lambda x: float(model.steady_map_partials(s, x).d_slip), w2, hw),  # noqa: B023 (called in this iteration)
            "∂²μ/∂s∂ω2 (via ω2)",
        )
        check(
            float(partials.d_slip_roller_speed),
            _derivative(lambda x: float(model.steady_map_partials(x, w2).d_roller_speed), s, hs),
            "∂²μ/∂ω2∂s (via s)",
        )
        check(
            float(partials.d_roller_speed_roller_speed),
            _derivative(lambda x: float(model.steady_map_partials(s, x).d_roller_speed), w2, hw),  # noqa: B023 (called in this iteration)
            "∂²μ/∂ω2²",
        )


@pytest.mark.parametrize(
    ("preset", "overrides"), [c for c in MODEL_CASES if c[1].get("model") != "lugre_lumped"]
)
def test_first_partials_at_zero_slip_are_the_two_sided_limits(
    bench: BenchParameters, preset: str, overrides: dict
) -> None:
    model = _model(bench, preset, overrides)
    w2 = 8.0 / R2
    partials = model.steady_map_partials(0.0, w2)
    assert float(partials.mu) == 0.0
    slope = _derivative(lambda x: float(model.steady_map(x, w2)), 0.0, 1e-7)
    assert float(partials.d_slip) == pytest.approx(slope, rel=1e-6)
    assert float(partials.d_roller_speed) == pytest.approx(0.0, abs=1e-12)


def test_vectorised_and_scalar_maps_agree(bench: BenchParameters) -> None:
    slips = np.concatenate((-np.geomspace(1e-9, 20.0, 40), [0.0], np.geomspace(1e-9, 8.0, 40)))
    for preset, overrides in MODEL_CASES:
        model = _model(bench, preset, overrides)
        for w2 in (8.0 / R2, 2.0 / R2):
            vector = model.steady_map(slips, w2)
            assert vector.shape == slips.shape
            scalar = np.array([model.steady_map_scalar(s, w2) for s in slips])
            np.testing.assert_allclose(vector, scalar, rtol=1e-13, atol=1e-15)
            partials = model.steady_map_partials(slips, w2)
            np.testing.assert_allclose(partials.mu, vector, rtol=1e-13, atol=1e-15)
            # one (s, ω2) is evaluated with floats: the same numbers as the array path
            for k in range(0, len(slips), 7):
                single = model.steady_map_partials(float(slips[k]), w2)
                assert isinstance(single.d_slip, float)
                for field in dataclasses.fields(partials):
                    np.testing.assert_allclose(
                        getattr(single, field.name),
                        getattr(partials, field.name)[k],
                        rtol=1e-12,
                        atol=1e-15,
                    )


def _stribeck(s: float, lugre) -> float:  # noqa: ANN001
    return lugre.coulomb_friction + (lugre.static_friction - lugre.coulomb_friction) * math.exp(
        -((abs(s) / lugre.stribeck_velocity) ** lugre.stribeck_exponent)
    )


@pytest.mark.parametrize("preset", ["cdw1999", "cdw2003"])
def test_lugre_maps_equal_their_closed_forms(bench: BenchParameters, preset: str) -> None:
    lugre = load_friction_preset(preset).lugre
    sigma0, sigma2, length = lugre.bristle_stiffness, lugre.viscous_friction, lugre.patch_length
    lumped = _model(bench, preset, {"model": "lugre_lumped"})
    rolling = _model(bench, preset, {"model": "lugre_lumped_rolling"})
    uniform = _model(bench, preset, {"model": "lugre_distributed"})
    trapezoid = _model(
        bench, preset, {"model": "lugre_distributed", "load_distribution": "trapezoidal"}
    )
    ramp = trapezoid.parameters.trapezoid_ramp_fraction * length
    height = 1.0 / (length - ramp)

    def load(zeta: float) -> float:
        return height * min(1.0, zeta / ramp, (length - zeta) / ramp)

    for v in (8.0, 3.0):
        w2 = v / R2
        for s in (-6.0, -0.3, -0.02, 0.01, 0.5, 0.99 * v):
            g = _stribeck(s, lugre)
            w1 = (R2 * w2 - s) / R1
            assert float(lumped.steady_map(s, w2)) == pytest.approx(
                math.copysign(g, s) + sigma2 * s, rel=1e-13
            )
            z_rolling = s / (sigma0 * abs(s) / g + lugre.rolling_coefficient * R1 * abs(w1))
            assert float(rolling.steady_map(s, w2)) == pytest.approx(
                sigma0 * z_rolling + sigma2 * s, rel=1e-12
            )
            # docs/model.md §3 item 3, uniform load: Z = R1|ω1|g/(σ0|s|)
            big_z = R1 * abs(w1) * g / (sigma0 * abs(s))
            closed = (
                math.copysign(g, s) * (1.0 - big_z / length * (1.0 - math.exp(-length / big_z)))
                + sigma2 * s
            )
            assert float(uniform.steady_map(s, w2)) == pytest.approx(closed, rel=1e-11)
            # trapezoidal load: the bristle deflection z(ζ) = (s g/(σ0|s|))(1 − e^{−ζ/Z}) integrated
            # numerically
            integral = quad(
                lambda zeta: (1.0 - math.exp(-zeta / big_z)) * load(zeta),  # noqa: B023 (called in this iteration)
                0.0,
                length,
                points=[ramp, length - ramp],
                epsabs=1e-14,
                epsrel=1e-12,
            )[0]
            assert float(trapezoid.steady_map(s, w2)) == pytest.approx(
                math.copysign(g, s) * integral + sigma2 * s, rel=1e-9
            )


def test_distributed_map_rises_from_zero_with_slope_sigma0_lc_over_2(
    bench: BenchParameters,
) -> None:
    for preset in ("cdw1999", "cdw2003"):
        for distribution in ("uniform", "trapezoidal"):
            model = _model(
                bench, preset, {"model": "lugre_distributed", "load_distribution": distribution}
            )
            lugre = model.parameters
            for v in (8.0, 2.0):
                # dμ/dλ at λ = 0 is σ0·L_c/2 (+ σ2·v), i.e. ∂μ/∂s = σ0·L_c/(2v) + σ2
                slope = float(model.steady_map_partials(0.0, v / R2).d_slip)
                assert slope == pytest.approx(
                    lugre.bristle_stiffness * lugre.patch_length / (2.0 * v)
                    + lugre.viscous_friction,
                    rel=1e-12,
                )


def test_distributed_map_at_the_locked_wheel_is_full_sliding(bench: BenchParameters) -> None:
    model = _model(bench, "cdw2003", {"model": "lugre_distributed"})
    lugre = model.parameters
    v = 8.0
    assert float(model.steady_map(v, v / R2)) == pytest.approx(
        _stribeck(v, lugre) + lugre.viscous_friction * v, rel=1e-14
    )


def test_static_maps_equal_their_formulas(bench: BenchParameters) -> None:
    burckhardt = _model(bench, "burckhardt_wet_asphalt", {})
    magic = _model(bench, "magic_formula_snow", {})
    c = burckhardt.parameters
    m = magic.parameters
    for v in (8.0, 3.0):
        w2 = v / R2
        for s in (-4.0, -0.2, 0.1, 0.9 * v):
            w1 = (R2 * w2 - s) / R1
            lam = abs(float(slip_ratio(w1, w2, R1, R2)))
            expected = math.copysign(
                (c.c1 * (1 - math.exp(-c.c2 * lam)) - c.c3 * lam) * math.exp(-c.c4 * v), s
            )
            assert float(burckhardt.steady_map(s, w2)) == pytest.approx(expected, rel=1e-13)
            bl = m.stiffness_factor * lam
            expected = math.copysign(
                m.peak_factor
                * math.sin(
                    m.shape_factor * math.atan(bl - m.curvature_factor * (bl - math.atan(bl)))
                ),
                s,
            )
            assert float(magic.steady_map(s, w2)) == pytest.approx(expected, rel=1e-13)


@pytest.mark.parametrize(
    ("preset", "direction", "slip_ratio_expected", "mu_expected"),
    [
        # docs/model.md §3: cdw2003 peaks at |λ| ≈ 0.25 (traction), ≈ 0.31 (braking)
        # at 8 m/s, μ ≈ 1.1
        ("cdw2003", -1, 0.25, 1.1),
        ("cdw2003", +1, 0.31, 1.1),
        # cdw1999: first local maximum at |λ| ≈ 0.5 in traction, ≈ 0.85 in braking at 8 m/s
        ("cdw1999", -1, 0.5, None),
        ("cdw1999", +1, 0.85, None),
    ],
)
def test_distributed_peaks_match_the_spec(
    bench: BenchParameters,
    preset: str,
    direction: int,
    slip_ratio_expected: float,
    mu_expected: float | None,
) -> None:
    model = _model(bench, preset, {"model": "lugre_distributed"})
    w2 = 8.0 / R2
    peak = model.peak(w2, direction)
    assert peak.is_local_maximum
    assert math.copysign(1.0, peak.slip_velocity) == direction
    w1 = (R2 * w2 - peak.slip_velocity) / R1
    assert abs(float(slip_ratio(w1, w2, R1, R2))) == pytest.approx(slip_ratio_expected, abs=0.05)
    if mu_expected is not None:
        assert abs(peak.friction_coefficient) == pytest.approx(mu_expected, abs=0.06)


@pytest.mark.parametrize(
    ("preset", "overrides"), [c for c in MODEL_CASES if c[1].get("model") != "lugre_lumped"]
)
def test_peak_is_the_first_local_maximum(
    bench: BenchParameters, preset: str, overrides: dict
) -> None:
    model = _model(bench, preset, overrides)
    for v in (8.0, 3.0):
        w2 = v / R2
        for direction in (1, -1):
            peak = model.peak(w2, direction)
            s = peak.slip_velocity
            assert peak.friction_coefficient == pytest.approx(
                float(model.steady_map(s, w2)), rel=1e-14
            )
            if peak.is_local_maximum:
                assert abs(float(model.steady_map_partials(s, w2).d_slip)) < 1e-7
                assert abs(float(model.steady_map(0.99 * s, w2))) < abs(peak.friction_coefficient)
                assert abs(float(model.steady_map(1.01 * s, w2))) < abs(peak.friction_coefficient)
            # |μ| rises monotonically from 0 up to the peak: the stable branch
            branch = model.steady_map(np.linspace(0.0, s, 400), w2) * direction
            assert np.all(np.diff(branch) > 0.0)


def test_peak_search_bounds_and_symmetry(bench: BenchParameters) -> None:
    model = _model(bench, "magic_formula_ice", {})
    w2 = 8.0 / R2
    traction = model.peak(w2, -1)
    braking = model.peak(w2, 1)
    mirrored = model.peak(-w2, 1)  # roller backwards: s > 0 is traction
    assert mirrored.slip_velocity == pytest.approx(-traction.slip_velocity, rel=1e-12)
    assert mirrored.friction_coefficient == pytest.approx(-traction.friction_coefficient, rel=1e-12)
    assert braking.friction_coefficient == pytest.approx(0.1, rel=1e-9)  # Magic Formula peak = D
    # a map with no maximum below lock peaks at the search bound: burckhardt ice with c3 = 0 keeps
    # rising
    ice = _model(bench, "burckhardt_ice", {})
    locked = ice.peak(w2, 1)
    assert not locked.is_local_maximum and locked.slip_velocity == pytest.approx(8.0)
    lam_max = bench.slip_ratio_limit
    bound = ice.peak(w2, -1)
    assert bound.slip_velocity == pytest.approx(-lam_max * 8.0 / (1.0 - lam_max))
    with pytest.raises(ValueError, match="direction"):
        model.peak(w2, 0)
    with pytest.raises(ValueError, match="roller speed"):
        model.peak(0.0, 1)


def test_lumped_map_jumps_and_peaks_at_zero(thesis: BenchParameters) -> None:
    model = make_friction_model(thesis)
    w2 = 8.0 / R2
    assert float(model.steady_map(1e-9, w2)) == pytest.approx(0.9, abs=1e-4)
    assert float(model.steady_map(-1e-9, w2)) == pytest.approx(-0.9, abs=1e-4)
    for direction in (1, -1):
        peak = model.peak(w2, direction)
        assert peak.slip_velocity == 0.0 and peak.is_local_maximum
        assert peak.friction_coefficient == pytest.approx(direction * 0.9, abs=1e-6)
