"""One recorded run as arrays: what the identification reads from a bag.

A bag of the bench (recorder, MCAP in rosbag2 layout) holds one
``PlantState`` per plant step k on ``/tirebench/plant_state``: the state at
t_k (ω1, ω2, i, s, λ, μ with its source) and the voltage that was held over
the *previous* interval [t_{k−1}, t_k] (the plant applies the command
answering sample k during [t_k, t_{k+1}] and reports it with sample k + 1).
:attr:`RunRecord.interval_voltage` re-indexes it to the interval that
follows each sample, which is what a model integrating from t_k needs.

The run metadata stored in the bag (``tirebench_run``: parameter set YAML,
maneuver, controller, notes) says which procedure the run was and which bench
the nodes ran with; :attr:`RunRecord.parameters` is that bench, validated by
the plant library's loader.

No rclpy here: reading bags must work without a ROS graph.
"""

from __future__ import annotations

import math
import tempfile
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np
from numpy.typing import NDArray

from tirebench_bag import BagError, MissingTopicError, load_bag
from tirebench_model.parameters import BenchParameters, ParameterError, load_parameter_set

from .friction_replay import ContactMotion

FloatArray = NDArray[np.float64]

PLANT_STATE_TOPIC = "/tirebench/plant_state"

#: PlantState.friction_source values (tirebench_msgs/msg/PlantState FRICTION_*).
FRICTION_SOURCES = {0: "simulated", 1: "estimated", 2: "measured"}


class RunDataError(ValueError):
    """A bag cannot be used as a run (no plant states, gaps, unknown bench)."""


@dataclass
class RunRecord:
    """The signals of one run, sample k at t_k (uniform or not), and what the bag says about it.

    Attributes:
        name: a label (the bag directory's name).
        time: t_k [s], from the samples' bench-time stamps, starting at 0.
        tire_speed: ω1 [rad/s].
        roller_speed: ω2 [rad/s].
        current: i [A].
        interval_voltage: the voltage held over [t_k, t_{k+1}] [V]; the last
            sample's is NaN (no interval follows it).
        slip_velocity: s = R2·ω2 − R1·ω1 [m/s] as the bench computed it.
        slip_ratio: λ [-].
        friction_coefficient: μ [-] as recorded.
        friction_source: ``simulated``, ``estimated`` or ``measured`` (docs/model.md,
            PlantState FRICTION_*): what the recorded μ is.
        normal_load: F_n [N] per sample.
        procedure: the maneuver or procedure name from the run metadata.
        parameters: the bench the run was made with (run metadata), if known.
        notes: the run's notes (tire, surface, bench configuration, ...).
        source: where the record came from (bag path).
    """

    name: str
    time: FloatArray
    tire_speed: FloatArray
    roller_speed: FloatArray
    current: FloatArray
    interval_voltage: FloatArray
    slip_velocity: FloatArray
    slip_ratio: FloatArray
    friction_coefficient: FloatArray
    friction_source: str
    normal_load: FloatArray
    procedure: str = ""
    parameters: BenchParameters | None = None
    notes: dict[str, str] = field(default_factory=dict)
    source: str = ""

    def __post_init__(self) -> None:
        n = np.asarray(self.time).size
        for name in (
            "time",
            "tire_speed",
            "roller_speed",
            "current",
            "interval_voltage",
            "slip_velocity",
            "slip_ratio",
            "friction_coefficient",
            "normal_load",
        ):
            value = np.asarray(getattr(self, name), dtype=float).reshape(-1)
            if value.size != n:
                raise RunDataError(
                    f"run {self.name!r}: '{name}' has {value.size} samples, time has {n}"
                )
            setattr(self, name, value)
        if n < 3:
            raise RunDataError(f"run {self.name!r}: {n} samples; at least 3 are needed")
        if np.any(np.diff(self.time) <= 0.0):
            raise RunDataError(f"run {self.name!r}: sample times must increase strictly")
        if self.friction_source not in FRICTION_SOURCES.values():
            raise RunDataError(
                f"run {self.name!r}: friction source {self.friction_source!r} is not one of "
                f"{', '.join(FRICTION_SOURCES.values())}"
            )

    def __len__(self) -> int:
        return int(self.time.size)

    @property
    def duration(self) -> float:
        return float(self.time[-1] - self.time[0])

    @property
    def sample_period(self) -> float:
        """The median sample spacing [s]."""
        return float(np.median(np.diff(self.time)))

    def motion(self) -> ContactMotion:
        """The contact motion (t, s, ω1, ω2) for replaying friction models."""
        return ContactMotion(self.time, self.slip_velocity, self.tire_speed, self.roller_speed)

    def window(self, start: float, end: float) -> RunRecord:
        """The samples with start ≤ t ≤ end (times kept as they are)."""
        keep = (self.time >= start) & (self.time <= end)
        if np.count_nonzero(keep) < 3:
            raise RunDataError(f"run {self.name!r}: fewer than 3 samples in [{start:g}, {end:g}] s")
        values = {
            name: getattr(self, name)[keep]
            for name in (
                "time",
                "tire_speed",
                "roller_speed",
                "current",
                "interval_voltage",
                "slip_velocity",
                "slip_ratio",
                "friction_coefficient",
                "normal_load",
            )
        }
        return RunRecord(
            name=self.name,
            friction_source=self.friction_source,
            procedure=self.procedure,
            parameters=self.parameters,
            notes=dict(self.notes),
            source=self.source,
            **values,
        )


def parameters_from_yaml_text(text: str, source: str) -> BenchParameters | None:
    """The bench of a parameter-file text (run metadata), or None if there is none or it does not
    load."""
    if not text.strip():
        return None
    with tempfile.TemporaryDirectory() as directory:
        path = Path(directory) / "run_parameters.yaml"
        path.write_text(text, encoding="utf-8")
        try:
            return load_parameter_set(path)
        except ParameterError as error:
            raise RunDataError(
                f"{source}: the run's parameter set does not load: {error}"
            ) from error


def load_run(path: str | Path) -> RunRecord:
    """A run from a bag directory (or ``.mcap`` file) of the bench.

    Raises:
        RunDataError: no plant states, missing steps, or a parameter set that does not load.
    """
    bag_path = Path(path)
    try:
        bag = load_bag(bag_path, topics=[PLANT_STATE_TOPIC], require=[PLANT_STATE_TOPIC])
    except MissingTopicError as error:
        raise RunDataError(f"{bag_path}: not a bench run: {error}") from error
    except BagError as error:
        raise RunDataError(str(error)) from error
    states = bag.topic(PLANT_STATE_TOPIC)
    steps = np.asarray(states["step"], dtype=np.int64)
    # The last message of a step wins (a plant answers each step once; a repeat is a resend).
    order = np.argsort(steps, kind="stable")
    steps_sorted = steps[order]
    last = np.r_[steps_sorted[1:] != steps_sorted[:-1], True]
    index = order[last]
    unique_steps = steps_sorted[last]
    if unique_steps.size and np.any(np.diff(unique_steps) != 1):
        gaps = int(np.sum(np.diff(unique_steps) - 1))
        raise RunDataError(
            f"{bag_path}: {gaps} plant steps are missing between steps {unique_steps[0]} and "
            f"{unique_steps[-1]}; a run with gaps cannot be replayed (record it again)"
        )

    def column(name: str) -> FloatArray:
        return np.asarray(states[name], dtype=float)[index]

    stamp = np.asarray(states.stamp, dtype=float)[index]
    applied = column("applied_voltage")
    source_codes = np.asarray(states["friction_source"], dtype=int)[index]
    codes = sorted(set(source_codes.tolist()))
    if len(codes) != 1 or codes[0] not in FRICTION_SOURCES:
        raise RunDataError(
            f"{bag_path}: friction_source must be one value of {FRICTION_SOURCES} over the run, "
            f"got {codes}"
        )
    run = bag.run
    parameters = (
        parameters_from_yaml_text(run.parameter_set_yaml, str(bag_path))
        if run is not None
        else None
    )
    return RunRecord(
        name=bag_path.name if bag_path.is_dir() else bag_path.stem,
        time=stamp - stamp[0],
        tire_speed=column("tire_speed"),
        roller_speed=column("roller_speed"),
        current=column("current"),
        interval_voltage=np.r_[applied[1:], math.nan],
        slip_velocity=column("slip_velocity"),
        slip_ratio=column("slip_ratio"),
        friction_coefficient=column("friction_coefficient"),
        friction_source=FRICTION_SOURCES[codes[0]],
        normal_load=column("normal_load"),
        procedure=run.maneuver if run is not None else "",
        parameters=parameters,
        notes=dict(run.notes) if run is not None else {},
        source=str(bag_path),
    )
