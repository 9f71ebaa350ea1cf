"""Parameter sets: shipped files, the validating loader, ROS-style mappings."""

from __future__ import annotations

import math
import textwrap
from pathlib import Path

import pytest
import yaml

from tirebench_model.parameters import (
    BenchParameters,
    LuGreParameters,
    ParameterError,
    ParameterWarning,
    available_friction_presets,
    available_parameter_sets,
    flatten_mapping,
    load_friction_preset,
    load_parameter_set,
    parameter_set_path,
    parameters_from_mapping,
    parameters_to_mapping,
)


def test_shipped_sets_and_presets_are_listed() -> None:
    assert available_parameter_sets() == ["bench", "bench_physical_motor", "thesis_2008"]
    presets = available_friction_presets()
    for name in (
        "cdw1999",
        "cdw2003",
        "magic_formula_dry",
        "magic_formula_wet",
        "magic_formula_snow",
        "magic_formula_ice",
    ):
        assert name in presets
    surfaces = [p for p in presets if p.startswith("burckhardt_")]
    assert len(surfaces) == 7
    for name in presets:
        load_friction_preset(name)


def test_bench_values_follow_the_spec(bench: BenchParameters) -> None:
    assert bench.name == "bench"
    assert bench.friction.model == "lugre_distributed"
    lugre = bench.friction.lugre
    assert isinstance(lugre, LuGreParameters)
    assert (lugre.bristle_stiffness, lugre.bristle_damping, lugre.viscous_friction) == (
        40.0,
        4.9487,
        0.0018,
    )
    assert (lugre.coulomb_friction, lugre.static_friction, lugre.stribeck_velocity) == (
        0.5,
        0.9,
        12.5,
    )
    assert (
        lugre.patch_length == 0.25
        and lugre.cell_count == 50
        and lugre.load_distribution == "uniform"
    )
    assert bench.load_coefficient == 0.09
    assert bench.tire_axis_inertia == pytest.approx(0.0072 + 5.9e-5, rel=1e-15)
    assert bench.back_emf_constant == 1.4589e-4 and bench.torque_constant == 0.92
    assert not bench.is_motor_conservative


def test_physical_motor_differs_from_bench_only_in_back_emf(
    bench: BenchParameters, physical_motor: BenchParameters
) -> None:
    a, b = parameters_to_mapping(bench), parameters_to_mapping(physical_motor)
    differing = {key for key in a if a[key] != b[key]}
    assert differing == {"name", "back_emf_constant"}
    assert physical_motor.back_emf_constant == physical_motor.torque_constant
    assert physical_motor.is_motor_conservative


def test_thesis_set_loads_with_a_warning_for_negative_sigma2() -> None:
    with pytest.warns(ParameterWarning, match="viscous_friction"):
        thesis = load_parameter_set("thesis_2008")
    assert thesis.friction.model == "lugre_lumped"
    assert thesis.friction.lugre.viscous_friction == -0.0018
    assert thesis.load_coefficient == 1.5 and thesis.motor_inertia == 0.0


def test_mapping_round_trip_flat_and_nested(bench: BenchParameters) -> None:
    nested = parameters_to_mapping(bench)
    assert parameters_from_mapping(nested) == bench
    flat = flatten_mapping(nested)
    assert "friction.bristle_stiffness" in flat
    assert parameters_from_mapping(flat) == bench
    # the ROS runtime's own parameters are not bench keys and are ignored
    assert (
        parameters_from_mapping({**flat, "use_sim_time": False, "qos_overrides./x.depth": 3})
        == bench
    )


def test_preset_values_are_overridden_by_the_bench_file(bench: BenchParameters) -> None:
    flat = {**flatten_mapping(parameters_to_mapping(bench)), "friction.preset": "cdw2003"}
    for key in list(flat):
        if key.startswith("friction.") and key not in ("friction.preset", "friction.model"):
            del flat[key]
    flat["friction.bristle_damping"] = 2.0
    params = parameters_from_mapping(flat)
    assert params.friction.preset == "cdw2003"
    assert params.friction.lugre.bristle_stiffness == 181.54  # from the preset
    assert params.friction.lugre.bristle_damping == 2.0  # overridden


def _write_set(tmp_path: Path, change) -> Path:  # noqa: ANN001 - a function editing the mapping
    document = yaml.safe_load(parameter_set_path("bench").read_text(encoding="utf-8"))
    change(document["/**"]["ros__parameters"])
    path = tmp_path / "set.yaml"
    path.write_text(yaml.safe_dump(document), encoding="utf-8")
    return path


@pytest.mark.parametrize(
    ("change", "key", "detail"),
    [
        (lambda m: m.update(tire_inertia=-0.0072), "tire_inertia", "outside its allowed range"),
        (
            lambda m: m["friction"].update(coulomb_friction=1.2),
            "friction.coulomb_friction",
            "μ_c ≤ μ_s",
        ),
        (
            lambda m: m.update(tire_radios=m.pop("tire_radius")),
            "tire_radios",
            "did you mean 'tire_radius'",
        ),
        (lambda m: m.update(armature_resistance="9.57"), "armature_resistance", "got str"),
        (lambda m: m.pop("roller_inertia"), "roller_inertia", "missing parameter"),
        (lambda m: m.update(roller_radius=0.0), "roller_radius", "(0, inf)"),
        (lambda m: m["friction"].update(cell_count=2.5), "friction.cell_count", "an integer"),
        (lambda m: m["friction"].update(model="lugre"), "friction.model", "is not one of"),
        (
            lambda m: m["friction"].update(preset="no_such_preset"),
            "friction.preset",
            "not a known preset",
        ),
        (
            lambda m: m["friction"].update(bristle_stifness=40.0),
            "friction.bristle_stifness",
            "did you mean",
        ),
    ],
)
def test_bad_parameter_files_name_the_key(tmp_path: Path, change, key: str, detail: str) -> None:  # noqa: ANN001
    path = _write_set(tmp_path, change)
    with pytest.raises(ParameterError) as error:
        load_parameter_set(path)
    message = str(error.value)
    assert f"'{key}'" in message
    assert detail in message
    assert str(path) in message


def test_out_of_range_message_names_value_and_range(tmp_path: Path) -> None:
    path = _write_set(tmp_path, lambda m: m.update(slip_ratio_limit=1.5))
    with pytest.raises(
        ParameterError,
        match=r"'slip_ratio_limit' \(λ_max\) = 1.5 is outside its allowed range: a number in \(0, "
        r"1\)",
    ):
        load_parameter_set(path)


def test_all_problems_are_reported_together(tmp_path: Path) -> None:
    def change(m: dict) -> None:
        m["tire_inertia"] = -1.0
        m["gravity"] = "g"
        del m["normal_load"]

    with pytest.raises(ParameterError) as error:
        load_parameter_set(_write_set(tmp_path, change))
    assert len(error.value.problems) == 3


def test_file_structure_is_checked(tmp_path: Path) -> None:
    path = tmp_path / "flat.yaml"
    path.write_text("tire_radius: 0.12\n", encoding="utf-8")
    with pytest.raises(ParameterError, match="ros__parameters"):
        load_parameter_set(path)
    with pytest.raises(ParameterError, match="unknown parameter set"):
        load_parameter_set("no_such_set")


def test_preset_given_as_a_relative_path(tmp_path: Path) -> None:
    (tmp_path / "mine.yaml").write_text(
        textwrap.dedent(
            """
            model: burckhardt
            c1: 1.0
            c2: 20.0
            c3: 0.4
            c4: 0.0
            """
        ),
        encoding="utf-8",
    )

    def change(m: dict) -> None:
        m["friction"] = {"preset": "mine.yaml"}

    params = load_parameter_set(_write_set(tmp_path, change))
    assert params.friction.model == "burckhardt" and params.friction.burckhardt.c2 == 20.0


def test_direct_construction_validates() -> None:
    with pytest.raises(ParameterError, match="stribeck_velocity"):
        LuGreParameters(40.0, 4.9, 0.0018, 0.5, 0.9, -1.0, 0.5, 0.25, 4.67, 50, "uniform", 0.25)
    assert math.isclose(
        LuGreParameters(
            40.0, 4.9, 0.0018, 0.5, 0.9, 12.5, 0.5, 0.25, 4.67, 50.0, "uniform", 0.25
        ).cell_count,
        50,
    )
