"""Hardware-in-the-loop: a ramp runs closed loop with the real driver against the device simulator.

The stack is the one of a real run — trajectory node, controller node
(backstepping), driver node — with the simulator (host-paced, 1 ms, 4096
counts/rev encoders, 5 mA current noise, 12-bit current ADC) behind a
pseudo-terminal instead of the bench.  The maneuver is a short ramp
(4 → 4.6 m/s at 1 m/s² from t = 0.3 s, 1.5 s in all), so the test stays
within the suite's time budget.

Tolerance, stated: the true slip and roller-speed tracking errors (the
simulator's truth against the reference) match those of the offline closed
loop with perfect measurements (:func:`tirebench_control.closed_loop.run_closed_loop`,
the same controller and reference) within

    |RMS(s̃)_HIL − RMS(s̃)_ideal| ≤ 0.2·RMS(s̃)_ideal + σ_s
    |max|ω̃2|_HIL − max|ω̃2|_ideal| ≤ 0.1·max|ω̃2|_ideal + 0.01 rad/s

with σ_s the computed slip resolution of the driver's estimators
(docs/hardware_protocol.md §7, ≈ 12 mm/s at 4096 counts/rev): quantisation
and noise may cost at most that much tracking.
"""

from __future__ import annotations

import re
import time
from pathlib import Path

import numpy as np
import pytest
from rclpy.qos import QoSProfile, ReliabilityPolicy

from tirebench_bringup.node_process import NodeProcess
from tirebench_control.closed_loop import run_closed_loop
from tirebench_control.controller_factory import build_controller
from tirebench_hardware.device_firmware import DeviceConfig
from tirebench_model.friction import make_friction_model
from tirebench_model.parameters import load_parameter_set, parameter_set_path
from tirebench_model.velocity_estimator import make_velocity_estimator, slip_noise
from tirebench_msgs.msg import PlantState
from tirebench_msgs.srv import ResetBench, StartManeuver
from tirebench_node import topics
from tirebench_plant.device_simulator import DeviceSimulator
from tirebench_trajectory.maneuver_presets import initial_bench_state, load_maneuver

NS = "/" + topics.NAMESPACE + "/"
T = 1e-3
MANEUVER = """\
maneuvers:
  short_ramp:
    description: "hardware-in-the-loop test: 4 -> 4.6 m/s at 1 m/s^2 from t = 0.3 s"
    duration: 1.5
    speed: {type: ramp, start: 4.0, end: 4.6, acceleration: 1.0, start_time: 0.3, blend_time: 0.2}
"""


def _start_nodes(
    node_launcher, start_driver, graph, link: Path, maneuver_file: Path
) -> tuple[NodeProcess, NodeProcess, NodeProcess]:
    """Driver, trajectory and controller nodes, lockstep, their topics matched to this process."""
    params_file = str(parameter_set_path("bench"))
    # Long timeouts: on a loaded machine a node may stall for a moment; in lockstep that
    # must cost time, not a 0 V step (the device itself waits: host pacing).
    driver = start_driver(link, "command_timeout:=5.0", "device_watchdog_timeout:=10.0")
    trajectory_node = node_launcher.run_node(
        "tirebench_trajectory",
        "trajectory_node",
        "--params-file",
        params_file,
        "-p",
        "mode:=lockstep",
        "-p",
        "maneuver:=short_ramp",
        "-p",
        f"maneuver_set:={maneuver_file}",
    )
    controller = node_launcher.run_node(
        "tirebench_control",
        "controller_node",
        "--params-file",
        params_file,
        "-p",
        "mode:=lockstep",
        "-p",
        "controller:=backstepping",
        "-p",
        "reference_wait:=5.0",
    )
    processes = (driver, trajectory_node, controller)
    for topic, publishers, subscribers in (
        (topics.PLANT_STATE, 1, 1),
        (topics.REFERENCE, 1, 1),
        (topics.MOTOR_COMMAND, 1, 1),
    ):
        ok = graph.wait_for_endpoints(
            NS + topic, publishers=publishers, subscribers=subscribers, timeout=60.0
        )
        assert ok, "\n".join(p.log_text()[-1500:] for p in processes)
    return processes


def _run_maneuver(
    graph, start, last_step: int, processes: tuple[NodeProcess, ...]
) -> list[PlantState]:
    """Reset the bench to ``start``, start the maneuver, watch it to ``last_step``."""
    states: list[PlantState] = []
    # Watching only (as the launcher does): best effort, so the driver never waits for this
    # process.
    graph.node.create_subscription(
        PlantState,
        NS + topics.PLANT_STATE,
        states.append,
        QoSProfile(depth=100, reliability=ReliabilityPolicy.BEST_EFFORT),
    )
    # This process seeing every endpoint does not mean the nodes have matched each other yet:
    # a reference published before the controller matched the trajectory would be lost
    # (VOLATILE).  The launcher waits 1 s; on a loaded machine that was seen to fall short.
    graph.spin(3.0)
    deadline = time.monotonic() + 15.0
    while True:  # the driver connects to the device within its reconnect interval
        response = graph.call_service(
            ResetBench,
            NS + topics.RESET_SERVICE,
            ResetBench.Request(
                tire_speed=start.tire_speed,
                roller_speed=start.roller_speed,
                current=start.current,
                friction_at_steady_state=start.friction_at_steady_state,
                step=0,
                time=0.0,
            ),
            timeout=30.0,
        )
        if response.success or time.monotonic() > deadline:
            break
        graph.spin(0.2)
    assert response.success, response.message
    started = graph.call_service(
        StartManeuver,
        NS + topics.START_SERVICE,
        StartManeuver.Request(maneuver="", first_step=0),
        timeout=30.0,
    )
    assert started.success, started.message
    assert started.last_step == last_step
    finished = graph.wait_for(lambda: bool(states) and states[-1].step >= last_step, 120.0)
    assert finished, (
        f"stopped at step {states[-1].step if states else None} of {last_step}\n"
        + "\n".join(p.log_text()[-1500:] for p in processes)
    )
    return states


def rms(x: np.ndarray) -> float:
    return float(np.sqrt(np.mean(x**2)))


def test_ramp_tracks_closed_loop_through_the_pty(
    node_launcher, start_driver, graph, tmp_path: Path
) -> None:
    params = load_parameter_set("bench")
    maneuver_file = tmp_path / "maneuvers.yaml"
    maneuver_file.write_text(MANEUVER)
    maneuver = load_maneuver("short_ramp", params, maneuver_set=maneuver_file)
    trajectory = maneuver.trajectory(params)
    reference = trajectory.sample_steps(T)
    last_step = len(reference) - 1
    start = initial_bench_state(trajectory, params)

    link = tmp_path / "device"
    simulator = DeviceSimulator(
        params, DeviceConfig(pacing="host", seed=3), link_path=link, record=True
    )
    with simulator:
        processes = _start_nodes(node_launcher, start_driver, graph, link, maneuver_file)
        controller = processes[2]
        states = _run_maneuver(graph, start, last_step, processes)
        records = simulator.call(lambda fw: list(fw.records))
    for process in processes:
        assert process.is_running(), process.log_text()[-2000:]

    # The device's truth for steps 0..K: the reset sample is step 0 (host pacing: one sample per
    # step).
    first = next(
        i
        for i, r in enumerate(records)
        if r.tire_speed == start.tire_speed and r.roller_speed == start.roller_speed
    )
    truth = records[first : first + last_step + 1]
    assert [r.sample - truth[0].sample for r in truth] == list(range(last_step + 1))
    assert states[-1].timed_out_steps == 0 and states[-1].rejected_commands == 0
    # The controller never answered a step of the maneuver without its reference (after the
    # last one it does, as there is none: not part of the run).
    faulted = [int(m) for m in re.findall(r"0 V: .*?step (\d+)", controller.log_text())]
    assert not [k for k in faulted if k <= last_step], faulted

    slip = np.array([r.slip_velocity for r in truth])
    roller = np.array([r.roller_speed for r in truth])
    slip_error = slip - reference.slip_velocity
    roller_error = roller - reference.roller_speed

    law = build_controller("backstepping", params, make_friction_model(params))
    ideal = run_closed_loop(
        params, reference, law, control_period=T, initial=start.as_initial_state()
    )
    ideal_slip_error = ideal.series["slip_velocity"] - reference.slip_velocity
    ideal_roller_error = ideal.series["roller_speed"] - reference.roller_speed

    estimator = make_velocity_estimator("kalman", 4096, T, bandwidth=150.0)
    sigma_s = slip_noise(params, estimator, estimator).slip_noise

    hil_rms, ideal_rms = rms(slip_error), rms(ideal_slip_error)
    hil_peak, ideal_peak = (
        float(np.max(np.abs(roller_error))),
        float(np.max(np.abs(ideal_roller_error))),
    )
    print(
        f"HIL slip error RMS {hil_rms * 1e3:.2f} mm/s (ideal {ideal_rms * 1e3:.2f}, sigma_s "
        f"{sigma_s * 1e3:.2f}); "
        f"roller error peak {hil_peak:.4f} rad/s (ideal {ideal_peak:.4f})"
    )
    assert abs(hil_rms - ideal_rms) <= 0.2 * ideal_rms + sigma_s
    assert abs(hil_peak - ideal_peak) <= 0.1 * ideal_peak + 0.01
    # It is a ramp that was tracked: the roller went from 4 to 4.6 m/s.
    assert roller[0] * params.roller_radius == pytest.approx(4.0, abs=1e-6)
    assert roller[-1] * params.roller_radius == pytest.approx(4.6, abs=0.02)
