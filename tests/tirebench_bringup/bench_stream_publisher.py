"""Test helper: publish a synthetic, step-numbered tirebench stream.

Publishes, for steps k = first … first+steps−1, ``/clock``, ``PlantState``,
``Reference``, ``MotorCommand`` and ``ControllerState`` with the bench QoS
(RELIABLE, KEEP_ALL), every field a known function of k (:func:`plant_state`
and friends), so that a test can check a recording value by value.  It waits
until every publisher has ``--wait-subscribers`` subscribers before the first
step and until every sample is acknowledged before it exits.

Run: ``python bench_stream_publisher.py --steps 2000 --rate 1000``
(``--rate 0``: as fast as the QoS lets it).  ``--hold`` keeps it alive after
the last step until SIGINT.  ``--skip K`` leaves step K out on every topic
(to exercise the missed-message count).
"""

from __future__ import annotations

import argparse
import math
import sys
import time

T0_NS = 1_000_000_000  # bench time of step 0 [ns]
PERIOD_NS = 1_000_000  # 1 ms control period


def stamp_ns(k: int) -> int:
    return T0_NS + k * PERIOD_NS


def plant_values(k: int) -> dict[str, float | int | bool]:
    return {
        "tire_speed": 66.0 + 1e-3 * k,
        "roller_speed": 22.0 + 5e-4 * k,
        "current": 0.75 + 0.1 * math.sin(k / 50.0),
        "commanded_voltage": 7.5 + math.cos(k / 30.0),
        "applied_voltage": 7.5 + math.cos(k / 30.0),
        "roller_surface_speed": 0.36 * (22.0 + 5e-4 * k),
        "slip_velocity": -0.02 - 1e-6 * k,
        "slip_ratio": -0.0025,
        "friction_coefficient": -0.1 - 1e-5 * k,
        "normal_load": 42.92,
        "mean_bristle_deflection": 1e-4 * math.sin(k / 10.0),
        "voltage_clipped": k % 97 == 0,
        "clipped_commands": k // 97 + 1,
    }


def reference_values(k: int, last: int) -> dict[str, float | int | bool]:
    t = k * PERIOD_NS * 1e-9
    return {
        "roller_surface_speed": 8.0 + 0.01 * t,
        "roller_surface_acceleration": 0.01,
        "roller_speed": (8.0 + 0.01 * t) / 0.36,
        "friction_coefficient": -0.1,
        "slip_velocity": -0.02 + 1e-3 * math.sin(t),
        "tire_speed": 66.0 + t,
        "current": 0.75,
        "voltage": 7.0 + t,
        "feasible": True,
        "tightest_margin": 0.25,
        "done": k == last,
    }


def command_values(k: int) -> dict[str, float]:
    return {"voltage": 7.5 + math.cos(k / 30.0)}


def controller_values(k: int) -> dict[str, float | bool]:
    return {
        "roller_speed_error": 1e-3 * math.sin(k / 20.0),
        "slip_velocity_error": 1e-4 * math.cos(k / 20.0),
        "virtual_current": 0.75 + 1e-3 * k,
        "current_error": 1e-5 * k,
        "lyapunov": 1e-6 * k,
        "estimated_friction_coefficient": -0.1,
        "unsaturated_voltage": 30.0 if k % 97 == 0 else 7.5,
        "voltage": 24.0 if k % 97 == 0 else 7.5,
        "saturated": k % 97 == 0,
    }


def _fill(message, values: dict) -> None:
    for name, value in values.items():
        setattr(message, name, value)


def main() -> int:
    parser = argparse.ArgumentParser()
    parser.add_argument("--steps", type=int, default=1000)
    parser.add_argument("--first", type=int, default=0)
    parser.add_argument("--rate", type=float, default=1000.0, help="steps per second; 0 = unpaced")
    parser.add_argument("--namespace", default="/tirebench")
    parser.add_argument("--frame-id", default="")
    parser.add_argument("--skip", type=int, action="append", default=[])
    parser.add_argument(
        "--bogus-command-after",
        type=int,
        action="append",
        default=[],
        help="after step K also publish MotorCommand(step=2**64-1) (a bogus step)",
    )
    parser.add_argument("--wait-subscribers", type=int, default=1)
    parser.add_argument("--hold", action="store_true")
    parser.add_argument("--no-clock", action="store_true")
    parser.add_argument(
        "--plant-clock-qos", action="store_true", help="publish /clock with CLOCK_QOS"
    )
    parser.add_argument(
        "--topics",
        nargs="+",
        default=["plant_state", "reference", "motor_command", "controller_state"],
        help="which of the four tirebench topics to publish",
    )
    args = parser.parse_args()

    import rclpy
    from builtin_interfaces.msg import Time
    from rclpy.duration import Duration
    from rclpy.executors import ExternalShutdownException, SingleThreadedExecutor
    from rclpy.node import Node
    from rosgraph_msgs.msg import Clock

    from tirebench_msgs.msg import ControllerState, MotorCommand, PlantState, Reference
    from tirebench_node import topics

    rclpy.init()
    node = Node("bench_stream_publisher", namespace=args.namespace)
    executor = SingleThreadedExecutor()
    executor.add_node(node)
    kinds = {
        "plant": (PlantState, topics.PLANT_STATE),
        "reference": (Reference, topics.REFERENCE),
        "command": (MotorCommand, topics.MOTOR_COMMAND),
        "controller": (ControllerState, topics.CONTROLLER_STATE),
    }
    publishers = {
        key: node.create_publisher(cls, topic, topics.BENCH_QOS)
        for key, (cls, topic) in kinds.items()
        if topic in args.topics
    }
    if not args.no_clock:
        # KEEP_ALL like the bench topics by default: with the plant's CLOCK_QOS
        # (KEEP_LAST 100) a subscriber that lags 100 samples loses /clock
        # messages (seen here at 1 kHz under load); --plant-clock-qos uses it.
        publishers["clock"] = node.create_publisher(
            Clock, topics.CLOCK, topics.CLOCK_QOS if args.plant_clock_qos else topics.BENCH_QOS
        )
    try:
        deadline = time.monotonic() + 30.0
        while any(p.get_subscription_count() < args.wait_subscribers for p in publishers.values()):
            if time.monotonic() > deadline:
                print("bench_stream_publisher: no subscribers", file=sys.stderr)
                return 3
            executor.spin_once(timeout_sec=0.02)
        print("publishing", flush=True)
        last = args.first + args.steps - 1
        start = time.monotonic()
        for index in range(args.steps):
            k = args.first + index
            if args.rate > 0:
                wait = start + index / args.rate - time.monotonic()
                if wait > 0:
                    time.sleep(wait)
            if k in args.skip:
                continue
            ns = stamp_ns(k)
            stamp = Time(sec=ns // 1_000_000_000, nanosec=ns % 1_000_000_000)
            if "clock" in publishers:
                publishers["clock"].publish(Clock(clock=stamp))
            for key, message, values in (
                ("plant", PlantState(), plant_values(k)),
                ("reference", Reference(), reference_values(k, last)),
                ("command", MotorCommand(), command_values(k)),
                ("controller", ControllerState(), controller_values(k)),
            ):
                if key not in publishers:
                    continue
                message.header.stamp = stamp
                message.header.frame_id = args.frame_id
                message.step = k
                _fill(message, values)
                publishers[key].publish(message)
            if k in args.bogus_command_after and "command" in publishers:
                publishers["command"].publish(MotorCommand(step=2**64 - 1, voltage=1e9))
        for publisher in publishers.values():
            publisher.wait_for_all_acked(Duration(seconds=10.0))
        print(f"published {args.steps} steps in {time.monotonic() - start:.3f} s", flush=True)
        if args.hold:
            executor.spin()
    except (KeyboardInterrupt, ExternalShutdownException):
        pass
    finally:
        node.destroy_node()
        rclpy.try_shutdown()
    return 0


if __name__ == "__main__":
    sys.exit(main())
