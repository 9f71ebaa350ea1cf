"""The shipped parameter files: bench parameter sets and friction presets (docs/model.md §7).

They are package data of :mod:`tirebench_model` (``parameter_sets/*.yaml``,
``parameter_sets/friction/*.yaml``); this module finds them, by name or path.
Reading and validating them is :mod:`.parameter_loading`'s.
"""

from __future__ import annotations

from importlib import resources
from importlib.resources.abc import Traversable
from pathlib import Path

from tirebench_params.ranges import ParameterError


def parameter_sets_root() -> Traversable:
    """The shipped ``parameter_sets`` data directory (package data, not a module)."""
    return resources.files("tirebench_model").joinpath("parameter_sets")


def parameter_set_path(name: str) -> Path:
    """Filesystem path of a shipped parameter set (for ``--params-file``)."""
    resource = parameter_sets_root().joinpath(f"{name}.yaml")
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
    root = parameter_sets_root()
    return sorted(p.name[: -len(".yaml")] for p in root.iterdir() if p.name.endswith(".yaml"))


def available_friction_presets() -> list[str]:
    """Names of the shipped friction presets (docs/model.md §7)."""
    root = parameter_sets_root().joinpath("friction")
    return sorted(p.name[: -len(".yaml")] for p in root.iterdir() if p.name.endswith(".yaml"))


def friction_preset_text(preset: str, base_directory: Path | None) -> tuple[str, str]:
    """Text and source name of a friction preset given by name or path."""
    if preset.endswith((".yaml", ".yml")):
        path = Path(preset)
        if not path.is_absolute() and base_directory is not None:
            path = base_directory / path
        if not path.is_file():
            raise ParameterError([f"'friction.preset' = {preset!r}: no such file {path}"])
        return path.read_text(encoding="utf-8"), str(path)
    resource = parameter_sets_root().joinpath("friction", f"{preset}.yaml")
    if not resource.is_file():
        raise ParameterError(
            [
                f"'friction.preset' = {preset!r} is not a known preset (allowed: "
                f"{', '.join(available_friction_presets())})"
            ]
        )
    return resource.read_text(encoding="utf-8"), f"friction preset {preset!r}"
