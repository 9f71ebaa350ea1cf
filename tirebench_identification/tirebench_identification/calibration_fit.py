"""Bench calibration from the open-loop procedures: R, L; K_f, K_m, B; I2, C_ax, B2.

Each fit uses one procedure of ``procedures/calibration.yaml`` (recognised
by the prefix of its name, :func:`.procedures.calibration_kind`) and the
results of the ones before it (docs/model.md §2 equations throughout):

``locked_rotor`` → R, L
    Tire clamped (ω1 = 0, no back-EMF): L·di/dt = V − R·i.  With the voltage
    held over each sample interval the response is exact:
    i_{k+1} = e^{−Rh/L}·i_k + (1 − e^{−Rh/L})·V_k/R, simulated from the first
    sample and fitted to the measured current (output error).

``free_spin`` → K_f, K_m, B (given R, L and the tire-axis inertia I1 + J_m)
    Tire lifted (no contact force): L·di/dt = V − R·i − K_f·ω1,
    (I1 + J_m)·dω1/dt = K_m·i − B·ω1 — linear, so its exact zero-order-hold
    discretisation (matrix exponential of the augmented system) is simulated
    from the first sample and fitted to the measured current and tire speed,
    each scaled by its own noise level.  Torques enter only divided by the
    inertia, so one absolute reference is needed: I1 + J_m is taken as known
    (I1 = ½·m1·R1², thesis (4.68), J_m from the motor's data sheet); K_m and B
    are in error by the same factor as that inertia.

``coast_down`` → I2, C_ax, B2 (given K_m, B, I1 + J_m)
    Tire on the roller, spin-up under a voltage, then 0 V.  The contact force
    is known from the tire's side, μ·F_n·R1 = (I1 + J_m)·dω1/dt − K_m·i + B·ω1,
    so the roller's equation I2·dω2/dt + C_ax·R2³·ω2|ω2| + B2·ω2 = −μ·F_n·R2
    is linear in (I2, C_ax, B2) and needs no friction model.  It is used
    averaged over each sample interval (dω/dt → Δω/h exactly; i, ω and the
    load by the trapezoid rule) and smoothed with a Hann window of
    ``smoothing_time`` (differentiating encoder speeds needs it; the same
    window on both sides keeps the equation exact), then solved by least
    squares at points a window apart.  Intervals next to a voltage switch
    (where the trapezoid rule misses the current's fast rise) are left out.

Uncertainties: as every fit here (:mod:`.least_squares`), conditional on the
earlier steps' values (their errors are not propagated; each step's own
standard errors say how well it is determined).  Values a parameter file
cannot hold (a small negative B2, a K_f the data cannot determine) are
reported as estimated and written as the nearest allowed value or the
nominal one, with a note (:func:`calibrated_parameters`).
"""

from __future__ import annotations

import dataclasses
import math
from collections.abc import Sequence
from dataclasses import dataclass, field

import numpy as np
from numpy.typing import NDArray
from scipy.linalg import expm

from tirebench_model.parameters import BenchParameters

from .friction_observation import hann_kernel
from .least_squares import LeastSquaresResult, fit_least_squares
from .linear_recurrence import solve_decaying_recurrence
from .procedures import calibration_kind
from .run_data import RunRecord

FloatArray = NDArray[np.float64]

DEFAULT_COAST_SMOOTHING_TIME = 0.2


class CalibrationError(ValueError):
    """A calibration cannot be run on the given runs."""


@dataclass(frozen=True)
class CalibratedValue:
    """One calibrated bench parameter.

    Attributes:
        name: the parameter-file key (``armature_resistance``, ...).
        symbol, unit: as in docs/model.md §1.
        value, standard_error: the estimate.
        procedure: the run it comes from.
    """

    name: str
    symbol: str
    unit: str
    value: float
    standard_error: float
    procedure: str

    def describe(self) -> str:
        error = (
            f" ± {self.standard_error:.3g}"
            if math.isfinite(self.standard_error)
            else " (standard error n/a)"
        )
        relative = (
            f" ({100 * self.standard_error / abs(self.value):.2g} %)"
            if math.isfinite(self.standard_error) and self.value
            else ""
        )
        return (
            f"{self.symbol:>6} = {self.value:.6g}{error} {self.unit}{relative}   [{self.procedure}]"
        )


@dataclass
class CalibrationStep:
    """The fit of one procedure.

    Attributes:
        procedure: ``locked_rotor``, ``free_spin`` or ``coast_down``.
        run: the run fitted.
        values: the calibrated parameters.
        solution: the least-squares result.
        rms: RMS residual per fitted signal, in its units.
        notes: assumptions and remarks.
    """

    procedure: str
    run: RunRecord
    values: list[CalibratedValue]
    solution: LeastSquaresResult
    rms: dict[str, float]
    notes: list[str] = field(default_factory=list)

    def report(self) -> str:
        lines = [
            f"{self.procedure} (run {self.run.name}, {len(self.run)} samples, "
            f"{self.run.duration:.3g} s)"
        ]
        lines += ["  " + v.describe() for v in self.values]
        lines.append(
            "  RMS residual "
            + ", ".join(f"{k} {v:.3g}" for k, v in self.rms.items())
            + f"; residual variance s² = {self.solution.residual_variance:.3g}, τ = "
            f"{self.solution.autocorrelation_time:.2f}"
        )
        lines += ["  note: " + n for n in self.notes]
        return "\n".join(lines)


def _values(
    names: Sequence[tuple[str, str, str]], solution: LeastSquaresResult, procedure: str
) -> list[CalibratedValue]:
    errors = solution.standard_errors
    return [
        CalibratedValue(name, symbol, unit, float(solution.x[k]), float(errors[k]), procedure)
        for k, (name, symbol, unit) in enumerate(names)
    ]


def _noise_level(signal: FloatArray) -> float:
    """σ of white noise on a smooth signal, from its second differences: var(Δ²x) = 6σ²."""
    second = np.diff(signal, 2)
    return float(max(1e-12, np.sqrt(np.median(second * second) / 0.4549 / 6.0)))


def _check_voltage(run: RunRecord) -> FloatArray:
    voltage = run.interval_voltage[:-1]
    if not np.all(np.isfinite(voltage)):
        raise CalibrationError(
            f"run {run.name!r}: the applied voltage is missing for some intervals"
        )
    return voltage


# ---------------------------------------------------------------------------
# locked rotor


def locked_rotor_current(
    time: FloatArray,
    voltage: FloatArray,
    resistance: float,
    inductance: float,
    initial_current: float,
) -> FloatArray:
    """i(t_k) of L·di/dt = V − R·i with V held over each interval (exact; ω1 = 0)."""
    h = np.diff(time)
    x = resistance * h / inductance
    forcing = -np.expm1(-x) * voltage / resistance
    return solve_decaying_recurrence(x, forcing, initial_current)


def fit_locked_rotor(run: RunRecord, nominal: BenchParameters) -> CalibrationStep:
    """R and L from a locked-rotor run (module docstring); ``nominal`` gives the start values."""
    voltage = _check_voltage(run)
    if np.ptp(voltage) <= 0.0:
        raise CalibrationError(f"run {run.name!r}: a locked-rotor test needs voltage steps")
    moving = float(np.max(np.abs(run.tire_speed)))
    if moving > 1.0:
        raise CalibrationError(
            f"run {run.name!r}: the tire turns (|ω1| up to {moving:.3g} rad/s); "
            "a locked-rotor test needs it held"
        )
    start = np.array([nominal.armature_resistance, nominal.armature_inductance])

    def residual(x: FloatArray) -> FloatArray:
        return (
            locked_rotor_current(run.time, voltage, x[0], x[1], float(run.current[0])) - run.current
        )

    solution = fit_least_squares(residual, start, np.array([1e-3, 1e-7]), np.array([1e4, 10.0]))
    current = locked_rotor_current(
        run.time, voltage, solution.x[0], solution.x[1], float(run.current[0])
    )
    notes = [
        f"tire speed during the test below {moving:.2g} rad/s: its back-EMF (K_f·ω1) is neglected"
    ]
    return CalibrationStep(
        "locked_rotor",
        run,
        _values(
            [("armature_resistance", "R", "Ω"), ("armature_inductance", "L", "H")],
            solution,
            run.name,
        ),
        solution,
        {"current [A]": float(np.sqrt(np.mean((current - run.current) ** 2)))},
        notes,
    )


# ---------------------------------------------------------------------------
# free spin


def free_spin_response(
    time: FloatArray,
    voltage: FloatArray,
    resistance: float,
    inductance: float,
    back_emf: float,
    torque_constant: float,
    viscous: float,
    inertia: float,
    initial: tuple[float, float],
) -> tuple[FloatArray, FloatArray]:
    """(i(t_k), ω1(t_k)) of the free motor and tire (module docstring), exact for a held voltage."""
    a = np.array(
        [
            [-resistance / inductance, -back_emf / inductance],
            [torque_constant / inertia, -viscous / inertia],
        ]
    )
    b = np.array([1.0 / inductance, 0.0])
    steps = np.diff(time)
    current = np.empty(time.size)
    speed = np.empty(time.size)
    i, w = initial
    current[0], speed[0] = i, w
    transitions: dict[float, tuple[np.ndarray, np.ndarray]] = {}
    for k, h in enumerate(steps):
        key = round(float(h), 15)
        if key not in transitions:
            augmented = np.zeros((3, 3))
            augmented[:2, :2] = a * h
            augmented[:2, 2] = b * h
            exponential = expm(augmented)
            transitions[key] = (exponential[:2, :2], exponential[:2, 2])
        phi, gamma = transitions[key]
        v = voltage[k]
        i, w = (
            phi[0, 0] * i + phi[0, 1] * w + gamma[0] * v,
            phi[1, 0] * i + phi[1, 1] * w + gamma[1] * v,
        )
        current[k + 1], speed[k + 1] = i, w
    return current, speed


def fit_free_spin(
    run: RunRecord, nominal: BenchParameters, resistance: float, inductance: float
) -> CalibrationStep:
    """K_f, K_m and B from a free-spin run, given R, L and ``nominal``'s I1 + J_m (module
    docstring)."""
    voltage = _check_voltage(run)
    if np.ptp(voltage) <= 0.0:
        raise CalibrationError(f"run {run.name!r}: a free-spin test needs voltage steps")
    inertia = nominal.tire_axis_inertia
    sigma_i, sigma_w = _noise_level(run.current), _noise_level(run.tire_speed)
    initial = (float(run.current[0]), float(run.tire_speed[0]))

    def residual(x: FloatArray) -> FloatArray:
        i, w = free_spin_response(
            run.time, voltage, resistance, inductance, x[0], x[1], x[2], inertia, initial
        )
        return np.concatenate(((i - run.current) / sigma_i, (w - run.tire_speed) / sigma_w))

    # The tire-speed data determine the tire-axis constants n·K_f, n·K_m (gear ratio n).
    start = np.array(
        [
            nominal.tire_axis_back_emf_constant,
            nominal.tire_axis_torque_constant,
            nominal.tire_viscous_friction,
        ]
    )
    solution = fit_least_squares(
        residual,
        start,
        np.array([-10.0, 1e-6, -10.0]),
        np.array([100.0, 100.0, 10.0]),
        segments=[len(run), len(run)],
    )
    back_emf, torque_constant, viscous = (float(v) for v in solution.x)
    i, w = free_spin_response(
        run.time,
        voltage,
        resistance,
        inductance,
        back_emf,
        torque_constant,
        viscous,
        inertia,
        initial,
    )
    notes = [
        f"tire-axis inertia I1 + J_m = {inertia:.6g} kg·m² taken as known (parameter set "
        f"{nominal.name!r}); K_m and B scale with it",
        f"R = {resistance:.6g} Ω and L = {inductance:.6g} H from the locked-rotor test",
    ]
    values = _values(
        [
            ("back_emf_constant", "K_f", "V·s/rad"),
            ("torque_constant", "K_m", "N·m/A"),
            ("tire_viscous_friction", "B", "N·m·s/rad"),
        ],
        solution,
        run.name,
    )
    # Written back as the motor-side K_f, K_m (the parameter-file keys): n·K / n.
    n = nominal.gear_ratio
    values[:2] = [
        dataclasses.replace(v, value=v.value / n, standard_error=v.standard_error / n)
        for v in values[:2]
    ]
    return CalibrationStep(
        "free_spin",
        run,
        values,
        solution,
        {
            "current [A]": float(np.sqrt(np.mean((i - run.current) ** 2))),
            "tire speed [rad/s]": float(np.sqrt(np.mean((w - run.tire_speed) ** 2))),
        },
        notes,
    )


# ---------------------------------------------------------------------------
# coast-down


def _interval_mean(x: FloatArray) -> FloatArray:
    return 0.5 * (x[1:] + x[:-1])


def fit_coast_down(
    run: RunRecord,
    nominal: BenchParameters,
    torque_constant: float,
    tire_viscous: float,
    *,
    smoothing_time: float = DEFAULT_COAST_SMOOTHING_TIME,
) -> CalibrationStep:
    """I2, C_ax and B2 from a coast-down run, given the tire-axis n·K_m, B and ``nominal``'s
    I1 + n²·J_m, R1, R2 (module docstring)."""
    voltage = _check_voltage(run)
    r1, r2, inertia = nominal.tire_radius, nominal.roller_radius, nominal.tire_axis_inertia
    h = np.diff(run.time)
    width = int(round(smoothing_time / run.sample_period))
    width += 1 - width % 2
    kernel = hann_kernel(max(1, width))
    if h.size < 3 * kernel.size:
        raise CalibrationError(
            f"run {run.name!r} is too short for a {smoothing_time:g} s smoothing window"
        )
    w1, w2 = run.tire_speed, run.roller_speed
    contact = (
        inertia * np.diff(w1) / h
        - torque_constant * _interval_mean(run.current)
        + tire_viscous * _interval_mean(w1)
    )
    target = -(r2 / r1) * contact
    columns = [np.diff(w2) / h, r2**3 * _interval_mean(w2 * np.abs(w2)), _interval_mean(w2)]
    switches = np.flatnonzero(np.diff(voltage) != 0.0)
    good = np.ones(h.size, dtype=bool)
    for k in switches:
        good[max(0, k - 1) : k + 4] = False

    def smooth(x: FloatArray) -> FloatArray:
        return np.convolve(x, kernel, mode="valid")

    usable = smooth(good.astype(float)) > 1.0 - 1e-9
    keep = np.flatnonzero(usable)[:: kernel.size]
    if keep.size < 10:
        raise CalibrationError(
            f"run {run.name!r}: fewer than 10 usable points for the coast-down regression"
        )
    y = smooth(target)[keep]
    x = np.column_stack([smooth(c)[keep] for c in columns])
    if np.ptp(x[:, 0]) <= 0.0:
        raise CalibrationError(f"run {run.name!r}: the roller does not accelerate or decelerate")
    scale = np.std(y) or 1.0

    def residual(theta: FloatArray) -> FloatArray:
        return (x @ theta - y) / scale

    start = np.array(
        [nominal.roller_inertia, nominal.load_coefficient, nominal.roller_viscous_friction]
    )
    infinite = np.full(3, np.inf)
    solution = fit_least_squares(residual, start, -infinite, infinite)
    notes = [
        f"contact force from the tire side with K_m = {torque_constant:.6g} N·m/A, B = "
        f"{tire_viscous:.6g} "
        f"N·m·s/rad, I1 + J_m = {inertia:.6g} kg·m²; smoothing window {kernel.size} samples"
    ]
    return CalibrationStep(
        "coast_down",
        run,
        _values(
            [
                ("roller_inertia", "I2", "kg·m²"),
                ("load_coefficient", "C_ax", "N·s²/m²"),
                ("roller_viscous_friction", "B2", "N·m·s/rad"),
            ],
            solution,
            run.name,
        ),
        solution,
        {"roller torque [N·m]": float(np.sqrt(np.mean((x @ solution.x - y) ** 2)))},
        notes,
    )


# ---------------------------------------------------------------------------
# the chain


@dataclass
class BenchCalibration:
    """The calibration of a bench from its procedure runs.

    Attributes:
        nominal: the parameter set the calibration starts from (and keeps what it does not
        calibrate).
        steps: the fits, in order.
        parameters: the calibrated bench (values a parameter file cannot hold replaced, see
        ``notes``).
        notes: what was written differently from the estimate, and why.
    """

    nominal: BenchParameters
    steps: list[CalibrationStep]
    parameters: BenchParameters
    notes: list[str]

    def value(self, name: str) -> CalibratedValue:
        for step in self.steps:
            for value in step.values:
                if value.name == name:
                    return value
        raise KeyError(f"{name!r} was not calibrated")

    def report(self) -> str:
        lines = [f"calibration of {self.nominal.name!r} from {len(self.steps)} procedure run(s)"]
        lines += [step.report() for step in self.steps]
        lines += ["note: " + n for n in self.notes]
        return "\n".join(lines)


_WRITE_RULES = {
    # name: (lower bound allowed in a parameter file, strictly positive?)
    "armature_resistance": (0.0, True),
    "armature_inductance": (0.0, True),
    "back_emf_constant": (0.0, True),
    "torque_constant": (0.0, True),
    "tire_viscous_friction": (0.0, False),
    "roller_inertia": (0.0, True),
    "load_coefficient": (0.0, False),
    "roller_viscous_friction": (0.0, False),
}


def calibrated_parameters(
    nominal: BenchParameters, steps: Sequence[CalibrationStep], name: str | None = None
) -> tuple[BenchParameters, list[str]]:
    """``nominal`` with the calibrated values; values outside a parameter's range are replaced,
    with a note.

    A value below zero but within 3 standard errors of it is written as 0 (for
    parameters allowed to be 0) — the data are consistent with none; a
    strictly positive parameter whose estimate is not positive, or whose
    standard error is undetermined or as large as the value (the data do not
    determine it: K_f on `bench`, whose back-EMF is below the current
    sensor's resolution), keeps its nominal value.
    """
    values: dict[str, float] = {}
    notes: list[str] = []
    for step in steps:
        for v in step.values:
            low, strict = _WRITE_RULES[v.name]
            determined = math.isfinite(v.standard_error) and v.standard_error < abs(v.value)
            if strict and (v.value <= low or not determined):
                why = (
                    "not positive"
                    if v.value <= low
                    else "not determined by the data (standard error ≥ value)"
                )
                notes.append(
                    f"{v.symbol} = {v.value:.4g} ± {v.standard_error:.2g} from {v.procedure} is "
                    f"{why}: "
                    f"kept the nominal {getattr(nominal, v.name):g} {v.unit}"
                )
                continue
            if not strict and v.value < low:
                if math.isfinite(v.standard_error) and v.value >= low - 3.0 * v.standard_error:
                    notes.append(
                        f"{v.symbol} = {v.value:.3g} ± {v.standard_error:.2g} from {v.procedure} "
                        "is "
                        f"consistent with 0: written as 0 {v.unit}"
                    )
                    values[v.name] = low
                else:
                    notes.append(
                        f"{v.symbol} = {v.value:.4g} from {v.procedure} is negative beyond its "
                        "error: "
                        f"kept the nominal {getattr(nominal, v.name):g} {v.unit} (check the run)"
                    )
                continue
            values[v.name] = v.value
    # values holds only float fields of BenchParameters (the calibrated quantities' names).
    calibrated = dataclasses.replace(nominal, name=name or f"{nominal.name}_calibrated", **values)  # type: ignore[arg-type]
    if (motor_note := calibrated.motor_note()) is not None:
        notes.append(motor_note)
    return calibrated, notes


def calibrate_bench(
    runs: Sequence[RunRecord], nominal: BenchParameters, *, name: str | None = None
) -> BenchCalibration:
    """Run the fits of the module docstring on whichever procedures ``runs`` contain (by their
    procedure name).

    Raises:
        CalibrationError: a procedure appears twice, or none is recognised.
    """
    by_procedure: dict[str, RunRecord] = {}
    unknown: list[str] = []
    for run in runs:
        kind = calibration_kind(run.procedure)
        if kind is None:
            unknown.append(f"{run.name} ({run.procedure or 'no procedure name'})")
            continue
        if kind in by_procedure:
            raise CalibrationError(
                f"two {kind} runs: {by_procedure[kind].name} and {run.name}; give one of each"
            )
        by_procedure[kind] = run
    known = [p for p in ("locked_rotor", "free_spin", "coast_down") if p in by_procedure]
    if not known:
        raise CalibrationError(
            "no calibration run among "
            + ", ".join(unknown)
            + "; expected procedures locked_rotor, free_spin, coast_down (calibration.yaml)"
        )
    steps: list[CalibrationStep] = []
    notes: list[str] = [f"not a calibration run, ignored: {item}" for item in unknown]
    resistance, inductance = nominal.armature_resistance, nominal.armature_inductance
    # fit_coast_down takes the tire-axis n·K_m.
    torque_constant, viscous = nominal.tire_axis_torque_constant, nominal.tire_viscous_friction
    if "locked_rotor" in by_procedure:
        step = fit_locked_rotor(by_procedure["locked_rotor"], nominal)
        steps.append(step)
        resistance, inductance = (float(v.value) for v in step.values)
    elif "free_spin" in by_procedure:
        notes.append(
            f"no locked-rotor run: the free-spin fit uses the nominal R = {resistance:g} Ω, L = "
            f"{inductance:g} H"
        )
    if "free_spin" in by_procedure:
        step = fit_free_spin(by_procedure["free_spin"], nominal, resistance, inductance)
        steps.append(step)
        torque_constant = step.values[1].value * nominal.gear_ratio
        viscous = step.values[2].value
    elif "coast_down" in by_procedure:
        notes.append(
            f"no free-spin run: the coast-down fit uses the nominal K_m = {torque_constant:g} "
            "N·m/A, "
            f"B = {viscous:g} N·m·s/rad"
        )
    if "coast_down" in by_procedure:
        steps.append(fit_coast_down(by_procedure["coast_down"], nominal, torque_constant, viscous))
    parameters, write_notes = calibrated_parameters(nominal, steps, name)
    return BenchCalibration(nominal, steps, parameters, notes + write_notes)
