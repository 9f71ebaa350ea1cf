"""The parameters each node of a launch runs with, known before any node starts.

The parameter set's file, then the launcher's own ``-p`` values
(:mod:`tirebench_bringup.node_assignments`), then ``--set``, in that order, as
rcl applies them.  The one place that knows this: the launch checks the set
with it, the run's start state is computed from it, and the bag's
``effective_configuration`` (what runs, for the report) is written from it.
"""

from __future__ import annotations

import dataclasses
from pathlib import Path
from typing import NotRequired, TypedDict

import yaml

from tirebench_bringup.launch_config import CONTROLLER, PLANT, TRAJECTORY, LaunchConfig
from tirebench_bringup.launch_errors import EXIT_USAGE, LaunchError
from tirebench_bringup.node_assignments import launcher_assignments
from tirebench_bringup.realtime_doctor_cache import cached_machine_check, machine_check_record
from tirebench_model.parameters import (
    BenchParameters,
    ParameterError,
    load_parameter_set,
    parameter_set_file,
    parameters_from_mapping,
)
from tirebench_params.parameter_file import (
    ParameterFileError,
    ParameterValue,
    bench_block,
    parse_assignment,
    read_parameter_file,
)
from tirebench_trajectory.maneuver_presets import maneuver_set_path

EFFECTIVE_CONFIGURATION_FILE = "effective_configuration.yaml"  # in the run directory


class ManeuverDefinition(TypedDict, total=False):
    """The maneuver as its set defines it: the YAML entry and the content of the CSVs it reads."""

    name: str
    set: str
    definition: object  # the set's YAML entry as read (None: no such maneuver)
    csv: dict[str, str]  # file name (as the entry names it) -> its content
    error: str  # why the definition could not be read


class EffectiveConfiguration(TypedDict):
    """What runs, for the bag (its ``effective_configuration``)."""

    mode: str
    # Real time: this machine's cached check (tirebench doctor realtime), or its absence.
    machine_check: NotRequired[dict[str, object]]
    control_period: float  # [s]
    plant: dict[str, str]  # kind, and the driver's device
    parameter_set: str
    nodes: dict[str, dict[str, ParameterValue]]  # node -> its effective parameters, flat
    maneuver: ManeuverDefinition
    allow_retune: bool  # launched with --allow-retune: parameter changes mid-run keep it valid


def parameter_file(parameter_set: str) -> Path:
    """The YAML file of a shipped set name, or the given path."""
    try:
        return parameter_set_file(parameter_set)
    except ParameterError as error:
        raise LaunchError(f"--params {parameter_set!r}: {error.one_line()}", EXIT_USAGE) from None


def checked_parameter_set(parameter_set: str) -> BenchParameters:
    """The parameter set, read and validated as the nodes will read it, before any node starts.

    One reader (:mod:`tirebench_params.parameter_file`, rcl's value rules): a
    file the nodes would refuse, or read differently, stops the launch with exit
    status 2 and one line naming the file and the key.
    """
    path = parameter_file(parameter_set)
    try:
        return load_parameter_set(path)
    except ParameterError as error:
        raise LaunchError(f"--params {parameter_set!r}: {error.one_line()}", EXIT_USAGE) from None


def effective_parameters(config: LaunchConfig, node: str) -> dict[str, ParameterValue]:
    """The parameters ``node`` runs with, flat (``friction.preset``), as the launcher starts it: the
    parameter set's file, then the launcher's own ``-p`` values, then ``--set`` — in that order, as
    rcl applies them (``-p`` values are YAML).

    Raises:
        LaunchError: the parameter file cannot be read.
    """
    params_file = parameter_file(config.parameter_set)
    try:  # the one reader, rcl's value rules (tirebench_params.parameter_file)
        values = bench_block(read_parameter_file(params_file))
    except ParameterFileError as error:
        raise LaunchError(f"--params {config.parameter_set!r}: {error}", EXIT_USAGE) from None
    spec_name = "driver" if node == PLANT.name and config.plant == "driver" else node
    assignments = launcher_assignments(config, spec_name, params_file) + config.node_parameters.get(
        node, []
    )
    for assignment in assignments:
        try:
            name, value = parse_assignment(assignment, source=f"parameters of {node}")
        except ParameterFileError as error:
            raise LaunchError(str(error), EXIT_USAGE) from None
        if name in ("friction.preset", "friction.model"):
            # Another friction model: the set's own friction values no longer apply (as the nodes
            # do).
            values = {k: v for k, v in values.items() if not k.startswith("friction.")}
        values[name] = value
    return values


def bench_parameters_of_node(values: dict[str, ParameterValue]) -> BenchParameters:
    """BenchParameters from a node's effective parameters (its own, non-bench keys left out)."""
    bench_keys = {f.name for f in dataclasses.fields(BenchParameters)} - {"friction"}
    mapping = {k: v for k, v in values.items() if k in bench_keys or k.startswith("friction.")}
    try:
        return parameters_from_mapping(mapping, source="effective parameters")
    except ParameterError as error:
        raise LaunchError(f"effective parameters: {error}", EXIT_USAGE) from None


def maneuver_definition(config: LaunchConfig, set_name: str) -> ManeuverDefinition:
    """The launch's maneuver as the set ``set_name`` defines it (what the trajectory node reads)."""
    maneuver: ManeuverDefinition = {"name": config.maneuver}
    try:
        path = maneuver_set_path(set_name)
        document = yaml.safe_load(path.read_text(encoding="utf-8")) or {}
        entry = (document.get("maneuvers") or {}).get(config.maneuver)
        maneuver["set"] = str(path)
        maneuver["definition"] = entry
        files = {}
        for section in (entry or {}).values():
            if isinstance(section, dict) and section.get("type") == "csv" and "file" in section:
                csv_path = path.parent / str(section["file"])
                files[str(section["file"])] = csv_path.read_text(encoding="utf-8")
        if files:
            maneuver["csv"] = files
    except Exception as error:  # noqa: BLE001 (the node refuses a bad maneuver; here: say what we could not read)
        maneuver["error"] = f"maneuver definition not read: {error}"
    return maneuver


def effective_configuration(config: LaunchConfig) -> EffectiveConfiguration:
    """What runs, for the bag: mode, period, plant kind and device, every node's effective
    parameters, the maneuver's definition (its YAML entry and the content of any CSV it reads),
    whether mid-run parameter changes were allowed (``--allow-retune``)."""
    plant_kind = {"kind": config.plant}
    if config.plant == "driver":
        plant_kind["device"] = config.device or "(the driver's default)"
    nodes = {
        name: effective_parameters(config, name)
        for name in (PLANT.name, TRAJECTORY.name, CONTROLLER.name)
    }
    set_name = (
        nodes[TRAJECTORY.name].get("maneuver_set")
        or config.maneuver_set
        or nodes[TRAJECTORY.name].get("name", "bench")
    )
    return {
        "mode": config.mode,
        "control_period": config.control_period,
        "plant": plant_kind,
        "parameter_set": config.parameter_set,
        "nodes": nodes,
        "maneuver": maneuver_definition(config, str(set_name)),
        "allow_retune": config.allow_retune,
    }


def write_effective_configuration(config: LaunchConfig, run_dir: Path) -> Path:
    """:func:`effective_configuration` as YAML in the run directory, for the recorder; its path.

    A real-time run's also holds this machine's cached check (``machine_check``:
    :func:`tirebench_bringup.realtime_doctor_cache.machine_check_record`), or its absence."""
    path = run_dir / EFFECTIVE_CONFIGURATION_FILE
    path.parent.mkdir(parents=True, exist_ok=True)
    configuration = effective_configuration(config)
    if config.mode == "realtime":  # the platform's figures beside the run's; read, never measured
        configuration["machine_check"] = machine_check_record(cached_machine_check())
    path.write_text(yaml.safe_dump(configuration, sort_keys=False))
    return path
