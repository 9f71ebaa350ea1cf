"""The sweep spec: a YAML file naming the axes of a study, checked before any run starts.

Format (README, "Sweeps")::

    name: slip gain on two surfaces        # optional, for the report
    control_period: 0.001                  # T [s], optional (default 1 ms)
    max_share: 0.01                        # the verdict's share rule, optional
    keep_series: false                     # keep every run's per-sample series, optional
    metrics: [slip_velocity_error_rms, peak_current]   # what the report plots, optional
    fixed:                                 # values every run shares, optional
      maneuver_set: maneuvers.yaml
    grid:                                  # axes, every combination (a Cartesian product)
      maneuver: [ramp]
      plant_friction: [burckhardt_dry_asphalt, burckhardt_wet_asphalt]
      controller: [backstepping, pi]
      gains.slip_gain: [20, 50, 80]
    runs:                                  # and/or single runs, each a mapping of axes
      - {maneuver: sinusoid, controller: pi}

Axes (a run's key → value):

``maneuver``
    a maneuver name of the run's ``maneuver_set`` (default ``ramp``).
``maneuver_set``
    a maneuver set name or YAML file (default: the parameter set's own).
``parameter_set``
    a shipped parameter set or a YAML file (default ``bench``).
``plant_friction``
    a friction preset (or preset file) the plant runs with (default: the set's own).
``controller_friction``
    the preset of the controller's map μ̂ (default: the plant's), for mismatch studies.
``controller``
    a controller kind (``backstepping``, ``thesis_form``, ``pi``).
``start``
    ``steady`` or ``cold`` (``tirebench launch --cold``).
``gains.<name>``
    a gain of the controller node (``gains.slip_gain``); a run whose controller has no
    such gain leaves it out (its column is empty).
``plant.<limit>``
    a plant safety limit: ``over_current_limit``, ``tire_speed_limit``, ``roller_speed_limit``.
``params.<key>``
    a bench parameter of the set (``params.normal_load``), docs/model.md §7.

The trajectory is designed on the plant's parameters (the launcher gives the
trajectory node the run's parameter set): ``controller_friction`` changes the
controller's map only.  Sensor-noise seeds are not an axis yet (the simulated
plant has no sensor model on this branch).
"""

from __future__ import annotations

import itertools
import math
from collections.abc import Callable, Iterator, Mapping, Sequence
from dataclasses import dataclass, field
from pathlib import Path

import yaml

from tirebench_bringup.sweep import names
from tirebench_bringup.sweep.bench import bench_parameters
from tirebench_control.controller_registry import controller_kind
from tirebench_control.gains import GainError, gains_from_mapping
from tirebench_model.parameters import BenchParameters, ParameterError
from tirebench_trajectory.maneuver_presets import ManeuverError, load_maneuver

#: The most runs a spec may name unless ``tirebench sweep --max-runs`` allows more: a sweep of
#: 10⁶ combinations would run for days, and checking them before the first one starts takes
#: minutes (10⁴ runs in about 5 s here).
MAX_RUNS = 10_000
TOP_KEYS = (
    "name",
    "description",
    "control_period",
    "max_share",
    "keep_series",
    "metrics",
    "fixed",
    "grid",
    "runs",
)
BASE_AXES = (
    "maneuver",
    "maneuver_set",
    "parameter_set",
    "plant_friction",
    "controller_friction",
    "controller",
    "start",
)
AXIS_PREFIXES = ("gains.", "plant.", "params.")
#: Default of each base axis ("" = the parameter set's own, see the module docstring).
BASE_DEFAULTS: dict[str, str] = {
    "maneuver": "ramp",
    "maneuver_set": "",
    "parameter_set": "bench",
    "plant_friction": "",
    "controller_friction": "",
    "controller": "backstepping",
    "start": "steady",
}
DEFAULT_REPORT_METRICS = (
    "slip_velocity_error_rms",
    "roller_speed_error_rms",
    "peak_current",
)

Scalar = str | float | int | bool


class SweepSpecError(ValueError):
    """A sweep spec is wrong; the message is one line naming what and what is allowed."""


@dataclass(frozen=True)
class RunSpec:
    """One run of a sweep: every base axis, and the gains, limits and parameters it sets.

    ``values`` holds the base axes; ``gains``, ``limits`` and ``params`` the keys without
    their prefix.  ``base_directory`` resolves relative file names of the spec.
    """

    index: int
    values: dict[str, str]
    gains: dict[str, float] = field(default_factory=dict)
    limits: dict[str, float] = field(default_factory=dict)
    params: dict[str, float] = field(default_factory=dict)

    def axis_values(self) -> dict[str, Scalar | None]:
        """The run as table columns: base axes, then ``gains.*``, ``plant.*``, ``params.*``."""
        out: dict[str, Scalar | None] = dict(self.values)
        out.update({f"gains.{k}": v for k, v in self.gains.items()})
        out.update({f"plant.{k}": v for k, v in self.limits.items()})
        out.update({f"params.{k}": v for k, v in self.params.items()})
        return out

    def canonical(self) -> dict[str, dict[str, str] | dict[str, float]]:
        """What determines the run's result (its cache key hashes this and the files it names)."""
        return {
            "values": dict(sorted(self.values.items())),
            "gains": dict(sorted(self.gains.items())),
            "limits": dict(sorted(self.limits.items())),
            "params": dict(sorted(self.params.items())),
        }


@dataclass(frozen=True)
class SweepSpec:
    """A checked sweep: its runs (identical runs listed once) and its settings."""

    source: str
    name: str
    description: str
    control_period: float
    max_share: float
    keep_series: bool
    metrics: tuple[str, ...]
    runs: tuple[RunSpec, ...]
    swept: tuple[str, ...]  # the axes whose value varies between runs
    columns: tuple[str, ...]  # every axis column of the table
    duplicates: int = 0  # expanded runs identical to an earlier one (listed once)


def _fail(source: str, message: str) -> SweepSpecError:
    return SweepSpecError(f"sweep spec {source}: {message}")


def _is_axis(key: str) -> bool:
    return key in BASE_AXES or any(key.startswith(p) and len(key) > len(p) for p in AXIS_PREFIXES)


def _check_axis_key(key: object, where: str, source: str) -> str:
    if not isinstance(key, str) or not _is_axis(key):
        raise _fail(
            source,
            f"{where}: unknown axis {key!r} (allowed: {', '.join(BASE_AXES)}, "
            f"or {', '.join(p + '<name>' for p in AXIS_PREFIXES)})",
        )
    return key


def _scalar(value: object, key: str, where: str, source: str) -> Scalar:
    if isinstance(value, bool) or not isinstance(value, (str, int, float)):
        raise _fail(source, f"{where}: {key} = {value!r} must be a string or a number")
    if key in BASE_AXES:
        if not isinstance(value, str) or not value:
            raise _fail(source, f"{where}: {key} = {value!r} must be a non-empty name")
        return value
    if isinstance(value, str) or not math.isfinite(float(value)):
        raise _fail(source, f"{where}: {key} = {value!r} must be a finite number")
    return float(value)


def load_spec(
    path: str | Path,
    metric_names: Sequence[str] | None = None,
    max_runs: int = MAX_RUNS,
    announce: Callable[[int], None] | None = None,
) -> SweepSpec:
    """Read and check a sweep spec file (:func:`spec_from_mapping`)."""
    file = Path(path)
    try:
        text = file.read_text(encoding="utf-8")
    except OSError as error:
        raise SweepSpecError(f"sweep spec {file}: cannot read it ({error.strerror})") from None
    except UnicodeDecodeError as error:
        raise SweepSpecError(
            f"sweep spec {file}: not a text (UTF-8) YAML file ({error.reason} at byte "
            f"{error.start})"
        ) from None
    try:
        data = yaml.safe_load(text)
    except yaml.YAMLError as error:
        first = str(error).splitlines()[0] if str(error) else "invalid YAML"
        raise SweepSpecError(f"sweep spec {file}: not valid YAML ({first})") from None
    return spec_from_mapping(
        data,
        source=str(file),
        base_directory=file.parent.resolve(),
        metric_names=metric_names,
        max_runs=max_runs,
        announce=announce,
    )


def _settings(data: Mapping[str, object], source: str) -> tuple[float, float, bool]:
    """The spec's ``control_period`` T [s], ``max_share`` and ``keep_series``, checked."""
    period = data.get("control_period", 1e-3)
    if (
        isinstance(period, bool)
        or not isinstance(period, (int, float))
        or not (math.isfinite(period) and 0 < period <= 0.1)
    ):
        raise _fail(source, f"control_period = {period!r} must be a number in (0, 0.1] s")
    max_share = data.get("max_share", 0.01)
    if (
        isinstance(max_share, bool)
        or not isinstance(max_share, (int, float))
        or not (0.0 <= max_share <= 1.0)
    ):
        raise _fail(source, f"max_share = {max_share!r} must be a number in [0, 1]")
    keep_series = data.get("keep_series", False)
    if not isinstance(keep_series, bool):
        raise _fail(source, f"keep_series = {keep_series!r} must be true or false")
    return float(period), float(max_share), keep_series


def _fixed_values(data: Mapping[str, object], source: str) -> dict[str, Scalar]:
    """The values every run shares (``fixed``)."""
    fixed_raw = data.get("fixed", {}) or {}
    if not isinstance(fixed_raw, Mapping):
        raise _fail(source, f"fixed must be a mapping of axis -> value, got {fixed_raw!r}")
    return {
        _check_axis_key(k, "fixed", source): _scalar(v, k, "fixed", source)
        for k, v in fixed_raw.items()
    }


def _grid_size(grid: object) -> int:
    """How many combinations ``grid`` names (its shape is checked by :func:`_grid_points`)."""
    if not isinstance(grid, Mapping):
        return 0
    return math.prod(len(values) if isinstance(values, list) else 1 for values in grid.values())


def _grid_points(
    grid: object, fixed: dict[str, Scalar], source: str
) -> Iterator[dict[str, Scalar]]:
    """Every combination of the ``grid`` axes' values, each over the ``fixed`` values; the axes
    are checked at once, the combinations made as they are checked."""
    if not isinstance(grid, Mapping) or not grid:
        raise _fail(source, f"grid must be a non-empty mapping of axis -> [values], got {grid!r}")
    axes: list[tuple[str, list[Scalar]]] = []
    for key, values in grid.items():
        _check_axis_key(key, "grid", source)
        if not isinstance(values, list):
            raise _fail(source, f"grid axis {key!r} must be a list of values, got {values!r}")
        if not values:
            raise _fail(source, f"grid axis {key!r} is empty (give at least one value)")
        checked = [_scalar(v, key, f"grid axis {key!r}", source) for v in values]
        if len(set(checked)) != len(checked):
            raise _fail(source, f"grid axis {key!r} repeats a value: {values!r}")
        axes.append((key, checked))
    return (
        {**fixed, **dict(zip((k for k, _ in axes), combination, strict=True))}
        for combination in itertools.product(*(values for _, values in axes))
    )


def _listed_points(runs: object, fixed: dict[str, Scalar], source: str) -> list[dict[str, Scalar]]:
    """The single ``runs``, each over the ``fixed`` values."""
    if not isinstance(runs, list) or not runs:
        raise _fail(source, f"runs must be a non-empty list of mappings, got {runs!r}")
    points: list[dict[str, Scalar]] = []
    for number, run in enumerate(runs, 1):
        where = f"runs[{number}]"
        if not isinstance(run, Mapping):
            raise _fail(source, f"{where} must be a mapping of axis -> value, got {run!r}")
        point = dict(fixed)
        for key, value in run.items():
            point[_check_axis_key(key, where, source)] = _scalar(value, key, where, source)
        points.append(point)
    return points


def _distinct(expanded: Sequence[RunSpec]) -> list[RunSpec]:
    """The runs with identical ones listed once (the first), numbered in that order."""
    unique: list[RunSpec] = []
    seen: set[str] = set()
    for run in expanded:
        key = repr(run.canonical())
        if key not in seen:
            seen.add(key)
            unique.append(RunSpec(len(unique), run.values, run.gains, run.limits, run.params))
    return unique


def _report_metrics(
    data: Mapping[str, object], source: str, metric_names: Sequence[str] | None
) -> tuple[str, ...]:
    """The metrics the report plots (``metrics``), checked against ``metric_names``."""
    metrics = data.get("metrics", list(DEFAULT_REPORT_METRICS))
    if not isinstance(metrics, list) or not metrics or not all(isinstance(m, str) for m in metrics):
        raise _fail(source, f"metrics must be a non-empty list of metric names, got {metrics!r}")
    if metric_names is not None:
        for metric in metrics:
            if metric not in metric_names:
                raise _fail(
                    source, f"unknown metric {metric!r} (allowed: {', '.join(metric_names)})"
                )
    return tuple(metrics)


def spec_from_mapping(
    data: object,
    *,
    source: str = "<mapping>",
    base_directory: Path | None = None,
    metric_names: Sequence[str] | None = None,
    max_runs: int = MAX_RUNS,
    announce: Callable[[int], None] | None = None,
) -> SweepSpec:
    """Check a sweep spec and expand it into runs; every name is checked before any run.

    A spec of more than ``max_runs`` runs (grid combinations and listed runs, counted before
    they are expanded) is refused; ``announce`` is given that count before the expansion, which
    checks every run (~5 s for 10⁴ runs).

    Raises:
        SweepSpecError: one line naming the first problem (unknown key, unknown preset,
            maneuver, controller or gain, an empty axis, a bad value).
    """
    if not isinstance(data, Mapping):
        raise _fail(source, f"must be a mapping of {', '.join(TOP_KEYS)}, got {data!r}")
    for key in data:
        if key not in TOP_KEYS:
            raise _fail(source, f"unknown key {key!r} (allowed: {', '.join(TOP_KEYS)})")
    base = base_directory or Path.cwd()
    period, max_share, keep_series = _settings(data, source)
    fixed = _fixed_values(data, source)
    grid, runs = data.get("grid"), data.get("runs")
    if grid is None and runs is None:
        raise _fail(source, "names no runs: give a grid, runs, or both")
    count = (_grid_size(grid) if grid is not None else 0) + (
        len(runs) if isinstance(runs, list) else 0
    )
    if count > max_runs:
        raise _fail(
            source,
            f"names {count} runs, more than the limit of {max_runs} (tirebench sweep "
            "--max-runs N raises it)",
        )
    if announce is not None:
        announce(count)
    points = itertools.chain(
        _grid_points(grid, fixed, source) if grid is not None else (),
        _listed_points(runs, fixed, source) if runs is not None else (),
    )
    checker = _Checker(source, base)
    expanded = [checker.run(i, point) for i, point in enumerate(points)]
    unique = _distinct(expanded)
    columns = list(BASE_AXES)
    for run in unique:
        for key in run.axis_values():
            if key not in columns:
                columns.append(key)
    swept = tuple(c for c in columns if len({repr(r.axis_values().get(c)) for r in unique}) > 1)
    metrics = _report_metrics(data, source, metric_names)
    return SweepSpec(
        source=source,
        name=str(data.get("name", Path(source).stem)),
        description=str(data.get("description", "")),
        control_period=period,
        max_share=max_share,
        keep_series=keep_series,
        metrics=metrics,
        runs=tuple(unique),
        swept=swept,
        columns=tuple(columns),
        duplicates=len(expanded) - len(unique),
    )


class _Checker:
    """Checks each run's names against the packages (cached, so a big grid checks fast)."""

    def __init__(self, source: str, base: Path) -> None:
        self.source = source
        self.base = base
        self._maneuvers: dict[tuple[str, str, str], None] = {}
        self._params: dict[tuple[str, tuple[tuple[str, float], ...]], BenchParameters] = {}
        self._gains: dict[tuple[str, tuple[tuple[str, float], ...]], None] = {}
        self.presets = names.friction_presets()
        self.kinds = names.controller_kinds()
        self.sets = names.parameter_sets()

    def _path(self, value: str) -> str:
        """A file name relative to the spec, made absolute (names stay names)."""
        if value.endswith((".yaml", ".yml")) or "/" in value:
            path = Path(value)
            resolved = path if path.is_absolute() else (self.base / path)
            if not resolved.is_file():
                raise _fail(self.source, f"no such file {value!r} (looked at {resolved})")
            return str(resolved.resolve())
        return value

    def run(self, index: int, point: Mapping[str, Scalar]) -> RunSpec:
        where = f"run {index + 1} ({', '.join(f'{k}={v}' for k, v in point.items())})"
        values = {k: str(point.get(k, BASE_DEFAULTS[k])) for k in BASE_AXES}
        for key in ("maneuver_set", "parameter_set", "plant_friction", "controller_friction"):
            if values[key]:
                values[key] = self._path(values[key])
        if values["controller"] not in self.kinds:
            raise _fail(
                self.source,
                f"{where}: unknown controller {values['controller']!r} "
                f"(allowed: {', '.join(self.kinds)})",
            )
        if values["start"] not in names.START_MODES:
            raise _fail(
                self.source,
                f"{where}: start = {values['start']!r} (allowed: {', '.join(names.START_MODES)})",
            )
        for key in ("plant_friction", "controller_friction"):
            value = values[key]
            if value and not value.endswith((".yaml", ".yml")) and value not in self.presets:
                raise _fail(
                    self.source,
                    f"{where}: unknown friction preset {key} = {value!r} "
                    f"(allowed: {', '.join(self.presets)}, or a preset YAML file)",
                )
        if not values["parameter_set"].endswith((".yaml", ".yml")) and (
            values["parameter_set"] not in self.sets
        ):
            raise _fail(
                self.source,
                f"{where}: unknown parameter set {values['parameter_set']!r} "
                f"(allowed: {', '.join(self.sets)}, or a parameter YAML file)",
            )
        gains: dict[str, float] = {}
        limits: dict[str, float] = {}
        params: dict[str, float] = {}
        available = names.gain_names(values["controller"])
        for key, raw in point.items():
            if key.startswith("gains."):
                gain = key[len("gains.") :]
                if not any(gain in names.gain_names(k) for k in self.kinds):
                    raise _fail(
                        self.source,
                        f"{where}: unknown gain {gain!r} (allowed for {values['controller']}: "
                        f"{', '.join(available)})",
                    )
                if gain in available:
                    gains[gain] = float(raw)
            elif key.startswith("plant."):
                limit = key[len("plant.") :]
                if limit not in names.PLANT_LIMITS:
                    raise _fail(
                        self.source,
                        f"{where}: unknown plant limit {limit!r} "
                        f"(allowed: {', '.join(names.PLANT_LIMITS)})",
                    )
                if not float(raw) > 0:
                    raise _fail(self.source, f"{where}: {key} = {raw!r} must be > 0")
                limits[limit] = float(raw)
            elif key.startswith("params."):
                params[key[len("params.") :]] = float(raw)
        bench = self._bench(where, values["parameter_set"], params)
        self._maneuver(where, values["maneuver"], values["maneuver_set"], bench)
        self._check_gains(where, values["controller"], gains)
        return RunSpec(index, values, gains, limits, params)

    def _bench(self, where: str, parameter_set: str, params: dict[str, float]) -> BenchParameters:
        key = (parameter_set, tuple(sorted(params.items())))
        if key not in self._params:
            try:
                self._params[key] = bench_parameters(parameter_set, params)
            except ParameterError as error:
                raise _fail(self.source, f"{where}: {error.one_line()}") from None
        return self._params[key]

    def _maneuver(
        self, where: str, maneuver: str, maneuver_set: str, bench: BenchParameters
    ) -> None:
        key = (maneuver, maneuver_set, bench.name)
        if key in self._maneuvers:
            return
        try:
            load_maneuver(maneuver, bench, maneuver_set or None)
        except ManeuverError as error:
            raise _fail(self.source, f"{where}: {str(error).splitlines()[0]}") from None
        self._maneuvers[key] = None

    def _check_gains(self, where: str, kind: str, gains: dict[str, float]) -> None:
        key = (kind, tuple(sorted(gains.items())))
        if key in self._gains:
            return
        mapping: dict[str, object] = {"type": controller_kind(kind).gains_type, **gains}
        try:
            gains_from_mapping(mapping)
        except GainError as error:
            raise _fail(self.source, f"{where}: {'; '.join(error.problems)}") from None
        self._gains[key] = None
