"""Where one lockstep step's and one real-time period's microseconds go (issue 18); JSON.

The critical path of a lockstep step k, in order (plant → controller → plant):

1. plant: PlantState k built and published, then /clock (after the state: off the path);
2. controller: waits, takes PlantState k, computes the law, publishes MotorCommand k,
   then ControllerState k (after the command: off the path);
3. plant: waits, takes MotorCommand k, integrates one period;
4. trajectory (in parallel, lookahead): takes /clock, publishes the Reference ahead.

Each piece is timed here on its own, with the real message types, the bench QoS,
and a subscriber of every topic in another process (so a publication does the
work it does in a run: serialise, hand to DDS, deliver to a matched reader);
the law and the integration with the `bench` set as the nodes run them.  A take is
timed both ways: rclpy's full deserialisation and the nodes' own (raw CDR, the few
fields they use read by layout, ``tirebench_node.layout_take``; absent on a tree
before it, then the nodes' way is the full one).  Each node's own work between its
take and its publication (the plant: admission, safety, integration, sensors, the
PlantState built; the controller: input checks, law, the MotorCommand built) is
timed on a real PlantNode and ControllerNode in this process, fed a closed-loop
``ramp`` step by step with their publishers short-circuited (publications are
timed above).  The
wake-ups are the remainder: the same run's ping-pong by hand (two processes,
a reused wait set, as the nodes wait) minus its two publications and two takes.
``sum_critical_us`` adds what lies on the path; the lockstep rate it implies
is next to nothing else: compare it with bench_lockstep.py's measured rate.

Usage: python bench/profile_step.py [--samples 2000]
"""

from __future__ import annotations

import argparse
import json
import math
import os
import statistics
import subprocess
import sys
import time
from collections.abc import Callable
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parent))

TOPICS = ("plant_state", "clock", "motor_command", "controller_state", "reference")


def subscriber_role(seconds: float) -> None:
    """The peer: one subscriber of every topic, taking and dropping what comes."""
    import rclpy
    from rclpy.executors import SingleThreadedExecutor
    from rclpy.node import Node
    from rosgraph_msgs.msg import Clock

    from tirebench_msgs.msg import ControllerState, MotorCommand, PlantState, Reference
    from tirebench_node.topics import BENCH_QOS

    rclpy.init()
    node = Node("profile_step_peer")
    types = (PlantState, Clock, MotorCommand, ControllerState, Reference)
    for topic, kind in zip(TOPICS, types, strict=True):
        node.create_subscription(kind, f"/profile_step/{topic}", lambda _m: None, BENCH_QOS)
    executor = SingleThreadedExecutor()
    executor.add_node(node)
    end = time.monotonic() + seconds
    while time.monotonic() < end:
        executor.spin_once(timeout_sec=0.05)
    rclpy.try_shutdown()


def per_call_us(function: Callable[[], object], samples: int) -> dict[str, float]:
    """Median and p99 of ``samples`` calls [µs] (wall clock: what the path waits for)."""
    times = []
    for _ in range(samples):
        began = time.perf_counter()
        function()
        times.append((time.perf_counter() - began) * 1e6)
    times.sort()
    return {"p50_us": statistics.median(times), "p99_us": times[int(0.99 * (len(times) - 1))]}


def alternating_us(functions: dict[str, Callable[[], object]], samples: int) -> dict:
    """Median µs of each function, measured in alternating rounds (the same machine load)."""
    times: dict[str, list[float]] = {name: [] for name in functions}
    failures = dict.fromkeys(functions, 0)
    rounds = 10
    for _ in range(rounds):
        for name, function in functions.items():
            for _ in range(max(samples // rounds, 1)):
                began = time.perf_counter()
                try:
                    function()
                except Exception as error:  # a refused publication: counted, not timed
                    failures[name] += 1
                    last_error = f"{type(error).__name__}: {error}"
                    continue
                times[name].append((time.perf_counter() - began) * 1e6)
                # Paced (outside the timed call) at about a 1 kHz loop's rate: back to back, the
                # peer falls behind and the reliable writer refuses to publish (history full).
                time.sleep(300e-6)
    result: dict = {
        name: statistics.median(values) if values else math.nan for name, values in times.items()
    }
    if any(failures.values()):
        result["failed_calls"] = failures
        result["last_error"] = last_error
    return result


def message_allocation(samples: int, publishers: dict) -> dict:
    """Issue 18's pre-allocated messages: build (+ publish) a new message per step against
    refilling the publisher's one, as the plant, the driver and the controller now do."""
    from tirebench_model.bench_sample import BenchSample
    from tirebench_model.parameters import load_parameter_set
    from tirebench_model.safety import SafetyCounters, SafetyStatus
    from tirebench_msgs.msg import ControllerState, MotorCommand, PlantState
    from tirebench_plant.plant_report import plant_state_message

    params = load_parameter_set("bench")
    sample = BenchSample(
        step=1,
        time=0.001,
        tire_speed=68.7,
        roller_speed=22.2,
        current=0.75,
        applied_voltage=1.0,
        status=SafetyStatus(),
        emergency_stop_latched=False,
        over_current_tripped=False,
        over_speed_tripped=False,
        counters=SafetyCounters(),
        friction_coefficient=-0.1,
        friction_source=0,
        normal_load=42.92,
    )
    state_values = dict(
        step=1,
        run_id=2,
        roller_speed_error=0.1,
        slip_velocity_error=0.01,
        virtual_current=0.7,
        current_error=0.01,
        lyapunov=0.001,
        estimated_friction_coefficient=-0.1,
        unsaturated_voltage=1.0,
        voltage=1.0,
        saturated=False,
        input_fault=False,
        friction_state_estimate=0.0,
        friction_innovation=0.0,
    )
    reused_state, reused_command, reused_report = PlantState(), MotorCommand(), ControllerState()

    def controller_new() -> None:
        publishers["motor_command"].publish(
            MotorCommand(step=1, run_id=2, voltage=1.0, sample_token=3)
        )
        publishers["controller_state"].publish(ControllerState(**state_values))

    def controller_reused() -> None:
        command = reused_command
        command.step, command.run_id, command.voltage, command.sample_token = 1, 2, 1.0, 3
        publishers["motor_command"].publish(command)
        for name, value in state_values.items():
            setattr(reused_report, name, value)
        publishers["controller_state"].publish(reused_report)

    plant = publishers["plant_state"]
    return {
        "plant_state_build": alternating_us(
            {
                "new": lambda: plant_state_message(sample, params),
                "reused": lambda: plant_state_message(sample, params, reused_state),
            },
            samples,
        ),
        "plant_state_build_and_publish": alternating_us(
            {
                "new": lambda: plant.publish(plant_state_message(sample, params)),
                "reused": lambda: plant.publish(plant_state_message(sample, params, reused_state)),
            },
            samples,
        ),
        "controller_command_and_state_publish": alternating_us(
            {"new": controller_new, "reused": controller_reused}, samples
        ),
    }


def layout_readers() -> dict | None:
    """The nodes' readers of a raw PlantState and MotorCommand (None: a tree without them)."""
    try:
        from tirebench_node.layout_take import LayoutReader, TakenCommand, TakenState
    except ImportError:
        return None
    from tirebench_msgs.msg import MotorCommand, PlantState

    return {
        "plant_state": LayoutReader(
            PlantState, "tirebench_msgs/msg/PlantState", TakenState, TakenState.FIELDS
        ),
        "motor_command": LayoutReader(
            MotorCommand, "tirebench_msgs/msg/MotorCommand", TakenCommand, TakenCommand.FIELDS
        ),
    }


def node_work(samples: int) -> dict:
    """Each node's work between its take and its publication, on the real nodes (docstring).

    The plant: from the taken MotorCommand k to the publish call of PlantState k + 1; the
    controller: from the taken PlantState k to the publish call of MotorCommand k (its
    ControllerState is built and published after that, off the path).  Medians [µs].
    """
    from node_loop import NodeLoop
    from rclpy.serialization import serialize_message

    loop = NodeLoop(run_id=0x5EED)
    plant, controller = loop.plant, loop.controller
    sent: dict[str, list] = {"state": [], "command": []}
    published_at: dict[str, float] = {}

    def capture(kind: str) -> Callable[[object], None]:
        def publish(message: object) -> None:
            published_at[kind] = time.perf_counter()
            sent[kind].append(message)

        return publish

    plant.state_publisher.publish = capture("state")
    plant.clock_publisher.publish = lambda _m: None
    controller.command_publisher.publish = capture("command")
    controller.state_publisher.publish = lambda _m: None
    loop.reset()
    plant_us, controller_us = [], []
    plant.supervisor.forget_command()
    plant.reset_pending = False
    plant.publish_state()
    for k in range(min(samples, len(loop.times) - 2)):
        controller._on_reference(loop.reference(k))  # ahead of the state (lookahead): off the path
        state = sent["state"][-1]
        taken = loop.read_state(serialize_message(state), type(state))
        began = time.perf_counter()
        controller._on_state(taken)
        controller_us.append((published_at["command"] - began) * 1e6)
        answer = sent["command"][-1]
        command = loop.read_command(serialize_message(answer), type(answer))
        began = time.perf_counter()
        plant._on_command(command)
        plant.advance(plant.bench_time(k))
        plant.supervisor.forget_command()
        plant.publish_state()
        plant_us.append((published_at["state"] - began) * 1e6)
    loop.destroy()
    return {
        "steps": len(plant_us),
        "plant_command_to_state_p50_us": statistics.median(plant_us),
        "controller_state_to_command_p50_us": statistics.median(controller_us),
        "layout_take": loop.layout_take,
    }


def profile(samples: int, env: dict[str, str]) -> dict:
    import rclpy
    from bench_controller import recorded_inputs
    from rclpy.node import Node
    from rosgraph_msgs.msg import Clock

    from tirebench_control.comparison import controller_map, parameter_set
    from tirebench_control.controller_factory import build_controller
    from tirebench_model.parameters import load_parameter_set
    from tirebench_model.simulator import BenchSimulator
    from tirebench_msgs.msg import ControllerState, MotorCommand, PlantState, Reference
    from tirebench_node.node_runtime import ManualTakeGroup, MessageWaiter
    from tirebench_node.topics import BENCH_QOS

    peer = subprocess.Popen(
        [sys.executable, __file__, "--role", "peer", "--seconds", "120"],
        env=env,
        stdout=subprocess.DEVNULL,
        stderr=subprocess.DEVNULL,
    )
    try:
        rclpy.init()
        node = Node("profile_step")
        types = (PlantState, Clock, MotorCommand, ControllerState, Reference)
        publishers = {
            t: node.create_publisher(k, f"/profile_step/{t}", BENCH_QOS)
            for t, k in zip(TOPICS, types, strict=True)
        }
        # This process reads its own states and commands back (a take with a message ready).
        group = ManualTakeGroup()
        own = {
            t: node.create_subscription(
                k, f"/profile_step/{t}", lambda _m: None, BENCH_QOS, callback_group=group
            )
            for t, k in (("plant_state", PlantState), ("motor_command", MotorCommand))
        }
        deadline = time.monotonic() + 30
        while time.monotonic() < deadline and any(
            p.get_subscription_count() < 1 for p in publishers.values()
        ):
            time.sleep(0.05)
        matched = all(p.get_subscription_count() >= 1 for p in publishers.values())
        time.sleep(1.0)
        messages = {
            "plant_state": PlantState(step=1, tire_speed=68.7, roller_speed=22.2, current=0.75),
            "clock": Clock(),
            "motor_command": MotorCommand(step=1, voltage=1.0),
            "controller_state": ControllerState(step=1),
            "reference": Reference(step=1),
        }
        result: dict = {"peer_matched": matched, "publish": {}, "take": {}, "take_by_layout": {}}
        for topic, publisher in publishers.items():
            message = messages[topic]
            result["publish"][topic] = per_call_us(
                lambda p=publisher, m=message: p.publish(m), samples
            )
        kinds = {"plant_state": PlantState, "motor_command": MotorCommand}
        readers = layout_readers()
        for way in ("full", "layout"):
            if way == "layout":
                if readers is None:
                    break  # a tree before tirebench_node.layout_take: the full way only
                for subscription in own.values():
                    node.destroy_subscription(subscription)
                own = {
                    t: node.create_subscription(
                        k, f"/profile_step/{t}", lambda _m: None, BENCH_QOS,
                        callback_group=group, raw=True,
                    )
                    for t, k in kinds.items()
                }  # fmt: skip
                time.sleep(0.5)
            waiter = MessageWaiter(node, list(own.values()))
            for topic, subscription in own.items():
                publisher, message = publishers[topic], messages[topic]
                read = readers[topic].read if way == "layout" and readers else lambda d: d

                def take(s=subscription, p=publisher, m=message, r=read, w=waiter) -> None:
                    p.publish(m)
                    w.wait(0.1)
                    r(MessageWaiter.take(s))

                both = per_call_us(take, samples)
                alone = result["publish"][topic]
                result["take" if way == "full" else "take_by_layout"][topic] = {
                    "publish_wait_take_p50_us": both["p50_us"],
                    "wait_and_take_p50_us": both["p50_us"] - alone["p50_us"],
                }
            waiter.destroy()
        # Last, without this process's own readers: never taken here, they would fill up and
        # the reliable writer refuse to publish (only the peer reads from now on).
        for subscription in own.values():
            node.destroy_subscription(subscription)
        result["message_allocation_p50_us"] = message_allocation(samples, publishers)
        result["node_work"] = node_work(samples)
        rclpy.try_shutdown()
    finally:
        peer.kill()
        peer.wait()
    params = load_parameter_set("bench")
    simulator = BenchSimulator(params)
    simulator.reset(tire_speed=68.7, roller_speed=22.2, current=0.75)
    result["plant_integration"] = per_call_us(lambda: simulator.step(1.0, 1e-3), samples)
    measurements, references, _spec = recorded_inputs(samples)
    controller = build_controller(
        "backstepping", parameter_set("bench"), controller_map("bench", "plant")
    )
    pairs = iter(list(zip(measurements, references, strict=True)) * 2)
    result["control_law"] = per_call_us(lambda: controller.compute(*next(pairs)), samples)
    return result


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--samples", type=int, default=2000)
    parser.add_argument("--role", choices=("peer",), help=argparse.SUPPRESS)
    parser.add_argument("--seconds", type=float, default=120, help=argparse.SUPPRESS)
    args = parser.parse_args()
    if args.role:
        subscriber_role(args.seconds)
        return 0
    from bench_lockstep import ping_pong

    from tirebench_bringup.ros_environment import claim_domain_id, ros_environment

    claim = claim_domain_id()
    env = ros_environment(claim.domain_id)
    os.environ.update({k: env[k] for k in ("ROS_DOMAIN_ID", "ROS_AUTOMATIC_DISCOVERY_RANGE")})
    load_start = os.getloadavg()
    parts = profile(args.samples, env)
    round_trips = ping_pong(env, 3.0, True)
    claim.release()
    publish = {t: v["p50_us"] for t, v in parts["publish"].items()}
    full_take = {t: v["wait_and_take_p50_us"] for t, v in parts["take"].items()}
    # The nodes take by layout where the tree has it (tirebench_node.layout_take).
    take = {t: v["wait_and_take_p50_us"] for t, v in parts.get("take_by_layout", {}).items()}
    take = take or full_take
    work = parts["node_work"]
    ping_pong_us = 1e6 / round_trips
    # A ping-pong round trip = 2 publications + 2 wait-and-takes (+ its own small loop).
    wake_remainder = ping_pong_us - publish["plant_state"] - publish["motor_command"]
    critical = {
        "plant: publish PlantState": publish["plant_state"],
        "controller: wait + take PlantState": take["plant_state"],
        "controller: taken state -> MotorCommand publish call (checks, law, message)": work[
            "controller_state_to_command_p50_us"
        ],
        "controller: publish MotorCommand": publish["motor_command"],
        "plant: wait + take MotorCommand": take["motor_command"],
        "plant: taken command -> PlantState publish call (safety, integration, sensors, "
        "message)": work["plant_command_to_state_p50_us"],
    }
    within = {
        "controller: control law alone (backstepping)": parts["control_law"]["p50_us"],
        "plant: integration alone (bench, lugre_distributed N = 50)": parts["plant_integration"][
            "p50_us"
        ],
        "wait + take with rclpy's full deserialisation": full_take,
        "nodes take by layout": work["layout_take"],
    }
    off_path = {
        "plant: publish /clock (after the state)": publish["clock"],
        "controller: publish ControllerState (after the command)": publish["controller_state"],
        "trajectory: publish Reference (lookahead, in parallel)": publish["reference"],
    }
    total = sum(critical.values())
    print(
        json.dumps(
            {
                "benchmark": "one lockstep step's critical path, piece by piece (median µs)",
                "parameter_set": "bench (K_f != K_m: motor model not energy-conserving)",
                "cpu_count": os.cpu_count(),
                "load_average": [load_start, os.getloadavg()],
                "note": "a shared 2-core machine: other sessions ran; medians of "
                f"{args.samples} calls each",
                "critical_path_us": critical,
                "sum_critical_us": total,
                "within_the_path_us": within,
                "implied_steps_per_second": 1e6 / total,
                "off_path_us": off_path,
                "message_allocation_p50_us": parts["message_allocation_p50_us"],
                "ping_pong_by_hand_round_trips_per_second": round_trips,
                "ping_pong_round_trip_us": ping_pong_us,
                "ping_pong_wake_ups_and_takes_us": wake_remainder,
                "real_time_period": {
                    "note": "in real time the same pieces run once per 1 ms tick; the plant's "
                    "tick spins ≤ rt_busy_wait (100 µs) before the deadline, then publishes "
                    "PlantState and integrates the next period with the newest command",
                    "plant_work_per_tick_us": publish["plant_state"]
                    + publish["clock"]
                    + take["motor_command"]
                    + work["plant_command_to_state_p50_us"],
                    "controller_answer_us": take["plant_state"]
                    + work["controller_state_to_command_p50_us"]
                    + publish["motor_command"],
                },
                "raw": parts,
            },
            indent=2,
        )
    )
    return 0


if __name__ == "__main__":
    sys.exit(main())
