"""Dynamic friction states: steady states, convergence to the closed forms (docs/model.md §3)."""

from __future__ import annotations

import math

import numpy as np
import pytest
from scipy.integrate import solve_ivp
from scipy.sparse import diags

from tirebench_model.friction import make_friction_model
from tirebench_model.friction.base import FrictionModel
from tirebench_model.operating_point import operating_point
from tirebench_model.parameters import BenchParameters, load_friction_preset

R1, R2 = 0.12, 0.36
DYNAMIC = ["lugre_lumped", "lugre_lumped_rolling", "lugre_distributed"]
#: (s [m/s], ω1 [rad/s]): traction, braking, near zero, near lock.
MOTIONS = [(-0.25, 68.7), (-3.0, 90.0), (0.4, 63.3), (1e-6, 66.7), (7.5, 4.2)]


def _model(bench: BenchParameters, model: str, **overrides: object) -> FrictionModel:
    return make_friction_model(bench, load_friction_preset("cdw1999", model=model, **overrides))


@pytest.mark.parametrize("name", DYNAMIC)
def test_steady_state_is_at_rest(bench: BenchParameters, name: str) -> None:
    model = _model(bench, name)
    for s, w1 in MOTIONS:
        z = model.steady_state(s, w1)
        assert z.shape == (model.state_size,)
        derivative = model.state_derivative(z, s, w1)
        assert np.max(np.abs(derivative)) <= 1e-12 * max(1.0, abs(s))
        # at rest the σ1·dz/dt term vanishes: μ = σ0·z + σ2·s (lumped: mean of nodes by the weights)
        mu = model.friction_coefficient(z, s, w1)
        if name != "lugre_distributed":
            assert mu == pytest.approx(
                float(model.steady_map(s, (s + R1 * w1) / R2)), rel=1e-12, abs=1e-15
            )


@pytest.mark.parametrize("name", DYNAMIC)
def test_fused_rates_equal_the_interface_methods(bench: BenchParameters, name: str) -> None:
    model = _model(bench, name)
    rng = np.random.default_rng(3)
    z = rng.normal(0.0, 0.01, model.state_size)
    for s, w1 in MOTIONS:
        dz, mu = model.rates(z.copy(), s, w1)
        np.testing.assert_array_equal(np.atleast_1d(dz), model.state_derivative(z, s, w1))
        assert mu == model.friction_coefficient(z, s, w1)
        # the mu of the interface is σ0·⟨z⟩ + σ1·⟨dz/dt⟩ + σ2·s, written out independently here
        sigma = model.parameters
        weights = model.weights if name == "lugre_distributed" else np.ones(1)
        expected = (
            sigma.bristle_stiffness * weights @ z
            + sigma.bristle_damping * weights @ np.atleast_1d(dz)
            + sigma.viscous_friction * s
        )
        assert mu == pytest.approx(float(expected), rel=1e-13)
    if model.state_size == 1:
        dz_float, mu_float = model.rates(float(z[0]), -0.25, 68.7)
        assert isinstance(dz_float, float)
        assert mu_float == pytest.approx(model.friction_coefficient(z, -0.25, 68.7), rel=1e-15)


def test_distributed_state_relaxes_to_its_steady_state(bench: BenchParameters) -> None:
    """Held at constant (s, ω1) the bristle field converges to steady_state (linear system)."""
    model = _model(bench, "lugre_distributed")
    s, w1 = -0.25, 68.7
    lugre = model.parameters
    g = model.stribeck(s)
    beta = lugre.bristle_stiffness * abs(s) / g
    c = R1 * abs(w1) / model.cell_length
    n = model.cell_count
    jacobian = diags([np.full(n, -(beta + c)), np.full(n - 1, c)], [0, -1]).tocsc()
    solution = solve_ivp(
        lambda _t, z: model.state_derivative(z, s, w1),
        (0.0, 3.0),
        np.zeros(n),
        method="Radau",
        jac=jacobian,
        rtol=1e-10,
        atol=1e-14,
    )
    assert solution.success
    final = solution.y[:, -1]
    np.testing.assert_allclose(final, model.steady_state(s, w1), rtol=2e-7, atol=1e-12)


def test_distributed_model_converges_to_the_closed_form_at_first_order(
    bench: BenchParameters,
) -> None:
    point = operating_point(bench, 8.0)  # the bench's operating slip at the 8 m/s cruise
    s, w1, w2 = point.slip_velocity, point.tire_speed, point.roller_speed
    for distribution in ("uniform", "trapezoidal"):
        errors = []
        for cells in (25, 50, 100, 200):
            model = _model(
                bench, "lugre_distributed", cell_count=cells, load_distribution=distribution
            )
            mu = model.friction_coefficient(model.steady_state(s, w1), s, w1)
            errors.append(mu / float(model.steady_map(s, w2)) - 1.0)
        ratios = [errors[k] / errors[k + 1] for k in range(3)]
        for ratio in ratios:
            assert 1.9 < ratio < 2.1, (distribution, errors)
        if distribution == "uniform":
            assert 0.002 < abs(errors[1]) < 0.004  # docs/model.md §3: ≈ 0.3 % at N = 50


def test_lumped_rolling_reaches_its_closed_form_in_time(bench: BenchParameters) -> None:
    model = _model(bench, "lugre_lumped_rolling")
    lugre = model.parameters
    for s, w1 in MOTIONS:
        solution = solve_ivp(
            lambda _t, z: model.state_derivative(z, s, w1),  # noqa: B023 (called in this iteration)
            (0.0, 5.0),
            [0.0],
            method="LSODA",
            rtol=1e-11,
            atol=1e-15,
        )
        g = model.stribeck(s)
        closed = s / (
            lugre.bristle_stiffness * abs(s) / g + lugre.rolling_coefficient * R1 * abs(w1)
        )
        assert solution.y[0, -1] == pytest.approx(closed, rel=1e-7, abs=1e-15)


def test_lumped_bristle_reaches_g_over_sigma0(bench: BenchParameters) -> None:
    model = _model(bench, "lugre_lumped")
    for s in (-2.0, 0.3):
        solution = solve_ivp(
            lambda _t, z: model.state_derivative(z, s, 60.0),  # noqa: B023 (called in this iteration)
            (0.0, 5.0),
            [0.0],
            method="LSODA",
            rtol=1e-11,
            atol=1e-15,
        )
        expected = math.copysign(model.stribeck(s), s) / model.parameters.bristle_stiffness
        assert solution.y[0, -1] == pytest.approx(expected, rel=1e-7)


def test_cold_start_friction_impulse(bench: BenchParameters) -> None:
    """With z = 0 the bristles respond to s at once: μ(0) = (σ1 + σ2)·s (docs/model.md §4 'cold'
    start)."""
    model = _model(bench, "lugre_distributed")
    s = -0.25
    mu = model.friction_coefficient(np.zeros(model.state_size), s, 68.7)
    lugre = model.parameters
    # node 0 (z ≡ 0) carries weight W_0 = 1/(2N): the rest of the patch sees dz/dt = s
    assert mu == pytest.approx(
        (lugre.bristle_damping * (1.0 - 0.5 / model.cell_count) + lugre.viscous_friction) * s,
        rel=1e-12,
    )


def test_static_maps_have_no_state(bench: BenchParameters) -> None:
    model = make_friction_model(bench, load_friction_preset("burckhardt_dry_asphalt"))
    assert model.state_size == 0
    assert model.steady_state(-0.2, 60.0).shape == (0,)
    assert model.state_derivative(np.zeros(0), -0.2, 60.0).shape == (0,)
    w1 = 68.0
    s = R2 * 22.2 - R1 * w1
    assert model.friction_coefficient(np.zeros(0), s, w1) == pytest.approx(
        float(model.steady_map(s, 22.2)), rel=1e-14
    )
