"""The test procedures: what to run on the bench to identify its friction and calibrate it.

Two shipped files, both package data of this package:

``procedures/identification.yaml``
    Slip-commanded maneuvers (slow slip sweeps in traction and braking from
    several speeds, slip steps and reversals) in the maneuver-set format of
    :mod:`tirebench_trajectory.maneuver_presets` — the trajectory node runs
    them as they are (``-p maneuver_set:=<file> -p maneuver:=<name>``).
    :func:`identification_procedures` loads them.

``procedures/calibration.yaml``
    Open-loop voltage profiles with the bench in a mechanical configuration
    (tire clamped, tire lifted, tire on the roller): the locked-rotor test,
    the free-spin (no-load speed) test and the coast-down.  They cannot be
    expressed as maneuvers (those go through the slip controller), so they
    are :class:`CalibrationProcedure` records; :mod:`.simulated_runs` runs them
    through the plant library's offline simulation, and on the real bench
    they are run open loop (docs/identification.md).

Every procedure has a description saying what it needs from the bench and
how long it runs.
"""

from __future__ import annotations

import dataclasses
import math
from collections.abc import Mapping
from dataclasses import dataclass
from importlib import resources
from pathlib import Path

import numpy as np
import yaml

from tirebench_model.parameters import BenchParameters
from tirebench_trajectory.maneuver_presets import Maneuver, load_maneuver_set

CONFIGURATIONS = ("tire_clamped", "tire_lifted", "contact")
# : The clamp: the tire axis's inertia multiplied by this (the tire then moves < 1e-5 rad/s in a
# test).
CLAMP_INERTIA_FACTOR = 1e6
# : A lifted tire's normal load [N] (the validator needs F_n > 0; the contact force is then
# negligible).
LIFTED_NORMAL_LOAD = 1e-9
# : The calibration procedures, in the order their fits use each other; a procedure's name starts
# with one
#: of these (variants for other motors add a suffix, e.g. ``coast_down_24v``).
CALIBRATION_PROCEDURES = ("locked_rotor", "free_spin", "coast_down")


def calibration_kind(procedure_name: str) -> str | None:
    """Which calibration a procedure name is (its prefix), or None."""
    for kind in CALIBRATION_PROCEDURES:
        if procedure_name == kind or procedure_name.startswith(kind + "_"):
            return kind
    return None


class ProcedureError(ValueError):
    """A procedure file or definition is wrong; the message names the file and key."""


def procedures_directory() -> Path:
    """The shipped ``procedures`` data directory."""
    return Path(str(resources.files("tirebench_identification").joinpath("procedures")))


def identification_procedures_path() -> Path:
    return procedures_directory() / "identification.yaml"


def calibration_procedures_path() -> Path:
    return procedures_directory() / "calibration.yaml"


def identification_procedures(path: str | Path | None = None) -> dict[str, Maneuver]:
    """The slip-commanded identification maneuvers (default: the shipped file)."""
    return load_maneuver_set(Path(path) if path is not None else identification_procedures_path())


@dataclass(frozen=True)
class CalibrationProcedure:
    """An open-loop voltage profile in a bench configuration (module docstring).

    Attributes:
        name: its key in the file.
        description: what it identifies, what it needs, how long it runs.
        configuration: ``tire_clamped``, ``tire_lifted`` or ``contact``.
        duration: [s].
        switch_times: [s], increasing; ``switch_voltages[k]`` [V] holds from
            ``switch_times[k]`` on (0 V before the first).
        initial_roller_speed: roller surface speed at the start [m/s] (the tire
            rolls with it, no slip); 0 for the shipped procedures.
    """

    name: str
    description: str
    configuration: str
    duration: float
    switch_times: tuple[float, ...]
    switch_voltages: tuple[float, ...]
    initial_roller_speed: float = 0.0

    def __post_init__(self) -> None:
        where = f"calibration procedure {self.name!r}"
        if self.configuration not in CONFIGURATIONS:
            raise ProcedureError(
                f"{where}: configuration must be one of {CONFIGURATIONS}, got "
                f"{self.configuration!r}"
            )
        if not (math.isfinite(self.duration) and self.duration > 0.0):
            raise ProcedureError(f"{where}: duration must be > 0 s, got {self.duration!r}")
        if len(self.switch_times) != len(self.switch_voltages) or not self.switch_times:
            raise ProcedureError(f"{where}: voltage needs as many times as values (at least one)")
        times = np.asarray(self.switch_times, dtype=float)
        if (
            np.any(~np.isfinite(times))
            or np.any(np.diff(times) <= 0.0)
            or times[0] < 0.0
            or times[-1] >= self.duration
        ):
            raise ProcedureError(
                f"{where}: voltage times must increase within [0, duration), got "
                f"{list(self.switch_times)}"
            )
        if not all(math.isfinite(v) for v in self.switch_voltages):
            raise ProcedureError(f"{where}: voltage values must be finite numbers of volts")
        if self.configuration != "contact" and self.initial_roller_speed != 0.0:
            raise ProcedureError(
                f"{where}: an initial roller speed needs the tire on the roller (configuration "
                "contact)"
            )

    def voltage(self, time: float) -> float:
        """The commanded voltage at t [s]."""
        index = int(np.searchsorted(self.switch_times, time, side="right")) - 1
        return float(self.switch_voltages[index]) if index >= 0 else 0.0

    def configured_bench(self, params: BenchParameters) -> BenchParameters:
        """``params`` in this procedure's mechanical configuration (module docstring of the YAML
        file)."""
        if self.configuration == "tire_clamped":
            # Nothing moves, so the contact carries nothing that matters; without its load the
            # simulation also avoids the friction maps' unbounded slope at standstill.
            return dataclasses.replace(
                params,
                name=f"{params.name} (tire clamped)",
                tire_inertia=params.tire_inertia * CLAMP_INERTIA_FACTOR,
                motor_inertia=params.motor_inertia * CLAMP_INERTIA_FACTOR,
                normal_load=LIFTED_NORMAL_LOAD,
            )
        if self.configuration == "tire_lifted":
            return dataclasses.replace(
                params, name=f"{params.name} (tire lifted)", normal_load=LIFTED_NORMAL_LOAD
            )
        return params

    def max_abs_voltage(self) -> float:
        return max(abs(v) for v in self.switch_voltages)


def _procedure(name: str, spec: object, source: str) -> CalibrationProcedure:
    where = f"{source}: procedures.{name}"
    if not isinstance(spec, Mapping):
        raise ProcedureError(f"{where}: must be a mapping, got {spec!r}")
    allowed = {"description", "configuration", "duration", "voltage", "initial_roller_speed"}
    unknown = sorted(set(spec) - allowed)
    if unknown:
        raise ProcedureError(
            f"{where}: unknown key(s) {', '.join(unknown)} (allowed: {', '.join(sorted(allowed))})"
        )
    voltage = spec.get("voltage")
    if not isinstance(voltage, Mapping) or set(voltage) != {"times", "values"}:
        raise ProcedureError(
            f"{where}.voltage: must be a mapping with 'times' and 'values', got {voltage!r}"
        )
    try:
        return CalibrationProcedure(
            name=name,
            description=str(spec.get("description", "")),
            configuration=str(spec.get("configuration")),
            duration=float(spec.get("duration", math.nan)),
            switch_times=tuple(float(t) for t in voltage["times"]),
            switch_voltages=tuple(float(v) for v in voltage["values"]),
            initial_roller_speed=float(spec.get("initial_roller_speed", 0.0)),
        )
    except (TypeError, ValueError) as error:
        if isinstance(error, ProcedureError):
            raise ProcedureError(f"{source}: {error}") from None
        raise ProcedureError(f"{where}: {error}") from error


def calibration_procedures(path: str | Path | None = None) -> dict[str, CalibrationProcedure]:
    """The open-loop calibration procedures (default: the shipped file)."""
    file = Path(path) if path is not None else calibration_procedures_path()
    try:
        document = yaml.safe_load(file.read_text(encoding="utf-8"))
    except (OSError, yaml.YAMLError) as error:
        raise ProcedureError(f"{file}: cannot read: {error}") from error
    if (
        not isinstance(document, Mapping)
        or not isinstance(document.get("procedures"), Mapping)
        or len(document) != 1
    ):
        raise ProcedureError(
            f"{file}: must hold exactly one mapping 'procedures:' of named procedures"
        )
    return {
        str(name): _procedure(str(name), spec, str(file))
        for name, spec in document["procedures"].items()
    }
