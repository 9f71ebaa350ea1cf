"""Feasibility of a maneuver before anything runs (docs/model.md §4, last paragraphs).

Over the whole maneuver, on the control step grid, each limit is checked
sample by sample and reported with its worst margin and the time it occurs:

``friction``  |μ_d| ≤ |peak of μ̂_ss| at ω2d — the demand must lie on the
              stable branch.  Enforced for speed-commanded maneuvers; for
              slip-commanded ones the slip is commanded directly and the
              unstable branch is a legitimate target, so it is reported only.
``voltage``   |V_ed| ≤ V_s.
``current``   |i_ad| ≤ i_max.

margin = limit − demand (negative: violated); relative margin = margin/limit.
The peak at every sample comes from the trajectory's peak table; the worst
sample is re-evaluated with the exact peak.

Findings specific to the maneuver: a degenerate inversion (the thesis's
lumped map, explained in plain words), the non-conservative motor (K_f ≠ K_m,
with the maneuver's own shaft and electrical power), the instants where s_d
crosses zero (and the size of the jump of V_ed there), a controller map that
differs from the plant's friction model.  Then the parameter set's
consistency findings (:func:`tirebench_model.consistency.consistency_report`
at a cruise of the maneuver's top speed) as context: they describe the set,
the verdict comes from the maneuver's own samples.

The maneuver is feasible when every enforced limit holds at every sample and
the inversion is not degenerate; :func:`require_feasible` raises
:class:`InfeasibleManeuverError` carrying the report otherwise.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np
from numpy.typing import NDArray
from scipy.optimize import brentq

from tirebench_model.consistency import Finding, consistency_report
from tirebench_model.friction import make_friction_model

from .errors import TrajectoryError
from .reference_trajectory import ReferenceTrajectory, TrajectoryEvaluation, degenerate_explanation

FloatArray = NDArray[np.float64]

#: The default control period [s] (docs/model.md §5).
DEFAULT_PERIOD = 1e-3
#: Half-width [s] of the two-sided look at V_ed where s_d crosses zero.
CROSSING_PROBE = 1e-7
#: Zero crossings of s_d located and measured individually (the rest counted).
MAX_REFINED_CROSSINGS = 8


@dataclass(frozen=True)
class LimitCheck:
    """One limit over the maneuver.

    Attributes:
        name: ``friction``, ``voltage`` or ``current``.
        description: the inequality, in symbols.
        unit: unit of demand and limit ("" for μ).
        enforced: whether a violation makes the maneuver infeasible.
        evaluated: False when no sample could be evaluated (``note`` says why).
        worst_time: t of the smallest margin [s].
        worst_demand: |demand| there.
        worst_limit: the limit there (for friction: |peak μ̂_ss| at that speed).
        worst_margin: limit − demand there (< 0: violated).
        worst_relative_margin: worst_margin / worst_limit.
        violated_samples: how many samples break the limit.
        first_violation_time: first t where it breaks [s], or None.
        last_violation_time: last t where it breaks [s], or None.
        note: anything the numbers need to be read right.
    """

    name: str
    description: str
    unit: str
    enforced: bool
    evaluated: bool
    worst_time: float = math.nan
    worst_demand: float = math.nan
    worst_limit: float = math.nan
    worst_margin: float = math.nan
    worst_relative_margin: float = math.nan
    violated_samples: int = 0
    first_violation_time: float | None = None
    last_violation_time: float | None = None
    note: str = ""

    @property
    def holds(self) -> bool:
        """True when evaluated and never violated."""
        return self.evaluated and self.violated_samples == 0

    def format(self) -> str:
        unit = f" {self.unit}" if self.unit else ""
        if not self.evaluated:
            return f"  {self.name:<9} not evaluated: {self.note}"
        verdict = (
            "ok"
            if self.violated_samples == 0
            else ("VIOLATED" if self.enforced else "exceeded (not enforced)")
        )
        text = (
            f"  {self.name:<9} {verdict:<8} {self.description}: worst at t = {self.worst_time:.4g} "
            "s, "
            f"demand {self.worst_demand:.4g}{unit} vs limit {self.worst_limit:.4g}{unit}, "
            f"margin {self.worst_margin:+.4g}{unit} ({self.worst_relative_margin * 100:+.1f} %)"
        )
        if self.violated_samples:
            text += (
                f"; broken on {self.violated_samples} samples, t = {self.first_violation_time:.4g}"
                f"…{self.last_violation_time:.4g} s"
            )
        if self.note:
            text += f" [{self.note}]"
        return text


@dataclass(frozen=True)
class FeasibilityReport:
    """Everything the check found about one maneuver on one bench."""

    maneuver: str
    description: str
    command: str
    parameter_set: str
    plant_friction_model: str
    controller_friction_model: str
    period: float
    sample_count: int
    limits: tuple[LimitCheck, ...]
    findings: tuple[Finding, ...]
    consistency_findings: tuple[Finding, ...] = field(default_factory=tuple)

    @property
    def degenerate(self) -> bool:
        return any(f.code == "degenerate_slip_inversion" for f in self.findings)

    @property
    def feasible(self) -> bool:
        """Every enforced limit holds and the inversion is not degenerate."""
        return not self.degenerate and all(check.holds for check in self.limits if check.enforced)

    @property
    def tightest_margin(self) -> float:
        """Smallest relative margin over the enforced, evaluated limits (< 0: violated).

        −∞ when the inversion is degenerate or an enforced limit could not be evaluated.
        """
        if self.degenerate or any(c.enforced and not c.evaluated for c in self.limits):
            return -math.inf
        values = [c.worst_relative_margin for c in self.limits if c.enforced]
        return min(values) if values else math.inf

    def limit(self, name: str) -> LimitCheck:
        for check in self.limits:
            if check.name == name:
                return check
        raise KeyError(f"no limit named {name!r}; limits are {[c.name for c in self.limits]}")

    def finding(self, code: str) -> Finding | None:
        return next(
            (f for f in (*self.findings, *self.consistency_findings) if f.code == code), None
        )

    def format(self) -> str:
        verdict = "FEASIBLE" if self.feasible else "INFEASIBLE"
        lines = [
            f"maneuver {self.maneuver!r} on parameter set {self.parameter_set!r}: {verdict}",
            f"  {self.description}",
            f"  controller map {self.controller_friction_model}, plant friction "
            f"{self.plant_friction_model}; "
            f"{self.sample_count} samples at {self.period * 1e3:g} ms; tightest margin "
            + (
                f"{self.tightest_margin * 100:+.1f} %"
                if math.isfinite(self.tightest_margin)
                else "none (limits not evaluable)"
            ),
            "limits:",
            *(check.format() for check in self.limits),
        ]
        if self.findings:
            lines.append("maneuver findings:")
            lines.extend(f"  [{f.severity.upper()}] {f.code}: {f.message}" for f in self.findings)
        if self.consistency_findings:
            lines.append(f"parameter set {self.parameter_set!r} (consistency, context only):")
            lines.extend(
                f"  [{f.severity.upper()}] {f.code}: {f.message}" for f in self.consistency_findings
            )
        return "\n".join(lines)

    def as_dict(self) -> dict[str, object]:
        """Plain data for JSON; non-finite numbers (not evaluated, −∞ margins) become None."""

        def finding(f: Finding) -> dict[str, object]:
            values = {k: _plain(v) for k, v in f.values.items()}
            return {"code": f.code, "severity": f.severity, "message": f.message, "values": values}

        return {
            "maneuver": self.maneuver,
            "description": self.description,
            "command": self.command,
            "parameter_set": self.parameter_set,
            "plant_friction_model": self.plant_friction_model,
            "controller_friction_model": self.controller_friction_model,
            "period": self.period,
            "sample_count": self.sample_count,
            "feasible": self.feasible,
            "tightest_margin": _plain(self.tightest_margin),
            "limits": [
                {k: _plain(getattr(c, k)) for k in c.__dataclass_fields__} | {"holds": c.holds}
                for c in self.limits
            ],
            "findings": [finding(f) for f in self.findings],
            "consistency_findings": [finding(f) for f in self.consistency_findings],
        }


class InfeasibleManeuverError(TrajectoryError):
    """A maneuver breaks a limit; ``report`` is the full feasibility report."""

    def __init__(self, report: FeasibilityReport) -> None:
        self.report = report
        super().__init__(report.format())


def _plain(value: object) -> object:
    if isinstance(value, float) and not math.isfinite(value):
        return None
    return value


def _limit(
    name: str,
    description: str,
    unit: str,
    enforced: bool,
    time: FloatArray,
    demand: FloatArray,
    limit: FloatArray,
    valid: NDArray[np.bool_],
    note: str = "",
) -> LimitCheck:
    if not np.any(valid):
        return LimitCheck(
            name, description, unit, enforced, False, note=note or "no sample could be evaluated"
        )
    margin = np.where(valid, limit - demand, np.inf)
    worst = int(np.argmin(margin))
    broken = np.flatnonzero(valid & (margin < 0.0))
    if not np.all(valid):
        skipped = int(np.count_nonzero(~valid))
        extra = (
            f"evaluated on {int(np.count_nonzero(valid))} of {valid.size} samples; "
            f"the other {skipped} have no slip reference"
        )
        note = f"{note}; {extra}" if note else extra
    return LimitCheck(
        name=name,
        description=description,
        unit=unit,
        enforced=enforced,
        evaluated=True,
        worst_time=float(time[worst]),
        worst_demand=float(demand[worst]),
        worst_limit=float(limit[worst]),
        worst_margin=float(margin[worst]),
        worst_relative_margin=float(margin[worst] / limit[worst]),
        violated_samples=int(broken.size),
        first_violation_time=float(time[broken[0]]) if broken.size else None,
        last_violation_time=float(time[broken[-1]]) if broken.size else None,
        note=note,
    )


def _friction_limit(
    trajectory: ReferenceTrajectory, evaluation: TrajectoryEvaluation
) -> LimitCheck:
    s = evaluation.samples
    demand = np.abs(s.friction_coefficient)
    capacity = np.abs(evaluation.peak_friction).copy()
    worst = int(np.argmin(capacity - demand))
    # The table interpolates between exact peaks; the worst sample gets the exact one.
    direction = -1 if s.friction_coefficient[worst] < 0.0 else 1
    capacity[worst] = abs(
        trajectory.friction_map.peak(float(s.roller_speed[worst]), direction).friction_coefficient
    )
    enforced = evaluation.friction_limit_applies
    note = (
        "" if enforced else "slip-commanded: the slip is commanded, the unstable branch is allowed"
    )
    if np.any(evaluation.degenerate):
        note = "the map's peak is its jump at s = 0⁺ (degenerate inversion)"
    return _limit(
        "friction",
        "|μ_d| ≤ peak |μ̂_ss(·, ω2d)|",
        "",
        enforced,
        s.time,
        demand,
        capacity,
        np.ones(demand.shape, dtype=bool),
        note,
    )


def _motor_finding(
    trajectory: ReferenceTrajectory, evaluation: TrajectoryEvaluation
) -> Finding | None:
    p = trajectory.params
    text = p.motor_note()
    if text is None:
        return None
    s = evaluation.samples
    valid = evaluation.reachable
    values: dict[str, float] = {
        "torque_constant": p.torque_constant,
        "back_emf_constant": p.back_emf_constant,
    }
    if np.any(valid):
        shaft = np.where(valid, p.tire_axis_torque_constant * s.current * s.tire_speed, 0.0)
        k = int(np.argmax(np.abs(shaft)))
        electrical = float(s.voltage[k] * s.current[k])
        values.update(
            time=float(s.time[k]), shaft_power=float(shaft[k]), electrical_power=electrical
        )
        text += (
            f"; at t = {s.time[k]:.4g} s (v_d = {s.roller_surface_speed[k]:.4g} m/s, i_ad = "
            f"{s.current[k]:.4g} A) "
            f"it delivers {shaft[k]:.4g} W of shaft power from {electrical:.4g} W of electrical "
            "input"
        )
    return Finding("motor_not_conservative", "warning", text, values)


def _zero_crossing_finding(
    trajectory: ReferenceTrajectory, evaluation: TrajectoryEvaluation
) -> Finding | None:
    """Where s_d changes sign the map is only C¹: V_ed jumps there (docs/model.md §4).

    A crossing is a strict sign change of s_d between neighbouring samples,
    both clear of zero (a slip held at exactly 0 — a λ_d = 0 plateau — is
    not a crossing, only rounding).  The first few crossings are located by
    root finding on a cheap indicator with the sign of s_d, and V_ed is
    compared just before and just after each.
    """
    s = evaluation.samples
    slip = np.where(evaluation.reachable, s.slip_velocity, 0.0)
    scale = float(np.max(np.abs(slip))) if slip.size else 0.0
    sign = np.where(np.abs(slip) > 1e-9 * max(scale, 1e-3), np.sign(slip), 0.0)
    crossings = np.flatnonzero(sign[:-1] * sign[1:] < 0.0)
    if crossings.size == 0:
        return None
    times: list[float] = []
    jumps: list[float] = []
    for k in crossings[:MAX_REFINED_CROSSINGS]:
        t0, t1 = float(s.time[k]), float(s.time[k + 1])
        try:
            t_cross = brentq(
                lambda t: float(trajectory.slip_sign_indicator(np.array([t]))[0]),
                t0,
                t1,
                xtol=1e-12,
            )
        except ValueError:
            t_cross = 0.5 * (t0 + t1)
        probe = np.clip(
            [t_cross - CROSSING_PROBE, t_cross + CROSSING_PROBE], 0.0, trajectory.duration
        )
        voltage = trajectory.evaluate(probe).samples.voltage
        times.append(t_cross)
        jumps.append(float(voltage[1] - voltage[0]))
    largest = float(np.max(np.abs(jumps)))
    listed = ", ".join(f"{t:.4g}" for t in times) + (" …" if crossings.size > len(times) else "")
    return Finding(
        "slip_zero_crossings",
        "info",
        f"s_d crosses zero (traction ↔ braking) {crossings.size} time(s), at t = {listed} s; the "
        "map is only C¹ "
        f"there, so s̈_d, di_ad/dt and V_ed jump (largest |ΔV_ed| = {largest:.3g} V over the first "
        f"{len(times)})",
        {"count": float(crossings.size), "largest_voltage_jump": largest},
    )


def check_feasibility(
    trajectory: ReferenceTrajectory,
    period: float = DEFAULT_PERIOD,
    include_consistency: bool = True,
) -> FeasibilityReport:
    """The feasibility report of ``trajectory`` on its step grid (module docstring)."""
    p = trajectory.params
    evaluation = trajectory.evaluate(trajectory.step_times(period))
    s = evaluation.samples
    valid = evaluation.reachable & np.isfinite(s.voltage) & np.isfinite(s.current)
    limits: list[LimitCheck] = [_friction_limit(trajectory, evaluation)]
    degenerate = bool(np.any(evaluation.degenerate))
    no_numbers = (
        "the inversion is degenerate: no slip reference, so no current or voltage"
        if degenerate
        else ""
    )
    limits.append(
        _limit(
            "voltage",
            "|V_ed| ≤ V_s",
            "V",
            True,
            s.time,
            np.abs(s.voltage),
            np.full(s.time.shape, p.supply_voltage),
            valid & ~evaluation.degenerate,
            no_numbers,
        )
    )
    limits.append(
        _limit(
            "current",
            "|i_ad| ≤ i_max",
            "A",
            True,
            s.time,
            np.abs(s.current),
            np.full(s.time.shape, p.current_limit),
            valid & ~evaluation.degenerate,
            no_numbers,
        )
    )

    findings: list[Finding] = []
    if degenerate:
        findings.append(
            Finding(
                "degenerate_slip_inversion",
                "error",
                degenerate_explanation(trajectory.friction_map, evaluation),
                {"jump": float(np.max(evaluation.jump_height))},
            )
        )
    for extra in (
        _motor_finding(trajectory, evaluation),
        _zero_crossing_finding(trajectory, evaluation),
    ):
        if extra is not None:
            findings.append(extra)
    plant_model = p.friction.model
    if trajectory.friction_map.name != plant_model:
        findings.append(
            Finding(
                "controller_map_differs",
                "info",
                f"the controller's map is {trajectory.friction_map.name}, the plant's friction "
                f"model {plant_model}: "
                "the references are exact for the map, not for the plant",
            )
        )
    consistency: tuple[Finding, ...] = ()
    if include_consistency:
        top_speed = float(np.max(s.roller_surface_speed))
        report = consistency_report(
            p, reference_speed=top_speed, friction_model=make_friction_model(p)
        )
        own = {f.code for f in findings}
        consistency = tuple(f for f in report.findings if f.code not in own)
    return FeasibilityReport(
        maneuver=trajectory.name,
        description=trajectory.describe(),
        command=trajectory.command,
        parameter_set=p.name,
        plant_friction_model=plant_model,
        controller_friction_model=trajectory.friction_map.name,
        period=float(period),
        sample_count=len(s),
        limits=tuple(limits),
        findings=tuple(findings),
        consistency_findings=consistency,
    )


def require_feasible(
    trajectory: ReferenceTrajectory, period: float = DEFAULT_PERIOD
) -> FeasibilityReport:
    """The report, or :class:`InfeasibleManeuverError` carrying it."""
    report = check_feasibility(trajectory, period)
    if not report.feasible:
        raise InfeasibleManeuverError(report)
    return report
