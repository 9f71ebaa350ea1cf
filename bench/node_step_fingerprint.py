"""The plant and controller nodes' step outputs, fingerprinted, and their CPU per step; JSON.

For work on the lockstep critical path (issue 18) that must not change one bit of what the
bench computes: a real PlantNode and ControllerNode in one process, their publishers
short-circuited, closed the loop by hand — reference k (the ``ramp``), PlantState k,
the controller's take and answer, the plant's take of the command, one period — for
``--steps`` steps of each configuration (friction models, the stateless plant, published
sensor noise, every controller kind, k_ω > 0, both observers).  Every message the two
nodes publish (PlantState, /clock, MotorCommand, ControllerState) goes into a SHA-256 as
its ``repr`` (each float as its shortest round-trip text, so equal digests mean equal
bits), the random ``sample_token`` left out.  The takes are the nodes' own (raw bytes
read by layout where the tree has ``tirebench_node.layout_take``, else the full
deserialisation), so a tree before and after a change of them gives comparable figures:
run it twice (e.g. the older tree's packages first on ``PYTHONPATH``) and compare.

Usage: python bench/node_step_fingerprint.py [--steps 3000] [--config bench ...] [--timing]
"""

from __future__ import annotations

import argparse
import hashlib
import json
import os
import re
import statistics
import subprocess
import sys
import tempfile
import time
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parent))

LUMPED = {"friction.model": "lugre_lumped", "friction.preset": "cdw1999"}
ROLLING = {"friction.model": "lugre_lumped_rolling", "friction.preset": "cdw1999"}
SENSORS = {
    "sensor_encoder_counts": 4096,
    "sensor_current_noise": 0.01,
    "sensor_friction_noise": 0.001,
    "sensor_current_bias": 0.002,
}
#: name: (parameters of both nodes, the plant's own, the controller's own)
CONFIGS: dict[str, tuple[dict, dict, dict]] = {
    "bench": ({}, {}, {}),
    "lumped": (LUMPED, {}, {}),
    "rolling": (ROLLING, {}, {}),
    "burckhardt": ({"friction.preset": "burckhardt_dry_asphalt"}, {}, {}),
    "magic": ({"friction.preset": "magic_formula_dry"}, {}, {}),
    "stateless": ({}, {"stateless_friction": True}, {}),
    "stateless_magic": ({"friction.preset": "magic_formula_dry"}, {"stateless_friction": True}, {}),
    "sensors": (SENSORS, {}, {}),
    "thesis": ({}, {}, {"controller": "thesis_form"}),
    "pi": ({}, {}, {"controller": "pi"}),
    "kw": ({}, {}, {"gains.roller_speed_gain": 5.0}),
    "obs_model": ({}, {}, {"observer": "model"}),
    "obs_inj": ({}, {}, {"observer": "injection"}),
    "obs_rolling": (ROLLING, {}, {"observer": "injection"}),
}
TOKEN = re.compile(r"sample_token=\d+")


def run_config(config: str, steps: int) -> dict:
    """One configuration in this process (called in a child per configuration)."""
    import rclpy
    import yaml
    from rclpy.serialization import serialize_message

    from tirebench_bringup.ros_environment import claim_domain_id, ros_environment

    claim = claim_domain_id()
    env = ros_environment(claim.domain_id)
    os.environ.update({k: env[k] for k in ("ROS_DOMAIN_ID", "ROS_AUTOMATIC_DISCOVERY_RANGE")})
    both, own_plant, own_controller = CONFIGS[config]
    document = {
        "/tirebench/plant": {"ros__parameters": {**both, **own_plant}},
        "/tirebench/controller": {"ros__parameters": {**both, **own_controller}},
    }
    with tempfile.NamedTemporaryFile("w", suffix=".yaml", delete=False) as file:
        yaml.safe_dump(document, file)
    from tirebench_node import node_runtime

    node_runtime.init(["node_step_fingerprint", "--ros-args", "--params-file", file.name])
    from node_loop import NodeLoop

    loop = NodeLoop(run_id=0x1234)
    plant, controller = loop.plant, loop.controller
    digest = hashlib.sha256()
    sent: dict[str, list] = {"state": [], "command": []}

    def publish(kind: str | None):
        def send(message: object) -> None:
            if kind is not None:
                sent[kind].append(message)
            digest.update(TOKEN.sub("", repr(message)).encode())

        return send

    plant.state_publisher.publish = publish("state")
    plant.clock_publisher.publish = publish(None)
    controller.command_publisher.publish = publish("command")
    controller.state_publisher.publish = publish(None)
    loop.reset()
    plant_us, controller_us = [], []
    count = min(steps, len(loop.times) - 1)
    for k in range(count):
        controller._on_reference(loop.reference(k))
        plant.reset_pending = False
        plant.supervisor.forget_command()
        began = time.perf_counter()
        plant.publish_state()
        published = time.perf_counter()
        state = sent["state"][-1]
        raw = serialize_message(state)
        began_controller = time.perf_counter()
        taken = loop.read_state(raw, type(state))
        controller._on_state(taken)
        answered = time.perf_counter()
        command = sent["command"][-1]
        raw = serialize_message(command)
        began_take = time.perf_counter()
        plant._on_command(loop.read_command(raw, type(command)))
        if plant.answered_step != k:
            raise RuntimeError(f"{config}: step {k} was not answered")
        plant.advance(plant.bench_time(k))
        stepped = time.perf_counter()
        if k:
            plant_us.append((published - began + stepped - began_take) * 1e6)
            controller_us.append((answered - began_controller) * 1e6)
    loop.destroy()
    rclpy.try_shutdown()
    claim.release()
    return {
        "steps": count,
        "sha256": digest.hexdigest(),
        "plant_take_step_state_cpu_p50_us": statistics.median(plant_us),
        "controller_take_answer_cpu_p50_us": statistics.median(controller_us),
    }


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--steps", type=int, default=3000)
    parser.add_argument("--config", nargs="*", default=list(CONFIGS), choices=list(CONFIGS))
    parser.add_argument("--timing", action="store_true", help="also the CPU medians per step")
    parser.add_argument("--child", help=argparse.SUPPRESS)
    args = parser.parse_args()
    if args.child:
        print(json.dumps(run_config(args.child, args.steps)))
        return 0
    results: dict = {
        "benchmark": "plant and controller nodes' step outputs (SHA-256) and CPU per step",
        "load_average_at_start": os.getloadavg(),
        "configurations": {},
    }
    for config in args.config:
        child = subprocess.run(
            [sys.executable, __file__, "--child", config, "--steps", str(args.steps)],
            capture_output=True,
            text=True,
            timeout=600,
        )
        try:
            figures = json.loads(child.stdout.strip().splitlines()[-1])
        except (IndexError, json.JSONDecodeError):
            figures = {"error": f"exited {child.returncode}: {child.stderr[-800:]}"}
        if not args.timing:
            figures = {k: v for k, v in figures.items() if not k.endswith("_us")}
        results["configurations"][config] = figures
    results["load_average_at_end"] = os.getloadavg()
    print(json.dumps(results, indent=2))
    return 0


if __name__ == "__main__":
    sys.exit(main())
