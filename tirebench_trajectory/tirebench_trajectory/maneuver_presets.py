"""Maneuver presets: data files, not code (docs/model.md §4 "Thesis maneuvers").

A maneuver file is YAML with one mapping ``maneuvers:`` of named maneuvers::

    maneuvers:
      ramp:
        description: "thesis ch. 5 ramp: 4 → 8 m/s at 1 m/s² from t = 1 s"
        duration: 10.0                      # [s]
        speed:                              # v_d(t) [m/s]: speed-commanded
          type: ramp
          start: 4.0
          end: 8.0
          acceleration: 1.0                 # signed [m/s²] (alias: rate)
          start_time: 1.0
          blend_time: 0.2                   # optional, default 0.2 s
      slip_sweep:
        duration: 25.0
        initial_speed: 8.0                  # v_d(0) [m/s]: slip-commanded
        slip_ratio:                         # or slip_velocity [m/s]
          type: polyline
          times: [1.0, 21.0]
          values: [0.0, -0.12]

Exactly one of ``speed``, ``slip_ratio``, ``slip_velocity`` is given.
Profile types and their keys:

=========  ==============================================================
constant   value
ramp       start, end, acceleration (or rate), start_time, [blend_time]
polyline   times, values, [blend_time]
sinusoid   mean, amplitude, frequency, [phase]
csv        file (relative to the maneuver file), [fit], [max_time_step],
           [smoothing_rms], [point_tolerance] (the last two: smoothing spline)
=========  ==============================================================

A ``csv`` profile reads two columns, time [s] then the value (speed [m/s],
slip ratio, slip velocity [m/s]), an optional header naming them
(``time,speed``), ``#`` comments and blank lines skipped; times strictly
increasing without gaps (no step longer than ``max_time_step``, default 5 ×
the median step).  ``fit: points`` (default) is the shape-preserving C³
interpolant: it passes through every sample, never leaves the range of two
neighbouring samples and holds plateaus exactly; ``fit: smoothing_spline`` (or
giving ``smoothing_rms``) is the quintic smoothing spline, which warns when it
leaves a sample by more than ``point_tolerance`` (default 0.001 in the
value's unit) (:mod:`.profiles.sampled`).

Shipped sets live in this package's ``maneuvers/`` directory, one file per
set: ``bench`` (the thesis's three maneuvers and the braking ramp, plus
slip-commanded tests) and ``bench_physical_motor`` (scaled to what a 24 V
supply allows with K_f = K_m).  A parameter set uses the maneuver set of the
same name when there is one, else ``bench`` (the thesis's maneuvers).  Users
add their own file and pass its path.

:func:`initial_bench_state` (from :mod:`.initial_state`) is re-exported here
so that a maneuver and its start come from one module.

The same keys arrive from ROS parameters, flattened (``speed.type``,
``speed.start``, …): :func:`maneuver_from_mapping` takes either form.
"""

from __future__ import annotations

import math
from collections.abc import Mapping
from dataclasses import dataclass
from importlib import resources
from importlib.resources.abc import Traversable
from pathlib import Path

import yaml

from tirebench_model.friction.base import FrictionModel
from tirebench_model.parameters import BenchParameters, FrictionParameters, unflatten_mapping

from .initial_state import BenchStart, StartCondition, initial_bench_state
from .inverse_model import MINIMUM_SPEED, InverseModelTrajectory
from .profiles import (
    DEFAULT_BLEND_TIME,
    ConstantProfile,
    CornerBlendedProfile,
    SinusoidProfile,
    SmoothingSplineProfile,
    SmoothProfile,
    ramp_profile,
)
from .profiles.sampled import (
    DEFAULT_POINT_TOLERANCE,
    DEFAULT_SMOOTHING_RMS,
    FITS,
    SampledHermiteProfile,
    SampleFileError,
    read_samples_csv,
)
from .reference_trajectory import ReferenceTrajectory
from .slip_commanded import SlipCommandedTrajectory

__all__ = [
    "COMMANDS",
    "DEFAULT_MANEUVER_SET",
    "BenchStart",
    "Maneuver",
    "ManeuverError",
    "StartCondition",
    "available_maneuver_sets",
    "default_maneuver_set",
    "initial_bench_state",
    "load_maneuver",
    "load_maneuver_set",
    "maneuver_from_mapping",
    "maneuver_set_path",
]

COMMANDS = ("speed", "slip_ratio", "slip_velocity")
#: Maneuver set used when a parameter set has none of its own.
DEFAULT_MANEUVER_SET = "bench"

_PROFILE_KEYS: dict[str, tuple[set[str], set[str]]] = {
    # type: (required keys, optional keys)
    "constant": ({"value"}, set()),
    "ramp": ({"start", "end", "start_time"}, {"acceleration", "rate", "blend_time"}),
    "polyline": ({"times", "values"}, {"blend_time"}),
    "sinusoid": ({"mean", "amplitude", "frequency"}, {"phase"}),
    "csv": (
        {"file"},
        {"fit", "point_tolerance", "smoothing_rms", "max_time_step"},
    ),
}
_MANEUVER_KEYS = {"description", "duration", "initial_speed", *COMMANDS}
_UNITS = {"speed": "m/s", "slip_ratio": "", "slip_velocity": "m/s"}


class ManeuverError(ValueError):
    """A maneuver definition is wrong; the message names the file and key."""


@dataclass(frozen=True)
class Maneuver:
    """One maneuver definition, profiles built, not yet bound to a bench.

    Attributes:
        name: its key in the file.
        description: free text.
        duration: [s].
        command: ``speed``, ``slip_ratio`` or ``slip_velocity``.
        profile: v_d(t), λ_d(t) or s_d(t).
        initial_speed: v_d(0) [m/s] for slip-commanded maneuvers, else None.
        source: the file (or "mapping") it came from.
    """

    name: str
    description: str
    duration: float
    command: str
    profile: SmoothProfile
    initial_speed: float | None
    source: str

    def trajectory(
        self,
        params: BenchParameters,
        friction_map: FrictionModel | FrictionParameters | None = None,
        minimum_speed: float = MINIMUM_SPEED,
    ) -> ReferenceTrajectory:
        """Bind to a bench and the controller's map (default: the plant's model)."""
        if self.command == "speed":
            return InverseModelTrajectory(
                self.profile,
                self.duration,
                params,
                friction_map,
                name=self.name,
                minimum_speed=minimum_speed,
            )
        assert self.initial_speed is not None
        return SlipCommandedTrajectory(
            self.profile,
            self.command,
            self.initial_speed,
            self.duration,
            params,
            friction_map,
            name=self.name,
            minimum_speed=minimum_speed,
        )


# A maneuver is sampled on the 1 ms grid (the feasibility probe and the reference samples: 17
# float64 series each, plus the probe's own): past an hour that is gigabytes of memory.
MAX_DURATION = 3600.0  # [s]
GRID_PERIOD = 1e-3  # [s] the sampling grid the memory estimate assumes (the bench's control period)
BYTES_PER_SAMPLE = 8 * (17 + 4)


def _check_duration(duration: float, where: str) -> None:
    if duration > MAX_DURATION:
        samples = duration / GRID_PERIOD
        raise ManeuverError(
            f"{where}: {duration:g} s is too long: sampled every {GRID_PERIOD * 1e3:g} ms it is "
            f"{samples:.3g} "
            f"samples, ≈ {samples * BYTES_PER_SAMPLE / 2**30:.3g} GiB of memory; at most "
            f"{MAX_DURATION:g} s "
            f"(≈ {MAX_DURATION / GRID_PERIOD * BYTES_PER_SAMPLE / 2**30:.2g} GiB)"
        )


def _number(
    value: object, where: str, *, positive: bool = False, non_negative: bool = False
) -> float:
    if isinstance(value, str):
        try:
            float(value)
        except ValueError:
            pass
        else:  # YAML 1.1 (PyYAML) reads 1e6 as text: say so instead of "not a number"
            raise ManeuverError(
                f"{where}: must be a number, got the text {value!r} (YAML reads an exponent "
                f"without a decimal point as text: write {float(value)!r})"
            )
    if isinstance(value, bool) or not isinstance(value, (int, float)):
        raise ManeuverError(f"{where}: must be a number, got {value!r}")
    number = float(value)
    if not math.isfinite(number):
        raise ManeuverError(f"{where}: must be finite, got {value!r}")
    if positive and number <= 0.0:
        raise ManeuverError(f"{where}: must be > 0, got {value!r}")
    if non_negative and number < 0.0:
        raise ManeuverError(f"{where}: must be ≥ 0, got {value!r}")
    return number


def _numbers(value: object, where: str) -> list[float]:
    if not isinstance(value, (list, tuple)) or not value:
        raise ManeuverError(f"{where}: must be a non-empty list of numbers, got {value!r}")
    return [_number(item, f"{where}[{k}]") for k, item in enumerate(value)]


def _profile(spec: object, where: str, command: str, base_directory: Path | None) -> SmoothProfile:
    kind, spec = _profile_kind(spec, where)
    blend = _number(
        spec.get("blend_time", DEFAULT_BLEND_TIME), f"{where}.blend_time", positive=True
    )
    try:
        if kind == "constant":
            return ConstantProfile(_number(spec["value"], f"{where}.value"))
        if kind == "ramp":
            return _ramp(spec, where, blend)
        if kind == "polyline":
            return CornerBlendedProfile(
                _numbers(spec["times"], f"{where}.times"),
                _numbers(spec["values"], f"{where}.values"),
                blend,
            )
        if kind == "sinusoid":
            return SinusoidProfile(
                _number(spec["mean"], f"{where}.mean"),
                _number(spec["amplitude"], f"{where}.amplitude", non_negative=True),
                _number(spec["frequency"], f"{where}.frequency", positive=True),
                _number(spec.get("phase", 0.0), f"{where}.phase"),
            )
        return _csv_profile(spec, where, command, base_directory)
    except ManeuverError:
        raise
    except (SampleFileError, ValueError) as error:
        raise ManeuverError(f"{where}: {error}") from error


def _profile_kind(spec: object, where: str) -> tuple[str, Mapping[str, object]]:
    """The profile's ``type`` and the spec, its keys checked against that type's."""
    if not isinstance(spec, Mapping):
        raise ManeuverError(f"{where}: must be a mapping with a 'type' key, got {spec!r}")
    kind = spec.get("type")
    if kind not in _PROFILE_KEYS:
        raise ManeuverError(
            f"{where}.type: must be one of {', '.join(_PROFILE_KEYS)}, got {kind!r}"
        )
    required, optional = _PROFILE_KEYS[kind]
    keys = set(spec) - {"type"}
    missing = sorted(required - keys)
    unknown = sorted(keys - required - optional)
    if missing:
        raise ManeuverError(f"{where}: a {kind} profile needs {', '.join(missing)}")
    if unknown:
        allowed = ", ".join(sorted(required | optional))
        raise ManeuverError(
            f"{where}: unknown key(s) {', '.join(unknown)} for a {kind} profile (allowed: "
            f"{allowed})"
        )
    return kind, spec


def _ramp(spec: Mapping[str, object], where: str, blend: float) -> SmoothProfile:
    if ("acceleration" in spec) == ("rate" in spec):
        raise ManeuverError(
            f"{where}: a ramp needs exactly one of 'acceleration' or 'rate' (its signed slope)"
        )
    rate_key = "acceleration" if "acceleration" in spec else "rate"
    return ramp_profile(
        _number(spec["start"], f"{where}.start"),
        _number(spec["end"], f"{where}.end"),
        _number(spec[rate_key], f"{where}.{rate_key}"),
        _number(spec["start_time"], f"{where}.start_time"),
        blend,
    )


def _csv_profile(
    spec: Mapping[str, object], where: str, command: str, base_directory: Path | None
) -> SmoothProfile:
    """A profile through the samples of a CSV file (``fit: points``) or a smoothing spline."""
    minimum = MINIMUM_SPEED if command == "speed" else None
    file = spec["file"]
    if not isinstance(file, str) or not file:
        raise ManeuverError(f"{where}.file: must be a file path, got {file!r}")
    path = Path(file)
    if not path.is_absolute() and base_directory is not None:
        path = base_directory / path
    step = spec.get("max_time_step")
    # A file written for the smoothing spline (smoothing_rms given) keeps it.
    fit = spec.get("fit", "smoothing_spline" if "smoothing_rms" in spec else "points")
    if fit not in FITS:
        raise ManeuverError(f"{where}.fit: {fit!r} is not one of {', '.join(FITS)}")
    if fit == "points" and ("smoothing_rms" in spec or "point_tolerance" in spec):
        key = "smoothing_rms" if "smoothing_rms" in spec else "point_tolerance"
        raise ManeuverError(
            f"{where}.{key}: only with fit: smoothing_spline (fit: points passes through "
            "every sample)"
        )
    value_name = "speed" if command == "speed" else command
    tolerance = _number(
        spec.get("point_tolerance", DEFAULT_POINT_TOLERANCE),
        f"{where}.point_tolerance",
        positive=True,
    )
    times, values = read_samples_csv(
        path,
        value_name,
        minimum,
        None if step is None else _number(step, f"{where}.max_time_step", positive=True),
        _UNITS[command],
        minimum_samples=2 if fit == "points" else None,
    )
    if fit == "points":
        return SampledHermiteProfile(
            times, values, minimum_value=minimum, source=str(path), value_unit=_UNITS[command]
        )
    return SmoothingSplineProfile(
        times,
        values,
        smoothing_rms=_number(
            spec.get("smoothing_rms", DEFAULT_SMOOTHING_RMS),
            f"{where}.smoothing_rms",
            non_negative=True,
        ),
        minimum_value=minimum,
        source=str(path),
        value_unit=_UNITS[command],
        point_tolerance=tolerance,
    )


def maneuver_from_mapping(
    mapping: Mapping[str, object],
    name: str = "maneuver",
    source: str = "mapping",
    base_directory: Path | None = None,
) -> Maneuver:
    """One maneuver from its keys (nested, or flattened ``"speed.type"`` as ROS parameters hold
    them)."""
    spec = unflatten_mapping(mapping) if any("." in str(k) for k in mapping) else dict(mapping)
    where = f"{source}: maneuvers.{name}"
    unknown = sorted(set(spec) - _MANEUVER_KEYS)
    if unknown:
        raise ManeuverError(
            f"{where}: unknown key(s) {', '.join(unknown)} (allowed: "
            f"{', '.join(sorted(_MANEUVER_KEYS))})"
        )
    commands = [c for c in COMMANDS if c in spec]
    if len(commands) != 1:
        raise ManeuverError(
            f"{where}: give exactly one of {', '.join(COMMANDS)}, got {commands or 'none'}"
        )
    command = commands[0]
    if "duration" not in spec:
        raise ManeuverError(f"{where}: 'duration' [s] is required")
    duration = _number(spec["duration"], f"{where}.duration", positive=True)
    _check_duration(duration, f"{where}.duration")
    description = spec.get("description", "")
    if not isinstance(description, str):
        raise ManeuverError(f"{where}.description: must be text, got {description!r}")
    initial_speed = None
    if command == "speed":
        if "initial_speed" in spec:
            raise ManeuverError(
                f"{where}: 'initial_speed' belongs to slip-commanded maneuvers; a speed profile "
                "sets v_d(0)"
            )
    else:
        if "initial_speed" not in spec:
            raise ManeuverError(
                f"{where}: a slip-commanded maneuver needs 'initial_speed' (v_d(0) [m/s])"
            )
        initial_speed = _number(spec["initial_speed"], f"{where}.initial_speed", positive=True)
    profile = _profile(spec[command], f"{where}.{command}", command, base_directory)
    return Maneuver(name, description, duration, command, profile, initial_speed, source)


def _maneuver_sets_root() -> Traversable:
    return resources.files("tirebench_trajectory").joinpath("maneuvers")


def available_maneuver_sets() -> list[str]:
    """Names of the shipped maneuver sets."""
    return sorted(
        entry.name[: -len(".yaml")]
        for entry in _maneuver_sets_root().iterdir()
        if entry.name.endswith(".yaml")
    )


def maneuver_set_path(name_or_path: str | Path) -> Path:
    """The file of a shipped set (by name) or a user's file (by path)."""
    candidate = Path(name_or_path)
    # A name has no suffix and no directory part ("bench" may also be a folder in the cwd).
    if candidate.suffix in (".yaml", ".yml") or len(candidate.parts) > 1:
        if not candidate.is_file():
            raise ManeuverError(f"maneuver file {str(candidate)!r} does not exist")
        return candidate
    name = str(name_or_path)
    if name not in available_maneuver_sets():
        raise ManeuverError(
            f"no maneuver set named {name!r}; shipped sets: {', '.join(available_maneuver_sets())} "
            "(or give the path of a .yaml file)"
        )
    return Path(str(_maneuver_sets_root().joinpath(f"{name}.yaml")))


def default_maneuver_set(parameter_set: str) -> str:
    """The set of the same name as the parameter set, else ``bench`` (the thesis maneuvers)."""
    return parameter_set if parameter_set in available_maneuver_sets() else DEFAULT_MANEUVER_SET


def _yaml_problem(error: yaml.YAMLError) -> str:
    """PyYAML's error in one line: what is wrong, and where."""
    problem = getattr(error, "problem", None) or str(error).splitlines()[0]
    mark = getattr(error, "problem_mark", None)
    return f"{problem} (line {mark.line + 1}, column {mark.column + 1})" if mark else str(problem)


def load_maneuver_set(name_or_path: str | Path) -> dict[str, Maneuver]:
    """All maneuvers of a set, validated and built, by name."""
    path = maneuver_set_path(name_or_path)
    source = str(path)
    try:
        document = yaml.safe_load(path.read_text(encoding="utf-8"))
    except UnicodeDecodeError as error:
        raise ManeuverError(
            f"{source}: not a text (UTF-8) YAML file ({error.reason} at byte {error.start})"
        ) from None
    except yaml.YAMLError as error:
        raise ManeuverError(f"{source}: not valid YAML: {_yaml_problem(error)}") from None
    if not isinstance(document, Mapping) or not isinstance(document.get("maneuvers"), Mapping):
        raise ManeuverError(f"{source}: must hold a mapping 'maneuvers:' of named maneuvers")
    extra = sorted(set(document) - {"maneuvers"})
    if extra:
        raise ManeuverError(
            f"{source}: unknown top-level key(s) {', '.join(extra)} (only 'maneuvers')"
        )
    maneuvers: dict[str, Maneuver] = {}
    for name, spec in document["maneuvers"].items():
        if not isinstance(spec, Mapping):
            raise ManeuverError(f"{source}: maneuvers.{name}: must be a mapping, got {spec!r}")
        maneuvers[str(name)] = maneuver_from_mapping(spec, str(name), source, path.parent)
    return maneuvers


def load_maneuver(
    name: str, params: BenchParameters | None = None, maneuver_set: str | Path | None = None
) -> Maneuver:
    """One maneuver by name.

    Args:
        name: the maneuver's key in its set.
        params: the bench it is for; only chooses the default set
            (:func:`default_maneuver_set` of ``params.name``).
        maneuver_set: a set name or file path; overrides the default.
    """
    chosen = (
        maneuver_set
        if maneuver_set is not None
        else (default_maneuver_set(params.name) if params is not None else DEFAULT_MANEUVER_SET)
    )
    maneuvers = load_maneuver_set(chosen)
    if name not in maneuvers:
        raise ManeuverError(
            f"maneuver set {str(chosen)!r} has no maneuver {name!r}; it has {', '.join(maneuvers)}"
        )
    return maneuvers[name]
