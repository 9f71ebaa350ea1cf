"""The one-page Markdown report of analysed runs, and their CSV export.

``report.md`` holds, for one run or several side by side: the run metadata
(bag, start time, parameter set, controller and gains, maneuver, notes,
software version, recorder counts), the docs/model.md §6 metrics table, the
thesis's statements next to ours (§6), the warnings of the load (a bag cut
short, missing steps), the statement that the motor model is not
energy-conserving whenever K_f ≠ K_m (``BenchParameters.motor_note()``; the
`bench` set), and the figures
(:mod:`.figures`).  ``signals.csv`` (one per run) has every joined signal
per step.
"""

from __future__ import annotations

import math
import re
from collections.abc import Callable, Sequence
from pathlib import Path

import numpy as np
import yaml

from tirebench_bringup.message_units import definition_units
from tirebench_bringup.run_analysis import RunAnalysis
from tirebench_bringup.whole_files import written_whole
from tirebench_control.metrics import RunMetrics

#: This run's value of a thesis statement, from its analysis and its metrics.
Ours = Callable[[RunAnalysis, RunMetrics], str]
# docs/model.md §6 "Thesis statements to compare against": maneuver → (what, thesis value, ours).
THESIS_STATEMENTS: dict[str, list[tuple[str, str, Ours]]] = {
    "constant": [
        (
            "i* in steady state",
            "about 0.752 A",
            lambda run, _metrics: (
                f"{_tail_mean(run, run.series['current_reference']):.4f} A (mean over the last "
                "second)"
            ),
        ),
        (
            "ω2 reaches its reference",
            "in about 0.03 s",
            lambda _run, metrics: (
                f"ω̃2 settles in {_seconds(metrics.roller_speed_error.settling_time)} "
                "(not reproducible by this controller structure, docs/model.md §5)"
            ),
        ),
    ],
    "ramp": [
        (
            "s̃ settles",
            "in about 1.95 s",
            lambda _run, metrics: f"in {_seconds(metrics.slip_velocity_error.settling_time)}",
        )
    ],
    "sinusoid": [
        (
            "s̃ settles",
            "in about 1.8 s",
            lambda _run, metrics: f"in {_seconds(metrics.slip_velocity_error.settling_time)}",
        )
    ],
}
THESIS_CAVEAT = (
    "The thesis's own parameter set cannot be inverted (docs/model.md §7), so its numbers have no "
    "exact counterpart; ours are reported next to them as they are."
)


def _tail_mean(run: RunAnalysis, values: np.ndarray, seconds: float = 1.0) -> float:
    time = run.signals.time
    return float(np.nanmean(values[time >= time[-1] - seconds]))


def _seconds(value: float) -> str:
    return "never (still outside the band at the end)" if math.isinf(value) else f"{value:.3f} s"


NOT_COMPUTABLE = "n/a (non-finite samples in its series: steps without a state, or input faults)"


def _number(value: float, digits: int = 4) -> str:
    if isinstance(value, float) and math.isinf(value):
        return "∞ (not settled)"
    if isinstance(value, float) and math.isnan(value):
        return NOT_COMPUTABLE
    return f"{value:.{digits}g}"


METRIC_NAMES = (
    "ω̃2 RMS [rad/s]",
    "ω̃2 peak [rad/s]",
    "ω̃2 settling time [s]",
    "s̃ RMS [m/s]",
    "s̃ peak [m/s]",
    "s̃ settling time [s]",
    "z̃ RMS [A]",
    "z̃ peak [A]",
    "peak current [A]",
    "peak voltage, commanded by the law [V]",
    "peak voltage, applied [V]",
    "time saturated [s]",
    "electrical energy ∫V·i dt [J]",
    "motor shaft work ∫K_m·i·ω1 dt [J]",
    "energy the motor model creates ∫(K_m−K_f)·i·ω1 dt [J]",
    "resistive loss ∫R·i² dt [J]",
    "contact dissipation ∫μ·F_n·s dt [J]",
    "roller load work ∫T_load·ω2 dt [J]",
    "stored energy change [J]",
    "energy balance residual [J]",
)


def verdict_lines(run: RunAnalysis) -> list[str]:
    """The report's opening: the run's verdict and what the metrics cover."""
    verdict = run.verdict
    span = f"steps {run.metric_steps[0]}..{run.metric_steps[1]}" if run.metric_steps else "no step"
    if verdict is None:
        return [
            f"**{run.label}: no verdict in the bag** (recorded before verdicts, or by another "
            "tool): "
            f"nothing says whether the run had fail-safe events. Metrics over {span}."
        ]
    lines = [f"**{run.label}: {verdict.headline()}** (judged by {verdict.source or '?'})", ""]
    lines += [
        f"- {event.describe()}" + (" — invalidates" if event.cause in verdict.invalidating else "")
        for event in verdict.events
    ]
    if verdict.events:
        lines.append("")
    if verdict.valid:
        lines.append(f"Metrics over the whole maneuver ({span}).")
    elif run.metrics is None:
        lines.append(f"No metric is computed: {run.metrics_unavailable}.")
    else:
        lines.append(
            f"Metrics over the valid part only: {span}, before the first invalidating event "
            f"(step {verdict.first_invalid_step}); nothing after it is measured. The comparison "
            "with the thesis is left out."
        )
    return lines


def metric_rows(run: RunAnalysis) -> list[tuple[str, str]]:
    """(metric, value with unit) rows of docs/model.md §6 ("n/a" and why when one cannot be
    computed).
    """
    m = run.metrics
    if m is None:
        return [(name, f"n/a ({run.metrics_unavailable})") for name in METRIC_NAMES]
    e = m.energy
    return [
        ("ω̃2 RMS [rad/s]", _number(m.roller_speed_error.rms)),
        ("ω̃2 peak [rad/s]", _number(m.roller_speed_error.peak)),
        ("ω̃2 settling time [s]", _number(m.roller_speed_error.settling_time)),
        ("s̃ RMS [m/s]", _number(m.slip_velocity_error.rms)),
        ("s̃ peak [m/s]", _number(m.slip_velocity_error.peak)),
        ("s̃ settling time [s]", _number(m.slip_velocity_error.settling_time)),
        ("z̃ RMS [A]", _number(m.current_error.rms)),
        ("z̃ peak [A]", _number(m.current_error.peak)),
        ("peak current [A]", _number(m.peak_current)),
        ("peak voltage, commanded by the law [V]", _number(m.peak_commanded_voltage)),
        ("peak voltage, applied [V]", _number(m.peak_applied_voltage)),
        ("time saturated [s]", _number(m.time_saturated)),
        ("electrical energy ∫V·i dt [J]", _number(e.electrical_input, 5)),
        ("motor shaft work ∫K_m·i·ω1 dt [J]", _number(e.shaft_work, 5)),
        ("energy the motor model creates ∫(K_m−K_f)·i·ω1 dt [J]", _number(e.motor_model_source, 5)),
        ("resistive loss ∫R·i² dt [J]", _number(e.resistive_loss, 5)),
        ("contact dissipation ∫μ·F_n·s dt [J]", _number(e.contact_dissipation, 5)),
        ("roller load work ∫T_load·ω2 dt [J]", _number(e.roller_load_work, 5)),
        ("stored energy change [J]", _number(e.stored_change, 5)),
        ("energy balance residual [J]", _number(e.residual, 3)),
    ]


def metadata_rows(run: RunAnalysis) -> list[tuple[str, str]]:
    bag, r = run.bag, run.bag.run
    rows = [("bag", str(bag.path))]
    if r is not None:
        rows += [
            ("recorded", r.start_time_iso if r.start_time_ns else "?"),
            ("parameter set", r.parameter_set or "?"),
            ("controller", r.controller or "?"),
            ("gains", ", ".join(f"{k} = {v}" for k, v in r.gains.items()) or "(defaults)"),
            ("maneuver", r.maneuver or "?"),
            ("notes", "; ".join(f"{k}: {v}" for k, v in r.notes.items()) or "—"),
            ("software", r.software_version or "?"),
        ]
    else:
        rows.append(("run metadata", "none in the bag"))
    rows.append(("bench parameters used", run.params.name))
    rows.append(
        (
            "steps analysed",
            f"{int(run.signals.step[0])}..{int(run.signals.step[-1])} "
            f"({len(run.signals)} samples, T = {run.signals.control_period * 1e3:g} ms)",
        )
    )
    rows.append(
        ("verdict", run.verdict.headline() if run.verdict is not None else "none in the bag")
    )
    rows.append(
        (
            "steps the metrics cover",
            f"{run.metric_steps[0]}..{run.metric_steps[1]}"
            if run.metric_steps
            else f"none ({run.metrics_unavailable})",
        )
    )
    read = bag.message_count
    rows.append(("messages read from the bag", str(read)))
    if bag.counts is not None:
        received = f"{bag.counts.received} / {bag.counts.missed}"
        if read < bag.counts.received:
            received += (
                f" (the bag holds {bag.counts.received - read} fewer than the recorder received)"
            )
        rows.append(("received / missed by the recorder (by step)", received))
    if bag.info is not None:
        rows.append(("recording ended by", bag.info.custom_data.get("tirebench.closed_by", "?")))
    if bag.damage:
        state = (
            f"damaged — {len(bag.damage)} damaged part(s) left out, only the intact chunks are "
            "analysed "
            "(see the warnings)"
        )
    elif bag.complete:
        state = (
            "complete, every checksum verified"
            if all(f.data_crc == "verified" or f.summary_crc == "verified" for f in bag.files)
            else "complete"
        )
    elif all(f.complete for f in bag.files):
        state = "files complete; no usable metadata.yaml (see the warnings)"
    else:
        state = "cut short — recovered up to its last complete chunk"
    rows.append(("bag state", state))
    return rows


def _table(header: Sequence[str], rows: Sequence[Sequence[str]]) -> list[str]:
    def clean(cell: str) -> str:
        return str(cell).replace("|", "\\|").replace("\n", " ")

    lines = ["| " + " | ".join(clean(h) for h in header) + " |", "|" + "---|" * len(header)]
    lines += ["| " + " | ".join(clean(c) for c in row) + " |" for row in rows]
    return lines


def _side_by_side(
    runs: Sequence[RunAnalysis], rows_of: Callable[[RunAnalysis], list[tuple[str, str]]]
) -> list[str]:
    tables = [rows_of(run) for run in runs]
    names: list[str] = []
    for table in tables:
        names += [name for name, _ in table if name not in names]
    values = [dict(table) for table in tables]
    return _table(
        ["", *[run.label for run in runs]],
        [[name, *[v.get(name, "") for v in values]] for name in names],
    )


def _maneuver_kind(run: RunAnalysis) -> str | None:
    name = (run.bag.run.maneuver if run.bag.run else "") or ""
    for kind in THESIS_STATEMENTS:
        if name == kind or name.startswith(kind):
            return kind
    return None


def _slug(text: str) -> str:
    return re.sub(r"[^A-Za-z0-9_.-]+", "_", text).strip("_") or "run"


#: RunSignals group → the message type its fields come from (for their units).
_GROUP_TYPES = {
    "plant": "PlantState",
    "reference": "Reference",
    "controller": "ControllerState",
    "command": "MotorCommand",
}


def _group_units(run: RunAnalysis) -> dict[str, dict[str, str]]:
    """Each group's field units, from the message definitions stored in the bag."""
    units: dict[str, dict[str, str]] = {}
    for topic in run.bag.topics.values():
        for group, type_name in _GROUP_TYPES.items():
            if topic.type_name.rsplit("/", 1)[-1] == type_name and group not in units:
                units[group] = definition_units(topic.definition)
    return units


def write_signals_csv(run: RunAnalysis, path: Path) -> Path:
    """Every joined signal of one run, one row per step; each column name ends with its
    unit in brackets (``plant.tire_speed [rad/s]``) where the message definition gives one."""
    signals = run.signals
    units = _group_units(run)
    columns: dict[str, np.ndarray] = {
        "step": signals.step.astype(np.float64),
        "time [s]": signals.time,
    }
    for group, values in (
        ("plant", signals.plant),
        ("reference", signals.reference),
        ("controller", signals.controller),
        ("command", signals.command),
    ):
        for name, array in values.items():
            if name != "step":
                unit = units.get(group, {}).get(name, "")
                label = f"{group}.{name} [{unit}]" if unit else f"{group}.{name}"
                columns[label] = array.astype(np.float64)
    columns["voltage_applied_over_period [V]"] = run.series["voltage_applied"]
    columns["load_torque [N·m]"] = run.series["load_torque"]
    table = np.column_stack(list(columns.values()))
    with written_whole(path) as partial:
        np.savetxt(
            partial,
            table,
            delimiter=",",
            header=",".join(columns),
            comments="",
            fmt="%.10g",
            encoding="utf-8",
        )
    return path


def parameter_changes(run: RunAnalysis) -> list[str] | None:
    """The accepted runtime changes the recorder listed (``step K: NODE NAME = VALUE``), None if
    the bag has no such list."""
    info = run.bag.info
    text = info.custom_data.get("tirebench.parameter_changes") if info is not None else None
    if text is None:
        return None
    changes = yaml.safe_load(text)
    return [str(change) for change in changes] if isinstance(changes, list) else None


#: docs/model.md §1 signs, stated in every report (they are the opposite of SAE/ISO practice).
SIGN_CONVENTION = (
    "s = R2·ω2 − R1·ω1 and λ = s / max(R2|ω2|, R1|ω1|, 0.01 m/s): in traction (the tire "
    "driving the roller) λ < 0 and μ < 0, in braking λ > 0 and μ > 0 — the opposite of the "
    "SAE/ISO convention (positive slip in traction)."
)


def write_report(
    runs: Sequence[RunAnalysis], out: Path, *, figures: bool = True, csv: bool = True
) -> Path:
    """Write ``report.md`` (and figures, CSV) for one or several runs into ``out``; returns the
    report path."""
    # matplotlib loads only when figures are drawn: `tirebench analyze --no-figures` runs without.
    from tirebench_bringup.figures import PANELS, draw_figure_set  # noqa: PLC0415 — matplotlib, only when figures are drawn

    out.mkdir(parents=True, exist_ok=True)
    single = len(runs) == 1
    title = (
        f"tirebench run: {runs[0].label}"
        if single
        else "tirebench runs compared: " + " vs ".join(r.label for r in runs)
    )
    lines = [f"# {title}", "", "## Verdict", ""]
    for run in runs:
        lines += verdict_lines(run) + [""]
    notes = sorted({note for run in runs for note in run.notes})
    for note in notes:
        lines += [f"> **Note:** {note}.", ""]
    lines += [f"> **Sign convention:** {SIGN_CONVENTION}", ""]
    for run in runs:
        for warning in run.warnings:
            lines += [f"> **Warning ({run.label}):** {warning}", ""]
    lines += ["## Run", ""]
    lines += (
        _table(["", runs[0].label], metadata_rows(runs[0]))
        if single
        else _side_by_side(runs, metadata_rows)
    )
    lines += ["", "## Parameter changes during the run", ""]
    for run in runs:
        changes = parameter_changes(run)
        prefix = "" if single else f"{run.label}: "
        if changes is None:
            lines.append(
                f"- {prefix}n/a: the bag does not list them (recorded before they were recorded)"
            )
        elif not changes:
            lines.append(f"- {prefix}none: the start values held for the whole run")
        else:
            lines += [f"- {prefix}{change}" for change in changes]
    lines += ["", "## Metrics (docs/model.md §6)", ""]
    lines += (
        _table(["metric", runs[0].label], metric_rows(runs[0]))
        if single
        else _side_by_side(runs, metric_rows)
    )
    # Only a valid run with metrics is set against the thesis (an invalid one, or one whose
    # metrics could not be computed, has no honest number for it).
    statements = [
        (run, what, thesis, ours(run, run.metrics))
        for run in runs
        for kind in [_maneuver_kind(run)]
        if kind and run.valid is not False and run.metrics is not None
        for what, thesis, ours in THESIS_STATEMENTS[kind]
    ]
    if statements:
        lines += ["", "## Against the thesis (Chapter 5)", ""]
        lines += _table(
            ["run", "statement", "thesis", "this run"],
            [[run.label, what, thesis, ours] for run, what, thesis, ours in statements],
        )
        lines += ["", THESIS_CAVEAT]
    if figures:
        written = draw_figure_set(runs, out / "figures")
        lines += [
            "",
            "## Figures (thesis Chapter 5 set)",
            "",
            "![overview](figures/overview.png)",
            "",
            " · ".join(f"[{p.title}](figures/{written[p.name].name})" for p in PANELS),
        ]
    if csv:
        names = []
        for run in runs:
            name = "signals.csv" if single else f"signals_{_slug(run.label)}.csv"
            write_signals_csv(run, out / name)
            names.append(f"[{name}]({name})")
        lines += ["", "Signals per step: " + ", ".join(names)]
    path = out / "report.md"
    with written_whole(path) as partial:
        partial.write_text("\n".join(lines) + "\n", encoding="utf-8")
    return path
