"""Bench parameter sets: the typed record, the validating loader, the YAML files.

A parameter set describes one tire–roller bench (docs/model.md §1) and the friction
model the plant uses (§3, §7).  Parameter sets are ROS 2 parameter files::

    /**:
      ros__parameters:
        name: bench
        tire_radius: 0.12
        ...
        friction:
          preset: cdw1999          # parameter_sets/friction/cdw1999.yaml
          model: lugre_distributed
          viscous_friction: 0.0018 # any preset value may be overridden

so the nodes take the very same file with ``--ros-args --params-file``.  The
keys below ``ros__parameters`` are the :class:`BenchParameters` field names;
``friction`` is nested.  A friction preset is a plain YAML mapping of friction
keys (``model`` plus the values of one model family).

One loader validates every value for every entry point (file, nested mapping,
the flattened ``"a.b.c" -> value`` mapping the ROS nodes hold): a missing or
unknown key, a wrong type or a value outside its physical range is rejected
with a :class:`ParameterError` that names the key, the value and the allowed
range.  A negative viscous friction coefficient σ2 (as printed in the thesis,
docs/model.md §3 **[fix]**) loads with a :class:`ParameterWarning`.
"""

from __future__ import annotations

import dataclasses
import difflib
import math
from collections.abc import Mapping
from dataclasses import dataclass
from importlib import resources
from importlib.resources.abc import Traversable
from pathlib import Path
from typing import Any, ClassVar

from tirebench_params.parameter_file import ROS_BUILTIN_PARAMETERS as ROS_BUILTIN_PARAMETERS
from tirebench_params.parameter_file import (
    bench_block,
    load_yaml_text,
    read_parameter_data,
    read_parameter_file,
)
from tirebench_params.parameter_file import flatten_mapping as flatten_mapping
from tirebench_params.parameter_file import unflatten_mapping as unflatten_mapping
from tirebench_params.ranges import ParameterError as ParameterError
from tirebench_params.ranges import ParameterWarning as ParameterWarning
from tirebench_params.ranges import Range as _Range
from tirebench_params.ranges import check_fields as _check_fields
from tirebench_params.ranges import check_values as _check_values
from tirebench_params.ranges import non_negative as _non_negative
from tirebench_params.ranges import positive as _positive
from tirebench_params.ranges import raise_if as _raise_if

from .friction import registry

# The family records live with their models; re-exported here, where callers import them.
from .friction.lugre import LOAD_DISTRIBUTIONS as LOAD_DISTRIBUTIONS
from .friction.lugre import LuGreParameters as LuGreParameters
from .friction.registry import FrictionRecord
from .friction.static_maps import BurckhardtParameters as BurckhardtParameters
from .friction.static_maps import MagicFormulaParameters as MagicFormulaParameters

#: Models of docs/model.md §3, family by family, as the friction registry holds them
#: (:mod:`tirebench_model.friction.registry`; each model's module registers itself).
FRICTION_MODELS = registry.model_names()

#: The one statement of a non-conservative motor model (K_f ≠ K_m, the ``bench`` set keeps the
#: thesis's constant): :meth:`BenchParameters.motor_note` fills it in.
NON_CONSERVATIVE_MOTOR_NOTE = (
    "motor model not energy-conserving: K_f = {kf:g} V*s/rad != K_m = {km:g} N*m/A "
    "(parameter set '{name}' keeps the thesis's motor constant, docs/model.md §4, §7); "
    "electrical energy is not an efficiency figure"
)
LUGRE_MODELS = tuple(registry.family_of("lugre_lumped").models)


def _parameter_sets_root() -> Traversable:
    """The shipped ``parameter_sets`` data directory (package data, not a module)."""
    return resources.files("tirebench_model").joinpath("parameter_sets")


@dataclass(frozen=True, init=False)
class FrictionParameters:
    """Which friction model of docs/model.md §3 to use, and its values.

    Built as ``FrictionParameters(model, preset, values)`` or with the record
    under its family's name, ``FrictionParameters(model="burckhardt",
    burckhardt=record)``; the families are those of the friction registry
    (:mod:`tirebench_model.friction.registry`).

    Attributes:
        model: one of :data:`FRICTION_MODELS`.
        preset: name of the preset the values were resolved from ("" if none).
        values: the parameter record of the model's family.
        lugre / burckhardt / magic_formula / …: read-only, one per registered
            family: ``values`` for the model's family, None for the others.
    """

    model: str
    preset: str
    values: FrictionRecord

    def __init__(
        self,
        model: str,
        preset: str = "",
        values: FrictionRecord | None = None,
        **by_family: FrictionRecord | None,
    ) -> None:
        names = {family.name for family in registry.families()}
        unknown = sorted(set(by_family) - names)
        if unknown:
            raise TypeError(
                f"FrictionParameters got unexpected keyword argument(s) {', '.join(unknown)} "
                f"(families: {', '.join(sorted(names))})"
            )
        if model not in FRICTION_MODELS:
            raise ParameterError([f"'friction.model' = {model!r} is not one of {FRICTION_MODELS}"])
        wanted = registry.family_of(model)
        for name, record in by_family.items():
            if record is not None and name != wanted.name:
                raise ParameterError([f"friction model {model!r} does not use '{name}' parameters"])
        named = by_family.get(wanted.name)
        if values is not None and named is not None and named is not values:
            raise ParameterError(
                [f"friction model {model!r}: give its values once ('values' or '{wanted.name}')"]
            )
        record = values if values is not None else named
        if record is None:
            raise ParameterError([f"friction model {model!r} needs '{wanted.name}' parameters"])
        if not isinstance(record, wanted.record):
            raise ParameterError(
                [
                    f"friction model {model!r} needs '{wanted.name}' parameters "
                    f"({wanted.record.__name__}), got {type(record).__name__}"
                ]
            )
        object.__setattr__(self, "model", model)
        object.__setattr__(self, "preset", preset)
        object.__setattr__(self, "values", record)

    def __getattr__(self, name: str) -> FrictionRecord | None:
        """``lugre``, ``burckhardt``, …: the record if the model is of that family, else None."""
        if name.startswith("__") or name in ("model", "preset", "values"):
            raise AttributeError(name)
        if any(family.name == name for family in registry.families()):
            return self.values if registry.family_of(self.model).name == name else None
        raise AttributeError(f"{type(self).__name__!r} object has no attribute {name!r}")


@dataclass(frozen=True)
class BenchParameters:
    """One tire–roller bench, docs/model.md §1 table (SI units).

    Attributes:
        name: the parameter set's name.
        tire_radius: R1, tire effective radius [m].
        tire_inertia: I1, tire inertia [kg·m²].
        motor_inertia: J_m, motor rotor inertia [kg·m²], on the motor shaft; the tire
            axis sees n²·J_m (docs/model.md §1 lists J_m apart from I1; 0 in `thesis_2008`).
        roller_radius: R2, roller radius [m].
        roller_inertia: I2, roller inertia [kg·m²].
        normal_load: F_n, normal load on the tire [N].
        load_coefficient: C_ax, quadratic load coefficient, F_ax = C_ax·v² [N·s²/m²].
        tire_viscous_friction: B, motor/tire viscous friction [N·m·s/rad].
        roller_viscous_friction: B2, roller bearing viscous friction [N·m·s/rad].
        armature_resistance: R [Ω].
        armature_inductance: L [H].
        torque_constant: K_m [N·m/A].
        back_emf_constant: K_f [V·s/rad] (K_f = K_m for an energy-conserving motor).
        supply_voltage: V_s, |V| ≤ V_s [V].
        current_limit: i_max, feasibility limit on |i| [A].
        slip_ratio_limit: λ_max, traction search bound of the friction peak [-].
        friction: the plant's friction model and its values.
        tire_mass: m1 [kg], reference only.
        roller_mass: m2 [kg], reference only.
        quarter_vehicle_mass: m_eq [kg], reference only (F_n = m_eq·g/4 in the thesis).
        gravity: g [m/s²], reference only.
        tire_speed_rating: ω1_rated, the highest tire speed the bench is built for
            [rad/s]; no over-speed trip may be set above it (default 250 rad/s:
            30 m/s at R1 = 0.12 m, above the 200 rad/s trip the nodes default to).
        roller_speed_rating: ω2_rated, likewise for the roller [rad/s] (default
            80 rad/s, above the 70 rad/s trip).
        driver_current_rating: i_rated, the motor driver's continuous current
            rating [A]; current_limit and the over-current trip may not exceed it
            (default 5 A, above the 3 A trip of `bench`).
        driver_voltage_rating: V_rated, the motor driver's voltage rating [V];
            supply_voltage may not exceed it (default 48 V, twice `bench`'s 24 V).
        gear_ratio: n, motor speed over tire speed, ω_m = n·ω1 [-] (optional, default
            1: the direct drive of docs/model.md §1).  The model, trajectory, controllers
            and identification read the tire-axis values below (n·K_m, n·K_f,
            I1 + n²·J_m), never the motor-side constants, so a gearbox is this key.
        The four ratings are optional keys of a set (the defaults above when left
        out); set them from the hardware's data sheets.
        sensor_encoder_counts, sensor_current_noise [A RMS], sensor_current_bias [A],
        sensor_friction_noise [-], sensor_seed: what the *simulated* plant node
            publishes of its exact state (:mod:`tirebench_model.published_sensors`):
            encoders of N counts/rev (0: exact speeds), current-sensor noise and
            bias, μ noise, the noise seed.  Optional; all 0 (the default): the exact
            state, as before.  The physics never sees them.
    """

    name: str
    tire_radius: float
    tire_inertia: float
    motor_inertia: float
    roller_radius: float
    roller_inertia: float
    normal_load: float
    load_coefficient: float
    tire_viscous_friction: float
    roller_viscous_friction: float
    armature_resistance: float
    armature_inductance: float
    torque_constant: float
    back_emf_constant: float
    supply_voltage: float
    current_limit: float
    slip_ratio_limit: float
    friction: FrictionParameters
    tire_mass: float
    roller_mass: float
    quarter_vehicle_mass: float
    gravity: float
    tire_speed_rating: float = 250.0
    roller_speed_rating: float = 80.0
    driver_current_rating: float = 5.0
    driver_voltage_rating: float = 48.0
    # Motor speed over tire speed; 1 (direct drive) unless the set says otherwise.
    gear_ratio: float = 1.0
    # The simulated plant's published sensors (tirebench_model.published_sensors); 0 = exact.
    sensor_encoder_counts: int = 0
    sensor_current_noise: float = 0.0
    sensor_current_bias: float = 0.0
    sensor_friction_noise: float = 0.0
    sensor_seed: int = 0

    RANGES: ClassVar[dict[str, _Range]] = {
        "tire_radius": _positive("R1", "m"),
        "tire_inertia": _positive("I1", "kg·m²"),
        "motor_inertia": _non_negative("J_m", "kg·m²"),
        "roller_radius": _positive("R2", "m"),
        "roller_inertia": _positive("I2", "kg·m²"),
        "normal_load": _positive("F_n", "N"),
        "load_coefficient": _non_negative("C_ax", "N·s²/m²"),
        "tire_viscous_friction": _non_negative("B", "N·m·s/rad"),
        "roller_viscous_friction": _non_negative("B2", "N·m·s/rad"),
        "armature_resistance": _positive("R", "Ω"),
        "armature_inductance": _positive("L", "H"),
        "torque_constant": _positive("K_m", "N·m/A"),
        "back_emf_constant": _positive("K_f", "V·s/rad"),
        "supply_voltage": _positive("V_s", "V"),
        "current_limit": _positive("i_max", "A"),
        "slip_ratio_limit": _Range("λ_max", "", low=0.0, high=1.0, low_open=True, high_open=True),
        "tire_mass": _non_negative("m1", "kg"),
        "roller_mass": _non_negative("m2", "kg"),
        "quarter_vehicle_mass": _non_negative("m_eq", "kg"),
        "gravity": _positive("g", "m/s²"),
        "tire_speed_rating": _positive("ω1_rated", "rad/s"),
        "roller_speed_rating": _positive("ω2_rated", "rad/s"),
        "driver_current_rating": _positive("i_rated", "A"),
        "driver_voltage_rating": _positive("V_rated", "V"),
        "gear_ratio": _Range("n", "", low=0.0, high=100.0, low_open=True),
        "sensor_encoder_counts": _Range("N_enc", "counts/rev", low=0.0, high=2.0**31, integer=True),
        "sensor_current_noise": _Range("σ_i", "A", low=0.0, high=1.0),
        "sensor_current_bias": _Range("b_i", "A", low=-1.0, high=1.0),
        "sensor_friction_noise": _Range("σ_μ", "", low=0.0, high=0.5),
        "sensor_seed": _Range("seed", "", low=0.0, high=2.0**63 - 1, integer=True),
    }

    def __post_init__(self) -> None:
        problems = _check_fields(self, self.RANGES, "")
        for value_key, rating_key in (
            ("supply_voltage", "driver_voltage_rating"),
            ("current_limit", "driver_current_rating"),
        ):
            value, rating = getattr(self, value_key), getattr(self, rating_key)
            if not problems and value > rating:
                problems.append(
                    f"'{value_key}' = {value!r} is above '{rating_key}' = {rating!r}: the "
                    f"driver is not rated for it (raise '{rating_key}' only from its data sheet)"
                )
        if not isinstance(self.name, str) or not self.name:
            problems.append(f"'name' must be a non-empty string, got {self.name!r}")
        friction: object = self.friction  # a dataclass does not check its field types
        if not isinstance(friction, FrictionParameters):
            problems.append(f"'friction' must be FrictionParameters, got {type(friction).__name__}")
        _raise_if(problems)

    @property
    def tire_axis_inertia(self) -> float:
        """I1 + n²·J_m: inertia on the tire axis [kg·m²] (docs/model.md §1, rotor reflected)."""
        return self.tire_inertia + self.gear_ratio * self.gear_ratio * self.motor_inertia

    @property
    def tire_axis_torque_constant(self) -> float:
        """n·K_m: tire torque per ampere of armature current [N·m/A] (docs/model.md §2)."""
        return self.gear_ratio * self.torque_constant

    @property
    def tire_axis_back_emf_constant(self) -> float:
        """n·K_f: back-EMF per rad/s of tire speed [V·s/rad] (docs/model.md §2)."""
        return self.gear_ratio * self.back_emf_constant

    @property
    def is_motor_conservative(self) -> bool:
        """True when K_f = K_m, the SI identity of a DC motor (docs/model.md §7)."""
        return math.isclose(self.back_emf_constant, self.torque_constant, rel_tol=1e-12)

    def motor_note(self) -> str | None:
        """The statement every result made with K_f ≠ K_m carries; None for a conservative motor.

        The one text of it (:data:`NON_CONSERVATIVE_MOTOR_NOTE`): reports, summaries,
        diagnostics and logs quote this, and add only their own figures.
        """
        if self.is_motor_conservative:
            return None
        return NON_CONSERVATIVE_MOTOR_NOTE.format(
            kf=self.back_emf_constant, km=self.torque_constant, name=self.name
        )

    def with_friction(self, friction: FrictionParameters) -> BenchParameters:
        """A copy with another friction model."""
        return dataclasses.replace(self, friction=friction)


_BENCH_SCALAR_KEYS = tuple(
    f.name for f in dataclasses.fields(BenchParameters) if f.name != "friction"
)
#: Keys a set may leave out: the documented defaults of :class:`BenchParameters` (the ratings).
_OPTIONAL_KEYS = {
    f.name: f.default
    for f in dataclasses.fields(BenchParameters)
    if f.default is not dataclasses.MISSING
}
_FRICTION_CONTROL_KEYS = ("preset", "model")
#: Keys whose values are strings (never read as numbers): the set's name and every
#: ``str`` field of a friction record (the LuGre load distribution).
_STRING_KEYS = {"name"} | {
    f.name
    for family in registry.families()
    for f in dataclasses.fields(family.record)
    if f.type in ("str", str)
}


# ---------------------------------------------------------------------------
# mappings


def _unknown_key_message(key: str, allowed: tuple[str, ...], prefix: str) -> str:
    close = difflib.get_close_matches(key, allowed, n=1)
    hint = f"; did you mean '{prefix}{close[0]}'?" if close else ""
    return f"unknown parameter '{prefix}{key}'{hint} (allowed: {', '.join(allowed)})"


def _value_problems(
    values: Mapping[str, object], ranges: Mapping[str, _Range], prefix: str
) -> list[str]:
    """Type and range problems of raw values (strings are never read as numbers)."""
    problems = _check_values(values, ranges, prefix)
    for key in _STRING_KEYS.intersection(values):
        if not isinstance(values[key], str):
            problems.append(
                f"'{prefix}{key}' must be a string, got {type(values[key]).__name__} "
                f"{values[key]!r}"
            )
    return problems


def _collect_values(
    block: Mapping[str, object],
    keys: tuple[str, ...],
    ranges: Mapping[str, _Range],
    prefix: str,
    *,
    also_allowed: tuple[str, ...] = (),
    missing_suffix: str = "",
) -> tuple[dict[str, object], list[str]]:
    """The scalar values of ``block`` for ``keys``, and one problem per unknown,
    grouped, mistyped, out-of-range or missing key."""
    problems: list[str] = []
    values: dict[str, object] = {}
    for key, value in block.items():
        if key not in keys:
            problems.append(_unknown_key_message(key, (*also_allowed, *keys), prefix))
        elif isinstance(value, Mapping):
            problems.append(f"'{prefix}{key}' must be a single value, got a group")
        else:
            values[key] = value
    problems.extend(_value_problems(values, ranges, prefix))
    for key in keys:
        if key not in values and prefix == "" and key in _OPTIONAL_KEYS:
            continue
        if key not in values and not any(p.startswith(f"'{prefix}{key}'") for p in problems):
            allowed = ranges.get(key)
            detail = f" ({allowed.symbol}, {allowed.describe()})" if allowed else ""
            problems.append(f"missing parameter '{prefix}{key}'{detail}{missing_suffix}")
    return values, problems


def _friction_preset_text(preset: str, base_directory: Path | None) -> tuple[str, str]:
    """Text and source name of a friction preset given by name or path."""
    if preset.endswith((".yaml", ".yml")):
        path = Path(preset)
        if not path.is_absolute() and base_directory is not None:
            path = base_directory / path
        if not path.is_file():
            raise ParameterError([f"'friction.preset' = {preset!r}: no such file {path}"])
        return path.read_text(encoding="utf-8"), str(path)
    resource = _parameter_sets_root().joinpath("friction", f"{preset}.yaml")
    if not resource.is_file():
        raise ParameterError(
            [
                f"'friction.preset' = {preset!r} is not a known preset (allowed: "
                f"{', '.join(available_friction_presets())})"
            ]
        )
    return resource.read_text(encoding="utf-8"), f"friction preset {preset!r}"


def _read_yaml(text: str, source: str) -> object:
    """YAML read with rcl's scalar rules (:mod:`tirebench_params.parameter_file`), as the nodes read
    it."""

    return load_yaml_text(text, source)


def friction_parameters_from_mapping(
    mapping: Mapping[str, object], *, base_directory: Path | None = None
) -> FrictionParameters:
    """Resolve and validate a friction block: ``preset`` values, then overrides.

    Args:
        mapping: the friction keys (nested or flattened), optionally with
            ``preset`` (a name from :func:`available_friction_presets` or a
            YAML path) and ``model``; every other key overrides the preset.
        base_directory: where relative preset paths are looked up.
    """
    prefix = "friction."
    overrides = unflatten_mapping(mapping)
    preset = overrides.pop("preset", "")
    if not isinstance(preset, str):
        raise ParameterError(
            [f"'{prefix}preset' must be a string, got {type(preset).__name__} {preset!r}"]
        )
    resolved: dict[str, object] = {}
    if preset:
        text, source = _friction_preset_text(preset, base_directory)
        preset_values = _read_yaml(text, source)
        if not isinstance(preset_values, dict):
            raise ParameterError(["a friction preset must be a mapping of friction keys"], source)
        if "preset" in preset_values:
            raise ParameterError(["a friction preset may not name another preset"], source)
        resolved.update(unflatten_mapping(preset_values))
    resolved.update(overrides)

    model = resolved.pop("model", None)
    if model is None:
        raise ParameterError([f"missing parameter '{prefix}model' (one of {FRICTION_MODELS})"])
    if not isinstance(model, str) or model not in FRICTION_MODELS:
        raise ParameterError([f"'{prefix}model' = {model!r} is not one of {FRICTION_MODELS}"])
    family = registry.family_of(model)
    values, problems = _collect_values(
        resolved,
        family.field_names,
        family.record.RANGES,
        prefix,
        also_allowed=_FRICTION_CONTROL_KEYS,
        missing_suffix=f" for model {model!r}",
    )
    _raise_if(problems)
    record = family.record(**values)
    if family.validate is not None:
        family.validate(record, prefix)
    return FrictionParameters(model=model, preset=preset, values=record)


def parameters_from_mapping(
    mapping: Mapping[str, object],
    *,
    base_directory: Path | None = None,
    ignore: tuple[str, ...] = ROS_BUILTIN_PARAMETERS,
    source: str = "",
) -> BenchParameters:
    """Validate a bench parameter mapping and build :class:`BenchParameters`.

    Args:
        mapping: the content under ``ros__parameters`` — nested as in the
            YAML file, or flattened ``"friction.model" -> value`` as a ROS node
            holds its parameters.
        base_directory: where a friction preset given as a relative path is found.
        ignore: top-level groups that belong to the ROS runtime, not the bench.
        source: where the mapping came from, for messages.

    Raises:
        ParameterError: naming every missing, unknown, mistyped or
            out-of-range key, with its value and the allowed range.
    """
    nested = {key: value for key, value in unflatten_mapping(mapping).items() if key not in ignore}
    friction_block = nested.pop("friction", None)
    values, problems = _collect_values(
        nested, _BENCH_SCALAR_KEYS, BenchParameters.RANGES, "", also_allowed=("friction",)
    )
    if friction_block is None:
        problems.append("missing parameter group 'friction' (preset and/or model values)")
    elif not isinstance(friction_block, Mapping):
        problems.append(f"'friction' must be a group of friction keys, got {friction_block!r}")
        friction_block = None
    friction = None
    if friction_block is not None:
        try:
            friction = friction_parameters_from_mapping(
                friction_block, base_directory=base_directory
            )
        except ParameterError as error:
            problems.extend(error.problems)
    _raise_if(problems, source)
    # Every way friction stays None appended a problem, so _raise_if raised.
    assert friction is not None
    # Untyped for the ** below: _collect_values checked each value's type and range at run time
    # (RANGES), a check mypy cannot carry into keyword arguments unpacked from a dict.
    checked: dict[str, Any] = values
    try:
        return BenchParameters(friction=friction, **checked)
    except ParameterError as error:
        raise ParameterError(error.problems, source) from None


def parameters_to_mapping(params: BenchParameters) -> dict[str, object]:
    """Nested mapping that :func:`parameters_from_mapping` turns back into ``params``.

    The friction block carries the preset name and every resolved value, so it
    reloads identically even if the preset file changes.
    """
    out: dict[str, object] = {}
    for field in dataclasses.fields(BenchParameters):
        if field.name != "friction":
            out[field.name] = getattr(params, field.name)
    friction: dict[str, object] = {"model": params.friction.model}
    if params.friction.preset:
        friction["preset"] = params.friction.preset
    friction.update(dataclasses.asdict(params.friction.values))
    out["friction"] = friction
    return out


# ---------------------------------------------------------------------------
# files


def load_parameter_set(name_or_path: str | Path) -> BenchParameters:
    """Load a bench parameter set by name (see :func:`available_parameter_sets`) or YAML path.

    The file is read by :func:`tirebench_params.parameter_file.read_parameter_file`
    (rcl's value rules; one-line errors naming the file and the key).
    """
    path = parameter_set_file(name_or_path)
    block = bench_block(read_parameter_file(path))
    return parameters_from_mapping(block, base_directory=path.parent, source=str(path))


def parameter_set_path(name: str) -> Path:
    """Filesystem path of a shipped parameter set (for ``--params-file``)."""
    resource = _parameter_sets_root().joinpath(f"{name}.yaml")
    if not resource.is_file():
        raise ParameterError(
            [f"unknown parameter set {name!r} (available: {', '.join(available_parameter_sets())})"]
        )
    return Path(str(resource))


def parameter_set_file(name_or_path: str | Path) -> Path:
    """The YAML file of a parameter set given by name (a shipped set) or by path.

    A value with a ``.yaml``/``.yml`` suffix or a directory part is a path.

    Raises:
        ParameterError: no such file, or no shipped set of that name.
    """
    candidate = Path(name_or_path)
    if (
        isinstance(name_or_path, Path)
        or candidate.suffix in (".yaml", ".yml")
        or len(candidate.parts) > 1
    ):
        if not candidate.is_file():
            raise ParameterError([f"no such parameter file: {candidate}"])
        return candidate.resolve()
    return parameter_set_path(str(name_or_path))


def available_parameter_sets() -> list[str]:
    """Names of the shipped bench parameter sets."""
    root = _parameter_sets_root()
    return sorted(p.name[: -len(".yaml")] for p in root.iterdir() if p.name.endswith(".yaml"))


def available_friction_presets() -> list[str]:
    """Names of the shipped friction presets (docs/model.md §7)."""
    root = _parameter_sets_root().joinpath("friction")
    return sorted(p.name[: -len(".yaml")] for p in root.iterdir() if p.name.endswith(".yaml"))


def load_friction_preset(name_or_path: str, **overrides: object) -> FrictionParameters:
    """A friction preset by name or path, optionally with values overridden (``model=...``)."""
    return friction_parameters_from_mapping({"preset": name_or_path, **overrides})


def parameter_set_from_text(text: str, source: str) -> BenchParameters:
    """A bench parameter set from the text of its file (e.g. the copy a bag keeps)."""
    return parameters_from_mapping(bench_block(read_parameter_data(text, source)), source=source)
