"""Spot checks over DDS: a sweep run re-run through the nodes in lockstep equals its offline run.

``tirebench sweep --verify K`` chooses K runs that ran (the invalid ones first, so a
run that trips is among them when there is one, then the valid ones, in run order),
and for each starts ``tirebench launch --mode lockstep --record`` with the run's
bench written as a parameter file (its ``params.*`` and plant friction in it), its
maneuver, controller, ``gains.*`` and ``plant.*`` as node parameters
(``controller.gains.<name>``, ``plant.<limit>``), its controller map as
``controller.friction_map.preset`` and ``--cold`` for a cold start.  The recorded
bag is read back and compared with the offline closed loop of the same run:

- the plant states ω1, ω2, i and the controller's command of every step (|Δ| ≤ 1e-9,
  the lockstep test's bound);
- the verdict: valid or not, the invalidating causes and the first step of each.

Event counts are reported, not compared: the lockstep plant also applies the last
command (its state K+1 reports that period), which the offline loop records but does
not apply.
"""

from __future__ import annotations

import math
import os
import subprocess
import sys
from collections.abc import Mapping
from dataclasses import dataclass
from pathlib import Path

import numpy as np
import pandas as pd
import yaml
from numpy.typing import NDArray

from tirebench_bag import Bag, load_bag
from tirebench_bringup.sweep.runs import RunParts, simulate, verdict_of
from tirebench_bringup.sweep.spec import RunSpec, SweepSpec
from tirebench_bringup.verdict import Verdict
from tirebench_model.parameters import BenchParameters, parameters_to_mapping
from tirebench_trajectory.maneuver_presets import default_maneuver_set

TOLERANCE = 1e-9
PLANT_FIELDS = ("tire_speed", "roller_speed", "current")


@dataclass
class VerifyCheck:
    """One run checked over DDS."""

    run: int
    equal: bool
    detail: str
    launch_exit: int
    max_difference: float
    offline_verdict: str
    lockstep_verdict: str

    def line(self) -> str:
        mark = "EQUAL" if self.equal else "DIFFERENT"
        return (
            f"verify run {self.run}: {mark} over DDS (max |diff| {self.max_difference:.3g}, "
            f"launch exit {self.launch_exit}); offline {self.offline_verdict}; "
            f"lockstep {self.lockstep_verdict}" + (f"; {self.detail}" if self.detail else "")
        )


def choose(frame: pd.DataFrame, count: int) -> list[int]:
    """The runs to check: invalid ones first (a trip among them), then valid, in run order."""
    ran = frame[frame["status"] == "ok"]
    invalid = [int(r) for r in ran.loc[~ran["verdict_valid"].fillna(False), "run"]]
    valid = [int(r) for r in ran.loc[ran["verdict_valid"].fillna(False), "run"]]
    first = invalid[: max(1, count // 2)] if invalid else []
    rest = [r for r in valid + invalid if r not in first]
    return sorted((first + rest)[:count])


def parameter_file(params: BenchParameters, path: Path) -> Path:
    """The run's bench as a parameter file the nodes read (the one YAML format)."""
    path.parent.mkdir(parents=True, exist_ok=True)
    path.write_text(
        yaml.safe_dump({"/**": {"ros__parameters": parameters_to_mapping(params)}}),
        encoding="utf-8",
    )
    return path


def launch_arguments(run: RunSpec, parts: RunParts, directory: Path, spec: SweepSpec) -> list[str]:
    """``tirebench launch`` arguments for a lockstep run of ``run`` (module docstring)."""
    params = parts["params"]
    v = run.values
    args = [
        "--maneuver",
        v["maneuver"],
        "--maneuver-set",
        v["maneuver_set"] or default_maneuver_set(params.name),
        "--params",
        str(parameter_file(params, directory / "params.yaml")),
        "--controller",
        v["controller"],
        "--mode",
        "lockstep",
        "--period",
        repr(spec.control_period),
        "--max-share",
        repr(spec.max_share),
        "--record",
        str(directory / "bag"),
        "--run-dir",
        str(directory / "logs"),
        "--no-ros2-cli",
    ]
    if v["start"] == "cold":
        args.append("--cold")
    if v["controller_friction"]:
        args += ["--set", f"controller.friction_map.preset:={v['controller_friction']}"]
    for name, value in run.gains.items():
        args += ["--set", f"controller.gains.{name}:={value!r}"]
    for name, value in run.limits.items():
        args += ["--set", f"plant.{name}:={value!r}"]
    return args


def _by_step(bag: Bag, topic: str, field: str, steps: int) -> np.ndarray:
    data = bag.topic(topic)
    index = {int(k): i for i, k in enumerate(data["step"])}
    missing = [k for k in range(steps) if k not in index]
    if missing:
        raise ValueError(f"{topic}: {len(missing)} steps missing from the bag (first {missing[0]})")
    return np.asarray(data[field], dtype=float)[[index[k] for k in range(steps)]]


def compare(
    series: Mapping[str, NDArray[np.float64]], offline: Verdict, bag: Bag
) -> tuple[list[str], float, str]:
    """Differences between a run's offline series and verdict and its recorded bag.

    Returns (problems, the largest |difference| of the compared series, the bag's verdict
    headline or "n/a"); no problem means equal (module docstring).
    """
    steps = len(series["time"])
    problems: list[str] = []
    worst = 0.0
    try:
        pairs = [("/tirebench/plant_state", f, f) for f in PLANT_FIELDS]
        pairs.append(("/tirebench/controller_state", "voltage", "voltage_command"))
        for topic, field, name in pairs:
            difference = float(np.max(np.abs(_by_step(bag, topic, field, steps) - series[name])))
            worst = max(worst, difference) if math.isfinite(difference) else math.inf
            if not difference <= TOLERANCE:
                problems.append(f"{field} differs by {difference:.3g}")
    except (ValueError, KeyError) as error:
        problems.append(str(error))
        worst = math.nan
    lockstep = bag.verdict
    if lockstep is None:
        problems.append("the bag holds no verdict")
        return problems, worst, "n/a"
    if lockstep.valid != offline.valid:
        problems.append(f"verdict valid {lockstep.valid} over DDS, {offline.valid} offline")
    firsts_dds = {
        e.cause: e.first_step for e in lockstep.events if e.cause in lockstep.invalidating
    }
    firsts_offline = {
        e.cause: e.first_step for e in offline.events if e.cause in offline.invalidating
    }
    if firsts_dds != firsts_offline:
        problems.append(
            f"invalidating causes/first steps {firsts_dds} over DDS, {firsts_offline} offline"
        )
    return problems, worst, lockstep.headline()


def verify_run(
    run: RunSpec,
    spec: SweepSpec,
    directory: Path,
    env: dict[str, str] | None = None,
    timeout: float = 300.0,
) -> VerifyCheck:
    """Launch ``run`` in lockstep, read its bag, compare with the offline run (module docstring)."""
    parts = simulate(run, spec.control_period)
    result = parts["result"]
    if result is None:
        return VerifyCheck(
            run.index, False, "infeasible: nothing to verify", -1, math.nan, "n/a", "n/a"
        )
    offline = verdict_of(result.series, parts["fault_steps"], parts["limits"], spec.max_share)
    directory.mkdir(parents=True, exist_ok=True)
    environment = dict(os.environ if env is None else env)
    environment["ROS_AUTOMATIC_DISCOVERY_RANGE"] = "LOCALHOST"  # DDS never leaves loopback
    command = [
        sys.executable,
        "-m",
        "tirebench_bringup.launcher",
        *launch_arguments(run, parts, directory, spec),
    ]
    try:
        launched = subprocess.run(
            command, env=environment, capture_output=True, text=True, timeout=timeout, check=False
        )
    except subprocess.TimeoutExpired:
        return VerifyCheck(
            run.index,
            False,
            f"launch timed out after {timeout:g} s",
            -1,
            math.nan,
            offline.headline(),
            "n/a",
        )
    (directory / "launch.log").write_text(launched.stdout + launched.stderr, encoding="utf-8")
    try:
        bag = load_bag(directory / "bag")
    except Exception as error:  # no bag is a failed check, named
        tail = (launched.stdout + launched.stderr).strip().splitlines()[-1:] or [""]
        return VerifyCheck(
            run.index,
            False,
            f"no bag ({error}); launch: {tail[0]}",
            launched.returncode,
            math.nan,
            offline.headline(),
            "n/a",
        )
    problems, worst, lockstep_text = compare(result.series, offline, bag)
    return VerifyCheck(
        run.index,
        not problems,
        "; ".join(problems),
        launched.returncode,
        worst,
        offline.headline(),
        lockstep_text,
    )


def verify_runs(
    spec: SweepSpec,
    frame: pd.DataFrame,
    count: int,
    directory: Path,
    env: dict[str, str] | None = None,
) -> list[VerifyCheck]:
    """``--verify K``: :func:`choose` K runs and :func:`verify_run` each, one at a time."""
    by_index = {run.index: run for run in spec.runs}
    return [
        verify_run(by_index[index], spec, directory / f"run{index}", env)
        for index in choose(frame, count)
    ]
