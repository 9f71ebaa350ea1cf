"""Seeded parameter perturbation of the simulated bench (tirebench_model.parameter_perturbation)."""

from __future__ import annotations

import math

import numpy as np
import pytest

from tirebench_model.friction import registry
from tirebench_model.parameter_perturbation import BENCH_KEYS, describe_difference, perturb
from tirebench_model.parameters import (
    load_friction_preset,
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
    lugre_keys = registry.family_of(params.friction.model).perturbation.keys
    assert lugre_keys == (
        "bristle_stiffness",
        "bristle_damping",
        "coulomb_friction",
        "static_friction",
    )
    ratios = {key: [] for key in (*BENCH_KEYS, *lugre_keys)}
    for seed in range(200):
        bench = perturb(params, sigma, seed)
        for key in BENCH_KEYS:
            if getattr(params, key) == 0.0:  # a zero stays zero (e.g. a bearing without friction)
                assert getattr(bench, key) == 0.0
                ratios.pop(key, None)
                continue
            ratios[key].append(getattr(bench, key) / getattr(params, key))
        for key in lugre_keys:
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


@pytest.mark.parametrize(
    ("preset", "keys"),
    [
        ("burckhardt_dry_asphalt", ("c1", "c2", "c3")),
        (
            "magic_formula_dry",
            ("stiffness_factor", "shape_factor", "peak_factor", "curvature_factor"),
        ),
    ],
)
def test_a_static_map_is_perturbed_in_the_keys_its_family_declares(preset, keys) -> None:
    params = load_parameter_set("bench").with_friction(load_friction_preset(preset))
    assert registry.family_of(params.friction.model).perturbation.keys == keys
    bench = perturb(params, 0.05, 3)
    for name in registry.family_of(params.friction.model).field_names:
        ratio = getattr(bench.friction.values, name) / getattr(params.friction.values, name)
        assert (ratio != 1.0) == (name in keys), name
    assert all(f"friction.{key} " in describe_difference(params, bench) for key in keys)
