"""The effective configuration is what runs and what the bag says (issue 12): `--set` friction
presets
for plant, trajectory and controller and a gain override, over DDS."""

from __future__ import annotations

import dataclasses

import numpy as np
import pytest
from launch_support import launch_and_collect

pytestmark = pytest.mark.ros

CRUISE = """
maneuvers:
  short_cruise:
    description: "test: 8 m/s for 0.6 s"
    duration: 0.6
    speed: {type: constant, value: 8.0}
"""


def test_set_overrides_are_in_the_bag_and_the_start_state_follows_them(
    graph, node_launcher, tmp_path
):
    from tirebench_bag import load_bag
    from tirebench_bringup.analysis import bench_parameters_of
    from tirebench_model.parameters import load_friction_preset, load_parameter_set
    from tirebench_trajectory.initial_state import initial_bench_state
    from tirebench_trajectory.maneuver_presets import load_maneuver

    short_maneuver_file = tmp_path / "cruise.yaml"
    short_maneuver_file.write_text(CRUISE)
    bag = tmp_path / "bag"
    run = launch_and_collect(
        graph,
        node_launcher,
        tmp_path / "run",
        "--maneuver",
        "short_cruise",
        "--maneuver-set",
        str(short_maneuver_file),
        "--record",
        str(bag),
        "--set",
        "plant.friction.preset:=cdw2003",
        "--set",
        "trajectory.friction.preset:=cdw2003",
        "--set",
        "controller.friction.preset:=cdw2003",
        "--set",
        "controller.gains.slip_gain:=80.0",
        timeout=180,
    )
    assert run.exit_code == 0, run.output

    configuration = load_bag(bag, topics=[]).run.effective_configuration
    nodes = configuration["nodes"]
    for node in ("plant", "trajectory", "controller"):
        assert nodes[node]["friction.preset"] == "cdw2003", node
        assert not any(k.startswith("friction.") and k != "friction.preset" for k in nodes[node]), (
            node
        )
    assert nodes["controller"]["gains.slip_gain"] == 80.0
    assert (configuration["mode"], configuration["control_period"]) == ("lockstep", 0.001)
    assert configuration["plant"] == {"kind": "simulated"}
    assert (
        configuration["maneuver"]["definition"]["duration"] == 0.6
    )  # the maneuver file's own entry
    # The analysis takes the effective plant parameters from the bag (no --params).
    assert bench_parameters_of(load_bag(bag, topics=[])).friction == load_friction_preset("cdw2003")

    # Independently: the bench set with the cdw2003 preset, and the same maneuver, inverted here.
    effective = dataclasses.replace(
        load_parameter_set("bench"), friction=load_friction_preset("cdw2003")
    )
    start = initial_bench_state(
        load_maneuver("short_cruise", effective, short_maneuver_file), effective
    )
    default = initial_bench_state(
        load_maneuver("short_cruise", load_parameter_set("bench"), short_maneuver_file),
        load_parameter_set("bench"),
    )
    assert (
        abs(start.tire_speed - default.tire_speed) > 1e-6
    )  # the preset changes ω1d(0): the test can fail
    # Step 0 and the first 0.5 s from the bag: the recorder is the subscriber the launcher starts
    # first and waits for; this process's own fresh subscription can match the plant a few steps
    # late on a loaded machine (it once missed step 0 in CI).
    recorded = load_bag(bag)

    def by_step(topic: str, field: str) -> dict[int, float]:
        data = recorded.topics["/tirebench/" + topic]
        return dict(zip(data["step"].astype(int).tolist(), data[field].tolist(), strict=True))

    state_speed, state_current = (
        by_step("plant_state", "tire_speed"),
        by_step("plant_state", "current"),
    )
    reference_speed = by_step("reference", "tire_speed")
    reference_current = by_step("reference", "current")
    assert state_speed[0] == pytest.approx(reference_speed[0], abs=1e-9)
    assert state_speed[0] == pytest.approx(start.tire_speed, abs=1e-9)
    # Steady rolling on the reference from the start: the current follows i_ad within 1 % for 0.5 s.
    steps = [k for k in range(0, 501) if k in state_current and k in reference_current]
    assert len(steps) == 501
    current = np.array([state_current[k] for k in steps])
    desired = np.array([reference_current[k] for k in steps])
    assert np.max(np.abs(current - desired) / np.abs(desired)) <= 0.01


def test_a_bag_recorded_by_hand_needs_no_params(
    graph, node_launcher, short_maneuver_file, tmp_path, ros_env
):
    """`tirebench record` next to nodes started by hand: the recorder reads the nodes'
    parameters."""
    import subprocess
    import time

    from tirebench_bag import load_bag
    from tirebench_bringup.analysis import bench_parameters_of
    from tirebench_bringup.node_process import find_executable
    from tirebench_model.parameters import load_friction_preset

    preset = ("-p", "friction.preset:=cdw2003")
    node_launcher.run_node("tirebench_plant", "plant_node", "-p", "parameter_set:=bench", *preset)
    node_launcher.run_node(
        "tirebench_trajectory",
        "trajectory_node",
        "-p",
        "maneuver:=short_ramp",
        "-p",
        f"maneuver_set:={short_maneuver_file}",
        *preset,
    )
    node_launcher.run_node("tirebench_control", "controller_node", *preset)
    tirebench = str(find_executable("tirebench_bringup", "tirebench"))
    bag = tmp_path / "bag"
    recorder = node_launcher.run_command(
        "record", [tirebench, "record", "-o", str(bag), "--stop-on-done"]
    )
    deadline = time.monotonic() + 60
    while not all(
        f"/tirebench/{node}"
        in "".join(
            line
            for line in recorder.log_text().splitlines()
            if "run configuration: parameters of" in line
        )
        for node in ("plant", "trajectory", "controller")
    ):
        assert time.monotonic() < deadline, recorder.log_text()
        time.sleep(0.2)
    launch = node_launcher.run_command(
        "attach",
        [
            tirebench,
            "launch",
            "--attach",
            "--maneuver",
            "short_ramp",
            "--maneuver-set",
            str(short_maneuver_file),
            "--extra-subscribers",
            "1",
            "--run-dir",
            str(tmp_path / "run"),
            "--timeout",
            "120",
        ],
    )
    assert launch.wait(timeout=150) == 0, launch.log_text()
    assert recorder.wait(timeout=30) == 0, recorder.log_text()
    loaded = load_bag(bag, topics=[])
    assert loaded.run.effective_configuration["nodes"]["plant"]["friction.preset"] == "cdw2003"
    assert bench_parameters_of(loaded).friction == load_friction_preset("cdw2003")
    assert (
        loaded.verdict is not None and loaded.verdict.valid and "launcher" in loaded.verdict.source
    )
    analysis = subprocess.run(
        [
            tirebench,
            "analyze",
            str(bag),
            "--out",
            str(tmp_path / "report"),
            "--no-figures",
            "--no-csv",
        ],
        capture_output=True,
        text=True,
        timeout=120,
        env=ros_env,
    )
    assert analysis.returncode == 0, analysis.stderr
