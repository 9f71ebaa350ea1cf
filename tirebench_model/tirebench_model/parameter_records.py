"""The typed records of a parameter set: :class:`BenchParameters` and :class:`FrictionParameters`.

A parameter set describes one tire–roller bench (docs/model.md §1) and the friction
model the plant uses (§3, §7); :mod:`.parameter_loading` builds these records from
files and mappings, validating every value.
"""

from __future__ import annotations

import dataclasses
import math
from dataclasses import dataclass
from typing import ClassVar

from tirebench_params.ranges import (
    ParameterError,
    Range,
    check_fields,
    non_negative,
    positive,
    raise_if,
)

from .friction import registry
from .friction.base import FrictionRecord

#: Models of docs/model.md §3, family by family, as the friction registry holds them at import
#: (:mod:`tirebench_model.friction.registry`; each model's module registers itself).  The
#: records below ask the registry itself, so a model registered later is accepted too.
FRICTION_MODELS = registry.model_names()

#: The one statement of a non-conservative motor model (K_f ≠ K_m, the ``bench`` set keeps the
#: thesis's constant): :meth:`BenchParameters.motor_note` fills it in.
NON_CONSERVATIVE_MOTOR_NOTE = (
    "motor model not energy-conserving: K_f = {kf:g} V*s/rad != K_m = {km:g} N*m/A "
    "(parameter set '{name}' keeps the thesis's motor constant, docs/model.md §4, §7); "
    "electrical energy is not an efficiency figure"
)


@dataclass(frozen=True, init=False)
class FrictionParameters:
    """Which friction model of docs/model.md §3 to use, and its values.

    Built as ``FrictionParameters(model, preset, values)`` or with the record
    under its family's name, ``FrictionParameters(model="burckhardt",
    burckhardt=record)``; the families are those of the friction registry
    (:mod:`tirebench_model.friction.registry`).

    Attributes:
        model: a registered model (:func:`tirebench_model.friction.registry.model_names`).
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
        models = registry.model_names()
        if model not in models:
            raise ParameterError([f"'friction.model' = {model!r} is not one of {models}"])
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

    RANGES: ClassVar[dict[str, Range]] = {
        "tire_radius": positive("R1", "m"),
        "tire_inertia": positive("I1", "kg·m²"),
        "motor_inertia": non_negative("J_m", "kg·m²"),
        "roller_radius": positive("R2", "m"),
        "roller_inertia": positive("I2", "kg·m²"),
        "normal_load": positive("F_n", "N"),
        "load_coefficient": non_negative("C_ax", "N·s²/m²"),
        "tire_viscous_friction": non_negative("B", "N·m·s/rad"),
        "roller_viscous_friction": non_negative("B2", "N·m·s/rad"),
        "armature_resistance": positive("R", "Ω"),
        "armature_inductance": positive("L", "H"),
        "torque_constant": positive("K_m", "N·m/A"),
        "back_emf_constant": positive("K_f", "V·s/rad"),
        "supply_voltage": positive("V_s", "V"),
        "current_limit": positive("i_max", "A"),
        "slip_ratio_limit": Range("λ_max", "", low=0.0, high=1.0, low_open=True, high_open=True),
        "tire_mass": non_negative("m1", "kg"),
        "roller_mass": non_negative("m2", "kg"),
        "quarter_vehicle_mass": non_negative("m_eq", "kg"),
        "gravity": positive("g", "m/s²"),
        "tire_speed_rating": positive("ω1_rated", "rad/s"),
        "roller_speed_rating": positive("ω2_rated", "rad/s"),
        "driver_current_rating": positive("i_rated", "A"),
        "driver_voltage_rating": positive("V_rated", "V"),
        "gear_ratio": Range("n", "", low=0.0, high=100.0, low_open=True),
        "sensor_encoder_counts": Range("N_enc", "counts/rev", low=0.0, high=2.0**31, integer=True),
        "sensor_current_noise": Range("σ_i", "A", low=0.0, high=1.0),
        "sensor_current_bias": Range("b_i", "A", low=-1.0, high=1.0),
        "sensor_friction_noise": Range("σ_μ", "", low=0.0, high=0.5),
        "sensor_seed": Range("seed", "", low=0.0, high=2.0**63 - 1, integer=True),
    }

    def __post_init__(self) -> None:
        problems = check_fields(self, self.RANGES, "")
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
        raise_if(problems)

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
