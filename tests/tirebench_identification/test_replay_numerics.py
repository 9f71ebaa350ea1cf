"""The friction replay's numerics against independent references: a loop, quadrature, the plant, a
stiff ODE solver."""

from __future__ import annotations

import math

import numpy as np
import pytest
from scipy.integrate import quad, solve_ivp
from scipy.interpolate import CubicSpline

from tirebench_identification.friction_replay import (
    ContactMotion,
    exponential_moments,
    replay_friction,
    steady_friction,
)
from tirebench_identification.linear_recurrence import DecayingRecurrence, solve_decaying_recurrence
from tirebench_model.friction import make_friction_model
from tirebench_model.parameters import load_friction_preset


def test_recurrence_equals_the_loop_over_many_rows():
    rng = np.random.default_rng(4)
    x = np.concatenate(
        (rng.uniform(0.0, 3.0, 3000), [0.0] * 50, [80.0], rng.uniform(0.0, 0.01, 2000))
    )
    b = rng.normal(size=x.size)
    expected = np.empty(x.size + 1)
    expected[0] = 0.7
    for k in range(x.size):
        expected[k + 1] = math.exp(-x[k]) * expected[k] + b[k]
    recurrence = DecayingRecurrence(x)
    assert recurrence.row_length < x.size  # the row blocking is exercised
    np.testing.assert_allclose(recurrence.solve(b, 0.7), expected, rtol=1e-11, atol=1e-12)
    np.testing.assert_allclose(
        solve_decaying_recurrence(x, 2.0 * b, 1.4), 2.0 * expected, rtol=1e-11, atol=1e-12
    )


def test_recurrence_rejects_growth():
    with pytest.raises(ValueError, match="≥ 0"):
        DecayingRecurrence([0.1, -0.2])


@pytest.mark.parametrize("x", [0.0, 1e-6, 0.3, 1.999, 2.0, 2.5, 7.0, 40.0])
def test_exponential_moments_match_quadrature(x):
    moments = exponential_moments(np.array([x]))
    for order, value in enumerate(moments):
        reference = quad(
            lambda theta: math.exp(-x * (1.0 - theta)) * theta**order,  # noqa: B023 (called in this iteration)
            0.0,
            1.0,
            epsabs=0,
            epsrel=1e-13,
        )[0]
        assert value[0] == pytest.approx(reference, rel=1e-12, abs=1e-15)


def test_distributed_replay_reproduces_the_plant(distributed_runs, distributed_truth):
    """The plant integrates its state with RK4 sub-steps; the replay only sees the recorded s and
    ω1."""
    model = make_friction_model(distributed_truth)
    for run in distributed_runs.values():
        mu = replay_friction(model, run.motion())
        assert np.max(np.abs(mu - run.friction_coefficient)) < 5e-5


@pytest.mark.parametrize(
    "model_name", ["lugre_lumped", "lugre_lumped_rolling", "lugre_distributed"]
)
def test_replay_matches_a_stiff_solver_through_a_slip_step(model_name, distributed_runs, nominal):
    run = distributed_runs["steps"]
    window = (run.time >= 0.85) & (run.time <= 1.25)  # the step -0.04 -> -0.07 and its settling
    t, s, w1 = run.time[window], run.slip_velocity[window], run.tire_speed[window]
    params = nominal.with_friction(load_friction_preset("cdw1999", model=model_name))
    model = make_friction_model(params)
    slip, tire = CubicSpline(t, s), CubicSpline(t, w1)
    z0 = model.steady_state(float(s[0]), float(w1[0]))
    solution = solve_ivp(
        lambda time, z: model.state_derivative(z, float(slip(time)), float(tire(time))),
        (t[0], t[-1]),
        z0,
        method="Radau",
        t_eval=t,
        rtol=1e-10,
        atol=1e-13,
    )
    reference = np.array(
        [model.friction_coefficient(solution.y[:, k], s[k], w1[k]) for k in range(t.size)]
    )
    mu = replay_friction(model, ContactMotion(t, s, w1, run.roller_speed[window]), z0)
    assert np.max(np.abs(mu - reference)) < 1e-4


@pytest.mark.parametrize("distribution", ["uniform", "trapezoidal"])
def test_steady_friction_is_the_discretised_patch_at_rest(distribution, nominal):
    model = make_friction_model(
        nominal, load_friction_preset("cdw1999", load_distribution=distribution)
    )
    s = np.array([-2.0, -0.3, -0.01, -1e-7, 0.0, 1e-7, 0.02, 0.6])
    w1 = np.array([60.0, 70.0, 66.0, 1e-3, 50.0, 0.0, 40.0, 30.0])
    mu = steady_friction(
        model, ContactMotion(np.arange(s.size, dtype=float), s, w1, (s + 0.12 * w1) / 0.36)
    )
    expected = [
        model.friction_coefficient(model.steady_state(a, b), a, b)
        for a, b in zip(s, w1, strict=True)
    ]
    np.testing.assert_allclose(mu, expected, rtol=1e-12, atol=1e-15)


def test_static_maps_replay_as_their_map(nominal):
    model = make_friction_model(nominal, load_friction_preset("magic_formula_wet"))
    s = np.linspace(-1.0, 1.0, 11)
    w2 = np.full(s.size, 20.0)
    motion = ContactMotion(np.arange(s.size, dtype=float), s, (0.36 * w2 - s) / 0.12, w2)
    np.testing.assert_array_equal(replay_friction(model, motion), model.steady_map(s, w2))
