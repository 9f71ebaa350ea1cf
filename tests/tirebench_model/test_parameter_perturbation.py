"""Seeded parameter perturbation of the simulated bench (tirebench_model.parameter_perturbation)."""

from __future__ import annotations

import math

import numpy as np
import pytest

from tirebench_model.parameter_perturbation import BENCH_KEYS, FRICTION_KEYS, perturb
from tirebench_model.parameters import (
    load_parameter_set,
    parameters_from_mapping,
    parameters_to_mapping,
)


def test_zero_is_the_set_itself_and_a_seed_is_one_bench() -> None:
    params = load_parameter_set("bench")
    assert perturb(params, 0.0, 7) is params
    assert perturb(params, 0.05, 7) == perturb(params, 0.05, 7)
    assert perturb(params, 0.05, 7) != perturb(params, 0.05, 8)
    with pytest.raises(ValueError, match="parameter_perturbation"):
        perturb(params, -0.1, 0)


def test_the_fitted_parameters_move_by_about_sigma_and_the_rest_stays() -> None:
    params = load_parameter_set("bench")
    sigma = 0.05
    ratios = {key: [] for key in (*BENCH_KEYS, *FRICTION_KEYS["lugre"])}
    for seed in range(200):
        bench = perturb(params, sigma, seed)
        for key in BENCH_KEYS:
            if getattr(params, key) == 0.0:  # a zero stays zero (e.g. a bearing without friction)
                assert getattr(bench, key) == 0.0
                ratios.pop(key, None)
                continue
            ratios[key].append(getattr(bench, key) / getattr(params, key))
        for key in FRICTION_KEYS["lugre"]:
            ratios[key].append(
                getattr(bench.friction.lugre, key) / getattr(params.friction.lugre, key)
            )
        # geometry, load, limits and the friction's other values are the set's
        for key in (
            "tire_radius",
            "roller_radius",
            "normal_load",
            "supply_voltage",
            "tire_inertia",
        ):
            assert getattr(bench, key) == getattr(params, key)
        assert bench.friction.lugre.patch_length == params.friction.lugre.patch_length
        assert bench.friction.lugre.static_friction >= bench.friction.lugre.coulomb_friction
        # a valid set: it survives the one validator unchanged
        assert parameters_from_mapping(parameters_to_mapping(bench)) == bench
    for key, values in ratios.items():
        logs = np.log(values)
        if key == "static_friction":
            continue  # raised to μ_c where the draw fell below it
        assert abs(np.std(logs) / sigma - 1.0) < 0.15, key  # 200 draws: ±10 % on σ
        assert abs(np.mean(logs)) < 4 * sigma / math.sqrt(200), key
