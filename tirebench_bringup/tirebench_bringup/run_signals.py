"""A recorded run's signals: the bag's tirebench topics joined by plant step over the maneuver.

``PlantState``, ``Reference``, ``ControllerState`` (and ``MotorCommand``) are
joined by plant step over the maneuver — the steps from the first reference
sample to the one marked ``done`` (:func:`run_signals`, a :class:`RunSignals`).

Message semantics this relies on (tirebench_msgs): ``PlantState`` k is the
state at t_k and the voltage applied over the period that *ended* at t_k;
the ``ControllerState``/``MotorCommand`` with step k answer it.  So the
voltage held over [t_k, t_k+1) — what the offline loop records at k — is
``PlantState[k+1].applied_voltage`` (``RunSignals.applied_next``); for the
last step it is the last command clipped to ±V_s, as the offline loop
computes it (:func:`tirebench_bringup.run_metrics.closed_loop_series`).
"""

from __future__ import annotations

import numpy as np
from rosbags.interfaces import Nodetype
from rosbags.typesys import get_types_from_msg

from tirebench_bag import Bag, MissingTopicError, TopicData, message_text
from tirebench_bringup.run_analysis import AnalysisError, RunSignals
from tirebench_node import topic_names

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


def _find_topic(bag: Bag, type_name: str, namespace: str) -> TopicData | None:
    """The topic of ``type_name`` under ``namespace``, else the bag's only topic of that type."""
    expected = f"{namespace.rstrip('/')}/{TOPIC_NAMES[type_name]}"
    if expected in bag.topics:
        return bag.topics[expected]
    candidates = bag.topics_of_type(type_name)
    if len(candidates) == 1 and candidates[0] in bag.topics:
        return bag.topics[candidates[0]]
    return None


def _required_topic(bag: Bag, type_name: str, namespace: str) -> TopicData:
    topic = _find_topic(bag, type_name, namespace)
    if topic is None:
        expected = f"{namespace.rstrip('/')}/{TOPIC_NAMES[type_name]}"
        raise MissingTopicError(
            f"{expected} ({type_name})", list(bag.available_topics), str(bag.path)
        )
    return topic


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


def _maneuver_span(bag: Bag, reference: TopicData, notes: list[str]) -> tuple[int, int]:
    """First and last step of the maneuver: the first reference to the one marked ``done``."""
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
    return first, last


def _late_references_note(
    bag: Bag, reference: TopicData, plant_steps: np.ndarray, first: int
) -> str | None:
    """Why plant states precede the first reference, when the recorder's counts say it: the
    recorder matched the trajectory's publisher late."""
    if not (plant_steps.size and plant_steps.min() < first and bag.counts is not None):
        return None
    counts = bag.counts.topics.get(reference.name)
    if counts is None or counts.first_step != first or first <= int(plant_steps.min()):
        return None
    return (
        f"the recording has plant states from step {int(plant_steps.min())} but references "
        "only "
        f"from step {first}: the recorder missed the first references (it matched the "
        "trajectory's publisher late)"
    )


def _missing_files_note(bag: Bag, lowest: int, start: int) -> str | None:
    """Which steps the files a split bag lacks held: all before ``lowest``, the lowest one
    present, when its first file is gone (the others' steps are named with the steps the
    maneuver lacks); ``start`` is the analysis's first step, the first with every state."""
    missing = [d.file for d in bag.damage if d.what == "file"]
    if not missing:
        return None
    first_gone = any(name.endswith("_0.mcap") for name in missing)
    return f"the bag's file(s) {', '.join(missing)} are missing: " + (
        f"steps before {lowest} are absent (the first file held the run's start); the analysis "
        f"starts at step {start}, the first step of what is left with every state"
        if first_gone
        else "the steps they held are among those the maneuver lacks"
    )


def _steps_with_states(
    bag: Bag,
    span: np.ndarray,
    plant_steps: np.ndarray,
    controller_steps: np.ndarray,
    notes: list[str],
) -> np.ndarray:
    """The steps of ``span`` that have both a plant and a controller state in the bag."""
    keep = np.isin(span, plant_steps) & np.isin(span, controller_steps)
    if not keep.any():
        raise AnalysisError(
            f"bag {bag.path}: plant state, reference and controller state share no step "
            f"(reference steps {int(span[0])}..{int(span[-1])})"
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
                f" (steps {step_ranges(span[~keep])}: they were in damaged chunks or missing "
                "files; every series and metric covers the other steps only)"
            )
        notes.append(lacking)
    return steps


def _after_leading_faults(
    bag: Bag, controller: TopicData, steps: np.ndarray, notes: list[str]
) -> np.ndarray:
    """``steps`` from the first one the controller answered without an input fault.

    Steps answered with an input fault (0 V, no errors): at the start they are not part of
    the controlled run (typically: the plant's first state came before the first
    reference); later they are faults, noted.
    """
    if "input_fault" not in controller:
        return steps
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
    return steps


def _time_axis(plant: TopicData, steps: np.ndarray, notes: list[str]) -> tuple[np.ndarray, float]:
    """t_k − t_first [s] of ``steps`` and the control period T [s], from the plant stamps: on
    the step grid when the stamps are on it, else the stamps themselves (a real-time run)."""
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
    return time, period


def run_signals(bag: Bag, namespace: str = DEFAULT_NAMESPACE) -> RunSignals:
    """Join the bag's tirebench topics by step over the maneuver (module docstring).

    Raises:
        MissingTopicError: plant state, reference or controller state is not in the bag.
        AnalysisError: the topics share no step.
    """
    plant = _required_topic(bag, PLANT_TYPE, namespace)
    reference = _required_topic(bag, REFERENCE_TYPE, namespace)
    controller = _required_topic(bag, CONTROLLER_TYPE, namespace)
    empty = [topic.name for topic in (plant, reference, controller) if len(topic) == 0]
    if empty:
        cause = (
            "every chunk that held them is damaged"
            if bag.damage
            else "the bag holds none of their messages"
        )
        raise AnalysisError(
            f"bag {bag.path}: no message of {', '.join(empty)} is left ({cause}); "
            "the run cannot be analysed"
        )
    command = _find_topic(bag, COMMAND_TYPE, namespace)
    notes: list[str] = []
    first, last = _maneuver_span(bag, reference, notes)
    plant_steps = plant["step"].astype(np.int64)
    late = _late_references_note(bag, reference, plant_steps, first)
    if late is not None:
        notes.append(late)
    span = np.arange(first, last + 1, dtype=np.int64)
    steps = _steps_with_states(bag, span, plant_steps, controller["step"].astype(np.int64), notes)
    steps = _after_leading_faults(bag, controller, steps, notes)
    missing = _missing_files_note(bag, min(first, int(plant_steps.min())), int(steps[0]))
    if missing is not None:
        notes.append(missing)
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
    time, period = _time_axis(plant, steps, notes)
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
        applied_next=applied_next["applied_voltage"],
        warnings=notes,
    )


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
