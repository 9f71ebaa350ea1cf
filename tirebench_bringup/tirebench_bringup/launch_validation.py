"""A launch judged before anything starts: every value of its whole effective configuration.

:func:`validate_launch` is called once, before the launcher claims a domain or
starts a process (:func:`tirebench_bringup.launch_sequence.run_launch`).  It
checks

- the launch's own values: ``--period`` (the nodes' ``control_period``),
  ``--timeout``, the waits, ``--live-wait``, ``--max-share``;
- its paths: ``--params``, ``--maneuver-set``, ``--record`` (a directory that
  does not exist, or is empty: a bag of an earlier run is never written
  into), ``--run-dir``;
- every node's effective parameters — the parameter set's file, the
  launcher's own ``-p`` values, then ``--set``, as each node will read them
  (:mod:`tirebench_bringup.effective_parameters`) — with the table that node
  declares from (:class:`tirebench_params.node_parameter.ParameterTable`: the
  plant's, driver's, trajectory's, controller's, recorder's, live view's) and
  what the node checks as a whole: the bench set, the controller's law built
  with its gains, the trajectory's maneuver and map, the driver's settings,
  the real-time options.  (A maneuver's feasibility is the trajectory node's
  check at start, exit 2 all the same.)

A problem stops the launch with exit status 2 and one line naming the key,
the value, what is allowed and, for a name no node has, the closest of that
node's own parameters.  A trip above its rating is not an error (the node
holds it at the rating): it is one warning line each (:attr:`LaunchChecks.warnings`),
which the launcher prints.  With ``--record`` the launch knows whether the bag
directory was there (:class:`RecordTarget`), so a launch that fails before its
first step removes what it made, and only that.
"""

from __future__ import annotations

import math
import os
import shutil
from collections.abc import Mapping, Sequence
from dataclasses import dataclass
from pathlib import Path

from tirebench_bringup.effective_parameters import (
    checked_parameter_set,
    effective_parameters,
    parameter_file,
)
from tirebench_bringup.launch_config import (
    CONTROLLER,
    LIVE_VIEW,
    PLANT,
    RECORDER,
    TRAJECTORY,
    LaunchConfig,
)
from tirebench_bringup.launch_errors import EXIT_USAGE, LaunchError
from tirebench_bringup.node_assignments import launcher_assignments
from tirebench_bringup.support_node_tables import (
    FREE_TYPED,
    live_view_problems,
    live_view_table,
    recorder_problems,
    recorder_table,
)
from tirebench_control.controller_parameter_table import FAMILIES as CONTROLLER_FAMILIES
from tirebench_control.controller_parameter_table import OWN_PARAMETERS as CONTROLLER_OWN
from tirebench_control.controller_parameter_table import controller_law, controller_table
from tirebench_model.parameters import (
    BenchParameters,
    ParameterError,
    friction_parameters_from_mapping,
    parameters_from_mapping,
)
from tirebench_node.realtime import RealtimeOptions, parse_cpus
from tirebench_node.runtime_parameters import CONTROL_PERIOD, MODE
from tirebench_params.node_parameter import ParameterTable, unknown_parameter
from tirebench_params.parameter_file import (
    ROS_BUILTIN_PARAMETERS,
    ParameterFileError,
    ParameterValue,
    parse_assignment,
)
from tirebench_params.ranges import Range
from tirebench_plant.bench_parameter_table import bench_keys
from tirebench_plant.driver_parameter_table import OWN_PARAMETERS as DRIVER_OWN
from tirebench_plant.driver_parameter_table import driver_settings, driver_table
from tirebench_plant.plant_parameter_table import OWN_PARAMETERS as PLANT_OWN
from tirebench_plant.plant_parameter_table import (
    SAFETY_LIMITS,
    held_at_rating,
    plant_parameters,
)
from tirebench_trajectory.maneuver_presets import ManeuverError, load_maneuver, maneuver_set_path
from tirebench_trajectory.trajectory_parameter_table import FRICTION_MAP, trajectory_table
from tirebench_trajectory.trajectory_parameter_table import OWN_PARAMETERS as TRAJECTORY_OWN

#: The launch's own durations [s]: (LaunchConfig field, the range it must be in).
DURATIONS = {
    "--timeout": ("timeout", Range("timeout", "s", low=0.0, high=1e6, low_open=True)),
    "--live-wait": ("live_wait", Range("live_wait", "s", low=0.0, high=3600.0)),
    "graph_timeout": ("graph_timeout", Range("graph_timeout", "s", 0.0, 3600.0, low_open=True)),
    "discovery_settle": ("discovery_settle", Range("discovery_settle", "s", 0.0, 600.0)),
    "domain_check": ("domain_check", Range("domain_check", "s", 0.0, 600.0)),
}
NodeValues = dict[str, ParameterValue]


@dataclass(frozen=True)
class RecordTarget:
    """The ``--record`` directory as the launch found it: absent, or an empty directory."""

    path: Path
    existed: bool

    def remove_unfinished(self) -> bool:
        """Remove what this launch put there (the launch ended before its first step): the
        directory it created, or what it wrote into the empty one it found.  True if anything
        was removed."""
        if not self.path.exists():
            return False
        if not self.existed:
            shutil.rmtree(self.path, ignore_errors=True)
            return True
        removed = False
        for entry in self.path.iterdir():
            removed = True
            if entry.is_dir() and not entry.is_symlink():
                shutil.rmtree(entry, ignore_errors=True)
            else:
                entry.unlink(missing_ok=True)
        return removed


@dataclass(frozen=True)
class LaunchChecks:
    """What the validation found short of an error: warnings to print, the bag's directory."""

    warnings: tuple[str, ...] = ()
    record: RecordTarget | None = None


def validate_launch(config: LaunchConfig) -> LaunchChecks:
    """Check the whole launch (module docstring) before anything starts.

    Raises:
        LaunchError: exit status 2, one line naming every problem's key, value and rule.
    """
    _refuse(_option_problems(config))
    if not config.attach:
        checked_parameter_set(config.parameter_set)
    _refuse(_path_problems(config))
    record = _record_target(config)
    problems: list[str] = []
    warnings: list[str] = []
    if not config.attach:
        for node in (PLANT.name, TRAJECTORY.name, CONTROLLER.name):
            found, warned = _bench_node_checks(config, node)
            problems += found
            warnings += warned
        if config.record:
            problems += _support_node_checks(config, RECORDER.name, recorder_table())
    if config.live:
        problems += _support_node_checks(config, LIVE_VIEW.name, live_view_table())
    for node in sorted(config.node_parameters):
        started = node in (PLANT.name, TRAJECTORY.name, CONTROLLER.name) and not config.attach
        started |= (node == RECORDER.name and bool(config.record) and not config.attach) or (
            node == LIVE_VIEW.name and config.live is not None
        )
        if not started:
            given = ", ".join(f"{node}.{a}" for a in config.node_parameters[node])
            problems.append(f"--set {given}: no {node} node runs in this launch")
    _refuse(problems)
    return LaunchChecks(tuple(warnings), record)


def _refuse(problems: Sequence[str]) -> None:
    if problems:
        raise LaunchError("; ".join(problems), EXIT_USAGE)


# -- the launch's own values and paths -------------------------------------------------


def _option_problems(config: LaunchConfig) -> list[str]:
    problems = []
    period = CONTROL_PERIOD.problem(config.control_period)
    if period is not None:
        problems.append(f"--period {config.control_period!r}: {period}")
    for flag, (field, allowed) in DURATIONS.items():
        value = getattr(config, field)
        if isinstance(value, bool) or not isinstance(value, int | float):
            problems.append(f"{flag} {value!r}: must be {allowed.describe()}")
        elif not allowed.contains(float(value)):
            problems.append(f"{flag} {value!r}: must be {allowed.describe()}")
    if not (math.isfinite(config.max_share) and 0.0 <= config.max_share <= 1.0):
        problems.append(f"--max-share {config.max_share!r}: must be a share in [0, 1]")
    if not 0 <= config.extra_subscribers <= 100:
        problems.append(f"--extra-subscribers {config.extra_subscribers!r}: must be in 0..100")
    return problems


def _nearest_existing(path: Path) -> Path:
    for candidate in (path, *path.parents):
        if candidate.exists():
            return candidate
    return Path("/")


def _writable_place(flag: str, path: Path) -> str | None:
    """Why a directory cannot be made (or written) at ``path``; None if it can."""
    if path.exists() and not path.is_dir():
        return f"{flag} {str(path)!r}: exists and is not a directory"
    base = _nearest_existing(path)
    if not base.is_dir() or not os.access(base, os.W_OK | os.X_OK):
        return f"{flag} {str(path)!r}: {str(base)!r} is not a directory this user can write to"
    return None


def _path_problems(config: LaunchConfig) -> list[str]:
    problems = []
    if config.maneuver_set:
        try:
            maneuver_set_path(config.maneuver_set)
        except ManeuverError as error:
            problems.append(f"--maneuver-set {config.maneuver_set!r}: {error}")
    if config.run_dir is not None:
        problem = _writable_place("--run-dir", config.run_dir)
        problems += [problem] if problem else []
    if config.record is not None:
        record = Path(config.record)
        problem = _writable_place("--record", record)
        if problem is None and record.is_dir() and any(record.iterdir()):
            problem = (
                f"--record {str(record)!r}: already exists and is not empty (a bag of an earlier "
                "run is never written into): choose a new directory"
            )
        problems += [problem] if problem else []
    return problems


def _record_target(config: LaunchConfig) -> RecordTarget | None:
    if config.record is None or config.attach:
        return None
    path = Path(config.record).resolve()
    return RecordTarget(path, path.is_dir())


# -- the nodes ---------------------------------------------------------------------------


def _set_source(config: LaunchConfig, node: str, problem: str) -> str:
    """Which ``--set`` a problem is about (by the key it names), else the node."""
    given = []
    for assignment in config.node_parameters.get(node, []):
        name = assignment.partition(":=")[0]
        short = name.split(".", 1)[1] if "." in name else name
        if f"'{name}'" in problem or f"'{short}'" in problem or f"'friction.{short}'" in problem:
            given.append(f"{node}.{assignment}")
    return f"--set {', '.join(given)}" if given else node


def _unknown(
    node: str, values: Mapping[str, object], own: Sequence[str], families: tuple[str, ...]
) -> list[str]:
    keys = bench_keys()
    return [
        unknown_parameter(node, name, own, families, keys)
        for name in values
        if not (
            name in own
            or name.startswith(("friction.", *families))
            or name in keys
            or name.split(".")[0] in ROS_BUILTIN_PARAMETERS
        )
    ]


def _bench_of(node: str, values: Mapping[str, object]) -> BenchParameters:
    """The node's bench set from its effective values (the file's, then single keys)."""
    keys = bench_keys()
    mapping = {k: v for k, v in values.items() if k in keys or k.startswith("friction.")}
    return parameters_from_mapping(mapping, source=f"the effective parameters of {node}")


def _bench_node_checks(config: LaunchConfig, node: str) -> tuple[list[str], list[str]]:
    """(problems, warnings) of one bench node's effective parameters."""
    driver = node == PLANT.name and config.plant == "driver"
    own, families = {
        PLANT.name: (DRIVER_OWN if driver else PLANT_OWN, ()),
        TRAJECTORY.name: (TRAJECTORY_OWN, (FRICTION_MAP,)),
        CONTROLLER.name: (CONTROLLER_OWN, CONTROLLER_FAMILIES),
    }[node]
    values = effective_parameters(config, node)
    problems = _unknown(node, values, own, families)
    if problems:
        return [f"{_set_source(config, node, p)}: {p}" for p in problems], []
    try:
        bench = _bench_of(node, values)
    except ParameterError as error:
        return [f"{_set_source(config, node, error.one_line())}: {error.one_line()}"], []
    warnings: list[str] = []
    if node == PLANT.name:
        table, values, warnings = _trips_held(node, values, bench, driver)
    else:
        table = trajectory_table() if node == TRAJECTORY.name else controller_table()
    problems = table.own_problems(values) + _realtime_problems(values)
    if not problems:
        problems = _whole_node_problems(config, node, values, bench, driver)
    return [f"{_set_source(config, node, p)}: {p}" for p in problems], warnings


def _trips_held(
    node: str, values: NodeValues, bench: BenchParameters, driver: bool
) -> tuple[ParameterTable, NodeValues, list[str]]:
    """The plant's (or driver's) table, its values with every trip above its rating held at
    the rating (as the node holds it), and a warning for each."""
    mode, period = values.get(MODE.name, MODE.default), values.get(CONTROL_PERIOD.name, 1e-3)
    if driver:
        table = driver_table()
    else:
        valid_mode = mode if MODE.problem(mode) is None else MODE.default
        valid_period = period if CONTROL_PERIOD.problem(period) is None else 1e-3
        assert isinstance(valid_period, int | float)
        table = plant_parameters(bench, str(valid_mode), float(valid_period)).table()
    held = dict(values)
    warnings = []
    for name, rating_key in SAFETY_LIMITS.items():
        spec = table.by_name()[name]
        given = values.get(name, spec.default)
        if name == "over_current_limit" and given == 0:
            held.pop(name, None)  # documented: 0 = 1.2 × current_limit
            continue
        value, warning = held_at_rating(name, given, rating_key, bench)
        if warning is not None:
            assert isinstance(value, float)
            held[name] = value
            warnings.append(f"{node}: {warning}")
    return table, held, warnings


def _realtime_problems(values: Mapping[str, object]) -> list[str]:
    """The node's real-time options, checked together as the node checks them."""
    priority = values.get("rt_priority", 0)
    try:
        RealtimeOptions(
            policy=str(values.get("rt_policy", "")),
            priority=priority if isinstance(priority, int) else 0,  # the table checks its type
            cpus=parse_cpus(str(values.get("rt_cpus", ""))),
            mlock=bool(values.get("rt_mlock", False)),
            gc_mode=str(values.get("rt_gc", "default")),
        )
    except ValueError as error:
        given = ", ".join(f"'{k}' = {v!r}" for k, v in values.items() if k.startswith("rt_"))
        return [f"real-time options ({given or 'as given'}): {error}"]
    return []


def _whole_node_problems(
    config: LaunchConfig, node: str, values: NodeValues, bench: BenchParameters, driver: bool
) -> list[str]:
    """What the node checks of its parameters as a whole: the driver's settings, the
    controller's law, the trajectory's maneuver and map."""
    try:
        if driver:
            driver_settings({k: v for k, v in values.items() if k in DRIVER_OWN})
        elif node == CONTROLLER.name:
            controller_law(values, bench)
        elif node == TRAJECTORY.name:
            return _maneuver_problems(config, values, bench)
    except ValueError as error:  # ParameterError, GainError, the driver's settings
        text = error.one_line() if isinstance(error, ParameterError) else str(error)
        return [" ".join(text.split())]
    return []


def _maneuver_problems(
    config: LaunchConfig, values: NodeValues, bench: BenchParameters
) -> list[str]:
    """The trajectory's maneuver is one of its set, and its controller's map μ̂ is a friction
    block.  (Its feasibility is the trajectory node's check at start: about 1 s of
    computation, refused with the report and exit 2 before the run's first step.)"""
    maneuver_set = str(values.get("maneuver_set", "")) or None
    name = str(values.get("maneuver", config.maneuver))
    map_keys = {k[len(FRICTION_MAP) :]: v for k, v in values.items() if k.startswith(FRICTION_MAP)}
    try:
        if map_keys:
            friction_parameters_from_mapping(map_keys)
    except ParameterError as error:
        return [f"the controller's map μ̂ ({FRICTION_MAP}*): {error.one_line()}"]
    try:
        load_maneuver(name, bench, maneuver_set)
    except ValueError as error:  # ManeuverError
        return [f"--maneuver {name!r}: {' '.join(str(error).split())}"]
    return []


def _support_node_checks(config: LaunchConfig, node: str, table: ParameterTable) -> list[str]:
    """The recorder's or the live view's values: the launcher's own, then ``--set``."""
    values: dict[str, object] = {}
    for assignment in launcher_assignments(
        config, node, parameter_file(config.parameter_set)
    ) + list(config.node_parameters.get(node, [])):
        try:
            name, value = parse_assignment(assignment, source=f"parameters of {node}")
        except ParameterFileError as error:
            return [str(error)]
        values[name] = value
    problems = [table.unknown(name) for name in values if not table.knows(name)]
    if not problems:
        checked = {k: v for k, v in values.items() if k not in FREE_TYPED}
        problems = table.own_problems(checked) + _realtime_problems(values)
        extra = recorder_problems if node == RECORDER.name else live_view_problems
        problems += extra(values) if not problems else []
    return [f"{_set_source(config, node, p)}: {p}" for p in problems]
