"""A second command source for the run-identity tests and the flood benchmark (started by them).

Modes:

``foreign``
    answers every PlantState under another run's identity (run_id flipped, −1e9 V);
``echo``
    a copycat: answers every PlantState with +1e9 V, echoing its run_id and sample_token, with a
    made-up ``mac`` (it has no command key);
``flood``
    publishes ``--rate`` foreign MotorCommands a second (the newest state's step and token,
    run_id flipped, −1e9 V), paced by the wall clock, however fast the plant steps (a pass
    that came late sends what is due, at most ``BURST`` at once, so the rate catches up).

Every second and at its end it prints one line ``rogue: {json}`` with what it sent, over how
long and its own CPU time, so a test or benchmark can check the rate it really achieved.
"""

from __future__ import annotations

import argparse
import json
import random
import signal
import time

import rclpy
from rclpy.executors import ExternalShutdownException
from rclpy.impl.implementation_singleton import rclpy_implementation as _rclpy
from rclpy.node import Node
from rclpy.qos import QoSProfile, ReliabilityPolicy
from rclpy.serialization import serialize_message

from tirebench_msgs.msg import MotorCommand, PlantState
from tirebench_node import topics
from tirebench_node.node_runtime import ManualTakeGroup, MessageWaiter

NS = "/tirebench/"
BURST = 50  # at most this many commands per pass of the flood loop (catching up after a stall)


class Rogue:
    def __init__(self, node: Node) -> None:
        self.node = node
        self.publisher = node.create_publisher(
            MotorCommand, NS + topics.MOTOR_COMMAND, topics.BENCH_QOS
        )
        self.sent = 0
        self.failed = 0  # publishes refused (counted in sent: they were attempted)
        self.started = time.monotonic()
        self.stop = False

    def report(self) -> None:
        elapsed = time.monotonic() - self.started
        figures = {
            "sent": self.sent,
            "failed": self.failed,
            "seconds": round(elapsed, 3),
            "rate": round(self.sent / elapsed, 1) if elapsed > 0 else 0.0,
            "cpu_seconds": round(time.process_time(), 3),
        }
        print("rogue: " + json.dumps(figures), flush=True)

    def answer_each_state(self, mode: str) -> None:
        flip = 1 if mode == "foreign" else 0

        def answer(state: PlantState) -> None:
            self.publisher.publish(
                MotorCommand(
                    step=state.step,
                    run_id=state.run_id ^ flip,
                    voltage=-1e9 if flip else 1e9,
                    sample_token=state.sample_token,
                    mac=0 if flip else random.getrandbits(64),
                )
            )
            self.sent += 1

        self.node.create_subscription(PlantState, NS + topics.PLANT_STATE, answer, topics.BENCH_QOS)
        next_report = time.monotonic() + 1.0
        while rclpy.ok() and not self.stop:
            rclpy.spin_once(self.node, timeout_sec=0.1)
            if time.monotonic() > next_report:
                self.report()
                next_report += 1.0

    def flood(self, rate: float) -> None:
        # The newest state only, best effort: a flooder must not slow the plant's reliable writer.
        states = self.node.create_subscription(
            PlantState,
            NS + topics.PLANT_STATE,
            lambda _m: None,
            QoSProfile(depth=1, reliability=ReliabilityPolicy.BEST_EFFORT),
            callback_group=ManualTakeGroup(),
        )
        command = MotorCommand(voltage=-1e9, run_id=1)
        data = serialize_message(command)  # published serialised: a third less CPU a command
        next_report = time.monotonic() + 1.0
        self.started = time.monotonic()
        while rclpy.ok() and not self.stop:
            while (state := MessageWaiter.take(states)) is not None:
                command.step, command.sample_token = state.step, state.sample_token
                command.run_id = state.run_id ^ 1
                data = serialize_message(command)
            now = time.monotonic()
            due = min(int((now - self.started) * rate) - self.sent, BURST)
            for _ in range(due):
                try:
                    self.publisher.publish(data)
                except _rclpy.RCLError:  # its reliable writer full: a reader stopped acking
                    self.failed += 1
            self.sent += max(due, 0)
            if now > next_report:
                self.report()
                next_report += 1.0
            time.sleep(0.001)


def main() -> None:
    parser = argparse.ArgumentParser()
    parser.add_argument("mode", choices=("foreign", "echo", "flood"))
    parser.add_argument("--rate", type=float, default=5000.0, help="flood: commands a second")
    args = parser.parse_args()
    rclpy.init()
    node = Node("rogue_commander")
    rogue = Rogue(node)

    def stop(_signum: int, _frame: object) -> None:
        rogue.stop = True

    signal.signal(signal.SIGINT, stop)
    signal.signal(signal.SIGTERM, stop)
    try:
        if args.mode == "flood":
            rogue.flood(args.rate)
        else:
            rogue.answer_each_state(args.mode)
    except (KeyboardInterrupt, ExternalShutdownException):
        pass
    finally:
        rogue.report()
        node.destroy_node()
        rclpy.try_shutdown()


if __name__ == "__main__":
    main()
