"""A second command source for the run-identity tests (started by the test).

Answers every PlantState with a MotorCommand, either under another run's
identity (``foreign``: run_id flipped, −1e9 V) or, with +1e9 V, echoing the state's run_id
and sample_token (``echo``: a second controller of this run).
"""

from __future__ import annotations

import argparse

import rclpy
from rclpy.executors import ExternalShutdownException
from rclpy.node import Node

from tirebench_msgs.msg import MotorCommand, PlantState
from tirebench_node import topics


def main() -> None:
    parser = argparse.ArgumentParser()
    parser.add_argument("mode", choices=("foreign", "echo"))
    args = parser.parse_args()
    rclpy.init()
    node = Node("rogue_commander")
    publisher = node.create_publisher(
        MotorCommand, "/tirebench/" + topics.MOTOR_COMMAND, topics.BENCH_QOS
    )
    flip = 1 if args.mode == "foreign" else 0

    def answer(state: PlantState) -> None:
        publisher.publish(
            MotorCommand(
                step=state.step,
                run_id=state.run_id ^ flip,
                voltage=-1e9 if flip else 1e9,
                sample_token=state.sample_token,
            )
        )

    node.create_subscription(
        PlantState, "/tirebench/" + topics.PLANT_STATE, answer, topics.BENCH_QOS
    )
    try:
        rclpy.spin(node)
    except (KeyboardInterrupt, ExternalShutdownException):
        pass
    finally:
        node.destroy_node()
        rclpy.try_shutdown()


if __name__ == "__main__":
    main()
