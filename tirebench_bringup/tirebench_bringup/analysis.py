"""``tirebench analyze BAG...``: metrics, figures and a report of recorded runs.

For each bag:

1. load it into numpy arrays per topic and field (:func:`tirebench_bag.load_bag`;
   a bag cut short is read up to its last complete chunk, with a warning);
2. join ``PlantState``, ``Reference``, ``ControllerState`` (and
   ``MotorCommand``) by plant step over the maneuver — the steps from the
   first reference sample to the one marked ``done`` (:class:`RunSignals`);
3. turn them into the per-sample series of the offline closed loop
   (:func:`closed_loop_series`) and compute the docs/model.md §6 metrics with
   the controller library's own function,
   :func:`tirebench_control.closed_loop.compute_metrics` — the one
   :func:`~tirebench_control.closed_loop.run_closed_loop` uses, so a lockstep
   recording and the offline run of the same maneuver give the same numbers;
4. draw the thesis's Chapter 5 figure set (:mod:`.figures`), export the
   signals as CSV and write a one-page Markdown report (:mod:`.report`).

Given several bags, the figures overlay them and the report tabulates their
metrics side by side (e.g. backstepping vs PI, corrected vs thesis form).

Message semantics this relies on (tirebench_msgs): ``PlantState`` k is the
state at t_k and the voltage applied over the period that *ended* at t_k;
the ``ControllerState``/``MotorCommand`` with step k answer it.  So the
voltage held over [t_k, t_k+1) — what the offline loop records at k — is
``PlantState[k+1].applied_voltage``; for the last step it is the last
command clipped to ±V_s, as the offline loop computes it.

Exit status: 0 done; 1 a bag lacks a needed topic or holds nothing to
analyse (the message names it); 2 bad arguments or a bad bag: unreadable,
damaged (``--skip-damaged`` analyses its intact chunks), files of several runs.
"""

from __future__ import annotations

import argparse
import math
import sys
import warnings
from pathlib import Path
from typing import TYPE_CHECKING, Any

import numpy as np
import yaml

from tirebench_bag import Bag, BagError, MissingTopicError, TopicData, load_bag, message_text
from tirebench_bringup.run_analysis import RunAnalysis, RunSignals
from tirebench_model.cli_flags import DEPRECATED_OUT, add_out_option, add_params_option
from tirebench_node import topic_names

if TYPE_CHECKING:  # imported where used: the controller and plant libraries load lazily
    from tirebench_control.metrics import RunMetrics
    from tirebench_model.parameters import BenchParameters

#: The tirebench topics the analysis joins, by type (names from the node layer, ROS-free).
TOPIC_NAMES = {
    topic_names.TOPIC_TYPES[topic]: topic
    for topic in (
        topic_names.PLANT_STATE,
        topic_names.REFERENCE,
        topic_names.CONTROLLER_STATE,
        topic_names.MOTOR_COMMAND,
    )
}
PLANT_TYPE, REFERENCE_TYPE, CONTROLLER_TYPE, COMMAND_TYPE = TOPIC_NAMES
DEFAULT_NAMESPACE = "/" + topic_names.NAMESPACE


def measured_fields(type_name: str) -> tuple[str, ...]:
    """The measured quantities and status flags of a message type: its scalar ``float64`` and
    ``bool`` fields in the order of the installed ``.msg`` (read with rosbags).  Steps, ids,
    enumerations and counters are integers and not series of the run."""
    from rosbags.interfaces import Nodetype
    from rosbags.typesys import get_types_from_msg

    _constants, fields = get_types_from_msg(message_text(type_name), type_name)[type_name][:2]
    return tuple(
        name
        for name, (nodetype, description) in fields
        if nodetype == Nodetype.BASE and description[0] in ("float64", "bool")
    )


#: PlantState's series, from the message definition: a new field there is analysed as it is.
PLANT_FIELDS = measured_fields(PLANT_TYPE)
REFERENCE_FIELDS = (
    "roller_surface_speed",
    "roller_surface_acceleration",
    "roller_surface_jerk",
    "roller_surface_snap",
    "roller_speed",
    "roller_acceleration",
    "friction_coefficient",
    "friction_coefficient_rate",
    "slip_velocity",
    "slip_velocity_rate",
    "slip_velocity_acceleration",
    "tire_speed",
    "tire_acceleration",
    "current",
    "current_rate",
    "voltage",
)
CONTROLLER_FIELDS = (
    "roller_speed_error",
    "slip_velocity_error",
    "virtual_current",
    "current_error",
    "lyapunov",
    "estimated_friction_coefficient",
    "unsaturated_voltage",
    "voltage",
    "saturated",
    "input_fault",
    "friction_state_estimate",
    "friction_innovation",
)


class AnalysisError(RuntimeError):
    """A bag cannot be analysed; the message says why."""


def _topic(bag: Bag, type_name: str, namespace: str, required: bool = True) -> TopicData | None:
    expected = f"{namespace.rstrip('/')}/{TOPIC_NAMES[type_name]}"
    if expected in bag.topics:
        return bag.topics[expected]
    candidates = bag.topics_of_type(type_name)
    if len(candidates) == 1 and candidates[0] in bag.topics:
        return bag.topics[candidates[0]]
    if required:
        raise MissingTopicError(
            f"{expected} ({type_name})", list(bag.available_topics), str(bag.path)
        )
    return None


def _by_step(
    topic: TopicData, steps: np.ndarray, names: tuple[str, ...]
) -> tuple[dict[str, np.ndarray], np.ndarray]:
    """Fields of ``topic`` at ``steps`` (NaN / False where the topic has no such step) and a
    presence mask."""
    own = topic["step"].astype(np.int64)
    # A repeated step (a republished sample) counts once: the last one received.
    order = np.argsort(own, kind="stable")
    sorted_steps = own[order]
    last_of_each = np.r_[sorted_steps[1:] != sorted_steps[:-1], True]
    unique_steps, rows = sorted_steps[last_of_each], order[last_of_each]
    position = np.searchsorted(unique_steps, steps)
    position = np.clip(position, 0, max(len(unique_steps) - 1, 0))
    present = (unique_steps[position] == steps) if len(unique_steps) else np.zeros(len(steps), bool)
    out: dict[str, np.ndarray] = {}
    for name in names:
        if name not in topic:
            continue
        values = topic[name][rows[position]]
        if values.dtype == bool:
            out[name] = np.where(present, values, False)
        else:
            out[name] = np.where(present, values.astype(np.float64), np.nan)
    return out, present


def step_ranges(steps: np.ndarray, limit: int = 8) -> str:
    """``3-7, 12, 20-25`` for sorted steps (at most ``limit`` ranges shown)."""
    if steps.size == 0:
        return "none"
    breaks = np.flatnonzero(np.diff(steps) != 1)
    starts = np.r_[steps[0], steps[breaks + 1]]
    ends = np.r_[steps[breaks], steps[-1]]
    parts = [
        f"{a}" if a == b else f"{a}-{b}"
        for a, b in zip(starts.tolist(), ends.tolist(), strict=True)
    ]
    return ", ".join(parts[:limit]) + (f", ... ({len(parts)} ranges)" if len(parts) > limit else "")


def run_signals(bag: Bag, namespace: str = DEFAULT_NAMESPACE) -> RunSignals:
    """Join the bag's tirebench topics by step over the maneuver (module docstring).

    Raises:
        MissingTopicError: plant state, reference or controller state is not in the bag.
        AnalysisError: the topics share no step.
    """
    plant = _topic(bag, PLANT_TYPE, namespace)
    reference = _topic(bag, REFERENCE_TYPE, namespace)
    controller = _topic(bag, CONTROLLER_TYPE, namespace)
    command = _topic(bag, COMMAND_TYPE, namespace, required=False)
    assert plant is not None and reference is not None and controller is not None
    notes: list[str] = []
    ref_steps = reference["step"].astype(np.int64)
    if ref_steps.size == 0:
        raise AnalysisError(f"bag {bag.path}: topic {reference.name} has no messages")
    done = reference["done"] if "done" in reference else np.zeros(len(ref_steps), bool)
    first = int(ref_steps.min())
    last = int(ref_steps[done].min()) if done.any() else int(ref_steps.max())
    if not done.any():
        cause = (
            "the reference marked done was in a damaged chunk?"
            if bag.damage
            else "was the run or the recording cut short?"
        )
        notes.append(
            f"no reference sample carries 'done': the maneuver is analysed up to step {last}, "
            f"the last reference in the bag ({cause})"
        )
    plant_steps = plant["step"].astype(np.int64)
    controller_steps = controller["step"].astype(np.int64)
    if plant_steps.size and plant_steps.min() < first and bag.counts is not None:
        counts = bag.counts.topics.get(reference.name)
        if counts is not None and counts.first_step == first and first > int(plant_steps.min()):
            notes.append(
                f"the recording has plant states from step {int(plant_steps.min())} but references "
                "only "
                f"from step {first}: the recorder missed the first references (it matched the "
                "trajectory's publisher late)"
            )
    span = np.arange(first, last + 1, dtype=np.int64)
    keep = np.isin(span, plant_steps) & np.isin(span, controller_steps)
    if not keep.any():
        raise AnalysisError(
            f"bag {bag.path}: plant state, reference and controller state share no step "
            f"(reference steps {first}..{last})"
        )
    steps = span[keep]
    missing = len(span) - len(steps)
    if missing:
        lacking = (
            f"{missing} of the maneuver's {len(span)} steps lack a plant or controller state "
            "in the bag"
        )
        if bag.damage:
            lacking += (
                f" (steps {step_ranges(span[~keep])}: they were in damaged chunks; every series "
                "and "
                "metric covers the other steps only)"
            )
        notes.append(lacking)
    # Steps the controller answered with an input fault (0 V, no errors): at the
    # start they are not part of the controlled run (typically: the plant's
    # first state came before the first reference); later they are faults.
    if "input_fault" in controller:
        fault, _ = _by_step(controller, steps, ("input_fault",))
        faulty = fault["input_fault"].astype(bool)
        leading = int(np.argmax(~faulty)) if not faulty.all() else len(steps)
        if leading == len(steps):
            raise AnalysisError(
                f"bag {bag.path}: the controller answered every step of the maneuver with an "
                "input fault; there is no controlled run to analyse"
            )
        if leading:
            notes.append(
                f"the controller answered the first {leading} step(s) with an input fault (0 V; no "
                "reference yet or a stale input): the analysis starts at step "
                f"{int(steps[leading])}, "
                "and the run differs from an offline run from the same start"
            )
            steps = steps[leading:]
            faulty = faulty[leading:]
        if faulty.any():
            notes.append(
                f"{int(faulty.sum())} steps (first: {int(steps[faulty][0])}) were answered with an "
                "input "
                "fault (0 V): their errors are NaN, and so are the metrics that use them"
            )
    plant_values, _ = _by_step(plant, steps, PLANT_FIELDS + ("step",))
    reference_values, have_reference = _by_step(reference, steps, REFERENCE_FIELDS + ("done",))
    if not have_reference.all():
        notes.append(
            f"{int((~have_reference).sum())} steps have no reference sample (NaN in the reference "
            "series)"
        )
    controller_values, _ = _by_step(controller, steps, CONTROLLER_FIELDS)
    command_values = _by_step(command, steps, ("voltage",))[0] if command is not None else {}
    # Voltage held over [t_k, t_k+1): the applied voltage the *next* plant state reports.
    applied_next, have_next = _by_step(plant, steps + 1, ("applied_voltage",))
    applied_next_values = applied_next["applied_voltage"]

    stamp, _ = _by_step(plant, steps, ("header.stamp.sec", "header.stamp.nanosec"))
    stamp_ns = stamp["header.stamp.sec"].astype(np.int64) * 1_000_000_000 + stamp[
        "header.stamp.nanosec"
    ].astype(np.int64)
    period_ns = (
        int(np.median(np.diff(stamp_ns) // np.maximum(np.diff(steps), 1)))
        if len(steps) > 1
        else 1_000_000
    )
    period = period_ns / 1e9
    on_grid = np.all(np.abs(stamp_ns - stamp_ns[0] - (steps - steps[0]) * period_ns) <= 1000)
    time = (steps - steps[0]) * period if on_grid else (stamp_ns - stamp_ns[0]) * 1e-9
    if not on_grid:
        notes.append(
            "plant stamps are not on a fixed step grid (real-time run): times are the stamps"
        )
    if not have_next[:-1].all():
        notes.append(
            "some plant states after a step are missing: the voltage applied over those periods is "
            "unknown"
        )
    return RunSignals(
        step=steps,
        time=time,
        control_period=period,
        plant=plant_values,
        reference=reference_values,
        controller=controller_values,
        command=command_values,
        applied_next=applied_next_values,
        warnings=notes,
    )


def _bench_values(configured: dict[str, Any]) -> dict[str, Any]:
    """The bench keys of a node's effective parameters; a node started with ``parameter_set`` and
    single overrides (no params file) holds only those, so they go over that set's values, as the
    node itself applies them (tirebench_node.node_parameters)."""
    import dataclasses

    from tirebench_model.parameters import BenchParameters, flatten_mapping, parameter_set_file

    keys = {f.name for f in dataclasses.fields(BenchParameters)} - {"friction"}
    values = {k: v for k, v in configured.items() if k in keys or k.startswith("friction.")}
    if "name" in values:
        return values
    document = yaml.safe_load(
        parameter_set_file(str(configured.get("parameter_set") or "bench")).read_text()
    )
    base = flatten_mapping(
        document["/**"]["ros__parameters"]
        if "/**" in document
        else next(iter(document.values()))["ros__parameters"]
    )
    if "friction.preset" in values or "friction.model" in values:
        base = {k: v for k, v in base.items() if not k.startswith("friction.")}
    base.update(values)
    return base


def bench_parameters_of(bag: Bag, override: str | None = None) -> BenchParameters:
    """The run's BenchParameters: ``override`` (set name or file), else the set stored in the bag.

    Raises:
        AnalysisError: neither is available or valid.
    """
    from tirebench_model.parameters import (
        ParameterError,
        load_parameter_set,
        parameter_set_from_text,
        parameters_from_mapping,
    )

    if override:
        try:
            return load_parameter_set(override)
        except (
            ParameterError,
            OSError,
            UnicodeDecodeError,
            yaml.YAMLError,
            ValueError,
            TypeError,
        ) as error:
            raise AnalysisError(f"parameter set {override!r}: {one_line(error)}") from error
    run = bag.run
    try:
        configured = (
            run.effective_configuration.get("nodes", {}).get("plant") if run is not None else None
        )
    except (ValueError, AttributeError, yaml.YAMLError) as error:
        raise AnalysisError(
            f"bag {bag.path}: its recorded configuration is not readable ({one_line(error)}); "
            "give a set with --params"
        ) from error
    if configured:
        # The plant's effective parameters: recorded by the launcher (after --set overrides), or
        # read from the plant node by the recorder (`tirebench record`).
        try:
            return parameters_from_mapping(
                _bench_values(configured), source=f"effective plant parameters stored in {bag.path}"
            )
        except (
            ParameterError,
            KeyError,
            TypeError,
            StopIteration,
            OSError,
            yaml.YAMLError,
        ) as error:
            raise AnalysisError(
                f"bag {bag.path}: its effective plant parameters are not valid ({error}); "
                "give a set with --params"
            ) from error
    if run is not None and run.parameter_set_yaml:
        try:
            return parameter_set_from_text(
                run.parameter_set_yaml, f"parameter set stored in {bag.path}"
            )
        except ParameterError as error:
            stored_error = error
        if run.parameter_set:
            try:
                return load_parameter_set(run.parameter_set)
            except ParameterError:
                pass
        raise AnalysisError(
            f"bag {bag.path}: its stored parameter set cannot be read ({stored_error}); "
            "give one with --params"
        )
    if run is not None and run.parameter_set:
        try:
            return load_parameter_set(run.parameter_set)
        except ParameterError as error:
            raise AnalysisError(
                f"bag {bag.path}: parameter set {run.parameter_set!r}: {error}"
            ) from error
    raise AnalysisError(
        f"bag {bag.path} does not say which bench parameter set it ran with; give one with --params"
    )


def closed_loop_series(signals: RunSignals, params: BenchParameters) -> dict[str, np.ndarray]:
    """The series of :func:`tirebench_control.closed_loop.run_closed_loop` (``SERIES_UNITS`` names).

    ``brake_torque`` is zero: ``PlantState`` carries no brake torque, and the
    plant node applies none.  Series the messages do not carry (e.g. di*/dt)
    are NaN; the §6 metrics do not use them.
    """
    from tirebench_control.closed_loop import SERIES_UNITS
    from tirebench_model.roller_load import roller_load_torque

    p, c = signals.plant, signals.controller
    command = c["voltage"]
    last = command[-1]
    last_applied = (
        float(np.clip(last, -params.supply_voltage, params.supply_voltage))
        if math.isfinite(last)
        else 0.0
    )
    applied = np.concatenate([signals.applied_next[:-1], [last_applied]])
    series: dict[str, np.ndarray] = {
        "time": signals.time,
        "current": p["current"],
        "tire_speed": p["tire_speed"],
        "roller_speed": p["roller_speed"],
        "roller_surface_speed": p["roller_surface_speed"],
        "slip_velocity": p["slip_velocity"],
        "slip_ratio": p["slip_ratio"],
        "friction_coefficient": p["friction_coefficient"],
        "load_torque": roller_load_torque(params, p["roller_speed"]),
        "voltage_command": command,
        "voltage_unsaturated": c["unsaturated_voltage"],
        "voltage_applied": applied,
        "saturated": c["saturated"].astype(np.float64),
        "roller_speed_error": c["roller_speed_error"],
        "slip_velocity_error": c["slip_velocity_error"],
        # s̃ = s − s_ref, so s_ref is recovered exactly (= s_d unless k_ω > 0).
        "slip_reference": p["slip_velocity"] - c["slip_velocity_error"],
        "current_reference": c["virtual_current"],
        "current_error": c["current_error"],
        "lyapunov": c["lyapunov"],
        "estimated_friction": c["estimated_friction_coefficient"],
        # bags recorded before the observer fields existed carry neither: NaN (setdefault below)
        **{
            name: c[name]
            for name in ("friction_state_estimate", "friction_innovation")
            if name in c
        },
        "brake_torque": np.zeros(len(signals)),
    }
    for name in SERIES_UNITS:
        series.setdefault(name, np.full(len(signals), np.nan))
    return series


def run_metrics(signals: RunSignals, params: BenchParameters) -> RunMetrics:
    """docs/model.md §6 metrics, computed by the controller library (the offline loop's
    function).
    """
    from tirebench_control.closed_loop import compute_metrics

    return compute_metrics(params, closed_loop_series(signals, params), signals.control_period)


def valid_part(signals: RunSignals, end_step: int) -> RunSignals | None:
    """The signals of the steps before ``end_step`` (the first invalidating event); None if none
    are."""
    keep = signals.step < end_step
    if keep.sum() < 2:  # a metric over time needs two samples
        return None
    if keep.all():
        return signals

    def cut(values: dict[str, np.ndarray]) -> dict[str, np.ndarray]:
        return {name: array[keep] for name, array in values.items()}

    return RunSignals(
        step=signals.step[keep],
        time=signals.time[keep],
        control_period=signals.control_period,
        plant=cut(signals.plant),
        reference=cut(signals.reference),
        controller=cut(signals.controller),
        command=cut(signals.command),
        applied_next=signals.applied_next[keep],
        warnings=list(signals.warnings),
    )


def motor_note(params: BenchParameters) -> str | None:
    """The statement every report made with K_f ≠ K_m carries (None for a conservative motor)."""
    return params.motor_note()


def analyze_bag(
    path: str | Path,
    *,
    label: str | None = None,
    params: str | None = None,
    namespace: str = DEFAULT_NAMESPACE,
    damaged: str = "refuse",
) -> RunAnalysis:
    """Load, join and measure one bag (steps 1–3 of the module docstring).

    ``damaged="skip"``: a bag with damaged chunks is analysed on its intact chunks (the
    warnings name the damage and the steps it removed); by default it is refused.

    Raises:
        BagError, MissingTopicError, AnalysisError: unreadable or damaged bag, missing topic,
            nothing to analyse.
    """
    path = Path(path)
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")  # kept in bag.warnings and reported
        bag = load_bag(path, damaged=damaged)
    signals = run_signals(bag, namespace)
    bench = bench_parameters_of(bag, params)
    series = closed_loop_series(signals, bench)
    from tirebench_control.closed_loop import compute_metrics

    # Metrics over the valid part only: the steps before the first invalidating event.
    verdict = bag.verdict
    measured: RunSignals | None = signals
    unavailable = ""
    if verdict is not None and not verdict.valid:
        end = verdict.first_invalid_step
        if end is None:
            measured, unavailable = (
                None,
                (
                    "the run is invalid ("
                    + ", ".join(verdict.invalidating)
                    + ") and its verdict does not say from which step"
                ),
            )
        else:
            measured = valid_part(signals, end)
            if measured is None:
                unavailable = (
                    f"fewer than two steps of the maneuver come before the first invalidating "
                    f"event (step {end})"
                )
    metrics = (
        compute_metrics(bench, closed_loop_series(measured, bench), measured.control_period)
        if measured is not None
        else None
    )
    metric_steps = (int(measured.step[0]), int(measured.step[-1])) if measured is not None else None
    notes = [n for n in (motor_note(bench),) if n]
    return RunAnalysis(
        label or default_label(bag, path),
        bag,
        signals,
        series,
        metrics,
        bench,
        notes,
        verdict=verdict,
        metric_steps=metric_steps,
        metrics_unavailable=unavailable,
    )


def one_line(error: BaseException) -> str:
    """An error as one line (a message that spans lines is joined)."""
    return " ".join(str(error).split()) or type(error).__name__


def default_label(bag: Bag, path: Path) -> str:
    run = bag.run
    parts = [p for p in ((run.controller if run else ""), (run.maneuver if run else "")) if p]
    name = path.name if path.name not in ("bag", "") else path.parent.name
    return f"{name} ({', '.join(parts)})" if parts else name


def build_parser() -> argparse.ArgumentParser:
    parser = argparse.ArgumentParser(
        prog="tirebench analyze",
        description="Metrics (docs/model.md §6), the thesis's Chapter 5 figures, CSV and a "
        "one-page report of recorded runs; several bags are overlaid and compared side by side.",
    )
    parser.add_argument("bags", nargs="+", type=Path, help="bag directories (or .mcap files)")
    add_out_option(
        parser,
        type=Path,
        help="output directory (default: <first bag>_report)",
        deprecated=DEPRECATED_OUT,
    )
    parser.add_argument("--label", action="append", default=[], help="label of each bag, in order")
    add_params_option(
        parser,
        default=None,
        help="bench parameter set to use instead of the one stored in the bags",
        deprecated=("--parameters", "--bench"),
    )
    parser.add_argument(
        "--namespace", default=DEFAULT_NAMESPACE, help="namespace of the tirebench topics"
    )
    parser.add_argument("--no-figures", action="store_true", help="skip the figures")
    parser.add_argument("--no-csv", action="store_true", help="skip the CSV export")
    parser.add_argument(
        "--skip-damaged",
        action="store_true",
        help="analyse a damaged bag (chunks failing their CRC) on its intact chunks, with a "
        "warning naming the missing steps (default: refuse it)",
    )
    return parser


def main(argv: list[str] | None = None) -> int:
    parser = build_parser()
    args = parser.parse_args(argv)
    if args.label and len(args.label) != len(args.bags):
        parser.error(f"give one --label per bag ({len(args.bags)} bags, {len(args.label)} labels)")
    from tirebench_bringup.report import write_report

    analyses = []
    for index, path in enumerate(args.bags):
        try:
            analyses.append(
                analyze_bag(
                    path,
                    label=args.label[index] if args.label else None,
                    params=args.params,
                    namespace=args.namespace,
                    damaged="skip" if args.skip_damaged else "refuse",
                )
            )
        except (MissingTopicError, AnalysisError) as error:
            print(f"tirebench analyze: {one_line(error)}", file=sys.stderr)
            return 1
        except (BagError, OSError) as error:
            print(f"tirebench analyze: {one_line(error)}", file=sys.stderr)
            return 2
        for warning in analyses[-1].warnings:
            print(f"tirebench analyze: warning: {warning}", file=sys.stderr)
    out = args.out or args.bags[0].with_name(args.bags[0].name + "_report")
    report = write_report(analyses, out, figures=not args.no_figures, csv=not args.no_csv)
    print(f"report: {report}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
