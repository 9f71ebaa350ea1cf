"""Bench parameter sets: the typed record, the validating loader, the YAML files.

A parameter set describes one tire–roller bench (MODEL.md §1) and the friction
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
MODEL.md §3 **[fix]**) loads with a :class:`ParameterWarning`.
"""

from __future__ import annotations

import dataclasses
import difflib
import math
import warnings
from collections.abc import Mapping
from dataclasses import dataclass
from importlib import resources
from pathlib import Path
from typing import Any, ClassVar

#: Models of MODEL.md §3, grouped by the parameter family they read.
LUGRE_MODELS = ("lugre_lumped", "lugre_lumped_rolling", "lugre_distributed")
FRICTION_MODELS = (*LUGRE_MODELS, "burckhardt", "magic_formula")
LOAD_DISTRIBUTIONS = ("uniform", "trapezoidal")

#: Parameters the ROS 2 runtime adds to every node; never part of a bench set.
ROS_BUILTIN_PARAMETERS = ("use_sim_time", "qos_overrides", "start_type_description_service")


def _parameter_sets_root() -> Any:
    """The shipped ``parameter_sets`` data directory (package data, not a module)."""
    return resources.files("tirebench_plant").joinpath("parameter_sets")


class ParameterError(ValueError):
    """A parameter set is invalid.  ``problems`` lists one message per key."""

    def __init__(self, problems: list[str], source: str = "") -> None:
        self.problems = list(problems)
        self.source = source
        super().__init__(self.one_line())

    def one_line(self) -> str:
        """The error as one line — where, then every problem — so that a CLI's or a node's
        last line of stderr names the file and the key."""
        where = f" in {self.source}" if self.source else ""
        return f"invalid parameters{where}: " + "; ".join(self.problems)


class ParameterWarning(UserWarning):
    """A parameter is physically questionable but kept (e.g. σ2 < 0)."""


@dataclass(frozen=True)
class _Range:
    """Allowed interval of a numeric parameter, with its symbol and unit for messages."""

    symbol: str
    unit: str
    low: float = -math.inf
    high: float = math.inf
    low_open: bool = False
    high_open: bool = False
    integer: bool = False

    def contains(self, value: float) -> bool:
        if not math.isfinite(value):
            return False
        above = value > self.low if self.low_open else value >= self.low
        below = value < self.high if self.high_open else value <= self.high
        return above and below

    def describe(self) -> str:
        left = "(" if self.low_open or self.low == -math.inf else "["
        right = ")" if self.high_open or self.high == math.inf else "]"
        kind = "an integer" if self.integer else "a number"
        unit = f" {self.unit}" if self.unit else ""
        return f"{kind} in {left}{self.low:g}, {self.high:g}{right}{unit}"


def _positive(symbol: str, unit: str) -> _Range:
    return _Range(symbol, unit, low=0.0, low_open=True)


def _non_negative(symbol: str, unit: str) -> _Range:
    return _Range(symbol, unit, low=0.0)


def _check_values(
    values: Mapping[str, Any], ranges: Mapping[str, _Range], prefix: str
) -> list[str]:
    """Type and range problems of the numeric ``values`` that ``ranges`` knows."""
    problems = []
    for key, value in values.items():
        allowed = ranges.get(key)
        if allowed is None:
            continue
        if isinstance(value, bool) or not isinstance(value, (int, float)):
            problems.append(
                f"'{prefix}{key}' ({allowed.symbol}) must be {allowed.describe()}, "
                f"got {type(value).__name__} {value!r}"
            )
        elif allowed.integer and not float(value).is_integer():
            problems.append(
                f"'{prefix}{key}' ({allowed.symbol}) = {value!r} must be {allowed.describe()}"
            )
        elif not allowed.contains(float(value)):
            problems.append(
                f"'{prefix}{key}' ({allowed.symbol}) = {value!r} is outside its allowed range: "
                f"{allowed.describe()}"
            )
    return problems


def _check_fields(record: object, ranges: Mapping[str, _Range], prefix: str) -> list[str]:
    return _check_values({key: getattr(record, key) for key in ranges}, ranges, prefix)


def _raise_if(problems: list[str], source: str = "") -> None:
    if problems:
        raise ParameterError(problems, source)


@dataclass(frozen=True)
class LuGreParameters:
    """LuGre friction parameters, MODEL.md §3 (thesis Table 3.1, (3.9)–(3.11)).

    Attributes:
        bristle_stiffness: σ0, normalised bristle stiffness [1/m].
        bristle_damping: σ1, normalised bristle damping [s/m].
        viscous_friction: σ2, normalised viscous friction [s/m] (< 0 warns).
        coulomb_friction: μ_c, Coulomb (sliding) friction coefficient [-].
        static_friction: μ_s, static friction coefficient [-], μ_s ≥ μ_c.
        stribeck_velocity: v_s, Stribeck velocity [m/s].
        stribeck_exponent: α, exponent of the Stribeck curve g(s) [-].
        patch_length: L_c, contact patch length [m] (distributed model).
        rolling_coefficient: κ, rolling term of the lumped-rolling model [1/m]
            (usual value 7/(6·L_c)).
        cell_count: N, number of contact patch cells (distributed model).
        load_distribution: normal-load distribution w(ζ) over the patch,
            ``"uniform"`` or ``"trapezoidal"``.
        trapezoid_ramp_fraction: length of each linear ramp of the
            trapezoidal distribution as a fraction of L_c (0.5 = triangle).
    """

    bristle_stiffness: float
    bristle_damping: float
    viscous_friction: float
    coulomb_friction: float
    static_friction: float
    stribeck_velocity: float
    stribeck_exponent: float
    patch_length: float
    rolling_coefficient: float
    cell_count: int
    load_distribution: str
    trapezoid_ramp_fraction: float

    RANGES: ClassVar[dict[str, _Range]] = {
        "bristle_stiffness": _positive("σ0", "1/m"),
        "bristle_damping": _non_negative("σ1", "s/m"),
        "viscous_friction": _Range("σ2", "s/m"),
        "coulomb_friction": _non_negative("μ_c", ""),
        "static_friction": _positive("μ_s", ""),
        "stribeck_velocity": _positive("v_s", "m/s"),
        "stribeck_exponent": _Range("α", "", low=0.0, high=2.0, low_open=True),
        "patch_length": _positive("L_c", "m"),
        "rolling_coefficient": _non_negative("κ", "1/m"),
        "cell_count": _Range("N", "", low=1, high=100000, integer=True),
        "trapezoid_ramp_fraction": _Range("ramp fraction", "", low=0.0, high=0.5, low_open=True),
    }

    def problems(self, prefix: str = "friction.") -> list[str]:
        found = _check_fields(self, self.RANGES, prefix)
        if self.load_distribution not in LOAD_DISTRIBUTIONS:
            found.append(
                f"'{prefix}load_distribution' = {self.load_distribution!r} is not one of "
                f"{LOAD_DISTRIBUTIONS}"
            )
        if not found and self.coulomb_friction > self.static_friction:
            found.append(
                f"'{prefix}coulomb_friction' (μ_c) = {self.coulomb_friction!r} exceeds "
                f"'{prefix}static_friction' (μ_s) = {self.static_friction!r}; allowed: μ_c ≤ μ_s"
            )
        return found

    def __post_init__(self) -> None:
        _raise_if(self.problems())
        object.__setattr__(self, "cell_count", int(self.cell_count))


@dataclass(frozen=True)
class BurckhardtParameters:
    """Burckhardt's pseudo-static map, MODEL.md §3 item 4, thesis (1.1).

    μ = sgn(s)·(c1·(1 − exp(−c2·|λ|)) − c3·|λ|)·exp(−c4·v).

    Attributes:
        c1: C1, maximum of the curve [-].
        c2: C2, shape of the rising branch [-].
        c3: C3, fall of the curve beyond the peak [-].
        c4: C4, speed (wetness) factor [s/m].
    """

    c1: float
    c2: float
    c3: float
    c4: float

    RANGES: ClassVar[dict[str, _Range]] = {
        "c1": _positive("C1", ""),
        "c2": _positive("C2", ""),
        "c3": _non_negative("C3", ""),
        "c4": _non_negative("C4", "s/m"),
    }

    def problems(self, prefix: str = "friction.") -> list[str]:
        return _check_fields(self, self.RANGES, prefix)

    def __post_init__(self) -> None:
        _raise_if(self.problems())


@dataclass(frozen=True)
class MagicFormulaParameters:
    """Pacejka's Magic Formula, MODEL.md §3 item 5.

    μ = sgn(s)·D·sin(C·atan(B|λ| − E·(B|λ| − atan(B|λ|)))).

    Attributes:
        stiffness_factor: B [-].
        shape_factor: C [-].
        peak_factor: D [-].
        curvature_factor: E [-], E ≤ 1.
    """

    stiffness_factor: float
    shape_factor: float
    peak_factor: float
    curvature_factor: float

    RANGES: ClassVar[dict[str, _Range]] = {
        "stiffness_factor": _positive("B", ""),
        "shape_factor": _Range("C", "", low=0.0, high=3.0, low_open=True),
        "peak_factor": _positive("D", ""),
        "curvature_factor": _Range("E", "", high=1.0),
    }

    def problems(self, prefix: str = "friction.") -> list[str]:
        return _check_fields(self, self.RANGES, prefix)

    def __post_init__(self) -> None:
        _raise_if(self.problems())


_FAMILY_OF_MODEL: dict[str, type] = {
    **{model: LuGreParameters for model in LUGRE_MODELS},
    "burckhardt": BurckhardtParameters,
    "magic_formula": MagicFormulaParameters,
}
_FAMILY_FIELD = {
    LuGreParameters: "lugre",
    BurckhardtParameters: "burckhardt",
    MagicFormulaParameters: "magic_formula",
}


@dataclass(frozen=True)
class FrictionParameters:
    """Which friction model of MODEL.md §3 to use, and its values.

    Attributes:
        model: one of :data:`FRICTION_MODELS`.
        preset: name of the preset the values were resolved from ("" if none).
        lugre / burckhardt / magic_formula: the values of the model's family;
            exactly the one ``model`` needs is set.
    """

    model: str
    preset: str = ""
    lugre: LuGreParameters | None = None
    burckhardt: BurckhardtParameters | None = None
    magic_formula: MagicFormulaParameters | None = None

    def __post_init__(self) -> None:
        if self.model not in FRICTION_MODELS:
            raise ParameterError(
                [f"'friction.model' = {self.model!r} is not one of {FRICTION_MODELS}"]
            )
        wanted = _FAMILY_FIELD[_FAMILY_OF_MODEL[self.model]]
        for field in _FAMILY_FIELD.values():
            present = getattr(self, field) is not None
            if present != (field == wanted):
                need = "needs" if field == wanted else "does not use"
                raise ParameterError([f"friction model {self.model!r} {need} '{field}' parameters"])

    @property
    def values(self) -> LuGreParameters | BurckhardtParameters | MagicFormulaParameters:
        """The parameter record of the selected model's family."""
        return getattr(self, _FAMILY_FIELD[_FAMILY_OF_MODEL[self.model]])


@dataclass(frozen=True)
class BenchParameters:
    """One tire–roller bench, MODEL.md §1 table (SI units).

    Attributes:
        name: the parameter set's name.
        tire_radius: R1, tire effective radius [m].
        tire_inertia: I1, tire inertia [kg·m²].
        motor_inertia: J_m, motor rotor inertia [kg·m²] (on the tire axis).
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
        The four ratings are optional keys of a set (the defaults above when left
        out); set them from the hardware's data sheets.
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
        if not isinstance(self.friction, FrictionParameters):
            problems.append(
                f"'friction' must be FrictionParameters, got {type(self.friction).__name__}"
            )
        _raise_if(problems)

    @property
    def tire_axis_inertia(self) -> float:
        """I1 + J_m: inertia on the tire axis [kg·m²] (MODEL.md §1)."""
        return self.tire_inertia + self.motor_inertia

    @property
    def is_motor_conservative(self) -> bool:
        """True when K_f = K_m, the SI identity of a DC motor (MODEL.md §7)."""
        return math.isclose(self.back_emf_constant, self.torque_constant, rel_tol=1e-12)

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
_FAMILY_KEYS: dict[type, tuple[str, ...]] = {
    family: tuple(f.name for f in dataclasses.fields(family)) for family in _FAMILY_FIELD
}
_FRICTION_CONTROL_KEYS = ("preset", "model")
_STRING_KEYS = {"name", "load_distribution"}


# ---------------------------------------------------------------------------
# mappings


def unflatten_mapping(mapping: Mapping[str, Any]) -> dict[str, Any]:
    """Turn ``{"a.b": 1, "c": 2}`` (ROS parameter names) into ``{"a": {"b": 1}, "c": 2}``.

    Already nested values are merged.  A key that is both a value and a group
    (``"a": 1`` and ``"a.b": 2``) is a :class:`ParameterError`.
    """
    nested: dict[str, Any] = {}
    for key, value in mapping.items():
        if not isinstance(key, str):
            raise ParameterError([f"parameter names must be strings, got {key!r}"])
        parts = key.split(".")
        node = nested
        for depth, part in enumerate(parts[:-1]):
            child = node.setdefault(part, {})
            if not isinstance(child, dict):
                raise ParameterError(
                    [f"'{'.'.join(parts[: depth + 1])}' is both a value and a group"]
                )
            node = child
        leaf = parts[-1]
        if isinstance(value, Mapping):
            value = unflatten_mapping(value)
            existing = node.get(leaf, {})
            if not isinstance(existing, dict):
                raise ParameterError([f"'{key}' is both a value and a group"])
            node[leaf] = {**existing, **value}
        else:
            if isinstance(node.get(leaf), dict):
                raise ParameterError([f"'{key}' is both a value and a group"])
            node[leaf] = value
    return nested


def flatten_mapping(mapping: Mapping[str, Any], prefix: str = "") -> dict[str, Any]:
    """Inverse of :func:`unflatten_mapping`: nested groups to ``"a.b.c"`` names."""
    flat: dict[str, Any] = {}
    for key, value in mapping.items():
        name = f"{prefix}{key}"
        if isinstance(value, Mapping):
            flat.update(flatten_mapping(value, f"{name}."))
        else:
            flat[name] = value
    return flat


def _unknown_key_message(key: str, allowed: tuple[str, ...], prefix: str) -> str:
    close = difflib.get_close_matches(key, allowed, n=1)
    hint = f"; did you mean '{prefix}{close[0]}'?" if close else ""
    return f"unknown parameter '{prefix}{key}'{hint} (allowed: {', '.join(allowed)})"


def _value_problems(
    values: Mapping[str, Any], ranges: Mapping[str, _Range], prefix: str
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
    block: Mapping[str, Any],
    keys: tuple[str, ...],
    ranges: Mapping[str, _Range],
    prefix: str,
    *,
    also_allowed: tuple[str, ...] = (),
    missing_suffix: str = "",
) -> tuple[dict[str, Any], list[str]]:
    """The scalar values of ``block`` for ``keys``, and one problem per unknown,
    grouped, mistyped, out-of-range or missing key."""
    problems: list[str] = []
    values: dict[str, Any] = {}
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


def _read_yaml(text: str, source: str) -> Any:
    """YAML read with rcl's scalar rules (:mod:`tirebench_plant.parameter_file`), as the nodes read
    it."""
    from tirebench_plant.parameter_file import load_yaml_text

    return load_yaml_text(text, source)


def friction_parameters_from_mapping(
    mapping: Mapping[str, Any], *, base_directory: Path | None = None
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
    resolved: dict[str, Any] = {}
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
    if model not in FRICTION_MODELS:
        raise ParameterError([f"'{prefix}model' = {model!r} is not one of {FRICTION_MODELS}"])
    family = _FAMILY_OF_MODEL[model]
    values, problems = _collect_values(
        resolved,
        _FAMILY_KEYS[family],
        family.RANGES,
        prefix,
        also_allowed=_FRICTION_CONTROL_KEYS,
        missing_suffix=f" for model {model!r}",
    )
    _raise_if(problems)
    record = family(**values)
    if isinstance(record, LuGreParameters) and record.viscous_friction < 0.0:
        warnings.warn(
            f"'{prefix}viscous_friction' (σ2) = {record.viscous_friction} < 0: viscous friction "
            "that "
            "falls with slip (the thesis's sign slip, MODEL.md §3); kept as given",
            ParameterWarning,
            stacklevel=3,
        )
    return FrictionParameters(model=model, preset=preset, **{_FAMILY_FIELD[family]: record})


def parameters_from_mapping(
    mapping: Mapping[str, Any],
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
    try:
        return BenchParameters(friction=friction, **values)
    except ParameterError as error:
        raise ParameterError(error.problems, source) from None


def parameters_to_mapping(params: BenchParameters) -> dict[str, Any]:
    """Nested mapping that :func:`parameters_from_mapping` turns back into ``params``.

    The friction block carries the preset name and every resolved value, so it
    reloads identically even if the preset file changes.
    """
    out: dict[str, Any] = {}
    for field in dataclasses.fields(BenchParameters):
        if field.name != "friction":
            out[field.name] = getattr(params, field.name)
    friction: dict[str, Any] = {"model": params.friction.model}
    if params.friction.preset:
        friction["preset"] = params.friction.preset
    friction.update(dataclasses.asdict(params.friction.values))
    out["friction"] = friction
    return out


# ---------------------------------------------------------------------------
# files


def load_parameter_set(name_or_path: str | Path) -> BenchParameters:
    """Load a bench parameter set by name (see :func:`available_parameter_sets`) or YAML path.

    The file is read by :func:`tirebench_plant.parameter_file.read_parameter_file`
    (rcl's value rules; one-line errors naming the file and the key).
    """
    from tirebench_plant.parameter_file import bench_block, read_parameter_file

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
    """Names of the shipped friction presets (MODEL.md §7)."""
    root = _parameter_sets_root().joinpath("friction")
    return sorted(p.name[: -len(".yaml")] for p in root.iterdir() if p.name.endswith(".yaml"))


def load_friction_preset(name_or_path: str, **overrides: Any) -> FrictionParameters:
    """A friction preset by name or path, optionally with values overridden (``model=...``)."""
    return friction_parameters_from_mapping({"preset": name_or_path, **overrides})
