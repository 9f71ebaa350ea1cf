"""The friction-family registry (issue 16): what a family registers agrees with its models."""

from __future__ import annotations

import dataclasses

import pytest

from tirebench_model.friction import make_friction_model, registry
from tirebench_model.friction.lugre import LuGreModel
from tirebench_model.parameters import (
    FRICTION_MODELS,
    FrictionParameters,
    LuGreParameters,
    ParameterError,
    available_friction_presets,
    load_friction_preset,
    load_parameter_set,
)


def test_the_models_are_the_registered_ones_in_table_order() -> None:
    assert FRICTION_MODELS == (
        "lugre_lumped",
        "lugre_lumped_rolling",
        "lugre_distributed",
        "burckhardt",
        "magic_formula",
    )
    assert registry.dynamic_models() == FRICTION_MODELS[:3]
    assert registry.static_models() == FRICTION_MODELS[3:]


def test_continuous_map_models_are_those_whose_map_does_not_jump_at_zero_slip() -> None:
    """Checked on the maps themselves: μ_ss(±ε) → 0 for a continuous map, ±μ_s for a jump."""
    bench = load_parameter_set("bench")
    jumping = []
    for model in FRICTION_MODELS:
        preset = registry.family_of(model).fit.start_preset
        assert preset in available_friction_presets()
        friction = load_friction_preset(preset, model=model)
        friction_map = make_friction_model(bench, friction)
        step = float(friction_map.steady_map(1e-9, 40.0)) - float(
            friction_map.steady_map(-1e-9, 40.0)
        )
        if abs(step) > 1e-3:
            jumping.append(model)
    assert jumping == ["lugre_lumped"]
    assert registry.continuous_map_models() == tuple(m for m in FRICTION_MODELS if m not in jumping)


def test_each_family_fits_only_quantities_it_declares_from_a_valid_start() -> None:
    for family in registry.families():
        start = load_friction_preset(family.fit.start_preset)
        assert registry.family_of(start.model) is family
        for (model, _kind), free in family.fit.default_free.items():
            assert model in family.models
            assert set(free) <= set(family.fit.quantities)
        for name, quantity in family.fit.quantities.items():
            if name in family.field_names:
                value = getattr(start.values, name)
                assert quantity.lower <= value <= quantity.upper, (family.name, name, value)
        if family.map_fit is not None:
            size = len(family.field_names)
            assert len(family.map_fit.start) == len(family.map_fit.lower) == size
            assert all(
                lo <= x <= hi
                for x, lo, hi in zip(
                    family.map_fit.start, family.map_fit.lower, family.map_fit.upper, strict=True
                )
            )


def test_friction_parameters_takes_the_record_of_the_models_family_only() -> None:
    lugre = load_friction_preset("cdw1999")
    burckhardt = load_friction_preset("burckhardt_dry_asphalt")
    assert FrictionParameters("burckhardt", values=burckhardt.values) == FrictionParameters(
        model="burckhardt", burckhardt=burckhardt.values
    )
    assert lugre.lugre is lugre.values and lugre.burckhardt is None and lugre.magic_formula is None
    with pytest.raises(ParameterError, match="'burckhardt' needs 'burckhardt' parameters"):
        FrictionParameters("burckhardt", values=lugre.values)
    with pytest.raises(ParameterError, match="does not use 'lugre' parameters"):
        FrictionParameters("burckhardt", burckhardt=burckhardt.values, lugre=lugre.values)
    with pytest.raises(TypeError, match="unexpected keyword"):
        FrictionParameters("burckhardt", bristles=burckhardt.values)
    assert dataclasses.replace(burckhardt, preset="") == FrictionParameters(
        "burckhardt", "", burckhardt.values
    )


def test_a_name_is_registered_once() -> None:
    family = registry.family_of("burckhardt")
    with pytest.raises(ValueError, match="registered twice"):
        registry.register(family)
    with pytest.raises(ValueError, match="already registered"):
        registry.register(dataclasses.replace(family, name="another"))
    assert registry.model_names() == FRICTION_MODELS


def test_capabilities_come_from_the_models_not_their_names() -> None:
    """The LuGre bristle state (observer, replay) is what the LuGre models offer; every family
    declares what a perturbed bench scales of its record; a dynamic model tells its rates."""
    assert registry.models_with(LuGreModel) == FRICTION_MODELS[:3]
    bench = load_parameter_set("bench")
    for model in FRICTION_MODELS:
        family = registry.family_of(model)
        friction_map = make_friction_model(
            bench, load_friction_preset(family.fit.start_preset, model=model)
        )
        bristles = registry.capability(friction_map, LuGreModel)
        assert (bristles is friction_map) == (model in FRICTION_MODELS[:3])
        assert family.perturbation.keys
        assert set(family.perturbation.keys) <= set(family.field_names)
        stiffness = friction_map.state_stiffness(0.1, 60.0)
        assert (stiffness is None) == (not family.dynamic)
    distributed = make_friction_model(bench)
    assert distributed.name == "lugre_distributed"
    bristles = registry.capability(distributed, LuGreModel)
    assert bristles is not None and bristles.cells is not None
    assert bristles.cells.count == bristles.cell_count == distributed.state_size
    lugre = bench.friction.values
    assert isinstance(lugre, LuGreParameters)
    stiffness = distributed.state_stiffness(0.1, 60.0)
    assert stiffness is not None
    assert stiffness.slip_damping == lugre.bristle_damping + lugre.viscous_friction
    assert stiffness.relaxation == lugre.bristle_stiffness * 0.1 / distributed.stribeck(0.1)
    assert stiffness.transport == bench.tire_radius * 60.0 / bristles.cells.length
