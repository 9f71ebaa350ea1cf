"""The validating loader: parameter files and mappings → :class:`BenchParameters`.

Parameter sets are ROS 2 parameter files::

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
from collections.abc import Callable, Mapping
from pathlib import Path

from tirebench_params.parameter_file import (
    ROS_BUILTIN_PARAMETERS,
    bench_block,
    load_yaml_text,
    read_parameter_data,
    read_parameter_file,
    unflatten_mapping,
)
from tirebench_params.ranges import ParameterError, Range, check_values, raise_if

from .friction import registry
from .parameter_records import BenchParameters, FrictionParameters
from .parameter_set_files import friction_preset_text, parameter_set_file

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
# The set's constructor called with keywords: _collect_values checked each value's type and
# range (RANGES) at run time, a check a static type cannot carry into keywords from a dict.
_make_bench: Callable[..., BenchParameters] = BenchParameters


def _string_keys() -> set[str]:
    """Keys whose values are strings (never read as numbers): the set's name and every ``str``
    field of a registered friction record (the LuGre load distribution)."""
    return {"name"} | {
        f.name
        for family in registry.families()
        for f in dataclasses.fields(family.record)
        if f.type in ("str", str)
    }


def _unknown_key_message(key: str, allowed: tuple[str, ...], prefix: str) -> str:
    close = difflib.get_close_matches(key, allowed, n=1)
    hint = f"; did you mean '{prefix}{close[0]}'?" if close else ""
    return f"unknown parameter '{prefix}{key}'{hint} (allowed: {', '.join(allowed)})"


def _value_problems(
    values: Mapping[str, object], ranges: Mapping[str, Range], prefix: str
) -> list[str]:
    """Type and range problems of raw values (strings are never read as numbers)."""
    problems = check_values(values, ranges, prefix)
    for key in _string_keys().intersection(values):
        if not isinstance(values[key], str):
            problems.append(
                f"'{prefix}{key}' must be a string, got {type(values[key]).__name__} "
                f"{values[key]!r}"
            )
    return problems


def _collect_values(
    block: Mapping[str, object],
    keys: tuple[str, ...],
    ranges: Mapping[str, Range],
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
        text, source = friction_preset_text(preset, base_directory)
        preset_values = _read_yaml(text, source)
        if not isinstance(preset_values, dict):
            raise ParameterError(["a friction preset must be a mapping of friction keys"], source)
        if "preset" in preset_values:
            raise ParameterError(["a friction preset may not name another preset"], source)
        resolved.update(unflatten_mapping(preset_values))
    resolved.update(overrides)

    model = resolved.pop("model", None)
    models = registry.model_names()
    if model is None:
        raise ParameterError([f"missing parameter '{prefix}model' (one of {models})"])
    if not isinstance(model, str) or model not in models:
        raise ParameterError([f"'{prefix}model' = {model!r} is not one of {models}"])
    family = registry.family_of(model)
    values, problems = _collect_values(
        resolved,
        family.field_names,
        family.record.RANGES,
        prefix,
        also_allowed=_FRICTION_CONTROL_KEYS,
        missing_suffix=f" for model {model!r}",
    )
    raise_if(problems)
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
    raise_if(problems, source)
    # Every way friction stays None appended a problem, so _raise_if raised.
    assert friction is not None
    try:
        return _make_bench(friction=friction, **values)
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


def load_parameter_set(name_or_path: str | Path) -> BenchParameters:
    """Load a bench parameter set by name (see :func:`available_parameter_sets`) or YAML path.

    The file is read by :func:`tirebench_params.parameter_file.read_parameter_file`
    (rcl's value rules; one-line errors naming the file and the key).
    """
    path = parameter_set_file(name_or_path)
    block = bench_block(read_parameter_file(path))
    return parameters_from_mapping(block, base_directory=path.parent, source=str(path))


def load_friction_preset(name_or_path: str, **overrides: object) -> FrictionParameters:
    """A friction preset by name or path, optionally with values overridden (``model=...``)."""
    return friction_parameters_from_mapping({"preset": name_or_path, **overrides})


def parameter_set_from_text(text: str, source: str) -> BenchParameters:
    """A bench parameter set from the text of its file (e.g. the copy a bag keeps)."""
    return parameters_from_mapping(bench_block(read_parameter_data(text, source)), source=source)
