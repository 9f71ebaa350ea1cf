"""A lockstep run over DDS is the offline closed loop, sample for sample (issue 6).

Three processes (plant, trajectory, controller) started by `tirebench launch`
exchange the custom messages over DDS; this test process subscribes to every
tirebench topic and compares each sample with
:func:`tirebench_control.closed_loop.run_closed_loop` on the same bench,
maneuver, controller and start, computed here.

The ramp is launched twice: the first launch runs to its end and every sample is compared with
the offline loop; the second, the same launch, is interrupted (SIGINT, as Ctrl-C) once its plant
has passed step ``CUT_STEPS`` + ``CUT_MARGIN``, and its first ``CUT_STEPS`` samples must equal the
first launch's exactly.  (Running the second launch to the end cost the suite a full ramp.  A
shorter maneuver would not do for the second launch: the trajectory library's references of a
shorter maneuver differ from the ramp's in the last bits.)
"""

from __future__ import annotations

import os
import signal

import numpy as np
import pytest
from launch_support import launch_and_collect

pytestmark = pytest.mark.ros

MANEUVER = "ramp"
PERIOD = 1e-3
CUT_STEPS = 2_500  # [steps] compared between the two launches: steady start, blend, ramp
CUT_MARGIN = 200  # [steps] past CUT_STEPS before the interrupt: every earlier sample was sent
EXIT_INTERRUPTED = 130  # `tirebench launch` on SIGINT (launcher docstring)


@pytest.fixture(scope="module")
def offline():
    from tirebench_control.closed_loop import run_closed_loop
    from tirebench_control.controller_factory import build_controller
    from tirebench_model.friction import make_friction_model
    from tirebench_model.parameters import load_parameter_set
    from tirebench_trajectory.initial_state import initial_bench_state
    from tirebench_trajectory.maneuver_presets import load_maneuver

    params = load_parameter_set("bench")
    trajectory = load_maneuver(MANEUVER, params).trajectory(params)
    reference = trajectory.sample_steps(PERIOD)
    start = initial_bench_state(trajectory, params)
    controller = build_controller("backstepping", params, make_friction_model(params))
    return run_closed_loop(
        params, reference, controller, control_period=PERIOD, initial=start.as_initial_state()
    )


@pytest.fixture(scope="module")
def lockstep_runs(tmp_path_factory, ros_env):
    """The ramp in lockstep to its end, then the same launch interrupted at step CUT_STEPS +
    CUT_MARGIN (module scope: they take a while)."""
    from conftest import NodeLauncher

    from tirebench_bringup.graph import GraphObserver

    runs = []
    with GraphObserver("lockstep_test_observer") as graph:
        for index in (1, 2):
            launcher = NodeLauncher(ros_env, tmp_path_factory.mktemp(f"logs{index}"))
            interrupted: list[int] = []

            def interrupt_past_the_cut(run, launcher=launcher, interrupted=interrupted):
                if not interrupted and max(run.plant_states, default=-1) >= CUT_STEPS + CUT_MARGIN:
                    (launch,) = launcher.processes
                    os.kill(launch.process.pid, signal.SIGINT)
                    interrupted.append(max(run.plant_states))

            try:
                runs.append(
                    launch_and_collect(
                        graph,
                        launcher,
                        tmp_path_factory.mktemp(f"run{index}"),
                        "--maneuver",
                        MANEUVER,
                        "--params",
                        "bench",
                        "--controller",
                        "backstepping",
                        "--mode",
                        "lockstep",
                        name=f"launch{index}",
                        during=interrupt_past_the_cut if index == 2 else None,
                    )
                )
            finally:
                launcher.stop_all()
            if index == 2:
                # e.g. a node lost on a starved machine: the launcher's output says which
                assert interrupted, (
                    "the second launch ended before its cut:\n" + (runs[-1].output[-3000:])
                )
    return runs


def series(messages: dict, steps: int, field: str) -> np.ndarray:
    return np.array([getattr(messages[k], field) for k in range(steps)])


def test_launch_finishes_without_timeouts(lockstep_runs, offline):
    steps = offline.series["time"].size
    full, cut = lockstep_runs
    assert full.exit_code == 0, full.output[-2000:]
    assert set(range(steps)) <= set(full.plant_states)
    assert set(range(steps)) <= set(full.controller_states)
    last = full.plant_states[steps - 1]
    assert last.timed_out_steps == 0 and last.rejected_commands == 0
    assert full.references[steps - 1].done and not full.references[steps - 2].done
    # The interrupted launch: stopped by its SIGINT, without a timeout up to the cut.
    assert cut.exit_code == EXIT_INTERRUPTED, cut.output[-2000:]
    assert set(range(CUT_STEPS + 1)) <= set(cut.plant_states)
    assert set(range(CUT_STEPS)) <= set(cut.controller_states)
    last = cut.plant_states[CUT_STEPS]
    assert last.timed_out_steps == 0 and last.rejected_commands == 0
    assert not any(cut.references[k].done for k in range(CUT_STEPS))


@pytest.mark.parametrize(
    "message_field,offline_field",
    [
        ("tire_speed", "tire_speed"),
        ("roller_speed", "roller_speed"),
        ("current", "current"),
        ("slip_velocity", "slip_velocity"),
        ("slip_ratio", "slip_ratio"),
        ("friction_coefficient", "friction_coefficient"),
        ("roller_surface_speed", "roller_surface_speed"),
    ],
)
def test_plant_state_equals_offline(lockstep_runs, offline, message_field, offline_field):
    steps = offline.series["time"].size
    over_dds = series(lockstep_runs[0].plant_states, steps, message_field)
    expected = offline.series[offline_field]
    assert np.max(np.abs(over_dds - expected)) < 1e-9


@pytest.mark.parametrize(
    "message_field,offline_field",
    [
        ("voltage", "voltage_command"),
        ("unsaturated_voltage", "voltage_unsaturated"),
        ("slip_velocity_error", "slip_velocity_error"),
        ("roller_speed_error", "roller_speed_error"),
        ("virtual_current", "current_reference"),
        ("current_error", "current_error"),
        ("lyapunov", "lyapunov"),
        ("estimated_friction_coefficient", "estimated_friction"),
    ],
)
def test_controller_state_equals_offline(lockstep_runs, offline, message_field, offline_field):
    steps = offline.series["time"].size
    over_dds = series(lockstep_runs[0].controller_states, steps, message_field)
    assert np.max(np.abs(over_dds - offline.series[offline_field])) < 1e-9


def test_applied_voltage_is_the_previous_command(lockstep_runs, offline):
    steps = offline.series["time"].size
    applied = series(lockstep_runs[0].plant_states, steps, "applied_voltage")
    # PlantState k carries the voltage applied over the period that ended at t_k.
    assert np.max(np.abs(applied[1:] - offline.series["voltage_applied"][:-1])) < 1e-9


def test_references_equal_the_library(lockstep_runs, offline):
    steps = offline.series["time"].size
    for name, values in offline.reference.items():
        if name == "time":
            continue
        assert np.array_equal(series(lockstep_runs[0].references, steps, name), values), name


def _same_message(a, b) -> bool:
    """Field-by-field equality where NaN equals NaN (ControllerState's observer fields are NaN
    without one)."""
    for name in a.get_fields_and_field_types():
        x, y = getattr(a, name), getattr(b, name)
        if isinstance(x, float) and isinstance(y, float) and np.isnan(x) and np.isnan(y):
            continue
        if x != y:
            return False
    return True


def test_two_runs_are_identical(lockstep_runs, offline):
    first, second = lockstep_runs
    steps = CUT_STEPS  # the second launch was interrupted past this step (module docstring)
    assert steps < offline.series["time"].size
    # Equal but for the identity: each launch is its own run, each sample has its own token.
    assert first.plant_states[0].run_id != second.plant_states[0].run_id
    assert all(m.run_id == first.plant_states[0].run_id for m in first.controller_states.values())
    for k in range(steps):
        assert without_identity(first.plant_states[k]) == without_identity(
            second.plant_states[k]
        ), k
        assert _same_message(
            without_identity(first.controller_states[k]),
            without_identity(second.controller_states[k]),
        ), k


# -- with the friction-state observer (issue 19) ------------------------------------

OBSERVER_CASES = {"model_steady": ("model", False), "injection_cold": ("injection", True)}
OBSERVER_FIELDS = [
    ("voltage", "voltage_command"),
    ("slip_velocity_error", "slip_velocity_error"),
    ("current_error", "current_error"),
    ("lyapunov", "lyapunov"),
    ("estimated_friction_coefficient", "estimated_friction"),
    ("friction_state_estimate", "friction_state_estimate"),
    ("friction_innovation", "friction_innovation"),
]


@pytest.fixture(scope="module", params=list(OBSERVER_CASES))
def observer_case(request, short_maneuver_file, tmp_path_factory, ros_env):
    """(offline closed loop, lockstep run) of the short ramp with an observer, steady or cold start.

    The cold case also checks that the launcher tells the controller the run's start
    (controller/reset_run): a controller that started its observer steady would differ.
    """
    from conftest import NodeLauncher

    from tirebench_bringup.graph import GraphObserver
    from tirebench_control.closed_loop import run_closed_loop
    from tirebench_control.controller_factory import build_controller
    from tirebench_control.friction_observer import ObserverSettings
    from tirebench_model.friction import make_friction_model
    from tirebench_model.parameters import load_parameter_set
    from tirebench_trajectory.initial_state import initial_bench_state
    from tirebench_trajectory.maneuver_presets import load_maneuver

    kind, cold = OBSERVER_CASES[request.param]
    params = load_parameter_set("bench")
    trajectory = load_maneuver("short_ramp", params, short_maneuver_file).trajectory(params)
    start = initial_bench_state(trajectory, params, cold=cold)
    controller = build_controller(
        "backstepping",
        params,
        make_friction_model(params),
        None,
        ObserverSettings(kind, injection_gain=10.0),
    )
    offline = run_closed_loop(
        params,
        trajectory.sample_steps(PERIOD),
        controller,
        control_period=PERIOD,
        initial=start.as_initial_state(),
    )
    run_dir = tmp_path_factory.mktemp(f"run_{request.param}")
    with GraphObserver(f"lockstep_observer_{request.param}") as graph:
        launcher = NodeLauncher(ros_env, tmp_path_factory.mktemp(f"logs_{request.param}"))
        try:
            # Recorded: the recorder is the subscriber the launcher starts first and waits for, so
            # the bag has every step even when this process's fresh subscriptions match late.
            run = launch_and_collect(
                graph,
                launcher,
                run_dir,
                "--maneuver",
                "short_ramp",
                "--maneuver-set",
                str(short_maneuver_file),
                "--params",
                "bench",
                "--controller",
                "backstepping",
                "--mode",
                "lockstep",
                "--set",
                f"controller.observer:={kind}",
                "--set",
                "controller.observer_injection_gain:=10.0",
                *(["--cold"] if cold else []),
                "--record",
                str(run_dir / "bag"),
                name=f"launch_{request.param}",
            )
        finally:
            launcher.stop_all()
    return offline, run, run_dir / "bag"


def _by_step(bag, topic: str, field: str, steps: int) -> np.ndarray:
    """``field`` of ``topic`` in the bag for steps 0..steps-1 (every step must be there)."""
    data = bag.topic(topic)
    index = {int(k): i for i, k in enumerate(data["step"])}
    assert set(range(steps)) <= set(index), (topic, "steps missing from the bag")
    return np.asarray(data[field])[[index[k] for k in range(steps)]]


def test_lockstep_with_the_observer_equals_offline(observer_case):
    from tirebench_bag import load_bag

    offline, run, bag_path = observer_case
    assert run.exit_code == 0, run.output[-2000:]
    bag = load_bag(bag_path)
    # a normal end says so (the launcher stops the recorder with SIGINT after its verdict)
    assert bag.info.custom_data["tirebench.closed_by"].startswith("run finished"), bag.info
    steps = offline.series["time"].size
    for field in ("tire_speed", "roller_speed", "current", "friction_coefficient"):
        recorded = _by_step(bag, "/tirebench/plant_state", field, steps)
        assert np.max(np.abs(recorded - offline.series[field])) < 1e-9, field
    for message_field, offline_field in OBSERVER_FIELDS:
        over_dds = _by_step(bag, "/tirebench/controller_state", message_field, steps)
        assert np.all(np.isfinite(over_dds)), message_field
        assert np.max(np.abs(over_dds - offline.series[offline_field])) < 1e-9, message_field


def without_identity(message):
    """A copy of ``message`` with run_id and sample_token zeroed."""
    import copy

    message = copy.copy(message)
    message.run_id = 0
    if hasattr(message, "sample_token"):
        message.sample_token = 0
    return message
